//! The EtherCAT bus: ethercrab brings the segment to OP, every SubDevice's identity is checked
//! against the rig file, and each cycle exchanges the whole process image in one LRW frame
//! (with the SubDevices' AL states read in the same frame), checking its working counter.

use std::time::{Duration, Instant};

use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::{Op, PreOp};
use ethercrab::{
    DefaultLock, MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, SubDeviceGroup,
    SubDeviceState, Timeouts,
};
use exo_rig::{EtherCatSegment, MAX_SUBDEVICES, SubDeviceIdentity};

use super::frame_io::FrameIo;
use super::process_image::{ProcessImageMap, SafetyInputs};
use super::raw_socket::RawSocket;
use super::stats::BusStats;
use crate::bus::{Bus, BusError, InputImage, OutputImage};

/// Frames in flight at once (a power of two, as ethercrab requires).
const MAX_FRAMES: usize = 16;
/// Largest PDU payload of one frame.
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// Largest process image of a segment, bytes.
const MAX_PDI_BYTES: usize = 1024;

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;
type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op>;

/// Why the segment could not be started. Each names what to look at.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The interface could not be opened.
    #[error(
        "cannot open a raw socket on '{interface}': {source}{}",
        permission_hint(source)
    )]
    Socket {
        /// The interface of the rig file.
        interface: String,
        /// The system's error.
        source: std::io::Error,
    },
    /// ethercrab failed during start-up.
    #[error("EtherCAT start-up on '{interface}' failed while {stage}: {error}")]
    Ethercrab {
        /// The interface of the rig file.
        interface: String,
        /// What was being done.
        stage: &'static str,
        /// ethercrab's error, as text.
        error: String,
    },
    /// Start-up did not finish in time.
    #[error(
        "EtherCAT start-up on '{interface}' did not finish within {timeout_ms} ms (while {stage}): \
         is the segment connected and powered?"
    )]
    Timeout {
        /// The interface of the rig file.
        interface: String,
        /// What was being done.
        stage: &'static str,
        /// The rig file's `startup_timeout_ms`.
        timeout_ms: u64,
    },
    /// The segment has another number of SubDevices than the rig file lists.
    #[error("the segment on '{interface}' has {found} SubDevices, the rig file lists {expected}")]
    Count {
        /// The interface of the rig file.
        interface: String,
        /// SubDevices in the rig file.
        expected: usize,
        /// SubDevices found.
        found: usize,
    },
    /// A SubDevice is not the one the rig file expects at its position.
    #[error(
        "SubDevice at position {position} ('{name}' in the rig file) is {found} ({found_name}), \
         the rig file expects {expected}"
    )]
    Identity {
        /// Position in the segment.
        position: u16,
        /// Its name in the rig file.
        name: String,
        /// The identity the rig file gives.
        expected: SubDeviceIdentity,
        /// The identity its EEPROM shows.
        found: SubDeviceIdentity,
        /// The name its EEPROM gives.
        found_name: String,
    },
    /// A SubDevice maps another amount of process data than its terminal kind has.
    #[error(
        "SubDevice at position {position} ('{name}') maps {found_inputs} input and {found_outputs} \
         output bytes; a {kind} of the rig file has {inputs} and {outputs} (docs/ethercat.md)"
    )]
    ProcessData {
        /// Position in the segment.
        position: u16,
        /// Its name in the rig file.
        name: String,
        /// The terminal kind of the rig file.
        kind: &'static str,
        /// Input bytes of that kind.
        inputs: usize,
        /// Output bytes of that kind.
        outputs: usize,
        /// Input bytes mapped.
        found_inputs: usize,
        /// Output bytes mapped.
        found_outputs: usize,
    },
    /// The rig file asks for something this driver does not do yet.
    #[error("{0}")]
    Unsupported(&'static str),
}

/// What to do about a refused raw socket.
fn permission_hint(error: &std::io::Error) -> &'static str {
    if error.kind() == std::io::ErrorKind::PermissionDenied {
        " (raw sockets need CAP_NET_RAW: run as root, or as the exod@ unit, which grants it)"
    } else {
        ""
    }
}

/// The rig's EtherCAT segment, in OP.
pub struct EtherCatBus {
    main_device: MainDevice<'static>,
    group: OpGroup,
    io: FrameIo,
    map: ProcessImageMap,
    /// LRW working counter of a healthy cycle: 1 per SubDevice with inputs, 2 per SubDevice
    /// with outputs (ETG.1000.4, table 21 for LRW).
    expected_wkc: u16,
    reply_timeout: Duration,
    /// The inputs of the last good exchange and what went wrong since.
    input: InputImage,
    safety: SafetyInputs,
    last_exchange: Result<(), BusError>,
    frame: u32,
    stats: BusStats,
}

impl std::fmt::Debug for EtherCatBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EtherCatBus")
            .field("subdevices", &self.map.len())
            .field("expected_wkc", &self.expected_wkc)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl EtherCatBus {
    /// Opens `segment.interface`, brings the segment to OP, checks every SubDevice's
    /// identity and process data against the rig file, and makes the first exchange.
    ///
    /// # Errors
    /// [`StartError`], naming the interface, the stage, or the SubDevice.
    pub fn start(segment: &EtherCatSegment) -> Result<EtherCatBus, StartError> {
        if segment.distributed_clocks {
            return Err(StartError::Unsupported(
                "bus.distributed_clocks = true: distributed clocks are not configured by this \
                 build; set it to false (the cycle is then free-running on exod's clock)",
            ));
        }
        let interface = segment.interface.clone();
        let socket = RawSocket::open(&interface).map_err(|source| StartError::Socket {
            interface: interface.clone(),
            source,
        })?;
        // One storage per bus for the life of the process: ethercrab's PDU loop borrows it.
        let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
        let (tx, rx, pdu_loop) = storage
            .try_split()
            .map_err(|()| StartError::Unsupported("the PDU storage was split twice"))?;
        let main_device = MainDevice::new(
            pdu_loop,
            Timeouts {
                // Start-up frames may take the VM's worst round trips; the cycle has its own
                // deadline, the rig file's `reply_timeout_us`.
                pdu: Duration::from_millis(20),
                state_transition: Duration::from_nanos(segment.startup_timeout_ns),
                ..Timeouts::default()
            },
            MainDeviceConfig {
                dc_static_sync_iterations: 0,
                retry_behaviour: RetryBehaviour::Count(3),
            },
        );
        let mut io = FrameIo::new(tx, rx, socket);
        let deadline = Instant::now() + Duration::from_nanos(segment.startup_timeout_ns);
        let timeout = |stage| StartError::Timeout {
            interface: interface.clone(),
            stage,
            timeout_ms: segment.startup_timeout_ns / 1_000_000,
        };
        let failed = |stage, error: ethercrab::error::Error| StartError::Ethercrab {
            interface: interface.clone(),
            stage,
            error: error.to_string(),
        };

        let stage = "scanning the segment";
        let group = io
            .drive(
                main_device.init_single_group::<MAX_SUBDEVICES, MAX_PDI_BYTES>(ethercat_now),
                deadline,
            )
            .ok_or_else(|| timeout(stage))?
            .map_err(|e| failed(stage, e))?;
        check_identities(segment, &group, &main_device)?;

        let stage = "bringing the SubDevices to OP";
        let group = io
            .drive(group.into_op(&main_device), deadline)
            .ok_or_else(|| timeout(stage))?
            .map_err(|e| failed(stage, e))?;
        let map = ProcessImageMap::new(segment);
        for (position, subdevice) in group.iter(&main_device).enumerate() {
            let io_raw = subdevice.io_raw();
            let terminal = map.terminal(position);
            let (inputs, outputs) = (terminal.input_bytes(), terminal.output_bytes());
            if io_raw.inputs().len() != inputs || io_raw.outputs().len() != outputs {
                let config = &segment.subdevices[position];
                return Err(StartError::ProcessData {
                    position: config.position,
                    name: config.name.clone(),
                    kind: terminal.kind_name(),
                    inputs,
                    outputs,
                    found_inputs: io_raw.inputs().len(),
                    found_outputs: io_raw.outputs().len(),
                });
            }
        }
        let expected_wkc = segment
            .subdevices
            .iter()
            .map(|s| {
                u16::from(s.terminal.input_bytes() > 0)
                    + 2 * u16::from(s.terminal.output_bytes() > 0)
            })
            .sum();
        let mut bus = EtherCatBus {
            main_device,
            group,
            io,
            map,
            expected_wkc,
            reply_timeout: Duration::from_nanos(segment.reply_timeout_ns),
            input: InputImage::default(),
            safety: SafetyInputs::default(),
            last_exchange: Err(BusError::Timeout),
            frame: 0,
            stats: BusStats::default(),
        };
        // The first inputs, with every output at zero.
        bus.exchange(&OutputImage::default());
        Ok(bus)
    }

    /// Writes `output` into the process image, exchanges it, and reads the inputs back.
    fn exchange(&mut self, output: &OutputImage) {
        let (main_device, group) = (&self.main_device, &self.group);
        let (io, map) = (&mut self.io, &mut self.map);
        for (position, subdevice) in group.iter(main_device).enumerate() {
            map.write_outputs(position, output, &mut subdevice.outputs_raw_mut());
        }
        self.stats.cycles += 1;
        let sent = Instant::now();
        let response = io.drive(group.tx_rx(main_device), sent + self.reply_timeout);
        let result = match response {
            Some(Ok(response)) => {
                self.stats
                    .record_round_trip(sent.elapsed().as_nanos() as u64);
                let not_op = response
                    .subdevice_states
                    .iter()
                    .position(|state| *state != SubDeviceState::Op);
                if let Some(position) = not_op {
                    self.stats.not_op_cycles += 1;
                    Err(BusError::NotOperational {
                        position: position as u16,
                        al_state: state_code(response.subdevice_states[position]),
                    })
                } else if response.working_counter != self.expected_wkc {
                    self.stats.wkc_errors += 1;
                    Err(BusError::WorkingCounter {
                        expected: self.expected_wkc,
                        received: response.working_counter,
                    })
                } else {
                    Ok(())
                }
            }
            Some(Err(_)) | None => {
                self.stats.frames_lost += 1;
                if io.link_down() {
                    Err(BusError::LinkDown)
                } else {
                    Err(BusError::Timeout)
                }
            }
        };
        if result.is_ok() {
            let mut safety = SafetyInputs::default();
            for (position, subdevice) in group.iter(main_device).enumerate() {
                map.read_inputs(
                    position,
                    &subdevice.inputs_raw(),
                    &mut self.input,
                    &mut safety,
                );
            }
            self.safety = safety;
            self.frame = self.frame.wrapping_add(1);
            self.input.frame = self.frame;
        }
        self.last_exchange = result;
    }
}

/// The AL state code of an ethercrab state, for messages and stop causes.
fn state_code(state: SubDeviceState) -> u8 {
    match state {
        SubDeviceState::None => 0,
        SubDeviceState::Init => 0x01,
        SubDeviceState::PreOp => 0x02,
        SubDeviceState::Bootstrap => 0x03,
        SubDeviceState::SafeOp => 0x04,
        SubDeviceState::Op => 0x08,
        SubDeviceState::Other(code) => code,
    }
}

fn check_identities(
    segment: &EtherCatSegment,
    group: &SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, PreOp>,
    main_device: &MainDevice<'static>,
) -> Result<(), StartError> {
    let found = group.len();
    if found != segment.subdevices.len() {
        return Err(StartError::Count {
            interface: segment.interface.clone(),
            expected: segment.subdevices.len(),
            found,
        });
    }
    for (config, subdevice) in segment.subdevices.iter().zip(group.iter(main_device)) {
        let identity = subdevice.identity();
        let found = SubDeviceIdentity {
            vendor_id: identity.vendor_id,
            product_code: identity.product_id,
            revision: identity.revision,
        };
        if found != config.identity {
            return Err(StartError::Identity {
                position: config.position,
                name: config.name.clone(),
                expected: config.identity,
                found,
                found_name: subdevice.name().to_string(),
            });
        }
    }
    Ok(())
}

impl Bus for EtherCatBus {
    fn receive(&mut self, input: &mut InputImage) -> Result<(), BusError> {
        self.last_exchange?;
        if self.safety.estop_open {
            return Err(BusError::EStopOpen);
        }
        *input = self.input;
        Ok(())
    }

    fn send(&mut self, output: &OutputImage) -> Result<(), BusError> {
        // A failed exchange is reported by the next `receive`, which counts it against
        // `max_bad_cycles`; `send` fails only if the image could not even be written.
        self.exchange(output);
        Ok(())
    }

    fn stats(&self) -> Option<&BusStats> {
        Some(&self.stats)
    }
}

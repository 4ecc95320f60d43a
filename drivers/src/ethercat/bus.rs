//! The EtherCAT bus: ethercrab brings the segment to OP, every SubDevice's identity is checked
//! against the rig file, and each cycle exchanges the whole process image in one LRW frame
//! (with the SubDevices' AL states read in the same frame), checking its working counter.
//!
//! With distributed clocks (`bus.distributed_clocks`), start-up is ethercrab's DC start-up
//! (ETG.1000.4 6.8): propagation delays and offsets from the port receive times, static drift
//! compensation, SYNC0 at the rig's period on every SubDevice with process data, OP requested
//! while cycling; and each cycle's frame carries an FRMW of the reference clock's system time
//! before the LRW (ethercrab's `tx_rx_dc`), which keeps the other clocks' control loops fed.
//! exod keeps its own `CLOCK_MONOTONIC` schedule: the cycle is not re-timed to the DC clock.

use std::time::{Duration, Instant};

use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::{CycleInfo, DcConfiguration, HasDc, Op, PreOp};
use ethercrab::{
    DcSync, DefaultLock, MainDevice, MainDeviceConfig, PduStorage, RetryBehaviour, SubDeviceGroup,
    SubDeviceState, Timeouts, TxRxResponse,
};
use exo_rig::{EtherCatSegment, MAX_SUBDEVICES, SubDeviceIdentity};

use super::frame_io::FrameIo;
use super::phase_lock::PhaseLock;
use super::process_image::{ProcessImageMap, SafetyInputs};
use super::raw_socket::RawSocket;
use super::stats::{BusStats, DcStats};
use crate::bus::{Bus, BusError, InputImage, OutputImage};

/// Frames in flight at once (a power of two, as ethercrab requires).
const MAX_FRAMES: usize = 16;
/// Largest PDU payload of one frame.
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
/// Largest process image of a segment, bytes.
const MAX_PDI_BYTES: usize = 1024;

/// How far ahead of the DC system time at configuration the first SYNC0 pulse is: long
/// enough for every SubDevice's SYNC0 registers to be written before it.
const SYNC0_START_DELAY: Duration = Duration::from_millis(100);

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;
type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op>;
type DcOpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op, HasDc>;
type Response<T> = TxRxResponse<MAX_SUBDEVICES, T>;

/// The group in OP: free-running, or with distributed clocks.
enum Group {
    FreeRunning(OpGroup),
    Dc(DcOpGroup),
}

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
    group: Group,
    io: FrameIo,
    map: ProcessImageMap,
    /// LRW working counter of a healthy cycle: 1 per SubDevice with inputs, 2 per SubDevice
    /// with outputs (ETG.1000.4's working-counter rule for LRW).
    expected_wkc: u16,
    reply_timeout: Duration,
    /// The inputs of the last good exchange and what went wrong since.
    input: InputImage,
    safety: SafetyInputs,
    last_exchange: Result<(), BusError>,
    frame: u32,
    stats: BusStats,
    /// With distributed clocks: the lock of exod's cycle to SYNC0.
    phase_lock: Option<PhaseLock>,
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
    /// `period_ns` is the rig's cycle: SYNC0's period with distributed clocks.
    ///
    /// # Errors
    /// [`StartError`], naming the interface, the stage, or the SubDevice.
    pub fn start(segment: &EtherCatSegment, period_ns: u64) -> Result<EtherCatBus, StartError> {
        let dc = segment.distributed_clocks;
        let sync0_period = Duration::from_nanos(period_ns);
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
                // The SII read polls the EEPROM's busy flag; ethercrab's 10 ms default is
                // shorter than one start-up frame may take here (a SubDevice emulator on a
                // loaded 2-core VM failed it: "timeout: EEPROM"). Start-up only.
                eeprom: Duration::from_millis(200),
                state_transition: Duration::from_nanos(segment.startup_timeout_ns),
                ..Timeouts::default()
            },
            MainDeviceConfig {
                // Run inside the scan, after the offsets and delays are written.
                dc_static_sync_iterations: if dc {
                    segment.dc_static_sync_iterations
                } else {
                    0
                },
                retry_behaviour: RetryBehaviour::Count(3),
            },
        );
        let mut io = FrameIo::new(tx, rx, socket);
        let stages = Stages {
            interface: interface.clone(),
            timeout_ms: segment.startup_timeout_ns / 1_000_000,
            deadline: Instant::now() + Duration::from_nanos(segment.startup_timeout_ns),
        };
        let mut group = stages.run(
            &mut io,
            "scanning the segment",
            main_device.init_single_group::<MAX_SUBDEVICES, MAX_PDI_BYTES>(ethercat_now),
        )?;
        check_identities(segment, &group, &main_device)?;

        let map = ProcessImageMap::new(segment);
        let group = if dc {
            for (position, mut subdevice) in group.iter_mut(&main_device).enumerate() {
                let terminal = map.terminal(position);
                if terminal.input_bytes() + terminal.output_bytes() > 0 {
                    subdevice.set_dc_sync(DcSync::Sync0);
                }
            }
            let group = stages.run(
                &mut io,
                "bringing the SubDevices to PRE-OP with process data",
                group.into_pre_op_pdi(&main_device),
            )?;
            let configuration = DcConfiguration {
                start_delay: SYNC0_START_DELAY,
                sync0_period,
                sync0_shift: Duration::ZERO,
            };
            let group = stages.run(
                &mut io,
                "configuring SYNC0",
                group.configure_dc_sync(&main_device, configuration),
            )?;
            let group = stages.run(
                &mut io,
                "bringing the SubDevices to SAFE-OP",
                group.into_safe_op(&main_device),
            )?;
            let group = stages.run(
                &mut io,
                "requesting OP",
                group.request_into_op(&main_device),
            )?;
            // A DC SubDevice may wait for cyclic frames before it enters OP: cycle at the
            // rig's period until all are there.
            loop {
                let response =
                    stages.run(&mut io, "waiting for OP", group.tx_rx_dc(&main_device))?;
                if response.all_op() {
                    break;
                }
                std::thread::sleep(sync0_period);
            }
            Group::Dc(group)
        } else {
            let group = stages.run(
                &mut io,
                "bringing the SubDevices to OP",
                group.into_op(&main_device),
            )?;
            Group::FreeRunning(group)
        };
        let mapped: Vec<(usize, usize)> = match &group {
            Group::FreeRunning(g) => mapped_bytes(g, &main_device),
            Group::Dc(g) => mapped_bytes(g, &main_device),
        };
        for (position, (found_inputs, found_outputs)) in mapped.into_iter().enumerate() {
            let terminal = map.terminal(position);
            let (inputs, outputs) = (terminal.input_bytes(), terminal.output_bytes());
            if found_inputs != inputs || found_outputs != outputs {
                let config = &segment.subdevices[position];
                return Err(StartError::ProcessData {
                    position: config.position,
                    name: config.name.clone(),
                    kind: terminal.kind_name(),
                    inputs,
                    outputs,
                    found_inputs,
                    found_outputs,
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
            stats: if dc {
                BusStats::with_dc(period_ns)
            } else {
                BusStats::default()
            },
            phase_lock: dc.then(|| PhaseLock::new(period_ns)),
        };
        // The first inputs, with every output at zero.
        bus.exchange(&OutputImage::default());
        Ok(bus)
    }

    /// Writes `output` into the process image, exchanges it, and reads the inputs back.
    fn exchange(&mut self, output: &OutputImage) {
        let main_device = &self.main_device;
        let (io, map) = (&mut self.io, &mut self.map);
        match &self.group {
            Group::FreeRunning(g) => write_outputs(g, main_device, map, output),
            Group::Dc(g) => write_outputs(g, main_device, map, output),
        }
        self.stats.cycles += 1;
        let sent = Instant::now();
        let deadline = sent + self.reply_timeout;
        // The LRW's working counter, the first SubDevice not in OP, the DC cycle.
        let reply = match &self.group {
            Group::FreeRunning(g) => io
                .drive(g.tx_rx(main_device), deadline)
                .and_then(Result::ok)
                .map(|r| (r.working_counter, first_not_op(&r), None)),
            Group::Dc(g) => io
                .drive(g.tx_rx_dc(main_device), deadline)
                .and_then(Result::ok)
                .map(|r| (r.working_counter, first_not_op(&r), Some(r.extra))),
        };
        let result = match reply {
            Some((working_counter, not_op, cycle)) => {
                self.stats
                    .record_round_trip(sent.elapsed().as_nanos() as u64);
                if let (Some(dc), Some(cycle)) = (&mut self.stats.dc, cycle)
                    && record_dc(dc, sent, &cycle)
                    && let Some(lock) = &mut self.phase_lock
                {
                    lock.update(cycle.cycle_start_offset.as_nanos() as u64);
                }
                if let Some((position, state)) = not_op {
                    self.stats.not_op_cycles += 1;
                    Err(BusError::NotOperational {
                        position: position as u16,
                        al_state: state_code(state),
                    })
                } else if working_counter != self.expected_wkc {
                    self.stats.wkc_errors += 1;
                    Err(BusError::WorkingCounter {
                        expected: self.expected_wkc,
                        received: working_counter,
                    })
                } else {
                    Ok(())
                }
            }
            None => {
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
            match &self.group {
                Group::FreeRunning(g) => {
                    read_inputs(g, main_device, map, &mut self.input, &mut safety);
                }
                Group::Dc(g) => read_inputs(g, main_device, map, &mut self.input, &mut safety),
            }
            self.safety = safety;
            self.frame = self.frame.wrapping_add(1);
            self.input.frame = self.frame;
        }
        self.last_exchange = result;
    }
}

/// Writes every SubDevice's outputs of `output` into the group's process image.
fn write_outputs<DC>(
    group: &SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op, DC>,
    main_device: &MainDevice<'static>,
    map: &mut ProcessImageMap,
    output: &OutputImage,
) {
    for (position, subdevice) in group.iter(main_device).enumerate() {
        map.write_outputs(position, output, &mut subdevice.outputs_raw_mut());
    }
}

/// Reads every SubDevice's inputs from the group's process image.
fn read_inputs<DC>(
    group: &SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op, DC>,
    main_device: &MainDevice<'static>,
    map: &mut ProcessImageMap,
    input: &mut InputImage,
    safety: &mut SafetyInputs,
) {
    for (position, subdevice) in group.iter(main_device).enumerate() {
        map.read_inputs(position, &subdevice.inputs_raw(), input, safety);
    }
}

/// The input and output bytes each SubDevice maps, by position (at start-up).
fn mapped_bytes<DC>(
    group: &SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI_BYTES, DefaultLock, Op, DC>,
    main_device: &MainDevice<'static>,
) -> Vec<(usize, usize)> {
    group
        .iter(main_device)
        .map(|subdevice| {
            let io_raw = subdevice.io_raw();
            (io_raw.inputs().len(), io_raw.outputs().len())
        })
        .collect()
}

/// The position and state of the first SubDevice of `response` not in OP.
fn first_not_op<T>(response: &Response<T>) -> Option<(usize, SubDeviceState)> {
    response
        .subdevice_states
        .iter()
        .position(|state| *state != SubDeviceState::Op)
        .map(|position| (position, response.subdevice_states[position]))
}

/// Records a cycle's DC system time. ethercrab returns the LRW's working counter only: the
/// FRMW's is dropped, and an FRMW the reference clock did not answer comes back with the 0
/// it carried out, which [`DcStats::record`] counts as a time that did not advance.
/// Whether the time advanced (and so the cycle's offset is one to act on).
fn record_dc(dc: &mut DcStats, sent: Instant, cycle: &CycleInfo) -> bool {
    dc.record(
        sent,
        cycle.dc_system_time,
        cycle.cycle_start_offset.as_nanos() as u64,
    )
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

    fn deadline_correction_ns(&self) -> i64 {
        self.phase_lock.map_or(0, |lock| lock.correction_ns())
    }
}

/// The start-up's stages, each driven to its end by one deadline for them all.
struct Stages {
    interface: String,
    timeout_ms: u64,
    deadline: Instant,
}

impl Stages {
    /// `future` driven on `io`; its error, or the deadline passing, named by `stage`.
    fn run<T>(
        &self,
        io: &mut FrameIo,
        stage: &'static str,
        future: impl Future<Output = Result<T, ethercrab::error::Error>>,
    ) -> Result<T, StartError> {
        io.drive(future, self.deadline)
            .ok_or_else(|| StartError::Timeout {
                interface: self.interface.clone(),
                stage,
                timeout_ms: self.timeout_ms,
            })?
            .map_err(|error| StartError::Ethercrab {
                interface: self.interface.clone(),
                stage,
                error: error.to_string(),
            })
    }
}

//! ethercrab 0.7.1's real start-up and cyclic exchange against the emulated segment of
//! `config/rigs/upper-limb-pam-3dof-ethercat.toml`, in-process: a thread takes each frame
//! ethercrab's `PduTx` has to send, passes it through the [`Segment`] and gives the reply to
//! `PduRx::receive_frame`, as ethercrab's own `tests/util.rs` does with recorded traffic.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use ethercrab::error::{Error, PduError};
use ethercrab::subdevice_group::DcConfiguration;
use ethercrab::{
    AlStatusCode, DcSync, MainDevice, MainDeviceConfig, PduStorage, RegisterAddress,
    SubDeviceGroup, SubDeviceState, Timeouts, subdevice_group,
};
use exo_ecat_sim::dc;
use exo_ecat_sim::esc::AlState;
use exo_ecat_sim::{Answer, Fault, Segment};
use exo_rig::{BusConfig, Rig};
use futures_lite::future::block_on;

const MAX_SUBDEVICES: usize = 8;
const MAX_PDI: usize = 64;
const MAX_FRAMES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

/// The segment, a thread carrying frames between ethercrab and it, and ethercrab.
struct Wire {
    segment: Arc<Mutex<Segment>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    maindevice: MainDevice<'static>,
}

impl Drop for Wire {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let ended = thread.join();
            // A second panic while the test's own unwinds would abort every test of the
            // binary; the test's panic already says what went wrong.
            if !std::thread::panicking() {
                ended.expect("the wire thread ends cleanly");
            }
        }
    }
}

fn rig() -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs/upper-limb-pam-3dof-ethercat.toml");
    Rig::load(&path, &[]).expect("the example EtherCAT rig is valid")
}

/// Static drift compensation frames at start-up in the tests that are not about DC.
const FEW_SYNC_ITERATIONS: u32 = 10;

fn wire(faults: &[&str]) -> Wire {
    wire_with(faults, FEW_SYNC_ITERATIONS)
}

/// The wire, ethercrab sending `dc_static_sync_iterations` static drift compensation frames
/// at start-up.
fn wire_with(faults: &[&str], dc_static_sync_iterations: u32) -> Wire {
    let rig = rig();
    let faults: Vec<Fault> = faults
        .iter()
        .map(|f| Fault::parse(f, 6).expect("valid fault"))
        .collect();
    let segment = Arc::new(Mutex::new(Segment::new(&rig, &faults).unwrap()));
    // Each test has its own storage; leaked because ethercrab's frames borrow it for as long
    // as the MainDevice lives.
    let storage: &'static PduStorage<MAX_FRAMES, MAX_PDU_DATA> =
        Box::leak(Box::new(PduStorage::new()));
    let (mut tx, mut rx, pdu_loop) = storage.try_split().expect("split once");
    let stop = Arc::new(AtomicBool::new(false));
    let thread = {
        let (segment, stop) = (segment.clone(), stop.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let mut idle = true;
                while let Some(frame) = tx.next_sendable_frame() {
                    idle = false;
                    let mut bytes = Vec::new();
                    frame
                        .send_blocking(|sent| {
                            bytes.extend_from_slice(sent);
                            Ok(sent.len())
                        })
                        .expect("send");
                    let answer = segment.lock().unwrap().answer(&mut bytes);
                    if answer == Ok(Answer::Reply) {
                        match rx.receive_frame(&bytes) {
                            // A reply to a frame ethercrab has already given up on (a
                            // timeout on a loaded machine): late, not wrong.
                            Err(Error::Pdu(PduError::InvalidIndex(_))) => {}
                            other => {
                                other.expect("ethercrab takes the reply");
                            }
                        }
                    }
                }
                if idle {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
        })
    };
    let maindevice = MainDevice::new(
        pdu_loop,
        Timeouts {
            // Generous for a loaded 2-core machine: a frame the emulator answers is never
            // late, so only the frames a fault drops wait this long.
            pdu: Duration::from_millis(200),
            // Ten tests' wire threads share the machine: ethercrab's 10 ms EEPROM wait is
            // too short when they all read SIIs at once.
            eeprom: Duration::from_millis(200),
            ..Timeouts::default()
        },
        MainDeviceConfig {
            dc_static_sync_iterations,
            ..MainDeviceConfig::default()
        },
    );
    Wire {
        segment,
        stop,
        thread: Some(thread),
        maindevice,
    }
}

type PreOpGroup =
    SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, ethercrab::DefaultLock, subdevice_group::PreOp>;
type OpGroup = SubDeviceGroup<MAX_SUBDEVICES, MAX_PDI, ethercrab::DefaultLock, subdevice_group::Op>;

fn init(wire: &Wire) -> PreOpGroup {
    block_on(
        wire.maindevice
            .init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| 0),
    )
    .expect("ethercrab's init")
}

fn op(wire: &Wire) -> OpGroup {
    let group = init(wire);
    block_on(group.into_op(&wire.maindevice)).expect("into OP")
}

/// The LRW working counter of the example segment: analog output +2, analog input +1, two
/// encoders +1 each, digital input +1; the coupler has no process data.
const EXPECTED_WKC: u16 = 6;

#[test]
fn init_discovers_the_six_subdevices_with_their_identities_and_names() {
    let wire = wire(&[]);
    let group = init(&wire);
    let rig = rig();
    let BusConfig::EtherCat(bus) = &rig.bus else {
        panic!("an EtherCAT rig")
    };
    assert_eq!(group.len(), 6);
    for (position, expected) in bus.subdevices.iter().enumerate() {
        let subdevice = group.subdevice(&wire.maindevice, position).unwrap();
        let identity = subdevice.identity();
        assert_eq!(
            identity.vendor_id, expected.identity.vendor_id,
            "{position}"
        );
        assert_eq!(
            identity.product_id, expected.identity.product_code,
            "{position}"
        );
        assert_eq!(identity.revision, expected.identity.revision, "{position}");
        assert_eq!(subdevice.name(), expected.name);
        assert_eq!(subdevice.configured_address(), 0x1000 + position as u16);
    }
    for sd in wire.segment.lock().unwrap().subdevices() {
        assert_eq!(sd.esc.al_state(), (Some(AlState::PreOp), false));
    }
}

#[test]
fn into_op_reaches_op() {
    let wire = wire(&[]);
    let group = op(&wire);
    for sd in wire.segment.lock().unwrap().subdevices() {
        assert_eq!(
            sd.esc.al_state(),
            (Some(AlState::Op), false),
            "{}",
            sd.config.name
        );
    }
    let response = block_on(group.tx_rx(&wire.maindevice)).unwrap();
    assert!(
        response
            .subdevice_states
            .iter()
            .all(|s| *s == SubDeviceState::Op)
    );
}

fn u16_at(bytes: &[u8], channel: usize) -> u16 {
    u16::from_le_bytes([bytes[2 * channel], bytes[2 * channel + 1]])
}

#[test]
fn process_data_reaches_the_plant_and_comes_back() {
    let wire = wire(&[]);
    let group = op(&wire);
    let md = &wire.maindevice;
    {
        let valves = group.subdevice(md, 1).unwrap();
        assert_eq!(valves.outputs_raw().len(), 8);
        // shoulder_abduction.valve: 60 % of full scale.
        valves.outputs_raw_mut()[0..2].copy_from_slice(&20_000i16.to_le_bytes());
    }
    let first_encoder = {
        block_on(group.tx_rx(md)).unwrap();
        u16_at(&group.subdevice(md, 3).unwrap().inputs_raw(), 0)
    };
    let mut pressure = [0i16; 3];
    for cycle in 0..400 {
        let response = block_on(group.tx_rx(md)).unwrap();
        assert_eq!(response.working_counter, EXPECTED_WKC, "cycle {cycle}");
        let segment = wire.segment.lock().unwrap();
        assert_eq!(segment.output_image().command_counts[0], 20_000);
        assert_eq!(segment.output_image().command_counts[1], 0);
        let plant = segment.input_image();
        let feedback = group.subdevice(md, 2).unwrap();
        let feedback = feedback.inputs_raw();
        for (joint, p) in pressure.iter_mut().enumerate() {
            *p = u16_at(&feedback, joint) as i16;
            assert_eq!(
                *p, plant.pressure_counts[joint],
                "cycle {cycle} joint {joint}"
            );
        }
        let shoulder = group.subdevice(md, 3).unwrap().inputs_raw().to_vec();
        let elbow = group.subdevice(md, 4).unwrap().inputs_raw().to_vec();
        assert_eq!(u16_at(&shoulder, 0), plant.encoder_counts[0] as u16);
        assert_eq!(u16_at(&shoulder, 1), plant.encoder_counts[1] as u16);
        assert_eq!(u16_at(&elbow, 0), plant.encoder_counts[2] as u16);
        assert_eq!(u16_at(&elbow, 1), 0, "unused channel");
        let estop = group.subdevice(md, 5).unwrap().inputs_raw()[0];
        assert_eq!(estop & 0x01, 0x01, "E-stop chain closed");
    }
    println!("pressure feedback counts after 400 cycles: {pressure:?}");
    assert!(
        pressure[0] > 10_000,
        "the valve's setpoint raised its pressure: {pressure:?}"
    );
    assert!(
        pressure[1].abs() < 500 && pressure[2].abs() < 500,
        "{pressure:?}"
    );
    let last_encoder = u16_at(&group.subdevice(md, 3).unwrap().inputs_raw(), 0);
    assert_ne!(first_encoder, last_encoder, "the pressurised joint moved");
}

#[test]
fn dropped_frames_time_out() {
    let wire = wire(&["drop@5:2"]);
    let group = op(&wire);
    for cycle in 0..10 {
        let result = block_on(group.tx_rx(&wire.maindevice));
        if (5..7).contains(&cycle) {
            assert!(
                matches!(result, Err(Error::Timeout(_))),
                "cycle {cycle}: {result:?}"
            );
        } else {
            assert_eq!(
                result.unwrap().working_counter,
                EXPECTED_WKC,
                "cycle {cycle}"
            );
        }
    }
    let stats = wire.segment.lock().unwrap().stats();
    assert_eq!(stats.cyclic_frames, 10);
    assert_eq!(stats.frames_lost, 2);
}

#[test]
fn a_low_working_counter_is_visible() {
    let wire = wire(&["wkc@3:2"]);
    let group = op(&wire);
    for cycle in 0..8 {
        let wkc = block_on(group.tx_rx(&wire.maindevice))
            .unwrap()
            .working_counter;
        let expected = if (3..5).contains(&cycle) {
            EXPECTED_WKC - 1
        } else {
            EXPECTED_WKC
        };
        assert_eq!(wkc, expected, "cycle {cycle}");
    }
}

#[test]
fn a_subdevice_leaving_op_shows_in_its_state_and_the_working_counter() {
    let wire = wire(&["leave-op@3:4"]);
    let group = op(&wire);
    let md = &wire.maindevice;
    for cycle in 0..6 {
        let response = block_on(group.tx_rx(md)).unwrap();
        if cycle < 3 {
            assert_eq!(response.working_counter, EXPECTED_WKC);
            assert_eq!(response.subdevice_states[4], SubDeviceState::Op);
        } else {
            // The elbow encoder (inputs, +1) no longer takes part.
            assert_eq!(response.working_counter, EXPECTED_WKC - 1, "cycle {cycle}");
            assert_eq!(response.subdevice_states[4], SubDeviceState::SafeOp);
            for (position, state) in response.subdevice_states.iter().enumerate() {
                if position != 4 {
                    assert_eq!(*state, SubDeviceState::Op, "{position}");
                }
            }
        }
    }
    let status = block_on(group.subdevice(md, 4).unwrap().status());
    assert_eq!(
        status,
        Err(Error::SubDevice(AlStatusCode::SyncManagerWatchdog))
    );
}

#[test]
fn an_identity_override_shows_in_the_sii() {
    let wire = wire(&[
        "identity:2:product=0x0C1F3052",
        "identity:4:revision=0x00110000",
    ]);
    let group = init(&wire);
    let md = &wire.maindevice;
    assert_eq!(
        group.subdevice(md, 2).unwrap().identity().product_id,
        0x0C1F_3052
    );
    assert_eq!(group.subdevice(md, 2).unwrap().identity().vendor_id, 2);
    assert_eq!(
        group.subdevice(md, 4).unwrap().identity().revision,
        0x0011_0000
    );
    assert_eq!(
        group.subdevice(md, 3).unwrap().identity().product_id,
        0x1420_3052
    );
}

#[test]
fn the_estop_input_goes_low() {
    let wire = wire(&["estop@2"]);
    let group = op(&wire);
    let md = &wire.maindevice;
    for cycle in 0..5 {
        block_on(group.tx_rx(md)).unwrap();
        let byte = group.subdevice(md, 5).unwrap().inputs_raw()[0];
        assert_eq!(byte & 1 == 1, cycle < 2, "cycle {cycle}");
    }
}

#[test]
fn after_link_down_nothing_answers() {
    let wire = wire(&["link-down@2"]);
    let group = op(&wire);
    let md = &wire.maindevice;
    for cycle in 0..4 {
        let result = block_on(group.tx_rx(md));
        assert_eq!(result.is_ok(), cycle < 2, "cycle {cycle}: {result:?}");
    }
    // Acyclic traffic is not answered either.
    let status = block_on(group.subdevice(md, 0).unwrap().status());
    assert!(matches!(status, Err(Error::Timeout(_))), "{status:?}");
}

/// Bound on every SubDevice's system time difference (0x092C) once synchronised, ns.
const DC_BOUND_NS: i64 = 1_000;

/// The SYNC0 period of the DC test, ns.
const SYNC0_PERIOD_NS: u64 = 1_000_000;

#[test]
fn distributed_clocks_synchronise_and_sync0_runs() {
    let wire = wire_with(&[], 2_000);
    let md = &wire.maindevice;
    // Start-up includes ethercrab's DC set-up and 2000 FRMWs of static drift compensation.
    let mut group = init(&wire);
    {
        let segment = wire.segment.lock().unwrap();
        let subdevices = segment.subdevices();
        let now = dc::monotonic_ns();
        let reference = subdevices[0].esc.dc_system_time(now);
        for sd in &subdevices[1..] {
            let difference = sd.esc.dc_system_time_difference();
            println!("{}: system time difference {difference} ns", sd.config.name);
            assert!(
                difference.abs() < DC_BOUND_NS,
                "{}: {difference} ns",
                sd.config.name
            );
            // Local clocks seconds apart, system times together.
            let local_apart = sd
                .esc
                .local_clock()
                .at(now)
                .abs_diff(subdevices[0].esc.local_clock().at(now));
            assert!(local_apart > 1_000_000_000, "{local_apart}");
            let apart = sd.esc.dc_system_time(now).abs_diff(reference);
            assert!(
                apart < DC_BOUND_NS as u64,
                "{}: {apart} ns from the reference",
                sd.config.name
            );
        }
    }
    // SYNC0 for the SubDevices with process data; the coupler only has the clock.
    let rig = rig();
    let BusConfig::EtherCat(bus) = &rig.bus else {
        panic!("an EtherCAT rig")
    };
    let has_process_data: Vec<bool> = bus
        .subdevices
        .iter()
        .map(|s| s.terminal.input_bytes() + s.terminal.output_bytes() > 0)
        .collect();
    for (mut subdevice, sync) in group.iter_mut(md).zip(&has_process_data) {
        if *sync {
            subdevice.set_dc_sync(DcSync::Sync0);
        }
    }
    let group = block_on(group.into_pre_op_pdi(md)).expect("PRE-OP with PDI");
    let group = block_on(group.configure_dc_sync(
        md,
        DcConfiguration {
            start_delay: Duration::from_millis(10),
            sync0_period: Duration::from_nanos(SYNC0_PERIOD_NS),
            sync0_shift: Duration::ZERO,
        },
    ))
    .expect("DC SYNC0 configured");
    let group = block_on(group.into_safe_op(md)).expect("SAFE-OP");
    let group = block_on(group.request_into_op(md)).expect("OP requested");
    let mut all_op = false;
    for _ in 0..100 {
        if block_on(group.tx_rx_dc(md)).expect("tx_rx_dc").all_op() {
            all_op = true;
            break;
        }
    }
    assert!(all_op, "every SubDevice reaches OP");
    let mut last_time = 0;
    for cycle in 0..300 {
        let response = block_on(group.tx_rx_dc(md)).expect("tx_rx_dc");
        // The working counter is the LRW's alone; the FRMW's is not returned.
        assert_eq!(response.working_counter, EXPECTED_WKC, "cycle {cycle}");
        let info = response.extra;
        assert!(
            info.dc_system_time > last_time,
            "cycle {cycle}: the DC time advances"
        );
        assert!(info.cycle_start_offset < Duration::from_nanos(SYNC0_PERIOD_NS));
        last_time = info.dc_system_time;
    }
    for (subdevice, sync) in group.iter(md).zip(&has_process_data) {
        let raw = block_on(subdevice.register_read::<u32>(RegisterAddress::DcSystemTimeDifference))
            .expect("0x092C");
        let difference = dc::decode_difference(raw);
        assert!(
            difference.abs() < DC_BOUND_NS,
            "{}: {difference} ns",
            subdevice.name()
        );
        let active =
            block_on(subdevice.register_read::<u8>(RegisterAddress::DcSyncActive)).expect("0x0981");
        if !*sync {
            assert_eq!(active, 0, "{}: no SYNC0", subdevice.name());
            continue;
        }
        assert_eq!(
            active,
            0b11,
            "{}: cyclic operation and SYNC0 on",
            subdevice.name()
        );
        let next_pulse = block_on(subdevice.register_read::<u64>(RegisterAddress::DcSyncStartTime))
            .expect("0x0990");
        assert_eq!(
            next_pulse % SYNC0_PERIOD_NS,
            0,
            "{}: pulses on the period's grid",
            subdevice.name()
        );
        assert!(
            next_pulse > last_time,
            "{}: the next pulse is ahead",
            subdevice.name()
        );
    }
}

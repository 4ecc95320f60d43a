//! The real-time cycle allocates nothing after start-up: 10,000 cycles after warm-up under a
//! counting global allocator, on both shipped rigs, with the sample ring and command queue
//! in use and a stop behaviour running.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use exo_daemon::{Command, Cycle, ManualClock, MonotonicClock, Offline, RtLink, RunLength};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// The shipped rig `rig_file` (with `overrides`) following a 0.1 Hz sine on every joint.
/// The cycle, its queues and the rig's period (ns).
fn running_cycle(rig_file: &str, overrides: &[String]) -> (Cycle, Arc<RtLink>, u64) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs")
        .join(rig_file);
    let rig = Rig::load(&path, overrides).expect("shipped rig file loads");
    let sines: Vec<String> = rig
        .joints
        .iter()
        .map(|j| {
            // A sine about mid-range over a tenth of the range, inside every rig's limits.
            let (lo, hi) = (j.limits.min_rad.to_degrees(), j.limits.max_rad.to_degrees());
            format!(
                "sine:joint={},amp_deg={},offset_deg={},freq_hz=0.1",
                j.name,
                0.1 * (hi - lo),
                0.5 * (lo + hi)
            )
        })
        .collect();
    let sines: Vec<&str> = sines.iter().map(String::as_str).collect();
    let offline = Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &sines).unwrap();
    (offline.cycle, offline.link, rig.period_ns)
}

/// Every kind of command the IPC side can send while the rig runs.
fn command_mix(chunk: usize) -> Command {
    match chunk % 7 {
        0 => Command::ParamSet {
            law: 0,
            joint: 0,
            param: 0,
            value: 30_000.0 + chunk as f64,
        },
        1 => Command::ParamGet {
            law: 0,
            joint: 0,
            param: 1,
        },
        // pd-adaptive-gravity, then pd-robust: run on the lift rig, refused elsewhere.
        2 => Command::Mode((chunk + 4) % exo_rig::LawKind::ALL.len()),
        3 => Command::Inject {
            joint: 0,
            injection: exo_drivers::Injection {
                torque_nm: 0.2,
                ramp_cycles: 20,
                cycles: 50,
            },
        },
        4 => Command::Reset,
        5 => Command::Enable,
        // A new reference while the law drives: its lead-in starts.
        _ => Command::Trajectory {
            joint: 0,
            trajectory: exo_control::Trajectory::Hold { q_rad: 0.05 },
        },
    }
}

#[test]
fn ten_thousand_cycles_allocate_nothing() {
    assert!(counter_works(), "the counting allocator is installed");
    for rig_file in [
        "virtual-elbow.toml",
        "upper-limb-pam-3dof.toml",
        "upper-limb-5dof-torque.toml",
        "lift-3dof-pam.toml",
    ] {
        let (mut cycle, link, period_ns) = running_cycle(rig_file, &[]);
        let mut clock = ManualClock::new(1_000_000_000);
        clock.wake_latency_ns = 30_000;
        clock.read_cost_ns = 5_000;
        let shutdown = AtomicBool::new(false);
        cycle.run(&mut clock, &shutdown, 1_000); // warm-up

        let allocations = allocations_during(|| {
            for chunk in 0..10 {
                cycle.run(&mut clock, &shutdown, 1_000);
                // A subscriber drains the ring late: 8000 cycles fill the 4096-sample ring, and
                // a full ring is counted, not grown.
                if chunk == 8 {
                    while link.samples.pop().is_some() {}
                }
                while link.replies.pop().is_some() {}
                // Commands arrive while running, and a stall of the machine of 3.5 periods.
                link.push(chunk as u64, command_mix(chunk)).unwrap();
                if chunk == 5 {
                    clock.advance(7 * period_ns / 2);
                }
            }
        });
        assert_eq!(cycle.cycles(), 11_000, "{rig_file}");
        assert_eq!(allocations, 0, "{rig_file}: the RT cycle allocated");
        assert!(
            cycle.sample_overflows() > 0,
            "the full-ring path was exercised"
        );
        assert_eq!(
            cycle.accounting().missed_deadlines,
            2,
            "the stall of 3.5 periods skips two deadlines"
        );

        // The real clock (clock_gettime, clock_nanosleep) adds nothing: 500 cycles on it.
        let mut monotonic = MonotonicClock;
        let mut live = running_cycle(rig_file, &[]).0;
        live.run(&mut monotonic, &shutdown, 100);
        let allocations = allocations_during(|| {
            live.run(&mut monotonic, &shutdown, 500);
        });
        assert_eq!(
            allocations, 0,
            "{rig_file}: the cycle on CLOCK_MONOTONIC allocated"
        );

        // And the stop behaviour (a 100 ms ramp after SIGTERM) allocates nothing either.
        shutdown.store(true, Ordering::Relaxed);
        let allocations = allocations_during(|| {
            assert!(cycle.run(&mut clock, &shutdown, 1_000), "stop completes");
        });
        assert_eq!(allocations, 0, "{rig_file}: the stop path allocated");
    }
}

#[test]
fn with_the_ipc_side_publishing_alongside_the_cycle_still_allocates_nothing() {
    assert!(counter_works(), "the counting allocator is installed");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let name = format!("name=noalloc-{}", std::process::id());
    let rig = Rig::load(&path, std::slice::from_ref(&name)).expect("shipped rig file loads");
    let (mut cycle, link, _) = running_cycle("virtual-elbow.toml", &[name]);

    // The IPC side as in exod: publishes every sample on iceoryx2 (which allocates per send,
    // on its own thread), serves commands, takes heartbeats.
    let done = Arc::new(AtomicBool::new(false));
    let ipc = {
        let (rig, link, done) = (rig.clone(), Arc::clone(&link), Arc::clone(&done));
        std::thread::spawn(move || {
            let mut server = exo_daemon::ipc_server::IpcServer::new(&rig, link).expect("IPC opens");
            while !done.load(Ordering::Relaxed) {
                server.pump();
                server.serve();
                std::thread::sleep(std::time::Duration::from_micros(250));
            }
            server.pump();
            server.published()
        })
    };
    let mut clock = MonotonicClock;
    let shutdown = AtomicBool::new(false);
    cycle.run(&mut clock, &shutdown, 200);
    let allocations = allocations_during(|| {
        cycle.run(&mut clock, &shutdown, 2_000);
    });
    done.store(true, Ordering::Relaxed);
    let published = ipc.join().expect("IPC thread");
    assert_eq!(
        allocations, 0,
        "the RT cycle allocated while the IPC side published"
    );
    assert_eq!(cycle.sample_overflows(), 0, "the IPC side kept up");
    assert_eq!(published, 2_200, "every sample was published");
}

/// The interaction laws: zero-force on the 5-DOF arm with its simulated wearer, weight
/// support on the ABLE elbow with its relaxed forearm, and impedance-aan on the gait
/// orthosis following its gait (the estimator, the impedance rule and the nominal pressure
/// going out through the bus). 10,000 cycles of each, enabled from the start, allocate
/// nothing and keep the rig enabled. The weight-support laws get a feed-forward of the
/// whole modelled support (`ff_theoretical = 1`): with eq. (8)'s soft PI alone (BC) or no
/// support (transparent) the relaxed forearm falls into the limits, as it should.
#[test]
fn the_interaction_laws_allocate_nothing_in_the_cycle() {
    assert!(counter_works(), "the counting allocator is installed");
    let gait: &[&str] = &[
        "sine:joint=hip,amp_deg=14.5,offset_deg=2.5,freq_hz=0.5",
        "sine:joint=knee,amp_deg=12,offset_deg=18,freq_hz=0.5,phase_deg=-90",
    ];
    for (rig_file, law, trajectories) in [
        (
            "upper-limb-5dof-torque.toml",
            LawKind::ZeroForcePid,
            &[][..],
        ),
        ("upper-limb-5dof-torque.toml", LawKind::FuzzyZeroForce, &[]),
        ("able-elbow.toml", LawKind::WeightSupportFftf, &[]),
        ("able-elbow.toml", LawKind::WeightSupportFfcm, &[]),
        ("gait-2dof-pam.toml", LawKind::ImpedanceAan, gait),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs")
            .join(rig_file);
        let overrides = if law.is_weight_support() {
            vec!["joints[elbow].weight_support.ff_theoretical=1.0".to_string()]
        } else {
            Vec::new()
        };
        let rig = Rig::load(&path, &overrides).expect("shipped rig file loads");
        let mut offline = Offline::new(&rig, law, RunLength::UntilSignal, trajectories).unwrap();
        let mut clock = ManualClock::new(1_000_000_000);
        let shutdown = AtomicBool::new(false);
        offline.cycle.run(&mut clock, &shutdown, 1_000); // warm-up
        let allocations = allocations_during(|| {
            for _ in 0..10 {
                offline.cycle.run(&mut clock, &shutdown, 1_000);
                while offline.link.samples.pop().is_some() {}
            }
        });
        let name = law.name();
        assert_eq!(
            allocations, 0,
            "{rig_file} under {name}: the RT cycle allocated"
        );
        let sample = offline.cycle.last_sample();
        assert_eq!(
            sample.stop_state,
            exo_ipc::StopState::Enabled,
            "{rig_file} under {name}: {:?}",
            sample.stop_cause
        );
        if law == LawKind::ImpedanceAan {
            // The law is running: it publishes a compliance and sets P0.
            let hip = sample.joints()[0];
            assert!(hip.compliance_rad_per_nm > 0.0 && hip.nominal_pressure_pa > 0.0);
        }
    }
}

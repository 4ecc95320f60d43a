//! A control law that faults puts the rig into its protective stop, in exod's own cycle
//! offline (`Offline`, the simulated `upper-limb-pam-3dof`).
//!
//! The fault is a real one, reached from outside: `control.ann_ukf.angle_scale_deg = 1e-200`
//! is admitted by the rig file's reader (`(0, 360]` deg), and the UKF's hidden-weight
//! variances `q_a / angle_scale_deg^2` and `p0_a / angle_scale_deg^2` are then infinite, so
//! the first measurement update is not finite and every axis latches its fault. The bus
//! cannot deliver a non-finite reading (encoder counts are integers, and implausible ones
//! trip `SensorInvalid` before the law runs), trajectories are checked against the limits
//! before they start, and no runtime parameter value in range was found to drive a law
//! non-finite: a rig-file value is the external path there is.
//!
//! The rig follows a sine under `pid`, then switches to the broken `ann-ukf` in mid-motion.

mod common;

use std::path::Path;

use exo_daemon::link::{Outcome, Refusal, Reply};
use exo_daemon::{Command, Offline, RunLength};
use exo_ipc::{StateSample, StopCause, StopState};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const AXES: [&str; 3] = ["shoulder_abduction", "shoulder_flexion", "elbow"];
/// Cycles of `pid` before the switch: the sine is under way (3 s of 20).
const PID_CYCLES: u64 = 3_000;
/// Cycles watched after the fault: the ramp (100) and the arm's fall back to rest.
const AFTER_CYCLES: usize = 2_000;
/// How far a joint may rise above its angle at the trip under `vent` and `ramp`, deg: the
/// muscles only pull (flex) and their pressure only falls, so what is left is the momentum
/// of the 3.9 deg/s sine (at most ~0.4 deg in the 0.1 s the muscles take to let go) and
/// encoder quantisation (measured: 0.08 deg at most).
const RISE_BOUND_DEG: f64 = 0.5;
/// How far a joint may move from its angle at the trip under `hold`, deg: the valves keep
/// pid's last command, so the arm settles at that pressure's equilibrium; the valve's lag
/// still delivers what was commanded and not yet reached (measured: up to 0.9 deg up).
const HOLD_BOUND_DEG: f64 = 1.5;

fn ann_ukf() -> usize {
    LawKind::ALL
        .iter()
        .position(|&k| k == LawKind::AnnUkf)
        .unwrap()
}

fn pid() -> usize {
    LawKind::ALL
        .iter()
        .position(|&k| k == LawKind::Pid)
        .unwrap()
}

/// The 3-DOF rig with a UKF that cannot produce a finite update, and `overrides`.
fn broken_rig(overrides: &[&str]) -> Rig {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    let mut all = vec!["control.ann_ukf.angle_scale_deg=1e-200".to_string()];
    all.extend(overrides.iter().map(|s| s.to_string()));
    Rig::load(&path, &all).expect("the reader admits the value")
}

/// `rig` following the 0.05 Hz sine of 000 on every axis under `pid`, enabled.
fn moving(rig: &Rig) -> Offline {
    let specs: Vec<String> = AXES
        .iter()
        .map(|j| format!("sine:joint={j},amp_deg=12.5,offset_deg=17.5,freq_hz=0.05"))
        .collect();
    let specs: Vec<&str> = specs.iter().map(String::as_str).collect();
    Offline::new(rig, LawKind::Pid, RunLength::UntilSignal, &specs).expect("offline")
}

/// `command` applied in one cycle; its outcome and the cycle's sample.
fn ask(offline: &mut Offline, command: Command) -> (Outcome, StateSample) {
    offline.command(command).expect("queue");
    let sample = common::newest_sample(offline);
    let Reply { outcome, .. } = offline.link.replies.pop().expect("a reply");
    (outcome, sample)
}

/// Runs `pid` for [`PID_CYCLES`], switches to the broken `ann-ukf`: the last sample before,
/// the samples from the switch's cycle on, and the allocations of the fault's cycle.
fn fault_in_mid_motion(offline: &mut Offline) -> (StateSample, Vec<StateSample>, u64) {
    let mut before = common::newest_sample(offline);
    for _ in 1..PID_CYCLES {
        before = common::newest_sample(offline);
    }
    assert_eq!(before.stop_state, StopState::Enabled);
    assert!(
        before.joints().iter().all(|j| j.dq_rad_s.abs() > 0.01),
        "the rig is in motion: {:?}",
        before.joints()
    );
    offline.command(Command::Mode(ann_ukf())).expect("queue");
    let allocations = allocations_during(|| {
        offline.run(1);
    });
    let mut after = Vec::with_capacity(AFTER_CYCLES);
    while let Some(sample) = offline.link.samples.pop() {
        after.push(sample);
    }
    while after.len() < AFTER_CYCLES {
        after.push(common::newest_sample(offline));
    }
    while offline.link.replies.pop().is_some() {}
    (before, after, allocations)
}

#[test]
fn a_faulted_law_ramps_to_zero_and_the_rig_needs_a_reset() {
    assert!(counter_works(), "the counting allocator is installed");
    let rig = broken_rig(&[]);
    let mut offline = moving(&rig);
    let (before, after, allocations) = fault_in_mid_motion(&mut offline);
    assert_eq!(allocations, 0, "the fault's cycle allocated");

    // The cycle that ran ann-ukf's first step latched the law's fault, on the first axis.
    let trip = after[0];
    assert_eq!(trip.mode as usize, ann_ukf());
    let cause = StopCause::LawFault {
        law: ann_ukf() as u8,
        joint: 0,
    };
    assert_eq!(trip.stop_cause, cause);
    assert_eq!(trip.stop_state, StopState::Stopping);
    assert_eq!(cause.name(), "law_fault");
    assert_eq!(cause.law(), Some(ann_ukf()));
    assert_eq!(cause.joint(), Some(0));

    // The faulted law's output was not sent: the ramp starts from the effort pid sent last,
    // in the fault's own cycle, and falls to zero over ramp_ms = 100 (100 cycles).
    let at_trip: Vec<f64> = before.joints().iter().map(|j| j.effort_command).collect();
    assert_eq!(offline.cycle.interlock().effort_at_trip(), &at_trip[..]);
    assert!(
        at_trip.iter().all(|&e| e > 1e4),
        "pressures at the trip {at_trip:?}"
    );
    for (k, sample) in after.iter().enumerate() {
        let scale = (1.0 - k as f64 / 100.0).max(0.0);
        for (j, joint) in sample.joints().iter().enumerate() {
            let expected = at_trip[j] * scale;
            assert!(
                (joint.effort_command - expected).abs() <= 1e-9 * at_trip[j],
                "cycle {k} after the fault, joint {j}: {} Pa, the ramp says {expected} Pa",
                joint.effort_command
            );
        }
        let state = if k < 100 {
            StopState::Stopping
        } else {
            StopState::Stopped
        };
        assert_eq!(sample.stop_state, state, "cycle {k} after the fault");
        assert_eq!(sample.stop_cause, cause);
    }
    assert_eq!(offline.cycle.interlock().stopping_cycles(), 101);

    // No joint is driven up after the fault.
    for (j, name) in AXES.iter().enumerate() {
        let q_trip = trip.joints[j].q_rad.to_degrees();
        let highest = after
            .iter()
            .map(|s| s.joints[j].q_rad.to_degrees())
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            highest <= q_trip + RISE_BOUND_DEG,
            "{name}: up to {highest:.2} deg after a trip at {q_trip:.2} deg"
        );
    }

    // Enabling is refused while the stop is latched, as for every protective stop.
    let (outcome, sample) = ask(&mut offline, Command::Enable);
    assert_eq!(outcome, Outcome::Refused(Refusal::StopLatched(cause)));
    assert_eq!(sample.stop_state, StopState::Stopped);
    assert!(sample.joints().iter().all(|j| j.effort_command == 0.0));

    // The operator's reset releases it (the cause goes with the law's reset on enable).
    let (outcome, sample) = ask(&mut offline, Command::Reset);
    assert_eq!(outcome, Outcome::Done);
    assert_eq!(sample.stop_state, StopState::Disabled);

    // Enabled again, the reset law faults again at its first step (its configuration is
    // still broken): stopped again in that cycle, never driven. The enable leads each
    // sine in from where its joint is, which changes which axis is the first whose update
    // is not finite.
    let (outcome, sample) = ask(&mut offline, Command::Enable);
    assert_eq!(outcome, Outcome::Done);
    assert!(
        matches!(sample.stop_cause, StopCause::LawFault { law, .. } if law as usize == ann_ukf()),
        "{:?}",
        sample.stop_cause
    );
    assert_eq!(sample.stop_state, StopState::Stopping);
    assert!(
        sample.joints().iter().all(|j| j.effort_command == 0.0),
        "the ramp starts from the disabled rig's zero effort: {:?}",
        sample.joints()
    );

    // After a reset, another law runs normally.
    for _ in 0..200 {
        common::newest_sample(&mut offline);
    }
    assert_eq!(ask(&mut offline, Command::Reset).0, Outcome::Done);
    assert_eq!(ask(&mut offline, Command::Mode(pid())).0, Outcome::Done);
    let (outcome, _) = ask(&mut offline, Command::Enable);
    assert_eq!(outcome, Outcome::Done);
    let mut last = common::newest_sample(&mut offline);
    for _ in 0..1_000 {
        last = common::newest_sample(&mut offline);
        assert_eq!(last.stop_state, StopState::Enabled);
    }
    assert!(last.joints().iter().any(|j| j.effort_command > 0.0));
}

#[test]
fn vent_and_hold_apply_from_the_faults_cycle() {
    for behaviour in ["vent", "hold"] {
        let rig = broken_rig(&[&format!("stop.behaviour={behaviour}")]);
        let mut offline = moving(&rig);
        let (before, after, _) = fault_in_mid_motion(&mut offline);
        let trip = after[0];
        assert_eq!(
            trip.stop_cause,
            StopCause::LawFault {
                law: ann_ukf() as u8,
                joint: 0,
            },
            "{behaviour}"
        );
        // Both complete in the fault's own cycle.
        assert_eq!(trip.stop_state, StopState::Stopped, "{behaviour}");
        for sample in &after {
            for (j, joint) in sample.joints().iter().enumerate() {
                let expected = match behaviour {
                    "vent" => 0.0,
                    _ => before.joints[j].effort_command,
                };
                assert_eq!(joint.effort_command, expected, "{behaviour}, joint {j}");
            }
        }
        for (j, name) in AXES.iter().enumerate() {
            let q_trip = trip.joints[j].q_rad.to_degrees();
            let (low, high) = after
                .iter()
                .map(|s| s.joints[j].q_rad.to_degrees())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    (lo.min(q), hi.max(q))
                });
            if behaviour == "hold" {
                assert!(
                    q_trip - low <= HOLD_BOUND_DEG && high - q_trip <= HOLD_BOUND_DEG,
                    "hold, {name}: {low:.2}..{high:.2} deg after a trip at {q_trip:.2} deg"
                );
            } else {
                assert!(
                    high <= q_trip + RISE_BOUND_DEG,
                    "{behaviour}, {name}: up to {high:.2} deg after a trip at {q_trip:.2} deg"
                );
            }
        }
        let (outcome, _) = ask(&mut offline, Command::Enable);
        assert!(
            matches!(
                outcome,
                Outcome::Refused(Refusal::StopLatched(StopCause::LawFault { .. }))
            ),
            "{behaviour}: {outcome:?}"
        );
    }
}

#[test]
fn the_refusal_names_the_law_and_the_joint() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let name = format!("name=lawfault-{}", std::process::id());
    let rig = Rig::load(&path, std::slice::from_ref(&name)).expect("rig");
    let link = std::sync::Arc::new(exo_daemon::RtLink::new());
    let server = exo_daemon::ipc_server::IpcServer::new(&rig, link).expect("IPC opens");
    let cause = StopCause::LawFault {
        law: ann_ukf() as u8,
        joint: 0,
    };
    assert_eq!(
        server.refusal_text(Refusal::StopLatched(cause)),
        "a stop is latched (law_fault: the control law ann-ukf faulted (a non-finite value on \
         joint elbow; its command was not sent), detected by exod); reset it first"
    );
    let unknown_joint = StopCause::LawFault {
        law: pid() as u8,
        joint: u8::MAX,
    };
    assert_eq!(
        server.refusal_text(Refusal::StopLatched(unknown_joint)),
        "a stop is latched (law_fault: the control law pid faulted (a non-finite value; its \
         command was not sent), detected by exod); reset it first"
    );
}

//! A sensor that lies stops the rig, in exod's own cycle offline: an encoder that freezes
//! in mid-motion (`following_error`), on the simulated 5-DOF arm and on the PAM arm of 000,
//! under pid; on the 5-DOF arm, whose drives report their own position, the same encoder
//! under every law (`sensor_invalid`, the drive disagrees); a drive's torque sensor that
//! freezes (`sensor_invalid`), on the 5-DOF arm.

mod common;

use std::path::Path;

use exo_daemon::{Command, Offline, RunLength, plan};
use exo_ipc::{SensorFault, StopCause, StopState};
use exo_rig::{LawKind, Rig};

/// When the encoder freezes, s.
const FREEZE_S: f64 = 5.0;

fn rig(file: &str, overrides: &[String]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs")
        .join(file);
    Rig::load(&path, overrides).expect("shipped rig file loads")
}

/// Runs `rig` under pid following `sine` for 15 s; the time and cause of the first stop.
fn first_stop(rig: &Rig, sine: &str) -> Option<(f64, StopCause)> {
    first_stop_under(rig, LawKind::Pid, &[sine])
}

/// Runs `rig` under `law` (enabled from the start) with `trajectories` for 15 s; the time
/// and cause of the first stop.
fn first_stop_under(rig: &Rig, law: LawKind, trajectories: &[&str]) -> Option<(f64, StopCause)> {
    let mut offline = Offline::new(rig, law, RunLength::UntilSignal, trajectories).unwrap();
    offline.command(Command::Enable).unwrap();
    for k in 0..15_000 {
        let sample = common::newest_sample(&mut offline);
        if sample.stop_state != StopState::Enabled {
            return Some((k as f64 * 1e-3, sample.stop_cause));
        }
    }
    None
}

/// The 5-DOF arm's drive-position check off (90 deg apart allowed), so that the following
/// check is what sees its frozen encoder.
const NO_DRIVE_CHECK: &str = "joints[shoulder1].actuator.max_position_disagreement_deg=90";

#[test]
fn an_encoder_that_freezes_in_mid_motion_stops_the_rig() {
    for (file, joint, sine) in [
        (
            "upper-limb-5dof-torque.toml",
            "shoulder1",
            "sine:joint=shoulder1,amp_deg=10,offset_deg=0,freq_hz=0.2",
        ),
        (
            "upper-limb-pam-3dof.toml",
            "elbow",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
        ),
    ] {
        // Unfrozen, the same run never stops.
        let healthy = rig(file, &[]);
        assert_eq!(first_stop(&healthy, sine), None, "{file}");

        let freeze = format!("sim.joints[{joint}].sensors.angle_freezes_at_s={FREEZE_S}");
        let mut overrides = vec![freeze];
        if file.contains("5dof") {
            overrides.push(NO_DRIVE_CHECK.to_string());
        }
        let frozen = rig(file, &overrides);
        let j = frozen.joint_index(joint).unwrap() as u8;
        let (t_s, cause) = first_stop(&frozen, sine).expect("a stop");
        println!("{file}: {joint} frozen at {FREEZE_S} s, stopped at {t_s:.3} s: {cause:?}");
        assert_eq!(cause, StopCause::FollowingError { joint: j }, "{file}");
        // Stopped once the reference has travelled a third of the joint's following limit
        // since the reading froze (10 deg of 30 on the PAM arm, 3.3 of 10 on the torque
        // arm), within two cycles.
        let travel_deg = frozen.joints[j as usize]
            .max_following_error_rad
            .to_degrees()
            / 3.0;
        let Command::Trajectory { trajectory, .. } =
            plan::trajectory_command(sine, &frozen).unwrap()
        else {
            panic!("a trajectory");
        };
        let (mut path_deg, mut t) = (0.0, FREEZE_S);
        while path_deg <= travel_deg {
            let step = trajectory.sample(t + 1e-3).q_rad - trajectory.sample(t).q_rad;
            path_deg += step.abs().to_degrees();
            t += 1e-3;
        }
        assert!(
            (t_s - t).abs() < 2.5e-3,
            "{file}: stopped at {t_s} s, the path says {t} s"
        );
    }
}

/// The 5-DOF arm's shoulder1 encoder freezes at [`FREEZE_S`] while a person moves the arm
/// (a 20 deg, 0.3 Hz intent from 1 s), under a law that tracks references (pid, holding)
/// and under one that follows the person (fuzzy-zero-force, where no following check
/// runs): its drive's own position moves on, and the rig stops on `sensor_invalid` once
/// they are 2 deg apart. Unfrozen, neither run stops.
#[test]
fn an_encoder_that_freezes_disagrees_with_its_drive_under_every_law() {
    let person = [
        "sim.joints[shoulder1].human.intent_deg=20",
        "sim.joints[shoulder1].human.intent_hz=0.3",
        "sim.joints[shoulder1].human.intent_start_s=1",
        // pid holds the arm stiffly: a firmer grip so that it still moves it (2-3 deg).
        "sim.joints[shoulder1].human.intent_stiffness_nm_per_rad=150",
    ]
    .map(String::from);
    let freeze = format!("sim.joints[shoulder1].sensors.angle_freezes_at_s={FREEZE_S}");
    for law in [LawKind::Pid, LawKind::FuzzyZeroForce] {
        let healthy = rig("upper-limb-5dof-torque.toml", &person);
        assert_eq!(first_stop_under(&healthy, law, &[]), None, "{}", law.name());
        let mut overrides = person.to_vec();
        overrides.push(freeze.clone());
        let frozen = rig("upper-limb-5dof-torque.toml", &overrides);
        let (t_s, cause) = first_stop_under(&frozen, law, &[]).expect("a stop");
        println!(
            "{}: frozen at {FREEZE_S} s, stopped at {t_s:.3} s: {cause:?}",
            law.name()
        );
        // The person's intent moves the arm at up to 38 deg/s: 2 deg take 50 ms or more.
        let sensor = SensorFault::EncoderVsDrive;
        assert_sensor_invalid_within(law, (t_s, cause), sensor, FREEZE_S + 0.05, FREEZE_S + 2.0);
    }
}

/// Asserts that the run under `law` stopped on shoulder1's `sensor_invalid` for `sensor`,
/// between `after_s` and `before_s`.
fn assert_sensor_invalid_within(
    law: LawKind,
    (t_s, cause): (f64, StopCause),
    sensor: SensorFault,
    after_s: f64,
    before_s: f64,
) {
    let name = law.name();
    assert_eq!(
        cause,
        StopCause::SensorInvalid { joint: 0, sensor },
        "{name}"
    );
    assert!(t_s > after_s && t_s < before_s, "{name}: at {t_s} s");
}

/// Runs the 5-DOF arm under `law` for 15 s with shoulder1's torque sensor frozen at
/// [`FREEZE_S`]: the stop (time, cause) and how far shoulder1 moved from its angle at the
/// freeze until then, deg.
fn frozen_torque_run(law: LawKind, trajectories: &[&str]) -> (Option<(f64, StopCause)>, f64) {
    let freeze = format!("sim.joints[shoulder1].sensors.torque_freezes_at_s={FREEZE_S}");
    let rig = rig("upper-limb-5dof-torque.toml", &[freeze]);
    let mut offline = Offline::new(&rig, law, RunLength::UntilSignal, trajectories).unwrap();
    offline.command(Command::Enable).unwrap();
    let (mut at_freeze, mut moved): (Option<f64>, f64) = (None, 0.0);
    for k in 0..15_000 {
        let t_s = k as f64 * 1e-3;
        let sample = common::newest_sample(&mut offline);
        let q_deg = sample.joints[0].q_rad.to_degrees();
        if t_s >= FREEZE_S {
            let from = *at_freeze.get_or_insert(q_deg);
            moved = moved.max((q_deg - from).abs());
        }
        if sample.stop_state != StopState::Enabled && k > 0 {
            return (Some((t_s, sample.stop_cause)), moved);
        }
    }
    (None, moved)
}

/// The drive's torque sensor freezes: under fuzzy-zero-force, whose loop closes on it, the
/// command moves at once and the rig stops 20 cycles after the freeze, the arm still where
/// it was; under pid, which does not read it, once its command has spanned 2 N m (5 % of
/// the 40 N m drive) with the sine.
#[test]
fn a_torque_sensor_that_freezes_stops_the_rig() {
    let sine = "sine:joint=shoulder1,amp_deg=10,offset_deg=0,freq_hz=0.2";
    for (law, trajectories, within_s) in [
        (LawKind::FuzzyZeroForce, vec![], 0.025),
        (LawKind::Pid, vec![sine], 1.0),
    ] {
        let (stop, moved_deg) = frozen_torque_run(law, &trajectories);
        println!(
            "{}: {stop:?}, shoulder1 moved {moved_deg:.2} deg",
            law.name()
        );
        let (t_s, cause) = stop.expect("a stop");
        let sensor = SensorFault::TorqueFrozen;
        assert_sensor_invalid_within(law, (t_s, cause), sensor, FREEZE_S, FREEZE_S + within_s);
        if law == LawKind::FuzzyZeroForce {
            assert!(moved_deg < 0.1, "{moved_deg}");
        }
    }
}

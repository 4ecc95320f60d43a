//! A sensor that lies stops the rig (`following_error`), in exod's own cycle offline: an
//! encoder that freezes in mid-motion, on the simulated 5-DOF arm and on the PAM arm of
//! 000, under pid.

mod common;

use std::path::Path;

use exo_daemon::{Command, Offline, RunLength, plan};
use exo_ipc::{StopCause, StopState};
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
    let mut offline = Offline::new(rig, LawKind::Pid, RunLength::UntilSignal, &[sine]).unwrap();
    for k in 0..15_000 {
        let sample = common::newest_sample(&mut offline);
        if sample.stop_state != StopState::Enabled {
            return Some((k as f64 * 1e-3, sample.stop_cause));
        }
    }
    None
}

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
        let frozen = rig(file, &[freeze]);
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

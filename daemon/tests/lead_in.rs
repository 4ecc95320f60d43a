//! A reference never jumps (`exo_control::LeadIn`), in exod's own cycle offline on the
//! simulated 5-DOF arm (`upper-limb-5dof-torque`, pid): an enable holds the arm where it
//! sank while disabled, and a trajectory that starts 54 deg away is led in to, not jumped
//! to.

mod common;

use std::path::Path;

use exo_daemon::link::Outcome;
use exo_daemon::{Command, Offline, RunLength, plan};
use exo_ipc::{StateSample, StopState};
use exo_rig::{LawKind, Rig};

const SINE: &str = "sine:joint=shoulder1,amp_deg=10,offset_deg=40,freq_hz=0.2";

fn rig() -> Rig {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-5dof-torque.toml");
    Rig::load(&path, &[]).expect("shipped rig file loads")
}

/// `command` applied in one cycle: its outcome and the cycle's sample.
fn ask(offline: &mut Offline, command: Command) -> (Outcome, StateSample) {
    offline.command(command).expect("queue");
    let sample = common::newest_sample(offline);
    let reply = offline.link.replies.pop().expect("a reply");
    (reply.outcome, sample)
}

#[test]
fn an_enable_holds_the_arm_where_it_is_and_a_trajectory_leads_in() {
    let rig = rig();
    let lead_in_deg_s = rig.joints[0].lead_in_rad_s.to_degrees();
    assert_eq!(lead_in_deg_s, 20.0, "the default");
    let mut offline = Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &[]).unwrap();

    // Disabled for 2 s: the limp arm sinks away from the start's hold at 0 deg.
    let mut sample = common::newest_sample(&mut offline);
    for _ in 0..2_000 {
        sample = common::newest_sample(&mut offline);
    }
    let sunk_deg = sample.joints[0].q_rad.to_degrees();
    assert!(sunk_deg < -10.0, "shoulder1 at {sunk_deg:.2} deg");

    // Enabled: every joint's reference is where the joint is, and the arm stays there.
    let (outcome, at_enable) = ask(&mut offline, Command::Enable);
    assert_eq!(outcome, Outcome::Done);
    for (j, joint) in at_enable.joints().iter().enumerate() {
        assert_eq!(joint.reference_rad, joint.q_rad, "joint {j}");
    }
    let mut held = at_enable;
    for _ in 0..1_000 {
        held = common::enabled_cycle(&mut offline, "holding", 0.0);
    }
    for (j, (now, then)) in held.joints().iter().zip(at_enable.joints()).enumerate() {
        let moved = (now.q_rad - then.q_rad).to_degrees().abs();
        assert!(moved < 0.2, "joint {j} moved {moved:.3} deg");
    }

    // A sine whose start is 54 deg above the arm: its reference starts where the last one
    // was and closes the gap at up to 20 deg/s, on top of the sine's own 12.6 deg/s.
    let Command::Trajectory { trajectory, .. } = plan::trajectory_command(SINE, &rig).unwrap()
    else {
        panic!("a trajectory command");
    };
    let gap_deg =
        trajectory.sample(0.0).q_rad.to_degrees() - held.joints[0].reference_rad.to_degrees();
    assert!(gap_deg > 50.0, "{gap_deg}");
    let (outcome, first) = ask(&mut offline, plan::trajectory_command(SINE, &rig).unwrap());
    assert_eq!(outcome, Outcome::Done);
    assert!((first.joints[0].reference_rad - held.joints[0].reference_rad).abs() < 1e-12);

    let lead_in_s = 1.875 * gap_deg / lead_in_deg_s;
    let mut previous = first;
    let (mut fastest_reference, mut fastest_joint, mut worst_error): (f64, f64, f64) =
        (0.0, 0.0, 0.0);
    for k in 1..8_000 {
        let t_s = k as f64 * 1e-3;
        let sample = common::enabled_cycle(&mut offline, "leading in", t_s);
        let joint = sample.joints[0];
        let step = joint.reference_rad - previous.joints[0].reference_rad;
        fastest_reference = fastest_reference.max(step.abs().to_degrees() / 1e-3);
        fastest_joint = fastest_joint.max(joint.dq_rad_s.abs().to_degrees());
        worst_error = worst_error.max(joint.error_rad.abs().to_degrees());
        if t_s > lead_in_s + 0.01 {
            // The lead-in is over: the reference is the sine on its own clock.
            let sine = trajectory.sample(t_s).q_rad;
            assert!(
                (joint.reference_rad - sine).abs() < 1e-9,
                "at {t_s:.3} s the reference is {:.4} deg, the sine {:.4} deg",
                joint.reference_rad.to_degrees(),
                sine.to_degrees()
            );
        }
        previous = sample;
    }
    println!(
        "gap {gap_deg:.2} deg closed in {lead_in_s:.2} s; reference up to {fastest_reference:.2} \
         deg/s, joint up to {fastest_joint:.2} deg/s, error up to {worst_error:.3} deg"
    );
    assert!(
        fastest_reference <= lead_in_deg_s + 12.57,
        "{fastest_reference}"
    );
    assert!(fastest_joint < 40.0, "{fastest_joint}");
    assert!(worst_error < 1.5, "{worst_error}");
    assert_eq!(previous.stop_state, StopState::Enabled);
}

#[test]
fn an_enable_and_a_trajectory_in_one_cycle_lead_in_from_where_the_arm_is() {
    let rig = rig();
    let mut offline = Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &[]).unwrap();
    for _ in 0..2_000 {
        common::newest_sample(&mut offline);
    }
    // Either order: the trajectory given just after the enable starts at the arm, not at
    // the stale hold of the start (0 deg, 14 deg away).
    offline.command(Command::Enable).unwrap();
    offline
        .command(plan::trajectory_command(SINE, &rig).unwrap())
        .unwrap();
    let sample = common::newest_sample(&mut offline);
    assert_eq!(sample.stop_state, StopState::Enabled);
    let shoulder = sample.joints[0];
    assert!(shoulder.q_rad.to_degrees() < -10.0);
    assert!((shoulder.reference_rad - shoulder.q_rad).abs() < 1e-12);
}

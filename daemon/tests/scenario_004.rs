//! The comparison of 004_1d319cf167602594.txt sec. 4 on the simulated lift rig
//! (`config/rigs/lift-3dof-pam.toml`: ankle, knee and hip in one chain, antagonistic PAM
//! pairs behind lagging valves with braid hysteresis, 1.3 N m of Coulomb friction per joint,
//! a 1 kg load at the end of the spine link that no law's model contains), run through
//! exod's own cycle offline.
//!
//! The task is 004's two stages (sec. 4), the same for every law:
//!
//! 1. Regulation: from standing, the hip is brought to 70 deg of flexion over 4 s (a
//!    half-cosine) and held there until 20 s; the ankle and knee hold 0. The adaptive law
//!    estimates the load here.
//! 2. Tracking: two lifts of 8 s each, the hip from 70 deg up to standing and back down
//!    (`35 + 35 cos(2 pi t / 8 s)` deg), the legs held at 0 as in 004's experiment ("the legs
//!    of the robot were kept fixed", sec. 5). The indices are over this stage only.
//!
//! 70 deg rather than 004's 80 deg (sec. 5): with the PID's P and D parts as its gains, the
//! plain PD sags ~15 deg under the 30 N m of the spine and the load, which at 80 deg takes
//! the hip past its 90 deg limit and the interlock stops the rig (measured).
//!
//! Measured (hip, tracking stage, rad and s; see the test's output for all joints):
//!
//! | law                 | IAE   | ITAE  | ISE     | hold RMS, deg |
//! |---------------------|-------|-------|---------|---------------|
//! | pd                  | 2.052 | 15.19 | 0.3805  | 12.9          |
//! | pd-gravity          | 0.671 | 4.87  | 0.0334  | 2.15          |
//! | pd-robust           | 0.484 | 4.57  | 0.0230  | 0.04          |
//! | pd-adaptive-gravity | 0.668 | 5.63  | 0.0339  | 0.21          |
//!
//! 004's Table 1 orders adaptive < robust < gravity < PD. Here robust < gravity < PD holds,
//! and adaptive < PD, but the adaptive law only ties with pd-gravity and loses to pd-robust:
//! in the lifts the error is a lag of +-3-4 deg that changes sign with the direction of
//! motion, the braid's hysteresis and the joints' friction (~5-8 N m at the hip against a
//! kp of 117 N m/rad), which the robust compensator cancels below its 3 rad/s and the
//! gravity laws do not see. The load's 4.6 N m (2.3 deg of sag under pd-gravity) is the
//! smaller part, and the estimate, which keeps adapting, takes up part of the friction
//! (1.0 kg after the hold, 1.2-1.65 kg in the lifts). With `[sim.pam.hysteresis]` off the
//! adaptive law is the best (hip IAE 0.223 against robust 0.364, gravity 0.350, pd 1.895).

use std::path::Path;

use exo_control::{ReferenceTable, TrackingMetrics};
use exo_daemon::link::{Outcome, Refusal};
use exo_daemon::{Command, Offline, RunLength};
use exo_ipc::{StopCause, StopState};
use exo_rig::{LawKind, MAX_JOINTS, Rig};

const JOINTS: [&str; 3] = ["ankle", "knee", "hip"];
const HIP: usize = 2;
/// The rig's period, s.
const DT_S: f64 = 0.005;
/// The regulation's pose, deg.
const POSE_DEG: [f64; 3] = [0.0, 0.0, 70.0];
/// Time to reach the pose, s.
const MOVE_S: f64 = 4.0;
/// End of the regulation stage, s.
const REGULATION_S: f64 = 20.0;
/// One lift, s.
const LIFT_S: f64 = 8.0;
/// The tracking stage: two lifts, s.
const TRACKING_S: f64 = 2.0 * LIFT_S;

fn lift_rig() -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml");
    Rig::load(&path, &[]).expect("lift-3dof-pam.toml")
}

fn index_of(law: LawKind) -> usize {
    LawKind::ALL.iter().position(|&l| l == law).unwrap()
}

/// The reference of the two stages at `t_s`, deg.
fn reference_deg(t_s: f64) -> [f64; 3] {
    use std::f64::consts::PI;
    let weight = if t_s < REGULATION_S {
        0.5 - 0.5 * (PI * (t_s / MOVE_S).min(1.0)).cos()
    } else {
        0.5 + 0.5 * (2.0 * PI * (t_s - REGULATION_S) / LIFT_S).cos()
    };
    POSE_DEG.map(|q| q * weight)
}

/// The task as a reference table, one row per period and a second beyond the end.
fn task_table() -> ReferenceTable {
    let rows = ((REGULATION_S + TRACKING_S + 1.0) / DT_S) as usize;
    let t_s: Vec<f64> = (0..rows).map(|k| k as f64 * DT_S).collect();
    let q_rad = t_s
        .iter()
        .map(|&t| {
            let mut row = [0.0; MAX_JOINTS];
            for (slot, q) in row.iter_mut().zip(reference_deg(t)) {
                *slot = q.to_radians();
            }
            row
        })
        .collect();
    let mut driven = [false; MAX_JOINTS];
    driven[..3].fill(true);
    ReferenceTable::new(t_s, q_rad, driven).expect("table")
}

/// What one run of the task gave.
struct Run {
    /// Per cycle and joint: reference, measured angle (rad), effort (Pa).
    samples: Vec<[(f64, f64, f64); 3]>,
    /// `payload_estimate_kg` at the end of each stage (adaptive law only).
    estimates: Vec<f64>,
    /// The stop the run ended in, if it did not finish enabled.
    stopped: Option<StopCause>,
}

impl Run {
    /// The metrics of joint `j` over `[from_s, to_s)`, `t` from `from_s`.
    fn metrics(&self, j: usize, from_s: f64, to_s: f64) -> TrackingMetrics {
        let (a, b) = ((from_s / DT_S) as usize, (to_s / DT_S) as usize);
        let mut m = TrackingMetrics::default();
        for (i, s) in self.samples[a..b.min(self.samples.len())]
            .iter()
            .enumerate()
        {
            m.push(i as f64 * DT_S, s[j].0, s[j].1, DT_S);
        }
        m
    }

    fn tracking(&self, j: usize) -> TrackingMetrics {
        self.metrics(j, REGULATION_S, REGULATION_S + TRACKING_S)
    }

    /// RMS error of the hold (the second half of the regulation), deg.
    fn hold_rms_deg(&self, j: usize) -> f64 {
        self.metrics(j, REGULATION_S / 2.0, REGULATION_S)
            .rmse()
            .to_degrees()
    }
}

/// Runs the task under `law`, switching to `switch.1` at cycle `switch.0` if given.
fn run(rig: &Rig, law: LawKind, switch: Option<(u64, LawKind)>) -> Run {
    let cycles = ((REGULATION_S + TRACKING_S) / DT_S).round() as u64;
    let mut offline =
        Offline::new(rig, law, RunLength::Cycles(cycles + 200), &[]).expect("offline");
    offline
        .command(Command::Table(Box::new(task_table())))
        .expect("table");
    offline.command(Command::Enable).expect("enable");
    let regulation_end = (REGULATION_S / DT_S).round() as u64;
    let mut samples = Vec::with_capacity(cycles as usize);
    let mut estimates = Vec::new();
    for k in 0..cycles {
        if let Some((at, to)) = switch
            && at == k
        {
            offline.command(Command::Mode(index_of(to))).expect("mode");
        }
        if law == LawKind::PdAdaptiveGravity && (k == regulation_end || k == cycles - 1) {
            let get = Command::ParamGet {
                law: index_of(law),
                joint: HIP,
                param: 4,
            };
            offline.command(get).expect("param get");
        }
        offline.run(1);
        while let Some(reply) = offline.link.replies.pop() {
            if let Outcome::Value(kg) = reply.outcome {
                estimates.push(kg);
            }
        }
        let s = offline.cycle.last_sample();
        samples.push(core::array::from_fn(|j| {
            let joint = &s.joints[j];
            (joint.reference_rad, joint.q_rad, joint.effort_command)
        }));
    }
    let interlock = offline.cycle.interlock();
    Run {
        samples,
        estimates,
        stopped: (interlock.state() != StopState::Enabled).then(|| interlock.cause()),
    }
}

/// The four laws of 004, in the order of its Table 1's columns.
const PD_LAWS: [LawKind; 4] = [
    LawKind::Pd,
    LawKind::PdGravity,
    LawKind::PdRobust,
    LawKind::PdAdaptiveGravity,
];

/// `run_law(law)` for each of [`PD_LAWS`], on their own threads, in that order.
fn each_in_parallel(run_law: impl Fn(LawKind) -> Run + Sync) -> Vec<Run> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = PD_LAWS
            .map(|law| {
                let run_law = &run_law;
                scope.spawn(move || run_law(law))
            })
            .into_iter()
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("run"))
            .collect()
    })
}

#[test]
fn two_stage_lifting_task_orders_the_laws_and_estimates_the_load() {
    let rig = lift_rig();
    let laws = PD_LAWS;
    let runs = each_in_parallel(|law| run(&rig, law, None));
    for (law, r) in laws.iter().zip(&runs) {
        assert_eq!(r.stopped, None, "{} stopped the rig", law.name());
        for (j, joint) in JOINTS.iter().enumerate() {
            let m = r.tracking(j);
            println!(
                "{:<20} {joint:<5}: IAE {:.4} ITAE {:.3} ISE {:.5} (max {:.2} deg); hold RMS {:.2} deg",
                law.name(),
                m.iae(),
                m.itae(),
                m.ise(),
                m.max_abs().to_degrees(),
                r.hold_rms_deg(j)
            );
        }
    }
    let iae = |law: LawKind| runs[index(&laws, law)].tracking(HIP).iae();
    let (pd, gravity, robust, adaptive) = (
        iae(LawKind::Pd),
        iae(LawKind::PdGravity),
        iae(LawKind::PdRobust),
        iae(LawKind::PdAdaptiveGravity),
    );
    assert!(robust < gravity, "robust {robust} vs gravity {gravity}");
    assert!(gravity < pd, "gravity {gravity} vs pd {pd}");
    for (name, value) in [
        ("gravity", gravity),
        ("robust", robust),
        ("adaptive", adaptive),
    ] {
        assert!(value < 0.5 * pd, "{name} {value} vs pd {pd}");
    }
    // The load itself: the adaptive law holds the pose where pd-gravity sags under it.
    let hold = |law: LawKind| runs[index(&laws, law)].hold_rms_deg(HIP);
    assert!(
        hold(LawKind::PdAdaptiveGravity) < 0.25 * hold(LawKind::PdGravity),
        "hold RMS adaptive {} deg, gravity {} deg",
        hold(LawKind::PdAdaptiveGravity),
        hold(LawKind::PdGravity)
    );

    let estimates = &runs[index(&laws, LawKind::PdAdaptiveGravity)].estimates;
    println!(
        "payload estimate after the regulation, after the lifts: {estimates:?} kg (truth 1 kg)"
    );
    let [after_regulation, _after_tracking] = estimates[..] else {
        panic!("two estimates, got {estimates:?}")
    };
    assert!(
        (after_regulation - 1.0).abs() <= 0.1,
        "estimate {after_regulation} kg"
    );
}

fn index(laws: &[LawKind], law: LawKind) -> usize {
    laws.iter().position(|&l| l == law).unwrap()
}

#[test]
fn switching_from_pid_into_each_pd_law_in_mid_lift_is_bumpless() {
    // pid for the hold and into the first lift, then a switch at 22 s, the hip at ~40 deg and
    // moving at ~25 deg/s. 2 kPa is 0.033 V of a VPPM-6L; the lift itself moves the hip's dP
    // by up to ~0.5 kPa per cycle there (measured: 0-5 Pa at the switch, up to 1.6 kPa per
    // cycle in the half second after it, pd-robust's hip).
    const BOUND_PA: f64 = 2e3;
    let rig = lift_rig();
    let at = ((REGULATION_S + 2.0) / DT_S) as u64;
    let laws = PD_LAWS;
    let runs = each_in_parallel(|law| run(&rig, LawKind::Pid, Some((at, law))));
    for (law, r) in laws.iter().zip(&runs) {
        assert_eq!(r.stopped, None, "{} stopped the rig", law.name());
        let k = at as usize;
        for (j, joint) in JOINTS.iter().enumerate() {
            let change = |range: std::ops::Range<usize>| {
                range
                    .map(|i| (r.samples[i + 1][j].2 - r.samples[i][j].2).abs())
                    .fold(0.0, f64::max)
            };
            // The switch, and the half second after it while the offset decays.
            let (jump, after, usual) =
                (change(k - 1..k), change(k..k + 100), change(k - 200..k - 1));
            println!(
                "pid -> {}, {joint}: dP moved {jump:.0} Pa at the switch, at most {after:.0} Pa per \
                 cycle in the 0.5 s after it (before it: {usual:.0} Pa)",
                law.name()
            );
            assert!(
                jump.max(after) < BOUND_PA,
                "{joint}: {jump} Pa, {after} Pa into {}",
                law.name()
            );
        }
    }
}

#[test]
fn pd_laws_are_refused_on_a_rig_without_a_model() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    let rig = Rig::load(&path, &[]).expect("upper-limb-pam-3dof.toml");
    assert!(rig.model.is_none());

    // Asked for at start (`exod --law pd-gravity`): refused before anything runs.
    let err = Offline::new(&rig, LawKind::PdGravity, RunLength::Cycles(100), &[])
        .err()
        .expect("refused");
    assert!(
        err.to_string().contains("needs the rig's declared model"),
        "{err}"
    );
    let mut offline =
        Offline::new(&rig, LawKind::Pid, RunLength::Cycles(100), &[]).expect("offline");

    // Asked for later (`exoctl mode pd-robust`): refused, the mode unchanged.
    offline.run(1);
    for law in [LawKind::Pd, LawKind::PdRobust, LawKind::PdAdaptiveGravity] {
        offline.command(Command::Mode(index_of(law))).expect("mode");
        let get = Command::ParamGet {
            law: index_of(law),
            joint: 0,
            param: 0,
        };
        offline.command(get).expect("param get");
        offline.run(1);
        for _ in 0..2 {
            let reply = offline.link.replies.pop().expect("a reply");
            assert_eq!(
                reply.outcome,
                Outcome::Refused(Refusal::LawUnavailable(law))
            );
        }
        assert_eq!(offline.cycle.law(), LawKind::Pid);
        assert_eq!(
            offline.cycle.last_sample().mode,
            index_of(LawKind::Pid) as u8
        );
    }
    // The laws that need no model still switch.
    offline
        .command(Command::Mode(index_of(LawKind::AnnUkf)))
        .expect("mode");
    offline.run(1);
    assert_eq!(
        offline.link.replies.pop().map(|r| r.outcome),
        Some(Outcome::Done)
    );
    assert_eq!(offline.cycle.law(), LawKind::AnnUkf);
}

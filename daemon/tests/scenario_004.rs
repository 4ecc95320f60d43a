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
//! | law                 | IAE   | ITAE  | ISE    | hold RMS, deg | IAE, rigid body |
//! |---------------------|-------|-------|--------|---------------|-----------------|
//! | pd                  | 2.052 | 15.19 | 0.3805 | 12.9          | 1.892           |
//! | pd-gravity          | 0.671 | 4.87  | 0.0334 | 2.15          | 0.350           |
//! | pd-robust           | 0.483 | 4.56  | 0.0229 | 0.04          | (runs away)     |
//! | pd-adaptive-gravity | 0.668 | 5.63  | 0.0339 | 0.21          | 0.222           |
//!
//! The adaptive law's estimate after the regulation: 0.996 kg (0.875 kg on the rigid body).
//! The pairs' nominal pressure is the rig file's 0.3 MPa as the valves' 16-bit DAC sets it:
//! 16383 of 32767 counts over 0.6 MPa, 0.299991 MPa.
//!
//! 004's Table 1 orders adaptive < robust < gravity < PD. Its simulation is the rigid-body
//! model of eq. (6), without the muscles' braid hysteresis: on that plant (the last column,
//! `[sim.pam.hysteresis]` off) the load is the error the laws differ in, and the adaptive
//! law, the only one that learns it, is the best by a third (pd-robust, at exactly 0.3 MPa,
//! was within 4 % of pd-gravity, see below). With the hysteresis on, the error in the lifts is a lag of
//! +-3-4 deg that changes sign with the direction of motion, the braid's friction
//! (~5-8 N m at the hip against a kp of 117 N m/rad), which the robust compensator cancels
//! below its 3 rad/s and the gravity laws cannot see; the robust law is then the best and
//! the adaptive law ties with pd-gravity in IAE (it still holds the pose ten times closer).
//! This is 004's own experimental finding (sec. 5.3: the robust compensator "overcomes the
//! effects of non-linearities such as friction or hysteresis"; Table 2: gravity and robust
//! best). The tests assert, on each plant, the order that plant allows, and
//! `the_orderings_survive_the_plant_at_minus_and_plus_30_percent` repeats the
//! hysteresis-on comparison with the braid's hysteresis, the valves' time constant, the link
//! masses and the load each at -30 % and +30 %.
//!
//! Not swept on the rigid body: without the braid's damping, pd-robust's loop has little
//! margin on the ankle-hip mode (~5 Hz) as the spine comes upright: with a 0.7 kg load, or
//! with its filter at 2 or 4 rad/s instead of 3, it oscillates into the hip's velocity limit
//! (measured), and the plain PD does with links 30 % lighter. It does at the DAC's P0 too:
//! it completed the task (IAE 0.364) only with the plant's P0 at exactly 0.3 MPa, and ran
//! away with it 10 Pa off, and at six of the seven DAC counts 16380-16386 (measured; it
//! reaches a velocity limit raised to 240 deg/s as well). On the rigid body its run is
//! printed, and the order asserted is of the three other laws.

mod common;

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

/// The lift rig with `--set` style `overrides`.
fn lift_rig(overrides: &[String]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml");
    Rig::load(&path, overrides).expect("lift-3dof-pam.toml")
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

/// What one comparison of [`PD_LAWS`] gave at the hip.
struct Comparison {
    /// IAE over the tracking stage, rad s.
    pd: f64,
    gravity: f64,
    robust: f64,
    adaptive: f64,
    /// RMS error of the hold, deg.
    hold_gravity_deg: f64,
    hold_adaptive_deg: f64,
    /// The adaptive law's estimate at the end of the regulation, kg.
    estimate_kg: f64,
}

impl Comparison {
    /// The load itself: the adaptive law holds the pose where `pd-gravity` sags under it,
    /// and its estimate is within `tolerance` (a fraction) of the truth.
    fn assert_load_learnt(&self, case: &str, true_payload_kg: f64, tolerance: f64) {
        assert!(
            self.hold_adaptive_deg < 0.25 * self.hold_gravity_deg,
            "{case}: hold RMS adaptive {} deg, gravity {} deg",
            self.hold_adaptive_deg,
            self.hold_gravity_deg
        );
        assert!(
            (self.estimate_kg - true_payload_kg).abs() <= tolerance * true_payload_kg,
            "{case}: estimate {} kg, truth {true_payload_kg} kg",
            self.estimate_kg
        );
    }

    /// 004 Table 1's order, as far as the plant allows it: with braid hysteresis, the robust
    /// compensator that sees it beats the gravity laws that do not; without it (004's
    /// simulated plant), the adaptive law, the only one that learns the load, beats the
    /// other gravity law (pd-robust has no margin there, see the module's note).
    fn assert_order(&self, case: &str, hysteresis: bool) {
        assert!(
            self.gravity < self.pd,
            "{case}: gravity {} vs pd {}",
            self.gravity,
            self.pd
        );
        if hysteresis {
            assert!(
                self.robust < self.gravity,
                "{case}: robust {} vs gravity {}",
                self.robust,
                self.gravity
            );
        } else {
            assert!(
                self.adaptive < self.gravity,
                "{case}: adaptive {} vs gravity {}",
                self.adaptive,
                self.gravity
            );
        }
    }
}

/// Runs the task under each of [`PD_LAWS`] on `rig`, prints every joint's indices, and checks
/// what holds on every plant: no law stops the rig and each compensator at least halves the
/// plain PD's hip IAE; on the rigid body (`robust_has_margin` false) pd-robust's run is
/// printed, not checked.
fn compare(case: &str, rig: &Rig, robust_has_margin: bool) -> Comparison {
    let runs = each_in_parallel(|law| run(rig, law, None));
    let checked = |law: LawKind| robust_has_margin || law != LawKind::PdRobust;
    for (law, r) in PD_LAWS.iter().zip(&runs) {
        if checked(*law) {
            assert_eq!(r.stopped, None, "{case}: {} stopped the rig", law.name());
        } else if let Some(cause) = r.stopped {
            println!("{case}: {} stopped the rig: {}", law.name(), cause.name());
        }
        for (j, joint) in JOINTS.iter().enumerate() {
            let m = r.tracking(j);
            println!(
                "{case}: {:<20} {joint:<5}: IAE {:.4} ITAE {:.3} ISE {:.5} (max {:.2} deg); hold RMS {:.2} deg",
                law.name(),
                m.iae(),
                m.itae(),
                m.ise(),
                m.max_abs().to_degrees(),
                r.hold_rms_deg(j)
            );
        }
    }
    let of = |law: LawKind| &runs[index(&PD_LAWS, law)];
    let estimates = &of(LawKind::PdAdaptiveGravity).estimates;
    println!("{case}: payload estimate after the regulation, after the lifts: {estimates:?} kg");
    let [estimate_kg, _after_tracking] = estimates[..] else {
        panic!("two estimates, got {estimates:?}")
    };
    let c = Comparison {
        pd: of(LawKind::Pd).tracking(HIP).iae(),
        gravity: of(LawKind::PdGravity).tracking(HIP).iae(),
        robust: of(LawKind::PdRobust).tracking(HIP).iae(),
        adaptive: of(LawKind::PdAdaptiveGravity).tracking(HIP).iae(),
        hold_gravity_deg: of(LawKind::PdGravity).hold_rms_deg(HIP),
        hold_adaptive_deg: of(LawKind::PdAdaptiveGravity).hold_rms_deg(HIP),
        estimate_kg,
    };
    for (law, value) in [
        (LawKind::PdGravity, c.gravity),
        (LawKind::PdRobust, c.robust),
        (LawKind::PdAdaptiveGravity, c.adaptive),
    ] {
        if checked(law) {
            let name = law.name();
            assert!(value < 0.5 * c.pd, "{case}: {name} {value} vs pd {}", c.pd);
        }
    }
    c
}

/// The payload the rig's simulator carries at the hip, kg.
fn payload_kg(rig: &Rig) -> f64 {
    let sim = rig.sim.as_ref().expect("simulated");
    sim.joints[HIP].payload.as_ref().expect("a payload").mass_kg
}

const RIGID_BODY: &str = "sim.pam.hysteresis.enabled=false";

#[test]
fn two_stage_lifting_task_on_the_plant_with_braid_hysteresis() {
    let rig = lift_rig(&[]);
    let c = compare("hysteresis on", &rig, true);
    c.assert_order("hysteresis on", true);
    c.assert_load_learnt("hysteresis on", payload_kg(&rig), 0.1);
}

#[test]
fn two_stage_lifting_task_on_the_rigid_body_plant_of_004_table_1() {
    // 004's simulation (sec. 4, Table 1) is its Euler-Lagrange model, eq. (6): no braid
    // hysteresis. The load is then the error the laws differ in.
    let rig = lift_rig(&[RIGID_BODY.to_string()]);
    let c = compare("hysteresis off", &rig, false);
    c.assert_order("hysteresis off", false);
    // The rigid body's joints stick where the Coulomb friction holds them: the estimate
    // after the regulation moves between 0.876 and 0.909 kg with P0 100 Pa either way of
    // 0.3 MPa (measured), closer to the 10 % bound than the braid's damped plant.
    c.assert_load_learnt("hysteresis off", payload_kg(&rig), 0.15);
    assert!(
        c.adaptive < 0.8 * c.gravity,
        "a clear margin: {}",
        c.adaptive
    );
}

#[test]
fn the_orderings_survive_the_plant_at_minus_and_plus_30_percent() {
    let nominal = lift_rig(&[]);
    let cases: Vec<(String, Vec<String>)> = [0.7, 1.3]
        .into_iter()
        .flat_map(|k| common::plant_perturbations(&nominal, k))
        .collect();
    for (case, overrides) in &cases {
        let rig = lift_rig(overrides);
        let c = compare(case, &rig, true);
        c.assert_order(case, true);
        // With the links off their declared masses, the one-parameter estimate takes up
        // their error too (and stops at 0 kg for lighter links): it is no longer the load.
        let links_declared = !case.starts_with("link masses");
        if links_declared {
            c.assert_load_learnt(case, payload_kg(&rig), 0.1);
        }
    }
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
    let rig = lift_rig(&[]);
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

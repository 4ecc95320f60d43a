//! The comparisons of 000_e3691d2c67c97e6f.txt on the simulated 3-DOF rig
//! (`config/rigs/upper-limb-pam-3dof.toml`: coupled chain, braid hysteresis, valve lag, delay
//! and rate limit, encoder quantisation), run through exod's own cycle offline:
//!
//! - Group 1 (sec. V, Table I): the 0.05 Hz sine (12.5 deg about 17.5 deg) and the triangle
//!   (10 deg about 15 deg) on all three axes for five periods; `ann-ukf`'s RMSE over periods
//!   3-5 is at most half of `pid`'s on every axis (the paper: 0.50-0.64 deg against
//!   1.81-2.32 deg).
//! - Fig. 11: in the first period, the ablation without `xi` overshoots more.
//! - Switching `pid` -> `ann-ukf` -> `pid` in mid-motion moves the valve command by less than
//!   a bound (bumpless transfer).
//! - The disturbance around the 55th second (sec. V): `ann-ukf` deviates less than `pid`.
//! - The ordering of Group 1 holds with the plant's hysteresis, valve time constant and link
//!   masses each at -30 % and +30 %.

mod common;

use std::path::Path;

use exo_daemon::{Command, Offline, RunLength};
use exo_rig::{LawKind, Rig};

const AXES: [&str; 3] = ["shoulder_abduction", "shoulder_flexion", "elbow"];
const PERIOD_S: f64 = 20.0; // 0.05 Hz
const DT_S: f64 = 0.001;

/// The rig file with `--set` style `overrides`.
fn rig_with(overrides: &[String]) -> Rig {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    Rig::load(&path, overrides).expect("upper-limb-pam-3dof.toml")
}

/// `kind` (sine or triangle) of amplitude `amp` about `offset` at 0.05 Hz on every axis.
fn trajectories(kind: &str, amp: f64, offset: f64) -> Vec<String> {
    AXES.iter()
        .map(|joint| format!("{kind}:joint={joint},amp_deg={amp},offset_deg={offset},freq_hz=0.05"))
        .collect()
}

/// Per cycle and axis: (reference, measured) in deg, and the valve command in Pa.
struct Trace {
    samples: Vec<[(f64, f64, f64); 3]>,
}

impl Trace {
    /// RMSE of axis `j` over `[from_s, to_s)`, deg.
    fn rmse(&self, j: usize, from_s: f64, to_s: f64) -> f64 {
        let (a, b) = ((from_s / DT_S) as usize, (to_s / DT_S) as usize);
        let window = &self.samples[a..b.min(self.samples.len())];
        let sum: f64 = window.iter().map(|s| (s[j].0 - s[j].1).powi(2)).sum();
        (sum / window.len() as f64).sqrt()
    }

    /// Largest excursion of axis `j` above its reference in the first period, deg.
    fn overshoot(&self, j: usize) -> f64 {
        self.samples[..(PERIOD_S / DT_S) as usize]
            .iter()
            .map(|s| s[j].1 - s[j].0)
            .fold(0.0, f64::max)
    }
}

/// Runs `law` for `seconds` along `trajectories`, switching to `switches[k].1` at cycle
/// `switches[k].0`.
fn run(law: LawKind, trajectories: &[String], seconds: f64, switches: &[(u64, LawKind)]) -> Trace {
    run_on(&rig_with(&[]), law, trajectories, seconds, switches)
}

/// [`run`] on `rig`.
fn run_on(
    rig: &Rig,
    law: LawKind,
    trajectories: &[String],
    seconds: f64,
    switches: &[(u64, LawKind)],
) -> Trace {
    let specs: Vec<&str> = trajectories.iter().map(String::as_str).collect();
    let cycles = (seconds / DT_S).round() as u64;
    let mut offline = Offline::new(rig, law, RunLength::Cycles(cycles), &specs).expect("offline");
    let mut samples = Vec::with_capacity(cycles as usize);
    for k in 0..cycles {
        if let Some((_, to)) = switches.iter().find(|(at, _)| *at == k) {
            let index = LawKind::ALL.iter().position(|l| l == to).unwrap();
            offline.command(Command::Mode(index)).expect("mode");
        }
        offline.run(1);
        let s = offline.cycle.last_sample();
        samples.push(core::array::from_fn(|j| {
            let joint = &s.joints[j];
            (
                joint.reference_rad.to_degrees(),
                joint.q_rad.to_degrees(),
                joint.effort_command,
            )
        }));
    }
    Trace { samples }
}

#[test]
fn group_1_ann_ukf_halves_the_pid_error_on_every_axis() {
    let cases = [("sine", 12.5, 17.5), ("triangle", 10.0, 15.0)];
    std::thread::scope(|scope| {
        let runs: Vec<_> = cases
            .iter()
            .flat_map(|&(kind, amp, offset)| {
                [LawKind::Pid, LawKind::AnnUkf].map(|law| {
                    let trajectories = trajectories(kind, amp, offset);
                    (
                        kind,
                        law,
                        scope.spawn(move || run(law, &trajectories, 5.0 * PERIOD_S, &[])),
                    )
                })
            })
            .collect();
        let mut results = std::collections::HashMap::new();
        for (kind, law, handle) in runs {
            results.insert((kind, law.name()), handle.join().expect("run"));
        }
        for (kind, _, _) in cases {
            for (j, axis) in AXES.iter().enumerate() {
                let pid = results[&(kind, "pid")].rmse(j, 2.0 * PERIOD_S, 5.0 * PERIOD_S);
                let ann = results[&(kind, "ann-ukf")].rmse(j, 2.0 * PERIOD_S, 5.0 * PERIOD_S);
                println!(
                    "{kind} 0.05 Hz, {axis}: RMSE over periods 3-5 pid {pid:.3} deg, ann-ukf {ann:.3} deg (ratio {:.2})",
                    ann / pid
                );
                assert!(
                    ann <= 0.5 * pid,
                    "{kind} {axis}: ann-ukf {ann} vs pid {pid}"
                );
            }
        }
    });
}

#[test]
fn fig_11_without_xi_the_first_period_overshoots_more() {
    let trajectories = trajectories("sine", 12.5, 17.5);
    let (with, without) = std::thread::scope(|scope| {
        let without = scope.spawn(|| run(LawKind::AnnUkfNoXi, &trajectories, PERIOD_S, &[]));
        (
            run(LawKind::AnnUkf, &trajectories, PERIOD_S, &[]),
            without.join().unwrap(),
        )
    });
    for (j, axis) in AXES.iter().enumerate() {
        let (a, b) = (with.overshoot(j), without.overshoot(j));
        println!("{axis}: first-period overshoot with xi {a:.2} deg, without {b:.2} deg");
        assert!(b > a, "{axis}: without xi {b} deg, with {a} deg");
    }
}

#[test]
fn switching_laws_in_mid_motion_is_bumpless() {
    // pid for 30 s, ann-ukf for 20 s, pid again: the command at each switch may move by no
    // more than BOUND_PA from one cycle to the next, 1 kPa = 0.017 V of a VPPM-6L (measured:
    // ~0.2 kPa into ann-ukf, its first update; ~2 Pa back into pid; the sine itself moves
    // the command by ~0.02 kPa per cycle).
    const BOUND_PA: f64 = 1e3;
    let trajectories = trajectories("sine", 12.5, 17.5);
    let switches = [(30_000, LawKind::AnnUkf), (50_000, LawKind::Pid)];
    let trace = run(LawKind::Pid, &trajectories, 60.0, &switches);
    for &(at, to) in &switches {
        for (j, axis) in AXES.iter().enumerate() {
            let k = at as usize;
            let jump = (trace.samples[k][j].2 - trace.samples[k - 1][j].2).abs();
            // The largest change over the surrounding cycles without a switch, for scale.
            let usual = (k - 200..k - 1)
                .map(|i| (trace.samples[i + 1][j].2 - trace.samples[i][j].2).abs())
                .fold(0.0, f64::max);
            println!(
                "switch to {} at {} s, {axis}: command moved {jump:.0} Pa (usual per-cycle change {usual:.0} Pa)",
                to.name(),
                at / 1000
            );
            assert!(
                jump < BOUND_PA,
                "{axis}: {jump} Pa at the switch to {}",
                to.name()
            );
        }
    }
}

#[test]
fn the_push_at_55_s_moves_ann_ukf_less_than_pid() {
    // The file's disturbance, switched on: 2 N m on the elbow for 200 ms from 55 s (000 gives
    // neither its kind nor its size; see the rig file).
    let push = r#"sim.disturbances=[{joint="elbow", at_s=55.0, duration_ms=200, torque_nm=2.0, ramp_ms=20}]"#;
    let (quiet, pushed) = (rig_with(&[]), rig_with(&[push.to_string()]));
    let trajectories = trajectories("sine", 12.5, 17.5);
    let runs: Vec<Trace> = std::thread::scope(|scope| {
        let handles: Vec<_> = [
            (&quiet, LawKind::Pid),
            (&pushed, LawKind::Pid),
            (&quiet, LawKind::AnnUkf),
            (&pushed, LawKind::AnnUkf),
        ]
        .map(|(rig, law)| {
            let trajectories = &trajectories;
            scope.spawn(move || run_on(rig, law, trajectories, 60.0, &[]))
        })
        .into_iter()
        .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // The deviation the push causes: the largest difference of the elbow's angle from the
    // same law's run without it, from the push to 3 s after.
    let elbow = 2;
    let deviation = |quiet: &Trace, pushed: &Trace| {
        let (a, b) = ((55.0 / DT_S) as usize, (58.0 / DT_S) as usize);
        (a..b)
            .map(|k| (pushed.samples[k][elbow].1 - quiet.samples[k][elbow].1).abs())
            .fold(0.0, f64::max)
    };
    let (pid, ann) = (deviation(&runs[0], &runs[1]), deviation(&runs[2], &runs[3]));
    println!("push at 55 s: elbow deviation pid {pid:.2} deg, ann-ukf {ann:.2} deg");
    assert!(pid > 0.5, "the push is felt: {pid} deg");
    assert!(ann < pid, "ann-ukf {ann} deg, pid {pid} deg");
}

#[test]
fn group_1_ordering_survives_the_plant_at_minus_and_plus_30_percent() {
    let nominal = rig_with(&[]);
    let cases: Vec<(String, Vec<String>)> = [0.7, 1.3]
        .into_iter()
        .flat_map(|k| common::plant_perturbations(&nominal, k))
        .collect();
    let trajectories = trajectories("sine", 12.5, 17.5);
    let results: Vec<(String, Trace, Trace)> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(name, overrides)| {
                let rig = rig_with(overrides);
                let trajectories = &trajectories;
                scope.spawn(move || {
                    let pid = run_on(&rig, LawKind::Pid, trajectories, 5.0 * PERIOD_S, &[]);
                    let ann = run_on(&rig, LawKind::AnnUkf, trajectories, 5.0 * PERIOD_S, &[]);
                    (name.clone(), pid, ann)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("run"))
            .collect()
    });
    for (name, pid, ann) in &results {
        for (j, axis) in AXES.iter().enumerate() {
            let (p, a) = (
                pid.rmse(j, 2.0 * PERIOD_S, 5.0 * PERIOD_S),
                ann.rmse(j, 2.0 * PERIOD_S, 5.0 * PERIOD_S),
            );
            println!(
                "{name}, {axis}: pid {p:.3} deg, ann-ukf {a:.3} deg (ratio {:.2})",
                a / p
            );
            assert!(a <= 0.5 * p, "{name} {axis}: ann-ukf {a} vs pid {p}");
        }
    }
}

#[test]
fn group_2_ordering_holds_at_0_1_hz_and_on_the_swept_sine() {
    // 000 Group 2: the 0.1 Hz sine on all axes, and the varying trajectory, a 0.05-0.1 Hz
    // swept sine on axis 2 (shoulder flexion) with the others on the 0.05 Hz sine. RMSE over
    // 40-100 s. (The paper's +-1 deg band after the second period is not met here: see
    // NOTES.md, "ANN-UKF on the simulated rigs".)
    let fast: Vec<String> = AXES
        .iter()
        .map(|j| format!("sine:joint={j},amp_deg=12.5,offset_deg=17.5,freq_hz=0.1"))
        .collect();
    let mut swept = trajectories("sine", 12.5, 17.5);
    swept[1] = "swept:joint=shoulder_flexion,amp_deg=12.5,offset_deg=17.5,start_hz=0.05,end_hz=0.1,sweep_s=100"
        .to_string();
    let cases = [("sine 0.1 Hz", fast), ("swept sine on axis 2", swept)];
    let results: Vec<(&str, Trace, Trace)> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(name, trajectories)| {
                scope.spawn(move || {
                    let pid = run(LawKind::Pid, trajectories, 100.0, &[]);
                    let ann = run(LawKind::AnnUkf, trajectories, 100.0, &[]);
                    (*name, pid, ann)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("run"))
            .collect()
    });
    for (name, pid, ann) in &results {
        for (j, axis) in AXES.iter().enumerate() {
            let (p, a) = (pid.rmse(j, 40.0, 100.0), ann.rmse(j, 40.0, 100.0));
            println!(
                "{name}, {axis}: RMSE 40-100 s pid {p:.3} deg, ann-ukf {a:.3} deg (ratio {:.2})",
                a / p
            );
            assert!(a <= 0.5 * p, "{name} {axis}: ann-ukf {a} vs pid {p}");
        }
    }
}

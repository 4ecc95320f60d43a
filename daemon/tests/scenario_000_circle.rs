//! The task-space experiment of 000_e3691d2c67c97e6f.txt sec. IV-D (Fig. 14) on the simulated
//! 3-DOF rig (`config/rigs/upper-limb-pam-3dof.toml`, braid hysteresis, valve lag, delay and
//! rate limit, pressure noise and encoder quantisation as the file has them), through exod's
//! own cycle offline.
//!
//! The hand (the forearm's end: the forearm-and-hand link has its centre of mass half way,
//! so the tool point is at twice that offset, 300 mm) follows a spatial circle: centre
//! (445, 105, -295) mm in the base frame (x forward, y left, z up, origin at the shoulder),
//! radius 60 mm, plane normal (0.8, 0.7, -0.5), 20 s a turn (0.05 Hz, the paper's slow
//! trajectories), five turns, after a 5 s ramp from the hanging arm. The paper gives no
//! circle; this one moves all three joints by about 20 deg (abduction 10-30 deg, flexion
//! 21-40 deg, elbow 35-59 deg), at least 15 deg inside every limit. The inverse kinematics
//! turns it into a joint reference table (`exo_control::task_space`), played under `pid` and
//! under `ann-ukf`. The error is eq. (11), `sqrt((x - x_d)^2 + (y - y_d)^2 + (z - z_d)^2)`,
//! from the forward kinematics of the measured angles against the circle, over turns 3-5.
//!
//! Measured (this rig file, seed 1), eq. (11) over turns 3-5:
//! - pid: RMS 20.17 mm, max 41.10 mm (joint RMSE abduction / flexion / elbow
//!   1.49 / 2.10 / 3.60 deg, the same every turn);
//! - ann-ukf: RMS 9.82 mm, max 24.68 mm (0.42-0.35 / 0.67-0.59 / 1.57-1.28 deg from turn 3
//!   to turn 5), still learning: turn RMS 16.60, 11.39, 10.22, 9.75, 9.48 mm.
//!
//! Ratio 0.49. Asserted: ann-ukf's RMS at most [`MAX_RATIO`] = 0.6 of pid's (the paper's
//! Fig. 14b: the ANN has the smallest error), and its fifth turn at most 0.8 of its first
//! (measured 0.57). The elbow carries most of the error, and ann-ukf's advantage is smaller
//! than in the joint-space sines of scenario_000.rs (ratio ~0.3, elbow at 5-30 deg); here
//! the elbow works at 35-59 deg (not investigated further).

use std::path::Path;

use exo_control::task_space::{ArmKinematics, IkOptions, Vector3, task_error_m};
use exo_control::{Circle, TaskError, TaskSampling, TaskTrajectory};
use exo_daemon::{Command, Offline, RunLength};
use exo_rig::{LawKind, Rig, SimLink};

const PERIOD_S: f64 = 20.0; // 0.05 Hz
const PERIODS: f64 = 5.0;
const RAMP_S: f64 = 5.0;
/// ann-ukf's RMS task error may be at most this fraction of pid's (measured: 0.49).
const MAX_RATIO: f64 = 0.6;

fn rig() -> Rig {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    Rig::load(&path, &[]).expect("upper-limb-pam-3dof.toml")
}

/// The hand: the end of the last link, twice its centre-of-mass offset (the rig file puts
/// the forearm-and-hand's centre of mass half way along it).
fn hand_m(rig: &Rig) -> [f64; 3] {
    let last = rig.sim.as_ref().unwrap().joints.last().unwrap();
    let SimLink::Mdh(link) = last.link else {
        panic!("a chain rig")
    };
    link.com_m.map(|c| 2.0 * c)
}

fn circle() -> Circle {
    Circle {
        centre_m: [0.445, 0.105, -0.295],
        radius_m: 0.06,
        normal: [0.8, 0.7, -0.5],
        period_s: PERIOD_S,
        periods: PERIODS,
        phase_rad: 0.0,
    }
}

/// One law's run, per cycle: eq. (11) of the measured hand against the task's reference (m)
/// and each joint's error (rad); and the largest distance between the hand of the loop's own
/// joint reference and the task's reference (that the loop plays the table row for row).
struct Run {
    error_m: Vec<f64>,
    joint_error_rad: Vec<[f64; 3]>,
    reference_miss_m: f64,
}

/// RMS of `values` (any unit).
fn rms(values: impl ExactSizeIterator<Item = f64>) -> f64 {
    let n = values.len() as f64;
    (values.map(|v| v * v).sum::<f64>() / n).sqrt()
}

impl Run {
    /// Rows of turn `turn` (0-based) of the circle.
    fn turn_rows(task: &TaskTrajectory, turns: core::ops::Range<usize>) -> core::ops::Range<usize> {
        let at = |turn: usize| task.row_at(task.task_start_s + turn as f64 * PERIOD_S);
        at(turns.start)..at(turns.end)
    }

    /// RMS and maximum of eq. (11) over `turns`, m.
    fn task_error(&self, task: &TaskTrajectory, turns: core::ops::Range<usize>) -> (f64, f64) {
        let window = &self.error_m[Run::turn_rows(task, turns)];
        (
            rms(window.iter().copied()),
            window.iter().copied().fold(0.0, f64::max),
        )
    }

    /// RMS of joint `j`'s error over `turns`, deg.
    fn joint_rmse_deg(
        &self,
        task: &TaskTrajectory,
        turns: core::ops::Range<usize>,
        j: usize,
    ) -> f64 {
        let window = &self.joint_error_rad[Run::turn_rows(task, turns)];
        rms(window.iter().map(|e| e[j])).to_degrees()
    }
}

fn run(rig: &Rig, arm: &ArmKinematics, task: &TaskTrajectory, law: LawKind) -> Run {
    let rows = task.t_s.len();
    // A second more than the table: the run's closing stop ramp falls after it.
    let cycles = rows as u64 + 1000;
    let mut offline = Offline::new(rig, law, RunLength::Cycles(cycles), &[]).expect("offline");
    let table = task.reference_table().expect("table");
    offline.command(Command::Table(Box::new(table))).unwrap();
    offline.command(Command::Enable).unwrap();
    let mut out = Run {
        error_m: Vec::with_capacity(rows),
        joint_error_rad: Vec::with_capacity(rows),
        reference_miss_m: 0.0,
    };
    for p_d in &task.p_d_m {
        offline.run(1);
        let s = offline.cycle.last_sample();
        let measured: [f64; 3] = core::array::from_fn(|j| s.joints[j].q_rad);
        let reference: [f64; 3] = core::array::from_fn(|j| s.joints[j].reference_rad);
        out.error_m
            .push(task_error_m(&arm.position_m(&measured), p_d));
        out.joint_error_rad
            .push(core::array::from_fn(|j| measured[j] - reference[j]));
        let miss = task_error_m(&arm.position_m(&reference), p_d);
        out.reference_miss_m = out.reference_miss_m.max(miss);
    }
    out
}

#[test]
fn fig_14_ann_ukf_tracks_the_spatial_circle_closer_than_pid() {
    let rig = rig();
    let arm = ArmKinematics::from_rig(&rig, hand_m(&rig)).expect("a chain");
    let task = circle()
        .plan(&arm, &TaskSampling::for_rig(&rig, RAMP_S))
        .expect("the circle is reachable");
    let (pid, ann) = std::thread::scope(|scope| {
        let ann = scope.spawn(|| run(&rig, &arm, &task, LawKind::AnnUkf));
        (
            run(&rig, &arm, &task, LawKind::Pid),
            ann.join().expect("ann-ukf run"),
        )
    });
    for (name, run) in [("pid", &pid), ("ann-ukf", &ann)] {
        for turn in 0..PERIODS as usize {
            let (rms, max) = run.task_error(&task, turn..turn + 1);
            let joints: Vec<String> = (0..3)
                .map(|j| format!("{:.2}", run.joint_rmse_deg(&task, turn..turn + 1, j)))
                .collect();
            println!(
                "{name}, turn {}: eq. (11) RMS {:.2} mm, max {:.2} mm; joint RMSE {} deg",
                turn + 1,
                rms * 1e3,
                max * 1e3,
                joints.join(" / ")
            );
        }
        let (rms, max) = run.task_error(&task, 2..5);
        println!(
            "{name}: eq. (11) over turns 3-5 RMS {:.2} mm, max {:.2} mm (the reference's hand \
             within {:.4} mm of the circle)",
            rms * 1e3,
            max * 1e3,
            run.reference_miss_m * 1e3
        );
        // The loop plays the planned table row for row: the IK's 1 um and the angles' round
        // trip through the state sample.
        assert!(
            run.reference_miss_m < 1e-5,
            "{name}: {}",
            run.reference_miss_m
        );
    }
    let (pid_rms, _) = pid.task_error(&task, 2..5);
    let (ann_rms, _) = ann.task_error(&task, 2..5);
    println!(
        "ann-ukf / pid, RMS over turns 3-5: {:.2}",
        ann_rms / pid_rms
    );
    assert!(pid_rms > 5e-3, "pid visibly misses the circle: {pid_rms} m");
    assert!(
        ann_rms <= MAX_RATIO * pid_rms,
        "ann-ukf {ann_rms} m vs pid {pid_rms} m"
    );
    // It learns: its fifth turn well below its first.
    let (first, _) = ann.task_error(&task, 0..1);
    let (fifth, _) = ann.task_error(&task, 4..5);
    assert!(
        fifth <= 0.8 * first,
        "ann-ukf turn 1 {first} m, turn 5 {fifth} m"
    );
}

#[test]
fn ik_round_trips_around_the_circle_and_refuses_what_the_arm_cannot_reach() {
    let rig = rig();
    let arm = ArmKinematics::from_rig(&rig, hand_m(&rig)).expect("a chain");
    let options = IkOptions::default();
    // Points in a 50 mm cube about the circle's centre, on a 5 x 5 x 5 grid (the arm reaches
    // all of it), each solved from the middle of the joint ranges.
    let centre = Vector3::from(circle().centre_m);
    let seed = [40f64.to_radians(); 3];
    let mut solved = 0;
    for i in 0..5 {
        for j in 0..5 {
            for k in 0..5 {
                let offset =
                    Vector3::new(i as f64, j as f64, k as f64) * 0.0125 - Vector3::repeat(0.025);
                let target = centre + offset;
                let q = arm.inverse(&target, &seed, &options).unwrap_or_else(|e| {
                    panic!("{target}: {e}");
                });
                assert!(arm.within_limits(&q));
                assert!(task_error_m(&arm.position_m(&q), &target) <= 1e-6);
                solved += 1;
            }
        }
    }
    assert_eq!(solved, 125);
    // 0.7 m from the shoulder, beyond the 0.6 m arm.
    let far = Vector3::new(0.7, 0.0, 0.0);
    assert!(arm.inverse(&far, &seed, &options).is_err());
    // The same circle twice as far forward is refused before anything runs, naming its
    // first point out of reach.
    let beyond = Circle {
        centre_m: [0.89, 0.105, -0.295],
        ..circle()
    };
    let err = beyond
        .plan(&arm, &TaskSampling::for_rig(&rig, RAMP_S))
        .unwrap_err();
    assert!(
        matches!(err, TaskError::Unreachable { t_s, .. } if (t_s - RAMP_S).abs() < 1e-9),
        "{err}"
    );
}

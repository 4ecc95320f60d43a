//! 002_c170167d71e28068.txt sec. 3.2-4 on the simulated BK-Gait orthosis (`gait-2dof-pam`,
//! in exod's own cycle offline): the joint-torque networks trained on free motion, the
//! estimate of an external torque checked with a 5 kg dumbbell, and impedance mode against
//! an elastic band.
//!
//! The gait: the hip between -12 and +17 deg and the knee between 6 and 30 deg (002
//! sec. 4.1's "-12/-17 deg" and "-29/-0 deg" in this rig's signs, the knee kept off its
//! 0 deg limit), as sines a quarter cycle apart at 0.5 Hz (002 sec. 3.3), tracked by
//! `impedance-aan`: the rig's PID, the declared model's inverse dynamics fed forward, and
//! the feed-forward it learns over the gait's periods (`learning_gain`).
//! The rig file's networks were trained on such a run with nobody in the orthosis
//! (`config/rigs/gait-2dof-pam.toml`, `[joints.impedance]`).
//!
//! Measured (the tests print them):
//! - trained on three free-motion runs (the gait at 0.9, 1.0 and 1.1 times its amplitude),
//!   the networks predict an unseen free-motion run with RMSE 0.13 N m (hip) and 0.08 N m
//!   (knee);
//! - a 5 kg dumbbell's moment (1.35 N m RMS) is estimated with RMSE 0.14-0.16 N m (002:
//!   0.26). Without the learnt feed-forward it was 0.21: the loaded gait was tracked 1.7 deg
//!   off the free one, and one gait is a single closed curve in (q, dq, ddq), off which a
//!   network fitted on it is free. With it, loaded and free gaits both follow the reference;
//! - against the bands, impedance mode raises the largest compliance by 37 % (hip) and
//!   13 % (knee), and both joints stay inside Table 3's impedance-mode errors (hip 2.5 deg
//!   max, 0.6 deg RMS against 3.6 and 1.8; knee 3.0 and 0.9 against 5.9 and 2.9). Without
//!   the learnt feed-forward the PID answered the bands' torque a loop delay late, and the
//!   hip's were 5.5 and 3.0.

mod common;

use std::path::Path;

use exo_control::{EstimatorFilter, RecordedCycle, training_examples};
use exo_daemon::{Offline, RunLength};
use exo_ipc::StateSample;
use exo_model::torque_net::{self, TorqueExample, TrainSettings};
use exo_rig::{LawKind, Rig, TorqueNetWeights};

const SETTLE_S: f64 = 4.0;
const RUN_S: f64 = 34.0;

/// The gait as `--traj` specs, its amplitudes scaled by `scale`.
fn gait(scale: f64) -> [String; 2] {
    [
        format!(
            "sine:joint=hip,amp_deg={},offset_deg=2.5,freq_hz=0.5",
            14.5 * scale
        ),
        format!(
            "sine:joint=knee,amp_deg={},offset_deg=18,freq_hz=0.5,phase_deg=-90",
            12.0 * scale
        ),
    ]
}

/// The amplitude scales of the free-motion runs the networks learn from (the rig file's
/// networks were trained on the same three).
const TRAINING_SCALES: [f64; 3] = [0.9, 1.0, 1.1];

fn rig(sets: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Rig::load(&path, &sets).expect("gait-2dof-pam.toml with the test's overrides")
}

/// `law` on `rig` following the gait (amplitudes times `scale`) for [`RUN_S`]; every
/// sample from [`SETTLE_S`] on. Panics on any stop.
fn run_scaled(rig: &Rig, law: LawKind, scale: f64) -> Vec<StateSample> {
    run_for(rig, law, scale, RUN_S)
}

/// [`run_scaled`] for `run_s` seconds.
fn run_for(rig: &Rig, law: LawKind, scale: f64, run_s: f64) -> Vec<StateSample> {
    let gait = gait(scale);
    let specs = [gait[0].as_str(), gait[1].as_str()];
    let mut offline = Offline::new(rig, law, RunLength::UntilSignal, &specs).expect("offline");
    let period_s = rig.period_ns as f64 * 1e-9;
    let mut samples = Vec::new();
    for cycle in 0..(run_s / period_s).round() as u64 {
        let t_s = cycle as f64 * period_s;
        let sample = common::enabled_cycle(&mut offline, law.name(), t_s);
        if t_s >= SETTLE_S {
            samples.push(sample);
        }
    }
    samples
}

/// [`run_scaled`] on the gait itself.
fn run(rig: &Rig, law: LawKind) -> Vec<StateSample> {
    run_scaled(rig, law, 1.0)
}

/// Each joint's network trained on free motion: the gait at [`TRAINING_SCALES`] tracked in
/// tracking mode with nobody in the orthosis.
fn networks_trained_on_free_motion() -> Vec<torque_net::TrainedNet> {
    let rig = rig(&TRACKING_MODE);
    let runs: Vec<Vec<StateSample>> = TRAINING_SCALES
        .iter()
        .map(|&scale| run_scaled(&rig, LawKind::ImpedanceAan, scale))
        .collect();
    (0..rig.joints.len())
        .map(|j| {
            let pooled: Vec<TorqueExample> =
                runs.iter().flat_map(|r| examples(&rig, j, r)).collect();
            torque_net::train(&pooled, TrainSettings::default()).expect("trains")
        })
        .collect()
}

/// What a run teaches joint `j`'s network (every sample usable: the run is recorded after
/// its settling).
fn examples(rig: &Rig, j: usize, samples: &[StateSample]) -> Vec<TorqueExample> {
    let joint = &rig.joints[j];
    let geometry = joint.pair_geometry.expect("[joints.pair_geometry]");
    let cutoff = joint
        .impedance
        .as_ref()
        .expect("[joints.impedance]")
        .filter_hz;
    let cycles = samples.iter().map(|s| RecordedCycle {
        q_rad: s.joints()[j].q_rad,
        muscle_force_n: s.joints()[j].muscle_force_n,
        usable: true,
    });
    training_examples(&geometry, cutoff, rig.period_ns as f64 * 1e-9, cycles)
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n.max(1) as f64).sqrt()
}

/// Tracking mode: `impedance-aan` with the nominal pressure held (`ku = 0`).
const TRACKING_MODE: [&str; 2] = [
    "joints[hip].impedance.ku_kpa_per_nm=0",
    "joints[knee].impedance.ku_kpa_per_nm=0",
];

/// Acceptance 2, first part: trained on free motion (the gait at three amplitudes, tracked
/// with nobody in the orthosis), each joint's network predicts the muscles' torque of an
/// unseen run of the gait (the simulator's noise drawn anew) with RMSE < 0.2 N m, and so do
/// the networks the rig file ships.
#[test]
fn the_torque_networks_predict_unseen_free_motion_within_0_2_nm() {
    let networks = networks_trained_on_free_motion();
    let mut unseen_sets = TRACKING_MODE.to_vec();
    unseen_sets.push("sim.seed=7");
    let rig = rig(&unseen_sets);
    let unseen = run(&rig, LawKind::ImpedanceAan);
    for ((j, joint), net) in rig.joints.iter().enumerate().zip(&networks) {
        let held_out = examples(&rig, j, &unseen);
        let rmse = torque_net::rmse(&net.weights, &held_out);
        let shipped = &joint
            .impedance
            .as_ref()
            .expect("impedance")
            .torque_net
            .weights;
        let shipped_rmse = torque_net::rmse(shipped, &held_out);
        let spread = rms(held_out.iter().map(|e| e.target));
        println!(
            "{}: torque RMS {spread:.3} N m; network RMSE {:.3} (training), {rmse:.3} \
             (unseen), shipped network {shipped_rmse:.3} N m",
            joint.name, net.rmse
        );
        assert!(rmse < 0.2, "{}: RMSE {rmse} N m", joint.name);
        assert!(
            shipped_rmse < 0.2,
            "{}: shipped {shipped_rmse} N m",
            joint.name
        );
        // The torque is not small: the check can fail.
        assert!(spread > 1.0, "{}: {spread}", joint.name);
    }
}

/// A dumbbell of `mass_kg` at the hip's centre of mass (l_c1 = 0.2 m on the thigh) under
/// the 0.5 Hz gait, `impedance-aan` in tracking mode (`ku = 0`) with the hip network
/// `hip_net` (the rig file's when `None`): the RMSE of its estimate of the external torque
/// against the dumbbell's moment, `-m g l sin(q) - m l^2 ddq` (weight and inertia of a point
/// mass) at the estimator's filtered motion, the motion the estimate is made at; the
/// moment's RMS; and the RMS of the knee's estimate, N m.
fn dumbbell_estimate(mass_kg: f64, hip_net: Option<TorqueNetWeights>) -> (f64, f64, f64) {
    let mut sets: Vec<String> = TRACKING_MODE.iter().map(|s| s.to_string()).collect();
    sets.push(format!("sim.joints[hip].payload.mass_kg={mass_kg}"));
    sets.push("sim.joints[hip].payload.position_mm=[200,0,0]".into());
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let mut rig = rig(&sets);
    if let Some(weights) = hip_net {
        rig.joints[0]
            .impedance
            .as_mut()
            .expect("impedance")
            .torque_net
            .weights = weights;
    }
    let samples = run(&rig, LawKind::ImpedanceAan);
    let (l, g) = (0.2, 9.81);
    let dt = rig.period_ns as f64 * 1e-9;
    let hip = rig.joints[0].impedance.as_ref().expect("impedance");
    let mut filter = EstimatorFilter::new(hip.filter_hz, dt, samples[0].joints()[0].q_rad, 0.0);
    let mut errors = Vec::new();
    let mut moments = Vec::new();
    for (i, s) in samples.iter().enumerate() {
        let f = filter.step(s.joints()[0].q_rad, 0.0, dt);
        let (q, ddq) = (f.x[0].to_radians(), f.x[2].to_radians());
        let moment = -mass_kg * g * l * q.sin() - mass_kg * l * l * ddq;
        // The first second lets the test's filter settle as the law's did.
        if i as f64 * dt >= 1.0 {
            errors.push(s.joints()[0].human_torque_nm - moment);
            moments.push(moment);
        }
    }
    let knee = rms(samples.iter().map(|s| s.joints()[1].human_torque_nm));
    (
        rms(errors.iter().copied()),
        rms(moments.iter().copied()),
        knee,
    )
}

/// Acceptance 2, second part (002 sec. 3.3, Fig. 7): with a 5 kg dumbbell at the hip's
/// centre of mass, the estimate of the external torque has RMSE < 0.26 N m against the
/// dumbbell's moment, from the networks this test trains on free motion and from the ones
/// the rig file ships; at 2.5 and 7.5 kg the error stays under 30 % of the moment. The
/// dumbbell hangs on the thigh: the knee's estimate stays small.
#[test]
fn a_dumbbells_moment_is_estimated() {
    let trained = networks_trained_on_free_motion()[0].weights;
    for (what, hip_net) in [("trained here", Some(trained)), ("shipped", None)] {
        for mass_kg in [2.5, 5.0, 7.5] {
            let (rmse, signal, knee) = dumbbell_estimate(mass_kg, hip_net);
            println!(
                "{what}: {mass_kg} kg dumbbell moment RMS {signal:.3} N m, estimate RMSE \
                 {rmse:.3} N m; knee estimate RMS {knee:.3} N m"
            );
            if mass_kg == 5.0 {
                assert!(rmse < 0.26, "{what}, 5 kg: RMSE {rmse} N m");
            }
            assert!(
                rmse < 0.3 * signal,
                "{what}, {mass_kg} kg: {rmse} of {signal} N m"
            );
            assert!(knee < 0.2, "{what}, {mass_kg} kg: knee {knee} N m");
        }
    }
}

/// Elastic bands on both joints (10 N m/rad), pulling the hip back towards -12 deg and the
/// knee towards 6 deg: they help the motion back.
const BANDS: [&str; 4] = [
    "sim.joints[hip].band.stiffness_nm_per_rad=10",
    "sim.joints[hip].band.rest_deg=-12",
    "sim.joints[knee].band.stiffness_nm_per_rad=10",
    "sim.joints[knee].band.rest_deg=6",
];

/// The learnt feed-forward is what takes up the bands' torque: in tracking mode against
/// them, each joint's RMS tracking error with it is under two thirds of what it is with
/// `learning_gain = 0` (measured from the fourth second: hip 0.57 against 2.87 deg, knee
/// 0.87 against 1.68; the knee's learning is still converging there).
#[test]
fn the_learnt_feed_forward_takes_up_the_bands_torque() {
    let mut learning = BANDS.to_vec();
    learning.extend(TRACKING_MODE);
    let mut without = learning.clone();
    without.extend([
        "joints[hip].impedance.learning_gain=0",
        "joints[knee].impedance.learning_gain=0",
    ]);
    let with_learning = run(&rig(&learning), LawKind::ImpedanceAan);
    let without_learning = run(&rig(&without), LawKind::ImpedanceAan);
    for (j, name) in ["hip", "knee"].iter().enumerate() {
        let (_, _, rmste_with) = table_3(&with_learning, j);
        let (_, _, rmste_without) = table_3(&without_learning, j);
        println!("{name}: RMSTE {rmste_with:.2} deg learning, {rmste_without:.2} deg without");
        assert!(
            rmste_with < 2.0 / 3.0 * rmste_without,
            "{name}: {rmste_with} against {rmste_without} deg"
        );
    }
}

/// The learning converges and stays converged: over 150 s of impedance mode against the
/// bands, each joint's RMS error in the last 30 s is under 0.3 deg (measured 0.11 hip,
/// 0.09 knee) and no period's is larger than in the 30 s before.
#[test]
fn the_learnt_feed_forward_converges_and_holds() {
    let rig = rig(&BANDS);
    let samples = run_for(&rig, LawKind::ImpedanceAan, 1.0, 150.0);
    // One gait period (2 s) of cycles per chunk; the last 30 s and the 30 s before.
    let per_period = (2.0 / (rig.period_ns as f64 * 1e-9)).round() as usize;
    let periods: Vec<&[StateSample]> = samples.chunks_exact(per_period).collect();
    let (before, last) = periods[periods.len() - 30..].split_at(15);
    for (j, name) in ["hip", "knee"].iter().enumerate() {
        let period_rms = |periods: &[&[StateSample]]| -> Vec<f64> {
            periods
                .iter()
                .map(|p| rms(p.iter().map(|s| s.joints()[j].error_rad.to_degrees())))
                .collect()
        };
        let (before, last) = (period_rms(before), period_rms(last));
        let whole_last = (last.iter().map(|r| r * r).sum::<f64>() / last.len() as f64).sqrt();
        let worst_before = before.iter().copied().fold(0.0, f64::max);
        let worst_last = last.iter().copied().fold(0.0, f64::max);
        println!(
            "{name}: last 30 s {whole_last:.3} deg RMS, worst period {worst_last:.3} (the 30 s \
             before: {worst_before:.3})"
        );
        assert!(whole_last < 0.3, "{name}: {whole_last} deg");
        assert!(
            worst_last <= worst_before * 1.2,
            "{name}: {worst_before} -> {worst_last}"
        );
    }
}

/// The largest compliance a run published on joint `j`, and its tracking errors (max and
/// RMS, deg), Table 3's three rows.
fn table_3(samples: &[StateSample], j: usize) -> (f64, f64, f64) {
    let enabled = || {
        samples
            .iter()
            .filter(|s| s.stop_state == exo_ipc::StopState::Enabled)
    };
    let compliance = enabled()
        .map(|s| s.joints()[j].compliance_rad_per_nm)
        .fold(0.0, f64::max);
    let mte = enabled()
        .map(|s| s.joints()[j].error_rad.abs().to_degrees())
        .fold(0.0, f64::max);
    let rmste = rms(enabled().map(|s| s.joints()[j].error_rad.to_degrees()));
    (compliance, mte, rmste)
}

/// Acceptance 2, third part (002 sec. 4, Table 3): against the [`BANDS`], impedance mode lowers the nominal pressure and raises the joints' largest
/// compliance over tracking mode (`ku = 0`, the same law at the initial pressure), and the
/// tracking errors grow by no more than Table 3's (RMSTE 1.2 -> 1.8 deg hip, 1.8 -> 2.9 deg
/// knee: at most 1.61 times) and stay inside Table 3's impedance-mode figures (hip MTE 3.6,
/// RMSTE 1.8 deg; knee 5.9, 2.9), from the fourth second on.
#[test]
fn impedance_mode_raises_compliance_against_assisting_bands() {
    let mut tracking_sets = BANDS.to_vec();
    tracking_sets.extend(TRACKING_MODE);
    let tracking = run(&rig(&tracking_sets), LawKind::ImpedanceAan);
    let impedance = run(&rig(&BANDS), LawKind::ImpedanceAan);
    for (j, name) in ["hip", "knee"].iter().enumerate() {
        let (c0, mte0, rmste0) = table_3(&tracking, j);
        let (c1, mte1, rmste1) = table_3(&impedance, j);
        let lowest_p0 = impedance
            .iter()
            .map(|s| s.joints()[j].nominal_pressure_pa)
            .filter(|p| *p > 0.0)
            .fold(f64::INFINITY, f64::min);
        println!(
            "{name}: tracking mode MTE {mte0:.2} deg, RMSTE {rmste0:.2} deg, max compliance \
             {c0:.4} rad/(N m); impedance mode MTE {mte1:.2} deg, RMSTE {rmste1:.2} deg, max \
             compliance {c1:.4} rad/(N m), P0 down to {:.3} MPa",
            lowest_p0 * 1e-6
        );
        assert!(c1 > 1.1 * c0, "{name}: compliance {c0} -> {c1}");
        assert!(lowest_p0 < 0.23e6, "{name}: P0 {lowest_p0}");
        assert!(
            rmste1 <= 1.61 * rmste0,
            "{name}: RMSTE {rmste0} -> {rmste1}"
        );
        assert!(mte1 <= 1.64 * mte0, "{name}: MTE {mte0} -> {mte1}");
        let (mte_max, rmste_max) = if *name == "hip" {
            (3.6, 1.8)
        } else {
            (5.9, 2.9)
        };
        assert!(
            mte1 <= mte_max && rmste1 <= rmste_max,
            "{name}: MTE {mte1} deg, RMSTE {rmste1} deg (Table 3: {mte_max}, {rmste_max})"
        );
    }
}

//! Criterion benches of the control laws' `step`: `cargo bench -p exo-control --bench laws`.
//!
//! The budget for the ANN-UKF law (000_e3691d2c67c97e6f.txt) is < 30 us per cycle for
//! three axes; the paper reports 113 us mean on its Speedgoat target (Remark 3).
//!
//! The PD family of 004_1d319cf167602594.txt runs on `lift-3dof-pam` (three joints, its
//! declared model and actuator maps): `pd/<mode>_step_3_joints`.
//!
//! The zero-force laws of 001_39357a64c1087311.txt run on `upper-limb-5dof-torque` (five
//! joints, its declared model): `zero_force/<mode>_step_5_joints`, and the fuzzy inference
//! alone, `zero_force/fuzzy_inference`.
//!
//! The weight-support laws of 003_52d394c4a6614df2.txt run on `able-elbow` (one joint, its
//! declared model and cuff sensor): `weight_support/<mode>_step`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_control::fuzzy::FuzzyGainSchedule;
use exo_control::{
    AnnUkfAxis, AnnUkfConfig, AnnUkfLaw, ControlLaw, LawInput, LawOutput, Repetition, build_law,
};
use exo_rig::LawKind;

fn reference_deg(k: u64) -> f64 {
    17.5 + 12.5 * (2.0 * std::f64::consts::PI * 0.05 * k as f64 * 1e-3).sin()
}

/// A toy joint so that the filter runs its measurement update (an open-loop bench would
/// saturate the command and take the anti-windup path): `80 (1 - exp(-u / 6))` deg behind a
/// 2 ms lag, `u` in V.
fn plant_deg(theta_deg: f64, u_v: f64) -> f64 {
    theta_deg + (80.0 * (1.0 - (-u_v / 6.0).exp()) - theta_deg) * 0.5
}

fn ann_ukf(c: &mut Criterion) {
    let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(true));
    let mut k = 0u64;
    let mut theta = 0.0;
    c.bench_function("ann_ukf/axis_step", |b| {
        b.iter(|| {
            k += 1;
            let u = axis.step(black_box(reference_deg(k)), black_box(theta));
            theta = plant_deg(theta, u);
        })
    });
    assert!(!axis.fault());

    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml"),
        &[],
    )
    .expect("rig file");
    let mut law = AnnUkfLaw::new(&rig, true);
    let mut input = LawInput::new(rig.joints.len(), 1e-3);
    let mut output = LawOutput::default();
    let mut k = 0u64;
    let mut theta = [0.0f64; exo_rig::MAX_JOINTS];
    c.bench_function("ann_ukf/law_step_3_axes", |b| {
        b.iter(|| {
            k += 1;
            let n = input.joint_count;
            for (j, th) in theta.iter().enumerate().take(n) {
                input.reference[j].q_rad = reference_deg(k + 1000 * j as u64).to_radians();
                input.state[j].q_rad = th.to_radians();
            }
            law.step(black_box(&input), &mut output);
            for (th, effort) in theta.iter_mut().zip(&output.effort).take(n) {
                *th = plant_deg(*th, effort / 60_000.0);
            }
        })
    });
    assert!(!law.fault());
}

/// One step of each PD law along a lift (hip 0-70 deg, 8 s), the joints 0.5 deg behind.
fn pd_family(c: &mut Criterion) {
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml"),
        &[],
    )
    .expect("rig file");
    for kind in [
        LawKind::Pd,
        LawKind::PdGravity,
        LawKind::PdRobust,
        LawKind::PdAdaptiveGravity,
    ] {
        let mut law = build_law(kind, &rig).expect("the rig declares a model");
        let mut input = LawInput::new(rig.joints.len(), 0.005);
        let mut output = LawOutput::default();
        law.reset(&input, &output);
        let mut k = 0u64;
        c.bench_function(&format!("pd/{}_step_3_joints", kind.name()), |b| {
            b.iter(|| {
                k += 1;
                let phase = 2.0 * std::f64::consts::PI * (k % 1600) as f64 / 1600.0;
                let hip = 35f64.to_radians() * (1.0 - phase.cos());
                input.reference[2].q_rad = hip;
                input.reference[2].dq_rad_s = 35f64.to_radians() * phase.sin() * 0.785;
                for j in 0..3 {
                    input.state[j].q_rad = input.reference[j].q_rad - 0.5f64.to_radians();
                }
                law.step(black_box(&input), &mut output);
            })
        });
        black_box(output);
    }
}

/// The fuzzy schedule alone over a sweep of `e` and `ec`, and one step of each zero-force
/// law with the arm moving and a person pushing on every joint.
fn zero_force(c: &mut Criterion) {
    let schedule = FuzzyGainSchedule::paper(10.0, 20.0);
    let mut k = 0u64;
    c.bench_function("zero_force/fuzzy_inference", |b| {
        b.iter(|| {
            k += 1;
            let x = (k % 1000) as f64 / 1000.0;
            black_box(schedule.infer(black_box(24.0 * x - 12.0), black_box(30.0 - 60.0 * x)))
        })
    });
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-5dof-torque.toml"),
        &[],
    )
    .expect("rig file");
    for kind in [LawKind::ZeroForcePid, LawKind::FuzzyZeroForce] {
        let mut law = build_law(kind, &rig).expect("the rig declares a model and sensors");
        let mut input = LawInput::new(rig.joints.len(), 1e-3);
        let mut output = LawOutput::default();
        law.reset(&input, &output);
        let mut k = 0u64;
        c.bench_function(&format!("zero_force/{}_step_5_joints", kind.name()), |b| {
            b.iter(|| {
                k += 1;
                let phase = 2.0 * std::f64::consts::PI * (k % 2000) as f64 / 2000.0;
                for j in 0..input.joint_count {
                    input.state[j].q_rad = 0.3 * (phase + j as f64).sin();
                    input.state[j].dq_rad_s = 0.3 * std::f64::consts::PI * (phase + j as f64).cos();
                    input.state[j].torque_nm = 2.0 * (phase + 0.5 * j as f64).cos();
                }
                law.step(black_box(&input), &mut output);
            })
        });
        assert!(!law.fault());
        black_box(output);
    }
}

/// One step of each weight-support law with the forearm moving and the cuff loaded.
fn weight_support(c: &mut Criterion) {
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/able-elbow.toml"),
        &[],
    )
    .expect("rig file");
    for kind in [
        LawKind::Transparent,
        LawKind::WeightSupportBc,
        LawKind::WeightSupportFftf,
        LawKind::WeightSupportFfcm,
    ] {
        let mut law = build_law(kind, &rig).expect("the rig declares a model and a cuff sensor");
        let mut input = LawInput::new(1, 1e-3);
        let mut output = LawOutput::default();
        law.reset(&input, &output);
        let mut k = 0u64;
        c.bench_function(&format!("weight_support/{}_step", kind.name()), |b| {
            b.iter(|| {
                k += 1;
                let phase = 2.0 * std::f64::consts::PI * (k % 5000) as f64 / 5000.0;
                input.state[0].q_rad = -0.35 + 0.5 * phase.sin();
                input.state[0].dq_rad_s = 0.5 * phase.cos();
                input.state[0].interaction_nm = -3.0 + 0.2 * phase.cos();
                law.step(black_box(&input), &mut output);
            })
        });
        assert!(!law.fault());
        black_box(output);
    }
}

/// One step of impedance-aan on both joints of the gait orthosis, moving, muscles loaded.
fn impedance(c: &mut Criterion) {
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml"),
        &[],
    )
    .expect("rig file");
    let mut law = build_law(LawKind::ImpedanceAan, &rig).expect("the rig has load cells");
    let mut input = LawInput::new(2, 5e-3);
    let mut output = LawOutput::default();
    law.reset(&input, &output);
    let mut k = 0u64;
    c.bench_function("impedance/impedance-aan_step_2_joints", |b| {
        b.iter(|| {
            k += 1;
            let phase = 2.0 * std::f64::consts::PI * (k % 400) as f64 / 400.0;
            for j in 0..2 {
                input.state[j].q_rad = 0.25 * (phase + j as f64).sin();
                input.reference[j].q_rad = 0.25 * (phase + 0.1 + j as f64).sin();
                input.reference[j].dq_rad_s = 0.8 * (phase + 0.1 + j as f64).cos();
                // The gait repeats every 2 s: the learnt feed-forward runs too.
                input.reference[j].repetition = Repetition::at((k % 400) as f64 * 5e-3, 0.5);
                input.state[j].muscle_force_n = [600.0 + 50.0 * phase.sin(), 550.0];
            }
            law.step(black_box(&input), &mut output);
        })
    });
    assert!(!law.fault());
    black_box(output);
}

criterion_group!(
    benches,
    ann_ukf,
    pd_family,
    zero_force,
    weight_support,
    impedance
);
criterion_main!(benches);

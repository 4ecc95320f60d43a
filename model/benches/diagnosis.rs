//! Timing of the residual diagnosis (`exo_model::diagnosis::diagnose`) on 10^5 samples at
//! 1 kHz: one joint with a declared inertia, gravity and viscous model and an undeclared
//! Coulomb friction; joint 4 of a 7-joint record of the Franka Emika Panda's chain
//! (`config/models/franka-panda.toml`) against the held chain, with the same undeclared
//! friction; and all 7 joints of that record (`diagnose_joints`), each joint's torque with
//! its own undeclared friction: `cargo bench -p exo-model --bench diagnosis`.

use std::f64::consts::TAU;
use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_model::any_chain::declared_chains;
use exo_model::diagnosis::{
    ChainModel, DiagnosisSpec, Effect, JointRun, Preparation, Record, SearchSettings, diagnose,
    diagnose_joints,
};

const SAMPLES: usize = 100_000;

/// A deterministic noise in [-0.5, 0.5).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// Joint `j`'s position at `t`: three sines of its own.
fn position(j: usize, t: f64) -> f64 {
    let f = [0.11, 0.29, 0.53].map(|f| f * (1.0 + 0.13 * j as f64));
    0.3 * (TAU * f[0] * t).sin()
        + 0.15 * (TAU * f[1] * t + j as f64).sin()
        + 0.05 * (TAU * f[2] * t).cos()
}

fn spec(declared: &[Effect], chain: Option<ChainModel>, joint: usize) -> DiagnosisSpec {
    DiagnosisSpec {
        declared: declared.to_vec(),
        fixed: Vec::new(),
        chain,
        joint,
        preparation: Preparation {
            cutoff_hz: None,
            holdout_fraction: 0.3,
        },
        search: SearchSettings::default(),
    }
}

fn one_joint() -> Record {
    let mut noise = Noise(1);
    let t_s: Vec<f64> = (0..SAMPLES).map(|i| i as f64 * 0.001).collect();
    let q: Vec<f64> = t_s.iter().map(|t| position(0, *t)).collect();
    let h = 1e-4;
    let target = t_s
        .iter()
        .zip(&q)
        .map(|(t, q)| {
            let dq = (position(0, t + h) - position(0, t - h)) / (2.0 * h);
            let ddq = (position(0, t + h) - 2.0 * q + position(0, t - h)) / (h * h);
            0.1 * ddq + 3.0 * q.cos() + 0.5 * dq + 0.4 * (dq / 0.01).tanh() + 0.05 * noise.next()
        })
        .collect();
    Record {
        name: "one joint".into(),
        t_s,
        target,
        q: vec![q],
        dq: None,
        ddq: None,
    }
}

/// The Panda's 7 joints moving at once, and one record per joint whose target is that
/// joint's torque: the chain's, a viscous friction of 0.2 N m s/rad and an undeclared
/// Coulomb friction of 0.6 N m, with noise. Joint 4's record is the single-joint case.
fn panda() -> (Vec<Record>, ChainModel) {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/models/franka-panda.toml");
    let model = exo_rig::load_model_file(&file).expect("the Panda's model file");
    let (chain, unit_payload) = declared_chains(&model).expect("a chain");
    // Joint 4 keeps the noise it had when it was the only joint benchmarked.
    let mut noise: Vec<Noise> = (0..7)
        .map(|j| Noise(if j == 3 { 2 } else { 100 + j as u64 }))
        .collect();
    let t_s: Vec<f64> = (0..SAMPLES).map(|i| i as f64 * 0.001).collect();
    let q: Vec<Vec<f64>> = (0..7)
        .map(|j| t_s.iter().map(|t| position(j, *t)).collect())
        .collect();
    let h = 1e-4;
    let mut bias = [0.0; 7];
    let mut inertial = [0.0; 7];
    let mut targets: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(SAMPLES)).collect();
    for &t in &t_s {
        let qv: Vec<f64> = (0..7).map(|j| position(j, t)).collect();
        let dq: Vec<f64> = (0..7)
            .map(|j| (position(j, t + h) - position(j, t - h)) / (2.0 * h))
            .collect();
        let ddq: Vec<f64> = (0..7)
            .map(|j| (position(j, t + h) - 2.0 * qv[j] + position(j, t - h)) / (h * h))
            .collect();
        chain.bias_into(&qv, &dq, &mut bias);
        chain.inertial_into(&qv, &ddq, &mut inertial);
        for j in 0..7 {
            targets[j].push(
                bias[j]
                    + inertial[j]
                    + 0.2 * dq[j]
                    + 0.6 * (dq[j] / 0.01).tanh()
                    + 0.05 * noise[j].next(),
            );
        }
    }
    let records = targets
        .into_iter()
        .enumerate()
        .map(|(j, target)| Record {
            name: format!("panda joint {}", j + 1),
            t_s: t_s.clone(),
            target,
            q: q.clone(),
            dq: None,
            ddq: None,
        })
        .collect();
    (
        records,
        ChainModel {
            chain,
            unit_payload,
        },
    )
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("diagnosis");
    group.sample_size(10);
    let record = one_joint();
    let single = spec(
        &[Effect::Inertia, Effect::Gravity, Effect::ViscousFriction],
        None,
        0,
    );
    group.bench_function("one_joint_1e5_samples", |b| {
        b.iter(|| black_box(diagnose(&single, &record, None).unwrap()))
    });
    let (records, chain) = panda();
    let seven = spec(
        &[Effect::RigidBody, Effect::ViscousFriction],
        Some(chain),
        3,
    );
    group.bench_function("panda_joint4_of_7_1e5_samples", |b| {
        b.iter(|| black_box(diagnose(&seven, &records[3], None).unwrap()))
    });
    let runs: Vec<JointRun> = records
        .iter()
        .enumerate()
        .map(|(joint, fit)| JointRun {
            joint,
            fit,
            validate: None,
        })
        .collect();
    group.bench_function("panda_all_7_joints_1e5_samples", |b| {
        b.iter(|| {
            for d in diagnose_joints(&seven, &runs) {
                black_box(d.unwrap());
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Timing of the Levenberg-Marquardt fits (`exo_model::lm`): 003_52d394c4a6614df2.txt
//! eq. (5), the weight model `m_eq g cos(q + phi) / cos(phi)` of 20 000 samples at rest
//! (2 parameters, as `exoctl model weight` fits it), and 002's 3-4-1 torque network on
//! 2 000 examples (21 weights, 4 starts, as `exoctl model torque-net` trains it):
//! `cargo bench -p exo-model --bench nonlinear_fits`.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_model::lm::{LeastSquares, LmSettings, levenberg_marquardt};
use exo_model::torque_net::{TorqueExample, TrainSettings, train};

/// The weight model's postures: angle from the horizontal (rad) and cuff force (N).
struct Postures {
    angle_rad: Vec<f64>,
    force_n: Vec<f64>,
}

impl LeastSquares for Postures {
    fn residual_count(&self) -> usize {
        self.force_n.len()
    }

    fn residuals(&self, p: &[f64], r: &mut [f64]) {
        for ((r, f), q) in r.iter_mut().zip(&self.force_n).zip(&self.angle_rad) {
            *r = f - p[0] * 9.81 * (q + p[1]).cos() / p[1].cos();
        }
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("lm");
    // 20 postures over the elbow's range, 1 000 samples each, a little noise.
    let angle_rad: Vec<f64> = (0..20_000)
        .map(|i| (-85.0 + 125.0 * (i / 1000) as f64 / 19.0_f64).to_radians())
        .collect();
    let force_n = angle_rad
        .iter()
        .enumerate()
        .map(|(i, q)| {
            1.93 * 9.81 * (q + 0.21).cos() / 0.21f64.cos() + 0.05 * (i as f64 * 0.7).sin()
        })
        .collect();
    let postures = Postures { angle_rad, force_n };
    group.bench_function("weight_model_eq5_20k_samples", |b| {
        b.iter(|| {
            black_box(levenberg_marquardt(
                &postures,
                &[1.0, 0.0],
                LmSettings::default(),
            ))
        })
    });
    let examples: Vec<TorqueExample> = (0..2000)
        .map(|i| {
            let t = i as f64 * 0.005;
            let (q, dq, ddq) = (
                20.0 * (TAU * 0.5 * t).sin(),
                20.0 * TAU * 0.5 * (TAU * 0.5 * t).cos(),
                -20.0 * (TAU * 0.5).powi(2) * (TAU * 0.5 * t).sin(),
            );
            TorqueExample {
                x: [q, dq, ddq],
                target: 3.0 * q.to_radians().sin() + 0.01 * dq + 0.001 * ddq,
            }
        })
        .collect();
    group.sample_size(10);
    group.bench_function("torque_net_3_4_1_2k_examples", |b| {
        b.iter(|| black_box(train(&examples, TrainSettings::default())))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

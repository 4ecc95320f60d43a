//! Timing of the 5-DOF arm's dynamics (`exo_model::rigs::arm_5dof`):
//! `cargo bench -p exo-model --bench dynamics`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_model::chain::JointVector;
use exo_model::friction::JointFriction;
use exo_model::integrate::{ChainState, Rk4};
use exo_model::rigs;

fn dynamics(c: &mut Criterion) {
    let arm = rigs::arm_5dof();
    let q = JointVector::<5>::from([0.4, -0.6, 0.8, 1.0, -0.5]);
    let dq = JointVector::<5>::from([1.5, -1.0, 2.0, -2.5, 3.0]);
    let ddq = JointVector::<5>::from([3.0, -2.0, 5.0, 1.0, -4.0]);
    let tau = arm.inverse_dynamics(&q, &dq, &ddq);
    c.bench_function("arm_5dof/inverse_dynamics (RNEA)", |b| {
        b.iter(|| arm.inverse_dynamics(black_box(&q), black_box(&dq), black_box(&ddq)))
    });
    c.bench_function("arm_5dof/mass_matrix (CRBA)", |b| {
        b.iter(|| arm.mass_matrix(black_box(&q)))
    });
    c.bench_function("arm_5dof/forward_dynamics (CRBA + RNEA + Cholesky)", |b| {
        b.iter(|| arm.forward_dynamics(black_box(&q), black_box(&dq), black_box(&tau)))
    });
    let integrator = Rk4::new(1e-3, 1);
    let friction = [JointFriction::NONE; 5];
    c.bench_function("arm_5dof/rk4_step (1 substep)", |b| {
        b.iter(|| {
            let mut state = ChainState { q, dq };
            integrator.step(&arm, &friction, &mut state, black_box(&tau));
            state
        })
    });
}

criterion_group!(benches, dynamics);
criterion_main!(benches);

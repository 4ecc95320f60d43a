//! Timing of rigid-body identification (`exo_model::regressor`, `exo_model::base_params`):
//! the regressor of 10^5 samples of the 5-DOF arm and of a 7-link chain (beside the
//! Newton-Euler torques of the same samples, for scale), and the weighted least-squares
//! fit of 10^5 samples of each: `cargo bench -p exo-model --bench identification`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_model::any_chain::AnyChain;
use exo_model::base_params::BaseModel;
use exo_model::chain::{JointVector, Link, RigidChain};
use exo_model::mdh::MdhJoint;
use exo_model::motion::Motion;
use exo_model::regressor::{FrictionColumns, Regressor};
use exo_model::rigs;
use exo_model::with_chain;
use nalgebra::{Matrix3, Vector3};

/// Samples per run.
const SAMPLES: usize = 100_000;

/// The 5-DOF arm with a two-link wrist of chosen, plausible links added: 7 links.
fn seven_links() -> RigidChain<7> {
    let arm = rigs::arm_5dof();
    let extra = |alpha_rad: f64, a_m: f64| Link {
        joint: MdhJoint {
            alpha_rad,
            a_m,
            d_m: 0.05,
            theta_offset_rad: 0.3,
            revolute: true,
        },
        mass_kg: 0.4,
        com_m: Vector3::new(0.02, 0.01, 0.03),
        inertia_com_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.001, 0.002, 0.0015)),
    };
    let l = arm.links;
    RigidChain::new(
        [
            l[0],
            l[1],
            l[2],
            l[3],
            l[4],
            extra(1.2, 0.1),
            extra(-0.7, 0.05),
        ],
        arm.base_rotation,
        arm.gravity_m_s2,
    )
}

/// `SAMPLES` states with every value uniform in [-1, 1) (an LCG: no rand crate), and
/// torques of the chain plus a little pseudo-noise.
fn data<const N: usize>(chain: &RigidChain<N>) -> (Motion, Vec<f64>) {
    let mut state = 12_345_u64;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let mut motion = Motion::new(N);
    let mut tau = Vec::with_capacity(SAMPLES * N);
    for _ in 0..SAMPLES {
        let q = JointVector::<N>::from_fn(|_, _| uniform());
        let dq = JointVector::<N>::from_fn(|_, _| uniform());
        let ddq = JointVector::<N>::from_fn(|_, _| uniform());
        motion.push(q.as_slice(), dq.as_slice(), ddq.as_slice());
        let t = chain.inverse_dynamics(&q, &dq, &ddq);
        tau.extend(t.iter().map(|v| v + 0.01 * uniform()));
    }
    (motion, tau)
}

fn bench_chain<const N: usize>(c: &mut Criterion, name: &str, chain: RigidChain<N>) {
    let (motion, tau) = data(&chain);
    let any = AnyChain::new(&chain.links, &chain.base_rotation, &chain.gravity_m_s2).unwrap();
    let regressor = Regressor::new(any, FrictionColumns::viscous_coulomb(0.02));
    let model = BaseModel::new(regressor.clone(), 1);
    let mut y = vec![0.0; N * regressor.columns()];
    c.bench_function(&format!("{name}/regressor x 1e5 samples"), |b| {
        b.iter(|| {
            for k in 0..motion.len() {
                regressor.standard_into(motion.q(k), motion.dq(k), motion.ddq(k), &mut y);
                black_box(&y);
            }
        })
    });
    c.bench_function(
        &format!("{name}/inverse_dynamics (RNEA) x 1e5 samples"),
        |b| {
            b.iter(|| {
                with_chain!(regressor.chain(), chain => {
                    for k in 0..motion.len() {
                        let v = |s: &[f64]| JointVector::from_fn(|i, _| s[i]);
                        black_box(chain.inverse_dynamics(
                            &v(motion.q(k)),
                            &v(motion.dq(k)),
                            &v(motion.ddq(k)),
                        ));
                    }
                })
            })
        },
    );
    c.bench_function(
        &format!(
            "{name}/WLS fit x 1e5 samples ({} base parameters)",
            model.rank()
        ),
        |b| b.iter(|| model.fit(black_box(&motion), black_box(&tau)).unwrap()),
    );
}

fn identification(c: &mut Criterion) {
    bench_chain(c, "arm_5dof", rigs::arm_5dof());
    bench_chain(c, "7 links", seven_links());
}

criterion_group! {
    name = benches;
    // An iteration takes 0.1 to 1 s: ten samples are enough and keep the run short.
    config = Criterion::default().sample_size(10);
    targets = identification
}
criterion_main!(benches);

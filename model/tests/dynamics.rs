//! Acceptance tests of the rigid-chain dynamics (`exo_model::chain`) against the papers'
//! closed forms and against each other. Run with `--nocapture` to see the measured numbers.

use exo_model::chain::{JointMatrix, JointVector, RigidChain};
use exo_model::friction::JointFriction;
use exo_model::integrate::{ChainState, Rk4};
use exo_model::mdh;
use exo_model::rigs::{
    self, BK_GAIT_L1_M, BK_GAIT_L2_M, BK_GAIT_LC1_M, BK_GAIT_LC2_M, BK_GAIT_M1_KG, BK_GAIT_M2_KG,
    RIG_GRAVITY_M_S2,
};
use nalgebra::{Matrix2, Rotation3, Unit, Vector2, Vector3};

#[global_allocator]
static GLOBAL: exo_tests::alloc::CountingAllocator = exo_tests::alloc::CountingAllocator;

/// SplitMix64: a small deterministic generator, so the tests need no `rand` crate.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }

    fn vector<const N: usize>(&mut self, amplitude: f64) -> JointVector<N> {
        JointVector::<N>::from_fn(|_, _| self.uniform(-amplitude, amplitude))
    }
}

/// `002_c170167d71e28068.txt` eq. (1), written out term by term, plus the in-plane link
/// inertias `izz1`, `izz2` about the centres of mass that the paper's point-mass form omits
/// (`h11 += I1 + I2`, `h12 += I2`, `h22 += I2`; both zero gives the paper's form exactly).
///
/// The paper prints `G_1 = (m1 lc1 + m2 l1) g cos q1 + m2 lc2 cos(q1 + q2)`; the second term
/// lacks its `g` (a typo: `G_2` has it and the units demand it), restored here.
fn closed_form_002(
    q: &Vector2<f64>,
    dq: &Vector2<f64>,
    ddq: &Vector2<f64>,
    izz1: f64,
    izz2: f64,
) -> Vector2<f64> {
    let (m1, m2, l1, lc1, lc2, g) = (
        BK_GAIT_M1_KG,
        BK_GAIT_M2_KG,
        BK_GAIT_L1_M,
        BK_GAIT_LC1_M,
        BK_GAIT_LC2_M,
        RIG_GRAVITY_M_S2,
    );
    let (t1, t2) = (q[0], q[1]);
    let (d1, d2) = (dq[0], dq[1]);
    let h11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * t2.cos()) + izz1 + izz2;
    let h12 = m2 * (lc2 * lc2 + l1 * lc2 * t2.cos()) + izz2;
    let h22 = m2 * lc2 * lc2 + izz2;
    let h = Matrix2::new(h11, h12, h12, h22);
    let v = Vector2::new(
        -m2 * l1 * lc2 * d2 * (2.0 * d1 + d2) * t2.sin(),
        m2 * l1 * lc2 * t2.sin() * d1 * d1,
    );
    let gv = Vector2::new(
        (m1 * lc1 + m2 * l1) * g * t1.cos() + m2 * g * lc2 * (t1 + t2).cos(),
        m2 * g * lc2 * (t1 + t2).cos(),
    );
    h * ddq + v + gv
}

#[test]
fn newton_euler_matches_closed_form_of_002_eq1() {
    let mut rng = Rng(1);
    let izz1 = BK_GAIT_M1_KG * BK_GAIT_L1_M * BK_GAIT_L1_M / 12.0;
    let izz2 = BK_GAIT_M2_KG * BK_GAIT_L2_M * BK_GAIT_L2_M / 12.0;
    let cases = [
        (rigs::bk_gait_leg_point_mass(), 0.0, 0.0),
        (rigs::bk_gait_leg(), izz1, izz2),
    ];
    for (chain, i1, i2) in &cases {
        let mut worst = 0.0f64;
        for _ in 0..100 {
            let q = rng.vector::<2>(std::f64::consts::PI);
            let dq = rng.vector::<2>(5.0);
            let ddq = rng.vector::<2>(20.0);
            let tau = chain.inverse_dynamics(&q, &dq, &ddq);
            let expected = closed_form_002(&q, &dq, &ddq, *i1, *i2);
            worst = worst.max((tau - expected).amax());
        }
        println!("RNEA vs 002 eq. (1), Izz = ({i1:.4}, {i2:.4}): max |error| = {worst:.3e} N m");
        assert!(worst < 1e-9, "max error {worst:e} N m");
    }
}

#[test]
fn forward_kinematics_of_the_planar_leg() {
    let chain = rigs::bk_gait_leg();
    let q = [0.3, -0.7];
    let (_, p) = mdh::end_pose(&chain.base_rotation, &chain.joints(), &q);
    // The knee frame is at the knee: x = l1 cos q1, y = l1 sin q1.
    assert!(
        (p - Vector3::new(
            BK_GAIT_L1_M * 0.3f64.cos(),
            BK_GAIT_L1_M * 0.3f64.sin(),
            0.0
        ))
        .norm()
            < 1e-15
    );
    let coms = chain.com_positions(&JointVector::<2>::new(q[0], q[1]));
    let shank = Vector3::new(
        BK_GAIT_L1_M * q[0].cos() + BK_GAIT_LC2_M * (q[0] + q[1]).cos(),
        BK_GAIT_L1_M * q[0].sin() + BK_GAIT_LC2_M * (q[0] + q[1]).sin(),
        0.0,
    );
    assert!((coms[1] - shank).norm() < 1e-15);
}

#[test]
fn forward_kinematics_of_the_arm_matches_001_eq2() {
    // 001_39357a64c1087311.txt eq. (2): the wrist position as a sum of three offsets.
    let chain = rigs::arm_5dof();
    let j = rigs::arm_5dof_joints();
    let mut rng = Rng(7);
    for _ in 0..20 {
        let q = rng.vector::<5>(1.5);
        let (_, p) = mdh::end_pose(&chain.base_rotation, &j, q.as_slice());
        let rx = |a: f64| Rotation3::from_axis_angle(&Vector3::x_axis(), a).into_inner();
        let rz = |t: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), t).into_inner();
        let th = |i: usize| q[i] + j[i].theta_offset_rad;
        let r2 =
            chain.base_rotation * rx(j[0].alpha_rad) * rz(th(0)) * rx(j[1].alpha_rad) * rz(th(1));
        let r3 = r2 * rx(j[2].alpha_rad) * rz(th(2));
        let r4 = r3 * rz(th(3));
        let a2 = j[2].alpha_rad;
        let expected = r2 * Vector3::new(0.0, -a2.sin() * j[2].d_m, a2.cos() * j[2].d_m)
            + r3 * Vector3::new(j[3].a_m, 0.0, 0.0)
            + r4 * Vector3::new(0.0, j[4].d_m, 0.0);
        assert!((p - expected).norm() < 1e-14, "{p} vs {expected}");
    }
}

/// Random states of the 5-DOF arm: q within +/-1.5 rad, dq +/-3 rad/s, ddq +/-10 rad/s^2.
fn arm_states(seed: u64, count: usize) -> Vec<(JointVector<5>, JointVector<5>, JointVector<5>)> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|_| (rng.vector(1.5), rng.vector(3.0), rng.vector(10.0)))
        .collect()
}

#[test]
fn rnea_equals_crba_plus_bias_and_forward_inverts_inverse_on_5dof() {
    let chain = rigs::arm_5dof();
    let (mut worst_id, mut worst_fd) = (0.0f64, 0.0f64);
    for (q, dq, ddq) in arm_states(2, 200) {
        let tau = chain.inverse_dynamics(&q, &dq, &ddq);
        let via_crba = chain.mass_matrix(&q) * ddq + chain.bias(&q, &dq);
        worst_id = worst_id.max((tau - via_crba).amax());
        let ddq_back = chain
            .forward_dynamics(&q, &dq, &tau)
            .expect("M positive definite");
        worst_fd = worst_fd.max((ddq_back - ddq).amax());
        // bias splits into Coriolis/centrifugal plus gravity, and the rest is M ddq.
        let split = chain.coriolis(&q, &dq) + chain.gravity(&q);
        assert!((split - chain.bias(&q, &dq)).amax() < 1e-12);
        let inertial = chain.inertial(&q, &ddq);
        assert!((inertial - chain.mass_matrix(&q) * ddq).amax() < 1e-9);
    }
    println!("5-DOF: max |RNEA - (M ddq + bias)| = {worst_id:.3e} N m");
    println!("5-DOF: max |FD(ID(ddq)) - ddq| = {worst_fd:.3e} rad/s^2");
    assert!(worst_id < 1e-9);
    assert!(worst_fd < 1e-9);
}

#[test]
fn kinetic_energy_equals_quadratic_form_and_gravity_is_potential_gradient() {
    let chain = rigs::arm_5dof();
    for (q, dq, _) in arm_states(3, 50) {
        let ke = chain.kinetic_energy(&q, &dq);
        let quad = 0.5 * dq.dot(&(chain.mass_matrix(&q) * dq));
        assert!((ke - quad).abs() < 1e-12 * (1.0 + ke), "{ke} vs {quad}");
        let g = chain.gravity(&q);
        let h = 1e-6;
        for i in 0..5 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let grad = (chain.potential_energy(&qp) - chain.potential_energy(&qm)) / (2.0 * h);
            assert!(
                (grad - g[i]).abs() < 1e-7,
                "joint {i}: dV/dq {grad} vs G {}",
                g[i]
            );
        }
    }
}

fn assert_spd<const N: usize>(m: &JointMatrix<N>) -> (f64, f64) {
    assert!(
        (m - m.transpose()).amax() < 1e-15 * (1.0 + m.amax()),
        "not symmetric: {m}"
    );
    assert!(m.cholesky().is_some(), "Cholesky failed: {m}");
    let eig = nalgebra::DMatrix::from_column_slice(N, N, m.as_slice())
        .symmetric_eigen()
        .eigenvalues;
    (eig.min(), eig.max())
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (q, _, _) in arm_states(4, 500) {
        let (a, b) = assert_spd(&rigs::arm_5dof().mass_matrix(&q));
        lo = lo.min(a);
        hi = hi.max(b);
    }
    println!("5-DOF M eigenvalues over 500 states: [{lo:.4e}, {hi:.4e}] kg m^2");
    assert!(lo > 0.0);
    let mut rng = Rng(5);
    for _ in 0..200 {
        let q = rng.vector::<2>(std::f64::consts::PI);
        let (a, _) = assert_spd(&rigs::bk_gait_leg().mass_matrix(&q));
        assert!(a > 0.0);
        let (a, _) = assert_spd(&rigs::bk_gait_leg_point_mass().mass_matrix(&q));
        assert!(a > 0.0);
    }
}

/// Free swing (zero torque, no friction) for `seconds`; returns the largest `|E - E0|`
/// relative to `|E0|` and relative to the largest kinetic energy reached (the energy that
/// sloshes between kinetic and potential, independent of the potential's zero).
fn energy_drift<const N: usize>(
    chain: &RigidChain<N>,
    q0: JointVector<N>,
    dq0: JointVector<N>,
    integrator: Rk4,
    seconds: f64,
) -> (f64, f64) {
    let mut state = ChainState { q: q0, dq: dq0 };
    let e0 = chain.total_energy(&q0, &dq0);
    let friction = [JointFriction::NONE; N];
    let tau = JointVector::<N>::zeros();
    let steps = (seconds / integrator.dt_s).round() as usize;
    let (mut worst, mut ke_max) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        integrator
            .step(chain, &friction, &mut state, &tau)
            .expect("integrates");
        worst = worst.max((chain.total_energy(&state.q, &state.dq) - e0).abs());
        ke_max = ke_max.max(chain.kinetic_energy(&state.q, &state.dq));
    }
    (worst / e0.abs(), worst / ke_max)
}

#[test]
fn energy_is_conserved_in_free_swing() {
    let integrator = Rk4::new(1e-3, 2);
    let (leg_e0, leg_ke) = energy_drift(
        &rigs::bk_gait_leg(),
        JointVector::<2>::new(0.3, 1.0),
        JointVector::<2>::new(2.0, -3.0),
        integrator,
        10.0,
    );
    println!("2-link leg, 10 s, RK4 1 ms x 2: drift {leg_e0:.3e} of |E0|, {leg_ke:.3e} of max KE");
    let (arm_e0, arm_ke) = energy_drift(
        &rigs::arm_5dof(),
        JointVector::<5>::from([0.4, -0.6, 0.8, 1.0, -0.5]),
        JointVector::<5>::from([1.5, -1.0, 2.0, -2.5, 3.0]),
        integrator,
        10.0,
    );
    println!("5-DOF arm, 10 s, RK4 1 ms x 2: drift {arm_e0:.3e} of |E0|, {arm_ke:.3e} of max KE");
    for drift in [leg_e0, leg_ke, arm_e0, arm_ke] {
        assert!(drift < 1e-6, "relative energy drift {drift:e}");
    }
}

#[test]
fn friction_dissipates_energy() {
    let chain = rigs::arm_5dof();
    let friction = [JointFriction {
        viscous_nm_s_per_rad: 0.05,
        coulomb_nm: 0.2,
        static_nm: 0.3,
        stribeck_velocity_rad_s: 0.1,
        smoothing_velocity_rad_s: 0.05,
    }; 5];
    let mut state = ChainState {
        q: JointVector::<5>::from([0.4, -0.6, 0.8, 1.0, -0.5]),
        dq: JointVector::<5>::from([1.5, -1.0, 2.0, -2.5, 3.0]),
    };
    let integrator = Rk4::new(1e-3, 4);
    let mut energy = chain.total_energy(&state.q, &state.dq);
    for _ in 0..2000 {
        integrator
            .step(&chain, &friction, &mut state, &JointVector::<5>::zeros())
            .expect("integrates");
        let e = chain.total_energy(&state.q, &state.dq);
        assert!(e <= energy + 1e-9, "energy rose from {energy} to {e}");
        energy = e;
    }
}

#[test]
fn rotating_base_and_gravity_together_leaves_torques_unchanged() {
    let arm = rigs::arm_5dof();
    let axis = Unit::new_normalize(Vector3::new(0.3, -0.8, 0.5));
    let r = Rotation3::from_axis_angle(&axis, 1.1).into_inner();
    let mut rotated = arm.clone();
    rotated.base_rotation = r * arm.base_rotation;
    rotated.gravity_m_s2 = r * arm.gravity_m_s2;
    let mut worst = 0.0f64;
    for (q, dq, ddq) in arm_states(6, 100) {
        let a = arm.inverse_dynamics(&q, &dq, &ddq);
        let b = rotated.inverse_dynamics(&q, &dq, &ddq);
        worst = worst.max((a - b).amax());
        assert!((arm.potential_energy(&q) - rotated.potential_energy(&q)).abs() < 1e-12);
        assert!((arm.mass_matrix(&q) - rotated.mass_matrix(&q)).amax() < 1e-12);
    }
    println!("rotated base: max torque difference {worst:.3e} N m");
    assert!(worst < 1e-12);
    // Rotating gravity alone does change the torques (the test can fail).
    let mut tilted = arm.clone();
    tilted.gravity_m_s2 = r * arm.gravity_m_s2;
    let q = JointVector::<5>::from([0.4, -0.6, 0.8, 1.0, -0.5]);
    assert!((tilted.gravity(&q) - arm.gravity(&q)).amax() > 0.1);
}

#[test]
fn stribeck_curve_by_hand() {
    let f = JointFriction {
        viscous_nm_s_per_rad: 0.1,
        coulomb_nm: 1.0,
        static_nm: 1.5,
        stribeck_velocity_rad_s: 0.2,
        smoothing_velocity_rad_s: 0.01,
    };
    // v = 0.2 = v_s: 0.02 + (1 + 0.5 e^-1) tanh(20) = 0.02 + 1.183940 (tanh(20) = 1 - 8.5e-18)
    let cases = [
        (0.0, 0.0),
        (0.2, 0.02 + 1.0 + 0.5 * (-1.0f64).exp()),
        (-0.2, -(0.02 + 1.0 + 0.5 * (-1.0f64).exp())),
        // v = 0.4 = 2 v_s: 0.04 + 1 + 0.5 e^-4
        (0.4, 0.04 + 1.0 + 0.5 * (-4.0f64).exp()),
        // v = 2: Stribeck term 0.5 e^-100 gone: 0.2 + 1
        (2.0, 1.2),
        // v = v_eps = 0.01: 0.001 + (1 + 0.5 e^-0.0025) tanh(1)
        (
            0.01,
            0.001 + (1.0 + 0.5 * (-0.0025f64).exp()) * 1.0f64.tanh(),
        ),
    ];
    for (v, expected) in cases {
        let got = f.torque_nm(v);
        assert!((got - expected).abs() < 1e-12, "v {v}: {got} vs {expected}");
    }
    // Literal hand values to 6 digits.
    assert!((f.torque_nm(0.2) - 1.203_940).abs() < 1e-6);
    assert!((f.torque_nm(0.4) - 1.049_158).abs() < 1e-6);
    assert!((f.torque_nm(0.01) - 1.142_440).abs() < 1e-6);
    // Peak near breakaway exceeds the Coulomb level, then it falls (the Stribeck dip).
    assert!(f.torque_nm(0.05) > f.torque_nm(0.4));
    // Zero is off; smoothing 0 is sign().
    assert_eq!(JointFriction::NONE.torque_nm(3.0), 0.0);
    let hard = JointFriction {
        coulomb_nm: 2.0,
        ..JointFriction::NONE
    };
    assert_eq!(hard.torque_nm(1e-9), 2.0);
    assert_eq!(hard.torque_nm(-1e-9), -2.0);
    assert_eq!(hard.torque_nm(0.0), 0.0);
}

#[test]
fn dynamics_calls_do_not_allocate() {
    assert!(exo_tests::alloc::counter_works());
    let arm = rigs::arm_5dof();
    let leg = rigs::bk_gait_leg();
    let states = arm_states(8, 10);
    let integrator = Rk4::new(1e-3, 2);
    let friction = [JointFriction::NONE; 5];
    let count = exo_tests::alloc::allocations_during(|| {
        for (q, dq, ddq) in &states {
            let tau = arm.inverse_dynamics(q, dq, ddq);
            let ddq2 = arm.forward_dynamics(q, dq, &tau);
            std::hint::black_box((tau, ddq2));
            std::hint::black_box(arm.mass_matrix(q));
            std::hint::black_box(arm.kinetic_energy(q, dq) + arm.potential_energy(q));
            let mut state = ChainState { q: *q, dq: *dq };
            integrator.step(&arm, &friction, &mut state, &tau);
            std::hint::black_box(state);
            let q2 = JointVector::<2>::new(q[0], q[1]);
            std::hint::black_box(leg.inverse_dynamics(&q2, &q2, &q2));
        }
    });
    assert_eq!(count, 0);
}

//! Fixed-step integration of `q, dq` under [`RigidChain::forward_dynamics`].
//!
//! The method is classical fourth-order Runge-Kutta (RK4) with `substeps` equal substeps per
//! call. Why RK4 and not semi-implicit (symplectic) Euler: the chain's Hamiltonian is not
//! separable (`M` depends on `q`), so semi-implicit Euler in `(q, dq)` is not symplectic and
//! in any case its energy error is first order in the step (an oscillation of relative size
//! about `omega dt`, 1e-3 at 1 kHz), four orders above the 1e-6 budget of the energy test.
//! RK4's local error is `O(dt^5)`: with 1 ms steps of 2 substeps on the rigs of
//! [`crate::rigs`] the measured energy drift over 10 s of free swing is 8e-9 (2-link leg) and
//! 5e-8 (5-DOF arm) of the initial energy (`model/tests/dynamics.rs`). Four dynamics evaluations per substep cost a few microseconds
//! for 5 links. Torque is held constant over a call (zero-order hold, as a controller
//! applies it); friction is evaluated inside every stage.

use crate::chain::{JointVector, RigidChain};
use crate::friction::JointFriction;

/// Fixed-step RK4 integrator of a [`RigidChain`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4 {
    /// Duration of one call of [`Rk4::step`], s.
    pub dt_s: f64,
    /// Equal RK4 substeps per call (at least 1).
    pub substeps: u32,
}

/// Joint positions (rad) and velocities (rad/s) of a chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainState<const N: usize> {
    /// Joint positions, rad (m for prismatic joints).
    pub q: JointVector<N>,
    /// Joint velocities, rad/s (m/s for prismatic joints).
    pub dq: JointVector<N>,
}

impl Rk4 {
    /// An integrator advancing `dt_s` seconds per call in `substeps` substeps (0 is taken as 1).
    pub fn new(dt_s: f64, substeps: u32) -> Self {
        Rk4 {
            dt_s,
            substeps: substeps.max(1),
        }
    }

    /// Advance `state` by `dt_s` under joint torques `tau` (N m, held constant) minus joint
    /// friction `friction` (per joint; [`JointFriction::NONE`] for none). Returns `None`, and
    /// leaves `state` partly advanced, only if the mass matrix is not positive definite.
    /// Does not allocate.
    pub fn step<const N: usize>(
        &self,
        chain: &RigidChain<N>,
        friction: &[JointFriction; N],
        state: &mut ChainState<N>,
        tau: &JointVector<N>,
    ) -> Option<()> {
        let substeps = self.substeps.max(1);
        let h = self.dt_s / f64::from(substeps);
        let applied = |_: &JointVector<N>, dq: &JointVector<N>, _: f64| {
            let mut applied = *tau;
            for i in 0..N {
                applied[i] -= friction[i].torque_nm(dq[i]);
            }
            applied
        };
        for _ in 0..substeps {
            rk4_substep(chain, state, h, applied)?;
        }
        Some(())
    }
}

/// One classical RK4 step of length `h_s` of `M(q) ddq + H + G = tau(q, dq, t)`, where
/// `torque(q, dq, t)` gives the applied joint torques (N m) at a stage's state and its time
/// `t` from the start of the step (0, `h/2` or `h`), re-evaluated at each of the four stages.
/// Returns `None`, leaving `state` unchanged, only if the mass matrix is not positive
/// definite. Does not allocate.
pub fn rk4_substep<const N: usize>(
    chain: &RigidChain<N>,
    state: &mut ChainState<N>,
    h_s: f64,
    torque: impl Fn(&JointVector<N>, &JointVector<N>, f64) -> JointVector<N>,
) -> Option<()> {
    let accel = |q: &JointVector<N>, dq: &JointVector<N>, t: f64| {
        chain.forward_dynamics(q, dq, &torque(q, dq, t))
    };
    let h = h_s;
    let (q, dq) = (state.q, state.dq);
    let k1v = dq;
    let k1a = accel(&q, &dq, 0.0)?;
    let q2 = q + 0.5 * h * k1v;
    let k2v = dq + 0.5 * h * k1a;
    let k2a = accel(&q2, &k2v, 0.5 * h)?;
    let q3 = q + 0.5 * h * k2v;
    let k3v = dq + 0.5 * h * k2a;
    let k3a = accel(&q3, &k3v, 0.5 * h)?;
    let q4 = q + h * k3v;
    let k4v = dq + h * k3a;
    let k4a = accel(&q4, &k4v, h)?;
    state.q = q + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    state.dq = dq + (h / 6.0) * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    Some(())
}

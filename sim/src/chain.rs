//! Coupled joints: one serial chain in modified DH frames (`exo_model::chain`), stepped
//! together.
//!
//! # Integration
//!
//! Each substep is split (Lie splitting) into
//!
//! 1. the conservative and actuated part, `M(q) ddq = tau(q, t) - H(q, dq) - G(q)`, by one
//!    classical RK4 step. `tau` holds every velocity-independent torque (actuators at their
//!    present pressures, springs, bands, the person's segment, the stops' springs) and is
//!    re-evaluated at every stage's positions, so a spring's energy is integrated to RK4's
//!    order. With friction and damping off this is all there is, and RK4 keeps the energy
//!    to 1e-8 of the initial over 10 s (sim/tests/chain.rs); semi-implicit Euler, which
//!    suits the independent joints, is not symplectic for a `q`-dependent `M`.
//! 2. the dissipative part, `M dq' = -f(dq')` (friction, gear friction, the segment's
//!    damping, the stops' dampers), by one linearised backward-Euler step,
//!    `(M + h C) (dq' - dq) = -h f(dq)` with `C = diag(df/ddq) >= 0`: stiff Coulomb
//!    smoothing cannot make it unstable, and it only ever removes energy.
//!
//! The substep is chosen per rig so that `h w_max <= 1` for the stiffest mode
//! ([`substeps_per_period`]).
//!
//! The chain's size is a const generic in `exo_model`; [`AnyChain`] holds the one of the rig
//! (1 to 8 joints) so that everything stays on the stack and nothing allocates.

pub(crate) use exo_model::any_chain::AnyChain;
use exo_model::any_chain::{link_of, with_point_mass};
use exo_model::chain::{JointMatrix, JointVector, Link, RigidChain};
use exo_model::integrate::{ChainState, rk4_substep};
use exo_model::with_chain;
use exo_rig::{SimMdhLink, SimPayload};

use crate::joint::JointPlant;

/// The model link of a rig file's MDH link, with `extra_izz_kg_m2` added about its joint
/// axis (the person's segment).
pub(crate) fn model_link(link: &SimMdhLink, extra_izz_kg_m2: f64) -> Link {
    let mut model = link_of(link);
    model.inertia_com_kg_m2[(2, 2)] += extra_izz_kg_m2;
    model
}

/// `link` carrying `payload` rigidly.
pub(crate) fn with_payload(link: Link, payload: &SimPayload) -> Link {
    with_point_mass(link, payload.mass_kg, payload.position_m)
}

/// The sim's uses of the rig's chain: one substep, the energy, the effective inertias.
pub(crate) trait ChainMechanics {
    /// Advances `joints` (one per link) by one substep `h_s` from time `t_s`.
    fn substep(&self, joints: &mut [JointPlant], h_s: f64, t_s: f64);
    /// Kinetic plus gravitational potential energy of the links, J.
    fn energy_j(&self, joints: &[JointPlant]) -> f64;
    /// Diagonal of `M(q)^-1` at the joints' angles: the inverse of each joint's effective
    /// inertia with the others free, 1/(kg m^2); `false` if `M` is not positive definite.
    fn inverse_inertia_diagonal(&self, joints: &[JointPlant], out: &mut [f64]) -> bool;
}

impl ChainMechanics for AnyChain {
    fn substep(&self, joints: &mut [JointPlant], h_s: f64, t_s: f64) {
        with_chain!(self, c => substep(c, joints, h_s, t_s))
    }

    fn energy_j(&self, joints: &[JointPlant]) -> f64 {
        with_chain!(self, c => {
            let (q, dq) = state(joints);
            c.total_energy(&q, &dq)
        })
    }

    fn inverse_inertia_diagonal(&self, joints: &[JointPlant], out: &mut [f64]) -> bool {
        with_chain!(self, c => {
            let (q, _) = state(joints);
            let Some(inverse) = c.mass_matrix(&q).cholesky().map(|ch| ch.inverse()) else {
                return false;
            };
            for (i, slot) in out.iter_mut().enumerate().take(q.len()) {
                *slot = inverse[(i, i)];
            }
            true
        })
    }
}

/// The joints' angles and velocities as chain vectors.
fn state<const N: usize>(joints: &[JointPlant]) -> (JointVector<N>, JointVector<N>) {
    (
        JointVector::<N>::from_fn(|i, _| joints[i].q_rad),
        JointVector::<N>::from_fn(|i, _| joints[i].dq_rad_s),
    )
}

/// One substep of the splitting described in the module docs.
fn substep<const N: usize>(chain: &RigidChain<N>, joints: &mut [JointPlant], h_s: f64, t_s: f64) {
    let (q, dq) = state::<N>(joints);
    let mut motion = ChainState { q, dq };
    let joints_ref = &*joints;
    let torque = |q: &JointVector<N>, _: &JointVector<N>, t: f64| {
        JointVector::<N>::from_fn(|i, _| joints_ref[i].position_torque_nm(q[i], t_s + t))
    };
    // NOTE: a chain whose mass matrix is not positive definite was refused at build; should
    // a pose still make it singular, the links keep their motion for this substep.
    if rk4_substep(chain, &mut motion, h_s, torque).is_none() {
        motion.q = q + dq * h_s;
    }
    let q_new = motion.q;
    let mut dq_new = motion.dq;

    // Dissipation: (M + h C) delta = -h f(dq), at the new positions.
    let mut resist = JointVector::<N>::zeros();
    let mut damping = JointMatrix::<N>::zeros();
    let mut any = false;
    for i in 0..N {
        let (f, c) = joints[i].resisting(q_new[i], dq_new[i]);
        resist[i] = f;
        damping[(i, i)] = c;
        any |= f != 0.0 || c != 0.0;
    }
    if any {
        let system = chain.mass_matrix(&q_new) + damping * h_s;
        if let Some(ch) = system.cholesky() {
            dq_new += ch.solve(&(-resist * h_s));
        }
    }
    for i in 0..N {
        joints[i].q_rad = q_new[i];
        joints[i].dq_rad_s = dq_new[i];
    }
}

/// Substeps per control period `period_s` that keep `h w <= 1` for a chain whose stiffest
/// joint has stiffness `stiffness[i]` (N m/rad) on effective inertia `1 / inverse_inertia[i]`,
/// with a factor 2 on `w^2` for the other poses the chain will pass through.
pub(crate) fn substeps_per_period(
    stiffness: &[f64],
    inverse_inertia: &[f64],
    period_s: f64,
) -> usize {
    let omega_sq = stiffness
        .iter()
        .zip(inverse_inertia)
        .map(|(k, m)| 2.0 * k * m)
        .fold(0.0, f64::max);
    ((period_s * omega_sq.sqrt()).ceil() as usize).max(1)
}

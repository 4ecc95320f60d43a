//! The rig's declared model (`[model]`) as the torque laws that follow a person use it: the
//! chain with its declared payload, and the joints' viscous and smoothed Coulomb friction.

use exo_model::any_chain::{AnyChain, declared_links};
use exo_model::friction::JointFriction;
use exo_rig::{MAX_JOINTS, ModelConfig};

use crate::law::LawInput;

/// One value per joint.
pub(crate) type Vector = [f64; MAX_JOINTS];

/// The declared chain and friction.
#[derive(Debug, Clone)]
pub(crate) struct DeclaredDynamics {
    chain: AnyChain,
    friction: [JointFriction; MAX_JOINTS],
    joint_count: usize,
}

impl DeclaredDynamics {
    /// The model of `model`, its payload at the declared mass; `None` for a chain the model
    /// cannot build.
    pub(crate) fn of(model: &ModelConfig) -> Option<DeclaredDynamics> {
        let links = declared_links(model);
        let mut friction = [JointFriction::NONE; MAX_JOINTS];
        for (f, m) in friction.iter_mut().zip(&model.joints) {
            *f = JointFriction {
                viscous_nm_s_per_rad: m.viscous_nm_s_per_rad,
                coulomb_nm: m.coulomb_nm,
                static_nm: m.coulomb_nm,
                stribeck_velocity_rad_s: 0.0,
                smoothing_velocity_rad_s: model.coulomb_smoothing_rad_s,
            };
        }
        Some(DeclaredDynamics {
            chain: AnyChain::on_base(&links, &model.base, model.gravity_m_s2)?,
            friction,
            joint_count: model.joints.len(),
        })
    }

    /// `H(q, dq) + G(q) + f(dq)` into `out`, N m: what holds the chain at `q` moving at
    /// `dq` without accelerating it.
    pub(crate) fn bias_into(&self, q: &Vector, dq: &Vector, out: &mut Vector) {
        self.chain.bias_into(q, dq, out);
        for ((o, f), v) in out
            .iter_mut()
            .zip(&self.friction)
            .zip(dq)
            .take(self.joint_count)
        {
            *o += f.torque_nm(*v);
        }
    }

    /// `M(q) ddq` into `out`, N m.
    pub(crate) fn inertial_into(&self, q: &Vector, ddq: &Vector, out: &mut Vector) {
        self.chain.inertial_into(q, ddq, out);
    }
}

/// The measured angles and velocities of `input`, rad and rad/s.
pub(crate) fn positions_and_velocities(input: &LawInput) -> (Vector, Vector) {
    let mut q = [0.0; MAX_JOINTS];
    let mut dq = [0.0; MAX_JOINTS];
    for j in 0..input.joint_count {
        q[j] = input.state[j].q_rad;
        dq[j] = input.state[j].dq_rad_s;
    }
    (q, dq)
}

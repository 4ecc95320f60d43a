//! Independent joints: each a rigid link about a horizontal axis, stepped on its own.
//!
//! The velocity update of each substep takes the velocity-dependent torques (viscous,
//! smoothed Coulomb and Stribeck friction, the segment's damping, the end-stop damper)
//! implicitly, linearised about the present velocity:
//! `dq' = (dq + h/J (tau - f(dq) + c dq)) / (1 + h c / J)` with `c = df/ddq >= 0`; then the
//! position from the new velocity (semi-implicit Euler). The damping can then not make the
//! step unstable; only the stiffness bounds the substep (see [`crate::Plant::new`]).

use exo_model::RigidLink;

use crate::joint::JointPlant;

/// A point mass on an independent link.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PendulumPayload {
    /// `m g d`, N m.
    pub(crate) moment_nm: f64,
    /// Angle of the mass from the link's axis through its centre of mass, rad.
    pub(crate) angle_rad: f64,
    /// `m d^2`, kg m^2.
    pub(crate) inertia_kg_m2: f64,
    /// When it is put on, s.
    pub(crate) from_s: f64,
}

/// The moving body of an independent joint.
#[derive(Debug, Clone)]
pub(crate) struct Pendulum {
    pub(crate) link: RigidLink,
    pub(crate) payload: Option<PendulumPayload>,
    /// Inertia of the person's segment on the link, kg m^2.
    pub(crate) human_inertia_kg_m2: f64,
}

impl Pendulum {
    /// The payload if it is on at time `t_s`.
    fn payload_at(&self, t_s: f64) -> Option<&PendulumPayload> {
        self.payload.as_ref().filter(|p| t_s >= p.from_s)
    }

    /// Inertia about the axis at time `t_s`, kg m^2.
    pub(crate) fn inertia_kg_m2(&self, t_s: f64) -> f64 {
        self.link.inertia_kg_m2
            + self.human_inertia_kg_m2
            + self.payload_at(t_s).map_or(0.0, |p| p.inertia_kg_m2)
    }

    /// Gravity torque of link and payload resisting `+q` at `q_rad`, time `t_s`, N m.
    pub(crate) fn gravity_torque_nm(&self, q_rad: f64, t_s: f64) -> f64 {
        let offset = self.link.gravity_offset_rad;
        self.link.gravity_torque_nm(q_rad)
            + self
                .payload_at(t_s)
                .map_or(0.0, |p| p.moment_nm * (q_rad + offset + p.angle_rad).sin())
    }

    /// Potential energy of link and payload gravity and of the return spring, J, zero at
    /// `q = 0`.
    pub(crate) fn potential_energy_j(&self, joint: &JointPlant, t_s: f64) -> f64 {
        let q = joint.q_rad;
        let offset = self.link.gravity_offset_rad;
        let payload = self.payload_at(t_s).map_or(0.0, |p| {
            p.moment_nm * ((offset + p.angle_rad).cos() - (q + offset + p.angle_rad).cos())
        });
        self.link.gravity_moment_nm * (offset.cos() - (q + offset).cos())
            + payload
            + joint.spring_preload_nm * q
            + 0.5 * joint.spring_nm_per_rad * q * q
    }

    /// Advances `joint` by one substep `h_s` starting at time `t_s`.
    pub(crate) fn substep(&self, joint: &mut JointPlant, h_s: f64, t_s: f64) {
        let (q, dq) = (joint.q_rad, joint.dq_rad_s);
        let tau = joint.position_torque_nm(q, t_s) - self.gravity_torque_nm(q, t_s);
        let (resist, slope) = joint.resisting(q, dq);
        let j = self.inertia_kg_m2(t_s);
        let dq_new = (dq + h_s / j * (tau - resist + slope * dq)) / (1.0 + h_s * slope / j);
        joint.dq_rad_s = dq_new;
        joint.q_rad = q + h_s * dq_new;
    }
}

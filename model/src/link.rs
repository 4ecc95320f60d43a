//! One rigid link rotating about a horizontal joint axis, against gravity, a return spring
//! and friction.
//!
//! Joint angle `q` (rad) and velocity `dq` (rad/s) are positive in flexion. The torques
//! returned here are the *resisting* torques, N m, positive when they oppose `+q`; the
//! equation of motion of the joint is
//!
//! ```text
//! J ddq = tau_drive - gravity(q) - spring(q) - friction(dq)
//! gravity(q)   = m g l_c sin(q + offset)           (offset: link angle from hanging at q = 0)
//! spring(q)    = preload + k q
//! friction(dq) = b dq + F_c tanh(dq / v_s)
//! J            = I_com + m l_c^2                    (parallel-axis theorem)
//! ```

use exo_rig::{SimJoint, SimPendulum};

/// A rigid link about a horizontal axis with a linear return spring and smoothed
/// Coulomb-plus-viscous friction. All fields SI; build it with [`RigidLink::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidLink {
    /// Inertia about the joint axis, `J = I_com + m l_c^2`, kg m^2.
    pub inertia_kg_m2: f64,
    /// Largest gravity torque, `m g l_c` (reached with the link horizontal), N m.
    pub gravity_moment_nm: f64,
    /// Link angle from the downward vertical at `q = 0`, rad.
    pub gravity_offset_rad: f64,
    /// Return-spring stiffness `k`, N m/rad.
    pub spring_nm_per_rad: f64,
    /// Return-spring torque at `q = 0`, N m (resists `+q` when positive).
    pub spring_preload_nm: f64,
    /// Viscous friction coefficient `b`, N m s/rad.
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction level `F_c`, N m.
    pub coulomb_nm: f64,
}

impl RigidLink {
    /// Velocity scale `v_s` of the Coulomb smoothing `F_c tanh(dq / v_s)`, rad/s.
    ///
    /// 0.005 rad/s (0.29 deg/s): far below any speed the controller can observe (the
    /// 10000-count encoder of 000_e3691d2c67c97e6f.txt sampled at 1 kHz resolves
    /// 2 pi / 10000 / 1 ms = 0.63 rad/s per count and cycle, and 0.006 rad/s even averaged
    /// over 100 ms), so above it the friction is the full `F_c` (99.9 % at 4 v_s = 0.02 rad/s).
    /// Smaller would only make the equation stiffer: near rest the smoothing acts as a viscous
    /// damping `F_c / v_s` (20 N m s/rad for the virtual elbow's `F_c = 0.1 N m`), which an
    /// integrator must resolve. The price of a smooth law is that there is no true stiction:
    /// a load `tau < F_c` makes the joint creep at `v_s atanh(tau / F_c)` instead of sticking.
    pub const COULOMB_SMOOTHING_RAD_S: f64 = 0.005;

    /// Builds the link `pendulum` of the simulated joint `joint` (its spring and friction),
    /// with gravitational acceleration `gravity_m_s2` (m/s^2, e.g. 9.81).
    pub fn new(pendulum: &SimPendulum, joint: &SimJoint, gravity_m_s2: f64) -> RigidLink {
        let p = pendulum;
        RigidLink {
            inertia_kg_m2: p.inertia_kg_m2 + p.mass_kg * p.com_m * p.com_m,
            gravity_moment_nm: p.mass_kg * gravity_m_s2 * p.com_m,
            gravity_offset_rad: p.gravity_offset_rad,
            spring_nm_per_rad: joint.spring_nm_per_rad,
            spring_preload_nm: joint.spring_preload_nm,
            viscous_nm_s_per_rad: joint.friction.viscous_nm_s_per_rad,
            coulomb_nm: joint.friction.coulomb_nm,
        }
    }

    /// Gravity torque resisting `+q`, `m g l_c sin(q + offset)`, N m, at angle `q_rad`.
    pub fn gravity_torque_nm(&self, q_rad: f64) -> f64 {
        self.gravity_moment_nm * (q_rad + self.gravity_offset_rad).sin()
    }

    /// Derivative of [`gravity_torque_nm`](Self::gravity_torque_nm) with respect to `q`,
    /// `m g l_c cos(q + offset)`, N m/rad.
    pub fn gravity_stiffness_nm_per_rad(&self, q_rad: f64) -> f64 {
        self.gravity_moment_nm * (q_rad + self.gravity_offset_rad).cos()
    }

    /// Return-spring torque resisting `+q`, `preload + k q`, N m, at angle `q_rad`.
    pub fn spring_torque_nm(&self, q_rad: f64) -> f64 {
        self.spring_preload_nm + self.spring_nm_per_rad * q_rad
    }

    /// Friction torque resisting the motion, `b dq + F_c tanh(dq / v_s)`, N m, at velocity
    /// `dq_rad_s` (rad/s); odd in `dq`, zero at rest (no stiction, see
    /// [`COULOMB_SMOOTHING_RAD_S`](Self::COULOMB_SMOOTHING_RAD_S)).
    pub fn friction_torque_nm(&self, dq_rad_s: f64) -> f64 {
        self.viscous_nm_s_per_rad * dq_rad_s
            + self.coulomb_nm * (dq_rad_s / Self::COULOMB_SMOOTHING_RAD_S).tanh()
    }

    /// Derivative of [`friction_torque_nm`](Self::friction_torque_nm) with respect to `dq`,
    /// `b + (F_c / v_s) (1 - tanh^2(dq / v_s))`, N m s/rad (>= 0 for non-negative parameters).
    pub fn friction_damping_nm_s_per_rad(&self, dq_rad_s: f64) -> f64 {
        let t = (dq_rad_s / Self::COULOMB_SMOOTHING_RAD_S).tanh();
        self.viscous_nm_s_per_rad + self.coulomb_nm / Self::COULOMB_SMOOTHING_RAD_S * (1.0 - t * t)
    }

    /// Torque an actuator must apply in `+q` to hold the link still at `q_rad`:
    /// gravity plus spring, N m.
    pub fn static_torque_nm(&self, q_rad: f64) -> f64 {
        self.gravity_torque_nm(q_rad) + self.spring_torque_nm(q_rad)
    }

    /// Every passive torque resisting `+q` at angle `q_rad` and velocity `dq_rad_s`:
    /// gravity, spring and friction, N m.
    pub fn passive_torque_nm(&self, q_rad: f64, dq_rad_s: f64) -> f64 {
        self.static_torque_nm(q_rad) + self.friction_torque_nm(dq_rad_s)
    }

    /// Angular acceleration, rad/s^2, under a drive torque `drive_torque_nm` (N m, in `+q`,
    /// e.g. muscle plus external) at angle `q_rad` and velocity `dq_rad_s`.
    pub fn acceleration_rad_s2(&self, q_rad: f64, dq_rad_s: f64, drive_torque_nm: f64) -> f64 {
        (drive_torque_nm - self.passive_torque_nm(q_rad, dq_rad_s)) / self.inertia_kg_m2
    }

    /// Potential energy of gravity and spring, J, zero at `q = 0`:
    /// `m g l_c (cos(offset) - cos(q + offset)) + preload q + k q^2 / 2`.
    pub fn potential_energy_j(&self, q_rad: f64) -> f64 {
        self.gravity_moment_nm
            * (self.gravity_offset_rad.cos() - (q_rad + self.gravity_offset_rad).cos())
            + self.spring_preload_nm * q_rad
            + 0.5 * self.spring_nm_per_rad * q_rad * q_rad
    }

    /// Kinetic energy `J dq^2 / 2`, J, at velocity `dq_rad_s`.
    pub fn kinetic_energy_j(&self, dq_rad_s: f64) -> f64 {
        0.5 * self.inertia_kg_m2 * dq_rad_s * dq_rad_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The elbow of config/rigs/virtual-elbow.toml, in SI, with its link at
    /// `gravity_offset_rad` from hanging at q = 0.
    fn elbow(gravity_offset_rad: f64) -> RigidLink {
        let pendulum = SimPendulum {
            mass_kg: 1.5,
            com_m: 0.150,
            inertia_kg_m2: 0.01,
            gravity_offset_rad,
        };
        let joint = SimJoint {
            link: exo_rig::SimLink::Pendulum(pendulum),
            friction: exo_rig::SimFriction {
                viscous_nm_s_per_rad: 0.3,
                coulomb_nm: 0.1,
                static_nm: 0.1,
                stribeck_velocity_rad_s: 0.1,
            },
            spring_nm_per_rad: 5.0,
            spring_preload_nm: 0.5,
            actuator: exo_rig::SimActuator::Muscle(exo_rig::SimMuscle {
                pulley_radius_m: 0.020,
                pam_length_m: 0.200,
                precontraction: 0.02,
            }),
            sensors: exo_rig::SimSensors::default(),
            human: None,
            payload: None,
            band: None,
            start_rad: 0.0,
        };
        RigidLink::new(&pendulum, &joint, 9.81)
    }

    fn close(x: f64, expected: f64, tol: f64) {
        assert!(
            (x - expected).abs() <= tol,
            "{x} is not within {tol} of {expected}"
        );
    }

    #[test]
    fn parameters_by_hand() {
        let link = elbow(0.0);
        // 0.01 + 1.5 * 0.15^2 = 0.01 + 0.03375 = 0.04375 kg m^2
        close(link.inertia_kg_m2, 0.04375, 1e-12);
        // 1.5 * 9.81 * 0.15 = 2.20725 N m
        close(link.gravity_moment_nm, 2.20725, 1e-12);
    }

    #[test]
    fn gravity_and_spring_by_hand() {
        let link = elbow(0.0);
        close(link.gravity_torque_nm(0.0), 0.0, 1e-12);
        close(link.gravity_torque_nm(90f64.to_radians()), 2.20725, 1e-12);
        // sin 30 deg = 0.5
        close(link.gravity_torque_nm(30f64.to_radians()), 1.103625, 1e-12);
        // 0.5 + 5 * 1 = 5.5 N m
        close(link.spring_torque_nm(1.0), 5.5, 1e-12);
        // 2.20725 + 0.5 + 5 * (pi / 2) = 2.20725 + 0.5 + 7.853982 = 10.561232 N m
        close(link.static_torque_nm(90f64.to_radians()), 10.561232, 1e-6);

        let offset = elbow(90f64.to_radians());
        // Horizontal at q = 0: the full moment.
        close(offset.gravity_torque_nm(0.0), 2.20725, 1e-12);
        close(offset.gravity_stiffness_nm_per_rad(0.0), 0.0, 1e-12);
    }

    #[test]
    fn friction_is_odd_and_saturates() {
        let link = elbow(0.0);
        assert_eq!(link.friction_torque_nm(0.0), 0.0);
        close(
            link.friction_torque_nm(-0.7),
            -link.friction_torque_nm(0.7),
            1e-15,
        );
        // At 1 rad/s: 0.3 * 1 + 0.1 * tanh(200) = 0.4 N m.
        close(link.friction_torque_nm(1.0), 0.4, 1e-12);
        // At 4 v_s = 0.02 rad/s the Coulomb part is 99.9 % developed: 0.1 tanh 4 = 0.099933.
        close(link.friction_torque_nm(0.02), 0.3 * 0.02 + 0.099933, 1e-6);
        // Near rest the slope is b + F_c / v_s = 0.3 + 20 N m s/rad.
        close(link.friction_damping_nm_s_per_rad(0.0), 20.3, 1e-12);
        let h = 1e-7;
        let numeric =
            (link.friction_torque_nm(0.003 + h) - link.friction_torque_nm(0.003 - h)) / (2.0 * h);
        close(link.friction_damping_nm_s_per_rad(0.003), numeric, 1e-5);
    }

    #[test]
    fn energy_is_consistent_with_torque() {
        let link = elbow(0.3);
        assert_eq!(link.potential_energy_j(0.0), 0.0);
        let (q, h) = (0.8, 1e-6);
        let numeric = (link.potential_energy_j(q + h) - link.potential_energy_j(q - h)) / (2.0 * h);
        close(numeric, link.static_torque_nm(q), 1e-6);
        // 0.5 * 0.04375 * 2^2 = 0.0875 J
        close(elbow(0.0).kinetic_energy_j(2.0), 0.0875, 1e-12);
    }

    #[test]
    fn acceleration_balances() {
        let link = elbow(0.0);
        let q = 0.5;
        let hold = link.static_torque_nm(q);
        close(link.acceleration_rad_s2(q, 0.0, hold), 0.0, 1e-12);
        // One extra N m on 0.04375 kg m^2: 22.857 rad/s^2.
        close(
            link.acceleration_rad_s2(q, 0.0, hold + 1.0),
            22.857143,
            1e-6,
        );
    }
}

//! One simulated joint as the mechanics see it: its actuator, friction, spring, band, the
//! person's segment, the end stops and the external torque, split into the torques that
//! depend on the position and those that resist the velocity.

use exo_model::friction::JointFriction;
use exo_rig::SimBand;

use crate::actuator::{Actuator, Setpoint};
use crate::loads::{Human, band_torque_nm};

/// Spring-damper contacts past the joint limits.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stops {
    /// Where the contacts start, rad.
    pub(crate) min_rad: f64,
    pub(crate) max_rad: f64,
    /// Contact stiffness, N m/rad, and damping, N m s/rad.
    pub(crate) stiffness_nm_per_rad: f64,
    pub(crate) damping_nm_s_per_rad: f64,
}

impl Stops {
    /// How far `q_rad` is inside a stop, signed towards `+q` (positive past the upper stop,
    /// negative past the lower one, 0 between), rad.
    fn penetration_rad(&self, q_rad: f64) -> f64 {
        if q_rad > self.max_rad {
            q_rad - self.max_rad
        } else if q_rad < self.min_rad {
            q_rad - self.min_rad
        } else {
            0.0
        }
    }
}

/// State and parameters of one joint.
#[derive(Debug, Clone)]
pub(crate) struct JointPlant {
    pub(crate) actuator: Actuator,
    /// The actuator's setpoints for the present step.
    pub(crate) setpoint: Setpoint,
    /// Joint friction (the gear's load-dependent part is added by the actuator).
    pub(crate) friction: JointFriction,
    /// Return spring: torque `preload + k q` resisting `+q`.
    pub(crate) spring_nm_per_rad: f64,
    pub(crate) spring_preload_nm: f64,
    pub(crate) band: Option<SimBand>,
    pub(crate) human: Option<Human>,
    pub(crate) stops: Stops,
    /// External torque in `+q` for the present step (injected plus scheduled), N m.
    pub(crate) external_nm: f64,
    /// Injected from outside ([`crate::Plant::set_external_torque`]), N m.
    pub(crate) injected_nm: f64,
    pub(crate) q_rad: f64,
    pub(crate) dq_rad_s: f64,
}

impl JointPlant {
    /// Torques in `+q` at angle `q_rad` and time `t_s` that do not depend on the velocity,
    /// the link's own gravity excepted (the mechanics add it): actuator, return spring,
    /// band, the person's segment, the external torque and the stop's spring, N m.
    pub(crate) fn position_torque_nm(&self, q_rad: f64, t_s: f64) -> f64 {
        let mut tau = self.actuator.torque_nm(q_rad)
            - (self.spring_preload_nm + self.spring_nm_per_rad * q_rad)
            + self.external_nm
            - self.stops.stiffness_nm_per_rad * self.stops.penetration_rad(q_rad);
        if let Some(band) = &self.band {
            tau += band_torque_nm(band, q_rad);
        }
        if let Some(human) = &self.human {
            tau += human.joint_torque_nm(q_rad, t_s);
        }
        tau
    }

    /// The velocity-dependent torque resisting the motion at `(q_rad, dq_rad_s)` and its
    /// slope `d/d dq` (>= 0), N m and N m s/rad: joint and gear friction, the segment's
    /// damping and the stop's damper. The damper only ever pushes out of a stop: together
    /// with the stop's spring the contact force is `max(0, K x + D dq)`, never a glue.
    pub(crate) fn resisting(&self, q_rad: f64, dq_rad_s: f64) -> (f64, f64) {
        let gear = self.actuator.coulomb_nm();
        let friction = JointFriction {
            coulomb_nm: self.friction.coulomb_nm + gear,
            static_nm: self.friction.static_nm + gear,
            ..self.friction
        };
        let mut resist = friction.torque_nm(dq_rad_s);
        let mut slope = friction.slope_nm_s_per_rad(dq_rad_s).max(0.0);
        if let Some(human) = &self.human {
            let b = human.joint_damping_nm_s_per_rad();
            resist += b * dq_rad_s;
            slope += b;
        }
        let x = self.stops.penetration_rad(q_rad);
        if x != 0.0 {
            let spring = self.stops.stiffness_nm_per_rad * x;
            let damper = self.stops.damping_nm_s_per_rad * dq_rad_s;
            // Past the upper stop the contact pushes towards -q: spring + damper >= 0.
            if (spring + damper) * x.signum() > 0.0 {
                resist += damper;
                slope += self.stops.damping_nm_s_per_rad;
            } else {
                resist -= spring;
            }
        }
        (resist, slope)
    }

    /// The torque a joint torque sensor at the actuator's output shows at `(q, dq)`: the
    /// actuator's torque less the gear friction, N m.
    pub(crate) fn transmitted_torque_nm(&self, q_rad: f64, dq_rad_s: f64) -> f64 {
        let gear = JointFriction {
            coulomb_nm: self.actuator.coulomb_nm(),
            smoothing_velocity_rad_s: self.friction.smoothing_velocity_rad_s,
            ..JointFriction::NONE
        };
        self.actuator.torque_nm(q_rad) - gear.torque_nm(dq_rad_s)
    }
}

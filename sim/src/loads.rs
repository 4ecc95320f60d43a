//! What the person and the world add to a joint: the limb segment strapped to the link, an
//! elastic band, and scheduled torque pulses.

use exo_rig::{SimBand, SimDisturbance, SimHuman};

/// The person's limb segment on a link, as the robot joint feels it through the cuff.
///
/// 003_52d394c4a6614df2.txt eq. (1)-(3): the segment (mass `m`, centre of mass `x_g` from the
/// human joint) hangs at `theta_h = q + offset + phi` from the downward vertical, `phi` the
/// joint misalignment. Its weight, the passive visco-elasticity and the active intent make a
/// torque `tau_h` about the *human* joint, which the cuff carries as a force normal to the
/// link, `F = tau_h / (l_i cos phi)` (eq. 2 with `tau_h = -m g x_g cos(q + phi)` of eq. 1), and
/// the robot joint feels `tau_i = l F` (eq. 3):
///
/// ```text
/// tau_h  = -m g x_g sin(theta_h) - k (q - q_rest) - b dq + intent(t)
/// intent = bias + A sin(2 pi f (t - t_0))   for t >= t_0, else 0
/// tau_i  = (l / (l_i cos phi)) tau_h
/// ```
///
/// The segment is quasi-static in the cuff model (its own inertia is added to the link's,
/// `m x_g^2`, by the mechanics), so the cuff force is the weight-plus-intent force the papers
/// identify from.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Human {
    pub(crate) params: SimHuman,
    /// `l / (l_i cos phi)`: robot-joint torque per N m about the human joint, 1.
    pub(crate) lever_ratio: f64,
    /// `m g x_g`, N m.
    pub(crate) weight_moment_nm: f64,
}

impl Human {
    pub(crate) fn new(params: SimHuman, gravity_m_s2: f64) -> Human {
        Human {
            lever_ratio: params.cuff_robot_m
                / (params.cuff_human_m * params.misalignment_rad.cos()),
            weight_moment_nm: params.mass_kg * gravity_m_s2 * params.com_m,
            params,
        }
    }

    /// Torque about the human joint from everything but the damping, N m, at angle `q_rad`
    /// and time `t_s`.
    fn torque_without_damping_nm(&self, q_rad: f64, t_s: f64) -> f64 {
        let p = &self.params;
        let theta = q_rad + p.angle_offset_rad + p.misalignment_rad;
        let intent = if t_s >= p.intent_start_s {
            p.intent_bias_nm
                + p.intent_amplitude_nm
                    * (core::f64::consts::TAU * p.intent_frequency_hz * (t_s - p.intent_start_s))
                        .sin()
        } else {
            0.0
        };
        -self.weight_moment_nm * theta.sin() - p.stiffness_nm_per_rad * (q_rad - p.rest_rad)
            + intent
    }

    /// Torque on the robot joint in `+q` from weight, stiffness and intent, N m.
    pub(crate) fn joint_torque_nm(&self, q_rad: f64, t_s: f64) -> f64 {
        self.lever_ratio * self.torque_without_damping_nm(q_rad, t_s)
    }

    /// Viscous damping the segment adds to the robot joint, N m s/rad.
    pub(crate) fn joint_damping_nm_s_per_rad(&self) -> f64 {
        self.lever_ratio * self.params.damping_nm_s_per_rad
    }

    /// Force the segment presses on the cuff, normal to the link, N (positive pushes `+q`).
    pub(crate) fn cuff_force_n(&self, q_rad: f64, dq_rad_s: f64, t_s: f64) -> f64 {
        let p = &self.params;
        let tau_h = self.torque_without_damping_nm(q_rad, t_s) - p.damping_nm_s_per_rad * dq_rad_s;
        tau_h / (p.cuff_human_m * p.misalignment_rad.cos())
    }

    /// The segment's inertia about the joint, `m x_g^2`, kg m^2.
    pub(crate) fn inertia_kg_m2(&self) -> f64 {
        self.params.mass_kg * self.params.com_m * self.params.com_m
    }
}

/// Torque of an elastic band in `+q` at `q_rad`: it pulls back only while stretched, N m.
pub(crate) fn band_torque_nm(band: &SimBand, q_rad: f64) -> f64 {
    let stretch = q_rad - band.rest_rad;
    let stretched = if band.stretched_by_flexion {
        stretch > 0.0
    } else {
        stretch < 0.0
    };
    if stretched {
        -band.stiffness_nm_per_rad * stretch
    } else {
        0.0
    }
}

/// Torque of a scheduled pulse at time `t_s`, N m: linear ramps of `ramp_s` at both ends.
pub(crate) fn disturbance_torque_nm(d: &SimDisturbance, t_s: f64) -> f64 {
    let into = t_s - d.at_s;
    let left = d.duration_s - into;
    if into < 0.0 || left <= 0.0 {
        return 0.0;
    }
    let scale = if d.ramp_s > 0.0 {
        (into / d.ramp_s).min(left / d.ramp_s).min(1.0)
    } else {
        1.0
    };
    d.torque_nm * scale
}

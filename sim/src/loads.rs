//! What the person and the world add to a joint: the limb segment strapped to the link, an
//! elastic band, and scheduled torque pulses.

use exo_rig::{SimBand, SimDisturbance, SimHuman, SimIntentProfile};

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
/// tau_h   = -m g x_g sin(theta_h) - k (q - q_rest) - b dq + active
/// active  = intent(t) + K_h (q_h(t) - q) + B_h (dq_h(t) - dq)
/// intent  = bias + A sin(2 pi f (t - t_0))   for t >= t_0, else 0
/// q_h     = c + A_h sin(2 pi f (t - t_0))    for t >= t_0, else c           (sine)
///           c -/+ A_h, minimum-jerk moves of T between them, holds           (reach)
/// tau_i   = (l / (l_i cos phi)) tau_h = l F
/// ```
///
/// `intent` is an open-loop torque: it does not care what the robot does. The motion intent
/// `q_h` is what makes the person a closed loop: the muscles pull towards where the person
/// wants the joint, as a spring-damper `K_h`, `B_h` (the muscle impedance), so a robot that
/// lags or resists makes them push harder, and the cuff force shows it. Both intents start
/// at `t_0` and share `f`.
///
/// The parts in the joint's own velocity, `-(b + B_h) dq`, are the segment's damping: the
/// integrators take them implicitly with the joint's friction
/// ([`joint_damping_nm_s_per_rad`](Human::joint_damping_nm_s_per_rad)); everything else,
/// `B_h dq_h(t)` included, is a torque of position and time
/// ([`joint_torque_nm`](Human::joint_torque_nm)). The cuff force holds all of them.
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

    /// Torque about the human joint from everything but the terms in the joint's velocity
    /// (weight, passive stiffness, torque intent, the pull towards `q_h` and `B_h dq_h`),
    /// N m, at angle `q_rad` and time `t_s`.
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
        let (q_h, dq_h) = intended_motion(p, t_s);
        -self.weight_moment_nm * theta.sin() - p.stiffness_nm_per_rad * (q_rad - p.rest_rad)
            + intent
            + p.intent_stiffness_nm_per_rad * (q_h - q_rad)
            + p.intent_damping_nm_s_per_rad * dq_h
    }

    /// Damping of the segment about the human joint, passive and towards `dq_h`, N m s/rad.
    fn damping_nm_s_per_rad(&self) -> f64 {
        self.params.damping_nm_s_per_rad + self.params.intent_damping_nm_s_per_rad
    }

    /// Torque on the robot joint in `+q` from weight, stiffness and intent, N m.
    pub(crate) fn joint_torque_nm(&self, q_rad: f64, t_s: f64) -> f64 {
        self.lever_ratio * self.torque_without_damping_nm(q_rad, t_s)
    }

    /// Viscous damping the segment adds to the robot joint, passive `b` and the muscles'
    /// `B_h`, N m s/rad.
    pub(crate) fn joint_damping_nm_s_per_rad(&self) -> f64 {
        self.lever_ratio * self.damping_nm_s_per_rad()
    }

    /// Stiffness the segment adds to the robot joint at most, N m/rad: its weight's largest
    /// slope, the passive stiffness and the muscles' `K_h`.
    pub(crate) fn joint_stiffness_nm_per_rad(&self) -> f64 {
        let p = &self.params;
        self.lever_ratio
            * (self.weight_moment_nm + p.stiffness_nm_per_rad + p.intent_stiffness_nm_per_rad)
    }

    /// Force the segment presses on the cuff, normal to the link, N (positive pushes `+q`):
    /// everything the person exerts, so that `l F` is the torque on the robot joint.
    pub(crate) fn cuff_force_n(&self, q_rad: f64, dq_rad_s: f64, t_s: f64) -> f64 {
        let p = &self.params;
        let tau_h =
            self.torque_without_damping_nm(q_rad, t_s) - self.damping_nm_s_per_rad() * dq_rad_s;
        tau_h / (p.cuff_human_m * p.misalignment_rad.cos())
    }

    /// The segment's inertia about the joint, `m x_g^2`, kg m^2.
    pub(crate) fn inertia_kg_m2(&self) -> f64 {
        self.params.mass_kg * self.params.com_m * self.params.com_m
    }
}

/// The intended joint angle and velocity `(q_h, dq_h)` of `p` at time `t_s`, rad and rad/s
/// ([`SimIntentProfile`]). With no amplitude the person wants to stay at the centre; the
/// parser and [`crate::check`] make sure a moving intent has a frequency.
pub(crate) fn intended_motion(p: &SimHuman, t_s: f64) -> (f64, f64) {
    let (c, a, f) = (
        p.intent_motion_centre_rad,
        p.intent_motion_amplitude_rad,
        p.intent_frequency_hz,
    );
    if a == 0.0 || f <= 0.0 {
        return (c, 0.0);
    }
    let since = t_s - p.intent_start_s;
    match p.intent_profile {
        SimIntentProfile::Sine => {
            if since < 0.0 {
                return (c, 0.0);
            }
            let w = core::f64::consts::TAU * f;
            (c + a * (w * since).sin(), a * w * (w * since).cos())
        }
        SimIntentProfile::Reach { move_s } => {
            if since < 0.0 {
                return (c - a, 0.0);
            }
            let period = 1.0 / f;
            let u = since.rem_euclid(period);
            // Out in the first half period, back in the second: `side` +1 going up.
            let (from, into, side) = if u < 0.5 * period {
                (c - a, u, 1.0)
            } else {
                (c + a, u - 0.5 * period, -1.0)
            };
            let (s, ds) = minimum_jerk(into / move_s);
            (from + side * 2.0 * a * s, side * 2.0 * a * ds / move_s)
        }
    }
}

/// The minimum-jerk blend `s(x) = 10 x^3 - 15 x^4 + 6 x^5` and `ds/dx` for `x` in `[0, 1]`,
/// held at 0 before and 1 after: zero velocity and acceleration at both ends (Flash and
/// Hogan's reaching profile).
fn minimum_jerk(x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 0.0);
    }
    if x >= 1.0 {
        return (1.0, 0.0);
    }
    let x2 = x * x;
    (
        x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
        30.0 * x2 * (1.0 - 2.0 * x + x2),
    )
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A weightless segment (the numbers stay the intent's) with passive damping 0.5, the
    /// muscles at `K_h = 40`, `B_h = 2`, intending 10 +/- 30 deg at 0.5 Hz from 1 s, a
    /// 0.3 N m torque bias, the cuff 0.2 m from the human joint and 0.25 m from the robot's.
    fn person(profile: SimIntentProfile) -> Human {
        let params = SimHuman {
            mass_kg: 0.0,
            com_m: 0.2,
            misalignment_rad: 0.0,
            angle_offset_rad: 0.0,
            cuff_human_m: 0.2,
            cuff_robot_m: 0.25,
            stiffness_nm_per_rad: 0.0,
            damping_nm_s_per_rad: 0.5,
            rest_rad: 0.0,
            intent_amplitude_nm: 0.0,
            intent_frequency_hz: 0.5,
            intent_bias_nm: 0.3,
            intent_start_s: 1.0,
            intent_stiffness_nm_per_rad: 40.0,
            intent_damping_nm_s_per_rad: 2.0,
            intent_motion_amplitude_rad: 30f64.to_radians(),
            intent_motion_centre_rad: 10f64.to_radians(),
            intent_profile: profile,
        };
        Human::new(params, 9.81)
    }

    const REACH: SimIntentProfile = SimIntentProfile::Reach { move_s: 0.6 };

    fn close(got: f64, want: f64) {
        assert!((got - want).abs() < 1e-9, "got {got}, want {want}");
    }

    #[test]
    fn sine_intent_pulls_towards_the_intended_angle() {
        let h = person(SimIntentProfile::Sine);
        close(h.lever_ratio, 1.25);
        // Before t_0: the person wants the centre, 10 deg, and has no torque intent yet.
        let (q_h, dq_h) = intended_motion(&h.params, 0.5);
        close(q_h, 10f64.to_radians());
        close(dq_h, 0.0);
        // tau_h = 40 * 0.174533 = 6.981317 N m; F = tau_h / 0.2 m.
        close(h.cuff_force_n(0.0, 0.0, 0.5), 34.906_585_039_886_59);
        // t = 1.5 s: a quarter period in, q_h = 40 deg, dq_h = 0. At q = 20 deg, 0.4 rad/s:
        // tau_h = 0.3 + 40 (40 - 20 deg) - (0.5 + 2) 0.4 = 0.3 + 13.962634 - 1.0.
        let q = 20f64.to_radians();
        close(intended_motion(&h.params, 1.5).0, 40f64.to_radians());
        close(h.cuff_force_n(q, 0.4, 1.5), 66.313_170_079_773_18);
        // The robot joint: 1.25 (0.3 + 13.962634) N m of position torque, 1.25 * 2.5 of
        // damping; together l F.
        close(h.joint_torque_nm(q, 1.5), 17.828_292_519_943_3);
        close(h.joint_damping_nm_s_per_rad(), 3.125);
        close(
            h.joint_torque_nm(q, 1.5) - h.joint_damping_nm_s_per_rad() * 0.4,
            0.25 * h.cuff_force_n(q, 0.4, 1.5),
        );
        // t = 2 s: half a period in, back at the centre at full speed downwards,
        // dq_h = A 2 pi f cos(pi) = -(pi/6) pi = -pi^2/6 rad/s, and B_h dq_h pulls with it:
        // tau_h = 0.3 + 40 * 0.174533 + 2 * (-1.644934) at q = 0, dq = 0.
        let (q_h, dq_h) = intended_motion(&h.params, 2.0);
        close(q_h, 10f64.to_radians());
        close(dq_h, -1.644_934_066_848_226_4);
        close(h.cuff_force_n(0.0, 0.0, 2.0), 19.957_244_371_404_33);
        // The stiffness the plant's substep must resolve: 1.25 * 40.
        close(h.joint_stiffness_nm_per_rad(), 50.0);
    }

    #[test]
    fn minimum_jerk_starts_and_ends_at_rest() {
        assert_eq!(minimum_jerk(0.0), (0.0, 0.0));
        assert_eq!(minimum_jerk(1.0), (1.0, 0.0));
        assert_eq!(minimum_jerk(-0.5), (0.0, 0.0));
        assert_eq!(minimum_jerk(1.5), (1.0, 0.0));
        // Half way: half the distance at the peak speed 30/16 = 1.875.
        let (s, ds) = minimum_jerk(0.5);
        close(s, 0.5);
        close(ds, 1.875);
        // Zero acceleration at the ends: the speed grows as 30 x^2, 3e-5 a thousandth in.
        assert!(minimum_jerk(1e-3).1 < 3e-5 && minimum_jerk(1.0 - 1e-3).1 < 3e-5);
        assert!(minimum_jerk(1e-3).1 > 2.9e-5);
    }

    #[test]
    fn reach_moves_out_holds_and_comes_back() {
        let h = person(REACH);
        let deg = |q: f64| q.to_radians();
        // (t, q_h, dq_h): before t_0 at c - A = -20 deg; each 2 s period from t_0 = 1 s goes
        // up in 0.6 s, holds at 40 deg, comes down from 2 s, holds at -20 deg.
        let peak = 2.0 * deg(30.0) * 1.875 / 0.6; // 2 A s'(1/2) / T = 3.272492 rad/s
        for (t, q_h, dq_h) in [
            (0.0, deg(-20.0), 0.0),
            (1.0, deg(-20.0), 0.0),
            (1.3, deg(10.0), peak),
            (1.6, deg(40.0), 0.0),
            (1.9, deg(40.0), 0.0),
            (2.0, deg(40.0), 0.0),
            (2.3, deg(10.0), -peak),
            (2.6, deg(-20.0), 0.0),
            (3.3, deg(10.0), peak),
        ] {
            let (q, dq) = intended_motion(&h.params, t);
            assert!((q - q_h).abs() < 1e-9, "q_h({t}) = {q}, want {q_h}");
            assert!((dq - dq_h).abs() < 1e-9, "dq_h({t}) = {dq}, want {dq_h}");
        }
        close(peak, 3.272_492_347_489_368);
        // Mid-move at q = 0, dq = 1 rad/s: tau_h = 0.3 + 40 * 0.174533 + 2 * 3.272492 - 2.5.
        close(h.cuff_force_n(0.0, 1.0, 1.3), 56.631_508_514_780_27);
    }

    #[test]
    fn intended_motion_is_continuous_and_its_velocity_is_its_slope() {
        for profile in [SimIntentProfile::Sine, REACH] {
            let h = person(profile);
            let dt = 1e-4;
            let (mut q_prev, mut dq_prev) = intended_motion(&h.params, 0.0);
            for i in 1..=50_000 {
                let t = i as f64 * dt;
                let (q, dq) = intended_motion(&h.params, t);
                // Peak speeds: sine A 2 pi f = 1.64 rad/s, reach 3.27 rad/s.
                assert!(
                    (q - q_prev).abs() < 3.3 * dt,
                    "{profile:?}: q_h jumps at {t} s"
                );
                // The reach's velocity is continuous too (min-jerk peak acceleration
                // 5.77 * 2A / T^2 = 16.8 rad/s^2); the sine's starts with a step at t_0.
                if matches!(profile, SimIntentProfile::Reach { .. }) {
                    assert!((dq - dq_prev).abs() < 17.0 * dt, "dq_h jumps at {t} s");
                }
                // Central difference away from the kinks of the sine's start.
                if (t - 1.0).abs() > 2.0 * dt {
                    let slope = (intended_motion(&h.params, t + 1e-6).0
                        - intended_motion(&h.params, t - 1e-6).0)
                        / 2e-6;
                    assert!(
                        (slope - dq).abs() < 1e-5,
                        "{profile:?}: {slope} vs {dq} at {t} s"
                    );
                }
                (q_prev, dq_prev) = (q, dq);
            }
        }
    }

    #[test]
    fn without_motion_keys_the_person_is_as_before() {
        let mut h = person(SimIntentProfile::Sine);
        h.params.intent_stiffness_nm_per_rad = 0.0;
        h.params.intent_damping_nm_s_per_rad = 0.0;
        h.params.intent_motion_amplitude_rad = 0.0;
        h.params.intent_motion_centre_rad = 0.0;
        // Only the bias (from t_0) and the passive damping: (0.3 - 0.5 * 0.4) / 0.2.
        close(h.cuff_force_n(0.7, 0.4, 1.5), 0.5);
        close(h.cuff_force_n(0.7, 0.4, 0.5), -1.0);
        close(h.joint_damping_nm_s_per_rad(), 0.625);
    }
}

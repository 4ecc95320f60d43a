//! The physical ranges the integrators need, checked once in [`crate::Plant::new`].
//!
//! The rig parser checks the same ranges for a file; these checks are kept because a `Rig`
//! can also be built in code and the integrators must never see nonsense.

use exo_model::TonduLopezMuscle;
use exo_rig::{Actuator, Joint, SimActuator, SimConfig, SimIntentProfile, SimJoint, SimLink};

use crate::error::SimError;

/// A predicate on a parameter and the sentence that says it.
pub(crate) type Rule = (fn(f64) -> bool, &'static str);

pub(crate) const FINITE: Rule = (f64::is_finite, "must be finite");
pub(crate) const NON_NEGATIVE: Rule = (|v| v.is_finite() && v >= 0.0, "must be finite and >= 0");
pub(crate) const POSITIVE: Rule = (|v| v.is_finite() && v > 0.0, "must be finite and > 0");
const DELAY: Rule = (|v| (0.0..=1.0).contains(&v), "must be in [0, 1] s");
const UNIT_OPEN: Rule = (|v| v > -1.0 && v < 1.0, "must be in (-1, 1)");
const AT_LEAST_ONE: Rule = (|v| v.is_finite() && v >= 1.0, "must be finite and >= 1");
const GAIN_ERROR: Rule = (|v| (-0.5..=0.5).contains(&v), "must be in [-0.5, 0.5]");

/// `Err(BadParameter)` for the first `(field, value, unit, rule)` whose rule fails; `scope`
/// names where the fields sit and is only called on failure.
pub(crate) fn check_all(
    scope: impl FnOnce() -> String,
    fields: &[(&'static str, f64, &'static str, Rule)],
) -> Result<(), SimError> {
    match fields.iter().find(|(_, value, _, rule)| !(rule.0)(*value)) {
        None => Ok(()),
        Some(&(field, value, unit, (_, requirement))) => Err(SimError::BadParameter {
            scope: scope(),
            field,
            value,
            unit,
            requirement,
        }),
    }
}

/// The error for a sim joint whose link is not of the rig's mechanism.
pub(crate) fn link_kind_mismatch(i: usize) -> SimError {
    SimError::BadParameter {
        scope: format!("sim.joints[{i}]"),
        field: "link",
        value: f64::NAN,
        unit: "1",
        requirement: "must be an MDH link (mdh, com_xyz_mm, inertia tensor) with [sim.chain] \
                      and a pendulum (com_mm, inertia_kg_m2) without",
    }
}

/// The error for a sim joint whose actuator physics is not of its joint's actuator kind.
pub(crate) fn actuator_kind_mismatch(i: usize) -> SimError {
    SimError::BadParameter {
        scope: format!("sim.joints[{i}]"),
        field: "actuator",
        value: f64::NAN,
        unit: "1",
        requirement: "the simulated actuator must be of the kind of [joints.actuator] \
                      (pam_valve: pulley keys, pam_pair: [pair], torque_drive: [drive])",
    }
}

/// The shared parts of `[sim]`: gravity, valves, muscles, end stops.
pub(crate) fn sim_section(sim: &SimConfig) -> Result<(), SimError> {
    check_all(
        || "sim".into(),
        &[("gravity_m_s2", sim.gravity_m_s2, "m/s^2", NON_NEGATIVE)],
    )?;
    check_all(
        || "sim.valve".into(),
        &[
            ("tau_s", sim.valve.tau_s, "s", NON_NEGATIVE),
            ("noise_pa", sim.valve.noise_pa, "Pa", NON_NEGATIVE),
            ("delay_s", sim.valve.delay_s, "s", DELAY),
            (
                "rate_limit_pa_s",
                sim.valve.rate_limit_pa_s,
                "Pa/s",
                NON_NEGATIVE,
            ),
        ],
    )?;
    check_all(
        || "sim.end_stops".into(),
        &[
            ("margin_rad", sim.end_stops.margin_rad, "rad", NON_NEGATIVE),
            (
                "stiffness_nm_per_rad",
                sim.end_stops.stiffness_nm_per_rad,
                "N m/rad",
                POSITIVE,
            ),
            (
                "damping_nm_s_per_rad",
                sim.end_stops.damping_nm_s_per_rad,
                "N m s/rad",
                NON_NEGATIVE,
            ),
        ],
    )?;
    let h = &sim.pam_hysteresis;
    if h.enabled {
        check_all(
            || "sim.pam.hysteresis".into(),
            &[
                ("friction_n", h.friction_n, "N", NON_NEGATIVE),
                (
                    "friction_n_per_pa",
                    h.friction_n_per_pa,
                    "N/Pa",
                    NON_NEGATIVE,
                ),
                ("asymmetry", h.asymmetry, "1", UNIT_OPEN),
                (
                    "presliding_contraction",
                    h.presliding_contraction,
                    "1",
                    POSITIVE,
                ),
                ("exponent", h.exponent, "1", AT_LEAST_ONE),
                ("viscous_n_s", h.viscous_n_s, "N s", NON_NEGATIVE),
            ],
        )?;
    }
    check_all(
        || "sim.pam".into(),
        &[
            ("radius_m", sim.pam.radius_m, "m", POSITIVE),
            ("contraction_k", sim.pam.contraction_k, "1", POSITIVE),
        ],
    )?;
    let muscle = TonduLopezMuscle::from(&sim.pam);
    let angle = sim.pam.braid_angle_rad;
    if !(angle > 0.0 && angle < core::f64::consts::FRAC_PI_2 && muscle.max_contraction() > 0.0) {
        return Err(SimError::BadParameter {
            scope: "sim.pam".into(),
            field: "braid_angle_rad",
            value: angle,
            unit: "rad",
            requirement: "must be in (0, atan(sqrt 2) = 0.9553 rad), else the muscle cannot contract",
        });
    }
    Ok(())
}

/// Joint `i`'s limits and simulated twin `sj`; `chain` says whether `[sim.chain]` is set.
pub(crate) fn joint(i: usize, joint: &Joint, sj: &SimJoint, chain: bool) -> Result<(), SimError> {
    let limits = || format!("joints[{i}].limits");
    check_all(
        limits,
        &[
            ("min_rad", joint.limits.min_rad, "rad", FINITE),
            ("max_rad", joint.limits.max_rad, "rad", FINITE),
        ],
    )?;
    // NOTE: both limits are known finite here, so a plain comparison cannot meet a NaN.
    if joint.limits.max_rad <= joint.limits.min_rad {
        return Err(SimError::BadParameter {
            scope: limits(),
            field: "max_rad",
            value: joint.limits.max_rad,
            unit: "rad",
            requirement: "must be above min_rad",
        });
    }
    let js = || format!("sim.joints[{i}]");
    let f = &sj.friction;
    check_all(
        js,
        &[
            (
                "viscous_nm_s_per_rad",
                f.viscous_nm_s_per_rad,
                "N m s/rad",
                NON_NEGATIVE,
            ),
            ("coulomb_nm", f.coulomb_nm, "N m", NON_NEGATIVE),
            ("static_nm", f.static_nm, "N m", NON_NEGATIVE),
            (
                "stribeck_velocity_rad_s",
                f.stribeck_velocity_rad_s,
                "rad/s",
                NON_NEGATIVE,
            ),
            (
                "spring_nm_per_rad",
                sj.spring_nm_per_rad,
                "N m/rad",
                NON_NEGATIVE,
            ),
            ("spring_preload_nm", sj.spring_preload_nm, "N m", FINITE),
            ("start_rad", sj.start_rad, "rad", FINITE),
        ],
    )?;
    match (&sj.link, chain) {
        (SimLink::Pendulum(p), false) => check_all(
            js,
            &[
                ("mass_kg", p.mass_kg, "kg", NON_NEGATIVE),
                ("com_m", p.com_m, "m", NON_NEGATIVE),
                ("inertia_kg_m2", p.inertia_kg_m2, "kg m^2", NON_NEGATIVE),
                ("gravity_offset_rad", p.gravity_offset_rad, "rad", FINITE),
            ],
        )?,
        (SimLink::Mdh(l), true) => {
            let finite = [l.alpha_rad, l.a_m, l.d_m, l.theta_offset_rad]
                .into_iter()
                .chain(l.com_m)
                .chain(l.inertia_kg_m2)
                .all(f64::is_finite);
            check_all(
                js,
                &[
                    ("mass_kg", l.mass_kg, "kg", NON_NEGATIVE),
                    ("mdh", if finite { 0.0 } else { f64::NAN }, "1", FINITE),
                ],
            )?;
        }
        _ => return Err(link_kind_mismatch(i)),
    }
    let s = &sj.sensors;
    check_all(
        || format!("sim.joints[{i}].sensors"),
        &[
            ("angle_offset_rad", s.angle_offset_rad, "rad", FINITE),
            ("angle_gain_error", s.angle_gain_error, "1", GAIN_ERROR),
            ("angle_noise_rad", s.angle_noise_rad, "rad", NON_NEGATIVE),
            (
                "angle_resolution_rad",
                s.angle_resolution_rad,
                "rad",
                NON_NEGATIVE,
            ),
            ("angle_delay_s", s.angle_delay_s, "s", DELAY),
            ("backlash_rad", s.backlash_rad, "rad", NON_NEGATIVE),
            (
                "angle_freezes_at_s",
                s.angle_freezes_at_s,
                "s",
                NON_NEGATIVE,
            ),
            (
                "torque_freezes_at_s",
                s.torque_freezes_at_s,
                "s",
                NON_NEGATIVE,
            ),
            ("torque_offset_nm", s.torque_offset_nm, "N m", FINITE),
            ("torque_gain_error", s.torque_gain_error, "1", GAIN_ERROR),
            ("torque_noise_nm", s.torque_noise_nm, "N m", NON_NEGATIVE),
            (
                "torque_bandwidth_hz",
                s.torque_bandwidth_hz,
                "Hz",
                NON_NEGATIVE,
            ),
            ("torque_delay_s", s.torque_delay_s, "s", DELAY),
            ("pressure_offset_pa", s.pressure_offset_pa, "Pa", FINITE),
            (
                "pressure_gain_error",
                s.pressure_gain_error,
                "1",
                GAIN_ERROR,
            ),
            ("force_offset_n", s.force_offset_n, "N", FINITE),
            ("force_gain_error", s.force_gain_error, "1", GAIN_ERROR),
            ("force_noise_n", s.force_noise_n, "N", NON_NEGATIVE),
            (
                "force_resolution_n",
                s.force_resolution_n,
                "N",
                NON_NEGATIVE,
            ),
        ],
    )?;
    if let Some(h) = &sj.human {
        check_all(
            || format!("sim.joints[{i}].human"),
            &[
                ("mass_kg", h.mass_kg, "kg", NON_NEGATIVE),
                ("com_m", h.com_m, "m", NON_NEGATIVE),
                (
                    "misalignment_rad",
                    h.misalignment_rad,
                    "rad",
                    (|v| v.abs() < 1.0, "must be within +/-1 rad"),
                ),
                ("cuff_human_m", h.cuff_human_m, "m", POSITIVE),
                ("cuff_robot_m", h.cuff_robot_m, "m", POSITIVE),
                (
                    "stiffness_nm_per_rad",
                    h.stiffness_nm_per_rad,
                    "N m/rad",
                    NON_NEGATIVE,
                ),
                (
                    "damping_nm_s_per_rad",
                    h.damping_nm_s_per_rad,
                    "N m s/rad",
                    NON_NEGATIVE,
                ),
                ("intent_amplitude_nm", h.intent_amplitude_nm, "N m", FINITE),
                (
                    "intent_frequency_hz",
                    h.intent_frequency_hz,
                    "Hz",
                    NON_NEGATIVE,
                ),
                ("intent_bias_nm", h.intent_bias_nm, "N m", FINITE),
                (
                    "intent_stiffness_nm_per_rad",
                    h.intent_stiffness_nm_per_rad,
                    "N m/rad",
                    NON_NEGATIVE,
                ),
                (
                    "intent_damping_nm_s_per_rad",
                    h.intent_damping_nm_s_per_rad,
                    "N m s/rad",
                    NON_NEGATIVE,
                ),
                (
                    "intent_motion_amplitude_rad",
                    h.intent_motion_amplitude_rad,
                    "rad",
                    NON_NEGATIVE,
                ),
                (
                    "intent_motion_centre_rad",
                    h.intent_motion_centre_rad,
                    "rad",
                    FINITE,
                ),
            ],
        )?;
        // A moving intent needs a frequency; a reach's move must fit in half its period.
        if h.intent_motion_amplitude_rad > 0.0 {
            check_all(
                || format!("sim.joints[{i}].human"),
                &[(
                    "intent_frequency_hz",
                    h.intent_frequency_hz,
                    "Hz",
                    (
                        |v| v.is_finite() && v > 0.0,
                        "must be > 0 when intent_motion_amplitude_rad > 0",
                    ),
                )],
            )?;
        }
        if let SimIntentProfile::Reach { move_s } = h.intent_profile {
            check_all(
                || format!("sim.joints[{i}].human"),
                &[("intent_profile.move_s", move_s, "s", POSITIVE)],
            )?;
            if h.intent_frequency_hz > 0.0 {
                check_all(
                    || format!("sim.joints[{i}].human"),
                    &[(
                        "intent_profile.move_s",
                        move_s * h.intent_frequency_hz,
                        "periods of intent_frequency_hz",
                        (|v| v <= 0.5, "must be at most half a period"),
                    )],
                )?;
            }
        }
    }
    match (&joint.actuator, &sj.actuator) {
        (Actuator::PamValve(v), SimActuator::Muscle(m)) => {
            check_all(
                || format!("joints[{i}].actuator"),
                &[("pressure_max_pa", v.pressure_max_pa, "Pa", POSITIVE)],
            )?;
            check_all(
                js,
                &[
                    ("pulley_radius_m", m.pulley_radius_m, "m", POSITIVE),
                    ("pam_length_m", m.pam_length_m, "m", POSITIVE),
                    ("pam_precontraction", m.precontraction, "1", FINITE),
                ],
            )?;
        }
        (Actuator::PamPair(p), SimActuator::Pair(g)) => {
            check_all(
                || format!("joints[{i}].actuator"),
                &[
                    ("pressure_max_pa", p.valve.pressure_max_pa, "Pa", POSITIVE),
                    ("nominal_pressure_pa", p.nominal_pressure_pa, "Pa", POSITIVE),
                ],
            )?;
            check_all(
                || format!("sim.joints[{i}].pair"),
                &[
                    ("disk_radius_m", g.geometry.disk_radius_m, "m", POSITIVE),
                    (
                        "anchor_distance_m",
                        g.geometry.anchor_distance_m - g.geometry.disk_radius_m,
                        "m",
                        (|v| v.is_finite() && v > 0.0, "must exceed disk_radius_m"),
                    ),
                    ("alpha_rad", g.geometry.alpha_rad, "rad", FINITE),
                    ("gamma_rad", g.geometry.gamma_rad, "rad", FINITE),
                    ("rest_length_m", g.rest_length_m, "m", POSITIVE),
                ],
            )?;
        }
        (Actuator::TorqueDrive(d), SimActuator::Drive(p)) => {
            check_all(
                || format!("joints[{i}].actuator"),
                &[("torque_max_nm", d.torque_max_nm, "N m", POSITIVE)],
            )?;
            check_all(
                || format!("sim.joints[{i}].drive"),
                &[
                    ("ripple_fraction", p.ripple_fraction, "1", NON_NEGATIVE),
                    ("cogging_nm", p.cogging_nm, "N m", NON_NEGATIVE),
                    ("ripple_per_rev", p.ripple_per_rev, "1", NON_NEGATIVE),
                    (
                        "load_friction_fraction",
                        p.load_friction_fraction,
                        "1",
                        NON_NEGATIVE,
                    ),
                    ("bandwidth_hz", p.bandwidth_hz, "Hz", NON_NEGATIVE),
                ],
            )?;
        }
        _ => return Err(actuator_kind_mismatch(i)),
    }
    Ok(())
}

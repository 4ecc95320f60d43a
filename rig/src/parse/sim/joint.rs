//! One `[[sim.joints]]` entry: link, friction, spring, actuator physics and the optional
//! sensor, human, payload and band tables.
//!
//! Which keys an entry has depends on two things read elsewhere: whether `[sim.chain]` is
//! present (an MDH link instead of a pendulum) and the `kind` of the joint's
//! `[joints.actuator]` (muscle, pair or drive keys). The keys of the other variants are
//! unknown keys, so that a pendulum key left in a chain rig, or a muscle key on a drive
//! joint, is reported rather than silently ignored.

use super::super::impedance::read_pair_geometry;
use super::super::reader::{Issues, Range, Table, TableArray};
use super::super::{ActuatorKind, JointParts};
use crate::errors::ConfigIssue;
use crate::types::{
    SimActuator, SimBand, SimDrive, SimFriction, SimHuman, SimIntentProfile, SimJoint, SimLink,
    SimMdhLink, SimMuscle, SimPamPair, SimPayload, SimPendulum, SimSensors,
};

/// What one `[[sim.joints]]` entry is read against.
struct Context<'j> {
    /// Index of the entry, and of the joint it must follow.
    index: usize,
    /// The `[[joints]]` entry at the same index, if there is one.
    joint: Option<&'j JointParts>,
    /// `[sim.chain]` is present: the link is an MDH link, not a pendulum.
    chain: bool,
}

/// `[[sim.joints]]`: one plant per joint, same names, same order.
pub(super) fn read_sim_joints(
    issues: &mut Issues,
    array: TableArray,
    joints: &[JointParts],
    chain: bool,
) -> Option<Vec<SimJoint>> {
    // With no joints (reported at `joints`) there is no count to compare with.
    if array.len != joints.len() && !joints.is_empty() {
        issues.push(ConfigIssue {
            origin: array.origin.clone(),
            key_path: array.path.clone(),
            reason: format!(
                "must have one entry per joint, in the order of [[joints]] (got {} for {} joints)",
                array.len,
                joints.len()
            ),
        });
    }
    let read: Vec<Option<SimJoint>> = array
        .tables
        .into_iter()
        .enumerate()
        .map(|(index, t)| {
            let cx = Context {
                index,
                joint: joints.get(index),
                chain,
            };
            read_sim_joint(issues, t, &cx)
        })
        .collect();
    read.into_iter().collect()
}

fn read_sim_joint(issues: &mut Issues, mut t: Table, cx: &Context) -> Option<SimJoint> {
    let name_ok = check_sim_joint_name(issues, &mut t, cx);
    let link = if cx.chain {
        read_mdh_link(issues, &mut t).map(SimLink::Mdh)
    } else {
        read_pendulum(issues, &mut t).map(SimLink::Pendulum)
    };
    let friction = read_friction(issues, &mut t);
    let spring = t.req_f64(
        issues,
        "spring_nm_per_rad",
        Range::closed(0.0, 1000.0),
        "N m/rad",
    );
    let preload = t.req_f64(
        issues,
        "spring_preload_nm",
        Range::closed(0.0, 100.0),
        "N m",
    );
    let actuator = read_sim_actuator(issues, &mut t, cx.joint.and_then(|j| j.actuator_kind));
    let start = read_start(issues, &mut t, cx);
    let sensors = t
        .maybe_read(issues, "sensors", read_sensors)
        .map(Option::unwrap_or_default);
    let human = t.maybe_read(issues, "human", read_human);
    let payload = t.maybe_read(issues, "payload", read_payload);
    let band = t.maybe_read(issues, "band", read_band);
    t.finish(issues);
    name_ok?;
    Some(SimJoint {
        link: link?,
        friction: friction?,
        spring_nm_per_rad: spring?,
        spring_preload_nm: preload?,
        actuator: actuator?,
        sensors: sensors?,
        human: human?,
        payload: payload?,
        band: band?,
        start_rad: start?.to_radians(),
    })
}

/// The name must repeat the name of the joint at the same index; `None` if it does not.
fn check_sim_joint_name(issues: &mut Issues, t: &mut Table, cx: &Context) -> Option<()> {
    let name = t.req_str(issues, "name")?;
    // Without a joint (too many entries, reported already) or a valid joint name (reported
    // at the joint) there is nothing to compare with.
    let Some(expected) = cx.joint.and_then(|j| j.name.as_deref()) else {
        return Some(());
    };
    if name != expected {
        let index = cx.index;
        let reason = format!("must be {expected:?}, the name of joints[{index}] (got {name:?})");
        t.report(issues, "name", reason);
        return None;
    }
    Some(())
}

/// `start_deg`, which must lie within the limits of the joint at the same index.
fn read_start(issues: &mut Issues, t: &mut Table, cx: &Context) -> Option<f64> {
    let start = t.req_f64(issues, "start_deg", Range::FINITE, "deg")?;
    if let Some((min, max)) = cx.joint.and_then(|j| j.limits_deg)
        && !(min..=max).contains(&start)
    {
        let index = cx.index;
        let reason = format!(
            "must be within the limits of joints[{index}], [{min}, {max}] deg (got {start})"
        );
        t.report(issues, "start_deg", reason);
        return None;
    }
    Some(start)
}

/// The independent link of a rig without `[sim.chain]`.
fn read_pendulum(issues: &mut Issues, t: &mut Table) -> Option<SimPendulum> {
    let mass = t.req_f64(issues, "mass_kg", Range::open_closed(0.0, 100.0), "kg");
    let com = t.req_f64(issues, "com_mm", Range::closed(0.0, 2000.0), "mm");
    let inertia = t.req_f64(issues, "inertia_kg_m2", Range::closed(0.0, 10.0), "kg m^2");
    let gravity_offset = t.opt_f64(issues, "gravity_offset_deg", Range::FINITE, "deg", 0.0);
    Some(SimPendulum {
        mass_kg: mass?,
        com_m: com? / 1000.0,
        inertia_kg_m2: inertia?,
        gravity_offset_rad: gravity_offset?.to_radians(),
    })
}

/// One link of the chain: its MDH row and its full inertia.
pub(in crate::parse) fn read_mdh_link(issues: &mut Issues, t: &mut Table) -> Option<SimMdhLink> {
    // alpha_deg, a_mm, d_mm, theta_offset_deg: mixed units, so only finiteness is common.
    let mdh: Option<[f64; 4]> = t.req_f64_array(issues, "mdh", Range::FINITE, "");
    let mass = t.req_f64(issues, "mass_kg", Range::closed(0.0, 100.0), "kg");
    let com: Option<[f64; 3]> =
        t.req_f64_array(issues, "com_xyz_mm", Range::closed(-2000.0, 2000.0), "mm");
    let inertia = t
        .req_f64_array(
            issues,
            "inertia_kg_m2",
            Range::closed(-10.0, 10.0),
            "kg m^2",
        )
        .and_then(|inertia| {
            let why = unphysical_inertia(&inertia);
            if let Some(why) = &why {
                let reason = format!("not the inertia of a body: {why}");
                t.report(issues, "inertia_kg_m2", reason);
            }
            why.is_none().then_some(inertia)
        });
    let [alpha, a, d, theta] = mdh?;
    Some(SimMdhLink {
        alpha_rad: alpha.to_radians(),
        a_m: a / 1000.0,
        d_m: d / 1000.0,
        theta_offset_rad: theta.to_radians(),
        mass_kg: mass?,
        com_m: com?.map(|x| x / 1000.0),
        inertia_kg_m2: inertia?,
    })
}

/// Why `[ixx, iyy, izz, ixy, ixz, iyz]` is not the inertia of any body about its centre of
/// mass; `None` if it is one. The products are read as the elements of the tensor
/// (`ixy = -sum m x y`, as in URDF), so that the matrix is `[[ixx, ixy, ixz], [ixy, iyy, iyz],
/// [ixz, iyz, izz]]`.
///
/// A tensor is physical exactly when the second moment of the mass,
/// `S = sum m r r^T = trace(I)/2 * E - I`, is positive semi-definite. Its diagonal gives the
/// triangle inequalities (`ixx + iyy >= izz`: `2 sum m z^2 >= 0`), which are checked first for
/// the clearer message; the rest catches products too large for the moments. Values computed
/// elsewhere may sit on a boundary (a thin rod, a flat plate) with rounding, hence a relative
/// tolerance.
fn unphysical_inertia(inertia: &[f64; 6]) -> Option<String> {
    let [ixx, iyy, izz, ixy, ixz, iyz] = *inertia;
    let moments = [("ixx", ixx), ("iyy", iyy), ("izz", izz)];
    if let Some((name, value)) = moments.iter().find(|(_, value)| *value < 0.0) {
        return Some(format!("{name} must be >= 0 (got {value})"));
    }
    let scale = ixx + iyy + izz;
    let tolerance = 1e-9 * scale;
    for k in 0..3 {
        let (a, b, c) = (moments[k], moments[(k + 1) % 3], moments[(k + 2) % 3]);
        if a.1 + b.1 < c.1 - tolerance {
            return Some(format!(
                "{} + {} must be >= {} (got {} + {} < {})",
                a.0, b.0, c.0, a.1, b.1, c.1
            ));
        }
    }
    let half = scale / 2.0;
    let s = [
        [half - ixx, -ixy, -ixz],
        [-ixy, half - iyy, -iyz],
        [-ixz, -iyz, half - izz],
    ];
    let minors_2x2 = [
        s[0][0] * s[1][1] - s[0][1] * s[0][1],
        s[0][0] * s[2][2] - s[0][2] * s[0][2],
        s[1][1] * s[2][2] - s[1][2] * s[1][2],
    ];
    let det = s[0][0] * minors_2x2[2] - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
        + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
    let tolerance_2 = 1e-9 * scale * scale;
    let tolerance_3 = 1e-9 * scale * scale * scale;
    if minors_2x2.iter().any(|m| *m < -tolerance_2) || det < -tolerance_3 {
        return Some(
            "the products ixy, ixz, iyz are too large for the moments ixx, iyy, izz \
             (read as tensor elements, ixy = -sum m x y)"
                .to_string(),
        );
    }
    None
}

/// Viscous, Coulomb and Stribeck friction; `static_nm` defaults to the Coulomb level, which
/// gives no Stribeck dip.
fn read_friction(issues: &mut Issues, t: &mut Table) -> Option<SimFriction> {
    let viscous = t.req_f64(
        issues,
        "viscous_nm_s_per_rad",
        Range::closed(0.0, 100.0),
        "N m s/rad",
    );
    let coulomb = t.req_f64(issues, "coulomb_nm", Range::closed(0.0, 100.0), "N m");
    let static_nm = t.maybe_f64(issues, "static_nm", Range::closed(0.0, 100.0), "N m");
    let stribeck = t.opt_f64(
        issues,
        "stribeck_velocity_deg_s",
        Range::open_closed(0.0, 1000.0),
        "deg/s",
        5.0,
    );
    // Breakaway below the sliding level would be a friction that grows once moving.
    let static_nm = match (static_nm?, coulomb) {
        (Some(s), Some(c)) if s < c => {
            let reason = format!("must be at least coulomb_nm (got {s} < {c})");
            t.report(issues, "static_nm", reason);
            None
        }
        (Some(s), _) => Some(s),
        (None, c) => c,
    };
    Some(SimFriction {
        viscous_nm_s_per_rad: viscous?,
        coulomb_nm: coulomb?,
        static_nm: static_nm?,
        stribeck_velocity_rad_s: stribeck?.to_radians(),
    })
}

/// The actuator physics of the joint's actuator kind; with the kind unknown (reported at the
/// joint) nothing can be said about the keys, so the rest of the entry is accepted quietly.
fn read_sim_actuator(
    issues: &mut Issues,
    t: &mut Table,
    kind: Option<ActuatorKind>,
) -> Option<SimActuator> {
    match kind {
        Some(ActuatorKind::PamValve) => read_muscle(issues, t).map(SimActuator::Muscle),
        Some(ActuatorKind::PamPair) => t
            .req_table(issues, "pair")
            .and_then(|pair| read_pair(issues, pair))
            .map(SimActuator::Pair),
        Some(ActuatorKind::TorqueDrive) => t
            .maybe_read(issues, "drive", read_drive)
            .map(|drive| SimActuator::Drive(drive.unwrap_or_default())),
        None => {
            t.accept_rest();
            None
        }
    }
}

/// The single muscle of a `pam_valve` joint; its keys sit at the entry's top level.
fn read_muscle(issues: &mut Issues, t: &mut Table) -> Option<SimMuscle> {
    let pulley = t.req_f64(
        issues,
        "pulley_radius_mm",
        Range::open_closed(0.0, 500.0),
        "mm",
    );
    let length = t.req_f64(
        issues,
        "pam_length_mm",
        Range::open_closed(0.0, 5000.0),
        "mm",
    );
    let precontraction = t.req_f64(issues, "pam_precontraction", Range::closed(0.0, 0.3), "");
    Some(SimMuscle {
        pulley_radius_m: pulley? / 1000.0,
        pam_length_m: length? / 1000.0,
        precontraction: precontraction?,
    })
}

/// `[sim.joints.pair]`. The anchors must lie outside the disk, or the muscles would have to
/// pass through it.
fn read_pair(issues: &mut Issues, mut t: Table) -> Option<SimPamPair> {
    let geometry = read_pair_geometry(issues, &mut t);
    let rest = t.req_f64(issues, "rest_length_mm", Range::above(0.0), "mm");
    t.finish(issues);
    Some(SimPamPair {
        geometry: geometry?,
        rest_length_m: rest? / 1000.0,
    })
}

/// `[sim.joints.drive]`: every key optional, 0 (an ideal drive) by default.
fn read_drive(issues: &mut Issues, mut t: Table) -> Option<SimDrive> {
    let fraction = Range::closed(0.0, 0.5);
    let ripple = t.opt_f64(issues, "ripple_fraction", fraction, "", 0.0);
    let cogging = t.opt_f64(issues, "cogging_nm", Range::closed(0.0, 10.0), "N m", 0.0);
    let per_rev = t.opt_f64(
        issues,
        "ripple_per_rev",
        Range::closed(0.0, 100_000.0),
        "",
        0.0,
    );
    let load = t.opt_f64(issues, "load_friction_fraction", fraction, "", 0.0);
    let bandwidth = t.opt_f64(
        issues,
        "bandwidth_hz",
        Range::closed(0.0, 10_000.0),
        "Hz",
        0.0,
    );
    let stiffness = t.opt_f64(
        issues,
        "gear_stiffness_nm_per_rad",
        Range::closed(0.0, 1e7),
        "N m/rad",
        0.0,
    );
    t.finish(issues);
    Some(SimDrive {
        ripple_fraction: ripple?,
        cogging_nm: cogging?,
        ripple_per_rev: per_rev?,
        load_friction_fraction: load?,
        bandwidth_hz: bandwidth?,
        gear_stiffness_nm_per_rad: stiffness?,
    })
}

/// Gain errors of every sensor: a reading `(1 + e)` times the truth.
const GAIN_ERROR: Range = Range::closed(-0.5, 0.5);
/// Measurement delays of the angle and torque channels, ms.
const DELAY_MS: Range = Range::closed(0.0, 100.0);
/// Angle noise, resolution and backlash, deg.
const SMALL_ANGLE_DEG: Range = Range::closed(0.0, 10.0);

/// `[sim.joints.sensors]`: every key optional, 0 (a perfect sensor) by default.
fn read_sensors(issues: &mut Issues, mut t: Table) -> Option<SimSensors> {
    let angle_offset = t.opt_f64(issues, "angle_offset_deg", Range::FINITE, "deg", 0.0);
    let angle_gain = t.opt_f64(issues, "angle_gain_error", GAIN_ERROR, "", 0.0);
    let angle_noise = t.opt_f64(issues, "angle_noise_deg", SMALL_ANGLE_DEG, "deg", 0.0);
    let angle_resolution = t.opt_f64(issues, "angle_resolution_deg", SMALL_ANGLE_DEG, "deg", 0.0);
    let angle_delay = t.opt_f64(issues, "angle_delay_ms", DELAY_MS, "ms", 0.0);
    let backlash = t.opt_f64(issues, "backlash_deg", SMALL_ANGLE_DEG, "deg", 0.0);
    let freezes_at = t.opt_f64(issues, "angle_freezes_at_s", Range::at_least(0.0), "s", 0.0);
    let torque_freezes_at = t.opt_f64(
        issues,
        "torque_freezes_at_s",
        Range::at_least(0.0),
        "s",
        0.0,
    );
    let torque_offset = t.opt_f64(
        issues,
        "torque_offset_nm",
        Range::closed(-100.0, 100.0),
        "N m",
        0.0,
    );
    let torque_gain = t.opt_f64(issues, "torque_gain_error", GAIN_ERROR, "", 0.0);
    let torque_noise = t.opt_f64(
        issues,
        "torque_noise_nm",
        Range::closed(0.0, 10.0),
        "N m",
        0.0,
    );
    let torque_bandwidth = t.opt_f64(
        issues,
        "torque_bandwidth_hz",
        Range::closed(0.0, 10_000.0),
        "Hz",
        0.0,
    );
    let torque_delay = t.opt_f64(issues, "torque_delay_ms", DELAY_MS, "ms", 0.0);
    let pressure_offset = t.opt_f64(
        issues,
        "pressure_offset_kpa",
        Range::closed(-100.0, 100.0),
        "kPa",
        0.0,
    );
    let pressure_gain = t.opt_f64(issues, "pressure_gain_error", GAIN_ERROR, "", 0.0);
    let force_offset = t.opt_f64(issues, "force_offset_n", Range::FINITE, "N", 0.0);
    let force_gain = t.opt_f64(issues, "force_gain_error", GAIN_ERROR, "", 0.0);
    let force_noise = t.opt_f64(issues, "force_noise_n", Range::closed(0.0, 100.0), "N", 0.0);
    let force_resolution = t.opt_f64(
        issues,
        "force_resolution_n",
        Range::closed(0.0, 10.0),
        "N",
        0.0,
    );
    t.finish(issues);
    Some(SimSensors {
        angle_offset_rad: angle_offset?.to_radians(),
        angle_gain_error: angle_gain?,
        angle_noise_rad: angle_noise?.to_radians(),
        angle_resolution_rad: angle_resolution?.to_radians(),
        angle_delay_s: angle_delay? / 1000.0,
        backlash_rad: backlash?.to_radians(),
        angle_freezes_at_s: freezes_at?,
        torque_freezes_at_s: torque_freezes_at?,
        torque_offset_nm: torque_offset?,
        torque_gain_error: torque_gain?,
        torque_noise_nm: torque_noise?,
        torque_bandwidth_hz: torque_bandwidth?,
        torque_delay_s: torque_delay? / 1000.0,
        pressure_offset_pa: pressure_offset? * 1000.0,
        pressure_gain_error: pressure_gain?,
        force_offset_n: force_offset?,
        force_gain_error: force_gain?,
        force_noise_n: force_noise?,
        force_resolution_n: force_resolution?,
    })
}

/// `[sim.joints.human]`: the segment's mass and centre of mass are required, everything else
/// defaults to an aligned, passive-free, intent-free limb with the cuff at the centre of mass.
fn read_human(issues: &mut Issues, mut t: Table) -> Option<SimHuman> {
    let mass = t.req_f64(issues, "mass_kg", Range::closed(0.0, 50.0), "kg");
    let com = t.req_f64(issues, "com_mm", Range::closed(0.0, 2000.0), "mm");
    let misalignment = t.opt_f64(
        issues,
        "misalignment_deg",
        Range::closed(-45.0, 45.0),
        "deg",
        0.0,
    );
    let angle_offset = t.opt_f64(issues, "angle_offset_deg", Range::FINITE, "deg", 0.0);
    let cuff_human = read_cuff(issues, &mut t, "cuff_human_mm", ("com_mm", com));
    let cuff_robot = read_cuff(
        issues,
        &mut t,
        "cuff_robot_mm",
        ("cuff_human_mm", cuff_human),
    );
    let stiffness = t.opt_f64(
        issues,
        "stiffness_nm_per_rad",
        Range::closed(0.0, 100.0),
        "N m/rad",
        0.0,
    );
    let damping = t.opt_f64(
        issues,
        "damping_nm_s_per_rad",
        Range::closed(0.0, 10.0),
        "N m s/rad",
        0.0,
    );
    let rest = t.opt_f64(issues, "rest_deg", Range::FINITE, "deg", 0.0);
    let intent = t.opt_f64(issues, "intent_nm", Range::FINITE, "N m", 0.0);
    let intent_hz = t.opt_f64(issues, "intent_hz", Range::closed(0.0, 20.0), "Hz", 0.0);
    let intent_bias = t.opt_f64(issues, "intent_bias_nm", Range::FINITE, "N m", 0.0);
    let intent_start = t.opt_f64(issues, "intent_start_s", Range::at_least(0.0), "s", 0.0);
    let motion = read_intended_motion(issues, &mut t, intent_hz);
    t.finish(issues);
    let motion = motion?;
    Some(SimHuman {
        mass_kg: mass?,
        com_m: com? / 1000.0,
        misalignment_rad: misalignment?.to_radians(),
        angle_offset_rad: angle_offset?.to_radians(),
        cuff_human_m: cuff_human? / 1000.0,
        cuff_robot_m: cuff_robot? / 1000.0,
        stiffness_nm_per_rad: stiffness?,
        damping_nm_s_per_rad: damping?,
        rest_rad: rest?.to_radians(),
        intent_amplitude_nm: intent?,
        intent_frequency_hz: intent_hz?,
        intent_bias_nm: intent_bias?,
        intent_start_s: intent_start?,
        intent_stiffness_nm_per_rad: motion.stiffness_nm_per_rad,
        intent_damping_nm_s_per_rad: motion.damping_nm_s_per_rad,
        intent_motion_amplitude_rad: motion.amplitude_deg.to_radians(),
        intent_motion_centre_rad: motion.centre_deg.to_radians(),
        intent_profile: motion.profile,
    })
}

/// The motion-intent keys of `[sim.joints.human]`, in the file's units.
struct IntendedMotion {
    stiffness_nm_per_rad: f64,
    damping_nm_s_per_rad: f64,
    amplitude_deg: f64,
    centre_deg: f64,
    profile: SimIntentProfile,
}

/// The intended motion `q_h(t)` and the muscle impedance that pulls towards it; `intent_hz`
/// is the table's, read by the caller. A motion (`intent_deg > 0`) needs a frequency, and a
/// reach's move must fit in half a period, or the target would have to be in two places at
/// once. `intent_move_s` belongs to `"reach"` only: under `"sine"` it is an unknown key.
fn read_intended_motion(
    issues: &mut Issues,
    t: &mut Table,
    intent_hz: Option<f64>,
) -> Option<IntendedMotion> {
    let stiffness = t.opt_f64(
        issues,
        "intent_stiffness_nm_per_rad",
        Range::closed(0.0, 1000.0),
        "N m/rad",
        0.0,
    );
    let damping = t.opt_f64(
        issues,
        "intent_damping_nm_s_per_rad",
        Range::closed(0.0, 100.0),
        "N m s/rad",
        0.0,
    );
    let mut amplitude = t.opt_f64(issues, "intent_deg", Range::closed(0.0, 180.0), "deg", 0.0);
    let centre = t.opt_f64(issues, "intent_centre_deg", Range::FINITE, "deg", 0.0);
    let kind = t.opt_choice(issues, "intent_profile", &["sine", "reach"], "sine");
    if let (Some(a), Some(f)) = (amplitude, intent_hz)
        && a > 0.0
        && f <= 0.0
    {
        let reason = format!("must be > 0 Hz when intent_deg > 0 (got {f}, intent_deg = {a})");
        t.report(issues, "intent_hz", reason);
        amplitude = None;
    }
    // NOTE: with an unknown profile the move is still read, so that its own problems show.
    let profile = match kind {
        Some("sine") => Some(SimIntentProfile::Sine),
        _ => {
            let mut move_s = t.opt_f64(issues, "intent_move_s", Range::above(0.0), "s", 0.6);
            if let (Some(m), Some(f)) = (move_s, intent_hz)
                && f > 0.0
                && m > 0.5 / f
            {
                let half = 0.5 / f;
                let reason = format!(
                    "must fit in half a period of intent_hz = {f} Hz, {half} s (got {m} s): \
                     the target moves out and back once per period"
                );
                t.report(issues, "intent_move_s", reason);
                move_s = None;
            }
            kind.and(move_s.map(|move_s| SimIntentProfile::Reach { move_s }))
        }
    };
    Some(IntendedMotion {
        stiffness_nm_per_rad: stiffness?,
        damping_nm_s_per_rad: damping?,
        amplitude_deg: amplitude?,
        centre_deg: centre?,
        profile: profile?,
    })
}

/// A cuff distance in mm, `> 0`, defaulting to another distance (`(key, value)`); `None` if
/// that default is unknown (its issue is reported) or 0, where the cuff must be given.
fn read_cuff(
    issues: &mut Issues,
    t: &mut Table,
    key: &'static str,
    (default_key, default): (&str, Option<f64>),
) -> Option<f64> {
    if let Some(given) = t.maybe_f64(issues, key, Range::above(0.0), "mm")? {
        return Some(given);
    }
    let default = default?;
    if default <= 0.0 {
        let reason = format!("missing, and its default {default_key} is {default}: must be > 0 mm");
        t.report(issues, key, reason);
        return None;
    }
    Some(default)
}

/// `[sim.joints.payload]`.
fn read_payload(issues: &mut Issues, mut t: Table) -> Option<SimPayload> {
    let mass = t.req_f64(issues, "mass_kg", Range::closed(0.0, 100.0), "kg");
    let position: Option<[f64; 3]> = t.req_f64_array(issues, "position_mm", Range::FINITE, "mm");
    let from = t.opt_f64(issues, "from_s", Range::at_least(0.0), "s", 0.0);
    t.finish(issues);
    Some(SimPayload {
        mass_kg: mass?,
        position_m: position?.map(|x| x / 1000.0),
        from_s: from?,
    })
}

/// `[sim.joints.band]`.
fn read_band(issues: &mut Issues, mut t: Table) -> Option<SimBand> {
    let stiffness = t.req_f64(
        issues,
        "stiffness_nm_per_rad",
        Range::open_closed(0.0, 100.0),
        "N m/rad",
    );
    let rest = t.req_f64(issues, "rest_deg", Range::FINITE, "deg");
    let stretched_by = t.opt_choice(issues, "stretched_by", &["flexion", "extension"], "flexion");
    t.finish(issues);
    Some(SimBand {
        stiffness_nm_per_rad: stiffness?,
        rest_rad: rest?.to_radians(),
        stretched_by_flexion: stretched_by? == "flexion",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bodies_have_physical_inertia() {
        // Solid box 0.1 x 0.2 x 0.3 m, 1 kg, about its centre in its own axes.
        let (x, y, z) = (0.01, 0.04, 0.09);
        let boxed = [
            (y + z) / 12.0,
            (x + z) / 12.0,
            (x + y) / 12.0,
            0.0,
            0.0,
            0.0,
        ];
        assert_eq!(unphysical_inertia(&boxed), None);
        // Thin rod along z and a flat plate in xy: on the boundary, still physical.
        assert_eq!(unphysical_inertia(&[0.01, 0.01, 0.0, 0.0, 0.0, 0.0]), None);
        assert_eq!(unphysical_inertia(&[0.01, 0.02, 0.03, 0.0, 0.0, 0.0]), None);
        // The plate turned 45 deg about x: products appear, the tensor stays physical.
        let (c, s) = (0.5f64.sqrt(), 0.5f64.sqrt());
        let (iyy, izz) = (0.02, 0.03);
        let turned = [
            0.01,
            c * c * iyy + s * s * izz,
            s * s * iyy + c * c * izz,
            0.0,
            0.0,
            c * s * (iyy - izz),
        ];
        assert_eq!(unphysical_inertia(&turned), None);
        assert_eq!(unphysical_inertia(&[0.0; 6]), None, "a massless link");
    }

    #[test]
    fn impossible_inertias_are_named() {
        let why = unphysical_inertia(&[0.01, 0.01, 0.05, 0.0, 0.0, 0.0]).expect("izz too big");
        assert_eq!(why, "ixx + iyy must be >= izz (got 0.01 + 0.01 < 0.05)");
        let why = unphysical_inertia(&[-0.01, 0.01, 0.01, 0.0, 0.0, 0.0]).expect("negative");
        assert_eq!(why, "ixx must be >= 0 (got -0.01)");
        let why = unphysical_inertia(&[0.01, 0.01, 0.01, 0.009, 0.0, 0.0]).expect("products");
        assert!(why.starts_with("the products"), "{why}");
    }
}

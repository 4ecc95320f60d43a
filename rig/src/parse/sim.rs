//! `[sim]`: the plant simulated behind the virtual bus.
//!
//! The shared parts (valve, muscle type, end stops, the chain's base, disturbances) are read
//! here; one `[[sim.joints]]` entry is read by [`joint`], against the `[[joints]]` entry at the
//! same index, whose actuator kind decides which actuator keys the plant has.

mod joint;

pub(super) use joint::read_mdh_link;

use super::reader::{IntRange, Issues, Range, Table, TableArray};
use super::{JointParts, unknown_joint_reason};
use crate::types::{
    SimChain, SimConfig, SimDisturbance, SimEndStops, SimPam, SimPamHysteresis, SimValve,
};

/// `[sim]`, required on the virtual bus; `Some(None)` when absent and not required.
pub(super) fn read_sim_if_any(
    issues: &mut Issues,
    top: &mut Table,
    virtual_bus: bool,
    joints: &[JointParts],
) -> Option<Option<SimConfig>> {
    if virtual_bus && !top.has("sim") {
        top.report(
            issues,
            "sim",
            "missing required key (required when bus.kind = \"virtual\")",
        );
    }
    match top.maybe_table(issues, "sim")? {
        Some(sim) => read_sim(issues, sim, joints).map(Some),
        None if virtual_bus => None,
        None => Some(None),
    }
}

fn read_sim(issues: &mut Issues, mut t: Table, joints: &[JointParts]) -> Option<SimConfig> {
    let seed = t.opt_int(issues, "seed", IntRange::at_least(0), "", 0);
    let gravity = t.opt_f64(
        issues,
        "gravity_m_s2",
        Range::closed(0.0, 20.0),
        "m/s^2",
        9.81,
    );
    let valve = t
        .req_table(issues, "valve")
        .and_then(|v| read_sim_valve(issues, v));
    let (pam, pam_hysteresis) = read_sim_pam_if_any(issues, &mut t, joints);
    let end_stops = t
        .maybe_read(issues, "end_stops", read_end_stops)
        .map(Option::unwrap_or_default);
    // The link keys of every joint depend on whether the chain is there at all, even if the
    // table itself is wrong (reported here).
    let chain_given = t.has("chain");
    let chain = t.maybe_read(issues, "chain", read_chain);
    let sim_joints = t
        .req_table_array(issues, "joints")
        .and_then(|array| joint::read_sim_joints(issues, array, joints, chain_given));
    let disturbances = match t.maybe_table_array(issues, "disturbances") {
        Some(Some(array)) => read_disturbances(issues, array, joints),
        Some(None) => Some(Vec::new()),
        None => None,
    };
    t.finish(issues);
    Some(SimConfig {
        seed: seed?,
        gravity_m_s2: gravity?,
        valve: valve?,
        pam: pam?,
        pam_hysteresis: pam_hysteresis?,
        end_stops: end_stops?,
        chain: chain?,
        joints: sim_joints?,
        disturbances: disturbances?,
    })
}

fn read_sim_valve(issues: &mut Issues, mut t: Table) -> Option<SimValve> {
    let tau = t.req_f64(issues, "tau_ms", Range::open_closed(0.0, 1000.0), "ms");
    let noise = t.opt_f64(issues, "noise_kpa", Range::closed(0.0, 50.0), "kPa", 0.0);
    // NOTE: the two optional valve effects are asked for only when present, so that the
    // "unknown key (expected one of: ...)" list of a file without them stays `tau_ms,
    // noise_kpa` as before (rig/tests/overrides.rs pins that message).
    let delay = if t.has("delay_ms") {
        t.opt_f64(issues, "delay_ms", Range::closed(0.0, 100.0), "ms", 0.0)
    } else {
        Some(0.0)
    };
    let rate = if t.has("rate_limit_mpa_s") {
        t.opt_f64(
            issues,
            "rate_limit_mpa_s",
            Range::at_least(0.0),
            "MPa/s",
            0.0,
        )
    } else {
        Some(0.0)
    };
    t.finish(issues);
    Some(SimValve {
        tau_s: tau? / 1000.0,
        noise_pa: noise? * 1000.0,
        delay_s: delay? / 1000.0,
        rate_limit_pa_s: rate? * 1e6,
    })
}

/// The muscle type of a rig without muscles, where `[sim.pam]` may be left out: the DMSP-20
/// with the Tondu-Lopez default `k`. Nothing uses it, but [`SimConfig::pam`] is not optional.
fn default_sim_pam() -> SimPam {
    SimPam {
        radius_m: 0.010,
        braid_angle_rad: 25f64.to_radians(),
        contraction_k: 1.25,
    }
}

/// `[sim.pam]`, required when a joint is driven by muscles, defaults otherwise. Each half is
/// `None` if it has issues.
fn read_sim_pam_if_any(
    issues: &mut Issues,
    t: &mut Table,
    joints: &[JointParts],
) -> (Option<SimPam>, Option<SimPamHysteresis>) {
    let muscles = joints
        .iter()
        .any(|j| j.actuator_kind.is_some_and(|kind| kind.has_muscles()));
    match t.maybe_table(issues, "pam") {
        Some(Some(pam)) => read_sim_pam(issues, pam),
        Some(None) if muscles => {
            t.report(
                issues,
                "pam",
                "missing required key (required when a joint's actuator is pam_valve or pam_pair)",
            );
            (None, None)
        }
        Some(None) => (Some(default_sim_pam()), Some(SimPamHysteresis::default())),
        None => (None, None),
    }
}

/// `[sim.pam]` and its optional `[sim.pam.hysteresis]`; each half is `None` if it has issues.
fn read_sim_pam(issues: &mut Issues, mut t: Table) -> (Option<SimPam>, Option<SimPamHysteresis>) {
    let radius = t.req_f64(issues, "radius_mm", Range::open_closed(0.0, 100.0), "mm");
    let braid = t.req_f64(issues, "braid_angle_deg", Range::open(5.0, 45.0), "deg");
    let k = t.opt_f64(issues, "contraction_k", Range::closed(1.0, 3.0), "", 1.25);
    let hysteresis = t
        .maybe_read(issues, "hysteresis", read_sim_pam_hysteresis)
        .map(Option::unwrap_or_default);
    t.finish(issues);
    let pam = (|| {
        Some(SimPam {
            radius_m: radius? / 1000.0,
            braid_angle_rad: braid?.to_radians(),
            contraction_k: k?,
        })
    })();
    (pam, hysteresis)
}

/// `[sim.pam.hysteresis]`: every key optional, defaults from [`SimPamHysteresis::default`].
fn read_sim_pam_hysteresis(issues: &mut Issues, mut t: Table) -> Option<SimPamHysteresis> {
    let d = SimPamHysteresis::default();
    let enabled = t.opt_bool(issues, "enabled", d.enabled);
    let friction = t.opt_f64(
        issues,
        "friction_n",
        Range::closed(0.0, 500.0),
        "N",
        d.friction_n,
    );
    let per_mpa = t.opt_f64(
        issues,
        "friction_n_per_mpa",
        Range::closed(0.0, 1000.0),
        "N/MPa",
        d.friction_n_per_pa * 1e6,
    );
    let asymmetry = t.opt_f64(issues, "asymmetry", Range::open(-1.0, 1.0), "", d.asymmetry);
    let presliding = t.opt_f64(
        issues,
        "presliding_contraction",
        Range::closed(1e-4, 0.05),
        "",
        d.presliding_contraction,
    );
    let exponent = t.opt_f64(issues, "exponent", Range::closed(1.0, 10.0), "", d.exponent);
    let viscous = t.opt_f64(
        issues,
        "viscous_n_s",
        Range::closed(0.0, 5000.0),
        "N s",
        d.viscous_n_s,
    );
    t.finish(issues);
    Some(SimPamHysteresis {
        enabled: enabled?,
        friction_n: friction?,
        friction_n_per_pa: per_mpa? * 1e-6,
        asymmetry: asymmetry?,
        presliding_contraction: presliding?,
        exponent: exponent?,
        viscous_n_s: viscous?,
    })
}

/// `[sim.end_stops]`: every key optional, defaults from [`SimEndStops::default`]. An absent
/// margin takes the default in radians as is, rather than through degrees and back.
fn read_end_stops(issues: &mut Issues, mut t: Table) -> Option<SimEndStops> {
    let d = SimEndStops::default();
    let margin = t.maybe_f64(issues, "margin_deg", Range::closed(0.0, 90.0), "deg");
    let stiffness = t.opt_f64(
        issues,
        "stiffness_nm_per_rad",
        Range::open_closed(0.0, 1e5),
        "N m/rad",
        d.stiffness_nm_per_rad,
    );
    let damping = t.opt_f64(
        issues,
        "damping_nm_s_per_rad",
        Range::closed(0.0, 1000.0),
        "N m s/rad",
        d.damping_nm_s_per_rad,
    );
    t.finish(issues);
    Some(SimEndStops {
        margin_rad: margin?.map_or(d.margin_rad, f64::to_radians),
        stiffness_nm_per_rad: stiffness?,
        damping_nm_s_per_rad: damping?,
    })
}

/// `[sim.chain]`: the base of the coupled chain; both keys optional.
fn read_chain(issues: &mut Issues, mut t: Table) -> Option<SimChain> {
    let base = read_chain_base(issues, &mut t);
    t.finish(issues);
    base
}

/// The base of a chain, `base_rotation_deg` and `gravity_direction` (normalised), as
/// `[sim.chain]` and `[model]` write it.
pub(super) fn read_chain_base(issues: &mut Issues, t: &mut Table) -> Option<SimChain> {
    let rotation = t.opt_f64_array(issues, "base_rotation_deg", Range::FINITE, "deg", [0.0; 3]);
    let gravity = t
        .opt_f64_array(
            issues,
            "gravity_direction",
            Range::FINITE,
            "",
            [0.0, 0.0, -1.0],
        )
        .and_then(|g| {
            let unit = normalised(g);
            if unit.is_none() {
                let reason = format!(
                    "must be a non-zero vector (got [{}, {}, {}])",
                    g[0], g[1], g[2]
                );
                t.report(issues, "gravity_direction", reason);
            }
            unit
        });
    Some(SimChain {
        base_rotation_rad: rotation?.map(f64::to_radians),
        gravity_direction: gravity?,
    })
}

/// `v / |v|`, or `None` for the zero vector. Scaled by its largest component first, so that
/// components near the float limits (`1e200`) do not overflow the norm.
fn normalised(v: [f64; 3]) -> Option<[f64; 3]> {
    let largest = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if largest == 0.0 {
        return None;
    }
    let scaled = v.map(|x| x / largest);
    let norm = scaled.iter().map(|x| x * x).sum::<f64>().sqrt();
    Some(scaled.map(|x| x / norm))
}

/// `[[sim.disturbances]]`, in file order.
fn read_disturbances(
    issues: &mut Issues,
    array: TableArray,
    joints: &[JointParts],
) -> Option<Vec<SimDisturbance>> {
    let read: Vec<Option<SimDisturbance>> = array
        .tables
        .into_iter()
        .map(|t| read_disturbance(issues, t, joints))
        .collect();
    read.into_iter().collect()
}

fn read_disturbance(
    issues: &mut Issues,
    mut t: Table,
    joints: &[JointParts],
) -> Option<SimDisturbance> {
    let joint = read_disturbance_joint(issues, &mut t, joints);
    let at = t.req_f64(issues, "at_s", Range::at_least(0.0), "s");
    let duration = t.req_f64(
        issues,
        "duration_ms",
        Range::open_closed(0.0, 600_000.0),
        "ms",
    );
    let torque = t.req_f64(issues, "torque_nm", Range::closed(-1000.0, 1000.0), "N m");
    let ramp = read_disturbance_ramp(issues, &mut t, duration);
    t.finish(issues);
    Some(SimDisturbance {
        joint: joint?,
        at_s: at?,
        duration_s: duration? / 1000.0,
        torque_nm: torque?,
        ramp_s: ramp? / 1000.0,
    })
}

/// The index of the joint `joint` names.
fn read_disturbance_joint(
    issues: &mut Issues,
    t: &mut Table,
    joints: &[JointParts],
) -> Option<usize> {
    let name = t.req_str(issues, "joint")?;
    let index = joints.iter().position(|j| j.name.as_deref() == Some(name));
    if index.is_none()
        && let Some(reason) = unknown_joint_reason(joints, name)
    {
        t.report(issues, "joint", reason);
    }
    index
}

/// `ramp_ms`, in ms: the build-up and the release both fit in the duration.
fn read_disturbance_ramp(issues: &mut Issues, t: &mut Table, duration: Option<f64>) -> Option<f64> {
    let ramp = t.opt_f64(issues, "ramp_ms", Range::closed(0.0, 300_000.0), "ms", 0.0)?;
    if let Some(duration) = duration
        && ramp > duration / 2.0
    {
        let reason = format!("must be at most half of duration_ms (got {ramp} > {duration} / 2)");
        t.report(issues, "ramp_ms", reason);
        return None;
    }
    Some(ramp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_scales_to_unit_length_and_refuses_zero() {
        assert_eq!(normalised([0.0, 0.0, -9.81]), Some([0.0, 0.0, -1.0]));
        let [x, y, z] = normalised([3.0, 0.0, 4.0]).expect("non-zero");
        assert!((x - 0.6).abs() < 1e-15 && y == 0.0 && (z - 0.8).abs() < 1e-15);
        let [x, _, z] = normalised([1e300, 0.0, -1e300]).expect("no overflow");
        assert!((x - 0.5f64.sqrt()).abs() < 1e-15 && (z + 0.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(normalised([0.0; 3]), None);
    }
}

//! `[model]`: what the controllers and identifiers believe about the rig. It has the shape of
//! a `[sim.chain]` rig's links, but it is read on its own: nothing in it refers to `[sim]`,
//! so an override of the simulated plant never changes the laws' model.

use super::reader::{Issues, Range, Table, TableArray};
use super::sim::{read_chain_base, read_mdh_link};
use super::{JointParts, unknown_joint_reason};
use crate::errors::ConfigIssue;
use crate::types::{ActuatorMapPoint, ModelConfig, ModelJoint, ModelPayload};

/// `[model]`; `Some(None)` when absent.
pub(super) fn read_model_if_any(
    issues: &mut Issues,
    top: &mut Table,
    joints: &[JointParts],
) -> Option<Option<ModelConfig>> {
    top.maybe_read(issues, "model", |issues, t| read_model(issues, t, joints))
}

fn read_model(issues: &mut Issues, mut t: Table, joints: &[JointParts]) -> Option<ModelConfig> {
    let base = read_chain_base(issues, &mut t);
    let gravity = t.opt_f64(
        issues,
        "gravity_m_s2",
        Range::closed(0.0, 20.0),
        "m/s^2",
        9.81,
    );
    let model_joints = t
        .req_table_array(issues, "joints")
        .and_then(|array| read_model_joints(issues, array, joints));
    let payload = t.maybe_read(issues, "payload", |issues, p| {
        read_payload(issues, p, joints)
    });
    let smoothing = t.opt_f64(
        issues,
        "coulomb_smoothing_deg_s",
        Range::open_closed(0.0, 100.0),
        "deg/s",
        2.0,
    );
    t.finish(issues);
    Some(ModelConfig {
        base: base?,
        gravity_m_s2: gravity?,
        joints: model_joints?,
        payload: payload?,
        coulomb_smoothing_rad_s: smoothing?.to_radians(),
    })
}

/// `[[model.joints]]`: one entry per joint, same names, same order.
fn read_model_joints(
    issues: &mut Issues,
    array: TableArray,
    joints: &[JointParts],
) -> Option<Vec<ModelJoint>> {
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
    let read: Vec<Option<ModelJoint>> = array
        .tables
        .into_iter()
        .enumerate()
        .map(|(index, t)| read_model_joint(issues, t, index, joints.get(index)))
        .collect();
    read.into_iter().collect()
}

fn read_model_joint(
    issues: &mut Issues,
    mut t: Table,
    index: usize,
    joint: Option<&JointParts>,
) -> Option<ModelJoint> {
    let name_ok = check_name(issues, &mut t, index, joint);
    let link = read_mdh_link(issues, &mut t);
    let torque_per_effort = t.req_f64(issues, "torque_per_effort", Range::above(0.0), "");
    let map = match t.maybe_table_array(issues, "actuator_map") {
        Some(Some(array)) => read_actuator_map(issues, array),
        Some(None) => Some(Vec::new()),
        None => None,
    };
    let friction = Range::closed(0.0, 100.0);
    let viscous = t.opt_f64(issues, "viscous_nm_s_per_rad", friction, "N m s/rad", 0.0);
    let coulomb = t.opt_f64(issues, "coulomb_nm", friction, "N m", 0.0);
    t.finish(issues);
    name_ok?;
    Some(ModelJoint {
        link: link?,
        torque_per_effort: torque_per_effort?,
        actuator_map: map?,
        viscous_nm_s_per_rad: viscous?,
        coulomb_nm: coulomb?,
    })
}

/// The name must repeat the name of the joint at the same index.
fn check_name(
    issues: &mut Issues,
    t: &mut Table,
    index: usize,
    joint: Option<&JointParts>,
) -> Option<()> {
    let name = t.req_str(issues, "name")?;
    let Some(expected) = joint.and_then(|j| j.name.as_deref()) else {
        return Some(());
    };
    if name != expected {
        let reason = format!("must be {expected:?}, the name of joints[{index}] (got {name:?})");
        t.report(issues, "name", reason);
        return None;
    }
    Some(())
}

/// `[[model.joints.actuator_map]]`: at least one point, angles strictly increasing.
fn read_actuator_map(issues: &mut Issues, array: TableArray) -> Option<Vec<ActuatorMapPoint>> {
    if array.len == 0 {
        issues.push(ConfigIssue {
            origin: array.origin.clone(),
            key_path: array.path.clone(),
            reason: "must have at least one point (or be left out)".to_string(),
        });
        return None;
    }
    let mut points: Vec<Option<ActuatorMapPoint>> = Vec::with_capacity(array.tables.len());
    let mut previous_deg: Option<f64> = None;
    for mut t in array.tables {
        let q = t.req_f64(issues, "q_deg", Range::closed(-360.0, 360.0), "deg");
        let passive = t.req_f64(issues, "passive_nm", Range::closed(-1e4, 1e4), "N m");
        let gain = t.req_f64(issues, "torque_per_effort", Range::above(0.0), "");
        let q = match (q, previous_deg) {
            (Some(q), Some(previous)) if q <= previous => {
                let reason = format!(
                    "must be greater than the previous point's q_deg (got {q} <= {previous})"
                );
                t.report(issues, "q_deg", reason);
                None
            }
            (q, _) => q,
        };
        if q.is_some() {
            previous_deg = q;
        }
        t.finish(issues);
        points.push((|| {
            Some(ActuatorMapPoint {
                q_rad: q?.to_radians(),
                passive_nm: passive?,
                torque_per_effort: gain?,
            })
        })());
    }
    points.into_iter().collect()
}

/// `[model.payload]`.
fn read_payload(issues: &mut Issues, mut t: Table, joints: &[JointParts]) -> Option<ModelPayload> {
    let joint = read_payload_joint(issues, &mut t, joints);
    let position: Option<[f64; 3]> = t.req_f64_array(issues, "position_mm", Range::FINITE, "mm");
    let mass = t.opt_f64(issues, "mass_kg", Range::closed(0.0, 100.0), "kg", 0.0);
    t.finish(issues);
    Some(ModelPayload {
        joint: joint?,
        position_m: position?.map(|x| x / 1000.0),
        mass_kg: mass?,
    })
}

/// The index of the joint `joint` names.
fn read_payload_joint(issues: &mut Issues, t: &mut Table, joints: &[JointParts]) -> Option<usize> {
    let name = t.req_str(issues, "joint")?;
    let index = joints.iter().position(|j| j.name.as_deref() == Some(name));
    if index.is_none()
        && let Some(reason) = unknown_joint_reason(joints, name)
    {
        t.report(issues, "joint", reason);
    }
    index
}

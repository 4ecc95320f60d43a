//! `[model]`: what the controllers and identifiers believe about the rig. It has the shape of
//! a `[sim.chain]` rig's links, but it is read on its own: nothing in it refers to `[sim]`,
//! so an override of the simulated plant never changes the laws' model.
//!
//! The same section is also a file of its own (`config/models/*.toml`, read by
//! [`super::model_file`]): there no `[[joints]]` gives the joints' names, so the
//! `[[model.joints]]` are numbered by their order and name themselves if they like.

use super::reader::{Issues, Range, Table, TableArray};
use super::sim::{read_chain_base, read_mdh_link};
use super::{JointParts, is_name, unknown_joint_reason};
use crate::errors::ConfigIssue;
use crate::types::{ActuatorMapPoint, MAX_JOINTS, ModelConfig, ModelJoint, ModelPayload};

/// Whose joints a `[model]` describes: that decides what a joint's `name` must be.
#[derive(Clone, Copy)]
pub(super) enum Owner<'j> {
    /// A rig's: one entry per `[[joints]]`, in order, each repeating that joint's name.
    Rig(&'j [JointParts]),
    /// A model file's: 1 to [`MAX_JOINTS`] entries; `name` is optional (unique when given)
    /// and is what `[model.payload]` refers to.
    File,
}

/// `[model]`; `Some(None)` when absent.
pub(super) fn read_model_if_any(
    issues: &mut Issues,
    top: &mut Table,
    joints: &[JointParts],
) -> Option<Option<ModelConfig>> {
    top.maybe_read(issues, "model", |issues, t| {
        read_model(issues, t, Owner::Rig(joints))
    })
}

/// The `[model]` table `t`, of a rig or of a model file.
pub(super) fn read_model(issues: &mut Issues, mut t: Table, owner: Owner) -> Option<ModelConfig> {
    let base = read_chain_base(issues, &mut t);
    let gravity = t.opt_f64(
        issues,
        "gravity_m_s2",
        Range::closed(0.0, 20.0),
        "m/s^2",
        9.81,
    );
    let (model_joints, own_names) = match t.req_table_array(issues, "joints") {
        Some(array) => read_model_joints(issues, array, owner),
        None => (None, Vec::new()),
    };
    let payload = t.maybe_read(issues, "payload", |issues, p| {
        read_payload(issues, p, owner, &own_names)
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

/// `[[model.joints]]`: for a rig, one entry per joint, same names, same order. Also returns
/// the names the entries give, as written (`None`: none given), which a model file's payload
/// refers to.
fn read_model_joints<'a>(
    issues: &mut Issues,
    array: TableArray<'a>,
    owner: Owner,
) -> (Option<Vec<ModelJoint>>, Vec<Option<&'a str>>) {
    let count_problem = match owner {
        Owner::Rig(joints) if array.len != joints.len() && !joints.is_empty() => Some(format!(
            "must have one entry per joint, in the order of [[joints]] (got {} for {} joints)",
            array.len,
            joints.len()
        )),
        Owner::File if !(1..=MAX_JOINTS).contains(&array.len) => Some(format!(
            "must have 1 to {MAX_JOINTS} entries (got {})",
            array.len
        )),
        _ => None,
    };
    if let Some(reason) = count_problem {
        issues.push(ConfigIssue {
            origin: array.origin.clone(),
            key_path: array.path.clone(),
            reason,
        });
    }
    let mut names: Vec<Option<&'a str>> = Vec::with_capacity(array.tables.len());
    let mut read: Vec<Option<ModelJoint>> = Vec::with_capacity(array.tables.len());
    for (index, mut t) in array.tables.into_iter().enumerate() {
        let (name, name_ok) = match owner {
            Owner::Rig(joints) => (None, check_name(issues, &mut t, index, joints.get(index))),
            Owner::File => read_own_name(issues, &mut t, &names),
        };
        names.push(name);
        let joint = read_model_joint(issues, t);
        read.push(name_ok.and(joint));
    }
    (read.into_iter().collect(), names)
}

/// One entry's link, actuator and friction (its `name` is read by the caller).
fn read_model_joint(issues: &mut Issues, mut t: Table) -> Option<ModelJoint> {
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

/// A model file's entry names itself, or not: `(the name as written, whether it is valid)`.
/// The rules are those of a `[[joints]]` name.
fn read_own_name<'a>(
    issues: &mut Issues,
    t: &mut Table<'a>,
    earlier: &[Option<&str>],
) -> (Option<&'a str>, Option<()>) {
    let Some(given) = t.maybe_str(issues, "name") else {
        return (None, None);
    };
    let Some(name) = given else {
        return (None, Some(()));
    };
    let problem = if !is_name(name, true, 64) {
        Some(format!(
            "must be 1 to 64 characters of a-z, 0-9, _ and - (got {name:?})"
        ))
    } else {
        earlier
            .iter()
            .position(|n| *n == Some(name))
            .map(|first| format!("duplicate joint name {name:?} (also model.joints[{first}])"))
    };
    match problem {
        Some(reason) => {
            t.report(issues, "name", reason);
            (Some(name), None)
        }
        None => (Some(name), Some(())),
    }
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
fn read_payload(
    issues: &mut Issues,
    mut t: Table,
    owner: Owner,
    own_names: &[Option<&str>],
) -> Option<ModelPayload> {
    let joint = read_payload_joint(issues, &mut t, owner, own_names);
    let position: Option<[f64; 3]> = t.req_f64_array(issues, "position_mm", Range::FINITE, "mm");
    let mass = t.opt_f64(issues, "mass_kg", Range::closed(0.0, 100.0), "kg", 0.0);
    t.finish(issues);
    Some(ModelPayload {
        joint: joint?,
        position_m: position?.map(|x| x / 1000.0),
        mass_kg: mass?,
    })
}

/// The index of the joint `joint` names: a `[[joints]]` name in a rig, a `[[model.joints]]`
/// name in a model file.
fn read_payload_joint(
    issues: &mut Issues,
    t: &mut Table,
    owner: Owner,
    own_names: &[Option<&str>],
) -> Option<usize> {
    let name = t.req_str(issues, "joint")?;
    let (index, reason) = match owner {
        Owner::Rig(joints) => {
            let index = joints.iter().position(|j| j.name.as_deref() == Some(name));
            (index, unknown_joint_reason(joints, name))
        }
        Owner::File => {
            let index = own_names.iter().position(|n| *n == Some(name));
            (index, Some(unknown_own_joint_reason(own_names, name)))
        }
    };
    if index.is_none()
        && let Some(reason) = reason
    {
        t.report(issues, "joint", reason);
    }
    index
}

/// Why no `[[model.joints]]` entry of a model file is named `name`: the names there are.
fn unknown_own_joint_reason(names: &[Option<&str>], name: &str) -> String {
    let given: Vec<&str> = names.iter().flatten().copied().collect();
    if given.is_empty() {
        format!("unknown joint {name:?} (no [[model.joints]] entry has a name)")
    } else {
        format!(
            "unknown joint {name:?} (named [[model.joints]]: {})",
            given.join(", ")
        )
    }
}

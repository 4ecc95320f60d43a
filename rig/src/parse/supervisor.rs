//! `[supervisor]`: the settings of `exo-supervisor`, with its own copy of the joint limits.
//!
//! The whole section is optional. A `[[supervisor.joints]]` entry names a joint of
//! `[[joints]]`; each of its limits (position, speed, following) is optional and falls back
//! to that joint's own limit, so an absent section (or an absent entry) gives the supervisor
//! exactly the in-loop limits.

use super::reader::{Issues, Range, Table, TableArray};
use super::{JointParts, unknown_joint_reason};
use crate::types::{JointLimits, SupervisorConfig, SupervisorHooks};

/// The limits of one joint as the supervisor checks them.
#[derive(Clone, Copy)]
struct SupervisedJoint {
    limits: JointLimits,
    max_following_error_rad: f64,
}

/// `heartbeat_period_ms` when absent.
const DEFAULT_HEARTBEAT_PERIOD_MS: f64 = 10.0;
/// `heartbeat_timeout_ms` when absent.
const DEFAULT_HEARTBEAT_TIMEOUT_MS: f64 = 50.0;
/// `stale_after_ms` when absent.
const DEFAULT_STALE_AFTER_MS: f64 = 50.0;
/// `hooks.timeout_ms` when absent.
const DEFAULT_HOOK_TIMEOUT_MS: f64 = 5000.0;

/// `[supervisor]`, or its defaults when absent; `None` if anything is wrong (reported).
pub(super) fn read_supervisor_if_any(
    issues: &mut Issues,
    top: &mut Table,
    joints: &[JointParts],
) -> Option<SupervisorConfig> {
    match top.maybe_table(issues, "supervisor")? {
        Some(table) => read_supervisor(issues, table, joints),
        None => {
            let (limits, max_following_error_rad) = split(&joint_limits(joints)?);
            Some(SupervisorConfig {
                required: false,
                heartbeat_period_s: DEFAULT_HEARTBEAT_PERIOD_MS / 1000.0,
                heartbeat_timeout_s: DEFAULT_HEARTBEAT_TIMEOUT_MS / 1000.0,
                stale_after_s: DEFAULT_STALE_AFTER_MS / 1000.0,
                limits,
                max_following_error_rad,
                hooks: default_hooks(),
            })
        }
    }
}

/// The position and speed limits, and the following limits, of `joints`, each in joint
/// order.
fn split(joints: &[SupervisedJoint]) -> (Vec<JointLimits>, Vec<f64>) {
    joints
        .iter()
        .map(|j| (j.limits, j.max_following_error_rad))
        .unzip()
}

/// The joint's own limits; `None` when they are invalid (reported at the joint).
fn own_limits(joint: &JointParts) -> Option<SupervisedJoint> {
    Some(SupervisedJoint {
        limits: joint.limits?,
        max_following_error_rad: joint.max_following_error_rad?,
    })
}

/// The joints' own limits, in joint order; `None` when one of them is invalid (reported at
/// the joint).
fn joint_limits(joints: &[JointParts]) -> Option<Vec<SupervisedJoint>> {
    joints.iter().map(own_limits).collect()
}

fn default_hooks() -> SupervisorHooks {
    SupervisorHooks {
        on_stop: Vec::new(),
        on_fault: Vec::new(),
        on_mode_change: Vec::new(),
        timeout_s: DEFAULT_HOOK_TIMEOUT_MS / 1000.0,
    }
}

fn read_supervisor(
    issues: &mut Issues,
    mut t: Table,
    joints: &[JointParts],
) -> Option<SupervisorConfig> {
    let required = t.opt_bool(issues, "required", false);
    let period = t.opt_f64(
        issues,
        "heartbeat_period_ms",
        Range::open_closed(0.0, 1000.0),
        "ms",
        DEFAULT_HEARTBEAT_PERIOD_MS,
    );
    let timeout = read_heartbeat_timeout(issues, &mut t, period);
    let stale = t.opt_f64(
        issues,
        "stale_after_ms",
        Range::open_closed(0.0, 10_000.0),
        "ms",
        DEFAULT_STALE_AFTER_MS,
    );
    let limits = match t.maybe_table_array(issues, "joints") {
        Some(Some(array)) => read_supervisor_joints(issues, array, joints),
        Some(None) => joint_limits(joints),
        None => None,
    };
    let hooks = match t.maybe_table(issues, "hooks") {
        Some(Some(hooks)) => read_hooks(issues, hooks),
        Some(None) => Some(default_hooks()),
        None => None,
    };
    t.finish(issues);
    let (limits, max_following_error_rad) = split(&limits?);
    Some(SupervisorConfig {
        required: required?,
        heartbeat_period_s: period? / 1000.0,
        heartbeat_timeout_s: timeout? / 1000.0,
        stale_after_s: stale? / 1000.0,
        limits,
        max_following_error_rad,
        hooks: hooks?,
    })
}

/// `heartbeat_timeout_ms`, which must exceed the period: a timeout at or below the period
/// would fire between two healthy heartbeats.
fn read_heartbeat_timeout(issues: &mut Issues, t: &mut Table, period: Option<f64>) -> Option<f64> {
    let given = t.maybe_f64(
        issues,
        "heartbeat_timeout_ms",
        Range::open_closed(0.0, 10_000.0),
        "ms",
    )?;
    let timeout = given.unwrap_or(DEFAULT_HEARTBEAT_TIMEOUT_MS);
    match period {
        Some(period) if timeout <= period => {
            let got = if given.is_some() { "" } else { "the default " };
            let reason = format!(
                "must be greater than heartbeat_period_ms (got {got}{timeout} <= {period})"
            );
            t.report(issues, "heartbeat_timeout_ms", reason);
            None
        }
        _ => Some(timeout),
    }
}

/// `[[supervisor.joints]]`: per-joint overrides of the limits, matched by name; the result
/// has one entry per rig joint, in joint order.
fn read_supervisor_joints(
    issues: &mut Issues,
    array: TableArray,
    joints: &[JointParts],
) -> Option<Vec<SupervisedJoint>> {
    let mut limits: Vec<Option<SupervisedJoint>> = joints.iter().map(own_limits).collect();
    // Which entry set each joint, for the duplicate message: (joint index, entry path).
    let mut seen: Vec<(usize, String)> = Vec::new();
    let mut ok = true;
    for mut t in array.tables {
        match read_supervisor_joint(issues, &mut t, joints, &mut seen) {
            Some((index, joint_limits)) => limits[index] = Some(joint_limits),
            None => ok = false,
        }
        t.finish(issues);
    }
    let limits: Option<Vec<SupervisedJoint>> = limits.into_iter().collect();
    if ok { limits } else { None }
}

/// One `[[supervisor.joints]]` entry: the index of its joint and the limits it ends up with.
fn read_supervisor_joint(
    issues: &mut Issues,
    t: &mut Table,
    joints: &[JointParts],
    seen: &mut Vec<(usize, String)>,
) -> Option<(usize, SupervisedJoint)> {
    let index = match_joint_name(issues, t, joints, seen);
    if let Some(index) = index {
        seen.push((index, t.path().to_string()));
    }
    // Read every key even for a bad name, so that its other problems show as well.
    let min = t.maybe_f64(issues, "min_deg", Range::FINITE, "deg");
    let max = t.maybe_f64(issues, "max_deg", Range::FINITE, "deg");
    let velocity = t.maybe_f64(issues, "max_velocity_deg_s", Range::above(0.0), "deg/s");
    let following = t.maybe_f64(
        issues,
        "max_following_error_deg",
        Range::open_closed(0.0, 360.0),
        "deg",
    );
    let (index, min, max, velocity, following) = (index?, min?, max?, velocity?, following?);
    // Without valid limits of its own (reported at the joint) a joint has no defaults.
    let joint = &joints[index];
    let ((joint_min, joint_max), own) = (joint.limits_deg?, own_limits(joint)?);
    let (min_deg, max_deg) = (min.unwrap_or(joint_min), max.unwrap_or(joint_max));
    if max_deg <= min_deg {
        if max.is_some() {
            let reason = format!("must be greater than min_deg (got {max_deg} <= {min_deg})");
            t.report(issues, "max_deg", reason);
        } else {
            let reason = format!(
                "must be less than max_deg, here the joint's own {max_deg} deg (got {min_deg})"
            );
            t.report(issues, "min_deg", reason);
        }
        return None;
    }
    let limits = JointLimits {
        min_rad: min_deg.to_radians(),
        max_rad: max_deg.to_radians(),
        max_velocity_rad_s: velocity.map_or(own.limits.max_velocity_rad_s, f64::to_radians),
    };
    let max_following_error_rad = following.map_or(own.max_following_error_rad, f64::to_radians);
    Some((
        index,
        SupervisedJoint {
            limits,
            max_following_error_rad,
        },
    ))
}

/// The index of the joint the entry's `name` refers to; `None` (reported) when the name is
/// missing, names no joint, or names a joint an earlier entry set already.
fn match_joint_name(
    issues: &mut Issues,
    t: &mut Table,
    joints: &[JointParts],
    seen: &[(usize, String)],
) -> Option<usize> {
    let name = t.req_str(issues, "name")?;
    let Some(index) = joints.iter().position(|j| j.name.as_deref() == Some(name)) else {
        if let Some(reason) = unknown_joint_reason(joints, name) {
            t.report(issues, "name", reason);
        }
        return None;
    };
    if let Some((_, first)) = seen.iter().find(|(i, _)| *i == index) {
        let reason = format!("duplicate entry for joint {name:?} (also {first})");
        t.report(issues, "name", reason);
        return None;
    }
    Some(index)
}

fn read_hooks(issues: &mut Issues, mut t: Table) -> Option<SupervisorHooks> {
    let on_stop = read_argv(issues, &mut t, "on_stop");
    let on_fault = read_argv(issues, &mut t, "on_fault");
    let on_mode_change = read_argv(issues, &mut t, "on_mode_change");
    let timeout = t.opt_f64(
        issues,
        "timeout_ms",
        Range::open_closed(0.0, 600_000.0),
        "ms",
        DEFAULT_HOOK_TIMEOUT_MS,
    );
    t.finish(issues);
    Some(SupervisorHooks {
        on_stop: on_stop?,
        on_fault: on_fault?,
        on_mode_change: on_mode_change?,
        timeout_s: timeout? / 1000.0,
    })
}

/// A hook's argv: `[]` (no hook) or a program followed by its arguments.
fn read_argv(issues: &mut Issues, t: &mut Table, key: &'static str) -> Option<Vec<String>> {
    let argv = t.opt_str_array(issues, key)?;
    if argv.first().is_some_and(|program| program.is_empty()) {
        let reason = "the program (first element) must not be empty (use [] for no hook)";
        t.report(issues, key, reason);
        return None;
    }
    Some(argv)
}

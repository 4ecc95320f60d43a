//! What a run is asked to do, resolved against the rig: run length from `--for` and
//! trajectories from `--traj`, refused with a reason before anything starts.

use exo_control::TrajectorySpec;
use exo_rig::Rig;

use crate::cycle::Command;

/// Why a run plan was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// `--for` is not a duration.
    #[error("--for {text}: expected a duration like 30s, 500ms or 2m")]
    BadDuration {
        /// What was given.
        text: String,
    },
    /// `--for` is shorter than one period.
    #[error("--for {text}: shorter than one control period")]
    TooShort {
        /// What was given.
        text: String,
    },
    /// `--traj` could not be parsed.
    #[error("--traj {text}: {reason}")]
    BadTrajectory {
        /// What was given.
        text: String,
        /// Why.
        reason: String,
    },
    /// `--traj` names a joint the rig does not have.
    #[error("--traj {text}: rig '{rig}' has no joint '{joint}' (joints: {joints})")]
    UnknownJoint {
        /// What was given.
        text: String,
        /// Rig name.
        rig: String,
        /// Joint asked for.
        joint: String,
        /// Joints the rig has.
        joints: String,
    },
    /// The trajectory leaves the joint's limits.
    #[error(
        "--traj {text}: reaches {lowest_deg:.2}..{highest_deg:.2} deg, outside the limits \
         {min_deg:.2}..{max_deg:.2} deg of joint '{joint}'"
    )]
    OutsideLimits {
        /// What was given.
        text: String,
        /// Joint name.
        joint: String,
        /// Lowest reference, deg.
        lowest_deg: f64,
        /// Highest reference, deg.
        highest_deg: f64,
        /// Joint lower limit, deg.
        min_deg: f64,
        /// Joint upper limit, deg.
        max_deg: f64,
    },
}

/// Parses `30s`, `500ms`, `2m`, `1.5s` into ns.
///
/// # Errors
/// [`PlanError::BadDuration`] for anything else.
pub fn parse_duration_ns(text: &str) -> Result<u64, PlanError> {
    let bad = || PlanError::BadDuration {
        text: text.to_string(),
    };
    let (number, scale_ns) = if let Some(n) = text.strip_suffix("ms") {
        (n, 1e6)
    } else if let Some(n) = text.strip_suffix("us") {
        (n, 1e3)
    } else if let Some(n) = text.strip_suffix('s') {
        (n, 1e9)
    } else if let Some(n) = text.strip_suffix('m') {
        (n, 60e9)
    } else if let Some(n) = text.strip_suffix('h') {
        (n, 3600e9)
    } else {
        return Err(bad());
    };
    let value: f64 = number.parse().map_err(|_| bad())?;
    if !(value.is_finite() && value >= 0.0) {
        return Err(bad());
    }
    Ok((value * scale_ns).round() as u64)
}

/// Number of cycles `--for text` means on `rig`.
///
/// # Errors
/// A bad or too short duration.
pub fn cycles_for(text: &str, rig: &Rig) -> Result<u64, PlanError> {
    let cycles = (parse_duration_ns(text)? as f64 / rig.period_ns as f64).round() as u64;
    if cycles == 0 {
        return Err(PlanError::TooShort {
            text: text.to_string(),
        });
    }
    Ok(cycles)
}

/// Resolves a `--traj` text into a command for the loop, checked against the joint limits.
///
/// # Errors
/// Unparsable text, unknown joint, or a trajectory that leaves the joint limits.
pub fn trajectory_command(text: &str, rig: &Rig) -> Result<Command, PlanError> {
    let spec = TrajectorySpec::parse(text).map_err(|e| PlanError::BadTrajectory {
        text: text.to_string(),
        reason: e.to_string(),
    })?;
    let Some(joint) = rig.joint_index(&spec.joint) else {
        return Err(PlanError::UnknownJoint {
            text: text.to_string(),
            rig: rig.name.clone(),
            joint: spec.joint,
            joints: rig
                .joints
                .iter()
                .map(|j| j.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        });
    };
    let limits = rig.joints[joint].limits;
    let (lowest, highest) = spec.trajectory.bounds_rad();
    if lowest < limits.min_rad || highest > limits.max_rad {
        return Err(PlanError::OutsideLimits {
            text: text.to_string(),
            joint: spec.joint,
            lowest_deg: lowest.to_degrees(),
            highest_deg: highest.to_degrees(),
            min_deg: limits.min_rad.to_degrees(),
            max_deg: limits.max_rad.to_degrees(),
        });
    }
    Ok(Command::Trajectory {
        joint,
        trajectory: spec.trajectory,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations() {
        assert_eq!(parse_duration_ns("30s").unwrap(), 30_000_000_000);
        assert_eq!(parse_duration_ns("500ms").unwrap(), 500_000_000);
        assert_eq!(parse_duration_ns("1.5s").unwrap(), 1_500_000_000);
        assert_eq!(parse_duration_ns("2m").unwrap(), 120_000_000_000);
        assert!(parse_duration_ns("30").is_err());
        assert!(parse_duration_ns("-1s").is_err());
        assert!(parse_duration_ns("nans").is_err());
    }
}

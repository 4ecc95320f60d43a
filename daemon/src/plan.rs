//! What a run is asked to do, resolved against the rig: run length from `--for` and
//! trajectories from `--traj`, refused with a reason before anything starts.

use std::path::Path;

use exo_control::{ReferenceTable, TrajectorySpec};
use exo_drivers::Injection;
use exo_rig::{LawKind, MAX_JOINTS, Rig};

use crate::link::Command;

/// Rows a reference table may have: one hour at 1 kHz.
const MAX_TABLE_ROWS: usize = 3_600_000;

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
    /// `--law` names no law.
    #[error("--law {name}: unknown law (expected one of: {valid})")]
    UnknownLaw {
        /// What was given.
        name: String,
        /// The laws there are.
        valid: String,
    },
    /// `--law` names a law the rig cannot run: it lacks the declared model or a sensor.
    #[error("--law {name}: {why}")]
    LawCannotRun {
        /// The law.
        name: &'static str,
        /// What the rig lacks ([`LawKind::unmet_need`]), naming the file and section.
        why: String,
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
    /// A CSV reference file that cannot be used.
    #[error("{path}: {reason}")]
    BadTable {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// An injection text that cannot be used.
    #[error("inject {text}: {reason}")]
    BadInjection {
        /// What was given.
        text: String,
        /// Why.
        reason: String,
    },
}

/// The 0.05 Hz sine of 000_e3691d2c67c97e6f.txt Group 1 (amplitude 12.5 deg about 17.5 deg)
/// on every joint of `rig`, as `--traj` specs: the run the benches and tests measure.
pub fn group1_sines(rig: &Rig) -> Vec<String> {
    rig.joints
        .iter()
        .map(|j| {
            format!(
                "sine:joint={},amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
                j.name
            )
        })
        .collect()
}

/// The law `--law name` means on `rig`: the rig file's `control.law` when none is given.
///
/// # Errors
/// [`PlanError::UnknownLaw`], listing the valid names.
pub fn law(name: Option<&str>, rig: &Rig) -> Result<LawKind, PlanError> {
    let Some(name) = name else {
        return Ok(rig.control.law);
    };
    let kind = LawKind::from_name(name).ok_or_else(|| PlanError::UnknownLaw {
        name: name.to_string(),
        valid: LawKind::ALL.map(LawKind::name).join(", "),
    })?;
    runnable(kind, rig)
}

/// `kind` if it can run on `rig`.
///
/// # Errors
/// A law the rig lacks the model or a sensor for.
pub fn runnable(kind: LawKind, rig: &Rig) -> Result<LawKind, PlanError> {
    match kind.unmet_need(rig) {
        Some(why) => Err(PlanError::LawCannotRun {
            name: kind.name(),
            why,
        }),
        None => Ok(kind),
    }
}

/// Number of cycles `--for text` means on `rig`.
///
/// # Errors
/// A bad or too short duration.
pub fn cycles_for(text: &str, rig: &Rig) -> Result<u64, PlanError> {
    let duration_ns = exo_rig::parse_duration_ns(text).ok_or_else(|| PlanError::BadDuration {
        text: text.to_string(),
    })?;
    let cycles = (duration_ns as f64 / rig.period_ns as f64).round() as u64;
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

/// A reference for the loop from its text: `csv:file=PATH` (see [`table_from_csv`]) or a
/// trajectory spec (see [`trajectory_command`]).
///
/// # Errors
/// The problem with the file or the spec.
pub fn reference_command(text: &str, rig: &Rig) -> Result<Command, PlanError> {
    match text.strip_prefix("csv:file=") {
        Some(path) => table_from_csv(Path::new(path), rig).map(|t| Command::Table(Box::new(t))),
        None => trajectory_command(text, rig),
    }
}

/// Reads a CSV file of references: a header row, a `t_s` column (s, strictly increasing) and
/// one column per driven joint named `<joint>_deg`, `<joint>.ref_deg` or `<joint>.q_deg`
/// (degrees; so a file written by `exoctl record` can be replayed). Other columns are
/// ignored. Every position is checked against the joint limits.
///
/// # Errors
/// [`PlanError::BadTable`] naming the file, and the line where one is at fault.
pub fn table_from_csv(path: &Path, rig: &Rig) -> Result<ReferenceTable, PlanError> {
    let bad = |reason: String| PlanError::BadTable {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| bad("empty file".into()))?;
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let time_column = columns
        .iter()
        .position(|c| *c == "t_s")
        .ok_or_else(|| bad("no t_s column in the header".into()))?;
    let mut driven = [None; MAX_JOINTS];
    for (j, joint) in rig.joints.iter().enumerate() {
        for name in [
            format!("{}_deg", joint.name),
            format!("{}.ref_deg", joint.name),
            format!("{}.q_deg", joint.name),
        ] {
            if driven[j].is_none() {
                driven[j] = columns.iter().position(|c| *c == name);
            }
        }
    }
    if driven.iter().all(Option::is_none) {
        let names: Vec<_> = rig
            .joints
            .iter()
            .map(|j| format!("{}_deg", j.name))
            .collect();
        return Err(bad(format!(
            "no joint column (expected one of: {})",
            names.join(", ")
        )));
    }
    let mut t_s = Vec::new();
    let mut q_rad = Vec::new();
    for (index, line) in lines {
        if t_s.len() == MAX_TABLE_ROWS {
            return Err(bad(format!("more than {MAX_TABLE_ROWS} rows")));
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let number = |column: usize| -> Result<f64, PlanError> {
            let field = fields.get(column).copied().unwrap_or("");
            field
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    bad(format!(
                        "line {}: column '{}' is not a finite number ({field:?})",
                        index + 1,
                        columns[column]
                    ))
                })
        };
        t_s.push(number(time_column)?);
        let mut row = [0.0; MAX_JOINTS];
        for (j, column) in driven.iter().enumerate() {
            let Some(column) = *column else { continue };
            let q = number(column)?.to_radians();
            let limits = rig.joints[j].limits;
            if !(limits.min_rad..=limits.max_rad).contains(&q) {
                return Err(bad(format!(
                    "line {}: {} = {:.2} deg is outside the limits {:.2}..{:.2} deg of joint '{}'",
                    index + 1,
                    columns[column],
                    q.to_degrees(),
                    limits.min_rad.to_degrees(),
                    limits.max_rad.to_degrees(),
                    rig.joints[j].name
                )));
            }
            row[j] = q;
        }
        q_rad.push(row);
    }
    let mut joints = [false; MAX_JOINTS];
    for (j, column) in driven.iter().enumerate() {
        joints[j] = column.is_some();
    }
    ReferenceTable::new(t_s, q_rad, joints).map_err(|e| bad(e.to_string()))
}

/// Parses `joint=NAME,torque_nm=X,duration_ms=T[,ramp_ms=R]` into an injection command.
///
/// # Errors
/// [`PlanError::BadInjection`] for an unknown key or joint, a missing key or a bad number.
pub fn parse_injection(text: &str, rig: &Rig) -> Result<Command, PlanError> {
    let bad = |reason: String| PlanError::BadInjection {
        text: text.to_string(),
        reason,
    };
    let (mut joint, mut torque_nm, mut duration_ms, mut ramp_ms) = (None, None, None, 0.0);
    for item in text.split(',').filter(|i| !i.is_empty()) {
        let (key, value) = item
            .split_once('=')
            .ok_or_else(|| bad(format!("'{item}' is not key=value")))?;
        let number = || {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{key}: not a finite number ({value:?})")))
        };
        match key {
            "joint" => {
                joint = Some(
                    rig.joint_index(value)
                        .ok_or_else(|| bad(format!("rig '{}' has no joint '{value}'", rig.name)))?,
                )
            }
            "torque_nm" => torque_nm = Some(number()?),
            "duration_ms" => duration_ms = Some(number()?).filter(|d| *d > 0.0),
            "ramp_ms" => ramp_ms = number()?.max(0.0),
            other => {
                return Err(bad(format!(
                    "unknown key '{other}' (expected: joint, torque_nm, duration_ms, ramp_ms)"
                )));
            }
        }
    }
    let missing = |key: &str| bad(format!("missing or invalid {key}"));
    let duration_ms = duration_ms.ok_or_else(|| missing("duration_ms (> 0)"))?;
    let cycles_of = |ms: f64| ((ms * 1e6) / rig.period_ns as f64).round() as u64;
    Ok(Command::Inject {
        joint: joint.ok_or_else(|| missing("joint"))?,
        injection: Injection {
            torque_nm: torque_nm.ok_or_else(|| missing("torque_nm"))?,
            ramp_cycles: cycles_of(ramp_ms),
            cycles: cycles_of(duration_ms).max(1),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elbow() -> Rig {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
        Rig::load(&path, &[]).unwrap()
    }

    #[test]
    fn run_length_counts_cycles() {
        assert_eq!(cycles_for("30s", &elbow()), Ok(30_000));
        assert_eq!(cycles_for("2.5ms", &elbow()), Ok(3));
        assert!(matches!(
            cycles_for("30", &elbow()),
            Err(PlanError::BadDuration { .. })
        ));
    }

    #[test]
    fn csv_references_are_read_in_degrees_and_checked_against_the_limits() {
        let dir = std::env::temp_dir().join(format!("exo-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.csv");
        // The columns exoctl record writes: the reference column is used.
        std::fs::write(
            &good,
            "sequence,t_s,elbow.q_deg,elbow.ref_deg\n0,0,1,10\n1,1,2,20\n",
        )
        .unwrap();
        let table = table_from_csv(&good, &elbow()).unwrap();
        assert!((table.sample(0, 0.5).q_rad.to_degrees() - 15.0).abs() < 1e-9);
        let beyond = dir.join("beyond.csv");
        std::fs::write(&beyond, "t_s,elbow_deg\n0,10\n1,90\n").unwrap();
        let err = table_from_csv(&beyond, &elbow()).unwrap_err().to_string();
        assert!(err.ends_with("line 3: elbow_deg = 90.00 deg is outside the limits -5.00..85.00 deg of joint 'elbow'"), "{err}");
        let nocol = dir.join("nocol.csv");
        std::fs::write(&nocol, "t_s,knee_deg\n0,10\n1,20\n").unwrap();
        let err = table_from_csv(&nocol, &elbow()).unwrap_err().to_string();
        assert!(
            err.ends_with("no joint column (expected one of: elbow_deg)"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn injections_ramp_and_last_whole_cycles() {
        let Command::Inject { joint, injection } = parse_injection(
            "joint=elbow,torque_nm=20,duration_ms=500,ramp_ms=100",
            &elbow(),
        )
        .unwrap() else {
            panic!("an injection")
        };
        assert_eq!(
            (joint, injection.ramp_cycles, injection.cycles),
            (0, 100, 500)
        );
        assert_eq!(injection.torque_at(49), 10.0);
        assert_eq!(injection.torque_at(499), 20.0);
        assert_eq!(injection.torque_at(500), 0.0);
        let err = parse_injection("joint=knee,torque_nm=1,duration_ms=5", &elbow()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "inject joint=knee,torque_nm=1,duration_ms=5: rig 'virtual-elbow' has no joint 'knee'"
        );
        assert!(parse_injection("joint=elbow,torque_nm=1", &elbow()).is_err());
    }
}

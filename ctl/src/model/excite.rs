//! `exoctl model excite`: the excitation trajectory of 001_39357a64c1087311.txt sec. 2.2.3
//! for the rig's joints. A finite Fourier series per joint (eq. 8) that starts and ends at
//! rest at the start pose and stays within the joint limits and the given speed and
//! acceleration (eq. 9), optimised for a small condition number of the base regressor
//! (eq. 10; [`exo_model::excitation`]). Written as the table `exoctl traj csv:file=FILE`
//! and `exod --traj csv:file=FILE` play: `t_s`, one `<joint>_deg` column per joint.

use std::fmt::Write as _;
use std::io::{BufWriter, Write as _};
use std::path::PathBuf;

use clap::Args;
use exo_model::excitation::{self, ExcitationSettings, FourierTrajectory, JointBounds};
use exo_rig::Rig;

use super::identify::base_model;
use super::rejected;
use crate::args::parse_finite;
use crate::error::CtlError;
use crate::task::{JointAngles, parse_angles};

/// Default speed limit as a fraction of each joint's `max_velocity_deg_s`: the loop's
/// velocity interlock must not trip on the tracking overshoot.
const VELOCITY_FRACTION: f64 = 0.6;

/// `exoctl model excite` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct ExciteArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Harmonics per joint, L (001: 5 to identify, 3 to validate).
    #[arg(long, default_value_t = 5)]
    pub order: usize,
    /// Fundamental frequency of the series, Hz (one period is 1 / F).
    #[arg(long = "base-hz", value_name = "F", value_parser = parse_finite)]
    pub base_hz: f64,
    /// Seed of the optimiser's random restarts: the same seed designs the same trajectory.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rows per second of the table.
    #[arg(long = "samples-hz", value_name = "HZ", default_value_t = 100.0,
          value_parser = parse_finite)]
    pub samples_hz: f64,
    /// Periods written (the trajectory repeats; more periods average more noise).
    #[arg(long, default_value_t = 3)]
    pub periods: usize,
    /// Largest speed of every joint, deg/s (default: 60 % of each joint's
    /// max_velocity_deg_s).
    #[arg(long = "max-velocity-deg-s", value_name = "V", value_parser = parse_finite)]
    pub max_velocity_deg_s: Option<f64>,
    /// Largest acceleration of every joint, deg/s^2.
    #[arg(long = "max-acceleration-deg-s2", value_name = "A", default_value_t = 250.0,
          value_parser = parse_finite)]
    pub max_acceleration_deg_s2: f64,
    /// Distance kept from each joint limit, deg (the tracking error must not reach it).
    #[arg(long = "margin-deg", value_name = "DEG", default_value_t = 3.0,
          value_parser = parse_finite)]
    pub margin_deg: f64,
    /// The pose the trajectory starts and ends at, one angle per joint, deg (default: the
    /// rig file's [sim] start_deg, or 0). Give the present pose for a real rig.
    #[arg(long = "start-deg", value_name = "Q1,Q2,...", value_parser = parse_angles,
          allow_hyphen_values = true)]
    pub start_deg: Option<JointAngles>,
    /// Objective evaluations of the optimiser.
    #[arg(long, default_value_t = 2000)]
    pub evaluations: usize,
    /// Design for a model with a torque offset per joint (as `identify --offset`).
    #[arg(long)]
    pub offset: bool,
    /// CSV file to write (replaced if it exists).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

/// The bounds of every joint of `rig` under `args`.
fn bounds(rig: &Rig, args: &ExciteArgs) -> Result<Vec<JointBounds>, CtlError> {
    let n = rig.joints.len();
    let start_rad: Vec<f64> = match &args.start_deg {
        Some(JointAngles(q)) if q.len() != n => {
            return Err(rejected(format!(
                "--start-deg: {} angles for {n} joints",
                q.len()
            )));
        }
        Some(JointAngles(q)) => q.iter().map(|v| v.to_radians()).collect(),
        None => (0..n)
            .map(|j| rig.sim.as_ref().map_or(0.0, |s| s.joints[j].start_rad))
            .collect(),
    };
    if !(args.margin_deg >= 0.0 && args.max_acceleration_deg_s2 > 0.0) {
        return Err(rejected(
            "--margin-deg must be >= 0 and --max-acceleration-deg-s2 > 0".into(),
        ));
    }
    let margin = args.margin_deg.to_radians();
    rig.joints
        .iter()
        .zip(start_rad)
        .map(|(joint, start)| {
            let limits = joint.limits;
            let (lo, hi) = (limits.min_rad + margin, limits.max_rad - margin);
            if !(lo <= start && start <= hi) {
                return Err(rejected(format!(
                    "joint '{}': the start {:.2} deg is not within its limits less the \
                     margin, {:.2}..{:.2} deg",
                    joint.name,
                    start.to_degrees(),
                    lo.to_degrees(),
                    hi.to_degrees()
                )));
            }
            let velocity = match args.max_velocity_deg_s {
                Some(v) if v > 0.0 => v.to_radians(),
                Some(v) => return Err(rejected(format!("--max-velocity-deg-s {v}: must be > 0"))),
                None => VELOCITY_FRACTION * limits.max_velocity_rad_s,
            };
            Ok(JointBounds {
                start_rad: start,
                min_rad: lo,
                max_rad: hi,
                max_velocity_rad_s: velocity,
                max_acceleration_rad_s2: args.max_acceleration_deg_s2.to_radians(),
            })
        })
        .collect()
}

/// Writes `periods` periods of `trajectory` at `samples_hz`: `t_s`, `<joint>_deg`.
fn write_table(
    args: &ExciteArgs,
    rig: &Rig,
    trajectory: &FourierTrajectory,
) -> Result<usize, CtlError> {
    let file_error = |source| CtlError::File {
        path: args.out.clone(),
        source,
    };
    let motion = trajectory.motion(args.samples_hz, args.periods as f64 * trajectory.period_s());
    let mut out = BufWriter::new(std::fs::File::create(&args.out).map_err(file_error)?);
    let mut header = vec!["t_s".to_string()];
    header.extend(rig.joints.iter().map(|j| format!("{}_deg", j.name)));
    writeln!(out, "{}", header.join(",")).map_err(file_error)?;
    for k in 0..motion.len() {
        let mut line = format!("{:.6}", k as f64 / args.samples_hz);
        for q in motion.q(k) {
            let _ = write!(line, ",{:.6}", q.to_degrees());
        }
        writeln!(out, "{line}").map_err(file_error)?;
    }
    out.flush().map_err(file_error)?;
    Ok(motion.len())
}

/// Runs `exoctl model excite` on `rig`.
///
/// # Errors
/// No `[model]`, bad bounds, order or frequency, or a file that cannot be written.
pub fn run(rig: &Rig, args: &ExciteArgs) -> Result<String, CtlError> {
    if !(args.samples_hz > 0.0 && args.periods > 0) {
        return Err(rejected(
            "--samples-hz must be > 0 and --periods at least 1".into(),
        ));
    }
    let model = base_model(rig, args.offset, None)?;
    let bounds = bounds(rig, args)?;
    let settings = ExcitationSettings {
        order: args.order,
        base_frequency_hz: args.base_hz,
        seed: args.seed,
        evaluations: args.evaluations,
        ..ExcitationSettings::default()
    };
    let design = excitation::design(&model, &bounds, &settings)
        .map_err(|e| rejected(format!("exoctl model excite: {e}")))?;
    let trajectory = &design.trajectory;
    let rows = write_table(args, rig, trajectory)?;
    // The condition number over one period of the table's own samples.
    let period = trajectory.motion(args.samples_hz, trajectory.period_s());
    let cond = model.condition_number(&period);

    let mut out = String::new();
    let _ = writeln!(
        out,
        "# excitation: order {}, base {} Hz (period {:.3} s), seed {}, {} evaluations",
        args.order,
        args.base_hz,
        trajectory.period_s(),
        args.seed,
        design.evaluations
    );
    let _ = writeln!(
        out,
        "condition number {cond:.2} ({} base parameters, {} joints, over one period at {} Hz)",
        model.rank(),
        model.joints(),
        args.samples_hz
    );
    let _ = writeln!(
        out,
        "{:<12} {:>10} {:>10} {:>14} {:>16}",
        "joint", "q_min_deg", "q_max_deg", "max_dq_deg_s", "max_ddq_deg_s2"
    );
    for (joint, e) in rig.joints.iter().zip(trajectory.extremes(400 * args.order)) {
        let _ = writeln!(
            out,
            "{:<12} {:>10.2} {:>10.2} {:>14.2} {:>16.2}",
            joint.name,
            e.min_rad.to_degrees(),
            e.max_rad.to_degrees(),
            e.max_velocity_rad_s.to_degrees(),
            e.max_acceleration_rad_s2.to_degrees()
        );
    }
    let _ = writeln!(
        out,
        "{rows} rows ({} periods, {:.3} s) written to {}",
        args.periods,
        args.periods as f64 * trajectory.period_s(),
        args.out.display()
    );
    Ok(out.trim_end().to_string())
}

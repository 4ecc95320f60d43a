//! `exoctl model feedforward`: the residual analysis of 003_52d394c4a6614df2.txt sec. 2.2
//! on a recording. It fits the weight-support error of a recorded run against the weight
//! model's torque (FFTF, eq. 10) or the angle (FFCM, eq. 11), and prints the
//! `[joints.weight_support]` lines that add that line as feed-forward, with
//! `feedforward_source` naming the recording. Here --rig names a rig FILE.
//!
//! The recording is what `exoctl record` or `exoctl sim run` writes. The rows used are those
//! enabled under a weight-support mode, from `--from` on. Each row gives
//! `<joint>.q_deg` and `<joint>.interaction_nm` (the cuff sensor). The error is the weight
//! model's support at that angle, with the rig file's `alpha`, less the support given
//! (the person's push with its sign turned).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use exo_control::fit_line;
use exo_rig::{LawKind, Rig};

use super::recording::Recording;
use super::{JointChoice, rejected};
use crate::args::parse_duration_ns;
use crate::error::CtlError;

/// Which feed-forward term to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Term {
    /// Against the weight model's torque: `ff_theoretical`, `ff_theoretical_nm` (eq. 10).
    Theoretical,
    /// Against the joint angle: `ff_position_nm_per_deg`, `ff_position_nm` (eq. 11).
    Angle,
}

/// `exoctl model feedforward` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct FeedforwardArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// The recorded run (CSV from `exoctl record` or `exoctl sim run`).
    #[arg(long, value_name = "FILE.csv")]
    pub recording: PathBuf,
    /// Which term to fit.
    #[arg(long, value_enum)]
    pub term: Term,
    /// The joint (default: the rig's only joint).
    #[arg(long)]
    pub joint: Option<String>,
    /// Skip the recording's first part (the settling), e.g. 3s (default: use it all).
    #[arg(long, value_name = "DURATION", value_parser = parse_duration_ns)]
    pub from: Option<u64>,
}

/// The fitted line and what it was fitted on.
#[derive(Debug, Clone, PartialEq)]
pub struct FeedforwardFit {
    /// Slope: 1 for the theoretical term, N m/rad for the angle term.
    pub slope: f64,
    /// Intercept, N m.
    pub intercept_nm: f64,
    /// Rows used.
    pub samples: usize,
    /// Mean absolute error of the run, N m.
    pub mae_nm: f64,
}

/// Fits `term` on `recording` for joint `joint` of `rig`, rows from `from_s` on.
///
/// # Errors
/// [`CtlError::Rejected`] for a joint without a weight model or cuff sensor, a recording
/// that cannot be read, lacks a column, or has too few usable rows.
pub fn fit_feedforward(
    rig: &Rig,
    joint: usize,
    recording: &Path,
    term: Term,
    from_s: f64,
) -> Result<FeedforwardFit, CtlError> {
    let j = &rig.joints[joint];
    let file = recording.display();
    let ws = j.weight_support.as_ref().ok_or_else(|| {
        rejected(format!(
            "joint '{}' has no [joints.weight_support] in the rig file",
            j.name
        ))
    })?;
    let lever_m = j
        .cuff_sensor
        .ok_or_else(|| rejected(format!("joint '{}' has no [joints.cuff_sensor]", j.name)))?
        .lever_m;
    let gravity = rig.model.as_ref().map_or(9.81, |m| m.gravity_m_s2);
    let run = Recording::read(recording)?;
    let (t, mode, state) = (
        run.column("t_s")?,
        run.column("mode")?,
        run.column("state")?,
    );
    let q = run.column(&format!("{}.q_deg", j.name))?;
    let push = run.column(&format!("{}.interaction_nm", j.name))?;
    let mut points = Vec::new();
    for row in run.rows() {
        let supporting = LawKind::from_name(row.text(mode))
            .is_some_and(|law| law.is_weight_support() && law != LawKind::Transparent);
        if !supporting || row.text(state) != "enabled" || row.number(t)? < from_s {
            continue;
        }
        let q_rad = row.number(q)?.to_radians();
        let target = ws.alpha * ws.weight_torque_nm(q_rad, lever_m, gravity);
        let error = target + row.number(push)?;
        let x = match term {
            Term::Theoretical => target,
            Term::Angle => q_rad,
        };
        points.push((x, error));
    }
    let (slope, intercept_nm) = fit_line(points.iter().copied()).ok_or_else(|| {
        rejected(format!(
            "{file}: {} enabled weight-support rows from {from_s} s; a line needs at least two \
             at different {}",
            points.len(),
            match term {
                Term::Theoretical => "torques",
                Term::Angle => "angles",
            }
        ))
    })?;
    let mae_nm = points.iter().map(|(_, e)| e.abs()).sum::<f64>() / points.len() as f64;
    Ok(FeedforwardFit {
        slope,
        intercept_nm,
        samples: points.len(),
        mae_nm,
    })
}

/// Runs `exoctl model feedforward` on `rig`: the lines to add to the joint's weight-support
/// table.
///
/// # Errors
/// An unknown joint, and what [`fit_feedforward`] refuses.
pub fn run(rig: &Rig, args: &FeedforwardArgs) -> Result<String, CtlError> {
    let joint = JointChoice(args.joint.as_deref()).index(rig)?;
    let from_s = args.from.unwrap_or(0) as f64 * 1e-9;
    let fit = fit_feedforward(rig, joint, &args.recording, args.term, from_s)?;
    let source = format!(
        "{} ({} rows, MAE {:.4} N m)",
        args.recording.display(),
        fit.samples,
        fit.mae_nm
    );
    let name = &rig.joints[joint].name;
    let lines = match args.term {
        Term::Theoretical => format!(
            "ff_theoretical = {:.6}\nff_theoretical_nm = {:.6}",
            fit.slope, fit.intercept_nm
        ),
        Term::Angle => format!(
            "ff_position_nm_per_deg = {:.6}\nff_position_nm = {:.6}",
            fit.slope.to_radians(),
            fit.intercept_nm
        ),
    };
    Ok(format!(
        "# add to [joints.weight_support] of joint {name}\n{lines}\nfeedforward_source = {source:?}"
    ))
}

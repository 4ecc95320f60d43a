//! `exoctl model torque-net`: 002_c170167d71e28068.txt sec. 3.2 on recordings. The robot
//! tracks trajectories with nobody in it ("free motion"); each joint's network learns the
//! torque its muscles made from the motion, by Levenberg-Marquardt.
//!
//! The rows used are those enabled under a law that tracks the reference, from `--from` on.
//! Each gives `<joint>.q_deg`, `<joint>.flexor_force_n` and `<joint>.extensor_force_n` (the
//! load cells); the muscles' torque is eq. (9) on `[joints.pair_geometry]`, and the
//! examples go through the filter the law uses ([`exo_control::training_examples`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use exo_control::{RecordedCycle, training_examples};
use exo_model::torque_net::{self, TorqueExample, TrainSettings, TrainedNet};
use exo_rig::{LawKind, Rig, TorqueNetWeights};

use super::recording::Recording;
use super::{JointChoice, rejected};
use crate::args::parse_duration_ns;
use crate::error::CtlError;

/// The estimator's filter cut-off when the joint has no `[joints.impedance]` yet: the
/// rig file's default of `filter_hz`, Hz.
const DEFAULT_FILTER_HZ: f64 = 5.0;

/// `exoctl model torque-net` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct TorqueNetArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// A recorded free-motion run (CSV from `exoctl record` or `exoctl sim run`, every
    /// cycle); repeat it to train on several (different speeds and ranges teach more).
    #[arg(long, value_name = "FILE.csv", required = true)]
    pub recording: Vec<PathBuf>,
    /// A second free-motion run to measure the networks on (default: none).
    #[arg(long, value_name = "FILE.csv")]
    pub validate: Option<PathBuf>,
    /// The joint (default: every joint with [joints.pair_geometry]).
    #[arg(long)]
    pub joint: Option<String>,
    /// Skip the recording's first part (the settling), e.g. 2s (default: use it all).
    #[arg(long, value_name = "DURATION", value_parser = parse_duration_ns)]
    pub from: Option<u64>,
}

/// The examples of joint `joint` in `recording`, rows from `from_s` on.
///
/// # Errors
/// [`CtlError::Rejected`] for a joint without declared geometry, a recording that cannot
/// be read, lacks a column, or skips cycles.
pub fn examples(
    rig: &Rig,
    joint: usize,
    recording: &Path,
    from_s: f64,
) -> Result<Vec<TorqueExample>, CtlError> {
    let j = &rig.joints[joint];
    let geometry = j.pair_geometry.ok_or_else(|| {
        rejected(format!(
            "joint '{}' has no [joints.pair_geometry] in the rig file: the muscles' torque \
             needs their levers",
            j.name
        ))
    })?;
    let cutoff = j
        .impedance
        .as_ref()
        .map_or(DEFAULT_FILTER_HZ, |i| i.filter_hz);
    let dt_s = rig.period_ns as f64 * 1e-9;
    let run = Recording::read(recording)?;
    let (t, mode, state) = (
        run.column("t_s")?,
        run.column("mode")?,
        run.column("state")?,
    );
    let column = |what: &str| run.column(&format!("{}.{what}", j.name));
    let (q, flexor, extensor) = (
        column("q_deg")?,
        column("flexor_force_n")?,
        column("extensor_force_n")?,
    );
    let mut cycles = Vec::new();
    let mut previous_t: Option<f64> = None;
    for row in run.rows() {
        let t_s = row.number(t)?;
        if let Some(previous) = previous_t
            && ((t_s - previous) - dt_s).abs() > 0.01 * dt_s
        {
            return Err(rejected(format!(
                "{}: rows {previous} s and {t_s} s are not one period ({} ms) apart; the \
                 networks are trained on every cycle",
                run.file(),
                dt_s * 1e3
            )));
        }
        previous_t = Some(t_s);
        let tracking = LawKind::from_name(row.text(mode)).is_some_and(LawKind::tracks_reference);
        cycles.push(RecordedCycle {
            q_rad: row.number(q)?.to_radians(),
            muscle_force_n: [row.number(flexor)?, row.number(extensor)?],
            usable: tracking && row.text(state) == "enabled" && t_s >= from_s,
        });
    }
    Ok(training_examples(&geometry, cutoff, dt_s, cycles))
}

fn weights_lines(out: &mut String, weights: &TorqueNetWeights) {
    let w1: Vec<String> = weights
        .w1
        .iter()
        .flatten()
        .map(|w| format!("{w:.6e}"))
        .collect();
    let list = |v: &[f64]| {
        v.iter()
            .map(|w| format!("{w:.6e}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(out, "w1 = [{}]", w1.join(", "));
    let _ = writeln!(out, "b1 = [{}]", list(&weights.b1));
    let _ = writeln!(out, "w2 = [{}]", list(&weights.w2));
    let _ = writeln!(out, "b2 = {:.6e}", weights.b2);
}

/// The examples of joint `joint` in every file of `files`.
fn all_examples(
    rig: &Rig,
    joint: usize,
    files: &[PathBuf],
    from_s: f64,
) -> Result<Vec<TorqueExample>, CtlError> {
    let mut all = Vec::new();
    for file in files {
        all.extend(examples(rig, joint, file, from_s)?);
    }
    Ok(all)
}

/// Runs `exoctl model torque-net` on `rig`.
///
/// # Errors
/// An unknown joint, a rig without pairs, and what [`examples`] and the training refuse.
pub fn run(rig: &Rig, args: &TorqueNetArgs) -> Result<String, CtlError> {
    let joints: Vec<usize> = match &args.joint {
        Some(_) => vec![JointChoice(args.joint.as_deref()).index(rig)?],
        None => (0..rig.joints.len())
            .filter(|&j| rig.joints[j].pair_geometry.is_some())
            .collect(),
    };
    if joints.is_empty() {
        return Err(rejected(
            "no joint has [joints.pair_geometry]: nothing to train".into(),
        ));
    }
    let from_s = args.from.unwrap_or(0) as f64 * 1e-9;
    let source = args
        .recording
        .iter()
        .map(|f| f.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ");
    let mut out = String::new();
    for j in joints {
        let name = &rig.joints[j].name;
        let set = all_examples(rig, j, &args.recording, from_s)?;
        let net: TrainedNet = torque_net::train(&set, TrainSettings::default())
            .map_err(|e| rejected(format!("joint '{name}': {e}")))?;
        let _ = writeln!(
            out,
            "# joint {name}: {} cycles of {source} from {from_s} s",
            set.len()
        );
        let _ = writeln!(out, "# torque RMSE {:.4} N m on the runs", net.rmse);
        if let Some(file) = &args.validate {
            let held = examples(rig, j, file, from_s)?;
            let rmse = torque_net::rmse(&net.weights, &held);
            let _ = writeln!(out, "# torque RMSE {rmse:.4} N m on {}", file.display());
        }
        let _ = writeln!(out, "[joints.impedance.torque_net]");
        weights_lines(&mut out, &net.weights);
        let _ = writeln!(out, "trained_from = {source:?}\n");
    }
    Ok(out.trim_end().to_string())
}

//! `exoctl model weight`: the person's weight model of 003_52d394c4a6614df2.txt eq. (5),
//! identified on static postures by Levenberg-Marquardt ([`exo_model::lm`]):
//!
//! ```text
//! (m_eq, phi) = argmin sum (F - m_eq g sin(q + offset + phi) / cos(phi))^2
//! ```
//!
//! `F` is the cuff's force (the recorded `<joint>.interaction_nm` over the cuff's lever,
//! with the sign of a support: the person's weight pulls the cuff down, the robot holds it
//! up), `q + offset` the angle of eq. (2) (`[joints.weight_support] angle_offset_deg`: 90 deg
//! for `q` from the horizontal). The rows used are those at rest, enabled, from `--from` on.
//! The same fit with `phi = 0` (eq. (4)) is printed beside it: 003 reports 1.9 N without the
//! angle and 0.62 N with it.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use exo_model::lm::{LeastSquares, LmSettings, levenberg_marquardt};
use exo_rig::Rig;

use super::recording::Recording;
use super::{JointChoice, rejected};
use crate::args::parse_duration_ns;
use crate::error::CtlError;

/// A joint slower than this is at rest, deg/s.
const REST_DEG_S: f64 = 1.0;

/// `exoctl model weight` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct WeightArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// A recorded run of static postures (CSV from `exoctl record` or `exoctl sim run`).
    #[arg(long, value_name = "FILE.csv")]
    pub recording: PathBuf,
    /// The joint (default: the rig's only joint).
    #[arg(long)]
    pub joint: Option<String>,
    /// Skip the recording's first part, e.g. 2s (default: use it all).
    #[arg(long, value_name = "DURATION", value_parser = parse_duration_ns)]
    pub from: Option<u64>,
}

/// The static postures: the angle of eq. (2) (rad) and the cuff force (N).
struct Postures {
    angle_rad: Vec<f64>,
    force_n: Vec<f64>,
    gravity_m_s2: f64,
    /// Fit `phi` too (eq. 5), or hold it at 0 (eq. 4).
    with_misalignment: bool,
}

impl Postures {
    fn model(&self, p: &[f64], angle: f64) -> f64 {
        let phi = if self.with_misalignment { p[1] } else { 0.0 };
        p[0] * self.gravity_m_s2 * (angle + phi).sin() / phi.cos()
    }
}

impl LeastSquares for Postures {
    fn residual_count(&self) -> usize {
        self.force_n.len()
    }

    fn residuals(&self, p: &[f64], r: &mut [f64]) {
        for ((r, f), a) in r.iter_mut().zip(&self.force_n).zip(&self.angle_rad) {
            *r = f - self.model(p, *a);
        }
    }
}

/// A fitted weight model and its identification errors, N.
struct WeightFit {
    m_eq_kg: f64,
    phi_rad: f64,
    rmse_n: f64,
    mae_n: f64,
}

fn fit(postures: &mut Postures, with_misalignment: bool) -> Result<WeightFit, CtlError> {
    postures.with_misalignment = with_misalignment;
    let start = if with_misalignment {
        vec![1.0, 0.0]
    } else {
        vec![1.0]
    };
    let fit = levenberg_marquardt(postures, &start, LmSettings::default())
        .map_err(|e| rejected(format!("exoctl model weight: {e}")))?;
    let mut r = vec![0.0; postures.force_n.len()];
    postures.residuals(&fit.parameters, &mut r);
    let n = r.len() as f64;
    Ok(WeightFit {
        m_eq_kg: fit.parameters[0],
        phi_rad: if with_misalignment {
            fit.parameters[1]
        } else {
            0.0
        },
        rmse_n: (r.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        mae_n: r.iter().map(|e| e.abs()).sum::<f64>() / n,
    })
}

/// Runs the fit on `rig`.
///
/// # Errors
/// [`CtlError::Rejected`] for a joint without a cuff sensor, a recording that lacks a column
/// or has no posture at rest.
pub fn run(rig: &Rig, args: &WeightArgs) -> Result<String, CtlError> {
    let joint = JointChoice(args.joint.as_deref()).index(rig)?;
    let j = &rig.joints[joint];
    let cuff = j.cuff_sensor.ok_or_else(|| {
        rejected(format!(
            "{}: joint {}: no [joints.cuff_sensor]: eq. (5) fits the cuff's force",
            rig.source.display(),
            j.name
        ))
    })?;
    let offset_rad = j
        .weight_support
        .as_ref()
        .map_or(std::f64::consts::FRAC_PI_2, |w| w.angle_offset_rad);
    let run = Recording::read(&args.recording)?;
    let (t, state) = (run.column("t_s")?, run.column("state")?);
    let q = run.column(&format!("{}.q_deg", j.name))?;
    let dq = run.column(&format!("{}.dq_deg_s", j.name))?;
    let torque = run.column(&format!("{}.interaction_nm", j.name))?;
    let from_s = args.from.map_or(0.0, |ns| ns as f64 * 1e-9);
    let mut postures = Postures {
        angle_rad: Vec::new(),
        force_n: Vec::new(),
        // The declared model's gravity (9.81 m/s^2 without a [model]).
        gravity_m_s2: rig.model.as_ref().map_or(9.81, |m| m.gravity_m_s2),
        with_misalignment: true,
    };
    for row in run.rows() {
        if row.text(state) != "enabled"
            || row.number(t)? < from_s
            || row.number(dq)?.abs() > REST_DEG_S
        {
            continue;
        }
        postures
            .angle_rad
            .push(row.number(q)?.to_radians() + offset_rad);
        // The person's torque on the robot is the weight pulling down: the support is its
        // opposite.
        postures.force_n.push(-row.number(torque)? / cuff.lever_m);
    }
    if postures.force_n.len() < 10 {
        return Err(rejected(format!(
            "{}: {} samples at rest (slower than {REST_DEG_S} deg/s, enabled): hold some postures",
            run.file(),
            postures.force_n.len()
        )));
    }
    let without = fit(&mut postures, false)?;
    let with = fit(&mut postures, true)?;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# 003 eq. (5) on {} samples at rest of {}:",
        postures.force_n.len(),
        run.file()
    );
    let _ = writeln!(
        out,
        "#   without the misalignment (eq. 4): m_eq {:.3} kg, MAE {:.3} N, RMSE {:.3} N",
        without.m_eq_kg, without.mae_n, without.rmse_n
    );
    let _ = writeln!(
        out,
        "#   with it (eq. 5):                  m_eq {:.3} kg, phi {:.4} rad, MAE {:.3} N, RMSE {:.3} N",
        with.m_eq_kg, with.phi_rad, with.mae_n, with.rmse_n
    );
    let _ = writeln!(
        out,
        "[joints.weight_support]              # joint {}",
        j.name
    );
    let _ = writeln!(out, "m_eq_kg = {:.4}", with.m_eq_kg);
    let _ = writeln!(out, "misalignment_deg = {:.3}", with.phi_rad.to_degrees());
    Ok(out.trim_end().to_string())
}

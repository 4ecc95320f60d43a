//! `exoctl model identify`: the rigid-body identification of 001_39357a64c1087311.txt
//! sec. 2.2.4 on recorded runs. The rig's declared chain (`[model]`: MDH rows, base,
//! gravity) gives the regressor; its base parameters (eq. 6) are fitted by weighted least
//! squares (eq. 11) to the joint torque sensors, and with `--validate` the identified model
//! predicts the torques of another run (001 reports 7.62 % relative error there).
//!
//! A recording gives, per joint, `<joint>.q_deg` and `<joint>.torque_nm` (the joint torque
//! sensor). The rows used are the enabled ones from `--from` on, in runs of consecutive
//! cycles. Velocity and acceleration come from the positions themselves, by central
//! differences of `q` through a zero-phase low-pass ([`exo_model::zero_phase`]); the
//! recorded `<joint>.dq_deg_s` is the loop's causal estimate, which lags. The torques go
//! through the same filter, so neither side of the fit is delayed against the other. The
//! first and last two cut-off periods of each run (the filter's transients) are dropped,
//! and the rest is decimated to four times the cut-off, where the filtered noise is close to independent
//! from sample to sample (what the parameters' standard deviations assume).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use exo_model::any_chain::{AnyChain, declared_links};
use exo_model::base_params::{BaseModel, Identification, relative_error};
use exo_model::motion::Motion;
use exo_model::regressor::{FrictionColumns, Regressor};
use exo_model::zero_phase;
use exo_rig::Rig;

use super::recording::Recording;
use super::rejected;
use crate::args::{parse_duration_ns, parse_finite};
use crate::error::CtlError;

/// Seed of the random states the base parameters are found on.
const STRUCTURE_SEED: u64 = 1;

/// `exoctl model identify` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct IdentifyArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// A recorded run on an excitation trajectory (CSV from `exoctl record` or `exoctl sim
    /// run`); repeat it to fit several together.
    #[arg(long, value_name = "FILE.csv", required = true)]
    pub recording: Vec<PathBuf>,
    /// Another run to predict the torques of with the identified model (default: none).
    #[arg(long, value_name = "FILE.csv")]
    pub validate: Option<PathBuf>,
    /// Skip each recording's first part, e.g. 1s (default: use it all).
    #[arg(long, value_name = "DURATION", value_parser = parse_duration_ns)]
    pub from: Option<u64>,
    /// Cut-off of the zero-phase low-pass on positions and torques, Hz.
    #[arg(long = "cutoff-hz", value_name = "HZ", default_value_t = 10.0,
          value_parser = parse_finite)]
    pub cutoff_hz: f64,
    /// Fit every Nth filtered sample (default: the rate closest to 4x the cut-off).
    #[arg(long, value_name = "N")]
    pub decimate: Option<usize>,
    /// Identify a torque offset per joint as well (sensor or drive offset).
    #[arg(long)]
    pub offset: bool,
    /// Velocity below which the Coulomb column fades, `v_eps` of its `tanh(dq / v_eps)`,
    /// deg/s (default: the rig's [model] coulomb_smoothing_deg_s). The filtered velocity
    /// here is clean: a smaller value follows a drive's friction closer at reversals.
    #[arg(long = "coulomb-smoothing-deg-s", value_name = "V", value_parser = parse_finite)]
    pub coulomb_smoothing_deg_s: Option<f64>,
}

/// The identification model of `rig`: its declared chain (payload included), viscous and
/// smoothed Coulomb friction per joint with smoothing `smoothing_rad_s` (default: the
/// model's), and an offset when `offset`.
///
/// # Errors
/// [`CtlError::Rejected`] for a rig without `[model]`, a chain the model cannot build, or a
/// smoothing that is not positive.
pub fn base_model(
    rig: &Rig,
    offset: bool,
    smoothing_rad_s: Option<f64>,
) -> Result<BaseModel, CtlError> {
    let model = rig.model.as_ref().ok_or_else(|| {
        rejected(format!(
            "rig '{}' has no [model]: identification needs the declared chain (MDH rows, \
             base and gravity)",
            rig.name
        ))
    })?;
    let links = declared_links(model);
    let chain = AnyChain::on_base(&links, &model.base, model.gravity_m_s2)
        .ok_or_else(|| rejected("[model]: 1 to 8 joints are needed".into()))?;
    let smoothing = smoothing_rad_s.unwrap_or(model.coulomb_smoothing_rad_s);
    if smoothing.is_nan() || smoothing <= 0.0 {
        return Err(rejected(format!(
            "--coulomb-smoothing-deg-s {}: must be > 0",
            smoothing.to_degrees()
        )));
    }
    let friction = FrictionColumns {
        offset,
        ..FrictionColumns::viscous_coulomb(smoothing)
    };
    Ok(BaseModel::new(
        Regressor::new(chain, friction),
        STRUCTURE_SEED,
    ))
}

/// How recordings are turned into fit samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preprocessing {
    /// Rows before this time are skipped, s.
    pub from_s: f64,
    /// Zero-phase low-pass cut-off, Hz.
    pub cutoff_hz: f64,
    /// Every this many filtered samples is kept.
    pub decimate: usize,
}

impl Preprocessing {
    /// The preprocessing of `args` on a rig of period `period_s`.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] for a cut-off at or above the Nyquist rate, or a zero
    /// decimation.
    pub fn of(args: &IdentifyArgs, period_s: f64) -> Result<Preprocessing, CtlError> {
        let rate = 1.0 / period_s;
        if !(args.cutoff_hz > 0.0 && args.cutoff_hz < 0.5 * rate) {
            return Err(rejected(format!(
                "--cutoff-hz {}: must lie between 0 and half the rig's {rate} Hz",
                args.cutoff_hz
            )));
        }
        let decimate = match args.decimate {
            Some(0) => return Err(rejected("--decimate 0: must be at least 1".into())),
            Some(n) => n,
            None => ((rate / (4.0 * args.cutoff_hz)).round() as usize).max(1),
        };
        Ok(Preprocessing {
            from_s: args.from.unwrap_or(0) as f64 * 1e-9,
            cutoff_hz: args.cutoff_hz,
            decimate,
        })
    }
}

/// Samples of a recording ready for the fit: motion and torques (sample-major, N m).
#[derive(Debug, Clone)]
pub struct Samples {
    /// Positions, velocities and accelerations.
    pub motion: Motion,
    /// Filtered joint torques.
    pub torque_nm: Vec<f64>,
}

/// One run of consecutive enabled rows: positions (rad) and torques (N m) per joint.
struct Segment {
    q: Vec<Vec<f64>>,
    tau: Vec<Vec<f64>>,
}

impl Segment {
    fn new(joints: usize) -> Segment {
        Segment {
            q: vec![Vec::new(); joints],
            tau: vec![Vec::new(); joints],
        }
    }

    fn len(&self) -> usize {
        self.q.first().map_or(0, Vec::len)
    }
}

/// Reads `path` and preprocesses it (see the module doc) for the joints of `rig`.
///
/// # Errors
/// [`CtlError::Rejected`] for an unreadable recording, a missing column, a bad number, or
/// no usable rows.
pub fn samples(rig: &Rig, path: &Path, pre: &Preprocessing) -> Result<Samples, CtlError> {
    let dt_s = rig.period_ns as f64 * 1e-9;
    let rate = 1.0 / dt_s;
    if !(pre.cutoff_hz > 0.0 && pre.cutoff_hz < 0.5 * rate) || pre.decimate == 0 {
        return Err(rejected(format!(
            "cut-off {} Hz must lie below half the rig's {rate} Hz, decimation above 0",
            pre.cutoff_hz
        )));
    }
    let run = Recording::read(path)?;
    let n = rig.joints.len();
    let (t_col, state_col) = (run.column("t_s")?, run.column("state")?);
    let mut q_cols = Vec::with_capacity(n);
    let mut tau_cols = Vec::with_capacity(n);
    for j in &rig.joints {
        q_cols.push(run.column(&format!("{}.q_deg", j.name))?);
        tau_cols.push(run.column(&format!("{}.torque_nm", j.name))?);
    }
    let mut segments = vec![Segment::new(n)];
    let mut previous_t: Option<f64> = None;
    for row in run.rows() {
        let t = row.number(t_col)?;
        if row.text(state_col) != "enabled" || t < pre.from_s {
            previous_t = None;
            continue;
        }
        let contiguous = previous_t.is_some_and(|p| (t - p - dt_s).abs() < 0.5 * dt_s);
        if !contiguous && segments.last().is_some_and(|s| s.len() > 0) {
            segments.push(Segment::new(n));
        }
        previous_t = Some(t);
        let segment = segments.last_mut().expect("one segment at least");
        for j in 0..n {
            segment.q[j].push(row.number(q_cols[j])?.to_radians());
            segment.tau[j].push(row.number(tau_cols[j])?);
        }
    }
    // The filter's transient: two periods of the cut-off at each end (0.2 s at 10 Hz).
    let edge = (2.0 * rate / pre.cutoff_hz).ceil() as usize;
    let mut motion = Motion::new(n);
    let mut torque_nm = Vec::new();
    for segment in segments.iter().filter(|s| s.len() > 3 * edge) {
        let filter = |x: &[f64]| zero_phase::low_pass(x, pre.cutoff_hz, rate);
        let t_s: Vec<f64> = (0..segment.len()).map(|i| i as f64 * dt_s).collect();
        let q: Vec<Vec<f64>> = segment.q.iter().map(|x| filter(x)).collect();
        let dq: Vec<Vec<f64>> = q.iter().map(|x| zero_phase::derivative(x, &t_s)).collect();
        let ddq: Vec<Vec<f64>> = dq.iter().map(|x| zero_phase::derivative(x, &t_s)).collect();
        let tau: Vec<Vec<f64>> = segment.tau.iter().map(|x| filter(x)).collect();
        for k in (edge..segment.len() - edge).step_by(pre.decimate) {
            let pick = |v: &[Vec<f64>]| v.iter().map(|x| x[k]).collect::<Vec<f64>>();
            motion.push(&pick(&q), &pick(&dq), &pick(&ddq));
            torque_nm.extend(tau.iter().map(|x| x[k]));
        }
    }
    if motion.is_empty() {
        return Err(rejected(format!(
            "{}: no run of more than {} enabled cycles from {} s",
            path.display(),
            3 * edge,
            pre.from_s
        )));
    }
    Ok(Samples { motion, torque_nm })
}

/// `name a.aa %, name b.bb %, ...; total c.cc %` of a relative error.
fn error_line(rig: &Rig, measured: &[f64], predicted: &[f64]) -> String {
    let e = relative_error(measured, predicted, rig.joints.len());
    let joints: Vec<String> = rig
        .joints
        .iter()
        .zip(&e.per_joint)
        .map(|(j, v)| format!("{} {:.2} %", j.name, 100.0 * v))
        .collect();
    format!("{}; total {:.2} %", joints.join(", "), 100.0 * e.total)
}

/// The table of identified base parameters.
fn parameter_table(out: &mut String, model: &BaseModel, fit: &Identification) {
    let _ = writeln!(
        out,
        "{:>4}  {:>13}  {:>11}  {:>10}  base parameter",
        "k", "value", "std dev", "rel std %"
    );
    for (k, ((name, x), (s, rel))) in model
        .describe()
        .iter()
        .zip(&fit.parameters)
        .zip(fit.std_dev.iter().zip(fit.relative_std_percent()))
        .enumerate()
    {
        let _ = writeln!(
            out,
            "{:>4}  {x:>13.6e}  {s:>11.3e}  {rel:>10.2}  {name}",
            k + 1
        );
    }
}

/// Runs `exoctl model identify` on `rig`.
///
/// # Errors
/// No `[model]`, what [`samples`] refuses, and a fit the data do not determine.
pub fn run(rig: &Rig, args: &IdentifyArgs) -> Result<String, CtlError> {
    let smoothing = args.coulomb_smoothing_deg_s.map(f64::to_radians);
    let model = base_model(rig, args.offset, smoothing)?;
    let period_s = rig.period_ns as f64 * 1e-9;
    let pre = Preprocessing::of(args, period_s)?;
    let mut factors: Vec<_> = Vec::new();
    let mut runs = Vec::new();
    for file in &args.recording {
        let s = samples(rig, file, &pre)?;
        let f = model
            .factors(&s.motion, &s.torque_nm)
            .map_err(|e| rejected(format!("{}: {e}", file.display())))?;
        factors.push(f);
        runs.push((file, s));
    }
    // Several recordings: each joint's factors stacked into one.
    let per_joint: Vec<_> = (0..model.joints())
        .map(|j| {
            let mut all = exo_model::triangular::TriangularFactor::new(model.rank());
            for f in &factors {
                all.push_factor(&f[j], 1.0);
            }
            all.finish()
        })
        .collect();
    let fit = model
        .fit_factors(&per_joint)
        .map_err(|e| rejected(format!("identification: {e}")))?;

    let mut out = String::new();
    let sources: Vec<String> = args
        .recording
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    let _ = writeln!(
        out,
        "# base parameters of rig '{}' from {}: {} samples (every {} of {:.0} Hz after a \
         zero-phase {} Hz low-pass), {} joints, {} base of {} standard parameters",
        rig.name,
        sources.join(" + "),
        fit.samples,
        pre.decimate,
        1.0 / period_s,
        pre.cutoff_hz,
        model.joints(),
        model.rank(),
        model.regressor().columns()
    );
    let links: Vec<String> = rig
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| format!("{} = {}", i + 1, j.name))
        .collect();
    let _ = writeln!(
        out,
        "# links and joints: {}; M kg, MX.. kg m, XX.. kg m^2 (about the link frame origin), \
         FV N m s/rad, FC N m, OF N m",
        links.join(", ")
    );
    let _ = writeln!(
        out,
        "# condition number of the base regressor {:.2}",
        fit.condition_number
    );
    let noise: Vec<String> = rig
        .joints
        .iter()
        .zip(&fit.noise_std_nm)
        .map(|(j, s)| format!("{} {s:.4}", j.name))
        .collect();
    let _ = writeln!(
        out,
        "# torque noise from the OLS residual, N m: {}",
        noise.join(", ")
    );
    parameter_table(&mut out, &model, &fit);
    for (file, s) in &runs {
        let predicted = model.predict(&fit.parameters, &s.motion);
        let _ = writeln!(
            out,
            "# relative torque error on {} (fit): {}",
            file.display(),
            error_line(rig, &s.torque_nm, &predicted)
        );
    }
    if let Some(file) = &args.validate {
        let s = samples(rig, file, &pre)?;
        let predicted = model.predict(&fit.parameters, &s.motion);
        let _ = writeln!(
            out,
            "# relative torque error on {} (validation, {} samples): {}",
            file.display(),
            s.motion.len(),
            error_line(rig, &s.torque_nm, &predicted)
        );
    }
    Ok(out.trim_end().to_string())
}

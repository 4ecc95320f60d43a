//! Residual diagnosis: fit a declared model of one joint's torque to measured data, test
//! what it leaves on held-out data, name the effects it lacks from a library, refit, and
//! say whether what is left is noise.
//!
//! The worked example is 003_52d394c4a6614df2.txt sec. 2.2-2.3: the residual of the weight
//! model traced to a misaligned axis (eq. 2), then to a scale and an angle trend (the FFTF
//! and FFCM terms, eq. 10-11). The method, in order:
//!
//! 1. [`signals`]: uniform sampling; velocity and acceleration, when not recorded, by
//!    zero-phase filtered differentiation, every signal through the same filter; the
//!    filter's edges dropped; the fit part (the first 70 % in time, or the whole record when
//!    a validation record is given) and the held-out part.
//! 2. The declared model, fitted on the fit part by least squares (declared effects that
//!    the data cannot identify are dropped and reported).
//! 3. [`search`]: forward selection over the library of [`Effect`]s.
//! 4. [`structure`]: the held-out residual before and after, tested for whiteness and for
//!    what it depends on. The verdict is `structured_unexplained` when it is not white, a
//!    variable explains part of it, or it is more than [`NOISE_FLOOR_FACTOR`] times the
//!    target's own noise (estimated from its second differences): sparse errors, such as
//!    spikes where a sensor's play distorts the derivatives, pass the other two tests.

use std::sync::Arc;

mod effect;
mod fit;
mod library;
mod search;
mod signals;
mod structure;
mod support;

pub use effect::Effect;
pub use library::ChainModel;
pub use signals::{Preparation, Record};
pub use structure::{EXPLAINED, ResidualTests, Variable};
pub use support::{SupportDiagnosis, SupportRun, SupportSetpoint, SupportTerm, diagnose_support};

use fit::{Fitted, Model, Term, fit, mean_abs, predict, rms};
use library::{ChainPass, Library, parameters};
use search::{gravity_coefficient, search, term_coefficients};
use signals::Signals;
use structure::{HeldOut, bandwidth_hz, test_residual, thinning_step};

/// A final residual RMSE above this many noise floors is structure, white or not.
pub const NOISE_FLOOR_FACTOR: f64 = 1.5;

/// The thresholds of the search and of the verdict.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Least fall of the held-out RMSE for an effect to be worth its parameters (0.05: an
    /// effect that removes less is smaller than a third of the residual it leaves).
    pub min_holdout_gain: f64,
    /// Family-wise level of the significance test of a round (0.01).
    pub significance: f64,
    /// Longest delay of the target behind the model tried, s (0.2).
    pub max_delay_s: f64,
    /// Level of the Ljung-Box whiteness test of the verdict (0.01).
    pub whiteness_level: f64,
    /// The held part of the declared model is the setpoint a control loop drove the target
    /// towards (a weight-support law's model torque, 003_52d394c4a6614df2.txt sec. 2.2), not
    /// a model of the target's physics (false). The residual is then the loop's error, whose
    /// terms have no physical sign: a loop can lag an acceleration, or fall short of its
    /// setpoint by more than the setpoint, so no sign check applies.
    pub held_is_setpoint: bool,
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            min_holdout_gain: 0.05,
            significance: 0.01,
            max_delay_s: 0.2,
            whiteness_level: 0.01,
            held_is_setpoint: false,
        }
    }
}

/// What to diagnose.
#[derive(Debug, Clone)]
pub struct DiagnosisSpec {
    /// The effects of the model the data are explained by, fitted.
    pub declared: Vec<Effect>,
    /// Declared effects held at known coefficients (one per column) instead of fitted.
    /// `rigid_body` is always held (at scale 1: the rig file's parameters).
    pub fixed: Vec<(Effect, Vec<f64>)>,
    /// The rig's chain, for `rigid_body` and `payload`.
    pub chain: Option<ChainModel>,
    /// Which of the record's position channels is the target's joint.
    pub joint: usize,
    /// How the records are prepared.
    pub preparation: Preparation,
    /// Thresholds.
    pub search: SearchSettings,
}

/// Held-out errors of a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    /// Root mean square error.
    pub rmse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// RMSE over the RMS of the target: `||e|| / ||y||`.
    pub nrmse: f64,
}

/// An effect the search accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct Found {
    /// Which.
    pub effect: Effect,
    /// Its parameters when accepted (names in the docs of [`Effect`]'s variants), SI.
    pub params: Vec<(String, f64)>,
    /// Robust `t` (the square root of the Wald statistic for a two-column effect).
    pub t_stat: f64,
    /// Fall of the held-out RMSE it brought, as a fraction.
    pub holdout_gain: f64,
}

/// What became of a candidate in the last round it was tried.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// In the model.
    Accepted,
    /// Tried and not accepted, with the reason.
    Rejected(String),
    /// Cannot be told apart in these data, with the reason.
    NotIdentifiable(String),
}

/// A candidate's last evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Considered {
    /// Which.
    pub effect: Effect,
    /// What became of it.
    pub outcome: Outcome,
    /// Held-out gain at its last evaluation.
    pub holdout_gain: f64,
    /// Robust `t` at its last evaluation.
    pub t_stat: f64,
}

/// The verdict on the final residual.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// White at the signal's bandwidth and explained by no variable.
    ConsistentWithNoise,
    /// Structure is left that no candidate explains.
    StructuredUnexplained,
}

impl Verdict {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Verdict::ConsistentWithNoise => "consistent_with_noise",
            Verdict::StructuredUnexplained => "structured_unexplained",
        }
    }
}

/// A fitted model's parameters, term by term.
pub type Parameters = Vec<(Effect, Vec<(String, f64)>)>;

/// Every kept row (clear of the filter's edges), for plots.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Time, s.
    pub t_s: Vec<f64>,
    /// The target joint's position and velocity, SI.
    pub q: Vec<f64>,
    /// See `q`.
    pub dq: Vec<f64>,
    /// The target (filtered like the rest, when the record was filtered).
    pub measured: Vec<f64>,
    /// The declared model's prediction (NaN where a delay leaves no input).
    pub before: Vec<f64>,
    /// The final model's.
    pub after: Vec<f64>,
    /// First held-out row.
    pub holdout_from: usize,
}

/// The diagnosis.
#[derive(Debug, Clone)]
pub struct Diagnosis {
    /// Rows in the fit part and the held-out part.
    pub fit_samples: usize,
    /// See `fit_samples`.
    pub holdout_samples: usize,
    /// The declared effects kept (identifiable).
    pub declared: Vec<Effect>,
    /// Declared effects the data cannot identify, with the reason.
    pub declared_dropped: Vec<(Effect, String)>,
    /// Held-out errors of the declared model, fitted on the fit part.
    pub before: Errors,
    /// Its parameters.
    pub before_params: Parameters,
    /// The accepted effects, in order.
    pub found: Vec<Found>,
    /// Held-out errors of the declared model with the found effects, refitted.
    pub after: Errors,
    /// Its parameters.
    pub after_params: Parameters,
    /// Every other candidate and why it was not accepted.
    pub considered: Vec<Considered>,
    /// The RMSE a model that explains all but the target's white noise would leave (that
    /// noise, estimated from the target's second differences, through the filter).
    pub noise_floor: f64,
    /// Tests of the held-out residual of the declared model.
    pub residual_before: ResidualTests,
    /// And of the final one.
    pub residual_after: ResidualTests,
    /// The verdict on the final residual.
    pub verdict: Verdict,
    /// Sampling rate, Hz; filter cutoff, Hz; samples dropped at each end; the rows fitted
    /// and scored are `stride` samples apart.
    pub rate_hz: f64,
    /// See `rate_hz`.
    pub stride: usize,
    /// See `rate_hz`.
    pub cutoff_hz: Option<f64>,
    /// See `rate_hz`.
    pub edge_dropped: usize,
    /// Signals and predictions for plots.
    pub series: Series,
}

/// Why a diagnosis cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiagnosisError {
    /// The spec asks for something impossible.
    #[error("{0}")]
    Spec(String),
    /// The data cannot carry a diagnosis.
    #[error("{0}")]
    Data(String),
}

/// Diagnoses the target of `fit` (held-out part: its end, or `validate`).
///
/// # Errors
/// [`DiagnosisError`] for records that are too short, inconsistent or not finite, a joint
/// the records lack, or a declared model with no identifiable term.
pub fn diagnose(
    spec: &DiagnosisSpec,
    fit_record: &Record,
    validate: Option<&Record>,
) -> Result<Diagnosis, DiagnosisError> {
    diagnose_sharing(spec, fit_record, validate, Arc::default())
}

/// [`diagnose`] with the chain's torques of the records' motion in `pass` (computed there
/// when first needed, for every joint at once).
fn diagnose_sharing(
    spec: &DiagnosisSpec,
    fit_record: &Record,
    validate: Option<&Record>,
    pass: Arc<ChainPass>,
) -> Result<Diagnosis, DiagnosisError> {
    let signals = Signals::prepare(fit_record, validate, &spec.preparation)?;
    if spec.joint >= signals.q.len() {
        return Err(DiagnosisError::Spec(format!(
            "joint {} of {} position channels",
            spec.joint + 1,
            signals.q.len()
        )));
    }
    if let Some(c) = &spec.chain
        && c.chain.len() != signals.q.len()
    {
        return Err(DiagnosisError::Spec(format!(
            "the rig's chain has {} joints, the record {} position channels",
            c.chain.len(),
            signals.q.len()
        )));
    }
    let library = Library::new(&signals, spec.joint, spec.chain.as_ref(), pass);
    let (model, declared, declared_dropped) = declared_model(&signals, &library, spec)?;
    let before_fit = fit(&signals, &model).ok_or_else(|| {
        DiagnosisError::Data("too few samples for the declared model's parameters".into())
    })?;
    let before_params = model_parameters(&model, &before_fit, signals.rate_hz);
    let result = search(
        &signals,
        &library,
        &spec.declared,
        model.clone(),
        before_fit.clone(),
        &spec.search,
    );
    let after_params = model_parameters(&result.model, &result.fitted, signals.rate_hz);

    let joint = spec.joint;
    let fit_q = &signals.q[joint][..signals.holdout_from];
    let fit_dq = &signals.dq[joint][..signals.holdout_from];
    // In held-out rows, which are `stride` samples apart.
    let step = thinning_step(
        signals.rate_hz / signals.stride as f64,
        signals.cutoff_hz,
        bandwidth_hz(fit_q, fit_dq),
        before_fit.holdout_rows.len(),
    );
    // The final model's residual is tested on the signals it was fitted on (corrected for
    // a play before the sensor, when one was found).
    let after_signals = result.corrected.as_ref().unwrap_or(&signals);
    let residual_before = test_residual(
        &held_out(
            &signals,
            joint,
            &before_fit,
            &before_fit.holdout_residual,
            library.moving_speed,
        )
        .view(),
        step,
    );
    let mut residual_after = test_residual(
        &held_out(
            after_signals,
            joint,
            &result.fitted,
            &result.fitted.holdout_residual,
            library.moving_speed,
        )
        .view(),
        step,
    );
    let after = errors(after_signals, &result.fitted);
    let above_floor = after.rmse > NOISE_FLOOR_FACTOR * signals.noise_floor;
    if above_floor && residual_after.depends_on.is_empty() {
        // Larger than the noise, yet white and with a mean that depends on nothing: sparse
        // errors (spikes). Where they are is what the size of the residual depends on.
        let squared: Vec<f64> = result
            .fitted
            .holdout_residual
            .iter()
            .map(|e| e * e)
            .collect();
        let held = held_out(
            after_signals,
            joint,
            &result.fitted,
            &squared,
            library.moving_speed,
        );
        residual_after.depends_on = structure::dependence(&held.view());
    }
    let verdict = if residual_after.ljung_box_p < spec.search.whiteness_level
        || !residual_after.depends_on.is_empty()
        || above_floor
    {
        Verdict::StructuredUnexplained
    } else {
        Verdict::ConsistentWithNoise
    };
    Ok(Diagnosis {
        fit_samples: result.fitted.fit_rows.len(),
        holdout_samples: result.fitted.holdout_rows.len(),
        declared,
        declared_dropped,
        before: errors(&signals, &before_fit),
        before_params,
        found: result.found,
        after,
        noise_floor: signals.noise_floor,
        after_params,
        considered: result.considered,
        residual_before,
        residual_after,
        verdict,
        rate_hz: signals.rate_hz,
        stride: signals.stride,
        cutoff_hz: signals.cutoff_hz,
        edge_dropped: signals.edge_dropped,
        series: kept_series(
            &signals,
            joint,
            predict(&signals, &model, &before_fit),
            predict(after_signals, &result.model, &result.fitted),
        ),
    })
}

/// One joint of a several-joint run to diagnose: its fit record (whose target is that
/// joint's torque) and, optionally, its validation record.
#[derive(Debug, Clone, Copy)]
pub struct JointRun<'a> {
    /// Which of the records' position channels is the target's joint.
    pub joint: usize,
    /// The record fitted (its held-out end too, without `validate`).
    pub fit: &'a Record,
    /// The held-out record, when there is one.
    pub validate: Option<&'a Record>,
}

/// Diagnoses several joints of one run (a 7-joint record has 7 torques to explain), each as
/// [`diagnose`] would with `spec.joint` set to its joint, in parallel on the machine's
/// cores; the results in the order of `runs`. Runs whose records hold the same motion share
/// one pass of the chain's Newton-Euler over it, which gives every joint's torque.
pub fn diagnose_joints(
    spec: &DiagnosisSpec,
    runs: &[JointRun<'_>],
) -> Vec<Result<Diagnosis, DiagnosisError>> {
    let mut passes: Vec<Arc<ChainPass>> = Vec::with_capacity(runs.len());
    for (i, run) in runs.iter().enumerate() {
        let pass = (0..i)
            .find(|&k| same_motion(&runs[k], run))
            .map_or_else(Arc::default, |k| passes[k].clone());
        passes.push(pass);
    }
    let indexed: Vec<(&JointRun<'_>, &Arc<ChainPass>)> = runs.iter().zip(&passes).collect();
    search::in_parallel(&indexed, |(run, pass)| {
        let spec = DiagnosisSpec {
            joint: run.joint,
            ..spec.clone()
        };
        diagnose_sharing(&spec, run.fit, run.validate, Arc::clone(pass))
    })
}

/// Whether two runs' records hold the same motion (times, positions and any recorded
/// velocities and accelerations): their prepared signals then differ only in the target.
fn same_motion(a: &JointRun<'_>, b: &JointRun<'_>) -> bool {
    let same =
        |a: &Record, b: &Record| a.t_s == b.t_s && a.q == b.q && a.dq == b.dq && a.ddq == b.ddq;
    same(a.fit, b.fit)
        && match (a.validate, b.validate) {
            (None, None) => true,
            (Some(x), Some(y)) => same(x, y),
            _ => false,
        }
}

/// The declared model, the effects kept, and those dropped with the reason.
type DeclaredModel = (Model, Vec<Effect>, Vec<(Effect, String)>);

/// The declared model: each declared effect at its best setting, held when the spec gives
/// its value; those the data cannot identify dropped with the reason.
fn declared_model(
    signals: &Signals,
    library: &Library,
    spec: &DiagnosisSpec,
) -> Result<DeclaredModel, DiagnosisError> {
    let mut model = Model::default();
    let mut kept = Vec::new();
    let mut dropped = Vec::new();
    let mut delay = false;
    for &effect in &spec.declared {
        if effect == Effect::TimeDelay {
            delay = true;
            continue;
        }
        if let Some(why) = search::data_cannot_show(effect, library) {
            dropped.push((effect, why));
            continue;
        }
        let held = spec
            .fixed
            .iter()
            .find(|(e, _)| *e == effect)
            .map(|(_, c)| c.clone())
            .or_else(|| (effect == Effect::RigidBody).then(|| vec![1.0]));
        let best = match search::with_best_term(signals, library, effect, &model, held.as_deref()) {
            Ok(best) => best,
            Err(why) if held.is_some() => {
                return Err(DiagnosisError::Spec(format!("fixed {effect}: {why}")));
            }
            Err(why) => {
                dropped.push((effect, why));
                continue;
            }
        };
        let Some((m, f)) = best else {
            dropped.push((effect, "too few samples".into()));
            continue;
        };
        let worst = search::worst_tolerance(&f, &search::last_term_coefficients(&m));
        if worst < search::MIN_TOLERANCE {
            dropped.push((
                effect,
                format!(
                    "its column is empty or a combination of the others in these data \
                     (1 - R^2 = {worst:.1e})"
                ),
            ));
            continue;
        }
        model = m;
        kept.push(effect);
    }
    if delay {
        let max_delay = (spec.search.max_delay_s * signals.rate_hz).round() as usize;
        match search::best_delay(signals, &model, max_delay) {
            Some((m, _)) => {
                model = m;
                kept.push(Effect::TimeDelay);
            }
            None => dropped.push((Effect::TimeDelay, "no delay up to max_delay_s fits".into())),
        }
    }
    Ok((model, kept, dropped))
}

fn model_parameters(model: &Model, fitted: &Fitted, rate_hz: f64) -> Parameters {
    let gravity = gravity_coefficient(model, fitted);
    let mut out: Parameters = model
        .terms
        .iter()
        .enumerate()
        .map(|(i, t): (usize, &Term)| {
            let c = term_coefficients(model, fitted, i);
            (
                t.effect,
                parameters(t.effect, &c, &t.settings, gravity, rate_hz, model.delay),
            )
        })
        .collect();
    if model.delay > 0 {
        out.push((
            Effect::TimeDelay,
            parameters(Effect::TimeDelay, &[], &[], None, rate_hz, model.delay),
        ));
    }
    out
}

/// The held-out rows of `fitted` with a residual series: what [`HeldOut`] borrows.
struct HeldOutRows {
    residual: Vec<f64>,
    t_s: Vec<f64>,
    q: Vec<f64>,
    dq: Vec<f64>,
    ddq: Vec<f64>,
    moving_speed: f64,
    cutoff_hz: Option<f64>,
}

impl HeldOutRows {
    fn view(&self) -> HeldOut<'_> {
        HeldOut {
            residual: &self.residual,
            t_s: &self.t_s,
            q: &self.q,
            dq: &self.dq,
            ddq: &self.ddq,
            moving_speed: self.moving_speed,
            cutoff_hz: self.cutoff_hz,
        }
    }
}

fn held_out(
    signals: &Signals,
    joint: usize,
    fitted: &Fitted,
    residual: &[f64],
    moving_speed: f64,
) -> HeldOutRows {
    let pick = |x: &[f64]| -> Vec<f64> { fitted.holdout_rows.iter().map(|&r| x[r]).collect() };
    HeldOutRows {
        residual: residual.to_vec(),
        t_s: pick(&signals.t_s),
        q: pick(&signals.q[joint]),
        dq: pick(&signals.dq[joint]),
        ddq: pick(&signals.ddq[joint]),
        moving_speed,
        cutoff_hz: signals.cutoff_hz,
    }
}

/// The kept rows' signals and predictions.
fn kept_series(signals: &Signals, joint: usize, before: Vec<f64>, after: Vec<f64>) -> Series {
    let rows: Vec<usize> = (0..signals.len()).filter(|&r| signals.is_kept(r)).collect();
    let pick = |x: &[f64]| -> Vec<f64> { rows.iter().map(|&r| x[r]).collect() };
    Series {
        t_s: pick(&signals.t_s),
        q: pick(&signals.q[joint]),
        dq: pick(&signals.dq[joint]),
        measured: pick(&signals.target),
        before: pick(&before),
        after: pick(&after),
        holdout_from: rows.partition_point(|&r| r < signals.holdout_from),
    }
}

fn errors(signals: &Signals, fitted: &Fitted) -> Errors {
    let e = &fitted.holdout_residual;
    let y: Vec<f64> = fitted
        .holdout_rows
        .iter()
        .map(|&r| signals.target[r])
        .collect();
    let rmse = rms(e);
    let scale = rms(&y);
    Errors {
        rmse,
        mae: mean_abs(e),
        nrmse: if scale > 0.0 { rmse / scale } else { f64::NAN },
    }
}

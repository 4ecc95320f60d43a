//! Forward selection of the effects a model lacks.
//!
//! Each round tries every effect not yet in the model: each of its settings is fitted on
//! the fit part and the one with the smallest fit error kept (the held-out part is never
//! used to choose), then its held-out gain is measured. An effect qualifies when
//!
//! 1. it is identifiable: its columns are not empty and not nearly a combination of the
//!    model's (`1 - R^2 >= 1e-3`), and it has motion to show in when it needs motion;
//! 2. its held-out RMSE falls by at least `min_holdout_gain` (default 5 %);
//! 3. its coefficients are significant with autocorrelation-robust (Newey-West) standard
//!    errors: the Wald statistic beats the chi-square quantile at `significance` divided by
//!    the number of settings tried in the round (Bonferroni), so a grid of 40 ripple
//!    wavenumbers pays for its 40 chances;
//! 4. its coefficients are physical (positive friction, inertia and mass; a misalignment
//!    under 60 degrees; a delay of the target behind the model). A loop's error against its
//!    setpoint has no physical signs: with [`SearchSettings::held_is_setpoint`] only the
//!    delay's direction is checked.
//!
//! The qualifying effect with the largest gain is accepted, unless one earlier in
//! [`Effect::ALL`] explains the held-out data as well (a Diebold-Mariano test cannot tell
//! their held-out errors apart): then the simpler is taken. This is orthogonal forward selection in the spirit of the error reduction
//! ratio (Billings, Chen and Korenberg, Int. J. Control 49(6), 1989), with the held-out
//! error as the criterion and a significance test that holds for autocorrelated residuals.
//! Rounds go on until nothing qualifies.

use std::collections::BTreeMap;

use crate::residual::{chi_square_survival, newey_west_variance};
use crate::zero_phase::derivative;

use super::effect::Effect;
use super::fit::{Fitted, Model, Term, fit, hac_bandwidth, predict};
use super::library::{Library, parameters, unphysical};
use super::signals::Signals;
use super::{Considered, Found, Outcome, SearchSettings};

/// The smallest `1 - R^2` of a declared column on the others that is still identifiable:
/// below it the column is a combination of them to working precision.
pub const MIN_TOLERANCE: f64 = 1e-6;
/// The smallest `1 - R^2` of a candidate's column on the model's: below it (a variance
/// inflation above 1000) its coefficient only trades off against the model's, as gravity
/// `cos q` does against an offset over a small range of `q`.
pub const MIN_CANDIDATE_TOLERANCE: f64 = 1e-3;
/// A joint that moves in less than this share of the fit samples shows no motion effect.
pub const MIN_MOVING_FRACTION: f64 = 0.05;
/// A backlash (an offset kept at rest) is told from Coulomb friction (none at rest) only by
/// the samples at rest: at least this share of the fit part.
pub const MIN_RESTING_FRACTION: f64 = 0.05;
/// Two candidates explain the held-out data equally well unless the Diebold-Mariano test
/// of their squared errors rejects equality at this two-sided normal quantile (5 %).
pub const EQUAL_ACCURACY_Z: f64 = 1.96;
/// A torque kept at rest (a backlash beside Coulomb friction) must take the error at rest
/// below this share of the model's without it: one torque kept at every stop explains the
/// stops, static friction's changing torque does not.
pub const MIN_REST_ERROR_KEPT: f64 = 0.5;

/// One candidate's evaluation in a round.
struct Evaluation {
    effect: Effect,
    model: Model,
    fitted: Fitted,
    gain: f64,
    /// The coefficients the test is about (none for a delay or a play: their test is of
    /// the fit as a whole).
    tested: Vec<usize>,
    /// The signals corrected for a play before the position sensor, when that is the
    /// effect.
    corrected: Option<Signals>,
}

pub(crate) struct SearchResult {
    pub model: Model,
    pub fitted: Fitted,
    pub found: Vec<Found>,
    pub considered: Vec<Considered>,
    /// The signals corrected for a play before the sensor, when one was found.
    pub corrected: Option<Signals>,
}

/// `model` with `effect` added at its best setting by fit error: the setting's grid, then a
/// golden-section search on the setting's logarithm between the best point's neighbours.
/// `held` holds the new term's coefficients instead of fitting them. `Err` when the effect
/// cannot be built; `None` when no fit is possible.
pub(crate) fn with_best_term(
    signals: &Signals,
    library: &Library,
    effect: Effect,
    model: &Model,
    held: Option<&[f64]>,
) -> Result<Option<(Model, Fitted)>, String> {
    let try_term = |term: Term| -> Result<Option<(Model, Fitted)>, String> {
        let mut term = term;
        if let Some(c) = held {
            if c.len() != term.columns.len() {
                return Err(format!(
                    "{} values given for its {} coefficients",
                    c.len(),
                    term.columns.len()
                ));
            }
            term.fixed = Some(c.to_vec());
        }
        let mut m = model.clone();
        m.terms.push(term);
        Ok(fit(signals, &m).map(|f| (m, f)))
    };
    let Some(setting) = library.setting(effect) else {
        return try_term(library.term_at(effect, model, f64::NAN)?);
    };
    if setting.grid.is_empty() {
        return Err("the positions span too little for two periods of any ripple".into());
    }
    if held.is_some() {
        return best_on_grid(&setting.grid, 10, |v| {
            try_term(library.term_at(effect, model, v)?)
        });
    }
    // Each setting tried keeps only the rows fitted and scored; the best is built again on
    // every row (the same values on those rows: the same fit). The grid's are built at
    // once, two columns to a pass of the filter.
    library.remember_scored(effect, model, &setting.grid)?;
    let best = best_on_grid(&setting.grid, 10, |v| {
        try_term(library.scored_term_at(effect, model, v)?)
    })?;
    let Some((mut m, f)) = best else {
        return Ok(None);
    };
    let last = m.terms.len() - 1;
    let value = m.terms[last].settings[0].1;
    m.terms[last] = library.term_at(effect, model, value)?;
    Ok(Some((m, f)))
}

/// The best of `evaluate` over `grid` (positive settings) by fit error: the grid, then a
/// golden-section search on the setting's logarithm between the best point's neighbours
/// (each step keeps one interior point and evaluates one new one).
fn best_on_grid(
    grid: &[f64],
    golden_steps: usize,
    evaluate: impl Fn(f64) -> Result<Option<(Model, Fitted)>, String>,
) -> Result<Option<(Model, Fitted)>, String> {
    let sse = |c: &Option<(Model, Fitted)>| c.as_ref().map_or(f64::INFINITY, |c| c.1.fit_sse());
    let mut evaluated = Vec::with_capacity(grid.len());
    for &v in grid {
        evaluated.push(evaluate(v)?);
    }
    let Some(best) =
        (0..evaluated.len()).min_by(|&a, &b| sse(&evaluated[a]).total_cmp(&sse(&evaluated[b])))
    else {
        return Ok(None);
    };
    let (mut lo, mut hi) = (
        grid[best.saturating_sub(1)].ln(),
        grid[(best + 1).min(grid.len() - 1)].ln(),
    );
    let mut winner = evaluated.swap_remove(best);
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    let mut a = hi - golden * (hi - lo);
    let mut b = lo + golden * (hi - lo);
    let mut ca = evaluate(a.exp())?;
    let mut cb = evaluate(b.exp())?;
    for _ in 0..golden_steps {
        if sse(&ca) < sse(&cb) {
            hi = b;
            b = a;
            a = hi - golden * (hi - lo);
            let new = evaluate(a.exp())?;
            cb = std::mem::replace(&mut ca, new);
        } else {
            lo = a;
            a = b;
            b = lo + golden * (hi - lo);
            let new = evaluate(b.exp())?;
            ca = std::mem::replace(&mut cb, new);
        }
    }
    for c in [ca, cb] {
        if sse(&c) < sse(&winner) {
            winner = c;
        }
    }
    Ok(winner)
}

/// `model` on the library's signals corrected for a play of `play` before the target
/// joint's position sensor: every term rebuilt on the corrected position, velocity and
/// acceleration (the held ones keep their values), and a backlash term that records the
/// play.
pub(crate) fn with_play(
    library: &Library,
    model: &Model,
    play: f64,
) -> Result<(Signals, Model), String> {
    let corrected_library = library.with_play(play);
    let corrected = corrected_library.signals().clone();
    let effects: Vec<Effect> = model.terms.iter().map(|t| t.effect).collect();
    corrected_library.remember_filtered(&effects, model);
    let mut rebuilt = Model {
        terms: Vec::with_capacity(model.terms.len() + 1),
        delay: model.delay,
    };
    for t in &model.terms {
        let value = t.settings.first().map_or(f64::NAN, |s| s.1);
        let mut term = corrected_library.term_at(t.effect, &rebuilt, value)?;
        term.fixed = t.fixed.clone();
        rebuilt.terms.push(term);
    }
    rebuilt.terms.push(Term {
        effect: Effect::Backlash,
        columns: std::sync::Arc::new(Vec::new()),
        settings: vec![("play", play)],
        fixed: None,
        scored_only: None,
    });
    Ok((corrected, rebuilt))
}

/// The best play before the target joint's position sensor, by fit error, and the signals
/// it corrects.
fn best_play(library: &Library, model: &Model) -> Result<Option<(Model, Fitted, Signals)>, String> {
    // Only the best play's corrected signals are kept: each is a copy of the record.
    let kept = std::sync::Mutex::new(None::<(f64, f64, Signals)>);
    // Each play rebuilds the whole model on corrected signals: 6 golden steps (the
    // interval shrinks to 5 % of a factor-2 grid step) instead of 10.
    let best = best_on_grid(&library.play_grid(), 6, |play| {
        let (s, m) = with_play(library, model, play)?;
        let f = fit(&s, &m);
        if let Some(f) = &f {
            let mut kept = kept.lock().expect("unpoisoned");
            if kept.as_ref().is_none_or(|k| f.fit_sse() < k.0) {
                *kept = Some((f.fit_sse(), play, s));
            }
        }
        Ok(f.map(|f| (m, f)))
    })?;
    let Some((m, f)) = best else { return Ok(None) };
    let play = m
        .terms
        .last()
        .and_then(|t| t.settings.first())
        .map_or(0.0, |s| s.1);
    let signals = match kept.into_inner().expect("unpoisoned") {
        Some((_, p, s)) if p == play => s,
        _ => with_play(library, model, play)?.0,
    };
    Ok(Some((m, f, signals)))
}

/// Why these data cannot show `effect`, if they cannot: the motion effects need the joint
/// to move, a backlash needs it to rest (it differs from Coulomb friction only at rest).
pub(crate) fn data_cannot_show(effect: Effect, library: &Library) -> Option<String> {
    let moving = library.moving_fraction();
    if effect.needs_motion() && moving < MIN_MOVING_FRACTION {
        return Some(format!(
            "the joint moves faster than {:.3e}/s in only {:.1} % of the fit samples",
            library.moving_speed,
            100.0 * moving
        ));
    }
    if effect == Effect::Backlash && 1.0 - moving < MIN_RESTING_FRACTION {
        return Some(format!(
            "the joint rests (slower than {:.3e}/s) in only {:.1} % of the fit samples: a \
             backlash differs from Coulomb friction only at rest",
            library.moving_speed,
            100.0 * (1.0 - moving)
        ));
    }
    None
}

/// The smallest `1 - R^2` of the free coefficients `tested` on the others (1 for none).
pub(crate) fn worst_tolerance(fitted: &Fitted, tested: &[usize]) -> f64 {
    tested
        .iter()
        .map(|&k| fitted.tolerance[k])
        .fold(1.0_f64, f64::min)
}

/// The free coefficients of the last term of `model`.
pub(crate) fn last_term_coefficients(model: &Model) -> Vec<usize> {
    let offsets = model.coefficient_offsets();
    let last = model.terms.len() - 1;
    offsets[last].map_or(Vec::new(), |o| {
        (o..o + model.terms[last].columns.len()).collect()
    })
}

/// The best delay of the target behind `model`, by fit error: a coarse geometric grid up
/// to `max_delay`, then single steps from the best until neither neighbour is better.
pub(crate) fn best_delay(
    signals: &Signals,
    model: &Model,
    max_delay: usize,
) -> Option<(Model, Fitted)> {
    let at = |d: usize| {
        let mut m = model.clone();
        m.delay = d;
        fit(signals, &m).map(|f| (m, f))
    };
    let mut grid = vec![1usize];
    while let Some(&last) = grid.last() {
        let next = ((last as f64) * 1.4).ceil() as usize;
        if next > max_delay {
            break;
        }
        grid.push(next.max(last + 1));
    }
    let mut best = grid
        .into_iter()
        .filter(|d| *d <= max_delay)
        .filter_map(at)
        .min_by(|a, b| a.1.fit_sse().total_cmp(&b.1.fit_sse()))?;
    loop {
        let d = best.0.delay;
        let neighbours = [d.saturating_sub(1), d + 1];
        let better = neighbours
            .into_iter()
            .filter(|n| *n >= 1 && *n <= max_delay && *n != d)
            .filter_map(at)
            .filter(|c| c.1.fit_sse() < best.1.fit_sse())
            .min_by(|a, b| a.1.fit_sse().total_cmp(&b.1.fit_sse()));
        match better {
            Some(b) => best = b,
            None => return Some(best),
        }
    }
}

/// The linearised test of a delay: `y(t - d) = y(t) - d y'(t)`, so the coefficient of the
/// model's own rate `y'` in the undelayed model is `-d dt`. Returns its robust `t` and
/// whether the sign says the target lags.
fn delay_t(signals: &Signals, model: &Model, current: &Fitted) -> (f64, bool) {
    let prediction: Vec<f64> = predict(signals, model, current)
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    let rate = derivative(&prediction, &signals.t_s);
    let mut m = model.clone();
    m.delay = 0;
    m.terms.push(Term {
        effect: Effect::TimeDelay,
        columns: std::sync::Arc::new(vec![rate]),
        settings: Vec::new(),
        fixed: None,
        scored_only: None,
    });
    match fit(signals, &m) {
        Some(f) => {
            let k = f.coefficients.len() - 1;
            (f.robust_t(&[k]), f.coefficients[k] < 0.0)
        }
        None => (0.0, false),
    }
}

/// Whether `a` predicts the held-out data significantly better than `b`: the Diebold and
/// Mariano test (J. Business & Economic Statistics 13(3), 1995) of equal mean squared
/// error, `mean(d) / sqrt(LRV(d) / n)` with `d = e_b^2 - e_a^2` and a Newey-West long-run
/// variance, since held-out errors of an oversampled record correlate. Two models scored on
/// different rows (a delay drops some) are compared on the rows both have.
fn better_predictor(a: &Fitted, b: &Fitted) -> bool {
    let mut d = Vec::with_capacity(a.holdout_rows.len());
    let (mut i, mut j) = (0, 0);
    while i < a.holdout_rows.len() && j < b.holdout_rows.len() {
        match a.holdout_rows[i].cmp(&b.holdout_rows[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                d.push(b.holdout_residual[j].powi(2) - a.holdout_residual[i].powi(2));
                i += 1;
                j += 1;
            }
        }
    }
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n.max(1.0);
    if d.len() < 10 {
        // Too few held-out rows for the test (a table of postures): the point estimate.
        return mean > 0.0;
    }
    let variance = newey_west_variance(&d, hac_bandwidth(&d));
    variance > 0.0 && mean / (variance / n).sqrt() > EQUAL_ACCURACY_Z
}

/// The test of a change to the model that adds no column (a play before the sensor): the
/// likelihood ratio `n_eff ln(SSE_before / SSE_after)`, chi-square with one degree of
/// freedom, its root signed as a `t`. `n_eff` is the fit rows over the Newey-West bandwidth
/// of the new residual: correlated rows count once per bandwidth.
fn likelihood_ratio_t(before: &Fitted, after: &Fitted) -> f64 {
    let (s0, s1) = (before.fit_sse(), after.fit_sse());
    if !(s1 > 0.0 && s0 > s1) {
        return 0.0;
    }
    let n_eff = after.fit_residual.len() as f64 / hac_bandwidth(&after.fit_residual).max(1) as f64;
    (n_eff * (s0 / s1).ln()).sqrt()
}

/// `x` with `P(chi2_k >= x) = p`, by bisection.
pub(crate) fn chi_square_quantile(p: f64, k: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while chi_square_survival(hi, k as f64) > p {
        hi *= 2.0;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if chi_square_survival(mid, k as f64) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// +1 when the target drives the joint, -1 when it is a load's torque on it: the sign of
/// the model's inertia, else of its gravity (q from the horizontal, raised by +torque),
/// else of the rig's chain (held at +1); +1 without any of them.
pub(crate) fn orientation(model: &Model, fitted: &Fitted) -> f64 {
    for effect in [Effect::Inertia, Effect::Gravity, Effect::RigidBody] {
        if let Some(i) = model.terms.iter().position(|t| t.effect == effect) {
            let c = term_coefficients(model, fitted, i);
            if let Some(v) = c.first()
                && *v != 0.0
            {
                return v.signum();
            }
        }
    }
    1.0
}

/// The model's gravity coefficient (held or fitted), for the misalignment angle.
pub(crate) fn gravity_coefficient(model: &Model, fitted: &Fitted) -> Option<f64> {
    let offsets = model.coefficient_offsets();
    model
        .terms
        .iter()
        .zip(offsets)
        .find(|(t, _)| t.effect == Effect::Gravity)
        .map(|(t, o)| match (&t.fixed, o) {
            (Some(c), _) => c[0],
            (None, Some(o)) => fitted.coefficients[o],
            (None, None) => 0.0,
        })
}

/// The coefficients of term `index` of `model` (held or fitted).
pub(crate) fn term_coefficients(model: &Model, fitted: &Fitted, index: usize) -> Vec<f64> {
    let term = &model.terms[index];
    match (&term.fixed, model.coefficient_offsets()[index]) {
        (Some(c), _) => c.clone(),
        (None, Some(o)) => fitted.coefficients[o..o + term.columns.len()].to_vec(),
        (None, None) => Vec::new(),
    }
}

/// The coefficients and settings of the term a candidate added (none for a delay).
fn added_term(e: &Evaluation) -> (Vec<f64>, Vec<(&'static str, f64)>) {
    if e.effect == Effect::TimeDelay {
        return (Vec::new(), Vec::new());
    }
    let last = e.model.terms.len() - 1;
    (
        term_coefficients(&e.model, &e.fitted, last),
        e.model.terms[last].settings.clone(),
    )
}

/// The candidate's robust `t` and, when it does not qualify, why.
fn judge(
    library: &Library,
    model: &Model,
    fitted: &Fitted,
    e: &Evaluation,
    tried: usize,
    settings: &SearchSettings,
) -> (f64, Option<String>) {
    let (t, lags) = if e.effect == Effect::TimeDelay {
        delay_t(library.signals(), model, fitted)
    } else if e.corrected.is_some() {
        (likelihood_ratio_t(fitted, &e.fitted), true)
    } else {
        (e.fitted.robust_t(&e.tested), true)
    };
    let threshold = chi_square_quantile(
        settings.significance / tried.max(1) as f64,
        e.tested.len().max(1),
    );
    let reason = if e.gain < settings.min_holdout_gain {
        Some(format!(
            "held-out RMSE falls by {:.2} %, under the {:.1} % required",
            100.0 * e.gain,
            100.0 * settings.min_holdout_gain
        ))
    } else if t * t < threshold {
        Some(format!(
            "not significant: |t| = {:.2}, under {:.2}",
            t.abs(),
            threshold.sqrt()
        ))
    } else if !lags {
        Some("the target would lead the model, not lag it".into())
    } else if e.effect == Effect::TimeDelay || settings.held_is_setpoint {
        None
    } else {
        let (coefficients, _) = added_term(e);
        unphysical(
            e.effect,
            &coefficients,
            gravity_coefficient(&e.model, &e.fitted),
            orientation(model, fitted),
        )
        .or_else(|| held_by_static_friction(library, model, fitted, e))
    };
    (t, reason)
}

/// Why a backlash's torque kept at rest is no evidence of one, when it is not. A joint
/// with Coulomb friction that comes to rest is held by static friction, with a torque that
/// differs from one stop to the next (whatever the rest of the load asks, up to the
/// friction's level), most often against the last motion; a backlash keeps the same torque
/// at every stop. One torque kept explains the stops' error; static friction's is left.
fn held_by_static_friction(
    library: &Library,
    model: &Model,
    fitted: &Fitted,
    e: &Evaluation,
) -> Option<String> {
    if e.effect != Effect::Backlash || e.tested.is_empty() || !e.model.has(Effect::CoulombFriction)
    {
        return None;
    }
    let at_rest = |model: &Model, fitted: &Fitted| {
        library.rms_error_at_rest(&predict(library.signals(), model, fitted))
    };
    let (without, with) = (at_rest(model, fitted), at_rest(&e.model, &e.fitted));
    (with > MIN_REST_ERROR_KEPT * without).then(|| {
        format!(
            "it leaves {:.0} % of the error at rest ({with:.4} of {without:.4}): a resting \
             joint held by static friction, with another torque at each stop, not one \
             torque kept",
            100.0 * with / without
        )
    })
}

/// What every candidate of a round is evaluated against.
struct Round<'a, 'c> {
    signals: &'a Signals,
    library: &'a Library<'c>,
    model: &'a Model,
    max_delay: usize,
    current_rmse: f64,
}

impl Round<'_, '_> {
    /// `effect` added to the round's model at its best setting, with the number of settings
    /// tried; `Err` with the reason when it is not identifiable in these data.
    fn evaluate(&self, effect: Effect) -> (usize, Result<Evaluation, String>) {
        let library = self.library;
        if let Some(why) = data_cannot_show(effect, library) {
            return (0, Err(why));
        }
        let mut corrected = None;
        let (tried, candidate) = if effect == Effect::TimeDelay {
            (
                self.max_delay.min(40),
                best_delay(self.signals, self.model, self.max_delay)
                    .map(|(m, f)| (m, f, Vec::new())),
            )
        } else {
            let tried = library.setting(effect).map_or(1, |s| s.grid.len());
            let mut candidate =
                match with_best_term(self.signals, library, effect, self.model, None) {
                    Ok(c) => c.map(|(m, f)| {
                        let tested = last_term_coefficients(&m);
                        (m, f, tested)
                    }),
                    Err(why) => return (tried, Err(why)),
                };
            // A backlash may also sit before the position sensor: the better fit wins.
            if effect == Effect::Backlash
                && let Ok(Some((m, f, s))) = best_play(library, self.model)
                && candidate
                    .as_ref()
                    .is_none_or(|c| f.fit_sse() < c.1.fit_sse())
            {
                candidate = Some((m, f, Vec::new()));
                corrected = Some(s);
            }
            (tried + library.play_grid().len(), candidate)
        };
        let Some((model, fitted, tested)) = candidate else {
            return (tried, Err("too few samples".into()));
        };
        let worst = worst_tolerance(&fitted, &tested);
        if worst < MIN_CANDIDATE_TOLERANCE {
            return (
                tried,
                Err(format!(
                    "its column is empty or a combination of the model's in these data \
                     (1 - R^2 = {worst:.1e})"
                )),
            );
        }
        let gain = 1.0 - fitted.holdout_rmse() / self.current_rmse;
        (
            tried,
            Ok(Evaluation {
                effect,
                model,
                fitted,
                gain,
                tested,
                corrected,
            }),
        )
    }
}

/// `f` of every item, on as many threads as the machine has cores (offline: a round's
/// candidates are independent), in the items' order. Each thread takes the next item not
/// yet taken, from the last: the costly ones (the gridded effects sit at the end of
/// [`Effect::ALL`]) start first, and the cheap ones fill in around them.
pub(crate) fn in_parallel<T: Sync, R: Send>(items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, items.len().max(1));
    let taken = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<(usize, R)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let (f, taken) = (&f, &taken);
                scope.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let k = taken.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= items.len() {
                            return out;
                        }
                        let i = items.len() - 1 - k;
                        out.push((i, f(&items[i])));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a parallel evaluation panicked"))
            .collect()
    });
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

/// Runs the forward selection from the declared `model`, fitted as `fitted`.
pub(crate) fn search<'c>(
    signals: &Signals,
    library: &Library<'c>,
    declared: &[Effect],
    mut model: Model,
    mut fitted: Fitted,
    settings: &SearchSettings,
) -> SearchResult {
    let mut found = Vec::new();
    let mut considered: BTreeMap<Effect, Considered> = BTreeMap::new();
    let max_delay = (settings.max_delay_s * signals.rate_hz).round() as usize;
    let original = (signals, library);
    // Once a play before the sensor is accepted, the rounds go on with the signals it
    // corrects.
    // Its library is kept from one round to the next, with the columns it builds.
    let mut corrected: Option<Signals> = None;
    let mut corrected_library: Option<Library<'c>> = None;
    loop {
        let signals = corrected.as_ref().unwrap_or(original.0);
        let library = corrected_library.as_ref().unwrap_or(original.1);
        let current_rmse = fitted.holdout_rmse();
        let candidates: Vec<Effect> = Effect::ALL
            .into_iter()
            .filter(|e| !declared.contains(e) && !model.has(*e))
            .filter(|e| *e != Effect::TimeDelay || (model.delay == 0 && max_delay > 0))
            .collect();
        let round = Round {
            signals,
            library,
            model: &model,
            max_delay,
            current_rmse,
        };
        let outcomes = in_parallel(&candidates, |effect| round.evaluate(*effect));
        let mut evaluations = Vec::new();
        let mut tried = 0usize;
        for (effect, (settings_tried, outcome)) in candidates.iter().zip(outcomes) {
            tried += settings_tried;
            match outcome {
                Ok(e) => evaluations.push(e),
                Err(why) => {
                    considered.insert(
                        *effect,
                        Considered {
                            effect: *effect,
                            outcome: Outcome::NotIdentifiable(why),
                            holdout_gain: 0.0,
                            t_stat: 0.0,
                        },
                    );
                }
            }
        }
        evaluations.sort_by(|a, b| b.gain.total_cmp(&a.gain));
        let mut qualified: Vec<(Evaluation, f64)> = Vec::new();
        for e in evaluations {
            let (t, reason) = judge(library, &model, &fitted, &e, tried, settings);
            considered.insert(
                e.effect,
                Considered {
                    effect: e.effect,
                    // One that qualifies and is not chosen is this, unless a later round
                    // says otherwise.
                    outcome: Outcome::Rejected(
                        reason.clone().unwrap_or_else(|| {
                            "another effect explained the same part first".into()
                        }),
                    ),
                    holdout_gain: e.gain,
                    t_stat: t,
                },
            );
            if reason.is_none() {
                qualified.push((e, t));
            }
        }
        let Some(best) = qualified.first() else { break };
        // The simplest of those the held-out data cannot tell from the best.
        let chosen = (0..qualified.len())
            .filter(|&i| i == 0 || !better_predictor(&best.0.fitted, &qualified[i].0.fitted))
            .min_by_key(|&i| qualified[i].0.effect.preference())
            .unwrap_or(0);
        let (e, t) = qualified.swap_remove(chosen);
        let (coefficients, term_settings) = added_term(&e);
        let params = parameters(
            e.effect,
            &coefficients,
            &term_settings,
            gravity_coefficient(&e.model, &e.fitted),
            signals.rate_hz,
            e.model.delay,
        );
        if let Some(c) = considered.get_mut(&e.effect) {
            c.outcome = Outcome::Accepted;
        }
        found.push(Found {
            effect: e.effect,
            params,
            t_stat: t,
            holdout_gain: e.gain,
        });
        model = e.model;
        fitted = e.fitted;
        if let Some(s) = e.corrected {
            let (joint, chain) = original.1.joint_and_chain();
            corrected_library = Some(Library::new(&s, joint, chain, Default::default()));
            corrected = Some(s);
        }
        if found.len() >= Effect::ALL.len() {
            break;
        }
    }
    SearchResult {
        model,
        fitted,
        found,
        considered: considered.into_values().collect(),
        corrected,
    }
}

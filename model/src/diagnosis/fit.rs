//! Least squares of a model linear in its free coefficients, on the fit rows, with what the
//! search needs: held-out residuals, how far each column is from the span of the others,
//! and autocorrelation-robust standard errors.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};

use super::effect::Effect;
use super::signals::Signals;

/// One effect in a model: its columns over every row and, when the spec gives its value,
/// the coefficient it is held at.
#[derive(Debug, Clone)]
pub(crate) struct Term {
    pub effect: Effect,
    /// Shared: a model is cloned for every candidate tried, its columns are not.
    pub columns: Arc<Vec<Vec<f64>>>,
    /// Settings the columns were built with (a smoothing velocity, a ripple's `k`...).
    pub settings: Vec<(&'static str, f64)>,
    /// Held at these coefficients instead of fitted.
    pub fixed: Option<Vec<f64>>,
    /// `Some(d)`: the columns hold only the rows a model delayed by `d` samples fits and
    /// scores ([`scored_rows`], fit rows then held-out rows), as a candidate's do while its
    /// setting is searched; `None`: every row.
    pub scored_only: Option<usize>,
}

/// A model: its terms and the delay of the target behind them, samples.
#[derive(Debug, Clone, Default)]
pub(crate) struct Model {
    pub terms: Vec<Term>,
    pub delay: usize,
}

impl Model {
    pub fn has(&self, effect: Effect) -> bool {
        self.terms.iter().any(|t| t.effect == effect)
    }

    /// The sum of the held terms over every row (not delayed).
    pub fn fixed_prediction(&self, rows: usize) -> Vec<f64> {
        (0..rows).map(|r| self.fixed_at(r)).collect()
    }

    /// The sum of the held terms at `row` (not delayed).
    fn fixed_at(&self, row: usize) -> f64 {
        let mut out = 0.0;
        for t in &self.terms {
            if let Some(c) = &t.fixed {
                for (column, coef) in t.columns.iter().zip(c) {
                    out += coef * column[row];
                }
            }
        }
        out
    }

    fn free_columns(&self) -> impl Iterator<Item = &Vec<f64>> {
        self.terms
            .iter()
            .filter(|t| t.fixed.is_none())
            .flat_map(|t| t.columns.iter())
    }

    /// The free columns, each with whether it holds only the scored rows.
    fn free_columns_scored(&self) -> impl Iterator<Item = (&Vec<f64>, bool)> {
        self.terms
            .iter()
            .filter(|t| t.fixed.is_none())
            .flat_map(|t| t.columns.iter().map(|c| (c, t.scored_only.is_some())))
    }

    /// Index of the first free coefficient of each term (`None` for held terms).
    pub fn coefficient_offsets(&self) -> Vec<Option<usize>> {
        let mut next = 0;
        self.terms
            .iter()
            .map(|t| {
                if t.fixed.is_some() {
                    None
                } else {
                    let at = next;
                    next += t.columns.len();
                    Some(at)
                }
            })
            .collect()
    }
}

/// A model fitted on the fit rows.
#[derive(Debug, Clone)]
pub(crate) struct Fitted {
    /// Free coefficients, in the order of the model's free columns.
    pub coefficients: Vec<f64>,
    /// Per free column, `1 - R^2` of it on the other columns (uncentred): 0 when it is a
    /// combination of them, 1 when orthogonal to them.
    pub tolerance: Vec<f64>,
    /// Rows used, fit part and held-out part.
    pub fit_rows: Vec<usize>,
    pub holdout_rows: Vec<usize>,
    /// `target - prediction` on those rows.
    pub fit_residual: Vec<f64>,
    pub holdout_residual: Vec<f64>,
    /// `(X'X)^-1`, unscaled.
    gram_inverse: DMatrix<f64>,
    /// The fit part's design, row-major by row.
    design: DMatrix<f64>,
}

/// The rows a model delayed by `delay` samples is fitted on and scored on.
pub(crate) fn scored_rows(signals: &Signals, delay: usize) -> (Vec<usize>, Vec<usize>) {
    (rows(signals, delay, false), rows(signals, delay, true))
}

/// Every `stride`-th kept row of the fit or held-out part whose delayed input lies in its
/// own record.
fn rows(signals: &Signals, delay: usize, holdout: bool) -> Vec<usize> {
    let range = if holdout {
        signals.holdout_from..signals.len()
    } else {
        0..signals.holdout_from
    };
    range
        .step_by(signals.stride)
        .filter(|&r| signals.is_kept(r) && r >= signals.segment_start(r) + delay)
        .collect()
}

/// Fits `model` on the fit rows of `signals`; `None` when no column is free or too few rows
/// remain. Only the rows fitted and scored are computed; [`predict`] gives every row.
pub(crate) fn fit(signals: &Signals, model: &Model) -> Option<Fitted> {
    let d = model.delay;
    debug_assert!(
        model
            .terms
            .iter()
            .all(|t| t.scored_only.is_none_or(|s| s == d))
    );
    debug_assert!(
        model
            .terms
            .iter()
            .all(|t| t.fixed.is_none() || t.scored_only.is_none())
    );
    let columns: Vec<(&Vec<f64>, bool)> = model.free_columns_scored().collect();
    let p = columns.len();
    let (fit_rows, holdout_rows) = scored_rows(signals, d);
    if fit_rows.len() <= p + 2 || holdout_rows.is_empty() {
        return None;
    }
    // Column `j` at the `k`-th scored row, row `r`.
    let at = |j: usize, k: usize, r: usize| {
        let (c, scored_only) = columns[j];
        if scored_only { c[k] } else { c[r - d] }
    };
    let design = DMatrix::from_fn(fit_rows.len(), p, |i, j| at(j, i, fit_rows[i]));
    let y = DVector::from_iterator(
        fit_rows.len(),
        fit_rows
            .iter()
            .map(|&r| signals.target[r] - model.fixed_at(r - d)),
    );
    let (coefficients, tolerance, gram_inverse) = if p == 0 {
        (Vec::new(), Vec::new(), DMatrix::zeros(0, 0))
    } else {
        let gram = design.tr_mul(&design);
        // Scaled to unit diagonal, so the tolerance and the solve do not depend on units.
        let scale: Vec<f64> = (0..p)
            .map(|j| {
                let g = gram[(j, j)];
                if g > 0.0 { 1.0 / g.sqrt() } else { 0.0 }
            })
            .collect();
        let scaled = DMatrix::from_fn(p, p, |i, j| gram[(i, j)] * scale[i] * scale[j]);
        let inverse = pseudo_inverse(&scaled);
        let tolerance: Vec<f64> = (0..p)
            .map(|j| {
                if scale[j] == 0.0 || inverse[(j, j)] <= 0.0 {
                    0.0
                } else {
                    (1.0 / inverse[(j, j)]).clamp(0.0, 1.0)
                }
            })
            .collect();
        let xty = design.tr_mul(&y);
        let scaled_xty = DVector::from_fn(p, |i, _| xty[i] * scale[i]);
        let solution = &inverse * scaled_xty;
        let coefficients: Vec<f64> = (0..p).map(|j| solution[j] * scale[j]).collect();
        let gram_inverse = DMatrix::from_fn(p, p, |i, j| inverse[(i, j)] * scale[i] * scale[j]);
        (coefficients, tolerance, gram_inverse)
    };
    // As `predict_at`, the scored rows `first..` in order.
    let residual = |rows: &[usize], first: usize| -> Vec<f64> {
        rows.iter()
            .enumerate()
            .map(|(i, &r)| {
                let mut v = model.fixed_at(r - d);
                for (j, b) in coefficients.iter().enumerate() {
                    v += b * at(j, first + i, r);
                }
                signals.target[r] - v
            })
            .collect()
    };
    Some(Fitted {
        fit_residual: residual(&fit_rows, 0),
        holdout_residual: residual(&holdout_rows, fit_rows.len()),
        coefficients,
        tolerance,
        fit_rows,
        holdout_rows,
        gram_inverse,
        design,
    })
}

/// The prediction of `model`, fitted as `fitted`, at row `r` (`r >= model.delay`).
fn predict_at(model: &Model, columns: &[&Vec<f64>], coefficients: &[f64], r: usize) -> f64 {
    let d = model.delay;
    let mut v = model.fixed_at(r - d);
    for (c, b) in columns.iter().zip(coefficients) {
        v += b * c[r - d];
    }
    v
}

/// The prediction of `model`, fitted as `fitted`, on every row of `signals` (NaN where the
/// delay leaves no input). Its terms hold every row.
pub(crate) fn predict(signals: &Signals, model: &Model, fitted: &Fitted) -> Vec<f64> {
    debug_assert!(model.terms.iter().all(|t| t.scored_only.is_none()));
    let columns: Vec<&Vec<f64>> = model.free_columns().collect();
    (0..signals.len())
        .map(|r| {
            if r < model.delay {
                f64::NAN
            } else {
                predict_at(model, &columns, &fitted.coefficients, r)
            }
        })
        .collect()
}

/// The inverse of a symmetric positive semi-definite matrix through its eigenvalues, with
/// the directions below `1e-10` of the largest eigenvalue left out (they are not
/// identifiable; their coefficients come out 0).
fn pseudo_inverse(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eigen = m.clone().symmetric_eigen();
    let largest = eigen.eigenvalues.iter().fold(0.0_f64, |a, v| a.max(*v));
    let n = m.nrows();
    let mut inverse = DMatrix::zeros(n, n);
    for (k, &lambda) in eigen.eigenvalues.iter().enumerate() {
        if lambda > 1e-10 * largest {
            let v = eigen.eigenvectors.column(k);
            inverse += (v * v.transpose()) / lambda;
        }
    }
    inverse
}

impl Fitted {
    /// Root mean square of the held-out residual.
    pub fn holdout_rmse(&self) -> f64 {
        rms(&self.holdout_residual)
    }

    /// Sum of squares of the fit residual.
    pub fn fit_sse(&self) -> f64 {
        self.fit_residual.iter().map(|e| e * e).sum()
    }

    /// The Wald statistic of the free coefficients `indices` being all zero, with their
    /// covariance estimated from the fit residual by Newey and West's Bartlett-weighted
    /// long-run covariance (robust to an autocorrelated residual), and its square root,
    /// signed for one coefficient: a `t`.
    ///
    /// `beta_k - beta = sum_t a_k' x_t e_t` with `a_k` the row `k` of `(X'X)^-1`, so the
    /// covariance of the coefficients is that of the sums of the series `z_k = a_k' x_t
    /// e_t`: `n` times their long-run covariance.
    pub fn robust_t(&self, indices: &[usize]) -> f64 {
        let n = self.fit_residual.len();
        let k = indices.len();
        if k == 0 || n < 10 {
            return 0.0;
        }
        let bandwidth = hac_bandwidth(&self.fit_residual);
        let z: Vec<Vec<f64>> = indices
            .iter()
            .map(|&c| {
                let a = self.gram_inverse.row(c);
                (0..n)
                    .map(|t| a.dot(&self.design.row(t)) * self.fit_residual[t])
                    .collect()
            })
            .collect();
        let mut cov = DMatrix::zeros(k, k);
        for i in 0..k {
            for j in 0..=i {
                let c = long_run_cross_covariance(&z[i], &z[j], bandwidth) * n as f64;
                cov[(i, j)] = c;
                cov[(j, i)] = c;
            }
        }
        let beta = DVector::from_iterator(k, indices.iter().map(|&c| self.coefficients[c]));
        if k == 1 {
            let sd = cov[(0, 0)].sqrt();
            return if sd > 0.0 { beta[0] / sd } else { 0.0 };
        }
        match cov.clone().try_inverse() {
            Some(inverse) => (beta.transpose() * inverse * &beta)[0].max(0.0).sqrt(),
            None => 0.0,
        }
    }
}

/// The Bartlett bandwidth for a residual: Newey and West's `4 (n / 100)^(2/9)`, widened to
/// the lag at which the residual's own autocorrelation has fallen below 0.1 (oversampled
/// records correlate over many samples), at most `n / 10`.
pub(crate) fn hac_bandwidth(residual: &[f64]) -> usize {
    let n = residual.len();
    let rule = (4.0 * (n as f64 / 100.0).powf(2.0 / 9.0)).floor() as usize;
    let cap = (n / 10).max(1);
    rule.max(decorrelated_lag(residual, cap.min(2000))).min(cap)
}

/// The first lag up to `max_lag` at which the autocorrelation of `x` (as
/// [`crate::residual::autocorrelation`] computes it) is below 0.1 in size, else
/// `max_lag + 1` (at most `n`); 0 for a constant series. The lags after it are not computed.
fn decorrelated_lag(x: &[f64], max_lag: usize) -> usize {
    let n = x.len();
    if n < 2 {
        return 0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let c0: f64 = d.iter().map(|v| v * v).sum();
    if c0 <= 0.0 {
        return 0;
    }
    let last = max_lag.min(n - 1);
    (0..=last)
        .find(|&k| (d[k..].iter().zip(&d).map(|(a, b)| a * b).sum::<f64>() / c0).abs() < 0.1)
        .unwrap_or(last + 1)
}

/// `sum over |l| <= L` of Bartlett-weighted cross-covariances of two zero-mean series.
fn long_run_cross_covariance(a: &[f64], b: &[f64], bandwidth: usize) -> f64 {
    let n = a.len();
    let gamma = |l: usize, x: &[f64], y: &[f64]| -> f64 {
        x[l..].iter().zip(y).map(|(p, q)| p * q).sum::<f64>() / n as f64
    };
    let mut s = gamma(0, a, b);
    for l in 1..=bandwidth.min(n - 1) {
        let w = 1.0 - l as f64 / (bandwidth as f64 + 1.0);
        s += w * (gamma(l, a, b) + gamma(l, b, a));
    }
    s
}

/// Root mean square; 0 for an empty series.
pub(crate) fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// Mean absolute value; 0 for an empty series.
pub(crate) fn mean_abs(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    x.iter().map(|v| v.abs()).sum::<f64>() / x.len() as f64
}

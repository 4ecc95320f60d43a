//! Nonlinear least squares by Levenberg-Marquardt: the one solver the project fits nonlinear
//! models with (a neural network's weights, 002_c170167d71e28068.txt sec. 3.2, "the learning
//! method is the back-propagation method Levenberg Marquardt").
//!
//! Minimises `S(p) = sum r_i(p)^2`. Each iteration solves the damped normal equations with
//! Marquardt's scaling, `(J^T J + lambda diag(J^T J)) dp = -J^T r`, keeps the step if `S`
//! falls (and divides `lambda` by 10) or rejects it (and multiplies `lambda` by 10): a
//! Gauss-Newton step near the minimum, a short, scaled gradient step far from it
//! (Marquardt, J. SIAM 11(2), 1963). Runs offline: it allocates.

use nalgebra::{DMatrix, DVector};

/// A least-squares problem: residuals and their Jacobian at a parameter vector.
pub trait LeastSquares {
    /// Number of residuals.
    fn residual_count(&self) -> usize;

    /// Writes the residuals at `p` into `r` (`residual_count` long).
    fn residuals(&self, p: &[f64], r: &mut [f64]);

    /// Writes `d r_i / d p_k` at `p` into `jacobian` (`residual_count` x `p.len()`). By
    /// default central differences of [`residuals`](Self::residuals).
    fn jacobian(&self, p: &[f64], jacobian: &mut DMatrix<f64>) {
        let n = self.residual_count();
        let mut plus = vec![0.0; n];
        let mut minus = vec![0.0; n];
        let mut q = p.to_vec();
        for k in 0..p.len() {
            let h = 1e-6 * p[k].abs().max(1e-3);
            q[k] = p[k] + h;
            self.residuals(&q, &mut plus);
            q[k] = p[k] - h;
            self.residuals(&q, &mut minus);
            q[k] = p[k];
            for i in 0..n {
                jacobian[(i, k)] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
    }
}

/// When the iteration stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmSettings {
    /// Largest number of accepted or rejected steps.
    pub max_iterations: usize,
    /// Starting damping `lambda`.
    pub initial_damping: f64,
    /// Converged when an accepted step lowers `S` by less than this fraction of it.
    pub relative_tolerance: f64,
}

impl Default for LmSettings {
    fn default() -> Self {
        LmSettings {
            max_iterations: 200,
            initial_damping: 1e-3,
            relative_tolerance: 1e-9,
        }
    }
}

/// Why the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LmStop {
    /// The relative fall of `S` went below the tolerance.
    Converged,
    /// `max_iterations` steps were taken.
    IterationLimit,
    /// No step lowered `S` even at the largest damping: a minimum to working precision.
    NoDescent,
}

/// The result of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LmFit {
    /// Parameters at the end.
    pub parameters: Vec<f64>,
    /// `S` at the start and at the end.
    pub initial_cost: f64,
    /// See `initial_cost`.
    pub cost: f64,
    /// Steps tried (accepted or rejected).
    pub iterations: usize,
    /// Why it stopped.
    pub stop: LmStop,
}

impl LmFit {
    /// Root mean square of the residuals at the end.
    pub fn rms(&self, residual_count: usize) -> f64 {
        (self.cost / residual_count.max(1) as f64).sqrt()
    }
}

/// What can make a fit impossible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LmError {
    /// The problem has no residuals or no parameters.
    #[error("nothing to fit: {residuals} residuals, {parameters} parameters")]
    Empty {
        /// Residual count.
        residuals: usize,
        /// Parameter count.
        parameters: usize,
    },
    /// The residuals at the start are not finite.
    #[error("the residuals are not finite at the starting parameters")]
    NotFinite,
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|x| x * x).sum()
}

/// Fits `problem` from `start`.
///
/// # Errors
/// [`LmError`] when there is nothing to fit or the start is not finite.
pub fn levenberg_marquardt(
    problem: &impl LeastSquares,
    start: &[f64],
    settings: LmSettings,
) -> Result<LmFit, LmError> {
    let (n, m) = (problem.residual_count(), start.len());
    if n == 0 || m == 0 {
        return Err(LmError::Empty {
            residuals: n,
            parameters: m,
        });
    }
    let mut p = start.to_vec();
    let mut r = vec![0.0; n];
    problem.residuals(&p, &mut r);
    let mut s = cost(&r);
    if !s.is_finite() {
        return Err(LmError::NotFinite);
    }
    let initial_cost = s;
    let mut lambda = settings.initial_damping;
    let mut jacobian = DMatrix::zeros(n, m);
    let mut trial = vec![0.0; m];
    let mut r_trial = vec![0.0; n];
    let mut fresh_jacobian = true;
    let mut jtj = DMatrix::zeros(m, m);
    let mut jtr = DVector::zeros(m);
    let mut stop = LmStop::IterationLimit;
    let mut iterations = 0;
    while iterations < settings.max_iterations {
        iterations += 1;
        if fresh_jacobian {
            problem.jacobian(&p, &mut jacobian);
            jtj = jacobian.tr_mul(&jacobian);
            jtr = jacobian.tr_mul(&DVector::from_column_slice(&r));
            fresh_jacobian = false;
        }
        let mut damped = jtj.clone();
        for k in 0..m {
            // Marquardt's scaling, with a floor so that a parameter the data do not see
            // still gets a finite, small step.
            damped[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&(-&jtr))) else {
            lambda *= 10.0;
            continue;
        };
        for k in 0..m {
            trial[k] = p[k] + step[k];
        }
        problem.residuals(&trial, &mut r_trial);
        let s_trial = cost(&r_trial);
        if s_trial.is_finite() && s_trial < s {
            let fall = (s - s_trial) / s.max(f64::MIN_POSITIVE);
            p.copy_from_slice(&trial);
            r.copy_from_slice(&r_trial);
            s = s_trial;
            lambda = (lambda / 10.0).max(1e-12);
            fresh_jacobian = true;
            if fall < settings.relative_tolerance {
                stop = LmStop::Converged;
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                stop = LmStop::NoDescent;
                break;
            }
        }
    }
    Ok(LmFit {
        parameters: p,
        initial_cost,
        cost: s,
        iterations,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y = a exp(b t)` sampled without noise at a = 2.5, b = -1.3.
    struct Exponential {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Exponential {
        fn residual_count(&self) -> usize {
            self.t.len()
        }
        fn residuals(&self, p: &[f64], r: &mut [f64]) {
            for ((r, t), y) in r.iter_mut().zip(&self.t).zip(&self.y) {
                *r = p[0] * (p[1] * t).exp() - y;
            }
        }
    }

    #[test]
    fn recovers_an_exponential_from_a_poor_start() {
        let t: Vec<f64> = (0..40).map(|i| f64::from(i) * 0.1).collect();
        let y = t.iter().map(|t| 2.5 * (-1.3 * t).exp()).collect();
        let problem = Exponential { t, y };
        let fit = levenberg_marquardt(&problem, &[1.0, 0.5], LmSettings::default()).unwrap();
        assert!((fit.parameters[0] - 2.5).abs() < 1e-6, "{fit:?}");
        assert!((fit.parameters[1] + 1.3).abs() < 1e-6, "{fit:?}");
        assert!(fit.cost < 1e-12 && fit.initial_cost > 1.0);
        assert_ne!(fit.stop, LmStop::IterationLimit);
    }

    /// Rosenbrock as residuals `(1 - x, 10 (y - x^2))`: the classic curved valley.
    struct Rosenbrock;

    impl LeastSquares for Rosenbrock {
        fn residual_count(&self) -> usize {
            2
        }
        fn residuals(&self, p: &[f64], r: &mut [f64]) {
            r[0] = 1.0 - p[0];
            r[1] = 10.0 * (p[1] - p[0] * p[0]);
        }
        fn jacobian(&self, p: &[f64], j: &mut DMatrix<f64>) {
            j[(0, 0)] = -1.0;
            j[(0, 1)] = 0.0;
            j[(1, 0)] = -20.0 * p[0];
            j[(1, 1)] = 10.0;
        }
    }

    #[test]
    fn follows_the_rosenbrock_valley_to_its_minimum() {
        let fit = levenberg_marquardt(&Rosenbrock, &[-1.2, 1.0], LmSettings::default()).unwrap();
        assert!((fit.parameters[0] - 1.0).abs() < 1e-6, "{fit:?}");
        assert!((fit.parameters[1] - 1.0).abs() < 1e-6, "{fit:?}");
        // 24.2 at (-1.2, 1): 2.2^2 + 10^2 (1 - 1.44)^2 = 4.84 + 19.36.
        assert!((fit.initial_cost - 24.2).abs() < 1e-9);
    }

    #[test]
    fn refuses_an_empty_or_non_finite_problem() {
        let empty = Exponential {
            t: vec![],
            y: vec![],
        };
        assert_eq!(
            levenberg_marquardt(&empty, &[1.0], LmSettings::default()).unwrap_err(),
            LmError::Empty {
                residuals: 0,
                parameters: 1
            }
        );
        let nan = Exponential {
            t: vec![0.0],
            y: vec![f64::NAN],
        };
        assert_eq!(
            levenberg_marquardt(&nan, &[1.0, 1.0], LmSettings::default()).unwrap_err(),
            LmError::NotFinite
        );
    }
}

//! Base parameters and their weighted least-squares identification
//! (`001_39357a64c1087311.txt` sec. 2.2.2 and 2.2.4, eq. (5)-(7) and (11)).
//!
//! **Base parameters.** Some columns of the standard regressor `Y` ([`crate::regressor`])
//! are zero at every state and others are fixed combinations of the rest (eq. (5)-(6)), so
//! only `r` combinations of the standard parameters `phi` act on the torques. They are
//! found numerically (Gautier, "Numerical calculation of the base inertial parameters of
//! robots", J. Robotic Systems 8(4), 1991): `Y` is stacked over random states and
//! triangularised by Householder QR, column by column in the standard order; a column
//! whose part outside the span of the columns kept so far is below [`RANK_TOLERANCE`] of
//! its own norm is pivoted to the back as dependent. That is QR with column pivoting,
//! `W P = Q [R11 R12; 0 ~0]`, where the dependent columns are the ones moved; its pivot
//! rule keeps the earlier (inner-link) parameters and regroups the outer ones into them,
//! as Khalil's symbolic rules do, where the largest-norm rule (or nalgebra's `ColPivQR`,
//! which pivots on the largest entry) would keep whatever is largest in the units chosen.
//! With `W_dep = W_kept beta` (least squares on the same samples, exact to round-off),
//!
//! ```text
//! Y phi = Y_kept (phi_kept + beta phi_dep) = Y_b phi_b,   phi_b = K phi,  K = [E beta] P^T
//! ```
//!
//! so the base regressor is the kept columns themselves and `K` is
//! [`BaseStructure::combination`].
//!
//! **Identification.** Over a recording the base regressor rows of each joint go into
//! that joint's own [`TriangularFactor`] (orthogonal updates, never the tall matrix; see
//! [`crate::triangular`] for why not the normal equations). One pass gives ordinary least
//! squares (all factors stacked), the per-joint noise variance from its residual,
//! `sigma_j^2 = |tau_j - Y_bj x_OLS|^2 / (n - r / N)`, and the weighted least squares of
//! eq. (11) by stacking the factors again, each scaled by `1 / sigma_j`:
//!
//! ```text
//! x_WLS = (H^T S^-1 H)^-1 H^T S^-1 Gamma,   cov(x_WLS) = (H^T S^-1 H)^-1,   S = diag(sigma_j^2)
//! ```
//!
//! The standard deviations are the square roots of that covariance's diagonal; they assume
//! residuals independent from sample to sample, so a recording sampled much faster than
//! its filter's cut-off gives optimistic ones (decimate first). Offline: this allocates.

use nalgebra::DMatrix;

use crate::motion::Motion;
use crate::regressor::Regressor;
use crate::split_mix::SplitMix64;
use crate::triangular::{LeastSquaresFactor, TriangularFactor};

/// A standard column is dependent when its part outside the span of the columns kept
/// before it is below this fraction of its norm. Structural dependencies leave round-off,
/// ~1e-15 of the norm; on random states an independent column keeps ~1e-3 or more of it
/// (the unit tests print the gap), so 1e-8 sits between with margin on both sides.
pub const RANK_TOLERANCE: f64 = 1e-8;

/// A standard column whose norm is below this fraction of the largest one is a zero column:
/// a structural zero computed through rotations is ~1e-16 of the largest; the smallest
/// physical column on random states (a light link's inertia) is ~1e-2 of it.
pub const ZERO_COLUMN_TOLERANCE: f64 = 1e-10;

/// Which standard parameters are base parameters and how the others regroup into them.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseStructure {
    /// Number of standard parameters.
    pub standard: usize,
    /// The standard columns kept, ascending: base parameter `k` is standard parameter
    /// `kept[k]` plus the regrouped ones.
    pub kept: Vec<usize>,
    /// The other standard columns, ascending (zero columns included).
    pub dependent: Vec<usize>,
    /// `beta`, `kept x dependent`: `Y[:, dependent] = Y[:, kept] beta`; entries below the
    /// round-off of the stacked samples are exactly 0.
    pub beta: DMatrix<f64>,
    /// The smallest relative remainder of a kept column and the largest of a dependent one
    /// (see [`RANK_TOLERANCE`]): how clear the rank decision was.
    pub rank_gap: (f64, f64),
}

impl BaseStructure {
    /// The structure of the columns of `w` (rows: stacked joint equations of many states),
    /// by the pivoted QR of the module doc.
    pub fn of_columns(w: &DMatrix<f64>) -> BaseStructure {
        let (m, p) = w.shape();
        let norms: Vec<f64> = (0..p).map(|c| w.column(c).norm()).collect();
        let largest = norms.iter().copied().fold(0.0, f64::max);
        let mut a = w.clone();
        let (mut kept, mut dependent) = (Vec::new(), Vec::new());
        let mut gap = (f64::INFINITY, 0.0_f64);
        for c in 0..p {
            let k = kept.len();
            let tail = if k < m {
                a.view((k, c), (m - k, 1)).norm()
            } else {
                0.0
            };
            let relative = if norms[c] > 0.0 { tail / norms[c] } else { 0.0 };
            if norms[c] <= ZERO_COLUMN_TOLERANCE * largest || relative <= RANK_TOLERANCE {
                dependent.push(c);
                if norms[c] > ZERO_COLUMN_TOLERANCE * largest {
                    gap.1 = gap.1.max(relative);
                }
                continue;
            }
            gap.0 = gap.0.min(relative);
            // Householder reflector on rows k.. of column c, applied to the later columns.
            let x0 = a[(k, c)];
            let alpha = if x0 >= 0.0 { -tail } else { tail };
            let mut v: Vec<f64> = (k..m).map(|i| a[(i, c)]).collect();
            v[0] -= alpha;
            let beta = 1.0 / (tail * (tail + x0.abs()));
            for d in c + 1..p {
                let dot: f64 = v.iter().enumerate().map(|(i, vi)| vi * a[(k + i, d)]).sum();
                let s = beta * dot;
                for (i, vi) in v.iter().enumerate() {
                    a[(k + i, d)] -= s * vi;
                }
            }
            kept.push(c);
        }
        let beta = regrouping(w, &kept, &dependent, &norms);
        BaseStructure {
            standard: p,
            kept,
            dependent,
            beta,
            rank_gap: gap,
        }
    }

    /// Number of base parameters.
    pub fn rank(&self) -> usize {
        self.kept.len()
    }

    /// `K` (`rank x standard`): `phi_b = K phi`.
    pub fn combination(&self) -> DMatrix<f64> {
        let mut k = DMatrix::zeros(self.rank(), self.standard);
        for (i, &c) in self.kept.iter().enumerate() {
            k[(i, c)] = 1.0;
            for (j, &d) in self.dependent.iter().enumerate() {
                k[(i, d)] = self.beta[(i, j)];
            }
        }
        k
    }

    /// The base parameters of the standard parameters `phi`: `phi_kept + beta phi_dep`.
    pub fn project(&self, phi: &[f64]) -> Vec<f64> {
        self.kept
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                phi[c]
                    + self
                        .dependent
                        .iter()
                        .enumerate()
                        .map(|(j, &d)| self.beta[(i, j)] * phi[d])
                        .sum::<f64>()
            })
            .collect()
    }

    /// Each base parameter as its combination of the standard `names`, e.g.
    /// `ZZ1 + 0.0729 M2 + 0.27 MX2`; coefficients with 4 significant digits.
    pub fn describe(&self, names: &[String]) -> Vec<String> {
        self.kept
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let mut text = names[c].clone();
                for (j, &d) in self.dependent.iter().enumerate() {
                    let b = self.beta[(i, j)];
                    if b == 0.0 {
                        continue;
                    }
                    let sign = if b < 0.0 { '-' } else { '+' };
                    if (b.abs() - 1.0).abs() < 1e-9 {
                        text.push_str(&format!(" {sign} {}", names[d]));
                    } else {
                        text.push_str(&format!(" {sign} {:.4} {}", b.abs(), names[d]));
                    }
                }
                text
            })
            .collect()
    }
}

/// `beta` of `W_dep = W_kept beta` by least squares (QR of `W_kept`), with entries that are
/// round-off against the columns' norms set to 0.
fn regrouping(
    w: &DMatrix<f64>,
    kept: &[usize],
    dependent: &[usize],
    norms: &[f64],
) -> DMatrix<f64> {
    let (r, d) = (kept.len(), dependent.len());
    if r == 0 || d == 0 {
        return DMatrix::zeros(r, d);
    }
    let w_kept = w.select_columns(kept);
    let w_dep = w.select_columns(dependent);
    let qr = w_kept.qr();
    let rhs = qr.q().transpose() * &w_dep;
    let mut beta = qr
        .r()
        .solve_upper_triangular(&rhs)
        .unwrap_or_else(|| DMatrix::zeros(r, d));
    for (j, &dc) in dependent.iter().enumerate() {
        for (i, &kc) in kept.iter().enumerate() {
            if (beta[(i, j)] * norms[kc]).abs() <= 1e-9 * norms[dc] {
                beta[(i, j)] = 0.0;
            }
        }
    }
    beta
}

/// The standard regressor of `regressor` at `samples` random states (q in +/-pi rad, dq in
/// +/-2 rad/s, ddq in +/-5 rad/s^2) of the stream `seed`, stacked: what
/// [`BaseModel::new`] finds the structure on.
pub fn random_regressor(regressor: &Regressor, samples: usize, seed: u64) -> DMatrix<f64> {
    let (n, p) = (regressor.joints(), regressor.columns());
    let mut rng = SplitMix64::new(seed);
    let mut w = DMatrix::zeros(samples * n, p);
    let mut y = vec![0.0; n * p];
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for s in 0..samples {
        for j in 0..n {
            q[j] = rng.uniform(-core::f64::consts::PI, core::f64::consts::PI);
            dq[j] = rng.uniform(-2.0, 2.0);
            ddq[j] = rng.uniform(-5.0, 5.0);
        }
        regressor.standard_into(&q, &dq, &ddq, &mut y);
        for j in 0..n {
            for c in 0..p {
                w[(s * n + j, c)] = y[j * p + c];
            }
        }
    }
    w
}

/// Why a fit was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// The motion's joints or the torques' length do not match the model.
    #[error("{0}")]
    Shape(String),
    /// Fewer equations than base parameters.
    #[error("{equations} equations for {parameters} base parameters")]
    TooFewSamples {
        /// Joint equations given.
        equations: usize,
        /// Base parameters.
        parameters: usize,
    },
    /// The motion does not excite some base parameter (its column is a combination of the
    /// others on these samples).
    #[error("the motion does not excite base parameter {index} ({parameter})")]
    NotExcited {
        /// 0-based index of the base parameter.
        index: usize,
        /// Its description.
        parameter: String,
    },
}

/// Base parameters identified by weighted least squares.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// `x_WLS`, in [`BaseModel`] order.
    pub parameters: Vec<f64>,
    /// Their standard deviations `sigma_rho` (square roots of the covariance's diagonal).
    pub std_dev: Vec<f64>,
    /// `(H^T S^-1 H)^-1`.
    pub covariance: DMatrix<f64>,
    /// The ordinary least-squares solution the noise was estimated from.
    pub ols_parameters: Vec<f64>,
    /// Per joint, the torque noise `sigma_j` estimated from the OLS residual, N m.
    pub noise_std_nm: Vec<f64>,
    /// `cond` of the stacked (unweighted) base regressor, eq. (10).
    pub condition_number: f64,
    /// Samples used.
    pub samples: usize,
}

impl Identification {
    /// `100 sigma_rho / |x|` per parameter, % (infinite for a parameter identified as 0).
    pub fn relative_std_percent(&self) -> Vec<f64> {
        self.parameters
            .iter()
            .zip(&self.std_dev)
            .map(|(x, s)| 100.0 * s / x.abs())
            .collect()
    }
}

/// One joint's torque fitted alone ([`BaseModel::fit_joint`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JointFit {
    /// Which combinations of the base parameters the joint determines; `parameters[k]` is
    /// base parameter `structure.kept[k]` plus the base parameters regrouped into it.
    pub structure: BaseStructure,
    /// The OLS estimates of those combinations.
    pub parameters: Vec<f64>,
    /// Their standard deviations, from the residual variance.
    pub std_dev: Vec<f64>,
    /// `sqrt(|residual|^2 / (n - rank))`, N m.
    pub noise_std_nm: f64,
    /// Measured less fitted torque at every sample, N m.
    pub residual_nm: Vec<f64>,
}

/// A rank decision below this fraction of `R`'s largest diagonal entry means a base
/// parameter the data do not determine (far below any excitation worth fitting on: that
/// would be a condition number of 1e10).
const SOLVE_TOLERANCE: f64 = 1e-10;

/// A chain's regressor reduced to its base parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseModel {
    regressor: Regressor,
    structure: BaseStructure,
}

impl BaseModel {
    /// The base model of `regressor`, its structure found on random states of the stream
    /// `seed` (enough of them for 4 equations per standard parameter).
    pub fn new(regressor: Regressor, seed: u64) -> BaseModel {
        let samples = (4 * regressor.columns())
            .div_ceil(regressor.joints())
            .max(40);
        let w = random_regressor(&regressor, samples, seed);
        let structure = BaseStructure::of_columns(&w);
        BaseModel {
            regressor,
            structure,
        }
    }

    /// The standard regressor.
    pub fn regressor(&self) -> &Regressor {
        &self.regressor
    }

    /// The standard-to-base map.
    pub fn structure(&self) -> &BaseStructure {
        &self.structure
    }

    /// Number of base parameters.
    pub fn rank(&self) -> usize {
        self.structure.rank()
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.regressor.joints()
    }

    /// The base parameters as combinations of the standard ones.
    pub fn describe(&self) -> Vec<String> {
        self.structure.describe(&self.regressor.parameter_names())
    }

    /// The base parameters of the standard parameters `phi` ([`BaseStructure::project`]).
    pub fn project(&self, phi: &[f64]) -> Vec<f64> {
        self.structure.project(phi)
    }

    /// The base regressor `Y_b(q, dq, ddq)` into `out` (`joints x rank`, row-major), with
    /// `scratch` of at least `joints x standard columns` for the standard one. Does not
    /// allocate.
    pub fn regressor_into(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        scratch: &mut [f64],
        out: &mut [f64],
    ) {
        let (n, p, r) = (self.joints(), self.regressor.columns(), self.rank());
        self.regressor.standard_into(q, dq, ddq, scratch);
        for j in 0..n {
            for (k, &c) in self.structure.kept.iter().enumerate() {
                out[j * r + k] = scratch[j * p + c];
            }
        }
    }

    /// Row `joint` of the base regressor (`rank` values): its dot product with base
    /// parameters `x` is the joint's torque. Allocates; [`regressor_into`](Self::regressor_into)
    /// does not.
    pub fn regressor_row(&self, joint: usize, q: &[f64], dq: &[f64], ddq: &[f64]) -> Vec<f64> {
        let mut scratch = vec![0.0; self.joints() * self.regressor.columns()];
        self.regressor.standard_into(q, dq, ddq, &mut scratch);
        let p = self.regressor.columns();
        self.structure
            .kept
            .iter()
            .map(|&c| scratch[joint * p + c])
            .collect()
    }

    /// Joint torques of base parameters `x` at every sample of `motion`, N m, sample-major
    /// (`motion.len() x joints`).
    pub fn predict(&self, x: &[f64], motion: &Motion) -> Vec<f64> {
        let (n, r) = (self.joints(), self.rank());
        let mut scratch = vec![0.0; n * self.regressor.columns()];
        let mut yb = vec![0.0; n * r];
        let mut out = Vec::with_capacity(motion.len() * n);
        for k in 0..motion.len() {
            self.regressor_into(
                motion.q(k),
                motion.dq(k),
                motion.ddq(k),
                &mut scratch,
                &mut yb,
            );
            out.extend(
                yb.chunks(r)
                    .map(|row| row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()),
            );
        }
        out
    }

    /// One [`LeastSquaresFactor`] per joint of the base regressor over `motion` against the
    /// measured torques `torque_nm` (sample-major, `motion.len() x joints`, N m). Factors of
    /// several recordings can be fitted together ([`fit_factors`](Self::fit_factors)).
    ///
    /// # Errors
    /// [`FitError::Shape`] when the motion or the torques do not match the model.
    pub fn factors(
        &self,
        motion: &Motion,
        torque_nm: &[f64],
    ) -> Result<Vec<LeastSquaresFactor>, FitError> {
        let (n, r) = (self.joints(), self.rank());
        if motion.joints() != n || torque_nm.len() != motion.len() * n {
            return Err(FitError::Shape(format!(
                "{} samples of {} joints and {} torques for a model of {n} joints",
                motion.len(),
                motion.joints(),
                torque_nm.len()
            )));
        }
        let mut factors: Vec<TriangularFactor> = (0..n).map(|_| TriangularFactor::new(r)).collect();
        let mut scratch = vec![0.0; n * self.regressor.columns()];
        let mut yb = vec![0.0; n * r];
        for k in 0..motion.len() {
            self.regressor_into(
                motion.q(k),
                motion.dq(k),
                motion.ddq(k),
                &mut scratch,
                &mut yb,
            );
            for (j, factor) in factors.iter_mut().enumerate() {
                factor.push_row(&yb[j * r..(j + 1) * r], torque_nm[k * n + j]);
            }
        }
        Ok(factors.into_iter().map(TriangularFactor::finish).collect())
    }

    /// `cond` of the base regressor stacked over `motion` (eq. (7), (10)).
    pub fn condition_number(&self, motion: &Motion) -> f64 {
        let zeros = vec![0.0; motion.len() * self.joints()];
        match self.factors(motion, &zeros) {
            Ok(factors) => {
                stack(&factors, &vec![1.0; factors.len()], self.rank()).condition_number()
            }
            Err(_) => f64::INFINITY,
        }
    }

    /// Weighted least squares (eq. (11)) on `motion` and the measured torques `torque_nm`
    /// (sample-major, N m).
    ///
    /// # Errors
    /// See [`factors`](Self::factors) and [`fit_factors`](Self::fit_factors).
    pub fn fit(&self, motion: &Motion, torque_nm: &[f64]) -> Result<Identification, FitError> {
        self.fit_factors(&self.factors(motion, torque_nm)?)
    }

    /// Weighted least squares on per-joint factors (one per joint, of [`factors`](Self::factors);
    /// several recordings' factors of the same joint first stacked with weight 1).
    ///
    /// # Errors
    /// [`FitError::Shape`] for a wrong number of factors, [`FitError::TooFewSamples`],
    /// [`FitError::NotExcited`] when the data leave a base parameter undetermined.
    pub fn fit_factors(&self, factors: &[LeastSquaresFactor]) -> Result<Identification, FitError> {
        let (n, r) = (self.joints(), self.rank());
        if factors.len() != n {
            return Err(FitError::Shape(format!(
                "{} factors for {n} joints",
                factors.len()
            )));
        }
        let equations: usize = factors.iter().map(|f| f.rows).sum();
        if equations <= r {
            return Err(FitError::TooFewSamples {
                equations,
                parameters: r,
            });
        }
        let ols = stack(factors, &vec![1.0; n], r);
        let x_ols = ols
            .solve(SOLVE_TOLERANCE)
            .ok_or_else(|| self.not_excited(&ols))?;
        // Per-joint residual variance, the degrees of freedom shared equally by the joints.
        let dof = |f: &LeastSquaresFactor| (f.rows as f64 - r as f64 / n as f64).max(1.0);
        let sigma: Vec<f64> = factors
            .iter()
            .map(|f| (f.residual_sq(&x_ols) / dof(f)).sqrt())
            .collect();
        let largest = sigma.iter().copied().fold(0.0, f64::max);
        // A joint fitted exactly must not get an infinite weight: floor it far below the rest.
        let weights: Vec<f64> = if largest > 0.0 {
            sigma.iter().map(|s| 1.0 / s.max(1e-6 * largest)).collect()
        } else {
            vec![1.0; n]
        };
        let wls = stack(factors, &weights, r);
        let x = wls
            .solve(SOLVE_TOLERANCE)
            .ok_or_else(|| self.not_excited(&wls))?;
        let covariance = if largest > 0.0 {
            wls.inverse_gram().unwrap_or_else(|| DMatrix::zeros(r, r))
        } else {
            DMatrix::zeros(r, r)
        };
        Ok(Identification {
            parameters: x.iter().copied().collect(),
            std_dev: covariance
                .diagonal()
                .iter()
                .map(|v| v.max(0.0).sqrt())
                .collect(),
            covariance,
            ols_parameters: x_ols.iter().copied().collect(),
            noise_std_nm: sigma,
            condition_number: ols.condition_number(),
            samples: factors[0].rows,
        })
    }

    /// Which combinations of the base parameters the torque of `joint` alone determines: a
    /// [`BaseStructure`] over the base parameters (its `kept` are base-parameter indices),
    /// found as [`BaseModel::new`] finds the base parameters, on that joint's rows only.
    /// Base parameters of links before the joint come out as zero columns.
    pub fn joint_structure(&self, joint: usize, seed: u64) -> BaseStructure {
        let (n, r) = (self.joints(), self.rank());
        let samples = (4 * r).max(40);
        let w = random_regressor(&self.regressor, samples, seed);
        let rows: Vec<usize> = (0..samples).map(|s| s * n + joint).collect();
        let w_joint = w.select_rows(&rows).select_columns(&self.structure.kept);
        BaseStructure::of_columns(&w_joint)
    }

    /// Ordinary least squares of one joint's measured torque `torque_nm` (one value per
    /// sample of `motion`, N m) on that joint's base-regressor row, reduced to the
    /// combinations it determines ([`joint_structure`](Self::joint_structure) of `seed`):
    /// what a residual diagnosis of that joint fits.
    ///
    /// # Errors
    /// [`FitError::Shape`] for a wrong joint or length, [`FitError::TooFewSamples`],
    /// [`FitError::NotExcited`] when the motion leaves a combination undetermined.
    pub fn fit_joint(
        &self,
        joint: usize,
        motion: &Motion,
        torque_nm: &[f64],
        seed: u64,
    ) -> Result<JointFit, FitError> {
        let n = self.joints();
        if joint >= n || motion.joints() != n || torque_nm.len() != motion.len() {
            return Err(FitError::Shape(format!(
                "joint {joint} of {n}: {} samples of {} joints and {} torques",
                motion.len(),
                motion.joints(),
                torque_nm.len()
            )));
        }
        let structure = self.joint_structure(joint, seed);
        let r = structure.rank();
        if motion.len() <= r {
            return Err(FitError::TooFewSamples {
                equations: motion.len(),
                parameters: r,
            });
        }
        let mut scratch = vec![0.0; n * self.regressor.columns()];
        let mut yb = vec![0.0; n * self.rank()];
        let mut row = vec![0.0; r];
        let mut rows = |k: usize, row: &mut [f64]| {
            self.regressor_into(
                motion.q(k),
                motion.dq(k),
                motion.ddq(k),
                &mut scratch,
                &mut yb,
            );
            let base_row = &yb[joint * self.rank()..(joint + 1) * self.rank()];
            for (slot, &c) in row.iter_mut().zip(&structure.kept) {
                *slot = base_row[c];
            }
        };
        let mut factor = TriangularFactor::new(r);
        for (k, tau) in torque_nm.iter().enumerate() {
            rows(k, &mut row);
            factor.push_row(&row, *tau);
        }
        let factor = factor.finish();
        let x = factor.solve(SOLVE_TOLERANCE).ok_or_else(|| {
            let d = factor.r.diagonal();
            let index = d
                .iter()
                .position(|v| v.abs() <= SOLVE_TOLERANCE * d.amax())
                .unwrap_or(0);
            let base_names = self.describe();
            FitError::NotExcited {
                index,
                parameter: structure.describe(&base_names).swap_remove(index),
            }
        })?;
        let variance = factor.residual_norm.powi(2) / (motion.len() - r) as f64;
        let covariance = factor
            .inverse_gram()
            .unwrap_or_else(|| DMatrix::zeros(r, r))
            * variance;
        let mut residual_nm = Vec::with_capacity(motion.len());
        for (k, tau) in torque_nm.iter().enumerate() {
            rows(k, &mut row);
            residual_nm.push(tau - row.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>());
        }
        Ok(JointFit {
            parameters: x.iter().copied().collect(),
            std_dev: covariance
                .diagonal()
                .iter()
                .map(|v| v.max(0.0).sqrt())
                .collect(),
            noise_std_nm: variance.sqrt(),
            residual_nm,
            structure,
        })
    }

    /// The error naming the first base parameter `factor` leaves undetermined.
    fn not_excited(&self, factor: &LeastSquaresFactor) -> FitError {
        let d = factor.r.diagonal();
        let largest = d.amax();
        let index = d
            .iter()
            .position(|v| v.abs() <= SOLVE_TOLERANCE * largest)
            .unwrap_or(0);
        FitError::NotExcited {
            index,
            parameter: self.describe().swap_remove(index),
        }
    }
}

/// The factor of the per-joint problems stacked, joint `j` scaled by `weights[j]`.
fn stack(factors: &[LeastSquaresFactor], weights: &[f64], unknowns: usize) -> LeastSquaresFactor {
    let mut all = TriangularFactor::new(unknowns);
    for (f, w) in factors.iter().zip(weights) {
        all.push_factor(f, *w);
    }
    all.finish()
}

/// How far predicted torques are from measured ones.
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueError {
    /// Per joint, `|tau_measured - tau_predicted| / |tau_measured|` over the samples.
    pub per_joint: Vec<f64>,
    /// The same over every joint and sample (Frobenius norms).
    pub total: f64,
}

/// The relative torque error of `predicted` against `measured` (both sample-major with
/// `joints` per sample), the measure of `001_39357a64c1087311.txt` sec. 2.2.4 ("the
/// relative error of the moment of the validated trajectory is 7.62 %"), as fractions.
pub fn relative_error(measured: &[f64], predicted: &[f64], joints: usize) -> TorqueError {
    let mut error_sq = vec![0.0; joints];
    let mut measured_sq = vec![0.0; joints];
    for (k, (m, p)) in measured.iter().zip(predicted).enumerate() {
        error_sq[k % joints] += (m - p) * (m - p);
        measured_sq[k % joints] += m * m;
    }
    let ratio = |e: f64, m: f64| {
        if m > 0.0 {
            (e / m).sqrt()
        } else {
            f64::INFINITY
        }
    };
    TorqueError {
        per_joint: error_sq
            .iter()
            .zip(&measured_sq)
            .map(|(e, m)| ratio(*e, *m))
            .collect(),
        total: ratio(error_sq.iter().sum(), measured_sq.iter().sum()),
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Rotation3, Vector3};

    use super::*;
    use crate::any_chain::AnyChain;
    use crate::chain::{JointVector, Link, RigidChain};
    use crate::friction::JointFriction;
    use crate::mdh::MdhJoint;
    use crate::regressor::FrictionColumns;
    use crate::rigs;

    fn any<const N: usize>(chain: &RigidChain<N>) -> AnyChain {
        AnyChain::new(&chain.links, &chain.base_rotation, &chain.gravity_m_s2).unwrap()
    }

    /// A pendulum about a horizontal axis (frame 0 = base turned 90 deg about x) or, with
    /// `vertical`, about the vertical.
    fn pendulum(vertical: bool) -> RigidChain<1> {
        let base = if vertical {
            Matrix3::identity()
        } else {
            Rotation3::from_axis_angle(&Vector3::x_axis(), core::f64::consts::FRAC_PI_2)
                .into_inner()
        };
        let link = Link {
            joint: MdhJoint::revolute_deg_mm(0.0, 0.0, 0.0, 0.0),
            mass_kg: 2.0,
            com_m: Vector3::new(0.3, 0.0, 0.0),
            inertia_com_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)),
        };
        RigidChain::new([link], base, Vector3::new(0.0, 0.0, -9.81))
    }

    #[test]
    fn pendulum_base_parameters_by_hand() {
        let model = BaseModel::new(
            Regressor::new(any(&pendulum(false)), FrictionColumns::NONE),
            1,
        );
        // MX1, MY1 (gravity) and ZZ1 (about the axis): columns 1, 2 and 9.
        assert_eq!(model.structure().kept, [1, 2, 9]);
        assert_eq!(model.describe(), ["MX1", "MY1", "ZZ1"]);
        // m l = 2 * 0.3 = 0.6 kg m, I + m l^2 = 0.03 + 2 * 0.09 = 0.21 kg m^2.
        let phi = model.regressor().standard_parameters(&[]);
        let base = model.project(&phi);
        assert!((base[0] - 0.6).abs() < 1e-15 && base[1] == 0.0 && (base[2] - 0.21).abs() < 1e-15);

        // With friction: two more, viscous and Coulomb.
        let with_friction = BaseModel::new(
            Regressor::new(
                any(&pendulum(false)),
                FrictionColumns::viscous_coulomb(0.01),
            ),
            1,
        );
        assert_eq!(with_friction.rank(), 5);
        // About the vertical, gravity has no lever: only ZZ1 is left.
        let vertical = BaseModel::new(
            Regressor::new(any(&pendulum(true)), FrictionColumns::NONE),
            1,
        );
        assert_eq!(vertical.describe(), ["ZZ1"]);
        println!("pendulum rank gap {:?}", model.structure().rank_gap);
    }

    #[test]
    fn planar_leg_regroups_the_knee_mass_into_the_thigh() {
        // BK-Gait leg (002 Table 1): l1 = 0.4 m, both axes along z, gravity in the plane.
        let leg = rigs::bk_gait_leg();
        let model = BaseModel::new(Regressor::new(any(&leg), FrictionColumns::NONE), 2);
        assert_eq!(
            model.describe(),
            [
                "MX1 + 0.4000 M2",
                "MY1",
                "ZZ1 + 0.1600 M2",
                "MX2",
                "MY2",
                "ZZ2"
            ]
        );
        // MX1 + l1 m2 = 3 * 0.2 + 0.4 * 2.2 = 1.48 kg m; ZZ1 + l1^2 m2 = (0.04 + 3 * 0.2^2)
        // + 0.16 * 2.2 = 0.512 kg m^2; ZZ2 = 0.38^2 * 2.2 / 12 + 2.2 * 0.19^2 = 0.105893.
        let base = model.project(&model.regressor().standard_parameters(&[]));
        for (got, want) in base.iter().zip([1.48, 0.0, 0.512, 0.418, 0.0, 0.105_893_3]) {
            assert!((got - want).abs() < 1e-6, "{base:?}");
        }
        // Gravity along the joint axes: the thigh's first moment no longer acts.
        let flat = RigidChain::new(leg.links, leg.base_rotation, Vector3::new(0.0, 0.0, -9.81));
        let flat = BaseModel::new(Regressor::new(any(&flat), FrictionColumns::NONE), 2);
        assert_eq!(flat.describe(), ["ZZ1 + 0.1600 M2", "MX2", "MY2", "ZZ2"]);
    }

    /// The 5-DOF arm with friction columns.
    fn arm_model(friction: FrictionColumns) -> BaseModel {
        BaseModel::new(Regressor::new(any(&rigs::arm_5dof()), friction), 3)
    }

    #[test]
    fn the_base_regressor_reproduces_the_standard_one() {
        let model = arm_model(FrictionColumns {
            offset: true,
            ..FrictionColumns::viscous_coulomb(0.02)
        });
        // The rank from the pivoted QR equals the numerical rank of the SVD.
        let w = random_regressor(model.regressor(), 200, 99);
        let s = w.singular_values();
        let svd_rank = s.iter().filter(|v| **v > 1e-9 * s.max()).count();
        assert_eq!(model.rank(), svd_rank);
        let (kept_min, dependent_max) = model.structure().rank_gap;
        println!(
            "arm_5dof: {} standard, {} base; smallest kept remainder {kept_min:.2e}, largest \
             dependent {dependent_max:.2e}",
            model.regressor().columns(),
            model.rank()
        );
        assert!(kept_min > 1e-4 && dependent_max < 1e-12);
        // Y = Y_b K on states the structure was not found on.
        let k = model.structure().combination();
        let yb = w.select_columns(&model.structure().kept);
        let worst = (&yb * &k - &w).amax();
        assert!(worst < 1e-9 * w.amax(), "{worst:e}");
        // K phi is project(phi).
        let phi: Vec<f64> = (0..model.regressor().columns())
            .map(|i| (i as f64).sin())
            .collect();
        let by_matrix = &k * DMatrix::from_column_slice(phi.len(), 1, &phi);
        for (a, b) in by_matrix.iter().zip(model.project(&phi)) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    /// Random states and the arm's torques (RNEA plus friction) with per-joint Gaussian
    /// noise of `noise_nm` (seeded).
    fn arm_data(samples: usize, noise_nm: &[f64], seed: u64) -> (Motion, Vec<f64>, Vec<f64>) {
        let arm = rigs::arm_5dof();
        let f = JointFriction {
            viscous_nm_s_per_rad: 0.3,
            coulomb_nm: 0.5,
            static_nm: 0.5,
            stribeck_velocity_rad_s: 0.0,
            smoothing_velocity_rad_s: 0.02,
        };
        let model = arm_model(FrictionColumns::viscous_coulomb(0.02));
        let truth = model.project(&model.regressor().standard_parameters(&[f; 5]));
        let mut rng = SplitMix64::new(seed);
        let mut motion = Motion::new(5);
        let mut tau = Vec::new();
        for _ in 0..samples {
            let mut v = |a: f64| JointVector::<5>::from_fn(|_, _| rng.uniform(-a, a));
            let (q, dq, ddq) = (v(1.5), v(2.0), v(4.0));
            motion.push(q.as_slice(), dq.as_slice(), ddq.as_slice());
            let t = arm.inverse_dynamics(&q, &dq, &ddq);
            for j in 0..5 {
                tau.push(t[j] + f.torque_nm(dq[j]) + noise_nm[j] * rng.gaussian());
            }
        }
        (motion, tau, truth)
    }

    #[test]
    fn wls_recovers_the_parameters_of_noiseless_data() {
        let model = arm_model(FrictionColumns::viscous_coulomb(0.02));
        let (motion, tau, truth) = arm_data(300, &[0.0; 5], 4);
        let fit = model.fit(&motion, &tau).unwrap();
        for (k, (x, t)) in fit.parameters.iter().zip(&truth).enumerate() {
            assert!(
                (x - t).abs() < 1e-9 * (1.0 + t.abs()),
                "parameter {k}: {x} vs {t}"
            );
        }
        assert!(
            fit.noise_std_nm.iter().all(|s| *s < 1e-10),
            "{:?}",
            fit.noise_std_nm
        );
        // The prediction on new states is the RNEA's.
        let (other, tau_other, _) = arm_data(50, &[0.0; 5], 5);
        let predicted = model.predict(&fit.parameters, &other);
        let error = relative_error(&tau_other, &predicted, 5);
        assert!(error.total < 1e-10, "{error:?}");
    }

    #[test]
    fn noise_is_estimated_per_joint_and_std_devs_shrink_as_one_over_root_n() {
        let model = arm_model(FrictionColumns::viscous_coulomb(0.02));
        let noise = [0.2, 0.1, 0.1, 0.05, 0.01];
        let (m1, t1, truth) = arm_data(1000, &noise, 6);
        let (m4, t4, _) = arm_data(4000, &noise, 7);
        let small = model.fit(&m1, &t1).unwrap();
        let large = model.fit(&m4, &t4).unwrap();
        for (est, want) in large.noise_std_nm.iter().zip(noise) {
            // 4000 samples: the std of a std estimate is 1/sqrt(2 * 4000) = 1.1 %. The
            // quietest joint reads ~5 % high: its OLS residual also carries the error the
            // noisy joints put into the parameters they share with it.
            println!("noise estimate {est:.5} N m, true {want} N m");
            assert!((est / want - 1.0).abs() < 0.08, "{est} vs {want}");
        }
        let ratios: Vec<f64> = small
            .std_dev
            .iter()
            .zip(&large.std_dev)
            .map(|(a, b)| a / b)
            .collect();
        let mean_ratio = ratios.iter().sum::<f64>() / ratios.len() as f64;
        println!("std dev ratio 1000 vs 4000 samples: mean {mean_ratio:.4} (sqrt 4 = 2)");
        assert!((mean_ratio - 2.0).abs() < 0.1, "{ratios:?}");
        // The errors are consistent with the std devs: mean squared z-score near 1.
        let z2 = large
            .parameters
            .iter()
            .zip(&large.std_dev)
            .zip(&truth)
            .map(|((x, s), t)| ((x - t) / s).powi(2))
            .sum::<f64>()
            / truth.len() as f64;
        println!(
            "mean squared z-score {z2:.3} over {} base parameters",
            truth.len()
        );
        assert!(z2 > 0.3 && z2 < 2.5, "{z2}");
        assert!(large.condition_number.is_finite() && large.condition_number > 1.0);
    }

    #[test]
    fn one_joint_alone_fits_what_it_determines() {
        let model = arm_model(FrictionColumns::viscous_coulomb(0.02));
        let (motion, tau, truth) = arm_data(400, &[0.0; 5], 9);
        for joint in [0, 4] {
            let torque: Vec<f64> = tau.iter().skip(joint).step_by(5).copied().collect();
            let fit = model.fit_joint(joint, &motion, &torque, 1).unwrap();
            // Noiseless: the joint's own combinations of the true base parameters, exactly.
            let want = fit.structure.project(&truth);
            for (x, t) in fit.parameters.iter().zip(&want) {
                assert!(
                    (x - t).abs() < 1e-9 * (1.0 + t.abs()),
                    "joint {joint}: {x} vs {t}"
                );
            }
            assert!(fit.residual_nm.iter().all(|e| e.abs() < 1e-9));
            println!(
                "joint {}: {} of the {} base parameters' combinations",
                joint + 1,
                fit.structure.rank(),
                model.rank()
            );
        }
        // The wrist's torque knows nothing of links 1-4: only link 5's inertia and its own
        // friction act on it (7 rigid-body combinations, FV5, FC5).
        let wrist = model.joint_structure(4, 1);
        assert_eq!(wrist.rank(), 9);
        let (noisy, tau_noisy, _) = arm_data(2000, &[0.1; 5], 10);
        let torque: Vec<f64> = tau_noisy.iter().step_by(5).copied().collect();
        let fit = model.fit_joint(0, &noisy, &torque, 1).unwrap();
        assert!(
            (fit.noise_std_nm / 0.1 - 1.0).abs() < 0.05,
            "{}",
            fit.noise_std_nm
        );
        assert!(matches!(
            model.fit_joint(5, &noisy, &torque, 1),
            Err(FitError::Shape(_))
        ));
    }

    #[test]
    fn a_joint_that_never_moves_is_reported() {
        // The wrist's own friction columns are zero if it never moves.
        let model = arm_model(FrictionColumns::viscous_coulomb(0.02));
        let (motion, tau, _) = arm_data(200, &[0.01; 5], 8);
        let mut still = Motion::new(5);
        for k in 0..motion.len() {
            let mut q = motion.q(k).to_vec();
            let mut dq = motion.dq(k).to_vec();
            let mut ddq = motion.ddq(k).to_vec();
            (q[4], dq[4], ddq[4]) = (0.0, 0.0, 0.0);
            still.push(&q, &dq, &ddq);
        }
        let err = model.fit(&still, &tau).unwrap_err();
        assert!(matches!(err, FitError::NotExcited { .. }), "{err}");
        assert!(matches!(
            model.fit(&motion, &tau[1..]),
            Err(FitError::Shape(_))
        ));
    }

    #[test]
    fn relative_error_by_hand() {
        // Joint 1: errors 0.1 and -0.3 against 1 and 3: sqrt(0.1 / 10) = 0.1.
        // Joint 2: exact. Total: sqrt(0.1 / 30) = 0.057735.
        let e = relative_error(&[1.0, 2.0, 3.0, 4.0], &[1.1, 2.0, 2.7, 4.0], 2);
        assert!((e.per_joint[0] - 0.1).abs() < 1e-12 && e.per_joint[1] == 0.0);
        assert!((e.total - 0.057_735_03).abs() < 1e-8);
    }
}

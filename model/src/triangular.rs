//! Linear least squares `min |A x - b|` grown a block of rows at a time into its triangular
//! factor, so that `10^5` samples of a regressor never form the tall matrix `A`.
//!
//! The state is the upper-triangular `(n + 1) x (n + 1)` matrix
//!
//! ```text
//! T = [ R  c ]     Q^T [A b] = [T; 0]:  R x = c solves the problem so far,
//!     [ 0  r ]                          r is the norm of its residual.
//! ```
//!
//! A block of `k` new rows is folded in by Householder reflections of `[T; A_k b_k]`
//! (the structured update of LAPACK's `xTPQRT`): each reflector touches one row of `T` and
//! the `k` block rows, so a row costs about `2 n^2` flops, what forming the normal
//! equations `A^T A` would cost, but the condition number is not squared. With a designed
//! excitation `cond(A)` is ~100 and the normal equations would still leave 12 digits; a
//! recording from an ill-exciting run (`cond(A)` ~ 10^6) would leave 4, and the
//! orthogonal update costs nothing more, so it is the one used.
//!
//! Factors of separate problems combine exactly: pushing the rows of `T_1 w_1` and
//! `T_2 w_2` gives the factor of `[w_1 A_1; w_2 A_2]`, which is how the per-joint weights of
//! weighted least squares are applied after one pass over the data
//! ([`crate::base_params`]). Offline: these allocate once per factor.

use nalgebra::{DMatrix, DVector};

/// Rows buffered before they are folded into the factor.
const BLOCK_ROWS: usize = 256;

/// A least-squares problem accumulated into its triangular factor.
#[derive(Debug, Clone)]
pub struct TriangularFactor {
    unknowns: usize,
    /// `T`, `(n + 1)^2`, row-major.
    t: Vec<f64>,
    /// Buffered rows `[a b]`, column-major: column `c` is `block[c * BLOCK_ROWS..]`.
    block: Vec<f64>,
    buffered: usize,
    rows: usize,
}

impl TriangularFactor {
    /// The empty problem in `unknowns` unknowns.
    pub fn new(unknowns: usize) -> TriangularFactor {
        let w = unknowns + 1;
        TriangularFactor {
            unknowns,
            t: vec![0.0; w * w],
            block: vec![0.0; w * BLOCK_ROWS],
            buffered: 0,
            rows: 0,
        }
    }

    /// Number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// Rows pushed so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Adds the equation `a . x = b` (`a` has [`unknowns`](Self::unknowns) entries).
    pub fn push_row(&mut self, a: &[f64], b: f64) {
        let n = self.unknowns;
        for (c, value) in a[..n].iter().enumerate() {
            self.block[c * BLOCK_ROWS + self.buffered] = *value;
        }
        self.block[n * BLOCK_ROWS + self.buffered] = b;
        self.buffered += 1;
        self.rows += 1;
        if self.buffered == BLOCK_ROWS {
            self.fold();
        }
    }

    /// Adds every equation of `other`, each multiplied by `weight`: afterwards this factor
    /// solves the stacked problem `[this; weight * other]`. Both need the same unknowns.
    ///
    /// # Panics
    /// If the numbers of unknowns differ.
    pub fn push_factor(&mut self, other: &LeastSquaresFactor, weight: f64) {
        let n = self.unknowns;
        assert_eq!(n, other.r.nrows(), "factors of different problems");
        let mut row = vec![0.0; n];
        for i in 0..n {
            for (c, slot) in row.iter_mut().enumerate() {
                *slot = weight * other.r[(i, c)];
            }
            self.push_row(&row, weight * other.c[i]);
        }
        // The residual norm as the equation 0 . x = r.
        row.fill(0.0);
        self.push_row(&row, weight * other.residual_norm);
        // Those n + 1 equations stand for all of other's rows.
        self.rows += other.rows;
        self.rows -= n + 1;
    }

    /// Folds the buffered rows into `T` (Householder, see the module doc).
    fn fold(&mut self) {
        let n = self.unknowns;
        let w = n + 1;
        let m = self.buffered;
        let TriangularFactor { t, block, .. } = self;
        for c in 0..w {
            let (head, rest) = block.split_at_mut((c + 1) * BLOCK_ROWS);
            let x = &head[c * BLOCK_ROWS..c * BLOCK_ROWS + m];
            let x0 = t[c * w + c];
            let tail_sq: f64 = x.iter().map(|v| v * v).sum();
            if tail_sq == 0.0 {
                continue;
            }
            let norm = (x0 * x0 + tail_sq).sqrt();
            if c == n {
                // The right-hand side's residual: only its norm matters.
                t[c * w + c] = norm;
                break;
            }
            // Reflector v = [x0 - alpha; x] that maps [x0; x] to [alpha; 0].
            let alpha = if x0 >= 0.0 { -norm } else { norm };
            let v0 = x0 - alpha;
            let beta = 1.0 / (norm * (norm + x0.abs()));
            for d in c + 1..w {
                let col = &mut rest[(d - c - 1) * BLOCK_ROWS..(d - c - 1) * BLOCK_ROWS + m];
                let dot: f64 =
                    v0 * t[c * w + d] + x.iter().zip(col.iter()).map(|(a, b)| a * b).sum::<f64>();
                let s = beta * dot;
                t[c * w + d] -= s * v0;
                for (b, a) in col.iter_mut().zip(x) {
                    *b -= s * a;
                }
            }
            t[c * w + c] = alpha;
        }
        self.buffered = 0;
    }

    /// The factor of every row pushed.
    pub fn finish(mut self) -> LeastSquaresFactor {
        if self.buffered > 0 {
            self.fold();
        }
        let n = self.unknowns;
        let w = n + 1;
        LeastSquaresFactor {
            r: DMatrix::from_fn(n, n, |i, j| if j >= i { self.t[i * w + j] } else { 0.0 }),
            c: DVector::from_fn(n, |i, _| self.t[i * w + n]),
            residual_norm: self.t[n * w + n].abs(),
            rows: self.rows,
        }
    }
}

/// The triangular factor of a least-squares problem: `R x = c` solves it, and
/// `|A x - b|^2 = |R x - c|^2 + residual_norm^2` for every `x`.
#[derive(Debug, Clone, PartialEq)]
pub struct LeastSquaresFactor {
    /// `R`, `n x n` upper triangular (`A^T A = R^T R`).
    pub r: DMatrix<f64>,
    /// `c = (Q^T b)[..n]`.
    pub c: DVector<f64>,
    /// `min |A x - b|`.
    pub residual_norm: f64,
    /// Rows of `A`.
    pub rows: usize,
}

impl LeastSquaresFactor {
    /// `|A x - b|^2` at `x`, from the factor alone.
    pub fn residual_sq(&self, x: &DVector<f64>) -> f64 {
        (&self.r * x - &self.c).norm_squared() + self.residual_norm * self.residual_norm
    }

    /// The least-squares solution, `None` when `R` has a zero (relative to its largest
    /// diagonal entry, below `relative_tolerance`) on its diagonal: some unknown is not
    /// determined by the rows.
    pub fn solve(&self, relative_tolerance: f64) -> Option<DVector<f64>> {
        let largest = self.r.diagonal().amax();
        if largest == 0.0
            || self
                .r
                .diagonal()
                .iter()
                .any(|d| d.abs() <= relative_tolerance * largest)
        {
            return None;
        }
        self.r.solve_upper_triangular(&self.c)
    }

    /// Singular values of `A` (those of `R`), largest first.
    pub fn singular_values(&self) -> Vec<f64> {
        let mut s: Vec<f64> = self.r.clone().singular_values().iter().copied().collect();
        s.sort_by(|a, b| b.total_cmp(a));
        s
    }

    /// `cond(A) = sigma_max / sigma_min` (`001_39357a64c1087311.txt` eq. (10)); infinite
    /// for a rank-deficient `A`.
    pub fn condition_number(&self) -> f64 {
        let s = self.singular_values();
        match (s.first(), s.last()) {
            (Some(&max), Some(&min)) if min > 0.0 => max / min,
            _ => f64::INFINITY,
        }
    }

    /// `(A^T A)^-1 = R^-1 R^-T`, the covariance of the solution per unit noise variance;
    /// `None` for a singular `R`.
    pub fn inverse_gram(&self) -> Option<DMatrix<f64>> {
        let n = self.r.nrows();
        let r_inv = self.r.solve_upper_triangular(&DMatrix::identity(n, n))?;
        Some(&r_inv * r_inv.transpose())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::split_mix::SplitMix64;

    #[test]
    fn line_fit_by_hand() {
        // y = 1 + 2 t at t = 0, 1, 2, 3 with residuals +0.1, -0.1, -0.1, +0.1 (orthogonal to
        // both columns): the fit is exact (1, 2) and the residual norm is 0.2.
        let mut f = TriangularFactor::new(2);
        for (t, e) in [(0.0, 0.1), (1.0, -0.1), (2.0, -0.1), (3.0, 0.1)] {
            f.push_row(&[1.0, t], 1.0 + 2.0 * t + e);
        }
        let factor = f.finish();
        let x = factor.solve(1e-12).unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12,
            "{x}"
        );
        assert!((factor.residual_norm - 0.2).abs() < 1e-12);
        assert_eq!(factor.rows, 4);
        // A^T A = [4 6; 6 14]; its inverse is [14 -6; -6 4] / 20.
        let g = factor.inverse_gram().unwrap();
        assert!((g[(0, 0)] - 0.7).abs() < 1e-12 && (g[(0, 1)] + 0.3).abs() < 1e-12);
    }

    #[test]
    fn matches_a_dense_solve_across_blocks_and_combines() {
        let mut rng = SplitMix64::new(11);
        let (n, m) = (6, 1000);
        let a = DMatrix::from_fn(m, n, |_, _| rng.uniform(-1.0, 1.0));
        let x_true = DVector::from_fn(n, |i, _| i as f64 - 2.5);
        let noise = DVector::from_fn(m, |_, _| 0.01 * rng.gaussian());
        let b = &a * &x_true + &noise;
        // One factor over all rows, and two halves combined with weights 1.
        let mut whole = TriangularFactor::new(n);
        let mut first = TriangularFactor::new(n);
        let mut second = TriangularFactor::new(n);
        for i in 0..m {
            let row: Vec<f64> = a.row(i).iter().copied().collect();
            whole.push_row(&row, b[i]);
            if i < 600 {
                first.push_row(&row, b[i]);
            } else {
                second.push_row(&row, b[i]);
            }
        }
        let whole = whole.finish();
        let mut combined = TriangularFactor::new(n);
        combined.push_factor(&first.finish(), 1.0);
        combined.push_factor(&second.finish(), 1.0);
        let combined = combined.finish();
        assert_eq!(combined.rows, m);
        // The dense reference: normal equations are fine for this well-conditioned A.
        let x_ref = (a.transpose() * &a)
            .cholesky()
            .unwrap()
            .solve(&(a.transpose() * &b));
        let residual_ref = (&a * &x_ref - &b).norm();
        for f in [&whole, &combined] {
            let x = f.solve(1e-12).unwrap();
            assert!((&x - &x_ref).amax() < 1e-10, "{x} vs {x_ref}");
            assert!((f.residual_norm - residual_ref).abs() < 1e-10 * residual_ref);
            assert!((f.residual_sq(&x_true) - (&a * &x_true - &b).norm_squared()).abs() < 1e-9);
        }
        let s = whole.singular_values();
        let s_ref = a.singular_values();
        let (max_ref, min_ref) = (s_ref.max(), s_ref.min());
        assert!((s[0] - max_ref).abs() < 1e-9 * max_ref);
        assert!((whole.condition_number() - max_ref / min_ref).abs() < 1e-9 * max_ref / min_ref);
    }

    #[test]
    fn an_undetermined_unknown_is_refused() {
        let mut f = TriangularFactor::new(2);
        for t in 0..10 {
            f.push_row(&[t as f64, 0.0], 1.0);
        }
        let f = f.finish();
        assert!(f.solve(1e-12).is_none());
        assert!(f.condition_number().is_infinite());
    }
}

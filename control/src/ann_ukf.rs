//! Active neural network (ANN) control of 000_e3691d2c67c97e6f.txt sec. III: per axis, a
//! multilayer feedforward network (MFNN) is the hysteresis compensator, and an unscented
//! Kalman filter (UKF) estimates its weights and its approximation error `xi` on line.
//!
//! # Units
//!
//! The network and the filter run in the paper's units, so that the paper's `Q`, `R` and
//! `eta` (sec. IV-A) keep their meaning: the network's inputs are joint angles in **deg**,
//! its output (and `xi`) is a valve command in **V**. [`AnnUkfAxis`] works in deg and V;
//! [`AnnUkfLaw`] converts the SI joint angles (rad -> deg) and the command
//! (V -> Pa, `pressure_max_pa / command_max_v` = 0.06 MPa/V for a VPPM-6L, 0-10 V -> 0-0.6 MPa).
//! The command is clamped to `[0, u_max]` V before conversion.
//!
//! # State and noise covariances
//!
//! The state is `X = [A (3 x 7 = 21), B (7), xi]`, 29 entries (eq. (3)), with
//! `A[(i, j)]` (input `i`, hidden neuron `j`) at index `7 i + j`, `B[j]` at `21 + j` and `xi`
//! at 28. The paper's `Q = 0.001 diag(1 10 10 10 10 10 10 10 100)` has 9 entries for 29
//! states; we read it by groups: the first entry (1) is shared by all 21 hidden weights `A`,
//! the next seven (10) are the seven output weights `b_1..b_7`, the last (100) is `xi`. So
//! `Q = diag(0.001 I_21, 0.01 I_7, 0.1)` per 1 ms step, in 1/deg^2, V^2 and V^2.
//! `R = 1` V^2, `eta = u_max / theta_max = 10 V / 80 deg = 0.125` V/deg (eq. (8)).
//! The paper gives no initial covariance; we use `P_0 = diag(1 I_21, 1 I_7, 1)`.
//!
//! # Sigma points
//!
//! Julier's unscented transform with `kappa = 1`: `2n + 1` points `X`, `X +- sqrt((n + kappa) P)_i`
//! (eq. (4)), weights `W_0 = kappa / (n + kappa)`, `W_i = 1 / (2 (n + kappa))`, `W_c = W_m`.
//! All weights are positive, so the predicted measurement variance is a positive sum; they
//! add up to 1. The square root is the lower Cholesky factor. With `F = 1` (eq. (5)) the
//! prediction is exact (`P_{k|k-1} = P_{k-1|k-1} + Q`), so the sigma points for the update
//! (eq. (6)) are drawn from `P_{k|k-1}` (the paper's eq. (4)-(6) reuse the points drawn from
//! `P_{k-1|k-1}`; the difference is of order `Q`, and ours makes the update of a linear
//! direction exactly the linear Kalman update). The `2n + 1` points are never stored: each
//! pair `X +- L_i` is evaluated from the column `L_i` as it is used.
//!
//! # Initial weights
//!
//! The paper initialises all weights to 0. That point is a fixed point of any symmetric
//! sigma-point filter for this network: `f_NN(-A, -B) = f_NN(A, B)` (`tanh` is odd, the output
//! is a product of two odd factors), so the cross-covariance of the weights with the output
//! is exactly 0 and the weights would never move; only `xi` would learn. We therefore
//! initialise `B = 0` and `xi = 0` (so the first output is 0, as in the paper) and the hidden
//! weights `A` to a fixed, deterministic spread ([`AnnUkfConfig::spread_hidden_weights`]):
//! neuron `j` has slope 4 / 80 deg^-1 (split equally on `theta_d` and `theta_d_prev`) and
//! centre `80 (j + 0.5) / 7` deg. [`AnnUkfConfig::paper`] keeps the literal zero weights.
//!
//! # Robust default on the rig
//!
//! With the paper's `Q`, `R`, `eta` and `P_0 = I` the law oscillates between the end stops
//! of the simulated rig (`upper-limb-pam-3dof`: RMSE 13-35 deg per period, as does
//! `P_0`, `Q` scaled by 1e-4 alone: 10-30 deg from the third period on). The filter is, in
//! effect, an integrator of the error whose gain `S / (S + R) eta` per step (`S` the
//! predicted output variance) the covariances set; the paper's values give ~40 V/(deg s),
//! two orders above what a loop with ~0.1 s of valve and link lag tolerates.
//! [`AnnUkfConfig::rig_default`], the default of [`AnnUkfLaw`], keeps the structure, `R`,
//! `eta` and the ratios of `Q`, and adds, each documented at its field of [`AnnUkfConfig`]
//! and each off in [`AnnUkfConfig::paper`]: `Q` and `P_0` scaled to the loop
//! (`angle_scale_deg` for the hidden weights of the angle inputs), a ceiling on the diagonal
//! of `P` (no covariance windup), a leak of `xi` into the network, a bound on the error in
//! the innovation (start transient), a ceiling on the gain, and a rate neuron among the
//! initial hidden weights. `control/examples/ann_ukf_on_sim.rs` measures it against the PID.
//!
//! # Departures for safety, all documented at the item
//!
//! * Anti-windup: when the command is saturated and the innovation would push it further
//!   out, the measurement update is skipped (the prediction still runs).
//! * Numerics: `P` is symmetrised after each update; a failing Cholesky factorisation is
//!   retried with a jitter, then `P` is reset to `P_0` (counted in `numerical_resets`).
//! * A non-finite input or result keeps the previous command and latches a fault flag.

use exo_model::tanh::saturating_tanh;
use exo_rig::{AnnUkfSettings, HiddenInit, LawKind, MAX_JOINTS, Rig};
use nalgebra::{Cholesky, DMatrix, SMatrix, SVector};

use crate::law::{ControlLaw, LawInput, LawOutput, ParamSpec};

/// Inputs of the network: `theta_d`, `theta_d_prev` (deg), and the constant 1 (eq. (2)).
pub const INPUTS: usize = 3;
/// Hidden `tanh` neurons (sec. IV-A: seven).
pub const HIDDEN: usize = 7;
/// Network weights: `A` (3 x 7) and `B` (7).
pub const WEIGHTS: usize = INPUTS * HIDDEN + HIDDEN;
/// Filter states with the approximation error `xi` (eq. (3)): 29.
pub const STATES: usize = WEIGHTS + 1;
/// Filter states of the ablation without `xi`: 28.
pub const STATES_NO_XI: usize = WEIGHTS;
/// Index of the first output weight `b_1` in the state.
const B0: usize = INPUTS * HIDDEN;

/// Parameters of one axis, in the paper's units (deg in, V out, per 1 ms step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnnUkfConfig {
    /// Estimate and add the approximation error `xi` (eq. (3), (9)); `false` is the ablation
    /// of Fig. 11 (`ann-ukf-noxi`, 28 states).
    pub with_xi: bool,
    /// Process noise of each hidden weight `a_ij` per step (`Q`, eq. (5)), per unit of
    /// pre-activation: 1/deg^2 for the angle inputs when `angle_scale_deg` = 1.
    pub q_a: f64,
    /// Process noise of each output weight `b_j` per step, V^2.
    pub q_b: f64,
    /// Process noise of `xi` per step, V^2.
    pub q_xi: f64,
    /// Initial variance of each hidden weight (`P_0`), same unit as `q_a`.
    pub p0_a: f64,
    /// Initial variance of each output weight, V^2.
    pub p0_b: f64,
    /// Initial variance of `xi`, V^2.
    pub p0_xi: f64,
    /// Measurement noise variance `R`, V^2 (eq. (6)).
    pub r: f64,
    /// Innovation scale `eta = u_max / theta_max`, V/deg (eq. (8)).
    pub eta: f64,
    /// Largest command, V; the command is clamped to `[0, u_max]`.
    pub u_max: f64,
    /// Sigma-point spread `kappa` (eq. (4)), > -n; 1 here.
    pub kappa: f64,
    /// Initial hidden weights `A[i][j]` (input `i`, neuron `j`), 1/deg for the angle inputs and
    /// 1 for the constant input. `B` and `xi` always start at 0.
    pub initial_a: [[f64; HIDDEN]; INPUTS],
    /// Angle unit of the hidden weights' noise, deg (paper: 1, i.e. `Q`, `P_0` in 1/deg^2).
    ///
    /// Not in the paper. `q_a` and `p0_a` are read per unit of pre-activation change over
    /// `angle_scale_deg`: the variances of the weights of the two angle inputs are
    /// `q_a / angle_scale_deg^2` and `p0_a / angle_scale_deg^2`, those of the constant input
    /// `q_a` and `p0_a`. With the paper's 1 a 1/deg^2 variance on `a_1j` moves the
    /// pre-activation by +-80 over the 0-80 deg range, so every sigma point saturates `tanh`;
    /// with `angle_scale_deg = theta_max = 80` a unit variance means a unit of
    /// pre-activation over the whole range, as for the bias weight `a_3j`.
    pub angle_scale_deg: f64,
    /// Ceiling of the diagonal of `P` as a multiple of `P_0 + Q` (paper: infinite, none).
    ///
    /// Not in the paper. With `F = I` and `Q > 0`, `P` grows without bound in every direction
    /// the regressor does not excite (neurons saturated or inactive over the present angle
    /// range, the differential weights `a_1j - a_2j`): the covariance windup of recursive
    /// least squares. When the trajectory later reaches such a direction, the filter's gain
    /// there is far above what the loop tolerates. After each prediction and update, a
    /// diagonal entry above its ceiling is brought back to it by the congruence `P <- S P S`
    /// (`S` diagonal, `S_ii = sqrt(ceiling_i / P_ii)` where exceeded, 1 elsewhere), which
    /// keeps `P` symmetric positive definite and its correlations unchanged.
    pub p_ceiling: f64,
    /// Time constant of a leak of `xi` towards 0, steps (paper: infinite, no leak).
    ///
    /// Not in the paper. `xi` and the network are redundant for a constant offset: with
    /// `F = I` whatever `xi` holds at a reversal or a new angle stays there, and the network
    /// learns only the share of each correction its covariance gives it. A leak `F_xi =
    /// exp(-1 / xi_leak_steps)` towards the value a bumpless reset gave `xi` (0 from new; an
    /// affine `F`, so the prediction stays exact: `P <- F P F^T + Q`) hands the steady part of the command over to the weights, where it
    /// is remembered per angle, and leaves `xi` the transient error of sec. III-B ("especially
    /// in the very beginning of motion"; Fig. 12 shows `xi` decreasing as the weights converge).
    pub xi_leak_steps: f64,
    /// Bound of the tracking error the innovation is made of, deg (paper: infinite).
    ///
    /// Not in the paper. The innovation `eta (theta_d - theta)` is a surrogate measurement:
    /// the angle answers a command change only after the valve's delay and lag and the
    /// link's response (~0.1 s here), so a large error, e.g. at the start (reference at
    /// 17.5 deg, arm hanging at 0) or after a push, persists for ~100 steps after the command
    /// is already right, and an unbounded innovation integrates all of it into the weights
    /// (integrator windup, a large overshoot). The error is clipped to
    /// `+-innovation_max_deg` before scaling by `eta` (a Huber-type bounded-influence
    /// update): small errors, the ones the filter's Gaussian model is about, are used as they
    /// are.
    pub innovation_max_deg: f64,
    /// Ceiling of the command's change per step per degree of error, V/deg (paper: infinite).
    ///
    /// Not in the paper. A step's update changes the command by `(S / (S + R)) eta e`, where
    /// `S` is the predicted variance of the output (eq. (6) `P_Y - R`): the law is an
    /// integrator of the error whose gain `S / (S + R) eta / dt` the filter sets from `P`.
    /// The loop around it (valve delay and lag, the link, the muscle's steeper unloading
    /// branch) tolerates only a bounded integral gain; above it the loop oscillates, as the
    /// paper's `Q`, `R`, `P_0` do here. When `S / (S + R) eta` would exceed this ceiling, the
    /// update uses `R_eff = S (eta / gain_max - 1)` instead of `R`: a Kalman update with a
    /// larger measurement variance, so `P` stays symmetric positive definite and is reduced
    /// less, never more, than with `R`.
    pub gain_max_v_per_deg: f64,
}

impl AnnUkfConfig {
    /// The paper's parameters (sec. IV-A) with the literal zero initial weights. The weights
    /// never move from there (see the module documentation); only `xi` learns.
    pub fn paper(with_xi: bool) -> AnnUkfConfig {
        AnnUkfConfig {
            with_xi,
            q_a: 0.001,
            q_b: 0.01,
            q_xi: 0.1,
            p0_a: 1.0,
            p0_b: 1.0,
            p0_xi: 1.0,
            r: 1.0,
            eta: 10.0 / 80.0,
            u_max: 10.0,
            kappa: 1.0,
            initial_a: [[0.0; HIDDEN]; INPUTS],
            angle_scale_deg: 1.0,
            p_ceiling: f64::INFINITY,
            xi_leak_steps: f64::INFINITY,
            innovation_max_deg: f64::INFINITY,
            gain_max_v_per_deg: f64::INFINITY,
        }
    }

    /// The configuration a rig file's `[control.ann_ukf]` describes, with or without `xi`.
    pub fn from_settings(s: &AnnUkfSettings, with_xi: bool) -> AnnUkfConfig {
        AnnUkfConfig {
            with_xi,
            q_a: s.q_hidden,
            q_b: s.q_output_v2,
            q_xi: s.q_xi_v2,
            p0_a: s.p0_hidden,
            p0_b: s.p0_output_v2,
            p0_xi: s.p0_xi_v2,
            r: s.r_v2,
            eta: s.eta_v_per_deg,
            u_max: s.u_max_v,
            kappa: 1.0,
            initial_a: initial_hidden(s.initial_hidden),
            angle_scale_deg: s.angle_scale_deg,
            p_ceiling: s.p_ceiling,
            xi_leak_steps: s.xi_leak_steps,
            innovation_max_deg: s.innovation_max_deg,
            gain_max_v_per_deg: s.gain_max_v_per_deg,
        }
    }

    /// The paper's parameters with the hidden weights spread so that the network can learn:
    /// neuron `j` gets slope `s = 4 / 80` deg^-1 (half on `theta_d`, half on `theta_d_prev`)
    /// and centre `c_j = 80 (j + 0.5) / 7` deg, i.e. `a_1j = a_2j = s / 2`, `a_3j = -s c_j`.
    pub fn spread_hidden_weights(with_xi: bool) -> AnnUkfConfig {
        AnnUkfConfig {
            initial_a: initial_hidden(HiddenInit::Spread),
            ..AnnUkfConfig::paper(with_xi)
        }
    }

    /// The default of [`AnnUkfLaw`]: the paper's structure, `R`, `eta` and ratios of `Q`,
    /// made robust on the simulated 3-DOF rig (30 ms valve lag, 5 ms delay, coupled chain,
    /// braid hysteresis) and its +-30 % variations. Each departure is documented at its field:
    ///
    /// * `Q = 1e-4 Q_paper` (same ratios 1 : 10 : 100). With `F = I` the filter is an
    ///   integrator of the error; its gain in steady state is `~ sqrt(q / R) eta / dt`, for
    ///   `xi` `sqrt(0.1 / 1) 0.125 / 1 ms = 40 V/(deg s)` with the paper's `Q`: crossover
    ///   `~400 rad/s` on a `~10 deg/V` joint, far beyond a loop with ~0.1 s of lag. `1e-4`
    ///   gives `~0.4 V/(deg s)` for `xi`, twice the paper's PID `ki`.
    /// * `P_0`: `8e-3 V^2` for `b_j` and `xi` (the order of the steady state `sqrt(q R)`), and
    ///   `2e-4` per unit of pre-activation for `A` (`angle_scale_deg = 80`): the first
    ///   updates have the gain of the steady state rather than a 1000 times larger one.
    /// * `p_ceiling = 1`: `P <= P_0 + Q` on the diagonal (no covariance windup).
    /// * `xi_leak_steps = 2000` (2 s): the network, not `xi`, keeps the map.
    /// * `innovation_max_deg = 3`: bounded influence of the start transient's error.
    /// * `gain_max_v_per_deg = 0.002` (`2 V/(deg s)`): a guard, not active at these `Q`, `P_0`
    ///   on the rig (measured: no change of any RMSE), that keeps the gain bounded whatever
    ///   `set_param` does to `Q` and `R`.
    /// * Hidden weights: six neurons spread over 0-80 deg as in
    ///   [`Self::spread_hidden_weights`] (slope 4/80 deg^-1, centres `80 (j + 0.5) / 6` deg), and
    ///   one rate neuron `a_17 = -a_27 = 100` deg^-1, `a_37 = 0`: `tanh(100 (theta_d -
    ///   theta_d_prev))` (0.39 at the 3.9 deg/s of the 0.05 Hz sine). This is the "local
    ///   memory" of `theta_d_prev` of sec. III-A: with the position neurons' `a_1j = a_2j` the
    ///   1 ms difference (< 0.01 deg) would never reach the output, and the network could not
    ///   lead the valve's lag (~0.1 s). A sharp rate neuron (`k = 1000-4000`, a hysteresis
    ///   switch) was tried and rejected: it jumps the command at the triangle's corners
    ///   (RMSE ratio 0.80 instead of 0.50 against PID).
    pub fn rig_default(with_xi: bool) -> AnnUkfConfig {
        let theta_max_deg = 80.0;
        let initial_a = initial_hidden(HiddenInit::SpreadWithRate);
        AnnUkfConfig {
            with_xi,
            // Q = 1e-4 Q_paper (see above), written out so that a rig file can say it exactly.
            q_a: 1e-7,
            q_b: 1e-6,
            q_xi: 1e-5,
            p0_a: 2e-4,
            p0_b: 8e-3,
            p0_xi: 8e-3,
            r: 1.0,
            eta: 10.0 / 80.0,
            u_max: 10.0,
            kappa: 1.0,
            initial_a,
            angle_scale_deg: theta_max_deg,
            p_ceiling: 1.0,
            xi_leak_steps: 2000.0,
            innovation_max_deg: 3.0,
            gain_max_v_per_deg: 0.002,
        }
    }
}

/// Initial hidden weights `A[i][j]` (input `i`, neuron `j`) of `init` over the angle range
/// 0-80 deg (`theta_max` of 000_e3691d2c67c97e6f.txt sec. IV-A). A spread neuron `j` of `m`
/// has slope `s = 4 / 80` deg^-1, half on `theta_d` and half on `theta_d_prev`, and centre
/// `c_j = 80 (j + 0.5) / m` deg: `a_1j = a_2j = s / 2`, `a_3j = -s c_j`. The rate neuron is
/// `a_17 = -a_27 = 100` deg^-1, `a_37 = 0`.
fn initial_hidden(init: HiddenInit) -> [[f64; HIDDEN]; INPUTS] {
    let theta_max_deg = 80.0;
    let slope = 4.0 / theta_max_deg;
    let mut a = [[0.0; HIDDEN]; INPUTS];
    let spread = match init {
        HiddenInit::Zero => return a,
        HiddenInit::Spread => HIDDEN,
        HiddenInit::SpreadWithRate => HIDDEN - 1,
    };
    let [theta_d, theta_d_prev, one] = &mut a;
    for j in 0..spread {
        let centre = theta_max_deg * (j as f64 + 0.5) / spread as f64;
        theta_d[j] = slope / 2.0;
        theta_d_prev[j] = slope / 2.0;
        one[j] = -slope * centre;
    }
    if init == HiddenInit::SpreadWithRate {
        theta_d[HIDDEN - 1] = 100.0;
        theta_d_prev[HIDDEN - 1] = -100.0;
    }
    a
}

/// `tanh` activation of the hidden layer, eq. (1), from one `exp` (within 3e-16 of the
/// library's; ~300 evaluations per axis and step).
fn activation(z: f64) -> f64 {
    // 000_e3691d2c67c97e6f.txt eq. (1): h(x) = (e^x - e^-x) / (e^x + e^-x)
    saturating_tanh(z)
}

/// The UKF over `N` states (29 with `xi`, 28 without). `xi`, when present, is the last state.
#[derive(Debug, Clone)]
struct Ukf<const N: usize> {
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    p0: SVector<f64, N>,
    q: SVector<f64, N>,
    /// Ceiling of the diagonal of `P` ([`AnnUkfConfig::p_ceiling`]).
    p_max: SVector<f64, N>,
    /// `F` of `xi` per step ([`AnnUkfConfig::xi_leak_steps`]); 1 without a leak.
    xi_decay: f64,
    /// The value `xi` leaks towards, V: 0, or what a bumpless reset set it to.
    xi_rest: f64,
    kappa: f64,
    numerical_resets: u64,
    gain: SVector<f64, N>,
}

impl<const N: usize> Ukf<N> {
    const HAS_XI: bool = N > WEIGHTS;

    fn new(cfg: &AnnUkfConfig) -> Ukf<N> {
        let mut x = SVector::<f64, N>::zeros();
        for (i, row) in cfg.initial_a.iter().enumerate() {
            for (j, a) in row.iter().enumerate() {
                x[i * HIDDEN + j] = *a;
            }
        }
        let mut ukf = Ukf {
            x,
            p: SMatrix::zeros(),
            p0: SVector::zeros(),
            q: SVector::zeros(),
            p_max: SVector::zeros(),
            xi_decay: 1.0,
            xi_rest: 0.0,
            kappa: cfg.kappa,
            numerical_resets: 0,
            gain: SVector::zeros(),
        };
        ukf.configure(cfg);
        ukf.p = SMatrix::from_diagonal(&ukf.p0);
        ukf
    }

    /// Sets `Q` and `P_0` from `cfg` (the present `P` is kept).
    fn configure(&mut self, cfg: &AnnUkfConfig) {
        // 000_e3691d2c67c97e6f.txt sec. IV-A: Q = 0.001 diag(1 10 ... 10 100), read by groups
        // (A, b_1..b_7, xi).
        // The weights of the two angle inputs (rows 0 and 1 of A) per unit of pre-activation
        // over `angle_scale_deg` (AnnUkfConfig::angle_scale_deg).
        let angle = 1.0 / (cfg.angle_scale_deg * cfg.angle_scale_deg);
        for i in 0..N {
            let (q, p0) = if i < 2 * HIDDEN {
                (cfg.q_a * angle, cfg.p0_a * angle)
            } else if i < B0 {
                (cfg.q_a, cfg.p0_a)
            } else if i < WEIGHTS {
                (cfg.q_b, cfg.p0_b)
            } else {
                (cfg.q_xi, cfg.p0_xi)
            };
            self.q[i] = q;
            self.p0[i] = p0;
            self.p_max[i] = cfg.p_ceiling * (p0 + q);
        }
        self.xi_decay = if cfg.xi_leak_steps.is_finite() && cfg.xi_leak_steps > 0.0 {
            (-1.0 / cfg.xi_leak_steps).exp()
        } else {
            1.0
        };
        self.kappa = cfg.kappa;
    }

    fn xi(&self) -> f64 {
        if Self::HAS_XI { self.x[N - 1] } else { 0.0 }
    }

    /// `f_NN(x, A, B) + xi` at the mean, eq. (9).
    fn output(&self, input: &[f64; INPUTS]) -> f64 {
        nn(input, &self.x) + self.xi()
    }

    /// Prediction, eq. (5): `F = 1` for the weights, `F_xi` (1, or the leak of
    /// [`AnnUkfConfig::xi_leak_steps`]) for `xi`; `P <- F P F^T + Q`, then the ceiling of
    /// [`AnnUkfConfig::p_ceiling`].
    fn predict(&mut self) {
        // 000_e3691d2c67c97e6f.txt eq. (5) with F = 1: the unscented transform of the
        // identity (of any linear F) is exact, P_{k|k-1} = F P_{k-1|k-1} F^T + Q.
        if Self::HAS_XI && self.xi_decay != 1.0 {
            let f = self.xi_decay;
            self.x[N - 1] = self.xi_rest + f * (self.x[N - 1] - self.xi_rest);
            for i in 0..N {
                self.p[(i, N - 1)] *= f;
                self.p[(N - 1, i)] *= f;
            }
        }
        for i in 0..N {
            self.p[(i, i)] += self.q[i];
        }
        self.apply_ceiling();
    }

    /// `P <- S P S` with `S_ii = sqrt(p_max_i / P_ii)` where `P_ii > p_max_i`, else 1
    /// ([`AnnUkfConfig::p_ceiling`]): a congruence, so `P` stays symmetric positive definite.
    fn apply_ceiling(&mut self) {
        let mut scale = [1.0; N];
        let mut any = false;
        for (i, s) in scale.iter_mut().enumerate() {
            let p = self.p[(i, i)];
            if p > self.p_max[i] {
                *s = (self.p_max[i] / p).sqrt();
                any = true;
            }
        }
        if !any {
            return;
        }
        for c in 0..N {
            for r in 0..N {
                self.p[(r, c)] *= scale[r] * scale[c];
            }
        }
        // Exactly on the ceiling (the product above can be off by an ulp).
        for (i, s) in scale.iter().enumerate() {
            if *s != 1.0 {
                self.p[(i, i)] = self.p_max[i];
            }
        }
    }

    /// Lower Cholesky factor of `(n + kappa) P`, with a jitter retry and a reset of `P`.
    fn sigma_root(&mut self) -> SMatrix<f64, N, N> {
        let scale = N as f64 + self.kappa;
        if let Some(c) = Cholesky::new(self.p * scale) {
            return c.unpack();
        }
        let mean_diag = (self.p.trace() / N as f64).abs().max(1e-12);
        let jitter = 1e-9 * mean_diag;
        for i in 0..N {
            self.p[(i, i)] += jitter;
        }
        if let Some(c) = Cholesky::new(self.p * scale) {
            return c.unpack();
        }
        self.numerical_resets += 1;
        self.p = SMatrix::from_diagonal(&(self.p0 + self.q));
        let mut l = SMatrix::<f64, N, N>::zeros();
        for i in 0..N {
            l[(i, i)] = (scale * self.p[(i, i)]).sqrt();
        }
        l
    }

    /// Measurement update with the innovation `innovation_v` (V), eq. (6)-(8).
    /// Returns false (and leaves the state as it was, `P` reset) on a non-finite result.
    fn update(
        &mut self,
        input: &[f64; INPUTS],
        innovation_v: f64,
        r: f64,
        eta: f64,
        gain_max: f64,
    ) -> bool {
        // 000_e3691d2c67c97e6f.txt eq. (4): sigma points X, X +- sqrt((n + kappa) P)_i.
        let l = self.sigma_root();
        let scale = N as f64 + self.kappa;
        let w0 = self.kappa / scale;
        let wi = 0.5 / scale;

        // Pre-activations and hidden outputs at the mean.
        let mut z = [0.0; HIDDEN];
        let mut h0 = [0.0; HIDDEN];
        for j in 0..HIDDEN {
            z[j] = (0..INPUTS).map(|i| input[i] * self.x[i * HIDDEN + j]).sum();
            h0[j] = activation(z[j]);
        }
        let xi = self.xi();
        let y0: f64 = (0..HIDDEN).map(|j| self.x[B0 + j] * h0[j]).sum::<f64>() + xi;

        // 000_e3691d2c67c97e6f.txt eq. (6): Upsilon = f_NN(x, A(m), B(m)) + xi(m) per point.
        let mut y_plus = [0.0; N];
        let mut y_minus = [0.0; N];
        for c in 0..N {
            let col = l.column(c);
            let (mut yp, mut ym) = if Self::HAS_XI {
                (xi + col[N - 1], xi - col[N - 1])
            } else {
                (0.0, 0.0)
            };
            // L is lower triangular: columns past the hidden weights leave `A` alone.
            if c < B0 {
                for j in 0..HIDDEN {
                    let d: f64 = (0..INPUTS).map(|i| input[i] * col[i * HIDDEN + j]).sum();
                    let b = self.x[B0 + j];
                    let db = col[B0 + j];
                    // Above the diagonal the column is zero: neuron j's weights unmoved.
                    let (hp, hm) = if d == 0.0 {
                        (h0[j], h0[j])
                    } else {
                        (activation(z[j] + d), activation(z[j] - d))
                    };
                    yp += (b + db) * hp;
                    ym += (b - db) * hm;
                }
            } else {
                for j in 0..HIDDEN {
                    let b = self.x[B0 + j];
                    let db = col[B0 + j];
                    yp += (b + db) * h0[j];
                    ym += (b - db) * h0[j];
                }
            }
            y_plus[c] = yp;
            y_minus[c] = ym;
        }
        let y_mean = w0 * y0 + wi * (0..N).map(|c| y_plus[c] + y_minus[c]).sum::<f64>();
        // S = P_Y - R, the predicted variance of the output.
        let mut s = w0 * (y0 - y_mean).powi(2);
        let mut p_xy = SVector::<f64, N>::zeros();
        for c in 0..N {
            s += wi * ((y_plus[c] - y_mean).powi(2) + (y_minus[c] - y_mean).powi(2));
            // The deviations of the pair are +L_c and -L_c (the mean of the points is X).
            p_xy.axpy(wi * (y_plus[c] - y_minus[c]), &l.column(c), 1.0);
        }
        // AnnUkfConfig::gain_max_v_per_deg: S / (S + R_eff) eta <= gain_max.
        let r = if gain_max.is_finite() && eta > gain_max && gain_max > 0.0 {
            r.max(s * (eta / gain_max - 1.0))
        } else {
            r
        };
        let p_y = s + r;
        if !(p_y.is_finite() && p_y > 0.0 && all_finite(p_xy.as_slice())) {
            self.numerical_resets += 1;
            self.p = SMatrix::from_diagonal(&(self.p0 + self.q));
            return false;
        }
        // 000_e3691d2c67c97e6f.txt eq. (6): K = P_XY P_Y^-1; eq. (8): X += K eta (theta_d - theta);
        // eq. (6): P = P_X - K P_XY^T.
        let previous = self.x;
        self.gain = p_xy / p_y;
        self.x.axpy(innovation_v, &self.gain, 1.0);
        self.p.ger(-1.0 / p_y, &p_xy, &p_xy, 1.0);
        symmetrise(&mut self.p);
        if !all_finite(self.x.as_slice()) || !all_finite(self.p.as_slice()) {
            self.x = previous;
            self.numerical_resets += 1;
            self.p = SMatrix::from_diagonal(&(self.p0 + self.q));
            return false;
        }
        true
    }
}

/// `f_NN(x, A, B) = sum_j B_j h(sum_i x_i A_ij)`, eq. (2), from the first 28 entries of `w`.
fn nn<const N: usize>(input: &[f64; INPUTS], w: &SVector<f64, N>) -> f64 {
    // 000_e3691d2c67c97e6f.txt eq. (2)
    (0..HIDDEN)
        .map(|j| {
            let z: f64 = (0..INPUTS).map(|i| input[i] * w[i * HIDDEN + j]).sum();
            w[B0 + j] * activation(z)
        })
        .sum()
}

/// Whether every value is finite: `v * 0` is 0 for a finite `v` and NaN otherwise, and the
/// sum of them vectorises.
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(0.0, |sum, v| sum + v * 0.0) == 0.0
}

/// `P = (P + P^T) / 2`, in place.
fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in 0..i {
            let m = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = m;
            p[(j, i)] = m;
        }
    }
}

#[derive(Debug, Clone)]
#[allow(
    clippy::large_enum_variant,
    reason = "both variants are ~7 KB; boxing would allocate"
)]
enum Filter {
    WithXi(Ukf<STATES>),
    NoXi(Ukf<STATES_NO_XI>),
}

/// Dispatches `$body` on the filter variant with `$u` bound to the `Ukf`.
macro_rules! with_ukf {
    ($filter:expr, $u:ident => $body:expr) => {
        match $filter {
            Filter::WithXi($u) => $body,
            Filter::NoXi($u) => $body,
        }
    };
}

/// One axis of the active neural network controller (000_e3691d2c67c97e6f.txt sec. III-B),
/// in the paper's units: angles in deg, command in V.
///
/// Each [`AnnUkfAxis::step`]: predict (`P += Q`, eq. (5)), update the weights and `xi` with
/// the innovation `eta (theta_d - theta)` (eq. (6)-(8)), output
/// `U = f_NN(x, A, B) + xi` (eq. (9)) clamped to `[0, u_max]`, where
/// `x = [theta_d, theta_d_prev, 1]` is built from the reference of this step and of the
/// previous one (the regressor of eq. (6) and (9)). No allocation.
#[derive(Debug, Clone)]
pub struct AnnUkfAxis {
    cfg: AnnUkfConfig,
    filter: Filter,
    /// Output bias, V: 0 except after a bumpless reset of the ablation without `xi`.
    bias_v: f64,
    theta_d_prev_deg: f64,
    started: bool,
    output_v: f64,
    unclamped_v: f64,
    fault: bool,
}

impl AnnUkfAxis {
    /// A new axis with configuration `cfg`; the first output is 0 V.
    pub fn new(cfg: AnnUkfConfig) -> AnnUkfAxis {
        let filter = if cfg.with_xi {
            Filter::WithXi(Ukf::new(&cfg))
        } else {
            Filter::NoXi(Ukf::new(&cfg))
        };
        AnnUkfAxis {
            cfg,
            filter,
            bias_v: 0.0,
            theta_d_prev_deg: 0.0,
            started: false,
            output_v: 0.0,
            unclamped_v: 0.0,
            fault: false,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &AnnUkfConfig {
        &self.cfg
    }

    /// Replaces the parameters (noise covariances, `eta`, `u_max`, `kappa`) from the next step;
    /// the estimated weights, `xi` and `P` are kept. `with_xi` and `initial_a` are ignored.
    pub fn set_config(&mut self, cfg: AnnUkfConfig) {
        self.cfg = AnnUkfConfig {
            with_xi: self.cfg.with_xi,
            initial_a: self.cfg.initial_a,
            ..cfg
        };
        let cfg = self.cfg;
        with_ukf!(&mut self.filter, u => u.configure(&cfg));
    }

    /// Bumpless start at reference `theta_d_deg` (deg) with `effort_now_v` (V) applied: `xi`
    /// (or, without `xi`, a fixed output bias) is set so that the network's output at
    /// `x = [theta_d, theta_d, 1]` equals `effort_now_v` (clamped to `[0, u_max]`). Weights and
    /// `P` are kept. The first step then adds only its own Kalman correction
    /// `K_xi eta (theta_d - theta)` (0 when the error is 0). Clears the fault flag.
    pub fn reset(&mut self, theta_d_deg: f64, effort_now_v: f64) {
        let effort = if effort_now_v.is_finite() {
            effort_now_v.clamp(0.0, self.cfg.u_max)
        } else {
            0.0
        };
        let theta_d = if theta_d_deg.is_finite() {
            theta_d_deg
        } else {
            0.0
        };
        let input = [theta_d, theta_d, 1.0];
        match &mut self.filter {
            Filter::WithXi(u) => {
                let nn_v = nn(&input, &u.x);
                u.x[STATES - 1] = effort - nn_v;
                // The leak (AnnUkfConfig::xi_leak_steps) pulls towards this value, so the
                // transfer stays bumpless after the first step too.
                u.xi_rest = effort - nn_v;
                self.bias_v = 0.0;
            }
            Filter::NoXi(u) => self.bias_v = effort - nn(&input, &u.x),
        }
        self.theta_d_prev_deg = theta_d;
        self.started = true;
        self.output_v = effort;
        self.unclamped_v = effort;
        self.fault = false;
    }

    /// One 1 ms step (the paper's `Q` is per step) with reference `theta_d_deg` and measured
    /// angle `theta_deg` (deg); returns the command, V, in `[0, u_max]`.
    ///
    /// A non-finite input or result leaves the previous command and latches [`Self::fault`].
    pub fn step(&mut self, theta_d_deg: f64, theta_deg: f64) -> f64 {
        if !(theta_d_deg.is_finite() && theta_deg.is_finite()) {
            self.fault = true;
            return self.output_v;
        }
        if !self.started {
            self.theta_d_prev_deg = theta_d_deg;
            self.started = true;
        }
        let input = [theta_d_deg, self.theta_d_prev_deg, 1.0];
        // 000_e3691d2c67c97e6f.txt eq. (7)-(8): innovation eta (theta_d - theta), in V.
        let error_deg = (theta_d_deg - theta_deg)
            .clamp(-self.cfg.innovation_max_deg, self.cfg.innovation_max_deg);
        let innovation_v = self.cfg.eta * error_deg;
        // Anti-windup (not in the paper): no update that pushes a saturated command further.
        let winding_up = (self.unclamped_v >= self.cfg.u_max && innovation_v > 0.0)
            || (self.unclamped_v <= 0.0 && innovation_v < 0.0);
        let (r, eta, gain_max) = (self.cfg.r, self.cfg.eta, self.cfg.gain_max_v_per_deg);
        let (ok, u) = with_ukf!(&mut self.filter, f => {
            f.predict();
            let ok = winding_up || f.update(&input, innovation_v, r, eta, gain_max);
            // 000_e3691d2c67c97e6f.txt eq. (9): U = f_NN(x, A_k|k, B_k|k) + xi_k|k.
            (ok, f.output(&input))
        });
        let u = u + self.bias_v;
        self.theta_d_prev_deg = theta_d_deg;
        if !ok || !u.is_finite() {
            self.fault = true;
            return self.output_v;
        }
        self.unclamped_v = u;
        self.output_v = u.clamp(0.0, self.cfg.u_max);
        self.output_v
    }

    /// The last command, V.
    pub fn output(&self) -> f64 {
        self.output_v
    }

    /// Whether a non-finite input or result was met since the last [`Self::reset`] (latched).
    pub fn fault(&self) -> bool {
        self.fault
    }

    /// How often `P` had to be reset to `P_0 + Q` (failed Cholesky or non-finite update).
    pub fn numerical_resets(&self) -> u64 {
        with_ukf!(&self.filter, u => u.numerical_resets)
    }

    /// The state estimate `[A (21, row-major by input, 1/deg or 1), B (7, V), xi (V)]`
    /// (28 entries without `xi`).
    pub fn state(&self) -> &[f64] {
        with_ukf!(&self.filter, u => u.x.as_slice())
    }

    /// The last Kalman gain `K` (eq. (6)), per V of innovation, same layout as [`Self::state`].
    pub fn gain(&self) -> &[f64] {
        with_ukf!(&self.filter, u => u.gain.as_slice())
    }

    /// Estimated approximation error `xi`, V (0 without `xi`).
    pub fn xi(&self) -> f64 {
        with_ukf!(&self.filter, u => u.xi())
    }

    /// The network's output `f_NN([theta_d, theta_d_prev, 1], A, B)`, V, without `xi` (eq. (2)).
    pub fn network_output(&self, theta_d_deg: f64, theta_d_prev_deg: f64) -> f64 {
        let input = [theta_d_deg, theta_d_prev_deg, 1.0];
        with_ukf!(&self.filter, u => nn(&input, &u.x))
    }

    /// A copy of the state covariance `P` (V^2, 1/deg^2 and mixed). Allocates: diagnostics
    /// only, not for the control loop.
    pub fn covariance(&self) -> DMatrix<f64> {
        with_ukf!(&self.filter, u => DMatrix::from_column_slice(u.p.nrows(), u.p.ncols(), u.p.as_slice()))
    }
}

/// The ANN law's tunable parameters (the same for every joint), in the paper's units.
/// Index order as in [`AnnUkfLaw::param`].
pub const ANN_UKF_PARAMS: [ParamSpec; 6] = [
    ParamSpec {
        name: "q_a",
        unit: "1/deg^2",
        min: 0.0,
        max: 1e6,
    },
    ParamSpec {
        name: "q_b",
        unit: "V^2",
        min: 0.0,
        max: 1e6,
    },
    ParamSpec {
        name: "q_xi",
        unit: "V^2",
        min: 0.0,
        max: 1e6,
    },
    ParamSpec {
        name: "r",
        unit: "V^2",
        min: 1e-9,
        max: 1e6,
    },
    ParamSpec {
        name: "eta",
        unit: "V/deg",
        min: 0.0,
        max: 1e3,
    },
    ParamSpec {
        name: "u_max",
        unit: "V",
        min: 1e-3,
        max: 10.0,
    },
];

/// The active neural network law: one [`AnnUkfAxis`] per joint. Angles are converted
/// rad -> deg for the network, the command V -> effort with each joint's
/// `pressure_max_pa / command_max_v` (60000 Pa/V for a VPPM-6L: 10 V -> 0.6 MPa), then clamped
/// to the actuator's range. Valve joints only: [`crate::build_law`] refuses other rigs
/// ([`LawKind::unmet_need`]).
///
/// The modes `ann-ukf` and `ann-ukf-noxi` ([`ControlLaw`]); the parameters come from the rig
/// file's `[control.ann_ukf]`.
#[derive(Debug, Clone)]
pub struct AnnUkfLaw {
    axes: [AnnUkfAxis; MAX_JOINTS],
    effort_per_v: [f64; MAX_JOINTS],
    effort_range: [(f64, f64); MAX_JOINTS],
    joint_count: usize,
}

impl AnnUkfLaw {
    /// One axis per joint of `rig`, with the rig file's `[control.ann_ukf]` (the paper's
    /// values where it says nothing), with or without `xi`.
    pub fn new(rig: &Rig, with_xi: bool) -> AnnUkfLaw {
        AnnUkfLaw::with_config(
            rig,
            AnnUkfConfig::from_settings(&rig.control.ann_ukf, with_xi),
        )
    }

    /// One axis per joint of `rig`, all with `cfg`.
    pub fn with_config(rig: &Rig, cfg: AnnUkfConfig) -> AnnUkfLaw {
        let axes = std::array::from_fn(|_| AnnUkfAxis::new(cfg));
        let mut effort_per_v = [0.0; MAX_JOINTS];
        let mut effort_range = [(0.0, 0.0); MAX_JOINTS];
        for (j, joint) in rig.joints.iter().enumerate().take(MAX_JOINTS) {
            effort_per_v[j] = joint
                .actuator
                .valve()
                .map_or(0.0, |v| v.pressure_max_pa / v.command_max_v);
            effort_range[j] = joint.actuator.effort_range();
        }
        AnnUkfLaw {
            axes,
            effort_per_v,
            effort_range,
            joint_count: rig.joints.len().min(MAX_JOINTS),
        }
    }

    /// The axis of `joint`.
    pub fn axis(&self, joint: usize) -> &AnnUkfAxis {
        &self.axes[joint]
    }
}

impl ControlLaw for AnnUkfLaw {
    fn kind(&self) -> LawKind {
        if self.axes[0].config().with_xi {
            LawKind::AnnUkf
        } else {
            LawKind::AnnUkfNoXi
        }
    }

    /// Bumpless start: each axis continues from `effort_now`.
    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        for j in 0..self.joint_count.min(input.joint_count) {
            let v = effort_now.effort[j] / self.effort_per_v[j];
            self.axes[j].reset(input.reference[j].q_rad.to_degrees(), v);
        }
    }

    /// One control period. Allocation-free. The filter's noise is per step; the paper's
    /// values are for a 1 ms period.
    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        for j in 0..self.joint_count.min(input.joint_count) {
            let v = self.axes[j].step(
                input.reference[j].q_rad.to_degrees(),
                input.state[j].q_rad.to_degrees(),
            );
            let (min, max) = self.effort_range[j];
            output.effort[j] = (v * self.effort_per_v[j]).clamp(min, max);
        }
    }

    /// Whether any joint's axis has its fault flag up ([`AnnUkfAxis::fault`]: a non-finite
    /// input or result; the axis then keeps its previous command).
    fn fault(&self) -> bool {
        self.axes[..self.joint_count].iter().any(AnnUkfAxis::fault)
    }

    fn fault_joint(&self) -> Option<usize> {
        self.axes[..self.joint_count]
            .iter()
            .position(AnnUkfAxis::fault)
    }

    /// Value of parameter `param` (index into [`ANN_UKF_PARAMS`]) of `joint`.
    fn param(&self, joint: usize, param: usize) -> f64 {
        let c = self.axes[joint].config();
        match param {
            0 => c.q_a,
            1 => c.q_b,
            2 => c.q_xi,
            3 => c.r,
            4 => c.eta,
            _ => c.u_max,
        }
    }

    /// Sets parameter `param` of `joint` (the caller has checked [`ParamSpec::allows`]).
    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        let mut c = *self.axes[joint].config();
        match param {
            0 => c.q_a = value,
            1 => c.q_b = value,
            2 => c.q_xi = value,
            3 => c.r = value,
            4 => c.eta = value,
            _ => c.u_max = value,
        }
        self.axes[joint].set_config(c);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_points_reproduce_mean_and_covariance() {
        // A full (non-diagonal) SPD covariance: P = M M^T / 29 + 0.1 I.
        let mut ukf = Ukf::<STATES>::new(&AnnUkfConfig::spread_hidden_weights(true));
        let m = SMatrix::<f64, STATES, STATES>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
        ukf.p = m * m.transpose() / 29.0 + SMatrix::identity() * 0.1;
        let p = ukf.p;
        let l = ukf.sigma_root();
        let scale = STATES as f64 + ukf.kappa;
        let (w0, wi) = (ukf.kappa / scale, 0.5 / scale);
        // Weights sum to 1.
        assert!((w0 + 2.0 * STATES as f64 * wi - 1.0).abs() < 1e-15);
        // Mean and covariance of the points (eq. (4)).
        let mut mean = ukf.x * w0;
        let mut cov = SMatrix::<f64, STATES, STATES>::zeros();
        for c in 0..STATES {
            let col = l.column(c);
            mean += (ukf.x + col) * wi + (ukf.x - col) * wi;
            cov += col * col.transpose() * (2.0 * wi);
        }
        assert!((mean - ukf.x).amax() < 1e-12);
        assert!((cov - p).amax() < 1e-12 * p.amax());
        // The unscented transform of a linear y = c^T X is exact: mean c^T X, variance c^T P c.
        let cvec = SVector::<f64, STATES>::from_fn(|i, _| (i as f64 * 0.37).sin());
        let y = |x: &SVector<f64, STATES>| cvec.dot(x);
        let mut y_mean = w0 * y(&ukf.x);
        for c in 0..STATES {
            y_mean += wi * (y(&(ukf.x + l.column(c))) + y(&(ukf.x - l.column(c))));
        }
        let mut y_var = w0 * (y(&ukf.x) - y_mean).powi(2);
        for c in 0..STATES {
            y_var += wi * (y(&(ukf.x + l.column(c))) - y_mean).powi(2);
            y_var += wi * (y(&(ukf.x - l.column(c))) - y_mean).powi(2);
        }
        assert!((y_mean - y(&ukf.x)).abs() < 1e-12);
        let exact = (cvec.transpose() * p * cvec)[0];
        assert!((y_var - exact).abs() < 1e-10 * exact, "{y_var} vs {exact}");
        assert_eq!(ukf.numerical_resets, 0);
    }

    #[test]
    fn zero_weights_first_step_is_the_scalar_kalman_update_of_xi() {
        // With A = B = 0 the network outputs 0 and the measurement is linear in xi alone, so
        // the UKF must give exactly the linear Kalman update of xi:
        //   P^- = p0 + q = 1 + 0.1 = 1.1, P_Y = P^- + R = 2.1, K = 1.1 / 2.1,
        //   xi = K eta e = (1.1 / 2.1) * 0.125 V/deg * 4 deg = 0.2619047619... V,
        //   P_xi = P^- - K P^- = 1.1 * 1 / 2.1 = 0.5238095238... V^2.
        let mut axis = AnnUkfAxis::new(AnnUkfConfig::paper(true));
        assert_eq!(axis.network_output(20.0, 20.0), 0.0);
        let u = axis.step(20.0, 16.0);
        let xi = 1.1 / 2.1 * 0.125 * 4.0;
        assert!((u - xi).abs() < 1e-15, "u = {u}, by hand {xi}");
        assert!((axis.xi() - xi).abs() < 1e-15);
        assert!((axis.gain()[STATES - 1] - 1.1 / 2.1).abs() < 1e-15);
        let p = axis.covariance();
        assert!((p[(STATES - 1, STATES - 1)] - 1.1 / 2.1).abs() < 1e-15);
        // The weights did not move and their variance only gained Q.
        assert!(axis.state()[..WEIGHTS].iter().all(|w| *w == 0.0));
        assert!((p[(0, 0)] - 1.001).abs() < 1e-15);
        assert!((p[(B0, B0)] - 1.01).abs() < 1e-15);
        assert_eq!(p[(0, STATES - 1)], 0.0);
    }

    #[test]
    fn zero_weights_are_a_fixed_point() {
        // f_NN(-A, -B) = f_NN(A, B): from zero weights no symmetric sigma-point filter moves
        // them, whatever the innovations (the reason for `spread_hidden_weights`).
        let mut axis = AnnUkfAxis::new(AnnUkfConfig::paper(true));
        for k in 0..500 {
            axis.step(10.0 + k as f64 * 0.01, 5.0 + (k % 7) as f64);
        }
        assert!(axis.state()[..WEIGHTS].iter().all(|w| *w == 0.0));
        assert!(axis.xi() != 0.0);
        // With spread hidden weights the output weights learn from the first step.
        let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(true));
        assert_eq!(axis.step(20.0, 20.0), 0.0);
        axis.step(20.0, 16.0);
        assert!(axis.state()[B0..WEIGHTS].iter().any(|b| *b != 0.0));
    }

    #[test]
    fn failing_cholesky_resets_p_and_counts() {
        let mut ukf = Ukf::<STATES_NO_XI>::new(&AnnUkfConfig::spread_hidden_weights(false));
        ukf.p[(3, 3)] = -1.0;
        let l = ukf.sigma_root();
        assert_eq!(ukf.numerical_resets, 1);
        assert_eq!(ukf.p[(3, 3)], 1.0 + 0.001);
        let scale = STATES_NO_XI as f64 + ukf.kappa;
        assert!((l[(3, 3)] - (scale * 1.001f64).sqrt()).abs() < 1e-12);
        // A barely indefinite P is rescued by the jitter without a reset.
        let mut ukf = Ukf::<STATES>::new(&AnnUkfConfig::spread_hidden_weights(true));
        ukf.p[(0, 0)] = 0.0;
        ukf.sigma_root();
        assert_eq!(ukf.numerical_resets, 0);
        assert!(ukf.p[(0, 0)] > 0.0);
    }

    #[test]
    fn ceiling_is_a_congruence_onto_p0_plus_q() {
        let cfg = AnnUkfConfig {
            p_ceiling: 1.0,
            ..AnnUkfConfig::paper(true)
        };
        let mut ukf = Ukf::<STATES>::new(&cfg);
        // Correlated 2x2 block on (0, 28): variances 4 and 0.5, covariance 0.6.
        ukf.p[(0, 0)] = 4.0;
        ukf.p[(STATES - 1, STATES - 1)] = 0.5;
        ukf.p[(0, STATES - 1)] = 0.6;
        ukf.p[(STATES - 1, 0)] = 0.6;
        let before = ukf.p;
        ukf.predict();
        // P_00 = 4.001 > 1.001: scaled by s = sqrt(1.001 / 4.001); P_xi = 0.6 < 1.1: kept.
        let s0 = (1.001f64 / 4.001).sqrt();
        assert_eq!(ukf.p[(0, 0)], 1.001);
        assert!((ukf.p[(STATES - 1, STATES - 1)] - 0.6).abs() < 1e-15);
        assert!((ukf.p[(0, STATES - 1)] - 0.6 * s0).abs() < 1e-15);
        assert_eq!(ukf.p[(0, STATES - 1)], ukf.p[(STATES - 1, 0)]);
        // The correlation coefficient is unchanged: 0.6 / sqrt(4.001 * 0.6).
        let rho = |p: &SMatrix<f64, STATES, STATES>| {
            p[(0, STATES - 1)] / (p[(0, 0)] * p[(STATES - 1, STATES - 1)]).sqrt()
        };
        let mut predicted = before;
        predicted[(0, 0)] += 0.001;
        predicted[(STATES - 1, STATES - 1)] += 0.1;
        assert!((rho(&ukf.p) - rho(&predicted)).abs() < 1e-14);
        // Untouched entries stay as they were.
        assert_eq!(ukf.p[(1, 1)], 1.001);
        assert!(Cholesky::new(ukf.p).is_some());
    }

    #[test]
    fn xi_leak_is_a_linear_prediction() {
        let cfg = AnnUkfConfig {
            xi_leak_steps: 1000.0,
            ..AnnUkfConfig::paper(true)
        };
        let mut ukf = Ukf::<STATES>::new(&cfg);
        ukf.x[STATES - 1] = 2.0;
        ukf.p[(0, STATES - 1)] = 0.3;
        ukf.p[(STATES - 1, 0)] = 0.3;
        ukf.predict();
        let f = (-1e-3f64).exp();
        assert!((ukf.x[STATES - 1] - 2.0 * f).abs() < 1e-15);
        // P <- F P F^T + Q: f^2 * 1 + 0.1 on xi, f * 0.3 across, weights untouched.
        assert!((ukf.p[(STATES - 1, STATES - 1)] - (f * f + 0.1)).abs() < 1e-15);
        assert!((ukf.p[(0, STATES - 1)] - 0.3 * f).abs() < 1e-15);
        assert_eq!(ukf.p[(0, 0)], 1.001);
        // Without xi there is nothing to leak.
        let mut ukf = Ukf::<STATES_NO_XI>::new(&cfg);
        ukf.predict();
        assert_eq!(ukf.p[(B0, B0)], 1.01);
    }

    #[test]
    fn innovation_bound_and_gain_ceiling_on_the_scalar_xi_update() {
        // Zero weights: the update is the scalar Kalman update of xi (see above),
        // S = P^- = 1.1 V^2, R = 1 V^2.
        // A 4 deg error clipped to 2 deg: xi = (1.1 / 2.1) 0.125 V/deg 2 deg.
        let mut axis = AnnUkfAxis::new(AnnUkfConfig {
            innovation_max_deg: 2.0,
            ..AnnUkfConfig::paper(true)
        });
        let u = axis.step(20.0, 16.0);
        assert!((u - 1.1 / 2.1 * 0.125 * 2.0).abs() < 1e-15, "{u}");
        // Gain ceiling 0.01 V/deg: R_eff = 1.1 (0.125 / 0.01 - 1) = 12.65 V^2,
        // K = 1.1 / 13.75 = 0.08, so the command moves by exactly 0.01 V/deg * 4 deg.
        let mut axis = AnnUkfAxis::new(AnnUkfConfig {
            gain_max_v_per_deg: 0.01,
            ..AnnUkfConfig::paper(true)
        });
        let u = axis.step(20.0, 16.0);
        assert!((u - 0.04).abs() < 1e-15, "{u}");
        assert!((axis.gain()[STATES - 1] - 0.08).abs() < 1e-15);
        // P_xi = 1.1 - 1.1^2 / 13.75 = 1.012: reduced less than with R (0.5238).
        let p = axis.covariance();
        assert!((p[(STATES - 1, STATES - 1)] - (1.1 - 1.1 * 1.1 / 13.75)).abs() < 1e-14);
        // A ceiling above the filter's own gain changes nothing: 0.125 * 1.1 / 2.1 = 0.0655.
        let mut axis = AnnUkfAxis::new(AnnUkfConfig {
            gain_max_v_per_deg: 0.07,
            ..AnnUkfConfig::paper(true)
        });
        assert!((axis.step(20.0, 16.0) - 1.1 / 2.1 * 0.125 * 4.0).abs() < 1e-15);
    }

    #[test]
    fn rig_default_scales_the_angle_weights_and_starts_at_zero() {
        let cfg = AnnUkfConfig::rig_default(true);
        let ukf = Ukf::<STATES>::new(&cfg);
        // P_0 + Q ceiling per group: angle rows / 80^2, the bias row as is.
        let angle = 1.0 / 6400.0;
        assert!((ukf.p[(0, 0)] - 2e-4 * angle).abs() < 1e-20);
        assert!((ukf.p[(HIDDEN, HIDDEN)] - 2e-4 * angle).abs() < 1e-20);
        assert_eq!(ukf.p[(2 * HIDDEN, 2 * HIDDEN)], 2e-4);
        assert_eq!(ukf.p[(B0, B0)], 8e-3);
        assert_eq!(ukf.p[(STATES - 1, STATES - 1)], 8e-3);
        assert!((ukf.q[0] - 1e-7 * angle).abs() < 1e-22);
        assert!((ukf.q[STATES - 1] - 1e-5).abs() < 1e-20);
        assert!((ukf.p_max[B0] - (8e-3 + 1e-6)).abs() < 1e-18);
        // The rate neuron sees the 1 ms difference; the output starts at 0 V.
        let a = &cfg.initial_a;
        assert_eq!((a[0][HIDDEN - 1], a[1][HIDDEN - 1]), (100.0, -100.0));
        let mut axis = AnnUkfAxis::new(cfg);
        assert_eq!(axis.step(20.0, 20.0), 0.0);
        // The first correction of a 2 deg error: a small positive command, far below the
        // paper's (0.0655 V/deg), inside the gain ceiling 0.002 V/deg.
        let u = axis.step(20.0, 18.0);
        assert!(u > 0.0 && u <= 0.002 * 2.0 + 1e-12, "{u}");
    }

    #[test]
    fn no_xi_reset_uses_an_output_bias() {
        let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(false));
        assert_eq!(axis.state().len(), STATES_NO_XI);
        axis.reset(20.0, 3.0);
        let u = axis.step(20.0, 20.0);
        assert!((u - 3.0).abs() < 1e-12, "u = {u}");
        assert_eq!(axis.xi(), 0.0);
    }
}

//! Excitation trajectories for identification: finite Fourier series per joint
//! (`001_39357a64c1087311.txt` eq. (8)) within the limits of eq. (9), optimised for a small
//! condition number of the stacked base regressor (eq. (7), (10)).
//!
//! ```text
//! q_i(t)   = q_i0 + sum_{l=1..L} a_il / (l w_f) sin(l w_f t) - b_il / (l w_f) cos(l w_f t)
//! dq_i(t)  = sum a_il cos(l w_f t) + b_il sin(l w_f t)
//! ddq_i(t) = sum l w_f (-a_il sin(l w_f t) + b_il cos(l w_f t))
//! ```
//!
//! **Start and end at rest (eq. (9)).** The series has the period `T = 2 pi / w_f`, so the
//! state at `t_f = T` is the state at `t_0 = 0` and three equations at `t = 0` suffice:
//!
//! ```text
//! dq_i(0)  = sum_l a_il = 0             ->  a_i1 = -sum_{l>=2} a_il
//! ddq_i(0) = w_f sum_l l b_il = 0       ->  b_i1 = -sum_{l>=2} l b_il
//! q_i(0)   = q_i0 - sum_l b_il / (l w_f) = q_start   ->  q_i0 = q_start + sum_l b_il / (l w_f)
//! ```
//!
//! The free coefficients are `a_il, b_il` for `l = 2..L` (`2 (L - 1)` per joint; order 1
//! cannot move at all). `q_start` generalises eq. (9)'s `q = 0` to the pose the rig starts
//! from; every trajectory here satisfies the equalities exactly.
//!
//! **Limits.** `q_i - q_start` is linear and homogeneous in the coefficients, so each joint's
//! coefficients are scaled to the largest factor that keeps position, velocity and
//! acceleration within their limits on a grid of `40 L` points per period (0.99 of it: the
//! grid can miss a peak of the highest harmonic by `1 - cos(pi / 40)` = 0.3 %); the final
//! trajectory is checked again on a grid ten times finer and scaled down if it overshoots
//! there. Every candidate is therefore feasible, and the optimiser searches only the shape.
//!
//! **Optimisation.** The objective is `log cond` of the base regressor
//! ([`BaseModel`]) stacked over `samples_per_period` instants of one period. It is
//! non-smooth where the extreme singular values cross, so the search is derivative-free
//! and deterministic for a seed: `restarts` random shapes (standard normal coefficients),
//! then a (1+1) evolution strategy with the 1/5 success rule (Rechenberg) from the best
//! three, sharing the rest of an `evaluations` budget.

use crate::base_params::BaseModel;
use crate::motion::Motion;
use crate::split_mix::SplitMix64;

/// Limits and start of one joint for the excitation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBounds {
    /// Where the trajectory starts and ends, rad (within `min_rad..=max_rad`).
    pub start_rad: f64,
    /// Lowest position, rad.
    pub min_rad: f64,
    /// Highest position, rad.
    pub max_rad: f64,
    /// Largest speed, rad/s.
    pub max_velocity_rad_s: f64,
    /// Largest acceleration magnitude, rad/s^2.
    pub max_acceleration_rad_s2: f64,
}

/// What to design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcitationSettings {
    /// Harmonics per joint, `L` (>= 2; 001 uses 5 to identify, 3 to validate).
    pub order: usize,
    /// Fundamental frequency `w_f / 2 pi`, Hz.
    pub base_frequency_hz: f64,
    /// Seed of the random restarts and of the local search.
    pub seed: u64,
    /// Random shapes tried first.
    pub restarts: usize,
    /// Objective evaluations in all (restarts included).
    pub evaluations: usize,
    /// Instants per period the condition number is computed on.
    pub samples_per_period: usize,
}

impl Default for ExcitationSettings {
    /// Order 5 at 0.1 Hz, seed 1, 40 restarts, 2000 evaluations, 80 instants per period.
    fn default() -> Self {
        ExcitationSettings {
            order: 5,
            base_frequency_hz: 0.1,
            seed: 1,
            restarts: 40,
            evaluations: 2000,
            samples_per_period: 80,
        }
    }
}

/// The Fourier coefficients of one joint (eq. (8)).
#[derive(Debug, Clone, PartialEq)]
pub struct FourierJoint {
    /// `q_i0`, rad.
    pub q0_rad: f64,
    /// `a_il`, `l = 1..L`, rad/s.
    pub a: Vec<f64>,
    /// `b_il`, `l = 1..L`, rad/s.
    pub b: Vec<f64>,
}

/// A finite Fourier series trajectory of every joint (eq. (8)).
#[derive(Debug, Clone, PartialEq)]
pub struct FourierTrajectory {
    /// `w_f`, rad/s.
    pub base_frequency_rad_s: f64,
    /// One series per joint.
    pub joints: Vec<FourierJoint>,
}

/// Extreme values of one joint over a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointExtremes {
    /// Lowest position, rad.
    pub min_rad: f64,
    /// Highest position, rad.
    pub max_rad: f64,
    /// Largest speed, rad/s.
    pub max_velocity_rad_s: f64,
    /// Largest acceleration magnitude, rad/s^2.
    pub max_acceleration_rad_s2: f64,
}

impl FourierTrajectory {
    /// Harmonics per joint.
    pub fn order(&self) -> usize {
        self.joints.first().map_or(0, |j| j.a.len())
    }

    /// The period `2 pi / w_f`, s.
    pub fn period_s(&self) -> f64 {
        core::f64::consts::TAU / self.base_frequency_rad_s
    }

    /// `(q, dq, ddq)` of `joint` at `t_s`: rad, rad/s, rad/s^2.
    pub fn at(&self, joint: usize, t_s: f64) -> (f64, f64, f64) {
        let j = &self.joints[joint];
        let w = self.base_frequency_rad_s;
        let (mut q, mut dq, mut ddq) = (j.q0_rad, 0.0, 0.0);
        for (l, (a, b)) in j.a.iter().zip(&j.b).enumerate() {
            let lw = (l + 1) as f64 * w;
            let (s, c) = (lw * t_s).sin_cos();
            q += (a * s - b * c) / lw;
            dq += a * c + b * s;
            ddq += lw * (b * c - a * s);
        }
        (q, dq, ddq)
    }

    /// Samples at `sample_hz` from `t = 0` through `duration_s` (both ends included when
    /// `duration_s` is a whole number of sample periods).
    pub fn motion(&self, sample_hz: f64, duration_s: f64) -> Motion {
        let n = self.joints.len();
        let count = (duration_s * sample_hz + 1e-9).floor() as usize + 1;
        let mut m = Motion::new(n);
        let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for k in 0..count {
            let t = k as f64 / sample_hz;
            for j in 0..n {
                (q[j], dq[j], ddq[j]) = self.at(j, t);
            }
            m.push(&q, &dq, &ddq);
        }
        m
    }

    /// Extremes of every joint over `grid` evenly spaced instants of one period.
    pub fn extremes(&self, grid: usize) -> Vec<JointExtremes> {
        let period = self.period_s();
        (0..self.joints.len())
            .map(|j| {
                let mut e = JointExtremes {
                    min_rad: f64::INFINITY,
                    max_rad: f64::NEG_INFINITY,
                    max_velocity_rad_s: 0.0,
                    max_acceleration_rad_s2: 0.0,
                };
                for k in 0..grid {
                    let (q, dq, ddq) = self.at(j, period * k as f64 / grid as f64);
                    e.min_rad = e.min_rad.min(q);
                    e.max_rad = e.max_rad.max(q);
                    e.max_velocity_rad_s = e.max_velocity_rad_s.max(dq.abs());
                    e.max_acceleration_rad_s2 = e.max_acceleration_rad_s2.max(ddq.abs());
                }
                e
            })
            .collect()
    }
}

/// A designed excitation.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// The trajectory.
    pub trajectory: FourierTrajectory,
    /// `cond` of the base regressor over `samples_per_period` instants of it.
    pub condition_number: f64,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

/// Why no excitation was designed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExcitationError {
    /// Order below 2: the rest conditions leave no free coefficient.
    #[error("order {0}: at least 2 harmonics are needed to start and end at rest")]
    OrderTooLow(usize),
    /// A base frequency that is not positive and finite.
    #[error("base frequency {0} Hz is not positive")]
    BadFrequency(f64),
    /// Bounds that do not match the model or leave no room.
    #[error("{0}")]
    Bounds(String),
}

/// The fixed sine and cosine tables of a grid of instants over one period.
struct Grid {
    /// `sin(l w t_k)`, `cos(l w t_k)`: `[k * order + (l - 1)]`.
    sin: Vec<f64>,
    cos: Vec<f64>,
    points: usize,
}

impl Grid {
    fn new(order: usize, points: usize) -> Grid {
        let mut sin = Vec::with_capacity(order * points);
        let mut cos = Vec::with_capacity(order * points);
        for k in 0..points {
            for l in 1..=order {
                let (s, c) = (core::f64::consts::TAU * (l * k) as f64 / points as f64).sin_cos();
                sin.push(s);
                cos.push(c);
            }
        }
        Grid { sin, cos, points }
    }
}

/// The design problem: model, bounds and the grids.
struct Problem<'a> {
    model: &'a BaseModel,
    bounds: &'a [JointBounds],
    order: usize,
    w: f64,
    limits: Grid,
    samples: Grid,
}

/// Safety factor on the grid-found scale (see the module doc).
const SCALE_MARGIN: f64 = 0.99;

impl Problem<'_> {
    /// Free coefficients per joint.
    fn free(&self) -> usize {
        2 * (self.order - 1)
    }

    /// The feasible trajectory of the free vector `x` (each joint scaled to its limits).
    fn trajectory(&self, x: &[f64]) -> FourierTrajectory {
        let joints = self
            .bounds
            .iter()
            .zip(x.chunks(self.free()))
            .map(|(bounds, free)| {
                let (a, b) = rest_coefficients(free, self.order);
                let scale = self.scale(bounds, &a, &b);
                let a: Vec<f64> = a.iter().map(|v| v * scale).collect();
                let b: Vec<f64> = b.iter().map(|v| v * scale).collect();
                FourierJoint {
                    q0_rad: bounds.start_rad + q0_offset(&b, self.w),
                    a,
                    b,
                }
            })
            .collect();
        FourierTrajectory {
            base_frequency_rad_s: self.w,
            joints,
        }
    }

    /// The largest factor on `(a, b)` that keeps the joint within `bounds` on the limits
    /// grid, times [`SCALE_MARGIN`].
    fn scale(&self, bounds: &JointBounds, a: &[f64], b: &[f64]) -> f64 {
        let (mut up, mut down, mut v, mut acc) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        let g = &self.limits;
        for k in 0..g.points {
            let (mut q, mut dq, mut ddq) = (0.0, 0.0, 0.0);
            for l in 0..self.order {
                let (s, c) = (g.sin[k * self.order + l], g.cos[k * self.order + l]);
                let lw = (l + 1) as f64 * self.w;
                // q - q_start = sum a/(lw) sin + b/(lw) (1 - cos)
                q += (a[l] * s + b[l] * (1.0 - c)) / lw;
                dq += a[l] * c + b[l] * s;
                ddq += lw * (b[l] * c - a[l] * s);
            }
            up = up.max(q);
            down = down.max(-q);
            v = v.max(dq.abs());
            acc = acc.max(ddq.abs());
        }
        let ratio = |room: f64, need: f64| {
            if need > 0.0 {
                room / need
            } else {
                f64::INFINITY
            }
        };
        let s = ratio(bounds.max_rad - bounds.start_rad, up)
            .min(ratio(bounds.start_rad - bounds.min_rad, down))
            .min(ratio(bounds.max_velocity_rad_s, v))
            .min(ratio(bounds.max_acceleration_rad_s2, acc));
        if s.is_finite() { SCALE_MARGIN * s } else { 0.0 }
    }

    /// `log cond` of the base regressor over the sample grid of the trajectory of `x`.
    fn objective(&self, x: &[f64]) -> f64 {
        let trajectory = self.trajectory(x);
        let motion = sample_grid(&trajectory, &self.samples);
        let cond = self.model.condition_number(&motion);
        if cond.is_finite() { cond.ln() } else { 1e3 }
    }
}

/// The full coefficients `(a, b)` of one joint of order `order` from its free ones
/// (`a_l, b_l` for `l = 2..L`), with `a_1` and `b_1` set by the rest conditions at `t = 0`.
fn rest_coefficients(free: &[f64], order: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![0.0; order];
    let mut b = vec![0.0; order];
    a[1..].copy_from_slice(&free[..order - 1]);
    b[1..].copy_from_slice(&free[order - 1..2 * (order - 1)]);
    a[0] = -a[1..].iter().sum::<f64>();
    b[0] = -b[1..]
        .iter()
        .enumerate()
        .map(|(i, v)| (i + 2) as f64 * v)
        .sum::<f64>();
    (a, b)
}

/// `sum_l b_l / (l w)`: what `q0` must add to the start for `q(0) = q_start`.
fn q0_offset(b: &[f64], w: f64) -> f64 {
    b.iter()
        .enumerate()
        .map(|(l, v)| v / ((l + 1) as f64 * w))
        .sum()
}

/// The trajectory at the instants of `grid`.
fn sample_grid(trajectory: &FourierTrajectory, grid: &Grid) -> Motion {
    let n = trajectory.joints.len();
    let order = trajectory.order();
    let w = trajectory.base_frequency_rad_s;
    let mut m = Motion::new(n);
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for k in 0..grid.points {
        for (j, joint) in trajectory.joints.iter().enumerate() {
            let (mut qj, mut dqj, mut ddqj) = (joint.q0_rad, 0.0, 0.0);
            for l in 0..order {
                let (s, c) = (grid.sin[k * order + l], grid.cos[k * order + l]);
                let lw = (l + 1) as f64 * w;
                qj += (joint.a[l] * s - joint.b[l] * c) / lw;
                dqj += joint.a[l] * c + joint.b[l] * s;
                ddqj += lw * (joint.b[l] * c - joint.a[l] * s);
            }
            (q[j], dq[j], ddq[j]) = (qj, dqj, ddqj);
        }
        m.push(&q, &dq, &ddq);
    }
    m
}

/// Designs the excitation of `settings` for the joints of `model` within `bounds` (one
/// per joint), minimising the condition number (see the module doc).
///
/// # Errors
/// [`ExcitationError`] for an order below 2, a bad frequency, or bounds that do not match
/// the joints or do not contain their start.
pub fn design(
    model: &BaseModel,
    bounds: &[JointBounds],
    settings: &ExcitationSettings,
) -> Result<Excitation, ExcitationError> {
    if settings.order < 2 {
        return Err(ExcitationError::OrderTooLow(settings.order));
    }
    let f = settings.base_frequency_hz;
    if !(f > 0.0 && f.is_finite()) {
        return Err(ExcitationError::BadFrequency(f));
    }
    if bounds.len() != model.joints() {
        return Err(ExcitationError::Bounds(format!(
            "{} joint bounds for {} joints",
            bounds.len(),
            model.joints()
        )));
    }
    for (j, b) in bounds.iter().enumerate() {
        let ordered = b.min_rad <= b.start_rad && b.start_rad <= b.max_rad;
        if !(ordered && b.max_velocity_rad_s > 0.0 && b.max_acceleration_rad_s2 > 0.0) {
            return Err(ExcitationError::Bounds(format!(
                "joint {}: start {} rad must lie in {}..{} rad and the velocity and \
                 acceleration limits must be positive",
                j + 1,
                b.start_rad,
                b.min_rad,
                b.max_rad
            )));
        }
    }
    let order = settings.order;
    let problem = Problem {
        model,
        bounds,
        order,
        w: core::f64::consts::TAU * f,
        limits: Grid::new(order, 40 * order),
        samples: Grid::new(order, settings.samples_per_period.max(2 * order + 1)),
    };
    let dim = problem.free() * bounds.len();
    let mut rng = SplitMix64::new(settings.seed);
    let mut evaluations = 0;

    // Random restarts: keep the best three.
    let mut starts: Vec<(f64, Vec<f64>)> = Vec::new();
    for _ in 0..settings.restarts.max(1) {
        let x: Vec<f64> = (0..dim).map(|_| rng.gaussian()).collect();
        let value = problem.objective(&x);
        evaluations += 1;
        starts.push((value, x));
    }
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    starts.truncate(3);

    // (1+1)-ES from each, the step relative to the shape's RMS coefficient; a search that
    // converges early leaves its budget to the next.
    let mut best = starts[0].clone();
    let count = starts.len();
    for (i, (mut value, mut x)) in starts.into_iter().enumerate() {
        let budget = settings.evaluations.saturating_sub(evaluations) / (count - i);
        let mut sigma = 0.3;
        for _ in 0..budget {
            let rms = (x.iter().map(|v| v * v).sum::<f64>() / dim as f64)
                .sqrt()
                .max(1e-12);
            let y: Vec<f64> = x.iter().map(|v| v + sigma * rms * rng.gaussian()).collect();
            let candidate = problem.objective(&y);
            evaluations += 1;
            if candidate < value {
                (value, x) = (candidate, y);
                sigma *= 1.5;
            } else {
                // Success rate 1/5 keeps sigma steady: 1.5 * (1.5^-1/4)^4 = 1.
                sigma *= 1.5_f64.powf(-0.25);
            }
            if sigma < 1e-4 {
                break;
            }
        }
        if value < best.0 {
            best = (value, x);
        }
    }

    let mut trajectory = problem.trajectory(&best.1);
    clamp_to_bounds(&mut trajectory, bounds, 400 * order);
    let condition_number = model.condition_number(&sample_grid(&trajectory, &problem.samples));
    Ok(Excitation {
        trajectory,
        condition_number,
        evaluations,
    })
}

/// Scales down any joint of `trajectory` that leaves `bounds` on a `grid`-point check.
fn clamp_to_bounds(trajectory: &mut FourierTrajectory, bounds: &[JointBounds], grid: usize) {
    let extremes = trajectory.extremes(grid);
    let w = trajectory.base_frequency_rad_s;
    for ((joint, e), b) in trajectory.joints.iter_mut().zip(extremes).zip(bounds) {
        let over = |have: f64, room: f64| {
            if have > room && have > 0.0 {
                room / have
            } else {
                1.0
            }
        };
        let s = over(e.max_rad - b.start_rad, b.max_rad - b.start_rad)
            .min(over(b.start_rad - e.min_rad, b.start_rad - b.min_rad))
            .min(over(e.max_velocity_rad_s, b.max_velocity_rad_s))
            .min(over(e.max_acceleration_rad_s2, b.max_acceleration_rad_s2));
        if s < 1.0 {
            for v in joint.a.iter_mut().chain(joint.b.iter_mut()) {
                *v *= s;
            }
            joint.q0_rad = b.start_rad + q0_offset(&joint.b, w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::any_chain::AnyChain;
    use crate::regressor::{FrictionColumns, Regressor};
    use crate::rigs;

    /// The BK-Gait leg (2 joints) with viscous and Coulomb columns: 10 base parameters.
    fn leg() -> BaseModel {
        let c = rigs::bk_gait_leg();
        let chain = AnyChain::new(&c.links, &c.base_rotation, &c.gravity_m_s2).unwrap();
        BaseModel::new(
            Regressor::new(chain, FrictionColumns::viscous_coulomb(0.02)),
            1,
        )
    }

    fn bounds() -> Vec<JointBounds> {
        vec![
            JointBounds {
                start_rad: -1.2,
                min_rad: -2.0,
                max_rad: -0.5,
                max_velocity_rad_s: 1.5,
                max_acceleration_rad_s2: 5.0,
            },
            JointBounds {
                start_rad: 0.3,
                min_rad: 0.0,
                max_rad: 1.5,
                max_velocity_rad_s: 2.0,
                max_acceleration_rad_s2: 8.0,
            },
        ]
    }

    fn settings(evaluations: usize, seed: u64) -> ExcitationSettings {
        ExcitationSettings {
            order: 4,
            base_frequency_hz: 0.25,
            seed,
            restarts: 20,
            evaluations,
            samples_per_period: 60,
        }
    }

    #[test]
    fn rest_conditions_by_hand() {
        // Order 2, a_2 = 1, b_2 = 0.5: a_1 = -1, b_1 = -2 * 0.5 = -1, so dq(0) = -1 + 1 = 0
        // and ddq(0) = w (1 * -1 + 2 * 0.5) = 0; q0 = q_start + (-1 / w + 0.5 / (2 w)).
        let (a, b) = rest_coefficients(&[1.0, 0.5], 2);
        assert_eq!(
            (a.as_slice(), b.as_slice()),
            ([-1.0, 1.0].as_slice(), [-1.0, 0.5].as_slice())
        );
        let w = 2.0;
        let t = FourierTrajectory {
            base_frequency_rad_s: w,
            joints: vec![FourierJoint {
                q0_rad: 0.7 + q0_offset(&b, w),
                a,
                b,
            }],
        };
        assert!((q0_offset(&t.joints[0].b, w) + 0.375).abs() < 1e-15);
        for time in [0.0, t.period_s(), 3.0 * t.period_s()] {
            let (q, dq, ddq) = t.at(0, time);
            assert!((q - 0.7).abs() < 1e-12 && dq.abs() < 1e-12 && ddq.abs() < 1e-12);
        }
        // Mid-period it moves: at t = T / 4 (w t = pi / 2), q - q_start =
        // -1/2 sin(pi/2) - 1/2 (1 - cos(pi/2)) + 1/4 sin(pi) + 0.5/4 (1 - cos pi)
        // = -0.5 - 0.5 + 0 + 0.25 = -0.75.
        let (q, _, _) = t.at(0, t.period_s() / 4.0);
        assert!((q - 0.7 + 0.75).abs() < 1e-12, "{q}");
    }

    #[test]
    fn a_design_starts_and_ends_at_rest_within_its_limits() {
        let model = leg();
        let b = bounds();
        let e = design(&model, &b, &settings(600, 3)).unwrap();
        let t = &e.trajectory;
        assert_eq!(t.order(), 4);
        assert!((t.period_s() - 4.0).abs() < 1e-12);
        for (j, bound) in b.iter().enumerate() {
            for time in [0.0, t.period_s()] {
                let (q, dq, ddq) = t.at(j, time);
                assert!(
                    (q - bound.start_rad).abs() < 1e-12,
                    "joint {j} at {time}: q {q}"
                );
                assert!(
                    dq.abs() < 1e-12 && ddq.abs() < 1e-11,
                    "joint {j}: {dq} {ddq}"
                );
            }
        }
        for (e, bound) in t.extremes(20_000).iter().zip(&b) {
            assert!(e.min_rad >= bound.min_rad - 1e-9 && e.max_rad <= bound.max_rad + 1e-9);
            assert!(e.max_velocity_rad_s <= bound.max_velocity_rad_s + 1e-9);
            assert!(e.max_acceleration_rad_s2 <= bound.max_acceleration_rad_s2 + 1e-9);
            // The scaling makes one limit of each joint active (within the 1 % margin).
            let used = ((e.max_rad - bound.start_rad) / (bound.max_rad - bound.start_rad))
                .max((bound.start_rad - e.min_rad) / (bound.start_rad - bound.min_rad))
                .max(e.max_velocity_rad_s / bound.max_velocity_rad_s)
                .max(e.max_acceleration_rad_s2 / bound.max_acceleration_rad_s2);
            assert!(used > 0.98, "{used}");
        }
        // The reported condition number is the model's on the same instants.
        let dense = t.motion(100.0, t.period_s());
        let cond = model.condition_number(&dense);
        println!(
            "leg excitation: cond {:.2} on the grid, {cond:.2} at 100 Hz",
            e.condition_number
        );
        assert!((cond / e.condition_number - 1.0).abs() < 0.1);
    }

    #[test]
    fn the_local_search_lowers_the_condition_number_and_the_seed_fixes_the_result() {
        let model = leg();
        let b = bounds();
        let restarts_only = design(&model, &b, &settings(20, 3)).unwrap();
        let searched = design(&model, &b, &settings(600, 3)).unwrap();
        println!(
            "cond after 20 random shapes {:.2}, after {} evaluations {:.2}",
            restarts_only.condition_number, searched.evaluations, searched.condition_number
        );
        assert_eq!(restarts_only.evaluations, 20);
        assert!(searched.condition_number < 0.9 * restarts_only.condition_number);
        let again = design(&model, &b, &settings(600, 3)).unwrap();
        assert_eq!(again, searched);
        let other = design(&model, &b, &settings(600, 4)).unwrap();
        assert_ne!(other.trajectory, searched.trajectory);
    }

    #[test]
    fn bad_designs_are_refused() {
        let model = leg();
        let b = bounds();
        let order_one = ExcitationSettings {
            order: 1,
            ..settings(10, 1)
        };
        assert_eq!(
            design(&model, &b, &order_one),
            Err(ExcitationError::OrderTooLow(1))
        );
        let stopped = ExcitationSettings {
            base_frequency_hz: 0.0,
            ..settings(10, 1)
        };
        assert!(matches!(
            design(&model, &b, &stopped),
            Err(ExcitationError::BadFrequency(_))
        ));
        assert!(matches!(
            design(&model, &b[..1], &settings(10, 1)),
            Err(ExcitationError::Bounds(_))
        ));
        let mut outside = bounds();
        outside[1].start_rad = 2.0;
        assert!(matches!(
            design(&model, &outside, &settings(10, 1)),
            Err(ExcitationError::Bounds(_))
        ));
    }
}

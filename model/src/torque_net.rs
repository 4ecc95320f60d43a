//! The joint-torque network of 002_c170167d71e28068.txt sec. 3.2: per joint a 3-4-1
//! network, logsig hidden units and a linear output, `M = w2 . logsig(W1 x + b1) + b2`, that
//! maps the joint's motion `x = (q, dq, ddq)` to the torque that moves it; and its training
//! by Levenberg-Marquardt on free motion ("the learning method is the back-propagation
//! method Levenberg Marquardt", "MSE" objective).
//!
//! The weights work on the units the published ones imply (deg, deg/s, deg/s^2; N m), see
//! [`TorqueNetWeights`]. Training works on standardised inputs and output, which keeps the
//! logsig units out of saturation whatever the units, and folds the scaling back into the
//! weights it returns.

use exo_rig::TorqueNetWeights;
use nalgebra::DMatrix;

use crate::lm::{LeastSquares, LmError, LmSettings, levenberg_marquardt};
use crate::split_mix::SplitMix64;

fn logsig(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// The network's inputs for a motion given in SI: `(q, dq, ddq)` in deg, deg/s, deg/s^2.
pub fn inputs(q_rad: f64, dq_rad_s: f64, ddq_rad_s2: f64) -> [f64; 3] {
    [
        q_rad.to_degrees(),
        dq_rad_s.to_degrees(),
        ddq_rad_s2.to_degrees(),
    ]
}

/// The network's output at `x` (see [`inputs`]): N m for a torque network. Allocation-free.
pub fn evaluate(weights: &TorqueNetWeights, x: [f64; 3]) -> f64 {
    let mut out = weights.b2;
    for h in 0..4 {
        let w = &weights.w1[h];
        let z = w[0] * x[0] + w[1] * x[1] + w[2] * x[2] + weights.b1[h];
        out += weights.w2[h] * logsig(z);
    }
    out
}

/// One training example: the network's inputs and the output that went with them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueExample {
    /// Inputs, as [`inputs`] gives them.
    pub x: [f64; 3],
    /// Target: the torque, N m.
    pub target: f64,
}

/// How to train.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainSettings {
    /// Random starts; the one with the lowest training error is kept.
    pub restarts: usize,
    /// Seed of the starts (the same seed trains the same network).
    pub seed: u64,
    /// Levenberg-Marquardt settings of each start.
    pub lm: LmSettings,
}

impl Default for TrainSettings {
    fn default() -> Self {
        // Measured on three pooled free-motion runs of the gait orthosis (17697 examples):
        // four starts ended at 0.119, 0.105 or 0.087 N m by seed, eight and sixteen at
        // 0.087 from every seed tried. A fit that depends on the seed is not a fit.
        TrainSettings {
            restarts: 8,
            seed: 1,
            lm: LmSettings {
                max_iterations: 300,
                ..LmSettings::default()
            },
        }
    }
}

/// A trained network and how well it fits its training data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainedNet {
    /// The weights, in the units of [`TorqueNetWeights`].
    pub weights: TorqueNetWeights,
    /// Root mean square error on the training examples, in the target's unit.
    pub rmse: f64,
    /// Levenberg-Marquardt steps of the kept start.
    pub iterations: usize,
}

/// Why a network could not be trained.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// Too few examples for 21 weights.
    #[error("{got} examples are too few to train 21 weights (at least {needed})")]
    TooFew {
        /// Examples given.
        got: usize,
        /// Examples needed.
        needed: usize,
    },
    /// An input never changes: the data cannot tell the network anything about it.
    #[error("input {input} ({name}) is constant in the examples; the run must move the joint")]
    ConstantInput {
        /// Input index.
        input: usize,
        /// Its name.
        name: &'static str,
    },
    /// An example is not finite.
    #[error("example {index} is not finite")]
    NotFinite {
        /// Its index.
        index: usize,
    },
    /// The solver gave up.
    #[error(transparent)]
    Solver(#[from] LmError),
}

const INPUT_NAMES: [&str; 3] = ["q", "dq", "ddq"];
const PARAMETERS: usize = 4 * 3 + 4 + 4 + 1;

/// Mean and standard deviation of one column.
#[derive(Debug, Clone, Copy)]
struct Scale {
    mean: f64,
    sd: f64,
}

impl Scale {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Scale {
        let n = values.clone().count().max(1) as f64;
        let mean = values.clone().sum::<f64>() / n;
        let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        Scale {
            mean,
            sd: var.sqrt(),
        }
    }
}

/// The network on standardised data; parameters `W1` (row by row), `b1`, `w2`, `b2`.
struct Standardised {
    x: Vec<[f64; 3]>,
    y: Vec<f64>,
}

fn unpack(p: &[f64]) -> TorqueNetWeights {
    TorqueNetWeights {
        w1: core::array::from_fn(|h| [p[3 * h], p[3 * h + 1], p[3 * h + 2]]),
        b1: core::array::from_fn(|h| p[12 + h]),
        w2: core::array::from_fn(|h| p[16 + h]),
        b2: p[20],
    }
}

impl LeastSquares for Standardised {
    fn residual_count(&self) -> usize {
        self.y.len()
    }

    fn residuals(&self, p: &[f64], r: &mut [f64]) {
        let w = unpack(p);
        for ((r, x), y) in r.iter_mut().zip(&self.x).zip(&self.y) {
            *r = evaluate(&w, *x) - y;
        }
    }

    /// Back-propagation: `d out / d w2_h = a_h`, `d out / d b1_h = w2_h a_h (1 - a_h)`,
    /// `d out / d W1_hk = w2_h a_h (1 - a_h) x_k`, `d out / d b2 = 1`.
    fn jacobian(&self, p: &[f64], jacobian: &mut DMatrix<f64>) {
        let w = unpack(p);
        for (i, x) in self.x.iter().enumerate() {
            for h in 0..4 {
                let row = &w.w1[h];
                let a = logsig(row[0] * x[0] + row[1] * x[1] + row[2] * x[2] + w.b1[h]);
                let g = w.w2[h] * a * (1.0 - a);
                for k in 0..3 {
                    jacobian[(i, 3 * h + k)] = g * x[k];
                }
                jacobian[(i, 12 + h)] = g;
                jacobian[(i, 16 + h)] = a;
            }
            jacobian[(i, 20)] = 1.0;
        }
    }
}

/// Trains a network on `examples` (Levenberg-Marquardt on the mean squared error, from
/// `settings.restarts` random starts).
///
/// # Errors
/// [`TrainError`] when the examples cannot train it.
pub fn train(
    examples: &[TorqueExample],
    settings: TrainSettings,
) -> Result<TrainedNet, TrainError> {
    let needed = 10 * PARAMETERS;
    if examples.len() < needed {
        return Err(TrainError::TooFew {
            got: examples.len(),
            needed,
        });
    }
    if let Some(index) = examples
        .iter()
        .position(|e| !(e.x.iter().all(|v| v.is_finite()) && e.target.is_finite()))
    {
        return Err(TrainError::NotFinite { index });
    }
    let input: [Scale; 3] =
        core::array::from_fn(|k| Scale::of(examples.iter().map(move |e| e.x[k])));
    if let Some(k) = input.iter().position(|s| s.sd.is_nan() || s.sd <= 1e-12) {
        return Err(TrainError::ConstantInput {
            input: k,
            name: INPUT_NAMES[k],
        });
    }
    let output = Scale::of(examples.iter().map(|e| e.target));
    let out_sd = if output.sd > 1e-12 { output.sd } else { 1.0 };
    let problem = Standardised {
        x: examples
            .iter()
            .map(|e| core::array::from_fn(|k| (e.x[k] - input[k].mean) / input[k].sd))
            .collect(),
        y: examples
            .iter()
            .map(|e| (e.target - output.mean) / out_sd)
            .collect(),
    };

    let mut rng = SplitMix64::new(settings.seed);
    let mut best: Option<(f64, Vec<f64>, usize)> = None;
    for _ in 0..settings.restarts.max(1) {
        // Nguyen-Widrow-like start on standardised inputs: hidden units spread over the
        // data, small output weights.
        let mut start = vec![0.0; PARAMETERS];
        for (i, p) in start.iter_mut().enumerate() {
            let u = rng.uniform(-1.0, 1.0);
            *p = match i {
                0..12 => 1.5 * u,
                12..16 => 1.0 * u,
                16..20 => 0.5 * u,
                _ => 0.0,
            };
        }
        let fit = levenberg_marquardt(&problem, &start, settings.lm)?;
        if best.as_ref().is_none_or(|(cost, ..)| fit.cost < *cost) {
            best = Some((fit.cost, fit.parameters, fit.iterations));
        }
    }
    let (cost, p, iterations) = best.expect("at least one start");
    let standard = unpack(&p);
    // Fold the scaling back: z = sum_k W'_hk (x_k - m_k) / s_k + b'_h, M = s_y out' + m_y.
    let mut weights = standard;
    for h in 0..4 {
        let mut shift = 0.0;
        for (k, scale) in input.iter().enumerate() {
            weights.w1[h][k] = standard.w1[h][k] / scale.sd;
            shift += standard.w1[h][k] * scale.mean / scale.sd;
        }
        weights.b1[h] = standard.b1[h] - shift;
        weights.w2[h] = standard.w2[h] * out_sd;
    }
    weights.b2 = standard.b2 * out_sd + output.mean;
    Ok(TrainedNet {
        weights,
        rmse: (cost / examples.len() as f64).sqrt() * out_sd,
        iterations,
    })
}

/// Root mean square error of `weights` on `examples`, in the target's unit (0 for none).
pub fn rmse(weights: &TorqueNetWeights, examples: &[TorqueExample]) -> f64 {
    if examples.is_empty() {
        return 0.0;
    }
    let sum: f64 = examples
        .iter()
        .map(|e| (evaluate(weights, e.x) - e.target).powi(2))
        .sum();
    (sum / examples.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_hip_network_by_hand() {
        // x = (10 deg, 20 deg/s, 100 deg/s^2):
        // z1 = 2.501 - 0.32 + 0.01 + 0.7303 = 2.9213,  logsig = 0.948939
        // z2 = 2.824 + 1.308 - 0.04 + 3.1417 = 7.2337, logsig = 0.999279
        // z3 = 7.43 - 0.388 + 0.02 + 8.0478 = 15.1098, logsig = 1.000000
        // z4 = 0.337 + 0.078 + 0 - 0.9932 = -0.5782,   logsig = 0.359342
        // M = 3.4649 0.948939 + 0.4422 0.999279 + 2.7205 1.0 + 13.3358 0.359342 - 6.5336
        //   = 3.28798 + 0.44188 + 2.72050 + 4.79210 - 6.5336 = 4.70886 N m
        let m = evaluate(&TorqueNetWeights::PUBLISHED_HIP, [10.0, 20.0, 100.0]);
        assert!((m - 4.708_86).abs() < 1e-4, "{m}");
    }

    #[test]
    fn inputs_are_in_degrees() {
        let x = inputs(1.0, -0.5, 2.0);
        assert!((x[0] - 57.295_78).abs() < 1e-4);
        assert!((x[1] + 28.647_89).abs() < 1e-4);
        assert!((x[2] - 114.591_56).abs() < 1e-4);
    }

    /// Examples from a pendulum-like joint: `M = 0.05 ddq + 4 sin(q) + 0.02 dq` (units of
    /// the inputs), over a sine of two frequencies.
    fn pendulum(n: usize, phase: f64) -> Vec<TorqueExample> {
        (0..n)
            .map(|i| {
                let t = i as f64 * 0.005 + phase;
                let q = 20.0 * (1.3 * t).sin() + 8.0 * (3.1 * t).sin();
                let dq = 26.0 * (1.3 * t).cos() + 24.8 * (3.1 * t).cos();
                let ddq = -33.8 * (1.3 * t).sin() - 76.88 * (3.1 * t).sin();
                let m = 0.05 * ddq + 4.0 * q.to_radians().sin() + 0.02 * dq;
                TorqueExample {
                    x: [q, dq, ddq],
                    target: m,
                }
            })
            .collect()
    }

    #[test]
    fn training_fits_a_smooth_joint_and_predicts_unseen_motion() {
        let data = pendulum(2000, 0.0);
        let net = train(&data, TrainSettings::default()).unwrap();
        // The torque spans about +-6.5 N m; four units fit it to a few hundredths.
        assert!(net.rmse < 0.05, "{net:?}");
        let unseen = pendulum(1000, 37.0);
        let held_out = rmse(&net.weights, &unseen);
        assert!(held_out < 0.08, "held out: {held_out}");
        // The folded weights give what the trainer measured.
        assert!((rmse(&net.weights, &data) - net.rmse).abs() < 1e-9);
    }

    #[test]
    fn refuses_data_that_cannot_train() {
        let few = pendulum(100, 0.0);
        assert_eq!(
            train(&few, TrainSettings::default()).unwrap_err(),
            TrainError::TooFew {
                got: 100,
                needed: 210
            }
        );
        let mut still = pendulum(500, 0.0);
        for e in &mut still {
            e.x[0] = 5.0;
        }
        let err = train(&still, TrainSettings::default()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "input 0 (q) is constant in the examples; the run must move the joint"
        );
        let mut nan = pendulum(500, 0.0);
        nan[7].target = f64::NAN;
        assert_eq!(
            train(&nan, TrainSettings::default()).unwrap_err(),
            TrainError::NotFinite { index: 7 }
        );
    }
}

//! The declared Franka Emika Panda (`config/models/franka-panda.toml`) against the model
//! Gaz et al. published (RA-L 2019, repository marcocognetti/FrankaEmikaPandaDynModel), and
//! against the torques measured on the real arm (`../shared/data/franka/`). Run with
//! `--nocapture` to see the numbers.
//!
//! The reference values below were computed outside the project, by evaluating the published
//! closed forms `matlab/dyn_model_panda/get_GravityVector.m`, `get_MassMatrix.m` and
//! `get_CoriolisVector.m` of that repository (commit 24d85ce4e648e2e894c832bfeee9b16711eb1a1a)
//! at the poses given; only the resulting numbers are kept here. The closed forms are
//! symbolic expansions of the model, independent of this project's Newton-Euler code; their
//! numeric coefficients are the identified dynamic coefficients (`pi-hat`), which the
//! feasible parameters of the supplementary Tables VIII and IX (`p-hat`, the ones the model
//! file declares) reproduce closely but not exactly.

use std::path::PathBuf;

use exo_model::any_chain::{AnyChain, link_of};
use exo_model::friction::JointFriction;
use exo_rig::load_model_file;

const N: usize = 7;

fn model_path() -> PathBuf {
    exo_tests::workspace_root().join("config/models/franka-panda.toml")
}

/// The declared model's chain and its joints' friction.
fn panda() -> (AnyChain, [JointFriction; N]) {
    let path = model_path();
    let model =
        load_model_file(&path).unwrap_or_else(|err| panic!("{}", err.report("test", &path)));
    assert_eq!(model.joints.len(), N);
    let links: Vec<_> = model.joints.iter().map(|j| link_of(&j.link)).collect();
    let chain = AnyChain::on_base(&links, &model.base, model.gravity_m_s2).expect("7 links");
    let friction = std::array::from_fn(|i| JointFriction {
        viscous_nm_s_per_rad: model.joints[i].viscous_nm_s_per_rad,
        coulomb_nm: model.joints[i].coulomb_nm,
        static_nm: model.joints[i].coulomb_nm,
        stribeck_velocity_rad_s: 0.0,
        smoothing_velocity_rad_s: model.coulomb_smoothing_rad_s,
    });
    (chain, friction)
}

fn gravity(chain: &AnyChain, q: &[f64; N]) -> [f64; N] {
    let mut g = [0.0; N];
    chain.gravity_into(q, &mut g);
    g
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Poses: all zero (upright), Franka's "ready" pose, and one with every joint off zero.
const POSES: [[f64; N]; 3] = [
    [0.0; N],
    [
        0.0,
        -std::f64::consts::FRAC_PI_4,
        0.0,
        -3.0 * std::f64::consts::FRAC_PI_4,
        0.0,
        std::f64::consts::FRAC_PI_2,
        std::f64::consts::FRAC_PI_4,
    ],
    [0.3, -0.5, 0.4, -1.8, 0.6, 1.2, -0.7],
];

/// `get_GravityVector.m` at [`POSES`], N m.
const PUBLISHED_GRAVITY: [[f64; N]; 3] = [
    [
        0.0,
        -3.48191263741,
        0.0,
        -3.20607091465,
        0.0,
        1.68587814469,
        0.0,
    ],
    [
        0.0,
        -1.73875683722,
        -0.668257927444,
        18.52397994,
        0.715814323643,
        1.67136793153,
        0.0,
    ],
    [
        0.0,
        -5.35151075838,
        -5.41745807135,
        16.3533272431,
        1.14706815487,
        1.4567237247,
        -0.0214926061773,
    ],
];

/// `get_GravityVector.m` with its 12 identified coefficients replaced by the ones the tables'
/// parameters give (the first-moment entries of `pi(p)` in
/// `matlab/parameters_retrieval/get_Panda_coefficients_expanded.m`), at [`POSES`], N m: the
/// published closed form of exactly the parameters the model file declares. Each published
/// coefficient was paired with the entry of `pi(p-hat)` nearest to it in size; the sign with
/// which four small ones enter (`m2 c2x`, `m5 c5x`, `m7 c7x`, `m7 c7y`) could not be read off
/// and is the one of the 16 choices that fits (the next best is 0.04 N m off), so the 1e-9
/// match below is of every trigonometric term and the eight other coefficients.
const TABLE_PARAMETER_GRAVITY: [[f64; N]; 3] = [
    [
        0.0,
        -3.43325908945,
        0.0,
        -3.25611150821,
        0.0,
        1.69363824338,
        0.0,
    ],
    [
        0.0,
        -1.77077064515,
        -0.643780401105,
        18.5672477276,
        0.633629734448,
        1.69310635662,
        0.0,
    ],
    [
        0.0,
        -5.3574969829,
        -5.40208816937,
        16.3565749736,
        1.07744013256,
        1.44417956119,
        -0.0226068680821,
    ],
];

/// The declared model's gravity is the published closed form of its parameters to rounding,
/// which pins the frames, the signs of the centres of mass and the base. Against the
/// closed form as published it differs by what separates the tables' parameters (Tables VIII
/// and IX, "p-hat", feasible) from the identified coefficients the closed form was generated
/// from (their penalty fit does not reproduce those exactly): measured here at 0.08 N m at
/// most, under 0.5 % of the largest torque, hence the 0.1 N m bound.
#[test]
fn gravity_matches_the_published_gravity_vector() {
    let (chain, _) = panda();
    for ((q, table), published) in POSES
        .iter()
        .zip(&TABLE_PARAMETER_GRAVITY)
        .zip(&PUBLISHED_GRAVITY)
    {
        let g = gravity(&chain, q);
        let exact = max_abs_diff(&g, table);
        let published_diff = max_abs_diff(&g, published);
        println!(
            "q = {q:.4?}\n  model            {g:.4?}\n  published        {published:.4?}\n  \
             max |model - closed form of p-hat| {exact:.1e} N m, \
             max |model - published| {published_diff:.3} N m"
        );
        assert!(
            exact < 1e-9,
            "{exact:e} N m from the closed form of the same parameters"
        );
        assert!(
            published_diff < 0.1,
            "{published_diff} N m from the published g(q)"
        );
    }
}

/// `get_MassMatrix.m` at `POSES[2]`, kg m^2.
const PUBLISHED_MASS_MATRIX: [[f64; N]; N] = [
    [
        0.565553380419,
        -0.50326236081,
        0.638651830919,
        0.190414729779,
        0.0400308581641,
        -0.0298144210571,
        -0.00239688526149,
    ],
    [
        -0.50326236081,
        1.91026962692,
        -0.358238848673,
        -0.82329029383,
        -0.0486396167827,
        -0.00321010338911,
        0.00551196937949,
    ],
    [
        0.638651830919,
        -0.358238848673,
        1.11969174711,
        -0.00336982434158,
        0.0324332945745,
        -0.0482390623684,
        -0.00204869877652,
    ],
    [
        0.190414729779,
        -0.82329029383,
        -0.00336982434158,
        0.755916277635,
        0.0530683908421,
        0.0529081562246,
        -0.00419625644524,
    ],
    [
        0.0400308581641,
        -0.0486396167827,
        0.0324332945745,
        0.0530683908421,
        0.015749678288,
        0.00222013077889,
        0.000291620053342,
    ],
    [
        -0.0298144210571,
        -0.00321010338911,
        -0.0482390623684,
        0.0529081562246,
        0.00222013077889,
        0.0239384866595,
        -0.00158957744211,
    ],
    [
        -0.00239688526149,
        0.00551196937949,
        -0.00204869877652,
        -0.00419625644524,
        0.000291620053342,
        -0.00158957744211,
        0.00127224301126,
    ],
];

/// Joint velocities of the Coriolis check, rad/s.
const DQ: [f64; N] = [0.5, -0.4, 0.3, 0.6, -0.8, 0.7, -0.9];

/// `get_CoriolisVector.m` (`C(q, dq) dq`) at `POSES[2]` and [`DQ`], N m.
const PUBLISHED_CORIOLIS: [f64; N] = [
    0.157118368046,
    -0.961988967632,
    -0.352218960441,
    0.113733896302,
    -0.00500651206522,
    -0.0735547035908,
    -0.00232587223431,
];

/// Largest gap allowed between the declared and the published `M` (kg m^2) and `C dq`
/// (N m at [`DQ`]). As for gravity, the published closed forms are of the identified
/// coefficients, not of the tables' feasible parameters; the wrist's inertias differ most
/// (`M55` 0.033 against 0.016, measured), and the largest gap measured is 0.027 kg m^2 (`M11`)
/// and 0.032 N m. A misread table would show far more: link 1's `ixx` or `iyy` (0.70 kg m^2)
/// read as its `izz` moves `M11` by 0.7.
const MASS_MATRIX_GAP_KG_M2: f64 = 0.05;
const CORIOLIS_GAP_NM: f64 = 0.05;

#[test]
fn mass_matrix_and_coriolis_match_the_published_ones() {
    let (chain, _) = panda();
    let q = POSES[2];
    let mut m = [[0.0; N]; N];
    chain.mass_matrix_into(&q, &mut m);
    let m_gap = m
        .iter()
        .zip(&PUBLISHED_MASS_MATRIX)
        .map(|(row, published)| max_abs_diff(row, published))
        .fold(0.0, f64::max);
    let mut bias = [0.0; N];
    chain.bias_into(&q, &DQ, &mut bias);
    let g = gravity(&chain, &q);
    let coriolis: Vec<f64> = bias.iter().zip(&g).map(|(b, g)| b - g).collect();
    let c_gap = max_abs_diff(&coriolis, &PUBLISHED_CORIOLIS);
    println!(
        "M: max |model - published| {m_gap:.4} kg m^2; C dq: model {coriolis:.4?}, \
         published {PUBLISHED_CORIOLIS:.4?}, max gap {c_gap:.4} N m"
    );
    assert!(m_gap < MASS_MATRIX_GAP_KG_M2, "M off by {m_gap} kg m^2");
    assert!(c_gap < CORIOLIS_GAP_NM, "C dq off by {c_gap} N m");
}

/// The log of the real arm, if `../shared/data` is there (a fresh clone has none).
fn franka_log() -> Option<PathBuf> {
    let beside = exo_tests::workspace_root().join("../shared/data/franka/exciting_traj_1.csv");
    let fixed = PathBuf::from("/work/shared/data/franka/exciting_traj_1.csv");
    [beside, fixed].into_iter().find(|p| p.is_file())
}

/// One logged sample: time (s), q (rad), dq (rad/s), measured joint torque (N m).
struct Sample {
    t: f64,
    q: [f64; N],
    dq: [f64; N],
    tau: [f64; N],
}

/// The rows of `exciting_traj_1.csv` (`t,q1..q7,dq1..dq7,tau1..tau7`) without the rows that
/// repeat the previous state (the logger wrote about 6 % of the states twice, README), and
/// how many were dropped.
fn read_log(path: &std::path::Path) -> (Vec<Sample>, usize) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(header.starts_with("t,q1,"), "unexpected header {header:?}");
    let mut samples: Vec<Sample> = Vec::new();
    let mut dropped = 0;
    for (row, line) in lines.enumerate() {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| {
                x.parse()
                    .unwrap_or_else(|e| panic!("row {row}: {x:?}: {e}"))
            })
            .collect();
        assert_eq!(v.len(), 1 + 3 * N, "row {row}");
        let sample = Sample {
            t: v[0],
            q: std::array::from_fn(|j| v[1 + j]),
            dq: std::array::from_fn(|j| v[1 + N + j]),
            tau: std::array::from_fn(|j| v[1 + 2 * N + j]),
        };
        let repeat = samples
            .last()
            .is_some_and(|p| p.q == sample.q && p.dq == sample.dq && p.tau == sample.tau);
        if repeat {
            dropped += 1;
        } else {
            samples.push(sample);
        }
    }
    (samples, dropped)
}

/// `x` (sampled at increasing times `t`) at time `at`, linearly interpolated; `hint` is where
/// the previous call found its interval, so a sweep in time costs O(n) in all.
fn interpolate(t: &[f64], x: &[f64], at: f64, hint: &mut usize) -> f64 {
    while *hint + 2 < t.len() && t[*hint + 1] < at {
        *hint += 1;
    }
    let (t0, t1) = (t[*hint], t[*hint + 1]);
    let w = ((at - t0) / (t1 - t0)).clamp(0.0, 1.0);
    x[*hint] + w * (x[*hint + 1] - x[*hint])
}

/// A second-order Butterworth low-pass (bilinear transform) run forward then backward: zero
/// phase, so the acceleration it yields is not late against the torque. Each pass starts
/// from rest at its first value, so the edges carry no step.
fn zero_phase_low_pass(x: &[f64], cutoff_hz: f64, rate_hz: f64) -> Vec<f64> {
    let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
    let pass = |input: &mut dyn Iterator<Item = f64>| -> Vec<f64> {
        let mut out = Vec::new();
        let (mut x1, mut x2, mut y1, mut y2) = (f64::NAN, 0.0, 0.0, 0.0);
        for x0 in input {
            if x1.is_nan() {
                (x1, x2, y1, y2) = (x0, x0, x0, x0);
            }
            let y0 = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
            (x2, x1, y2, y1) = (x1, x0, y1, y0);
            out.push(y0);
        }
        out
    };
    let forward = pass(&mut x.iter().copied());
    let mut backward = pass(&mut forward.iter().rev().copied());
    backward.reverse();
    backward
}

/// Cut-off of the velocity filter before differentiation, Hz. The excitation is a Fourier
/// series of 5 harmonics of 0.075 Hz (README), so the motion lies below 0.4 Hz; 5 Hz keeps
/// it unattenuated and its phase untouched (zero phase) while removing the velocity
/// estimate's 1 kHz noise, which differentiation would amplify.
const VELOCITY_CUTOFF_HZ: f64 = 5.0;
/// The uniform grid the velocity is resampled to before filtering: the robot's 1 kHz.
const GRID_RATE_HZ: f64 = 1000.0;

/// `ddq` at each sample: `dq` resampled to a uniform 1 ms grid (the log's intervals vary
/// from 0.7 to 8.8 ms), zero-phase low-passed, central-differenced, and read back at the
/// samples' times.
fn filtered_acceleration(samples: &[Sample]) -> Vec<[f64; N]> {
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    let (start, end) = (t[0], t[t.len() - 1]);
    let dt = 1.0 / GRID_RATE_HZ;
    let steps = ((end - start) / dt).floor() as usize + 1;
    let grid: Vec<f64> = (0..steps).map(|i| start + i as f64 * dt).collect();
    let mut ddq = vec![[0.0; N]; samples.len()];
    for j in 0..N {
        let dq: Vec<f64> = samples.iter().map(|s| s.dq[j]).collect();
        let mut hint = 0;
        let on_grid: Vec<f64> = grid
            .iter()
            .map(|&at| interpolate(&t, &dq, at, &mut hint))
            .collect();
        let smooth = zero_phase_low_pass(&on_grid, VELOCITY_CUTOFF_HZ, GRID_RATE_HZ);
        let derivative: Vec<f64> = (0..steps)
            .map(|i| {
                let (lo, hi) = (i.saturating_sub(1), (i + 1).min(steps - 1));
                (smooth[hi] - smooth[lo]) / ((hi - lo) as f64 * dt)
            })
            .collect();
        let mut hint = 0;
        for (a, s) in ddq.iter_mut().zip(samples) {
            a[j] = interpolate(&grid, &derivative, s.t, &mut hint);
        }
    }
    ddq
}

/// Published torque MSE of the tables' parameters on 10 validation trajectories
/// (supplementary material Table IV, "MSE p-hat"), N m^2.
const PUBLISHED_MSE_NM2: [f64; N] = [0.41, 1.03, 0.60, 0.42, 0.17, 0.040, 0.027];

/// Each joint's residual RMS must stay under this many times its published RMS (the square
/// root of Table IV: 0.16 to 1.0 N m). The published figure is out of sample (10 validation
/// trajectories) with the authors' own acceleration estimate and sigmoid friction; this log is
/// the identification trajectory itself (in sample), with the acceleration estimated here and
/// the file's viscous + Coulomb friction. Twice the published RMS covers the differences
/// measured (cut-offs from 2 to 20 Hz move the RMS by at most 0.1 N m, the friction
/// approximation is 0.07 N m RMS at most) and stays below 2.1 N m on every joint, so a wrong
/// sign, frame or mass, which shows as several N m on the joints gravity loads, fails.
const RMS_OVER_PUBLISHED: f64 = 2.0;
/// Share of the measured torque's variance the model must explain on joints 2 and 4, the
/// joints gravity loads most.
const EXPLAINED_BOUND: f64 = 0.9;

/// tau_measured - (M ddq + C dq + g + f) on the real arm, per joint: of the order of the
/// published error. Skips, saying so, when the data are absent.
#[test]
fn the_measured_torques_are_explained() {
    let Some(path) = franka_log() else {
        println!(
            "SKIPPED: no ../shared/data/franka/exciting_traj_1.csv beside the workspace \
             (nor /work/shared/data/franka/); the Panda residual check did not run"
        );
        return;
    };
    let (chain, friction) = panda();
    let (samples, dropped) = read_log(&path);
    let ddq = filtered_acceleration(&samples);
    let count = samples.len() as f64;
    let mut rigid_sq = [0.0; N];
    let mut full_sq = [0.0; N];
    let mut tau_sum = [0.0; N];
    let mut tau_sq = [0.0; N];
    let mut inertial = [0.0; N];
    let mut bias = [0.0; N];
    for (s, a) in samples.iter().zip(&ddq) {
        chain.inertial_into(&s.q, a, &mut inertial);
        chain.bias_into(&s.q, &s.dq, &mut bias);
        for j in 0..N {
            let rigid = s.tau[j] - inertial[j] - bias[j];
            let full = rigid - friction[j].torque_nm(s.dq[j]);
            rigid_sq[j] += rigid * rigid;
            full_sq[j] += full * full;
            tau_sum[j] += s.tau[j];
            tau_sq[j] += s.tau[j] * s.tau[j];
        }
    }
    println!(
        "{} samples of {} ({} repeated rows dropped), ddq: dq at 1 kHz, zero-phase \
         Butterworth {VELOCITY_CUTOFF_HZ} Hz, central difference",
        samples.len(),
        path.canonicalize().unwrap_or(path.clone()).display(),
        dropped
    );
    println!("joint  RMS rigid  RMS +friction  published RMS  tau std  explained");
    for j in 0..N {
        let rms_rigid = (rigid_sq[j] / count).sqrt();
        let rms = (full_sq[j] / count).sqrt();
        let mean = tau_sum[j] / count;
        let variance = tau_sq[j] / count - mean * mean;
        let explained = 1.0 - full_sq[j] / count / variance;
        println!(
            "{:>5}  {rms_rigid:>9.3}  {rms:>13.3}  {:>13.3}  {:>7.3}  {:>8.1} %",
            j + 1,
            PUBLISHED_MSE_NM2[j].sqrt(),
            variance.sqrt(),
            100.0 * explained
        );
        let bound = RMS_OVER_PUBLISHED * PUBLISHED_MSE_NM2[j].sqrt();
        assert!(
            rms < bound,
            "joint {}: RMS {rms} N m, bound {bound} N m",
            j + 1
        );
        if j == 1 || j == 3 {
            assert!(
                explained > EXPLAINED_BOUND,
                "joint {}: {:.1} % of the variance explained",
                j + 1,
                100.0 * explained
            );
        }
    }
}

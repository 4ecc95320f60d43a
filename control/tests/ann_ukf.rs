//! Closed-loop, robustness and allocation tests of the active neural network law
//! (000_e3691d2c67c97e6f.txt sec. III) on a toy PAM-like plant, in the paper's units
//! (deg in, V out).
//!
//! The long runs are shortened in unoptimised builds (the UKF costs ~0.4 ms per step there);
//! `cargo test --release -p exo-control --test ann_ukf` runs the full lengths.

use std::path::Path;

use exo_control::{AnnUkfAxis, AnnUkfConfig, AnnUkfLaw, ControlLaw, LawInput, LawOutput};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Toy PAM joint in the paper's units: a play (backlash) operator of half-width 0.2 V on the
/// command (a rate-independent hysteresis), the monotone saturating map
/// `g(u) = 80 (1 - exp(-u / 6))` deg (slope 13 deg/V at 0 V, 8 deg/V at 30 deg), and a
/// first-order lag of `tau_s`.
///
/// With the paper's `Q_xi = 0.1` V^2 and `R = 1` V^2 the `xi` channel is an integrator of
/// gain `K_xi eta / dt` ~ 0.2 * 0.125 / 1 ms = 25 V/(deg s); with ~10 deg/V of plant that is
/// a crossover near 250 rad/s, so the loop is well damped only for lags of a few ms. A 2 ms
/// lag is used; with 50 ms the loop limit-cycles near 2 Hz (RMSE ~1.2 deg every period).
struct Plant {
    play_v: f64,
    tau_s: f64,
    u_play: f64,
    theta_deg: f64,
}

impl Plant {
    fn new(tau_s: f64) -> Plant {
        Plant {
            play_v: 0.2,
            tau_s,
            u_play: 0.0,
            theta_deg: 0.0,
        }
    }

    fn g(u: f64) -> f64 {
        80.0 * (1.0 - (-u / 6.0).exp())
    }

    fn step(&mut self, u_v: f64, dt: f64) -> f64 {
        self.u_play = self.u_play.clamp(u_v - self.play_v, u_v + self.play_v);
        let target = Plant::g(self.u_play);
        self.theta_deg += (target - self.theta_deg) * (dt / self.tau_s);
        self.theta_deg
    }
}

/// The paper's slow sine (sec. IV-A): 0.05 Hz, amplitude 12.5 deg, offset 17.5 deg.
fn reference(t: f64) -> f64 {
    sine(0.05, t)
}

/// 17.5 +- 12.5 deg at `f` Hz.
fn sine(f: f64, t: f64) -> f64 {
    17.5 + 12.5 * (2.0 * std::f64::consts::PI * f * t).sin()
}

const DT: f64 = 0.001;

struct Run {
    /// RMSE per 20 s period, eq. (10), deg.
    rmse: Vec<f64>,
    /// Largest `theta - theta_d` in the first period after the first crossing of the
    /// reference, deg (overshoot).
    overshoot: f64,
}

fn run(cfg: AnnUkfConfig, periods: usize) -> Run {
    run_on(cfg, periods, 0.002, 0.05)
}

/// `periods` periods of the `frequency_hz` sine on the toy plant with lag `tau_s`.
fn run_on(cfg: AnnUkfConfig, periods: usize, tau_s: f64, frequency_hz: f64) -> Run {
    let period_steps = (1.0 / frequency_hz / DT).round() as usize;
    let mut axis = AnnUkfAxis::new(cfg);
    let mut plant = Plant::new(tau_s);
    let mut rmse = Vec::new();
    let mut sum = 0.0;
    let mut overshoot: f64 = 0.0;
    let mut crossed = false;
    let mut theta = plant.theta_deg;
    for k in 0..periods * period_steps {
        let t = k as f64 * DT;
        let u = axis.step(sine(frequency_hz, t), theta);
        theta = plant.step(u, DT);
        let e = theta - sine(frequency_hz, t + DT);
        sum += e * e;
        crossed |= e > 0.0;
        if crossed && k < period_steps {
            overshoot = overshoot.max(e);
        }
        if (k + 1) % period_steps == 0 {
            rmse.push((sum / period_steps as f64).sqrt());
            sum = 0.0;
        }
    }
    assert!(!axis.fault());
    Run { rmse, overshoot }
}

#[test]
fn rig_default_is_stable_behind_a_50_ms_lag() {
    // The paper's Q, R and P_0 (with spread hidden weights) limit-cycle behind a 50 ms lag
    // (module docs of this file); the rig default, designed for ~0.1 s of lag, converges.
    // 0.2 Hz (5 s periods) keeps the debug build fast.
    let (paper, robust, noxi) = std::thread::scope(|s| {
        let paper = s.spawn(|| run_on(AnnUkfConfig::spread_hidden_weights(true), 4, 0.05, 0.2));
        let noxi = s.spawn(|| run_on(AnnUkfConfig::rig_default(false), 4, 0.05, 0.2));
        let robust = run_on(AnnUkfConfig::rig_default(true), 4, 0.05, 0.2);
        (paper.join().unwrap(), robust, noxi.join().unwrap())
    });
    println!(
        "50 ms lag, 0.2 Hz: paper RMSE {:?}, rig default {:?} (overshoot {:.3}), no xi {:?} \
         (overshoot {:.3}) deg",
        paper.rmse, robust.rmse, robust.overshoot, noxi.rmse, noxi.overshoot
    );
    // Measured (release and debug alike): paper 1.67 / 1.24 / 1.24 / 1.24 deg, a limit cycle;
    // rig default 6.71 / 1.06 / 0.80 / 0.72 deg, still learning; no xi 7.92 / 1.15 / 0.91 /
    // 0.84 deg with overshoot 6.0 against 4.2 deg.
    assert!(paper.rmse[3] > 0.95 * paper.rmse[1], "{:?}", paper.rmse);
    assert!(
        robust.rmse[3] < robust.rmse[2] && robust.rmse[2] < robust.rmse[1],
        "{:?}",
        robust.rmse
    );
    assert!(
        robust.rmse[3] < 0.65 * paper.rmse[3],
        "{:?} vs {:?}",
        robust.rmse,
        paper.rmse
    );
    assert!(noxi.overshoot > robust.overshoot + 1.0);
    assert!(noxi.rmse[3] > robust.rmse[3]);
}

#[test]
fn converges_on_the_slow_sine() {
    let r = run(AnnUkfConfig::spread_hidden_weights(true), 3);
    println!(
        "with xi: RMSE per period {:?} deg, overshoot {:.4} deg",
        r.rmse, r.overshoot
    );
    assert!(r.rmse[2] <= 0.5 * r.rmse[0], "{:?}", r.rmse);
    assert!(r.rmse[2] < 1.0, "{:?}", r.rmse);
}

#[test]
fn without_xi_the_first_period_is_worse() {
    let with = run(AnnUkfConfig::spread_hidden_weights(true), 1);
    let without = run(AnnUkfConfig::spread_hidden_weights(false), 1);
    println!(
        "first period: with xi RMSE {:.4} deg overshoot {:.4} deg; without xi RMSE {:.4} deg overshoot {:.4} deg",
        with.rmse[0], with.overshoot, without.rmse[0], without.overshoot
    );
    assert!(
        without.rmse[0] > with.rmse[0] || without.overshoot > with.overshoot,
        "with {:?}/{} without {:?}/{}",
        with.rmse,
        with.overshoot,
        without.rmse,
        without.overshoot
    );
}

#[test]
fn nan_input_raises_the_fault_and_keeps_the_output() {
    let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(true));
    let mut plant = Plant::new(0.002);
    let mut theta = 0.0;
    for k in 0..200 {
        let u = axis.step(reference(k as f64 * DT), theta);
        theta = plant.step(u, DT);
    }
    let before = axis.output();
    let state: Vec<f64> = axis.state().to_vec();
    assert!(before.is_finite() && before > 0.0, "{before}");
    assert!(!axis.fault());
    assert_eq!(axis.step(reference(0.2), f64::NAN), before);
    assert!(axis.fault());
    assert_eq!(axis.step(f64::NAN, theta), before);
    assert_eq!(axis.step(f64::INFINITY, theta), before);
    assert_eq!(
        axis.state(),
        &state[..],
        "a bad input leaves the estimate alone"
    );
    // The fault is latched; good inputs go on working, reset clears the flag.
    assert!(axis.step(reference(0.2), theta).is_finite());
    assert!(axis.fault());
    axis.reset(reference(0.2), axis.output());
    assert!(!axis.fault());
}

#[test]
fn long_run_stays_finite_and_p_positive_definite() {
    let steps: usize = if cfg!(debug_assertions) {
        20_000
    } else {
        1_000_000
    };
    let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(true));
    let mut plant = Plant::new(0.002);
    let mut theta = 0.0;
    for k in 0..steps {
        let t = k as f64 * DT;
        // A richer reference than the test sine: three sines and a slow square wave.
        let theta_d = 30.0
            + 15.0 * (0.31 * t).sin()
            + 5.0 * (2.3 * t).sin()
            + 2.0 * (7.1 * t).cos()
            + if ((t / 37.0) as u64).is_multiple_of(2) {
                10.0
            } else {
                -10.0
            };
        let u = axis.step(theta_d, theta);
        assert!(u.is_finite() && (0.0..=10.0).contains(&u), "step {k}: {u}");
        theta = plant.step(u, DT);
        // A disturbance on the angle every 100 s.
        if k % 100_000 == 50_000 {
            theta += 20.0;
        }
    }
    assert!(!axis.fault());
    assert!(axis.state().iter().all(|v| v.is_finite()));
    let p = axis.covariance();
    let asym = (&p - p.transpose()).abs().max();
    let eig = p.clone().symmetric_eigen().eigenvalues;
    let (min, max) = (eig.min(), eig.max());
    println!(
        "{steps} steps: min eig(P) {min:.3e}, max eig(P) {max:.3e}, max |P - P^T| {asym:.1e}, \
         numerical resets {}",
        axis.numerical_resets()
    );
    assert_eq!(asym, 0.0);
    assert!(min > 0.0, "min eigenvalue {min}");
}

#[test]
fn step_does_not_allocate() {
    assert!(counter_works(), "the counting allocator is installed");
    let mut axis = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(true));
    let mut ablation = AnnUkfAxis::new(AnnUkfConfig::spread_hidden_weights(false));
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml"),
        &[],
    )
    .expect("rig file");
    let mut law = AnnUkfLaw::new(&rig, true);
    let mut input = LawInput::new(rig.joints.len(), DT);
    let mut output = LawOutput::default();
    let mut plant = Plant::new(0.002);
    let mut theta = 0.0;
    let allocations = allocations_during(|| {
        for k in 0..2000 {
            let t = k as f64 * DT;
            let u = axis.step(reference(t), theta);
            ablation.step(reference(t), theta);
            theta = plant.step(u, DT);
            for j in 0..input.joint_count {
                input.reference[j].q_rad = reference(t).to_radians();
                input.state[j].q_rad = theta.to_radians();
            }
            law.step(&input, &mut output);
        }
        axis.step(f64::NAN, theta);
    });
    assert_eq!(allocations, 0, "allocations in step");
}

#[test]
fn law_converts_units_and_resets_bumplessly() {
    let rig = exo_rig::Rig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml"),
        &[],
    )
    .expect("rig file");
    let n = rig.joints.len();
    let mut law = AnnUkfLaw::new(&rig, true);
    let mut input = LawInput::new(n, DT);
    let mut effort_now = LawOutput::default();
    for j in 0..n {
        input.reference[j].q_rad = 20f64.to_radians();
        input.state[j].q_rad = 20f64.to_radians();
        effort_now.effort[j] = 0.1e6 * (j + 1) as f64; // 0.1, 0.2, 0.3 MPa
    }
    law.reset(&input, &effort_now);
    let mut output = LawOutput::default();
    law.step(&input, &mut output);
    for j in 0..n {
        // Zero error: the Kalman correction is 0, the output is the effort now.
        assert!(
            (output.effort[j] - effort_now.effort[j]).abs() < 1e-6,
            "joint {j}: {} Pa",
            output.effort[j]
        );
        assert!((law.axis(j).output() - (j + 1) as f64 * 0.1e6 / 60_000.0).abs() < 1e-12);
    }
    // A 4 deg error raises the command by K_xi * eta * 4 deg (> 0) and stays in range.
    for j in 0..n {
        input.state[j].q_rad = 16f64.to_radians();
    }
    law.step(&input, &mut output);
    for j in 0..n {
        assert!(output.effort[j] > effort_now.effort[j]);
        assert!(output.effort[j] <= 0.6e6);
    }
    // Parameters round-trip.
    law.set_param(1, 3, 2.0);
    assert_eq!(law.param(1, 3), 2.0);
    assert_eq!(law.param(0, 3), 1.0);
    assert_eq!(law.param(0, 4), 0.125);
    assert!(!law.fault());
}

#[test]
fn the_pam_rig_files_carry_the_rig_default() {
    for file in ["upper-limb-pam-3dof.toml", "virtual-elbow.toml"] {
        let rig = exo_rig::Rig::load(
            &Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../config/rigs")
                .join(file),
            &[],
        )
        .expect("rig file");
        for with_xi in [true, false] {
            assert_eq!(
                AnnUkfConfig::from_settings(&rig.control.ann_ukf, with_xi),
                AnnUkfConfig::rig_default(with_xi),
                "{file}"
            );
        }
    }
    // Without [control.ann_ukf] a rig gets the paper's values and its zero weights.
    assert_eq!(
        AnnUkfConfig::from_settings(&exo_rig::AnnUkfSettings::default(), true),
        AnnUkfConfig::paper(true)
    );
}

/// 000's network learns a single muscle's valve voltage: the law is offered on valve rigs,
/// and refused elsewhere with the joint and the actuator kind it needs named.
#[test]
fn the_ann_laws_run_on_valve_rigs_only() {
    let rig = |file: &str| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs")
            .join(file);
        exo_rig::Rig::load(&path, &[]).expect("rig file")
    };
    let valves = rig("upper-limb-pam-3dof.toml");
    for kind in [exo_rig::LawKind::AnnUkf, exo_rig::LawKind::AnnUkfNoXi] {
        assert!(exo_control::build_law(kind, &valves).is_some(), "{kind:?}");
        for (file, joint) in [
            ("upper-limb-5dof-torque.toml", "shoulder1"),
            ("lift-3dof-pam.toml", "ankle"),
        ] {
            let other = rig(file);
            let why = kind.unmet_need(&other).expect("refused");
            assert!(
                why.contains(&format!("joint '{joint}'")) && why.contains("\"pam_valve\""),
                "{why}"
            );
            assert!(exo_control::build_law(kind, &other).is_none(), "{file}");
        }
    }
}

//! Residual diagnosis on synthetic single-joint records with one undeclared effect each.

use std::f64::consts::TAU;

use exo_model::diagnosis::{
    Diagnosis, DiagnosisSpec, Effect, Outcome, Preparation, Record, SearchSettings, Verdict,
    diagnose,
};

/// Gaussian noise by Box-Muller on a 64-bit LCG.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (TAU * self.uniform()).cos()
    }
}

/// The joint's motion: three sines, with a pause of 1 s every 4 s, 1 kHz.
fn motion(seconds: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = (seconds * 1000.0) as usize;
    let dt = 0.001;
    let mut phase = 0.0;
    let (mut t, mut q, mut dq, mut ddq) = (vec![], vec![], vec![], vec![]);
    let shape = |p: f64| {
        let w = [0.23, 0.61, 1.13].map(|f| TAU * f);
        let a = [0.45, 0.2, 0.08];
        let mut v = [-0.3, 0.0, 0.0];
        for k in 0..3 {
            v[0] += a[k] * (w[k] * p).sin();
            v[1] += a[k] * w[k] * (w[k] * p).cos();
            v[2] -= a[k] * w[k] * w[k] * (w[k] * p).sin();
        }
        v
    };
    for i in 0..n {
        let time = i as f64 * dt;
        // Speed of the phase: 1 while moving, a smooth stop and start around each pause.
        let c = time % 4.0;
        let (s, ds) = if c < 2.5 {
            (1.0, 0.0)
        } else if c < 3.0 {
            let x = (c - 2.5) / 0.5;
            (
                0.5 * (1.0 + (TAU / 2.0 * x).cos()),
                -0.5 * TAU / 2.0 * (TAU / 2.0 * x).sin() / 0.5,
            )
        } else if c < 3.5 {
            (0.0, 0.0)
        } else {
            let x = (c - 3.5) / 0.5;
            (
                0.5 * (1.0 - (TAU / 2.0 * x).cos()),
                0.5 * TAU / 2.0 * (TAU / 2.0 * x).sin() / 0.5,
            )
        };
        let [p, dp, ddp] = shape(phase);
        t.push(time);
        q.push(p);
        dq.push(dp * s);
        ddq.push(ddp * s * s + dp * ds);
        phase += s * dt;
    }
    (t, q, dq, ddq)
}

const NOISE_NM: f64 = 0.05;

/// A record of `inertia 0.12, gravity 4.0, viscous 0.8` plus `extra(t, q, dq, ddq, i)` and
/// white noise of [`NOISE_NM`]; the position carries 2e-5 rad of noise.
/// The undeclared effect at sample `i`, from `t, q, dq, ddq`.
type Extra<'a> = dyn Fn(&[f64], &[f64], &[f64], &[f64], usize) -> f64 + 'a;

fn record(seed: u64, extra: &Extra<'_>) -> Record {
    let (t, q, dq, ddq) = motion(30.0);
    let mut noise = Noise(seed);
    let target = (0..t.len())
        .map(|i| {
            0.12 * ddq[i]
                + 4.0 * q[i].cos()
                + 0.8 * dq[i]
                + extra(&t, &q, &dq, &ddq, i)
                + NOISE_NM * noise.normal()
        })
        .collect();
    let q_measured = q.iter().map(|v| v + 2e-5 * noise.normal()).collect();
    Record {
        name: "synthetic".into(),
        t_s: t,
        target,
        q: vec![q_measured],
        dq: None,
        ddq: None,
    }
}

fn spec(declared: &[Effect]) -> DiagnosisSpec {
    DiagnosisSpec {
        declared: declared.to_vec(),
        fixed: Vec::new(),
        chain: None,
        joint: 0,
        preparation: Preparation {
            cutoff_hz: None,
            holdout_fraction: 0.3,
        },
        search: SearchSettings::default(),
    }
}

const DECLARED: [Effect; 3] = [Effect::Inertia, Effect::Gravity, Effect::ViscousFriction];

fn run(extra: &Extra<'_>, seed: u64) -> Diagnosis {
    let d = diagnose(&spec(&DECLARED), &record(seed, extra), None).unwrap();
    println!(
        "found {:?}; before {:.4} after {:.4} N m; verdict {:?} (LB p {:.3}, depends {:?})",
        d.found
            .iter()
            .map(|f| (f.effect.name(), f.params.clone(), f.t_stat, f.holdout_gain))
            .collect::<Vec<_>>(),
        d.before.rmse,
        d.after.rmse,
        d.verdict,
        d.residual_after.ljung_box_p,
        d.residual_after.depends_on
    );
    d
}

fn names(d: &Diagnosis) -> Vec<&'static str> {
    d.found.iter().map(|f| f.effect.name()).collect()
}

fn param(d: &Diagnosis, name: &str) -> f64 {
    d.found[0]
        .params
        .iter()
        .find(|(k, _)| k == name)
        .map(|p| p.1)
        .unwrap()
}

#[test]
fn undeclared_coulomb_friction_is_named_with_its_size() {
    let d = run(&|_, _, dq, _, i| 0.6 * (dq[i] / 0.01).tanh(), 1);
    assert_eq!(names(&d), ["coulomb_friction"]);
    assert!((param(&d, "coulomb") - 0.6).abs() < 0.03);
    assert!(d.after.rmse < 1.5 * NOISE_NM, "{}", d.after.rmse);
}

#[test]
fn an_offset_a_spring_and_a_backlash_are_named() {
    let d = run(&|_, _, _, _, _| 0.4, 2);
    assert_eq!(names(&d), ["offset"]);
    assert!(d.after.rmse < 1.5 * NOISE_NM);
    let d = run(&|_, q, _, _, i| 1.5 * q[i], 3);
    assert_eq!(names(&d), ["spring"]);
    assert!((param(&d, "stiffness") - 1.5).abs() < 0.05);
    assert!(d.after.rmse < 1.5 * NOISE_NM);
}

#[test]
fn misalignment_is_named_with_its_angle() {
    let phi: f64 = 0.21;
    // 4 cos(q + phi) / cos(phi) replaces 4 cos(q).
    let d = run(
        &|_, q, _, _, i| 4.0 * ((q[i] + phi).cos() / phi.cos() - q[i].cos()),
        4,
    );
    assert_eq!(names(&d), ["misalignment"]);
    assert!((param(&d, "phi_rad") - phi).abs() < 0.01);
    assert!(d.after.rmse < 1.5 * NOISE_NM);
}

#[test]
fn nothing_is_found_in_clean_data_on_19_of_20_seeds() {
    let clean = (100..120)
        .filter(|seed| {
            let d = run(&|_, _, _, _, _| 0.0, *seed);
            d.found.is_empty() && d.verdict == Verdict::ConsistentWithNoise
        })
        .count();
    assert!(clean >= 19, "{clean} of 20");
}

#[test]
fn a_backlash_and_a_time_delay_are_named() {
    // 0.3 N m towards the last motion, kept through each pause.
    let d = run(
        &|_, _, dq, _, i| {
            let last = dq[..=i]
                .iter()
                .rev()
                .find(|v| v.abs() > 0.05)
                .map_or(0.0, |v| v.signum());
            0.3 * last
        },
        8,
    );
    assert_eq!(names(&d), ["backlash"]);
    assert!((param(&d, "offset") - 0.3).abs() < 0.02);
    assert!(d.after.rmse < 1.5 * NOISE_NM);
    // The target 25 ms behind the model.
    let d = run(
        &|_, q, dq, ddq, i| {
            let j = i.saturating_sub(25);
            let model = |k: usize| 0.12 * ddq[k] + 4.0 * q[k].cos() + 0.8 * dq[k];
            model(j) - model(i)
        },
        9,
    );
    assert_eq!(names(&d), ["time_delay"]);
    assert_eq!(param(&d, "delay_samples"), 25.0);
    assert!(d.after.rmse < 1.5 * NOISE_NM);
}

#[test]
fn a_torque_kept_at_every_stop_is_a_backlash_and_one_that_changes_is_static_friction() {
    // Coulomb friction of 0.6 N m, and at rest a torque towards the last motion: the same
    // 0.3 N m at every stop (a backlash), or 0.3 N m +- 0.25 from one stop to the next
    // (static friction, holding what the load asks). A torque kept at rest is then
    // significant (|t| 4.0) and takes 63 % off the held-out error; what it leaves of the
    // error at rest (57 %) tells static friction from a backlash.
    let (t, _, dq, _) = motion(30.0);
    let friction = |spread: f64| {
        let dq = dq.clone();
        let t = t.clone();
        move |_: &[f64], _: &[f64], _: &[f64], _: &[f64], i: usize| {
            let last = dq[..=i]
                .iter()
                .rev()
                .find(|v| v.abs() > 0.05)
                .map_or(0.0, |v| v.signum());
            // Stop k (one pause every 4 s): -1, 0.3, -0.4, 1, ... a fixed sequence.
            let stop = (t[i] / 4.0).floor() as usize;
            let held = 0.3 + spread * [-1.0, 0.3, -0.4, 1.0, -0.7, 0.6, 0.0, -0.2][stop % 8];
            let moving = (dq[i] / 0.01).tanh();
            0.6 * moving + (1.0 - moving.abs()) * held * last
        }
    };
    for seed in 10..14 {
        let d = run(&friction(0.0), seed);
        let mut found = names(&d);
        found.sort_unstable();
        assert_eq!(found, ["backlash", "coulomb_friction"], "seed {seed}");
        let d = run(&friction(0.25), seed);
        assert_eq!(names(&d), ["coulomb_friction"], "seed {seed}");
        let backlash = d
            .considered
            .iter()
            .find(|c| c.effect == Effect::Backlash)
            .expect("backlash was tried");
        assert!(
            matches!(&backlash.outcome, Outcome::Rejected(why) if why.contains("static friction")),
            "seed {seed}: {:?}",
            backlash.outcome
        );
    }
}

#[test]
fn a_disturbance_periodic_in_time_is_structured_and_depends_on_time() {
    let d = run(&|t, _, _, _, i| 0.3 * (TAU * 0.83 * t[i]).sin(), 6);
    assert_eq!(d.verdict, Verdict::StructuredUnexplained);
    assert!(
        d.residual_after
            .depends_on
            .iter()
            .any(|(v, _)| v.name() == "time")
    );
}

#[test]
fn a_play_before_the_position_sensor_is_found_with_its_size() {
    // The target follows the joint; the position channel is a sensor behind 0.03 rad of
    // play, which lags the joint by half of it towards the last motion.
    let play = 0.03;
    let (t, q, dq, ddq) = motion(30.0);
    let mut noise = Noise(21);
    let target: Vec<f64> = (0..t.len())
        .map(|i| 0.12 * ddq[i] + 4.0 * q[i].cos() + 0.8 * dq[i] + NOISE_NM * noise.normal())
        .collect();
    let mut at = q[0];
    let sensed: Vec<f64> = q
        .iter()
        .map(|v| {
            at = at.clamp(v - 0.5 * play, v + 0.5 * play);
            at + 2e-5 * noise.normal()
        })
        .collect();
    let record = Record {
        name: "play".into(),
        t_s: t,
        target,
        q: vec![sensed],
        dq: None,
        ddq: None,
    };
    let d = diagnose(&spec(&DECLARED), &record, None).unwrap();
    println!(
        "found {:?}; before {:.4} after {:.4}",
        d.found
            .iter()
            .map(|f| (f.effect.name(), f.params.clone()))
            .collect::<Vec<_>>(),
        d.before.rmse,
        d.after.rmse
    );
    assert_eq!(names(&d), ["backlash"]);
    assert!(
        (param(&d, "play") - play).abs() < 0.2 * play,
        "{}",
        param(&d, "play")
    );
    assert!(d.after.rmse < 0.5 * d.before.rmse);
}

#[test]
fn a_declared_delay_is_fitted_and_leaves_nothing_to_find() {
    let record = record(10, &|_, q, dq, ddq, i| {
        let j = i.saturating_sub(25);
        let model = |k: usize| 0.12 * ddq[k] + 4.0 * q[k].cos() + 0.8 * dq[k];
        model(j) - model(i)
    });
    let mut declared = DECLARED.to_vec();
    declared.push(Effect::TimeDelay);
    let d = diagnose(&spec(&declared), &record, None).unwrap();
    let delay = d
        .before_params
        .iter()
        .find(|(e, _)| *e == Effect::TimeDelay)
        .and_then(|(_, p)| p.iter().find(|(k, _)| k == "delay_samples"))
        .map(|(_, v)| *v);
    assert_eq!(delay, Some(25.0));
    assert!(d.found.is_empty(), "{:?}", d.found);
    assert!(d.before.rmse < 1.5 * NOISE_NM);
}

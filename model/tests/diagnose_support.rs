//! The weight-support error as a diagnosis (`exo_model::diagnosis::diagnose_support`), on
//! synthetic runs whose support falls short of the weight model's by a known line: the
//! learnt term is that line, in the rig file's units, with the sign the law adds.

use exo_model::diagnosis::{
    DiagnosisError, Preparation, SearchSettings, SupportDiagnosis, SupportRun, SupportSetpoint,
    SupportTerm, diagnose_support,
};

const SETPOINT: SupportSetpoint = SupportSetpoint {
    moment_nm: 3.0,
    misalignment_rad: 0.2,
    // Not 90 deg: the angle term must come out in the rig's angle, not the horizontal's.
    angle_offset_rad: 80.0 * std::f64::consts::PI / 180.0,
    alpha: 0.6,
};

const PREPARATION: Preparation = Preparation {
    cutoff_hz: None,
    holdout_fraction: 0.3,
};

/// The support the weight model asks at `q`, N m.
fn asked(q: f64) -> f64 {
    let s = SETPOINT;
    s.alpha * s.moment_nm * (q + s.angle_offset_rad + s.misalignment_rad).sin()
        / s.misalignment_rad.cos()
}

/// 20 s at 1 kHz of a two-sine motion; the support given is `asked - shortfall(t, q)`, with
/// a deterministic dither of 2 mN m as the sensor's noise.
fn run(shortfall: impl Fn(f64) -> f64) -> SupportRun {
    let t_s: Vec<f64> = (0..20_000).map(|i| i as f64 * 1e-3).collect();
    let q_rad: Vec<f64> = t_s
        .iter()
        .map(|t| {
            use std::f64::consts::TAU;
            -0.3 + 0.5 * (TAU * 0.3 * t).sin() + 0.2 * (TAU * 0.77 * t).sin()
        })
        .collect();
    let support_nm = q_rad
        .iter()
        .enumerate()
        .map(|(i, &q)| {
            let dither = 0.002 * ((i as f64 * 12.9898).sin() * 43758.5453).fract();
            asked(q) - shortfall(q) + dither
        })
        .collect();
    SupportRun {
        name: "synthetic".into(),
        t_s,
        q_rad,
        support_nm,
    }
}

/// What `diagnose_support` learns of `term` on `run` at [`SETPOINT`].
fn learn(term: SupportTerm, run: &SupportRun) -> SupportDiagnosis {
    diagnose_support(
        &SETPOINT,
        term,
        run,
        None,
        PREPARATION,
        SearchSettings::default(),
    )
    .expect("a diagnosis")
}

#[test]
fn the_theoretical_term_is_the_line_of_the_error_in_the_asked_support() {
    // The error is 0.4 tau_w - 0.3 N m at alpha 0.6: FFTF adds 0.4 tau_w + alpha (-0.5).
    let d = learn(SupportTerm::Theoretical, &run(|q| 0.4 * asked(q) - 0.3));
    assert!((d.slope - 0.4).abs() < 2e-3, "slope {}", d.slope);
    assert!(
        (d.intercept_nm + 0.5).abs() < 2e-3,
        "intercept {}",
        d.intercept_nm
    );
    let (before, with) = (d.as_recorded.before.rmse, d.with_term.before.rmse);
    assert!(before > 0.05, "the error as recorded: {before}");
    assert!(with < 0.005, "with the term, the dither is left: {with}");
}

#[test]
fn the_angle_term_is_the_line_of_the_error_in_the_rigs_angle() {
    // The error is alpha (0.3 q + 0.1): FFCM adds alpha (0.3 q + 0.1).
    let d = learn(
        SupportTerm::Angle,
        &run(|q| SETPOINT.alpha * (0.3 * q + 0.1)),
    );
    assert!((d.slope - 0.3).abs() < 2e-3, "slope {}", d.slope);
    assert!(
        (d.intercept_nm - 0.1).abs() < 2e-3,
        "intercept {}",
        d.intercept_nm
    );
    assert!(
        d.with_term.before.rmse < 0.005,
        "{}",
        d.with_term.before.rmse
    );
}

#[test]
fn a_run_without_support_is_refused() {
    let r = run(|_| 0.0);
    let none = SupportSetpoint {
        alpha: 0.0,
        ..SETPOINT
    };
    let err = diagnose_support(
        &none,
        SupportTerm::Theoretical,
        &r,
        None,
        PREPARATION,
        SearchSettings::default(),
    )
    .expect_err("nothing asked");
    assert!(
        matches!(&err, DiagnosisError::Spec(m) if m.contains("alpha 0")),
        "{err}"
    );
}

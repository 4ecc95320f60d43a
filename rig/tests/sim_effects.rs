//! `[sim.valve]` delay and rate limit, `[sim.pam.hysteresis]`: defaults, ranges, overrides.

mod common;

use common::{THREE_DOF, edit, issues, parse_ok, text_of};
use exo_rig::SimPamHysteresis;

/// The virtual elbow with `[sim.valve]`'s new keys and `[sim.pam.hysteresis]` removed.
fn bare_elbow() -> String {
    let text = text_of(common::ELBOW);
    let mut out = String::new();
    let mut in_hysteresis = false;
    for line in text.lines() {
        if line.starts_with('[') {
            in_hysteresis = line.starts_with("[sim.pam.hysteresis]");
        }
        if in_hysteresis || line.contains("delay_ms") || line.contains("rate_limit_mpa_s") {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    assert!(!out.contains("hysteresis]") && !out.contains("delay_ms"));
    out
}

#[test]
fn absent_keys_take_their_defaults() {
    let sim = parse_ok(&bare_elbow(), &[]).sim.expect("sim");
    assert_eq!(sim.valve.delay_s, 0.0);
    assert_eq!(sim.valve.rate_limit_pa_s, 0.0);
    assert_eq!(sim.pam_hysteresis, SimPamHysteresis::default());
    assert!(!sim.pam_hysteresis.enabled);
}

#[test]
fn shipped_elbow_has_every_effect_off_and_the_3dof_rig_on() {
    let elbow = parse_ok(&text_of(common::ELBOW), &[]).sim.expect("sim");
    assert_eq!(elbow.valve.delay_s, 0.0);
    assert_eq!(elbow.valve.rate_limit_pa_s, 0.0);
    assert_eq!(
        elbow.pam_hysteresis,
        SimPamHysteresis::default(),
        "the file spells out the defaults"
    );
    let three = parse_ok(&text_of(THREE_DOF), &[]).sim.expect("sim");
    assert_eq!(three.valve.delay_s, 0.005);
    assert_eq!(three.valve.rate_limit_pa_s, 5.0e6);
    assert!(three.pam_hysteresis.enabled);
}

#[test]
fn values_are_converted_to_si() {
    let text = edit(
        &text_of(common::ELBOW),
        &[
            ("# delay_ms = 0.0", "delay_ms = 12.5"),
            ("# rate_limit_mpa_s = 0.0", "rate_limit_mpa_s = 2"),
            ("friction_n_per_mpa = 300.0", "friction_n_per_mpa = 150"),
            ("asymmetry = 0.3", "asymmetry = -0.25"),
            ("viscous_n_s = 300.0", "viscous_n_s = 0"),
        ],
    );
    let sim = parse_ok(&text, &[]).sim.expect("sim");
    assert_eq!(sim.valve.delay_s, 0.0125);
    assert_eq!(sim.valve.rate_limit_pa_s, 2.0e6);
    let h = sim.pam_hysteresis;
    assert!((h.friction_n_per_pa - 150e-6).abs() < 1e-15);
    assert_eq!(h.asymmetry, -0.25);
    assert_eq!(h.viscous_n_s, 0.0);
}

#[test]
fn overrides_switch_the_effects_on() {
    let sim = parse_ok(
        &bare_elbow(),
        &[
            "sim.valve.delay_ms=5",
            "sim.valve.rate_limit_mpa_s=1.5",
            "sim.pam.hysteresis.enabled=true",
            "sim.pam.hysteresis.exponent=2",
        ],
    )
    .sim
    .expect("sim");
    assert_eq!(sim.valve.delay_s, 0.005);
    assert_eq!(sim.valve.rate_limit_pa_s, 1.5e6);
    assert!(sim.pam_hysteresis.enabled);
    assert_eq!(sim.pam_hysteresis.exponent, 2.0);
    assert_eq!(
        sim.pam_hysteresis.friction_n, 3.0,
        "others keep their defaults"
    );
    let sim = parse_ok(
        &text_of(common::ELBOW),
        &["sim.pam.hysteresis.enabled=true"],
    )
    .sim
    .expect("sim");
    assert!(sim.pam_hysteresis.enabled);
}

#[test]
fn out_of_range_values_are_reported_with_their_key() {
    let got = issues(
        &bare_elbow(),
        &[
            "sim.valve.delay_ms=101",
            "sim.valve.rate_limit_mpa_s=-1",
            "sim.pam.hysteresis.asymmetry=1",
            "sim.pam.hysteresis.presliding_contraction=0",
            "sim.pam.hysteresis.exponent=0.5",
            "sim.pam.hysteresis.friction_n=600",
            "sim.pam.hysteresis.viscous_n_s=nan",
            "sim.pam.hysteresis.enabled=1",
            "sim.pam.hysteresis.width=3",
        ],
    );
    let expect = [
        "sim.valve.delay_ms: must be in [0, 100] ms (got 101)",
        "sim.valve.rate_limit_mpa_s: must be a finite number >= 0 MPa/s (got -1)",
        "sim.pam.hysteresis.asymmetry: must be in (-1, 1) (got 1)",
        "sim.pam.hysteresis.presliding_contraction: must be in [0.0001, 0.05] (got 0)",
        "sim.pam.hysteresis.exponent: must be in [1, 10] (got 0.5)",
        "sim.pam.hysteresis.friction_n: must be in [0, 500] N (got 600)",
        "sim.pam.hysteresis.viscous_n_s: must be in [0, 5000] N s (got NaN)",
        "sim.pam.hysteresis.enabled: expected a boolean",
        "sim.pam.hysteresis.width: unknown key",
    ];
    for e in expect {
        assert!(
            got.iter().any(|issue| issue.contains(e)),
            "missing `{e}` in {got:#?}"
        );
    }
}

#[test]
fn file_issues_name_the_line() {
    let text = edit(
        &text_of(common::ELBOW),
        &[("# delay_ms = 0.0", "delay_ms = -2")],
    );
    let got = issues(&text, &[]);
    let line = common::line_of(&text, "delay_ms = -2");
    assert!(
        got.iter()
            .any(|i| i.contains(&format!(":{line}:")) && i.contains("sim.valve.delay_ms")),
        "{got:#?}"
    );
}

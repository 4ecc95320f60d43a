//! `--set key.path=value` overrides: applied before validation, checked like the file.

mod common;

use common::{THREE_DOF, edit, elbow_with, issues, line_of, parse, parse_ok, pendulum, text_of};
use exo_rig::{BusConfig, Origin, StopBehaviour};

fn elbow() -> String {
    text_of(common::ELBOW)
}

#[test]
fn dotted_key_override_changes_the_value() {
    let rig = parse_ok(&elbow(), &["sim.valve.tau_ms=40", "period_us = 500"]);
    assert_eq!(rig.sim.expect("sim").valve.tau_s, 0.040);
    assert_eq!(rig.period_ns, 500_000);
}

#[test]
fn indexed_overrides_change_joint_and_sim_joint_values() {
    let rig = parse_ok(
        &elbow(),
        &[
            "joints[0].limits.max_deg=80",
            "sim.joints[0].mass_kg=2",
            "rt.lock_memory=false",
        ],
    );
    assert_eq!(rig.joints[0].limits.max_rad, 80.0f64.to_radians());
    assert_eq!(pendulum(&rig.sim.expect("sim").joints[0]).mass_kg, 2.0);
    assert!(!rig.rt.lock_memory);
}

#[test]
fn joint_name_selects_the_array_entry() {
    let rig = parse_ok(
        &text_of(THREE_DOF),
        &[
            "joints[elbow].pid.kp=1000",
            "sim.joints[shoulder_flexion].mass_kg=3.5",
        ],
    );
    let kp: Vec<f64> = rig.joints.iter().map(|j| j.pid.kp).collect();
    assert_eq!(kp, [34_377.5, 34_377.5, 1000.0]);
    let mass: Vec<f64> = rig
        .sim
        .expect("sim")
        .joints
        .iter()
        .map(|j| match j.link {
            exo_rig::SimLink::Mdh(link) => link.mass_kg,
            exo_rig::SimLink::Pendulum(p) => p.mass_kg,
        })
        .collect();
    assert_eq!(mass, [0.4, 3.5, 1.5]);
}

#[test]
fn bare_word_is_a_string_and_overrides_may_add_keys() {
    let rig = parse_ok(&elbow(), &["bus.kind=socketcan", "bus.interface=can0"]);
    assert_eq!(
        rig.bus,
        BusConfig::SocketCan {
            interface: "can0".into()
        }
    );
    let vent = elbow_with(&[
        ("behaviour = \"ramp\"", "behaviour = \"vent\""),
        ("ramp_ms = 100", ""),
    ]);
    let rig = parse_ok(&vent, &["stop.behaviour=ramp", "stop.ramp_ms=50"]);
    assert_eq!(rig.stop, StopBehaviour::Ramp { duration_s: 0.050 });
    let rig = parse_ok(&vent, &["stop.behaviour=\"hold\""]);
    assert_eq!(rig.stop, StopBehaviour::Hold);
}

#[test]
fn override_may_create_a_missing_table() {
    let text = elbow_with(&[
        (
            "[sim.valve]                         # VPPM-6L pressure response",
            "",
        ),
        ("tau_ms = 30.0", ""),
        ("noise_kpa = 0.5", ""),
    ]);
    // Reported at the `[sim]` header (line 80 of the shipped file).
    assert_eq!(line_of(&text, "[sim]"), 80);
    assert_eq!(
        issues(&text, &[]),
        ["config/rigs/virtual-elbow.toml:80: sim.valve: missing required key"]
    );
    let sim = parse_ok(&text, &["sim.valve.tau_ms=25"]).sim.expect("sim");
    assert_eq!(sim.valve.tau_s, 0.025);
    assert_eq!(sim.valve.noise_pa, 0.0);
}

#[test]
fn overridden_value_is_validated_and_names_the_override() {
    let err = parse(&elbow(), &["sim.valve.tau_ms=-4"]).expect_err("tau < 0");
    assert_eq!(err.issues.len(), 1);
    assert_eq!(
        err.issues[0].origin,
        Origin::Override {
            arg: "sim.valve.tau_ms=-4".into()
        }
    );
    assert_eq!(
        err.to_string(),
        "--set sim.valve.tau_ms=-4: sim.valve.tau_ms: must be in (0, 1000] ms (got -4)"
    );
}

#[test]
fn overridden_values_get_the_file_checks() {
    assert_eq!(
        issues(&elbow(), &["sim.valve.tau_ms=nan", "rt.priority=high"]),
        [
            "--set sim.valve.tau_ms=nan: sim.valve.tau_ms: must be in (0, 1000] ms (got NaN)",
            "--set rt.priority=high: rt.priority: expected an integer, got a string (\"high\")",
        ]
    );
}

#[test]
fn unknown_override_key_is_rejected() {
    assert_eq!(
        issues(&elbow(), &["sim.valve.tau=40", "joints[0].pid.kq=1"]),
        [
            "--set sim.valve.tau=40: sim.valve.tau: unknown key \
             (expected one of: tau_ms, noise_kpa)",
            "--set joints[0].pid.kq=1: joints[0].pid.kq: unknown key \
             (expected one of: kp, ki, kd, derivative_cutoff_hz, bias)",
        ]
    );
}

#[test]
fn malformed_overrides_are_issues() {
    assert_eq!(
        issues(
            &elbow(),
            &[
                "sim.valve.tau_ms",
                "joints[3].pid.kp=1",
                "joints[knee].pid.kp=1",
                "joints[0.pid.kp=1",
                "rt.priority.x=1",
            ]
        ),
        [
            "--set sim.valve.tau_ms: malformed override (expected key.path=value)",
            "--set joints[3].pid.kp=1: joints[3].pid.kp: index 3 out of range \
             (`joints` has 1 entry)",
            "--set joints[knee].pid.kp=1: joints[knee].pid.kp: no entry of `joints` has \
             name = \"knee\"",
            "--set joints[0.pid.kp=1: joints[0.pid.kp: malformed key path: `joints[0` \
             (expected `key[index]` or `key[name]`)",
            "--set rt.priority.x=1: rt.priority.x: `rt.priority` is not a table",
        ]
    );
    // Not TOML and not a bare word: the TOML error, rather than a string with a quote in it.
    let found = issues(&elbow(), &["name=\"unclosed"]);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].starts_with("--set name=\"unclosed: name: invalid value: "),
        "{found:?}"
    );
}

#[test]
fn override_issues_come_after_file_issues() {
    let text = elbow_with(&[("priority = 80", "priority = 100")]);
    assert_eq!(
        issues(&text, &["overrun.max_consecutive=0"]),
        [
            "config/rigs/virtual-elbow.toml:11: rt.priority: must be in [1, 99] (got 100)",
            "--set overrun.max_consecutive=0: overrun.max_consecutive: must be in [1, 10000] (got 0)",
        ]
    );
}

#[test]
fn override_replaces_the_value_of_the_file() {
    // The file's bad value is gone once overridden: only the override counts.
    let text = edit(&elbow(), &[("tau_ms = 30.0", "tau_ms = 5000")]);
    let rig = parse_ok(&text, &["sim.valve.tau_ms=30"]);
    assert_eq!(rig.sim.expect("sim").valve.tau_s, 0.030);
}

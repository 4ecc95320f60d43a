//! `exoctl model excite` and `exoctl model identify`: 001_39357a64c1087311.txt sec. 2.2 on
//! the simulated 5-DOF torque rig, sensor noise, torque ripple, cogging and quantisation on.
//! A 5th-order excitation of condition number below 100 (001: 88.78) is run by
//! `exoctl sim run`; the base parameters identified on it predict the torques of a
//! different, 3rd-order trajectory with a relative error below 001's 7.62 %. Run with
//! `--nocapture` to see the numbers.

use std::path::{Path, PathBuf};
use std::process::Command;

mod offline;

use offline::exoctl;

fn rig() -> String {
    format!(
        "{}/../config/rigs/upper-limb-5dof-torque.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

const JOINTS: [&str; 5] = ["shoulder1", "shoulder2", "shoulder3", "elbow", "wrist"];

fn temp(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("exoctl-rbid-{tag}-{}.csv", std::process::id()))
}

/// The plant as identification sees it: nobody in the rig (the file's wearer holds every
/// joint at its start with a spring-damper, a torque no robot model has), and shoulder
/// derivative gains of 5 N m s/rad. With the file's kd (18, 12, 16 N m s/rad, placed on the
/// diagonal of M at q = 0) the loop chatters at the cycle rate near shoulder1 = 30 deg,
/// shoulder3 = 50 deg, and the 3rd-order trajectory below trips the velocity interlock
/// there.
fn plant() -> Vec<String> {
    let mut sets = Vec::new();
    for j in JOINTS {
        sets.push(format!(
            "sim.joints[{j}].human.intent_stiffness_nm_per_rad=0"
        ));
        sets.push(format!(
            "sim.joints[{j}].human.intent_damping_nm_s_per_rad=0"
        ));
    }
    for j in &JOINTS[..3] {
        sets.push(format!("joints[{j}].pid.kd=5"));
    }
    sets.into_iter()
        .flat_map(|s| ["--set".to_string(), s])
        .collect()
}

/// `exoctl model excite` of `order` at 0.2 Hz (5 s periods, 3 of them) into `out`: the
/// condition number it prints, and its output.
fn excite(order: usize, seed: u64, out: &Path) -> (f64, String) {
    let text = exoctl(&[
        "--rig".into(),
        rig(),
        "model".into(),
        "excite".into(),
        "--order".into(),
        order.to_string(),
        "--base-hz".into(),
        "0.2".into(),
        "--seed".into(),
        seed.to_string(),
        "--out".into(),
        out.display().to_string(),
    ]);
    let cond = text
        .lines()
        .find_map(|l| l.strip_prefix("condition number "))
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no condition number in {text}"));
    (cond, text)
}

/// `exoctl sim run` of the table `table` for 16 s (the 15 s trajectory and a rest) into
/// `out`.
fn simulate(table: &Path, out: &Path) -> String {
    let mut a: Vec<String> = [
        "--rig".into(),
        rig(),
        "sim".into(),
        "run".into(),
        "--traj".into(),
        format!("csv:file={}", table.display()),
        "--for".into(),
        "16s".into(),
        "--out".into(),
        out.display().to_string(),
    ]
    .into();
    a.extend(plant());
    exoctl(&a)
}

/// The total of a `relative torque error on ... (kind...): ...; total X %` line.
fn total_error(text: &str, kind: &str) -> f64 {
    text.lines()
        .find(|l| l.starts_with("# relative torque error") && l.contains(kind))
        .and_then(|l| l.rsplit("total ").next())
        .and_then(|v| v.trim_end_matches(" %").parse().ok())
        .unwrap_or_else(|| panic!("no {kind} error in {text}"))
}

#[test]
fn a_fifth_order_excitation_identifies_a_model_that_predicts_a_new_trajectory() {
    let (excitation, validation) = (temp("excite"), temp("validate"));
    let (run, held_out) = (temp("run"), temp("held-out"));
    let (cond, text) = excite(5, 1, &excitation);
    println!("{text}");
    assert!(cond < 100.0, "condition number {cond}");
    let (cond_validation, text) = excite(3, 2, &validation);
    println!("{text}");
    for (table, out) in [(&excitation, &run), (&validation, &held_out)] {
        let summary = simulate(table, out);
        println!("{summary}");
        assert!(summary.contains("stop: run_complete"), "{summary}");
    }

    let mut a: Vec<String> = [
        "--rig".into(),
        rig(),
        "model".into(),
        "identify".into(),
        "--recording".into(),
        run.display().to_string(),
        "--validate".into(),
        held_out.display().to_string(),
    ]
    .into();
    a.extend(plant());
    let report = exoctl(&a);
    println!("{report}");
    let fit = total_error(&report, "(fit)");
    let validated = total_error(&report, "(validation");
    // The simulated drives' Coulomb friction turns with 0.29 deg/s; the rig file's model
    // with 2 deg/s: a Coulomb column closer to the plant's predicts better.
    a.extend(["--coulomb-smoothing-deg-s".into(), "0.3".into()]);
    let closer = total_error(&exoctl(&a), "(validation");
    println!("with v_eps = 0.3 deg/s: {closer:.2} % on the new trajectory");
    assert!(closer < validated, "{closer} vs {validated}");
    println!(
        "excitation cond {cond:.2} (validation trajectory {cond_validation:.2}); relative \
         torque error {fit:.2} % on the run, {validated:.2} % on the new trajectory (001: 7.62 %)"
    );
    assert!(validated < 7.62, "validation error {validated} %");
    // The friction is the file's (viscous 0.3 N m s/rad, Coulomb 0.5 N m at the shoulders).
    let value = |name: &str| -> f64 {
        report
            .lines()
            .find(|l| l.trim_end().ends_with(&format!("  {name}")))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name} in {report}"))
    };
    for (name, truth, tolerance) in [("FC1", 0.5, 0.05), ("FC2", 0.5, 0.05), ("FV1", 0.3, 0.05)] {
        let got = value(name);
        assert!(
            (got - truth).abs() < tolerance,
            "{name} = {got}, file {truth}"
        );
    }
    for file in [excitation, validation, run, held_out] {
        let _ = std::fs::remove_file(file);
    }
}

#[test]
fn identify_refuses_a_rig_without_a_declared_model() {
    let out = temp("no-model");
    let output = Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args([
            "--rig",
            &format!(
                "{}/../config/rigs/virtual-elbow.toml",
                env!("CARGO_MANIFEST_DIR")
            ),
            "model",
            "excite",
            "--base-hz",
            "0.2",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("exoctl runs");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("has no [model]"), "{stderr}");
}

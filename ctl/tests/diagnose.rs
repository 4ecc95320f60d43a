//! `exoctl model diagnose` on records of the simulator (`exoctl sim run` of
//! `config/rigs/identification-pendulum.toml`, one undeclared effect switched on with
//! `--set`) and on the real EMPS records (`tests/data/emps/`).

use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};
use std::process::Command;

use exo_tests::{TempDir, rig_file, workspace_root};
use serde_json::Value;

/// The torque sensor's noise in the rig file, N m: the floor a full model leaves.
const SENSOR_NOISE_NM: f64 = 0.02;

fn exoctl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args(args)
        .output()
        .expect("exoctl runs")
}

fn ok(args: &[&str]) -> String {
    let out = exoctl(args);
    assert!(
        out.status.success(),
        "exoctl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The excitation: three sines on the arm, the phase pausing 0.5 s every 4 s (so the joint
/// also rests), as a trajectory table in degrees.
fn excitation(dir: &Path) -> PathBuf {
    let path = dir.join("excitation.csv");
    let mut text = String::from("t_s,arm_deg\n");
    let mut phase = 0.0;
    for i in 0..31_000 {
        let t = i as f64 * 0.001;
        let c = t % 4.0;
        let speed = if c < 2.5 {
            1.0
        } else if c < 3.0 {
            0.5 * (1.0 + (PI * (c - 2.5) / 0.5).cos())
        } else if c < 3.5 {
            0.0
        } else {
            0.5 * (1.0 - (PI * (c - 3.5) / 0.5).cos())
        };
        let q = -0.3
            + [(0.45, 0.23), (0.2, 0.61), (0.08, 1.13)]
                .iter()
                .map(|(a, f)| a * (TAU * f * phase).sin())
                .sum::<f64>();
        if i % 10 == 0 {
            text.push_str(&format!("{t:.3},{:.5}\n", q.to_degrees()));
        }
        phase += speed * 0.001;
    }
    std::fs::write(&path, text).unwrap();
    path
}

/// 30 s of the pendulum following the excitation with `sets`; the record's path.
fn simulate(dir: &Path, name: &str, sets: &[String]) -> PathBuf {
    let out = dir.join(format!("{name}.csv"));
    let traj = format!("csv:file={}", excitation(dir).display());
    let rig = rig_file("identification-pendulum.toml");
    let mut args = vec![
        "--rig".to_string(),
        rig.display().to_string(),
        "sim".into(),
        "run".into(),
        "--for".into(),
        "30s".into(),
        "--traj".into(),
        traj,
        "--out".into(),
        out.display().to_string(),
        "--set".into(),
        "sim.joints[arm].start_deg=-17.19".into(),
    ];
    for s in sets {
        args.push("--set".into());
        args.push(s.clone());
    }
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&refs);
    out
}

fn spec(name: &str) -> String {
    workspace_root()
        .join("config/diagnose")
        .join(name)
        .display()
        .to_string()
}

fn diagnose(data: &Path, spec: &str, extra: &[&str]) -> Value {
    let data = data.display().to_string();
    let mut args = vec![
        "model", "diagnose", "--data", &data, "--spec", spec, "--json",
    ];
    args.extend_from_slice(extra);
    serde_json::from_str(&ok(&args)).expect("JSON")
}

fn found(d: &Value) -> Vec<String> {
    d["found"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["effect"].as_str().unwrap().to_string())
        .collect()
}

fn found_param(d: &Value, name: &str) -> f64 {
    d["found"][0]["params"][name].as_f64().unwrap()
}

#[test]
fn each_undeclared_effect_of_the_simulator_is_named_and_the_error_falls_to_the_noise() {
    let dir = TempDir::new("diagnose-effects");
    let arm = "sim.joints[arm]";
    // (override, effect, parameter, its true value, tolerance)
    let cases = [
        (
            format!("{arm}.coulomb_nm=0.3"),
            "coulomb_friction",
            "coulomb",
            0.3,
            0.02,
        ),
        (
            format!("{arm}.spring_nm_per_rad=1.5"),
            "spring",
            "stiffness",
            1.5,
            0.03,
        ),
        (
            format!("{arm}.sensors.torque_offset_nm=0.2"),
            "offset",
            "offset",
            0.2,
            0.01,
        ),
        (
            format!("{arm}.sensors.torque_delay_ms=20"),
            "time_delay",
            "delay_s",
            0.020,
            0.0015,
        ),
        // The centre of mass 12 deg off the link's axis: gravity as cos(q + phi).
        (
            format!("{arm}.gravity_offset_deg=102"),
            "misalignment",
            "phi_deg",
            12.0,
            0.3,
        ),
    ];
    for (set, effect, param, truth, tolerance) in cases {
        let data = simulate(dir.path(), effect, &[set]);
        let d = diagnose(&data, &spec("pendulum.toml"), &[]);
        let (before, after) = (
            d["before"]["rmse"].as_f64().unwrap(),
            d["after"]["rmse"].as_f64().unwrap(),
        );
        println!(
            "{effect}: found {:?} {param} {:.4}; held-out RMSE {before:.4} -> {after:.4} N m; {}",
            found(&d),
            found_param(&d, param),
            d["residual"]["verdict"]
        );
        assert_eq!(found(&d), [effect]);
        assert!((found_param(&d, param) - truth).abs() < tolerance);
        // A joint with Coulomb friction that stops is held by static friction, with
        // whatever torque the loop leaves at that stop: no model of the state predicts it,
        // and it stays in the error (0.027-0.034 N m over starts 0.01 deg apart; the
        // backlash that would take a little of it is refused, see `search.rs`).
        let floor = match effect {
            "coulomb_friction" => 2.0,
            _ => 1.5,
        } * SENSOR_NOISE_NM;
        assert!(after < floor, "{effect}: {after}");
        assert!(after < 0.5 * before, "{effect}: {before} -> {after}");
    }
}

#[test]
fn a_play_before_the_angle_sensor_is_named_backlash() {
    // 1 deg of play between the joint and its encoder: the sensor stands still at each
    // reversal while the joint crosses the play, and the controller, closing on it, pushes.
    let dir = TempDir::new("diagnose-play");
    let data = simulate(
        dir.path(),
        "play",
        &["sim.joints[arm].sensors.backlash_deg=1".into()],
    );
    let d = diagnose(&data, &spec("pendulum.toml"), &[]);
    println!(
        "found {:?} {}; held-out RMSE {:.4} -> {:.4} N m; {} {:?}",
        found(&d),
        d["found"][0]["params"],
        d["before"]["rmse"].as_f64().unwrap(),
        d["after"]["rmse"].as_f64().unwrap(),
        d["residual"]["verdict"],
        d["residual"]["depends_on"]
    );
    assert_eq!(found(&d), ["backlash"]);
    let play = d["found"][0]["params"]["play"].as_f64().unwrap();
    assert!(
        (play - 1f64.to_radians()).abs() < 0.15 * 1f64.to_radians(),
        "{play}"
    );
    assert!(d["after"]["rmse"].as_f64().unwrap() < 1.5 * SENSOR_NOISE_NM);
}

#[test]
fn a_payload_is_weighed_against_the_rig_files_chain() {
    let dir = TempDir::new("diagnose-payload");
    let data = simulate(
        dir.path(),
        "payload",
        &["sim.joints[arm].payload.mass_kg=0.4".into()],
    );
    let d = diagnose(&data, &spec("pendulum-chain.toml"), &[]);
    println!("{}", serde_json::to_string_pretty(&d["found"]).unwrap());
    assert_eq!(found(&d), ["payload"]);
    assert!((found_param(&d, "mass_kg") - 0.4).abs() < 0.01);
    assert!(d["after"]["rmse"].as_f64().unwrap() < 1.5 * SENSOR_NOISE_NM);

    // A link 1.0 kg where the rig file says 0.9: the chain's torque is off by a scale
    // (the weight's 1/9; the inertia's less, its own part stays).
    let data = simulate(
        dir.path(),
        "heavier",
        &["sim.joints[arm].mass_kg=1.0".into()],
    );
    let d = diagnose(&data, &spec("pendulum-chain.toml"), &[]);
    println!("{}", serde_json::to_string_pretty(&d["found"]).unwrap());
    assert_eq!(found(&d)[0], "gain");
    assert!((found_param(&d, "gain") - 1.0 / 9.0).abs() < 0.005);
    assert!(d["after"]["rmse"].as_f64().unwrap() < 1.5 * SENSOR_NOISE_NM);
}

#[test]
fn clean_records_give_nothing_and_a_white_residual_on_19_of_20_seeds() {
    let dir = TempDir::new("diagnose-clean");
    let mut clean = 0;
    for seed in 1..=20 {
        let data = simulate(dir.path(), "clean", &[format!("sim.seed={seed}")]);
        let d = diagnose(&data, &spec("pendulum.toml"), &[]);
        let verdict = d["residual"]["verdict"].as_str().unwrap().to_string();
        println!("seed {seed}: found {:?}, {verdict}", found(&d));
        if found(&d).is_empty() && verdict == "consistent_with_noise" {
            clean += 1;
        }
    }
    assert!(clean >= 19, "{clean} of 20");
}

fn emps(file: &str) -> PathBuf {
    workspace_root().join("tests/data/emps").join(file)
}

#[test]
fn emps_coulomb_friction_is_found_with_the_published_parameters() {
    // Janot, Gautier and Brunot 2019: M ddq + Fv dq + Fc sign(dq) + offset.
    let published = [
        ("inertia", "inertia", 95.1089),
        ("viscous_friction", "viscous", 203.5034),
        ("coulomb_friction", "coulomb", 20.3935),
        ("offset", "offset", -3.1648),
    ];
    let est = emps("emps_est.csv");
    for validate in [None, Some(emps("emps_val.csv"))] {
        let v = validate.as_ref().map(|p| p.display().to_string());
        let extra: Vec<&str> = match &v {
            Some(p) => vec!["--validate", p],
            None => vec![],
        };
        let d = diagnose(&est, &spec("emps.toml"), &extra);
        let (before, after) = (
            d["before"]["nrmse"].as_f64().unwrap(),
            d["after"]["nrmse"].as_f64().unwrap(),
        );
        println!(
            "held out {}: found {:?}; NRMSE {:.1} % -> {:.1} %",
            v.as_deref().unwrap_or("the last 30 %"),
            found(&d),
            100.0 * before,
            100.0 * after
        );
        assert_eq!(found(&d)[0], "coulomb_friction");
        for (effect, name, value) in published {
            let fitted = d["after"]["params"][effect][name].as_f64().unwrap();
            println!("  {effect}.{name}: {fitted:.4} (published {value})");
            assert!(
                ((fitted - value) / value).abs() < 0.05,
                "{effect}.{name} {fitted} against {value}"
            );
        }
        assert!(before > 0.15 && before < 0.20, "{before}");
        assert!(after < 0.08, "{after}");
    }
}

#[test]
fn the_report_folder_has_the_plots_and_the_summary() {
    let dir = TempDir::new("diagnose-report");
    let data = simulate(
        dir.path(),
        "coulomb",
        &["sim.joints[arm].coulomb_nm=0.3".into()],
    );
    let report = dir.path().join("report");
    let text = ok(&[
        "model",
        "diagnose",
        "--data",
        &data.display().to_string(),
        "--spec",
        &spec("pendulum.toml"),
        "--report",
        &report.display().to_string(),
    ]);
    assert!(text.contains("found coulomb_friction"), "{text}");
    for file in [
        "residual_time.svg",
        "residual_position.svg",
        "residual_velocity.svg",
        "autocorrelation.svg",
        "measured_vs_predicted.svg",
        "summary.md",
    ] {
        assert!(report.join(file).is_file(), "{file}");
    }
    let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(summary.contains("coulomb_friction"), "{summary}");
}

#[test]
fn a_bad_spec_or_data_file_is_refused_with_the_file_and_the_key() {
    let dir = TempDir::new("diagnose-refusals");
    let spec_path = dir.path().join("bad.toml");
    std::fs::write(
        &spec_path,
        "target = \"force\"\ndeclared = [\"inertia\", \"drag\"]\n",
    )
    .unwrap();
    let data = emps("emps_est.csv").display().to_string();
    let out = exoctl(&[
        "model",
        "diagnose",
        "--data",
        &data,
        "--spec",
        &spec_path.display().to_string(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("bad.toml: declared[1]: no effect named 'drag'"),
        "{err}"
    );
    std::fs::write(
        &spec_path,
        "target = \"torque\"\ndeclared = [\"inertia\"]\n",
    )
    .unwrap();
    let out = exoctl(&[
        "model",
        "diagnose",
        "--data",
        &data,
        "--spec",
        &spec_path.display().to_string(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("emps_est.csv: no column 'torque'"), "{err}");
}

/// 003 sec. 2.1: 20 static postures over the elbow's range, each held 2 s after a 1 s move.
fn postures(dir: &Path) -> PathBuf {
    let path = dir.join("postures.csv");
    let (lo, hi) = (-85.0, 39.0);
    let mut text = String::from("t_s,elbow_deg\n");
    let mut t = 0.0;
    let mut previous = lo;
    for k in 0..20 {
        let q = lo + (hi - lo) * k as f64 / 19.0;
        for i in 0..300 {
            let x = (i as f64 / 100.0).min(1.0);
            let v = previous + (q - previous) * 0.5 * (1.0 - (PI * x).cos());
            text.push_str(&format!("{:.3},{v:.4}\n", t + i as f64 / 100.0));
        }
        t += 3.0;
        previous = q;
    }
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_misaligned_forearm_on_static_postures_is_found_as_in_003() {
    // able-elbow's relaxed participant: m_eq 1.93 kg, phi = 0.21 rad (003 Table 2).
    let dir = TempDir::new("diagnose-003");
    let data = dir.path().join("postures-run.csv");
    let rig = rig_file("able-elbow.toml");
    ok(&[
        "--rig",
        &rig.display().to_string(),
        "sim",
        "run",
        "--for",
        "60s",
        "--traj",
        &format!("csv:file={}", postures(dir.path()).display()),
        "--out",
        &data.display().to_string(),
        "--set",
        "sim.joints[elbow].start_deg=-85",
    ]);
    let d = diagnose(&data, &spec("able-elbow-weight.toml"), &[]);
    let (before, after) = (
        d["before"]["mae"].as_f64().unwrap(),
        d["after"]["mae"].as_f64().unwrap(),
    );
    println!(
        "found {:?}; held-out MAE {before:.4} -> {after:.4} N m ({:.0}x); phi {:.4} rad",
        found(&d),
        before / after,
        found_param(&d, "phi_rad")
    );
    assert_eq!(found(&d)[0], "misalignment");
    assert!((found_param(&d, "phi_rad") - 0.21).abs() < 0.01);
    // 003: 1.9 N without the angle, 0.62 N with it.
    assert!(before > 2.5 * after, "{before} {after}");

    // The same postures through eq. (5) itself, by Levenberg-Marquardt.
    let text = ok(&[
        "--rig",
        &rig.display().to_string(),
        "model",
        "weight",
        "--recording",
        &data.display().to_string(),
    ]);
    println!("{text}");
    let value = |key: &str| -> f64 {
        let line = text.lines().find(|l| l.starts_with(key)).unwrap();
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    assert!((value("m_eq_kg") - 1.93).abs() < 0.02);
    assert!((value("misalignment_deg").to_radians() - 0.21).abs() < 0.005);
    let mae = |label: &str| -> f64 {
        let line = text.lines().find(|l| l.contains(label)).unwrap();
        let after = line.split("MAE ").nth(1).unwrap();
        after.split(' ').next().unwrap().parse().unwrap()
    };
    let (without, with) = (mae("without the misalignment"), mae("with it"));
    assert!(
        without > 2.5 * with,
        "MAE {without} N without, {with} N with"
    );
}

#[test]
fn the_pandas_published_model_is_diagnosed_joint_by_joint() {
    let log = workspace_root().join("../shared/data/franka/exciting_traj_1.csv");
    if !log.is_file() {
        println!(
            "SKIPPED: {} is absent (the Franka Panda's log is not in the repository; \
             docs/examples/franka-diagnosis/ holds its diagnosis)",
            log.display()
        );
        return;
    }
    for joint in [2, 4, 7] {
        let spec = workspace_root()
            .join(format!("docs/examples/franka-diagnosis/joint{joint}.toml"))
            .display()
            .to_string();
        let d = diagnose(&log, &spec, &[]);
        let (before, after) = (
            d["before"]["nrmse"].as_f64().unwrap(),
            d["after"]["nrmse"].as_f64().unwrap(),
        );
        println!(
            "joint {joint}: found {:?}; NRMSE {:.1} % -> {:.1} %; {}",
            found(&d),
            100.0 * before,
            100.0 * after,
            d["residual"]["verdict"]
        );
        assert!(after <= before);
        assert!(d["residual"]["verdict"].is_string());
    }
}

#[test]
fn a_table_of_twenty_postures_is_enough_for_the_misalignment() {
    // 003 sec. 2.1 as a table: one row per posture (1 s apart), the cuff force of a 1.93 kg
    // forearm misaligned by 0.21 rad, with a deterministic 0.1 N of noise.
    let dir = TempDir::new("diagnose-table");
    let data = dir.path().join("postures.csv");
    let mut text = String::from("t,q_deg,force\n");
    for k in 0..20 {
        let q = (-85.94 + (39.53 + 85.94) * k as f64 / 19.0_f64).to_radians();
        let noise = 0.1 * (k as f64 * 2.3).sin();
        let force = 1.93 * 9.81 * (q + 0.21).cos() / 0.21f64.cos() + noise;
        text.push_str(&format!("{k},{:.4},{force:.5}\n", q.to_degrees()));
    }
    std::fs::write(&data, text).unwrap();
    let spec_path = dir.path().join("spec.toml");
    std::fs::write(
        &spec_path,
        "target = \"force\"\ndeclared = [\"gravity\"]\n[channels]\nq = \"q_deg\"\n",
    )
    .unwrap();
    let d = diagnose(&data, &spec_path.display().to_string(), &[]);
    let (before, after) = (
        d["before"]["mae"].as_f64().unwrap(),
        d["after"]["mae"].as_f64().unwrap(),
    );
    println!("found {:?}; MAE {before:.3} -> {after:.3} N", found(&d));
    assert_eq!(found(&d), ["misalignment"]);
    assert!((found_param(&d, "phi_rad") - 0.21).abs() < 0.01);
    assert!(before > 2.5 * after);
}

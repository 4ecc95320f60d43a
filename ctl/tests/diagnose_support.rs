//! `exoctl model diagnose --support`: 003's learning of the weight-support feed-forward
//! from the residual diagnosis of recorded runs, on recordings that `exoctl sim run` writes
//! of `able-elbow` with a participant making reaches and a drive whose cables pull back like
//! a spring that the model lacks.

use std::process::Command;

mod offline;

use offline::exoctl;

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// `--rig able-elbow model diagnose --support term`.
fn support(term: &str) -> Vec<String> {
    args(&["--rig", &rig(), "model", "diagnose", "--support", term])
}

/// `exoctl --rig able-elbow model diagnose --support term` with `more` arguments, which
/// must be refused (exit code 2): its stderr.
fn refused(term: &str, more: &[String]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args(support(term))
        .args(more)
        .output()
        .expect("exoctl runs");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    stderr
}

/// The participant and the undeclared cable spring, as `--set` pairs.
fn participant() -> Vec<String> {
    let h = "sim.joints[elbow].human";
    let sets = [
        format!("{h}.intent_stiffness_nm_per_rad=15"),
        format!("{h}.intent_damping_nm_s_per_rad=1"),
        format!("{h}.intent_deg=30"),
        format!("{h}.intent_centre_deg=-20"),
        format!("{h}.intent_profile=reach"),
        format!("{h}.intent_hz={}", 1.0 / 5.2),
        format!("{h}.intent_move_s=0.6"),
        format!("{h}.intent_start_s=1"),
        "sim.joints[elbow].start_deg=-50".to_string(),
        "sim.joints[elbow].spring_nm_per_rad=1.0".to_string(),
        "sim.joints[elbow].spring_preload_nm=0.3".to_string(),
    ];
    sets.iter()
        .flat_map(|s| ["--set".to_string(), s.clone()])
        .collect()
}

fn rig() -> String {
    format!(
        "{}/../config/rigs/able-elbow.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Records `law` for 20 s with `extra` overrides into a temporary CSV.
fn record(law: &str, extra: &[String], tag: &str) -> std::path::PathBuf {
    let out = std::env::temp_dir().join(format!("exoctl-ff-{tag}-{}.csv", std::process::id()));
    let mut a = args(&[
        "--rig",
        &rig(),
        "sim",
        "run",
        "--law",
        law,
        "--for",
        "20s",
        "--out",
    ]);
    a.push(out.display().to_string());
    a.extend(participant());
    a.extend(extra.iter().cloned());
    exoctl(&a);
    out
}

/// `exoctl model diagnose --support term` on `recording`: the rig-file lines it prints
/// (from the `# add to` line on) and all it printed.
fn fit(recording: &std::path::Path, term: &str, extra: &[String]) -> (String, String) {
    let mut a = support(term);
    a.extend(args(&["--from", "3s"]));
    a.extend(["--data".to_string(), recording.display().to_string()]);
    a.extend(participant());
    a.extend(extra.iter().cloned());
    let out = exoctl(&a);
    let at = out.find("# add to").expect("the rig-file lines");
    (out[at..].to_string(), out)
}

/// The `key = value` lines of a fit as `--set joints[elbow].weight_support.key=value`, and
/// the held-out MAE of the run as recorded and with the term, as its source line reports.
fn as_overrides(fit: &str) -> (Vec<String>, f64, f64) {
    let mut sets = Vec::new();
    let mut mae = (f64::NAN, f64::NAN);
    for line in fit.lines().filter(|l| !l.starts_with('#')) {
        let (key, value) = line.split_once(" = ").expect("key = value");
        if key == "feedforward_source" {
            let at = value.find("held-out MAE ").expect("the MAE in the source") + 13;
            let mut numbers = value[at..].split(' ');
            mae.0 = numbers.next().unwrap().parse().unwrap();
            assert_eq!(numbers.next(), Some("->"), "{value}");
            mae.1 = numbers.next().unwrap().parse().unwrap();
        } else {
            sets.push("--set".to_string());
            sets.push(format!("joints[elbow].weight_support.{key}={value}"));
        }
    }
    (sets, mae.0, mae.1)
}

#[test]
fn the_diagnosed_feed_forward_lowers_the_error_of_the_next_run() {
    let bc = record("weight-support-bc", &[], "bc");
    let (fftf_fit, printed) = fit(&bc, "theoretical", &[]);
    println!("{printed}");
    // The diagnosis of the error as recorded, then with the term declared.
    assert!(printed.contains("the error as recorded:"), "{printed}");
    assert!(
        printed.contains("declared: gravity, misalignment, gain, offset"),
        "{printed}"
    );
    assert!(fftf_fit.starts_with("# add to [joints.weight_support] of joint elbow\n"));
    assert!(fftf_fit.contains("feedforward_source = \""), "{fftf_fit}");
    assert!(fftf_fit.contains("(weight-support-bc, 3.0-"), "{fftf_fit}");
    let (fftf_sets, bc_mae, bc_with_term) = as_overrides(&fftf_fit);
    assert_eq!(fftf_sets.len(), 4, "two keys: {fftf_sets:?}");
    // The term lowers the held-out error of the run it was learnt on.
    assert!(bc_with_term < 0.85 * bc_mae, "{bc_mae} -> {bc_with_term}");

    let fftf = record("weight-support-fftf", &fftf_sets, "fftf");
    // A run of another mode is not held out: its support holds the term already.
    let mut more = args(&["--data", &bc.display().to_string()]);
    more.extend(args(&["--validate", &fftf.display().to_string()]));
    more.extend(participant());
    let stderr = refused("theoretical", &more);
    assert!(
        stderr.contains("recorded under weight-support-fftf, --data under weight-support-bc"),
        "{stderr}"
    );
    let (ffcm_fit, printed) = fit(&fftf, "angle", &fftf_sets);
    println!("{printed}");
    let (ffcm_sets, fftf_mae, _) = as_overrides(&ffcm_fit);
    assert!(ffcm_fit.contains("ff_position_nm_per_deg = "), "{ffcm_fit}");

    let mut both = fftf_sets.clone();
    both.extend(ffcm_sets);
    let ffcm = record("weight-support-ffcm", &both, "ffcm");
    // A diagnosis of the FFCM run reports that run's held-out MAE.
    let (_, ffcm_mae, _) = as_overrides(&fit(&ffcm, "angle", &both).0);
    println!("held-out MAE: bc {bc_mae} fftf {fftf_mae} ffcm {ffcm_mae} N m");
    assert!(fftf_mae < 0.85 * bc_mae, "bc {bc_mae} fftf {fftf_mae}");
    assert!(
        ffcm_mae < 0.85 * fftf_mae,
        "fftf {fftf_mae} ffcm {ffcm_mae}"
    );
    for file in [bc, fftf, ffcm] {
        let _ = std::fs::remove_file(file);
    }
}

#[test]
fn a_recording_without_weight_support_rows_is_refused() {
    let transparent = record("transparent", &[], "tr");
    let stderr = refused(
        "angle",
        &args(&["--data", &transparent.display().to_string()]),
    );
    assert!(
        stderr.contains("no rows enabled under a weight-support mode (bc, fftf, ffcm) from 0 s"),
        "{stderr}"
    );
    let _ = std::fs::remove_file(transparent);
}

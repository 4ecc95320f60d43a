//! Acceptance: every rig file shipped in `config/rigs` runs ten seconds of its own PID in
//! `exoctl sim run` without a protective stop and without a joint leaving its limits.
//!
//! The directory is read at test time, so a new rig file is covered without touching this
//! test. Each joint follows a 0.2 Hz sine built from the rig itself (see [`sine_for`]); the
//! limits and start angles come from the rig as `exo_rig` parses it, the same parse exoctl
//! runs.

use std::path::{Path, PathBuf};
use std::process::Command;

use exo_rig::Rig;

/// Length of every run, s (the `--for` of the runs).
const RUN_S: &str = "10s";
/// Sine frequency, Hz.
const FREQ_HZ: f64 = 0.2;
/// Sine amplitude as a fraction of the joint's range.
const AMPLITUDE: f64 = 0.2;
/// Largest clearance kept between the sine and a limit, as a fraction of the range.
const CLEARANCE: f64 = 0.1;

fn rigs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs")
}

/// Every `*.toml` in `config/rigs`, sorted by name.
fn rig_files() -> Vec<PathBuf> {
    let dir = rigs_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("directory entry").path())
        .filter(|path| path.extension().is_some_and(|ext| ext == "toml"))
        .collect();
    files.sort();
    files
}

/// The `sine:` trajectory of one joint with limits `[min_deg, max_deg]` that starts at rest at
/// `start_deg`, its simulated start angle.
///
/// Amplitude `a` = 20 % of the range. The sine keeps a clearance `m` from both limits:
/// 10 % of the range, or less where the start angle itself is closer to a limit. Its offset
/// is the centre of the range, moved as little as needed so that the start angle lies on the
/// sine and the sine inside `[min + m, max - m]`; the phase then puts the reference at the
/// start angle at t = 0. A reference that jumped away from where the joint rests would kick
/// every PID at enable and test the step response rather than the rig.
fn sine_for(joint: &str, min_deg: f64, max_deg: f64, start_deg: f64) -> String {
    let range = max_deg - min_deg;
    let amp = AMPLITUDE * range;
    let clearance = (CLEARANCE * range)
        .min(start_deg - min_deg)
        .min(max_deg - start_deg)
        .max(0.0);
    // Both bounds bracket the start angle, and clearance <= 10 % keeps lo <= hi.
    let lo = (start_deg - amp).max(min_deg + clearance + amp);
    let hi = (start_deg + amp).min(max_deg - clearance - amp);
    let offset = (0.5 * (min_deg + max_deg)).clamp(lo, hi);
    let phase_deg = ((start_deg - offset) / amp)
        .clamp(-1.0, 1.0)
        .asin()
        .to_degrees();
    format!(
        "sine:joint={joint},amp_deg={amp:.6},offset_deg={offset:.6},freq_hz={FREQ_HZ},\
         phase_deg={phase_deg:.6}"
    )
}

/// One joint as the test needs it.
struct JointCheck {
    name: String,
    min_deg: f64,
    max_deg: f64,
}

/// Runs `file` and returns what went wrong, if anything, and the run's summary.
fn run_rig(file: &Path) -> Result<String, String> {
    let rig = Rig::load(file, &[]).map_err(|e| e.report("every_rig_runs", file))?;
    let sim = rig
        .sim
        .as_ref()
        .ok_or("no [sim]: `exoctl sim run` needs a simulated rig")?;
    let joints: Vec<JointCheck> = rig
        .joints
        .iter()
        .map(|j| JointCheck {
            name: j.name.clone(),
            min_deg: j.limits.min_rad.to_degrees(),
            max_deg: j.limits.max_rad.to_degrees(),
        })
        .collect();

    let stem = file.file_stem().unwrap_or_default().to_string_lossy();
    let out = std::env::temp_dir().join(format!(
        "exoctl-every-rig-{stem}-{}.csv",
        std::process::id()
    ));
    let mut args = vec![
        "--rig".to_string(),
        file.display().to_string(),
        "sim".into(),
        "run".into(),
    ];
    for (joint, sim_joint) in joints.iter().zip(&sim.joints) {
        args.push("--traj".into());
        args.push(sine_for(
            &joint.name,
            joint.min_deg,
            joint.max_deg,
            sim_joint.start_rad.to_degrees(),
        ));
    }
    args.extend(["--for".into(), RUN_S.into(), "--out".into()]);
    args.push(out.display().to_string());

    let output = Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args(&args)
        .output()
        .map_err(|e| format!("exoctl does not start: {e}"))?;
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    if !output.status.success() {
        let _ = std::fs::remove_file(&out);
        return Err(format!(
            "exoctl {} exited with {}:\n{}{}",
            args.join(" "),
            output.status,
            stdout,
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    let csv = std::fs::read_to_string(&out).map_err(|e| format!("{}: {e}", out.display()));
    let _ = std::fs::remove_file(&out);
    check_csv(&csv?, &joints).map_err(|why| format!("{why}\nexoctl said:\n{stdout}"))?;
    // The summary's last word on the run (the CSV shows it too; both must agree).
    if !stdout.contains("stop: run_complete") {
        return Err(format!("the run did not end by completing:\n{stdout}"));
    }
    Ok(stdout)
}

/// Every row: no stop but the run's own end, every joint angle within its limits.
fn check_csv(csv: &str, joints: &[JointCheck]) -> Result<(), String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().ok_or("empty CSV")?.split(',').collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| format!("no column {name:?} in {header:?}"))
    };
    let stop_cause = column("stop_cause")?;
    let angles: Vec<(usize, &JointCheck)> = joints
        .iter()
        .map(|j| Ok((column(&format!("{}.q_deg", j.name))?, j)))
        .collect::<Result<_, String>>()?;

    let mut rows = 0usize;
    for (i, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        let cause = fields.get(stop_cause).copied().unwrap_or("");
        if cause != "none" && cause != "run_complete" {
            return Err(format!("row {i}: protective stop {cause:?}: {line}"));
        }
        for &(col, joint) in &angles {
            let q: f64 = fields
                .get(col)
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("row {i}: no number in {}.q_deg: {line}", joint.name))?;
            // NOTE: the limits went deg -> rad -> deg; 1e-9 deg absorbs the rounding.
            if !(joint.min_deg - 1e-9..=joint.max_deg + 1e-9).contains(&q) {
                return Err(format!(
                    "row {i}: {} at {q} deg, outside [{}, {}] deg",
                    joint.name, joint.min_deg, joint.max_deg
                ));
            }
        }
        rows += 1;
    }
    if rows == 0 {
        return Err("no rows".into());
    }
    Ok(())
}

#[test]
fn every_rig_runs_ten_seconds_of_pid_inside_its_limits() {
    let files = rig_files();
    assert!(
        !files.is_empty(),
        "no rig files in {}",
        rigs_dir().display()
    );
    let mut failures = Vec::new();
    for file in &files {
        let name = file.file_name().unwrap_or_default().to_string_lossy();
        match run_rig(file) {
            Ok(summary) => eprintln!("{name}: ok\n{summary}"),
            Err(why) => failures.push(format!("{name}: {why}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rig files failed:\n\n{}",
        failures.len(),
        files.len(),
        failures.join("\n\n")
    );
}

#[test]
fn the_sine_starts_at_rest_and_keeps_clear_of_the_limits() {
    let parse = |spec: &str, key: &str| -> f64 {
        let field = spec
            .split(',')
            .find_map(|kv| kv.split_once('=').filter(|(k, _)| k.ends_with(key)))
            .unwrap_or_else(|| panic!("{key} in {spec}"));
        field.1.parse().unwrap()
    };
    for (min, max, start) in [
        (-5.0, 85.0, 0.0),
        (0.0, 90.0, 10.0),
        (-45.0, 45.0, 0.0),
        (-85.94, 39.53, 0.0),
        (-10.0, 90.0, 0.0),
        (-50.0, 55.0, 0.0),
    ] {
        let spec = sine_for("j", min, max, start);
        let (amp, offset, phase) = (
            parse(&spec, "amp_deg"),
            parse(&spec, "offset_deg"),
            parse(&spec, "phase_deg"),
        );
        let at_zero = offset + amp * phase.to_radians().sin();
        assert!(
            (at_zero - start).abs() < 1e-4,
            "{spec}: starts at {at_zero}"
        );
        let clearance = (0.1 * (max - min)).min(start - min).min(max - start);
        assert!(offset - amp >= min + clearance - 1e-6, "{spec}");
        assert!(offset + amp <= max - clearance + 1e-6, "{spec}");
        assert!((amp - 0.2 * (max - min)).abs() < 1e-6, "{spec}");
    }
}

//! `exoctl sim run`: exod's own cycle offline, deterministic, writing what `record` writes.

use std::process::Command;

fn exoctl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args(args)
        .output()
        .expect("exoctl runs")
}

fn rig(name: &str) -> String {
    format!("{}/../config/rigs/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn temp_csv(tag: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("exoctl-sim-{tag}-{}.csv", std::process::id()))
}

/// The README's sine.
const SINE: &str = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";

/// `exoctl sim run` of the virtual elbow for 30 s following `traj`, into `out`; its stdout.
fn elbow_for_30_s(traj: &str, out: &std::path::Path) -> String {
    let output = exoctl(&[
        "--rig",
        &rig("virtual-elbow.toml"),
        "sim",
        "run",
        "--traj",
        traj,
        "--for",
        "30s",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn the_readme_sine_gives_the_live_daemons_figure_and_every_row() {
    let out = temp_csv("sine");
    let stdout = elbow_for_30_s(SINE, &out);
    // The same figure the live daemon reports (tests/tests/headless.rs).
    assert!(
        stdout.contains("elbow: tracking RMSE 1.367 deg"),
        "{stdout}"
    );
    assert!(stdout.contains("stop: run_complete"), "{stdout}");
    let csv = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 30_000);
    assert!(csv.starts_with("sequence,t_s,mode,state,stop_cause,elbow.q_deg,"));
    for (i, row) in rows.iter().enumerate() {
        assert!(row.starts_with(&format!("{i},")), "row {i}: {row}");
    }
    std::fs::remove_file(&out).unwrap();
}

#[test]
fn a_replayed_table_is_scored_as_its_trajectory_was() {
    let (first, replay) = (temp_csv("first"), temp_csv("replay"));
    let figure = |stdout: &str| {
        stdout
            .lines()
            .find(|l| l.starts_with("elbow: tracking RMSE"))
            .map(str::to_string)
    };
    let sine = elbow_for_30_s(SINE, &first);
    let table = elbow_for_30_s(&format!("csv:file={}", first.display()), &replay);
    assert!(figure(&sine).is_some(), "{sine}");
    // The same reference through the table: the same deterministic run, the same figure.
    assert_eq!(figure(&table), figure(&sine), "{table}");
    std::fs::remove_file(&first).unwrap();
    std::fs::remove_file(&replay).unwrap();
}

#[test]
fn refusals_exit_2_with_the_reason() {
    let out = temp_csv("bad");
    let output = exoctl(&[
        "--rig",
        &rig("virtual-elbow.toml"),
        "sim",
        "run",
        "--set",
        "sim.valve.tau_ms=-4",
        "--for",
        "1s",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains(
            "--set sim.valve.tau_ms=-4: sim.valve.tau_ms: must be in (0, 1000] ms (got -4)"
        ),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing was run");
}

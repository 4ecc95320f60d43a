//! The headless run of the README: `exod` on the virtual elbow follows the 0.05 Hz sine of
//! 000_e3691d2c67c97e6f.txt (amplitude 12.5 deg, offset 17.5 deg) with the paper's PID for 30 s.

use std::process::Command;

use exo_tests::{TempDir, binary, is_root, read_json, rig_file, unique_rig_name};

/// Elbow tracking RMSE of this run, deg, as stated in the README. The simulator is
/// deterministic and steps once per cycle, so the figure does not depend on timing.
/// (The paper measured 1.81 deg for PID on its elbow axis, Table I.)
const ELBOW_RMSE_DEG: f64 = 1.367;

#[test]
fn thirty_second_sine_run_matches_the_readme() {
    let dir = TempDir::new("headless");
    let summary_path = dir.path().join("out.json");
    let output = Command::new(binary("exod"))
        .args(["--rig"])
        .arg(rig_file("virtual-elbow.toml"))
        .args([
            "--law",
            "pid",
            "--traj",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
            "--for",
            "30s",
            "--quiet",
            "--summary-json",
        ])
        .arg(&summary_path)
        .args(["--set", &format!("name={}", unique_rig_name("headless"))])
        // Other tests load both cores meanwhile; an overrun stop (a timing fault of the test
        // machine) would change the trajectory, and timing is not what this test checks.
        .args(["--set", "overrun.max_consecutive=10000"])
        .output()
        .expect("exod runs");
    assert!(
        output.status.success(),
        "exod failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary = read_json(&summary_path);
    let cycles = summary["cycles"].as_u64().unwrap();
    assert!(cycles.abs_diff(30_000) <= 1, "cycles {cycles}");
    if is_root() {
        assert_eq!(summary["rt"], true, "root gets SCHED_FIFO: {summary}");
    } else {
        eprintln!("not root: rt is {} and not asserted", summary["rt"]);
    }
    for key in ["wake_latency_us", "compute_us"] {
        for q in ["p50", "p99", "max"] {
            assert!(summary[key][q].as_f64().is_some(), "{key}.{q} in {summary}");
        }
    }
    let elbow = &summary["joints"][0];
    assert_eq!(elbow["name"], "elbow");
    let rmse = elbow["rmse_deg"].as_f64().unwrap();
    assert!(
        (rmse - ELBOW_RMSE_DEG).abs() < 0.005,
        "elbow RMSE {rmse:.4} deg, README says {ELBOW_RMSE_DEG}"
    );
    // The run ends with the configured 100 ms pressure ramp, complete in the last cycle.
    assert_eq!(summary["stop"]["cause"], "run_complete");
    assert_eq!(summary["stop"]["state"], "stopped");
    assert_eq!(elbow["final_valve_setpoint_mpa"].as_f64(), Some(0.0));
}

#[test]
fn without_realtime_privileges_it_still_runs_warns_once_and_says_rt_false() {
    if !is_root() {
        eprintln!("SKIPPED: needs root to drop to an unprivileged user with setpriv");
        return;
    }
    let dir = TempDir::new("nort");
    std::fs::set_permissions(
        dir.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o777),
    )
    .unwrap();
    let summary_path = dir.path().join("out.json");
    // nobody, no capabilities, the usual 8 MiB memlock limit: SCHED_FIFO is refused
    // (RLIMIT_RTPRIO 0) and memory can only be locked in part; the daemon must still run.
    let output = Command::new("prlimit")
        .args(["--memlock=8388608:8388608", "--rtprio=0:0", "setpriv"])
        .args([
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "--inh-caps=-all",
            "--bounding-set=-all",
        ])
        .arg(binary("exod"))
        .arg("--rig")
        .arg(rig_file("virtual-elbow.toml"))
        .args([
            "--traj",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
            "--for",
            "2s",
            "--quiet",
            "--summary-json",
        ])
        .arg(&summary_path)
        .args(["--set", &format!("name={}", unique_rig_name("nort"))])
        // An IPC directory of its own: the default one belongs to root.
        .env("EXO_IPC_DIR", dir.path().join("ipc"))
        .output()
        .expect("prlimit and setpriv run");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let summary = read_json(&summary_path);
    assert_eq!(summary["rt"], false);
    assert_eq!(summary["rt_detail"]["fifo"], false);
    assert_eq!(summary["cycles"], 2000);
    let problems = summary["rt_detail"]["problems"].to_string();
    assert!(problems.contains("SCHED_FIFO"), "{problems}");
    assert!(
        problems.contains("RLIMIT_MEMLOCK is 8192 KiB"),
        "{problems}"
    );
    assert_eq!(
        stderr
            .matches("running without real-time scheduling")
            .count(),
        1,
        "{stderr}"
    );
}

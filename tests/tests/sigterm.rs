//! SIGTERM during motion: the configured stop behaviour is applied to the valve and exod
//! exits 0 before systemd's SIGKILL (`TimeoutStopSec=5`). How fast it exits (about 20 ms, the
//! ramp's 100 ms more) is measured by `scripts/stop-latency.sh` (BENCHMARKS.md), not here: on
//! a loaded CI machine three daemons share two cores.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use exo_tests::{TempDir, binary, read_json, rig_file, unique_rig_name};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// Runs exod on the sine until it has moved for a while, sends SIGTERM, returns the time to
/// exit and the summary.
fn terminate_while_moving(overrides: &[&str]) -> (Duration, serde_json::Value) {
    let dir = TempDir::new("sigterm");
    let summary_path = dir.path().join("out.json");
    let mut command = Command::new(binary("exod"));
    command
        .arg("--rig")
        .arg(rig_file("virtual-elbow.toml"))
        .args([
            "--traj",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
        ])
        .args(["--quiet", "--summary-json"])
        .arg(&summary_path)
        .args(["--set", &format!("name={}", unique_rig_name("sigterm"))])
        .stderr(Stdio::piped());
    for o in overrides {
        command.args(["--set", o]);
    }
    let mut child = command.spawn().unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    while !line.contains("control loop running") {
        line.clear();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "exod exited early"
        );
    }
    // Drain stderr in the background so exod never blocks on a full pipe.
    std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
    std::thread::sleep(Duration::from_millis(2500));

    let sent = Instant::now();
    kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM).unwrap();
    let status = child.wait().unwrap();
    let elapsed = sent.elapsed();
    assert!(status.success(), "exit status {status}");
    (elapsed, read_json(&summary_path))
}

/// systemd's `TimeoutStopSec=5` (systemd/exod@.service): after that, SIGKILL.
fn assert_exits_before_sigkill(elapsed: Duration) {
    assert!(elapsed < Duration::from_secs(5), "exit took {elapsed:?}");
}

fn elbow(summary: &serde_json::Value) -> (f64, f64) {
    let joint = &summary["joints"][0];
    (
        joint["valve_setpoint_at_stop_mpa"].as_f64().unwrap(),
        joint["final_valve_setpoint_mpa"].as_f64().unwrap(),
    )
}

#[test]
fn ramp_brings_the_pressure_to_zero_over_its_duration() {
    let (elapsed, summary) = terminate_while_moving(&[]);
    assert_exits_before_sigkill(elapsed);
    assert_eq!(summary["stop"]["cause"], "signal");
    assert_eq!(summary["stop"]["behaviour"], "ramp");
    let (at_stop, last) = elbow(&summary);
    assert!(at_stop > 0.02, "the muscle was pressurised: {at_stop} MPa");
    assert_eq!(last, 0.0);
    // 100 ms at 1 kHz: the ramp ran 101 cycles (from full to exactly zero).
    assert_eq!(summary["stop"]["stopping_cycles"], 101);
}

#[test]
fn vent_drops_the_pressure_at_once() {
    let (elapsed, summary) = terminate_while_moving(&["stop.behaviour=vent"]);
    assert_exits_before_sigkill(elapsed);
    let (at_stop, last) = elbow(&summary);
    assert!(at_stop > 0.02, "the muscle was pressurised: {at_stop} MPa");
    assert_eq!(last, 0.0);
    assert_eq!(summary["stop"]["stopping_cycles"], 1);
}

#[test]
fn hold_keeps_the_last_pressure() {
    let (elapsed, summary) = terminate_while_moving(&["stop.behaviour=hold"]);
    assert_exits_before_sigkill(elapsed);
    let (at_stop, last) = elbow(&summary);
    assert!(at_stop > 0.02, "the muscle was pressurised: {at_stop} MPa");
    assert_eq!(last, at_stop);
}

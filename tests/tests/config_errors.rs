//! A bad rig file is refused as a whole, with every problem named, and nothing starts.

use std::process::Command;

use exo_tests::{TempDir, binary, rig_file};

#[test]
fn three_problems_three_precise_errors_and_nothing_starts() {
    let dir = TempDir::new("config");
    let shipped = std::fs::read_to_string(rig_file("virtual-elbow.toml")).unwrap();
    let broken = shipped
        .replacen("lock_memory = true", "lock_memroy = true", 1)
        .replacen("priority = 80 ", "priority = \"high\" ", 1)
        .replacen("max_deg = 85.0", "max_deg = -10.0", 1);
    let line_of = |needle: &str| {
        broken
            .lines()
            .position(|line| line.starts_with(needle))
            .unwrap()
            + 1
    };
    let rig_path = dir.path().join("broken.toml");
    std::fs::write(&rig_path, &broken).unwrap();
    let summary_path = dir.path().join("out.json");

    let output = Command::new(binary("exod"))
        .arg("--rig")
        .arg(&rig_path)
        .args([
            "--traj",
            "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
        ])
        .args(["--for", "30s", "--summary-json"])
        .arg(&summary_path)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(!summary_path.exists(), "nothing started, so no summary");

    let stderr = String::from_utf8_lossy(&output.stderr);
    let file = rig_path.display();
    let expected = [
        format!(
            "{file}:{}: rt.priority: expected an integer, got a string (\"high\")",
            line_of("priority")
        ),
        format!(
            "{file}:{}: rt.lock_memroy: unknown key (expected one of: priority, cpu, lock_memory)",
            line_of("lock_memroy")
        ),
        format!(
            "{file}:{}: joints[0].limits.max_deg: must be greater than min_deg (got -10 <= -5)",
            line_of("max_deg")
        ),
    ];
    for line in &expected {
        assert!(
            stderr.contains(line.as_str()),
            "missing {line:?} in:\n{stderr}"
        );
    }
    assert!(stderr.contains("(3 problems)"), "{stderr}");
    assert!(!stderr.contains("control loop running"), "{stderr}");
}

#[test]
fn bad_override_is_refused_like_the_file() {
    let output = Command::new(binary("exod"))
        .arg("--rig")
        .arg(rig_file("virtual-elbow.toml"))
        .args(["--set", "sim.valve.tau_ms=-4", "--for", "1s"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains(
            "--set sim.valve.tau_ms=-4: sim.valve.tau_ms: must be in (0, 1000] ms (got -4)"
        ),
        "{stderr}"
    );
}

#[test]
fn trajectory_outside_the_limits_is_refused() {
    let output = Command::new(binary("exod"))
        .arg("--rig")
        .arg(rig_file("virtual-elbow.toml"))
        .args([
            "--traj",
            "sine:joint=elbow,amp_deg=50,offset_deg=50,freq_hz=0.05",
        ])
        .args(["--for", "1s"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains(
            "reaches 0.00..100.00 deg, outside the limits -5.00..85.00 deg of joint 'elbow'"
        ),
        "{stderr}"
    );
}

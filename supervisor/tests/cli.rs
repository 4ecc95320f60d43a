//! The `exo-supervisor` binary: rig errors, signals, one supervisor per rig, and hooks run
//! end to end against a fake exod.

mod common;

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use common::{ELBOW, FakeExod, HeartbeatWatch, LONG, PATIENT, unique_name};
use exo_ipc::{StopCause, SupervisorCheck};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

const BINARY: &str = env!("CARGO_BIN_EXE_exo-supervisor");

fn supervisor(overrides: &[String]) -> Command {
    let mut command = Command::new(BINARY);
    command.arg("--rig").arg(ELBOW);
    for o in overrides {
        command.arg("--set").arg(o);
    }
    command.env("RUST_LOG", "info");
    command
}

fn spawn(overrides: &[String]) -> Child {
    supervisor(overrides)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn exo-supervisor")
}

/// Waits for the child at most `timeout`; kills it (and fails) after that.
fn wait_for(child: &mut Child, timeout: Duration) -> ExitStatus {
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            return status;
        }
        if started.elapsed() > timeout {
            let _ = child.kill();
            panic!("exo-supervisor did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn stderr_of(child: Child) -> String {
    let Output { stderr, .. } = child.wait_with_output().expect("output");
    String::from_utf8_lossy(&stderr).into_owned()
}

/// Waits until the rig's heartbeats arrive.
fn await_heartbeats(watch: &mut HeartbeatWatch, count: usize) {
    let started = Instant::now();
    while watch.received.len() < count {
        assert!(
            started.elapsed() < LONG,
            "no heartbeats from exo-supervisor"
        );
        watch.drain();
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn temp_file(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("exo-supervisor-cli-{}-{name}", std::process::id()))
}

#[test]
fn every_rig_problem_is_printed_and_the_exit_code_is_2() {
    let output = supervisor(&[
        format!("name={}", unique_name("cfg")),
        "supervisor.heartbeat_timeout_ms=5".into(),
        "supervisor.joints[0].name=knee".into(),
    ])
    .output()
    .expect("run exo-supervisor");
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("rejected (2 problems):"), "{stderr}");
    assert!(
        stderr.contains(
            "--set supervisor.heartbeat_timeout_ms=5: supervisor.heartbeat_timeout_ms: \
             must be greater than heartbeat_period_ms (got 5 <= 10)"
        ),
        "{stderr}"
    );
    assert!(
        stderr.contains("supervisor.joints[0].name: unknown joint \"knee\" (joints: elbow)"),
        "{stderr}"
    );
    assert!(!stderr.contains("supervisor running"), "it must not start");
}

#[test]
fn bad_command_line_exits_2() {
    let output = Command::new(BINARY)
        .arg("--no-such-flag")
        .output()
        .expect("run exo-supervisor");
    assert_eq!(output.status.code(), Some(2));
}

#[test]
fn sigterm_and_sigint_exit_0() {
    for signal in [Signal::SIGTERM, Signal::SIGINT] {
        let name = unique_name("signal");
        let mut watch = HeartbeatWatch::new(&name);
        let mut child = spawn(&[format!("name={name}")]);
        // Running, waiting for exod, heartbeating.
        await_heartbeats(&mut watch, 5);
        kill(Pid::from_raw(child.id() as i32), signal).expect("signal");
        let status = wait_for(&mut child, Duration::from_secs(5));
        assert_eq!(status.code(), Some(0), "after {signal:?}");
        let stderr = stderr_of(child);
        assert!(stderr.contains("waiting for exod"), "{stderr}");
    }
}

#[test]
fn a_second_supervisor_for_the_same_rig_is_refused() {
    let name = unique_name("twice");
    let mut watch = HeartbeatWatch::new(&name);
    let mut first = spawn(&[format!("name={name}")]);
    await_heartbeats(&mut watch, 3);
    let mut second = spawn(&[format!("name={name}")]);
    let status = wait_for(&mut second, Duration::from_secs(5));
    assert_eq!(status.code(), Some(1));
    let stderr = stderr_of(second);
    assert!(
        stderr.contains("is another exo-supervisor running"),
        "{stderr}"
    );
    // The first one is unharmed.
    assert!(first.try_wait().expect("try_wait").is_none());
    kill(Pid::from_raw(first.id() as i32), Signal::SIGTERM).expect("signal");
    assert_eq!(wait_for(&mut first, Duration::from_secs(5)).code(), Some(0));
}

#[test]
fn violation_stops_exod_and_runs_the_fault_and_stop_hooks() {
    let name = unique_name("hooks");
    let fault_file = temp_file(&format!("{name}-fault"));
    let stop_file = temp_file(&format!("{name}-stop"));
    let _ = std::fs::remove_file(&fault_file);
    let _ = std::fs::remove_file(&stop_file);
    // A TOML array: the argv, no shell but the one it names.
    let hook = |file: &PathBuf| {
        format!(
            "[\"sh\", \"-c\", \"echo $EXO_RIG $EXO_EVENT $EXO_CAUSE $EXO_JOINT > {}\"]",
            file.display()
        )
    };
    let mut exod = FakeExod::new(&name, HeartbeatWatch::new(&name));
    let mut child = spawn(&[
        format!("name={name}"),
        "supervisor.joints[elbow].max_deg=60".into(),
        format!("supervisor.hooks.on_fault={}", hook(&fault_file)),
        format!("supervisor.hooks.on_stop={}", hook(&stop_file)),
        "supervisor.hooks.timeout_ms=2000".into(),
        PATIENT.into(),
    ]);
    exod.await_checking(20);
    assert!(exod.stops().is_empty());
    assert!(
        !fault_file.exists() && !stop_file.exists(),
        "hooks ran early"
    );

    exod.q_deg = 61.0;
    exod.tick_until("a Stop request", Duration::from_secs(2), |e| {
        !e.stops().is_empty()
    });
    assert_eq!(
        exod.stops(),
        [StopCause::Supervisor {
            check: SupervisorCheck::JointLimit,
            joint: 0
        }]
    );
    exod.tick_until("both hooks ran", Duration::from_secs(3), |_| {
        let written = |f: &PathBuf| std::fs::read_to_string(f).is_ok_and(|t| t.ends_with('\n'));
        written(&fault_file) && written(&stop_file)
    });
    let fault = std::fs::read_to_string(&fault_file).expect("fault hook output");
    let stop = std::fs::read_to_string(&stop_file).expect("stop hook output");
    let _ = std::fs::remove_file(&fault_file);
    let _ = std::fs::remove_file(&stop_file);
    assert_eq!(fault, format!("{name} fault joint_limit elbow\n"));
    // on_stop reports exod's view: the stop cause in its sample.
    assert_eq!(stop, format!("{name} stop supervisor elbow\n"));
    let latched = exod.await_heartbeat("a latched heartbeat", |h| {
        h.latched != SupervisorCheck::None
    });

    kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM).expect("signal");
    let status = wait_for(&mut child, Duration::from_secs(5));
    let log = stderr_of(child);
    assert_eq!(status.code(), Some(0), "{log}");
    assert_eq!(
        latched.latched,
        SupervisorCheck::JointLimit,
        "{latched:?}\n{log}"
    );
    assert_eq!(latched.latched_joint, 0);
    exod.heartbeats.drain();
    exod.heartbeats.assert_contiguous();
}

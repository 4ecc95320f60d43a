//! exod speaks systemd's notify protocol: READY once the loop runs, WATCHDOG pings while it
//! is healthy, none once a fault has stopped the rig, STOPPING on the way out.

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use exo_tests::{TempDir, binary, rig_file, unique_rig_name};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

/// Messages received within `window`.
fn messages(socket: &UnixDatagram, window: Duration) -> Vec<String> {
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    let started = Instant::now();
    while started.elapsed() < window {
        if let Ok(n) = socket.recv(&mut buf) {
            out.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
    }
    out
}

#[test]
fn ready_then_watchdog_pings_only_while_healthy() {
    let dir = TempDir::new("notify");
    let path = dir.path().join("notify.sock");
    let socket = UnixDatagram::bind(&path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .unwrap();
    let name = unique_rig_name("notify");
    let exoctl = |args: &[&str]| {
        let out = Command::new(binary("exoctl"))
            .args(["--rig", &name])
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let mut exod = Command::new(binary("exod"))
        .arg("--rig")
        .arg(rig_file("virtual-elbow.toml"))
        .args(["--quiet", "--traj", "hold:joint=elbow,q_deg=20"])
        .args(["--set", &format!("name={name}")])
        .args(["--set", "overrun.max_consecutive=10000"])
        .env("NOTIFY_SOCKET", &path)
        .env("WATCHDOG_USEC", "200000")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();

    let mut ready = false;
    let started = Instant::now();
    while !ready && started.elapsed() < Duration::from_secs(20) {
        ready = messages(&socket, Duration::from_millis(100))
            .iter()
            .any(|m| m.contains("READY=1"));
    }
    assert!(ready, "READY=1 was sent");
    // Pinged at half the 200 ms watchdog period while healthy.
    let healthy = messages(&socket, Duration::from_secs(1));
    let pings = healthy.iter().filter(|m| m.contains("WATCHDOG=1")).count();
    assert!(pings >= 5, "{pings} pings in 1 s: {healthy:?}");

    // A fault (a 20 N m step on the elbow trips the interlock) stops the pings: systemd
    // then restarts the unit, exactly as for a hung loop.
    exoctl(&[
        "inject",
        "--joint",
        "elbow",
        "--torque-nm",
        "20",
        "--duration-ms",
        "2000",
    ]);
    let _ = messages(&socket, Duration::from_millis(600));
    let faulted = messages(&socket, Duration::from_millis(600));
    assert!(
        !faulted.iter().any(|m| m.contains("WATCHDOG=1")),
        "no pings after a fault: {faulted:?}"
    );

    kill(Pid::from_raw(exod.id() as i32), Signal::SIGTERM).unwrap();
    assert!(exod.wait().unwrap().success());
    let last = messages(&socket, Duration::from_millis(100));
    assert!(last.iter().any(|m| m.contains("STOPPING=1")), "{last:?}");
}

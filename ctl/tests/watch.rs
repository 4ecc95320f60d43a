//! `exoctl watch`: draws frames, leaves with 0 on SIGINT and with 3 when exod goes silent.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{Fake, Publish, accept_all, stderr, stdout};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

#[test]
fn ctrl_c_leaves_with_0_and_gives_the_cursor_back() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: None,
            stop_after: None,
        },
        Some(accept_all()),
    );
    let child = common::exoctl_command(&["--rig", &fake.rig, "watch", "--hz", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    kill(Pid::from_raw(child.id() as i32), Signal::SIGINT).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.starts_with("\x1b[?25l\x1b[2J"),
        "hides the cursor, clears"
    );
    assert!(text.ends_with("\x1b[?25h"), "shows the cursor again");
    let frames = text.matches("\x1b[H").count();
    assert!(frames >= 5, "{frames} frames in 1.5 s at 20 Hz");
    assert!(text.contains(&format!("rig         {}", fake.rig)));
    assert!(
        text.contains("(p99 1 s 41.5 us)"),
        "rolling p99 of the fake's latency"
    );
    assert!(text.contains("elbow"), "joint rows");
    assert!(text.contains("|"), "limit gauge");
}

#[test]
fn exod_going_silent_exits_3() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: None,
            stop_after: Some(Duration::from_millis(500)),
        },
        Some(accept_all()),
    );
    let started = Instant::now();
    let out = common::exoctl(&["--rig", &fake.rig, "watch"]);
    assert_eq!(out.status.code(), Some(3));
    assert_eq!(
        stderr(&out),
        format!("exod is not running for rig '{}'\n", fake.rig)
    );
    assert!(started.elapsed() < Duration::from_secs(10));
    assert!(stdout(&out).ends_with("\x1b[?25h"));
}

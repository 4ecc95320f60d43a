//! Choosing the rig without `--rig`: each test gets its own `EXO_IPC_DIR`, so the rigs
//! exoctl can see there are exactly the fakes the test started.

mod common;

use common::{Fake, Publish, accept_all, exoctl_command, stderr, stdout, temp_dir, template};
use serde_json::Value;

fn every_10ms() -> Publish {
    Publish::Every10ms {
        template: Box::new(template()),
        heartbeat_now: false,
    }
}

#[test]
fn no_rig_running_exits_3() {
    let dir = temp_dir("ipc-none");
    let out = exoctl_command(&["status"])
        .env("EXO_IPC_DIR", &dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    assert_eq!(stderr(&out), "exod is not running (no rig found)\n");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_only_rig_is_used_and_several_need_rig() {
    let dir = temp_dir("ipc-rigs");
    let first = Fake::start_in(Some(&dir), every_10ms(), Some(accept_all()));
    let out = exoctl_command(&["status", "--json"])
        .env("EXO_IPC_DIR", &dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["rig"], first.rig.as_str());

    let second = Fake::start_in(Some(&dir), every_10ms(), Some(accept_all()));
    let out = exoctl_command(&["status"])
        .env("EXO_IPC_DIR", &dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        stderr(&out),
        format!(
            "several rigs are running: {}, {}; choose one with --rig NAME (or EXO_RIG=NAME)\n",
            first.rig, second.rig
        )
    );

    // EXO_RIG picks one.
    let out = exoctl_command(&["status", "--json"])
        .env("EXO_IPC_DIR", &dir)
        .env("EXO_RIG", &second.rig)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["rig"], second.rig.as_str());
    drop((first, second));
    std::fs::remove_dir_all(&dir).unwrap();
}

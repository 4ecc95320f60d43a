//! An emulated EtherCAT segment for tests that need the bus in their own process: a veth pair
//! and `exo-ecat-sim` on its far end, both removed on drop. Whole-system tests use
//! `tests/ethercat/run-emulated.sh` instead, which does the same for a whole exod run.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};

use crate::binary;

/// Why an emulated segment cannot run on this machine (the test then says it skipped).
pub fn unavailable() -> Option<String> {
    if !crate::is_root() {
        return Some("not root: veth pairs and raw sockets need root".into());
    }
    let ip = Command::new("ip").arg("-V").output();
    if !ip.is_ok_and(|o| o.status.success()) {
        return Some("no `ip` (iproute2) to create a veth pair".into());
    }
    None
}

/// A veth pair with `exo-ecat-sim` answering on one end as a rig file's segment.
pub struct EmulatedSegment {
    /// The MainDevice's end of the pair (give it to the rig as `bus.interface`).
    pub interface: String,
    emulator: Child,
}

impl EmulatedSegment {
    /// Creates the pair `<tag>m`/`<tag>s` (at most 14 characters of `tag`) and starts the
    /// emulator on `rig` with `emulator_args`; returns once it answers.
    ///
    /// # Panics
    /// When the pair cannot be made or the emulator does not become ready within 10 s.
    pub fn start(tag: &str, rig: &Path, emulator_args: &[&str]) -> EmulatedSegment {
        let interface = format!("{tag}m");
        let peer = format!("{tag}s");
        assert!(interface.len() <= 15, "interface name {interface} too long");
        let _ = Command::new("ip")
            .args(["link", "del", &interface])
            .status();
        run_ip(&[
            "link", "add", &interface, "type", "veth", "peer", "name", &peer,
        ]);
        run_ip(&["link", "set", "dev", &interface, "up"]);
        run_ip(&["link", "set", "dev", &peer, "up"]);
        let mut emulator = Command::new(binary("exo-ecat-sim"))
            .args(["--iface", &peer, "--rig"])
            .arg(rig)
            .args(["--set", &format!("bus.interface={interface}")])
            .args(emulator_args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("exo-ecat-sim starts");
        let stdout = emulator.stdout.take().expect("piped stdout");
        let mut first = String::new();
        // The emulator prints its ready line once it answers; EOF means it exited.
        BufReader::new(stdout)
            .read_line(&mut first)
            .expect("reading exo-ecat-sim's output");
        let segment = EmulatedSegment {
            interface,
            emulator,
        };
        assert!(
            first.contains("ready"),
            "exo-ecat-sim did not start: {first:?}"
        );
        segment
    }
}

impl Drop for EmulatedSegment {
    fn drop(&mut self) {
        let _ = self.emulator.kill();
        let _ = self.emulator.wait();
        let _ = Command::new("ip")
            .args(["link", "del", &self.interface])
            .status();
    }
}

fn run_ip(args: &[&str]) {
    let status = Command::new("ip").args(args).status().expect("running ip");
    assert!(status.success(), "ip {} failed", args.join(" "));
}

//! The `exoctl` binary run offline (model and sim subcommands): no rig running.

use std::process::Command;

/// `exoctl args`, which must succeed: its stdout.
pub fn exoctl(args: &[String]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_exoctl"))
        .args(args)
        .output()
        .expect("exoctl runs");
    assert!(
        output.status.success(),
        "exoctl {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

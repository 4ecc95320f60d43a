//! Shared helpers of the rig integration tests: the shipped rig files and small edits of them.

// Each test file uses a different subset of these helpers.
#![allow(dead_code)]

use std::path::Path;

use exo_rig::{Rig, RigErrors, SimJoint, SimLink, SimPendulum};

/// The shipped one-joint rig.
pub const ELBOW: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/rigs/virtual-elbow.toml"
);

/// The shipped three-joint rig.
pub const THREE_DOF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/rigs/upper-limb-pam-3dof.toml"
);

/// The shipped three-joint rig on an EtherCAT segment.
pub const THREE_DOF_ETHERCAT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/rigs/upper-limb-pam-3dof-ethercat.toml"
);

/// The path given to the parser in tests, as it appears in messages.
pub const SHOWN_PATH: &str = "config/rigs/virtual-elbow.toml";

/// Text of a shipped rig file.
pub fn text_of(path: &str) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|err| panic!("cannot read {path}: {err}"))
}

/// `text` with the first occurrence of each `from` replaced by `to`. Panics when `from` is
/// absent, so that a change of the shipped file cannot silently turn a test into a no-op.
pub fn edit(text: &str, edits: &[(&str, &str)]) -> String {
    let mut text = text.to_string();
    for (from, to) in edits {
        assert!(text.contains(from), "{from:?} not in the rig file");
        text = text.replacen(from, to, 1);
    }
    text
}

/// The shipped elbow rig with `edits` applied.
pub fn elbow_with(edits: &[(&str, &str)]) -> String {
    edit(&text_of(ELBOW), edits)
}

/// The virtual elbow driven by an antagonistic pair: `actuator` holds the pair's own keys
/// (`nominal_pressure_mpa`), `pair` its `[sim.joints.pair]`.
pub fn pair_elbow(actuator: &str, pair: &str) -> String {
    let text = elbow_with(&[
        (
            "kind = \"pam_valve\"",
            &format!("kind = \"pam_pair\"\n{actuator}"),
        ),
        ("pulley_radius_mm = 20.0\n", ""),
        ("pam_length_mm = 200.0\n", ""),
        ("pam_precontraction = 0.02\n", ""),
    ]);
    format!("{text}\n{pair}")
}

/// A pair geometry that fits the virtual elbow, for [`pair_elbow`].
pub const PAIR: &str = "[sim.joints.pair]
disk_radius_mm = 20
anchor_distance_mm = 150
alpha_deg = 10
gamma_deg = 70
rest_length_mm = 200
";

/// Parses `text` as if it were [`SHOWN_PATH`].
pub fn parse(text: &str, overrides: &[&str]) -> Result<Rig, RigErrors> {
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Rig::parse_str(text, Path::new(SHOWN_PATH), &overrides)
}

/// Parses `text`, which must be valid.
pub fn parse_ok(text: &str, overrides: &[&str]) -> Rig {
    parse(text, overrides).unwrap_or_else(|err| panic!("rig rejected:\n{err}"))
}

/// Parses `text`, which must be invalid, and returns every issue as displayed.
pub fn issues(text: &str, overrides: &[&str]) -> Vec<String> {
    match parse(text, overrides) {
        Ok(_) => panic!("rig accepted"),
        Err(err) => err.issues.iter().map(|issue| issue.to_string()).collect(),
    }
}

/// 1-based line of the first line of `text` that contains `needle`.
pub fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|line| line.contains(needle))
        .map(|index| index + 1)
        .unwrap_or_else(|| panic!("{needle:?} not in the text"))
}

/// The pendulum link of a plant of a rig without `[sim.chain]`.
pub fn pendulum(plant: &SimJoint) -> &SimPendulum {
    match &plant.link {
        SimLink::Pendulum(pendulum) => pendulum,
        other => panic!("expected a pendulum link, got {other:?}"),
    }
}

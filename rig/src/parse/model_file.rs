//! A model file (`config/models/*.toml`): a declared model without a rig, for the tools that
//! run a chain on logged data of a robot the project does not drive (the residual diagnosis
//! on the Franka Panda log). It holds a `[model]` and nothing else, read with the schema of
//! a rig's `[model]` except for the joints' names (see [`super::model::Owner::File`]).
//!
//! A rig file is accepted too, and then its `[model]` is read with the whole rig, so that a
//! spec can point at either. A file is taken for a rig when it has a top-level `name` or
//! `[[joints]]`: every rig needs both, and a model file may have neither.

use std::path::Path;

use super::model::{Owner, read_model};
use super::reader::{Issues, Table};
use super::{sort_in_file_order, tree};
use crate::errors::{ConfigIssue, Origin, RigErrors};
use crate::types::{ModelConfig, Rig};

/// Reads and validates the declared model of a model file, or the `[model]` of a rig file.
///
/// A model file has one table, `[model]`, with the keys of a rig's `[model]`; its
/// `[[model.joints]]` (1 to [`MAX_JOINTS`](crate::MAX_JOINTS)) are the joints in order,
/// numbered 1..n, and may each have a `name` (unique), which is what `[model.payload]`
/// `joint` refers to. A rig file must be a valid rig with a `[model]`. On error, every problem
/// found is returned in file order, each naming the file, the line and the key.
pub fn load_model_file(path: &Path) -> Result<ModelConfig, RigErrors> {
    match std::fs::read_to_string(path) {
        Ok(text) => parse_model_str(&text, path),
        Err(err) => Err(file_error(path, "", format!("cannot read file: {err}"))),
    }
}

/// Same as [`load_model_file`], from text already read; `path` is used for messages.
pub fn parse_model_str(text: &str, path: &Path) -> Result<ModelConfig, RigErrors> {
    let root = tree::parse_document(text, path).map_err(|issue| RigErrors {
        issues: vec![issue],
    })?;
    let Some(mut top) = Table::root(&root) else {
        return Err(internal_error(path));
    };
    if top.has("name") || top.has("joints") {
        let rig = Rig::parse_str(text, path, &[])?;
        return rig.model.ok_or_else(|| {
            let reason = "missing required key (a rig file read as a model must have a [model])";
            file_error(path, "model", reason.to_string())
        });
    }
    let mut issues = Issues::new();
    let model = top
        .req_table(&mut issues, "model")
        .and_then(|t| read_model(&mut issues, t, Owner::File));
    top.finish(&mut issues);
    sort_in_file_order(&mut issues, &[]);
    match model {
        Some(model) if issues.is_empty() => Ok(model),
        // Every `None` above records its reason; this only guards against a reader bug
        // turning into an empty error list.
        _ if issues.is_empty() => Err(internal_error(path)),
        _ => Err(RigErrors { issues }),
    }
}

/// One problem at the top of `path`.
fn file_error(path: &Path, key_path: &str, reason: String) -> RigErrors {
    RigErrors {
        issues: vec![ConfigIssue {
            origin: Origin::File {
                path: path.to_path_buf(),
                line: 1,
            },
            key_path: key_path.to_string(),
            reason,
        }],
    }
}

fn internal_error(path: &Path) -> RigErrors {
    let reason = "internal error: model rejected without a reason".to_string();
    file_error(path, "", reason)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHOWN: &str = "config/models/two-link.toml";

    /// A two-link planar arm, the smallest model file.
    const TWO_LINK: &str = "\
# a comment
[model]
gravity_direction = [0.0, -1.0, 0.0]

[[model.joints]]
name = \"shoulder\"
mdh = [0.0, 0.0, 0.0, 0.0]
mass_kg = 2.0
com_xyz_mm = [150.0, 0.0, 0.0]
inertia_kg_m2 = [0.001, 0.02, 0.02, 0.0, 0.0, 0.0]
torque_per_effort = 1.0
viscous_nm_s_per_rad = 0.1

[[model.joints]]
mdh = [0.0, 300.0, 0.0, 0.0]
mass_kg = 1.0
com_xyz_mm = [120.0, 0.0, 0.0]
inertia_kg_m2 = [0.0005, 0.01, 0.01, 0.0, 0.0, 0.0]
torque_per_effort = 1.0
coulomb_nm = 0.2

[model.payload]
joint = \"shoulder\"
position_mm = [300.0, 0.0, 0.0]
mass_kg = 0.5
";

    fn parse(text: &str) -> Result<ModelConfig, RigErrors> {
        parse_model_str(text, Path::new(SHOWN))
    }

    fn issues_of(text: &str) -> Vec<String> {
        match parse(text) {
            Ok(model) => panic!("model accepted: {model:?}"),
            Err(err) => err.issues.iter().map(ToString::to_string).collect(),
        }
    }

    /// 1-based line of the first line of `text` containing `needle`.
    fn line_of(text: &str, needle: &str) -> usize {
        text.lines()
            .position(|l| l.contains(needle))
            .map(|i| i + 1)
            .unwrap_or_else(|| panic!("{needle:?} not in the text"))
    }

    #[test]
    fn a_good_file_loads_in_si_units() {
        let model = parse(TWO_LINK).unwrap_or_else(|err| panic!("rejected:\n{err}"));
        assert_eq!(model.joints.len(), 2);
        assert_eq!(model.base.gravity_direction, [0.0, -1.0, 0.0]);
        assert_eq!(model.gravity_m_s2, 9.81);
        let second = &model.joints[1];
        assert!((second.link.a_m - 0.3).abs() < 1e-15);
        assert!((second.link.com_m[0] - 0.12).abs() < 1e-15);
        assert_eq!(second.coulomb_nm, 0.2);
        assert_eq!(model.joints[0].viscous_nm_s_per_rad, 0.1);
        let payload = model.payload.expect("payload");
        assert_eq!(payload.joint, 0);
        assert!((payload.position_m[0] - 0.3).abs() < 1e-15);
    }

    #[test]
    fn a_bad_key_is_reported_with_file_line_and_key() {
        let text = TWO_LINK.replace("mass_kg = 1.0", "mass_kg = -1.0");
        let line = line_of(&text, "mass_kg = -1.0");
        let issues = issues_of(&text);
        assert_eq!(issues.len(), 1, "{issues:#?}");
        let expected = format!("{SHOWN}:{line}: model.joints[1].mass_kg: ");
        assert!(issues[0].starts_with(&expected), "{issues:#?}");
    }

    #[test]
    fn an_unknown_key_and_a_missing_one_are_both_reported() {
        let text = TWO_LINK
            .replace("viscous_nm_s_per_rad = 0.1", "viscus_nm_s_per_rad = 0.1")
            .replace("torque_per_effort = 1.0\ncoulomb_nm", "coulomb_nm");
        let issues = issues_of(&text);
        assert_eq!(issues.len(), 2, "{issues:#?}");
        let unknown = line_of(&text, "viscus");
        assert!(
            issues[0].starts_with(&format!(
                "{SHOWN}:{unknown}: model.joints[0].viscus_nm_s_per_rad: unknown key"
            )),
            "{issues:#?}"
        );
        assert!(
            issues[1].contains("model.joints[1].torque_per_effort: missing required key"),
            "{issues:#?}"
        );
    }

    #[test]
    fn anything_beside_model_is_unknown() {
        let text = format!("period_us = 1000\n{TWO_LINK}");
        let issues = issues_of(&text);
        assert_eq!(
            issues,
            [format!(
                "{SHOWN}:1: period_us: unknown key (expected one of: model)"
            )]
        );
    }

    #[test]
    fn a_file_without_model_says_so() {
        let issues = issues_of("[modle]\n");
        assert_eq!(issues.len(), 2, "{issues:#?}");
        assert!(
            issues
                .iter()
                .any(|i| i.contains("model: missing required key"))
        );
        assert!(issues.iter().any(|i| i.contains("modle: unknown key")));
    }

    #[test]
    fn names_are_optional_but_unique_and_valid() {
        let text = TWO_LINK.replacen(
            "[[model.joints]]\nmdh",
            "[[model.joints]]\nname = \"shoulder\"\nmdh",
            1,
        );
        let issues = issues_of(&text);
        assert_eq!(issues.len(), 1, "{issues:#?}");
        assert!(
            issues[0].contains("duplicate joint name \"shoulder\" (also model.joints[0])"),
            "{issues:#?}"
        );
        let text = TWO_LINK.replace("name = \"shoulder\"", "name = \"Shoulder\"");
        let issues = issues_of(&text);
        assert!(issues[0].contains("name: must be 1 to 64"), "{issues:#?}");
    }

    #[test]
    fn the_payload_names_a_model_joint() {
        let text = TWO_LINK.replace("joint = \"shoulder\"", "joint = \"elbow\"");
        let issues = issues_of(&text);
        assert_eq!(issues.len(), 1, "{issues:#?}");
        assert!(
            issues[0].ends_with(
                "model.payload.joint: unknown joint \"elbow\" (named [[model.joints]]: shoulder)"
            ),
            "{issues:#?}"
        );
    }

    #[test]
    fn too_many_joints_are_refused() {
        let joint = &TWO_LINK[TWO_LINK
            .find("[[model.joints]]\nmdh")
            .expect("second joint")
            ..TWO_LINK.find("[model.payload]").expect("payload")];
        let text = format!("[model]\n{}", joint.repeat(9));
        let issues = issues_of(&text);
        assert_eq!(issues.len(), 1, "{issues:#?}");
        assert!(
            issues[0].contains("model.joints: must have 1 to 8 entries (got 9)"),
            "{issues:#?}"
        );
    }

    #[test]
    fn a_rig_file_gives_its_model() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/rigs/upper-limb-5dof-torque.toml"
        );
        let text = std::fs::read_to_string(path).expect("shipped rig");
        let model = parse(&text).unwrap_or_else(|err| panic!("rejected:\n{err}"));
        let rig = Rig::parse_str(&text, Path::new(SHOWN), &[]).expect("valid rig");
        assert_eq!(Some(model), rig.model);
    }

    #[test]
    fn a_rig_file_without_model_is_refused() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/rigs/virtual-elbow.toml"
        );
        let text = std::fs::read_to_string(path).expect("shipped rig");
        assert!(
            !text.contains("[model]"),
            "the elbow rig has grown a [model]"
        );
        let issues = issues_of(&text);
        assert_eq!(
            issues,
            [format!(
                "{SHOWN}:1: model: missing required key (a rig file read as a model must have \
                 a [model])"
            )]
        );
    }

    #[test]
    fn an_unreadable_file_is_named() {
        let err = load_model_file(Path::new("/nonexistent/model.toml")).expect_err("no file");
        assert_eq!(err.issues.len(), 1);
        let shown = err.issues[0].to_string();
        assert!(
            shown.starts_with("/nonexistent/model.toml:1: cannot read file"),
            "{shown}"
        );
    }
}

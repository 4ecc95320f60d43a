//! `[supervisor]`: optional, defaults from the joints, its own limits matched by joint name.

mod common;

use std::path::Path;

use common::{ELBOW, THREE_DOF, edit, elbow_with, issues, line_of, parse_ok, text_of};
use exo_rig::{JointLimits, Rig, SupervisorHooks};

/// `path:line: rest`, with the line of the `nth` (0-based) line of `text` containing `needle`.
fn at_nth(text: &str, needle: &str, nth: usize, rest: &str) -> String {
    let line = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .nth(nth)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("no {nth}th {needle:?}"));
    format!("{}:{line}: {rest}", common::SHOWN_PATH)
}

/// `path:line: rest`, with the line of the first `needle`.
fn at(text: &str, needle: &str, rest: &str) -> String {
    format!("{}:{}: {rest}", common::SHOWN_PATH, line_of(text, needle))
}

/// The shipped elbow rig without its `[supervisor]` section (everything up to `[sim]`).
fn elbow_without_supervisor() -> String {
    let text = text_of(ELBOW);
    let start = text.find("[supervisor]").expect("[supervisor] in the file");
    let end = text.find("[sim]").expect("[sim] in the file");
    format!("{}{}", &text[..start], &text[end..])
}

/// The `[supervisor]` header and its keys in the shipped elbow file, to edit.
const ELBOW_SUPERVISOR_JOINT: &str = "name = \"elbow\"\nmin_deg = -5.0\nmax_deg = 85.0\nmax_velocity_deg_s = 120.0\n\n[supervisor.hooks]";

#[test]
fn absent_section_takes_the_defaults_and_the_joint_limits() {
    let text = elbow_without_supervisor();
    assert!(!text.contains("supervisor"));
    let rig = parse_ok(&text, &[]);
    let sup = &rig.supervisor;
    assert!(!sup.required);
    assert_eq!(sup.heartbeat_period_s, 0.010);
    assert_eq!(sup.heartbeat_timeout_s, 0.050);
    assert_eq!(sup.stale_after_s, 0.050);
    assert_eq!(sup.limits, [rig.joints[0].limits]);
    assert_eq!(
        sup.hooks,
        SupervisorHooks {
            on_stop: vec![],
            on_fault: vec![],
            on_mode_change: vec![],
            timeout_s: 5.0,
        }
    );
}

#[test]
fn empty_section_takes_the_defaults_too() {
    let text = elbow_without_supervisor().replace("[sim]\n", "[supervisor]\n\n[sim]\n");
    let rig = parse_ok(&text, &[]);
    assert_eq!(rig.supervisor.heartbeat_period_s, 0.010);
    assert_eq!(rig.supervisor.limits, [rig.joints[0].limits]);
    assert_eq!(rig.supervisor.hooks.timeout_s, 5.0);
}

#[test]
fn shipped_elbow_file_has_its_values_in_si() {
    let rig = Rig::load(Path::new(ELBOW), &[]).expect("virtual-elbow.toml is valid");
    let sup = &rig.supervisor;
    assert!(!sup.required);
    assert_eq!(sup.heartbeat_period_s, 0.010);
    assert_eq!(sup.heartbeat_timeout_s, 0.050);
    assert_eq!(sup.stale_after_s, 0.050);
    assert_eq!(
        sup.limits,
        [JointLimits {
            min_rad: (-5.0f64).to_radians(),
            max_rad: 85.0f64.to_radians(),
            max_velocity_rad_s: 120.0f64.to_radians(),
        }]
    );
    assert!(sup.hooks.on_stop.is_empty());
    assert!(sup.hooks.on_fault.is_empty());
    assert!(sup.hooks.on_mode_change.is_empty());
    assert_eq!(sup.hooks.timeout_s, 5.0);
}

#[test]
fn shipped_three_dof_file_has_one_limit_per_joint_in_joint_order() {
    let rig = Rig::load(Path::new(THREE_DOF), &[]).expect("upper-limb-pam-3dof.toml is valid");
    assert_eq!(rig.supervisor.limits.len(), 3);
    // Reordering the entries must not reorder the limits: they follow [[joints]]. The
    // entries of elbow and shoulder_abduction swap names; elbow gets max_deg = 70.
    let header = "[[supervisor.joints]]               # the supervisor's own copy of the limits\n";
    let reordered = edit(
        &text_of(THREE_DOF),
        &[
            (
                &format!("{header}name = \"elbow\""),
                &format!("{header}name = \"shoulder_abduction\""),
            ),
            (
                &format!("{header}name = \"shoulder_abduction\"\nmin_deg = -5.0\nmax_deg = 85.0"),
                &format!("{header}name = \"elbow\"\nmin_deg = -5.0\nmax_deg = 70.0"),
            ),
        ],
    );
    let rig = parse_ok(&reordered, &[]);
    let max_deg: Vec<f64> = rig
        .supervisor
        .limits
        .iter()
        .map(|l| l.max_rad.to_degrees().round())
        .collect();
    assert_eq!(max_deg, [85.0, 85.0, 70.0]);
}

#[test]
fn missing_entry_keys_default_to_the_joints_own_limits() {
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmax_deg = 60\n\n[supervisor.hooks]",
    )]);
    let rig = parse_ok(&text, &[]);
    let own = rig.joints[0].limits;
    assert_eq!(
        rig.supervisor.limits,
        [JointLimits {
            min_rad: own.min_rad,
            max_rad: 60.0f64.to_radians(),
            max_velocity_rad_s: own.max_velocity_rad_s,
        }]
    );
}

#[test]
fn the_following_limit_defaults_to_the_joints_own_and_an_entry_sets_its_own() {
    // The joint's own: 30 deg when [joints.limits] gives none.
    let rig = parse_ok(&text_of(ELBOW), &[]);
    assert_eq!(rig.joints[0].max_following_error_rad, 30.0f64.to_radians());
    assert_eq!(
        rig.supervisor.max_following_error_rad,
        [rig.joints[0].max_following_error_rad]
    );
    let rig = parse_ok(
        &elbow_without_supervisor(),
        &["joints[elbow].limits.max_following_error_deg=12"],
    );
    assert_eq!(
        rig.supervisor.max_following_error_rad,
        [12.0f64.to_radians()]
    );
    // An entry's own, beside the in-loop one.
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmax_following_error_deg = 15\n\n[supervisor.hooks]",
    )]);
    let rig = parse_ok(&text, &[]);
    assert_eq!(
        rig.supervisor.max_following_error_rad,
        [15.0f64.to_radians()]
    );
    assert_eq!(rig.joints[0].max_following_error_rad, 30.0f64.to_radians());
    // Out of range, it is reported at the entry with its unit.
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmax_following_error_deg = 0\n\n[supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "max_following_error_deg = 0",
            "supervisor.joints[0].max_following_error_deg: must be in (0, 360] \
             deg (got 0)"
        )]
    );
}

#[test]
fn hooks_are_argv_arrays_and_ms_become_s() {
    let text = elbow_with(&[
        (
            "on_stop = []",
            "on_stop = [\"/usr/bin/logger\", \"-t\", \"exo\"]",
        ),
        (
            "on_fault = []",
            "on_fault = [\"/usr/local/bin/page-operator\"]",
        ),
        ("timeout_ms = 5000", "timeout_ms = 250"),
        ("stale_after_ms = 50 ", "stale_after_ms = 20 "),
        ("required = false", "required = true"),
    ]);
    let sup = parse_ok(&text, &[]).supervisor;
    assert!(sup.required);
    assert_eq!(sup.stale_after_s, 0.020);
    assert_eq!(sup.hooks.on_stop, ["/usr/bin/logger", "-t", "exo"]);
    assert_eq!(sup.hooks.on_fault, ["/usr/local/bin/page-operator"]);
    assert!(sup.hooks.on_mode_change.is_empty());
    assert_eq!(sup.hooks.timeout_s, 0.250);
}

#[test]
fn bad_values_are_reported_with_unit_and_value() {
    let text = elbow_with(&[
        ("heartbeat_period_ms = 10", "heartbeat_period_ms = 0"),
        ("stale_after_ms = 50 ", "stale_after_ms = nan "),
        ("required = false", "required = \"yes\""),
        ("timeout_ms = 5000", "timeout_ms = 600001"),
        ("on_mode_change = []", "on_mode_change = [\"echo\", 3]"),
        ("on_fault = []", "on_fault = \"echo\""),
        ("on_stop = []", "on_stop = [\"\", \"x\"]"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "required = \"yes\"",
                "supervisor.required: expected a boolean, got a string (\"yes\")"
            ),
            at(
                &text,
                "heartbeat_period_ms",
                "supervisor.heartbeat_period_ms: must be in (0, 1000] ms (got 0)"
            ),
            at(
                &text,
                "stale_after_ms",
                "supervisor.stale_after_ms: must be in (0, 10000] ms (got NaN)"
            ),
            at(
                &text,
                "on_stop",
                "supervisor.hooks.on_stop: the program (first element) must not be empty \
                 (use [] for no hook)"
            ),
            at(
                &text,
                "on_fault",
                "supervisor.hooks.on_fault: expected an array of strings, got a string (\"echo\")"
            ),
            at(
                &text,
                "on_mode_change",
                "supervisor.hooks.on_mode_change[1]: expected a string, got an integer (3)"
            ),
            at(
                &text,
                "timeout_ms = 600001",
                "supervisor.hooks.timeout_ms: must be in (0, 600000] ms (got 600001)"
            ),
        ]
    );
}

#[test]
fn bad_joint_limit_values_are_reported_at_the_entry() {
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmin_deg = -5.0\nmax_deg = inf\nmax_velocity_deg_s = -1\n\n\
         [supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "max_deg = inf",
                "supervisor.joints[0].max_deg: must be a finite number (got inf)"
            ),
            at(
                &text,
                "max_velocity_deg_s = -1",
                "supervisor.joints[0].max_velocity_deg_s: must be a finite number > 0 deg/s \
                 (got -1)"
            ),
        ]
    );
}

#[test]
fn unknown_joint_name_is_reported_with_the_valid_names() {
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"knee\"\nmax_deg = 60\n\n[supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "name = \"knee\"",
            "supervisor.joints[0].name: unknown joint \"knee\" (joints: elbow)"
        )]
    );
}

#[test]
fn duplicate_joint_entry_is_reported() {
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmax_deg = 60\n\n[[supervisor.joints]]\nname = \"elbow\"\n\
         max_deg = 70\n\n[supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at_nth(
            &text,
            "name = \"elbow\"",
            2,
            "supervisor.joints[1].name: duplicate entry for joint \"elbow\" \
             (also supervisor.joints[0])"
        )]
    );
}

#[test]
fn entry_without_name_is_a_missing_key() {
    let text = elbow_with(&[(ELBOW_SUPERVISOR_JOINT, "max_deg = 60\n\n[supervisor.hooks]")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[[supervisor.joints]]",
            "supervisor.joints[0].name: missing required key"
        )]
    );
}

#[test]
fn max_must_exceed_min_also_against_a_defaulted_bound() {
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmin_deg = 30\nmax_deg = 30\n\n[supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "max_deg = 30",
            "supervisor.joints[0].max_deg: must be greater than min_deg (got 30 <= 30)"
        )]
    );
    // Only min_deg given, above the joint's own max_deg (85).
    let text = elbow_with(&[(
        ELBOW_SUPERVISOR_JOINT,
        "name = \"elbow\"\nmin_deg = 90\n\n[supervisor.hooks]",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "min_deg = 90",
            "supervisor.joints[0].min_deg: must be less than max_deg, here the joint's own \
             85 deg (got 90)"
        )]
    );
}

#[test]
fn heartbeat_timeout_must_exceed_the_period() {
    let text = elbow_with(&[("heartbeat_timeout_ms = 50", "heartbeat_timeout_ms = 10")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "heartbeat_timeout_ms",
            "supervisor.heartbeat_timeout_ms: must be greater than heartbeat_period_ms \
             (got 10 <= 10)"
        )]
    );
    // A period above the default timeout, without a timeout: reported at the table.
    let text = elbow_with(&[
        ("heartbeat_period_ms = 10", "heartbeat_period_ms = 100"),
        ("heartbeat_timeout_ms = 50\n", ""),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[supervisor]",
            "supervisor.heartbeat_timeout_ms: must be greater than heartbeat_period_ms \
             (got the default 50 <= 100)"
        )]
    );
    // And the upper end: at most 10 s.
    let text = elbow_with(&[("heartbeat_timeout_ms = 50", "heartbeat_timeout_ms = 10001")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "heartbeat_timeout_ms",
            "supervisor.heartbeat_timeout_ms: must be in (0, 10000] ms (got 10001)"
        )]
    );
}

#[test]
fn unknown_supervisor_keys_are_reported() {
    let text = elbow_with(&[
        ("required = false", "required = false\nheartbeat_ms = 5"),
        ("timeout_ms = 5000", "timeout_ms = 5000\non_start = []"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "heartbeat_ms",
                "supervisor.heartbeat_ms: unknown key (expected one of: required, \
                 heartbeat_period_ms, heartbeat_timeout_ms, stale_after_ms, joints, hooks)"
            ),
            at(
                &text,
                "on_start",
                "supervisor.hooks.on_start: unknown key (expected one of: on_stop, on_fault, \
                 on_mode_change, timeout_ms)"
            ),
        ]
    );
}

#[test]
fn overrides_reach_the_supervisor_section() {
    let rig = parse_ok(
        &text_of(ELBOW),
        &[
            "supervisor.joints[0].max_deg=60",
            "supervisor.required=true",
            "supervisor.joints[elbow].max_velocity_deg_s=90",
            "supervisor.hooks.on_stop=[\"logger\", \"stop\"]",
            "supervisor.stale_after_ms=20",
        ],
    );
    let sup = &rig.supervisor;
    assert!(sup.required);
    assert_eq!(sup.limits[0].max_rad, 60.0f64.to_radians());
    assert_eq!(sup.limits[0].max_velocity_rad_s, 90.0f64.to_radians());
    assert_eq!(sup.limits[0].min_rad, (-5.0f64).to_radians());
    assert_eq!(sup.hooks.on_stop, ["logger", "stop"]);
    assert_eq!(sup.stale_after_s, 0.020);
    // The in-loop limits are untouched.
    assert_eq!(rig.joints[0].limits.max_rad, 85.0f64.to_radians());
}

#[test]
fn overrides_create_the_section_and_are_checked_like_the_file() {
    let text = elbow_without_supervisor();
    let rig = parse_ok(&text, &["supervisor.required=true"]);
    assert!(rig.supervisor.required);
    assert_eq!(rig.supervisor.limits, [rig.joints[0].limits]);
    assert_eq!(
        issues(
            &text_of(ELBOW),
            &[
                "supervisor.heartbeat_timeout_ms=5",
                "supervisor.joints[0].name=knee",
                "supervisor.joints[1].max_deg=60",
            ]
        ),
        [
            "--set supervisor.heartbeat_timeout_ms=5: supervisor.heartbeat_timeout_ms: \
             must be greater than heartbeat_period_ms (got 5 <= 10)",
            "--set supervisor.joints[0].name=knee: supervisor.joints[0].name: \
             unknown joint \"knee\" (joints: elbow)",
            "--set supervisor.joints[1].max_deg=60: supervisor.joints[1].max_deg: \
             index 1 out of range (`supervisor.joints` has 1 entry)",
        ]
    );
}

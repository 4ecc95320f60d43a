//! Invalid rig files: every problem is reported, each with file, line, key path and reason.

mod common;

use common::{
    PAIR, THREE_DOF, edit, elbow_with, issues, line_of, pair_elbow, parse, parse_ok, text_of,
};

/// `path:line: rest`, with the line of `needle` in `text`.
fn at(text: &str, needle: &str, rest: &str) -> String {
    format!("{}:{}: {rest}", common::SHOWN_PATH, line_of(text, needle))
}

#[test]
fn unknown_key_wrong_type_and_inverted_limit_are_reported_together_in_file_order() {
    let text = elbow_with(&[
        ("cpu = 1", "cpus = 1"),
        ("min_deg = -5.0", "min_deg = 20.0"),
        ("max_deg = 85.0", "max_deg = 10"),
        ("max_velocity_deg_s = 120.0", "max_velocity_deg_s = \"ten\""),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            "config/rigs/virtual-elbow.toml:12: rt.cpus: unknown key \
             (expected one of: priority, cpu, lock_memory)",
            "config/rigs/virtual-elbow.toml:33: joints[0].limits.max_deg: \
             must be greater than min_deg (got 10 <= 20)",
            "config/rigs/virtual-elbow.toml:34: joints[0].limits.max_velocity_deg_s: \
             expected a number, got a string (\"ten\")",
        ]
    );
}

#[test]
fn missing_key_is_reported_at_the_header_of_its_table() {
    let text = elbow_with(&[("max_deg = 85.0", "")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[joints.limits]",
            "joints[0].limits.max_deg: missing required key"
        )]
    );
}

#[test]
fn missing_table_is_reported_once_without_its_keys() {
    let text = elbow_with(&[("[overrun]", ""), ("max_consecutive = 20", "")]);
    assert_eq!(
        issues(&text, &[]),
        ["config/rigs/virtual-elbow.toml:1: overrun: missing required key"]
    );
}

#[test]
fn out_of_range_names_the_unit_and_the_value() {
    let text = elbow_with(&[
        ("tau_ms = 30.0", "tau_ms = -4"),
        ("priority = 80", "priority = 0"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(&text, "priority", "rt.priority: must be in [1, 99] (got 0)"),
            at(
                &text,
                "tau_ms",
                "sim.valve.tau_ms: must be in (0, 1000] ms (got -4)"
            ),
        ]
    );
}

#[test]
fn nan_and_infinities_are_rejected() {
    let text = elbow_with(&[
        ("tau_ms = 30.0", "tau_ms = nan"),
        ("max_velocity_deg_s = 120.0", "max_velocity_deg_s = inf"),
        ("min_deg = -5.0", "min_deg = -inf"),
        ("kp = 34377.5", "kp = +inf"),
        ("offset_deg = 0.0", "offset_deg = nan"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "min_deg",
                "joints[0].limits.min_deg: must be a finite number (got -inf)"
            ),
            at(
                &text,
                "max_velocity_deg_s",
                "joints[0].limits.max_velocity_deg_s: \
                 must be a finite number > 0 deg/s (got inf)",
            ),
            at(
                &text,
                "offset_deg",
                "joints[0].encoder.offset_deg: must be a finite number (got NaN)"
            ),
            at(
                &text,
                "kp = +inf",
                "joints[0].pid.kp: must be in [0, 1e12) (got inf)"
            ),
            at(
                &text,
                "tau_ms",
                "sim.valve.tau_ms: must be in (0, 1000] ms (got NaN)"
            ),
        ]
    );
}

#[test]
fn floats_are_refused_where_integers_are_expected() {
    let text = elbow_with(&[("period_us = 1000", "period_us = 1000.0")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "period_us",
            "period_us: expected an integer, got a float (1000.0)"
        )]
    );
}

#[test]
fn syntax_error_is_one_issue_at_its_line() {
    let text = elbow_with(&[("max_deg = 85.0", "max_deg = = 85.0")]);
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 1, "{found:?}");
    let prefix = at(&text, "max_deg", "syntax error: ");
    assert!(found[0].starts_with(&prefix), "{found:?}");
}

#[test]
fn duplicate_key_is_a_syntax_error() {
    let text = elbow_with(&[("max_deg = 85.0", "max_deg = 85.0\nmax_deg = 86.0")]);
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("duplicate key"), "{found:?}");
}

#[test]
fn duplicate_joint_names_are_rejected() {
    let text = edit(
        &text_of(THREE_DOF),
        &[(
            "name = \"shoulder_flexion\"",
            "name = \"shoulder_abduction\"",
        )],
    );
    let line = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains("name = \"shoulder_abduction\""))
        .nth(1)
        .map(|(i, _)| i + 1)
        .expect("a second shoulder_abduction");
    assert_eq!(
        issues(&text, &[]),
        [format!(
            "config/rigs/virtual-elbow.toml:{line}: joints[1].name: \
             duplicate joint name \"shoulder_abduction\" (also joints[0])"
        )]
    );
}

#[test]
fn bad_names_are_rejected() {
    let text = elbow_with(&[
        ("name = \"virtual-elbow\"", "name = \"Virtual Elbow\""),
        ("name = \"elbow\"", "name = \"\""),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "Virtual Elbow",
                "name: must be 1 to 64 characters of a-z, 0-9 and - (got \"Virtual Elbow\")",
            ),
            at(
                &text,
                "name = \"\"",
                "joints[0].name: must be 1 to 64 characters of a-z, 0-9, _ and - (got \"\")",
            ),
        ]
    );
}

#[test]
fn sim_joint_names_must_follow_the_joints() {
    let text = elbow_with(&[(
        "[[sim.joints]]\nname = \"elbow\"",
        "[[sim.joints]]\nname = \"forearm\"",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "forearm",
            "sim.joints[0].name: must be \"elbow\", the name of joints[0] (got \"forearm\")",
        )]
    );
}

#[test]
fn sim_joints_must_have_one_entry_per_joint() {
    let text = text_of(THREE_DOF);
    let last = text.rfind("[[sim.joints]]").expect("sim joints");
    let text = &text[..last];
    assert_eq!(
        issues(text, &[]),
        [at(
            text,
            "[[sim.joints]]",
            "sim.joints: must have one entry per joint, in the order of [[joints]] \
             (got 2 for 3 joints)",
        )]
    );
}

#[test]
fn start_angle_must_lie_within_the_joint_limits() {
    let text = elbow_with(&[("start_deg = 0.0", "start_deg = 90")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "start_deg",
            "sim.joints[0].start_deg: must be within the limits of joints[0], [-5, 85] deg (got 90)",
        )]
    );
}

#[test]
fn ramp_needs_ramp_ms_and_other_behaviours_still_check_it() {
    let text = elbow_with(&[("ramp_ms = 100", "")]);
    assert_eq!(
        issues(&text, &[]),
        [at(&text, "[stop]", "stop.ramp_ms: missing required key")]
    );
    // A ramp time beside another behaviour is allowed (so `--set stop.behaviour=vent` works
    // on a ramp file) but still range-checked.
    let text = elbow_with(&[
        ("behaviour = \"ramp\"", "behaviour = \"vent\""),
        ("ramp_ms = 100", "ramp_ms = 0"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "ramp_ms",
            "stop.ramp_ms: must be in [1, 10000] ms (got 0)"
        )]
    );
    let text = elbow_with(&[("behaviour = \"ramp\"", "behaviour = \"brake\"")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "behaviour",
            "stop.behaviour: must be one of: vent, hold, ramp (got \"brake\")",
        )]
    );
}

#[test]
fn virtual_bus_refuses_an_interface_and_needs_a_sim() {
    let text = elbow_with(&[(
        "kind = \"virtual\"",
        "kind = \"virtual\"\ninterface = \"eth0\"",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "interface",
            "bus.interface: unknown key (expected one of: kind)"
        )]
    );
    let text = text_of(common::ELBOW);
    let without_sim = &text[..text.find("[sim]").expect("[sim]")];
    assert_eq!(
        issues(without_sim, &[]),
        [
            "config/rigs/virtual-elbow.toml:1: sim: missing required key \
          (required when bus.kind = \"virtual\")"
        ]
    );
}

#[test]
fn ethercat_bus_needs_an_interface_and_its_subdevices() {
    let text = elbow_with(&[("kind = \"virtual\"", "kind = \"ethercat\"")]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(&text, "[bus]", "bus.interface: missing required key"),
            at(&text, "[bus]", "bus.subdevices: missing required key"),
        ]
    );
}

#[test]
fn invalid_law_lists_the_valid_names() {
    let text = elbow_with(&[("law = \"pid\"", "law = \"lqr\"")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "law",
            "control.law: unknown control law \"lqr\" (valid: pid, ann-ukf, ann-ukf-noxi, pd, \
             pd-gravity, pd-robust, pd-adaptive-gravity, zero-force-pid, fuzzy-zero-force, transparent, \
             weight-support-bc, weight-support-fftf, weight-support-ffcm, impedance-aan)"
        )]
    );
}

#[test]
fn actuator_keys_depend_on_its_kind() {
    let text = elbow_with(&[(
        "command_max_v = 10.0",
        "command_max_v = 10.0\ntorque_max_nm = 5",
    )]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "torque_max_nm",
            "joints[0].actuator.torque_max_nm: unknown key (expected one of: kind, \
             pressure_max_mpa, command_max_v, dac_full_scale_counts, feedback_max_v, \
             adc_full_scale_counts)",
        )]
    );
    // An unknown kind is one issue: the keys of a kind nobody knows are not all reported.
    let text = elbow_with(&[("kind = \"pam_valve\"", "kind = \"piston\"")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "piston",
            "joints[0].actuator.kind: must be one of: pam_valve, torque_drive, pam_pair \
             (got \"piston\")",
        )]
    );
}

#[test]
fn torque_sensor_scale_must_be_non_zero() {
    let text = elbow_with(&[("nm_per_count = 0.001", "nm_per_count = 0")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "nm_per_count",
            "joints[0].torque_sensor.nm_per_count: must be non-zero (got 0)"
        )]
    );
}

/// The virtual elbow with a `[joints.cuff_sensor]` of `keys` after its torque sensor.
fn elbow_with_cuff(keys: &str) -> String {
    elbow_with(&[(
        "offset_counts = 0\n",
        &format!("offset_counts = 0\n\n[joints.cuff_sensor]\n{keys}"),
    )])
}

#[test]
fn cuff_sensor_loads_in_si() {
    let text = elbow_with_cuff("n_per_count = 0.0061\noffset_counts = -12\nlever_mm = 165\n");
    let rig = common::parse(&text, &[]).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(
        rig.joints[0].cuff_sensor,
        Some(exo_rig::CuffSensor {
            n_per_count: 0.0061,
            offset_counts: -12,
            lever_m: 0.165,
        })
    );
    let text = elbow_with_cuff("n_per_count = -0.01\nlever_mm = 200\n");
    let rig = common::parse(&text, &[]).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(rig.joints[0].cuff_sensor.map(|s| s.offset_counts), Some(0));
    let rig = common::parse(&text_of(common::ELBOW), &[]).unwrap();
    assert_eq!(rig.joints[0].cuff_sensor, None);
}

#[test]
fn cuff_sensor_needs_a_scale_and_a_lever() {
    let text = elbow_with_cuff("n_per_count = 0\noffset_counts = 40000\nlever_mm = -165\n");
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "n_per_count = 0",
                "joints[0].cuff_sensor.n_per_count: must be non-zero (got 0)"
            ),
            at(
                &text,
                "offset_counts = 40000",
                "joints[0].cuff_sensor.offset_counts: must be in [-32768, 32767] counts \
                 (got 40000)"
            ),
            at(
                &text,
                "lever_mm",
                "joints[0].cuff_sensor.lever_mm: must be a finite number > 0 mm (got -165)"
            ),
        ]
    );
    let text = elbow_with_cuff("n_per_count = 0.0061\nlever_m = 0.165\n");
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "[joints.cuff_sensor]",
                "joints[0].cuff_sensor.lever_mm: missing required key"
            ),
            at(
                &text,
                "lever_m =",
                "joints[0].cuff_sensor.lever_m: unknown key (expected one of: n_per_count, \
                 offset_counts, lever_mm)"
            ),
        ]
    );
}

/// `text` with a `[joints.load_cells]` of `keys` after its (first) torque sensor.
fn with_load_cells(text: &str, keys: &str) -> String {
    edit(
        text,
        &[(
            "offset_counts = 0\n",
            &format!("offset_counts = 0\n\n[joints.load_cells]\n{keys}"),
        )],
    )
}

/// The virtual elbow driven by an antagonistic pair at 0.25 MPa.
fn pair() -> String {
    pair_elbow("nominal_pressure_mpa = 0.25", PAIR)
}

#[test]
fn load_cells_load_on_a_pair() {
    let text = with_load_cells(&pair(), "n_per_count = 0.73\noffset_counts = -3\n");
    let rig = common::parse(&text, &[]).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(
        rig.joints[0].load_cells,
        Some(exo_rig::LoadCells {
            n_per_count: 0.73,
            offset_counts: -3,
        })
    );
    // The offset defaults to 0 counts; without the table there are no load cells.
    let text = with_load_cells(&pair(), "n_per_count = 1.5\n");
    let rig = common::parse(&text, &[]).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(rig.joints[0].load_cells.map(|c| c.offset_counts), Some(0));
    let rig = common::parse(&pair(), &[]).unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(rig.joints[0].load_cells, None);
    // An override reaches the calibration as any other key.
    let rig = common::parse(&text, &["joints[elbow].load_cells.n_per_count=0.5"])
        .unwrap_or_else(|err| panic!("{err}"));
    assert_eq!(rig.joints[0].load_cells.map(|c| c.n_per_count), Some(0.5));
}

#[test]
fn load_cells_are_refused_on_a_joint_that_is_not_a_pair() {
    // The single muscle of the virtual elbow: one message naming the file, the line, the
    // joint and the key.
    let text = with_load_cells(&text_of(common::ELBOW), "n_per_count = 0.73\n");
    let err = common::parse(&text, &[]).expect_err("a pam_valve joint has no pair");
    assert_eq!(
        err.issues
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>(),
        [at(
            &text,
            "[joints.load_cells]",
            "joints[0].load_cells: only allowed on a joint with actuator.kind = \"pam_pair\" \
             (an antagonistic pair of muscles), and joint \"elbow\" has kind \"pam_valve\""
        )]
    );
    assert_eq!(
        err.report("exod", std::path::Path::new(common::SHOWN_PATH)),
        format!(
            "exod: config/rigs/virtual-elbow.toml rejected (1 problem):\n{}",
            err.issues[0]
        )
    );
    // The torque drive of the ABLE elbow: the misplacement and the table's own problem,
    // both reported.
    let able = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/rigs/able-elbow.toml"
    );
    let text = with_load_cells(&text_of(able), "n_per_count = -0.73\n");
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "[joints.load_cells]",
                "joints[0].load_cells: only allowed on a joint with actuator.kind = \
                 \"pam_pair\" (an antagonistic pair of muscles), and joint \"elbow\" has \
                 kind \"torque_drive\""
            ),
            at(
                &text,
                "n_per_count = -0.73",
                "joints[0].load_cells.n_per_count: must be a finite number > 0 N (got -0.73)"
            ),
        ]
    );
}

#[test]
fn load_cells_need_a_positive_scale_and_a_16_bit_offset() {
    let text = with_load_cells(
        &pair(),
        "n_per_count = 0\noffset_counts = 40000\nlever_mm = 30\n",
    );
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "n_per_count = 0",
                "joints[0].load_cells.n_per_count: must be a finite number > 0 N (got 0)"
            ),
            at(
                &text,
                "offset_counts = 40000",
                "joints[0].load_cells.offset_counts: must be in [-32768, 32767] counts \
                 (got 40000)"
            ),
            at(
                &text,
                "lever_mm = 30",
                "joints[0].load_cells.lever_mm: unknown key (expected one of: n_per_count, \
                 offset_counts)"
            ),
        ]
    );
    let text = with_load_cells(&pair(), "offset_counts = 2\n");
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[joints.load_cells]",
            "joints[0].load_cells.n_per_count: missing required key"
        )]
    );
}

#[test]
fn wrong_table_type_is_reported() {
    let text = elbow_with(&[
        ("name = \"elbow\"\n", "name = \"elbow\"\npid = 3\n"),
        ("[joints.pid]", "[joints.pid_gains]"),
    ]);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "pid = 3",
                "joints[0].pid: expected a table, got an integer (3)"
            ),
            at(
                &text,
                "[joints.pid_gains]",
                "joints[0].pid_gains: unknown key (expected one of: name, limits, encoder, \
                 actuator, torque_sensor, cuff_sensor, pid)",
            ),
        ]
    );
}

#[test]
fn too_many_joints_are_rejected() {
    let joint = "[[joints]]\nname = \"j\"\n";
    let mut text = String::new();
    for i in 0..9 {
        text.push_str(&joint.replace("\"j\"", &format!("\"j{i}\"")));
    }
    let err = parse(&text, &[]).expect_err("nine incomplete joints");
    let shown: Vec<String> = err.issues.iter().map(|i| i.to_string()).collect();
    assert!(
        shown.contains(
            &"config/rigs/virtual-elbow.toml:1: joints: must have 1 to 8 entries (got 9)"
                .to_string()
        ),
        "{shown:#?}"
    );
}

#[test]
fn a_lead_in_as_fast_as_the_speed_limit_is_refused_and_a_slower_one_is_read() {
    // `--set` reaches the key like the file: the speed limit is 120 deg/s.
    let text = elbow_with(&[]);
    assert_eq!(
        issues(&text, &["joints[elbow].limits.lead_in_deg_s=120"]),
        [
            "--set joints[elbow].limits.lead_in_deg_s=120: joints[0].limits.lead_in_deg_s: \
          must be below max_velocity_deg_s (got 120 >= 120): the lead-in into a new \
          reference would trip the speed limit"
        ]
    );
    let rig = parse_ok(&text, &["joints[elbow].limits.lead_in_deg_s=45"]);
    assert!((rig.joints[0].lead_in_rad_s.to_degrees() - 45.0).abs() < 1e-12);
    // Without it: 20 deg/s, or half a lower speed limit.
    let rig = parse_ok(&text, &[]);
    assert!((rig.joints[0].lead_in_rad_s.to_degrees() - 20.0).abs() < 1e-12);
    let rig = parse_ok(&text, &["joints[elbow].limits.max_velocity_deg_s=30"]);
    assert!((rig.joints[0].lead_in_rad_s.to_degrees() - 15.0).abs() < 1e-12);
}

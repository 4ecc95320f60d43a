//! `[model]` (the declared model of the model-based laws), `[joints.pd]` and the PD family's
//! `[control.pd_robust]` and `[control.pd_adaptive]`.

mod common;

use std::path::Path;

use common::{edit, line_of, text_of};
use exo_rig::{LawKind, PdAdaptiveSettings, PdGains, PdRobustSettings, Rig, RigErrors, SimLink};

const LIFT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/rigs/lift-3dof-pam.toml"
);
const LIFT_SHOWN: &str = "config/rigs/lift-3dof-pam.toml";

fn parse_lift(text: &str, overrides: &[&str]) -> Result<Rig, RigErrors> {
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Rig::parse_str(text, Path::new(LIFT_SHOWN), &overrides)
}

fn lift_issues(text: &str) -> Vec<String> {
    match parse_lift(text, &[]) {
        Ok(_) => panic!("rig accepted"),
        Err(err) => err.issues.iter().map(|issue| issue.to_string()).collect(),
    }
}

/// `path:line: rest`, with the line of the `nth` (0-based) line containing `needle`.
fn at_nth(text: &str, needle: &str, nth: usize, rest: &str) -> String {
    let line = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(needle))
        .nth(nth)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("{needle:?} #{nth} not in the text"));
    format!("{LIFT_SHOWN}:{line}: {rest}")
}

#[test]
fn the_lift_rig_declares_its_model_in_si() {
    let rig = parse_lift(&text_of(LIFT), &[]).expect("lift-3dof-pam.toml");
    let model = rig.model.as_ref().expect("[model]");
    assert_eq!(model.base.gravity_direction, [0.0, -1.0, 0.0]);
    assert_eq!(model.gravity_m_s2, 9.81);
    assert_eq!(model.joints.len(), 3);
    let hip = &model.joints[2];
    assert_eq!(hip.link.a_m, 0.42875);
    assert_eq!(hip.link.mass_kg, 8.136);
    assert_eq!(hip.link.com_m, [0.3155, 0.0, 0.0]);
    assert_eq!(hip.torque_per_effort, 3.953e-4);
    assert!((model.joints[0].link.theta_offset_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    let map = &hip.actuator_map;
    assert_eq!(map.len(), 25, "every 5 deg over -20..100 deg");
    assert!((map[0].q_rad - (-20f64).to_radians()).abs() < 1e-15);
    assert_eq!(map[4].passive_nm, 0.0);
    assert!(map.windows(2).all(|w| w[0].q_rad < w[1].q_rad));
    let payload = model.payload.expect("[model.payload]");
    assert_eq!(payload.joint, 2);
    assert_eq!(payload.position_m, [0.504, 0.0, 0.0]);
    assert_eq!(payload.mass_kg, 0.0);
    // The links are the simulated frame's nominal values, the load is not in them.
    let sim = rig.sim.as_ref().expect("[sim]");
    for (m, s) in model.joints.iter().zip(&sim.joints) {
        let SimLink::Mdh(link) = s.link else {
            panic!("a chain rig")
        };
        assert_eq!(m.link, link);
    }
    assert_eq!(
        rig.pd.joints[2],
        Some(PdGains {
            kp_nm_per_rad: 117.0,
            kd_nm_s_per_rad: 10.2
        })
    );
    assert_eq!(
        rig.pd.robust,
        PdRobustSettings {
            filter_rad_s: 3.0,
            a_n: 1.0
        }
    );
    assert_eq!(
        rig.pd.adaptive,
        PdAdaptiveSettings {
            gamma: 1.0,
            epsilon_0_per_s: 1.0
        }
    );
}

#[test]
fn overrides_of_the_plant_leave_the_model_alone() {
    let text = text_of(LIFT);
    let nominal = parse_lift(&text, &[]).unwrap();
    let heavier = parse_lift(
        &text,
        &[
            "sim.joints[hip].mass_kg=10.0",
            "sim.joints[hip].payload.mass_kg=2.0",
        ],
    )
    .unwrap();
    assert_ne!(heavier.sim, nominal.sim);
    assert_eq!(heavier.model, nominal.model);
    // The model has overrides of its own, checked like the file.
    let estimate = parse_lift(&text, &["model.payload.mass_kg=0.95"]).unwrap();
    assert_eq!(estimate.model.unwrap().payload.unwrap().mass_kg, 0.95);
    let err = parse_lift(&text, &["model.joints[hip].torque_per_effort=0"]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "--set model.joints[hip].torque_per_effort=0: model.joints[2].torque_per_effort: \
         must be a finite number > 0 (got 0)"
    );
}

#[test]
fn a_law_that_needs_the_model_cannot_be_selected_without_one() {
    let elbow = text_of(common::ELBOW);
    for law in LawKind::ALL.into_iter().filter(|law| law.needs_model()) {
        let text = edit(
            &elbow,
            &[("law = \"pid\"", &format!("law = \"{}\"", law.name()))],
        );
        let err = common::issues(&text, &[]);
        assert_eq!(
            err,
            [format!(
                "{}:{}: control.law: law \"{}\" needs the rig's declared model: add a [model] \
                 section (links, actuators, payload)",
                common::SHOWN_PATH,
                line_of(&text, "law = "),
                law.name()
            )]
        );
    }
    // With a [model] (a one-link chain here: the model need not have the simulator's form)
    // the same file is accepted, and a joint without [joints.pd] keeps `None` (the law then
    // takes its PID's P and D parts).
    let text = edit(&elbow, &[("law = \"pid\"", "law = \"pd-gravity\"")])
        + "\n[model]\n\
           gravity_direction = [0.0, -1.0, 0.0]\n\
           [[model.joints]]\n\
           name = \"elbow\"\n\
           mdh = [0.0, 0.0, 0.0, -90.0]\n\
           mass_kg = 1.5\n\
           com_xyz_mm = [150.0, 0.0, 0.0]\n\
           inertia_kg_m2 = [0.0, 0.01, 0.01, 0.0, 0.0, 0.0]\n\
           torque_per_effort = 3.0e-5\n";
    let rig = common::parse_ok(&text, &[]);
    assert_eq!(rig.control.law, LawKind::PdGravity);
    assert_eq!(rig.pd.joints, [None]);
    assert_eq!(rig.model.unwrap().payload, None);
}

#[test]
fn model_errors_name_the_line_and_the_key() {
    let lift = text_of(LIFT);
    let text = edit(
        &lift,
        &[
            (
                "name = \"knee\"\nmdh = [0.0, 430.5",
                "name = \"thigh\"\nmdh = [0.0, 430.5",
            ),
            (
                "gravity_direction = [0.0, -1.0, 0.0]\ngravity_m_s2 = 9.81\n\n[[model",
                "gravity_direction = [0.0, 0.0, 0.0]\ngravity_m_s2 = 9.81\n\n[[model",
            ),
            (
                "torque_per_effort = 3.953e-4 ",
                "torque_per_effort = -3.953e-4 ",
            ),
            (
                "{ q_deg = -15.0, passive_nm = 93.63",
                "{ q_deg = -25.0, passive_nm = 93.63",
            ),
            (
                "joint = \"hip\"                       # [sim",
                "joint = \"spine\"                     # [sim",
            ),
        ],
    );
    let model_line = |needle: &str| {
        // The first occurrence after the [model] header.
        let start = line_of(&text, "[model]");
        let offset = text
            .lines()
            .skip(start)
            .position(|l| l.contains(needle))
            .unwrap_or_else(|| panic!("{needle:?} after [model]"));
        format!("{LIFT_SHOWN}:{}", start + offset + 1)
    };
    assert_eq!(
        lift_issues(&text),
        [
            format!(
                "{}: model.gravity_direction: must be a non-zero vector (got [0, 0, 0])",
                model_line("gravity_direction")
            ),
            format!(
                "{}: model.joints[0].actuator_map[1].q_deg: must be greater than the previous \
                 point's q_deg (got -25 <= -20)",
                model_line("q_deg = -25.0")
            ),
            format!(
                "{}: model.joints[1].name: must be \"knee\", the name of joints[1] (got \"thigh\")",
                model_line("name = \"thigh\"")
            ),
            format!(
                "{}: model.joints[2].torque_per_effort: must be a finite number > 0 (got \
                 -0.0003953)",
                model_line("torque_per_effort = -3.953e-4")
            ),
            format!(
                "{}: model.payload.joint: unknown joint \"spine\" (joints: ankle, knee, hip)",
                model_line("joint = \"spine\"")
            ),
        ]
    );
}

#[test]
fn model_joints_follow_the_joints_and_pd_gains_are_checked() {
    let lift = text_of(LIFT);
    // One [[model.joints]] too few: the hip's entry is cut at its header.
    let start = lift
        .find("[[model.joints]]\nname = \"hip\"")
        .expect("hip entry");
    let end = lift.find("[model.payload]").expect("payload");
    let text = format!("{}{}", &lift[..start], &lift[end..]);
    assert_eq!(
        lift_issues(&text),
        [at_nth(
            &text,
            "[[model.joints]]",
            0,
            "model.joints: must have one entry per joint, in the order of [[joints]] (got 2 \
             for 3 joints)"
        )]
    );
    // [joints.pd]: both gains required, in range, nothing else.
    let text = edit(
        &lift,
        &[
            ("kp_nm_per_rad = 605.0", "kp_nm_per_rad = -1.0"),
            ("kd_nm_s_per_rad = 17.1", "kd_gain = 17.1"),
        ],
    );
    assert_eq!(
        lift_issues(&text),
        [
            at_nth(
                &text,
                "kp_nm_per_rad = -1.0",
                0,
                "joints[0].pd.kp_nm_per_rad: must be in [0, 1000000) N m/rad (got -1)"
            ),
            at_nth(
                &text,
                "[joints.pd]                         #",
                1,
                "joints[1].pd.kd_nm_s_per_rad: missing required key"
            ),
            at_nth(
                &text,
                "kd_gain = 17.1",
                0,
                "joints[1].pd.kd_gain: unknown key (expected one of: kp_nm_per_rad, \
                 kd_nm_s_per_rad)"
            ),
        ]
    );
    // The law tables are range-checked.
    let text = edit(&lift, &[("filter_rad_s = 3.0", "filter_rad_s = 0.0")]);
    assert_eq!(
        lift_issues(&text),
        [at_nth(
            &text,
            "filter_rad_s = 0.0",
            0,
            "control.pd_robust.filter_rad_s: must be in (0, 1000] rad/s (got 0)"
        )]
    );
}

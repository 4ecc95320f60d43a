//! The plant schema: chain links, antagonistic pairs, drives, sensors, the person and the
//! world on a joint, end stops and disturbances. Values in SI, problems with their key.

mod common;

use common::{PAIR, THREE_DOF, edit, elbow_with, issues, line_of, pair_elbow, parse_ok, text_of};
use exo_rig::{
    Actuator, PairGeometry, SimActuator, SimBand, SimChain, SimDisturbance, SimDrive, SimEndStops,
    SimHuman, SimIntentProfile, SimLink, SimMdhLink, SimPamPair, SimPayload, SimSensors,
};

/// `path:line: rest`, with the line of `needle` in `text`.
fn at(text: &str, needle: &str, rest: &str) -> String {
    format!("{}:{}: {rest}", common::SHOWN_PATH, line_of(text, needle))
}

/// `a` and `b` agree to rounding.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// The elbow's pendulum keys, as in the shipped file.
const PENDULUM_KEYS: &str = "mass_kg = 1.5                       # forearm phantom and link
com_mm = 150.0
inertia_kg_m2 = 0.01
gravity_offset_deg = 0.0            # q = 0: forearm hanging
";

/// The virtual elbow as a one-link chain: `[sim.chain]` and an MDH link instead of the
/// pendulum, with `link` as the link keys.
fn chain_elbow(link: &str) -> String {
    elbow_with(&[
        (
            "[[sim.joints]]",
            "[sim.chain]\nbase_rotation_deg = [0, 90, 0]\ngravity_direction = [0, 0, -9.81]\n\n\
             [[sim.joints]]",
        ),
        (PENDULUM_KEYS, link),
    ])
}

/// A link of the upper-limb table of 001_39357a64c1087311.txt, in file units.
const MDH_LINK: &str = "mdh = [90.0, 30.0, -250.0, -19.1]
mass_kg = 1.5
com_xyz_mm = [150, 0, 20]
inertia_kg_m2 = [0.001, 0.01, 0.01, 0, 0, 0]
";

#[test]
fn chain_links_are_converted_to_rad_and_m() {
    let sim = parse_ok(&chain_elbow(MDH_LINK), &[]).sim.expect("sim");
    assert_eq!(
        sim.chain,
        Some(SimChain {
            base_rotation_rad: [0.0, 90f64.to_radians(), 0.0],
            gravity_direction: [0.0, 0.0, -1.0],
        })
    );
    let SimLink::Mdh(link) = sim.joints[0].link else {
        panic!("a chain has MDH links, got {:?}", sim.joints[0].link)
    };
    assert_eq!(
        link,
        SimMdhLink {
            alpha_rad: 90f64.to_radians(),
            a_m: 0.030,
            d_m: -0.250,
            theta_offset_rad: (-19.1f64).to_radians(),
            mass_kg: 1.5,
            com_m: [0.150, 0.0, 0.020],
            inertia_kg_m2: [0.001, 0.01, 0.01, 0.0, 0.0, 0.0],
        }
    );
}

#[test]
fn chain_base_has_defaults_and_normalises_gravity() {
    let text = edit(
        &chain_elbow(MDH_LINK),
        &[
            ("base_rotation_deg = [0, 90, 0]\n", ""),
            (
                "gravity_direction = [0, 0, -9.81]",
                "gravity_direction = [3, 0, -4]",
            ),
        ],
    );
    let chain = parse_ok(&text, &[]).sim.expect("sim").chain.expect("chain");
    assert_eq!(chain.base_rotation_rad, [0.0; 3]);
    let [x, y, z] = chain.gravity_direction;
    assert!(close(x, 0.6) && y == 0.0 && close(z, -0.8), "{x} {y} {z}");
    let text = edit(
        &chain_elbow(MDH_LINK),
        &[("gravity_direction = [0, 0, -9.81]\n", "")],
    );
    let chain = parse_ok(&text, &[]).sim.expect("sim").chain.expect("chain");
    assert_eq!(chain.gravity_direction, [0.0, 0.0, -1.0]);
    let text = edit(&chain_elbow(MDH_LINK), &[("[0, 0, -9.81]", "[0, 0.0, 0]")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "gravity_direction",
            "sim.chain.gravity_direction: must be a non-zero vector (got [0, 0, 0])"
        )]
    );
}

#[test]
fn link_keys_of_the_other_kind_are_unknown() {
    // A pendulum key left in a chain rig.
    let text = chain_elbow(&format!("{MDH_LINK}gravity_offset_deg = 0.0\n"));
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 1, "{found:#?}");
    assert!(
        found[0].starts_with(&at(
            &text,
            "gravity_offset_deg",
            "sim.joints[0].gravity_offset_deg: unknown key (expected one of: name, mdh, mass_kg, \
             com_xyz_mm, inertia_kg_m2, viscous_nm_s_per_rad"
        )),
        "{found:#?}"
    );
    // A chain key without the chain.
    let text = elbow_with(&[("com_mm = 150.0", "com_mm = 150.0\ncom_xyz_mm = [150, 0, 0]")]);
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 1, "{found:#?}");
    assert!(
        found[0].starts_with(&at(
            &text,
            "com_xyz_mm",
            "sim.joints[0].com_xyz_mm: unknown key"
        )),
        "{found:#?}"
    );
}

#[test]
fn wrong_arrays_are_reported_at_their_line() {
    let link = "mdh = [90.0, 0.0, 0.0]
mass_kg = 1.5
com_xyz_mm = 150
inertia_kg_m2 = [
    0.001, 0.01, 0.01,
    0, \"none\", 0,
]
";
    let text = chain_elbow(link);
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "mdh = ",
                "sim.joints[0].mdh: must be an array of 4 numbers (got 3 elements)"
            ),
            at(
                &text,
                "com_xyz_mm",
                "sim.joints[0].com_xyz_mm: expected an array of 3 numbers, got an integer (150)"
            ),
            at(
                &text,
                "\"none\"",
                "sim.joints[0].inertia_kg_m2[4]: expected a number, got a string (\"none\")"
            ),
        ]
    );
    let text = chain_elbow(&MDH_LINK.replace("[150, 0, 20]", "[150, 0, 3000]"));
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "com_xyz_mm",
            "sim.joints[0].com_xyz_mm[2]: must be in [-2000, 2000] mm (got 3000)"
        )]
    );
}

#[test]
fn unphysical_inertia_is_refused() {
    let text = chain_elbow(&MDH_LINK.replace(
        "[0.001, 0.01, 0.01, 0, 0, 0]",
        "[0.001, 0.01, 0.02, 0, 0, 0]",
    ));
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "inertia_kg_m2",
            "sim.joints[0].inertia_kg_m2: not the inertia of a body: \
             ixx + iyy must be >= izz (got 0.001 + 0.01 < 0.02)"
        )]
    );
    let text = chain_elbow(&MDH_LINK.replace(
        "[0.001, 0.01, 0.01, 0, 0, 0]",
        "[0.01, 0.01, 0.01, 0.009, 0, 0]",
    ));
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 1, "{found:#?}");
    assert!(
        found[0].starts_with(&at(
            &text,
            "inertia_kg_m2",
            "sim.joints[0].inertia_kg_m2: not the inertia of a body: the products"
        )),
        "{found:#?}"
    );
}

#[test]
fn pam_pair_joint_loads_with_its_pair_geometry() {
    let rig = parse_ok(&pair_elbow("nominal_pressure_mpa = 0.25", PAIR), &[]);
    let Actuator::PamPair(profile) = rig.joints[0].actuator else {
        panic!("a pair, got {:?}", rig.joints[0].actuator)
    };
    assert_eq!(profile.valve.pressure_max_pa, 600_000.0);
    assert_eq!(profile.nominal_pressure_pa, 250_000.0);
    assert_eq!(
        rig.joints[0].actuator.effort_range(),
        (-250_000.0, 250_000.0)
    );
    assert_eq!(
        rig.sim.expect("sim").joints[0].actuator,
        SimActuator::Pair(SimPamPair {
            geometry: PairGeometry {
                disk_radius_m: 0.020,
                anchor_distance_m: 0.150,
                alpha_rad: 10f64.to_radians(),
                gamma_rad: 70f64.to_radians(),
                neutral_rad: 0.0,
            },
            rest_length_m: 0.200,
        })
    );
}

#[test]
fn pam_pair_checks_its_pressure_and_geometry() {
    let text = pair_elbow(
        "nominal_pressure_mpa = 0.6",
        &PAIR.replace("anchor_distance_mm = 150", "anchor_distance_mm = 20"),
    );
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "nominal_pressure_mpa",
                "joints[0].actuator.nominal_pressure_mpa: \
                 must be less than pressure_max_mpa (got 0.6 >= 0.6)"
            ),
            at(
                &text,
                "anchor_distance_mm",
                "sim.joints[0].pair.anchor_distance_mm: \
                 must be greater than disk_radius_mm (got 20 <= 20)"
            ),
        ]
    );
    // Without its pair table, and with a muscle key that a pair does not have.
    let text = elbow_with(&[
        (
            "kind = \"pam_valve\"",
            "kind = \"pam_pair\"\nnominal_pressure_mpa = 0.3",
        ),
        ("pulley_radius_mm = 20.0\n", ""),
        ("pam_precontraction = 0.02\n", ""),
    ]);
    let found = issues(&text, &[]);
    assert_eq!(found.len(), 2, "{found:#?}");
    assert_eq!(
        found[0],
        at(
            &text,
            "[[sim.joints]]",
            "sim.joints[0].pair: missing required key"
        )
    );
    assert!(
        found[1].starts_with(&at(
            &text,
            "pam_length_mm",
            "sim.joints[0].pam_length_mm: unknown key"
        )),
        "{found:#?}"
    );
}

#[test]
fn unknown_actuator_kind_leaves_the_plant_keys_alone() {
    let text = elbow_with(&[("kind = \"pam_valve\"", "kind = \"piston\"")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "piston",
            "joints[0].actuator.kind: must be one of: pam_valve, torque_drive, pam_pair \
             (got \"piston\")"
        )]
    );
}

/// The virtual elbow on a torque drive, without muscle keys, `[sim.pam]` or its hysteresis.
fn drive_elbow() -> String {
    let text = elbow_with(&[
        (
            "kind = \"pam_valve\"\npressure_max_mpa = 0.6              # VPPM-6L range\n\
             command_max_v = 10.0\n",
            "kind = \"torque_drive\"\ntorque_max_nm = 40\ncounts_per_nm = 25.5\n",
        ),
        ("dac_full_scale_counts = 32767", ""),
        ("feedback_max_v = 10.0", ""),
        ("adc_full_scale_counts = 32767", ""),
        ("pulley_radius_mm = 20.0\n", ""),
        ("pam_length_mm = 200.0\n", ""),
        ("pam_precontraction = 0.02\n", ""),
    ]);
    let from = text.find("[sim.pam]").expect("[sim.pam]");
    let to = text.find("[[sim.joints]]").expect("[[sim.joints]]");
    format!("{}{}", &text[..from], &text[to..])
}

#[test]
fn drive_joints_need_no_muscle_type_and_read_their_drive() {
    let text = format!(
        "{}\n[sim.joints.drive]\nripple_fraction = 0.02\nripple_per_rev = 1600\n\
         bandwidth_hz = 2000\ngear_stiffness_nm_per_rad = 13000\n",
        drive_elbow()
    );
    let sim = parse_ok(&text, &[]).sim.expect("sim");
    assert_eq!(sim.pam.radius_m, 0.010);
    assert_eq!(sim.pam.braid_angle_rad, 25f64.to_radians());
    assert_eq!(sim.pam.contraction_k, 1.25);
    assert_eq!(
        sim.joints[0].actuator,
        SimActuator::Drive(SimDrive {
            ripple_fraction: 0.02,
            ripple_per_rev: 1600.0,
            bandwidth_hz: 2000.0,
            gear_stiffness_nm_per_rad: 13000.0,
            ..SimDrive::default()
        })
    );
    // Muscles need it.
    let text = text_of(common::ELBOW);
    let from = text.find("[sim.pam]").expect("[sim.pam]");
    let to = text.find("[[sim.joints]]").expect("[[sim.joints]]");
    let text = format!("{}{}", &text[..from], &text[to..]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[sim]",
            "sim.pam: missing required key \
             (required when a joint's actuator is pam_valve or pam_pair)"
        )]
    );
}

#[test]
fn friction_defaults_and_breakaway_check() {
    let plant = &parse_ok(&text_of(common::ELBOW), &[])
        .sim
        .expect("sim")
        .joints[0];
    assert_eq!(plant.friction.static_nm, plant.friction.coulomb_nm);
    let text = elbow_with(&[(
        "coulomb_nm = 0.1",
        "coulomb_nm = 0.1\nstatic_nm = 0.3\nstribeck_velocity_deg_s = 2",
    )]);
    let friction = parse_ok(&text, &[]).sim.expect("sim").joints[0].friction;
    assert_eq!(friction.static_nm, 0.3);
    assert_eq!(friction.stribeck_velocity_rad_s, 2f64.to_radians());
    let text = elbow_with(&[("coulomb_nm = 0.1", "coulomb_nm = 0.1\nstatic_nm = 0.05")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "static_nm",
            "sim.joints[0].static_nm: must be at least coulomb_nm (got 0.05 < 0.1)"
        )]
    );
}

#[test]
fn sensors_are_converted_to_si() {
    let text = elbow_with(&[(
        "torque_noise_nm = 0.01",
        "torque_noise_nm = 0.01\nangle_offset_deg = -1.5\nangle_noise_deg = 0.1\n\
         angle_delay_ms = 2\nbacklash_deg = 0.5\npressure_offset_kpa = 3\ntorque_delay_ms = 1\n\
         force_noise_n = 0.2",
    )]);
    let sensors = parse_ok(&text, &[]).sim.expect("sim").joints[0].sensors;
    assert_eq!(
        sensors,
        SimSensors {
            angle_offset_rad: (-1.5f64).to_radians(),
            angle_noise_rad: 0.1f64.to_radians(),
            angle_delay_s: 0.002,
            backlash_rad: 0.5f64.to_radians(),
            pressure_offset_pa: 3000.0,
            torque_noise_nm: 0.01,
            torque_delay_s: 0.001,
            force_noise_n: 0.2,
            ..SimSensors::default()
        }
    );
    let text = elbow_with(&[("torque_noise_nm = 0.01", "torque_noise_nm = 11")]);
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "torque_noise_nm",
            "sim.joints[0].sensors.torque_noise_nm: must be in [0, 10] N m (got 11)"
        )]
    );
}

#[test]
fn human_payload_and_band_load_with_their_defaults() {
    let text = format!(
        "{}\n[sim.joints.human]\nmass_kg = 1.6\ncom_mm = 160\nmisalignment_deg = 5\n\
         intent_nm = 2\nintent_hz = 0.5\n\n\
         [sim.joints.payload]\nmass_kg = 2\nposition_mm = [300, 0, 10]\n\n\
         [sim.joints.band]\nstiffness_nm_per_rad = 3\nrest_deg = 20\n",
        text_of(common::ELBOW)
    );
    let plant = parse_ok(&text, &[]).sim.expect("sim").joints.remove(0);
    assert_eq!(
        plant.human,
        Some(SimHuman {
            mass_kg: 1.6,
            com_m: 0.160,
            misalignment_rad: 5f64.to_radians(),
            angle_offset_rad: 0.0,
            cuff_human_m: 0.160,
            cuff_robot_m: 0.160,
            stiffness_nm_per_rad: 0.0,
            damping_nm_s_per_rad: 0.0,
            rest_rad: 0.0,
            intent_amplitude_nm: 2.0,
            intent_frequency_hz: 0.5,
            intent_bias_nm: 0.0,
            intent_start_s: 0.0,
            intent_stiffness_nm_per_rad: 0.0,
            intent_damping_nm_s_per_rad: 0.0,
            intent_motion_amplitude_rad: 0.0,
            intent_motion_centre_rad: 0.0,
            intent_profile: SimIntentProfile::Sine,
        })
    );
    assert_eq!(
        plant.payload,
        Some(SimPayload {
            mass_kg: 2.0,
            position_m: [0.300, 0.0, 0.010],
            from_s: 0.0,
        })
    );
    assert_eq!(
        plant.band,
        Some(SimBand {
            stiffness_nm_per_rad: 3.0,
            rest_rad: 20f64.to_radians(),
            stretched_by_flexion: true,
        })
    );
    // The robot's cuff distance defaults to the human's, and a zero default is refused.
    let text = format!(
        "{}\n[sim.joints.human]\nmass_kg = 1.6\ncom_mm = 0\ncuff_human_mm = 200\n\n\
         [sim.joints.band]\nstiffness_nm_per_rad = 3\nrest_deg = 20\nstretched_by = \"extension\"\n",
        text_of(common::ELBOW)
    );
    let plant = parse_ok(&text, &[]).sim.expect("sim").joints.remove(0);
    let human = plant.human.expect("human");
    assert_eq!((human.cuff_human_m, human.cuff_robot_m), (0.2, 0.2));
    assert!(!plant.band.expect("band").stretched_by_flexion);
    let text = format!(
        "{}\n[sim.joints.human]\nmass_kg = 1.6\ncom_mm = 0\n\n\
         [sim.joints.band]\nstiffness_nm_per_rad = 3\nrest_deg = 20\nstretched_by = \"both\"\n",
        text_of(common::ELBOW)
    );
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "[sim.joints.human]",
                "sim.joints[0].human.cuff_human_mm: missing, and its default com_mm is 0: \
                 must be > 0 mm"
            ),
            at(
                &text,
                "stretched_by",
                "sim.joints[0].band.stretched_by: must be one of: flexion, extension \
                 (got \"both\")"
            ),
        ]
    );
}

/// The virtual elbow with a `[sim.joints.human]` of `keys` (1.6 kg at 160 mm and more).
fn elbow_with_person(keys: &str) -> String {
    format!(
        "{}\n[sim.joints.human]\nmass_kg = 1.6\ncom_mm = 160\n{keys}",
        text_of(common::ELBOW)
    )
}

#[test]
fn a_motion_intent_loads_in_si() {
    let text = elbow_with_person(
        "intent_hz = 0.5\nintent_start_s = 1\nintent_stiffness_nm_per_rad = 40\n\
         intent_damping_nm_s_per_rad = 2\nintent_deg = 30\nintent_centre_deg = 10\n\
         intent_profile = \"reach\"\nintent_move_s = 0.8\n",
    );
    let human = parse_ok(&text, &[]).sim.expect("sim").joints[0]
        .human
        .expect("human");
    assert_eq!(human.intent_stiffness_nm_per_rad, 40.0);
    assert_eq!(human.intent_damping_nm_s_per_rad, 2.0);
    assert_eq!(human.intent_motion_amplitude_rad, 30f64.to_radians());
    assert_eq!(human.intent_motion_centre_rad, 10f64.to_radians());
    assert_eq!(
        human.intent_profile,
        SimIntentProfile::Reach { move_s: 0.8 }
    );
    assert_eq!(
        (human.intent_frequency_hz, human.intent_start_s),
        (0.5, 1.0)
    );
    // A reach's move defaults to 0.6 s; the profile to a sine.
    let text = elbow_with_person("intent_hz = 0.5\nintent_deg = 30\nintent_profile = \"reach\"\n");
    let human = parse_ok(&text, &[]).sim.expect("sim").joints[0].human;
    assert_eq!(
        human.map(|h| h.intent_profile),
        Some(SimIntentProfile::Reach { move_s: 0.6 })
    );
    let text = elbow_with_person("intent_hz = 0.5\nintent_deg = 30\n");
    let human = parse_ok(&text, &[]).sim.expect("sim").joints[0].human;
    assert_eq!(
        human.map(|h| h.intent_profile),
        Some(SimIntentProfile::Sine)
    );
}

#[test]
fn a_motion_intent_needs_a_frequency_and_a_move_that_fits() {
    // No intent_hz: reported where the key would go, the table's header.
    let text = elbow_with_person("intent_deg = 30\n");
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "[sim.joints.human]",
            "sim.joints[0].human.intent_hz: must be > 0 Hz when intent_deg > 0 \
             (got 0, intent_deg = 30)"
        )]
    );
    // 0.5 Hz: half a period is 1 s.
    let text = elbow_with_person(
        "intent_hz = 0.5\nintent_deg = 30\nintent_profile = \"reach\"\nintent_move_s = 1.5\n",
    );
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "intent_move_s",
            "sim.joints[0].human.intent_move_s: must fit in half a period of intent_hz = \
             0.5 Hz, 1 s (got 1.5 s): the target moves out and back once per period"
        )]
    );
    let text = elbow_with_person(
        "intent_hz = 0.5\nintent_stiffness_nm_per_rad = 2000\nintent_damping_nm_s_per_rad = -1\n\
         intent_deg = 200\nintent_profile = \"circle\"\nintent_move_s = 0\n",
    );
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "intent_stiffness_nm_per_rad",
                "sim.joints[0].human.intent_stiffness_nm_per_rad: must be in [0, 1000] \
                 N m/rad (got 2000)"
            ),
            at(
                &text,
                "intent_damping_nm_s_per_rad",
                "sim.joints[0].human.intent_damping_nm_s_per_rad: must be in [0, 100] \
                 N m s/rad (got -1)"
            ),
            at(
                &text,
                "intent_deg",
                "sim.joints[0].human.intent_deg: must be in [0, 180] deg (got 200)"
            ),
            at(
                &text,
                "circle",
                "sim.joints[0].human.intent_profile: must be one of: sine, reach \
                 (got \"circle\")"
            ),
            at(
                &text,
                "intent_move_s",
                "sim.joints[0].human.intent_move_s: must be a finite number > 0 s (got 0)"
            ),
        ]
    );
    // The move time belongs to a reach: under a sine it is an unknown key.
    let text = elbow_with_person("intent_hz = 0.5\nintent_deg = 30\nintent_move_s = 0.5\n");
    assert_eq!(
        issues(&text, &[]),
        [at(
            &text,
            "intent_move_s",
            "sim.joints[0].human.intent_move_s: unknown key (expected one of: mass_kg, com_mm, \
             misalignment_deg, angle_offset_deg, cuff_human_mm, cuff_robot_mm, \
             stiffness_nm_per_rad, damping_nm_s_per_rad, rest_deg, intent_nm, intent_hz, \
             intent_bias_nm, intent_start_s, intent_stiffness_nm_per_rad, \
             intent_damping_nm_s_per_rad, intent_deg, intent_centre_deg, intent_profile)"
        )]
    );
}

const PUSH: &str = "[[sim.disturbances]]
joint = \"elbow\"
at_s = 55
duration_ms = 200
torque_nm = -5
ramp_ms = 20
";

#[test]
fn disturbances_and_end_stops_load() {
    let text = format!(
        "{}\n[sim.end_stops]\nmargin_deg = 5\n\n{PUSH}",
        text_of(common::ELBOW)
    );
    let sim = parse_ok(&text, &[]).sim.expect("sim");
    assert_eq!(
        sim.end_stops,
        SimEndStops {
            margin_rad: 5f64.to_radians(),
            ..SimEndStops::default()
        }
    );
    assert_eq!(
        sim.disturbances,
        [SimDisturbance {
            joint: 0,
            at_s: 55.0,
            duration_s: 0.2,
            torque_nm: -5.0,
            ramp_s: 0.02,
        }]
    );
}

#[test]
fn disturbance_must_name_a_joint_and_fit_its_ramps() {
    let text = format!(
        "{}\n{}",
        text_of(THREE_DOF),
        PUSH.replace("\"elbow\"", "\"knee\"")
            .replace("ramp_ms = 20", "ramp_ms = 101")
    );
    assert_eq!(
        issues(&text, &[]),
        [
            at(
                &text,
                "\"knee\"",
                "sim.disturbances[0].joint: unknown joint \"knee\" \
                 (joints: shoulder_abduction, shoulder_flexion, elbow)"
            ),
            at(
                &text,
                "ramp_ms = 101",
                "sim.disturbances[0].ramp_ms: must be at most half of duration_ms \
                 (got 101 > 200 / 2)"
            ),
        ]
    );
}

#[test]
fn overrides_reach_the_new_keys() {
    let rig = parse_ok(
        &text_of(THREE_DOF),
        &[
            "sim.joints[elbow].sensors.angle_offset_deg=0.5",
            "sim.end_stops.stiffness_nm_per_rad=8000",
            "sim.joints[0].static_nm=0.4",
            "sim.disturbances=[{joint = \"elbow\", at_s = 1, duration_ms = 100, torque_nm = 2}]",
        ],
    );
    let sim = rig.sim.expect("sim");
    assert_eq!(sim.joints[2].sensors.angle_offset_rad, 0.5f64.to_radians());
    assert_eq!(sim.joints[0].sensors, SimSensors::default());
    assert_eq!(
        sim.end_stops,
        SimEndStops {
            stiffness_nm_per_rad: 8000.0,
            ..SimEndStops::default()
        }
    );
    assert_eq!(sim.joints[0].friction.static_nm, 0.4);
    assert_eq!(sim.disturbances[0].joint, 2);
    assert_eq!(sim.disturbances[0].ramp_s, 0.0);
    let SimLink::Mdh(upper_arm) = sim.joints[1].link else {
        panic!("the 3-DOF rig is a chain");
    };
    assert_eq!(upper_arm.mass_kg, 1.8, "untouched by the overrides");
}

#[test]
fn overrides_set_whole_arrays_and_single_elements() {
    let sim = parse_ok(
        &chain_elbow(MDH_LINK),
        &[
            "sim.chain.gravity_direction=[0, -2, 0]",
            "sim.joints[elbow].com_xyz_mm=[100, 5, 0]",
            "sim.joints[0].mdh[3]=0",
        ],
    )
    .sim
    .expect("sim");
    assert_eq!(
        sim.chain.expect("chain").gravity_direction,
        [0.0, -1.0, 0.0]
    );
    let SimLink::Mdh(link) = sim.joints[0].link else {
        panic!("MDH link")
    };
    assert_eq!(link.com_m, [0.100, 0.005, 0.0]);
    assert_eq!(link.theta_offset_rad, 0.0);
    assert_eq!(
        link.alpha_rad,
        90f64.to_radians(),
        "the other elements stay"
    );
    assert_eq!(
        issues(&chain_elbow(MDH_LINK), &["sim.joints[0].mdh=[1, 2]"]),
        ["--set sim.joints[0].mdh=[1, 2]: sim.joints[0].mdh: \
          must be an array of 4 numbers (got 2 elements)"]
    );
}

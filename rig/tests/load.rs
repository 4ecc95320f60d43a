//! The shipped rig files load, with every value converted to SI.

mod common;

use std::path::Path;

use common::{ELBOW, THREE_DOF, edit, elbow_with, parse_ok, pendulum, text_of};
use exo_rig::{
    Actuator, BusConfig, DrivePosition, LawKind, Origin, Rig, SimActuator, SimDrive, SimEndStops,
    SimFriction, SimMuscle, SimSensors, StopBehaviour, TorqueDriveProfile, TorqueSensor,
};

#[test]
fn virtual_elbow_loads_with_si_values() {
    let rig = Rig::load(Path::new(ELBOW), &[]).expect("virtual-elbow.toml is valid");
    assert_eq!(rig.name, "virtual-elbow");
    assert_eq!(rig.source, Path::new(ELBOW));
    assert_eq!(rig.period_ns, 1_000_000);
    assert_eq!(rig.rt.priority, 80);
    assert_eq!(rig.rt.cpu, Some(1));
    assert!(rig.rt.lock_memory);
    assert_eq!(rig.bus, BusConfig::Virtual);
    assert_eq!(rig.control.law, LawKind::Pid);
    assert_eq!(rig.stop, StopBehaviour::Ramp { duration_s: 0.1 });
    assert_eq!(rig.overrun.max_consecutive, 20);

    assert_eq!(rig.joints.len(), 1);
    let elbow = &rig.joints[0];
    assert_eq!(elbow.name, "elbow");
    assert_eq!(elbow.limits.min_rad, (-5.0f64).to_radians());
    assert_eq!(elbow.limits.max_rad, 85.0f64.to_radians());
    assert_eq!(elbow.limits.max_velocity_rad_s, 120.0f64.to_radians());
    assert_eq!(elbow.encoder.counts_per_rev, 10_000);
    assert_eq!(elbow.encoder.offset_rad, 0.0);
    assert!(!elbow.encoder.inverted);
    let Actuator::PamValve(valve) = elbow.actuator else {
        panic!("elbow is driven by a valve, got {:?}", elbow.actuator)
    };
    assert_eq!(valve.pressure_max_pa, 600_000.0);
    assert_eq!(valve.command_max_v, 10.0);
    assert_eq!(valve.dac_full_scale_counts, 32_767);
    assert_eq!(valve.feedback_max_v, 10.0);
    assert_eq!(valve.adc_full_scale_counts, 32_767);
    assert_eq!(
        elbow.torque_sensor,
        Some(TorqueSensor {
            nm_per_count: 0.001,
            offset_counts: 0
        })
    );
    assert_eq!(elbow.pid.kp, 34_377.5);
    assert_eq!(elbow.pid.ki, 687_549.4);
    assert_eq!(elbow.pid.kd, 0.0);
    assert_eq!(elbow.pid.derivative_cutoff_hz, 50.0);

    let sim = rig.sim.expect("the virtual bus has a [sim]");
    assert_eq!(sim.seed, 1);
    assert_eq!(sim.gravity_m_s2, 9.81);
    assert_eq!(sim.valve.tau_s, 0.030);
    assert_eq!(sim.valve.noise_pa, 500.0);
    assert_eq!(sim.pam.radius_m, 0.010);
    assert_eq!(sim.pam.braid_angle_rad, 25.0f64.to_radians());
    assert_eq!(sim.pam.contraction_k, 1.45);
    assert_eq!(sim.joints.len(), 1);
    assert_eq!(sim.end_stops, SimEndStops::default());
    assert_eq!(sim.chain, None);
    assert!(sim.disturbances.is_empty());
    let plant = &sim.joints[0];
    let link = pendulum(plant);
    assert_eq!(link.mass_kg, 1.5);
    assert_eq!(link.com_m, 0.150);
    assert_eq!(link.inertia_kg_m2, 0.01);
    assert_eq!(link.gravity_offset_rad, 0.0);
    assert_eq!(
        plant.friction,
        SimFriction {
            viscous_nm_s_per_rad: 0.3,
            coulomb_nm: 0.1,
            static_nm: 0.1,
            stribeck_velocity_rad_s: 5.0f64.to_radians(),
        }
    );
    assert_eq!(
        plant.actuator,
        SimActuator::Muscle(SimMuscle {
            pulley_radius_m: 0.020,
            pam_length_m: 0.200,
            precontraction: 0.02,
        })
    );
    assert_eq!(plant.spring_nm_per_rad, 5.4);
    assert_eq!(plant.start_rad, 0.0);
    assert_eq!(
        plant.sensors,
        SimSensors {
            torque_noise_nm: 0.01,
            ..SimSensors::default()
        }
    );
    assert_eq!((plant.human, plant.payload, plant.band), (None, None, None));
}

#[test]
fn three_dof_rig_loads_its_joints_in_order() {
    let rig = Rig::load(Path::new(THREE_DOF), &[]).expect("upper-limb-pam-3dof.toml is valid");
    assert_eq!(rig.name, "upper-limb-pam-3dof");
    let names: Vec<&str> = rig.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["shoulder_abduction", "shoulder_flexion", "elbow"]);
    assert_eq!(rig.joint_index("shoulder_flexion"), Some(1));
    assert_eq!(rig.joint_index("elbow"), Some(2));
    assert_eq!(rig.joint_index("knee"), None);
    assert!(rig.joints.iter().all(|j| j.torque_sensor.is_none()));
    let sim = rig.sim.expect("the virtual bus has a [sim]");
    assert_eq!(sim.joints.len(), 3);
    // One coupled chain: the elbow's MDH row puts it 300 mm down the upper arm.
    assert!(sim.chain.is_some());
    let exo_rig::SimLink::Mdh(elbow) = sim.joints[2].link else {
        panic!("a chain has MDH links, got {:?}", sim.joints[2].link);
    };
    assert_eq!((elbow.mass_kg, elbow.a_m), (1.5, 0.3));
    // `[sim.joints.sensors]` is absent from this file: perfect sensors.
    assert_eq!(sim.joints[0].sensors, SimSensors::default());
}

#[test]
fn able_elbow_reads_its_cuff_force_at_the_simulated_cuff() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/rigs/able-elbow.toml"
    );
    let rig = Rig::load(Path::new(path), &[]).expect("able-elbow.toml is valid");
    let cuff = rig.joints[0].cuff_sensor.expect("a cuff sensor");
    // +/-200 N over 16 bits; the lever is where the simulated person's cuff sits.
    assert_eq!(cuff.n_per_count, 0.0061);
    assert_eq!(cuff.offset_counts, 0);
    assert_eq!(cuff.lever_m, 0.165);
    let human = rig.sim.expect("sim").joints[0].human.expect("the person");
    assert_eq!(cuff.lever_m, human.cuff_robot_m);
    assert!((cuff.n_per_count * f64::from(i16::MAX) - 199.9).abs() < 0.1);
}

#[test]
fn gait_rig_weighs_both_pairs_on_the_simulated_load_cells() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/rigs/gait-2dof-pam.toml"
    );
    let rig = Rig::load(Path::new(path), &[]).expect("gait-2dof-pam.toml is valid");
    let sim = rig.sim.as_ref().expect("sim");
    for (joint, plant) in rig.joints.iter().zip(&sim.joints) {
        let cells = joint.load_cells.expect("load cells on both muscles");
        assert!(
            matches!(joint.actuator, Actuator::PamPair(_)),
            "{}",
            joint.name
        );
        // A 3 kN cell through a 12-bit ADC: 3000 N / 4096 counts = 0.73 N per count, the
        // resolution the simulator's cells have.
        assert_eq!(cells.n_per_count, 0.73);
        assert_eq!(cells.offset_counts, 0);
        assert_eq!(cells.n_per_count, plant.sensors.force_resolution_n);
        assert!((cells.n_per_count * 4096.0 - 2990.1).abs() < 0.1);
    }
}

#[test]
fn unreadable_file_is_one_issue() {
    let err = Rig::load(Path::new("/nonexistent/rig.toml"), &[]).expect_err("no such file");
    assert_eq!(err.issues.len(), 1);
    assert_eq!(
        err.issues[0].origin,
        Origin::File {
            path: "/nonexistent/rig.toml".into(),
            line: 1
        }
    );
    assert_eq!(
        err.to_string(),
        "/nonexistent/rig.toml:1: cannot read file: No such file or directory (os error 2)"
    );
}

#[test]
fn optional_keys_take_their_defaults() {
    let text = elbow_with(&[
        ("cpu = 1", ""),
        ("lock_memory = true", ""),
        ("offset_deg = 0.0", ""),
        ("inverted = false", ""),
        ("offset_counts = 0", ""),
        ("derivative_cutoff_hz = 50.0", ""),
        ("bias = 0.0", ""),
        ("seed = 1", ""),
        ("gravity_m_s2 = 9.81", ""),
        ("noise_kpa = 0.5", ""),
        ("contraction_k = 1.45", ""),
        ("gravity_offset_deg = 0.0", ""),
        ("[sim.joints.sensors]\ntorque_noise_nm = 0.01", ""),
    ]);
    let rig = parse_ok(&text, &[]);
    assert_eq!(rig.rt.cpu, None);
    assert!(rig.rt.lock_memory);
    let elbow = &rig.joints[0];
    assert_eq!(elbow.encoder.offset_rad, 0.0);
    assert!(!elbow.encoder.inverted);
    assert_eq!(elbow.torque_sensor.map(|s| s.offset_counts), Some(0));
    assert_eq!(elbow.pid.derivative_cutoff_hz, 50.0);
    assert_eq!(elbow.pid.bias, 0.0);
    let sim = rig.sim.expect("sim");
    assert_eq!(sim.seed, 0);
    assert_eq!(sim.gravity_m_s2, 9.81);
    assert_eq!(sim.valve.noise_pa, 0.0);
    assert_eq!(sim.pam.contraction_k, 1.25);
    assert_eq!(pendulum(&sim.joints[0]).gravity_offset_rad, 0.0);
    assert_eq!(sim.joints[0].sensors, SimSensors::default());
}

#[test]
fn integers_are_accepted_where_numbers_are_expected() {
    let rig = parse_ok(
        &elbow_with(&[
            ("min_deg = -5.0", "min_deg = -5"),
            ("tau_ms = 30.0", "tau_ms = 30"),
        ]),
        &[],
    );
    assert_eq!(rig.joints[0].limits.min_rad, (-5.0f64).to_radians());
    assert_eq!(rig.sim.expect("sim").valve.tau_s, 0.030);
}

/// The shipped elbow with its valve replaced by a 40 N m torque drive with `extra_keys`
/// (whole lines) in `[joints.actuator]`, and the other `edits`.
fn drive_elbow(extra_keys: &str, edits: &[(&str, &str)]) -> String {
    let actuator =
        format!("kind = \"torque_drive\"\ntorque_max_nm = 40\ncounts_per_nm = 25.5\n{extra_keys}");
    let mut all = vec![
        (
            "kind = \"pam_valve\"\npressure_max_mpa = 0.6              # VPPM-6L range\n\
             command_max_v = 10.0\n",
            actuator.as_str(),
        ),
        ("dac_full_scale_counts = 32767", ""),
        ("feedback_max_v = 10.0", ""),
        ("adc_full_scale_counts = 32767", ""),
        // A drive has no muscle: its plant has no muscle keys, and `[sim.joints.drive]` is
        // optional.
        ("pulley_radius_mm = 20.0", ""),
        ("pam_length_mm = 200.0", ""),
        ("pam_precontraction = 0.02", ""),
    ];
    all.extend_from_slice(edits);
    elbow_with(&all)
}

#[test]
fn torque_drive_actuator_and_socketcan_bus_load() {
    let text = drive_elbow(
        "",
        &[(
            "kind = \"virtual\"",
            "kind = \"socketcan\"\ninterface = \"can0\"",
        )],
    );
    let rig = parse_ok(&text, &[]);
    assert_eq!(
        rig.sim.as_ref().expect("sim").joints[0].actuator,
        SimActuator::Drive(SimDrive::default())
    );
    assert_eq!(
        rig.bus,
        BusConfig::SocketCan {
            interface: "can0".into()
        }
    );
    assert_eq!(
        rig.joints[0].actuator,
        Actuator::TorqueDrive(TorqueDriveProfile {
            torque_max_nm: 40.0,
            counts_per_nm: 25.5,
            position: None
        })
    );
    assert_eq!(rig.joints[0].actuator.effort_range(), (-40.0, 40.0));
}

#[test]
fn a_drives_own_position_is_read_when_its_counts_are_given() {
    let drive = |extra: &str| drive_elbow(extra, &[]);
    let position_of = |rig: &exo_rig::Rig| match rig.joints[0].actuator {
        Actuator::TorqueDrive(drive) => drive.position,
        other => panic!("{other:?}"),
    };
    // Default: 2 deg apart allowed.
    let rig = parse_ok(&drive("position_counts_per_rev = 13107200\n"), &[]);
    assert_eq!(
        position_of(&rig),
        Some(DrivePosition {
            counts_per_rev: 13_107_200,
            max_disagreement_rad: 2.0f64.to_radians()
        })
    );
    let text = drive("position_counts_per_rev = 4096\nmax_position_disagreement_deg = 5\n");
    let rig = parse_ok(&text, &[]);
    assert_eq!(
        position_of(&rig).map(|p| (p.counts_per_rev, p.max_disagreement_rad)),
        Some((4096, 5.0f64.to_radians()))
    );
    assert_eq!(position_of(&parse_ok(&drive(""), &[])), None);
    // A limit without the counts has nothing to compare; a limit out of range is refused.
    let reasons = |extra: &str| -> Vec<String> {
        common::issues(&drive(extra), &[])
            .into_iter()
            .map(|issue| issue.split_once(": ").expect("path: reason").1.to_string())
            .collect()
    };
    assert_eq!(
        reasons("max_position_disagreement_deg = 5\n"),
        [
            "joints[0].actuator.max_position_disagreement_deg: needs position_counts_per_rev: \
          without the drive's position there is nothing to compare the encoder with"
        ]
    );
    assert_eq!(
        reasons("position_counts_per_rev = 2\nmax_position_disagreement_deg = 0\n"),
        [
            "joints[0].actuator.position_counts_per_rev: must be in [4, 1073741824] counts \
             (got 2)",
            "joints[0].actuator.max_position_disagreement_deg: must be in (0, 90] deg (got 0)"
        ]
    );
}

#[test]
fn socketcan_bus_needs_no_sim() {
    let text = text_of(ELBOW);
    let without_sim = &text[..text.find("[sim]").expect("[sim] in the file")];
    let text = edit(
        without_sim,
        &[(
            "kind = \"virtual\"",
            "kind = \"socketcan\"\ninterface = \"can0\"",
        )],
    );
    let rig = parse_ok(&text, &[]);
    assert_eq!(
        rig.bus,
        BusConfig::SocketCan {
            interface: "can0".into()
        }
    );
    assert_eq!(rig.sim, None);
}

#[test]
fn vent_and_hold_need_no_ramp_time() {
    for (word, behaviour) in [("vent", StopBehaviour::Vent), ("hold", StopBehaviour::Hold)] {
        let text = elbow_with(&[
            ("behaviour = \"ramp\"", &format!("behaviour = \"{word}\"")),
            ("ramp_ms = 100", ""),
        ]);
        assert_eq!(parse_ok(&text, &[]).stop, behaviour);
    }
}

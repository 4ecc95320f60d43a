//! The shipped rig files against the hand-built test rig and the plant's own checks: the
//! hand conversion in `common::virtual_elbow` must say what the parser says, and every rig
//! file with a `[sim]` section must give a plant.

mod common;

use std::path::PathBuf;

use exo_rig::{Rig, SimActuator, SimJoint, SimLink};
use exo_sim::Plant;

fn rig_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs")
        .join(name)
}

fn load(name: &str) -> Rig {
    Rig::load(&rig_file(name), &[]).unwrap_or_else(|err| panic!("{name}:\n{err}"))
}

/// Equal up to the rounding of a unit conversion (x * pi / 180 against x.to_radians()).
fn same(what: &str, parsed: f64, by_hand: f64) {
    let tol = 1e-12 * by_hand.abs().max(1e-9);
    assert!(
        (parsed - by_hand).abs() <= tol,
        "{what}: parser {parsed}, by hand {by_hand}"
    );
}

/// Every number of a simulated joint, named, in a fixed order (its `Debug` form split at
/// the numbers would do the same, less readably).
fn numbers(j: &SimJoint) -> Vec<(&'static str, f64)> {
    let mut out = vec![
        ("viscous_nm_s_per_rad", j.friction.viscous_nm_s_per_rad),
        ("coulomb_nm", j.friction.coulomb_nm),
        ("static_nm", j.friction.static_nm),
        (
            "stribeck_velocity_rad_s",
            j.friction.stribeck_velocity_rad_s,
        ),
        ("spring_nm_per_rad", j.spring_nm_per_rad),
        ("spring_preload_nm", j.spring_preload_nm),
        ("start_rad", j.start_rad),
        ("torque_noise_nm", j.sensors.torque_noise_nm),
    ];
    if let SimLink::Pendulum(p) = &j.link {
        out.extend([
            ("mass_kg", p.mass_kg),
            ("com_m", p.com_m),
            ("inertia_kg_m2", p.inertia_kg_m2),
            ("gravity_offset_rad", p.gravity_offset_rad),
        ]);
    }
    if let SimActuator::Muscle(m) = &j.actuator {
        out.extend([
            ("pulley_radius_m", m.pulley_radius_m),
            ("pam_length_m", m.pam_length_m),
            ("pam_precontraction", m.precontraction),
        ]);
    }
    out
}

fn same_joint(i: usize, p: &SimJoint, h: &SimJoint) {
    assert_eq!(
        std::mem::discriminant(&p.link),
        std::mem::discriminant(&h.link)
    );
    assert_eq!(
        std::mem::discriminant(&p.actuator),
        std::mem::discriminant(&h.actuator)
    );
    assert_eq!(
        (p.human, p.payload, p.band),
        (h.human, h.payload, h.band),
        "sim.joints[{i}]"
    );
    for ((field, parsed), (_, by_hand)) in numbers(p).into_iter().zip(numbers(h)) {
        same(&format!("sim.joints[{i}].{field}"), parsed, by_hand);
    }
}

#[test]
fn hand_built_virtual_elbow_matches_the_file() {
    let parsed = load("virtual-elbow.toml");
    let by_hand = common::virtual_elbow();
    let (ps, hs) = (parsed.sim.as_ref().unwrap(), by_hand.sim.as_ref().unwrap());
    assert_eq!(ps.seed, hs.seed);
    same("sim.gravity_m_s2", ps.gravity_m_s2, hs.gravity_m_s2);
    same("sim.valve.tau_s", ps.valve.tau_s, hs.valve.tau_s);
    same("sim.valve.noise_pa", ps.valve.noise_pa, hs.valve.noise_pa);
    same("sim.pam.radius_m", ps.pam.radius_m, hs.pam.radius_m);
    same(
        "sim.pam.braid_angle_rad",
        ps.pam.braid_angle_rad,
        hs.pam.braid_angle_rad,
    );
    same(
        "sim.pam.contraction_k",
        ps.pam.contraction_k,
        hs.pam.contraction_k,
    );
    assert_eq!(ps.joints.len(), hs.joints.len());
    for (i, (p, h)) in ps.joints.iter().zip(&hs.joints).enumerate() {
        same_joint(i, p, h);
    }

    assert_eq!(parsed.joints.len(), by_hand.joints.len());
    let (pj, hj) = (&parsed.joints[0], &by_hand.joints[0]);
    assert_eq!(pj.name, hj.name);
    same("limits.min_rad", pj.limits.min_rad, hj.limits.min_rad);
    same("limits.max_rad", pj.limits.max_rad, hj.limits.max_rad);
    same(
        "limits.max_velocity_rad_s",
        pj.limits.max_velocity_rad_s,
        hj.limits.max_velocity_rad_s,
    );
    assert_eq!(pj.actuator, hj.actuator);
    assert_eq!(parsed.period_ns, by_hand.period_ns);
}

#[test]
fn every_rig_file_with_a_sim_section_builds_a_plant() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/rigs");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("config/rigs")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 2, "rig files: {names:?}");
    for name in &names {
        let rig = load(name);
        let Some(sim) = &rig.sim else { continue };
        let margin = sim.end_stops.margin_rad;
        let mut plant = Plant::new(&rig).unwrap_or_else(|err| panic!("{name}: {err}"));
        assert_eq!(plant.joint_count(), rig.joints.len());
        // A third of each actuator's range: pressure, pressure difference or torque.
        let mut effort = [0.0; exo_rig::MAX_JOINTS];
        for (e, joint) in effort.iter_mut().zip(&rig.joints) {
            *e = joint.actuator.effort_range().1 / 3.0;
        }
        for _ in 0..1000 {
            plant.step(0.001, &effort);
        }
        let mut out = [exo_sim::JointReading::default(); exo_rig::MAX_JOINTS];
        plant.read(&mut out);
        for (joint, reading) in rig.joints.iter().zip(&out) {
            assert!(
                reading.q_rad > joint.limits.min_rad - margin - 0.05
                    && reading.q_rad < joint.limits.max_rad + margin + 0.05,
                "{name}: {} at {} rad",
                joint.name,
                reading.q_rad
            );
        }
    }
}

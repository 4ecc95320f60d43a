//! `Plant::step` and `Plant::read` run in the 1 kHz real-time thread: they must not allocate.
//! Counted with a global allocator that counts only on the thread that armed it.

mod common;

use exo_sim::{JointReading, Plant};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn step_and_read_do_not_allocate() {
    let rig = common::virtual_elbow();
    let mut plant = Plant::new(&rig).unwrap();
    let mut out = [JointReading::default(); exo_rig::MAX_JOINTS];
    let mut effort = [0.0; exo_rig::MAX_JOINTS];

    assert!(counter_works(), "the counting allocator is installed");
    let allocations = allocations_during(|| {
        for k in 0..2000 {
            effort[0] = if k < 1000 { 0.6e6 } else { 0.1e6 };
            plant.step(0.001, &effort);
            plant.read(&mut out);
            if k == 500 {
                plant.set_external_torque(0, 30.0); // into the end stop
            }
            if k == 1500 {
                plant.set_joint_state(0, -0.5, 3.0); // into the other stop
            }
        }
        plant.step(0.0105, &effort); // an uneven step, 106 substeps
        plant.read(&mut out[..1]);
    });
    assert_eq!(allocations, 0, "allocations in step/read");
    assert!(out[0].q_rad.is_finite());
}

#[test]
fn step_does_not_allocate_with_every_valve_and_muscle_effect_on() {
    let mut rig = common::virtual_elbow();
    let sim = common::sim_mut(&mut rig);
    sim.valve.delay_s = 0.005;
    sim.valve.rate_limit_pa_s = 2.0e6;
    sim.pam_hysteresis.enabled = true;
    let mut plant = Plant::new(&rig).unwrap();
    let mut out = [JointReading::default(); exo_rig::MAX_JOINTS];
    let mut effort = [0.0; exo_rig::MAX_JOINTS];

    assert!(counter_works(), "the counting allocator is installed");
    let allocations = allocations_during(|| {
        for k in 0..3000 {
            // A 0-0.3 MPa sine at 1 Hz: delay ring, rate limit and friction all at work.
            let t = k as f64 * 0.001;
            effort[0] = 0.15e6 * (1.0 - (core::f64::consts::TAU * t).cos());
            plant.step(0.001, &effort);
            plant.read(&mut out);
            if k == 2000 {
                plant.set_joint_state(0, 0.3, 0.0); // resets the friction state
            }
        }
        plant.step(0.0105, &effort);
        plant.read(&mut out[..1]);
    });
    assert_eq!(
        allocations, 0,
        "allocations in step/read with all effects on"
    );
    assert!(out[0].q_rad.is_finite() && out[0].pressure_pa > 0.0);
}

#[test]
fn a_chain_with_every_effect_does_not_allocate() {
    let arm = exo_model::rigs::arm_5dof();
    let mut rig = common::chain_rig(&arm, 60.0);
    let sim = common::sim_mut(&mut rig);
    sim.disturbances = vec![exo_rig::SimDisturbance {
        joint: 2,
        at_s: 0.5,
        duration_s: 0.3,
        torque_nm: 2.0,
        ramp_s: 0.05,
    }];
    for sj in &mut sim.joints {
        sj.friction.coulomb_nm = 0.2;
        sj.friction.static_nm = 0.3;
        sj.friction.stribeck_velocity_rad_s = 0.1;
        sj.sensors.angle_delay_s = 0.003;
        sj.sensors.torque_delay_s = 0.002;
        sj.sensors.torque_bandwidth_hz = 200.0;
        sj.sensors.backlash_rad = 0.002;
        sj.sensors.angle_noise_rad = 1e-4;
        sj.actuator = exo_rig::SimActuator::Drive(exo_rig::SimDrive {
            ripple_fraction: 0.02,
            cogging_nm: 0.01,
            ripple_per_rev: 50.0,
            load_friction_fraction: 0.05,
            bandwidth_hz: 300.0,
            gear_stiffness_nm_per_rad: 0.0,
        });
    }
    sim.joints[3].payload = Some(exo_rig::SimPayload {
        mass_kg: 1.0,
        position_m: [0.0, -0.2, 0.0],
        from_s: 0.8,
    });
    sim.joints[3].band = Some(exo_rig::SimBand {
        stiffness_nm_per_rad: 2.0,
        rest_rad: 0.0,
        stretched_by_flexion: true,
    });
    let mut plant = Plant::new(&rig).unwrap();
    let mut out = [JointReading::default(); exo_rig::MAX_JOINTS];
    let mut effort = [0.0; exo_rig::MAX_JOINTS];
    assert!(counter_works(), "the counting allocator is installed");
    let allocations = allocations_during(|| {
        for k in 0..1500 {
            effort[0] = (k as f64 * 0.01).sin();
            plant.step(0.001, &effort);
            plant.read(&mut out);
            if k == 700 {
                plant.set_joint_state(1, 0.5, -2.0);
                plant.set_external_torque(4, 0.3);
            }
        }
    });
    assert_eq!(allocations, 0, "allocations in a chain's step/read");
    assert!(out[..5].iter().all(|r| r.q_rad.is_finite()));
}

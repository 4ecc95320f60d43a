//! The coupled chain in the plant (`[sim.chain]`) against `exo_model`'s Newton-Euler and
//! energy, computed independently of the plant's integrator: held still by the inverse
//! dynamics' gravity torques, conserving energy in free swing, dissipating with friction,
//! stopped by its end stops, and carrying a payload.

mod common;

use exo_model::chain::{JointVector, RigidChain};
use exo_model::rigs;
use exo_rig::{Rig, SimPayload};
use exo_sim::{JointReading, Plant};

const DT_S: f64 = 0.001;

/// Every joint's angle and velocity now.
fn state(plant: &Plant) -> Vec<JointReading> {
    let mut out = vec![JointReading::default(); plant.joint_count()];
    plant.read(&mut out);
    out
}

/// Starts `plant` at `q0` with velocities `dq0`.
fn start(plant: &mut Plant, q0: &[f64], dq0: &[f64]) {
    for (i, (&q, &dq)) in q0.iter().zip(dq0).enumerate() {
        plant.set_joint_state(i, q, dq);
    }
}

/// Free swing for `seconds`: largest `|E - E0|` relative to `|E0|` and to the largest
/// kinetic energy reached (independent of where the potential is zero).
fn free_swing_drift<const N: usize>(
    chain: &RigidChain<N>,
    rig: &Rig,
    q0: [f64; N],
    dq0: [f64; N],
    seconds: f64,
) -> (f64, f64) {
    let mut plant = Plant::new(rig).unwrap();
    start(&mut plant, &q0, &dq0);
    let e0 = plant.energy_j();
    let by_model = chain.total_energy(&JointVector::<N>::from(q0), &JointVector::<N>::from(dq0));
    assert!(
        (e0 - by_model).abs() < 1e-12 * by_model.abs().max(1.0),
        "plant {e0} J, model {by_model} J"
    );
    let (mut worst, mut ke_max) = (0.0f64, 0.0f64);
    for _ in 0..(seconds / DT_S).round() as usize {
        plant.step(DT_S, &[0.0; N]);
        worst = worst.max((plant.energy_j() - e0).abs());
        let s = state(&plant);
        let q = JointVector::<N>::from_fn(|i, _| s[i].q_rad);
        let dq = JointVector::<N>::from_fn(|i, _| s[i].dq_rad_s);
        ke_max = ke_max.max(chain.kinetic_energy(&q, &dq));
    }
    (worst / e0.abs(), worst / ke_max)
}

#[test]
fn free_swing_keeps_its_energy_for_10_s() {
    // Stops far out of reach: joints spinning past +/-180 deg meet no stop.
    let arm = rigs::arm_5dof();
    let arm_rig = common::chain_rig(&arm, 1e4);
    let substep = Plant::new(&arm_rig).unwrap().substep_s();
    let (arm_e0, arm_ke) = free_swing_drift(
        &arm,
        &arm_rig,
        [0.4, -0.6, 0.8, 1.0, -0.5],
        [1.5, -1.0, 2.0, -2.5, 3.0],
        10.0,
    );
    println!(
        "5-DOF arm, 10 s free swing, substep {:.3} ms: drift {arm_e0:.3e} of |E0|, {arm_ke:.3e} of max KE",
        substep * 1e3
    );
    let leg = rigs::bk_gait_leg();
    let leg_rig = common::chain_rig(&leg, 1e4);
    let (leg_e0, leg_ke) = free_swing_drift(&leg, &leg_rig, [0.3, 1.0], [2.0, -3.0], 10.0);
    println!("2-link leg, 10 s free swing: drift {leg_e0:.3e} of |E0|, {leg_ke:.3e} of max KE");
    for drift in [arm_e0, arm_ke, leg_e0, leg_ke] {
        assert!(drift < 1e-6, "relative energy drift {drift:e}");
    }
}

#[test]
fn gravity_torques_of_the_inverse_dynamics_hold_the_chain_still() {
    let arm = rigs::arm_5dof();
    let rig = common::chain_rig(&arm, 170.0);
    let q0 = [0.3, -0.4, 0.9, 0.7, -0.2];
    let hold = arm.gravity(&JointVector::<5>::from(q0));
    let mut plant = Plant::new(&rig).unwrap();
    start(&mut plant, &q0, &[0.0; 5]);
    for _ in 0..1000 {
        plant.step(DT_S, hold.as_slice());
    }
    let moved = state(&plant)
        .iter()
        .zip(q0)
        .map(|(r, q)| (r.q_rad - q).abs())
        .fold(0.0, f64::max);
    println!("5-DOF arm held by G(q) = {hold:?} N m: moved {moved:.3e} rad in 1 s");
    assert!(moved < 1e-9, "moved {moved} rad");
    // Without the hold it falls: the test above is not trivially still.
    let mut falling = Plant::new(&rig).unwrap();
    start(&mut falling, &q0, &[0.0; 5]);
    for _ in 0..100 {
        falling.step(DT_S, &[0.0; 5]);
    }
    let fell = state(&falling)
        .iter()
        .zip(q0)
        .map(|(r, q)| (r.q_rad - q).abs())
        .fold(0.0, f64::max);
    assert!(fell > 1e-3, "fell {fell} rad");
}

#[test]
fn the_first_step_accelerates_as_the_forward_dynamics_says() {
    let arm = rigs::arm_5dof();
    let rig = common::chain_rig(&arm, 170.0);
    let q0 = JointVector::<5>::from([0.2, 0.5, -0.3, 1.1, 0.4]);
    let tau = [1.0, -2.0, 0.5, 0.8, -0.1];
    let ddq = arm
        .forward_dynamics(
            &q0,
            &JointVector::<5>::zeros(),
            &JointVector::<5>::from(tau),
        )
        .unwrap();
    let mut plant = Plant::new(&rig).unwrap();
    start(&mut plant, q0.as_slice(), &[0.0; 5]);
    let h = 1e-5;
    plant.step(h, &tau);
    for (i, r) in state(&plant).iter().enumerate() {
        let expected = ddq[i] * h;
        assert!(
            (r.dq_rad_s - expected).abs() < 1e-4 * expected.abs().max(1e-3),
            "joint {i}: dq {} after {h} s, ddq h = {expected}",
            r.dq_rad_s
        );
    }
}

#[test]
fn friction_only_removes_energy_and_stops_hold() {
    let arm = rigs::arm_5dof();
    let mut rig = common::chain_rig(&arm, 60.0);
    for sj in &mut common::sim_mut(&mut rig).joints {
        sj.friction.viscous_nm_s_per_rad = 0.05;
        sj.friction.coulomb_nm = 0.2;
        sj.friction.static_nm = 0.3;
        sj.friction.stribeck_velocity_rad_s = 0.1;
    }
    let mut plant = Plant::new(&rig).unwrap();
    start(
        &mut plant,
        &[0.4, -0.6, 0.8, 1.0, -0.5],
        &[1.5, -1.0, 2.0, -2.5, 3.0],
    );
    let (mut prev, mut rise) = (plant.energy_j(), 0.0f64);
    let e0 = prev;
    let stop = (60.0f64 + 10.0).to_radians();
    let mut deepest = 0.0f64;
    for _ in 0..5000 {
        plant.step(DT_S, &[0.0; 5]);
        let e = plant.energy_j();
        // The stops store energy while in contact (not in energy_j): count only free motion.
        let s = state(&plant);
        let free = s.iter().all(|r| r.q_rad.abs() < stop);
        if free {
            rise = rise.max(e - prev);
            prev = e;
        }
        deepest = deepest.max(
            s.iter()
                .map(|r| r.q_rad.abs() - stop)
                .fold(f64::MIN, f64::max),
        );
    }
    let kinetic = |plant: &Plant| {
        let s = state(plant);
        let q = JointVector::<5>::from_fn(|i, _| s[i].q_rad);
        let dq = JointVector::<5>::from_fn(|i, _| s[i].dq_rad_s);
        arm.kinetic_energy(&q, &dq)
    };
    let ke0 = arm.kinetic_energy(
        &JointVector::<5>::from([0.4, -0.6, 0.8, 1.0, -0.5]),
        &JointVector::<5>::from([1.5, -1.0, 2.0, -2.5, 3.0]),
    );
    let ke = kinetic(&plant);

    println!(
        "5-DOF arm with friction: energy {e0:.3} J -> {prev:.3} J, largest rise {rise:.2e} J, \
         deepest stop contact {:.3} deg, kinetic energy {ke0:.3} J -> {ke:.2e} J after 5 s",
        deepest.to_degrees()
    );
    assert!(rise < 1e-6 * e0.abs().max(1.0), "energy rose {rise} J");
    assert!(
        deepest.to_degrees() < 5.0,
        "{} deg into a stop",
        deepest.to_degrees()
    );
    // Some joints still glide towards a stop under gravity, slowed by friction.
    assert!(ke < 1e-2 * ke0, "kinetic energy {ke} J of {ke0} J left");
}

#[test]
fn a_payload_needs_its_weight_held_from_when_it_is_put_on() {
    let leg = rigs::bk_gait_leg();
    let mut rig = common::chain_rig(&leg, 120.0);
    // 5 kg at the thigh's centre of mass (the dumbbell of 002_c170167d71e28068.txt sec. 3.3),
    // put on after 0.5 s.
    common::sim_mut(&mut rig).joints[0].payload = Some(SimPayload {
        mass_kg: 5.0,
        position_m: [0.2, 0.0, 0.0],
        from_s: 0.5,
    });
    let q0 = [-0.5, 0.6];
    let hold = leg.gravity(&JointVector::<2>::from(q0));
    let mut plant = Plant::new(&rig).unwrap();
    start(&mut plant, &q0, &[0.0; 2]);
    for _ in 0..500 {
        plant.step(DT_S, hold.as_slice());
    }
    let before = state(&plant)[0].q_rad;
    assert!(
        (before - q0[0]).abs() < 1e-9,
        "held before the payload: {before}"
    );
    // With the payload, the hip needs m g x cos(q1) more: 5 * 9.81 * 0.2 * cos(-0.5).
    let extra = 5.0 * leg.gravity_m_s2.norm() * 0.2 * q0[0].cos();
    let mut plant_loaded = plant.clone();
    let mut held = [hold[0] + extra, hold[1]];
    for _ in 0..500 {
        plant_loaded.step(DT_S, &held);
    }
    let after = state(&plant_loaded)[0].q_rad;
    println!(
        "payload on: hip held at {after:.6} rad with {:.3} N m more",
        extra
    );
    assert!(
        (after - q0[0]).abs() < 1e-6,
        "held with the payload: {after}"
    );
    held[0] = hold[0];
    for _ in 0..200 {
        plant.step(DT_S, &held);
    }
    assert!(
        state(&plant)[0].q_rad < q0[0] - 0.01,
        "the unheld payload pulls the hip down"
    );
}

#[test]
fn chain_runs_are_bit_identical() {
    let arm = rigs::arm_5dof();
    let mut rig = common::chain_rig(&arm, 60.0);
    for sj in &mut common::sim_mut(&mut rig).joints {
        sj.friction.coulomb_nm = 0.2;
        sj.sensors.torque_noise_nm = 0.02;
        sj.sensors.angle_noise_rad = 1e-4;
    }
    let run = |rig: &Rig| {
        let mut plant = Plant::new(rig).unwrap();
        let mut trace = Vec::new();
        for k in 0..2000 {
            let t = k as f64 * DT_S;
            plant.step(DT_S, &[3.0 * t.sin(), -2.0, 1.0, 0.5 * t.cos(), 0.1]);
            trace.extend(
                state(&plant)
                    .iter()
                    .map(|r| (r.q_rad.to_bits(), r.torque_nm.to_bits())),
            );
        }
        trace
    };
    assert_eq!(run(&rig), run(&rig));
    let mut other = rig.clone();
    common::sim_mut(&mut other).seed = 99;
    let (a, b) = (run(&rig), run(&other));
    assert_ne!(a, b, "another seed gives other noise");
    // Only the noise differs: the angle noise is 1e-4 rad, so the runs stay that close.
    let gap = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (f64::from_bits(x.0) - f64::from_bits(y.0)).abs())
        .fold(0.0, f64::max);
    assert!(gap < 1e-3, "seeds differ by {gap} rad");
}

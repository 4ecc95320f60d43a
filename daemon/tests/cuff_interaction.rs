//! The cuff force sensor end to end: the simulated person's cuff force goes through the
//! virtual bus as 16-bit ADC counts, is decoded by the devices, multiplied by the sensor's
//! lever in exod's cycle and published as `JointSample::interaction_nm`, the torque the
//! person puts on the robot joint (003_52d394c4a6614df2.txt eq. 3).
//!
//! The rig is `able-elbow` (torque drive, the person's forearm, the cuff sensor of +/-200 N
//! over 16 bits at 165 mm), disabled: the drive gives no torque and the forearm moves only
//! by what the person and gravity do.

mod common;

use std::path::Path;

use exo_drivers::{Devices, OutputImage};
use exo_rig::Rig;
use exo_sim::{JointReading, Plant};

/// One count of the cuff sensor, N.
const N_PER_COUNT: f64 = 0.0061;

fn able_elbow(overrides: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/able-elbow.toml");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Rig::load(&path, &overrides).expect("able-elbow.toml is valid")
}

#[test]
fn the_published_interaction_is_the_plants_lever_times_cuff_force() {
    let rig = able_elbow(&[]);
    let lever_m = rig.joints[0].cuff_sensor.expect("a cuff sensor").lever_m;
    let samples = common::pid_samples(&rig, 2000, false);
    // The same plant stepped beside the cycle with the efforts the bus applied: the plant is
    // deterministic, so it shows what the virtual bus read, noise included.
    let devices = Devices::new(&rig);
    let mut plant = Plant::new(&rig).unwrap();
    let period_s = rig.period_ns as f64 * 1e-9;
    let mut reading = [JointReading::default()];
    let mut worst: f64 = 0.0;
    for sample in &samples {
        plant.read(&mut reading);
        let truth = lever_m * reading[0].cuff_force_n;
        let published = sample.joints()[0].interaction_nm;
        worst = worst.max((published - truth).abs());
        // Within one ADC count through the lever: 0.0061 N * 0.165 m = 1.0 mN m.
        assert!(
            (published - truth).abs() <= N_PER_COUNT * lever_m,
            "sample {}: published {published} N m, plant l F = {truth} N m",
            sample.sequence
        );
        let mut output = OutputImage::default();
        // A torque drive: no nominal pressure to send.
        devices.encode(&[sample.joints()[0].effort_command], &[0.0], &mut output);
        plant.step(period_s, &[devices.effort_of(0, output.command_counts[0])]);
    }
    let first = samples[0].joints()[0];
    let last = samples.last().unwrap().joints()[0];
    println!(
        "forearm falling from {:.1} deg to {:.1} deg: interaction {:.4} -> {:.4} N m, \
         worst difference to l F {worst:.2e} N m",
        first.q_rad.to_degrees(),
        last.q_rad.to_degrees(),
        first.interaction_nm,
        last.interaction_nm
    );
    // At the horizontal start the relaxed forearm weighs on the cuff, downwards (-q):
    // l F = -l m g x_g sin(q + 90 deg + phi) / (l_i cos phi) = -3.12 N m (003 eq. 1-3).
    let phi = 12.03f64.to_radians();
    let by_hand =
        -0.165 * 1.805 * 9.81 * 0.1721 * (90f64.to_radians() + phi).sin() / (0.161 * phi.cos());
    assert!((by_hand - -3.1234).abs() < 1e-3, "{by_hand}");
    // 0.1 N of sensor noise at 165 mm: a few hundredths of a N m.
    assert!((first.interaction_nm - by_hand).abs() < 0.1, "{first:?}");
    assert!(
        last.q_rad < -1.0,
        "released, the forearm falls onto its lower stop"
    );
}

#[test]
fn a_push_shows_with_its_sign_and_size() {
    // A weightless, aligned forearm that pushes with a constant 3 N m about the elbow, the
    // cuff 200 mm out on the forearm and 250 mm on the link: F = 3 / 0.2 = 15 N and
    // l F = 3.75 N m on the robot joint, whatever the joint does.
    let push = |intent_nm: f64| {
        let bias = format!("sim.joints[elbow].human.intent_bias_nm={intent_nm}");
        let rig = able_elbow(&[
            "sim.joints[elbow].human.mass_kg=0",
            "sim.joints[elbow].human.misalignment_deg=0",
            "sim.joints[elbow].human.damping_nm_s_per_rad=0",
            "sim.joints[elbow].human.cuff_human_mm=200",
            "sim.joints[elbow].human.cuff_robot_mm=250",
            "sim.joints[elbow].sensors.force_noise_n=0",
            "joints[elbow].cuff_sensor.lever_mm=250",
            &bias,
        ]);
        common::pid_samples(&rig, 500, false)
    };
    for (intent_nm, expected_nm) in [(3.0, 3.75), (-3.0, -3.75)] {
        let samples = push(intent_nm);
        for s in &samples {
            let j = s.joints()[0];
            assert!(
                (j.interaction_nm - expected_nm).abs() <= N_PER_COUNT * 0.25,
                "sample {}: {} N m, want {expected_nm}",
                s.sequence,
                j.interaction_nm
            );
        }
        // The push wins over the link's 0.97 N m of weight: the joint moves its way.
        let moved = samples.last().unwrap().joints()[0].q_rad - samples[0].joints()[0].q_rad;
        println!("push {intent_nm} N m: interaction {expected_nm} N m, moved {moved:.3} rad");
        assert_eq!(moved.signum(), expected_nm.signum());
        assert!(moved.abs() > 0.1);
    }
}

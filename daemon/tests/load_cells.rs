//! The load cells of a pair end to end: the simulated muscles' pulls go through the virtual
//! bus as ADC counts, are decoded by the devices and published as
//! `JointSample::muscle_force_n`; the pair's nominal pressure goes out in the process image
//! (in pascal) and is published as `JointSample::nominal_pressure_pa`.
//!
//! The rig is `gait-2dof-pam` (hip and knee pairs at P0 = 0.25 MPa, load cells of 0.73 N per count, the simulated cells' resolution), under `pid`,
//! which sets no nominal pressure and reports nothing.

mod common;

use std::path::Path;

use exo_drivers::{Devices, OutputImage};
use exo_rig::Rig;
use exo_sim::{JointReading, Plant};

/// The rig file's 0.25 MPa, Pa.
const RIG_P0_PA: f64 = 250_000.0;

fn gait() -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
    Rig::load(&path, &[]).expect("gait-2dof-pam.toml is valid")
}

#[test]
fn the_published_pulls_are_the_plants_and_the_nominal_pressure_the_rig_files() {
    let rig = gait();
    for enable in [false, true] {
        let samples = common::pid_samples(&rig, 1000, enable);
        // The same plant stepped beside the cycle with what the bus applied.
        let devices = Devices::new(&rig);
        let mut plant = Plant::new(&rig).unwrap();
        let period_s = rig.period_ns as f64 * 1e-9;
        let mut reading = [JointReading::default(); 2];
        for sample in &samples {
            plant.read(&mut reading);
            let mut output = OutputImage::default();
            let effort = [0, 1].map(|j| sample.joints()[j].effort_command);
            let nominal = [0, 1].map(|j| sample.joints()[j].nominal_pressure_pa);
            devices.encode(&effort, &nominal, &mut output);
            for (j, joint) in sample.joints().iter().enumerate() {
                // The simulated cells resolve 0.73 N, one ADC count: the same grid.
                for muscle in 0..2 {
                    let (published, truth) = (
                        joint.muscle_force_n[muscle],
                        reading[j].muscle_force_n[muscle],
                    );
                    assert!(
                        (published - truth).abs() < 1e-9,
                        "sample {}, joint {j}, muscle {muscle}: {published} N, plant {truth} N",
                        sample.sequence
                    );
                }
                // pid sets no P0: the rig file's, enabled or not.
                assert_eq!(joint.nominal_pressure_pa, RIG_P0_PA);
                assert_eq!(
                    (joint.human_torque_nm, joint.compliance_rad_per_nm),
                    (0.0, 0.0)
                );
                let p0 = devices.nominal_pressure_of(j, output.nominal_counts[j]);
                plant.set_nominal_pressure(j, p0.expect("a pair"));
            }
            let applied = [0, 1].map(|j| devices.effort_of(j, output.command_counts[j]));
            plant.step(period_s, &applied);
        }
        let last = samples.last().unwrap().joints();
        println!(
            "enabled {enable}: hip pulls {:?} N, knee pulls {:?} N",
            last[0].muscle_force_n, last[1].muscle_force_n
        );
        // Co-contracted at 0.25 MPa, every muscle pulls some hundreds of newtons.
        for joint in last {
            assert!(
                joint
                    .muscle_force_n
                    .iter()
                    .all(|&f| f > 300.0 && f < 1000.0),
                "{joint:?}"
            );
        }
    }
}

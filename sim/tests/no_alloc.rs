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

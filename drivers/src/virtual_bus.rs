//! The loopback bus: outputs drive the simulated plant for one period, inputs are what the
//! plant's sensors would put on a real bus, in raw counts.

use exo_rig::{MAX_JOINTS, Rig};
use exo_sim::{JointReading, Plant, SimError};

use crate::bus::{Bus, BusError, Injection, InputImage, NotSimulated, OutputImage};
use crate::devices::{Devices, JointMeasurement};

/// A bus whose devices are the simulator of `[sim]`.
#[derive(Debug)]
pub struct VirtualBus {
    plant: Plant,
    devices: Devices,
    period_s: f64,
    frame: u32,
    readings: [JointReading; MAX_JOINTS],
    measured: [JointMeasurement; MAX_JOINTS],
    effort: [f64; MAX_JOINTS],
    /// External torque per joint and the cycles it has run.
    injected: [(Injection, u64); MAX_JOINTS],
}

impl VirtualBus {
    /// A virtual bus for `rig`, stepping its plant by one control period per [`Bus::send`].
    ///
    /// # Errors
    /// When the rig has no `[sim]` section or the plant cannot be built from it.
    pub fn new(rig: &Rig) -> Result<VirtualBus, SimError> {
        Ok(VirtualBus {
            plant: Plant::new(rig)?,
            devices: Devices::new(rig),
            period_s: rig.period_ns as f64 * 1e-9,
            frame: 0,
            readings: [JointReading::default(); MAX_JOINTS],
            measured: [JointMeasurement::default(); MAX_JOINTS],
            effort: [0.0; MAX_JOINTS],
            injected: [(Injection::default(), 0); MAX_JOINTS],
        })
    }
}

impl Bus for VirtualBus {
    fn receive(&mut self, input: &mut InputImage) -> Result<(), BusError> {
        let n = self.devices.joint_count();
        self.plant.read(&mut self.readings[..n]);
        for (measured, reading) in self.measured.iter_mut().zip(&self.readings[..n]) {
            *measured = JointMeasurement {
                q_rad: reading.q_rad,
                pressure_pa: reading.pressure_pa,
                torque_nm: reading.torque_nm,
                cuff_force_n: reading.cuff_force_n,
            };
        }
        self.devices.encode_inputs(&self.measured[..n], input);
        self.frame = self.frame.wrapping_add(1);
        input.frame = self.frame;
        Ok(())
    }

    fn send(&mut self, output: &OutputImage) -> Result<(), BusError> {
        let n = self.devices.joint_count();
        for j in 0..n {
            self.effort[j] = self.devices.effort_of(j, output.command_counts[j]);
            let (injection, elapsed) = &mut self.injected[j];
            if *elapsed <= injection.cycles {
                self.plant
                    .set_external_torque(j, injection.torque_at(*elapsed));
                *elapsed += 1;
            }
        }
        self.plant.step(self.period_s, &self.effort[..n]);
        Ok(())
    }

    fn inject_torque(&mut self, joint: usize, injection: Injection) -> Result<(), NotSimulated> {
        if joint < self.devices.joint_count() {
            self.injected[joint] = (injection, 0);
        }
        Ok(())
    }
}

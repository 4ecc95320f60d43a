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
                drive_q_rad: reading.drive_q_rad,
                pressure_pa: reading.pressure_pa,
                torque_nm: reading.torque_nm,
                cuff_force_n: reading.cuff_force_n,
                muscle_force_n: reading.muscle_force_n,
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
            // Every send sets a pair's P0, as a real bus writes every output each cycle.
            if let Some(nominal_pa) = self
                .devices
                .nominal_pressure_of(j, output.nominal_counts[j])
            {
                self.plant.set_nominal_pressure(j, nominal_pa);
            }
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// Two seconds of zero `dP` on the gait rig's hip and knee pairs at nominal pressures
    /// `nominal_pa`, the bus's load cells checked every cycle against a plant stepped beside
    /// it with what the outputs set. The last pulls of both joints, N.
    fn held_at(nominal_pa: [f64; 2]) -> [[f64; 2]; 2] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
        let rig = Rig::load(&path, &[]).expect("gait-2dof-pam.toml is valid");
        let period_s = rig.period_ns as f64 * 1e-9;
        let mut bus = VirtualBus::new(&rig).unwrap();
        let mut devices = Devices::new(&rig);
        let mut beside = Plant::new(&rig).unwrap();
        let mut input = InputImage::default();
        let mut output = OutputImage::default();
        let mut measured = [JointMeasurement::default(); 2];
        let mut truth = [JointReading::default(); 2];
        for cycle in 0..400 {
            bus.receive(&mut input).unwrap();
            devices.decode(&input, &mut measured).unwrap();
            beside.read(&mut truth);
            for j in 0..2 {
                // The simulated cells resolve 0.73 N, the ADC's count: the same grid.
                for muscle in 0..2 {
                    let (bus_n, plant_n) = (
                        measured[j].muscle_force_n[muscle],
                        truth[j].muscle_force_n[muscle],
                    );
                    assert!(
                        (bus_n - plant_n).abs() < 1e-9,
                        "cycle {cycle}, joint {j}, muscle {muscle}: {bus_n} N, plant {plant_n} N"
                    );
                }
            }
            devices.encode(&[0.0, 0.0], &nominal_pa, &mut output);
            bus.send(&output).unwrap();
            let mut effort = [0.0; 2];
            for (j, effort) in effort.iter_mut().enumerate() {
                *effort = devices.effort_of(j, output.command_counts[j]);
                let p0 = devices.nominal_pressure_of(j, output.nominal_counts[j]);
                beside.set_nominal_pressure(j, p0.expect("a pair"));
            }
            beside.step(period_s, &effort);
        }
        [measured[0].muscle_force_n, measured[1].muscle_force_n]
    }

    #[test]
    fn the_bus_sets_each_pairs_nominal_pressure_and_reads_its_load_cells() {
        let soft = held_at([100_000.0, 100_000.0]);
        let stiff = held_at([400_000.0, 100_000.0]);
        println!(
            "hip at 0.1 MPa {:?} N, at 0.4 MPa {:?} N",
            soft[0], stiff[0]
        );
        // Both hip muscles pull harder at four times the pressure: about four times as hard
        // (the Tondu-Lopez force is linear in the pressure at a given contraction, and the
        // hip hangs near q = 0 at both).
        for muscle in 0..2 {
            let ratio = stiff[0][muscle] / soft[0][muscle];
            assert!((ratio - 4.0).abs() < 0.2, "muscle {muscle}: x{ratio}");
        }
        assert!(
            soft[0][0] > 200.0 && stiff[0][0] > 900.0,
            "{soft:?} {stiff:?}"
        );
    }
}

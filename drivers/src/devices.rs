//! The rig's devices: raw process images to SI joint measurements and SI efforts to raw
//! outputs, with plausibility checks so that a lying sensor is caught before the law sees it.

use exo_rig::{Actuator, Encoder, MAX_JOINTS, Rig};

use crate::bus::{InputImage, OutputImage};
use crate::profiles::{
    CuffSensorProfile, EncoderProfile, LoadCellProfile, PressureFeedbackProfile, SetpointProfile,
    TorqueSensorProfile,
};

/// One joint's measurement in SI, before velocity estimation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointMeasurement {
    /// Joint angle, rad.
    pub q_rad: f64,
    /// A torque drive's own position, rad (0 when it is not read). Decoding checks it
    /// against `q_rad`; the laws use `q_rad`.
    pub drive_q_rad: f64,
    /// Valve pressure (0 without a valve), Pa.
    pub pressure_pa: f64,
    /// Joint torque (0 without a torque sensor), N m.
    pub torque_nm: f64,
    /// Force the person presses on the cuff, normal to the link, positive towards `+q`
    /// (0 without a cuff sensor), N.
    pub cuff_force_n: f64,
    /// Pull of a pair's muscles on their load cells, flexor then extensor (0 without
    /// `[joints.load_cells]`), N.
    pub muscle_force_n: [f64; 2],
}

/// The name of muscle `muscle` of a pair in messages: 0 the flexor, 1 the extensor.
fn muscle_name(muscle: usize) -> &'static str {
    match muscle {
        0 => "flexor",
        1 => "extensor",
        _ => "unknown muscle's",
    }
}

/// What is wrong with a sensor reading. (Exhaustive: the daemon maps each kind to the stop
/// cause it publishes.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DeviceFaultKind {
    /// The encoder moved further in one cycle than the joint physically can.
    #[error("encoder jumped {delta_counts} counts in one cycle")]
    EncoderJump {
        /// Count change in one cycle.
        delta_counts: i64,
    },
    /// The joint encoder and the drive's own position moved apart by more than
    /// `max_position_disagreement_deg` since the start: one of them froze or slipped.
    #[error(
        "encoder and drive position disagree by {:.3} deg",
        f64::from(*disagreement_mdeg) / 1000.0
    )]
    DrivePositionDisagrees {
        /// Encoder minus drive position, from where they stood at the start, millidegrees.
        disagreement_mdeg: i32,
    },
    /// The pressure feedback is outside its electrical range.
    #[error("pressure feedback count {counts} outside its range")]
    PressureOutOfRange {
        /// The raw count.
        counts: i16,
    },
    /// The torque sensor's ADC is saturated.
    #[error("torque sensor saturated at count {counts}")]
    TorqueSaturated {
        /// The raw count.
        counts: i16,
    },
    /// The cuff force sensor's ADC is saturated: the person pushes harder than the sensor
    /// can tell, or it is broken.
    #[error("cuff force sensor saturated at count {counts}")]
    CuffSaturated {
        /// The raw count.
        counts: i16,
    },
    /// A muscle's load cell ADC is saturated: the muscle pulls harder than the cell can
    /// tell, or the cell or its amplifier is broken.
    #[error("{} load cell saturated at count {counts}", muscle_name(*muscle))]
    LoadCellSaturated {
        /// The raw count.
        counts: i16,
        /// Which muscle of the pair: 0 the flexor, 1 the extensor.
        muscle: usize,
    },
}

/// A sensor fault on a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("joint {joint}: {kind}")]
pub struct DeviceFault {
    /// Joint index.
    pub joint: usize,
    /// What is wrong.
    pub kind: DeviceFaultKind,
}

#[derive(Debug, Clone, Copy)]
struct JointDevices {
    encoder: EncoderProfile,
    /// The drive's own position and the largest disagreement with the encoder, rad.
    drive_position: Option<(EncoderProfile, f64)>,
    pressure: Option<PressureFeedbackProfile>,
    torque: Option<TorqueSensorProfile>,
    cuff: Option<CuffSensorProfile>,
    load_cells: Option<LoadCellProfile>,
    setpoint: SetpointProfile,
    /// A pair's nominal pressure: its DAC profile and the rig file's `P0`, Pa.
    nominal: Option<(SetpointProfile, f64)>,
    max_counts_per_cycle: i64,
}

/// All devices of a rig, in joint order.
#[derive(Debug, Clone)]
pub struct Devices {
    joints: Vec<JointDevices>,
    previous_counts: [Option<i32>; MAX_JOINTS],
    /// Encoder minus drive position at the first decode, rad: the two counters start
    /// wherever they were at power-up.
    drive_offset_rad: [Option<f64>; MAX_JOINTS],
}

/// An encoder may not move further per cycle than this many times the joint's velocity
/// limit allows: beyond that it is a glitch (noise on the lines, a lost count reset), not motion.
const ENCODER_JUMP_FACTOR: f64 = 10.0;

impl Devices {
    /// The devices of `rig`, for a control period of `rig.period_ns`.
    pub fn new(rig: &Rig) -> Devices {
        let period_s = rig.period_ns as f64 * 1e-9;
        let joints = rig
            .joints
            .iter()
            .map(|joint| {
                let encoder = EncoderProfile::new(&joint.encoder);
                let max_step_rad = ENCODER_JUMP_FACTOR * joint.limits.max_velocity_rad_s * period_s;
                JointDevices {
                    encoder,
                    drive_position: match &joint.actuator {
                        Actuator::TorqueDrive(drive) => drive.position.map(|position| {
                            let counter = Encoder {
                                counts_per_rev: position.counts_per_rev,
                                offset_rad: 0.0,
                                inverted: false,
                            };
                            (EncoderProfile::new(&counter), position.max_disagreement_rad)
                        }),
                        Actuator::PamValve(_) | Actuator::PamPair(_) => None,
                    },
                    pressure: match &joint.actuator {
                        Actuator::PamValve(valve) => Some(PressureFeedbackProfile::new(valve)),
                        Actuator::PamPair(pair) => Some(PressureFeedbackProfile::pair(&pair.valve)),
                        Actuator::TorqueDrive(_) => None,
                    },
                    torque: joint.torque_sensor.as_ref().map(TorqueSensorProfile::new),
                    cuff: joint.cuff_sensor.as_ref().map(CuffSensorProfile::new),
                    load_cells: joint.load_cells.as_ref().map(LoadCellProfile::new),
                    setpoint: SetpointProfile::new(&joint.actuator),
                    nominal: match &joint.actuator {
                        Actuator::PamPair(pair) => Some((
                            SetpointProfile::nominal_pressure(pair),
                            pair.nominal_pressure_pa,
                        )),
                        Actuator::PamValve(_) | Actuator::TorqueDrive(_) => None,
                    },
                    max_counts_per_cycle: (max_step_rad / encoder.resolution_rad()).ceil() as i64
                        + 1,
                }
            })
            .collect();
        Devices {
            joints,
            previous_counts: [None; MAX_JOINTS],
            drive_offset_rad: [None; MAX_JOINTS],
        }
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Converts raw inputs to SI measurements.
    ///
    /// # Errors
    /// The first implausible reading, by joint order.
    pub fn decode(
        &mut self,
        input: &InputImage,
        out: &mut [JointMeasurement],
    ) -> Result<(), DeviceFault> {
        for (j, (dev, out)) in self.joints.iter().zip(out.iter_mut()).enumerate() {
            let counts = input.encoder_counts[j];
            if let Some(previous) = self.previous_counts[j] {
                let delta_counts = i64::from(counts) - i64::from(previous);
                if delta_counts.abs() > dev.max_counts_per_cycle {
                    return Err(DeviceFault {
                        joint: j,
                        kind: DeviceFaultKind::EncoderJump { delta_counts },
                    });
                }
            }
            self.previous_counts[j] = Some(counts);
            out.q_rad = dev.encoder.to_rad(counts);
            out.drive_q_rad = match dev.drive_position {
                Some((profile, max_rad)) => {
                    let drive_q_rad = profile.to_rad(input.drive_position_counts[j]);
                    let apart_rad = out.q_rad - drive_q_rad;
                    let offset_rad = *self.drive_offset_rad[j].get_or_insert(apart_rad);
                    let disagreement_rad = apart_rad - offset_rad;
                    if disagreement_rad.abs() > max_rad {
                        return Err(DeviceFault {
                            joint: j,
                            kind: DeviceFaultKind::DrivePositionDisagrees {
                                disagreement_mdeg: (disagreement_rad.to_degrees() * 1000.0)
                                    .round()
                                    .clamp(f64::from(i32::MIN), f64::from(i32::MAX))
                                    as i32,
                            },
                        });
                    }
                    drive_q_rad
                }
                None => 0.0,
            };
            out.pressure_pa = match dev.pressure {
                Some(profile) => {
                    let counts = input.pressure_counts[j];
                    if !profile.plausible(counts) {
                        return Err(DeviceFault {
                            joint: j,
                            kind: DeviceFaultKind::PressureOutOfRange { counts },
                        });
                    }
                    profile.to_pa(counts)
                }
                None => 0.0,
            };
            out.torque_nm = match dev.torque {
                Some(profile) => {
                    let counts = input.torque_counts[j];
                    if !profile.plausible(counts) {
                        return Err(DeviceFault {
                            joint: j,
                            kind: DeviceFaultKind::TorqueSaturated { counts },
                        });
                    }
                    profile.to_nm(counts)
                }
                None => 0.0,
            };
            out.cuff_force_n = match dev.cuff {
                Some(profile) => {
                    let counts = input.cuff_counts[j];
                    if !profile.plausible(counts) {
                        return Err(DeviceFault {
                            joint: j,
                            kind: DeviceFaultKind::CuffSaturated { counts },
                        });
                    }
                    profile.to_n(counts)
                }
                None => 0.0,
            };
            out.muscle_force_n = match dev.load_cells {
                Some(profile) => {
                    let mut force_n = [0.0; 2];
                    for (muscle, (&counts, force_n)) in input.load_cell_counts[j]
                        .iter()
                        .zip(force_n.iter_mut())
                        .enumerate()
                    {
                        if !profile.plausible(counts) {
                            return Err(DeviceFault {
                                joint: j,
                                kind: DeviceFaultKind::LoadCellSaturated { counts, muscle },
                            });
                        }
                        *force_n = profile.to_n(counts);
                    }
                    force_n
                }
                None => [0.0; 2],
            };
        }
        Ok(())
    }

    /// The torque the person puts on joint `joint` through its cuff, N m in `+q`: the
    /// measured cuff force times the sensor's lever (003_52d394c4a6614df2.txt eq. 3); 0
    /// without a cuff sensor.
    pub fn interaction_nm(&self, joint: usize, measurement: &JointMeasurement) -> f64 {
        self.joints[joint]
            .cuff
            .map_or(0.0, |profile| profile.torque_nm(measurement.cuff_force_n))
    }

    /// Converts SI efforts (Pa or N m per joint) to raw outputs, clamped to each actuator's
    /// range, and the pairs' nominal pressures `nominal_pa` (Pa per joint, read for pairs
    /// only) to theirs, clamped to `[0, pressure_max]`. A nominal pressure that is not a number
    /// gives the rig file's `nominal_pressure_mpa`: the pair keeps its stiffness rather than
    /// venting both muscles.
    pub fn encode(&self, effort: &[f64], nominal_pa: &[f64], output: &mut OutputImage) {
        for (j, dev) in self.joints.iter().enumerate() {
            output.command_counts[j] = dev.setpoint.to_counts(effort[j]);
            output.nominal_counts[j] = dev.nominal.map_or(0, |(profile, rig_pa)| {
                let pa = if nominal_pa[j].is_nan() {
                    rig_pa
                } else {
                    nominal_pa[j]
                };
                profile.to_counts(pa)
            });
        }
    }

    /// The effort an output count applies on joint `joint` (Pa or N m).
    pub fn effort_of(&self, joint: usize, counts: i32) -> f64 {
        self.joints[joint].setpoint.to_effort(counts)
    }

    /// The nominal pressure `P0` an output count sets on joint `joint`, Pa; `None` for a
    /// joint that is not an antagonistic pair.
    pub fn nominal_pressure_of(&self, joint: usize, counts: i32) -> Option<f64> {
        self.joints[joint]
            .nominal
            .map(|(profile, _)| profile.to_effort(counts))
    }

    /// The raw inputs a real bus would deliver for these physical values (the virtual bus's
    /// half of the round trip).
    pub fn encode_inputs(&self, values: &[JointMeasurement], input: &mut InputImage) {
        for (j, dev) in self.joints.iter().enumerate() {
            input.encoder_counts[j] = dev.encoder.to_counts(values[j].q_rad);
            input.drive_position_counts[j] = dev
                .drive_position
                .map_or(0, |(profile, _)| profile.to_counts(values[j].drive_q_rad));
            input.pressure_counts[j] = dev
                .pressure
                .map_or(0, |profile| profile.to_counts(values[j].pressure_pa));
            input.torque_counts[j] = dev
                .torque
                .map_or(0, |profile| profile.to_counts(values[j].torque_nm));
            input.cuff_counts[j] = dev
                .cuff
                .map_or(0, |profile| profile.to_counts(values[j].cuff_force_n));
            input.load_cell_counts[j] = dev.load_cells.map_or([0; 2], |profile| {
                values[j]
                    .muscle_force_n
                    .map(|force_n| profile.to_counts(force_n))
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn rig(file: &str) -> Rig {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs")
            .join(file);
        Rig::load(&path, &[]).expect("a shipped rig")
    }

    #[test]
    fn an_encoder_that_leaves_its_drive_by_more_than_the_limit_is_a_fault() {
        // upper-limb-5dof-torque: each drive reports its own position; 2 deg allowed.
        let rig = rig("upper-limb-5dof-torque.toml");
        let n = rig.joints.len();
        let mut devices = Devices::new(&rig);
        let mut decode = |q_deg: f64, drive_deg: f64| {
            let values = vec![
                JointMeasurement {
                    q_rad: q_deg.to_radians(),
                    drive_q_rad: drive_deg.to_radians(),
                    ..JointMeasurement::default()
                };
                n
            ];
            let mut input = InputImage::default();
            devices.encode_inputs(&values, &mut input);
            let mut out = vec![JointMeasurement::default(); n];
            devices.decode(&input, &mut out).map(|()| out[0])
        };
        // The counters start 30 deg apart (wherever they were at power-up): that is the
        // reference, not a fault, and the drive's angle is decoded.
        let first = decode(10.0, -20.0).expect("the first reading sets the offset");
        assert!((first.drive_q_rad.to_degrees() + 20.0).abs() < 1e-4);
        // Moving together (1 deg, under the encoder's jump limit), and 1.99 deg apart from
        // there: fine.
        assert!(decode(11.0, -19.0).is_ok());
        assert!(decode(11.0, -20.99).is_ok());
        // 2.01 deg apart: the encoder (or the drive) lies.
        let fault = decode(11.0, -21.01).expect_err("2.01 deg apart");
        assert_eq!(fault.joint, 0);
        let DeviceFaultKind::DrivePositionDisagrees { disagreement_mdeg } = fault.kind else {
            panic!("{fault}")
        };
        assert!((disagreement_mdeg - 2010).abs() <= 1, "{disagreement_mdeg}");
        assert_eq!(
            fault.to_string(),
            format!(
                "joint 0: encoder and drive position disagree by {:.3} deg",
                f64::from(disagreement_mdeg) / 1000.0
            )
        );
        // A rig whose drives report no position is not checked.
        let mut no_position = rig.clone();
        for joint in &mut no_position.joints {
            if let Actuator::TorqueDrive(drive) = &mut joint.actuator {
                drive.position = None;
            }
        }
        let mut devices = Devices::new(&no_position);
        let mut input = InputImage::default();
        let values = vec![
            JointMeasurement {
                q_rad: 0.5,
                drive_q_rad: -3.0,
                ..JointMeasurement::default()
            };
            n
        ];
        devices.encode_inputs(&values, &mut input);
        assert_eq!(input.drive_position_counts[0], 0);
        let mut out = vec![JointMeasurement::default(); n];
        assert!(devices.decode(&input, &mut out).is_ok());
        assert_eq!(out[0].drive_q_rad, 0.0);
    }

    #[test]
    fn the_cuff_channel_decodes_to_force_and_interaction_torque() {
        // able-elbow: 0.0061 N per count, 165 mm lever.
        let mut devices = Devices::new(&rig("able-elbow.toml"));
        let mut input = InputImage::default();
        devices.encode_inputs(
            &[JointMeasurement {
                cuff_force_n: -18.93,
                ..JointMeasurement::default()
            }],
            &mut input,
        );
        assert_eq!(input.cuff_counts[0], -3103);
        let mut out = [JointMeasurement::default()];
        devices.decode(&input, &mut out).unwrap();
        assert!((out[0].cuff_force_n - -18.9283).abs() < 1e-9);
        // l F: -3.1232 N m, the forearm's weight pushing the link down.
        assert!((devices.interaction_nm(0, &out[0]) - -3.123_169_5).abs() < 1e-9);

        // A saturated ADC is a fault of that joint, not a force of 200 N.
        input.cuff_counts[0] = i16::MAX;
        let fault = devices.decode(&input, &mut out).unwrap_err();
        assert_eq!(
            fault,
            DeviceFault {
                joint: 0,
                kind: DeviceFaultKind::CuffSaturated { counts: i16::MAX },
            }
        );
        assert_eq!(
            fault.to_string(),
            "joint 0: cuff force sensor saturated at count 32767"
        );
    }

    #[test]
    fn the_load_cells_decode_to_each_muscles_pull() {
        // gait-2dof-pam: 0.73 N per count on both muscles of hip and knee.
        let mut devices = Devices::new(&rig("gait-2dof-pam.toml"));
        let pulls = JointMeasurement {
            muscle_force_n: [412.5, 98.2],
            ..JointMeasurement::default()
        };
        let mut input = InputImage::default();
        devices.encode_inputs(&[pulls, pulls], &mut input);
        // 565.07 and 134.52 counts.
        assert_eq!(input.load_cell_counts[0], [565, 135]);
        assert_eq!(input.load_cell_counts[1], [565, 135]);
        let mut out = [JointMeasurement::default(); 2];
        devices.decode(&input, &mut out).unwrap();
        for joint in out {
            assert!((joint.muscle_force_n[0] - 412.45).abs() < 1e-9, "{joint:?}");
            assert!((joint.muscle_force_n[1] - 98.55).abs() < 1e-9, "{joint:?}");
        }

        // A saturated cell is a fault of that joint and muscle, not a pull of 23.9 kN.
        input.load_cell_counts[1][1] = i16::MAX;
        let fault = devices.decode(&input, &mut out).unwrap_err();
        assert_eq!(
            fault,
            DeviceFault {
                joint: 1,
                kind: DeviceFaultKind::LoadCellSaturated {
                    counts: i16::MAX,
                    muscle: 1,
                },
            }
        );
        assert_eq!(
            fault.to_string(),
            "joint 1: extensor load cell saturated at count 32767"
        );
        input.load_cell_counts[1] = [135, 135];
        input.load_cell_counts[0][0] = i16::MIN;
        assert_eq!(
            devices.decode(&input, &mut out).unwrap_err().to_string(),
            "joint 0: flexor load cell saturated at count -32768"
        );
    }

    #[test]
    fn without_load_cells_there_are_no_muscle_forces() {
        // The virtual elbow's single muscle has no load cell.
        let mut devices = Devices::new(&rig("virtual-elbow.toml"));
        let mut input = InputImage::default();
        let measured = JointMeasurement {
            muscle_force_n: [800.0, 0.0],
            ..JointMeasurement::default()
        };
        devices.encode_inputs(&[measured], &mut input);
        assert_eq!(input.load_cell_counts[0], [0, 0]);
        input.load_cell_counts[0] = [i16::MAX, i16::MIN]; // not read
        let mut out = [JointMeasurement::default()];
        devices.decode(&input, &mut out).unwrap();
        assert_eq!(out[0].muscle_force_n, [0.0, 0.0]);
    }

    #[test]
    fn a_pairs_nominal_pressure_goes_out_in_pascal() {
        // gait-2dof-pam: dP on 4095 DAC counts over 0.5 MPa, P0 = 0.25 MPa in the file.
        let devices = Devices::new(&rig("gait-2dof-pam.toml"));
        let mut output = OutputImage::default();
        devices.encode(&[50_000.0, -50_000.0], &[300_000.0, 250_000.0], &mut output);
        // 0.05 MPa of dP is 409.5 counts, rounded down from a hair below; P0 one count per Pa.
        assert_eq!(output.command_counts[..2], [409, -409]);
        assert_eq!(output.nominal_counts[..2], [300_000, 250_000]);
        assert_eq!(devices.nominal_pressure_of(0, 300_000), Some(300_000.0));
        // P0 is one valve's pressure, clamped to [0, 0.5 MPa]; a NaN keeps the file's P0.
        devices.encode(&[0.0, 0.0], &[700_000.0, -20_000.0], &mut output);
        assert_eq!(output.nominal_counts[..2], [500_000, 0]);
        devices.encode(&[0.0, 0.0], &[f64::NAN, 100_000.4], &mut output);
        assert_eq!(output.nominal_counts[..2], [250_000, 100_000]);
    }

    #[test]
    fn a_joint_that_is_not_a_pair_has_no_nominal_pressure() {
        let devices = Devices::new(&rig("virtual-elbow.toml"));
        let mut output = OutputImage::default();
        devices.encode(&[300_000.0], &[250_000.0], &mut output);
        assert_eq!(output.command_counts[0], 16384);
        assert_eq!(output.nominal_counts[0], 0);
        assert_eq!(devices.nominal_pressure_of(0, 250_000), None);
    }

    #[test]
    fn without_a_cuff_sensor_there_is_no_interaction() {
        let mut devices = Devices::new(&rig("virtual-elbow.toml"));
        let mut input = InputImage::default();
        let measured = JointMeasurement {
            cuff_force_n: 50.0,
            ..JointMeasurement::default()
        };
        devices.encode_inputs(&[measured], &mut input);
        assert_eq!(input.cuff_counts[0], 0);
        input.cuff_counts[0] = i16::MAX; // whatever the slot holds, it is not read
        let mut out = [JointMeasurement::default()];
        devices.decode(&input, &mut out).unwrap();
        assert_eq!(out[0].cuff_force_n, 0.0);
        assert_eq!(devices.interaction_nm(0, &measured), 0.0);
    }
}

//! The EtherCAT process data of each terminal (docs/ethercat.md) to and from the bus's
//! [`InputImage`] and [`OutputImage`]: which bytes of which SubDevice carry which joint
//! signal, decided once from the rig file. Per cycle nothing allocates.

use exo_rig::{AnalogInputSignal, EtherCatSegment, MAX_JOINTS, Terminal};

use crate::bus::{InputImage, OutputImage};

/// Extends a 16-bit counter that rolls over to the signed multi-turn count.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CounterExtender {
    last_raw: Option<u16>,
    count: i32,
}

impl CounterExtender {
    /// The multi-turn count after the counter read `raw`. The first reading is taken as a
    /// signed 16-bit value; after it, each step is the wrapping difference from the previous
    /// reading, so a roll-over in either direction is a step of one count.
    pub fn update(&mut self, raw: u16) -> i32 {
        self.count = match self.last_raw {
            None => i32::from(raw as i16),
            Some(last) => self
                .count
                .wrapping_add(i32::from(raw.wrapping_sub(last) as i16)),
        };
        self.last_raw = Some(raw);
        self.count
    }
}

/// What the inputs of one cycle said besides the joint signals.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SafetyInputs {
    /// The hardware E-stop chain is open (its input is low).
    pub estop_open: bool,
}

/// The process data of the rig's segment, mapped to the bus images.
#[derive(Debug, Clone)]
pub struct ProcessImageMap {
    terminals: Vec<Terminal>,
    encoders: [CounterExtender; MAX_JOINTS],
}

impl ProcessImageMap {
    /// The map of `bus`'s SubDevices, in segment order.
    pub fn new(bus: &EtherCatSegment) -> ProcessImageMap {
        ProcessImageMap {
            terminals: bus.subdevices.iter().map(|s| s.terminal.clone()).collect(),
            encoders: [CounterExtender::default(); MAX_JOINTS],
        }
    }

    /// Number of SubDevices.
    pub fn len(&self) -> usize {
        self.terminals.len()
    }

    /// Whether the segment has no SubDevice (never for a valid rig).
    pub fn is_empty(&self) -> bool {
        self.terminals.is_empty()
    }

    /// The terminal at `position`.
    pub fn terminal(&self, position: usize) -> &Terminal {
        &self.terminals[position]
    }

    /// Writes SubDevice `position`'s outputs from `output`. `bytes` is its output data, of
    /// [`Terminal::output_bytes`] bytes (a shorter slice is filled as far as it goes).
    pub fn write_outputs(&self, position: usize, output: &OutputImage, bytes: &mut [u8]) {
        if let Terminal::AnalogOutput { channels } = &self.terminals[position] {
            for (channel, slot) in channels.iter().zip(bytes.chunks_exact_mut(2)) {
                let counts = channel.map_or(0, |joint| {
                    output.command_counts[joint].clamp(i32::from(i16::MIN), i32::from(i16::MAX))
                        as i16
                });
                slot.copy_from_slice(&counts.to_le_bytes());
            }
        }
    }

    /// Reads SubDevice `position`'s inputs into `input` (and the E-stop into `safety`).
    /// `bytes` is its input data, of [`Terminal::input_bytes`] bytes.
    pub fn read_inputs(
        &mut self,
        position: usize,
        bytes: &[u8],
        input: &mut InputImage,
        safety: &mut SafetyInputs,
    ) {
        match &self.terminals[position] {
            Terminal::Coupler | Terminal::AnalogOutput { .. } => {}
            Terminal::AnalogInput { channels } => {
                for (channel, slot) in channels.iter().zip(bytes.chunks_exact(2)) {
                    let counts = i16::from_le_bytes([slot[0], slot[1]]);
                    match channel {
                        Some(AnalogInputSignal::Pressure { joint }) => {
                            input.pressure_counts[*joint] = counts;
                        }
                        Some(AnalogInputSignal::Torque { joint }) => {
                            input.torque_counts[*joint] = counts;
                        }
                        Some(AnalogInputSignal::Cuff { joint }) => {
                            input.cuff_counts[*joint] = counts;
                        }
                        Some(AnalogInputSignal::LoadCell { joint, muscle }) => {
                            input.load_cell_counts[*joint][*muscle] = counts;
                        }
                        None => {}
                    }
                }
            }
            Terminal::Encoder { channels } => {
                for (channel, slot) in channels.iter().zip(bytes.chunks_exact(2)) {
                    if let Some(joint) = *channel {
                        let raw = u16::from_le_bytes([slot[0], slot[1]]);
                        input.encoder_counts[joint] = self.encoders[joint].update(raw);
                    }
                }
            }
            Terminal::StrainGauge {
                joint,
                offset_counts,
                gain,
            } => {
                if let Some(slot) = bytes.get(..4) {
                    let raw = i32::from_le_bytes([slot[0], slot[1], slot[2], slot[3]]);
                    // Rounded to the nearest sensor count; saturated like the ADC it stands for.
                    let counts = (f64::from(raw) - f64::from(*offset_counts)) / f64::from(*gain);
                    input.torque_counts[*joint] = counts
                        .round()
                        .clamp(f64::from(i16::MIN), f64::from(i16::MAX))
                        as i16;
                }
            }
            Terminal::DigitalInput { estop_channel } => {
                if let (Some(channel), Some(byte)) = (estop_channel, bytes.first()) {
                    safety.estop_open = byte & (1 << channel) == 0;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_rig::{SubDeviceConfig, SubDeviceIdentity};

    fn subdevice(position: u16, terminal: Terminal) -> SubDeviceConfig {
        SubDeviceConfig {
            name: format!("terminal {position}"),
            position,
            identity: SubDeviceIdentity {
                vendor_id: 2,
                product_code: 0x1000 + u32::from(position),
                revision: 1,
            },
            terminal,
        }
    }

    fn segment(terminals: Vec<Terminal>) -> EtherCatSegment {
        EtherCatSegment {
            interface: "exo-test".into(),
            distributed_clocks: false,
            dc_static_sync_iterations: 0,
            reply_timeout_ns: 500_000,
            max_bad_cycles: 3,
            startup_timeout_ns: 5_000_000_000,
            subdevices: terminals
                .into_iter()
                .enumerate()
                .map(|(i, t)| subdevice(i as u16, t))
                .collect(),
        }
    }

    #[test]
    fn the_counter_rolls_over_in_both_directions() {
        let mut counter = CounterExtender::default();
        assert_eq!(counter.update(3), 3);
        assert_eq!(counter.update(0), 0);
        assert_eq!(counter.update(65_534), -2, "0 -> -2 through the roll-over");
        assert_eq!(counter.update(2), 2);
        // A first reading above 32767 is a negative count.
        let mut counter = CounterExtender::default();
        assert_eq!(counter.update(65_000), -536);
        // Ten full turns of 10 000 counts forward in steps of 2500: past several roll-overs.
        let mut counter = CounterExtender::default();
        let mut raw: u16 = 0;
        counter.update(raw);
        for _ in 0..40 {
            raw = raw.wrapping_add(2500);
            counter.update(raw);
        }
        assert_eq!(counter.update(raw), 100_000);
    }

    #[test]
    fn each_channel_lands_on_its_joint_signal() {
        let mut map = ProcessImageMap::new(&segment(vec![
            Terminal::Coupler,
            Terminal::AnalogOutput {
                channels: vec![Some(1), None, Some(0)],
            },
            Terminal::AnalogInput {
                channels: vec![
                    Some(AnalogInputSignal::Pressure { joint: 1 }),
                    Some(AnalogInputSignal::LoadCell {
                        joint: 0,
                        muscle: 1,
                    }),
                    None,
                ],
            },
            Terminal::Encoder {
                channels: vec![None, Some(1)],
            },
            Terminal::StrainGauge {
                joint: 0,
                offset_counts: 1000,
                gain: -4,
            },
            Terminal::DigitalInput {
                estop_channel: Some(3),
            },
        ]));
        let mut output = OutputImage::default();
        output.command_counts[0] = 40_000; // saturates
        output.command_counts[1] = -7;
        let mut bytes = [0xAAu8; 6];
        map.write_outputs(1, &output, &mut bytes);
        assert_eq!(bytes, [0xF9, 0xFF, 0, 0, 0xFF, 0x7F]);

        let mut input = InputImage::default();
        let mut safety = SafetyInputs::default();
        map.read_inputs(2, &[0x10, 0x27, 0xFE, 0xFF, 9, 9], &mut input, &mut safety);
        assert_eq!(input.pressure_counts[1], 10_000);
        assert_eq!(input.load_cell_counts[0], [0, -2]);
        map.read_inputs(3, &[1, 1, 0xFF, 0xFF], &mut input, &mut safety);
        assert_eq!(input.encoder_counts[..2], [0, -1]);
        map.read_inputs(
            4,
            &(1000 - 4 * 250i32).to_le_bytes(),
            &mut input,
            &mut safety,
        );
        assert_eq!(input.torque_counts[0], 250);
        map.read_inputs(5, &[0b0000_1000], &mut input, &mut safety);
        assert!(!safety.estop_open);
        map.read_inputs(5, &[0b1111_0111], &mut input, &mut safety);
        assert!(safety.estop_open, "bit 3 low: the chain is open");
    }
}

//! What each terminal kind does with its process data (docs/ethercat.md, "Process data of
//! each terminal kind"): little-endian, channel after channel, no padding, in the counts of
//! the virtual bus's process image.
//!
//! | kind | process data | image field |
//! |---|---|---|
//! | `analog_output` | out: `i16` per channel | -> `OutputImage.command_counts[joint]` |
//! | `analog_input` | in: `i16` per channel | <- `pressure_counts`, `torque_counts`, `cuff_counts`, `load_cell_counts` |
//! | `encoder` | in: `u16` per channel | <- `encoder_counts[joint] as u16` (wrapping) |
//! | `strain_gauge` | in: one `i32` | <- `offset_counts + gain * torque_counts[joint]` (wrapping) |
//! | `digital_input` | in: one byte | bit `estop_channel` high while the E-stop chain is closed |

use exo_drivers::{InputImage, OutputImage};
use exo_rig::{AnalogInputSignal, Terminal};

/// Decodes a terminal's output bytes (what the MainDevice wrote) into `output`. Terminals
/// without outputs, and unused channels, leave it alone.
pub fn decode_outputs(terminal: &Terminal, bytes: &[u8], output: &mut OutputImage) {
    if let Terminal::AnalogOutput { channels } = terminal {
        for (channel, joint) in channels.iter().enumerate() {
            let Some(joint) = joint else { continue };
            if let Some(raw) = bytes.get(2 * channel..2 * channel + 2) {
                output.command_counts[*joint] = i32::from(i16::from_le_bytes([raw[0], raw[1]]));
            }
        }
    }
}

/// Encodes a terminal's input bytes (what the MainDevice reads) from `input`. `estop_closed`
/// is the state of the hardware E-stop chain. Unused channels read 0.
pub fn encode_inputs(
    terminal: &Terminal,
    input: &InputImage,
    estop_closed: bool,
    bytes: &mut [u8],
) {
    let mut put = |at: usize, raw: &[u8]| {
        if let Some(slot) = bytes.get_mut(at..at + raw.len()) {
            slot.copy_from_slice(raw);
        }
    };
    match terminal {
        Terminal::Coupler | Terminal::AnalogOutput { .. } => {}
        Terminal::AnalogInput { channels } => {
            for (channel, signal) in channels.iter().enumerate() {
                let count = signal.map_or(0, |signal| analog_input_count(signal, input));
                put(2 * channel, &count.to_le_bytes());
            }
        }
        Terminal::Encoder { channels } => {
            for (channel, joint) in channels.iter().enumerate() {
                let count = joint.map_or(0, |joint| encoder_counter(input.encoder_counts[joint]));
                put(2 * channel, &count.to_le_bytes());
            }
        }
        Terminal::StrainGauge {
            joint,
            offset_counts,
            gain,
        } => {
            let reading = offset_counts
                .wrapping_add(gain.wrapping_mul(i32::from(input.torque_counts[*joint])));
            put(0, &reading.to_le_bytes());
        }
        Terminal::DigitalInput { estop_channel } => {
            let byte = match estop_channel {
                Some(bit) if estop_closed => 1u8 << bit,
                _ => 0,
            };
            put(0, &[byte]);
        }
    }
}

/// The ADC count of one analog input signal.
pub fn analog_input_count(signal: AnalogInputSignal, input: &InputImage) -> i16 {
    match signal {
        AnalogInputSignal::Pressure { joint } => input.pressure_counts[joint],
        AnalogInputSignal::Torque { joint } => input.torque_counts[joint],
        AnalogInputSignal::Cuff { joint } => input.cuff_counts[joint],
        AnalogInputSignal::LoadCell { joint, muscle } => input.load_cell_counts[joint][muscle],
    }
}

/// A 16-bit encoder terminal's counter for a signed multi-turn count: the low 16 bits, so
/// that it rolls over (65535 + 1 = 0, -1 = 65535).
pub fn encoder_counter(count: i32) -> u16 {
    count as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_encoder_counter_wraps() {
        assert_eq!(encoder_counter(0), 0);
        assert_eq!(encoder_counter(-1), 0xFFFF);
        assert_eq!(encoder_counter(65_535), 0xFFFF);
        assert_eq!(encoder_counter(65_536), 0);
        assert_eq!(encoder_counter(70_000), 4_464);
        assert_eq!(encoder_counter(-70_000), 61_072);
        // The driver's extension: wrapping difference from the previous reading.
        let (before, after) = (encoder_counter(65_530), encoder_counter(65_545));
        assert_eq!(after.wrapping_sub(before) as i16, 15);
    }

    #[test]
    fn analog_output_channels_set_command_counts() {
        let terminal = Terminal::AnalogOutput {
            channels: vec![Some(2), None, Some(0)],
        };
        let mut output = OutputImage::default();
        output.command_counts[1] = 77;
        let bytes = [0x10, 0x27, 0xFF, 0x7F, 0xFF, 0xFF];
        decode_outputs(&terminal, &bytes, &mut output);
        assert_eq!(output.command_counts[2], 10_000);
        assert_eq!(output.command_counts[0], -1);
        assert_eq!(output.command_counts[1], 77, "unused channel: untouched");
    }

    #[test]
    fn inputs_are_encoded_channel_after_channel() {
        let mut input = InputImage::default();
        input.pressure_counts[1] = 1234;
        input.torque_counts[0] = -3;
        input.cuff_counts[2] = 5;
        input.load_cell_counts[1] = [7, -8];
        input.encoder_counts[0] = -2;
        let analog = Terminal::AnalogInput {
            channels: vec![
                Some(AnalogInputSignal::Pressure { joint: 1 }),
                None,
                Some(AnalogInputSignal::Torque { joint: 0 }),
                Some(AnalogInputSignal::Cuff { joint: 2 }),
                Some(AnalogInputSignal::LoadCell {
                    joint: 1,
                    muscle: 1,
                }),
            ],
        };
        let mut bytes = [0xAA; 10];
        encode_inputs(&analog, &input, true, &mut bytes);
        assert_eq!(bytes, [0xD2, 0x04, 0, 0, 0xFD, 0xFF, 5, 0, 0xF8, 0xFF]);

        let encoder = Terminal::Encoder {
            channels: vec![Some(0), None],
        };
        let mut bytes = [0xAA; 4];
        encode_inputs(&encoder, &input, true, &mut bytes);
        assert_eq!(bytes, [0xFE, 0xFF, 0, 0]);

        let gauge = Terminal::StrainGauge {
            joint: 0,
            offset_counts: 1000,
            gain: 10,
        };
        let mut bytes = [0; 4];
        encode_inputs(&gauge, &input, true, &mut bytes);
        assert_eq!(i32::from_le_bytes(bytes), 970);
    }

    #[test]
    fn the_estop_bit_is_high_while_the_chain_is_closed() {
        let terminal = Terminal::DigitalInput {
            estop_channel: Some(3),
        };
        let input = InputImage::default();
        let mut byte = [0u8];
        encode_inputs(&terminal, &input, true, &mut byte);
        assert_eq!(byte, [0b1000]);
        encode_inputs(&terminal, &input, false, &mut byte);
        assert_eq!(byte, [0]);
    }
}

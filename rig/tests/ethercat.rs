//! `[bus] kind = "ethercat"`: the segment, its identities and the signal of every channel,
//! checked against the joints.

mod common;

use common::{THREE_DOF_ETHERCAT, edit, issues, line_of, parse_ok, text_of};
use exo_rig::{AnalogInputSignal, BusConfig, EtherCatSegment, SubDeviceIdentity, Terminal};

fn segment(text: &str, overrides: &[&str]) -> EtherCatSegment {
    match parse_ok(text, overrides).bus {
        BusConfig::EtherCat(bus) => bus,
        other => panic!("not an EtherCAT bus: {other:?}"),
    }
}

#[test]
fn the_shipped_segment_maps_every_joint_signal() {
    let bus = segment(&text_of(THREE_DOF_ETHERCAT), &[]);
    assert_eq!(bus.interface, "exo-ecat0");
    assert_eq!(bus.reply_timeout_ns, 500_000);
    assert_eq!(bus.max_bad_cycles, 3);
    assert_eq!(bus.subdevices.len(), 6);
    assert_eq!(
        bus.subdevices[1].identity,
        SubDeviceIdentity {
            vendor_id: 2,
            product_code: 0x1008_3052,
            revision: 0x0010_0000
        }
    );
    assert_eq!(
        bus.subdevices[1].terminal,
        Terminal::AnalogOutput {
            channels: vec![Some(0), Some(1), Some(2), None]
        }
    );
    assert_eq!(
        bus.subdevices[2].terminal,
        Terminal::AnalogInput {
            channels: vec![
                Some(AnalogInputSignal::Pressure { joint: 0 }),
                Some(AnalogInputSignal::Pressure { joint: 1 }),
                Some(AnalogInputSignal::Pressure { joint: 2 }),
                None
            ]
        }
    );
    assert_eq!(
        bus.subdevices[4].terminal,
        Terminal::Encoder {
            channels: vec![Some(2), None]
        }
    );
    assert_eq!(
        bus.subdevices[5].terminal,
        Terminal::DigitalInput {
            estop_channel: Some(0)
        }
    );
    // Process data: 4 x i16 out; 4 x i16, 2 x 2 x u16 and one byte in.
    let outputs: usize = bus
        .subdevices
        .iter()
        .map(|s| s.terminal.output_bytes())
        .sum();
    let inputs: usize = bus
        .subdevices
        .iter()
        .map(|s| s.terminal.input_bytes())
        .sum();
    assert_eq!((outputs, inputs), (8, 8 + 8 + 1));
}

#[test]
fn a_signal_on_no_channel_or_on_two_is_refused() {
    let text = text_of(THREE_DOF_ETHERCAT);
    let at = line_of(&text, "[[bus.subdevices]]");
    let none = edit(
        &text,
        &[("channels = [\"elbow\", \"\"]", "channels = [\"\", \"\"]")],
    );
    assert_eq!(
        issues(&none, &[]),
        [format!(
            "config/rigs/virtual-elbow.toml:{at}: bus.subdevices: no channel carries encoder \
             of 'elbow'"
        )]
    );
    let twice = edit(
        &text,
        &[(
            "channels = [\"elbow\", \"\"]",
            "channels = [\"elbow\", \"elbow\"]",
        )],
    );
    assert_eq!(
        issues(&twice, &[]),
        [format!(
            "config/rigs/virtual-elbow.toml:{at}: bus.subdevices: encoder of 'elbow' is on 2 \
             channels; it must be on one"
        )]
    );
}

#[test]
fn a_channel_naming_a_missing_joint_or_sensor_says_which() {
    let text = text_of(THREE_DOF_ETHERCAT);
    let edited = edit(
        &text,
        &[
            (
                "\"elbow.pressure\", \"\"]",
                "\"elbow.pressure\", \"elbow.torque\"]",
            ),
            (
                "\"elbow.valve\", \"\"]",
                "\"elbow.valve\", \"wrist.valve\"]",
            ),
        ],
    );
    let out = line_of(&edited, "\"wrist.valve\"");
    let inp = line_of(&edited, "\"elbow.torque\"");
    assert_eq!(
        issues(&edited, &[]),
        [
            format!(
                "config/rigs/virtual-elbow.toml:{out}: bus.subdevices[1].channels: channel 3: \
                 no joint named 'wrist'"
            ),
            format!(
                "config/rigs/virtual-elbow.toml:{inp}: bus.subdevices[2].channels: channel 3: \
                 joint 'elbow' has no [joints.torque_sensor] for \"elbow.torque\""
            ),
        ]
    );
}

#[test]
fn positions_must_follow_the_segment_order() {
    let text = text_of(THREE_DOF_ETHERCAT);
    let edited = edit(&text, &[("position = 4", "position = 7")]);
    let at = line_of(&edited, "position = 7");
    assert_eq!(
        issues(&edited, &[]),
        [format!(
            "config/rigs/virtual-elbow.toml:{at}: bus.subdevices[4].position: must be 4: \
             SubDevices are listed in segment order, from 0 (got 7)"
        )]
    );
}

#[test]
fn identities_and_timeouts_can_be_overridden() {
    let bus = segment(
        &text_of(THREE_DOF_ETHERCAT),
        &[
            "bus.subdevices[2].product_code=0x0c1e3052",
            "bus.reply_timeout_us=800",
        ],
    );
    assert_eq!(bus.subdevices[2].identity.product_code, 0x0c1e_3052);
    assert_eq!(bus.reply_timeout_ns, 800_000);
    let refused = issues(&text_of(THREE_DOF_ETHERCAT), &["bus.reply_timeout_us=2000"]);
    assert_eq!(
        refused,
        [
            "--set bus.reply_timeout_us=2000: bus.reply_timeout_us: must be in [50, 1000] us (got \
          2000)"
        ]
    );
}

#[test]
fn distributed_clocks_and_their_static_sync_are_settable() {
    let bus = segment(&text_of(THREE_DOF_ETHERCAT), &[]);
    assert!(!bus.distributed_clocks);
    assert_eq!(bus.dc_static_sync_iterations, 1000);
    let bus = segment(
        &text_of(THREE_DOF_ETHERCAT),
        &[
            "bus.distributed_clocks=true",
            "bus.dc_static_sync_iterations=0",
        ],
    );
    assert!(bus.distributed_clocks);
    assert_eq!(bus.dc_static_sync_iterations, 0);
    let refused = issues(
        &text_of(THREE_DOF_ETHERCAT),
        &["bus.dc_static_sync_iterations=-1"],
    );
    assert_eq!(
        refused,
        [
            "--set bus.dc_static_sync_iterations=-1: bus.dc_static_sync_iterations: must be in [0, \
          100000] (got -1)"
        ]
    );
}

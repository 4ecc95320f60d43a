//! `[bus] kind = "ethercat"` and its `[[bus.subdevices]]`: the segment, checked against the
//! joints so that every joint signal the rig needs sits on exactly one channel.

use super::reader::{IntRange, Issues, Table};
use super::{ActuatorKind, JointParts};
use crate::errors::ConfigIssue;
use crate::ethercat::{
    AnalogInputSignal, EtherCatSegment, MAX_ANALOG_CHANNELS, MAX_ENCODER_CHANNELS, MAX_SUBDEVICES,
    SubDeviceConfig, SubDeviceIdentity, Terminal,
};

const KINDS: [&str; 6] = [
    "coupler",
    "analog_output",
    "analog_input",
    "encoder",
    "strain_gauge",
    "digital_input",
];

/// The keys of an EtherCAT `[bus]` after `kind`; `period_ns` bounds the reply timeout.
pub(super) fn read_ethercat_bus(
    issues: &mut Issues,
    t: &mut Table,
    interface: Option<String>,
    period_ns: Option<u64>,
    joints: &[JointParts],
) -> Option<EtherCatSegment> {
    let distributed_clocks = t.opt_bool(issues, "distributed_clocks", false);
    let dc_static_sync_iterations = t.opt_int(
        issues,
        "dc_static_sync_iterations",
        IntRange::new(0, 100_000),
        "",
        1000,
    );
    let period_us = period_ns.map_or(100_000, |ns| ns / 1000) as i64;
    let reply_timeout_us: Option<i64> = t.opt_int(
        issues,
        "reply_timeout_us",
        IntRange::new(50, period_us),
        "us",
        period_us / 2,
    );
    let max_bad_cycles = t.opt_int(issues, "max_bad_cycles", IntRange::new(1, 1000), "", 3);
    let startup_timeout_ms: Option<u64> = t.opt_int(
        issues,
        "startup_timeout_ms",
        IntRange::new(100, 60_000),
        "ms",
        5000,
    );
    let subdevices = t.req_table_array(issues, "subdevices").and_then(|array| {
        if !(1..=MAX_SUBDEVICES).contains(&array.len) {
            issues.push(ConfigIssue {
                origin: array.origin.clone(),
                key_path: array.path.clone(),
                reason: format!(
                    "must have 1 to {MAX_SUBDEVICES} entries (got {})",
                    array.len
                ),
            });
        }
        let read: Vec<_> = array
            .tables
            .into_iter()
            .enumerate()
            .map(|(i, table)| read_subdevice(issues, table, i, joints))
            .collect();
        read.into_iter().collect::<Option<Vec<_>>>()
    });
    let subdevices = subdevices.and_then(|s| check_coverage(issues, t, s, joints));
    Some(EtherCatSegment {
        interface: interface?,
        distributed_clocks: distributed_clocks?,
        dc_static_sync_iterations: dc_static_sync_iterations?,
        reply_timeout_ns: reply_timeout_us? as u64 * 1000,
        max_bad_cycles: max_bad_cycles?,
        startup_timeout_ns: startup_timeout_ms? * 1_000_000,
        subdevices: subdevices?,
    })
}

fn read_subdevice(
    issues: &mut Issues,
    mut t: Table,
    index: usize,
    joints: &[JointParts],
) -> Option<SubDeviceConfig> {
    let name = t.req_str(issues, "name").map(str::to_string);
    let position: Option<u16> = t.req_int(issues, "position", IntRange::new(0, 65535), "");
    if let Some(position) = position
        && usize::from(position) != index
    {
        let reason = format!(
            "must be {index}: SubDevices are listed in segment order, from 0 (got {position})"
        );
        t.report(issues, "position", reason);
    }
    let vendor_id = t.req_int(issues, "vendor_id", IntRange::new(0, 0xFFFF_FFFF), "");
    let product_code = t.req_int(issues, "product_code", IntRange::new(0, 0xFFFF_FFFF), "");
    let revision = t.req_int(issues, "revision", IntRange::new(0, 0xFFFF_FFFF), "");
    let terminal = match t.req_choice(issues, "kind", &KINDS) {
        Some(kind) => read_terminal(issues, &mut t, kind, joints),
        None => {
            t.accept_rest();
            None
        }
    };
    t.finish(issues);
    Some(SubDeviceConfig {
        name: name?,
        position: position.filter(|p| usize::from(*p) == index)?,
        identity: SubDeviceIdentity {
            vendor_id: vendor_id?,
            product_code: product_code?,
            revision: revision?,
        },
        terminal: terminal?,
    })
}

fn read_terminal(
    issues: &mut Issues,
    t: &mut Table,
    kind: &str,
    joints: &[JointParts],
) -> Option<Terminal> {
    match kind {
        "coupler" => Some(Terminal::Coupler),
        "analog_output" => {
            let channels = read_channels(issues, t, MAX_ANALOG_CHANNELS, |name| {
                let (joint, signal) = joint_signal(name, joints)?;
                match signal {
                    "valve" if joints[joint].actuator_kind == Some(ActuatorKind::PamValve) => {
                        Ok(joint)
                    }
                    "valve" => Err(format!(
                        "joint '{}' has no single valve (`actuator.kind = \"pam_valve\"`)",
                        name_of(joints, joint)
                    )),
                    _ => Err(format!(
                        "an analog output carries \"JOINT.valve\" (got {name:?})"
                    )),
                }
            })?;
            Some(Terminal::AnalogOutput { channels })
        }
        "analog_input" => {
            let channels = read_channels(issues, t, MAX_ANALOG_CHANNELS, |name| {
                analog_input_signal(name, joints)
            })?;
            Some(Terminal::AnalogInput { channels })
        }
        "encoder" => {
            let channels = read_channels(issues, t, MAX_ENCODER_CHANNELS, |name| {
                joint_named(name, joints)
                    .ok_or_else(|| format!("an encoder channel names a joint (got {name:?})"))
            })?;
            Some(Terminal::Encoder { channels })
        }
        "strain_gauge" => {
            let joint = t.req_str(issues, "joint").and_then(|name| {
                let joint = joint_named(name, joints);
                let reason = match joint {
                    None => format!("must name a joint (got {name:?})"),
                    Some(j) if !matches!(joints[j].torque_sensor, Some(Some(_))) => format!(
                        "joint '{name}' has no [joints.torque_sensor] to scale the bridge's reading"
                    ),
                    Some(_) => return joint,
                };
                t.report(issues, "joint", reason);
                None
            });
            let offset_counts = t.opt_int(
                issues,
                "offset_counts",
                IntRange::new(i64::from(i32::MIN), i64::from(i32::MAX)),
                "",
                0,
            );
            let gain = t.req_int(issues, "gain", IntRange::new(-65536, 65536), "");
            if gain == Some(0) {
                t.report(issues, "gain", "must not be 0");
            }
            Some(Terminal::StrainGauge {
                joint: joint?,
                offset_counts: offset_counts?,
                gain: gain.filter(|g| *g != 0)?,
            })
        }
        "digital_input" => {
            let estop_channel = t.maybe_int(issues, "estop_channel", IntRange::new(0, 7), "")?;
            Some(Terminal::DigitalInput { estop_channel })
        }
        _ => unreachable!("kind is one of KINDS"),
    }
}

/// `channels`: a list of 1 to `max` strings, `""` for an unused channel, each other one
/// parsed by `parse` (which says why it refuses one).
fn read_channels<T>(
    issues: &mut Issues,
    t: &mut Table,
    max: usize,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Option<Vec<Option<T>>> {
    let names = t.opt_str_array(issues, "channels")?;
    if !(1..=max).contains(&names.len()) {
        let reason = format!("must list 1 to {max} channels (got {})", names.len());
        t.report(issues, "channels", reason);
        return None;
    }
    let mut channels = Vec::with_capacity(names.len());
    let mut ok = true;
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            channels.push(None);
            continue;
        }
        match parse(name) {
            Ok(value) => channels.push(Some(value)),
            Err(reason) => {
                ok = false;
                t.report(issues, "channels", format!("channel {i}: {reason}"));
            }
        }
    }
    ok.then_some(channels)
}

fn joint_named(name: &str, joints: &[JointParts]) -> Option<usize> {
    joints.iter().position(|j| j.name.as_deref() == Some(name))
}

fn name_of(joints: &[JointParts], joint: usize) -> &str {
    joints[joint].name.as_deref().unwrap_or("?")
}

/// `"JOINT.SIGNAL"` split, the joint found.
fn joint_signal<'n>(name: &'n str, joints: &[JointParts]) -> Result<(usize, &'n str), String> {
    let Some((joint, signal)) = name.split_once('.') else {
        return Err(format!("expected \"JOINT.SIGNAL\" (got {name:?})"));
    };
    let index = joint_named(joint, joints).ok_or_else(|| format!("no joint named '{joint}'"))?;
    Ok((index, signal))
}

fn analog_input_signal(name: &str, joints: &[JointParts]) -> Result<AnalogInputSignal, String> {
    let (joint, signal) = joint_signal(name, joints)?;
    let j = &joints[joint];
    let has = |present: bool, section: &str| {
        if present {
            Ok(())
        } else {
            Err(format!(
                "joint '{}' has no {section} for \"{name}\"",
                name_of(joints, joint)
            ))
        }
    };
    match signal {
        "pressure" => {
            has(
                j.actuator_kind == Some(ActuatorKind::PamValve),
                "single valve (`actuator.kind = \"pam_valve\"`)",
            )?;
            Ok(AnalogInputSignal::Pressure { joint })
        }
        "torque" => {
            has(
                matches!(j.torque_sensor, Some(Some(_))),
                "[joints.torque_sensor]",
            )?;
            Ok(AnalogInputSignal::Torque { joint })
        }
        "cuff" => {
            has(
                matches!(j.cuff_sensor, Some(Some(_))),
                "[joints.cuff_sensor]",
            )?;
            Ok(AnalogInputSignal::Cuff { joint })
        }
        "load_cell_flexor" | "load_cell_extensor" => {
            has(matches!(j.load_cells, Some(Some(_))), "[joints.load_cells]")?;
            let muscle = usize::from(signal == "load_cell_extensor");
            Ok(AnalogInputSignal::LoadCell { joint, muscle })
        }
        _ => Err(format!(
            "an analog input carries JOINT.pressure, .torque, .cuff, .load_cell_flexor or \
             .load_cell_extensor (got {name:?})"
        )),
    }
}

/// Every signal a joint has on exactly one channel: its encoder, its valve and valve
/// feedback, its torque, cuff and load-cell sensors when it has them.
fn check_coverage(
    issues: &mut Issues,
    t: &Table,
    subdevices: Vec<SubDeviceConfig>,
    joints: &[JointParts],
) -> Option<Vec<SubDeviceConfig>> {
    let mut needed: Vec<(String, usize)> = Vec::new();
    for (j, joint) in joints.iter().enumerate() {
        let Some(name) = joint.name.as_deref() else {
            continue;
        };
        needed.push((
            format!("encoder of '{name}'"),
            count_encoder(&subdevices, j),
        ));
        match joint.actuator_kind {
            Some(ActuatorKind::PamValve) => {
                needed.push((format!("{name}.valve"), count_valve(&subdevices, j)));
                let pressure = AnalogInputSignal::Pressure { joint: j };
                needed.push((format!("{name}.pressure"), count(&subdevices, pressure)));
            }
            Some(kind) => {
                let reason = format!(
                    "joint '{name}': a {} actuator is not driven over EtherCAT yet (only \
                     \"pam_valve\")",
                    kind.name()
                );
                t.report(issues, "subdevices", reason);
            }
            None => {}
        }
        if matches!(joint.torque_sensor, Some(Some(_))) {
            let analog = count(&subdevices, AnalogInputSignal::Torque { joint: j });
            let bridge = subdevices
                .iter()
                .filter(|s| matches!(s.terminal, Terminal::StrainGauge { joint, .. } if joint == j))
                .count();
            needed.push((format!("{name}.torque"), analog + bridge));
        }
        if matches!(joint.cuff_sensor, Some(Some(_))) {
            let cuff = AnalogInputSignal::Cuff { joint: j };
            needed.push((format!("{name}.cuff"), count(&subdevices, cuff)));
        }
        if matches!(joint.load_cells, Some(Some(_))) {
            for (muscle, side) in ["flexor", "extensor"].iter().enumerate() {
                let cell = AnalogInputSignal::LoadCell { joint: j, muscle };
                needed.push((format!("{name}.load_cell_{side}"), count(&subdevices, cell)));
            }
        }
    }
    let estops = subdevices
        .iter()
        .filter(|s| {
            matches!(
                s.terminal,
                Terminal::DigitalInput {
                    estop_channel: Some(_)
                }
            )
        })
        .count();
    needed.retain(|(_, n)| *n != 1);
    if estops > 1 {
        needed.push(("the E-stop input".to_string(), estops));
    }
    for (signal, n) in &needed {
        let reason = if *n == 0 {
            format!("no channel carries {signal}")
        } else {
            format!("{signal} is on {n} channels; it must be on one")
        };
        t.report(issues, "subdevices", reason);
    }
    needed.is_empty().then_some(subdevices)
}

/// How many analog input channels of the segment carry `signal`.
fn count(subdevices: &[SubDeviceConfig], signal: AnalogInputSignal) -> usize {
    subdevices
        .iter()
        .map(|s| match &s.terminal {
            Terminal::AnalogInput { channels } => occurrences(channels, signal),
            _ => 0,
        })
        .sum()
}

/// How many encoder channels of the segment count joint `joint`.
fn count_encoder(subdevices: &[SubDeviceConfig], joint: usize) -> usize {
    subdevices
        .iter()
        .map(|s| match &s.terminal {
            Terminal::Encoder { channels } => occurrences(channels, joint),
            _ => 0,
        })
        .sum()
}

/// How many analog output channels of the segment carry joint `joint`'s valve setpoint.
fn count_valve(subdevices: &[SubDeviceConfig], joint: usize) -> usize {
    subdevices
        .iter()
        .map(|s| match &s.terminal {
            Terminal::AnalogOutput { channels } => occurrences(channels, joint),
            _ => 0,
        })
        .sum()
}

fn occurrences<T: PartialEq>(channels: &[Option<T>], wanted: T) -> usize {
    channels
        .iter()
        .filter(|c| c.as_ref() == Some(&wanted))
        .count()
}

//! `exoctl status`: one state sample, in operator units, as text or JSON.
//!
//! The JSON shape is a contract (other tools and tests parse it); the field order below is
//! the order it is printed in. Angles are deg (joint side), pressures MPa, torques N m,
//! times ms or µs as the key says.

use std::fmt::Write as _;
use std::time::{Duration, Instant};

use exo_ipc::{SensorFault, StateSample, StopCause, StopState, SupervisorCheck};
use exo_rig::LawKind;
use serde::Serialize;

use crate::clock::{age_ms, monotonic_ns};
use crate::connection::{Connection, StateSubscriber};
use crate::describe::{ActuatorKind, Describe};
use crate::error::{CtlError, port_error};

/// How long `status` waits for a first sample.
pub const FIRST_SAMPLE_TIMEOUT: Duration = Duration::from_millis(500);

/// `exoctl status --json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatusReport {
    /// Rig name.
    pub rig: String,
    /// Cycle number of the sample.
    pub sequence: u64,
    /// Age of the sample (now - its cycle deadline), ms.
    pub age_ms: f64,
    /// Active control law (`LawKind::name`).
    pub mode: String,
    /// `disabled|enabled|stopping|stopped`.
    pub state: &'static str,
    /// `StopCause::name` of the latest stop (`none` before any).
    pub stop_cause: &'static str,
    /// `exod` or `exo-supervisor`; `None` when no stop happened.
    pub stop_detected_by: Option<&'static str>,
    /// Joint the stop cause names, if any.
    pub stop_joint: Option<String>,
    /// Supervisor check behind a supervisor stop.
    pub supervisor_check: Option<&'static str>,
    /// The control law that faulted, for a `law_fault` stop (`LawKind::name`).
    pub stop_law: Option<String>,
    /// What the bus reported, for a `bus_fault` stop (`frame_lost`, `working_counter`, ...).
    pub stop_bus_fault: Option<&'static str>,
    /// The segment position of the device at fault, for a `bus_fault` stop about one device.
    pub stop_bus_position: Option<u16>,
    /// What was wrong with which sensor, for a `sensor_invalid` stop (`encoder_jump`,
    /// `encoder_vs_drive`, `torque_frozen`, ...).
    #[serde(serialize_with = "sensor_fault_name")]
    pub stop_sensor: Option<SensorFault>,
    /// Supervisor liveness as exod sees it.
    pub supervisor: SupervisorReport,
    /// Loop timing of the sampled cycle.
    #[serde(rename = "loop")]
    pub loop_stats: LoopReport,
    /// Per joint, in rig order.
    pub joints: Vec<JointReport>,
}

/// `supervisor` in [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupervisorReport {
    /// Whether exod requires the supervisor's heartbeat.
    pub required: bool,
    /// Age of the newest heartbeat exod has seen, ms; `None` before the first.
    pub heartbeat_age_ms: Option<f64>,
}

/// `loop` in [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopReport {
    /// Wake-up latency of the sampled cycle, µs.
    pub wake_latency_us: f64,
    /// Compute time of the previous cycle, µs.
    pub compute_us: f64,
    /// Cycles so far that ended after their next deadline.
    pub overruns: u64,
    /// Deadlines skipped so far.
    pub missed_deadlines: u64,
    /// Samples exod dropped so far before IPC.
    pub sample_overflows: u64,
    /// Cycles so far in which the bus delivered no valid image.
    pub bus_errors: u64,
    /// Round trip of the bus's latest exchange, µs; `None` on a bus that does not measure it.
    pub bus_round_trip_us: Option<f64>,
}

/// One entry of `joints` in [`StatusReport`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointReport {
    /// Joint name.
    pub name: String,
    /// `pam_valve` or `torque_drive`.
    pub actuator: ActuatorKind,
    /// Measured position, deg.
    pub q_deg: f64,
    /// Estimated velocity, deg/s.
    pub dq_deg_s: f64,
    /// Reference position, deg.
    pub ref_deg: f64,
    /// Tracking error, reference - measured, deg.
    pub err_deg: f64,
    /// Measured joint torque (0 without a sensor), N m.
    pub torque_nm: f64,
    /// Effort command, in `effort_unit`.
    pub effort: f64,
    /// `MPa` (valve) or `N m` (drive).
    pub effort_unit: &'static str,
    /// Measured valve pressure (0 for a drive), MPa.
    pub pressure_mpa: f64,
    /// Torque the person puts on the joint through the cuff, force times lever (0 without a
    /// cuff sensor), N m in `+q`.
    pub interaction_nm: f64,
    /// Whether the joint has a cuff sensor (the text shows `-` for `interaction` without).
    #[serde(skip)]
    pub has_cuff_sensor: bool,
    /// Pull of the flexor on its load cell (0 without load cells), N.
    pub flexor_force_n: f64,
    /// Pull of the extensor on its load cell (0 without load cells), N.
    pub extensor_force_n: f64,
    /// Whether the muscles have load cells (the text shows `-` for the forces without).
    #[serde(skip)]
    pub has_load_cells: bool,
    /// Nominal pressure `P0` of a pair in effect, the law's or the rig file's (0 for a joint
    /// that is not a pair), MPa.
    pub nominal_pressure_mpa: f64,
    /// The active law's estimate of the person's torque on the joint (0 when it makes none
    /// or is not driving), N m in `+q`.
    pub human_torque_nm: f64,
    /// The joint's compliance as the active law sets it (0 when it sets none or is not
    /// driving), rad/(N m).
    pub compliance_rad_per_nm: f64,
    /// The proportional gain of the active law's outer loop (the fuzzy schedule's under
    /// `fuzzy-zero-force`; 0 when it has none or is not driving), N m per N m.
    pub outer_loop_kp: f64,
}

/// The law name of a sample's `mode` index (`LawKind::ALL` order).
pub fn mode_name(mode: u8) -> String {
    LawKind::ALL
        .get(mode as usize)
        .map_or_else(|| format!("unknown({mode})"), |law| law.name().to_string())
}

/// The name of a stop state, as in the JSON.
pub fn state_name(state: StopState) -> &'static str {
    match state {
        StopState::Disabled => "disabled",
        StopState::Enabled => "enabled",
        StopState::Stopping => "stopping",
        StopState::Stopped => "stopped",
    }
}

/// A sensor fault as its stable name in the JSON.
fn sensor_fault_name<S: serde::Serializer>(
    fault: &Option<SensorFault>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    fault.map(SensorFault::name).serialize(serializer)
}

impl StatusReport {
    /// Builds the report of `sample` at `now_ns` (CLOCK_MONOTONIC).
    ///
    /// # Errors
    /// [`CtlError::JointCountMismatch`] when `describe` and the sample disagree.
    pub fn new(
        rig: &str,
        describe: &Describe,
        sample: &StateSample,
        now_ns: u64,
    ) -> Result<StatusReport, CtlError> {
        describe.check_joint_count(sample.joints().len())?;
        let cause = sample.stop_cause;
        let stopped = cause != StopCause::None;
        let joints = sample
            .joints()
            .iter()
            .zip(&describe.joints)
            .map(|(j, d)| JointReport {
                name: d.name.clone(),
                actuator: d.actuator,
                q_deg: j.q_rad.to_degrees(),
                dq_deg_s: j.dq_rad_s.to_degrees(),
                ref_deg: j.reference_rad.to_degrees(),
                err_deg: j.error_rad.to_degrees(),
                torque_nm: j.torque_nm,
                effort: d.actuator.effort_in_unit(j.effort_command),
                effort_unit: d.actuator.effort_unit(),
                pressure_mpa: j.pressure_pa / 1e6,
                interaction_nm: j.interaction_nm,
                has_cuff_sensor: d.cuff_sensor,
                flexor_force_n: j.muscle_force_n[0],
                extensor_force_n: j.muscle_force_n[1],
                has_load_cells: d.load_cells,
                nominal_pressure_mpa: j.nominal_pressure_pa / 1e6,
                human_torque_nm: j.human_torque_nm,
                compliance_rad_per_nm: j.compliance_rad_per_nm,
                outer_loop_kp: j.outer_loop_kp,
            })
            .collect();
        let stats = &sample.stats;
        Ok(StatusReport {
            rig: rig.to_string(),
            sequence: sample.sequence,
            age_ms: age_ms(now_ns, sample.monotonic_ns),
            mode: mode_name(sample.mode),
            state: state_name(sample.stop_state),
            stop_cause: cause.name(),
            stop_detected_by: stopped.then(|| cause.detected_by()),
            stop_joint: cause.joint().map(|i| describe.joint_name(i)),
            supervisor_check: cause.supervisor_check().map(|c| c.name()),
            stop_law: cause.law().map(|law| mode_name(law as u8)),
            stop_bus_fault: cause.bus_fault().map(|(fault, _)| fault.name()),
            stop_bus_position: cause.bus_fault().and_then(|(_, position)| position),
            stop_sensor: cause.sensor_fault(),
            supervisor: SupervisorReport {
                required: describe.supervisor_required,
                heartbeat_age_ms: (sample.supervisor_heartbeat_ns != 0)
                    .then(|| age_ms(now_ns, sample.supervisor_heartbeat_ns)),
            },
            loop_stats: LoopReport {
                wake_latency_us: stats.wake_latency_ns as f64 / 1e3,
                compute_us: stats.compute_ns as f64 / 1e3,
                overruns: stats.overruns,
                missed_deadlines: stats.missed_deadlines,
                sample_overflows: stats.sample_overflows,
                bus_errors: stats.bus_errors,
                bus_round_trip_us: (stats.bus_round_trip_ns != 0)
                    .then(|| stats.bus_round_trip_ns as f64 / 1e3),
            },
            joints,
        })
    }

    /// The stop line: cause, who detected it, check and joint.
    fn stop_text(&self) -> String {
        let Some(by) = self.stop_detected_by else {
            return "none".to_string();
        };
        let mut text = format!("{} (detected by {by}", self.stop_cause);
        if let Some(check) = self.supervisor_check {
            let _ = write!(text, ", check {check}");
        }
        if let Some(law) = &self.stop_law {
            let _ = write!(text, ", law {law}");
        }
        if let Some(joint) = &self.stop_joint {
            let _ = write!(text, ", joint {joint}");
        }
        if let Some(fault) = self.stop_bus_fault {
            let _ = write!(text, ", bus {fault}");
        }
        if let Some(position) = self.stop_bus_position {
            let _ = write!(text, " at SubDevice {position}");
        }
        if let Some(sensor) = self.stop_sensor {
            let _ = write!(text, ", sensor {}", sensor.name());
        }
        text.push(')');
        if self.stop_law.is_some() {
            text.push_str(": the control law met a non-finite value; its command was not sent");
        }
        if let Some(sensor) = self.stop_sensor {
            let _ = write!(text, ": {}", sensor.explanation());
        }
        let following = SupervisorCheck::FollowingError.name();
        if self.stop_cause == (StopCause::FollowingError { joint: 0 }).name()
            || self.supervisor_check == Some(following)
        {
            text.push_str(
                ": the joint did not follow its reference (further behind than its \
                 max_following_error_deg, or its angle reading stood still while the \
                 reference moved); check its encoder and its drive before a reset",
            );
        }
        text
    }

    /// The human-readable status; `wake_p99_us` adds `watch`'s rolling percentile.
    pub fn render(&self, wake_p99_us: Option<f64>) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "rig         {}  (sample {}, {:.1} ms old)",
            self.rig, self.sequence, self.age_ms
        );
        let _ = writeln!(out, "mode        {}", self.mode);
        let _ = writeln!(out, "state       {}", self.state);
        let _ = writeln!(out, "stop cause  {}", self.stop_text());
        let l = &self.loop_stats;
        let p99 = wake_p99_us.map_or_else(String::new, |p| format!(" (p99 1 s {p:.1} us)"));
        let _ = writeln!(
            out,
            "loop        wake {:.1} us{p99}  compute {:.1} us  overruns {}  missed {}  \
             sample overflows {}",
            l.wake_latency_us, l.compute_us, l.overruns, l.missed_deadlines, l.sample_overflows
        );
        let round_trip = l
            .bus_round_trip_us
            .map_or_else(String::new, |us| format!("  round trip {us:.1} us"));
        let _ = writeln!(out, "bus         errors {}{round_trip}", l.bus_errors);
        let required = if self.supervisor.required {
            "required"
        } else {
            "not required"
        };
        let heartbeat = self
            .supervisor
            .heartbeat_age_ms
            .map_or_else(|| "never".to_string(), |age| format!("{age:.1} ms ago"));
        let _ = writeln!(out, "supervisor  {required}, last heartbeat {heartbeat}");
        let _ = writeln!(
            out,
            "{:<12} {:>9} {:>9} {:>8} {:>10}  {:<20} {:<16} {:<12} {:<18} law",
            "joint",
            "q deg",
            "ref deg",
            "err deg",
            "dq deg/s",
            "measured",
            "effort cmd",
            "interaction",
            "muscles flex/ext"
        );
        // A law that follows the person has no reference to be off from: "-", not a
        // tracking error of the last trajectory (the JSON keeps the numbers).
        let tracks = LawKind::from_name(&self.mode).is_none_or(LawKind::tracks_reference);
        for j in &self.joints {
            let (reference, error) = if tracks {
                (format!("{:.2}", j.ref_deg), format!("{:+.2}", j.err_deg))
            } else {
                ("-".into(), "-".into())
            };
            let measured = match j.actuator {
                ActuatorKind::PamValve => format!("p {:.3} MPa", j.pressure_mpa),
                ActuatorKind::PamPair => format!("dp {:+.3} MPa", j.pressure_mpa),
                ActuatorKind::TorqueDrive => format!("torque {:.2} N m", j.torque_nm),
            };
            let effort = format!("{:.3} {}", j.effort, j.effort_unit);
            // A sensor the joint does not have reads "-", not a zero.
            let interaction = if j.has_cuff_sensor {
                format!("{:+.2} N m", j.interaction_nm)
            } else {
                "-".into()
            };
            let muscles = if j.has_load_cells {
                format!("{:.1}/{:.1} N", j.flexor_force_n, j.extensor_force_n)
            } else {
                "-".into()
            };
            // What the law estimated and set, only where it says something.
            let mut law = Vec::new();
            if j.human_torque_nm != 0.0 {
                law.push(format!("human {:+.2} N m", j.human_torque_nm));
            }
            if j.compliance_rad_per_nm != 0.0 {
                law.push(format!("compliance {:.4} rad/N m", j.compliance_rad_per_nm));
            }
            if j.outer_loop_kp != 0.0 {
                law.push(format!("kp {:.2}", j.outer_loop_kp));
            }
            let law = law.join("  ");
            let row = format!(
                "{:<12} {:>9.2} {:>9} {:>8} {:>10.2}  {:<20} {:<16} {:<12} {:<18} {law}",
                j.name,
                j.q_deg,
                reference,
                error,
                j.dq_deg_s,
                measured,
                effort,
                interaction,
                muscles
            );
            let _ = writeln!(out, "{}", row.trim_end());
        }
        out
    }
}

/// Waits up to `timeout` for a sample and returns the newest one there is.
///
/// # Errors
/// [`exo_ipc::IpcError::NotRunning`] when none arrives, receive failures.
pub fn newest_sample(
    connection: &Connection,
    subscriber: &StateSubscriber,
    timeout: Duration,
) -> Result<StateSample, CtlError> {
    let service = exo_ipc::services::service_name(connection.rig(), "state");
    let deadline = Instant::now() + timeout;
    loop {
        let mut newest = None;
        while let Some(sample) = subscriber
            .receive()
            .map_err(|e| port_error(&service, "cannot receive", e))?
        {
            newest = Some(*sample);
        }
        if let Some(sample) = newest {
            return Ok(sample);
        }
        if Instant::now() >= deadline {
            return Err(CtlError::Ipc(exo_ipc::IpcError::NotRunning {
                rig: connection.rig().to_string(),
            }));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// `exoctl status [--json]`: the text to print.
///
/// # Errors
/// Not running, IPC failures, a Describe that does not match the samples.
pub fn status(connection: &Connection, json: bool) -> Result<String, CtlError> {
    // NOTE: the state first, so a rig that is not running is reported as such (exit 3)
    // rather than as a command service that does not answer.
    let subscriber = connection.subscribe_state()?;
    let sample = newest_sample(connection, &subscriber, FIRST_SAMPLE_TIMEOUT)?;
    let describe = connection.describe()?;
    let report = StatusReport::new(connection.rig(), &describe, &sample, monotonic_ns())?;
    if json {
        // NOTE: serializing plain structs of numbers and strings cannot fail.
        Ok(serde_json::to_string(&report).unwrap_or_default() + "\n")
    } else {
        Ok(report.render(None))
    }
}

#[cfg(test)]
mod tests {
    use exo_ipc::{JointSample, SupervisorCheck};

    use super::*;

    fn elbow_and_wrist() -> Describe {
        Describe::parse(
            r#"{"rig":"r","period_us":1000,"laws":["pid"],"supervisor_required":true,
            "joints":[{"name":"elbow","actuator":"pam_valve"},
                      {"name":"wrist","actuator":"torque_drive","cuff_sensor":true}]}"#,
        )
        .unwrap()
    }

    fn sample() -> StateSample {
        let mut s = StateSample {
            joint_count: 2,
            sequence: 41,
            monotonic_ns: 9_000_000_000,
            stop_state: StopState::Stopped,
            stop_cause: StopCause::JointLimit { joint: 1 },
            supervisor_heartbeat_ns: 8_950_000_000,
            ..StateSample::default()
        };
        s.stats.wake_latency_ns = 41_500;
        s.joints[0] = JointSample {
            q_rad: std::f64::consts::FRAC_PI_4,
            pressure_pa: 112_000.0,
            effort_command: 150_000.0,
            ..JointSample::default()
        };
        s.joints[1] = JointSample {
            torque_nm: 2.0,
            effort_command: -1.5,
            interaction_nm: -3.25,
            ..JointSample::default()
        };
        s
    }

    /// The hip of the gait rig: a pair with load cells, under a law that estimates the
    /// person's torque and sets a compliance and a nominal pressure.
    fn hip() -> (Describe, StateSample) {
        let describe = Describe::parse(
            r#"{"rig":"gait","period_us":5000,"laws":["pid"],"supervisor_required":false,
            "joints":[{"name":"hip","actuator":"pam_pair","load_cells":true}]}"#,
        )
        .unwrap();
        let mut s = StateSample {
            joint_count: 1,
            stop_state: StopState::Enabled,
            ..StateSample::default()
        };
        s.joints[0] = JointSample {
            pressure_pa: 20_000.0,
            effort_command: 25_000.0,
            muscle_force_n: [412.5, 98.6],
            nominal_pressure_pa: 300_000.0,
            human_torque_nm: 1.25,
            compliance_rad_per_nm: 0.05,
            ..JointSample::default()
        };
        (describe, s)
    }

    #[test]
    fn a_law_that_follows_the_person_shows_no_reference_or_error() {
        let (describe, mut s) = hip();
        s.joints[0].reference_rad = 0.5;
        s.joints[0].error_rad = 0.25;
        let row = |s: &StateSample| {
            StatusReport::new("gait", &describe, s, 0)
                .unwrap()
                .render(None)
                .lines()
                .find(|l| l.starts_with("hip"))
                .expect("hip row")
                .to_string()
        };
        assert!(
            row(&s).starts_with("hip               0.00     28.65   +14.32"),
            "{}",
            row(&s)
        );
        s.mode = LawKind::ALL
            .iter()
            .position(|law| *law == LawKind::FuzzyZeroForce)
            .unwrap() as u8;
        assert!(
            row(&s).starts_with("hip               0.00         -        -"),
            "{}",
            row(&s)
        );
        let report = StatusReport::new("gait", &describe, &s, 0).unwrap();
        assert_eq!(
            report.joints[0].err_deg,
            0.25_f64.to_degrees(),
            "the JSON keeps it"
        );
    }

    #[test]
    fn muscle_forces_and_the_laws_report_end_the_row() {
        let (describe, mut s) = hip();
        let r = StatusReport::new("gait", &describe, &s, 0).unwrap();
        let hip = &r.joints[0];
        assert_eq!((hip.flexor_force_n, hip.extensor_force_n), (412.5, 98.6));
        assert_eq!(hip.nominal_pressure_mpa, 0.3);
        assert_eq!(hip.human_torque_nm, 1.25);
        assert_eq!(hip.compliance_rad_per_nm, 0.05);
        let text = r.render(None);
        assert!(
            text.contains("effort cmd       interaction  muscles flex/ext   law\n"),
            "{text}"
        );
        let row = text
            .lines()
            .find(|l| l.starts_with("hip"))
            .expect("hip row");
        assert!(
            row.ends_with(
                "dp +0.020 MPa        0.025 MPa        -            412.5/98.6 N       \
                 human +1.25 N m  compliance 0.0500 rad/N m"
            ),
            "{row:?}"
        );
        // A law that estimates nothing and sets nothing shows nothing of it.
        s.joints[0].human_torque_nm = 0.0;
        s.joints[0].compliance_rad_per_nm = 0.0;
        let row = StatusReport::new("gait", &describe, &s, 0)
            .unwrap()
            .render(None)
            .lines()
            .find(|l| l.starts_with("hip"))
            .expect("hip row")
            .to_string();
        assert!(row.ends_with("-            412.5/98.6 N"), "{row:?}");
        s.joints[0].compliance_rad_per_nm = 0.125;
        let text = StatusReport::new("gait", &describe, &s, 0)
            .unwrap()
            .render(None);
        assert!(
            text.contains("412.5/98.6 N       compliance 0.1250 rad/N m\n"),
            "{text}"
        );
    }

    #[test]
    fn report_converts_units_and_names_the_stop() {
        let r = StatusReport::new("r", &elbow_and_wrist(), &sample(), 9_000_500_000).unwrap();
        assert_eq!(r.age_ms, 0.5);
        assert_eq!(r.mode, "pid");
        assert_eq!(r.state, "stopped");
        assert_eq!(r.stop_cause, "joint_limit");
        assert_eq!(r.stop_detected_by, Some("exod"));
        assert_eq!(r.stop_joint.as_deref(), Some("wrist"));
        assert_eq!(r.supervisor_check, None);
        assert_eq!(r.supervisor.heartbeat_age_ms, Some(50.5));
        assert_eq!(r.loop_stats.wake_latency_us, 41.5);
        assert!((r.joints[0].q_deg - 45.0).abs() < 1e-12);
        assert_eq!(r.joints[0].pressure_mpa, 0.112);
        assert_eq!(r.joints[0].effort, 0.15);
        assert_eq!(r.joints[0].effort_unit, "MPa");
        assert_eq!(r.joints[1].effort, -1.5);
        assert_eq!(r.joints[1].effort_unit, "N m");
        let text = r.render(None);
        assert!(
            text.contains("joint_limit (detected by exod, joint wrist)"),
            "{text}"
        );
        assert!(text.contains("torque 2.00 N m"), "{text}");
        assert!(text.contains("p 0.112 MPa"), "{text}");
        // The person's torque through the cuff, and the muscles' pulls, end each joint's
        // row; a sensor the joint lacks reads "-".
        assert_eq!(r.joints[0].interaction_nm, 0.0);
        assert_eq!(r.joints[1].interaction_nm, -3.25);
        let wrist = text
            .lines()
            .find(|l| l.starts_with("wrist"))
            .expect("wrist row");
        assert!(
            wrist.ends_with("-1.500 N m       -3.25 N m    -"),
            "{wrist:?}"
        );
        let elbow = text
            .lines()
            .find(|l| l.starts_with("elbow"))
            .expect("elbow row");
        assert!(
            elbow.ends_with("0.150 MPa        -            -"),
            "{elbow:?}"
        );
        assert!(
            text.contains("effort cmd       interaction  muscles flex/ext   law\n"),
            "{text}"
        );
    }

    #[test]
    fn supervisor_stop_and_no_heartbeat() {
        let mut s = sample();
        s.stop_cause = StopCause::Supervisor {
            check: SupervisorCheck::SequenceGap,
            joint: u8::MAX,
        };
        s.supervisor_heartbeat_ns = 0;
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        assert_eq!(r.stop_detected_by, Some("exo-supervisor"));
        assert_eq!(r.supervisor_check, Some("sequence_gap"));
        assert_eq!(r.stop_joint, None);
        assert_eq!(r.supervisor.heartbeat_age_ms, None);
        assert!(r.render(None).contains("last heartbeat never"));
    }

    #[test]
    fn a_bus_fault_names_the_fault_and_the_subdevice() {
        let mut s = sample();
        s.stop_cause = StopCause::BusFault {
            fault: exo_ipc::BusFault::NotOperational,
            position: 3,
        };
        s.stats.bus_errors = 3;
        s.stats.bus_round_trip_ns = 86_500;
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        assert_eq!(r.stop_cause, "bus_fault");
        assert_eq!(r.stop_bus_fault, Some("not_operational"));
        assert_eq!(r.stop_bus_position, Some(3));
        let text = r.render(None);
        assert!(
            text.contains("bus_fault (detected by exod, bus not_operational at SubDevice 3)"),
            "{text}"
        );
        assert!(
            text.contains("bus         errors 3  round trip 86.5 us"),
            "{text}"
        );
    }

    #[test]
    fn law_fault_names_the_law_and_the_joint() {
        let mut s = sample();
        // ann-ukf, on the elbow.
        s.stop_cause = StopCause::LawFault { law: 1, joint: 0 };
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        assert_eq!(r.stop_cause, "law_fault");
        assert_eq!(r.stop_detected_by, Some("exod"));
        assert_eq!(r.stop_law.as_deref(), Some("ann-ukf"));
        assert_eq!(r.stop_joint.as_deref(), Some("elbow"));
        assert_eq!(r.supervisor_check, None);
        let text = r.render(None);
        assert!(
            text.contains(
                "law_fault (detected by exod, law ann-ukf, joint elbow): the control law met a \
                 non-finite value; its command was not sent"
            ),
            "{text}"
        );
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["stop_law"], "ann-ukf");
        // A law that cannot tell the joint.
        s.stop_cause = StopCause::LawFault {
            law: 0,
            joint: u8::MAX,
        };
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        assert_eq!(r.stop_joint, None);
        assert!(
            r.render(None)
                .contains("law_fault (detected by exod, law pid):"),
            "{}",
            r.render(None)
        );
    }

    #[test]
    fn a_following_error_or_a_lying_sensor_says_what_to_check() {
        let mut s = sample();
        s.stop_cause = StopCause::FollowingError { joint: 1 };
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        assert_eq!(r.stop_joint.as_deref(), Some("wrist"));
        let text = r.render(None);
        assert!(
            text.contains(
                "following_error (detected by exod, joint wrist): the joint did not follow its \
                 reference"
            ),
            "{text}"
        );
        assert!(text.contains("check its encoder and its drive"), "{text}");
        s.stop_cause = StopCause::SensorInvalid {
            joint: 0,
            sensor: SensorFault::EncoderVsDrive,
        };
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        let text = r.render(None);
        assert!(
            text.contains(
                "sensor_invalid (detected by exod, joint elbow, sensor encoder_vs_drive): the \
                 joint encoder and the drive's own position moved apart"
            ),
            "{text}"
        );
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["stop_sensor"], "encoder_vs_drive");
        // The supervisor's own following check says the same.
        s.stop_cause = StopCause::Supervisor {
            check: SupervisorCheck::FollowingError,
            joint: 0,
        };
        let text = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000)
            .unwrap()
            .render(None);
        assert!(
            text.contains(
                "supervisor (detected by exo-supervisor, check following_error, joint elbow): \
                 the joint did not follow its reference"
            ),
            "{text}"
        );
    }

    #[test]
    fn json_shape_is_the_documented_one() {
        let mut s = sample();
        s.stop_cause = StopCause::None;
        let r = StatusReport::new("r", &elbow_and_wrist(), &s, 9_000_000_000).unwrap();
        let v = serde_json::to_value(&r).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut expected = [
            "rig",
            "sequence",
            "age_ms",
            "mode",
            "state",
            "stop_cause",
            "stop_detected_by",
            "stop_joint",
            "supervisor_check",
            "stop_law",
            "stop_bus_fault",
            "stop_bus_position",
            "stop_sensor",
            "supervisor",
            "loop",
            "joints",
        ];
        let mut sorted = keys.clone();
        sorted.sort_unstable();
        expected.sort_unstable();
        assert_eq!(sorted, expected);
        assert!(v["stop_detected_by"].is_null());
        assert!(v["stop_law"].is_null());
        assert_eq!(v["joints"][0]["actuator"], "pam_valve");
        assert_eq!(v["joints"][1]["actuator"], "torque_drive");
        assert_eq!(
            v["loop"].as_object().unwrap().len(),
            7,
            "wake_latency_us, compute_us, overruns, missed_deadlines, sample_overflows, \
             bus_errors, bus_round_trip_us"
        );
    }

    #[test]
    fn joint_count_must_match() {
        let mut s = sample();
        s.joint_count = 1;
        assert!(matches!(
            StatusReport::new("r", &elbow_and_wrist(), &s, 0),
            Err(CtlError::JointCountMismatch {
                described: 2,
                sampled: 1
            })
        ));
    }

    #[test]
    fn unknown_mode_index_is_shown_not_hidden() {
        assert_eq!(mode_name(0), "pid");
        assert_eq!(mode_name(12), "weight-support-ffcm");
        assert_eq!(mode_name(13), "impedance-aan");
        assert_eq!(mode_name(14), "unknown(14)");
    }
}

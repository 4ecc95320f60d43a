//! `exoctl record`: every state sample as one CSV row, without gaps.
//!
//! The state service holds [`exo_ipc::services::STATE_BUFFER`] samples per subscriber (2 s at
//! 1 kHz); polling every [`POLL`] drains it long before it can overflow. Should it overflow
//! anyway (the machine stalled exoctl for seconds), the sequence jumps and the recording
//! stops with an error rather than silently leaving a hole in the data.
//!
//! Length is counted in rig time: `--for 10s` at a 1 ms period is exactly 10 000 rows,
//! however late exoctl itself runs.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use exo_ipc::services::service_name;
use exo_ipc::{IpcError, StateSample};

use crate::connection::Connection;
use crate::describe::{ActuatorKind, Describe};
use crate::error::{CtlError, port_error};
use crate::status::{mode_name, state_name};

/// How often the subscriber is drained.
pub const POLL: Duration = Duration::from_millis(10);
/// No sample for this long means exod is gone.
pub const SILENCE_LIMIT: Duration = Duration::from_secs(1);

/// The per-joint columns of layout v4, in the order they follow the interaction torques:
/// the load cells' pulls, the pair's nominal pressure and the active law's report.
const LAW_AND_LOAD_CELL_COLUMNS: [&str; 5] = [
    "flexor_force_n",
    "extensor_force_n",
    "nominal_pressure_mpa",
    "human_torque_nm",
    "compliance_rad_per_nm",
];

/// The CSV header for `describe`'s joints, without the line end. The interaction torques
/// (`<joint>.interaction_nm`, the person's torque through the cuff) come after every other
/// column, so that the columns older readers index by position keep their place; after them,
/// for the same reason, each joint's muscle pulls, nominal pressure and law report
/// ([`LAW_AND_LOAD_CELL_COLUMNS`]), then each joint's outer-loop gain.
pub fn header(describe: &Describe) -> String {
    let mut columns: Vec<String> = ["sequence", "t_s", "mode", "state", "stop_cause"]
        .map(String::from)
        .into();
    for joint in &describe.joints {
        let j = &joint.name;
        for channel in ["q_deg", "dq_deg_s", "ref_deg", "err_deg", "torque_nm"] {
            columns.push(format!("{j}.{channel}"));
        }
        match joint.actuator {
            ActuatorKind::PamValve => {
                columns.push(format!("{j}.valve_setpoint_mpa"));
                columns.push(format!("{j}.pressure_mpa"));
            }
            // The pair's effort and feedback are the flexor-minus-extensor difference.
            ActuatorKind::PamPair => {
                columns.push(format!("{j}.pressure_difference_cmd_mpa"));
                columns.push(format!("{j}.pressure_difference_mpa"));
            }
            ActuatorKind::TorqueDrive => columns.push(format!("{j}.torque_cmd_nm")),
        }
    }
    columns.extend(
        [
            "wake_latency_us",
            "compute_us",
            "overruns",
            "sample_overflows",
            "supervisor_heartbeat_age_ms",
        ]
        .map(String::from),
    );
    for joint in &describe.joints {
        columns.push(format!("{}.interaction_nm", joint.name));
    }
    for joint in &describe.joints {
        for channel in LAW_AND_LOAD_CELL_COLUMNS {
            columns.push(format!("{}.{channel}", joint.name));
        }
    }
    // Layout v6, last for the same reason.
    for joint in &describe.joints {
        columns.push(format!("{}.outer_loop_kp", joint.name));
    }
    columns.join(",")
}

/// Why [`Recorder::push`] refused a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Discontinuity {
    /// Samples `after + 1 ..= next - 1` are missing.
    Gap {
        /// Last sequence written.
        after: u64,
        /// Sequence received.
        next: u64,
    },
    /// The sequence went backwards (a new exod).
    Restart {
        /// Last sequence written.
        after: u64,
        /// Sequence received.
        next: u64,
    },
}

/// Writes rows and checks that they are contiguous.
pub struct Recorder<W: Write> {
    out: W,
    actuators: Vec<ActuatorKind>,
    first: Option<(u64, u64)>,
    last_sequence: Option<u64>,
    rows: u64,
    line: String,
}

impl<W: Write> Recorder<W> {
    /// Writes the header to `out`.
    ///
    /// # Errors
    /// Writing fails.
    pub fn new(mut out: W, describe: &Describe) -> std::io::Result<Recorder<W>> {
        writeln!(out, "{}", header(describe))?;
        Ok(Recorder {
            out,
            actuators: describe.joints.iter().map(|j| j.actuator).collect(),
            first: None,
            last_sequence: None,
            rows: 0,
            line: String::with_capacity(512),
        })
    }

    /// Data rows written.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// First and last sequence written.
    pub fn span(&self) -> Option<(u64, u64)> {
        Some((self.first?.0, self.last_sequence?))
    }

    /// Appends `sample` as a row, unless it does not follow the previous one.
    ///
    /// # Errors
    /// `Ok(Err(_))` for a discontinuity (nothing written), `Err(_)` when writing fails.
    pub fn push(&mut self, sample: &StateSample) -> std::io::Result<Result<(), Discontinuity>> {
        use std::fmt::Write as _;
        if let Some(after) = self.last_sequence {
            let next = sample.sequence;
            if next <= after {
                return Ok(Err(Discontinuity::Restart { after, next }));
            }
            if next != after + 1 {
                return Ok(Err(Discontinuity::Gap { after, next }));
            }
        }
        let (_, t0_ns) = *self
            .first
            .get_or_insert((sample.sequence, sample.monotonic_ns));
        let t_s = (sample.monotonic_ns as i128 - t0_ns as i128) as f64 / 1e9;
        let line = &mut self.line;
        line.clear();
        let _ = write!(
            line,
            "{},{},{},{},{}",
            sample.sequence,
            t_s,
            mode_name(sample.mode),
            state_name(sample.stop_state),
            sample.stop_cause.name()
        );
        for (j, actuator) in sample.joints().iter().zip(&self.actuators) {
            let _ = write!(
                line,
                ",{},{},{},{},{}",
                j.q_rad.to_degrees(),
                j.dq_rad_s.to_degrees(),
                j.reference_rad.to_degrees(),
                j.error_rad.to_degrees(),
                j.torque_nm
            );
            match actuator {
                ActuatorKind::PamValve | ActuatorKind::PamPair => {
                    let _ = write!(line, ",{},{}", j.effort_command / 1e6, j.pressure_pa / 1e6);
                }
                ActuatorKind::TorqueDrive => {
                    let _ = write!(line, ",{}", j.effort_command);
                }
            }
        }
        let s = &sample.stats;
        let _ = write!(
            line,
            ",{},{},{},{},",
            s.wake_latency_ns as f64 / 1e3,
            s.compute_ns as f64 / 1e3,
            s.overruns,
            s.sample_overflows
        );
        // Age at this cycle of the newest heartbeat exod had seen; empty before the first.
        if sample.supervisor_heartbeat_ns != 0 {
            let age_ns = sample
                .monotonic_ns
                .saturating_sub(sample.supervisor_heartbeat_ns);
            let _ = write!(line, "{}", age_ns as f64 / 1e6);
        }
        for j in sample.joints().iter().take(self.actuators.len()) {
            let _ = write!(line, ",{}", j.interaction_nm);
        }
        for j in sample.joints().iter().take(self.actuators.len()) {
            let _ = write!(
                line,
                ",{},{},{},{},{}",
                j.muscle_force_n[0],
                j.muscle_force_n[1],
                j.nominal_pressure_pa / 1e6,
                j.human_torque_nm,
                j.compliance_rad_per_nm
            );
        }
        for j in sample.joints().iter().take(self.actuators.len()) {
            let _ = write!(line, ",{}", j.outer_loop_kp);
        }
        line.push('\n');
        self.out.write_all(line.as_bytes())?;
        self.last_sequence = Some(sample.sequence);
        self.rows += 1;
        Ok(Ok(()))
    }

    /// Flushes what was written.
    ///
    /// # Errors
    /// Writing fails.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// How a recording ended without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// The requested number of rows was written.
    Complete,
    /// SIGINT or SIGTERM.
    Interrupted,
}

/// The summary printed at the end.
pub fn summary(path: &Path, rows: u64, span: Option<(u64, u64)>, ending: Ending) -> String {
    let how = match ending {
        Ending::Complete => "",
        Ending::Interrupted => " (interrupted)",
    };
    match span {
        Some((first, last)) => format!(
            "{rows} rows written to {}{how}, sequence {first} to {last}\n",
            path.display()
        ),
        None => format!("0 rows written to {}{how}\n", path.display()),
    }
}

/// `exoctl record --out FILE [--for DURATION]`; `duration_ns` `None` records until Ctrl-C.
///
/// # Errors
/// File errors, IPC failures, a gap in the sequence (after flushing), exod disappearing.
pub fn record(
    connection: &Connection,
    out: &Path,
    duration_ns: Option<u64>,
) -> Result<String, CtlError> {
    let describe = connection.describe()?;
    let target_rows = match duration_ns {
        Some(ns) => {
            let rows = describe.cycles_in(ns);
            if rows == 0 {
                return Err(CtlError::BadArgument {
                    what: "--for",
                    value: format!("{} ms", ns as f64 / 1e6),
                    reason: "shorter than one control period",
                });
            }
            Some(rows)
        }
        None => None,
    };
    let file_error = |source| CtlError::File {
        path: out.to_path_buf(),
        source,
    };
    let file = File::create(out).map_err(file_error)?;
    let mut recorder = Recorder::new(BufWriter::new(file), &describe).map_err(file_error)?;
    let subscriber = connection.subscribe_state()?;
    let service = service_name(connection.rig(), "state");
    let result = drain_into(
        connection,
        &subscriber,
        &service,
        &describe,
        &mut recorder,
        target_rows,
        out,
    );
    // NOTE: flush before reporting anything, so that whatever went wrong, the rows received
    // so far are on disk.
    recorder.flush().map_err(file_error)?;
    let ending = result?;
    Ok(summary(out, recorder.rows(), recorder.span(), ending))
}

fn drain_into<W: Write>(
    connection: &Connection,
    subscriber: &crate::connection::StateSubscriber,
    service: &str,
    describe: &Describe,
    recorder: &mut Recorder<W>,
    target_rows: Option<u64>,
    path: &Path,
) -> Result<Ending, CtlError> {
    let file_error = |source| CtlError::File {
        path: path.to_path_buf(),
        source,
    };
    let mut last_sample_at = Instant::now();
    let mut joints_checked = false;
    loop {
        if target_rows.is_some_and(|n| recorder.rows() >= n) {
            return Ok(Ending::Complete);
        }
        if !connection.wait(POLL) {
            return Ok(Ending::Interrupted);
        }
        let mut received = false;
        while let Some(sample) = subscriber
            .receive()
            .map_err(|e| port_error(service, "cannot receive", e))?
        {
            received = true;
            if !joints_checked {
                describe.check_joint_count(sample.joints().len())?;
                joints_checked = true;
            }
            match recorder.push(&sample).map_err(file_error)? {
                Ok(()) => {}
                Err(Discontinuity::Gap { after, next }) => {
                    return Err(CtlError::LostSamples {
                        path: PathBuf::from(path),
                        lost: next - after - 1,
                        after,
                        next,
                        rows: recorder.rows(),
                    });
                }
                Err(Discontinuity::Restart { after, next }) => {
                    return Err(CtlError::SequenceRestarted {
                        path: PathBuf::from(path),
                        after,
                        next,
                        rows: recorder.rows(),
                    });
                }
            }
            if target_rows.is_some_and(|n| recorder.rows() >= n) {
                return Ok(Ending::Complete);
            }
        }
        if received {
            last_sample_at = Instant::now();
        } else if last_sample_at.elapsed() > SILENCE_LIMIT {
            return Err(CtlError::Ipc(IpcError::NotRunning {
                rig: connection.rig().to_string(),
            }));
        }
    }
}

#[cfg(test)]
mod tests {
    use exo_ipc::{JointSample, StopCause, StopState};

    use super::*;

    fn describe() -> Describe {
        Describe::parse(
            r#"{"rig":"r","period_us":1000,"laws":["pid"],"supervisor_required":false,
            "joints":[{"name":"elbow","actuator":"pam_valve"},{"name":"wrist","actuator":"torque_drive"}]}"#,
        )
        .unwrap()
    }

    fn sample(sequence: u64) -> StateSample {
        let mut s = StateSample {
            joint_count: 2,
            sequence,
            monotonic_ns: 5_000_000_000 + sequence * 1_000_000,
            stop_state: StopState::Enabled,
            stop_cause: StopCause::None,
            ..StateSample::default()
        };
        s.joints[0] = JointSample {
            q_rad: std::f64::consts::PI,
            effort_command: 200_000.0,
            pressure_pa: 150_000.0,
            ..JointSample::default()
        };
        s.joints[1].effort_command = 1.25;
        s.joints[1].interaction_nm = -0.75;
        s.stats.wake_latency_ns = 12_500;
        s.stats.compute_ns = 3_000;
        s.stats.overruns = 2;
        s
    }

    #[test]
    fn header_names_every_channel_with_its_unit() {
        assert_eq!(
            header(&describe()),
            "sequence,t_s,mode,state,stop_cause,\
             elbow.q_deg,elbow.dq_deg_s,elbow.ref_deg,elbow.err_deg,elbow.torque_nm,\
             elbow.valve_setpoint_mpa,elbow.pressure_mpa,\
             wrist.q_deg,wrist.dq_deg_s,wrist.ref_deg,wrist.err_deg,wrist.torque_nm,\
             wrist.torque_cmd_nm,\
             wake_latency_us,compute_us,overruns,sample_overflows,supervisor_heartbeat_age_ms,\
             elbow.interaction_nm,wrist.interaction_nm,\
             elbow.flexor_force_n,elbow.extensor_force_n,elbow.nominal_pressure_mpa,\
             elbow.human_torque_nm,elbow.compliance_rad_per_nm,\
             wrist.flexor_force_n,wrist.extensor_force_n,wrist.nominal_pressure_mpa,\
             wrist.human_torque_nm,wrist.compliance_rad_per_nm,\
             elbow.outer_loop_kp,wrist.outer_loop_kp"
        );
    }

    #[test]
    fn rows_carry_converted_values_and_time_from_the_first_sample() {
        let mut r = Recorder::new(Vec::new(), &describe()).unwrap();
        r.push(&sample(7)).unwrap().unwrap();
        r.push(&sample(8)).unwrap().unwrap();
        let text = String::from_utf8(r.out.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[1],
            "7,0,pid,enabled,none,180,0,0,0,0,0.2,0.15,0,0,0,0,0,1.25,12.5,3,2,0,,0,-0.75,\
             0,0,0,0,0,0,0,0,0,0,0,0"
        );
        assert!(lines[2].starts_with("8,0.001,"), "{}", lines[2]);
        let columns = lines[0].split(',').count();
        assert!(lines[1..].iter().all(|l| l.split(',').count() == columns));
        assert_eq!(r.rows(), 2);
        assert_eq!(r.span(), Some((7, 8)));
    }

    #[test]
    fn a_pairs_pulls_nominal_pressure_and_law_report_follow_the_interaction_torques() {
        let describe = Describe::parse(
            r#"{"rig":"gait","period_us":5000,"laws":["pid"],"supervisor_required":false,
            "joints":[{"name":"hip","actuator":"pam_pair"},{"name":"knee","actuator":"pam_pair"}]}"#,
        )
        .unwrap();
        let head = header(&describe);
        assert!(
            head.ends_with(
                "supervisor_heartbeat_age_ms,hip.interaction_nm,knee.interaction_nm,\
                 hip.flexor_force_n,hip.extensor_force_n,hip.nominal_pressure_mpa,\
                 hip.human_torque_nm,hip.compliance_rad_per_nm,\
                 knee.flexor_force_n,knee.extensor_force_n,knee.nominal_pressure_mpa,\
                 knee.human_torque_nm,knee.compliance_rad_per_nm,\
                 hip.outer_loop_kp,knee.outer_loop_kp"
            ),
            "{head}"
        );
        let mut s = sample(3);
        s.joints[0] = JointSample {
            muscle_force_n: [412.45, 98.55],
            nominal_pressure_pa: 300_000.0,
            human_torque_nm: 1.5,
            compliance_rad_per_nm: 0.05,
            outer_loop_kp: 7.5,
            ..JointSample::default()
        };
        // The knee at the rig file's P0 under a law that reports nothing.
        s.joints[1] = JointSample {
            muscle_force_n: [120.45, 130.67],
            nominal_pressure_pa: 250_000.0,
            ..JointSample::default()
        };
        let mut r = Recorder::new(Vec::new(), &describe).unwrap();
        r.push(&s).unwrap().unwrap();
        let text = String::from_utf8(r.out.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let row: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(row.len(), lines[0].split(',').count());
        assert_eq!(
            row[row.len() - 14..],
            [
                "0", "0", // interaction
                "412.45", "98.55", "0.3", "1.5", "0.05", // hip
                "120.45", "130.67", "0.25", "0", "0", // knee
                "7.5", "0", // outer-loop gains
            ]
        );
    }

    #[test]
    fn a_gap_or_a_restart_is_refused_and_nothing_is_written() {
        let mut r = Recorder::new(Vec::new(), &describe()).unwrap();
        r.push(&sample(10)).unwrap().unwrap();
        assert_eq!(
            r.push(&sample(14)).unwrap(),
            Err(Discontinuity::Gap {
                after: 10,
                next: 14
            })
        );
        assert_eq!(
            r.push(&sample(3)).unwrap(),
            Err(Discontinuity::Restart { after: 10, next: 3 })
        );
        assert_eq!(r.rows(), 1);
    }

    #[test]
    fn summary_lines() {
        assert_eq!(
            summary(Path::new("a.csv"), 3, Some((5, 7)), Ending::Complete),
            "3 rows written to a.csv, sequence 5 to 7\n"
        );
        assert_eq!(
            summary(Path::new("a.csv"), 0, None, Ending::Interrupted),
            "0 rows written to a.csv (interrupted)\n"
        );
    }
}

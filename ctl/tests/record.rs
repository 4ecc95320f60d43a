//! `exoctl record` against a fake exod streaming at 1 kHz: exact row counts, the header,
//! contiguity, and stopping loudly on a gap or on silence.

mod common;

use std::time::Duration;

use common::{Fake, Publish, accept_all, exoctl, stderr, stdout, temp_dir};

const HEADER: &str = "sequence,t_s,mode,state,stop_cause,\
    elbow.q_deg,elbow.dq_deg_s,elbow.ref_deg,elbow.err_deg,elbow.torque_nm,\
    elbow.valve_setpoint_mpa,elbow.pressure_mpa,\
    wrist.q_deg,wrist.dq_deg_s,wrist.ref_deg,wrist.err_deg,wrist.torque_nm,wrist.torque_cmd_nm,\
    wake_latency_us,compute_us,overruns,sample_overflows,supervisor_heartbeat_age_ms,\
    elbow.interaction_nm,wrist.interaction_nm,\
    elbow.flexor_force_n,elbow.extensor_force_n,elbow.nominal_pressure_mpa,\
    elbow.human_torque_nm,elbow.compliance_rad_per_nm,\
    wrist.flexor_force_n,wrist.extensor_force_n,wrist.nominal_pressure_mpa,\
    wrist.human_torque_nm,wrist.compliance_rad_per_nm,\
    elbow.outer_loop_kp,wrist.outer_loop_kp";

fn sequences(csv: &str) -> Vec<u64> {
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn one_second_at_1khz_is_exactly_1000_contiguous_rows() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: None,
            stop_after: None,
        },
        Some(accept_all()),
    );
    let dir = temp_dir("record");
    let path = dir.join("run.csv");
    let out = exoctl(&[
        "--rig",
        &fake.rig,
        "record",
        "--out",
        path.to_str().unwrap(),
        "--for",
        "1s",
    ]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let csv = std::fs::read_to_string(&path).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), HEADER);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 1000);
    let columns = HEADER.split(',').count();
    assert!(rows.iter().all(|r| r.split(',').count() == columns));

    let seq = sequences(&csv);
    assert!(seq.windows(2).all(|w| w[1] == w[0] + 1), "contiguous");
    let t: Vec<f64> = rows
        .iter()
        .map(|r| r.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(t[0], 0.0);
    assert!((t[999] - 0.999).abs() < 1e-9, "rig time: {}", t[999]);

    // Values converted as in status: elbow q 0.5 rad, valve setpoint 0.25 MPa, wrist cmd.
    let first: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(&first[2..5], ["pid", "enabled", "none"]);
    assert!((first[5].parse::<f64>().unwrap() - 0.5_f64.to_degrees()).abs() < 1e-9);
    assert_eq!(first[10], "0.25");
    assert_eq!(first[11], "0.3");
    assert_eq!(first[17], "-1.5");
    assert_eq!(&first[18..23], ["41.5", "12", "3", "0", ""]); // no heartbeat yet
    assert_eq!(&first[23..25], ["0", "-0.75"]); // the person's torque through each cuff
    // Muscle pulls, P0 (MPa) and the law's report: no pair, the wrist's law reports.
    assert_eq!(&first[25..30], ["0", "0", "0", "0", "0"]);
    assert_eq!(&first[30..35], ["0", "0", "0", "0.5", "0.02"]);
    // The outer-loop gains: only the wrist's law has one.
    assert_eq!(&first[35..], ["0", "7.5"]);

    assert_eq!(
        stdout(&out),
        format!(
            "1000 rows written to {}, sequence {} to {}\n",
            path.display(),
            seq[0],
            seq[0] + 999
        )
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_sequence_gap_stops_the_recording_after_flushing_what_came_before() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: Some(300),
            stop_after: None,
        },
        Some(accept_all()),
    );
    let dir = temp_dir("gap");
    let path = dir.join("gap.csv");
    let out = exoctl(&[
        "--rig",
        &fake.rig,
        "record",
        "--out",
        path.to_str().unwrap(),
        "--for",
        "5s",
    ]);
    assert_eq!(out.status.code(), Some(4), "stderr: {}", stderr(&out));
    let csv = std::fs::read_to_string(&path).unwrap();
    let seq = sequences(&csv);
    assert!(!seq.is_empty() && seq.len() <= 300, "{} rows", seq.len());
    assert!(seq.windows(2).all(|w| w[1] == w[0] + 1));
    let last = *seq.last().unwrap();
    assert_eq!(
        stderr(&out),
        format!(
            "{}: recording stopped, 4 samples lost between sequence {last} and {} \
             ({} rows written before the gap)\n",
            path.display(),
            last + 5,
            seq.len()
        )
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn exod_going_silent_ends_the_recording_as_not_running() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: None,
            stop_after: Some(Duration::from_millis(800)),
        },
        Some(accept_all()),
    );
    let dir = temp_dir("silent");
    let path = dir.join("silent.csv");
    let out = exoctl(&[
        "--rig",
        &fake.rig,
        "record",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3), "stderr: {}", stderr(&out));
    assert_eq!(
        stderr(&out),
        format!("exod is not running for rig '{}'\n", fake.rig)
    );
    let csv = std::fs::read_to_string(&path).unwrap();
    let seq = sequences(&csv);
    assert!(!seq.is_empty(), "the rows before the silence were flushed");
    assert!(seq.windows(2).all(|w| w[1] == w[0] + 1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_duration_shorter_than_one_period_is_a_usage_error() {
    let fake = Fake::start(
        Publish::Stream1kHz {
            gap_every: None,
            stop_after: None,
        },
        Some(accept_all()),
    );
    let dir = temp_dir("short");
    let path = dir.join("short.csv");
    let out = exoctl(&[
        "--rig",
        &fake.rig,
        "record",
        "--out",
        path.to_str().unwrap(),
        "--for",
        "100us",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("shorter than one control period"));
    assert!(!path.exists(), "no file for a refused recording");
    std::fs::remove_dir_all(&dir).unwrap();
}

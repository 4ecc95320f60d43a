//! `exoctl status` against a fake exod: the JSON contract, the text view, and the three ways
//! a rig can be unreachable (no service, a silent service, another message layout).

mod common;

use common::{Fake, Publish, accept_all, exoctl, stderr, stdout, template};
use exo_ipc::services::{MAX_STATE_SUBSCRIBERS, STATE_BUFFER, service_name};
use exo_ipc::{IpcError, StopCause, StopState, SupervisorCheck};
use iceoryx2::prelude::*;
use serde_json::Value;

fn close(actual: &Value, expected: f64) {
    let actual = actual
        .as_f64()
        .unwrap_or_else(|| panic!("{actual} is a number"));
    assert!((actual - expected).abs() < 1e-9, "{actual} != {expected}");
}

#[test]
fn json_converts_units_and_names_an_exod_stop() {
    let mut sample = template();
    sample.stop_state = StopState::Stopped;
    sample.stop_cause = StopCause::VelocityLimit { joint: 1 };
    let fake = Fake::start(
        Publish::Every10ms {
            template: Box::new(sample),
            heartbeat_now: false,
        },
        Some(accept_all()),
    );
    let out = exoctl(&["--rig", &fake.rig, "status", "--json"]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let text = stdout(&out);
    assert_eq!(
        text.lines().count(),
        1,
        "one JSON object on one line: {text}"
    );
    let v: Value = serde_json::from_str(&text).unwrap();

    assert_eq!(v["rig"], fake.rig.as_str());
    assert!(v["sequence"].as_u64().unwrap() >= 1000);
    let age = v["age_ms"].as_f64().unwrap();
    assert!((0.0..2000.0).contains(&age), "age_ms {age}");
    assert_eq!(v["mode"], "pid");
    assert_eq!(v["state"], "stopped");
    assert_eq!(v["stop_cause"], "velocity_limit");
    assert_eq!(v["stop_detected_by"], "exod");
    assert_eq!(v["stop_joint"], "wrist");
    assert!(v["supervisor_check"].is_null());
    assert_eq!(v["supervisor"]["required"], true);
    assert!(
        v["supervisor"]["heartbeat_age_ms"].is_null(),
        "0 means never"
    );

    close(&v["loop"]["wake_latency_us"], 41.5);
    close(&v["loop"]["compute_us"], 12.0);
    assert_eq!(v["loop"]["overruns"], 3);
    assert_eq!(v["loop"]["missed_deadlines"], 1);
    assert_eq!(v["loop"]["sample_overflows"], 0);

    let joints = v["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 2);
    let elbow = &joints[0];
    assert_eq!(elbow["name"], "elbow");
    assert_eq!(elbow["actuator"], "pam_valve");
    close(&elbow["q_deg"], 0.5_f64.to_degrees());
    close(&elbow["dq_deg_s"], 1.0_f64.to_degrees());
    close(&elbow["ref_deg"], 0.6_f64.to_degrees());
    close(&elbow["err_deg"], 0.1_f64.to_degrees());
    close(&elbow["torque_nm"], 0.0);
    close(&elbow["effort"], 0.25);
    assert_eq!(elbow["effort_unit"], "MPa");
    close(&elbow["pressure_mpa"], 0.3);
    let wrist = &joints[1];
    assert_eq!(wrist["name"], "wrist");
    assert_eq!(wrist["actuator"], "torque_drive");
    close(&wrist["q_deg"], (-0.25_f64).to_degrees());
    close(&wrist["torque_nm"], 3.25);
    close(&wrist["effort"], -1.5);
    assert_eq!(wrist["effort_unit"], "N m");
    close(&wrist["pressure_mpa"], 0.0);
    close(&elbow["interaction_nm"], 0.0);
    close(&wrist["interaction_nm"], -0.75);
    for key in ["flexor_force_n", "extensor_force_n", "nominal_pressure_mpa"] {
        close(&elbow[key], 0.0);
        close(&wrist[key], 0.0);
    }
    close(&elbow["human_torque_nm"], 0.0);
    close(&elbow["compliance_rad_per_nm"], 0.0);
    close(&wrist["human_torque_nm"], 0.5);
    close(&wrist["compliance_rad_per_nm"], 0.02);
    close(&elbow["outer_loop_kp"], 0.0);
    close(&wrist["outer_loop_kp"], 7.5);

    // The joint names came from exod's Describe.
    assert!(
        fake.seen()
            .iter()
            .any(|s| s.kind == exo_ipc::CommandKind::Describe)
    );
}

#[test]
fn json_and_text_name_a_supervisor_stop_and_the_heartbeat_age() {
    let mut sample = template();
    sample.stop_state = StopState::Stopping;
    sample.stop_cause = StopCause::Supervisor {
        check: SupervisorCheck::JointLimit,
        joint: 0,
    };
    let fake = Fake::start(
        Publish::Every10ms {
            template: Box::new(sample),
            heartbeat_now: true,
        },
        Some(accept_all()),
    );
    let out = exoctl(&["--rig", &fake.rig, "status", "--json"]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let v: Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(v["state"], "stopping");
    assert_eq!(v["stop_cause"], "supervisor");
    assert_eq!(v["stop_detected_by"], "exo-supervisor");
    assert_eq!(v["supervisor_check"], "joint_limit");
    assert_eq!(v["stop_joint"], "elbow");
    let heartbeat = v["supervisor"]["heartbeat_age_ms"].as_f64().unwrap();
    assert!(
        (0.0..2000.0).contains(&heartbeat),
        "heartbeat age {heartbeat}"
    );

    let out = exoctl(&["--rig", &fake.rig, "status"]);
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(&out));
    let text = stdout(&out);
    assert!(
        text.contains("supervisor (detected by exo-supervisor, check joint_limit, joint elbow)"),
        "{text}"
    );
    assert!(text.contains("state       stopping"), "{text}");
    assert!(
        text.contains("p 0.300 MPa"),
        "valve joint shows pressure: {text}"
    );
    assert!(
        text.contains("torque 3.25 N m"),
        "drive joint shows torque: {text}"
    );
    assert!(text.contains("ms ago"), "{text}");
    let elbow = text.lines().find(|l| l.starts_with("elbow")).unwrap();
    assert!(
        elbow.contains(&format!("{:.2}", 0.5_f64.to_degrees())),
        "{elbow}"
    );
    // The effort, the person's torque through the cuff (no sensor on the valve joint: "-"),
    // the muscles' pulls (no load cells: "-") and, where the law reports them, its estimate
    // of the person's torque, the compliance it sets and its outer loop's gain.
    assert!(
        elbow.ends_with("0.250 MPa        -            -"),
        "{elbow}"
    );
    let wrist = text.lines().find(|l| l.starts_with("wrist")).unwrap();
    assert!(
        wrist.ends_with(
            "-1.500 N m       -0.75 N m    -                  human +0.50 N m  \
             compliance 0.0200 rad/N m  kp 7.50"
        ),
        "{wrist}"
    );
}

#[test]
fn no_service_is_not_running_with_the_exact_message() {
    let out = exoctl(&["--rig", "nobody-here", "status"]);
    assert_eq!(out.status.code(), Some(3));
    assert_eq!(stderr(&out), "exod is not running for rig 'nobody-here'\n");
    assert!(out.stdout.is_empty());
}

#[test]
fn a_service_without_samples_is_not_running() {
    let fake = Fake::start(Publish::Silent, Some(accept_all()));
    let out = exoctl(&["--rig", &fake.rig, "status", "--json"]);
    assert_eq!(out.status.code(), Some(3));
    assert_eq!(
        stderr(&out),
        format!("exod is not running for rig '{}'\n", fake.rig)
    );
}

/// A state payload of another layout version, as an old or newer exod would publish.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("exo.StateSample.v999")]
struct FutureSample {
    layout_version: u32,
    sequence: u64,
    extra: [f64; 4],
}

#[test]
fn another_layout_is_an_ipc_failure_with_the_layout_message() {
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    let rig = common::unique_rig();
    let name = service_name(&rig, "state");
    let node = common::fake_node(None);
    let _service = node
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<FutureSample>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(STATE_BUFFER)
        .history_size(1)
        .max_subscribers(MAX_STATE_SUBSCRIBERS)
        .max_publishers(1)
        .create()
        .unwrap();
    let out = exoctl(&["--rig", &rig, "status"]);
    assert_eq!(out.status.code(), Some(4), "stderr: {}", stderr(&out));
    let expected = IpcError::LayoutMismatch {
        service: name,
        version: exo_ipc::LAYOUT_VERSION,
    }
    .to_string();
    assert_eq!(stderr(&out), format!("{expected}\n"));
    assert!(stderr(&out).contains("different message layout"));
}

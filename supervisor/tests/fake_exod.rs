//! The supervisor's loop (the library's `run`, on a thread) against a fake exod in the test
//! process: real iceoryx2 services, crafted samples. Each test uses its own rig name, so
//! parallel tests never share services.

mod common;

use std::time::{Duration, Instant};

use common::{
    FakeExod, HeartbeatWatch, LONG, PATIENT, start_supervisor, stop_supervisor, test_rig,
};
use exo_ipc::{CommandKind, LAYOUT_VERSION, StopCause, StopState, SupervisorCheck};

#[test]
fn sample_beyond_the_supervisor_limit_stops_the_rig_and_latches() {
    let rig = test_rig("limit", &[PATIENT]);
    let watch = HeartbeatWatch::new(&rig.name);
    let mut exod = FakeExod::new(&rig.name, watch);
    let (supervisor, stop) = start_supervisor(&rig);

    // Healthy samples until the supervisor has checked some of them.
    exod.await_checking(50);
    assert!(exod.stops().is_empty(), "healthy samples caused a stop");
    let healthy = *exod.heartbeats.last().unwrap();
    assert_eq!(healthy.latched, SupervisorCheck::None);
    assert_eq!(healthy.latched_joint, u8::MAX);
    assert!(!healthy.violation_present);

    // 61 deg: beyond the supervisor's 60, inside exod's own 85.
    exod.q_deg = 61.0;
    let violating_from = exod.sequence;
    exod.tick_until("a Stop request", Duration::from_secs(3), |e| {
        !e.stops().is_empty()
    });
    let request = exod
        .requests
        .iter()
        .find(|r| r.kind == CommandKind::Stop)
        .copied()
        .unwrap();
    assert_eq!(request.layout_version, LAYOUT_VERSION);
    assert_eq!(
        request.stop_cause,
        StopCause::Supervisor {
            check: SupervisorCheck::JointLimit,
            joint: 0
        }
    );
    // The stop came within a few cycles of the first violating sample (loosely: the
    // fake ticks at about 1 kHz on a possibly loaded machine).
    assert!(
        exod.sequence - violating_from < 500,
        "stop after {} samples",
        exod.sequence - violating_from
    );

    // Latched while stopped, violation present while the joint is beyond the limit.
    exod.await_checking(20);
    let latched = *exod.heartbeats.last().unwrap();
    assert_eq!(latched.latched, SupervisorCheck::JointLimit);
    assert_eq!(latched.latched_joint, 0);
    assert!(latched.violation_present);
    assert!(latched.last_checked_sequence > violating_from);

    // Back inside the limits, still latched: only exod's reset clears it.
    exod.q_deg = 50.0;
    exod.await_checking(20);
    let back_inside = *exod.heartbeats.last().unwrap();
    assert_eq!(back_inside.latched, SupervisorCheck::JointLimit);
    assert!(!back_inside.violation_present);

    // The operator resets exod: Stopped -> Disabled, no violation: the latch clears.
    exod.state = StopState::Disabled;
    exod.tick_until("the latch clears", Duration::from_secs(2), |e| {
        e.heartbeats
            .last()
            .is_some_and(|h| h.latched == SupervisorCheck::None)
    });
    assert_eq!(exod.heartbeats.last().unwrap().latched_joint, u8::MAX);
    assert_eq!(exod.stops().len(), 1, "one stop: exod showed it at once");

    stop_supervisor(supervisor, &stop);
    exod.heartbeats.drain();
    exod.heartbeats.assert_contiguous();
    assert_eq!(
        exod.heartbeats.received[0].sequence, 0,
        "the first heartbeat is 0"
    );
    // Heartbeats every 10 ms over a run of well over 100 ms.
    assert!(exod.heartbeats.received.len() >= 5);
}

#[test]
fn an_angle_that_stands_still_while_the_pid_reference_moves_stops_the_rig() {
    // A frozen encoder under pid (the sample's mode 0): the reading stays at 20 deg while
    // the reference moves 0.05 deg a sample. With the supervisor's 6 deg following limit,
    // 2 deg of travel (40 samples) trip it, long before the reference is 6 deg away.
    let rig = test_rig(
        "frozen",
        &[PATIENT, "supervisor.joints[0].max_following_error_deg=6"],
    );
    let watch = HeartbeatWatch::new(&rig.name);
    let mut exod = FakeExod::new(&rig.name, watch);
    let (supervisor, stop) = start_supervisor(&rig);
    exod.await_checking(50);
    assert!(
        exod.stops().is_empty(),
        "a joint on its reference caused a stop"
    );

    let mut reference_deg = exod.q_deg;
    let started = Instant::now();
    while exod.stops().is_empty() {
        assert!(started.elapsed() < LONG, "no Stop for a frozen reading");
        reference_deg += 0.05;
        exod.reference_deg = Some(reference_deg);
        exod.tick();
    }
    assert_eq!(
        exod.stops(),
        [StopCause::Supervisor {
            check: SupervisorCheck::FollowingError,
            joint: 0
        }]
    );
    let travelled = reference_deg - exod.q_deg;
    assert!(
        (2.0..6.0).contains(&travelled),
        "stopped after {travelled:.2} deg of travel"
    );
    stop_supervisor(supervisor, &stop);
}

#[test]
fn heartbeats_run_while_waiting_for_exod_and_silence_while_enabled_is_stale() {
    // 300 ms: far above a scheduling hiccup of the test threads, still quick to reach.
    let rig = test_rig("stale", &["supervisor.stale_after_ms=300"]);
    let mut watch = HeartbeatWatch::new(&rig.name);
    let (supervisor, stop) = start_supervisor(&rig);

    // No exod: heartbeats anyway.
    let started = Instant::now();
    while watch.received.len() < 10 {
        assert!(started.elapsed() < LONG, "no heartbeats without exod");
        watch.drain();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        watch
            .received
            .iter()
            .all(|h| h.latched == SupervisorCheck::None)
    );

    // exod appears; the supervisor reopens within its 100 ms retry.
    let mut exod = FakeExod::new(&rig.name, watch);
    exod.await_checking(20);
    assert!(exod.stops().is_empty());

    // exod hangs while enabled: no samples for more than 50 ms is a fault.
    let silent_from = Instant::now();
    while exod.stops().is_empty() {
        assert!(
            silent_from.elapsed() < Duration::from_secs(3),
            "no Stop for a silent, enabled exod"
        );
        exod.idle(Duration::from_millis(1), false);
    }
    let silent_for = silent_from.elapsed();
    assert!(
        silent_for >= Duration::from_millis(295),
        "stale after only {silent_for:?}"
    );
    assert_eq!(
        exod.stops(),
        [StopCause::Supervisor {
            check: SupervisorCheck::Stale,
            joint: u8::MAX
        }]
    );
    let latched_from = Instant::now();
    while exod.heartbeats.last().unwrap().latched == SupervisorCheck::None {
        assert!(latched_from.elapsed() < LONG, "no latched heartbeat");
        exod.idle(Duration::from_millis(1), false);
    }
    let latched = *exod.heartbeats.last().unwrap();
    assert_eq!(latched.latched, SupervisorCheck::Stale);
    assert_eq!(latched.latched_joint, u8::MAX);
    assert!(!latched.violation_present);

    stop_supervisor(supervisor, &stop);
    exod.heartbeats.drain();
    exod.heartbeats.assert_contiguous();
}

#[test]
fn exod_that_stops_cleanly_and_leaves_is_no_fault_and_is_picked_up_again() {
    let rig = test_rig("clean", &[]);
    let watch = HeartbeatWatch::new(&rig.name);
    let mut exod = FakeExod::new(&rig.name, watch);
    exod.state = StopState::Disabled;
    let (supervisor, stop) = start_supervisor(&rig);
    exod.await_checking(20);

    // exod exits (at rest): its ports and node go away.
    let mut watch = exod.exit();
    let gone = Instant::now();
    while gone.elapsed() < Duration::from_millis(300) {
        watch.drain();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        watch
            .received
            .iter()
            .all(|h| h.latched == SupervisorCheck::None),
        "a clean exit latched a fault"
    );

    // A new exod starts from sequence 0: no gap, no fault, checked again.
    let mut exod = FakeExod::new(&rig.name, watch);
    exod.state = StopState::Disabled;
    exod.await_checking(20);
    exod.idle(Duration::from_millis(50), true);
    assert!(exod.stops().is_empty(), "stops: {:?}", exod.stops());
    assert!(
        exod.heartbeats
            .received
            .iter()
            .all(|h| h.latched == SupervisorCheck::None)
    );

    stop_supervisor(supervisor, &stop);
    exod.heartbeats.drain();
    exod.heartbeats.assert_contiguous();
}

//! Shared by the integration tests: a fake exod (real iceoryx2 services, crafted samples),
//! a heartbeat watch, and rigs with names no other test uses.

// Each test file uses a different subset of these helpers.
#![allow(dead_code)]

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use exo_ipc::services::{self, Access, Ipc};
use exo_ipc::{
    CommandKind, CommandReply, CommandRequest, Heartbeat, LAYOUT_VERSION, StateSample, StopCause,
    StopState,
};
use exo_rig::Rig;
use exo_supervisor::{Exit, RunOptions, SupervisorError};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;

/// The shipped one-joint rig.
pub const ELBOW: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../config/rigs/virtual-elbow.toml"
);

/// A rig name no other test (or test run) uses.
pub fn unique_name(test: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    format!(
        "sup-test-{}-{test}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// The shipped elbow rig under a unique name, with the supervisor's own max at 60 deg
/// (exod's in-loop limit stays at 85 deg, so only the supervisor sees 61 deg), and
/// `extra` overrides.
pub fn test_rig(test: &str, extra: &[&str]) -> Rig {
    let mut overrides = vec![
        format!("name={}", unique_name(test)),
        "supervisor.joints[0].max_deg=60".to_string(),
    ];
    overrides.extend(extra.iter().map(|o| o.to_string()));
    Rig::load(Path::new(ELBOW), &overrides).expect("test rig")
}

/// A staleness limit no scheduling hiccup of a loaded test machine reaches, for the tests
/// that are not about staleness (the default 50 ms could fire on a stalled test thread).
pub const PATIENT: &str = "supervisor.stale_after_ms=5000";

/// Runs the supervisor's loop on its own thread until the returned flag is set.
pub fn start_supervisor(rig: &Rig) -> (JoinHandle<Result<Exit, SupervisorError>>, Arc<AtomicBool>) {
    // The supervisor's log, shown with a failing test's output.
    let _ = tracing_subscriber::fmt()
        .with_test_writer()
        .with_env_filter("exo_supervisor=debug")
        .try_init();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let rig = rig.clone();
    let handle =
        std::thread::spawn(move || exo_supervisor::run(&rig, &RunOptions::default(), &flag));
    (handle, stop)
}

pub fn stop_supervisor(handle: JoinHandle<Result<Exit, SupervisorError>>, stop: &AtomicBool) {
    stop.store(true, Ordering::Relaxed);
    let exit = handle
        .join()
        .expect("supervisor thread")
        .expect("supervisor ran");
    assert_eq!(exit, Exit::Requested);
}

/// Watches the heartbeats of a rig, from their first.
pub struct HeartbeatWatch {
    pub received: Vec<Heartbeat>,
    subscriber: Subscriber<Ipc, Heartbeat, ()>,
    _node: Node<Ipc>,
}

impl HeartbeatWatch {
    pub fn new(rig: &str) -> HeartbeatWatch {
        let node = services::node(&format!("watch-{rig}"), false).expect("node");
        let subscriber = services::heartbeat_service(&node, rig, Access::OpenOrCreate)
            .expect("heartbeat service")
            .subscriber_builder()
            .create()
            .expect("heartbeat subscriber");
        HeartbeatWatch {
            received: Vec::new(),
            subscriber,
            _node: node,
        }
    }

    pub fn drain(&mut self) {
        while let Some(heartbeat) = self.subscriber.receive().expect("receive heartbeat") {
            self.received.push(*heartbeat);
        }
    }

    pub fn last(&self) -> Option<&Heartbeat> {
        self.received.last()
    }

    /// Every heartbeat received follows the one before it, and all carry our layout.
    pub fn assert_contiguous(&self) {
        assert!(!self.received.is_empty(), "no heartbeat at all");
        for pair in self.received.windows(2) {
            assert_eq!(
                pair[1].sequence,
                pair[0].sequence + 1,
                "heartbeat gap: {:?} then {:?}",
                pair[0],
                pair[1]
            );
            assert!(pair[1].monotonic_ns >= pair[0].monotonic_ns);
        }
        assert!(
            self.received
                .iter()
                .all(|h| h.layout_version == LAYOUT_VERSION)
        );
    }
}

/// Publishes state like exod, serves commands (a Stop makes it stop), and watches the
/// heartbeats.
pub struct FakeExod {
    pub sequence: u64,
    pub state: StopState,
    pub cause: StopCause,
    pub q_deg: f64,
    /// The published reference; `None`: the angle itself (a joint that follows).
    pub reference_deg: Option<f64>,
    pub requests: Vec<CommandRequest>,
    pub heartbeats: HeartbeatWatch,
    publisher: Publisher<Ipc, StateSample, ()>,
    server: Server<Ipc, CommandRequest, (), CommandReply, ()>,
    _node: Node<Ipc>,
}

impl FakeExod {
    pub fn new(rig: &str, heartbeats: HeartbeatWatch) -> FakeExod {
        let node = services::node(&format!("fake-exod-{rig}"), false).expect("node");
        let publisher = services::state_service(&node, rig, Access::OpenOrCreate)
            .expect("state service")
            .publisher_builder()
            .create()
            .expect("state publisher");
        let server = services::command_service(&node, rig, Access::OpenOrCreate)
            .expect("command service")
            .server_builder()
            .create()
            .expect("command server");
        FakeExod {
            sequence: 0,
            state: StopState::Enabled,
            cause: StopCause::None,
            q_deg: 20.0,
            reference_deg: None,
            requests: Vec::new(),
            heartbeats,
            publisher,
            server,
            _node: node,
        }
    }

    /// One cycle: publish a sample, answer requests, take in heartbeats, sleep 1 ms.
    pub fn tick(&mut self) {
        let mut sample = StateSample {
            joint_count: 1,
            sequence: self.sequence,
            monotonic_ns: exo_supervisor::monotonic_ns(),
            stop_state: self.state,
            stop_cause: self.cause,
            ..StateSample::default()
        };
        sample.joints[0].q_rad = self.q_deg.to_radians();
        sample.joints[0].reference_rad = self.reference_deg.unwrap_or(self.q_deg).to_radians();
        self.publisher.send_copy(sample).expect("publish state");
        self.sequence += 1;
        // A stop ramps for a few cycles, then is latched.
        if self.state == StopState::Stopping {
            self.state = StopState::Stopped;
        }
        self.serve();
        self.heartbeats.drain();
        std::thread::sleep(Duration::from_millis(1));
    }

    pub fn serve(&mut self) {
        while let Some(active) = self.server.receive().expect("receive request") {
            let request = *active;
            if request.kind == CommandKind::Stop
                && !matches!(self.state, StopState::Stopping | StopState::Stopped)
            {
                self.state = StopState::Stopping;
                self.cause = request.stop_cause;
            }
            self.requests.push(request);
            active
                .send_copy(CommandReply::accepted("stopping"))
                .expect("reply");
        }
    }

    /// Ticks until `done` holds; panics after `timeout` with `what`.
    pub fn tick_until(&mut self, what: &str, timeout: Duration, done: impl Fn(&FakeExod) -> bool) {
        let started = Instant::now();
        while !done(self) {
            assert!(started.elapsed() < timeout, "timed out waiting for: {what}");
            self.tick();
        }
    }

    /// Ticks until a heartbeat shows the supervisor has checked `samples` samples past
    /// both this fake's current sequence and any sequence checked before (so a stale
    /// heartbeat, or one of an earlier exod, cannot satisfy it).
    pub fn await_checking(&mut self, samples: u64) {
        let seen = self
            .heartbeats
            .last()
            .map_or(0, |h| h.last_checked_sequence);
        let target = self.sequence.max(seen) + samples;
        self.tick_until(
            &format!("the supervisor checks sample {target}"),
            LONG,
            |e| {
                e.heartbeats
                    .last()
                    .is_some_and(|h| h.last_checked_sequence >= target)
            },
        );
    }

    /// Ticks until the newest heartbeat satisfies `done`; returns it.
    pub fn await_heartbeat(&mut self, what: &str, done: impl Fn(&Heartbeat) -> bool) -> Heartbeat {
        self.tick_until(what, LONG, |e| e.heartbeats.last().is_some_and(&done));
        *self.heartbeats.last().expect("a heartbeat")
    }

    /// Ticks for `duration` (without publishing when `publish` is false).
    pub fn idle(&mut self, duration: Duration, publish: bool) {
        let started = Instant::now();
        while started.elapsed() < duration {
            if publish {
                self.tick();
            } else {
                self.serve();
                self.heartbeats.drain();
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }

    /// exod exits: every port and its node go away; the heartbeat watch stays.
    pub fn exit(self) -> HeartbeatWatch {
        self.heartbeats
    }

    pub fn stops(&self) -> Vec<StopCause> {
        self.requests
            .iter()
            .filter(|r| r.kind == CommandKind::Stop)
            .map(|r| r.stop_cause)
            .collect()
    }
}

/// Long enough for anything on a loaded 2-core VM.
pub const LONG: Duration = Duration::from_secs(10);

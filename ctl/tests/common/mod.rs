//! A fake exod inside the test process: the rig's state and command services, served from
//! background threads, under a rig name unique to each test. The tests then run the real
//! `exoctl` binary against it with `--rig`.
//!
//! iceoryx2 ports are not `Send`: every thread makes its own node, service and port, and
//! reports back over a channel once they exist, so that exoctl never races their creation.

#![allow(dead_code)] // each test file uses its own part of the fake

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use exo_ipc::services::{self, Access};
use exo_ipc::{CommandKind, CommandReply, CommandRequest, JointSample, StateSample, StopState};
use iceoryx2::prelude::{Node, NodeBuilder, NodeName, SemanticString};
use nix::time::{ClockId, clock_gettime};

/// The describe text of the fake rig: a valve joint and a torque-drive joint, 1 kHz.
pub const DESCRIBE: &str = r#"{"rig":"fake","period_us":1000.0,"laws":["pid"],"joints":[{"name":"elbow","actuator":"pam_valve","min_deg":0.0,"max_deg":90.0},{"name":"wrist","actuator":"torque_drive","min_deg":-45.0,"max_deg":45.0,"cuff_sensor":true}],"supervisor_required":true}"#;

/// A rig name no other test (or process) uses.
pub fn unique_rig() -> String {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    format!(
        "fake-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> u64 {
    let t = clock_gettime(ClockId::CLOCK_MONOTONIC).unwrap();
    t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
}

/// A two-joint sample with distinct values in every field exoctl converts.
pub fn template() -> StateSample {
    let mut s = StateSample {
        joint_count: 2,
        mode: 0,
        stop_state: StopState::Enabled,
        ..StateSample::default()
    };
    s.stats.wake_latency_ns = 41_500;
    s.stats.compute_ns = 12_000;
    s.stats.overruns = 3;
    s.stats.missed_deadlines = 1;
    s.stats.sample_overflows = 0;
    s.joints[0] = JointSample {
        q_rad: 0.5,
        dq_rad_s: 1.0,
        reference_rad: 0.6,
        error_rad: 0.1,
        torque_nm: 0.0,
        effort_command: 250_000.0,
        pressure_pa: 300_000.0,
        interaction_nm: 0.0,
        muscle_force_n: [0.0; 2],
        nominal_pressure_pa: 0.0,
        human_torque_nm: 0.0,
        compliance_rad_per_nm: 0.0,
        outer_loop_kp: 0.0,
    };
    s.joints[1] = JointSample {
        q_rad: -0.25,
        dq_rad_s: -0.5,
        reference_rad: -0.2,
        error_rad: 0.05,
        torque_nm: 3.25,
        effort_command: -1.5,
        pressure_pa: 0.0,
        interaction_nm: -0.75,
        // No pair on the fake rig: no load cells, no nominal pressure; its law reports.
        muscle_force_n: [0.0; 2],
        nominal_pressure_pa: 0.0,
        human_torque_nm: 0.5,
        compliance_rad_per_nm: 0.02,
        outer_loop_kp: 7.5,
    };
    s
}

/// How the fake publishes state samples.
pub enum Publish {
    /// Create the service and a publisher, never send.
    Silent,
    /// `template` every 10 ms, sequence from 1000, stamped with the current time.
    Every10ms {
        /// The sample to send.
        template: Box<StateSample>,
        /// Send the heartbeat time as "now" (else as in the template).
        heartbeat_now: bool,
    },
    /// Cycles at 1 kHz on average (catching up in bursts when the thread runs late),
    /// sequence from 0, stamped `start + sequence * 1 ms` (rig time).
    Stream1kHz {
        /// Skip 4 sequence numbers after every this many samples.
        gap_every: Option<u64>,
        /// Stop sending after this long (the publisher stays).
        stop_after: Option<Duration>,
    },
}

/// What the fake's command server saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Seen {
    /// Request kind.
    pub kind: CommandKind,
    /// Its text.
    pub text: String,
    /// Its value.
    pub value: f64,
    /// Its stop cause's name.
    pub stop_cause: &'static str,
}

/// Answers one request; `None` leaves it unanswered.
pub type Handler = Box<dyn Fn(&CommandRequest) -> Option<CommandReply> + Send>;

/// A handler that describes the fake rig and accepts everything else silently.
pub fn accept_all() -> Handler {
    Box::new(|request| {
        Some(match request.kind {
            CommandKind::Describe => CommandReply::accepted(DESCRIBE),
            _ => CommandReply::accepted(""),
        })
    })
}

/// The fake daemon; stops its threads when dropped.
pub struct Fake {
    /// Its rig name.
    pub rig: String,
    /// Requests received, in order.
    pub seen: Arc<Mutex<Vec<Seen>>>,
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl Fake {
    /// Starts a fake with the given state publishing and (if any) command handler, and
    /// returns once its services exist.
    pub fn start(publish: Publish, handler: Option<Handler>) -> Fake {
        Fake::start_in(None, publish, handler)
    }

    /// [`Fake::start`] with its iceoryx2 files under `ipc_dir` (what `EXO_IPC_DIR` names
    /// for exoctl) instead of the default directory.
    pub fn start_in(ipc_dir: Option<&Path>, publish: Publish, handler: Option<Handler>) -> Fake {
        iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
        let rig = unique_rig();
        let stop = Arc::new(AtomicBool::new(false));
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut threads = Vec::new();
        let (ready_tx, ready_rx) = mpsc::channel::<()>();
        {
            let (rig, stop, ready) = (rig.clone(), stop.clone(), ready_tx.clone());
            let dir = ipc_dir.map(Path::to_path_buf);
            threads.push(std::thread::spawn(move || {
                publish_state(&rig, dir.as_deref(), publish, &stop, ready)
            }));
        }
        let mut expected = 1;
        if let Some(handler) = handler {
            let (rig, stop, ready, seen) = (rig.clone(), stop.clone(), ready_tx, seen.clone());
            let dir = ipc_dir.map(Path::to_path_buf);
            threads.push(std::thread::spawn(move || {
                serve_commands(&rig, dir.as_deref(), handler, &seen, &stop, ready)
            }));
            expected += 1;
        }
        for _ in 0..expected {
            ready_rx
                .recv_timeout(Duration::from_secs(10))
                .expect("the fake's services came up");
        }
        Fake {
            rig,
            seen,
            stop,
            threads,
        }
    }

    /// The requests seen so far.
    pub fn seen(&self) -> Vec<Seen> {
        self.seen.lock().unwrap().clone()
    }
}

impl Drop for Fake {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// A node with exo's iceoryx2 configuration, rooted at `ipc_dir` when given.
pub fn fake_node(ipc_dir: Option<&Path>) -> Node<services::Ipc> {
    let mut config = services::config().unwrap();
    if let Some(dir) = ipc_dir {
        let root = iceoryx2::prelude::Path::new(dir.to_str().unwrap().as_bytes()).unwrap();
        config.global.set_root_path(&root);
    }
    NodeBuilder::new()
        .name(&NodeName::new("fake-exod").unwrap())
        .config(&config)
        .create::<services::Ipc>()
        .unwrap()
}

fn publish_state(
    rig: &str,
    ipc_dir: Option<&Path>,
    publish: Publish,
    stop: &AtomicBool,
    ready: mpsc::Sender<()>,
) {
    let node = fake_node(ipc_dir);
    let service = services::state_service(&node, rig, Access::OpenOrCreate).unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    ready.send(()).unwrap();
    let started = Instant::now();
    match publish {
        Publish::Silent => {
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        Publish::Every10ms {
            template,
            heartbeat_now,
        } => {
            let mut sample = *template;
            sample.sequence = 1000;
            while !stop.load(Ordering::Relaxed) {
                sample.monotonic_ns = monotonic_ns();
                if heartbeat_now {
                    sample.supervisor_heartbeat_ns = sample.monotonic_ns;
                }
                publisher.send_copy(sample).unwrap();
                sample.sequence += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        Publish::Stream1kHz {
            gap_every,
            stop_after,
        } => {
            let start_ns = monotonic_ns();
            let mut sample = template();
            let mut sent = 0u64;
            let mut sequence = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let running = started.elapsed();
                if stop_after.is_none_or(|limit| running < limit) {
                    let due = running.as_micros() as u64 / 1000;
                    while sent < due {
                        sample.sequence = sequence;
                        sample.monotonic_ns = start_ns + sequence * 1_000_000;
                        publisher.send_copy(sample).unwrap();
                        sent += 1;
                        sequence += 1;
                        if gap_every.is_some_and(|n| sent.is_multiple_of(n)) {
                            sequence += 4;
                        }
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

fn serve_commands(
    rig: &str,
    ipc_dir: Option<&Path>,
    handler: Handler,
    seen: &Mutex<Vec<Seen>>,
    stop: &AtomicBool,
    ready: mpsc::Sender<()>,
) {
    let node = fake_node(ipc_dir);
    let service = services::command_service(&node, rig, Access::OpenOrCreate).unwrap();
    let server = service.server_builder().create().unwrap();
    ready.send(()).unwrap();
    while !stop.load(Ordering::Relaxed) {
        while let Some(active) = server.receive().unwrap() {
            let request: CommandRequest = *active;
            seen.lock().unwrap().push(Seen {
                kind: request.kind,
                text: request.text.as_str().to_string(),
                value: request.value,
                stop_cause: request.stop_cause.name(),
            });
            if let Some(reply) = handler(&request) {
                active.send_copy(reply).unwrap();
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// exoctl with `args`, EXO_RIG unset (and EXO_IPC_DIR as the test process has it).
pub fn exoctl_command(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_exoctl"));
    command.args(args).env_remove("EXO_RIG");
    command
}

/// Runs exoctl with `args`, EXO_RIG unset.
pub fn exoctl(args: &[&str]) -> Output {
    exoctl_command(args).output().expect("exoctl runs")
}

/// Runs exoctl with `args` in `dir`, EXO_RIG unset.
pub fn exoctl_in(args: &[&str], dir: &Path) -> Output {
    exoctl_command(args)
        .current_dir(dir)
        .output()
        .expect("exoctl runs")
}

/// stdout as text.
pub fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// stderr as text.
pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A fresh directory for this test's files.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("exoctl-test-{tag}-{}", unique_rig()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

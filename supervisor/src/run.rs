//! The supervisor's loop: iceoryx2 ports, clock, heartbeat schedule. Decisions are
//! [`Supervision`]'s; this module only carries them out.
//!
//! Order inside one iteration (about every [`RunOptions::poll_period`]):
//! 1. not connected and due: try to open the state and command services (exod owns them);
//! 2. receive every new state sample, check each, act (Stop first, then hooks);
//! 3. staleness check;
//! 4. collect the reply to an outstanding Stop request (never waited for in a blocking way,
//!    so heartbeats keep going);
//! 5. heartbeat when due;
//! 6. sleep in `Node::wait`, which also returns on SIGTERM/SIGINT.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use exo_ipc::services::{self, Access, CommandService, Ipc, StateService};
use exo_ipc::{
    CommandKind, CommandReply, CommandRequest, Heartbeat, IpcError, StateSample, StopCause,
};
use exo_rig::Rig;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use nix::time::{ClockId, clock_gettime};

use crate::checker::Finding;
use crate::hooks::HookRunner;
use crate::supervision::{Action, Supervision};

/// Timing of the loop; [`Default`] is what the binary uses.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Sleep between two iterations (1 ms: a 1 kHz state stream is read as it comes).
    pub poll_period: Duration,
    /// Retry period of opening exod's services while it is not running (100 ms).
    pub reopen_period: Duration,
    /// How long a reply to a Stop request is waited for before it is given up (100 ms).
    pub stop_reply_timeout: Duration,
    /// Tell systemd READY=1 once the heartbeat is up, and ping its watchdog if it has one.
    pub notify_systemd: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            poll_period: Duration::from_millis(1),
            reopen_period: Duration::from_millis(100),
            stop_reply_timeout: Duration::from_millis(100),
            notify_systemd: false,
        }
    }
}

/// Why [`run`] returned normally.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// SIGTERM or SIGINT.
    Signal,
    /// The caller's stop flag was set.
    Requested,
}

/// Why the supervisor could not run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SupervisorError {
    /// Creating the node or the heartbeat service failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// A port of a service could not be created.
    #[error("{service}: cannot create the {port}: {detail}")]
    Port {
        /// Service name.
        service: String,
        /// Which port (`heartbeat publisher`, ...).
        port: &'static str,
        /// iceoryx2's description.
        detail: String,
    },
}

/// CLOCK_MONOTONIC now, ns: the clock exod stamps its samples with and reads heartbeats by.
pub fn monotonic_ns() -> u64 {
    match clock_gettime(ClockId::CLOCK_MONOTONIC) {
        Ok(now) => (now.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(now.tv_nsec() as u64),
        // CLOCK_MONOTONIC cannot fail on Linux; 0 reads as "no heartbeat yet" to exod.
        Err(_) => 0,
    }
}

/// The ports on exod's services; dropped when exod goes away cleanly.
struct Connection {
    // Field order is drop order: ports before their services.
    subscriber: Subscriber<Ipc, StateSample, ()>,
    client: Client<Ipc, CommandRequest, (), CommandReply, ()>,
    _state: StateService,
    _command: CommandService,
}

impl Connection {
    fn open(node: &Node<Ipc>, rig: &str) -> Result<Connection, SupervisorError> {
        let state = services::state_service(node, rig, Access::Open)?;
        let command = services::command_service(node, rig, Access::Open)?;
        let subscriber =
            state
                .subscriber_builder()
                .create()
                .map_err(|e| SupervisorError::Port {
                    service: services::service_name(rig, "state"),
                    port: "state subscriber",
                    detail: format!("{e:?}"),
                })?;
        let client = command
            .client_builder()
            .create()
            .map_err(|e| SupervisorError::Port {
                service: services::service_name(rig, "command"),
                port: "command client",
                detail: format!("{e:?}"),
            })?;
        Ok(Connection {
            subscriber,
            client,
            _state: state,
            _command: command,
        })
    }
}

/// A Stop request whose reply has not come yet.
struct PendingStop {
    response: PendingResponse<Ipc, CommandRequest, (), CommandReply, ()>,
    sent: Instant,
    finding: Finding,
}

/// Supervises `rig` until SIGTERM/SIGINT or until `stop` is set. Must run on the thread
/// that calls it (iceoryx2 ports stay on their thread).
///
/// # Errors
/// [`SupervisorError`] when the node or the heartbeat publisher cannot be created (e.g.
/// another supervisor already publishes this rig's heartbeat). Everything after start-up
/// (exod absent, exod gone, a lost reply, a failing hook) is logged and survived.
pub fn run(rig: &Rig, options: &RunOptions, stop: &AtomicBool) -> Result<Exit, SupervisorError> {
    let name = &rig.name;
    let node = services::node(&format!("exo-supervisor-{name}"), true)?;
    let heartbeat_service = services::heartbeat_service(&node, name, Access::OpenOrCreate)?;
    let publisher = heartbeat_service
        .publisher_builder()
        .create()
        .map_err(|e| SupervisorError::Port {
            service: services::service_name(name, "supervisor"),
            port: "heartbeat publisher",
            detail: format!("{e:?} (is another exo-supervisor running for rig '{name}'?)"),
        })?;
    if options.notify_systemd {
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
    }
    tracing::info!(
        rig = %name,
        heartbeat_ms = rig.supervisor.heartbeat_period_s * 1e3,
        stale_after_ms = rig.supervisor.stale_after_s * 1e3,
        "supervisor running"
    );
    let mut looper = Loop {
        rig,
        options,
        node: &node,
        publisher: &publisher,
        supervision: Supervision::new(rig),
        hooks: HookRunner::new(name, &rig.supervisor.hooks),
        connection: None,
        pending: None,
        next_open: Instant::now(),
        waiting_logged: false,
        last_open_error: None,
        heartbeat_sequence: 0,
        heartbeat_period: Duration::from_secs_f64(rig.supervisor.heartbeat_period_s),
        next_heartbeat: Instant::now(),
        watchdog: options
            .notify_systemd
            .then(sd_notify::watchdog_enabled)
            .flatten()
            .map(|timeout| timeout / 2),
        last_watchdog: Instant::now(),
        actions: Vec::new(),
    };
    loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(Exit::Requested);
        }
        looper.iterate();
        if node.wait(options.poll_period).is_err() {
            tracing::info!("termination signal: supervisor exits");
            return Ok(Exit::Signal);
        }
    }
}

/// Everything one iteration needs.
struct Loop<'a> {
    rig: &'a Rig,
    options: &'a RunOptions,
    node: &'a Node<Ipc>,
    publisher: &'a Publisher<Ipc, Heartbeat, ()>,
    supervision: Supervision,
    hooks: HookRunner,
    // Field order is drop order: the pending response before the client it came from.
    pending: Option<PendingStop>,
    connection: Option<Connection>,
    next_open: Instant,
    waiting_logged: bool,
    last_open_error: Option<String>,
    heartbeat_sequence: u64,
    heartbeat_period: Duration,
    next_heartbeat: Instant,
    watchdog: Option<Duration>,
    last_watchdog: Instant,
    actions: Vec<Action>,
}

impl Loop<'_> {
    fn iterate(&mut self) {
        let now = Instant::now();
        if self.connection.is_none() && now >= self.next_open {
            self.try_open();
            self.next_open = now + self.options.reopen_period;
        }
        if let Some(connection) = &self.connection {
            let now_ns = monotonic_ns();
            loop {
                match connection.subscriber.receive() {
                    Ok(Some(sample)) => {
                        let sample: StateSample = *sample;
                        self.supervision
                            .on_sample(&sample, now_ns, &mut self.actions);
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::warn!("receiving state: {e:?}");
                        break;
                    }
                }
            }
            self.supervision.on_tick(now_ns, &mut self.actions);
        }
        self.act();
        self.collect_stop_reply();
        self.heartbeat_if_due();
        if let Some(period) = self.watchdog
            && self.last_watchdog.elapsed() >= period
        {
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
            self.last_watchdog = Instant::now();
        }
    }

    fn try_open(&mut self) {
        match Connection::open(self.node, &self.rig.name) {
            Ok(connection) => {
                tracing::info!(rig = %self.rig.name, "connected to exod");
                self.connection = Some(connection);
                self.waiting_logged = false;
                self.last_open_error = None;
            }
            Err(SupervisorError::Ipc(IpcError::NotRunning { .. })) => {
                if !self.waiting_logged {
                    tracing::info!(rig = %self.rig.name, "waiting for exod");
                    self.waiting_logged = true;
                }
            }
            Err(error) => {
                // Not "not running": a layout or permission problem; said once, retried.
                let text = error.to_string();
                if self.last_open_error.as_ref() != Some(&text) {
                    tracing::error!("cannot open exod's services (retrying): {text}");
                    self.last_open_error = Some(text);
                }
            }
        }
    }

    fn act(&mut self) {
        let actions = std::mem::take(&mut self.actions);
        for action in &actions {
            match action {
                Action::SendStop(finding) => self.send_stop(*finding),
                Action::Hook {
                    event,
                    cause,
                    joint,
                    mode,
                } => {
                    self.hooks.fire(*event, cause, joint, mode);
                }
                Action::Disconnect => {
                    self.pending = None;
                    self.connection = None;
                    self.supervision.on_disconnect();
                    self.next_open = Instant::now() + self.options.reopen_period;
                }
            }
        }
        // Keep the allocation for the next iteration.
        self.actions = actions;
        self.actions.clear();
    }

    fn send_stop(&mut self, finding: Finding) {
        let Some(connection) = &self.connection else {
            tracing::error!("cannot send the Stop request: not connected to exod");
            return;
        };
        if self.pending.is_some() {
            // One in flight already: its reply says whether exod took it.
            return;
        }
        let request = CommandRequest {
            stop_cause: StopCause::Supervisor {
                check: finding.check(),
                joint: finding.joint(),
            },
            ..CommandRequest::new(CommandKind::Stop)
        };
        match connection.client.send_copy(request) {
            Ok(response) => {
                self.pending = Some(PendingStop {
                    response,
                    sent: Instant::now(),
                    finding,
                });
            }
            Err(e) => tracing::error!("sending the Stop request failed: {e:?}"),
        }
    }

    fn collect_stop_reply(&mut self) {
        let Some(pending) = &self.pending else {
            return;
        };
        let check = pending.finding.check().name();
        match pending.response.receive() {
            Ok(Some(reply)) if reply.accepted => {
                tracing::info!(
                    check,
                    "exod accepted the Stop request: {}",
                    reply.text.as_str()
                );
                self.pending = None;
            }
            Ok(Some(reply)) => {
                tracing::error!(
                    check,
                    "exod refused the Stop request: {}",
                    reply.text.as_str()
                );
                self.pending = None;
            }
            Ok(None) if pending.sent.elapsed() >= self.options.stop_reply_timeout => {
                tracing::warn!(
                    check,
                    "no reply to the Stop request within {} ms",
                    self.options.stop_reply_timeout.as_millis()
                );
                self.pending = None;
            }
            Ok(None) => {}
            Err(e) => {
                tracing::warn!(check, "receiving the reply to the Stop request: {e:?}");
                self.pending = None;
            }
        }
    }

    fn heartbeat_if_due(&mut self) {
        let now = Instant::now();
        if now < self.next_heartbeat {
            return;
        }
        let heartbeat = self
            .supervision
            .heartbeat(self.heartbeat_sequence, monotonic_ns());
        if let Err(e) = self.publisher.send_copy(heartbeat) {
            tracing::warn!("publishing the heartbeat failed: {e:?}");
        }
        // Counted even when lost, so that a reader sees the gap.
        self.heartbeat_sequence += 1;
        self.next_heartbeat += self.heartbeat_period;
        if self.next_heartbeat <= now {
            // Far behind (a stall): restart the schedule rather than send a burst.
            self.next_heartbeat = now + self.heartbeat_period;
        }
    }
}

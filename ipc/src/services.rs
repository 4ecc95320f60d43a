//! The iceoryx2 services of a rig, configured in one place so that every process opens them
//! with the same settings.
//!
//! | service | pattern | writer | readers |
//! |---|---|---|---|
//! | `exo/<rig>/state` | publish-subscribe of [`StateSample`], every cycle | exod | supervisor, exoctl |
//! | `exo/<rig>/command` | request-response [`CommandRequest`] -> [`CommandReply`] | exoctl, supervisor | exod |
//! | `exo/<rig>/supervisor` | publish-subscribe of [`Heartbeat`] | supervisor | exod, exoctl |
//!
//! Where: every iceoryx2 file of the rigs lives under one directory, `$EXO_IPC_DIR`
//! (default `/tmp/exo`), and their shared-memory segments are `/dev/shm/exo_*`.
//!
//! Access: with iceoryx2's default features, its shared memory and files are created
//! owner read-write only, so only processes of the daemon's user (and root) can open them.
//! See `docs/ipc-permissions.md`.

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{publish_subscribe, request_response};

use crate::{CommandReply, CommandRequest, Heartbeat, StateSample};

/// The iceoryx2 service flavour: inter-process, not thread-safe (each port stays on the
/// thread that made it).
pub type Ipc = ipc::Service;
/// Port factory of `exo/<rig>/state`.
pub type StateService = publish_subscribe::PortFactory<Ipc, StateSample, ()>;
/// Port factory of `exo/<rig>/supervisor`.
pub type HeartbeatService = publish_subscribe::PortFactory<Ipc, Heartbeat, ()>;
/// Port factory of `exo/<rig>/command`.
pub type CommandService = request_response::PortFactory<Ipc, CommandRequest, (), CommandReply, ()>;

/// Samples a state subscriber can hold: 2 s at 1 kHz, so a reader polling every 10 ms
/// (`exoctl record`) never loses one.
pub const STATE_BUFFER: usize = 2048;
/// Subscribers of the state at most (supervisor, watchers, recorders).
pub const MAX_STATE_SUBSCRIBERS: usize = 8;
/// Command clients at most.
pub const MAX_COMMAND_CLIENTS: usize = 8;
/// Heartbeats a subscriber holds.
pub const HEARTBEAT_BUFFER: usize = 64;

/// Why a process could not reach a rig's services.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum IpcError {
    /// No `exod` serves this rig.
    #[error("exod is not running for rig '{rig}'")]
    NotRunning {
        /// Rig name.
        rig: String,
    },
    /// The peer was built with another message layout.
    #[error(
        "{service}: the other side uses a different message layout (this program speaks \
         layout v{version}); install exod, exo-supervisor and exoctl from the same build"
    )]
    LayoutMismatch {
        /// Service name.
        service: String,
        /// This side's [`crate::LAYOUT_VERSION`].
        version: u32,
    },
    /// The service belongs to another user.
    #[error(
        "{service}: permission denied (the rig's shared memory belongs to the daemon's user; \
         run as that user)"
    )]
    PermissionDenied {
        /// Service name.
        service: String,
    },
    /// Anything else iceoryx2 reported.
    #[error("{service}: {detail}")]
    Other {
        /// Service name, or what was being done.
        service: String,
        /// iceoryx2's description.
        detail: String,
    },
}

/// Environment variable naming the directory of the rigs' IPC files.
pub const IPC_DIR_ENV: &str = "EXO_IPC_DIR";
/// The directory when `EXO_IPC_DIR` is not set.
pub const DEFAULT_IPC_DIR: &str = "/tmp/exo";
/// Prefix of every file and shared-memory segment iceoryx2 creates for the rigs.
const IPC_PREFIX: &[u8] = b"exo_";

/// The iceoryx2 configuration every exo process uses: root directory from `EXO_IPC_DIR`,
/// prefix `exo_`. No configuration file is read.
///
/// # Errors
/// [`IpcError::Other`] when `EXO_IPC_DIR` is not a usable absolute path.
pub fn config() -> Result<Config, IpcError> {
    let dir = std::env::var(IPC_DIR_ENV).unwrap_or_else(|_| DEFAULT_IPC_DIR.to_string());
    let bad = |detail: String| IpcError::Other {
        service: format!("{IPC_DIR_ENV}={dir}"),
        detail,
    };
    if !dir.starts_with('/') {
        return Err(bad("must be an absolute path".into()));
    }
    let mut config = Config::default();
    let root = Path::new(dir.as_bytes()).map_err(|e| bad(format!("{e:?}")))?;
    config.global.set_root_path(&root);
    config.global.prefix = FileName::new(IPC_PREFIX).map_err(|e| bad(format!("{e:?}")))?;
    Ok(config)
}

/// Service name `exo/<rig>/<what>`.
pub fn service_name(rig: &str, what: &str) -> String {
    format!("exo/{rig}/{what}")
}

fn parse_name(name: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(name).map_err(|e| IpcError::Other {
        service: name.to_string(),
        detail: format!("invalid service name: {e:?}"),
    })
}

/// Creates this process's iceoryx2 node and removes what dead processes left behind
/// (a `kill -9`'d daemon or client).
///
/// `handle_signals`: let iceoryx2 catch SIGINT/SIGTERM (then [`Node::wait`] returns an
/// error); processes with their own handlers pass `false`.
///
/// # Errors
/// [`IpcError::Other`] when the node cannot be created.
pub fn node(name: &str, handle_signals: bool) -> Result<Node<Ipc>, IpcError> {
    let node_name = NodeName::new(name).map_err(|e| IpcError::Other {
        service: name.to_string(),
        detail: format!("invalid node name: {e:?}"),
    })?;
    let mode = if handle_signals {
        SignalHandlingMode::HandleTerminationRequests
    } else {
        SignalHandlingMode::Disabled
    };
    let node = NodeBuilder::new()
        .config(&config()?)
        .name(&node_name)
        .signal_handling_mode(mode)
        .create::<Ipc>()
        .map_err(|e| IpcError::Other {
            service: name.to_string(),
            detail: format!("{e:?}"),
        })?;
    node.try_cleanup_dead_nodes();
    Ok(node)
}

/// How a peer opens a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Create it if missing (the service's owner: exod for state and command, the
    /// supervisor for its heartbeat).
    OpenOrCreate,
    /// Open only; a missing service means the owner is not running.
    Open,
}

macro_rules! open_with {
    ($builder:expr, $access:expr, $rig:expr, $name:expr) => {
        match $access {
            Access::OpenOrCreate => $builder.open_or_create().map_err(|e| {
                let detail = format!("{e:?}");
                classify(&detail, $rig, $name)
            }),
            Access::Open => $builder.open().map_err(|e| {
                let detail = format!("{e:?}");
                classify(&detail, $rig, $name)
            }),
        }
    };
}

/// Maps iceoryx2's open/create errors (their variant names) to ours.
fn classify(detail: &str, rig: &str, service: &str) -> IpcError {
    let service = service.to_string();
    if detail.contains("DoesNotExist") {
        IpcError::NotRunning {
            rig: rig.to_string(),
        }
    } else if detail.contains("IncompatibleTypes") {
        IpcError::LayoutMismatch {
            service,
            version: crate::LAYOUT_VERSION,
        }
    } else if detail.contains("InsufficientPermissions") {
        IpcError::PermissionDenied { service }
    } else {
        IpcError::Other {
            service,
            detail: detail.to_string(),
        }
    }
}

/// `exo/<rig>/state`.
///
/// # Errors
/// See [`IpcError`].
pub fn state_service(
    node: &Node<Ipc>,
    rig: &str,
    access: Access,
) -> Result<StateService, IpcError> {
    let name = service_name(rig, "state");
    let builder = node
        .service_builder(&parse_name(&name)?)
        .publish_subscribe::<StateSample>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(STATE_BUFFER)
        .history_size(1)
        .max_subscribers(MAX_STATE_SUBSCRIBERS)
        .max_publishers(1);
    open_with!(builder, access, rig, &name)
}

/// `exo/<rig>/supervisor`.
///
/// # Errors
/// See [`IpcError`].
pub fn heartbeat_service(
    node: &Node<Ipc>,
    rig: &str,
    access: Access,
) -> Result<HeartbeatService, IpcError> {
    let name = service_name(rig, "supervisor");
    let builder = node
        .service_builder(&parse_name(&name)?)
        .publish_subscribe::<Heartbeat>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(HEARTBEAT_BUFFER)
        .history_size(1)
        .max_subscribers(MAX_STATE_SUBSCRIBERS)
        .max_publishers(1);
    open_with!(builder, access, rig, &name)
}

/// `exo/<rig>/command`.
///
/// # Errors
/// See [`IpcError`].
pub fn command_service(
    node: &Node<Ipc>,
    rig: &str,
    access: Access,
) -> Result<CommandService, IpcError> {
    let name = service_name(rig, "command");
    let builder = node
        .service_builder(&parse_name(&name)?)
        .request_response::<CommandRequest, CommandReply>()
        .max_clients(MAX_COMMAND_CLIENTS)
        .max_servers(1)
        .max_active_requests_per_client(4)
        .max_response_buffer_size(4);
    open_with!(builder, access, rig, &name)
}

/// Names of the rigs whose state service exists on this machine (under `EXO_IPC_DIR`).
pub fn running_rigs() -> Vec<String> {
    let mut rigs = Vec::new();
    let Ok(config) = config() else {
        return rigs;
    };
    let _ = Ipc::list(&config, |service| {
        let name = service.static_details.name().to_string();
        if let Some(rig) = name
            .strip_prefix("exo/")
            .and_then(|rest| rest.strip_suffix("/state"))
        {
            rigs.push(rig.to_string());
        }
        CallbackProgression::Continue
    });
    rigs.sort();
    rigs.dedup();
    rigs
}

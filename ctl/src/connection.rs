//! Reaching one rig's exod: choosing the rig, the command round trip, the state subscriber.

use std::time::{Duration, Instant};

use exo_ipc::services::{self, Access, Ipc};
use exo_ipc::{CommandKind, CommandReply, CommandRequest, IpcError, LAYOUT_VERSION, StateSample};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;

use crate::describe::Describe;
use crate::error::{CtlError, port_error};

/// How long a command waits for exod's reply.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(2);
/// How often the reply is polled for. A command is one request, so a short poll costs little
/// and keeps `exoctl enable` snappy.
const REPLY_POLL: Duration = Duration::from_micros(100);

/// A subscriber of `exo/<rig>/state`.
pub type StateSubscriber = Subscriber<Ipc, StateSample, ()>;

/// This process's iceoryx2 node, bound to one rig.
pub struct Connection {
    node: Node<Ipc>,
    rig: String,
}

/// Picks the rig when `--rig` is not given: the only one running, or an error.
///
/// # Errors
/// [`CtlError::NoRigRunning`] for none, [`CtlError::SeveralRigs`] for more than one.
pub fn choose_rig(mut running: Vec<String>) -> Result<String, CtlError> {
    match running.len() {
        0 => Err(CtlError::NoRigRunning),
        1 => Ok(running.remove(0)),
        _ => Err(CtlError::SeveralRigs { rigs: running }),
    }
}

impl Connection {
    /// Creates the node and settles the rig.
    ///
    /// `handle_signals`: let iceoryx2 catch SIGINT/SIGTERM, so that loops polling
    /// [`Connection::wait`] can end cleanly (`watch`, `record`).
    ///
    /// # Errors
    /// Node creation, or [`choose_rig`]'s errors when `rig` is `None`.
    pub fn open(rig: Option<String>, handle_signals: bool) -> Result<Connection, CtlError> {
        // NOTE: the node first: creating it removes what dead processes left behind, so a
        // kill -9'd exod no longer counts as a running rig below.
        let node = services::node("exoctl", handle_signals)?;
        let rig = match rig {
            Some(rig) => rig,
            None => choose_rig(services::running_rigs())?,
        };
        Ok(Connection { node, rig })
    }

    /// The rig name.
    pub fn rig(&self) -> &str {
        &self.rig
    }

    /// Sleeps `period`; `false` once SIGINT or SIGTERM arrived (with signal handling on).
    pub fn wait(&self, period: Duration) -> bool {
        self.node.wait(period).is_ok()
    }

    /// Subscribes to `exo/<rig>/state`.
    ///
    /// # Errors
    /// [`IpcError::NotRunning`] when the service does not exist, the other [`IpcError`]s
    /// when it cannot be opened or subscribed to.
    pub fn subscribe_state(&self) -> Result<StateSubscriber, CtlError> {
        let service = services::state_service(&self.node, &self.rig, Access::Open)?;
        service.subscriber_builder().create().map_err(|e| {
            port_error(
                &services::service_name(&self.rig, "state"),
                "cannot subscribe",
                e,
            )
        })
    }

    /// Sends one request and waits up to [`REPLY_TIMEOUT`] for the reply, accepted or not.
    ///
    /// # Errors
    /// [`IpcError`]s opening the service, [`CtlError::NoAnswer`] without a reply in time.
    pub fn request(
        &self,
        request: CommandRequest,
        what: &'static str,
    ) -> Result<CommandReply, CtlError> {
        let service_name = services::service_name(&self.rig, "command");
        let service = services::command_service(&self.node, &self.rig, Access::Open)?;
        let client = service
            .client_builder()
            .create()
            .map_err(|e| port_error(&service_name, "cannot create a command client", e))?;
        let pending = client
            .send_copy(request)
            .map_err(|e| port_error(&service_name, "cannot send the request", e))?;
        let no_answer = || CtlError::NoAnswer {
            service: service_name.clone(),
            what,
            timeout_ms: REPLY_TIMEOUT.as_millis() as u64,
        };
        // NOTE: no server took the request (exod's command thread is gone while its state
        // service lingers): waiting the full timeout would only delay the same answer.
        if pending.number_of_server_connections() == 0 {
            return Err(no_answer());
        }
        let deadline = Instant::now() + REPLY_TIMEOUT;
        loop {
            let response = pending
                .receive()
                .map_err(|e| port_error(&service_name, "cannot receive the reply", e))?;
            if let Some(response) = response {
                let reply = *response;
                if reply.layout_version != LAYOUT_VERSION {
                    return Err(CtlError::Ipc(IpcError::LayoutMismatch {
                        service: service_name,
                        version: LAYOUT_VERSION,
                    }));
                }
                return Ok(reply);
            }
            if Instant::now() >= deadline {
                return Err(no_answer());
            }
            std::thread::sleep(REPLY_POLL);
        }
    }

    /// [`Connection::request`], with a refusal turned into [`CtlError::Refused`].
    ///
    /// # Errors
    /// As [`Connection::request`], plus [`CtlError::Refused`].
    pub fn command(
        &self,
        request: CommandRequest,
        what: &'static str,
    ) -> Result<CommandReply, CtlError> {
        let reply = self.request(request, what)?;
        if reply.accepted {
            Ok(reply)
        } else {
            Err(CtlError::Refused {
                reason: reply.text.as_str().to_string(),
            })
        }
    }

    /// Sends `request` for a reply longer than a message holds and returns its whole text:
    /// each reply's value is the byte the next page starts at (sent back as the request's
    /// value), or negative after the last page.
    ///
    /// # Errors
    /// As [`Connection::command`].
    pub fn command_paged(
        &self,
        request: CommandRequest,
        what: &'static str,
    ) -> Result<String, CtlError> {
        let mut text = String::new();
        let mut from = 0.0;
        loop {
            let reply = self.command(
                CommandRequest {
                    value: from,
                    ..request
                },
                what,
            )?;
            text.push_str(reply.text.as_str());
            // After the last page (a negative or NaN value); a page that does not move on
            // would be asked for again for ever.
            let moves_on = reply.value.is_finite() && reply.value > from;
            if !moves_on {
                return Ok(text);
            }
            from = reply.value;
        }
    }

    /// Asks exod to describe the rig.
    ///
    /// # Errors
    /// As [`Connection::command`], plus [`CtlError::BadDescribe`].
    pub fn describe(&self) -> Result<Describe, CtlError> {
        Describe::parse(
            &self.command_paged(CommandRequest::new(CommandKind::Describe), "describe")?,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choose_rig_takes_the_only_one_and_refuses_to_guess() {
        assert!(matches!(choose_rig(vec![]), Err(CtlError::NoRigRunning)));
        assert_eq!(choose_rig(vec!["elbow".into()]).unwrap(), "elbow");
        match choose_rig(vec!["a".into(), "b".into()]) {
            Err(CtlError::SeveralRigs { rigs }) => assert_eq!(rigs, ["a", "b"]),
            other => panic!("expected SeveralRigs, got {other:?}"),
        }
    }
}

//! The daemon's side of the IPC contract, run by the (non-real-time) main thread: publishes
//! every state sample the RT thread queued, serves commands, and feeds supervisor
//! heartbeats to the RT thread. Everything iceoryx2 does (it allocates per send) happens
//! here, never in the RT thread.

use std::sync::Arc;
use std::time::{Duration, Instant};

use exo_control::{JointReference, LeadIn, law_available, law_params};
use exo_ipc::services::{self, Access, Ipc};
use exo_ipc::{
    CommandKind, CommandReply, CommandRequest, Heartbeat, IpcError, LAYOUT_VERSION, StateSample,
    StopCause, StopState, SupervisorCheck, Text,
};
use exo_rig::{BusConfig, LawKind, Rig};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;

use crate::link::{Command, Outcome, Refusal, RtLink};
use crate::plan;

/// How long a command may wait for the RT thread's answer (it answers within a cycle).
const RT_ANSWER_TIMEOUT: Duration = Duration::from_millis(500);

/// Publisher, command server and heartbeat subscriber of one rig.
pub struct IpcServer {
    rig: Rig,
    link: Arc<RtLink>,
    describe: String,
    /// The parameter table of the latest `ListParams` from its first page: the later pages
    /// are cut from it, so that a listing is one moment's values, asked for once.
    param_table: String,
    next_token: u64,
    latest: Option<StateSample>,
    published: u64,
    // Field order is drop order: ports before their node.
    publisher: Publisher<Ipc, StateSample, ()>,
    server: Server<Ipc, CommandRequest, (), CommandReply, ()>,
    heartbeats: Subscriber<Ipc, Heartbeat, ()>,
    _node: Node<Ipc>,
}

impl IpcServer {
    /// Opens the rig's services (creating them if needed) and their ports.
    ///
    /// # Errors
    /// [`IpcError`] when iceoryx2 refuses, e.g. another exod already publishes this rig's state.
    pub fn new(rig: &Rig, link: Arc<RtLink>) -> Result<IpcServer, IpcError> {
        let name = &rig.name;
        let node = services::node(&format!("exod-{name}"), false)?;
        let busy = |what: &str, e: &dyn std::fmt::Debug| IpcError::Other {
            service: services::service_name(name, what),
            detail: format!("{e:?} (is another exod running for rig '{name}'?)"),
        };
        let publisher = services::state_service(&node, name, Access::OpenOrCreate)?
            .publisher_builder()
            .create()
            .map_err(|e| busy("state", &e))?;
        let server = services::command_service(&node, name, Access::OpenOrCreate)?
            .server_builder()
            .create()
            .map_err(|e| busy("command", &e))?;
        let heartbeats = services::heartbeat_service(&node, name, Access::OpenOrCreate)?
            .subscriber_builder()
            .create()
            .map_err(|e| busy("supervisor", &e))?;
        Ok(IpcServer {
            describe: describe(rig),
            param_table: String::new(),
            rig: rig.clone(),
            link,
            next_token: 1,
            latest: None,
            published: 0,
            publisher,
            server,
            heartbeats,
            _node: node,
        })
    }

    /// The newest sample the RT thread produced.
    pub fn latest(&self) -> Option<&StateSample> {
        self.latest.as_ref()
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.published
    }

    /// Publishes every queued sample, takes in heartbeats, frees retired tables. Call often:
    /// the sample ring holds 4 s.
    pub fn pump(&mut self) {
        self.publish_queued_samples();
        while let Ok(Some(heartbeat)) = self.heartbeats.receive() {
            if heartbeat.layout_version == LAYOUT_VERSION {
                self.link.note_heartbeat(
                    heartbeat.monotonic_ns,
                    heartbeat.latched != SupervisorCheck::None,
                    heartbeat.violation_present,
                );
            }
        }
        while self.link.retired_tables.pop().is_some() {}
        // Replies nobody waits for: the start-up commands (token 0).
        while let Some(reply) = self.link.replies.pop() {
            if let Outcome::Refused(refusal) = reply.outcome {
                tracing::warn!("start-up command refused: {}", self.refusal_text(refusal));
            }
        }
    }

    /// Answers every pending command request.
    pub fn serve(&mut self) {
        while let Ok(Some(active)) = self.server.receive() {
            let request = *active;
            let reply = if request.layout_version == LAYOUT_VERSION {
                self.handle(&request)
            } else {
                CommandReply::refused(&format!(
                    "message layout v{} refused: this exod speaks v{LAYOUT_VERSION}",
                    request.layout_version
                ))
            };
            if let Err(e) = active.send_copy(reply) {
                tracing::warn!("could not answer a command: {e:?}");
            }
        }
    }

    fn handle(&mut self, request: &CommandRequest) -> CommandReply {
        // The newest state for what the command reads of it (the stop state, the mode).
        self.publish_queued_samples();
        let text = request.text.as_str();
        let result = match request.kind {
            CommandKind::Mode => self.mode(text),
            CommandKind::Enable => self.enable(),
            CommandKind::Disable => self.ask(Command::Disable).map(|_| "disabled".into()),
            CommandKind::Stop => self.stop(request.stop_cause),
            CommandKind::Reset => self.ask(Command::Reset).map(|_| "reset".into()),
            CommandKind::Trajectory => self.trajectory(text),
            CommandKind::ParamGet => match self.param_get(text) {
                Ok((value, unit)) => {
                    let mut reply = CommandReply::accepted(&with_unit(value, &unit));
                    reply.value = value;
                    return reply;
                }
                Err(refused) => Err(refused),
            },
            CommandKind::ParamSet => self.param_set(text, request.value),
            CommandKind::ListModes => Ok(self.list_modes()),
            CommandKind::ListParams => {
                let first_page = request.value.is_nan() || request.value <= 0.0;
                if first_page || self.param_table.is_empty() {
                    match self.list_params() {
                        Ok(table) => self.param_table = table,
                        Err(refused) => return CommandReply::refused(&refused.0),
                    }
                }
                return page(&self.param_table, request.value);
            }
            CommandKind::Describe => return page(&self.describe, request.value),
            CommandKind::Inject => self.inject(text),
        };
        match result {
            Ok(text) => CommandReply::accepted(&text),
            Err(Refused(reason)) => CommandReply::refused(&reason),
        }
    }

    /// Hands `command` to the RT thread and waits for its outcome, publishing meanwhile,
    /// until the sample of the cycle that applied it is published too: the next command
    /// then reads the state this one left (the mode, the stop state).
    fn ask(&mut self, command: Command) -> Result<f64, Refused> {
        let token = self.next_token;
        self.next_token += 1;
        if self.link.push(token, command).is_err() {
            return Err(Refused("the control loop's command queue is full".into()));
        }
        let started = Instant::now();
        let mut answer = None;
        while started.elapsed() < RT_ANSWER_TIMEOUT {
            self.publish_queued_samples();
            while answer.is_none()
                && let Some(reply) = self.link.replies.pop()
            {
                if reply.token == token {
                    answer = Some(reply);
                }
            }
            if let Some(reply) = answer
                && self.latest.is_some_and(|s| s.sequence >= reply.sequence)
            {
                return self.outcome(reply.outcome);
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        // A loop that answered and then stopped publishing (its run ended) still answered.
        match answer {
            Some(reply) => self.outcome(reply.outcome),
            None => Err(Refused(
                "the control loop did not answer (is it shutting down?)".into(),
            )),
        }
    }

    fn outcome(&self, outcome: Outcome) -> Result<f64, Refused> {
        match outcome {
            Outcome::Done => Ok(0.0),
            Outcome::Value(value) => Ok(value),
            Outcome::Refused(refusal) => Err(Refused(self.refusal_text(refusal))),
        }
    }

    fn publish_queued_samples(&mut self) {
        while let Some(sample) = self.link.samples.pop() {
            if self.publisher.send_copy(sample).is_ok() {
                self.published += 1;
            }
            let was_stopping = self
                .latest
                .is_some_and(|s| matches!(s.stop_state, StopState::Stopping | StopState::Stopped));
            self.latest = Some(sample);
            if !was_stopping
                && matches!(sample.stop_state, StopState::Stopping | StopState::Stopped)
            {
                self.log_stop(sample.stop_cause);
            }
        }
    }

    /// One journal line per stop, as it happens, with all that is known of its cause (the
    /// real-time thread logs nothing).
    fn log_stop(&self, cause: StopCause) {
        let text = self.cause_text(cause);
        match cause {
            StopCause::Command | StopCause::Signal | StopCause::RunComplete => {
                tracing::info!(cause = cause.name(), "stop: {text}");
            }
            _ => tracing::warn!(cause = cause.name(), "protective stop: {text}"),
        }
    }

    fn mode(&mut self, name: &str) -> Result<String, Refused> {
        let Some(index) = LawKind::ALL.iter().position(|law| law.name() == name) else {
            let close: Vec<&str> = LawKind::ALL
                .iter()
                .map(|law| law.name())
                .filter(|law| !name.is_empty() && (law.contains(name) || typo_of(law, name)))
                .collect();
            let hint = match close.as_slice() {
                [] => String::new(),
                [one] => format!("did you mean {one}? "),
                more => format!("did you mean one of {}? ", more.join(", ")),
            };
            let runnable: Vec<&str> = LawKind::ALL
                .iter()
                .filter(|law| law_available(**law, &self.rig))
                .map(|law| law.name())
                .collect();
            return Err(Refused(format!(
                "unknown mode '{name}' ({hint}this rig runs: {}; exoctl list-modes shows all)",
                runnable.join(", ")
            )));
        };
        let previous = self.active_law();
        let state = self.latest.map(|sample| sample.stop_state);
        self.ask(Command::Mode(index))?;
        let (Some(previous), Some(state)) = (previous, state) else {
            return Ok(format!("mode {name}"));
        };
        let was = if previous.name() == name {
            "already active".to_string()
        } else {
            format!("was {}", previous.name())
        };
        let kind = LawKind::ALL[index];
        let holds = kind.holds_the_pose_after(previous);
        let next = match state {
            StopState::Enabled if holds => {
                "; driving the rig: it holds the arm where it is (exoctl traj moves it)"
            }
            StopState::Enabled if kind.tracks_reference() => "; driving the rig",
            StopState::Enabled => "; driving the rig: it follows the person, not the trajectory",
            StopState::Disabled if holds => {
                "; the rig is disabled: exoctl enable lets it drive, holding the arm where it \
                 was at this switch"
            }
            StopState::Disabled => "; the rig is disabled: exoctl enable lets it drive",
            StopState::Stopping | StopState::Stopped => {
                "; a stop is latched: exoctl reset, then exoctl enable"
            }
        };
        Ok(format!("mode {name} ({was}){next}"))
    }

    fn enable(&mut self) -> Result<String, Refused> {
        let was_enabled = self
            .latest
            .is_some_and(|sample| sample.stop_state == StopState::Enabled);
        self.ask(Command::Enable)?;
        Ok(if was_enabled {
            "enabled (already)".into()
        } else {
            "enabled: each joint holds where it is, or leads in to its trajectory from there".into()
        })
    }

    fn stop(&mut self, cause: StopCause) -> Result<String, Refused> {
        match cause {
            StopCause::Command | StopCause::Supervisor { .. } => {
                self.ask(Command::Stop(cause))?;
                Ok("stopping".into())
            }
            other => Err(Refused(format!(
                "a stop with cause '{}' cannot be requested",
                other.name()
            ))),
        }
    }

    fn trajectory(&mut self, text: &str) -> Result<String, Refused> {
        let command =
            plan::reference_command(text, &self.rig).map_err(|e| Refused(e.to_string()))?;
        // A switch to a tracking law holds the arm where the person left it and drops the
        // trajectories (Cycle::apply): one given now would never be followed.
        if let Some(law) = self.active_law().filter(|law| !law.tracks_reference()) {
            return Err(Refused(format!(
                "the active law {} follows the person, not a trajectory; switch to a law that \
                 tracks (exoctl mode pid: it holds the arm where it is), then give the \
                 trajectory",
                law.name()
            )));
        }
        let start = match &command {
            Command::Trajectory { joint, trajectory } => Some((*joint, trajectory.sample(0.0))),
            _ => None,
        };
        self.ask(command)?;
        Ok(format!("following {text}{}", self.lead_in_text(start)))
    }

    /// What the cycle that took a trajectory (of `start`: its joint and first reference,
    /// `None` for a table) does next, from its sample: the lead-in from the reference in
    /// force, or what the rig needs first.
    fn lead_in_text(&self, start: Option<(usize, JointReference)>) -> String {
        let Some(sample) = self.latest else {
            return String::new();
        };
        match (sample.stop_state, start) {
            (StopState::Enabled, Some((j, first))) => {
                let from_rad = sample.joints[j].reference_rad;
                let gap_rad = first.q_rad - from_rad;
                if gap_rad.abs() < 0.1f64.to_radians() {
                    return String::new();
                }
                let duration_s = LeadIn::duration_s(gap_rad, self.rig.joints[j].lead_in_rad_s);
                format!(
                    "; it leads in from {:.1} deg, {:+.1} deg over {duration_s:.1} s",
                    from_rad.to_degrees(),
                    gap_rad.to_degrees()
                )
            }
            (StopState::Enabled, None) => {
                "; each joint it drives leads in from its reference".into()
            }
            (StopState::Disabled, _) => {
                "; the rig is disabled: exoctl enable leads it in from where the joint is".into()
            }
            (StopState::Stopping | StopState::Stopped, _) => {
                "; a stop is latched: exoctl reset, then exoctl enable leads it in from where \
                 the joint is"
                    .into()
            }
        }
    }

    /// `law.joint.param` -> indices and the joint's unit for it.
    fn resolve_param(&self, name: &str) -> Result<(usize, usize, usize, String), Refused> {
        // Each refusal names the part that is wrong and lists what that part may be: the
        // list of every full name would not fit a reply on a rig of several joints.
        let parts: Vec<&str> = name.split('.').collect();
        let [law, joint, param] = parts[..] else {
            return Err(Refused(format!(
                "'{name}': a parameter is law.joint.name (e.g. pid.{}.kp), or a bare name of \
                 the active law; exoctl param list lists them",
                self.rig.joints.first().map_or("elbow", |j| j.name.as_str())
            )));
        };
        let law_index = LawKind::ALL
            .iter()
            .position(|kind| kind.name() == law)
            .ok_or_else(|| {
                Refused(format!(
                    "unknown parameter '{name}': no law '{law}' (laws: {})",
                    LawKind::ALL.map(LawKind::name).join(", ")
                ))
            })?;
        let joint_index = self.rig.joint_index(joint).ok_or_else(|| {
            let joints: Vec<&str> = self.rig.joints.iter().map(|j| j.name.as_str()).collect();
            Refused(format!(
                "unknown parameter '{name}': no joint '{joint}' (joints: {})",
                joints.join(", ")
            ))
        })?;
        let specs = law_params(LawKind::ALL[law_index]);
        let param_index = specs
            .iter()
            .position(|spec| spec.name == param)
            .ok_or_else(|| {
                let names: Vec<&str> = specs.iter().map(|spec| spec.name).collect();
                Refused(format!(
                    "unknown parameter '{name}': {law} has no '{param}' (it has: {})",
                    names.join(", ")
                ))
            })?;
        let unit = self.unit(joint_index, specs[param_index].unit);
        Ok((law_index, joint_index, param_index, unit))
    }

    fn unit(&self, joint: usize, unit: &str) -> String {
        unit.replace('E', self.rig.joints[joint].actuator.effort_unit())
    }

    /// The law running now, as the newest sample shows it.
    fn active_law(&self) -> Option<LawKind> {
        self.latest
            .and_then(|sample| LawKind::ALL.get(usize::from(sample.mode)).copied())
    }

    /// The full names `law.joint.param` a name stands for: itself, or for a bare parameter
    /// name (`alpha`) that parameter of the active law on every joint.
    fn expand_param(&self, name: &str) -> Result<Vec<String>, Refused> {
        if name.contains('.') {
            return Ok(vec![name.to_string()]);
        }
        let law = self
            .active_law()
            .ok_or_else(|| Refused(format!("{name}: no state from exod yet to tell the mode")))?;
        let specs = law_params(law);
        if !specs.iter().any(|spec| spec.name == name) {
            let names: Vec<&str> = specs.iter().map(|spec| spec.name).collect();
            return Err(Refused(format!(
                "{name}: the active law {} has no such parameter (it has: {})",
                law.name(),
                names.join(", ")
            )));
        }
        Ok(self
            .rig
            .joints
            .iter()
            .map(|joint| format!("{}.{}.{name}", law.name(), joint.name))
            .collect())
    }

    fn param_get(&mut self, name: &str) -> Result<(f64, String), Refused> {
        let names = self.expand_param(name)?;
        let mut values = Vec::with_capacity(names.len());
        let mut unit = String::new();
        for full in &names {
            let (law, joint, param, u) = self.resolve_param(full)?;
            values.push(self.ask(Command::ParamGet { law, joint, param })?);
            unit = u;
        }
        if values.iter().any(|v| *v != values[0]) {
            let each: Vec<String> = names
                .iter()
                .zip(&values)
                .map(|(n, v)| format!("{n} = {v}"))
                .collect();
            return Err(Refused(format!(
                "{name}: differs between the joints ({}); ask for one",
                each.join(", ")
            )));
        }
        Ok((values[0], unit))
    }

    fn param_set(&mut self, name: &str, value: f64) -> Result<String, Refused> {
        let names = self.expand_param(name)?;
        // Every name is checked before any is set, so a refusal changes nothing.
        let mut resolved = Vec::with_capacity(names.len());
        for full in &names {
            let (law, joint, param, unit) = self.resolve_param(full)?;
            let spec = law_params(LawKind::ALL[law])[param];
            if !spec.allows(value) {
                return Err(Refused(format!(
                    "{full}: must be {} (got {value})",
                    with_unit(spec.range_text(), &unit)
                )));
            }
            resolved.push((law, joint, param, unit));
        }
        let mut lines = Vec::with_capacity(names.len());
        for (full, (law, joint, param, unit)) in names.iter().zip(resolved) {
            self.ask(Command::ParamSet {
                law,
                joint,
                param,
                value,
            })?;
            lines.push(format!("{full} = {}", with_unit(value, &unit)));
        }
        Ok(lines.join("\n"))
    }

    /// Every law, one per line, with the active one and those this rig cannot run marked
    /// (`exoctl mode NAME` says what such a law lacks).
    fn list_modes(&self) -> String {
        let active = self.active_law();
        let lines: Vec<String> = LawKind::ALL
            .iter()
            .map(|law| {
                let note = if active == Some(*law) {
                    "active"
                } else if law_available(*law, &self.rig) {
                    ""
                } else {
                    "not on this rig"
                };
                format!("{:<22}{note}", law.name()).trim_end().to_string()
            })
            .collect();
        lines.join("\n")
    }

    fn list_params(&mut self) -> Result<String, Refused> {
        let mut lines = Vec::new();
        for (law, kind) in LawKind::ALL.iter().enumerate() {
            if !law_available(*kind, &self.rig) {
                continue;
            }
            let joint_names: Vec<String> = self.rig.joints.iter().map(|j| j.name.clone()).collect();
            for (joint, joint_name) in joint_names.iter().enumerate() {
                for (param, spec) in law_params(*kind).iter().enumerate() {
                    let value = self.ask(Command::ParamGet { law, joint, param })?;
                    let unit = self.unit(joint, spec.unit);
                    lines.push(format!(
                        "{}.{}.{} = {} ({})",
                        kind.name(),
                        joint_name,
                        spec.name,
                        with_unit(value, &unit),
                        spec.range_text()
                    ));
                }
            }
        }
        Ok(lines.join("\n"))
    }

    fn inject(&mut self, text: &str) -> Result<String, Refused> {
        if self.rig.bus != BusConfig::Virtual {
            return Err(Refused(self.refusal_text(Refusal::NotSimulated)));
        }
        let injection =
            plan::parse_injection(text, &self.rig).map_err(|e| Refused(e.to_string()))?;
        self.ask(injection)?;
        Ok(format!("injecting {text}"))
    }

    /// A refusal in words, naming joints and values.
    pub fn refusal_text(&self, refusal: Refusal) -> String {
        match refusal {
            Refusal::StopLatched(cause) => format!(
                "a stop is latched ({}); reset it first",
                self.cause_text(cause)
            ),
            Refusal::SupervisorSilent { age_ns } => {
                if age_ns == u64::MAX {
                    "the supervisor is required and has not been heard from".into()
                } else {
                    format!(
                        "the supervisor is required and silent (last heartbeat {:.0} ms ago)",
                        age_ns as f64 / 1e6
                    )
                }
            }
            Refusal::SupervisorLatched => {
                "the supervisor holds a latched violation; reset the rig once it is gone".into()
            }
            Refusal::CausePresent(cause) => {
                let mut text = format!("the cause is still present ({})", self.cause_text(cause));
                if let (StopCause::JointLimit { joint }, BusConfig::Virtual) =
                    (cause, &self.rig.bus)
                    && let Some(joint) = self.rig.joints.get(usize::from(joint))
                {
                    // A limp simulated joint rests on its end stop, and nobody is there to
                    // lift it.
                    text.push_str(&format!(
                        "; on the simulator, `exoctl inject --joint {} --torque-nm T \
                         --duration-ms D` pushes it back inside, and enable works once it is \
                         there and slow",
                        joint.name
                    ));
                }
                text
            }
            Refusal::NotSimulated => format!(
                "rig '{}' runs on a real bus: injection is for the virtual bus only",
                self.rig.name
            ),
            Refusal::LawUnavailable(law) => format!(
                "{}; nothing was changed",
                law.unmet_need(&self.rig)
                    .unwrap_or_else(|| format!("law '{}' is not available", law.name()))
            ),
        }
    }

    fn cause_text(&self, cause: StopCause) -> String {
        if let Some(law) = cause.law() {
            let law = LawKind::ALL
                .get(law)
                .map_or_else(|| format!("#{law}"), |kind| kind.name().to_string());
            let joint = cause
                .joint()
                .and_then(|j| self.rig.joints.get(j))
                .map_or_else(String::new, |joint| format!(" on joint {}", joint.name));
            return format!(
                "law_fault: the control law {law} faulted (a non-finite value{joint}; its \
                 command was not sent), detected by {}",
                cause.detected_by()
            );
        }
        let mut text = match (cause.supervisor_check(), cause.bus_fault()) {
            (Some(check), _) => format!("supervisor: {}", check.name()),
            (None, Some((fault, position))) => {
                let device = position.map_or_else(String::new, |p| {
                    let name = match &self.rig.bus {
                        exo_rig::BusConfig::EtherCat(segment) => segment
                            .subdevices
                            .get(usize::from(p))
                            .map_or("?", |s| s.name.as_str()),
                        _ => "?",
                    };
                    format!(" at SubDevice {p} ('{name}')")
                });
                format!("bus_fault: {}{device}", fault.name())
            }
            (None, None) => cause.name().to_string(),
        };
        if let Some(joint) = cause.joint().and_then(|j| self.rig.joints.get(j)) {
            text.push_str(&format!(" on {}", joint.name));
            if let Some(sample) = &self.latest {
                let j = cause.joint().unwrap_or(0);
                text.push_str(&format!(
                    " at {:.2} deg, limits {:.2}..{:.2} deg",
                    sample.joints[j].q_rad.to_degrees(),
                    joint.limits.min_rad.to_degrees(),
                    joint.limits.max_rad.to_degrees()
                ));
            }
        }
        if let Some(sensor) = cause.sensor_fault() {
            text.push_str(&format!(
                ", sensor {}: {}",
                sensor.name(),
                sensor.explanation()
            ));
        }
        text.push_str(&format!(", detected by {}", cause.detected_by()));
        text
    }
}

/// A refused command's reason.
struct Refused(String);

/// `value unit`, or the value alone for a parameter without a unit (`alpha`).
fn with_unit(value: impl std::fmt::Display, unit: &str) -> String {
    if unit.is_empty() {
        value.to_string()
    } else {
        format!("{value} {unit}")
    }
}

/// One page of a reply longer than a message holds (a rig's parameter table, or its
/// description with eight long joint names): the text from byte `from` (the request's
/// value), as much as fits, cut at a character boundary; the reply's value is where the next
/// page starts, or -1 after the last.
fn page(text: &str, from: f64) -> CommandReply {
    let mut start = if from.is_finite() && from > 0.0 {
        (from as usize).min(text.len())
    } else {
        0
    };
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let rest = Text::truncated(&text[start..]);
    let end = start + rest.as_str().len();
    let mut reply = CommandReply::accepted(rest.as_str());
    reply.value = if end >= text.len() { -1.0 } else { end as f64 };
    reply
}

/// The JSON answer to `Describe` (see `exo_ipc::CommandKind::Describe`).
pub fn describe(rig: &Rig) -> String {
    let joints: Vec<_> = rig
        .joints
        .iter()
        .map(|joint| {
            serde_json::json!({
                "name": joint.name,
                "actuator": joint.actuator.kind_name(),
                "min_deg": joint.limits.min_rad.to_degrees(),
                "max_deg": joint.limits.max_rad.to_degrees(),
                "cuff_sensor": joint.cuff_sensor.is_some(),
                "load_cells": joint.load_cells.is_some(),
            })
        })
        .collect();
    serde_json::json!({
        "rig": rig.name,
        "period_us": rig.period_ns as f64 / 1000.0,
        "laws": LawKind::ALL.map(LawKind::name),
        "joints": joints,
        "supervisor_required": rig.supervisor.required,
    })
    .to_string()
}

/// Whether `typed` is `name` with a typo: at most two letters inserted, dropped or changed
/// (Levenshtein distance), and no more than a third of the name.
fn typo_of(name: &str, typed: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (name.chars().collect(), typed.chars().collect());
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    let distance = row[b.len()];
    distance <= 2 && 3 * distance <= a.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_ipc::TEXT_CAPACITY;

    #[test]
    fn typos_of_a_mode_name_are_recognised() {
        assert!(typo_of("fuzzy-zero-force", "fuzy-zero-force")); // one dropped
        assert!(typo_of("fuzzy-zero-force", "fuzzy-zreo-force")); // two changed
        assert!(typo_of("fuzzy-zero-force", "fuzzy_zero_force"));
        assert!(!typo_of("fuzzy-zero-force", "fuzzy-force")); // five dropped
        assert!(typo_of("pid", "pd")); // one in three
        assert!(!typo_of("pd", "pid")); // one in two: too much of the name
        assert!(!typo_of("pd", "pi"));
        assert!(typo_of("transparent", "transparant"));
    }

    /// Pages, asked for as a client does, give back the text byte for byte, each page within
    /// a message and cut at a character boundary, and the last says so.
    #[test]
    fn pages_reassemble_a_long_text() {
        let text = format!("{}{}", "a".repeat(700), "é".repeat(1500));
        let (mut whole, mut from, mut pages) = (String::new(), 0.0, 0);
        loop {
            let reply = page(&text, from);
            assert!(reply.accepted);
            assert!(reply.text.as_str().len() <= TEXT_CAPACITY);
            whole.push_str(reply.text.as_str());
            pages += 1;
            if reply.value < 0.0 {
                break;
            }
            assert!(reply.value > from, "page {pages} moves on");
            from = reply.value;
        }
        assert_eq!(whole, text);
        assert_eq!(pages, 4, "{} bytes", text.len());
        // A short text is one page; an offset past the end or inside a character is safe.
        assert_eq!(page("pid", 0.0).value, -1.0);
        assert_eq!(page("pid", 10.0).text.as_str(), "");
        assert_eq!(page("é", 1.0).text.as_str(), "é");
    }

    /// A parameter without a unit (`alpha`) reads `0.5`, not `0.5 ` with a space.
    #[test]
    fn a_value_without_a_unit_has_no_trailing_space() {
        assert_eq!(with_unit(0.5, ""), "0.5");
        assert_eq!(with_unit("[0, 1]", ""), "[0, 1]");
        assert_eq!(with_unit(44.97, "N m/rad"), "44.97 N m/rad");
    }

    /// The description of a rig with eight joints with long names is longer than a message:
    /// it is paged, not cut.
    #[test]
    fn eight_long_joint_names_do_not_fit_one_message() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs/upper-limb-5dof-torque.toml");
        let mut rig = Rig::load(&path, &[]).expect("rig file");
        while rig.joints.len() < exo_ipc::MAX_JOINTS {
            rig.joints.push(rig.joints[0].clone());
        }
        for (j, joint) in rig.joints.iter_mut().enumerate() {
            joint.name = format!("shoulder_internal_external_rotation_{j}");
        }
        let text = describe(&rig);
        assert!(text.len() > TEXT_CAPACITY, "{} bytes", text.len());
        let first = page(&text, 0.0);
        let second = page(&text, first.value);
        assert_eq!(second.value, -1.0, "two pages");
        let whole = format!("{}{}", first.text.as_str(), second.text.as_str());
        let parsed: serde_json::Value = serde_json::from_str(&whole).expect("JSON");
        assert_eq!(
            parsed["joints"][7]["name"],
            "shoulder_internal_external_rotation_7"
        );
    }
}

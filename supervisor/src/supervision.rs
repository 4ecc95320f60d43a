//! What the supervisor decides, sample by sample: latch, stop requests, hooks, heartbeat
//! contents. No IPC and no clock here ([`mod@crate::run`] does both), so the decisions can be
//! tested with crafted samples.
//!
//! ```text
//!               first violation: latch, Stop (first), on_fault
//!   Clear ---------------------------------------------------------> Latched(finding)
//!     ^                                                                |   |
//!     |   exod goes Stopping/Stopped -> Disabled (operator reset)      |   | exod still Enabled or
//!     +--------------------- and no violation present ----------------+   | Disabled: Stop again,
//!                                                                          | every 100 ms
//!                                                                          +--> (stays Latched)
//! ```

use exo_ipc::{Heartbeat, LAYOUT_VERSION, StateSample, StopState, SupervisorCheck};
use exo_rig::{LawKind, Rig};

use crate::checker::{Checker, Finding, Staleness};
use crate::hooks::HookEvent;

/// While latched and exod does not show a stop, the Stop request is repeated this often
/// (it may have been lost, or exod restarted and forgot it), ns.
pub const STOP_RESEND_NS: u64 = 100_000_000;

/// Something the IPC side must do, in the order given.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Send exod a Stop request with `StopCause::Supervisor { check, joint }` of `finding`.
    SendStop(Finding),
    /// Start the hook of `event` with these `EXO_CAUSE`, `EXO_JOINT`, `EXO_MODE` (the law of
    /// the newest sample; empty before the first).
    Hook {
        /// Which hook.
        event: HookEvent,
        /// `EXO_CAUSE`.
        cause: String,
        /// `EXO_JOINT` (joint name or empty).
        joint: String,
        /// `EXO_MODE` (law name).
        mode: String,
    },
    /// exod stopped cleanly and went away: drop the ports and wait for it again.
    Disconnect,
}

/// The newest sample of the session, as far as transitions need it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Previous {
    stop_state: StopState,
    mode: u8,
}

/// The supervisor's state between samples.
#[derive(Debug, Clone)]
pub struct Supervision {
    checker: Checker,
    joint_names: Vec<String>,
    latched: Option<Finding>,
    violation_present: bool,
    last_checked_sequence: u64,
    previous: Option<Previous>,
    last_stop_ns: Option<u64>,
    resends: u64,
}

impl Supervision {
    /// Supervision of `rig` with its `[supervisor]` limits.
    pub fn new(rig: &Rig) -> Supervision {
        Supervision {
            checker: Checker::new(
                &rig.supervisor.limits,
                &rig.supervisor.max_following_error_rad,
                rig.supervisor.stale_after_s,
            ),
            joint_names: rig.joints.iter().map(|j| j.name.clone()).collect(),
            latched: None,
            violation_present: false,
            last_checked_sequence: 0,
            previous: None,
            last_stop_ns: None,
            resends: 0,
        }
    }

    /// The latched finding, if any.
    pub fn latched(&self) -> Option<Finding> {
        self.latched
    }

    /// Whether the newest sample violates a check of its own (position, velocity, finite).
    pub fn violation_present(&self) -> bool {
        self.violation_present
    }

    /// Checks one sample received at `now_ns` (CLOCK_MONOTONIC) and appends what to do.
    pub fn on_sample(&mut self, sample: &StateSample, now_ns: u64, actions: &mut Vec<Action>) {
        let verdict = self.checker.check(sample, now_ns);
        self.last_checked_sequence = sample.sequence;
        self.violation_present = verdict.sample.is_some();
        let previous = self.previous.replace(Previous {
            stop_state: sample.stop_state,
            mode: sample.mode,
        });

        // The stop goes out before anything else this sample causes. Limits guard motion the
        // actuators drive, as in exod's interlock: beyond them while disabled or stopped (an
        // arm falling back after a vent) is no new fault, though it still counts as present
        // (it holds a latch and keeps exod from being reset).
        let driven = sample.stop_state == StopState::Enabled;
        if let Some(finding) = verdict.first()
            && (driven
                || !matches!(
                    finding,
                    Finding::JointLimit { .. } | Finding::VelocityLimit { .. }
                ))
        {
            self.violation(finding, now_ns, actions);
        }
        if let Some(latched) = self.latched {
            self.keep_or_clear(latched, sample, previous, now_ns, actions);
        }

        let mode = self.mode_name(sample.mode);
        if let Some(previous) = previous {
            if previous.stop_state != sample.stop_state {
                tracing::info!(
                    "exod: {:?} -> {:?} (cause {})",
                    previous.stop_state,
                    sample.stop_state,
                    sample.stop_cause.name()
                );
            }
            let stopped = |state| matches!(state, StopState::Stopping | StopState::Stopped);
            if stopped(sample.stop_state) && !stopped(previous.stop_state) {
                let cause = sample.stop_cause;
                let joint = self.joint_name(cause.joint());
                // A law fault names its law: EXO_MODE is the law that faulted.
                let mode = cause
                    .law()
                    .map_or_else(|| mode.clone(), |law| self.mode_name(law as u8));
                if cause.law().is_some() {
                    let on = if joint.is_empty() {
                        String::new()
                    } else {
                        format!(" on joint {joint}")
                    };
                    tracing::warn!(
                        "exod: the control law {mode} faulted (a non-finite value{on}; its \
                         command was not sent): protective stop"
                    );
                }
                actions.push(Action::Hook {
                    event: HookEvent::Stop,
                    cause: cause.name().to_string(),
                    joint,
                    mode,
                });
            }
            if previous.mode != sample.mode {
                tracing::info!(
                    "exod: control law {} -> {mode}",
                    self.mode_name(previous.mode)
                );
                actions.push(Action::Hook {
                    event: HookEvent::ModeChange,
                    cause: String::new(),
                    joint: String::new(),
                    mode,
                });
            }
        }
    }

    /// Looks at the clock between samples: a stream silent while the rig moves is a fault;
    /// silent at rest means exod went away cleanly.
    pub fn on_tick(&mut self, now_ns: u64, actions: &mut Vec<Action>) {
        match self.checker.staleness(now_ns) {
            Staleness::Fresh => {}
            Staleness::Stale(finding) => self.violation(finding, now_ns, actions),
            Staleness::Quiet => {
                tracing::info!(
                    "exod stopped publishing with the rig at rest (not a fault); waiting for exod"
                );
                actions.push(Action::Disconnect);
            }
        }
    }

    /// The ports were dropped: the next sample starts a new session.
    pub fn on_disconnect(&mut self) {
        self.checker.new_session();
        self.previous = None;
        self.violation_present = false;
    }

    /// The heartbeat to publish now.
    pub fn heartbeat(&self, sequence: u64, monotonic_ns: u64) -> Heartbeat {
        Heartbeat {
            layout_version: LAYOUT_VERSION,
            sequence,
            monotonic_ns,
            last_checked_sequence: self.last_checked_sequence,
            latched: self.latched.map_or(SupervisorCheck::None, Finding::check),
            latched_joint: self.latched.map_or(u8::MAX, Finding::joint),
            violation_present: self.violation_present,
        }
    }

    /// A finding: the first one latches and stops the rig; later ones are only logged.
    fn violation(&mut self, finding: Finding, now_ns: u64, actions: &mut Vec<Action>) {
        if let Some(latched) = self.latched {
            if finding.check() != latched.check() || finding.joint() != latched.joint() {
                tracing::debug!(check = finding.check().name(), "while latched: {finding}");
            }
            return;
        }
        let joint = self.joint_name((finding.joint() != u8::MAX).then_some(finding.joint().into()));
        tracing::error!(
            check = finding.check().name(),
            joint = %joint,
            "{finding}: protective stop"
        );
        self.latched = Some(finding);
        self.last_stop_ns = Some(now_ns);
        self.resends = 0;
        actions.push(Action::SendStop(finding));
        actions.push(Action::Hook {
            event: HookEvent::Fault,
            cause: finding.check().name().to_string(),
            joint,
            mode: self
                .previous
                .map(|p| self.mode_name(p.mode))
                .unwrap_or_default(),
        });
    }

    /// While latched: clear on an operator reset without a violation; repeat the stop while
    /// exod does not show one.
    fn keep_or_clear(
        &mut self,
        latched: Finding,
        sample: &StateSample,
        previous: Option<Previous>,
        now_ns: u64,
        actions: &mut Vec<Action>,
    ) {
        let was_stopped = previous
            .is_some_and(|p| matches!(p.stop_state, StopState::Stopping | StopState::Stopped));
        match sample.stop_state {
            StopState::Disabled if was_stopped && !self.violation_present => {
                tracing::info!(
                    check = latched.check().name(),
                    "exod was reset and no violation is present: latch cleared"
                );
                self.latched = None;
                self.last_stop_ns = None;
            }
            StopState::Enabled | StopState::Disabled => {
                let due = self
                    .last_stop_ns
                    .is_none_or(|sent| now_ns.saturating_sub(sent) >= STOP_RESEND_NS);
                if due {
                    if self.resends == 0 {
                        tracing::warn!(
                            state = ?sample.stop_state,
                            "latched, but exod shows no stop: repeating the Stop request"
                        );
                    }
                    self.resends += 1;
                    self.last_stop_ns = Some(now_ns);
                    actions.push(Action::SendStop(latched));
                }
            }
            StopState::Stopping | StopState::Stopped => {}
        }
    }

    fn joint_name(&self, joint: Option<usize>) -> String {
        joint
            .and_then(|j| self.joint_names.get(j))
            .cloned()
            .unwrap_or_default()
    }

    fn mode_name(&self, mode: u8) -> String {
        LawKind::ALL
            .get(mode as usize)
            .map_or_else(|| mode.to_string(), |law| law.name().to_string())
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use exo_ipc::StopCause;

    use super::*;

    const MS: u64 = 1_000_000;

    fn rig() -> Rig {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../config/rigs/virtual-elbow.toml"
        );
        Rig::load(Path::new(path), &["supervisor.joints[0].max_deg=60".into()]).expect("rig")
    }

    fn sample(sequence: u64, state: StopState, q_deg: f64) -> StateSample {
        let mut sample = StateSample {
            joint_count: 1,
            sequence,
            stop_state: state,
            ..StateSample::default()
        };
        sample.joints[0].q_rad = q_deg.to_radians();
        sample
    }

    fn stops(actions: &[Action]) -> usize {
        actions
            .iter()
            .filter(|a| matches!(a, Action::SendStop(_)))
            .count()
    }

    #[test]
    fn first_violation_latches_sends_stop_first_then_fault_hook() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 10.0), 0, &mut actions);
        assert!(actions.is_empty());
        sup.on_sample(&sample(1, StopState::Enabled, 61.0), MS, &mut actions);
        assert!(
            matches!(actions[0], Action::SendStop(f) if f.check() == SupervisorCheck::JointLimit && f.joint() == 0)
        );
        assert_eq!(
            actions[1],
            Action::Hook {
                event: HookEvent::Fault,
                cause: "joint_limit".into(),
                joint: "elbow".into(),
                mode: "pid".into()
            }
        );
        let hb = sup.heartbeat(7, 123);
        assert_eq!(
            (hb.sequence, hb.monotonic_ns, hb.last_checked_sequence),
            (7, 123, 1)
        );
        assert_eq!(
            (hb.latched, hb.latched_joint),
            (SupervisorCheck::JointLimit, 0)
        );
        assert!(hb.violation_present);
    }

    #[test]
    fn a_joint_behind_its_reference_under_pid_is_stopped_and_released_after_the_stop() {
        // The elbow's own following limit, 30 deg by default (virtual-elbow.toml sets none).
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        let behind = |sequence, state, q_deg, reference_deg: f64| {
            let mut s = sample(sequence, state, q_deg);
            s.joints[0].reference_rad = reference_deg.to_radians();
            s
        };
        sup.on_sample(&behind(0, StopState::Enabled, 10.0, 39.5), 0, &mut actions);
        assert!(actions.is_empty(), "29.5 deg behind is inside: {actions:?}");
        sup.on_sample(&behind(1, StopState::Enabled, 10.0, 40.5), MS, &mut actions);
        assert!(
            matches!(actions[0], Action::SendStop(f) if f.check() == SupervisorCheck::FollowingError && f.joint() == 0),
            "{actions:?}"
        );
        assert!(matches!(&actions[1], Action::Hook { cause, .. } if cause == "following_error"));
        assert_eq!(sup.heartbeat(0, 0).latched, SupervisorCheck::FollowingError);
        // Stopped, the arm is still 30.5 deg from the stale reference: no motion is driven,
        // so nothing is present, and the operator's reset clears the latch.
        for (k, state) in [StopState::Stopping, StopState::Stopped, StopState::Disabled]
            .into_iter()
            .enumerate()
        {
            let k = k as u64 + 2;
            sup.on_sample(&behind(k, state, 10.0, 40.5), k * MS, &mut actions);
            assert!(!sup.violation_present(), "{state:?}");
        }
        assert_eq!(sup.latched(), None);
    }

    #[test]
    fn latch_holds_through_the_stop_and_clears_on_reset_without_violation() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 61.0), 0, &mut actions);
        assert_eq!(stops(&actions), 1);
        actions.clear();
        let mut stopping = sample(1, StopState::Stopping, 61.0);
        stopping.stop_cause = StopCause::Supervisor {
            check: SupervisorCheck::JointLimit,
            joint: 0,
        };
        sup.on_sample(&stopping, MS, &mut actions);
        // The on_stop hook, with the cause and joint exod reports.
        assert_eq!(
            actions,
            [Action::Hook {
                event: HookEvent::Stop,
                cause: "supervisor".into(),
                joint: "elbow".into(),
                mode: "pid".into()
            }]
        );
        actions.clear();
        let mut stopped = sample(2, StopState::Stopped, 59.0);
        stopped.stop_cause = stopping.stop_cause;
        sup.on_sample(&stopped, 2 * MS, &mut actions);
        assert!(
            actions.is_empty(),
            "on_stop fires once per stop: {actions:?}"
        );
        assert!(sup.latched().is_some());
        assert!(!sup.violation_present());
        sup.on_sample(&sample(3, StopState::Disabled, 59.0), 3 * MS, &mut actions);
        assert_eq!(sup.latched(), None);
        assert_eq!(sup.heartbeat(0, 0).latched, SupervisorCheck::None);
        assert_eq!(sup.heartbeat(0, 0).latched_joint, u8::MAX);
    }

    #[test]
    fn a_law_fault_stop_runs_on_stop_with_the_law_and_joint_and_latches_nothing() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 10.0), 0, &mut actions);
        let mut stopping = sample(1, StopState::Stopping, 10.0);
        // ann-ukf (LawKind::ALL[1]) on the elbow; the sample's mode is still pid's index.
        stopping.stop_cause = StopCause::LawFault { law: 1, joint: 0 };
        sup.on_sample(&stopping, MS, &mut actions);
        assert_eq!(
            actions,
            [Action::Hook {
                event: HookEvent::Stop,
                cause: "law_fault".into(),
                joint: "elbow".into(),
                mode: "ann-ukf".into()
            }]
        );
        // exod's own stop: the supervisor has nothing to latch and no stop to send.
        assert_eq!(sup.latched(), None);
        assert!(!sup.violation_present());
        actions.clear();
        // A law that cannot tell the joint: EXO_JOINT is empty.
        sup.on_sample(&sample(2, StopState::Disabled, 10.0), 2 * MS, &mut actions);
        sup.on_sample(&sample(3, StopState::Enabled, 10.0), 3 * MS, &mut actions);
        let mut stopped = sample(4, StopState::Stopped, 10.0);
        stopped.stop_cause = StopCause::LawFault {
            law: 0,
            joint: u8::MAX,
        };
        sup.on_sample(&stopped, 4 * MS, &mut actions);
        assert_eq!(
            actions,
            [Action::Hook {
                event: HookEvent::Stop,
                cause: "law_fault".into(),
                joint: String::new(),
                mode: "pid".into()
            }]
        );
    }

    #[test]
    fn reset_while_the_violation_is_present_keeps_the_latch() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 61.0), 0, &mut actions);
        sup.on_sample(&sample(1, StopState::Stopped, 61.0), MS, &mut actions);
        sup.on_sample(&sample(2, StopState::Disabled, 61.0), 2 * MS, &mut actions);
        assert!(sup.latched().is_some());
    }

    #[test]
    fn stop_is_repeated_while_exod_shows_none() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 61.0), 0, &mut actions);
        assert_eq!(stops(&actions), 1);
        for seq in 1..=250 {
            sup.on_sample(
                &sample(seq, StopState::Enabled, 10.0),
                seq * MS,
                &mut actions,
            );
        }
        // At 100 ms and 200 ms.
        assert_eq!(stops(&actions), 3);
    }

    #[test]
    fn silence_while_enabled_latches_stale_and_at_rest_disconnects() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Enabled, 10.0), 0, &mut actions);
        sup.on_tick(49 * MS, &mut actions);
        assert!(actions.is_empty());
        sup.on_tick(50 * MS, &mut actions);
        assert!(matches!(actions[0], Action::SendStop(f) if f.check() == SupervisorCheck::Stale));
        assert_eq!(sup.heartbeat(0, 0).latched_joint, u8::MAX);
        // Only once.
        sup.on_tick(60 * MS, &mut actions);
        assert_eq!(stops(&actions), 1);

        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        sup.on_sample(&sample(0, StopState::Disabled, 10.0), 0, &mut actions);
        sup.on_tick(50 * MS, &mut actions);
        assert_eq!(actions, [Action::Disconnect]);
        assert_eq!(sup.latched(), None);
    }

    #[test]
    fn mode_change_fires_its_hook_with_the_law_name() {
        let mut sup = Supervision::new(&rig());
        let mut actions = Vec::new();
        let mut first = sample(0, StopState::Enabled, 10.0);
        first.mode = 3;
        sup.on_sample(&first, 0, &mut actions);
        assert!(actions.is_empty(), "no change seen on the first sample");
        sup.on_sample(&sample(1, StopState::Enabled, 10.0), MS, &mut actions);
        assert_eq!(
            actions,
            [Action::Hook {
                event: HookEvent::ModeChange,
                cause: String::new(),
                joint: String::new(),
                mode: "pid".into()
            }]
        );
    }
}

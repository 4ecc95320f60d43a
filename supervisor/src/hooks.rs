//! Hooks: the rig file's commands run on events (`[supervisor.hooks]`).
//!
//! A hook is an argv (program and arguments, no shell) run with the event in its
//! environment: `EXO_RIG`, `EXO_EVENT` (`stop`, `fault`, `mode_change`), `EXO_CAUSE`,
//! `EXO_JOINT` and `EXO_MODE` (empty when they do not apply). Each runs in its own thread
//! and its own process group, so it can neither block the check loop nor outlive its
//! timeout with children of its own: at the timeout the whole group gets SIGKILL. Whatever
//! goes wrong with a hook is logged and otherwise ignored; a hook is a notification, never
//! part of the safety path.

use std::fmt;
use std::io;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use exo_rig::SupervisorHooks;
use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;

/// Hooks running at once at most; a burst beyond this (a flapping mode, say) is dropped
/// with a warning rather than piling up processes.
pub const MAX_RUNNING_HOOKS: usize = 16;

/// How often a running hook is looked at.
const POLL: Duration = Duration::from_millis(5);

/// What happened, as `EXO_EVENT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HookEvent {
    /// The rig entered `Stopping` or `Stopped` (`on_stop`).
    Stop,
    /// The supervisor found a violation itself (`on_fault`).
    Fault,
    /// The control law changed (`on_mode_change`).
    ModeChange,
}

impl HookEvent {
    /// The value of `EXO_EVENT`.
    pub fn name(self) -> &'static str {
        match self {
            HookEvent::Stop => "stop",
            HookEvent::Fault => "fault",
            HookEvent::ModeChange => "mode_change",
        }
    }
}

/// The environment of one hook run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HookContext {
    /// `EXO_RIG`: rig name.
    pub rig: String,
    /// `EXO_EVENT`.
    pub event: HookEvent,
    /// `EXO_CAUSE`: stop cause name (`StopCause::name`) or the supervisor check name.
    pub cause: String,
    /// `EXO_JOINT`: joint name, empty when the event is not about one joint.
    pub joint: String,
    /// `EXO_MODE`: name of the active control law, empty when unknown; for a `law_fault`
    /// stop, the law that faulted.
    pub mode: String,
}

/// How a hook run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum HookOutcome {
    /// Exit status 0.
    Succeeded,
    /// Non-zero exit, or killed by a signal it did not get from us.
    Failed {
        /// Exit code, if it exited.
        code: Option<i32>,
        /// Signal number, if a signal ended it.
        signal: Option<i32>,
    },
    /// Still running at the timeout: its process group was killed.
    TimedOut {
        /// The timeout, ms.
        after_ms: u64,
    },
    /// The program could not be started (not found, not executable, empty argv).
    SpawnFailed {
        /// What kind of error.
        kind: io::ErrorKind,
        /// The OS message.
        detail: String,
    },
}

impl HookOutcome {
    /// Whether the hook ran and exited 0.
    pub fn is_success(&self) -> bool {
        *self == HookOutcome::Succeeded
    }
}

impl fmt::Display for HookOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HookOutcome::Succeeded => write!(f, "exited 0"),
            HookOutcome::Failed {
                code: Some(code), ..
            } => write!(f, "exited with status {code}"),
            HookOutcome::Failed {
                signal: Some(signal),
                ..
            } => write!(f, "killed by signal {signal}"),
            HookOutcome::Failed { .. } => write!(f, "failed"),
            HookOutcome::TimedOut { after_ms } => {
                write!(f, "still running after {after_ms} ms: killed")
            }
            HookOutcome::SpawnFailed { detail, .. } => write!(f, "could not be started: {detail}"),
        }
    }
}

/// Runs `argv` with the environment of `context` and waits for it, at most `timeout`.
/// Blocking: [`HookRunner`] calls it on a thread of its own.
pub fn run_hook(argv: &[String], context: &HookContext, timeout: Duration) -> HookOutcome {
    let Some((program, args)) = argv.split_first() else {
        return HookOutcome::SpawnFailed {
            kind: io::ErrorKind::InvalidInput,
            detail: "empty argv".to_string(),
        };
    };
    let mut command = Command::new(program);
    command
        .args(args)
        .stdin(Stdio::null())
        .env("EXO_RIG", &context.rig)
        .env("EXO_EVENT", context.event.name())
        .env("EXO_CAUSE", &context.cause)
        .env("EXO_JOINT", &context.joint)
        .env("EXO_MODE", &context.mode)
        // Its own process group, so that a timeout kills what it started too.
        .process_group(0);
    let child = match command.spawn() {
        Ok(child) => child,
        Err(error) => {
            return HookOutcome::SpawnFailed {
                kind: error.kind(),
                detail: error.to_string(),
            };
        }
    };
    wait_or_kill(child, timeout)
}

fn wait_or_kill(mut child: Child, timeout: Duration) -> HookOutcome {
    let deadline = Instant::now() + timeout;
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() => return HookOutcome::Succeeded,
            Ok(Some(status)) => {
                return HookOutcome::Failed {
                    code: status.code(),
                    signal: status.signal(),
                };
            }
            Ok(None) => {}
            Err(_) => {
                kill_group(&mut child);
                return HookOutcome::Failed {
                    code: None,
                    signal: None,
                };
            }
        }
        let now = Instant::now();
        if now >= deadline {
            kill_group(&mut child);
            return HookOutcome::TimedOut {
                after_ms: timeout.as_millis() as u64,
            };
        }
        std::thread::sleep(POLL.min(deadline - now));
    }
}

/// SIGKILL to the hook's process group (its pid is the group id), then reaps it.
fn kill_group(child: &mut Child) {
    if let Ok(pid) = i32::try_from(child.id()) {
        let _ = killpg(Pid::from_raw(pid), Signal::SIGKILL);
    }
    // The group kill covers the child; this is for the case it already left the group.
    let _ = child.kill();
    let _ = child.wait();
}

/// Starts the rig's hooks on their own threads.
#[derive(Debug, Clone)]
pub struct HookRunner {
    rig: String,
    hooks: SupervisorHooks,
    running: Arc<AtomicUsize>,
}

impl HookRunner {
    /// The hooks of rig `rig`.
    pub fn new(rig: &str, hooks: &SupervisorHooks) -> HookRunner {
        HookRunner {
            rig: rig.to_string(),
            hooks: hooks.clone(),
            running: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// The argv configured for `event` (empty: none).
    pub fn argv(&self, event: HookEvent) -> &[String] {
        match event {
            HookEvent::Stop => &self.hooks.on_stop,
            HookEvent::Fault => &self.hooks.on_fault,
            HookEvent::ModeChange => &self.hooks.on_mode_change,
        }
    }

    /// Hooks running now.
    pub fn running(&self) -> usize {
        self.running.load(Ordering::Relaxed)
    }

    /// Starts the hook of `event`, if one is configured, on a thread of its own, and returns
    /// at once. The thread logs a failure (`tracing::warn`) and returns the outcome.
    /// `None` when no hook is configured, too many are running, or no thread could be made.
    pub fn fire(
        &self,
        event: HookEvent,
        cause: &str,
        joint: &str,
        mode: &str,
    ) -> Option<JoinHandle<HookOutcome>> {
        let argv = self.argv(event).to_vec();
        if argv.is_empty() {
            return None;
        }
        if self.running.fetch_add(1, Ordering::AcqRel) >= MAX_RUNNING_HOOKS {
            self.running.fetch_sub(1, Ordering::AcqRel);
            tracing::warn!(
                event = event.name(),
                "hook not run: {MAX_RUNNING_HOOKS} hooks are still running"
            );
            return None;
        }
        let context = HookContext {
            rig: self.rig.clone(),
            event,
            cause: cause.to_string(),
            joint: joint.to_string(),
            mode: mode.to_string(),
        };
        let timeout = Duration::from_secs_f64(self.hooks.timeout_s);
        let running = Arc::clone(&self.running);
        let spawned = std::thread::Builder::new()
            .name(format!("hook-{}", event.name()))
            .spawn(move || {
                let outcome = run_hook(&argv, &context, timeout);
                running.fetch_sub(1, Ordering::AcqRel);
                if outcome.is_success() {
                    tracing::debug!(event = event.name(), program = %argv[0], "hook {outcome}");
                } else {
                    tracing::warn!(event = event.name(), program = %argv[0], "hook {outcome}");
                }
                outcome
            });
        match spawned {
            Ok(handle) => Some(handle),
            Err(error) => {
                self.running.fetch_sub(1, Ordering::AcqRel);
                tracing::warn!(event = event.name(), "hook not run: no thread: {error}");
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn context(event: HookEvent) -> HookContext {
        HookContext {
            rig: "test-rig".into(),
            event,
            cause: "joint_limit".into(),
            joint: "elbow".into(),
            mode: "pid".into(),
        }
    }

    fn argv(args: &[&str]) -> Vec<String> {
        args.iter().map(|a| a.to_string()).collect()
    }

    fn temp_path(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("exo-supervisor-{}-{name}", std::process::id()))
    }

    #[test]
    fn hanging_hook_is_killed_at_its_timeout() {
        let started = Instant::now();
        let outcome = run_hook(
            &argv(&["sh", "-c", "sleep 10"]),
            &context(HookEvent::Stop),
            Duration::from_millis(200),
        );
        let took = started.elapsed();
        assert_eq!(outcome, HookOutcome::TimedOut { after_ms: 200 });
        assert!(took >= Duration::from_millis(200), "{took:?}");
        assert!(took < Duration::from_secs(1), "{took:?}");
    }

    #[test]
    fn timeout_kills_the_hooks_children_too() {
        // The shell starts `sleep` in the background and waits for it; when the group is
        // killed, the sleep must go as well (it would otherwise write the marker).
        let marker = temp_path("orphan-marker");
        let _ = std::fs::remove_file(&marker);
        let script = format!("(sleep 0.5; touch {}) & wait", marker.display());
        let outcome = run_hook(
            &argv(&["sh", "-c", &script]),
            &context(HookEvent::Stop),
            Duration::from_millis(100),
        );
        assert!(
            matches!(outcome, HookOutcome::TimedOut { .. }),
            "{outcome:?}"
        );
        std::thread::sleep(Duration::from_millis(800));
        assert!(!marker.exists(), "a child of the hook survived its timeout");
    }

    #[test]
    fn failing_hook_is_reported_with_its_status() {
        let outcome = run_hook(
            &argv(&["false"]),
            &context(HookEvent::Fault),
            Duration::from_secs(5),
        );
        assert_eq!(
            outcome,
            HookOutcome::Failed {
                code: Some(1),
                signal: None
            }
        );
        assert!(!outcome.is_success());
        let outcome = run_hook(
            &argv(&["sh", "-c", "exit 7"]),
            &context(HookEvent::Fault),
            Duration::from_secs(5),
        );
        assert_eq!(outcome.to_string(), "exited with status 7");
    }

    #[test]
    fn missing_program_is_a_spawn_failure() {
        let outcome = run_hook(
            &argv(&["/nonexistent/exo-hook"]),
            &context(HookEvent::Stop),
            Duration::from_secs(1),
        );
        assert!(
            matches!(
                outcome,
                HookOutcome::SpawnFailed {
                    kind: io::ErrorKind::NotFound,
                    ..
                }
            ),
            "{outcome:?}"
        );
        assert!(matches!(
            run_hook(&[], &context(HookEvent::Stop), Duration::from_secs(1)),
            HookOutcome::SpawnFailed { .. }
        ));
    }

    #[test]
    fn event_reaches_the_hook_in_its_environment() {
        let out = temp_path("env");
        let script = format!(
            "printf '%s %s %s %s %s' \"$EXO_EVENT\" \"$EXO_CAUSE\" \"$EXO_JOINT\" \"$EXO_MODE\" \
             \"$EXO_RIG\" > {}",
            out.display()
        );
        let outcome = run_hook(
            &argv(&["sh", "-c", &script]),
            &context(HookEvent::Fault),
            Duration::from_secs(5),
        );
        assert_eq!(outcome, HookOutcome::Succeeded);
        let written = std::fs::read_to_string(&out).expect("the hook wrote its file");
        let _ = std::fs::remove_file(&out);
        assert_eq!(written, "fault joint_limit elbow pid test-rig");
    }

    #[test]
    fn runner_returns_at_once_and_reports_on_its_thread() {
        let out = temp_path("runner");
        let hooks = SupervisorHooks {
            on_stop: argv(&[
                "sh",
                "-c",
                &format!(
                    "sleep 0.3; echo \"$EXO_EVENT $EXO_CAUSE\" > {}",
                    out.display()
                ),
            ]),
            on_fault: vec![],
            on_mode_change: argv(&["false"]),
            timeout_s: 5.0,
        };
        let runner = HookRunner::new("test-rig", &hooks);
        let started = Instant::now();
        let handle = runner
            .fire(HookEvent::Stop, "supervisor", "", "pid")
            .expect("on_stop is configured");
        assert!(
            started.elapsed() < Duration::from_millis(100),
            "fire blocked"
        );
        assert_eq!(runner.running(), 1);
        assert_eq!(handle.join().expect("hook thread"), HookOutcome::Succeeded);
        assert_eq!(runner.running(), 0);
        let written = std::fs::read_to_string(&out).expect("the hook wrote its file");
        let _ = std::fs::remove_file(&out);
        assert_eq!(written, "stop supervisor\n");
        // No hook configured: nothing runs.
        assert!(runner.fire(HookEvent::Fault, "stale", "", "").is_none());
        let failed = runner
            .fire(HookEvent::ModeChange, "", "", "pid")
            .expect("on_mode_change is configured");
        assert!(!failed.join().expect("hook thread").is_success());
    }
}

//! The command line.

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

use crate::args::{parse_duration_ns, parse_finite, parse_hz};

const LONG_ABOUT: &str = "\
exoctl talks to the exod instance of one rig over iceoryx2 shared memory: it reads the state \
exod publishes every cycle (status, watch, record) and sends it commands (mode, enable, \
disable, stop, reset, traj, param, inject). exod validates every command and gives the reason \
when it refuses one.

The rig is chosen with --rig NAME (or EXO_RIG). Without it, exoctl uses the only rig running \
on this machine, and asks for --rig when there are several. exoctl must run as the daemon's \
user (or root): the rig's shared memory is readable by its owner only.";

const EXIT_CODES: &str = "\
Exit codes:
  0  ok
  1  refused by exod (the reason is printed)
  2  usage or configuration error (bad argument, file, several rigs and no --rig)
  3  exod is not running for the rig (or no rig is running at all)
  4  IPC failure: message layout mismatch, permission denied, no answer, lost samples";

/// exoctl: the operator's command line for a running exod.
#[derive(Debug, Parser)]
#[command(name = "exoctl", version, long_about = LONG_ABOUT, after_help = EXIT_CODES)]
pub struct Cli {
    /// Rig to talk to (the rig name in its rig file). Default: the only rig running here.
    #[arg(long, global = true, env = "EXO_RIG", value_name = "NAME")]
    pub rig: Option<String>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// `exoctl sim` subcommands.
#[derive(Debug, Subcommand)]
pub enum SimAction {
    /// Step exod's cycle on the virtual bus as fast as possible (rig time, deterministic) and
    /// write every cycle as `exoctl record` does. Here --rig names a rig FILE. The rig is
    /// enabled at start when a trajectory is given, or when the law follows the person
    /// (zero-force-pid, fuzzy-zero-force).
    Run {
        /// Override a rig-file value, validated like the file (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Control law (default: the rig file's).
        #[arg(long)]
        law: Option<String>,
        /// Trajectory for one joint (repeatable), as for exod --traj, or csv:file=PATH.
        #[arg(long = "traj", value_name = "SPEC")]
        trajectories: Vec<String>,
        /// Rig time to simulate (30s, 500ms, 2m).
        #[arg(long = "for", value_name = "DURATION")]
        run_for: String,
        /// CSV file to write (replaced if it exists).
        #[arg(long, value_name = "FILE.csv")]
        out: PathBuf,
    },
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the newest state sample: mode, stop state and cause, loop timing, supervisor,
    /// and per joint position, reference, error, velocity, pressure or torque, effort.
    Status {
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Show the status live, redrawn in place, with the wake-latency p99 of the last second.
    /// Ctrl-C leaves (exit 0).
    Watch {
        /// Redraw rate, Hz (0.1..=100).
        #[arg(long, default_value = "20", value_parser = parse_hz)]
        hz: f64,
    },
    /// Switch the control law (bumpless).
    Mode {
        /// Law name, as `exoctl list-modes` prints them.
        #[arg(value_parser = crate::args::LawName)]
        name: String,
    },
    /// List the control laws exod offers.
    ListModes,
    /// Let the active control law drive the actuators.
    Enable,
    /// Zero effort; the law idles.
    Disable,
    /// Latch an operator stop (the rig's stop behaviour is applied).
    Stop,
    /// Leave a latched stop, if its cause is gone.
    Reset,
    /// Follow a trajectory, given as for `exod --traj`.
    ///
    /// sine:joint=J,amp_deg=A,offset_deg=O,freq_hz=F[,phase_deg=P]
    /// triangle:joint=J,amp_deg=A,offset_deg=O,freq_hz=F
    /// swept:joint=J,amp_deg=A,offset_deg=O,start_hz=F0,end_hz=F1,sweep_s=T
    /// hold:joint=J,q_deg=X
    /// csv:file=PATH (PATH is sent as its absolute, canonical path)
    #[command(verbatim_doc_comment)]
    Traj {
        /// The trajectory spec.
        spec: String,
    },
    /// Read, write or list control-law parameters.
    Param {
        /// What to do with parameters.
        #[command(subcommand)]
        action: ParamAction,
    },
    /// Simulator only: push a joint with an external torque for a while.
    Inject {
        /// Joint name.
        #[arg(long, value_name = "NAME")]
        joint: String,
        /// External torque, N m (sign as the joint's positive direction).
        #[arg(long = "torque-nm", value_name = "NM", allow_negative_numbers = true,
              value_parser = parse_finite)]
        torque_nm: f64,
        /// How long to apply it, ms.
        #[arg(long = "duration-ms", value_name = "MS")]
        duration_ms: u64,
        /// Build the torque up linearly over this time, ms (like a person pushing; default 0,
        /// a step).
        #[arg(long = "ramp-ms", value_name = "MS", default_value_t = 0)]
        ramp_ms: u64,
    },
    /// Record every state sample as one CSV row, without gaps (exit 4 if samples are lost).
    Record {
        /// CSV file to write (replaced if it exists).
        #[arg(long, value_name = "FILE.csv")]
        out: PathBuf,
        /// Rig time to record (10s, 500ms, 2m): exactly duration/period rows. Without it,
        /// records until Ctrl-C.
        #[arg(long = "for", value_name = "DURATION", value_parser = parse_duration_ns)]
        duration_ns: Option<u64>,
    },
    /// Measure how late state samples arrive here (from each cycle's deadline) and how long
    /// a command round trip takes.
    Latency {
        /// How long to receive samples.
        #[arg(long = "for", value_name = "DURATION", value_parser = parse_duration_ns,
              default_value = "10s")]
        duration_ns: u64,
        /// Command round trips to time afterwards.
        #[arg(long, default_value_t = 200)]
        requests: usize,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Offline runs of the rig's own control cycle on its simulator, without a daemon.
    Sim {
        /// What to do.
        #[command(subcommand)]
        action: SimAction,
    },
    /// Plan task-space trajectories of the hand offline into joint reference tables (CSV).
    /// Here --rig names a rig FILE.
    Task {
        /// What to plan.
        #[command(subcommand)]
        action: crate::task::TaskAction,
    },
    /// Offline analysis of recorded runs against the rig's models. Here --rig names a rig
    /// FILE.
    Model {
        /// What to fit.
        #[command(subcommand)]
        action: crate::model::ModelAction,
    },
    /// Print a shell completion script (for example: exoctl completions bash >
    /// /etc/bash_completion.d/exoctl).
    Completions {
        /// Target shell.
        shell: CompletionShell,
    },
}

/// `exoctl param ...`.
#[derive(Debug, Subcommand)]
pub enum ParamAction {
    /// Print a parameter's value (SI).
    Get {
        /// `law.joint.name`, as `exoctl param list` prints them, or a bare `name` for the
        /// active law's parameter (the same on every joint).
        name: String,
    },
    /// Set a parameter (SI); exod checks its range.
    Set {
        /// `law.joint.name`, or a bare `name` (e.g. `alpha`): the active law's parameter on
        /// every joint.
        name: String,
        /// New value, SI.
        #[arg(allow_negative_numbers = true, value_parser = parse_finite)]
        value: f64,
    },
    /// List every parameter with its value, unit and range.
    List,
}

/// Shells `exoctl completions` writes scripts for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CompletionShell {
    /// bash.
    Bash,
    /// zsh.
    Zsh,
    /// fish.
    Fish,
}

impl From<CompletionShell> for clap_complete::Shell {
    fn from(shell: CompletionShell) -> Self {
        match shell {
            CompletionShell::Bash => clap_complete::Shell::Bash,
            CompletionShell::Zsh => clap_complete::Shell::Zsh,
            CompletionShell::Fish => clap_complete::Shell::Fish,
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    use super::*;

    #[test]
    fn cli_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn negative_values_and_global_rig() {
        let cli = Cli::try_parse_from([
            "exoctl",
            "inject",
            "--joint",
            "elbow",
            "--torque-nm",
            "-2.5",
            "--duration-ms",
            "200",
            "--rig",
            "left",
        ])
        .unwrap();
        assert_eq!(cli.rig.as_deref(), Some("left"));
        assert!(matches!(
            cli.command,
            Command::Inject { torque_nm, duration_ms: 200, .. } if torque_nm == -2.5
        ));
        let cli = Cli::try_parse_from(["exoctl", "param", "set", "pid.elbow.kp", "-0.01"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Param { action: ParamAction::Set { value, .. } } if value == -0.01
        ));
        assert!(Cli::try_parse_from(["exoctl", "param", "set", "pid.elbow.kp", "nan"]).is_err());
        let cli =
            Cli::try_parse_from(["exoctl", "record", "--out", "a.csv", "--for", "10s"]).unwrap();
        assert!(matches!(
            cli.command,
            Command::Record {
                duration_ns: Some(10_000_000_000),
                ..
            }
        ));
    }

    #[test]
    fn help_documents_exit_codes() {
        let help = Cli::command().render_long_help().to_string();
        assert!(help.contains("Exit codes:"), "{help}");
        assert!(help.contains("4  IPC failure"), "{help}");
    }
}

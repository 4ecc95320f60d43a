//! `exoctl`: the operator's command line for a running `exod`.
//!
//! Reads the rig's state from `exo/<rig>/state`, sends commands on `exo/<rig>/command`
//! (see `exo_ipc::services`). Every failure is printed as one message on stderr and mapped
//! to an exit code ([`error::exit`]); see ctl/README.md.

mod args;
mod cli;
mod clock;
mod connection;
mod describe;
mod error;
mod latency;
mod model;
mod record;
mod sim;
mod status;
mod task;
mod watch;

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use clap::{CommandFactory, Parser};
use exo_ipc::{CommandKind, CommandRequest, TEXT_CAPACITY};
use iceoryx2::prelude::{LogLevel, set_log_level_from_env_or};

use crate::cli::{Cli, Command, ParamAction, SimAction};
use crate::connection::Connection;
use crate::error::{CtlError, stdout_error};

fn main() -> ExitCode {
    // NOTE: iceoryx2 logs its own view of every failed open on stderr; exoctl reports
    // failures itself, in operator terms. IOX2_LOG_LEVEL=debug brings the logs back.
    set_log_level_from_env_or(LogLevel::Fatal);
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::from(error::exit::OK),
        Err(e) if e.is_broken_pipe() => ExitCode::from(error::exit::OK),
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn print(text: &str) -> Result<(), CtlError> {
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .map_err(stdout_error)
}

/// A request with a text argument, or [`CtlError::TextTooLong`].
fn with_text(
    kind: CommandKind,
    what: &'static str,
    text: &str,
) -> Result<CommandRequest, CtlError> {
    CommandRequest::with_text(kind, text).ok_or(CtlError::TextTooLong {
        what,
        len: text.len(),
        max: TEXT_CAPACITY,
    })
}

/// What to print from an accepted reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Show {
    /// The reply text, if any.
    Text,
    /// The reply value (`param get`).
    Value,
    /// A reply longer than one message, asked for page by page (`param list`).
    Pages,
}

fn run(cli: Cli) -> Result<(), CtlError> {
    let rig = cli.rig;
    // Each command: the request (built, and checked, before anything is opened) and what
    // to print from the reply.
    let (request, what, show) = match cli.command {
        Command::Completions { shell } => {
            let mut script = Vec::new();
            clap_complete::generate(
                clap_complete::Shell::from(shell),
                &mut Cli::command(),
                "exoctl",
                &mut script,
            );
            return std::io::stdout()
                .lock()
                .write_all(&script)
                .map_err(stdout_error);
        }
        Command::Sim {
            action:
                SimAction::Run {
                    overrides,
                    law,
                    trajectories,
                    run_for,
                    out,
                },
        } => {
            let Some(rig_file) = rig else {
                return Err(CtlError::Rejected {
                    message: "exoctl sim run needs --rig FILE (a rig file)".into(),
                });
            };
            return print(&sim::run(&sim::SimRun {
                rig_file: rig_file.into(),
                overrides,
                law,
                trajectories,
                run_for,
                out,
            })?);
        }
        Command::Task { action } => return print(&task::run(rig, &action)?),
        Command::Model { action } => return print(&model::run(rig, &action)?),
        Command::Status { json } => {
            let connection = Connection::open(rig, false)?;
            return print(&status::status(&connection, json)?);
        }
        Command::Watch { hz } => {
            let connection = Connection::open(rig, true)?;
            return watch::watch(&connection, hz);
        }
        Command::Latency {
            duration_ns,
            requests,
            json,
        } => {
            let connection = Connection::open(rig, true)?;
            let measured =
                latency::measure(&connection, Duration::from_nanos(duration_ns), requests)?;
            return print(&if json {
                serde_json::to_string(&measured).unwrap_or_default() + "\n"
            } else {
                latency::text(&measured)
            });
        }
        Command::Record { out, duration_ns } => {
            let connection = Connection::open(rig, true)?;
            return print(&record::record(&connection, &out, duration_ns)?);
        }
        Command::Mode { name } => (
            with_text(CommandKind::Mode, "law name", &name)?,
            "mode",
            Show::Text,
        ),
        Command::ListModes => (
            CommandRequest::new(CommandKind::ListModes),
            "list-modes",
            Show::Text,
        ),
        Command::Enable => (
            CommandRequest::new(CommandKind::Enable),
            "enable",
            Show::Text,
        ),
        Command::Disable => (
            CommandRequest::new(CommandKind::Disable),
            "disable",
            Show::Text,
        ),
        Command::Stop => (CommandRequest::new(CommandKind::Stop), "stop", Show::Text),
        Command::Reset => (CommandRequest::new(CommandKind::Reset), "reset", Show::Text),
        Command::Traj { spec } => {
            let cwd = std::env::current_dir().map_err(|source| CtlError::File {
                path: ".".into(),
                source,
            })?;
            let spec = args::resolve_trajectory(&spec, &cwd)?;
            (
                with_text(CommandKind::Trajectory, "trajectory spec", &spec)?,
                "traj",
                Show::Text,
            )
        }
        Command::Param { action } => match action {
            ParamAction::Get { name } => (
                with_text(CommandKind::ParamGet, "parameter name", &name)?,
                "param get",
                Show::Value,
            ),
            ParamAction::Set { name, value } => (
                CommandRequest {
                    value,
                    ..with_text(CommandKind::ParamSet, "parameter name", &name)?
                },
                "param set",
                Show::Text,
            ),
            ParamAction::List => (
                CommandRequest::new(CommandKind::ListParams),
                "param list",
                Show::Pages,
            ),
        },
        Command::Inject {
            joint,
            torque_nm,
            duration_ms,
            ramp_ms,
        } => (
            with_text(
                CommandKind::Inject,
                "inject arguments",
                &format!(
                    "joint={joint},torque_nm={torque_nm},duration_ms={duration_ms},ramp_ms={ramp_ms}"
                ),
            )?,
            "inject",
            Show::Text,
        ),
    };
    let connection = Connection::open(rig, false)?;
    match show {
        Show::Pages => {
            let text = connection.command_paged(request, what)?;
            let text = text.trim_end_matches('\n');
            if text.is_empty() {
                Ok(())
            } else {
                print(&format!("{text}\n"))
            }
        }
        Show::Value => print(&format!("{}\n", connection.command(request, what)?.value)),
        Show::Text => {
            let reply = connection.command(request, what)?;
            let text = reply.text.as_str();
            if text.is_empty() {
                Ok(())
            } else if text.ends_with('\n') {
                print(text)
            } else {
                print(&format!("{text}\n"))
            }
        }
    }
}

//! `exo-supervisor --rig FILE [--set KEY=VALUE]...`: supervises one rig's exod.
//!
//! Exit codes: 0 after SIGTERM/SIGINT, 2 for a refused rig file or command line, 1 when
//! the supervisor cannot start (e.g. another one already runs for this rig).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use exo_rig::Rig;
use exo_supervisor::{RunOptions, run};

/// Exit code for a refused configuration or command line (as exod).
const EXIT_CONFIG: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Independent safety supervisor of an exoskeleton rig: checks exod's state \
             against its own limits, heartbeats, latches protective stops, runs hooks"
)]
struct Cli {
    /// Rig file (config/rigs/*.toml), the same one exod runs.
    #[arg(long)]
    rig: PathBuf,
    /// Override a rig-file value, validated like the file (repeatable):
    /// --set supervisor.joints[0].max_deg=60
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            let _ = error.print();
            return if error.use_stderr() {
                ExitCode::from(EXIT_CONFIG)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let rig = match Rig::load(&cli.rig, &cli.overrides) {
        Ok(rig) => rig,
        Err(errors) => {
            eprintln!("{}", errors.report("exo-supervisor", &cli.rig));
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    let options = RunOptions {
        notify_systemd: true,
        ..RunOptions::default()
    };
    match run(&rig, &options, &AtomicBool::new(false)) {
        Ok(_) => ExitCode::SUCCESS,
        Err(error) => {
            let error = anyhow::Error::new(error).context(format!("rig '{}'", rig.name));
            eprintln!("exo-supervisor: {error:#}");
            ExitCode::FAILURE
        }
    }
}

//! `exod`: runs a rig's control loop.
//!
//! Start-up (may allocate, log, fail): load and validate the rig file, build the bus, the
//! loop and the IPC services, start the real-time thread (which locks memory). Then the RT
//! thread runs the cycle alone, while this thread is the IPC side: it publishes every state
//! sample, serves commands, passes supervisor heartbeats in, prints a status line, and pings
//! the systemd watchdog only while samples keep coming.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use exo_daemon::cycle::{Cycle, RunLength};
use exo_daemon::ipc_server::IpcServer;
use exo_daemon::link::{Command, RtLink};
use exo_daemon::rt::{self, RtStatus};
use exo_daemon::summary::{Summary, stop_state_name};
use exo_daemon::{MonotonicClock, plan, signals};
use exo_drivers::{Bus, EtherCatBus, VirtualBus};
use exo_ipc::{StateSample, StopCause, StopState};
use exo_rig::{Actuator, BusConfig, Rig};

/// Exit code for a refused configuration or command line.
const EXIT_CONFIG: u8 = 2;

/// How long the IPC side sleeps between rounds; the sample ring holds 4 s.
const IPC_POLL: Duration = Duration::from_micros(250);

#[derive(Debug, Parser)]
#[command(version, about = "Real-time control daemon of an exoskeleton rig")]
struct Cli {
    /// Rig file (config/rigs/*.toml).
    #[arg(long)]
    rig: PathBuf,
    /// Override a rig-file value, validated like the file (repeatable): --set sim.valve.tau_ms=40
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Control law to start with (default: the rig file's control.law).
    #[arg(long)]
    law: Option<String>,
    /// Trajectory for one joint (repeatable); enables the rig at start:
    /// sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05
    #[arg(long = "traj", value_name = "SPEC")]
    trajectories: Vec<String>,
    /// Run this long (30s, 500ms, 2m), then apply the stop behaviour and exit.
    #[arg(long = "for", value_name = "DURATION")]
    run_for: Option<String>,
    /// Write a JSON summary of the run here on exit.
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// No status line.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let cli = Cli::parse();
    let rig = match Rig::load(&cli.rig, &cli.overrides) {
        Ok(rig) => rig,
        Err(errors) => {
            eprintln!("{}", errors.report("exod", &cli.rig));
            return ExitCode::from(EXIT_CONFIG);
        }
    };
    match run(&cli, &rig) {
        Ok(code) => code,
        Err(error) => {
            eprintln!("exod: {error:#}");
            ExitCode::from(EXIT_CONFIG)
        }
    }
}

fn run(cli: &Cli, rig: &Rig) -> anyhow::Result<ExitCode> {
    let law = plan::law(cli.law.as_deref(), rig)?;
    let run_length = match &cli.run_for {
        Some(text) => RunLength::Cycles(plan::cycles_for(text, rig)?),
        None => RunLength::UntilSignal,
    };
    let mut start_commands = cli
        .trajectories
        .iter()
        .map(|text| plan::trajectory_command(text, rig))
        .collect::<Result<Vec<_>, _>>()?;
    if !start_commands.is_empty() {
        start_commands.push(Command::Enable);
    }
    let bus: Box<dyn Bus> = match &rig.bus {
        BusConfig::Virtual => Box::new(
            VirtualBus::new(rig).with_context(|| format!("{}: [sim]", rig.source.display()))?,
        ),
        BusConfig::EtherCat(segment) => Box::new(
            EtherCatBus::start(segment, rig.period_ns)
                .with_context(|| format!("{}: [bus]", rig.source.display()))?,
        ),
        BusConfig::SocketCan { interface } => {
            anyhow::bail!(
                "{}: bus on '{interface}': this build drives the virtual and EtherCAT buses only",
                rig.source.display()
            )
        }
    };

    // The RT thread logs nothing: ethercrab reports a late reply with an error line through
    // `log`, from inside the cycle. Its start-up is logged above; from here the cycle
    // counts what went wrong (the summary's `bus`) instead. exod's own events are `tracing`.
    log::set_max_level(log::LevelFilter::Off);

    signals::install().context("installing SIGTERM/SIGINT handlers")?;

    let link = Arc::new(RtLink::new());
    let mut ipc = IpcServer::new(rig, Arc::clone(&link))
        .with_context(|| format!("opening the IPC services of rig '{}'", rig.name))?;
    for command in start_commands {
        // Token 0: the IPC side logs a refusal (e.g. enable with a required, absent supervisor).
        if link.push(0, command).is_err() {
            anyhow::bail!("too many start-up commands");
        }
    }
    let mut cycle = Cycle::new(rig, bus, law, Arc::clone(&link), run_length);

    let rt_settings = rig.rt.clone();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<RtStatus>();
    let rt_thread = std::thread::Builder::new()
        .name("exod-rt".into())
        .stack_size(1 << 20)
        .spawn(move || {
            let mut status = RtStatus::default();
            rt::make_current_thread_realtime(&rt_settings, &mut status);
            rt::lock_memory(&rt_settings, &mut status);
            // Held open for the whole run; closing it lifts the request.
            let _cpu_latency = rt::hold_cpu_latency_at_zero(&mut status);
            let _ = ready_tx.send(status.clone());
            let mut clock = MonotonicClock;
            cycle.run(&mut clock, &signals::SHUTDOWN, u64::MAX);
            (cycle, status)
        })
        .context("spawning the real-time thread")?;

    rt::keep_current_thread_off_rt_cpu(&rig.rt);
    if let Err(why) = rt::make_current_thread_ipc(&rig.rt) {
        tracing::debug!("{why}");
    }
    let status = ready_rx
        .recv()
        .context("the real-time thread died during set-up")?;
    if !status.is_rt() {
        tracing::warn!(
            problems = %status.problems.join("; "),
            "running without real-time scheduling (rt: false)"
        );
    }
    tracing::info!(rig = %rig.name, law = law.name(), rt = status.is_rt(), "control loop running");
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);

    serve(rig, &mut ipc, !cli.quiet, || rt_thread.is_finished());
    let (cycle, status) = rt_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the real-time thread panicked"))?;
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);

    let summary = Summary::new(rig, &cycle, &status);
    if let Some(path) = &cli.summary_json {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    tracing::info!(
        cycles = summary.cycles,
        overruns = summary.overruns,
        stop = summary.stop.cause,
        wake_p99_us = summary.wake_latency_us.p99,
        "stopped"
    );
    for joint in &summary.joints {
        if joint.tracked_cycles > 0 {
            tracing::info!(
                joint = %joint.name,
                rmse_deg = format!("{:.3}", joint.rmse_deg),
                max_error_deg = format!("{:.3}", joint.max_error_deg),
                "tracking"
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The IPC side until `finished()`: publishes samples, serves commands, takes heartbeats;
/// prints a status line once a second and pings the systemd watchdog while fresh samples
/// keep arriving and no fault has stopped the rig.
fn serve(rig: &Rig, ipc: &mut IpcServer, status_line: bool, finished: impl Fn() -> bool) {
    let watchdog = sd_notify::watchdog_enabled().map(|period| period / 2);
    let mut last_ping = Instant::now();
    let mut last_status = Instant::now();
    let mut published_at_ping = 0;
    let interactive = std::io::stderr().is_terminal();
    while !finished() {
        std::thread::sleep(IPC_POLL);
        ipc.pump();
        ipc.serve();
        let Some(sample) = ipc.latest().copied() else {
            continue;
        };
        if let Some(period) = watchdog
            && last_ping.elapsed() >= period
        {
            let faulted = sample.stop_state == StopState::Stopped
                && !matches!(sample.stop_cause, StopCause::None | StopCause::Command);
            if ipc.published() > published_at_ping && !faulted {
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
            }
            published_at_ping = ipc.published();
            last_ping = Instant::now();
        }
        if status_line && last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            let line = status_text(rig, &sample);
            if interactive {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        }
    }
    // Publish what the loop produced last (the end of the stop behaviour).
    ipc.pump();
    if status_line && interactive {
        eprintln!();
    }
}

fn status_text(rig: &Rig, sample: &StateSample) -> String {
    let mut line = format!(
        "t={:7.2}s {:8}",
        sample.sequence as f64 * rig.period_ns as f64 * 1e-9,
        stop_state_name(sample.stop_state)
    );
    for (joint, s) in rig.joints.iter().zip(sample.joints()) {
        let effort = match joint.actuator {
            Actuator::PamValve(_) => format!("p={:.3}MPa", s.pressure_pa * 1e-6),
            Actuator::PamPair(_) => format!("dp={:+.3}MPa", s.pressure_pa * 1e-6),
            Actuator::TorqueDrive(_) => format!("tau={:.2}Nm", s.effort_command),
        };
        line.push_str(&format!(
            " | {} q={:6.2}° ref={:6.2}° err={:+5.2}° {effort}",
            joint.name,
            s.q_rad.to_degrees(),
            s.reference_rad.to_degrees(),
            s.error_rad.to_degrees(),
        ));
    }
    line.push_str(&format!(
        " | wake {}us overruns {}",
        sample.stats.wake_latency_ns / 1000,
        sample.stats.overruns
    ));
    line
}

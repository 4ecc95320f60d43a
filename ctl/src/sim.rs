//! `exoctl sim run`: the daemon's own cycle (`exo_daemon::Cycle`) on the virtual bus, offline
//! and as fast as the machine allows, writing the channels `exoctl record` writes.
//!
//! Time is the rig's: a manual clock advances one period per cycle, so a run is
//! deterministic and gives exactly what the live daemon gives for the same rig file,
//! overrides and commands.

use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use exo_daemon::link::Outcome;
use exo_daemon::{Offline, RunLength, plan};
use exo_rig::Rig;

use crate::describe::Describe;
use crate::error::CtlError;
use crate::record::Recorder;

/// Cycles run between two drains of the sample ring (the ring holds 4096).
const CHUNK: u64 = 1000;

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimRun {
    /// The rig file.
    pub rig_file: PathBuf,
    /// `--set` overrides.
    pub overrides: Vec<String>,
    /// Control law (default: the rig file's).
    pub law: Option<String>,
    /// Trajectory specs, as for `exod --traj` (and `csv:file=PATH`).
    pub trajectories: Vec<String>,
    /// Run length, as for `exod --for`.
    pub run_for: String,
    /// CSV output.
    pub out: PathBuf,
}

/// Runs `run`; returns the summary to print.
///
/// # Errors
/// [`CtlError::Rejected`] for a refused rig file, law, trajectory or run length; file errors.
pub fn run(run: &SimRun) -> Result<String, CtlError> {
    let rejected = |message: String| CtlError::Rejected { message };
    let mut rig = Rig::load(&run.rig_file, &run.overrides)
        .map_err(|errors| rejected(errors.report("exoctl sim run", &run.rig_file)))?;
    // Offline there is no supervisor process to wait for.
    rig.supervisor.required = false;
    let law = plan::law(run.law.as_deref(), &rig).map_err(|e| rejected(e.to_string()))?;
    let cycles = plan::cycles_for(&run.run_for, &rig).map_err(|e| rejected(e.to_string()))?;
    let trajectories: Vec<&str> = run.trajectories.iter().map(String::as_str).collect();
    let mut offline = Offline::new(&rig, law, RunLength::Cycles(cycles), &trajectories)
        .map_err(|e| rejected(format!("{}: {e}", run.rig_file.display())))?;

    let describe = Describe::parse(&exo_daemon::ipc_server::describe(&rig))?;
    let file_error = |source| CtlError::File {
        path: run.out.clone(),
        source,
    };
    let file = std::fs::File::create(&run.out).map_err(file_error)?;
    let mut recorder = Recorder::new(BufWriter::new(file), &describe).map_err(file_error)?;

    let started = Instant::now();
    loop {
        let finished = offline.run(CHUNK);
        while let Some(sample) = offline.link.samples.pop() {
            // Drained every CHUNK cycles from a 4096-sample ring: no sample can be lost.
            let _ = recorder.push(&sample).map_err(file_error)?;
        }
        while let Some(reply) = offline.link.replies.pop() {
            if let Outcome::Refused(refusal) = reply.outcome {
                return Err(rejected(format!(
                    "the loop refused a start command: {refusal:?}"
                )));
            }
        }
        if finished {
            break;
        }
    }
    recorder.flush().map_err(file_error)?;
    let wall_s = started.elapsed().as_secs_f64();
    let cycle = &offline.cycle;
    let simulated_s = cycle.cycles() as f64 * rig.period_ns as f64 * 1e-9;
    let mut text = format!(
        "{} rows written to {}; {simulated_s:.3} s simulated in {wall_s:.3} s ({:.0}x real time); \
         stop: {}\n",
        recorder.rows(),
        run.out.display(),
        simulated_s / wall_s,
        cycle.last_sample().stop_cause.name()
    );
    for (joint, tracking) in rig.joints.iter().zip(cycle.tracking()) {
        let metrics = tracking.metrics();
        if metrics.samples() > 0 {
            // R^2 is undefined for a constant reference.
            let r_squared = metrics
                .r_squared()
                .map_or_else(|| "n/a".to_string(), |r2| format!("{r2:.4}"));
            text.push_str(&format!(
                "{}: tracking RMSE {:.3} deg, max error {:.3} deg, MAE {:.3} deg, R^2 {r_squared}\n",
                joint.name,
                metrics.rmse().to_degrees(),
                metrics.max_abs().to_degrees(),
                metrics.mae().to_degrees(),
            ));
        }
    }
    Ok(text)
}

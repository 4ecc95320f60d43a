//! The daemon's cycle on the virtual bus with a manual clock, as fast as the machine allows:
//! `exoctl sim run`, the replay tests and the benches all build it here, so they run exactly
//! what `exod` runs.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use exo_drivers::{Bus, VirtualBus};
use exo_rig::{LawKind, Rig};
use exo_sim::SimError;

use crate::clock::ManualClock;
use crate::cycle::{Cycle, RunLength};
use crate::link::{Command, RtLink};
use crate::plan::{self, PlanError};

/// Why an offline run could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OfflineError {
    /// A trajectory was refused.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The rig's `[sim]` cannot make a plant.
    #[error("[sim]: {0}")]
    Sim(#[from] SimError),
    /// More start commands than the command queue holds.
    #[error("too many start-up commands")]
    QueueFull,
}

/// A rig's cycle on its simulator, driven by a manual clock (one period per cycle).
pub struct Offline {
    /// The cycle (its tracking statistics, last sample, accounting).
    pub cycle: Cycle,
    /// Its queues: samples to drain, commands to push.
    pub link: Arc<RtLink>,
    /// The clock; tests may add wake latency or stalls.
    pub clock: ManualClock,
    never: AtomicBool,
}

impl Offline {
    /// `rig` on its simulator under `law`, following `trajectories` (as `exod --traj`, or
    /// `csv:file=PATH`). The rig is enabled at start when any trajectory is given, or when
    /// the law follows the person rather than references (the zero-force laws).
    ///
    /// # Errors
    /// A law the rig cannot run, a refused trajectory, a rig without a usable `[sim]`.
    pub fn new(
        rig: &Rig,
        law: LawKind,
        run_length: RunLength,
        trajectories: &[&str],
    ) -> Result<Offline, OfflineError> {
        let bus = Box::new(VirtualBus::new(rig)?);
        Offline::on_bus(rig, bus, law, run_length, trajectories)
    }

    /// As [`Offline::new`], on `bus` instead of the rig's simulator (e.g. an EtherCAT bus
    /// on an emulated segment).
    ///
    /// # Errors
    /// A law the rig cannot run, a refused trajectory.
    pub fn on_bus(
        rig: &Rig,
        bus: Box<dyn Bus>,
        law: LawKind,
        run_length: RunLength,
        trajectories: &[&str],
    ) -> Result<Offline, OfflineError> {
        let law = plan::runnable(law, rig)?;
        let link = Arc::new(RtLink::new());
        for text in trajectories {
            let command = plan::reference_command(text, rig)?;
            link.push(0, command).map_err(|_| OfflineError::QueueFull)?;
        }
        if !trajectories.is_empty() || !law.tracks_reference() {
            link.push(0, Command::Enable)
                .map_err(|_| OfflineError::QueueFull)?;
        }
        Ok(Offline {
            cycle: Cycle::new(rig, bus, law, Arc::clone(&link), run_length),
            link,
            clock: ManualClock::new(0),
            never: AtomicBool::new(false),
        })
    }

    /// Runs up to `cycles` cycles; whether the run is over (see [`Cycle::run`]).
    pub fn run(&mut self, cycles: u64) -> bool {
        self.cycle.run(&mut self.clock, &self.never, cycles)
    }

    /// Queues a command for the next cycle.
    ///
    /// # Errors
    /// [`OfflineError::QueueFull`].
    pub fn command(&self, command: Command) -> Result<(), OfflineError> {
        self.link
            .push(0, command)
            .map_err(|_| OfflineError::QueueFull)
    }
}

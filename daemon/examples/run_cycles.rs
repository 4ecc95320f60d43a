//! Runs N cycles of the virtual elbow offline (manual clock, no sleep) and prints the elbow
//! RMSE: a fixed workload for `valgrind --tool=callgrind` instruction counts (BENCHMARKS.md).
//!
//!     cargo run --release -p exo-daemon --example run_cycles -- 10000

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use exo_daemon::{Command, Cycle, ManualClock, RtLink, RunLength, plan};
use exo_drivers::VirtualBus;
use exo_rig::{LawKind, Rig};

fn main() {
    let cycles: u64 = std::env::args()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or(10_000);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let rig = Rig::load(&path, &[]).expect("shipped rig file loads");
    let link = Arc::new(RtLink::new());
    let sine = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";
    link.push(0, plan::trajectory_command(sine, &rig).expect("valid"))
        .expect("room");
    link.push(0, Command::Enable).expect("room");
    let bus = Box::new(VirtualBus::new(&rig).expect("rig has [sim]"));
    let mut cycle = Cycle::new(
        &rig,
        bus,
        LawKind::Pid,
        Arc::clone(&link),
        RunLength::UntilSignal,
    );
    let mut clock = ManualClock::new(0);
    let shutdown = AtomicBool::new(false);
    for _ in 0..cycles {
        cycle.run(&mut clock, &shutdown, 1);
        // A subscriber drains the ring in the daemon.
        while link.samples.pop().is_some() {}
    }
    println!(
        "{} cycles, elbow RMSE {:.3} deg",
        cycle.cycles(),
        cycle.tracking()[0].rmse_rad().to_degrees()
    );
}

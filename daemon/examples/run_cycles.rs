//! Runs N cycles of the virtual elbow offline (manual clock, no sleep) and prints the elbow
//! RMSE: a fixed workload for `valgrind --tool=callgrind` instruction counts (BENCHMARKS.md).
//!
//!     cargo run --release -p exo-daemon --example run_cycles -- 10000

use std::path::Path;

use exo_daemon::{Offline, RunLength};
use exo_rig::{LawKind, Rig};

fn main() {
    let cycles: u64 = std::env::args()
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or(10_000);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let rig = Rig::load(&path, &[]).expect("shipped rig file loads");
    let sine = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";
    let mut offline =
        Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &[sine]).expect("offline run");
    for _ in 0..cycles {
        offline.run(1);
        // A subscriber drains the ring in the daemon.
        while offline.link.samples.pop().is_some() {}
    }
    println!(
        "{} cycles, elbow RMSE {:.3} deg",
        offline.cycle.cycles(),
        offline.cycle.tracking()[0].rmse_rad().to_degrees()
    );
}

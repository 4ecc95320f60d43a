//! The loop replayed offline on a manual clock gives exactly what the live daemon gives:
//! the simulator steps once per cycle, so timing does not enter the outputs.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crossbeam_queue::ArrayQueue;
use exo_daemon::{Command, Cycle, ManualClock, RunLength, plan};
use exo_drivers::VirtualBus;
use exo_rig::{LawKind, Rig};

fn elbow_sine_rmse_deg(wake_latency_ns: u64) -> f64 {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let rig = Rig::load(&path, &[]).unwrap();
    let commands = Arc::new(ArrayQueue::new(8));
    commands
        .push(
            plan::trajectory_command(
                "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
                &rig,
            )
            .unwrap(),
        )
        .unwrap();
    commands.push(Command::Enable).unwrap();
    let samples = Arc::new(ArrayQueue::new(1));
    let bus = Box::new(VirtualBus::new(&rig).unwrap());
    let mut cycle = Cycle::new(
        &rig,
        bus,
        LawKind::Pid,
        commands,
        samples,
        RunLength::Cycles(30_000),
    );
    let mut clock = ManualClock::new(0);
    clock.wake_latency_ns = wake_latency_ns;
    assert!(cycle.run(&mut clock, &AtomicBool::new(false), u64::MAX));
    assert_eq!(cycle.cycles(), 30_000);
    cycle.tracking()[0].rmse_rad().to_degrees()
}

#[test]
fn offline_replay_gives_the_live_figure_whatever_the_timing() {
    let on_time = elbow_sine_rmse_deg(0);
    let late = elbow_sine_rmse_deg(400_000);
    assert_eq!(on_time, late, "timing leaked into the outputs");
    // The figure the README states and tests/tests/headless.rs asserts on the live daemon.
    assert!((on_time - 1.687).abs() < 0.005, "RMSE {on_time:.4} deg");
}

//! The loop replayed offline on a manual clock gives exactly what the live daemon gives:
//! the simulator steps once per cycle, so timing does not enter the outputs.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use exo_daemon::{Command, Cycle, Offline, RunLength};
use exo_rig::{LawKind, Rig};

fn elbow(overrides: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Rig::load(&path, &overrides).unwrap()
}

fn elbow_sine_rmse_deg(wake_latency_ns: u64) -> f64 {
    let sine = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";
    let mut offline = Offline::new(
        &elbow(&[]),
        LawKind::Pid,
        RunLength::Cycles(30_000),
        &[sine],
    )
    .unwrap();
    offline.clock.wake_latency_ns = wake_latency_ns;
    assert!(offline.run(u64::MAX));
    assert_eq!(offline.cycle.cycles(), 30_000);
    offline.cycle.tracking()[0].rmse_rad().to_degrees()
}

#[test]
fn offline_replay_gives_the_live_figure_whatever_the_timing() {
    let on_time = elbow_sine_rmse_deg(0);
    let late = elbow_sine_rmse_deg(400_000);
    assert_eq!(on_time, late, "timing leaked into the outputs");
    // The figure the README states and tests/tests/headless.rs asserts on the live daemon.
    assert!((on_time - 1.367).abs() < 0.005, "RMSE {on_time:.4} deg");
}

#[test]
fn consecutive_overruns_latch_a_protective_stop_and_late_cycles_are_not_caught_up() {
    let rig = elbow(&["overrun.max_consecutive=20"]);
    let mut offline = Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &[]).unwrap();
    offline.command(Command::Enable).unwrap();
    let Offline {
        cycle,
        link: _,
        clock,
        ..
    } = &mut offline;
    let shutdown = AtomicBool::new(false);
    cycle.run(clock, &shutdown, 100);
    assert_eq!(cycle.accounting().overruns, 0);

    // Now every cycle computes for 1.1 periods (from its wake-up to its end): each one
    // overruns, and the loop resumes at the first deadline still ahead, skipping at least
    // one per cycle instead of bursting through catch-up cycles.
    clock.read_cost_ns = 1_100_000;
    cycle.run(clock, &shutdown, 19);
    assert_eq!(cycle.accounting().overruns, 19);
    assert!(cycle.accounting().missed_deadlines >= 19);
    assert_eq!(cycle.last_sample().stop_state, exo_ipc::StopState::Enabled);
    cycle.run(clock, &shutdown, 1);
    let sample = *cycle.last_sample();
    assert_eq!(cycle.accounting().overruns, 20);
    // The 20th late cycle latches the stop; the next cycle applies it.
    cycle.run(clock, &shutdown, 1);
    let sample_after = *cycle.last_sample();
    assert_eq!(sample.stop_cause, exo_ipc::StopCause::None);
    assert_eq!(sample_after.stop_cause, exo_ipc::StopCause::Overrun);
    assert_ne!(sample_after.stop_state, exo_ipc::StopState::Enabled);
}

#[test]
fn a_silent_supervisor_stops_the_rig_but_a_stall_of_exod_itself_is_not_its_silence() {
    let rig = elbow(&["supervisor.required=true"]);
    let mut offline = Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &[]).unwrap();
    offline.clock.advance(1_000_000_000);
    let Offline {
        cycle, link, clock, ..
    } = &mut offline;
    let shutdown = AtomicBool::new(false);
    let state = |cycle: &Cycle| {
        (
            cycle.last_sample().stop_state,
            cycle.last_sample().stop_cause,
        )
    };
    use exo_daemon::Clock;
    use exo_ipc::{StopCause, StopState};

    // Heartbeats every 10 ms (the supervisor's period).
    link.note_heartbeat(clock.now_ns(), false, false);
    link.push(0, Command::Enable).unwrap();
    for _ in 0..20 {
        cycle.run(clock, &shutdown, 10);
        link.note_heartbeat(clock.now_ns(), false, false);
    }
    assert_eq!(state(cycle), (StopState::Enabled, StopCause::None));

    // exod's own thread does not run for 300 ms (the machine stalls): on waking, the
    // heartbeat is 300 ms old, but the supervisor gets a full 50 ms timeout from now.
    clock.advance(300_000_000);
    cycle.run(clock, &shutdown, 40);
    assert_eq!(state(cycle), (StopState::Enabled, StopCause::None));

    // The supervisor stays silent: the stop comes in the first cycle past 50 ms (the 52nd
    // after the stall, whose first cycle counts from 0).
    cycle.run(clock, &shutdown, 11);
    assert_eq!(state(cycle), (StopState::Enabled, StopCause::None));
    cycle.run(clock, &shutdown, 1);
    assert_eq!(state(cycle).1, StopCause::SupervisorTimeout);
    assert_ne!(state(cycle).0, StopState::Enabled);
}

#[test]
fn a_planned_run_lasts_its_cycles_even_after_a_fault_stop() {
    let sine = "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05";
    let mut offline =
        Offline::new(&elbow(&[]), LawKind::Pid, RunLength::Cycles(3_000), &[sine]).unwrap();
    offline.run(1_000);
    // An operator's stop at 1 s: latched, but the run still ends at its planned cycle.
    offline
        .command(Command::Stop(exo_ipc::StopCause::Command))
        .unwrap();
    assert!(offline.run(u64::MAX));
    assert_eq!(offline.cycle.cycles(), 3_000);
    assert_eq!(
        offline.cycle.last_sample().stop_cause,
        exo_ipc::StopCause::Command
    );
}

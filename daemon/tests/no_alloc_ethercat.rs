//! The real-time cycle on the EtherCAT bus allocates nothing after start-up: the 3-DOF rig on
//! an emulated segment (exo-ecat-sim across a veth pair), 2000 cycles on the real clock with
//! every frame a real LRW, under a counting global allocator; free-running and with
//! distributed clocks (an FRMW of the reference clock in every frame).

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use exo_daemon::{MonotonicClock, Offline, RunLength};
use exo_drivers::EtherCatBus;
use exo_rig::{BusConfig, LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};
use exo_tests::ethercat::{EmulatedSegment, unavailable};
use exo_tests::rig_file;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// One case at a time: the allocator counts every thread's allocations, and the other case's
/// start-up allocates.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn the_ethercat_cycle_allocates_nothing() {
    if let Some(why) = unavailable() {
        eprintln!("SKIPPED the_ethercat_cycle_allocates_nothing: {why}");
        return;
    }
    run_case("na", &[]);
}

#[test]
fn the_ethercat_cycle_with_distributed_clocks_allocates_nothing() {
    if let Some(why) = unavailable() {
        eprintln!("SKIPPED the_ethercat_cycle_with_distributed_clocks_allocates_nothing: {why}");
        return;
    }
    let dc = run_case("nd", &["bus.distributed_clocks=true".to_string()]);
    assert!(dc, "the bus ran with distributed clocks");
}

/// 2200 cycles of the shipped rig with `overrides`, the last 2000 counted; whether the bus
/// recorded DC cycles.
fn run_case(tag: &str, overrides: &[String]) -> bool {
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    assert!(counter_works(), "the counting allocator is installed");
    let path = rig_file("upper-limb-pam-3dof-ethercat.toml");
    let segment = EmulatedSegment::start(&format!("{tag}{}", std::process::id()), &path, &[]);
    let mut sets = vec![
        format!("bus.interface={}", segment.interface),
        format!("name=noalloc-ecat-{tag}-{}", std::process::id()),
    ];
    sets.extend_from_slice(overrides);
    let rig = Rig::load(&path, &sets).expect("shipped rig file loads");
    let BusConfig::EtherCat(bus) = &rig.bus else {
        panic!("an EtherCAT rig");
    };
    let bus = EtherCatBus::start(bus, rig.period_ns).expect("the emulated segment comes up");
    let sines = exo_daemon::plan::group1_sines(&rig);
    let sines: Vec<&str> = sines.iter().map(String::as_str).collect();
    let mut offline = Offline::on_bus(
        &rig,
        Box::new(bus),
        LawKind::Pid,
        RunLength::UntilSignal,
        &sines,
    )
    .expect("the rig runs pid");
    let mut clock = MonotonicClock;
    let shutdown = AtomicBool::new(false);
    offline.cycle.run(&mut clock, &shutdown, 200); // warm-up
    let allocations = allocations_during(|| {
        offline.cycle.run(&mut clock, &shutdown, 2_000);
    });
    let stats = offline
        .cycle
        .bus_stats()
        .expect("the EtherCAT bus keeps statistics");
    println!(
        "2200 cycles: {} frames, {} lost, {} WKC errors, round trip p50 {} us, max {} us, DC {:?}",
        stats.cycles,
        stats.frames_lost,
        stats.wkc_errors,
        stats.round_trips().quantile_ns(0.5) / 1000,
        stats.round_trips().max_ns() / 1000,
        stats.dc,
    );
    assert_eq!(allocations, 0, "the EtherCAT cycle allocated");
    // The bus was up: most cycles got their frame back. On a loaded two-core host the
    // emulator misses some (245 of 2200 measured while other simulations ran); a lost
    // frame takes the cycle's timeout path, which the allocation count covers too.
    assert!(
        stats.round_trips().count() > 1_100,
        "the cycles exchanged frames: {stats:?}"
    );
    let dc = stats
        .dc
        .as_ref()
        .is_some_and(|dc| dc.offsets().count() > 1_100);
    drop(segment);
    dc
}

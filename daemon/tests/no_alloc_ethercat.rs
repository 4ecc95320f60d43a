//! The real-time cycle on the EtherCAT bus allocates nothing after start-up: the 3-DOF rig on
//! an emulated segment (exo-ecat-sim across a veth pair), 2000 cycles on the real clock with
//! every frame a real LRW, under a counting global allocator.

use std::sync::atomic::AtomicBool;

use exo_daemon::{MonotonicClock, Offline, RunLength};
use exo_drivers::EtherCatBus;
use exo_rig::{BusConfig, LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};
use exo_tests::ethercat::{EmulatedSegment, unavailable};
use exo_tests::rig_file;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn the_ethercat_cycle_allocates_nothing() {
    if let Some(why) = unavailable() {
        eprintln!("SKIPPED the_ethercat_cycle_allocates_nothing: {why}");
        return;
    }
    assert!(counter_works(), "the counting allocator is installed");
    let path = rig_file("upper-limb-pam-3dof-ethercat.toml");
    let segment = EmulatedSegment::start(&format!("na{}", std::process::id()), &path, &[]);
    let rig = Rig::load(
        &path,
        &[
            format!("bus.interface={}", segment.interface),
            format!("name=noalloc-ecat-{}", std::process::id()),
        ],
    )
    .expect("shipped rig file loads");
    let BusConfig::EtherCat(bus) = &rig.bus else {
        panic!("an EtherCAT rig");
    };
    let bus = EtherCatBus::start(bus).expect("the emulated segment comes up");
    let sines: Vec<String> = rig
        .joints
        .iter()
        .map(|j| {
            format!(
                "sine:joint={},amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
                j.name
            )
        })
        .collect();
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
        "2200 cycles: {} frames, {} lost, {} WKC errors, round trip p50 {} us, max {} us",
        stats.cycles,
        stats.frames_lost,
        stats.wkc_errors,
        stats.round_trip_quantile_ns(0.5) / 1000,
        stats.round_trip_max_ns() / 1000
    );
    assert_eq!(allocations, 0, "the EtherCAT cycle allocated");
    assert!(
        stats.round_trips() > 2_000,
        "the cycles exchanged frames: {stats:?}"
    );
    drop(segment);
}

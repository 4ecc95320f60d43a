//! exod on an emulated EtherCAT segment, through `tests/ethercat/run-emulated.sh`: it tracks
//! as on the virtual bus, each injected fault latches the configured stop within the
//! configured cycles with its cause, an identity mismatch refuses to start and says where,
//! and tshark's EtherCAT dissector (a decoder nobody here wrote) reads our traffic as
//! EtherCAT: the start-up's datagrams in order and the cyclic LRW with its working counter.
//! With distributed clocks the run completes and the summary carries the DC time.

use std::path::Path;
use std::process::{Command, Output};
use std::sync::Mutex;

use exo_tests::ethercat::unavailable;
use exo_tests::{TempDir, binary, read_json, rig_file, unique_rig_name, workspace_root};
use serde_json::Value;

const ETHERCAT_RIG: &str = "upper-limb-pam-3dof-ethercat.toml";

/// The LRW working counter of the shipped segment: 2 for the analog outputs, 1 each for the
/// analog inputs, the two encoder terminals and the digital inputs (the coupler has no
/// process data).
const SHIPPED_WKC: u64 = 6;

/// The rig's `max_bad_cycles`.
const MAX_BAD_CYCLES: u64 = 3;

/// One emulated run at a time: each is an exod and an emulator at real-time priorities, and
/// four of them on two cores would delay each other's frames past the reply timeout.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// `run-emulated.sh RIG LAW SECONDS SUMMARY` with `emulator_args` for exo-ecat-sim and
/// `exod_args` for exod; the script's output and the summary (when written).
fn run_emulated(
    tag: &str,
    seconds: u32,
    emulator_args: &str,
    pcap: Option<&Path>,
    exod_args: &[&str],
) -> (Output, Option<Value>) {
    let _turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let dir = TempDir::new(tag);
    let summary = dir.path().join("out.json");
    binary("exo-ecat-sim"); // builds exod and exo-ecat-sim of this profile
    let bin_dir = binary("exod").parent().unwrap().to_path_buf();
    let mut command = Command::new(workspace_root().join("tests/ethercat/run-emulated.sh"));
    command
        .arg(rig_file(ETHERCAT_RIG))
        .args(["pid", &seconds.to_string()])
        .arg(&summary)
        .args(["--set", &format!("name={}", unique_rig_name(tag))])
        // Other tests load both cores meanwhile: timing is not what these tests check.
        .args(["--set", "overrun.max_consecutive=10000"])
        .args(exod_args)
        .env("EXO_BIN_DIR", bin_dir)
        .env("EXO_ECAT_SIM_ARGS", emulator_args);
    if let Some(pcap) = pcap {
        command.env("EXO_ECAT_PCAP", pcap);
    }
    let output = command.output().expect("run-emulated.sh runs");
    let summary = summary.exists().then(|| read_json(&summary));
    (output, summary)
}

#[test]
fn distributed_clocks_run_to_completion_and_report_the_dc_time() {
    if skipped("distributed_clocks_run_to_completion_and_report_the_dc_time") {
        return;
    }
    let (output, summary) = run_emulated(
        "ecat-dc",
        4,
        "",
        None,
        // A VM pause longer than three cycles would stop the rig: not what this checks.
        &[
            "--set",
            "bus.distributed_clocks=true",
            "--set",
            "bus.max_bad_cycles=1000",
        ],
    );
    assert!(
        output.status.success(),
        "run-emulated failed: {}",
        stderr(&output)
    );
    let summary = summary.expect("summary written");
    assert_eq!(summary["stop"]["cause"], "run_complete", "{summary}");
    let bus = &summary["bus"];
    let dc = &bus["dc"];
    println!("bus: {bus}");
    assert!(dc.is_object(), "a DC section: {bus}");
    let cycles = bus["cycles"].as_u64().unwrap();
    let lost = bus["frames_lost"].as_u64().unwrap();
    assert_eq!(
        dc["cycles"].as_u64().unwrap(),
        cycles - lost,
        "every answered cycle has a DC time: {bus}"
    );
    assert_eq!(dc["time_errors"], 0, "{bus}");
    assert!(dc["system_time_ns"].as_u64().unwrap() > 0, "{bus}");
    // The rig's 1 ms period is SYNC0's; every offset lies within it.
    let period = dc["sync0_period_us"].as_f64().unwrap();
    assert_eq!(period, 1000.0, "{bus}");
    let offset = &dc["cycle_start_offset_us"];
    let (p50, p99, max) = (
        offset["p50"].as_f64().unwrap(),
        offset["p99"].as_f64().unwrap(),
        offset["max"].as_f64().unwrap(),
    );
    assert!(p50 <= p99 && p99 <= max && max < period, "{offset}");
    // exod's cycle is locked to mid-period (drivers/src/ethercat/phase_lock.rs): the frames
    // pass the reference clock about half a period after SYNC0, give or take the send jitter.
    assert!(
        (p50 - period / 2.0).abs() < 100.0,
        "the frames' phase: {offset}"
    );
    // Two clocks, each within a few tens of ppm of the host's.
    let drift = dc["drift_ppm"].as_f64().unwrap();
    assert!(drift.abs() < 1000.0, "{bus}");
}

fn skipped(test: &str) -> bool {
    match unavailable() {
        Some(why) => {
            eprintln!("SKIPPED {test}: {why}");
            true
        }
        None => false,
    }
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn the_emulated_segment_tracks_as_the_virtual_bus() {
    if skipped("the_emulated_segment_tracks_as_the_virtual_bus") {
        return;
    }
    // A pause of the VM longer than three cycles would stop the rig (rightly): not what this
    // test checks.
    let tolerant = ["--set", "bus.max_bad_cycles=1000"];
    let (output, summary) = run_emulated("ecat-track", 20, "", None, &tolerant);
    assert!(
        output.status.success(),
        "run-emulated failed: {}",
        stderr(&output)
    );
    let ethercat = summary.expect("summary written");

    // The same run on the virtual bus: the same plant, law and sines.
    let dir = TempDir::new("ecat-virtual");
    let virtual_summary = dir.path().join("out.json");
    let mut exod = Command::new(binary("exod"));
    exod.arg("--rig")
        .arg(rig_file("upper-limb-pam-3dof.toml"))
        .args(["--law", "pid", "--for", "20s", "--quiet", "--summary-json"])
        .arg(&virtual_summary)
        .args([
            "--set",
            &format!("name={}", unique_rig_name("ecat-virtual")),
        ])
        .args(["--set", "overrun.max_consecutive=10000"]);
    for joint in ["shoulder_abduction", "shoulder_flexion", "elbow"] {
        exod.args([
            "--traj",
            &format!("sine:joint={joint},amp_deg=12.5,offset_deg=17.5,freq_hz=0.05"),
        ]);
    }
    let output = exod.output().expect("exod runs");
    assert!(
        output.status.success(),
        "virtual run failed: {}",
        stderr(&output)
    );
    let virtual_bus = read_json(&virtual_summary);

    assert_eq!(ethercat["stop"]["cause"], "run_complete", "{ethercat}");
    for j in 0..3 {
        let (e, v) = (&ethercat["joints"][j], &virtual_bus["joints"][j]);
        let (e_rmse, v_rmse) = (
            e["rmse_deg"].as_f64().unwrap(),
            v["rmse_deg"].as_f64().unwrap(),
        );
        println!(
            "{}: RMSE {e_rmse:.3} deg on EtherCAT, {v_rmse:.3} deg virtual",
            e["name"]
        );
        assert!(v_rmse > 0.1, "the virtual run tracked: {v}");
        assert!(
            (e_rmse - v_rmse).abs() <= 0.10 * v_rmse,
            "{}: RMSE {e_rmse:.3} deg on EtherCAT against {v_rmse:.3} deg virtual",
            e["name"]
        );
    }
    let bus = &ethercat["bus"];
    println!("bus: {bus}");
    assert!(bus.get("dc").is_none(), "no DC section without DC: {bus}");
    let cycles = bus["cycles"].as_u64().unwrap();
    assert!(cycles >= 20_000, "{bus}");
    for key in ["p50", "p99", "max"] {
        assert!(bus["round_trip_us"][key].as_f64().unwrap() > 0.0, "{bus}");
    }
    for key in ["frames_lost", "wkc_errors", "not_op_cycles"] {
        assert!(bus[key].as_u64().is_some(), "{key} in {bus}");
    }
    assert_eq!(bus["wkc_errors"], 0, "{bus}");
    assert!(
        virtual_bus["bus"].is_null(),
        "the virtual bus keeps no statistics"
    );
}

/// A fault injected at the emulator's cyclic frame `at`: the stop, its cause and the cycle.
/// A stop before `at` is the machine's (a pause of the VM longer than `max_bad_cycles`
/// periods loses frames, and the rig stops as it must): the run is repeated, up to three
/// times.
fn stop_after(fault: &str, at: u64, tag: &str) -> Value {
    for attempt in 1..=3 {
        let (output, summary) = run_emulated(tag, 3, &format!("--fault {fault}"), None, &[]);
        let summary = summary.unwrap_or_else(|| panic!("no summary: {}", stderr(&output)));
        let stop = summary["stop"].clone();
        println!("{fault}: {stop}");
        assert_eq!(stop["state"], "stopped", "{summary}");
        if stop["tripped_at_cycle"]
            .as_u64()
            .is_some_and(|cycle| cycle >= at)
        {
            return stop;
        }
        eprintln!(
            "{fault}: attempt {attempt} stopped before the fault: {}",
            summary["bus"]
        );
    }
    panic!("{fault}: every attempt stopped before the fault was injected");
}

/// An injected fault and the stop it must latch.
struct FaultCase {
    /// exo-ecat-sim's `--fault`.
    fault: &'static str,
    /// The summary's `stop.cause`.
    cause: &'static str,
    /// Its `stop.bus_fault`.
    bus_fault: Option<&'static str>,
    /// Its `stop.bus_position`.
    position: Option<u64>,
    /// Cycles the rig may take to trip after the fault's frame.
    within: u64,
}

impl FaultCase {
    /// A bus fault, latched after the rig file's `max_bad_cycles`.
    fn bus(fault: &'static str, bus_fault: &'static str, position: Option<u64>) -> FaultCase {
        FaultCase {
            fault,
            cause: "bus_fault",
            bus_fault: Some(bus_fault),
            position,
            within: MAX_BAD_CYCLES,
        }
    }
}

#[test]
fn each_injected_fault_stops_the_rig_with_its_cause() {
    if skipped("each_injected_fault_stops_the_rig_with_its_cause") {
        return;
    }
    let at = 1000u64;
    let cases = [
        FaultCase::bus("drop@1000:20", "frame_lost", None),
        FaultCase::bus("wkc@1000:20", "working_counter", None),
        FaultCase::bus("leave-op@1000:3", "not_operational", Some(3)),
        FaultCase::bus("link-down@1000", "link_down", None),
        FaultCase {
            fault: "estop@1000",
            cause: "estop",
            bus_fault: None,
            position: None,
            within: 1,
        },
    ];
    for (i, case) in cases.into_iter().enumerate() {
        let FaultCase {
            fault,
            cause,
            bus_fault,
            position,
            within,
        } = case;
        let stop = stop_after(fault, at, &format!("ecat-fault{i}"));
        assert_eq!(stop["cause"], cause, "{fault}: {stop}");
        assert_eq!(stop["bus_fault"].as_str(), bus_fault, "{fault}: {stop}");
        assert_eq!(stop["bus_position"].as_u64(), position, "{fault}: {stop}");
        // exod's cycle k sends the emulator's cyclic frame k + 1 (start-up sends frame 0),
        // and a bad frame is seen by the next cycle's receive.
        let tripped = stop["tripped_at_cycle"].as_u64().expect("tripped");
        assert!(
            tripped >= at && tripped <= at + within + 1,
            "{fault}: tripped at cycle {tripped}, fault at frame {at}, allowed {within} cycles"
        );
    }
}

#[test]
fn an_identity_mismatch_refuses_to_start_and_names_it() {
    if skipped("an_identity_mismatch_refuses_to_start_and_names_it") {
        return;
    }
    let (output, summary) = run_emulated(
        "ecat-identity",
        2,
        "--fault identity:2:product=0x0c1e3052",
        None,
        &[],
    );
    assert!(
        !output.status.success(),
        "exod started on the wrong SubDevice"
    );
    assert!(summary.is_none(), "no run, no summary");
    let message = stderr(&output);
    println!("{message}");
    for needle in [
        "position 2",
        "'valve feedback'",
        "product 0x0c1e3052",
        "expects vendor 0x00000002 product 0x0c203052 revision 0x00100000",
    ] {
        assert!(message.contains(needle), "{needle:?} not in: {message}");
    }
}

/// Each datagram of a capture as tshark decodes it: (frame, command, slave address, offset
/// or logical address, working counter).
fn decoded(pcap: &Path) -> Vec<(u64, u8, String, String, u64)> {
    let fields = [
        "frame.number",
        "ecat.cmd",
        "ecat.adp",
        "ecat.ado",
        "ecat.lad",
        "ecat.cnt",
    ];
    let mut tshark = Command::new("tshark");
    tshark
        .arg("-r")
        .arg(pcap)
        .args(["-Y", "ecat", "-T", "fields", "-E", "occurrence=a"]);
    tshark.args(["-E", "separator=|", "-E", "aggregator=,"]);
    for field in fields {
        tshark.args(["-e", field]);
    }
    let output = tshark.output().expect("tshark runs");
    assert!(
        output.status.success(),
        "tshark failed: {}",
        stderr(&output)
    );
    let mut datagrams = Vec::new();
    for line in String::from_utf8_lossy(&output.stdout).lines() {
        let columns: Vec<&str> = line.split('|').collect();
        let frame: u64 = columns[0].parse().unwrap();
        let split = |c: usize| {
            columns[c]
                .split(',')
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        let (cmds, adps, ados, lads, cnts) = (split(1), split(2), split(3), split(4), split(5));
        let (mut physical, mut logical) = (0, 0);
        for (k, cmd) in cmds.iter().enumerate() {
            let cmd = parse_number(cmd) as u8;
            // LRD/LWR/LRW (10, 11, 12) carry a logical address instead of ADP/ADO.
            let (address, offset) = if (10..=12).contains(&cmd) {
                logical += 1;
                (String::new(), lads[logical - 1].clone())
            } else {
                physical += 1;
                (adps[physical - 1].clone(), ados[physical - 1].clone())
            };
            datagrams.push((frame, cmd, address, offset, parse_number(&cnts[k])));
        }
    }
    datagrams
}

fn parse_number(text: &str) -> u64 {
    match text.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16).unwrap(),
        None => text.parse().unwrap(),
    }
}

#[test]
fn tshark_decodes_the_start_up_and_the_cyclic_lrw() {
    if skipped("tshark_decodes_the_start_up_and_the_cyclic_lrw") {
        return;
    }
    if Command::new("tshark").arg("-v").output().is_err() {
        // CI installs tshark (.ci/run); a developer machine may not have it.
        eprintln!("SKIPPED tshark_decodes_the_start_up_and_the_cyclic_lrw: no tshark");
        return;
    }
    let dir = TempDir::new("ecat-pcap");
    let pcap = dir.path().join("startup.pcapng");
    let (output, _) = run_emulated("ecat-pcap", 1, "", Some(&pcap), &[]);
    assert!(
        output.status.success(),
        "run-emulated failed: {}",
        stderr(&output)
    );
    let datagrams = decoded(&pcap);
    assert!(datagrams.len() > 1000, "{} datagrams", datagrams.len());
    // Requests and replies are both on the MainDevice's end: the replies carry the counts.
    const BRD: u8 = 7;
    const APWR: u8 = 2;
    const FPWR: u8 = 5;
    const LRW: u8 = 12;
    let first = &datagrams[0];
    assert_eq!(
        (first.1, first.3.as_str()),
        (BRD, "0x0000"),
        "the scan starts: {first:?}"
    );
    let counted = datagrams
        .iter()
        .find(|d| d.1 == BRD && d.3 == "0x0000" && d.4 > 0)
        .expect("a reply to the scan");
    assert_eq!(counted.4, 6, "six SubDevices answer the scan");
    // Station addresses 0x1000 + position, by auto-increment position 0, -1, ...
    let station_writes: Vec<&str> = datagrams
        .iter()
        .filter(|d| d.1 == APWR && d.3 == "0x0010" && d.4 == 0)
        .map(|d| d.2.as_str())
        .collect();
    assert_eq!(
        station_writes,
        ["0x0000", "0xffff", "0xfffe", "0xfffd", "0xfffc", "0xfffb"],
        "one station address per SubDevice, by position"
    );
    // AL control requests PRE-OP, SAFE-OP and OP, in that order, before the first LRW.
    let first_lrw = datagrams
        .iter()
        .position(|d| d.1 == LRW)
        .expect("a cyclic LRW");
    let al_writes = datagrams[..first_lrw]
        .iter()
        .filter(|d| d.1 == FPWR && d.3 == "0x0120")
        .count();
    assert!(
        al_writes >= 3 * 6,
        "{al_writes} AL control writes before the first LRW"
    );
    // The cyclic LRW from logical address 0, its replies with the expected counter.
    let lrw_replies: Vec<_> = datagrams.iter().filter(|d| d.1 == LRW && d.4 > 0).collect();
    // About 1000 in the second; fewer when the VM pauses (a skipped deadline sends none).
    assert!(
        lrw_replies.len() > 100,
        "{} LRW replies in 1 s",
        lrw_replies.len()
    );
    assert!(lrw_replies.iter().all(|d| d.3 == "0x00000000"), "LRW at 0");
    assert!(
        lrw_replies.iter().all(|d| d.4 == SHIPPED_WKC),
        "every LRW reply counts {SHIPPED_WKC}"
    );
}

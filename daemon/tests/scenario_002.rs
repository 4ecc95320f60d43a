//! 002_c170167d71e28068.txt sec. 3.2-4 on the simulated BK-Gait orthosis (`gait-2dof-pam`,
//! in exod's own cycle offline): the joint-torque networks trained on free motion, the
//! estimate of an external torque checked with a 5 kg dumbbell, and impedance mode against
//! an elastic band.
//!
//! The gait: the hip between -12 and +17 deg and the knee between 3 and 29 deg (002
//! sec. 4.1's "-12/-17 deg" and "-29/-0 deg" in this rig's signs, the knee kept off its
//! 0 deg limit), as sines a quarter cycle apart.
//!
//! The networks are trained as 002 trained them, on what the robot did with nobody in it:
//! a run under `pid` teaches both networks (the torque network the muscles' torque, the
//! effort network the pressure difference), and a second run under `impedance-aan` at
//! `ku = 0`, which tracks better with that effort network's feed-forward, teaches them
//! again on motion closer to the reference.

mod common;

use std::path::Path;

use exo_control::{RecordedCycle, TrainingSet, training_examples};
use exo_daemon::{Offline, RunLength};
use exo_ipc::StateSample;
use exo_model::torque_net::{self, TrainSettings};
use exo_rig::{LawKind, Rig, TrainedWeights};

const SETTLE_S: f64 = 4.0;

/// The gait at `hz` as `--traj` specs.
fn gait(hz: f64) -> [String; 2] {
    [
        format!("sine:joint=hip,amp_deg=14.5,offset_deg=2.5,freq_hz={hz}"),
        format!("sine:joint=knee,amp_deg=13,offset_deg=16,freq_hz={hz},phase_deg=-90"),
    ]
}

fn rig(sets: &[String]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
    // The knee starts where its reference does.
    let mut all = vec!["sim.joints[knee].start_deg=3".to_string()];
    all.extend(sets.iter().cloned());
    Rig::load(&path, &all).expect("gait-2dof-pam.toml with the test's overrides")
}

/// `law` on `rig` following the gait at `hz` for `seconds`; every sample from
/// [`SETTLE_S`] on. Panics on any stop.
fn run(rig: &Rig, law: LawKind, hz: f64, seconds: f64) -> Vec<StateSample> {
    let traj = gait(hz);
    let specs: Vec<&str> = traj.iter().map(String::as_str).collect();
    let mut offline = Offline::new(rig, law, RunLength::UntilSignal, &specs).expect("offline");
    let period_s = rig.period_ns as f64 * 1e-9;
    let mut samples = Vec::new();
    for cycle in 0..(seconds / period_s).round() as u64 {
        let t_s = cycle as f64 * period_s;
        let sample = common::enabled_cycle(&mut offline, law.name(), t_s);
        if t_s >= SETTLE_S {
            samples.push(sample);
        }
    }
    samples
}

/// What a run teaches joint `j`'s networks (every sample usable: the run is scored after
/// its settling).
fn examples(rig: &Rig, j: usize, samples: &[StateSample]) -> TrainingSet {
    let joint = &rig.joints[j];
    let geometry = joint.pair_geometry.expect("[joints.pair_geometry]");
    let cutoff = joint
        .impedance
        .as_ref()
        .expect("[joints.impedance]")
        .filter_hz;
    let cycles = samples.iter().map(|s| {
        let js = &s.joints()[j];
        RecordedCycle {
            q_rad: js.q_rad,
            muscle_force_n: js.muscle_force_n,
            effort_pa: js.effort_command,
            usable: true,
        }
    });
    training_examples(&geometry, cutoff, rig.period_ns as f64 * 1e-9, cycles)
}

/// `rig` with both networks of every joint trained on `samples`.
fn trained(rig: &Rig, samples: &[StateSample], what: &str) -> Rig {
    let mut out = rig.clone();
    for j in 0..rig.joints.len() {
        let set = examples(rig, j, samples);
        let torque = torque_net::train(&set.torque, TrainSettings::default()).expect("trains");
        let effort = torque_net::train(&set.effort, TrainSettings::default()).expect("trains");
        println!(
            "{what}, {}: torque RMSE {:.3} N m, effort RMSE {:.2} kPa ({} cycles)",
            rig.joints[j].name,
            torque.rmse,
            effort.rmse * 1e-3,
            set.torque.len()
        );
        let impedance = out.joints[j]
            .impedance
            .as_mut()
            .expect("[joints.impedance]");
        impedance.torque_net = TrainedWeights {
            weights: torque.weights,
            source: what.to_string(),
        };
        impedance.effort_net = Some(TrainedWeights {
            weights: effort.weights,
            source: what.to_string(),
        });
    }
    out
}

/// `rig` with networks trained on free motion: a `pid` run, then an `impedance-aan` run
/// in tracking mode with the first networks.
fn free_motion_networks(rig: &Rig) -> Rig {
    let first = trained(rig, &run(rig, LawKind::Pid, 0.5, 34.0), "pid, 0.5 Hz");
    let tracking = with(&first, &["ku_kpa_per_nm=0"]);
    let second = run(&tracking, LawKind::ImpedanceAan, 0.5, 34.0);
    trained(rig, &second, "impedance-aan ku 0, 0.5 Hz")
}

/// `rig` with `[joints.impedance]` keys set on every joint (`key=value`).
fn with(rig: &Rig, sets: &[&str]) -> Rig {
    let mut out = rig.clone();
    for joint in &mut out.joints {
        let impedance = joint.impedance.as_mut().expect("[joints.impedance]");
        for set in sets {
            let (key, value) = set.split_once('=').expect("key=value");
            let value: f64 = value.parse().expect("a number");
            match key {
                "ku_kpa_per_nm" => impedance.ku_pa_per_nm = value * 1e3,
                other => panic!("no such key here: {other}"),
            }
        }
    }
    out
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n.max(1) as f64).sqrt()
}

/// Acceptance 2, first part: trained on free motion at 0.5 Hz, each joint's network predicts
/// the muscles' torque of an unseen free-motion run at 0.3 Hz (002's verification
/// frequency, sec. 3.2) with RMSE < 0.2 N m.
#[test]
fn the_torque_networks_predict_unseen_free_motion_within_0_2_nm() {
    let rig = free_motion_networks(&rig(&[]));
    let tracking = with(&rig, &["ku_kpa_per_nm=0"]);
    let unseen = run(&tracking, LawKind::ImpedanceAan, 0.3, 30.0);
    for (j, joint) in rig.joints.iter().enumerate() {
        let set = examples(&rig, j, &unseen);
        let weights = &joint
            .impedance
            .as_ref()
            .expect("impedance")
            .torque_net
            .weights;
        let rmse = torque_net::rmse(weights, &set.torque);
        let span = set
            .torque
            .iter()
            .map(|e| e.target)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
                (lo.min(t), hi.max(t))
            });
        println!(
            "{}: 0.3 Hz free motion, torque {:.2}..{:.2} N m, network RMSE {rmse:.3} N m",
            joint.name, span.0, span.1
        );
        assert!(rmse < 0.2, "{}: RMSE {rmse} N m", joint.name);
    }
}

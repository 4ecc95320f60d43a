//! What the scenario tests share. Each test binary uses part of it.
#![allow(dead_code)]

use exo_daemon::{Command, Offline, RunLength};
use exo_ipc::{StateSample, StopState};
use exo_rig::{LawKind, Rig, SimLink};

/// The samples of `cycles` cycles of `rig` under `pid`, enabled from the first if `enable`.
pub fn pid_samples(rig: &Rig, cycles: usize, enable: bool) -> Vec<StateSample> {
    let mut offline =
        Offline::new(rig, LawKind::Pid, RunLength::UntilSignal, &[]).expect("offline");
    if enable {
        offline.command(Command::Enable).expect("enable");
    }
    let mut out = Vec::with_capacity(cycles);
    for _ in 0..cycles {
        offline.run(1);
        while let Some(sample) = offline.link.samples.pop() {
            out.push(sample);
        }
    }
    assert_eq!(out.len(), cycles, "a sample per cycle");
    out
}

/// Runs one cycle of `offline` and returns its sample (the command replies stay queued).
pub fn newest_sample(offline: &mut Offline) -> StateSample {
    offline.run(1);
    let mut newest = None;
    while let Some(sample) = offline.link.samples.pop() {
        newest = Some(sample);
    }
    newest.expect("a sample per cycle")
}

/// Runs one cycle of `offline` and returns its sample, dropping the command replies.
/// Panics, naming `what` and the time `t_s`, unless the rig is still enabled.
pub fn enabled_cycle(offline: &mut Offline, what: &str, t_s: f64) -> StateSample {
    let sample = newest_sample(offline);
    while offline.link.replies.pop().is_some() {}
    assert_eq!(
        sample.stop_state,
        StopState::Enabled,
        "{what}: {:?} at {t_s:.3} s",
        sample.stop_cause
    );
    sample
}

/// The `--set` overrides that scale the simulated plant's braid hysteresis, valve time
/// constant, link masses (with their inertias) and payloads by `k`, one named case each,
/// for the robustness sweeps of the tracking-law comparisons (a rig without a payload has
/// no payload case).
pub fn plant_perturbations(rig: &Rig, k: f64) -> Vec<(String, Vec<String>)> {
    let sim = rig.sim.as_ref().expect("a simulated rig");
    let h = &sim.pam_hysteresis;
    let mut masses = Vec::new();
    let mut payloads = Vec::new();
    for (sj, joint) in sim.joints.iter().zip(&rig.joints) {
        let name = &joint.name;
        match &sj.link {
            SimLink::Mdh(link) => {
                let inertia: Vec<String> = link
                    .inertia_kg_m2
                    .iter()
                    .map(|i| (i * k).to_string())
                    .collect();
                masses.push(format!("sim.joints[{name}].mass_kg={}", link.mass_kg * k));
                masses.push(format!(
                    "sim.joints[{name}].inertia_kg_m2=[{}]",
                    inertia.join(",")
                ));
            }
            SimLink::Pendulum(p) => {
                masses.push(format!("sim.joints[{name}].mass_kg={}", p.mass_kg * k));
                masses.push(format!(
                    "sim.joints[{name}].inertia_kg_m2={}",
                    p.inertia_kg_m2 * k
                ));
            }
        }
        if let Some(payload) = &sj.payload {
            payloads.push(format!(
                "sim.joints[{name}].payload.mass_kg={}",
                payload.mass_kg * k
            ));
        }
    }
    let mut cases = vec![
        (
            format!("hysteresis x{k}"),
            vec![
                format!("sim.pam.hysteresis.friction_n={}", h.friction_n * k),
                format!(
                    "sim.pam.hysteresis.friction_n_per_mpa={}",
                    h.friction_n_per_pa * 1e6 * k
                ),
                format!("sim.pam.hysteresis.viscous_n_s={}", h.viscous_n_s * k),
            ],
        ),
        (
            format!("valve tau x{k}"),
            vec![format!("sim.valve.tau_ms={}", sim.valve.tau_s * 1e3 * k)],
        ),
        (format!("link masses x{k}"), masses),
    ];
    if !payloads.is_empty() {
        cases.push((format!("payload x{k}"), payloads));
    }
    cases
}

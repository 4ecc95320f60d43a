//! The active neural network law (000_e3691d2c67c97e6f.txt sec. III) against the paper's PID
//! on the simulated 3-DOF upper-limb rig (`config/rigs/upper-limb-pam-3dof.toml`: one coupled
//! chain, muscle hysteresis, 30 ms valve lag, 5 ms delay, 5 MPa/s rate limit), closed loop at
//! 1 kHz with the 10000-count encoders:
//!
//! ```text
//! cargo run --release -p exo-control --example ann_ukf_on_sim [-- OPTIONS]
//!   --rig PATH        another rig file (default: upper-limb-pam-3dof)
//!   --only NAME       only the scenarios whose name contains NAME (repeatable)
//!   --traj NAME       only the trajectories whose name contains NAME (repeatable)
//!   --laws a,b        laws to run: pid, ann, noxi, paper, paper-noxi (default pid,ann,noxi)
//!   --periods N       periods per run (default 5)
//!   --set k=v         a field of the ann-ukf config (default AnnUkfConfig::rig_default), for
//!                     tuning (repeatable): q_a, q_b, q_xi, p0_a, p0_b, p0_xi, r, eta, kappa,
//!                     angle_scale_deg, p_ceiling, xi_leak_steps, innovation_max_deg,
//!                     gain_max_v_per_deg; q_scale / p0_scale multiply all of Q / P_0;
//!                     rate_sharp / rate_soft set k of tanh(k (theta_d - theta_d_prev)) on
//!                     hidden neuron 6 / 7
//!   --trace N         print reference, angle, command (V) and xi every N steps
//!   --probe           open loop instead: the static command-angle map up and down, and a
//!                     step response (how the gains of rig_default were sized)
//!   --threads N       worker threads (default: available parallelism)
//! ```
//!
//! Prints, per scenario (nominal, then hysteresis, valve time constant and link masses each
//! scaled by 0.7 and 1.3) and trajectory (0.05 Hz sine 17.5 +/- 12.5 deg, 0.05 Hz triangle
//! 15 +/- 10 deg, 0.1 Hz sine), the RMSE (eq. (10)) per period and axis for each law, the
//! RMSE over periods 3-5 (the paper's comparison excludes the start transient: the rig starts
//! at q = 0 with the arms hanging and the reference at 17.5 or 15 deg), the largest |error|
//! after the second period, the largest overshoot in the first period, and the checks of
//! 000 Group 1-2 (ann-ukf <= pid / 2 over periods 3-5; |e| <= 1 deg after period 2 at 0.1 Hz;
//! no-xi overshoots more in period 1).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use exo_control::ann_ukf::HIDDEN;
use exo_control::{AnnUkfConfig, AnnUkfLaw, ControlLaw, LawInput, LawOutput, PidLaw, Trajectory};
use exo_rig::{MAX_JOINTS, Rig};
use exo_sim::{JointReading, Plant};

const DT_S: f64 = 1e-3;
const COUNTS_PER_REV: f64 = 10_000.0;

#[derive(Debug, Clone, Copy, PartialEq)]
enum LawName {
    Pid,
    Ann,
    NoXi,
    Paper,
    PaperNoXi,
}

impl LawName {
    fn label(self) -> &'static str {
        match self {
            LawName::Pid => "pid",
            LawName::Ann => "ann-ukf",
            LawName::NoXi => "ann-noxi",
            LawName::Paper => "paper",
            LawName::PaperNoXi => "paper-noxi",
        }
    }

    fn parse(text: &str) -> LawName {
        match text {
            "pid" => LawName::Pid,
            "ann" | "ann-ukf" => LawName::Ann,
            "noxi" | "ann-noxi" => LawName::NoXi,
            "paper" => LawName::Paper,
            "paper-noxi" => LawName::PaperNoXi,
            other => panic!("unknown law {other}"),
        }
    }
}

#[derive(Debug, Clone)]
struct Scenario {
    name: String,
    overrides: Vec<String>,
}

#[derive(Debug, Clone, Copy)]
struct Case {
    name: &'static str,
    trajectory: Trajectory,
    frequency_hz: f64,
}

#[derive(Debug, Clone)]
struct Outcome {
    /// RMSE per period and axis, deg.
    rmse: Vec<[f64; MAX_JOINTS]>,
    /// RMSE over periods 3..=last per axis, deg.
    rmse_late: [f64; MAX_JOINTS],
    /// Largest |theta - theta_d| after the second period per axis, deg.
    max_after_2: [f64; MAX_JOINTS],
    /// Largest theta - theta_d in the first period after the first crossing, per axis, deg.
    overshoot_1: [f64; MAX_JOINTS],
    fault: bool,
    resets: u64,
    law_us_per_step: f64,
}

#[allow(
    clippy::large_enum_variant,
    reason = "two values per run, on the stack of a worker"
)]
enum Law {
    Pid(PidLaw),
    Ann(AnnUkfLaw),
}

fn quantise(q_rad: f64) -> f64 {
    let lsb = std::f64::consts::TAU / COUNTS_PER_REV;
    (q_rad / lsb).round() * lsb
}

fn run(
    rig: &Rig,
    law_name: LawName,
    case: &Case,
    periods: usize,
    robust: &AnnUkfConfig,
    trace_every: Option<usize>,
) -> Outcome {
    let n = rig.joints.len();
    let mut plant = Plant::new(rig).expect("plant");
    let mut law = match law_name {
        LawName::Pid => Law::Pid(PidLaw::new(rig)),
        LawName::Ann => Law::Ann(AnnUkfLaw::with_config(rig, *robust)),
        LawName::NoXi => Law::Ann(AnnUkfLaw::with_config(
            rig,
            AnnUkfConfig {
                with_xi: false,
                ..*robust
            },
        )),
        LawName::Paper => Law::Ann(AnnUkfLaw::with_config(
            rig,
            AnnUkfConfig::spread_hidden_weights(true),
        )),
        LawName::PaperNoXi => Law::Ann(AnnUkfLaw::with_config(
            rig,
            AnnUkfConfig::spread_hidden_weights(false),
        )),
    };
    let mut input = LawInput::new(n, DT_S);
    let mut output = LawOutput::default();
    let mut readings = [JointReading::default(); MAX_JOINTS];

    let fill = |input: &mut LawInput, readings: &[JointReading; MAX_JOINTS], t: f64| {
        for (j, reading) in readings.iter().enumerate().take(n) {
            input.state[j].q_rad = quantise(reading.q_rad);
            input.state[j].dq_rad_s = reading.dq_rad_s;
            input.state[j].pressure_pa = reading.pressure_pa;
            input.reference[j] = case.trajectory.sample(t);
        }
    };
    plant.read(&mut readings);
    fill(&mut input, &readings, 0.0);
    let zero = LawOutput::default();
    match &mut law {
        Law::Pid(l) => l.reset(&input, &zero),
        Law::Ann(l) => l.reset(&input, &zero),
    }

    let steps_per_period = (1.0 / case.frequency_hz / DT_S).round() as usize;
    let mut rmse = Vec::new();
    let mut sum = [0.0; MAX_JOINTS];
    let mut late_sum = [0.0; MAX_JOINTS];
    let mut late_n = 0usize;
    let mut max_after_2 = [0.0f64; MAX_JOINTS];
    let mut overshoot_1 = [0.0f64; MAX_JOINTS];
    let mut crossed = [false; MAX_JOINTS];
    let mut law_time = std::time::Duration::ZERO;
    for k in 0..periods * steps_per_period {
        let t = k as f64 * DT_S;
        plant.read(&mut readings);
        fill(&mut input, &readings, t);
        let started = std::time::Instant::now();
        match &mut law {
            Law::Pid(l) => l.step(&input, &mut output),
            Law::Ann(l) => l.step(&input, &mut output),
        }
        law_time += started.elapsed();
        if let Some(every) = trace_every
            && k % every == 0
        {
            let cols: Vec<String> = (0..n)
                .map(|j| {
                    format!(
                        "{:7.2} {:7.2} {:6.3}",
                        input.reference[j].q_rad.to_degrees(),
                        input.state[j].q_rad.to_degrees(),
                        output.effort[j] / 60_000.0
                    )
                })
                .collect();
            let xi: Vec<String> = match &law {
                Law::Ann(l) => (0..n).map(|j| format!("{:6.3}", l.axis(j).xi())).collect(),
                Law::Pid(_) => vec![],
            };
            println!("t {:7.3}  {}  xi {}", t, cols.join(" | "), xi.join(" "));
        }
        plant.step(DT_S, &output.effort);
        // The error the step leaves: the new reading against the reference of the next step.
        plant.read(&mut readings);
        let period = k / steps_per_period;
        for j in 0..n {
            let e = (readings[j].q_rad - case.trajectory.sample(t + DT_S).q_rad).to_degrees();
            sum[j] += e * e;
            if period >= 2 {
                late_sum[j] += e * e;
                max_after_2[j] = max_after_2[j].max(e.abs());
            }
            crossed[j] |= e >= 0.0;
            if period == 0 && crossed[j] {
                overshoot_1[j] = overshoot_1[j].max(e);
            }
        }
        if period >= 2 {
            late_n += 1;
        }
        if (k + 1) % steps_per_period == 0 {
            let mut r = [0.0; MAX_JOINTS];
            for j in 0..n {
                r[j] = (sum[j] / steps_per_period as f64).sqrt();
            }
            rmse.push(r);
            sum = [0.0; MAX_JOINTS];
        }
    }
    let mut rmse_late = [0.0; MAX_JOINTS];
    for j in 0..n {
        rmse_late[j] = (late_sum[j] / late_n.max(1) as f64).sqrt();
    }
    let (fault, resets) = match &law {
        Law::Pid(_) => (false, 0),
        Law::Ann(l) => (
            l.fault(),
            (0..n).map(|j| l.axis(j).numerical_resets()).sum(),
        ),
    };
    Outcome {
        rmse,
        rmse_late,
        max_after_2,
        overshoot_1,
        fault,
        resets,
        law_us_per_step: law_time.as_secs_f64() * 1e6 / (periods * steps_per_period) as f64,
    }
}

fn scenarios(rig: &Rig) -> Vec<Scenario> {
    let sim = rig.sim.as_ref().expect("[sim]");
    let h = sim.pam_hysteresis;
    let mut out = vec![Scenario {
        name: "nominal".into(),
        overrides: vec![],
    }];
    for s in [0.7, 1.3] {
        out.push(Scenario {
            name: format!("hysteresis x{s}"),
            overrides: vec![
                format!("sim.pam.hysteresis.friction_n={}", h.friction_n * s),
                format!(
                    "sim.pam.hysteresis.friction_n_per_mpa={}",
                    h.friction_n_per_pa * 1e6 * s
                ),
                format!("sim.pam.hysteresis.viscous_n_s={}", h.viscous_n_s * s),
            ],
        });
    }
    for s in [0.7, 1.3] {
        out.push(Scenario {
            name: format!("valve tau x{s}"),
            overrides: vec![format!("sim.valve.tau_ms={}", sim.valve.tau_s * 1e3 * s)],
        });
    }
    for s in [0.7, 1.3] {
        let mut overrides = Vec::new();
        for (joint, sj) in rig.joints.iter().zip(&sim.joints) {
            // Mass and inertia together: the same link made of a denser or lighter material.
            let (mass, inertia) = match sj.link {
                exo_rig::SimLink::Mdh(l) => (l.mass_kg, l.inertia_kg_m2.to_vec()),
                exo_rig::SimLink::Pendulum(p) => (p.mass_kg, vec![p.inertia_kg_m2]),
            };
            overrides.push(format!("sim.joints[{}].mass_kg={}", joint.name, mass * s));
            let scaled: Vec<String> = inertia.iter().map(|i| format!("{}", i * s)).collect();
            let value = if scaled.len() == 1 {
                scaled[0].clone()
            } else {
                format!("[{}]", scaled.join(", "))
            };
            overrides.push(format!("sim.joints[{}].inertia_kg_m2={value}", joint.name));
        }
        out.push(Scenario {
            name: format!("link mass x{s}"),
            overrides,
        });
    }
    out
}

fn cases() -> Vec<Case> {
    // 000_e3691d2c67c97e6f.txt sec. IV-A Group 1-2.
    let sine = |f: f64| Trajectory::Sine {
        amplitude_rad: 12.5f64.to_radians(),
        offset_rad: 17.5f64.to_radians(),
        frequency_hz: f,
        phase_rad: 0.0,
    };
    vec![
        Case {
            name: "sine 0.05 Hz",
            trajectory: sine(0.05),
            frequency_hz: 0.05,
        },
        Case {
            name: "triangle 0.05 Hz",
            trajectory: Trajectory::Triangle {
                amplitude_rad: 10f64.to_radians(),
                offset_rad: 15f64.to_radians(),
                frequency_hz: 0.05,
            },
            frequency_hz: 0.05,
        },
        Case {
            name: "sine 0.1 Hz",
            trajectory: sine(0.1),
            frequency_hz: 0.1,
        },
    ]
}

fn set_field(cfg: &mut AnnUkfConfig, kv: &str) {
    let (k, v) = kv.split_once('=').expect("--set k=v");
    let v: f64 = v.parse().expect("number");
    match k {
        "q_a" => cfg.q_a = v,
        "q_b" => cfg.q_b = v,
        "q_xi" => cfg.q_xi = v,
        "p0_a" => cfg.p0_a = v,
        "p0_b" => cfg.p0_b = v,
        "p0_xi" => cfg.p0_xi = v,
        "r" => cfg.r = v,
        "eta" => cfg.eta = v,
        "kappa" => cfg.kappa = v,
        "angle_scale_deg" => cfg.angle_scale_deg = v,
        "p_ceiling" => cfg.p_ceiling = v,
        "xi_leak_steps" => cfg.xi_leak_steps = v,
        "innovation_max_deg" => cfg.innovation_max_deg = v,
        "gain_max_v_per_deg" => cfg.gain_max_v_per_deg = v,
        // Scale all of Q, or all of P_0.
        "q_scale" => {
            cfg.q_a *= v;
            cfg.q_b *= v;
            cfg.q_xi *= v;
        }
        "p0_scale" => {
            cfg.p0_a *= v;
            cfg.p0_b *= v;
            cfg.p0_xi *= v;
        }
        // The rate neurons' gain k in tanh(k (theta_d - theta_d_prev)), 1/deg.
        "rate_sharp" | "rate_soft" => {
            let j = if k == "rate_sharp" {
                HIDDEN - 2
            } else {
                HIDDEN - 1
            };
            cfg.initial_a[0][j] = v;
            cfg.initial_a[1][j] = -v;
        }
        other => panic!("unknown field {other}"),
    }
}

/// Open loop, all axes at once: a staircase of commands up and down (settled angle per
/// command: the static map and its hysteresis), then a small step at mid range (the
/// response's lag and resonance).
fn probe(rig: &Rig) {
    let n = rig.joints.len();
    let mut plant = Plant::new(rig).expect("plant");
    let mut readings = [JointReading::default(); MAX_JOINTS];
    let mut effort = [0.0; MAX_JOINTS];
    let mut hold = |plant: &mut Plant, v: f64, ms: usize, trace: bool| {
        for k in 0..ms {
            for e in effort.iter_mut().take(n) {
                *e = v * 60_000.0;
            }
            plant.step(DT_S, &effort);
            if trace && k % 10 == 0 {
                plant.read(&mut readings);
                let q: Vec<String> = (0..n)
                    .map(|j| format!("{:7.3}", readings[j].q_rad.to_degrees()))
                    .collect();
                println!("  t {:5} ms  {}", k, q.join(" "));
            }
        }
        plant.read(&mut readings);
        (0..n)
            .map(|j| readings[j].q_rad.to_degrees())
            .collect::<Vec<_>>()
    };
    let volts: Vec<f64> = (0..=20).map(|i| i as f64 * 0.5).collect();
    for &v in volts.iter().chain(volts.iter().rev()) {
        let q = hold(&mut plant, v, 4000, false);
        println!(
            "u {v:5.2} V  q {:?}",
            q.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>()
        );
    }
    hold(&mut plant, 3.0, 5000, false);
    println!("step 3.0 -> 3.3 V:");
    hold(&mut plant, 3.3, 600, true);
}

fn main() {
    if std::env::args().any(|a| a == "--probe") {
        let rig = Rig::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml"),
            &[],
        )
        .expect("rig");
        probe(&rig);
        return;
    }
    let mut rig_path: PathBuf =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    let mut only: Vec<String> = Vec::new();
    let mut trajs: Vec<String> = Vec::new();
    let mut laws = vec![LawName::Pid, LawName::Ann, LawName::NoXi];
    let mut periods = 5;
    let mut robust = AnnUkfConfig::rig_default(true);
    let mut trace_every = None;
    let mut threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = || args.next().expect("option value");
        match arg.as_str() {
            "--rig" => rig_path = value().into(),
            "--only" => only.push(value()),
            "--traj" => trajs.push(value()),
            "--laws" => laws = value().split(',').map(LawName::parse).collect(),
            "--periods" => periods = value().parse().expect("periods"),
            "--set" => set_field(&mut robust, &value()),
            "--threads" => threads = value().parse().expect("threads"),
            "--trace" => trace_every = Some(value().parse().expect("steps")),
            other => panic!("unknown option {other}"),
        }
    }
    let base = Rig::load(&rig_path, &[]).expect("rig file");
    let n = base.joints.len();
    let mut jobs = Vec::new();
    for scenario in scenarios(&base) {
        if !only.is_empty() && !only.iter().any(|o| scenario.name.contains(o.as_str())) {
            continue;
        }
        let rig = Rig::load(&rig_path, &scenario.overrides).expect("overrides");
        for case in cases() {
            if !trajs.is_empty() && !trajs.iter().any(|o| case.name.contains(o.as_str())) {
                continue;
            }
            for &law in &laws {
                jobs.push((scenario.name.clone(), rig.clone(), case, law));
            }
        }
    }
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; jobs.len()]);
    let next = Mutex::new(0usize);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut next = next.lock().unwrap();
                        let i = *next;
                        *next += 1;
                        i
                    };
                    let Some((_, rig, case, law)) = jobs.get(i) else {
                        break;
                    };
                    let outcome = run(rig, *law, case, periods, &robust, trace_every);
                    results.lock().unwrap()[i] = Some(outcome);
                }
            });
        }
    });
    let results: Vec<Outcome> = results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|o| o.expect("ran"))
        .collect();

    println!("robust config: {robust:?}");
    let axes: Vec<&str> = base.joints.iter().map(|j| j.name.as_str()).collect();
    let mut failures = Vec::new();
    let mut summary = Vec::new();
    let mut last_header = String::new();
    let find = |scenario: &str, case: &str, law: LawName| {
        jobs.iter()
            .position(|(s, _, c, l)| s == scenario && c.name == case && *l == law)
            .map(|i| &results[i])
    };
    for (i, (scenario, _, case, law)) in jobs.iter().enumerate() {
        let header = format!("== {scenario} / {} ==", case.name);
        if header != last_header {
            println!("\n{header}");
            println!(
                "{:<11} {:<18} {:>7} {:>7} {:>7} {:>7} {:>7} | {:>7} {:>8} {:>7}",
                "law", "axis", "p1", "p2", "p3", "p4", "p5", "p3-5", "max|e|>2", "os1"
            );
            last_header = header;
        }
        let o = &results[i];
        for (j, axis) in axes.iter().enumerate().take(n) {
            let per: Vec<String> = o.rmse.iter().map(|r| format!("{:7.3}", r[j])).collect();
            println!(
                "{:<11} {:<18} {} | {:7.3} {:8.3} {:7.3}{}",
                law.label(),
                axis,
                per.join(" "),
                o.rmse_late[j],
                o.max_after_2[j],
                o.overshoot_1[j],
                if j == 0 {
                    format!(
                        "   [{:.1} us/step{}{}]",
                        o.law_us_per_step,
                        if o.fault { ", FAULT" } else { "" },
                        if o.resets > 0 {
                            format!(", {} P resets", o.resets)
                        } else {
                            String::new()
                        }
                    )
                } else {
                    String::new()
                }
            );
        }
        // The checks, once per scenario and case, after the last law.
        if *law == *laws.last().unwrap() {
            let (Some(pid), Some(ann)) = (
                find(scenario, case.name, LawName::Pid),
                find(scenario, case.name, LawName::Ann),
            ) else {
                continue;
            };
            let noxi = find(scenario, case.name, LawName::NoXi);
            let ratio = (0..n)
                .map(|j| ann.rmse_late[j] / pid.rmse_late[j])
                .fold(0.0, f64::max);
            let worst = ann.max_after_2[..n].iter().copied().fold(0.0, f64::max);
            let os = ann.overshoot_1[..n].iter().copied().fold(0.0, f64::max);
            let os_noxi = noxi.map_or(f64::NAN, |o| {
                (0..n)
                    .map(|j| o.overshoot_1[j] - ann.overshoot_1[j])
                    .fold(f64::INFINITY, f64::min)
            });
            summary.push(format!(
                "{:<18} {:<17} ann/pid p3-5 max {:5.3}  max|e|>2 {:6.3}  os1 {:6.3}  noxi-xi os1 min {:+6.3}",
                scenario, case.name, ratio, worst, os, os_noxi
            ));
            for (j, axis) in axes.iter().enumerate().take(n) {
                let tag = format!("{scenario} / {} / {axis}", case.name);
                if ann.fault {
                    failures.push(format!("{tag}: ann-ukf fault"));
                }
                if ann.rmse_late[j].is_nan() || ann.rmse_late[j] > 0.5 * pid.rmse_late[j] {
                    failures.push(format!(
                        "{tag}: ann-ukf RMSE p3-5 {:.3} > pid/2 {:.3}",
                        ann.rmse_late[j],
                        0.5 * pid.rmse_late[j]
                    ));
                }
                if case.frequency_hz > 0.075
                    && (ann.max_after_2[j].is_nan() || ann.max_after_2[j] > 1.0)
                {
                    failures.push(format!(
                        "{tag}: ann-ukf |e| after period 2 = {:.3} > 1 deg",
                        ann.max_after_2[j]
                    ));
                }
                if let Some(noxi) = noxi
                    && noxi.overshoot_1[j].partial_cmp(&ann.overshoot_1[j])
                        != Some(std::cmp::Ordering::Greater)
                {
                    failures.push(format!(
                        "{tag}: no-xi overshoot {:.3} <= with xi {:.3}",
                        noxi.overshoot_1[j], ann.overshoot_1[j]
                    ));
                }
            }
        }
    }
    println!();
    for line in &summary {
        println!("{line}");
    }
    println!();
    if failures.is_empty() {
        println!("all checks pass");
    } else {
        println!("{} checks fail:", failures.len());
        for f in &failures {
            println!("  {f}");
        }
    }
}

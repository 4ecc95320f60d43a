//! `impedance-aan` (`exo_control::impedance`, 002_c170167d71e28068.txt eq. (4)-(11)) against
//! numbers worked by hand on `gait-2dof-pam`, with the paper's published hip network.
//!
//! The hip at 10 deg, at rest: the published network asks
//! `M_NN(10 deg, 0, 0) = 4.516611` N m. The pair's levers there (R 30 mm, r 350 mm,
//! alpha + gamma = 90 deg) are `+0.0298811` m (flexor, phi = 80 deg) and `-0.0290108` m
//! (extensor, phi = 100 deg), so load cells reading 500 N and 400 N give
//! `M_PAM = 3.336252` N m, and the person's torque is `M_HM = 1.180359` N m (eq. 4).

use std::path::Path;

use exo_control::{ControlLaw, ImpedanceLaw, LawInput, LawOutput, Repetition, build_law};
use exo_rig::{LawKind, Rig, TorqueNetWeights};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const M_HM: f64 = 1.180_359;
const LEVERS: [f64; 2] = [0.029_881_12, -0.029_010_77];
const P0_PA: f64 = 250e3;
const K1: f64 = 3.70e-2; // N/m per Pa: the rig file's 3.70 N/mm per 100 kPa

/// The gait rig with the published hip and knee networks, without its declared model (so
/// without the tracking's feed-forward, tested on its own below).
fn gait(sets: &[&str]) -> Rig {
    let mut rig = gait_with_model(sets);
    rig.model = None;
    rig
}

/// The gait rig with the published networks and its declared model.
fn gait_with_model(sets: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let mut rig = Rig::load(&path, &sets).expect("gait-2dof-pam.toml");
    for (joint, published) in rig.joints.iter_mut().zip([
        TorqueNetWeights::PUBLISHED_HIP,
        TorqueNetWeights::PUBLISHED_KNEE,
    ]) {
        let impedance = joint.impedance.as_mut().expect("[joints.impedance]");
        impedance.torque_net.weights = published;
    }
    rig
}

/// The hip at 10 deg at rest with load cells at `forces`, its reference there moving at
/// `dq_ref`; the knee at 45 deg, its muscles balanced.
fn input(forces: [f64; 2], dq_ref: f64) -> LawInput {
    let mut input = LawInput::new(2, 0.005);
    input.state[0].q_rad = 10f64.to_radians();
    input.state[0].muscle_force_n = forces;
    input.reference[0].q_rad = 10f64.to_radians();
    input.reference[0].dq_rad_s = dq_ref;
    input.state[1].q_rad = 45f64.to_radians();
    input.state[1].muscle_force_n = [300.0, 300.0];
    input.reference[1].q_rad = 45f64.to_radians();
    input
}

/// `seconds` of steps at `input` after a reset with no effort applied; the last output.
fn settle(law: &mut ImpedanceLaw, input: &LawInput, seconds: f64) -> LawOutput {
    let mut out = LawOutput::default();
    law.reset(input, &out);
    for _ in 0..(seconds / input.dt_s) as usize {
        law.step(input, &mut out);
    }
    out
}

#[test]
fn the_persons_torque_lowers_the_nominal_pressure_while_it_helps() {
    let rig = gait(&[]);
    let mut law = ImpedanceLaw::new(&rig).expect("runs on the gait rig");

    // Moving towards +q, the person pushes that way: help of 1.180359 N m lowers P0 by
    // K_u M = 20 kPa/(N m) * 1.180359 = 23.607 kPa, to 226.393 kPa.
    let helping = input([500.0, 400.0], 0.5);
    let out = settle(&mut law, &helping, 10.0);
    let report = law.report(0);
    assert!((report.human_torque_nm - M_HM).abs() < 1e-5, "{report:?}");
    let p0 = out.nominal_pressure_pa[0].expect("the law sets P0");
    assert!((p0 - (P0_PA - 20e3 * M_HM)).abs() < 0.5, "P0 {p0}");
    assert!((law.nominal_pressure_pa(0) - p0).abs() < 1e-9);
    // Compliance 1 / (K_1 P0 (l_f^2 + l_e^2)) at dP = 0: K_0 is 0 for the simulated muscle.
    let lever_sq = LEVERS[0] * LEVERS[0] + LEVERS[1] * LEVERS[1];
    let compliance = 1.0 / (K1 * p0 * lever_sq);
    assert!(
        (report.compliance_rad_per_nm - compliance).abs() < 1e-6 * compliance,
        "{} vs {compliance}",
        report.compliance_rad_per_nm
    );
    // The knee's balanced pair makes no torque at its neutral 45 deg: no help there, P0
    // stays at the initial pressure.
    assert_eq!(out.nominal_pressure_pa[1], Some(P0_PA));

    // The same push against a motion towards -q hinders: P0 goes back to the initial,
    // stiffest pressure, and the compliance falls with it.
    let hindering = input([500.0, 400.0], -0.5);
    let out = settle(&mut law, &hindering, 10.0);
    assert_eq!(out.nominal_pressure_pa[0], Some(P0_PA));
    assert!(law.report(0).compliance_rad_per_nm < compliance);
}

#[test]
fn the_nominal_pressure_stays_between_its_bounds_and_so_does_the_difference() {
    let rig = gait(&[]);
    let mut law = ImpedanceLaw::new(&rig).expect("runs");
    // The muscles pull hard towards -q while the reference moves towards +q: the person
    // pushes with 4.5166 + 800 * 0.0290108 = 27.725 N m, asking P0 down by 554 kPa. The
    // rule stops at min_nominal_mpa = 0.1 MPa.
    let strong = input([0.0, 800.0], 0.5);
    let out = settle(&mut law, &strong, 10.0);
    assert!((out.nominal_pressure_pa[0].unwrap() - 100e3).abs() < 1e-6);
    // A large tracking error asks more dP than P0 leaves the extensor: clamped to
    // +/- P0 = 100 kPa, so that both muscles keep a pressure of 0 to 0.5 MPa.
    let mut far = strong;
    far.reference[0].q_rad = 40f64.to_radians();
    let mut out = out;
    law.step(&far, &mut out);
    assert!((out.effort[0] - 100e3).abs() < 1e-6, "{}", out.effort[0]);
}

#[test]
fn without_gain_it_is_the_pid_at_the_initial_stiffness() {
    let rig = gait(&["joints[hip].impedance.ku_kpa_per_nm=0"]);
    let mut law = ImpedanceLaw::new(&rig).expect("runs");
    let mut pid = build_law(LawKind::Pid, &rig).expect("pid");
    let mut x = input([500.0, 400.0], 0.5);
    x.reference[0].q_rad = 12f64.to_radians();
    let (mut a, mut b) = (LawOutput::default(), LawOutput::default());
    law.reset(&x, &a);
    pid.reset(&x, &b);
    for _ in 0..400 {
        law.step(&x, &mut a);
        pid.step(&x, &mut b);
        assert_eq!(a.effort[0], b.effort[0]);
        assert_eq!(a.nominal_pressure_pa[0], Some(P0_PA));
    }
}

/// The learnt feed-forward (`learning_gain` 1.2, `learning_lead_ms` 180 on the hip, kp
/// 130 kPa/rad): the hip held 1 deg short of a reference that repeats every second. A
/// cycle's error goes to the places 180 ms = 36 cycles earlier (+-5, weights summing to 1),
/// so place 100 is taught by cycles 131-141 and reads, the next period (cycle 300),
/// 1.2 * 130e3 * 1 deg = 2722.7 Pa more than the same law without learning. Without a
/// repetition nothing is learnt.
#[test]
fn a_periodic_error_is_learnt_and_fed_forward_the_next_period() {
    let learning = gait(&[]);
    let without = gait(&[
        "joints[hip].impedance.learning_gain=0",
        "joints[knee].impedance.learning_gain=0",
    ]);
    for periodic in [true, false] {
        let mut a = ImpedanceLaw::new(&learning).expect("runs");
        let mut b = ImpedanceLaw::new(&without).expect("runs");
        let mut x = input([500.0, 400.0], 0.0);
        x.reference[0].q_rad = 11f64.to_radians();
        let (mut out_a, mut out_b) = (LawOutput::default(), LawOutput::default());
        a.reset(&x, &out_a);
        b.reset(&x, &out_b);
        for cycle in 0..=300 {
            let t_s = cycle as f64 * x.dt_s;
            x.reference[0].repetition = Repetition::at(t_s, 1.0).filter(|_| periodic);
            a.step(&x, &mut out_a);
            b.step(&x, &mut out_b);
        }
        let learnt = out_a.effort[0] - out_b.effort[0];
        let expected = if periodic {
            1.2 * 130e3 * 1f64.to_radians()
        } else {
            0.0
        };
        assert!((learnt - expected).abs() < 1e-6, "{learnt} vs {expected}");
        // The knee has no error: nothing learnt there.
        assert_eq!(out_a.effort[1], out_b.effort[1]);
    }
}

#[test]
fn reset_is_bumpless_and_steps_allocate_nothing() {
    assert!(counter_works());
    let rig = gait(&[]);
    let mut law = build_law(LawKind::ImpedanceAan, &rig).expect("runs");
    let x = input([500.0, 400.0], 0.5);
    let mut out = LawOutput::default();
    out.effort[0] = 12e3;
    law.reset(&x, &out);
    // Zero error: the first step gives the effort applied, P0 the initial pressure (the
    // rule engages over 0.5 s).
    law.step(&x, &mut out);
    assert!((out.effort[0] - 12e3).abs() < 1e-6, "{}", out.effort[0]);
    let p0 = out.nominal_pressure_pa[0].unwrap();
    assert!(P0_PA - p0 < 500.0, "{p0}");
    // Learning on a periodic reference allocates nothing either.
    let mut x = x;
    let allocations = allocations_during(|| {
        for cycle in 0..1000 {
            x.reference[0].repetition = Repetition::at(cycle as f64 * x.dt_s, 0.5);
            law.step(&x, &mut out);
        }
    });
    assert_eq!(allocations, 0);
    assert_eq!(
        exo_control::law_params(LawKind::ImpedanceAan)
            .iter()
            .map(|p| p.name)
            .collect::<Vec<_>>(),
        [
            "kp",
            "ki",
            "kd",
            "derivative_cutoff_hz",
            "bias",
            "ku",
            "min_nominal",
            "learning_gain"
        ]
    );
}

#[test]
fn the_declared_model_feeds_the_reference_forward() {
    // Hip reference at 10 deg, knee at 45 deg, both still: the model asks the gravity
    // torque (1.48 kg m of thigh and knee, 0.418 kg m of shank, 002 Table 1),
    // (3 * 0.2 + 2.2 * 0.4) * 9.81 * sin 10 deg + 2.2 * 0.19 * 9.81 * sin 55 deg
    // = 2.52120 + 3.35891 = 5.88011 N m at the hip. Its pair's map at 10 deg: spring
    // -2.28 N m, 1.4678e-4 N m/Pa, so dP = (5.88011 + 2.28) / 1.4678e-4 = 55.594 kPa.
    let with = gait_with_model(&["joints[hip].impedance.ku_kpa_per_nm=0"]);
    let without = gait(&["joints[hip].impedance.ku_kpa_per_nm=0"]);
    let mut x = input([500.0, 400.0], 0.0);
    x.reference[1].q_rad = 45f64.to_radians();
    let (mut a, mut b) = (LawOutput::default(), LawOutput::default());
    let mut law = ImpedanceLaw::new(&with).expect("runs");
    let mut pid = ImpedanceLaw::new(&without).expect("runs");
    law.reset(&x, &a);
    pid.reset(&x, &b);
    // Bumpless: the first step continues from the effort applied (0), the PID's integral
    // taking the feed-forward's first value.
    law.step(&x, &mut a);
    pid.step(&x, &mut b);
    assert!(
        (a.effort[0] - b.effort[0]).abs() < 1e-6,
        "{} vs {}",
        a.effort[0],
        b.effort[0]
    );
    // After a reset that starts the PID from the feed-forward, the difference is it.
    let mut applied = LawOutput::default();
    applied.effort[0] = 55_594.0;
    law.reset(&x, &applied);
    pid.reset(&x, &LawOutput::default());
    law.step(&x, &mut a);
    pid.step(&x, &mut b);
    let ff = a.effort[0] - b.effort[0];
    assert!((ff - 55_594.0).abs() < 60.0, "feed-forward {ff} Pa");
}

#[test]
fn it_refuses_a_rig_without_what_it_needs_and_names_it() {
    let mut rig = gait(&[]);
    rig.joints[1].load_cells = None;
    assert!(ImpedanceLaw::new(&rig).is_none());
    let why = LawKind::ImpedanceAan.unmet_need(&rig).expect("refused");
    assert!(
        why.contains("load cells on the muscles")
            && why.contains("joint 'knee'")
            && why.contains("[joints.load_cells]"),
        "{why}"
    );
    let mut rig = gait(&[]);
    rig.joints[0].pair_geometry = None;
    let why = LawKind::ImpedanceAan.unmet_need(&rig).expect("refused");
    assert!(
        why.contains("joint 'hip'") && why.contains("[joints.pair_geometry]"),
        "{why}"
    );
    // A rig of single muscles has no pair to make compliant.
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    let single = Rig::load(&path, &[]).expect("rig");
    let why = LawKind::ImpedanceAan.unmet_need(&single).expect("refused");
    assert!(why.contains("an antagonistic muscle pair"), "{why}");
}

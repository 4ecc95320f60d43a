//! The weight-support laws (`exo_control::weight_support`, 003_52d394c4a6614df2.txt
//! eq. (7)-(12)) against numbers worked by hand on `able-elbow`: at `q = 0` the forearm is
//! horizontal, so `sin(q + 90 deg + phi) / cos(phi) = 1` and the weight model asks
//! `tau_w = l m_eq g = 0.165 * 1.93 * 9.81 = 3.1239945` N m; the robot's own link needs
//! `G(0) = 0.9 * 9.81 * 0.110 = 0.971190` N m. PI: `kp = 0.5`, `ki = 1/s`.

use std::path::Path;

use exo_control::{ControlLaw, LawInput, LawOutput, WeightSupportLaw, build_law, law_available};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const TAU_W: f64 = 0.165 * 1.93 * 9.81;
const G_ROBOT: f64 = 0.9 * 9.81 * 0.110;

fn able(extra: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/able-elbow.toml");
    let mut sets: Vec<String> = [
        "joints[elbow].weight_support.ff_theoretical=0.2",
        "joints[elbow].weight_support.ff_theoretical_nm=-0.5",
        "joints[elbow].weight_support.ff_position_nm_per_deg=-0.01",
        "joints[elbow].weight_support.ff_position_nm=0.1",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    Rig::load(&path, &sets).expect("able-elbow.toml")
}

/// The forearm at `q_rad` at rest, the cuff reporting the person's push `push_nm`.
fn input(q_rad: f64, push_nm: f64) -> LawInput {
    let mut input = LawInput::new(1, 0.001);
    input.state[0].q_rad = q_rad;
    input.state[0].interaction_nm = push_nm;
    input
}

#[test]
fn the_commands_by_hand() {
    let rig = able(&[]);
    // The support given is 3.0 N m (the person pushes -3.0 N m on the cuff): e = 0.1239945.
    let state = input(0.0, -3.0);
    let e = TAU_W - 3.0;
    let law = WeightSupportLaw::new(LawKind::WeightSupportBc, &rig).expect("runs");
    assert!((law.target_nm(0, 0.0) - TAU_W).abs() < 1e-12);
    // Reset with the law's own command applied (no bumpless offset), the first step gives
    // that command: G(0) + kp e + feed-forward.
    for (kind, feed_forward) in [
        (LawKind::Transparent, 0.0),
        (LawKind::WeightSupportBc, 0.0),
        (LawKind::WeightSupportFftf, 0.2 * TAU_W - 0.5),
        (LawKind::WeightSupportFfcm, 0.2 * TAU_W - 0.5 + 0.1),
    ] {
        let error = if kind == LawKind::Transparent {
            -3.0
        } else {
            e
        };
        let own = G_ROBOT + 0.5 * error + feed_forward;
        let mut law = WeightSupportLaw::new(kind, &rig).expect("runs");
        let mut out = LawOutput::default();
        out.effort[0] = own;
        law.reset(&state, &out);
        law.step(&state, &mut out);
        assert!(
            (out.effort[0] - own).abs() < 1e-9,
            "{kind:?}: {} vs {own}",
            out.effort[0]
        );
        assert!((law.error_nm()[0] - error).abs() < 1e-12, "{kind:?}");
        // The next step adds the integral, ki e dt.
        law.step(&state, &mut out);
        let expected = own + 1.0 * error * 0.001;
        assert!(
            (out.effort[0] - expected).abs() < 1e-9,
            "{kind:?}: {}",
            out.effort[0]
        );
    }
    // FFCM's angle term at q = 30 deg: -0.01 N m/deg * 30 = -0.3 N m on top of FFTF's.
    let q = 30f64.to_radians();
    let state = input(q, -3.0);
    let mut commands = Vec::new();
    for kind in [LawKind::WeightSupportFftf, LawKind::WeightSupportFfcm] {
        let mut law = WeightSupportLaw::new(kind, &rig).expect("runs");
        let mut out = LawOutput::default();
        law.reset(&state, &out);
        for _ in 0..2000 {
            law.step(&state, &mut out);
        }
        commands.push((law.error_nm()[0], out.effort[0]));
    }
    // Same error history in both (the error does not depend on the command here), so the
    // commands differ by the angle term alone: -0.3 + 0.1 N m.
    assert_eq!(commands[0].0, commands[1].0);
    assert!(
        (commands[1].1 - commands[0].1 - (-0.3 + 0.1)).abs() < 1e-9,
        "{commands:?}"
    );
}

#[test]
fn alpha_scales_the_support_and_zero_is_transparent() {
    let half = able(&["joints[elbow].weight_support.alpha=0.5"]);
    let law = WeightSupportLaw::new(LawKind::WeightSupportFfcm, &half).expect("runs");
    assert!((law.target_nm(0, 0.0) - 0.5 * TAU_W).abs() < 1e-12);
    let mut law = build_law(LawKind::WeightSupportFfcm, &able(&[])).expect("runs");
    let alpha = exo_control::law_params(LawKind::WeightSupportFfcm)
        .iter()
        .position(|p| p.name == "alpha")
        .expect("an alpha parameter");
    law.set_param(0, alpha, 0.0);
    let mut transparent = build_law(LawKind::Transparent, &able(&[])).expect("runs");
    let state = input(0.3, -2.5);
    let (mut a, mut b) = (LawOutput::default(), LawOutput::default());
    law.reset(&state, &a);
    transparent.reset(&state, &b);
    for _ in 0..100 {
        law.step(&state, &mut a);
        transparent.step(&state, &mut b);
        assert_eq!(a.effort[0], b.effort[0]);
    }
}

#[test]
fn a_cuff_sensor_that_lies_faults_the_law_and_steps_allocate_nothing() {
    assert!(counter_works());
    let rig = able(&[]);
    for kind in [
        LawKind::Transparent,
        LawKind::WeightSupportBc,
        LawKind::WeightSupportFftf,
        LawKind::WeightSupportFfcm,
    ] {
        let mut law = build_law(kind, &rig).expect("runs");
        let mut out = LawOutput::default();
        let good = input(0.2, -3.0);
        law.reset(&good, &out);
        let allocations = allocations_during(|| law.step(&good, &mut out));
        assert_eq!(allocations, 0, "{kind:?}");
        let kept = out.effort[0];
        law.step(&input(0.2, f64::NAN), &mut out);
        assert!(law.fault(), "{kind:?}");
        assert_eq!(law.fault_joint(), Some(0));
        assert_eq!(
            out.effort[0], kept,
            "{kind:?}: a faulted step writes nothing"
        );
    }
}

#[test]
fn the_laws_refuse_a_rig_without_what_they_need_and_say_which() {
    let full = able(&[]);
    for kind in [LawKind::Transparent, LawKind::WeightSupportFfcm] {
        assert!(law_available(kind, &full));
        let mut no_cuff = full.clone();
        no_cuff.joints[0].cuff_sensor = None;
        let why = kind.unmet_need(&no_cuff).expect("refused");
        assert!(
            why.contains("joint 'elbow'") && why.contains("[joints.cuff_sensor]"),
            "{why}"
        );
        let mut no_model = full.clone();
        no_model.joints[0].weight_support = None;
        let why = kind.unmet_need(&no_model).expect("refused");
        assert!(why.contains("[joints.weight_support]"), "{why}");
        assert!(build_law(kind, &no_model).is_none());
    }
}

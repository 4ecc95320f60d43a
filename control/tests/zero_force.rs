//! The zero-force laws (`exo_control::zero_force`, 001_39357a64c1087311.txt eq. (14)-(21))
//! against numbers worked by hand, on the one-link rod of `common/rod.toml` with a joint
//! torque sensor: `g0(q) = 10 cos q` N m, `M = 0.6` kg m^2, and a model viscous friction of
//! 0.2 N m s/rad (no Coulomb). The outer loop is `kp = 5`, `ki = 0`, `kd = 0.005 s`.

use std::path::Path;

use exo_control::{ControlLaw, LawInput, LawOutput, ZeroForceLaw, build_law, law_available};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const DT_S: f64 = 0.001;
const M: f64 = 0.6;
const VISCOUS: f64 = 0.2;

fn g0(q: f64) -> f64 {
    10.0 * q.cos()
}

fn rod_with_sensor(extra: &[&str]) -> Rig {
    let text = include_str!("common/rod.toml")
        .replace(
            "[joints.pid]",
            "[joints.torque_sensor]\nnm_per_count = 0.001\n\
             [joints.zero_force]\nkp = 5.0\nki_per_s = 0.0\nkd_s = 0.005\n[joints.pid]",
        )
        .replace(
            "torque_per_effort = 1.0",
            "torque_per_effort = 1.0\nviscous_nm_s_per_rad = 0.2",
        );
    let overrides: Vec<String> = extra.iter().map(|o| o.to_string()).collect();
    Rig::parse_str(&text, Path::new("zero-force-rod.toml"), &overrides).expect("rod rig")
}

fn law(kind: LawKind, rig: &Rig) -> ZeroForceLaw {
    ZeroForceLaw::new(kind, rig).expect("the rod has a model, a drive and a sensor")
}

fn input(q: f64, dq: f64, torque: f64) -> LawInput {
    let mut input = LawInput::new(1, DT_S);
    input.state[0].q_rad = q;
    input.state[0].dq_rad_s = dq;
    input.state[0].torque_nm = torque;
    input
}

#[test]
fn a_steady_push_is_assisted_kp_times_over_the_gravity_feed_forward() {
    let rig = rod_with_sensor(&[]);
    let mut zf = law(LawKind::ZeroForcePid, &rig);
    let q = 0.5;
    // At rest the sensor carries the link's weight: no interaction, the law holds g0.
    let rest = input(q, 0.0, g0(q));
    let mut out = LawOutput::default();
    out.effort[0] = g0(q);
    zf.reset(&rest, &out);
    zf.step(&rest, &mut out);
    assert!((out.effort[0] - g0(q)).abs() < 1e-12, "{}", out.effort[0]);
    assert!(zf.interaction_nm()[0].abs() < 1e-12);
    // The person pushes +1.5 N m: the sensor shows 1.5 N m less than the weight. Once the
    // 20 Hz filter has settled and the outer loop is engaged (0.5 s time constant; 10 s),
    // e = 1.5 and tau = g0 + 5 * 1.5.
    let push = input(q, 0.0, g0(q) - 1.5);
    for _ in 0..10_000 {
        zf.step(&push, &mut out);
    }
    assert!(
        (zf.interaction_nm()[0] - 1.5).abs() < 1e-9,
        "{:?}",
        zf.interaction_nm()
    );
    // Published as the law's estimate of the person's torque (`exoctl status`: `human`).
    assert!((zf.report(0).human_torque_nm - 1.5).abs() < 1e-9);
    assert!(
        (out.effort[0] - (g0(q) + 7.5)).abs() < 1e-6,
        "{}",
        out.effort[0]
    );
    // The drive's limit (50 N m) bounds the command.
    let shove = input(q, 0.0, g0(q) - 30.0);
    for _ in 0..2000 {
        zf.step(&shove, &mut out);
    }
    assert_eq!(out.effort[0], 50.0);
}

#[test]
fn the_robot_s_own_acceleration_is_not_taken_for_the_person() {
    // The link accelerates at 2 rad/s^2 from rest with no person: the sensor shows what that
    // takes, M a + g0(q) + b dq. The estimate stays at zero (the inertia term and the common
    // filter); without the inertia term it would be -M a = -1.2 N m.
    let rig = rod_with_sensor(&[]);
    let mut zf = law(LawKind::ZeroForcePid, &rig);
    let (q0, a) = (0.2, 2.0);
    let mut out = LawOutput::default();
    out.effort[0] = g0(q0);
    zf.reset(&input(q0, 0.0, g0(q0)), &out);
    let mut worst = 0.0f64;
    for k in 1..=500 {
        let t = k as f64 * DT_S;
        let (q, dq) = (q0 + 0.5 * a * t * t, a * t);
        zf.step(&input(q, dq, M * a + g0(q) + VISCOUS * dq), &mut out);
        worst = worst.max(zf.interaction_nm()[0].abs());
    }
    println!("largest interaction estimate during the acceleration: {worst:.2e} N m");
    // The largest is the start: the encoder's first interval holds half a step of the
    // acceleration (a/2 in its second difference) while the sensor shows all of it, an
    // impulse of M a / 2 = 0.6 N m through the filter, whose impulse peak is
    // (w dt)^2 / (w dt e) = 0.046 at 20 Hz: 0.028 N m.
    assert!(worst < 0.03, "{worst}");
    assert!(
        zf.interaction_nm()[0].abs() < 1e-3,
        "{:?}",
        zf.interaction_nm()
    );
}

#[test]
fn fuzzy_gains_rise_with_a_growing_push_in_either_direction() {
    let rig = rod_with_sensor(&[]);
    let q = 0.5;
    let mut kp_after = Vec::new();
    for sign in [1.0, -1.0] {
        let mut zf = law(LawKind::FuzzyZeroForce, &rig);
        let mut out = LawOutput::default();
        zf.reset(&input(q, 0.0, g0(q)), &out);
        // A push growing at 8 N m/s for 0.5 s: e about 3.6 N m (PS-PM), ec about 8 N m/s
        // (PS) in magnitude; read on the push's magnitude that is (NM..NS, NS), whose rules
        // are PM and PS: kp rises above its 5.
        for k in 1..=500 {
            let push = sign * 8.0 * k as f64 * DT_S;
            zf.step(&input(q, 0.0, g0(q) - push), &mut out);
        }
        let [kp, ki, kd] = zf.gains_now(0);
        assert!(kp > 5.0 * (1.0 + 0.6 / 3.0) - 1e-9, "sign {sign}: kp {kp}");
        assert_eq!(ki, 0.0, "ki0 = 0 stays 0");
        assert!(kd > 0.005, "sign {sign}: kd {kd}");
        kp_after.push(kp);
    }
    assert_eq!(
        kp_after[0], kp_after[1],
        "the same push either way gets the same gain"
    );
    // The fixed-gain law keeps kp = 5.
    let mut zf = law(LawKind::ZeroForcePid, &rig);
    let mut out = LawOutput::default();
    zf.reset(&input(q, 0.0, g0(q)), &out);
    zf.step(&input(q, 0.0, g0(q) - 2.0), &mut out);
    assert_eq!(zf.gains_now(0), [5.0, 0.0, 0.005]);
}

#[test]
fn a_torque_sensor_that_lies_faults_the_law() {
    let rig = rod_with_sensor(&[]);
    for kind in [LawKind::ZeroForcePid, LawKind::FuzzyZeroForce] {
        let mut zf = law(kind, &rig);
        let mut out = LawOutput::default();
        zf.reset(&input(0.3, 0.0, g0(0.3)), &out);
        out.effort[0] = 1.25;
        zf.step(&input(0.3, 0.0, f64::NAN), &mut out);
        assert!(zf.fault(), "{kind:?}");
        assert_eq!(zf.fault_joint(), Some(0));
        assert_eq!(
            out.effort[0], 1.25,
            "{kind:?}: a faulted step writes nothing"
        );
    }
}

#[test]
fn a_reset_is_bumpless_and_a_step_allocates_nothing() {
    assert!(counter_works());
    let rig = rod_with_sensor(&[]);
    for kind in [LawKind::ZeroForcePid, LawKind::FuzzyZeroForce] {
        let mut zf = build_law(kind, &rig).expect("available");
        let state = input(0.4, 0.0, g0(0.4) - 0.7);
        let mut out = LawOutput::default();
        out.effort[0] = 3.0;
        zf.reset(&state, &out);
        let allocations = allocations_during(|| zf.step(&state, &mut out));
        assert_eq!(allocations, 0, "{kind:?}");
        assert!(
            (out.effort[0] - 3.0).abs() < 0.05,
            "{kind:?}: {}",
            out.effort[0]
        );
    }
}

#[test]
fn the_laws_refuse_a_rig_without_the_sensor_they_need_and_say_which() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-5dof-torque.toml");
    let full = Rig::load(&path, &[]).expect("rig file");
    for kind in [LawKind::ZeroForcePid, LawKind::FuzzyZeroForce] {
        assert!(law_available(kind, &full), "{kind:?}");
        let mut missing = full.clone();
        missing.joints[3].torque_sensor = None;
        let why = kind.unmet_need(&missing).expect("refused");
        assert!(
            why.contains("joint 'elbow'") && why.contains("[joints.torque_sensor]"),
            "{why}"
        );
        assert!(!law_available(kind, &missing));
        assert!(build_law(kind, &missing).is_none());
        let mut no_model = full.clone();
        no_model.model = None;
        let why = kind.unmet_need(&no_model).expect("refused");
        assert!(why.contains("[model]"), "{why}");
    }
    // A pneumatic rig has neither torque drives nor torque sensors.
    let pam = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml");
    let pam = Rig::load(&pam, &[]).expect("rig file");
    let why = LawKind::FuzzyZeroForce.unmet_need(&pam).expect("refused");
    assert!(
        why.contains("torque sensor") && why.contains("joint 'ankle'"),
        "{why}"
    );
    // The first need in full, then everything else the file lacks, by section, so that one
    // edit can add it all.
    assert!(
        why.ends_with(
            "; it also lacks [joints.actuator] kind = \"torque_drive\" on ankle, knee, hip; \
             [joints.torque_sensor] on knee, hip"
        ),
        "{why}"
    );
}

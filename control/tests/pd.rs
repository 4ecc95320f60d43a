//! The PD family (`exo_control::pd`, 004_1d319cf167602594.txt eq. (8)-(13)) against numbers
//! worked by hand, on a one-link rig whose model is simple enough to do so: a 2 kg rod with
//! its centre 0.5 m out on a horizontal axis (gravity 10 m/s^2 along base -y, the link along
//! base x at q = 0), inertia 0.1 kg m^2 about its centre, a torque drive (1 N m per effort
//! unit, +-50 N m), and the payload's place 1 m out. So
//!
//! ```text
//! g0(q) = 2 * 10 * 0.5 cos q = 10 cos q  N m,   Phi_g(q) = 1 * 10 * 1.0 cos q = 10 cos q  N m/kg,
//! M = 0.1 + 2 * 0.5^2 = 0.6 kg m^2.
//! ```

use std::path::Path;

use exo_control::pd::BUMPLESS_DECAY_S;
use exo_control::{ControlLaw, LawInput, LawOutput, PdLaw, build_law, law_available, law_params};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const DT_S: f64 = 0.001;

const ROD: &str = include_str!("common/rod.toml");

fn rod(overrides: &[&str]) -> Rig {
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Rig::parse_str(ROD, Path::new("pd-rod.toml"), &overrides).expect("rod rig")
}

fn law(kind: LawKind, rig: &Rig) -> PdLaw {
    PdLaw::new(kind, rig).expect("the rig has a model")
}

/// One joint at `q`, `dq` following `q_d`, `dq_d`.
fn input(q: f64, dq: f64, q_d: f64, dq_d: f64) -> LawInput {
    let mut input = LawInput::new(1, DT_S);
    input.state[0].q_rad = q;
    input.state[0].dq_rad_s = dq;
    input.reference[0].q_rad = q_d;
    input.reference[0].dq_rad_s = dq_d;
    input
}

fn effort(e: f64) -> LawOutput {
    let mut out = LawOutput::default();
    out.effort[0] = e;
    out
}

fn step(law: &mut PdLaw, input: &LawInput) -> f64 {
    let mut out = LawOutput::default();
    law.step(input, &mut out);
    out.effort[0]
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!((got - want).abs() <= tol, "{what}: got {got}, want {want}");
}

// NOTE: the values are checked on laws that were never reset: a reset adds the offset that
// makes the first step return the effort applied, whatever the law's own.

#[test]
fn pd_is_eq_8_in_n_m_and_clamped_to_the_drive() {
    let rig = rod(&[]);
    let mut pd = law(LawKind::Pd, &rig);
    // e = 0.2 - 0.1 = 0.1 rad, de = 0.1 - (-0.2) = 0.3 rad/s: 100 * 0.1 + 10 * 0.3 = 13 N m.
    close(
        "tau",
        step(&mut pd, &input(0.1, -0.2, 0.2, 0.1)),
        13.0,
        1e-12,
    );
    // 100 * 1 rad is past the drive's 50 N m.
    assert_eq!(step(&mut pd, &input(0.0, 0.0, 1.0, 0.0)), 50.0);
    assert_eq!(step(&mut pd, &input(0.0, 0.0, -1.0, 0.0)), -50.0);
}

#[test]
fn missing_pd_gains_are_the_pid_p_and_d_in_n_m() {
    let text = ROD.replace(
        "[joints.pd]\nkp_nm_per_rad = 100.0\nkd_nm_s_per_rad = 10.0\n",
        "",
    );
    let rig = Rig::parse_str(&text, Path::new("pd-rod.toml"), &[]).expect("rig");
    assert_eq!(rig.pd.joints, [None]);
    let pd = law(LawKind::Pd, &rig);
    // kp = 40 effort/rad, kd = 2 effort s/rad, times 1 N m per effort unit.
    assert_eq!((pd.param(0, 0), pd.param(0, 1)), (40.0, 2.0));
}

#[test]
fn pd_gravity_adds_the_models_gravity_at_the_measured_angle() {
    let rig = rod(&[]);
    let mut law = law(LawKind::PdGravity, &rig);
    // At rest on the reference at 60 deg: only g0(60 deg) = 10 cos 60 deg = 5 N m.
    let x = input(60f64.to_radians(), 0.0, 60f64.to_radians(), 0.0);
    close("g0", step(&mut law, &x), 5.0, 1e-12);
    // 0.05 rad short of a reference at 0, g0 at the measured -0.05 rad:
    // 100 * 0.05 + 10 cos(-0.05) = 14.98750 N m.
    let x = input(-0.05, 0.0, 0.0, 0.0);
    close(
        "pd + g0",
        step(&mut law, &x),
        5.0 + 10.0 * 0.05f64.cos(),
        1e-12,
    );
}

#[test]
fn the_estimator_is_eq_13_with_the_velocity_term_summed_exactly() {
    let rig = rod(&[]);
    let mut law = law(LawKind::PdAdaptiveGravity, &rig);
    assert_eq!(
        law.payload_estimate_kg(),
        0.0,
        "phi_hat(0) from [model.payload]"
    );
    // Reference 0 (Phi_g = 10 N m/kg, g0 = 10 N m), the rod 0.1 rad below it: e = 0.1.
    // From new (e_prev = 0): Gamma Phi [eps0 e / (1 + |e|) dt + (e - e_prev)]
    //   = 0.5 * 10 * (2 * 0.1 / 1.1 * 0.001 + 0.1) kg,
    // then tau = 100 * 0.1 + Phi phi_hat + g0.
    let x = input(-0.1, 0.0, 0.0, 0.0);
    let phi_0 = 0.5 * 10.0 * (2.0 * 0.1 / 1.1 * DT_S + 0.1);
    let u = step(&mut law, &x);
    close("phi_hat", law.payload_estimate_kg(), phi_0, 1e-15);
    close("tau", u, 10.0 + 10.0 * phi_0 + 10.0, 1e-12);
    // After a reset at that error, a step adds the integral alone.
    law.reset(&x, &effort(u));
    let phi_1 = phi_0 + 0.5 * 10.0 * 2.0 * 0.1 / 1.1 * DT_S;
    step(&mut law, &x);
    close("phi_hat", law.payload_estimate_kg(), phi_1, 1e-15);
    // e grows to 0.2: Gamma Phi (e - e_prev) = 0.5 * 10 * 0.1 = 0.5 kg at once, plus the
    // integral 0.5 * 10 * 2 * 0.2 / 1.2 * 0.001 kg.
    step(&mut law, &input(-0.2, 0.0, 0.0, 0.0));
    let phi_2 = phi_1 + 0.5 + 0.5 * 10.0 * 2.0 * 0.2 / 1.2 * DT_S;
    close("phi_hat", law.payload_estimate_kg(), phi_2, 1e-12);
    // It is the parameter `payload_estimate_kg` and survives a reset (004's two stages).
    let specs = law_params(LawKind::PdAdaptiveGravity);
    assert_eq!(specs[4].name, "payload_estimate_kg");
    let estimate = law.payload_estimate_kg();
    assert_eq!(law.param(0, 4), estimate);
    law.reset(&input(0.3, 0.0, 0.3, 0.0), &effort(0.0));
    assert_eq!(law.payload_estimate_kg(), estimate);
    law.set_param(0, 4, 0.95);
    assert_eq!(law.payload_estimate_kg(), 0.95);
    // An initial estimate from the rig file.
    let rig = rod(&["model.payload.mass_kg=0.8"]);
    assert_eq!(
        PdLaw::new(LawKind::PdAdaptiveGravity, &rig)
            .unwrap()
            .payload_estimate_kg(),
        0.8
    );
}

#[test]
fn a_reset_is_bumpless_and_its_offset_decays() {
    let rig = rod(&[]);
    let mut pd = law(LawKind::Pd, &rig);
    // The law's own effort is 13 N m (see above); 5 N m is applied at the switch: the first
    // step gives 5, the next the own effort less the decayed difference.
    let x = input(0.1, -0.2, 0.2, 0.1);
    pd.reset(&x, &effort(5.0));
    close("first", step(&mut pd, &x), 5.0, 1e-12);
    let decay = (-DT_S / BUMPLESS_DECAY_S).exp();
    close("second", step(&mut pd, &x), 13.0 - 8.0 * decay, 1e-12);
    for _ in 0..5000 {
        step(&mut pd, &x);
    }
    close(
        "after 10 time constants",
        step(&mut pd, &x),
        13.0,
        8.0 * 5e-5,
    );
}

#[test]
fn the_robust_filter_starts_where_it_holds_the_applied_torque() {
    let rig = rod(&[]);
    // From new (z1 = z2 = 0), 0.1 rad short of the reference at 0: e1 = q - q_d = -0.1,
    // tau_RB = g^2 (z2 - e1) / a = 9 * 0.1 = 0.9 rad/s^2, tau = 100 * 0.1 + M 0.9 = 10.54 N m.
    let mut fresh = law(LawKind::PdRobust, &rig);
    close(
        "tau",
        step(&mut fresh, &input(-0.1, 0.0, 0.0, 0.0)),
        10.54,
        1e-12,
    );
    let mut law = law(LawKind::PdRobust, &rig);
    // At rest on the reference at 0, holding the rod with 10 N m: the filter starts with
    // tau_RB = M^-1 10 N m = 16.67 rad/s^2 at rest for u = the same, and stays there.
    let x = input(0.0, 0.0, 0.0, 0.0);
    law.reset(&x, &effort(10.0));
    for k in 0..100 {
        close(&format!("step {k}"), step(&mut law, &x), 10.0, 1e-9);
    }
}

/// The rod with a 1 kg payload at 1 m (the model does not have it) under `kind`, from rest at
/// the reference 0, for `seconds`: `J ddq = tau - 20 cos q` with `J = 0.6 + 1 = 1.6 kg m^2`,
/// semi-implicit Euler at 1 kHz. Returns the error `q_d - q` at the end, rad, and the law.
fn hold_with_unknown_payload(kind: LawKind, seconds: f64) -> (f64, PdLaw) {
    let rig = rod(&[]);
    let mut law = law(kind, &rig);
    let (mut q, mut dq) = (0.0f64, 0.0f64);
    let mut applied = 0.0;
    let mut x = input(q, dq, 0.0, 0.0);
    law.reset(&x, &effort(applied));
    for _ in 0..(seconds / DT_S) as usize {
        x = input(q, dq, 0.0, 0.0);
        applied = step(&mut law, &x);
        dq += DT_S * (applied - 20.0 * q.cos()) / 1.6;
        q += DT_S * dq;
    }
    (-q, law)
}

#[test]
fn only_the_robust_and_adaptive_laws_take_up_the_unknown_payload() {
    // pd-gravity holds 10 N m of the 20: the PD makes up the rest, 100 e = 10 cos e,
    // e = 0.09950 rad (the fixed point).
    let (e, _) = hold_with_unknown_payload(LawKind::PdGravity, 10.0);
    let fixed_point = (0..50).fold(0.1f64, |e, _| 0.1 * e.cos());
    close("pd-gravity", e, fixed_point, 1e-6);
    // pd: 100 e = 20 cos e.
    let (e, _) = hold_with_unknown_payload(LawKind::Pd, 10.0);
    let fixed_point = (0..50).fold(0.2f64, |e, _| 0.2 * e.cos());
    close("pd", e, fixed_point, 1e-6);
    // The compensator integrates the error away.
    let (e, _) = hold_with_unknown_payload(LawKind::PdRobust, 20.0);
    assert!(e.abs() < 1e-4, "pd-robust: e = {e}");
    // The estimator finds the payload (Phi_g(0) = 10 N m/kg is exact here).
    let (e, law) = hold_with_unknown_payload(LawKind::PdAdaptiveGravity, 60.0);
    assert!(e.abs() < 1e-4, "pd-adaptive-gravity: e = {e}");
    close("estimate", law.payload_estimate_kg(), 1.0, 1e-3);
}

#[test]
fn a_pair_joint_turns_torque_into_dp_through_its_actuator_map() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml");
    let rig = Rig::load(&path, &[]).expect("lift-3dof-pam.toml");
    let mut pd = law(LawKind::Pd, &rig);
    let mut x = LawInput::new(3, 0.005);
    let mut out = LawOutput::default();
    // The hip on a reference at 0.01 rad, from 0: 117 * 0.01 N m through the map, between
    // its points at 0 deg (0 N m, 3.9532e-4 N m/Pa) and 5 deg (-11.83 N m, 3.9494e-4 N m/Pa).
    x.reference[2].q_rad = 0.01;
    let w = 0.01 / 5f64.to_radians();
    let want = (117.0 * 0.01 + 11.83 * w) / (3.9532e-4 + w * (3.9494e-4 - 3.9532e-4));
    pd.step(&x, &mut out);
    close("dP at 0.01 rad", out.effort[2], want, 1e-6);
    // On the reference at 40 deg the law feeds the pair's spring forward:
    // (0 - (-74.34 N m)) / 3.6247e-4 N m/Pa = 205.09 kPa.
    x.reference[2].q_rad = 40f64.to_radians();
    x.state[2].q_rad = 40f64.to_radians();
    pd.step(&x, &mut out);
    close("dP at 40 deg", out.effort[2], 74.34 / 3.6247e-4, 1e-6);
    // 0.5 rad short there asks 58.5 N m more: 366 kPa, clamped to the pair's 0.3 MPa.
    x.state[2].q_rad = 40f64.to_radians() - 0.5;
    pd.step(&x, &mut out);
    assert_eq!(out.effort[2], 3e5);
}

#[test]
fn the_pd_family_needs_a_model() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
    let rig = Rig::load(&path, &[]).expect("upper-limb-pam-3dof.toml");
    // impedance-aan needs antagonistic pairs with load cells, which this rig lacks too.
    for kind in LawKind::ALL {
        let runs = !kind.needs_model() && kind != LawKind::ImpedanceAan;
        assert_eq!(law_available(kind, &rig), runs, "{kind:?}");
        assert_eq!(build_law(kind, &rig).is_some(), runs, "{kind:?}");
    }
    // The rod has a model and a torque drive but no torque or cuff sensor: every law but the
    // zero-force and weight-support ones, which need them, and the valve and pair laws runs
    // on it.
    let rig = rod(&[]);
    for kind in LawKind::ALL {
        let needs_sensor =
            kind.is_zero_force() || kind.is_weight_support() || kind == LawKind::ImpedanceAan;
        let needs_valves = matches!(kind, LawKind::AnnUkf | LawKind::AnnUkfNoXi);
        assert_eq!(
            build_law(kind, &rig).is_some(),
            !needs_sensor && !needs_valves,
            "{kind:?}"
        );
    }
}

#[test]
fn steps_allocate_nothing() {
    assert!(counter_works());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/lift-3dof-pam.toml");
    let rig = Rig::load(&path, &[]).expect("lift-3dof-pam.toml");
    for kind in [
        LawKind::Pd,
        LawKind::PdGravity,
        LawKind::PdRobust,
        LawKind::PdAdaptiveGravity,
    ] {
        let mut law = build_law(kind, &rig).expect("model");
        let mut x = LawInput::new(3, 0.005);
        let mut out = LawOutput::default();
        law.reset(&x, &out);
        let allocations = allocations_during(|| {
            for k in 0..1000 {
                let t = k as f64 * 0.005;
                x.reference[2].q_rad = 0.6 * (1.0 - (0.5 * t).cos());
                x.state[2].q_rad = x.reference[2].q_rad - 0.01;
                law.step(&x, &mut out);
                law.reset(&x, &out);
            }
        });
        assert_eq!(allocations, 0, "{kind:?}");
    }
}

//! `ControlLaw::fault` of every law: latched by a non-finite input or result, never a
//! non-finite effort, cleared by `reset`, read without allocating.

use std::path::Path;

use exo_control::{LawInput, LawOutput, build_law, law_available};
use exo_rig::{LawKind, Rig};
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

const DT_S: f64 = 0.001;

/// The laws of 004 (the PD family), which run on the pneumatic rigs' models.
const PD_FAMILY: [LawKind; 4] = [
    LawKind::Pd,
    LawKind::PdGravity,
    LawKind::PdRobust,
    LawKind::PdAdaptiveGravity,
];

fn shipped(file: &str, overrides: &[&str]) -> Rig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs")
        .join(file);
    let overrides: Vec<String> = overrides.iter().map(|o| o.to_string()).collect();
    Rig::load(&path, &overrides).expect("shipped rig file loads")
}

/// Every joint of `rig` at `q_rad`, referenced at `q_d_rad`, at rest.
fn input(rig: &Rig, q_rad: f64, q_d_rad: f64) -> LawInput {
    let mut input = LawInput::new(rig.joints.len(), DT_S);
    for j in 0..rig.joints.len() {
        input.state[j].q_rad = q_rad;
        input.reference[j].q_rad = q_d_rad;
    }
    input
}

fn all_finite(rig: &Rig, output: &LawOutput) -> bool {
    output.effort[..rig.joints.len()]
        .iter()
        .all(|e| e.is_finite())
}

/// The PD family but `pd-robust` reads the actuator model at the reference angle only;
/// `pd-robust` also at the measured one, where a NaN panics (see
/// `pd_laws_on_an_actuator_map_fault_rather_than_panic_on_a_nan_angle`).
fn reads_the_map_at_the_measured_angle(kind: LawKind) -> bool {
    kind == LawKind::PdRobust
}

/// Steps `law` on `bad` (non-finite on `joint`) after a good step; checks the latch, the
/// joint, the finite output, the cost of the check, and that `reset` clears it.
fn check_fault(rig: &Rig, kind: LawKind, good: &LawInput, bad: &LawInput, joint: usize) {
    let name = kind.name();
    let mut law = build_law(kind, rig).expect("the rig runs the law");
    let mut output = LawOutput::default();
    law.reset(good, &output);
    law.step(good, &mut output);
    assert!(!law.fault(), "{name}: no fault on finite inputs");
    assert_eq!(law.fault_joint(), None, "{name}");

    law.step(bad, &mut output);
    assert!(law.fault(), "{name}: non-finite input on joint {joint}");
    assert_eq!(law.fault_joint(), Some(joint), "{name}");
    assert!(
        all_finite(rig, &output),
        "{name}: a non-finite effort {:?}",
        &output.effort[..rig.joints.len()]
    );
    // Latched: finite inputs do not clear it.
    law.step(good, &mut output);
    assert!(law.fault(), "{name}: latched");
    assert_eq!(law.fault_joint(), Some(joint), "{name}");
    // The check costs nothing.
    let allocations = allocations_during(|| {
        assert!(std::hint::black_box(&law).fault());
        assert_eq!(std::hint::black_box(&law).fault_joint(), Some(joint));
    });
    assert_eq!(allocations, 0, "{name}: fault() allocated");

    law.reset(good, &output);
    assert!(!law.fault(), "{name}: reset clears it");
    assert_eq!(law.fault_joint(), None, "{name}");
    law.step(good, &mut output);
    assert!(!law.fault(), "{name}: and the law runs on");
    assert!(all_finite(rig, &output), "{name}");
}

/// A non-finite angle on the last joint faults every law, on that joint (the model-based
/// laws' results go non-finite on every joint, the fault names the input's); the flag stays
/// up with good inputs again and goes with `reset`. Each law on the first shipped rig that
/// runs it: the lift rig (with `[model]`), the 3-DOF valve arm (the ANN laws), the 5-DOF
/// torque arm (the zero-force laws), the ABLE elbow (the weight-support laws), the gait
/// orthosis (impedance-aan).
#[test]
fn every_law_faults_on_a_non_finite_angle_until_reset() {
    assert!(counter_works(), "the counting allocator is installed");
    let rigs = [
        shipped("lift-3dof-pam.toml", &[]),
        shipped("upper-limb-pam-3dof.toml", &[]),
        shipped("upper-limb-5dof-torque.toml", &[]),
        shipped("able-elbow.toml", &[]),
        shipped("gait-2dof-pam.toml", &[]),
    ];
    let mut tested = 0;
    for kind in LawKind::ALL {
        if reads_the_map_at_the_measured_angle(kind) {
            continue;
        }
        let rig = rigs
            .iter()
            .find(|rig| law_available(kind, rig))
            .expect("a shipped rig runs every law");
        let joint = rig.joints.len() - 1;
        let good = input(rig, 0.05, 0.1);
        for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut bad = good;
            bad.state[joint].q_rad = value;
            check_fault(rig, kind, &good, &bad, joint);
        }
        tested += 1;
    }
    assert_eq!(tested, LawKind::ALL.len() - 1);
}

/// The PD family reads the velocities too: a non-finite one faults it, `pd-robust` included.
#[test]
fn the_pd_family_faults_on_a_non_finite_velocity() {
    let rig = shipped("lift-3dof-pam.toml", &[]);
    let good = input(&rig, 0.05, 0.1);
    for kind in PD_FAMILY {
        for field in 0..2 {
            let mut bad = good;
            match field {
                0 => bad.state[2].dq_rad_s = f64::NAN,
                _ => bad.reference[2].dq_rad_s = f64::INFINITY,
            }
            check_fault(&rig, kind, &good, &bad, 2);
        }
    }
}

/// A reference that is not finite faults too: the law cannot command from it either. (The
/// PD family on the one-joint rod, whose model has no actuator map.)
#[test]
fn a_non_finite_reference_faults() {
    let rig = shipped("upper-limb-pam-3dof.toml", &[]);
    let good = input(&rig, 0.05, 0.1);
    let mut bad = good;
    bad.reference[2].q_rad = f64::NAN;
    for kind in [LawKind::Pid, LawKind::AnnUkf, LawKind::AnnUkfNoXi] {
        check_fault(&rig, kind, &good, &bad, 2);
    }
    let rod = rod("1.0");
    let good = input(&rod, 0.05, 0.1);
    let mut bad = good;
    bad.reference[0].q_rad = f64::NAN;
    for kind in PD_FAMILY {
        check_fault(&rod, kind, &good, &bad, 0);
    }
}

/// A NaN angle reaching an actuator map (a NaN falls through both of its end checks) gives
/// the law's fault, not a panic in the interpolation. Unreachable from exod (encoder counts
/// are integers, trajectories are checked), but a law must not panic on any input.
#[test]
fn pd_laws_on_an_actuator_map_fault_rather_than_panic_on_a_nan_angle() {
    let rig = shipped("lift-3dof-pam.toml", &[]);
    let good = input(&rig, 0.05, 0.1);
    for kind in PD_FAMILY {
        let mut bad = good;
        bad.reference[1].q_rad = f64::NAN;
        check_fault(&rig, kind, &good, &bad, 1);
        let mut bad = good;
        bad.state[1].q_rad = f64::NAN;
        check_fault(&rig, kind, &good, &bad, 1);
    }
}

/// ann-ukf on finite inputs with a configuration the reader admits but the filter cannot
/// compute with: `angle_scale_deg = 1e-200` makes the hidden weights' variances
/// `q / angle_scale_deg^2` infinite, so the first update is not finite. Each axis keeps its
/// previous command (the one `reset` took over) and faults.
#[test]
fn ann_ukf_faults_on_a_non_finite_update_and_keeps_its_command() {
    let rig = shipped(
        "upper-limb-pam-3dof.toml",
        &["control.ann_ukf.angle_scale_deg=1e-200"],
    );
    for kind in [LawKind::AnnUkf, LawKind::AnnUkfNoXi] {
        let mut law = build_law(kind, &rig).expect("ann-ukf on the valve rig");
        let input = input(&rig, 17f64.to_radians(), 18f64.to_radians());
        let mut applied = LawOutput::default();
        applied.effort[..3].copy_from_slice(&[150e3, 160e3, 170e3]);
        law.reset(&input, &applied);
        assert!(!law.fault(), "{}", kind.name());
        let mut output = LawOutput::default();
        law.step(&input, &mut output);
        assert!(law.fault(), "{}", kind.name());
        assert_eq!(law.fault_joint(), Some(0), "{}", kind.name());
        for j in 0..3 {
            assert!(
                (output.effort[j] - applied.effort[j]).abs() < 1e-6,
                "{}: joint {j} commands {} Pa, kept {} Pa",
                kind.name(),
                output.effort[j],
                applied.effort[j]
            );
        }
    }
    // The same rig's shipped configuration does not fault.
    let rig = shipped("upper-limb-pam-3dof.toml", &[]);
    let mut law = build_law(LawKind::AnnUkf, &rig).expect("ann-ukf");
    let input = input(&rig, 17f64.to_radians(), 18f64.to_radians());
    let mut output = LawOutput::default();
    law.reset(&input, &output);
    for _ in 0..1000 {
        law.step(&input, &mut output);
    }
    assert!(!law.fault());
}

/// A one-joint rod on a torque drive, its model's drive giving `torque_per_effort` N m per
/// effort unit, without an actuator map.
fn rod(torque_per_effort: &str) -> Rig {
    const ROD: &str = include_str!("common/rod.toml");
    let overrides = [format!(
        "model.joints[0].torque_per_effort={torque_per_effort}"
    )];
    Rig::parse_str(ROD, Path::new("fault-rod.toml"), &overrides).expect("the reader admits it")
}

/// The PD family on a model the reader admits whose drive torque per effort is too small
/// to divide by (`torque_per_effort = 1e-320`, a denormal): the effort of any torque is
/// infinite on finite inputs. The joint gets 0 and the law faults.
#[test]
fn the_pd_family_faults_on_a_non_finite_effort() {
    let rig = rod("1e-320");
    for kind in PD_FAMILY {
        let mut law = build_law(kind, &rig).expect("the rod has a model");
        let mut input = LawInput::new(1, DT_S);
        input.reference[0].q_rad = 0.1;
        let mut output = LawOutput::default();
        output.effort[0] = 7.0;
        law.step(&input, &mut output);
        assert!(law.fault(), "{}", kind.name());
        assert_eq!(law.fault_joint(), Some(0), "{}", kind.name());
        assert_eq!(output.effort[0], 0.0, "{}: no command", kind.name());
        law.reset(&LawInput::new(1, DT_S), &LawOutput::default());
        assert!(!law.fault(), "{}: reset clears it", kind.name());
    }
    // The same rod with a usable drive does not fault.
    let rig = rod("1.0");
    for kind in PD_FAMILY {
        let mut law = build_law(kind, &rig).expect("the rod has a model");
        let mut input = LawInput::new(1, DT_S);
        input.reference[0].q_rad = 0.1;
        let mut output = LawOutput::default();
        law.reset(&input, &output);
        for _ in 0..100 {
            law.step(&input, &mut output);
        }
        assert!(!law.fault(), "{}", kind.name());
    }
}

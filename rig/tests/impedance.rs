//! `[joints.pair_geometry]` and `[joints.impedance]` (002_c170167d71e28068.txt sec. 3): the
//! shipped gait rig read into SI, and what a wrong value says.

use std::path::Path;

use exo_rig::{Rig, TorqueNetWeights};

fn shipped(file: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs")
        .join(file)
}

/// The problems loading `file` with `sets` reports, one line each.
fn problems(file: &str, sets: &[&str]) -> Vec<String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let err = Rig::load(&shipped(file), &sets).expect_err("the overrides are wrong");
    err.issues.iter().map(ToString::to_string).collect()
}

#[test]
fn the_gait_rig_reads_into_si() {
    let rig = Rig::load(&shipped("gait-2dof-pam.toml"), &[]).expect("gait-2dof-pam.toml");
    let hip = &rig.joints[0];
    let g = hip.pair_geometry.expect("[joints.pair_geometry]");
    assert_eq!((g.disk_radius_m, g.anchor_distance_m), (0.030, 0.350));
    assert!((g.alpha_rad - 45f64.to_radians()).abs() < 1e-15);
    assert_eq!(g.neutral_rad, 0.0);
    let knee = rig.joints[1].pair_geometry.expect("knee geometry");
    assert!((knee.neutral_rad - 45f64.to_radians()).abs() < 1e-15);
    let i = hip.impedance.as_ref().expect("[joints.impedance]");
    assert_eq!(i.filter_hz, 2.0);
    assert_eq!(i.ku_pa_per_nm, 20e3); // 20 kPa/(N m)
    assert_eq!(i.min_nominal_pa, 0.1e6);
    assert!((i.feedforward_lead_s - 0.060).abs() < 1e-15);
    assert_eq!(i.k0_n_per_m, 0.0);
    assert!((i.k1_n_per_m_per_pa - 0.037).abs() < 1e-15); // 3.70 N/mm per 100 kPa
    assert!(i.torque_net.source.starts_with("gait-free-0.9.csv"));
    assert_ne!(i.torque_net.weights, TorqueNetWeights::PUBLISHED_HIP);
}

#[test]
fn the_published_networks_load_by_name() {
    let path = shipped("gait-2dof-pam.toml");
    let text = std::fs::read_to_string(&path).expect("rig file");
    // Replace the hip's trained weights with `published = "hip"`.
    let start = 1 + text
        .find("\n[joints.impedance.torque_net]")
        .expect("a network");
    let end = start + text[start..].find("trained_from").expect("its source");
    let line_end = end + text[end..].find('\n').expect("a line");
    let edited = format!(
        "{}[joints.impedance.torque_net]\npublished = \"hip\"{}",
        &text[..start],
        &text[line_end..]
    );
    let dir = std::env::temp_dir().join(format!("exo-rig-impedance-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("gait.toml");
    std::fs::write(&file, edited).expect("write");
    let rig = Rig::load(&file, &[]).expect("the edited rig loads");
    let net = &rig.joints[0]
        .impedance
        .as_ref()
        .expect("impedance")
        .torque_net;
    assert_eq!(net.weights, TorqueNetWeights::PUBLISHED_HIP);
    assert_eq!(net.source, "002_c170167d71e28068.txt sec. 3.2, hip");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_wrong_value_is_named_with_its_key_and_why() {
    let p = problems(
        "gait-2dof-pam.toml",
        &["joints[hip].impedance.min_nominal_mpa=0.3"],
    );
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(
        p[0].ends_with(
            "joints[0].impedance.min_nominal_mpa: must be less than the actuator's \
             nominal_pressure_mpa (got 0.3 >= 0.25)"
        ),
        "{p:?}"
    );
    let p = problems(
        "gait-2dof-pam.toml",
        &["joints[knee].pair_geometry.anchor_distance_mm=20"],
    );
    assert!(
        p.iter().any(|l| l.ends_with(
            "joints[1].pair_geometry.anchor_distance_mm: must be greater than \
             disk_radius_mm (got 20 <= 30)"
        )),
        "{p:?}"
    );
    let p = problems(
        "gait-2dof-pam.toml",
        &["joints[hip].impedance.filter_hz=100"],
    );
    assert!(
        p.iter()
            .any(|l| l.contains("joints[0].impedance.filter_hz") && l.contains("100")),
        "{p:?}"
    );
}

#[test]
fn a_pair_section_on_another_actuator_is_refused() {
    let p = problems(
        "able-elbow.toml",
        &[
            "joints[elbow].pair_geometry.disk_radius_mm=30",
            "joints[elbow].pair_geometry.anchor_distance_mm=350",
            "joints[elbow].pair_geometry.alpha_deg=45",
            "joints[elbow].pair_geometry.gamma_deg=45",
        ],
    );
    assert!(
        p.iter().any(|l| l.ends_with(
            "joints[0].pair_geometry: only allowed on a joint with actuator.kind = \
             \"pam_pair\" (an antagonistic pair of muscles), and joint \"elbow\" has kind \
             \"torque_drive\""
        )),
        "{p:?}"
    );
}

//! The effects a rig file can switch on, each against a number computed by hand or by
//! bisection of a static balance: the antagonistic pair of 002_c170167d71e28068.txt
//! eq. (5)-(9), the person of 003_52d394c4a6614df2.txt eq. (1)-(3), elastic bands,
//! disturbance pulses, drive ripple and the sensor imperfections.

mod common;

use common::{bisect, sim_mut, virtual_elbow};
use exo_model::TonduLopezMuscle;
use exo_rig::{
    Actuator, PairGeometry, PamPairProfile, Rig, SimActuator, SimBand, SimDisturbance, SimDrive,
    SimHuman, SimIntentProfile, SimLink, SimPamPair, TorqueDriveProfile,
};
use exo_sim::{JointReading, Plant};

const DT_S: f64 = 0.001;
const G: f64 = 9.81;

fn reading(plant: &Plant) -> JointReading {
    let mut out = [JointReading::default()];
    plant.read(&mut out);
    out[0]
}

/// Steps for `seconds` at 1 kHz with a constant `effort`, returning the readings.
fn run(plant: &mut Plant, seconds: f64, effort: f64) -> Vec<JointReading> {
    (0..(seconds / DT_S).round() as usize)
        .map(|_| {
            plant.step(DT_S, &[effort]);
            reading(plant)
        })
        .collect()
}

/// The virtual elbow with a noiseless 5 N m torque drive instead of its muscle and spring.
fn drive_elbow() -> Rig {
    let mut rig = virtual_elbow();
    rig.joints[0].actuator = Actuator::TorqueDrive(TorqueDriveProfile {
        torque_max_nm: 5.0,
        counts_per_nm: 1000.0,
        position: None,
    });
    let sj = &mut sim_mut(&mut rig).joints[0];
    sj.actuator = SimActuator::Drive(SimDrive::default());
    sj.spring_nm_per_rad = 0.0;
    sj.sensors.torque_noise_nm = 0.0;
    rig
}

/// The elbow link's gravity moment `m g l_c`, N m.
fn link_moment(rig: &Rig) -> f64 {
    let SimLink::Pendulum(p) = rig.sim.as_ref().unwrap().joints[0].link else {
        panic!("pendulum");
    };
    p.mass_kg * G * p.com_m
}

/// Geometry of the test pair: 40 mm disk, anchors 300 mm out, `alpha + gamma = 90 deg`.
const PAIR: SimPamPair = SimPamPair {
    geometry: PairGeometry {
        disk_radius_m: 0.040,
        anchor_distance_m: 0.300,
        alpha_rad: 0.5,
        gamma_rad: core::f64::consts::FRAC_PI_2 - 0.5,
        neutral_rad: 0.0,
    },
    rest_length_m: 0.336,
};
const NOMINAL_PA: f64 = 0.25e6;

/// The elbow driven by the antagonistic pair `PAIR` at `NOMINAL_PA`, starting at `start_rad`.
fn pair_elbow(start_rad: f64) -> Rig {
    let mut rig = virtual_elbow();
    let Actuator::PamValve(valve) = rig.joints[0].actuator else {
        panic!("valve");
    };
    rig.joints[0].actuator = Actuator::PamPair(PamPairProfile {
        valve,
        nominal_pressure_pa: NOMINAL_PA,
    });
    let sj = &mut sim_mut(&mut rig).joints[0];
    sj.actuator = SimActuator::Pair(PAIR);
    sj.spring_nm_per_rad = 0.0;
    sj.start_rad = start_rad;
    sj.sensors.torque_noise_nm = 0.0;
    rig
}

/// 002_c170167d71e28068.txt eq. (5)-(9) written out: muscle forces and joint torque at `q`
/// with flexor and extensor pressures `p1`, `p2`.
fn pair_by_hand(muscle: &TonduLopezMuscle, q: f64, p1: f64, p2: f64) -> ([f64; 2], f64) {
    let g = PAIR.geometry;
    let (big_r, r) = (g.disk_radius_m, g.anchor_distance_m);
    let side = |theta: f64, p: f64| {
        let phi = core::f64::consts::PI - g.alpha_rad - g.gamma_rad - theta; // (5)
        let l = (big_r * big_r + r * r - 2.0 * big_r * r * phi.cos()).sqrt(); // (6)
        let beta = ((l * l + big_r * big_r - r * r) / (2.0 * l * big_r)).acos(); // (8)
        let force = muscle.force_n(p, 1.0 - l / PAIR.rest_length_m);
        (force, beta)
    };
    let (f1, b1) = side(q, p1);
    let (f2, b2) = side(-q, p2);
    ([f1, f2], (f1 * b1.sin() - f2 * b2.sin()) * big_r) // (9)
}

#[test]
fn antagonistic_pair_follows_002_eq_5_to_9() {
    let rig = pair_elbow(0.3);
    let muscle = TonduLopezMuscle::from(&rig.sim.as_ref().unwrap().pam);
    let plant = Plant::new(&rig).unwrap();
    let r = reading(&plant);
    let (forces, torque) = pair_by_hand(&muscle, 0.3, NOMINAL_PA, NOMINAL_PA);
    println!(
        "pair at 0.3 rad, both at {NOMINAL_PA} Pa: load cells {:?} N (by hand {forces:?}), torque {} N m (by hand {torque})",
        r.muscle_force_n, r.torque_nm
    );
    assert!(forces[0] > 10.0 && forces[1] > 10.0, "both muscles pull");
    for (sim, hand) in r.muscle_force_n.iter().zip(forces) {
        assert!((sim - hand).abs() < 1e-9 * hand, "{sim} vs {hand}");
    }
    assert!((r.torque_nm - torque).abs() < 1e-9 * torque.abs().max(1.0));
    // Flexed, the flexor is shorter: it pulls less, and the pair pulls back to 0.
    assert!(
        torque < 0.0,
        "a co-contracted pair is a spring about 0: {torque}"
    );
    assert!(
        r.pressure_pa.abs() < 3e3,
        "equal pressures: no difference but noise"
    );

    // Symmetric at 0 rad: no torque; a positive dP flexes, a negative one extends.
    let (_, at_zero) = pair_by_hand(&muscle, 0.0, NOMINAL_PA, NOMINAL_PA);
    assert!(at_zero.abs() < 1e-9);
    let mut flex = Plant::new(&pair_elbow(0.0)).unwrap();
    let q_flex = run(&mut flex, 3.0, 0.1e6).last().unwrap().q_rad;
    let mut extend = Plant::new(&pair_elbow(0.0)).unwrap();
    let q_extend = run(&mut extend, 3.0, -0.05e6).last().unwrap().q_rad;
    println!(
        "dP +0.1 MPa: {:.2} deg; dP -0.05 MPa: {:.2} deg",
        q_flex.to_degrees(),
        q_extend.to_degrees()
    );
    assert!(q_flex > 0.05 && q_extend < -0.02);
    // The valves' feedback is the difference, settled: 0.35 - 0.15 MPa.
    assert!((reading(&flex).pressure_pa - 0.2e6).abs() < 2e3);
}

#[test]
fn nominal_pressure_sets_the_pairs_stiffness() {
    // 002_c170167d71e28068.txt eq. (10): more co-contraction, less compliance. Push the
    // joint with the same external torque at two nominal pressures.
    let deflection = |nominal: f64| {
        let mut plant = Plant::new(&pair_elbow(0.0)).unwrap();
        plant.set_nominal_pressure(0, nominal);
        run(&mut plant, 2.0, 0.0);
        let rest = reading(&plant).q_rad;
        plant.set_external_torque(0, 1.0);
        run(&mut plant, 3.0, 0.0);
        reading(&plant).q_rad - rest
    };
    let (soft, stiff) = (deflection(0.15e6), deflection(0.45e6));
    println!(
        "1 N m push: {:.3} deg at 0.15 MPa, {:.3} deg at 0.45 MPa",
        soft.to_degrees(),
        stiff.to_degrees()
    );
    assert!(soft > 1.5 * stiff && stiff > 0.0);
}

/// The person of 003 on the drive elbow: 2 kg at 150 mm, misaligned by 0.21 rad, cuff at
/// 250 mm on the segment and 260 mm on the link; q = 0 is the link hanging.
fn human() -> SimHuman {
    SimHuman {
        mass_kg: 2.0,
        com_m: 0.150,
        misalignment_rad: 0.21,
        angle_offset_rad: 0.0,
        cuff_human_m: 0.250,
        cuff_robot_m: 0.260,
        stiffness_nm_per_rad: 0.0,
        damping_nm_s_per_rad: 0.5,
        rest_rad: 0.0,
        intent_amplitude_nm: 0.0,
        intent_frequency_hz: 0.0,
        intent_bias_nm: 0.0,
        intent_start_s: 0.0,
        intent_stiffness_nm_per_rad: 0.0,
        intent_damping_nm_s_per_rad: 0.0,
        intent_motion_amplitude_rad: 0.0,
        intent_motion_centre_rad: 0.0,
        intent_profile: SimIntentProfile::Sine,
    }
}

#[test]
fn the_person_weighs_through_the_cuff_as_003_eq_1_to_3() {
    let h = human();
    let mut rig = drive_elbow();
    sim_mut(&mut rig).joints[0].human = Some(h);
    sim_mut(&mut rig).joints[0].start_rad = 0.6;
    let plant = Plant::new(&rig).unwrap();
    // eq. (1)-(2): F = -m g x_g sin(q + phi) / (l_i cos phi), angles from the hanging vertical.
    let cuff = -h.mass_kg * G * h.com_m * (0.6 + h.misalignment_rad).sin()
        / (h.cuff_human_m * h.misalignment_rad.cos());
    let r = reading(&plant);
    println!(
        "cuff force at 0.6 rad: {} N, by hand {cuff} N",
        r.cuff_force_n
    );
    assert!((r.cuff_force_n - cuff).abs() < 1e-9 * cuff.abs());

    // eq. (3): the joint feels l F. Where does a 2 N m drive hold link and person?
    let ratio = h.cuff_robot_m / (h.cuff_human_m * h.misalignment_rad.cos());
    let moment = link_moment(&rig);
    let balance = |q: f64| {
        2.0 - moment * q.sin() - ratio * h.mass_kg * G * h.com_m * (q + h.misalignment_rad).sin()
    };
    let expected = bisect(balance, -0.5, 1.5);
    let mut friction_free = rig.clone();
    let f = &mut sim_mut(&mut friction_free).joints[0].friction;
    (f.coulomb_nm, f.static_nm) = (0.0, 0.0);
    let mut plant = Plant::new(&friction_free).unwrap();
    let q = run(&mut plant, 8.0, 2.0).last().unwrap().q_rad;
    println!(
        "2 N m holds link + person at {:.4} deg, by hand {:.4} deg",
        q.to_degrees(),
        expected.to_degrees()
    );
    assert!((q - expected).abs().to_degrees() < 0.02);
    // Without the misalignment the angle differs: the effect is visible.
    let aligned = bisect(
        |q| {
            2.0 - moment * q.sin()
                - h.cuff_robot_m / h.cuff_human_m * h.mass_kg * G * h.com_m * q.sin()
        },
        -0.5,
        1.5,
    );
    assert!((aligned - expected).abs().to_degrees() > 1.0);
}

#[test]
fn the_persons_intent_moves_the_joint_from_its_start() {
    let mut rig = drive_elbow();
    let mut h = human();
    h.intent_bias_nm = 0.5;
    h.intent_start_s = 1.0;
    // Aligned, so that link and person hang still at q = 0 until the intent starts.
    h.misalignment_rad = 0.0;
    sim_mut(&mut rig).joints[0].human = Some(h);
    let mut plant = Plant::new(&rig).unwrap();
    let trace = run(&mut plant, 3.0, 0.0);
    let before = trace[998].q_rad;
    let after = trace.last().unwrap().q_rad;
    println!(
        "intent 0.5 N m from 1 s: {:.3} deg -> {:.3} deg",
        before.to_degrees(),
        after.to_degrees()
    );
    assert!(before.abs() < 1e-9, "no intent before 1 s");
    assert!(after > 0.05, "the person lifts the arm");
}

/// The drive elbow without gravity and friction, commanded 0 N m, with a weightless person
/// whose muscles pull towards `profile` with `K_h = 5 N m/rad`, `B_h = 0.5 N m s/rad`
/// (cuff at the same 250 mm on segment and link, aligned: the joint feels the person 1:1),
/// intending 30 +/- 20 deg from t = 0 at `hz`. The joint is then the link's inertia on the
/// person's spring-damper, `J ddq = K_h (q_h - q) + B_h (dq_h - dq)`.
fn intending_person(profile: SimIntentProfile, hz: f64) -> (Rig, f64) {
    let mut rig = drive_elbow();
    let sim = sim_mut(&mut rig);
    sim.gravity_m_s2 = 0.0;
    let sj = &mut sim.joints[0];
    sj.friction.viscous_nm_s_per_rad = 0.0;
    (sj.friction.coulomb_nm, sj.friction.static_nm) = (0.0, 0.0);
    sj.start_rad = 30f64.to_radians();
    let SimLink::Pendulum(p) = sj.link else {
        panic!("pendulum");
    };
    let inertia = p.inertia_kg_m2 + p.mass_kg * p.com_m * p.com_m;
    sj.human = Some(SimHuman {
        mass_kg: 0.0,
        misalignment_rad: 0.0,
        cuff_robot_m: 0.250,
        damping_nm_s_per_rad: 0.0,
        intent_frequency_hz: hz,
        intent_stiffness_nm_per_rad: 5.0,
        intent_damping_nm_s_per_rad: 0.5,
        intent_motion_amplitude_rad: 20f64.to_radians(),
        intent_motion_centre_rad: 30f64.to_radians(),
        intent_profile: profile,
        ..human()
    });
    (rig, inertia)
}

#[test]
fn a_person_intending_a_motion_drags_the_free_joint_with_a_spring_dampers_lag() {
    let (rig, j) = intending_person(SimIntentProfile::Sine, 1.0);
    let (k, b, w) = (5.0, 0.5, std::f64::consts::TAU);
    // J = 0.01 + 1.5 * 0.15^2 = 0.04375 kg m^2: w_n = 10.69 rad/s, zeta = 0.53, so the
    // transient decays as exp(-b t / 2J) = exp(-5.7 t) and is gone (1e-10) after 4 s.
    assert!((j - 0.04375).abs() < 1e-12);
    // q - c follows A sin(w t) through (K + j B w) / (K - J w^2 + j B w) at 1 Hz:
    // 1.3016 times the amplitude, 0.2040 rad (11.69 deg, 32.5 ms) behind.
    let num = (k, b * w);
    let den = (k - j * w * w, b * w);
    let gain = num.0.hypot(num.1) / den.0.hypot(den.1);
    let lag = den.1.atan2(den.0) - num.1.atan2(num.0);
    assert!((gain - 1.3016).abs() < 1e-4 && (lag - 0.2040).abs() < 1e-4);

    let mut plant = Plant::new(&rig).unwrap();
    let trace = run(&mut plant, 6.0, 0.0);
    // Fourier coefficients of q - c at 1 Hz over the whole periods from 4 s to 6 s.
    let (a, c) = (20f64.to_radians(), 30f64.to_radians());
    let (mut sin_part, mut cos_part) = (0.0, 0.0);
    let window = &trace[4000..6000];
    for (i, r) in window.iter().enumerate() {
        let t = (4001 + i) as f64 * DT_S;
        sin_part += (r.q_rad - c) * (w * t).sin();
        cos_part += (r.q_rad - c) * (w * t).cos();
    }
    let n = window.len() as f64;
    let (sin_part, cos_part) = (2.0 * sin_part / n, 2.0 * cos_part / n);
    let sim_gain = sin_part.hypot(cos_part) / a;
    let sim_lag = -cos_part.atan2(sin_part);
    println!(
        "1 Hz intent on J = {j} kg m^2: gain {sim_gain:.4} (spring-damper {gain:.4}), \
         lag {:.3} deg (spring-damper {:.3} deg)",
        sim_lag.to_degrees(),
        lag.to_degrees()
    );
    assert!((sim_gain - gain).abs() < 1e-3 * gain, "gain {sim_gain}");
    assert!((sim_lag - lag).abs() < 5e-4, "lag {sim_lag} rad");

    // The cuff carries all the person exerts: l F = K (q_h - q) + B (dq_h - dq), here the
    // only torque on the joint. At 6 s, q_h = c and dq_h = A w.
    let last = trace.last().unwrap();
    let by_hand = k * (c - last.q_rad) + b * (a * w - last.dq_rad_s);
    println!(
        "at 6 s: l F = {} N m, K (q_h - q) + B (dq_h - dq) = {by_hand} N m",
        0.250 * last.cuff_force_n
    );
    assert!((0.250 * last.cuff_force_n - by_hand).abs() < 1e-9);
}

#[test]
fn a_person_reaching_carries_the_free_joint_to_each_target() {
    // 0.25 Hz: 0.6 s minimum-jerk moves between 10 and 50 deg, each held 1.4 s.
    let (rig, _) = intending_person(SimIntentProfile::Reach { move_s: 0.6 }, 0.25);
    let mut plant = Plant::new(&rig).unwrap();
    // The intent holds at c - A = 10 deg before t_0 = 0: the joint starts 20 deg above it
    // and is pulled down first.
    let trace = run(&mut plant, 8.0, 0.0);
    let q_deg = |t: f64| trace[(t / DT_S).round() as usize - 1].q_rad.to_degrees();
    println!(
        "reach: {:.3} deg at 1.9 s, {:.3} deg at 3.9 s, {:.3} deg at 5.9 s, {:.3} deg at 7.9 s",
        q_deg(1.9),
        q_deg(3.9),
        q_deg(5.9),
        q_deg(7.9)
    );
    // Ends of the holds, 1.3 s after each move: the transient is down to exp(-5.7 * 1.3)
    // = 6e-4 of the 40 deg step (and the move is smooth, so much less in practice).
    assert!((q_deg(1.9) - 50.0).abs() < 0.05);
    assert!((q_deg(3.9) - 10.0).abs() < 0.05);
    assert!((q_deg(5.9) - 50.0).abs() < 0.05);
    assert!((q_deg(7.9) - 10.0).abs() < 0.05);
    // Mid-move, the joint lags the target (10 -> 50 deg, 30 deg at 0.3 s) but is moving.
    let mid = q_deg(4.3);
    assert!(mid > 10.0 && mid < 30.0, "{mid} deg at mid-move");
}

#[test]
fn a_motion_intent_the_plant_cannot_follow_is_refused_and_its_stiffness_counted() {
    let refused = |edit: fn(&mut SimHuman)| {
        let (mut rig, _) = intending_person(SimIntentProfile::Sine, 1.0);
        edit(sim_mut(&mut rig).joints[0].human.as_mut().unwrap());
        Plant::new(&rig).unwrap_err().to_string()
    };
    assert_eq!(
        refused(|h| h.intent_frequency_hz = 0.0),
        "sim.joints[0].human.intent_frequency_hz = 0 Hz: must be > 0 when \
         intent_motion_amplitude_rad > 0"
    );
    assert_eq!(
        refused(|h| {
            h.intent_frequency_hz = 0.25;
            h.intent_profile = SimIntentProfile::Reach { move_s: 3.0 };
        }),
        "sim.joints[0].human.intent_profile.move_s = 0.75 periods of intent_frequency_hz: \
         must be at most half a period"
    );
    assert_eq!(
        refused(|h| h.intent_stiffness_nm_per_rad = -1.0),
        "sim.joints[0].human.intent_stiffness_nm_per_rad = -1 N m/rad: must be finite and >= 0"
    );

    // The substep check sees the muscles' K_h through the lever: a link too light for its
    // stops reports 1.04 * 800 N m/rad more with the person (cuff 260 mm / 250 mm).
    let too_stiff = |k_h: Option<f64>| {
        let (mut rig, _) = intending_person(SimIntentProfile::Sine, 1.0);
        let sj = &mut sim_mut(&mut rig).joints[0];
        let SimLink::Pendulum(p) = &mut sj.link else {
            panic!("pendulum");
        };
        (p.com_m, p.inertia_kg_m2) = (0.0, 1e-5);
        match k_h {
            Some(k) => {
                let h = sj.human.as_mut().unwrap();
                h.intent_stiffness_nm_per_rad = k;
                h.cuff_robot_m = 0.260;
            }
            None => sj.human = None,
        }
        match Plant::new(&rig) {
            Err(exo_sim::SimError::TooStiff {
                stiffness_nm_per_rad,
                ..
            }) => stiffness_nm_per_rad,
            other => panic!("expected TooStiff, got {other:?}"),
        }
    };
    let added = too_stiff(Some(800.0)) - too_stiff(None);
    assert!((added - 832.0).abs() < 1e-9, "{added} N m/rad");
}

#[test]
fn a_band_pulls_back_only_while_stretched() {
    let moment = link_moment(&drive_elbow());
    let settle = |band: Option<SimBand>, torque: f64| {
        let mut rig = drive_elbow();
        let sj = &mut sim_mut(&mut rig).joints[0];
        sj.band = band;
        (sj.friction.coulomb_nm, sj.friction.static_nm) = (0.0, 0.0);
        let mut plant = Plant::new(&rig).unwrap();
        run(&mut plant, 6.0, torque).last().unwrap().q_rad
    };
    let band = SimBand {
        stiffness_nm_per_rad: 3.0,
        rest_rad: 0.3,
        stretched_by_flexion: true,
    };
    let free = settle(None, 1.0);
    let with = settle(Some(band), 1.0);
    let expected = bisect(|q| 1.0 - moment * q.sin() - 3.0 * (q - 0.3), 0.3, 1.5);
    println!(
        "1 N m: {:.3} deg free, {:.3} deg with the band (by hand {:.3})",
        free.to_degrees(),
        with.to_degrees(),
        expected.to_degrees()
    );
    assert!((with - expected).abs().to_degrees() < 0.02);
    // Below its rest angle the band is slack: 0.3 N m settles the same with and without.
    assert_eq!(
        settle(None, 0.3).to_bits(),
        settle(Some(band), 0.3).to_bits()
    );
}

#[test]
fn a_disturbance_pulse_acts_from_its_start_for_its_duration() {
    let mut rig = drive_elbow();
    let quiet = run(&mut Plant::new(&rig).unwrap(), 2.0, 0.5);
    sim_mut(&mut rig).disturbances = vec![SimDisturbance {
        joint: 0,
        at_s: 0.5,
        duration_s: 0.2,
        torque_nm: 1.5,
        ramp_s: 0.0,
    }];
    let pushed = run(&mut Plant::new(&rig).unwrap(), 2.0, 0.5);
    let first_change = quiet
        .iter()
        .zip(&pushed)
        .position(|(a, b)| a.q_rad != b.q_rad)
        .unwrap();
    let peak = quiet
        .iter()
        .zip(&pushed)
        .map(|(a, b)| (b.q_rad - a.q_rad).abs())
        .fold(0.0, f64::max);
    println!(
        "pulse at 0.5 s: first change at step {first_change}, peak deflection {:.2} deg",
        peak.to_degrees()
    );
    assert_eq!(
        first_change, 500,
        "the step that starts at 0.5 s is the first to feel it"
    );
    assert!(peak.to_degrees() > 1.0);
}

#[test]
fn drive_ripple_shows_on_the_torque_sensor() {
    let mut rig = drive_elbow();
    sim_mut(&mut rig).joints[0].actuator = SimActuator::Drive(SimDrive {
        ripple_fraction: 0.05,
        cogging_nm: 0.02,
        ripple_per_rev: 100.0,
        load_friction_fraction: 0.0,
        bandwidth_hz: 0.0,
        gear_stiffness_nm_per_rad: 0.0,
    });
    let mut plant = Plant::new(&rig).unwrap();
    plant.set_joint_state(0, 0.4, 0.0);
    plant.step(1e-6, &[2.0]);
    let s = (100.0f64 * reading(&plant).q_rad).sin();
    let expected = 2.0 * (1.0 + 0.05 * s) + 0.02 * s;
    assert!(
        (reading(&plant).torque_nm - expected).abs() < 1e-6,
        "{}",
        reading(&plant).torque_nm
    );
}

#[test]
fn the_drives_own_position_leads_the_joint_by_the_gears_wind_up() {
    let mut rig = drive_elbow();
    let mut plant_with = |stiffness: f64| {
        sim_mut(&mut rig).joints[0].actuator = SimActuator::Drive(SimDrive {
            gear_stiffness_nm_per_rad: stiffness,
            ..SimDrive::default()
        });
        let mut plant = Plant::new(&rig).unwrap();
        plant.set_joint_state(0, 0.4, 0.0);
        plant.step(1e-6, &[2.0]);
        reading(&plant)
    };
    // 2 N m through 1000 N m/rad: 2 mrad ahead of the link; a rigid gear shows the link.
    let soft = plant_with(1000.0);
    assert!((soft.torque_nm - 2.0).abs() < 1e-6, "{}", soft.torque_nm);
    let expected = soft.q_rad + soft.torque_nm / 1000.0;
    assert!((soft.drive_q_rad - expected).abs() < 1e-9, "{soft:?}");
    let rigid = plant_with(0.0);
    assert_eq!(rigid.drive_q_rad, rigid.q_rad);
}

#[test]
fn sensor_offset_gain_delay_and_backlash() {
    // A slow sine of drive torque makes the elbow swing; compare sensors against the truth.
    let trace = |edit: fn(&mut exo_rig::SimSensors)| {
        let mut rig = drive_elbow();
        edit(&mut sim_mut(&mut rig).joints[0].sensors);
        let mut plant = Plant::new(&rig).unwrap();
        (0..3000)
            .map(|k| {
                let t = k as f64 * DT_S;
                plant.step(DT_S, &[1.0 + (core::f64::consts::TAU * t).sin()]);
                reading(&plant)
            })
            .collect::<Vec<_>>()
    };
    let truth = trace(|_| {});
    let gain = trace(|s| {
        s.angle_offset_rad = 0.01;
        s.angle_gain_error = 0.02;
    });
    for (t, g) in truth.iter().zip(&gain) {
        assert!((g.q_rad - (1.02 * t.q_rad + 0.01)).abs() < 1e-12);
    }
    let delayed = trace(|s| s.angle_delay_s = 0.005);
    for k in 5..truth.len() {
        assert_eq!(delayed[k].q_rad.to_bits(), truth[k - 5].q_rad.to_bits());
    }
    let play = 1f64.to_radians();
    let backlash = trace(|s| s.backlash_rad = 1f64.to_radians());
    let worst = truth
        .iter()
        .zip(&backlash)
        .map(|(t, b)| (t.q_rad - b.q_rad).abs())
        .fold(0.0, f64::max);
    // The sensor side lags by up to half the play and sits still while the joint turns
    // around: count the samples after the first reversal where it does not move.
    let reversal = (1..truth.len() - 1)
        .find(|&k| truth[k].q_rad > truth[k - 1].q_rad && truth[k].q_rad > truth[k + 1].q_rad)
        .unwrap();
    let still = (reversal..truth.len() - 1)
        .take_while(|&k| backlash[k + 1].q_rad == backlash[k].q_rad)
        .count();
    println!(
        "backlash 1 deg: largest lag {:.3} deg, still for {still} ms after a reversal",
        worst.to_degrees()
    );
    assert!(worst <= 0.5 * play + 1e-12 && worst > 0.45 * play);
    assert!(still > 5);

    let noisy = trace(|s| {
        s.torque_bandwidth_hz = 10.0;
        s.force_resolution_n = 0.5;
    });
    // A 10 Hz first-order torque sensor: 63 % of a step after 1/(2 pi 10) = 15.9 ms.
    let mut rig = drive_elbow();
    sim_mut(&mut rig).joints[0].sensors.torque_bandwidth_hz = 10.0;
    let mut plant = Plant::new(&rig).unwrap();
    let step = run(&mut plant, 0.05, 1.0);
    let at_tau = step[15].torque_nm;
    println!("torque sensor at 16 ms of a 1 N m step: {at_tau:.3} N m");
    assert!((at_tau - (1.0 - (-16.0f64 / 15.915).exp())).abs() < 0.01);
    assert!(noisy.iter().all(|r| r.cuff_force_n == 0.0));
}

#[test]
fn a_pairs_neutral_angle_moves_its_symmetric_pose() {
    // With neutral 0.4 rad the pair at equal pressures balances at 0.4 rad, not at 0.
    let mut rig = pair_elbow(0.4);
    if let SimActuator::Pair(pair) = &mut sim_mut(&mut rig).joints[0].actuator {
        pair.geometry.neutral_rad = 0.4;
    }
    let plant = Plant::new(&rig).unwrap();
    let r = reading(&plant);
    assert!(
        r.torque_nm.abs() < 1e-9,
        "balanced at the neutral angle: {}",
        r.torque_nm
    );
    assert!((r.muscle_force_n[0] - r.muscle_force_n[1]).abs() < 1e-9);
}

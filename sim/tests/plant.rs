//! Physics of the simulated plant on the virtual-elbow parameters, against numbers computed
//! independently with exo-model (static balances by bisection) or by hand.

mod common;

use common::{bisect, sim_mut, virtual_elbow};
use exo_model::{RigidLink, TonduLopezMuscle};
use exo_rig::{Actuator, Rig, SimActuator, SimDrive, SimLink, TorqueDriveProfile};
use exo_sim::{JointReading, Plant, SimError};

const DT_S: f64 = 0.001; // the rig's 1 kHz period

/// The elbow's link and muscle, straight from the rig description.
fn elbow_models(rig: &Rig) -> (RigidLink, TonduLopezMuscle) {
    let sim = rig.sim.as_ref().unwrap();
    let SimLink::Pendulum(pendulum) = &sim.joints[0].link else {
        panic!("the elbow is an independent link");
    };
    (
        RigidLink::new(pendulum, &sim.joints[0], sim.gravity_m_s2),
        TonduLopezMuscle::from(&sim.pam),
    )
}

/// Static angle of the elbow at muscle pressure `pressure_pa`: where the muscle torque balances
/// gravity and spring (exo-model, independent of the integrator).
fn elbow_equilibrium_rad(rig: &Rig, pressure_pa: f64) -> f64 {
    let (link, muscle) = elbow_models(rig);
    let m = common::muscle(rig, 0);
    let limits = rig.joints[0].limits;
    let net = |q: f64| {
        let eps = m.precontraction + m.pulley_radius_m * q / m.pam_length_m;
        muscle.force_n(pressure_pa, eps) * m.pulley_radius_m - link.static_torque_nm(q)
    };
    bisect(
        net,
        limits.min_rad - exo_rig::SimEndStops::default().margin_rad,
        limits.max_rad + exo_rig::SimEndStops::default().margin_rad,
    )
}

/// Steps `plant` for `seconds` at 1 kHz with `effort`, calling `each(t, reading)` after each step.
fn run(plant: &mut Plant, seconds: f64, effort: &[f64], mut each: impl FnMut(f64, &JointReading)) {
    let mut out = [JointReading::default(); exo_rig::MAX_JOINTS];
    let steps = (seconds / DT_S).round() as usize;
    for _ in 0..steps {
        plant.step(DT_S, effort);
        plant.read(&mut out);
        each(plant.time_s(), &out[0]);
    }
}

fn reading(plant: &Plant) -> JointReading {
    let mut out = [JointReading::default()];
    plant.read(&mut out);
    out[0]
}

#[test]
fn static_equilibrium_at_0_6_mpa() {
    let rig = virtual_elbow();
    let expected = elbow_equilibrium_rad(&rig, 0.6e6);
    let mut plant = Plant::new(&rig).unwrap();
    let (mut peak, mut pressure_sum, mut samples) = (f64::MIN, 0.0, 0);
    run(&mut plant, 10.0, &[0.6e6], |t, r| {
        peak = peak.max(r.q_rad);
        if t > 9.5 {
            pressure_sum += r.pressure_pa;
            samples += 1;
        }
    });
    let end = reading(&plant);
    let mean_pressure = pressure_sum / samples as f64;
    println!(
        "equilibrium at 0.6 MPa: simulated {:.4} deg, bisection {:.4} deg (peak {:.2} deg), \
         mean measured pressure over the last 0.5 s {:.1} Pa, last {:.1} Pa, dq {:.2e} rad/s",
        end.q_rad.to_degrees(),
        expected.to_degrees(),
        peak.to_degrees(),
        mean_pressure,
        end.pressure_pa,
        end.dq_rad_s
    );
    assert!(
        (expected.to_degrees() - 80.0).abs() < 1.0,
        "the rig is tuned to settle near 80 deg"
    );
    assert!((end.q_rad - expected).abs().to_degrees() < 0.2);
    assert!(end.dq_rad_s.abs() < 1e-3);
    assert!((mean_pressure - 0.6e6).abs() < 1000.0);
    // Noise of 0.5 kPa on one sample, clamped at pressure_max: never more than 5 sigma off.
    assert!(end.pressure_pa <= 0.6e6 && end.pressure_pa > 0.6e6 - 2500.0);
}

#[test]
fn valve_step_reaches_63_percent_at_tau() {
    let mut rig = virtual_elbow();
    sim_mut(&mut rig).valve.noise_pa = 0.0;
    let tau = sim_mut(&mut rig).valve.tau_s;
    let mut plant = Plant::new(&rig).unwrap();
    let target = 0.3e6;
    let mut crossing = None;
    let mut at_tau = None;
    let h = 1e-4;
    for k in 1..=1000 {
        plant.step(h, &[target]);
        let p = reading(&plant).pressure_pa;
        let t = k as f64 * h;
        if crossing.is_none() && p >= 0.632 * target {
            crossing = Some(t);
        }
        if k == 300 {
            at_tau = Some(p);
        }
    }
    let (crossing, at_tau) = (crossing.unwrap(), at_tau.unwrap());
    println!(
        "valve 0 -> 0.3 MPa: 63.2 % reached at {:.2} ms (tau {:.1} ms); p(tau) = {:.2} % of the step",
        crossing * 1e3,
        tau * 1e3,
        100.0 * at_tau / target
    );
    assert!((crossing - tau).abs() <= 0.01 * tau);
    assert!((at_tau / target - (1.0 - (-1.0f64).exp())).abs() <= 0.01 * 0.632);
    // Exact discretisation: the step length does not matter.
    let mut coarse = Plant::new(&rig).unwrap();
    coarse.step(tau, &[target]);
    assert!((reading(&coarse).pressure_pa - at_tau).abs() < 1e-6);
}

#[test]
fn zero_pressure_rests_at_gravity_spring_balance() {
    // A preloaded return spring, so the rest position is not the start position.
    let mut rig = virtual_elbow();
    rig.sim.as_mut().unwrap().joints[0].spring_preload_nm = 0.5;
    let (link, _) = elbow_models(&rig);
    // preload + k q + m g l_c sin q = 0: 0.5 + 5.4 q + 2.207 sin q = 0 -> q about -3.77 deg.
    let rest = bisect(|q| link.static_torque_nm(q), -1.0, 1.0);
    let mut plant = Plant::new(&rig).unwrap();
    assert_eq!(reading(&plant).q_rad, 0.0, "start_deg = 0");
    let mut worst_after_settling: f64 = 0.0;
    let mut lowest = f64::MAX;
    run(&mut plant, 5.0, &[0.0], |t, r| {
        lowest = lowest.min(r.q_rad);
        if t >= 1.0 {
            worst_after_settling = worst_after_settling.max((r.q_rad - rest).abs());
        }
        // No pressure: the feedback is noise clamped at 0 (0.5 kPa sd, never 5 sd).
        assert!((0.0..2500.0).contains(&r.pressure_pa));
    });
    let end = reading(&plant);
    println!(
        "zero pressure: rest by bisection {:.4} deg, simulated {:.4} deg after 5 s, lowest {:.3} deg, \
         worst after 1 s {:.4} deg",
        rest.to_degrees(),
        end.q_rad.to_degrees(),
        lowest.to_degrees(),
        worst_after_settling.to_degrees()
    );
    assert!((rest.to_degrees() + 3.767).abs() < 0.001);
    assert!(worst_after_settling.to_degrees() < 0.5);
    // The smoothed Coulomb law has no stiction: it creeps the last 0.1 deg (time constant
    // (F_c / v_s) / k = 20 / 7.6 = 2.6 s) where a real joint would stick within F_c / k = 0.8 deg.
    assert!((end.q_rad - rest).abs().to_degrees() < 0.15);
    assert!(
        lowest > rig.joints[0].limits.min_rad,
        "no overshoot past the soft limit"
    );
}

#[test]
fn free_oscillation_decays() {
    let rig = virtual_elbow();
    let (link, _) = elbow_models(&rig);
    let rest = bisect(|q| link.static_torque_nm(q), -1.0, 1.0);
    // Mechanical energy above rest, with what the end stop stores while in contact (the swing
    // from 40 deg through rest at -4 deg reaches the lower stop at -15 deg).
    let stop_min = rig.joints[0].limits.min_rad - exo_rig::SimEndStops::default().margin_rad;
    let energy = |r: &JointReading| {
        let pen = (stop_min - r.q_rad).max(0.0);
        link.kinetic_energy_j(r.dq_rad_s) + link.potential_energy_j(r.q_rad)
            - link.potential_energy_j(rest)
            + 0.5 * exo_rig::SimEndStops::default().stiffness_nm_per_rad * pen * pen
    };
    let mut plant = Plant::new(&rig).unwrap();
    plant.set_joint_state(0, 40f64.to_radians(), 0.0);
    let e0 = energy(&reading(&plant));
    let (mut amp_1s, mut amp_5s, mut lowest) = (0.0f64, 0.0f64, f64::MAX);
    let (mut prev, mut worst_rise) = (e0, 0.0f64);
    run(&mut plant, 6.0, &[0.0], |t, r| {
        let dev = (r.q_rad - rest).abs();
        if (1.0..2.0).contains(&t) {
            amp_1s = amp_1s.max(dev);
        }
        if (5.0..6.0).contains(&t) {
            amp_5s = amp_5s.max(dev);
        }
        lowest = lowest.min(r.q_rad);
        let e = energy(r);
        worst_rise = worst_rise.max(e - prev);
        prev = e;
    });
    println!(
        "free oscillation from 40 deg: energy {:.4} J at start, {:.3e} J at 6 s; amplitude in \
         [1, 2) s {:.4} deg, in [5, 6) s {:.3e} deg; lowest {:.2} deg; largest energy rise over \
         1 ms {:.3e} J",
        e0,
        prev,
        amp_1s.to_degrees(),
        amp_5s.to_degrees(),
        lowest.to_degrees(),
        worst_rise
    );
    assert!(amp_5s < amp_1s);
    assert!(amp_1s.to_degrees() < 40.0);
    assert!(prev < 1e-3 * e0);
    // No input: the mechanical energy only falls, up to symplectic Euler's own wobble of the
    // sampled energy, O(h w / 2) relative.
    assert!(worst_rise < 1e-3 * e0);
}

#[test]
fn undamped_oscillation_keeps_its_energy() {
    // Without friction the integrator alone decides the energy: symplectic Euler keeps it
    // within O(h w) for ever, explicit Euler would grow it by (h w)^2 per substep
    // (1e5 substeps * 1.6e-6 = +17 % in 10 s here). 8 deg either side of rest (-3.98 deg)
    // keeps clear of the end stop at -15 deg.
    let mut rig = virtual_elbow();
    let sj = &mut sim_mut(&mut rig).joints[0];
    sj.friction.viscous_nm_s_per_rad = 0.0;
    sj.friction.coulomb_nm = 0.0;
    sj.friction.static_nm = 0.0;
    let (link, _) = elbow_models(&rig);
    let rest = bisect(|q| link.static_torque_nm(q), -1.0, 1.0);
    let energy = |r: &JointReading| {
        link.kinetic_energy_j(r.dq_rad_s) + link.potential_energy_j(r.q_rad)
            - link.potential_energy_j(rest)
    };
    let mut plant = Plant::new(&rig).unwrap();
    plant.set_joint_state(0, rest + 8f64.to_radians(), 0.0);
    let e0 = energy(&reading(&plant));
    let (mut worst, mut lowest, mut crossings, mut prev_side) = (0.0f64, 0.0f64, 0, true);
    run(&mut plant, 10.0, &[0.0], |_, r| {
        worst = worst.max((energy(r) - e0).abs());
        lowest = lowest.min(r.q_rad);
        if (r.q_rad > rest) != prev_side {
            crossings += 1;
            prev_side = r.q_rad > rest;
        }
    });
    let drift = energy(&reading(&plant)) - e0;
    println!(
        "undamped, 8 deg from rest: energy {e0:.5} J, largest deviation over 10 s {:.3e} J \
         ({:.4} %), drift at 10 s {drift:.3e} J, lowest {:.2} deg, {crossings} crossings of rest",
        worst,
        100.0 * worst / e0,
        lowest.to_degrees()
    );
    assert!(lowest > rig.joints[0].limits.min_rad - exo_rig::SimEndStops::default().margin_rad);
    // w = sqrt((5 + 2.207) / 0.04375) = 12.8 rad/s: 2 crossings per period, 41 in 10 s.
    assert!((39..=43).contains(&crossings));
    assert!(worst < 2e-3 * e0);
}

#[test]
fn end_stops_hold_past_the_limits() {
    let rig = virtual_elbow();
    let limits = rig.joints[0].limits;
    let margin = 12f64.to_radians(); // 10 deg to the stop + 2 deg into it
    // +-20 N m steps from rest throw the joint into its stops (about 25 rad/s at impact);
    // 60 N m, twice the muscle's strongest pull, pushes it from the soft limit.
    for (torque, start) in [(20.0, 0.0), (-20.0, 0.0), (60.0, limits.max_rad)] {
        let mut plant = Plant::new(&rig).unwrap();
        plant.set_joint_state(0, start, 0.0);
        plant.set_external_torque(0, torque);
        let (mut hi, mut lo, mut fastest) = (f64::MIN, f64::MAX, 0.0f64);
        run(&mut plant, 3.0, &[0.0], |_, r| {
            hi = hi.max(r.q_rad);
            lo = lo.min(r.q_rad);
            fastest = fastest.max(r.dq_rad_s.abs());
        });
        let end = reading(&plant);
        println!(
            "external {torque:+} N m from {:.0} deg: extreme {:.3} deg, final {:.3} deg, fastest \
             {fastest:.1} rad/s (limits {:.0}..{:.0} deg, stops at {:.0}/{:.0} deg)",
            start.to_degrees(),
            if torque > 0.0 { hi } else { lo }.to_degrees(),
            end.q_rad.to_degrees(),
            limits.min_rad.to_degrees(),
            limits.max_rad.to_degrees(),
            (limits.min_rad - exo_rig::SimEndStops::default().margin_rad).to_degrees(),
            (limits.max_rad + exo_rig::SimEndStops::default().margin_rad).to_degrees(),
        );
        if torque > 0.0 {
            assert!(hi > limits.max_rad, "the software limit can be exceeded");
            assert!(hi < limits.max_rad + margin);
            assert!(
                end.q_rad > limits.max_rad + exo_rig::SimEndStops::default().margin_rad,
                "resting in the stop"
            );
        } else {
            assert!(lo < limits.min_rad);
            assert!(lo > limits.min_rad - margin);
            assert!(end.q_rad < limits.min_rad - exo_rig::SimEndStops::default().margin_rad);
        }
        assert!(
            end.dq_rad_s.abs() < 1e-3,
            "at rest in the stop, not bouncing"
        );
    }
}

#[test]
fn same_seed_is_bit_identical_and_seeds_differ_in_noise() {
    let rig = virtual_elbow();
    let mut other_seed = rig.clone();
    sim_mut(&mut other_seed).seed = 2;
    let mut noiseless = rig.clone();
    sim_mut(&mut noiseless).valve.noise_pa = 0.0;
    sim_mut(&mut noiseless).joints[0].sensors.torque_noise_nm = 0.0;

    let mut plants = [
        Plant::new(&rig).unwrap(),
        Plant::new(&rig).unwrap(),
        Plant::new(&other_seed).unwrap(),
        Plant::new(&noiseless).unwrap(),
    ];
    let bits = |r: &JointReading| {
        [
            r.q_rad.to_bits(),
            r.dq_rad_s.to_bits(),
            r.pressure_pa.to_bits(),
            r.torque_nm.to_bits(),
        ]
    };
    let (mut differing, mut residual_sq, mut residuals) = (0, 0.0, 0);
    for k in 0..1000 {
        let t = k as f64 * DT_S;
        let effort = [0.3e6 + 0.2e6 * (std::f64::consts::TAU * 2.0 * t).sin()];
        let mut r = [JointReading::default(); 4];
        for (plant, out) in plants.iter_mut().zip(r.iter_mut()) {
            plant.step(DT_S, &effort);
            *out = reading(plant);
        }
        assert_eq!(
            bits(&r[0]),
            bits(&r[1]),
            "step {k}: same seed, same readings"
        );
        // Noise never feeds back into the mechanics.
        assert_eq!(r[0].q_rad.to_bits(), r[2].q_rad.to_bits());
        assert_eq!(r[0].q_rad.to_bits(), r[3].q_rad.to_bits());
        if r[0].pressure_pa != r[2].pressure_pa {
            differing += 1;
        }
        if t >= 0.1 {
            residual_sq += (r[0].pressure_pa - r[3].pressure_pa).powi(2);
            residuals += 1;
        }
    }
    let sd = (residual_sq / residuals as f64).sqrt();
    println!(
        "determinism: 1000 steps bit-identical; seeds 1 vs 2 differ in pressure on {differing} of \
         1000 steps; pressure noise sd {sd:.1} Pa (configured 500 Pa)"
    );
    assert!(differing >= 990);
    // 900 samples: the sd estimate has a relative standard error of 1/sqrt(1800) = 2.4 %.
    assert!((sd - 500.0).abs() < 50.0);
}

/// The elbow driven by a torque drive instead of the muscle, with no spring: the drive holds
/// gravity alone.
fn torque_driven_elbow(torque_max_nm: f64) -> Rig {
    let mut rig = virtual_elbow();
    rig.joints[0].actuator = Actuator::TorqueDrive(TorqueDriveProfile {
        torque_max_nm,
        counts_per_nm: 1000.0,
        position: None,
    });
    let sj = &mut sim_mut(&mut rig).joints[0];
    sj.spring_nm_per_rad = 0.0;
    sj.spring_preload_nm = 0.0;
    sj.actuator = SimActuator::Drive(SimDrive::default());
    rig
}

#[test]
fn torque_drive_holds_against_gravity() {
    // Without Coulomb friction first: the smoothed law would creep the last degree for tens
    // of seconds (see the friction-band check below).
    let mut rig = torque_driven_elbow(5.0);
    let friction = &mut sim_mut(&mut rig).joints[0].friction;
    friction.coulomb_nm = 0.0;
    friction.static_nm = 0.0;
    let mut plant = Plant::new(&rig).unwrap();
    let mut torque_sum = 0.0;
    run(&mut plant, 5.0, &[1.0], |t, r| {
        assert_eq!(r.pressure_pa, 0.0, "no valve");
        if t > 4.0 {
            torque_sum += r.torque_nm;
        }
    });
    let end = reading(&plant);
    // 1 N m = m g l_c sin q = 1.5 * 9.81 * 0.15 sin q = 2.20725 sin q
    // -> q = asin(0.453052) = 26.940 deg.
    let expected = (1.0f64 / 2.20725).asin();
    println!(
        "torque drive 1 N m vs gravity: simulated {:.4} deg, by hand {:.4} deg; mean torque reading {:.4} N m",
        end.q_rad.to_degrees(),
        expected.to_degrees(),
        torque_sum / 1000.0
    );
    assert!((expected.to_degrees() - 26.940).abs() < 1e-3);
    assert!((end.q_rad - expected).abs().to_degrees() < 0.05);
    assert!((torque_sum / 1000.0 - 1.0).abs() < 0.002);

    // With the rig's 0.1 N m Coulomb friction a real joint sticks anywhere in the friction
    // band |1 - 2.20725 sin q| <= 0.1, 24.25..29.70 deg; the smooth law ends inside it.
    let rig = torque_driven_elbow(5.0);
    let mut plant = Plant::new(&rig).unwrap();
    run(&mut plant, 5.0, &[1.0], |_, _| {});
    let q = reading(&plant).q_rad.to_degrees();
    println!("torque drive 1 N m with Coulomb friction: {q:.3} deg after 5 s");
    assert!((24.25..29.70).contains(&q));

    // Beyond torque_max the drive saturates: 5 N m > m g l_c, so the joint ends in the upper stop.
    let mut saturated = Plant::new(&rig).unwrap();
    // Torque noise 0.01 N m sd: never 6 sd off.
    run(&mut saturated, 3.0, &[50.0], |_, r| {
        assert!((r.torque_nm - 5.0).abs() < 0.06)
    });
    let stop = rig.joints[0].limits.max_rad + exo_rig::SimEndStops::default().margin_rad;
    let q = reading(&saturated).q_rad;
    // In the stop: (5 - 2.20725 sin 95 deg) / 5000 N m/rad = 5.6e-4 rad = 0.032 deg past it.
    println!(
        "torque drive saturated at 5 N m: {:.4} deg, stop at {:.0} deg",
        q.to_degrees(),
        stop.to_degrees()
    );
    assert!((q - stop).to_degrees() > 0.02 && (q - stop).to_degrees() < 0.045);
}

#[test]
fn substeps_do_not_depend_on_the_step_length() {
    let rig = virtual_elbow();
    let (mut fine, mut coarse) = (Plant::new(&rig).unwrap(), Plant::new(&rig).unwrap());
    for _ in 0..100 {
        for _ in 0..10 {
            fine.step(0.001, &[0.5e6]);
        }
        coarse.step(0.010, &[0.5e6]);
    }
    let (a, b) = (reading(&fine), reading(&coarse));
    assert_eq!(a.q_rad.to_bits(), b.q_rad.to_bits());
    assert_eq!(a.dq_rad_s.to_bits(), b.dq_rad_s.to_bits());
    assert!((fine.time_s() - 1.0).abs() < 1e-12 && (coarse.time_s() - 1.0).abs() < 1e-12);
}

#[test]
fn efforts_outside_the_range_are_clamped() {
    let mut rig = virtual_elbow();
    sim_mut(&mut rig).valve.noise_pa = 0.0;
    let mut over = Plant::new(&rig).unwrap();
    over.step(1.0, &[2.0e6]);
    assert!((reading(&over).pressure_pa - 0.6e6).abs() < 1.0);
    let mut nan = Plant::new(&rig).unwrap();
    nan.step(1.0, &[0.6e6]);
    nan.step(1.0, &[f64::NAN]); // vents
    assert!(reading(&nan).pressure_pa < 1.0);
    let mut missing = Plant::new(&rig).unwrap();
    missing.step(1.0, &[]);
    assert_eq!(reading(&missing).pressure_pa, 0.0);
    // A bad dt does nothing.
    let before = reading(&missing);
    missing.step(f64::NAN, &[0.6e6]);
    missing.step(-1.0, &[0.6e6]);
    assert_eq!(missing.time_s(), 1.0);
    assert_eq!(reading(&missing), before);
}

#[test]
fn state_and_external_torque_can_be_forced() {
    let rig = virtual_elbow();
    let mut plant = Plant::new(&rig).unwrap();
    assert_eq!(plant.joint_count(), 1);
    plant.set_joint_state(0, 0.5, -1.0);
    let r = reading(&plant);
    assert_eq!((r.q_rad, r.dq_rad_s), (0.5, -1.0));
    // Holding exactly the static torque from rest keeps the joint where it is.
    let (link, _) = elbow_models(&rig);
    plant.set_joint_state(0, 0.5, 0.0);
    plant.set_external_torque(0, link.static_torque_nm(0.5));
    plant.step(1.0, &[0.0]);
    assert!((reading(&plant).q_rad - 0.5).abs() < 1e-9);
}

#[test]
fn bad_rigs_are_refused() {
    let mut rig = virtual_elbow();
    rig.sim = None;
    assert!(matches!(Plant::new(&rig), Err(SimError::NoSimSection)));

    let mut rig = virtual_elbow();
    sim_mut(&mut rig).joints.clear();
    assert!(matches!(
        Plant::new(&rig),
        Err(SimError::JointCountMismatch {
            rig_joints: 1,
            sim_joints: 0
        })
    ));

    let mut rig = virtual_elbow();
    sim_mut(&mut rig).valve.tau_s = -0.01;
    let err = Plant::new(&rig).unwrap_err();
    assert_eq!(
        err.to_string(),
        "sim.valve.tau_s = -0.01 s: must be finite and >= 0"
    );

    let mut rig = virtual_elbow();
    sim_mut(&mut rig).joints[0].friction.coulomb_nm = f64::NAN;
    assert!(matches!(
        Plant::new(&rig),
        Err(SimError::BadParameter {
            field: "coulomb_nm",
            ..
        })
    ));

    let mut rig = virtual_elbow();
    sim_mut(&mut rig).pam.braid_angle_rad = 60f64.to_radians();
    assert!(matches!(
        Plant::new(&rig),
        Err(SimError::BadParameter {
            field: "braid_angle_rad",
            ..
        })
    ));

    // 1e-5 kg m^2 on the axis with a 5000 N m/rad stop: w = 22000 rad/s, over 5000.
    let mut rig = virtual_elbow();
    let link = common::pendulum_mut(&mut rig, 0);
    link.com_m = 0.0;
    link.inertia_kg_m2 = 1e-5;
    let err = Plant::new(&rig).unwrap_err();
    assert!(matches!(err, SimError::TooStiff { joint: 0, .. }), "{err}");
    println!("{err}");
}

#[test]
fn joints_are_independent_and_read_fills_only_its_joints() {
    // The elbow plus a torque-driven copy of it: the elbow's motion must not change.
    let single = virtual_elbow();
    let mut double = virtual_elbow();
    let mut second = double.joints[0].clone();
    second.name = "elbow_drive".into();
    second.actuator = Actuator::TorqueDrive(TorqueDriveProfile {
        torque_max_nm: 5.0,
        counts_per_nm: 1000.0,
        position: None,
    });
    double.joints.push(second);
    let mut sj = sim_mut(&mut double).joints[0].clone();
    sj.actuator = SimActuator::Drive(SimDrive::default());
    sim_mut(&mut double).joints.push(sj);

    let (mut a, mut b) = (Plant::new(&single).unwrap(), Plant::new(&double).unwrap());
    assert_eq!(b.joint_count(), 2);
    b.set_external_torque(1, -1.0);
    let sentinel = JointReading {
        q_rad: 123.0,
        ..JointReading::default()
    };
    let mut out = [sentinel; 3];
    for k in 0..2000 {
        let p = if k < 1000 { 0.4e6 } else { 0.2e6 };
        a.step(DT_S, &[p]);
        b.step(DT_S, &[p, 3.0]);
    }
    b.read(&mut out);
    assert_eq!(out[0].q_rad.to_bits(), reading(&a).q_rad.to_bits());
    assert_ne!(out[1].q_rad, out[0].q_rad);
    assert_eq!(out[1].pressure_pa, 0.0);
    assert_eq!(out[2], sentinel, "entries past joint_count are left alone");
}

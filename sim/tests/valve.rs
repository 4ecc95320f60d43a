//! The VPPM-6L valve model beyond its first-order lag: transport delay (`delay_s`) and
//! pressure rate limit (`rate_limit_pa_s`), and determinism with every effect on.

mod common;

use exo_sim::{JointReading, Plant};

/// Substep of the plant and step of these tests, s: one reading per substep.
const H: f64 = Plant::SUBSTEP_S;

/// The virtual elbow without pressure noise, `edit`ed.
fn plant(edit: impl FnOnce(&mut exo_rig::SimConfig)) -> Plant {
    let mut rig = common::virtual_elbow();
    let sim = common::sim_mut(&mut rig);
    sim.valve.noise_pa = 0.0;
    edit(sim);
    Plant::new(&rig).expect("virtual elbow")
}

fn pressure(plant: &Plant) -> f64 {
    let mut out = [JointReading::default(); 1];
    plant.read(&mut out);
    out[0].pressure_pa
}

/// Time after a 0.3 MPa step at t = 0 when the pressure first leaves zero, s.
fn response_start(delay_s: f64) -> f64 {
    let mut plant = plant(|sim| sim.valve.delay_s = delay_s);
    for k in 1..=20_000 {
        plant.step(H, &[0.3e6]);
        if pressure(&plant) > 0.0 {
            return k as f64 * H;
        }
    }
    panic!("no response");
}

#[test]
fn delay_postpones_the_response_by_delay_ms_within_one_substep() {
    let base = response_start(0.0);
    assert!(
        base <= H + 1e-12,
        "no delay: responds within the first substep ({base})"
    );
    for delay_ms in [0.5, 5.0, 12.3, 100.0] {
        let delay = delay_ms * 1e-3;
        let start = response_start(delay);
        assert!(
            (start - base - delay).abs() <= H + 1e-12,
            "delay {delay_ms} ms: response starts {:.4} ms after the step",
            start * 1e3
        );
    }
}

#[test]
fn delay_shifts_the_whole_response_at_1_khz() {
    // Stepped at 1 kHz like the loop: the delayed pressure is the undelayed one 5 ms later.
    let mut fast = plant(|_| {});
    let mut late = plant(|sim| sim.valve.delay_s = 0.005);
    let mut undelayed = Vec::new();
    for k in 0..200 {
        let effort = if k < 100 { 0.3e6 } else { 0.1e6 };
        fast.step(0.001, &[effort]);
        late.step(0.001, &[effort]);
        undelayed.push(pressure(&fast));
        if k >= 5 {
            let expected = undelayed[k - 5];
            let got = pressure(&late);
            assert!((got - expected).abs() < 1e-6, "k {k}: {got} vs {expected}");
        } else {
            assert_eq!(pressure(&late), 0.0);
        }
    }
}

#[test]
fn rate_limit_bounds_the_pressure_slope() {
    let rate = 1.0e6; // 1 MPa/s, well below the 30 ms lag's 0.6 MPa / 30 ms = 20 MPa/s
    let mut plant = plant(|sim| sim.valve.rate_limit_pa_s = rate);
    let mut last = pressure(&plant);
    let mut steepest: f64 = 0.0;
    for k in 0..2000 {
        let effort = if k < 1000 { 0.6e6 } else { 0.0 };
        plant.step(0.001, &[effort]);
        let p = pressure(&plant);
        steepest = steepest.max((p - last).abs() / 0.001);
        last = p;
    }
    assert!(steepest <= rate * (1.0 + 1e-9), "slope {steepest} Pa/s");
    assert!(
        steepest >= 0.999 * rate,
        "the limit is reached: {steepest} Pa/s"
    );
    // Up at 1 MPa/s from 0: 0.5 MPa after 0.5 s, not the lag's 0.6 MPa.
    let mut again = self::plant(|sim| sim.valve.rate_limit_pa_s = rate);
    for _ in 0..500 {
        again.step(0.001, &[0.6e6]);
    }
    assert!(
        (pressure(&again) - 0.5e6).abs() < 1.0,
        "{}",
        pressure(&again)
    );
}

#[test]
fn zero_rate_limit_and_delay_change_nothing() {
    let mut a = plant(|_| {});
    let mut b = plant(|sim| {
        sim.valve.rate_limit_pa_s = 0.0;
        sim.valve.delay_s = 0.0;
    });
    for k in 0..500 {
        let e = if k < 250 { 0.4e6 } else { 0.05e6 };
        a.step(0.001, &[e]);
        b.step(0.001, &[e]);
        assert_eq!(pressure(&a).to_bits(), pressure(&b).to_bits());
    }
}

#[test]
fn same_seed_is_bit_identical_with_every_effect_on() {
    let make = || {
        let mut rig = common::virtual_elbow();
        let sim = common::sim_mut(&mut rig);
        sim.valve.delay_s = 0.008;
        sim.valve.rate_limit_pa_s = 3.0e6;
        sim.pam_hysteresis.enabled = true;
        Plant::new(&rig).unwrap()
    };
    let (mut a, mut b) = (make(), make());
    let (mut ra, mut rb) = ([JointReading::default(); 1], [JointReading::default(); 1]);
    for k in 0..3000 {
        let e = 0.15e6 * (1.0 - (k as f64 * 0.002).cos());
        a.step(0.001, &[e]);
        b.step(0.001, &[e]);
        a.read(&mut ra);
        b.read(&mut rb);
        assert_eq!(format!("{:?}", ra), format!("{:?}", rb));
        assert_eq!(ra[0].q_rad.to_bits(), rb[0].q_rad.to_bits());
        assert_eq!(ra[0].torque_nm.to_bits(), rb[0].torque_nm.to_bits());
    }
}

#[test]
fn bad_valve_and_hysteresis_parameters_are_refused() {
    let refuse = |edit: fn(&mut exo_rig::SimConfig), expected: &str| {
        let mut rig = common::virtual_elbow();
        edit(common::sim_mut(&mut rig));
        let err = Plant::new(&rig).expect_err(expected).to_string();
        assert!(err.contains(expected), "{err}");
    };
    refuse(|s| s.valve.delay_s = -0.001, "sim.valve.delay_s");
    refuse(|s| s.valve.delay_s = f64::NAN, "sim.valve.delay_s");
    refuse(
        |s| s.valve.rate_limit_pa_s = -1.0,
        "sim.valve.rate_limit_pa_s",
    );
    refuse(
        |s| {
            s.pam_hysteresis.enabled = true;
            s.pam_hysteresis.asymmetry = 1.0;
        },
        "sim.pam.hysteresis.asymmetry",
    );
    refuse(
        |s| {
            s.pam_hysteresis.enabled = true;
            s.pam_hysteresis.presliding_contraction = 0.0;
        },
        "sim.pam.hysteresis.presliding_contraction",
    );
    refuse(
        |s| {
            s.pam_hysteresis.enabled = true;
            s.pam_hysteresis.viscous_n_s = 1e9;
        },
        "sim.pam.hysteresis.viscous_n_s",
    );
}

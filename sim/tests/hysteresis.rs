//! Acceptance test of the muscle hysteresis against 000_e3691d2c67c97e6f.txt sec. II, Fig. 2:
//! the virtual elbow driven open loop by a 0-5 V sinusoidal valve command (0-0.3 MPa setpoint
//! at the VPPM-6L's 0.06 MPa/V) at 0.05, 0.1 and 0.2 Hz. With `[sim.pam.hysteresis]` on, the
//! command-angle loop must (a) widen strictly with frequency, (b) be asymmetric, and (c) be
//! much larger than the loop the plant's dynamics alone (valve lag, inertia, joint friction)
//! trace with it off.
//!
//! The loop is taken over the last full period of one settling period plus two periods,
//! stepped at 1 kHz like the control loop: x = command voltage (V), y = joint angle (deg).
//!
//! Asymmetry measures, both printed:
//!
//! - width asymmetry `A_w = (w_hi - w_lo) / (w_hi + w_lo)`, where `w(u)` is the angle gap
//!   between the falling and the rising branch at command `u`, taken at a quarter (1.25 V)
//!   and three quarters (3.75 V) of the range: 0 for a loop as wide below mid-range as above;
//!   reported only (the plant's own angle-per-volt curve shapes it as much as the friction
//!   does: the hysteresis-off loop has one too).
//! - direction asymmetry `A_d = (d_rise - d_fall) / (d_rise + d_fall)` at mid-range (2.5 V),
//!   where `d_rise` (`d_fall`) is how far the rising (falling) branch lies below (above) the
//!   middle of the hysteresis-off loop: 0 when the loop straddles the frictionless curve
//!   evenly, which any symmetric hysteresis model (classic Bouc-Wen, Prandtl-Ishlinskii) does;
//!   asserted above 0.1 at every frequency (it follows the `asymmetry` parameter, 0.3 by
//!   default).

mod common;

use exo_sim::{JointReading, Plant};

/// VPPM-6L: 0.6 MPa over 10 V.
const PA_PER_V: f64 = 0.06e6;
/// Peak of the command, V (0-5 V, as in Fig. 2).
const PEAK_V: f64 = 5.0;
/// Control period, s.
const DT_S: f64 = 0.001;

/// One recorded period: (command V, angle deg) pairs, starting at the command's trough.
struct Loop {
    points: Vec<(f64, f64)>,
}

impl Loop {
    /// Area enclosed (shoelace), V deg.
    fn area(&self) -> f64 {
        let n = self.points.len();
        let mut twice = 0.0;
        for i in 0..n {
            let (x0, y0) = self.points[i];
            let (x1, y1) = self.points[(i + 1) % n];
            twice += x0 * y1 - x1 * y0;
        }
        (0.5 * twice).abs()
    }

    /// Angle on the rising (first half) or falling (second half) branch at command `u`, deg,
    /// interpolated linearly.
    fn branch_at(&self, rising: bool, u: f64) -> f64 {
        let half = self.points.len() / 2;
        let branch = if rising {
            &self.points[..=half]
        } else {
            &self.points[half..]
        };
        for pair in branch.windows(2) {
            let ((x0, y0), (x1, y1)) = (pair[0], pair[1]);
            if (x0 - u) * (x1 - u) <= 0.0 && x0 != x1 {
                return y0 + (y1 - y0) * (u - x0) / (x1 - x0);
            }
        }
        panic!("command {u} V not crossed on the branch");
    }

    /// Gap falling minus rising branch at command `u`, deg.
    fn width_at(&self, u: f64) -> f64 {
        self.branch_at(false, u) - self.branch_at(true, u)
    }

    /// Width asymmetry `A_w` (see the module docs).
    fn width_asymmetry(&self) -> f64 {
        let (lo, hi) = (self.width_at(0.25 * PEAK_V), self.width_at(0.75 * PEAK_V));
        (hi - lo) / (hi + lo)
    }
}

/// Runs the virtual elbow open loop under `u(t) = 2.5 V (1 - cos 2 pi f t)` for three periods
/// and returns the last one.
fn run(freq_hz: f64, hysteresis: bool) -> Loop {
    let mut rig = common::virtual_elbow();
    let sim = common::sim_mut(&mut rig);
    sim.pam_hysteresis.enabled = hysteresis;
    let mut plant = Plant::new(&rig).expect("virtual elbow");
    let per_period = (1.0 / (freq_hz * DT_S)).round() as usize;
    let mut out = [JointReading::default(); 1];
    let mut points = Vec::with_capacity(per_period);
    for k in 0..3 * per_period {
        let t = k as f64 * DT_S;
        let u = 0.5 * PEAK_V * (1.0 - (core::f64::consts::TAU * freq_hz * t).cos());
        if k >= 2 * per_period {
            plant.read(&mut out);
            points.push((u, out[0].q_rad.to_degrees()));
        }
        plant.step(DT_S, &[u * PA_PER_V]);
    }
    Loop { points }
}

/// Direction asymmetry `A_d` of `on` against the middle of `off` at mid-range.
fn direction_asymmetry(on: &Loop, off: &Loop) -> f64 {
    let u = 0.5 * PEAK_V;
    let middle = 0.5 * (off.branch_at(true, u) + off.branch_at(false, u));
    let rise = middle - on.branch_at(true, u);
    let fall = on.branch_at(false, u) - middle;
    (rise - fall) / (rise + fall)
}

#[test]
fn loop_widens_with_frequency_is_asymmetric_and_comes_from_the_hysteresis() {
    let freqs = [0.05, 0.1, 0.2];
    let mut areas_on = Vec::new();
    for &f in &freqs {
        let on = run(f, true);
        let off = run(f, false);
        let (a_on, a_off) = (on.area(), off.area());
        let a_w = on.width_asymmetry();
        let a_d = direction_asymmetry(&on, &off);
        println!(
            "{f:>4} Hz: area on {a_on:7.3} V deg, off {a_off:6.3} V deg, on/off {:6.1}; \
             width at 1.25/3.75 V {:.2}/{:.2} deg, A_w = {a_w:.3} (off {:.3}); A_d = {a_d:.3}; \
             angle {:.1}..{:.1} deg",
            a_on / a_off,
            on.width_at(1.25),
            on.width_at(3.75),
            off.width_asymmetry(),
            on.points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
            on.points
                .iter()
                .map(|p| p.1)
                .fold(f64::NEG_INFINITY, f64::max),
        );
        // (b) asymmetric: the rising branch sits clearly further from the frictionless
        // response than the falling one.
        assert!(a_d > 0.1, "{f} Hz: direction asymmetry {a_d}");
        // (c) the hysteresis, not the plant's lags, makes the loop.
        assert!(a_on > 2.5 * a_off, "{f} Hz: area on {a_on}, off {a_off}");
        areas_on.push(a_on);
    }
    // (a) rate dependence: strictly wider from 0.05 to 0.1 to 0.2 Hz.
    assert!(
        areas_on[0] < areas_on[1] && areas_on[1] < areas_on[2],
        "areas {areas_on:?}"
    );
}

#[test]
fn hysteresis_is_deterministic() {
    let a = run(0.2, true);
    let b = run(0.2, true);
    assert!(
        a.points
            .iter()
            .zip(&b.points)
            .all(|(p, q)| p.0.to_bits() == q.0.to_bits() && p.1.to_bits() == q.1.to_bits())
    );
}

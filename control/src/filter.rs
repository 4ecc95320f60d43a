//! The critically damped second-order low-pass the interaction estimators filter with: one
//! filter on every signal, so that every term of an estimate has the same delay.

/// A critically damped second-order low-pass `G = w^2 / (s + w)^2`, stepped by
/// semi-implicit Euler: `a = w^2 (x - p) - 2 w v`, `v += a dt`, `p += v dt`. Over a step,
/// `a` is the filtered second difference of the input: `(p' - 2 p + p'') / dt^2` of the
/// output is exactly `G` applied to the input's backward second difference, which is what
/// makes `M a` of the angle's filter and `p` of the torques' filters consistent.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SecondOrderFilter {
    /// Output `G x`.
    pub p: f64,
    /// Its rate.
    pub v: f64,
}

impl SecondOrderFilter {
    /// At rest at `x`, moving at `rate`.
    pub fn at(x: f64, rate: f64) -> SecondOrderFilter {
        SecondOrderFilter { p: x, v: rate }
    }

    /// One step of `dt_s` with input `x`; returns the acceleration `a` of the step.
    pub fn step(&mut self, x: f64, w: f64, dt_s: f64) -> f64 {
        let a = w * w * (x - self.p) - 2.0 * w * self.v;
        self.v += a * dt_s;
        self.p += self.v * dt_s;
        a
    }
}

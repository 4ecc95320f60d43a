//! Joint friction torque: viscous, smoothed Coulomb and Stribeck, in one [`JointFriction`].
//!
//! ```text
//! tau_f(v) = b v + [F_c + (F_s - F_c) exp(-(v / v_s)^2)] tanh(v / v_eps)
//! ```
//!
//! `v` joint velocity (rad/s), `b` viscous coefficient, `F_c` Coulomb level, `F_s` static
//! (breakaway) level, `v_s` Stribeck velocity, `v_eps` smoothing velocity. The torque
//! *resists* motion: it has the sign of `v`, and the equation of motion is
//! `M ddq + H + G = tau_drive - tau_f(dq)`. This is the friction part of the extra term `xi`
//! of `001_39357a64c1087311.txt` eq. (3), which [`crate::chain`] leaves out.

/// Friction of one joint. Every coefficient zero means "off"; [`JointFriction::NONE`] is all
/// zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointFriction {
    /// Viscous coefficient `b`, N m s/rad.
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb (kinetic) level `F_c`, N m.
    pub coulomb_nm: f64,
    /// Static (breakaway) level `F_s`, N m. The Stribeck term `(F_s - F_c) exp(-(v/v_s)^2)`
    /// is on only when `F_s > F_c` and `v_s > 0`.
    pub static_nm: f64,
    /// Stribeck velocity `v_s` at which the excess over Coulomb has fallen to `1/e`, rad/s.
    pub stribeck_velocity_rad_s: f64,
    /// Smoothing velocity `v_eps` of `tanh(v / v_eps)`, which replaces `sign(v)`, rad/s: the
    /// Coulomb and Stribeck terms reach 76 % of their level at `|v| = v_eps` and 99.5 % at
    /// `3 v_eps`; near zero they act as a viscous damper of slope `(F_s or F_c) / v_eps`,
    /// which an explicit integrator step must resolve (`dt << J v_eps / F`). Zero selects
    /// the discontinuous `sign(v)` with `sign(0) = 0`.
    pub smoothing_velocity_rad_s: f64,
}

impl JointFriction {
    /// No friction.
    pub const NONE: JointFriction = JointFriction {
        viscous_nm_s_per_rad: 0.0,
        coulomb_nm: 0.0,
        static_nm: 0.0,
        stribeck_velocity_rad_s: 0.0,
        smoothing_velocity_rad_s: 0.0,
    };

    /// Friction torque at joint velocity `velocity_rad_s` (rad/s), N m, with the sign of the
    /// velocity (it opposes motion).
    #[inline]
    pub fn torque_nm(&self, velocity_rad_s: f64) -> f64 {
        let v = velocity_rad_s;
        let direction = if self.smoothing_velocity_rad_s > 0.0 {
            (v / self.smoothing_velocity_rad_s).tanh()
        } else if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        let excess = self.static_nm - self.coulomb_nm;
        let stribeck = if excess > 0.0 && self.stribeck_velocity_rad_s > 0.0 {
            let x = v / self.stribeck_velocity_rad_s;
            excess * (-x * x).exp()
        } else {
            0.0
        };
        self.viscous_nm_s_per_rad * v + (self.coulomb_nm + stribeck) * direction
    }

    /// Slope `d tau_f / dv` at `velocity_rad_s`, N m s/rad: what an implicit integrator
    /// linearises the friction with. Negative in the Stribeck dip, where friction falls as
    /// the speed grows; infinite-free: the `sign(v)` law (`v_eps = 0`) has slope `b` here.
    #[inline]
    pub fn slope_nm_s_per_rad(&self, velocity_rad_s: f64) -> f64 {
        let v = velocity_rad_s;
        let (direction, ddirection) = if self.smoothing_velocity_rad_s > 0.0 {
            let t = (v / self.smoothing_velocity_rad_s).tanh();
            (t, (1.0 - t * t) / self.smoothing_velocity_rad_s)
        } else {
            (v.signum() * f64::from(u8::from(v != 0.0)), 0.0)
        };
        let excess = self.static_nm - self.coulomb_nm;
        let (stribeck, dstribeck) = if excess > 0.0 && self.stribeck_velocity_rad_s > 0.0 {
            let vs = self.stribeck_velocity_rad_s;
            let e = excess * (-(v / vs) * (v / vs)).exp();
            (e, -2.0 * v / (vs * vs) * e)
        } else {
            (0.0, 0.0)
        };
        self.viscous_nm_s_per_rad
            + (self.coulomb_nm + stribeck) * ddirection
            + dstribeck * direction
    }

    /// Whether every coefficient is zero, so [`JointFriction::torque_nm`] is zero everywhere.
    pub fn is_off(&self) -> bool {
        self.viscous_nm_s_per_rad == 0.0 && self.coulomb_nm == 0.0 && self.static_nm == 0.0
    }
}

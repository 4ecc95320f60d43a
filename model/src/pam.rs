//! Static force of a McKibben pneumatic artificial muscle (PAM), Tondu-Lopez model.
//!
//! Tondu & Lopez, "Modeling and control of McKibben artificial muscle robot actuators",
//! IEEE Control Systems Magazine 20(2), 2000, eq. (4) with the contraction correction `k`:
//!
//! ```text
//! F(P, eps) = pi r0^2 P [ a (1 - k eps)^2 - b ],   a = 3 / tan^2(alpha0),  b = 1 / sin^2(alpha0)
//! ```
//!
//! - `P`: gauge pressure inside the muscle, Pa;
//! - `eps = (L0 - L) / L0`: contraction, 1 (0 at the rest length `L0`, positive when shorter);
//! - `r0`, `alpha0`: inner radius and braid angle at rest, m and rad;
//! - `k >= 1`: the correction that makes the model's maximum contraction match the real one.
//!   The rig of 000_e3691d2c67c97e6f.txt sec. II uses Festo DMSP-20 muscles; the rig files
//!   take their maximum contraction as 25 % (config/rigs/virtual-elbow.toml), which
//!   `k = 1.45` with `alpha0 = 25 deg` reproduces ([`TonduLopezMuscle::max_contraction`]).
//!
//! The model is static: no hysteresis, no rate dependence (000_e3691d2c67c97e6f.txt sec. I
//! stresses that the real muscle has both). A muscle only pulls, so the force is clamped at
//! zero; past the maximum contraction the quadratic would rise again, which is not physical,
//! and the force stays zero there too.

use exo_rig::SimPam;

/// A McKibben muscle type (tube and braid) in the Tondu-Lopez static force model.
///
/// All three parameters are those of the muscle at rest (unpressurised, unloaded length).
/// The model is meaningful for `radius_m > 0`, `0 < braid_angle_rad < atan(sqrt(2))`
/// (54.7 deg, the "magic angle" at and above which the muscle cannot contract) and
/// `contraction_k > 0`; the rig file restricts the angle to (5, 45) deg and `k` to [1, 3].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TonduLopezMuscle {
    /// Inner radius of the tube at rest, r0, m.
    pub radius_m: f64,
    /// Angle between the braid threads and the muscle axis at rest, alpha0, rad.
    pub braid_angle_rad: f64,
    /// Contraction correction factor k of Tondu-Lopez, 1.
    pub contraction_k: f64,
}

impl From<&SimPam> for TonduLopezMuscle {
    fn from(pam: &SimPam) -> Self {
        TonduLopezMuscle {
            radius_m: pam.radius_m,
            braid_angle_rad: pam.braid_angle_rad,
            contraction_k: pam.contraction_k,
        }
    }
}

impl TonduLopezMuscle {
    /// Coefficient `a = 3 / tan^2(alpha0)` of the model, 1.
    pub fn a(&self) -> f64 {
        let t = self.braid_angle_rad.tan();
        3.0 / (t * t)
    }

    /// Coefficient `b = 1 / sin^2(alpha0)` of the model, 1.
    pub fn b(&self) -> f64 {
        let s = self.braid_angle_rad.sin();
        1.0 / (s * s)
    }

    /// Force per unit gauge pressure over the rest cross-section, `pi r0^2`, m^2.
    pub fn area_m2(&self) -> f64 {
        core::f64::consts::PI * self.radius_m * self.radius_m
    }

    /// Contraction at which the force is zero at any pressure, 1:
    /// `(1 - sqrt(b / a)) / k = (1 - 1 / (sqrt(3) cos alpha0)) / k`.
    ///
    /// About 0.2503 for the DMSP-20 parameters (alpha0 = 25 deg, k = 1.45). Negative (the
    /// muscle cannot contract at all) when alpha0 is at or above the magic angle.
    pub fn max_contraction(&self) -> f64 {
        let sqrt_b_over_a = 1.0 / (3.0_f64.sqrt() * self.braid_angle_rad.cos());
        (1.0 - sqrt_b_over_a) / self.contraction_k
    }

    /// Pulling force along the muscle axis, N (always >= 0).
    ///
    /// `pressure_pa` is the gauge pressure, Pa (a negative or zero pressure gives no force);
    /// `contraction` is `eps`, 1 (negative when stretched beyond the rest length, which the
    /// model extrapolates). Zero from [`max_contraction`](Self::max_contraction) on.
    pub fn force_n(&self, pressure_pa: f64, contraction: f64) -> f64 {
        if pressure_pa <= 0.0 || contraction >= self.max_contraction() {
            return 0.0;
        }
        let s = 1.0 - self.contraction_k * contraction;
        let f = self.area_m2() * pressure_pa * (self.a() * s * s - self.b());
        // NOTE: `max` also maps a NaN (from NaN inputs) to zero force, the safe side.
        f.max(0.0)
    }

    /// Derivative of [`force_n`](Self::force_n) with respect to the contraction, N
    /// (per unit contraction; <= 0: the force falls as the muscle shortens).
    ///
    /// `-2 pi r0^2 P a k (1 - k eps)` where the force is positive, zero where it is clamped.
    pub fn dforce_dcontraction(&self, pressure_pa: f64, contraction: f64) -> f64 {
        if self.force_n(pressure_pa, contraction) <= 0.0 {
            return 0.0;
        }
        let s = 1.0 - self.contraction_k * contraction;
        -2.0 * self.area_m2() * pressure_pa * self.a() * self.contraction_k * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Festo DMSP-20 as in config/rigs/virtual-elbow.toml: r0 = 10 mm, alpha0 = 25 deg, k = 1.45.
    fn dmsp20() -> TonduLopezMuscle {
        TonduLopezMuscle::from(&SimPam {
            radius_m: 0.010,
            braid_angle_rad: 25.0_f64.to_radians(),
            contraction_k: 1.45,
        })
    }

    fn close(x: f64, expected: f64, tol: f64) {
        assert!(
            (x - expected).abs() <= tol,
            "{x} is not within {tol} of {expected}"
        );
    }

    #[test]
    fn coefficients_by_hand() {
        let m = dmsp20();
        // tan 25 deg = 0.466308, tan^2 = 0.217443, 3 / 0.217443 = 13.7967
        close(m.a(), 13.7967, 1e-4);
        // sin 25 deg = 0.422618, sin^2 = 0.178606, 1 / 0.178606 = 5.59891
        close(m.b(), 5.59891, 1e-5);
        // pi (0.01 m)^2 = 3.14159e-4 m^2
        close(m.area_m2(), 3.14159e-4, 1e-9);
    }

    #[test]
    fn force_at_rest_length() {
        // pi r0^2 P = 3.14159e-4 m^2 * 0.6e6 Pa = 188.496 N; a - b = 8.19779
        // -> F = 188.496 * 8.19779 = 1545.25 N
        close(dmsp20().force_n(0.6e6, 0.0), 1545.25, 0.05);
    }

    #[test]
    fn force_at_ten_percent_contraction() {
        // 1 - 1.45 * 0.1 = 0.855, squared 0.731025; 13.7967 * 0.731025 - 5.59891 = 4.48682
        // -> F = 188.496 * 4.48682 = 845.75 N
        close(dmsp20().force_n(0.6e6, 0.1), 845.75, 0.05);
    }

    #[test]
    fn force_is_linear_in_pressure() {
        let m = dmsp20();
        close(m.force_n(0.3e6, 0.05), 0.5 * m.force_n(0.6e6, 0.05), 1e-9);
    }

    #[test]
    fn zero_force_near_quarter_contraction() {
        let m = dmsp20();
        // sqrt(3) cos 25 deg = 1.569768, 1 - 1 / 1.569768 = 0.362963, / 1.45 = 0.250320
        close(m.max_contraction(), 0.25032, 1e-5);
        // Just short of it: 1 - 1.45 * 0.249 = 0.63895, squared 0.408257;
        // 13.7967 * 0.408257 - 5.59891 = 0.03371 -> F = 188.496 * 0.03371 = 6.35 N.
        close(m.force_n(0.6e6, 0.249), 6.35, 0.02);
        assert_eq!(m.force_n(0.6e6, 0.2504), 0.0);
    }

    #[test]
    fn never_pushes() {
        let m = dmsp20();
        // Past 1/k the bare quadratic rises again: at eps = 1.2, 13.7967 * 0.74^2 - 5.59891 > 0.
        assert_eq!(m.force_n(0.6e6, 1.2), 0.0);
        assert_eq!(m.force_n(0.6e6, 0.4), 0.0);
        assert_eq!(m.force_n(-0.1e6, 0.0), 0.0);
        assert_eq!(m.force_n(0.0, 0.0), 0.0);
        assert_eq!(m.force_n(f64::NAN, 0.0), 0.0);
        assert_eq!(m.force_n(0.6e6, f64::NAN), 0.0);
    }

    #[test]
    fn derivative_by_hand_and_by_difference() {
        let m = dmsp20();
        // -2 * 188.496 * 13.7967 * 1.45 * 0.855 = -6448.24 N
        close(m.dforce_dcontraction(0.6e6, 0.1), -6448.24, 0.05);
        let h = 1e-6;
        let numeric = (m.force_n(0.6e6, 0.1 + h) - m.force_n(0.6e6, 0.1 - h)) / (2.0 * h);
        close(m.dforce_dcontraction(0.6e6, 0.1), numeric, 1e-3);
        assert_eq!(m.dforce_dcontraction(0.6e6, 0.3), 0.0);
        assert_eq!(m.dforce_dcontraction(0.0, 0.1), 0.0);
    }

    #[test]
    fn magic_angle_cannot_contract() {
        let m = TonduLopezMuscle {
            braid_angle_rad: 2.0_f64.sqrt().atan() + 0.01,
            ..dmsp20()
        };
        assert!(m.max_contraction() < 0.0);
        assert_eq!(m.force_n(0.6e6, 0.0), 0.0);
    }
}

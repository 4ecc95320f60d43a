//! Rate-dependent, asymmetric hysteresis of a McKibben muscle: braid friction as a Bouc-Wen
//! state driven by the contraction, plus a viscous term on the contraction rate.
//!
//! # What it reproduces
//!
//! 000_e3691d2c67c97e6f.txt sec. II, Fig. 2: the elbow PAM of the rig driven by a 0-5 V
//! sinusoidal valve command at 0.05, 0.1 and 0.2 Hz traces an input-angle loop that is
//! *asymmetric* and *rate-dependent*, "the hysteresis loop widens as the frequency increases"
//! (sec. V, Group 2). The static Tondu-Lopez force ([`crate::pam`]) has neither.
//!
//! # Model
//!
//! ```text
//! dz   = (d eps / eps_h) [1 - |z|^n (beta sgn(d eps z) + gamma)],  beta = gamma = 1/2, |z| <= 1
//! F_h  = (F_0 + f_p P) s_a(z) + c_v d eps/dt,     s_a(z) = (1 + a) z  for z >= 0,
//!                                                           (1 - a) z  for z < 0
//! F    = max(F_TonduLopez(P, eps) - F_h, 0)
//! ```
//!
//! `z` is the Bouc-Wen internal friction state (Bouc, "Forced vibration of mechanical systems
//! with hysteresis", Proc. 4th Conf. on Nonlinear Oscillation, Prague, 1967; Wen, "Method for
//! random vibration of hysteretic systems", ASCE J. Eng. Mech. Div. 102(2), 1976), normalised
//! so that `A = 1`, `beta + gamma = 1`: it saturates at `+1` while the muscle keeps shortening
//! (`eps` rising) and at `-1` while it keeps lengthening, and recovers linearly over
//! `2 eps_h` after a reversal. With `n = 1` it is Dahl's friction model (Dahl, 1968).
//!
//! - `F_0` (`friction_n`, N): dry friction of the braid threads on each other and of the braid
//!   pretension on the tube, present at zero pressure.
//! - `f_p` (`friction_n_per_pa`, N/Pa): dry friction that grows with pressure, the tube pressed
//!   onto the braid (the contact force between them scales with the gauge pressure, as in the
//!   braid-friction models of Davis & Caldwell, IJRR 2006). It makes the loop wider at high
//!   pressure than at low pressure: one source of the asymmetry.
//! - `a` (`asymmetry`, (-1, 1)): direction asymmetry; the dry friction is `(1 + a)` times the
//!   nominal while the muscle shortens and `(1 - a)` times while it lengthens, so the rising
//!   branch of the loop sits further from the frictionless curve than the falling one.
//! - `eps_h` (`presliding_contraction`, 1): contraction over which the friction builds up after
//!   a reversal, the braid's elastic pre-sliding; the initial stiffness of the friction is
//!   `(F_0 + f_p P)(1 +- a) / eps_h` per unit contraction.
//! - `n` (`exponent`, >= 1): sharpness of the stick-to-slide transition (Bouc-Wen `n`).
//! - `c_v` (`viscous_n_s`, N s): viscous friction on the contraction rate, the rubber tube's
//!   viscoelasticity and the air's flow resistance inside the braid.
//!
//! # Why Bouc-Wen plus viscous friction
//!
//! - Prandtl-Ishlinskii (asymmetric variants included) is a superposition of play/stop
//!   operators: rate-independent by construction, and rate dependence has to be grafted on
//!   as frequency-dependent thresholds or weights, which have no physical reading in the
//!   muscle and need a running frequency estimate inside a 1 kHz plant.
//! - Maxwell-slip (elasto-slide elements) with viscous damping is physically apt but needs
//!   one state per element (tens of them for a smooth loop) and per-element parameters.
//! - Bouc-Wen is one state and a handful of parameters, each with a physical meaning, smooth
//!   (no threshold switching that would chatter at a 0.1 ms substep), and it is the natural
//!   form of an *internal friction state driven by the contraction*. The Bouc-Wen state itself
//!   is rate-independent (it is driven by `d eps`, not by time): its loop area is the same at
//!   any frequency. The rate dependence comes from the viscous term `c_v d eps/dt`, whose
//!   energy per cycle, `pi c_v omega eps_amp^2`, grows with frequency: the loop widens from
//!   0.05 to 0.2 Hz as in Fig. 2. Asymmetry comes from the pressure-proportional friction
//!   (`f_p`) and the direction factor (`a`).
//!
//! # Discretisation
//!
//! [`BraidFriction::step`] advances `z` with the contraction increment since the last step
//! (explicit Euler in `d eps`, exact in the limit of small increments) and clamps it to
//! `[-1, 1]`, the ODE's invariant set, so a large increment cannot make it diverge. The rate
//! is the increment over `dt`. Nothing allocates; the state is three numbers.

use exo_rig::SimPamHysteresis;

/// Parameters of [`BraidFriction`], SI (see the module docs for what each stands for).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BraidFrictionParams {
    /// Pressure-independent dry friction `F_0`, N (>= 0).
    pub friction_n: f64,
    /// Pressure-proportional dry friction `f_p`, N/Pa (>= 0).
    pub friction_n_per_pa: f64,
    /// Direction asymmetry `a`, 1, in (-1, 1).
    pub asymmetry: f64,
    /// Pre-sliding contraction `eps_h`, 1 (> 0).
    pub presliding_contraction: f64,
    /// Bouc-Wen exponent `n`, 1 (>= 1).
    pub exponent: f64,
    /// Viscous friction `c_v`, N s (>= 0).
    pub viscous_n_s: f64,
}

impl From<&SimPamHysteresis> for BraidFrictionParams {
    fn from(h: &SimPamHysteresis) -> Self {
        BraidFrictionParams {
            friction_n: h.friction_n,
            friction_n_per_pa: h.friction_n_per_pa,
            asymmetry: h.asymmetry,
            presliding_contraction: h.presliding_contraction,
            exponent: h.exponent,
            viscous_n_s: h.viscous_n_s,
        }
    }
}

impl BraidFrictionParams {
    /// Dry friction amplitude at gauge pressure `pressure_pa`, N (a negative pressure counts
    /// as zero).
    pub fn dry_friction_n(&self, pressure_pa: f64) -> f64 {
        self.friction_n + self.friction_n_per_pa * pressure_pa.max(0.0)
    }

    /// Largest slope of the dry friction with the contraction, N per unit contraction, at
    /// pressures up to `pressure_max_pa`: `(F_0 + f_p P_max)(1 + |a|) / eps_h`.
    pub fn max_stiffness_n(&self, pressure_max_pa: f64) -> f64 {
        self.dry_friction_n(pressure_max_pa) * (1.0 + self.asymmetry.abs())
            / self.presliding_contraction
    }
}

/// What drives the friction at one step: the muscle's contraction and pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleMotion {
    /// Contraction `eps` now, 1.
    pub contraction: f64,
    /// Gauge pressure now, Pa.
    pub pressure_pa: f64,
}

/// The friction state machine of one muscle: [`reset`](Self::reset), then
/// [`step`](Self::step) once per integration substep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BraidFriction {
    params: BraidFrictionParams,
    /// Bouc-Wen state `z`, in [-1, 1].
    z: f64,
    /// Contraction at the last step (or reset), 1.
    last_contraction: f64,
    /// Friction force returned by the last step, N.
    force_n: f64,
}

impl BraidFriction {
    /// A relaxed friction state (`z = 0`, no force) at contraction `contraction`.
    pub fn new(params: BraidFrictionParams, contraction: f64) -> BraidFriction {
        BraidFriction {
            params,
            z: 0.0,
            last_contraction: contraction,
            force_n: 0.0,
        }
    }

    /// Forgets the history: relaxed state (`z = 0`, no force) at contraction `contraction`.
    pub fn reset(&mut self, contraction: f64) {
        self.z = 0.0;
        self.last_contraction = contraction;
        self.force_n = 0.0;
    }

    /// Advances to `input` after `dt_s` (s) and returns the friction force `F_h`, N, which
    /// opposes the contraction rate: positive (it reduces the muscle's pull) while the muscle
    /// shortens, negative while it lengthens. A non-finite input leaves the state unchanged;
    /// a `dt_s` that is not positive drops the viscous term.
    pub fn step(&mut self, input: MuscleMotion, dt_s: f64) -> f64 {
        if !(input.contraction.is_finite() && input.pressure_pa.is_finite()) {
            return self.force_n;
        }
        let p = &self.params;
        let d_eps = input.contraction - self.last_contraction;
        self.last_contraction = input.contraction;
        let z = self.z;
        // beta = gamma = 1/2: full |z|^n braking towards saturation, none on the way back.
        let brake = if d_eps * z > 0.0 {
            z.abs().powf(p.exponent)
        } else {
            0.0
        };
        self.z = (z + d_eps / p.presliding_contraction * (1.0 - brake)).clamp(-1.0, 1.0);
        let shaped = if self.z >= 0.0 {
            (1.0 + p.asymmetry) * self.z
        } else {
            (1.0 - p.asymmetry) * self.z
        };
        let rate = if dt_s > 0.0 { d_eps / dt_s } else { 0.0 };
        self.force_n = p.dry_friction_n(input.pressure_pa) * shaped + p.viscous_n_s * rate;
        self.force_n
    }

    /// The friction force returned by the last [`step`](Self::step), N (0 after a reset).
    pub fn force_n(&self) -> f64 {
        self.force_n
    }

    /// The Bouc-Wen state `z`, in [-1, 1].
    pub fn state(&self) -> f64 {
        self.z
    }

    /// The parameters.
    pub fn params(&self) -> &BraidFrictionParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BraidFrictionParams {
        BraidFrictionParams::from(&SimPamHysteresis::default())
    }

    /// Drives a sine of contraction (amplitude `amp` about 0.05) at `freq_hz` for two
    /// periods with pressure `p`, returns the loop energy `oint F d eps` of the second one.
    fn loop_energy(params: BraidFrictionParams, freq_hz: f64, amp: f64, p: f64) -> f64 {
        let mut f = BraidFriction::new(params, 0.05);
        let dt = 1e-4;
        let n = (1.0 / freq_hz / dt).round() as usize;
        let mut energy = 0.0;
        let mut last = 0.05;
        for k in 1..=2 * n {
            let t = k as f64 * dt;
            let eps = 0.05 + amp * (core::f64::consts::TAU * freq_hz * t).sin();
            let force = f.step(
                MuscleMotion {
                    contraction: eps,
                    pressure_pa: p,
                },
                dt,
            );
            if k > n {
                energy += force * (eps - last);
            }
            last = eps;
        }
        energy
    }

    #[test]
    fn saturates_at_the_asymmetric_dry_friction() {
        let p = params();
        let mut f = BraidFriction::new(p, 0.0);
        let mut eps = 0.0;
        for _ in 0..10_000 {
            eps += 1e-5;
            f.step(
                MuscleMotion {
                    contraction: eps,
                    pressure_pa: 0.3e6,
                },
                0.0,
            );
        }
        let dry = p.friction_n + p.friction_n_per_pa * 0.3e6; // 3 + 90 = 93 N
        assert!(
            (f.force_n() - 1.3 * dry).abs() < 1e-6 * dry,
            "{}",
            f.force_n()
        );
        for _ in 0..20_000 {
            eps -= 1e-5;
            f.step(
                MuscleMotion {
                    contraction: eps,
                    pressure_pa: 0.3e6,
                },
                0.0,
            );
        }
        assert!(
            (f.force_n() + 0.7 * dry).abs() < 1e-6 * dry,
            "{}",
            f.force_n()
        );
        assert!(f.state() >= -1.0);
    }

    #[test]
    fn dry_loop_is_rate_independent_viscous_part_is_not() {
        let dry = BraidFrictionParams {
            viscous_n_s: 0.0,
            ..params()
        };
        let slow = loop_energy(dry, 0.05, 0.04, 0.3e6);
        let fast = loop_energy(dry, 0.2, 0.04, 0.3e6);
        assert!(slow > 0.0);
        assert!((slow - fast).abs() < 1e-3 * slow, "{slow} vs {fast}");
        let slow = loop_energy(params(), 0.05, 0.04, 0.3e6);
        let fast = loop_energy(params(), 0.2, 0.04, 0.3e6);
        // The viscous energy per cycle is pi c_v omega amp^2.
        let extra = core::f64::consts::PI
            * params().viscous_n_s
            * core::f64::consts::TAU
            * 0.15
            * 0.04
            * 0.04;
        assert!(
            ((fast - slow) - extra).abs() < 0.01 * extra,
            "{slow} {fast} {extra}"
        );
    }

    #[test]
    fn reset_relaxes_and_bad_input_is_ignored() {
        let mut f = BraidFriction::new(params(), 0.0);
        let motion = MuscleMotion {
            contraction: 0.01,
            pressure_pa: 0.2e6,
        };
        let force = f.step(motion, 1e-4);
        assert!(force > 0.0);
        let nan = MuscleMotion {
            contraction: f64::NAN,
            pressure_pa: 0.2e6,
        };
        assert_eq!(f.step(nan, 1e-4), force);
        f.reset(0.02);
        assert_eq!((f.state(), f.force_n()), (0.0, 0.0));
        assert_eq!(
            f.step(
                MuscleMotion {
                    contraction: 0.02,
                    pressure_pa: 0.2e6
                },
                1e-4
            ),
            0.0
        );
    }
}

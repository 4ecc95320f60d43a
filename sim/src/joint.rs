//! One simulated joint: a rigid link, its actuator (valve + muscle, or torque drive) and its
//! mechanical end stops, advanced one substep at a time.

use exo_model::hysteresis::{BraidFriction, MuscleMotion};
use exo_model::{RigidLink, TonduLopezMuscle};

/// Stiffness of the mechanical end stops, N m/rad.
///
/// 5000 rather than a softer 2000: the stop must hold a joint *thrown* into it, not only one
/// pushed slowly. The virtual elbow (J = 0.044 kg m^2) driven from rest by a 20 N m step hits
/// the stop at about 25 rad/s; a critically damped stop then penetrates about
/// `v / (e w) + tau / K`, 2.4 deg at 2000 N m/rad but 1.5 deg at 5000 (sim/tests/plant.rs),
/// inside the 2 deg the interlock tests allow. Static penetration is 0.01 deg per N m.
pub(crate) const END_STOP_STIFFNESS_NM_PER_RAD: f64 = 5000.0;
/// Damping of the mechanical end stops, N m s/rad: critical for the virtual elbow,
/// `2 sqrt(K J) = 2 sqrt(5000 * 0.04375) = 29.6`, so a contact does not bounce.
pub(crate) const END_STOP_DAMPING_NM_S_PER_RAD: f64 = 30.0;

/// A fixed transport delay of whole substeps: a ring of the last setpoints, allocated once.
#[derive(Debug, Clone)]
pub(crate) struct DelayLine {
    /// The last `len` inputs, oldest at `head`; empty for no delay.
    ring: Box<[f64]>,
    head: usize,
}

impl DelayLine {
    /// A delay of `substeps` substeps, holding zeros (valves start vented).
    pub(crate) fn new(substeps: usize) -> DelayLine {
        DelayLine {
            ring: vec![0.0; substeps].into_boxed_slice(),
            head: 0,
        }
    }

    /// Pushes this substep's input and returns the one of `len` substeps ago. Allocates
    /// nothing.
    pub(crate) fn push(&mut self, x: f64) -> f64 {
        let Some(slot) = self.ring.get_mut(self.head) else {
            return x;
        };
        let out = core::mem::replace(slot, x);
        self.head += 1;
        if self.head == self.ring.len() {
            self.head = 0;
        }
        out
    }
}

/// The valve's update for one substep, shared by every valve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ValveStep {
    /// First-order blending factor `1 - exp(-h / tau)`.
    pub(crate) alpha: f64,
    /// Largest pressure change in one substep, Pa (infinite without a rate limit).
    pub(crate) max_dp_pa: f64,
}

/// A muscle pulling over a pulley, fed by a pressure regulator (transport delay, first-order
/// lag, rate limit), with optional braid friction.
#[derive(Debug, Clone)]
pub(crate) struct PamDrive {
    pub(crate) muscle: TonduLopezMuscle,
    pub(crate) pressure_max_pa: f64,
    pub(crate) pulley_radius_m: f64,
    pub(crate) pam_length_m: f64,
    pub(crate) precontraction: f64,
    /// Muscle pressure now, Pa.
    pub(crate) pressure_pa: f64,
    /// Setpoints on their way through the valve's transport delay.
    pub(crate) delay: DelayLine,
    /// Braid friction (hysteresis), `None` when `[sim.pam.hysteresis]` is disabled.
    pub(crate) friction: Option<BraidFriction>,
    /// Braid friction force now (from the last substep), N; 0 without hysteresis.
    pub(crate) friction_n: f64,
}

impl PamDrive {
    /// Contraction at joint angle `q_rad`: pulling the muscle in by `r q` shortens it.
    pub(crate) fn contraction(&self, q_rad: f64) -> f64 {
        self.precontraction + self.pulley_radius_m * q_rad / self.pam_length_m
    }

    /// Muscle torque in `+q` at the present pressure, friction and angle `q_rad`, N m. The
    /// friction only takes from or adds to the pull; the muscle never pushes.
    pub(crate) fn torque_nm(&self, q_rad: f64) -> f64 {
        let pull = self
            .muscle
            .force_n(self.pressure_pa, self.contraction(q_rad));
        (pull - self.friction_n).max(0.0) * self.pulley_radius_m
    }

    /// Forgets the friction history at angle `q_rad` (after the joint state was forced).
    pub(crate) fn reset_friction(&mut self, q_rad: f64) {
        let contraction = self.contraction(q_rad);
        if let Some(friction) = &mut self.friction {
            friction.reset(contraction);
        }
        self.friction_n = 0.0;
    }
}

/// What drives the joint.
#[derive(Debug, Clone)]
pub(crate) enum Drive {
    /// Valve and muscle; the effort is a pressure setpoint, Pa.
    Pam(PamDrive),
    /// Servo drive in torque mode; the effort is a torque, N m.
    Torque {
        /// Largest torque magnitude, N m.
        torque_max_nm: f64,
        /// Torque applied now (the last command, clamped), N m.
        torque_nm: f64,
    },
}

/// State and parameters of one joint.
#[derive(Debug, Clone)]
pub(crate) struct JointPlant {
    pub(crate) link: RigidLink,
    pub(crate) drive: Drive,
    /// Mechanical end stops (joint limits widened by the stop margin), rad.
    pub(crate) stop_min_rad: f64,
    pub(crate) stop_max_rad: f64,
    /// Standard deviations of the sensor noise, Pa and N m.
    pub(crate) pressure_noise_sd_pa: f64,
    pub(crate) torque_noise_sd_nm: f64,
    /// The noise on the readings until the next step, Pa and N m.
    pub(crate) pressure_noise_pa: f64,
    pub(crate) torque_noise_nm: f64,
    pub(crate) q_rad: f64,
    pub(crate) dq_rad_s: f64,
    pub(crate) external_torque_nm: f64,
}

impl JointPlant {
    /// Turns an effort into the actuator's command for the coming step: a pressure setpoint
    /// (Pa, clamped to [0, pressure_max]) for a valve; for a torque drive, sets the torque
    /// (clamped to +/- torque_max) and returns it. A non-finite effort counts as zero (vent,
    /// release), the safe side.
    pub(crate) fn command(&mut self, effort: f64) -> f64 {
        let effort = if effort.is_finite() { effort } else { 0.0 };
        match &mut self.drive {
            Drive::Pam(pam) => effort.clamp(0.0, pam.pressure_max_pa),
            Drive::Torque {
                torque_max_nm,
                torque_nm,
            } => {
                *torque_nm = effort.clamp(-*torque_max_nm, *torque_max_nm);
                *torque_nm
            }
        }
    }

    /// Actuator torque at the joint now, in `+q`, N m.
    pub(crate) fn actuator_torque_nm(&self) -> f64 {
        match &self.drive {
            Drive::Pam(pam) => pam.torque_nm(self.q_rad),
            Drive::Torque { torque_nm, .. } => *torque_nm,
        }
    }

    /// Advances by one substep `h_s` (s) with the valve update `valve` and the command from
    /// [`command`](Self::command).
    ///
    /// Order: valve (transport delay, exact first-order update, rate limit), then the braid
    /// friction at the present angle and new pressure, then velocity from the torques at the start
    /// of the substep, then position from the new velocity (semi-implicit Euler). The
    /// velocity-dependent torques (friction, end-stop damper) are linearised about the
    /// present velocity and taken implicitly, one Newton step of backward Euler on `dq`,
    /// so that stiff damping (the Coulomb smoothing's `F_c / v_s`, the stop damper) cannot
    /// make the step unstable whatever the inertia.
    pub(crate) fn substep(&mut self, h_s: f64, valve: ValveStep, command: f64) {
        if let Drive::Pam(pam) = &mut self.drive {
            let setpoint = pam.delay.push(command);
            let dp = (valve.alpha * (setpoint - pam.pressure_pa))
                .clamp(-valve.max_dp_pa, valve.max_dp_pa);
            pam.pressure_pa += dp;
            let contraction = pam.contraction(self.q_rad);
            if let Some(friction) = &mut pam.friction {
                let motion = MuscleMotion {
                    contraction,
                    pressure_pa: pam.pressure_pa,
                };
                pam.friction_n = friction.step(motion, h_s);
            }
        }
        let (q, dq) = (self.q_rad, self.dq_rad_s);

        // Torques in +q that do not depend on the velocity.
        let mut tau =
            self.actuator_torque_nm() + self.external_torque_nm - self.link.static_torque_nm(q);
        // Velocity-dependent resisting torque at dq, and its slope.
        let mut resist = self.link.friction_torque_nm(dq);
        let mut slope = self.link.friction_damping_nm_s_per_rad(dq);

        // End stops: a spring-damper past the stop that pushes back but never pulls the
        // link into the stop (a contact, not a glue).
        let over = q - self.stop_max_rad;
        let under = self.stop_min_rad - q;
        let k = END_STOP_STIFFNESS_NM_PER_RAD;
        let d = END_STOP_DAMPING_NM_S_PER_RAD;
        if over > 0.0 && k * over + d * dq > 0.0 {
            tau -= k * over;
            resist += d * dq;
            slope += d;
        } else if under > 0.0 && k * under - d * dq > 0.0 {
            tau += k * under;
            resist += d * dq;
            slope += d;
        }

        let j = self.link.inertia_kg_m2;
        let dq_new = (dq + h_s / j * (tau - resist + slope * dq)) / (1.0 + h_s * slope / j);
        self.dq_rad_s = dq_new;
        self.q_rad = q + h_s * dq_new;
    }
}

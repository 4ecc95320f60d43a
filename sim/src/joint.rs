//! One simulated joint: a rigid link, its actuator (valve + muscle, or torque drive) and its
//! mechanical end stops, advanced one substep at a time.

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

/// A muscle pulling over a pulley, fed by a first-order pressure regulator.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PamDrive {
    pub(crate) muscle: TonduLopezMuscle,
    pub(crate) pressure_max_pa: f64,
    pub(crate) pulley_radius_m: f64,
    pub(crate) pam_length_m: f64,
    pub(crate) precontraction: f64,
    /// Muscle pressure now, Pa.
    pub(crate) pressure_pa: f64,
}

impl PamDrive {
    /// Contraction at joint angle `q_rad`: pulling the muscle in by `r q` shortens it.
    pub(crate) fn contraction(&self, q_rad: f64) -> f64 {
        self.precontraction + self.pulley_radius_m * q_rad / self.pam_length_m
    }

    /// Muscle torque in `+q` at the present pressure and angle `q_rad`, N m.
    pub(crate) fn torque_nm(&self, q_rad: f64) -> f64 {
        self.muscle
            .force_n(self.pressure_pa, self.contraction(q_rad))
            * self.pulley_radius_m
    }
}

/// What drives the joint.
#[derive(Debug, Clone, Copy)]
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
#[derive(Debug, Clone, Copy)]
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

    /// Advances by one substep `h_s` (s) with the valve blending factor
    /// `valve_alpha = 1 - exp(-h / tau)` and the command from [`command`](Self::command).
    ///
    /// Order: valve (exact first-order update), then velocity from the torques at the start
    /// of the substep, then position from the new velocity (semi-implicit Euler). The
    /// velocity-dependent torques (friction, end-stop damper) are linearised about the
    /// present velocity and taken implicitly, one Newton step of backward Euler on `dq`,
    /// so that stiff damping (the Coulomb smoothing's `F_c / v_s`, the stop damper) cannot
    /// make the step unstable whatever the inertia.
    pub(crate) fn substep(&mut self, h_s: f64, valve_alpha: f64, command: f64) {
        if let Drive::Pam(pam) = &mut self.drive {
            pam.pressure_pa += valve_alpha * (command - pam.pressure_pa);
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

//! Per-joint PID, the baseline law of 000_e3691d2c67c97e6f.txt sec. IV-A
//! (kp = 0.01, ki = 0.2, kd = 0 V/deg there; the rig files carry the same gains in SI).

use exo_rig::{LawKind, MAX_JOINTS, PidGains, Rig};

use crate::law::{ControlLaw, LawInput, LawOutput, ParamSpec};

/// One PID channel with a low-pass filtered derivative, output clamping and conditional
/// integration as anti-windup: the integrator stops while the output is saturated and the
/// error would drive it further into saturation, so it cannot wind up against a limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    gains: PidGains,
    effort_min: f64,
    effort_max: f64,
    integral: f64,
    previous_error: f64,
    derivative: f64,
}

impl Pid {
    /// A PID whose output stays in `[effort_min, effort_max]`.
    pub fn new(gains: PidGains, effort_min: f64, effort_max: f64) -> Pid {
        Pid {
            gains,
            effort_min,
            effort_max,
            integral: 0.0,
            previous_error: 0.0,
            derivative: 0.0,
        }
    }

    /// Bumpless start: the next output equals `effort_now` when the error is still `error`.
    pub fn reset(&mut self, error: f64, effort_now: f64) {
        let effort_now = effort_now.clamp(self.effort_min, self.effort_max);
        self.integral = effort_now - self.gains.bias - self.gains.kp * error;
        self.previous_error = error;
        self.derivative = 0.0;
    }

    /// One period of `dt_s` seconds with tracking error `error` (reference - measured).
    pub fn step(&mut self, error: f64, dt_s: f64) -> f64 {
        let g = &self.gains;
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * g.derivative_cutoff_hz * dt_s).exp();
        self.derivative += alpha * ((error - self.previous_error) / dt_s - self.derivative);
        self.previous_error = error;

        let without_integral = g.bias + g.kp * error + g.kd * self.derivative;
        let integral = self.integral + g.ki * error * dt_s;
        let effort = without_integral + integral;
        let winding_up =
            (effort > self.effort_max && error > 0.0) || (effort < self.effort_min && error < 0.0);
        if !winding_up {
            self.integral = integral;
        }
        (without_integral + self.integral).clamp(self.effort_min, self.effort_max)
    }

    /// Integrator state, in effort units.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The gains in use.
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// New gains, effective from the next step. The integrator keeps its effort (not its
    /// integral of error), so a gain change does not jump the output.
    pub fn set_gains(&mut self, gains: PidGains) {
        self.gains = gains;
    }
}

/// The PID's parameters, with the ranges the rig file allows (rig/src/types.rs `PidGains`).
pub(crate) const PID_PARAMS: [ParamSpec; 5] = [
    ParamSpec {
        name: "kp",
        unit: "E/rad",
        min: 0.0,
        max: 1e12,
    },
    ParamSpec {
        name: "ki",
        unit: "E/(rad s)",
        min: 0.0,
        max: 1e12,
    },
    ParamSpec {
        name: "kd",
        unit: "E s/rad",
        min: 0.0,
        max: 1e12,
    },
    ParamSpec {
        name: "derivative_cutoff_hz",
        unit: "Hz",
        min: 1e-3,
        max: 500.0,
    },
    ParamSpec {
        name: "bias",
        unit: "E",
        min: -1e12,
        max: 1e12,
    },
];

/// Independent PID per joint, gains from each joint's `[joints.pid]`.
///
/// A non-finite error or output (from a non-finite angle or reference: the gains and the
/// period are finite and the output is clamped, so it has no other source) is not commanded:
/// the joint gets 0 and the law latches its fault ([`ControlLaw::fault`]) until the next
/// [`ControlLaw::reset`], which also restarts the channels' states from the effort applied.
#[derive(Debug, Clone)]
pub struct PidLaw {
    channels: [Pid; MAX_JOINTS],
    joint_count: usize,
    /// The first joint whose error or output was not finite since the last reset.
    fault_joint: Option<usize>,
}

impl PidLaw {
    /// One PID per joint of `rig`, clamped to each actuator's effort range.
    pub fn new(rig: &Rig) -> PidLaw {
        let idle = Pid::new(
            PidGains {
                kp: 0.0,
                ki: 0.0,
                kd: 0.0,
                derivative_cutoff_hz: 1.0,
                bias: 0.0,
            },
            0.0,
            0.0,
        );
        let mut channels = [idle; MAX_JOINTS];
        for (channel, joint) in channels.iter_mut().zip(&rig.joints) {
            let (min, max) = joint.actuator.effort_range();
            *channel = Pid::new(joint.pid, min, max);
        }
        PidLaw {
            channels,
            joint_count: rig.joints.len(),
            fault_joint: None,
        }
    }
}

impl ControlLaw for PidLaw {
    fn kind(&self) -> LawKind {
        LawKind::Pid
    }

    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        for j in 0..self.joint_count.min(input.joint_count) {
            let error = input.reference[j].q_rad - input.state[j].q_rad;
            self.channels[j].reset(error, effort_now.effort[j]);
        }
        self.fault_joint = None;
    }

    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        for j in 0..self.joint_count.min(input.joint_count) {
            let error = input.reference[j].q_rad - input.state[j].q_rad;
            let effort = self.channels[j].step(error, input.dt_s);
            // An infinite error can saturate to a finite output, but it has left the channel's
            // state infinite or NaN: a fault as well.
            output.effort[j] = if effort.is_finite() && error.is_finite() {
                effort
            } else {
                self.fault_joint = self.fault_joint.or(Some(j));
                0.0
            };
        }
    }

    fn fault(&self) -> bool {
        self.fault_joint.is_some()
    }

    fn fault_joint(&self) -> Option<usize> {
        self.fault_joint
    }

    fn param(&self, joint: usize, param: usize) -> f64 {
        let g = self.channels[joint].gains();
        match param {
            0 => g.kp,
            1 => g.ki,
            2 => g.kd,
            3 => g.derivative_cutoff_hz,
            _ => g.bias,
        }
    }

    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        let mut g = self.channels[joint].gains();
        match param {
            0 => g.kp = value,
            1 => g.ki = value,
            2 => g.kd = value,
            3 => g.derivative_cutoff_hz = value,
            _ => g.bias = value,
        }
        self.channels[joint].set_gains(g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, ki: f64, kd: f64) -> PidGains {
        PidGains {
            kp,
            ki,
            kd,
            derivative_cutoff_hz: 50.0,
            bias: 0.0,
        }
    }

    #[test]
    fn proportional_and_integral_terms_add_up() {
        let mut pid = Pid::new(gains(2.0, 10.0, 0.0), -100.0, 100.0);
        pid.reset(0.0, 0.0);
        // After 100 steps of 1 ms with error 1: P = 2, I = 10 * 1 * 0.1 = 1.
        let mut u = 0.0;
        for _ in 0..100 {
            u = pid.step(1.0, 0.001);
        }
        assert!((u - 3.0).abs() < 1e-9, "u = {u}");
    }

    #[test]
    fn output_is_clamped_and_integral_does_not_wind_up() {
        let mut pid = Pid::new(gains(1.0, 100.0, 0.0), 0.0, 5.0);
        pid.reset(0.0, 0.0);
        for _ in 0..10_000 {
            assert!(pid.step(1.0, 0.001) <= 5.0);
        }
        // Without anti-windup the integral would be 1000; it stops where the output saturates.
        assert!(pid.integral() <= 5.0, "integral {}", pid.integral());
        // So a reversed error pulls the output off the limit at once.
        let u = pid.step(-1.0, 0.001);
        assert!(u < 5.0, "u = {u}");
    }

    #[test]
    fn reset_is_bumpless() {
        let mut pid = Pid::new(gains(3.0, 50.0, 0.0), 0.0, 10.0);
        pid.reset(0.5, 4.0);
        let u = pid.step(0.5, 0.001);
        // Only the integral of one period (50 * 0.5 * 0.001 = 0.025) is added.
        assert!((u - 4.025).abs() < 1e-12, "u = {u}");
    }

    #[test]
    fn derivative_is_filtered() {
        let mut pid = Pid::new(gains(0.0, 0.0, 1.0), -1e9, 1e9);
        pid.reset(0.0, 0.0);
        // A ramp of error slope 2/s: the filtered derivative converges to 2.
        let mut u = 0.0;
        for k in 1..=1000 {
            u = pid.step(2.0 * k as f64 * 0.001, 0.001);
        }
        assert!((u - 2.0).abs() < 1e-6, "u = {u}");
        // A step of error is smoothed: the first output is alpha * step / dt, not step / dt.
        let mut pid = Pid::new(gains(0.0, 0.0, 1.0), -1e9, 1e9);
        pid.reset(0.0, 0.0);
        let first = pid.step(1.0, 0.001);
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * 50.0 * 0.001f64).exp();
        assert!((first - alpha * 1000.0).abs() < 1e-9, "first = {first}");
    }
}

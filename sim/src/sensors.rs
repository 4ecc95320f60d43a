//! What the sensors of one joint make of the truth: backlash, gain and offset errors,
//! bandwidth, delay, noise and resolution, each off unless `[sim.joints.sensors]` sets it.
//!
//! The effects are applied in the order the signal meets them: the mechanical play between
//! joint and angle sensor, the transducer's gain and offset, its bandwidth, the transport of
//! the sample (delay), then noise and the converter's resolution. They are stepped once per
//! control period (the rig's `period_us`), as the bus samples them.

use exo_rig::SimSensors;

use crate::actuator::DelayLine;

/// The true values the sensors of one joint look at (SI, `+q` in flexion).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Truth {
    pub(crate) q_rad: f64,
    pub(crate) pressure_pa: f64,
    pub(crate) torque_nm: f64,
    pub(crate) muscle_forces_n: [f64; 2],
    pub(crate) cuff_force_n: f64,
}

/// Standard-normal draws for one joint's noisy channels in one period.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct NoiseDraws {
    pub(crate) pressure: f64,
    pub(crate) torque: f64,
    pub(crate) angle: f64,
    pub(crate) forces: [f64; 2],
    pub(crate) cuff: f64,
}

/// What the sensors of one joint show, before the bus's converters.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Measured {
    pub(crate) q_rad: f64,
    pub(crate) pressure_pa: f64,
    pub(crate) torque_nm: f64,
    pub(crate) muscle_forces_n: [f64; 2],
    pub(crate) cuff_force_n: f64,
}

/// The sensor chain of one joint and its state.
#[derive(Debug, Clone)]
pub(crate) struct SensorChain {
    params: SimSensors,
    /// Pressure feedback noise, one standard deviation, Pa (the valve's `noise_kpa`).
    pressure_noise_pa: f64,
    /// Range the pressure feedback can show, Pa (a pair's difference is signed).
    pressure_range_pa: (f64, f64),
    /// Angle the sensor side of the backlash sits at, rad.
    play_rad: f64,
    angle_delay: DelayLine,
    torque_delay: DelayLine,
    /// Torque after the first-order bandwidth, N m.
    torque_filtered_nm: f64,
    /// Blending factor of the torque bandwidth per period, `1 - exp(-T 2 pi f)` (1 = none).
    torque_alpha: f64,
    /// Time of the next sample, s (for the `*_freezes_at_s` faults).
    t_s: f64,
    period_s: f64,
    /// The angle a frozen sensor keeps showing, rad.
    frozen_rad: Option<f64>,
    /// The torque a frozen sensor keeps showing, N m.
    frozen_nm: Option<f64>,
}

/// `x` rounded to a multiple of `step` (unchanged when `step` is 0).
fn quantise(x: f64, step: f64) -> f64 {
    if step > 0.0 {
        (x / step).round() * step
    } else {
        x
    }
}

impl SensorChain {
    /// The sensors of a joint that starts at angle `q0_rad`, sampled every `period_s`.
    pub(crate) fn new(
        params: SimSensors,
        pressure_noise_pa: f64,
        pressure_range_pa: (f64, f64),
        q0_rad: f64,
        period_s: f64,
    ) -> SensorChain {
        let steps = |delay_s: f64| (delay_s / period_s).round() as usize;
        let measured_q0 = (1.0 + params.angle_gain_error) * q0_rad + params.angle_offset_rad;
        let torque_alpha = if params.torque_bandwidth_hz > 0.0 {
            -(-period_s * core::f64::consts::TAU * params.torque_bandwidth_hz).exp_m1()
        } else {
            1.0
        };
        SensorChain {
            pressure_noise_pa,
            pressure_range_pa,
            play_rad: q0_rad,
            angle_delay: DelayLine::new(steps(params.angle_delay_s), measured_q0),
            torque_delay: DelayLine::new(steps(params.torque_delay_s), params.torque_offset_nm),
            torque_filtered_nm: params.torque_offset_nm,
            torque_alpha,
            t_s: 0.0,
            period_s,
            frozen_rad: None,
            frozen_nm: None,
            params,
        }
    }

    /// One period's measurement of `truth` with the noise draws `z`.
    pub(crate) fn sample(&mut self, truth: &Truth, z: &NoiseDraws) -> Measured {
        let p = &self.params;
        let half_play = 0.5 * p.backlash_rad;
        self.play_rad = self
            .play_rad
            .clamp(truth.q_rad - half_play, truth.q_rad + half_play);
        let angle = (1.0 + p.angle_gain_error) * self.play_rad + p.angle_offset_rad;
        let angle = self.angle_delay.push(angle) + p.angle_noise_rad * z.angle;

        let torque = (1.0 + p.torque_gain_error) * truth.torque_nm + p.torque_offset_nm;
        self.torque_filtered_nm += self.torque_alpha * (torque - self.torque_filtered_nm);
        let torque = self.torque_delay.push(self.torque_filtered_nm) + p.torque_noise_nm * z.torque;

        let pressure = (1.0 + p.pressure_gain_error) * truth.pressure_pa
            + p.pressure_offset_pa
            + self.pressure_noise_pa * z.pressure;

        let force = |f: f64, z: f64| {
            let f = (1.0 + p.force_gain_error) * f + p.force_offset_n + p.force_noise_n * z;
            quantise(f, p.force_resolution_n)
        };
        let angle = quantise(angle, p.angle_resolution_rad);
        let frozen = |at_s: f64| at_s > 0.0 && self.t_s >= at_s;
        let (angle_frozen, torque_frozen) =
            (frozen(p.angle_freezes_at_s), frozen(p.torque_freezes_at_s));
        self.t_s += self.period_s;
        Measured {
            q_rad: if angle_frozen {
                *self.frozen_rad.get_or_insert(angle)
            } else {
                angle
            },
            pressure_pa: pressure.clamp(self.pressure_range_pa.0, self.pressure_range_pa.1),
            torque_nm: if torque_frozen {
                *self.frozen_nm.get_or_insert(torque)
            } else {
                torque
            },
            muscle_forces_n: [
                force(truth.muscle_forces_n[0], z.forces[0]),
                force(truth.muscle_forces_n[1], z.forces[1]),
            ],
            cuff_force_n: force(truth.cuff_force_n, z.cuff),
        }
    }

    /// After the joint was forced to `q_rad`: the backlash relaxes there and the delayed
    /// samples are forgotten. Returns the angle the sensor now shows (without noise), rad.
    pub(crate) fn reset_angle(&mut self, q_rad: f64) -> f64 {
        let p = &self.params;
        self.play_rad = q_rad;
        let shown = (1.0 + p.angle_gain_error) * q_rad + p.angle_offset_rad;
        self.angle_delay.fill(shown);
        quantise(shown, p.angle_resolution_rad)
    }
}

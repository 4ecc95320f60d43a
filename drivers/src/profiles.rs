//! Device profiles: the affine maps between raw counts and SI units, one per device kind.
//!
//! Each decode has an exact encode so the virtual bus produces the counts a real terminal
//! would, quantisation included.

use std::f64::consts::TAU;

use exo_rig::{
    Actuator, CuffSensor, Encoder, LoadCells, PamPairProfile, TorqueSensor, ValveProfile,
};

/// Incremental encoder: signed multi-turn count to joint angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderProfile {
    rad_per_count: f64,
    offset_rad: f64,
}

impl EncoderProfile {
    /// Profile of a rig-file encoder.
    pub fn new(encoder: &Encoder) -> EncoderProfile {
        let sign = if encoder.inverted { -1.0 } else { 1.0 };
        EncoderProfile {
            rad_per_count: sign * TAU / f64::from(encoder.counts_per_rev),
            offset_rad: encoder.offset_rad,
        }
    }

    /// Joint angle of a count, rad.
    pub fn to_rad(&self, counts: i32) -> f64 {
        self.offset_rad + f64::from(counts) * self.rad_per_count
    }

    /// The count a real encoder shows at `q_rad` (rounded to the nearest count).
    pub fn to_counts(&self, q_rad: f64) -> i32 {
        saturate_i32(((q_rad - self.offset_rad) / self.rad_per_count).round())
    }

    /// Size of one count, rad.
    pub fn resolution_rad(&self) -> f64 {
        self.rad_per_count.abs()
    }
}

/// Analog pressure feedback of a proportional valve: ADC count to gauge pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureFeedbackProfile {
    pa_per_count: f64,
    full_scale_counts: i16,
    /// The channel carries a pair's pressure difference, which may be negative.
    signed: bool,
}

impl PressureFeedbackProfile {
    /// Profile of a rig-file valve's feedback channel.
    pub fn new(valve: &ValveProfile) -> PressureFeedbackProfile {
        PressureFeedbackProfile {
            pa_per_count: valve.pressure_max_pa / f64::from(valve.adc_full_scale_counts),
            full_scale_counts: valve.adc_full_scale_counts,
            signed: false,
        }
    }

    /// Profile of the pressure difference of an antagonistic pair (flexor minus extensor),
    /// formed from the two valves' feedback: the same scale, signed.
    pub fn pair(valve: &ValveProfile) -> PressureFeedbackProfile {
        PressureFeedbackProfile {
            signed: true,
            ..PressureFeedbackProfile::new(valve)
        }
    }

    /// Pressure of a count, Pa.
    pub fn to_pa(&self, counts: i16) -> f64 {
        f64::from(counts) * self.pa_per_count
    }

    /// The count the ADC shows at `pressure_pa`.
    pub fn to_counts(&self, pressure_pa: f64) -> i16 {
        saturate_i16((pressure_pa / self.pa_per_count).round())
    }

    /// Whether a count can come from a working sensor: the feedback is 0 V..full scale, so a
    /// reading more than 2 % of full scale outside it means a broken wire or a dead valve.
    /// A pair's difference may span `-full..=full`.
    pub fn plausible(&self, counts: i16) -> bool {
        let full = i32::from(self.full_scale_counts);
        let margin = full / 50;
        let low = if self.signed { -full } else { 0 };
        (low - margin..=full + margin).contains(&i32::from(counts))
    }
}

/// Actuator setpoint: SI effort to output count (valve DAC or drive torque count).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointProfile {
    counts_per_effort: f64,
    effort_min: f64,
    effort_max: f64,
}

impl SetpointProfile {
    /// Profile of a rig-file actuator.
    pub fn new(actuator: &Actuator) -> SetpointProfile {
        let (effort_min, effort_max) = actuator.effort_range();
        let counts_per_effort = match actuator {
            Actuator::PamValve(valve) => {
                f64::from(valve.dac_full_scale_counts) / valve.pressure_max_pa
            }
            // NOTE: one signed count of dP per joint here; the bus splits it into the two
            // valves' setpoints P0 +/- dP where it maps the process image to terminals.
            Actuator::PamPair(pair) => {
                f64::from(pair.valve.dac_full_scale_counts) / pair.valve.pressure_max_pa
            }
            Actuator::TorqueDrive(drive) => drive.counts_per_nm,
        };
        SetpointProfile {
            counts_per_effort,
            effort_min,
            effort_max,
        }
    }

    /// Profile of an antagonistic pair's nominal pressure `P0`: one count per pascal, in
    /// `[0, pressure_max]`. The valves' DAC quantises the sums `P0 +/- dP` where the bus maps
    /// the image to its terminals; quantising `P0` here too would round twice (and move a
    /// rig's file value, 0.3 MPa, to the DAC step below it).
    pub fn nominal_pressure(pair: &PamPairProfile) -> SetpointProfile {
        SetpointProfile {
            counts_per_effort: 1.0,
            effort_min: 0.0,
            effort_max: pair.valve.pressure_max_pa,
        }
    }

    /// Output count for `effort` (Pa or N m), clamped to the actuator's range; NaN gives the
    /// count of zero effort, never motion.
    pub fn to_counts(&self, effort: f64) -> i32 {
        let effort = if effort.is_nan() {
            0.0
        } else {
            effort.clamp(self.effort_min, self.effort_max)
        };
        saturate_i32((effort * self.counts_per_effort).round())
    }

    /// Effort a device applies for an output count (Pa or N m).
    pub fn to_effort(&self, counts: i32) -> f64 {
        f64::from(counts) / self.counts_per_effort
    }
}

/// Joint torque sensor: ADC count to torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSensorProfile {
    nm_per_count: f64,
    offset_counts: i16,
}

impl TorqueSensorProfile {
    /// Profile of a rig-file torque sensor.
    pub fn new(sensor: &TorqueSensor) -> TorqueSensorProfile {
        TorqueSensorProfile {
            nm_per_count: sensor.nm_per_count,
            offset_counts: sensor.offset_counts,
        }
    }

    /// Torque of a count, N m.
    pub fn to_nm(&self, counts: i16) -> f64 {
        (f64::from(counts) - f64::from(self.offset_counts)) * self.nm_per_count
    }

    /// The count the ADC shows at `torque_nm`.
    pub fn to_counts(&self, torque_nm: f64) -> i16 {
        saturate_i16((torque_nm / self.nm_per_count + f64::from(self.offset_counts)).round())
    }

    /// A saturated ADC means the torque is unknown, not that it equals full scale.
    pub fn plausible(&self, counts: i16) -> bool {
        counts != i16::MAX && counts != i16::MIN
    }
}

/// Force sensor at the cuff: ADC count to the force normal to the link, and the lever that
/// makes it a torque on the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CuffSensorProfile {
    n_per_count: f64,
    offset_counts: i16,
    lever_m: f64,
}

impl CuffSensorProfile {
    /// Profile of a rig-file cuff sensor.
    pub fn new(sensor: &CuffSensor) -> CuffSensorProfile {
        CuffSensorProfile {
            n_per_count: sensor.n_per_count,
            offset_counts: sensor.offset_counts,
            lever_m: sensor.lever_m,
        }
    }

    /// Force of a count, N (positive pushes the link towards `+q`).
    pub fn to_n(&self, counts: i16) -> f64 {
        (f64::from(counts) - f64::from(self.offset_counts)) * self.n_per_count
    }

    /// The count the ADC shows at `force_n`.
    pub fn to_counts(&self, force_n: f64) -> i16 {
        saturate_i16((force_n / self.n_per_count + f64::from(self.offset_counts)).round())
    }

    /// The torque a cuff force puts on the joint, `l F`, N m in `+q`.
    pub fn torque_nm(&self, force_n: f64) -> f64 {
        self.lever_m * force_n
    }

    /// A saturated ADC means the force is unknown, not that it equals full scale.
    pub fn plausible(&self, counts: i16) -> bool {
        counts != i16::MAX && counts != i16::MIN
    }
}

/// The load cells of an antagonistic pair's muscles: ADC count to the muscle's pull, one
/// calibration for both cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCellProfile {
    n_per_count: f64,
    offset_counts: i16,
}

impl LoadCellProfile {
    /// Profile of a rig file's load cells.
    pub fn new(cells: &LoadCells) -> LoadCellProfile {
        LoadCellProfile {
            n_per_count: cells.n_per_count,
            offset_counts: cells.offset_counts,
        }
    }

    /// Pull of a count, N (positive in tension).
    pub fn to_n(&self, counts: i16) -> f64 {
        (f64::from(counts) - f64::from(self.offset_counts)) * self.n_per_count
    }

    /// The count the ADC shows at `force_n`.
    pub fn to_counts(&self, force_n: f64) -> i16 {
        saturate_i16((force_n / self.n_per_count + f64::from(self.offset_counts)).round())
    }

    /// A saturated ADC means the pull is unknown, not that it equals full scale.
    pub fn plausible(&self, counts: i16) -> bool {
        counts != i16::MAX && counts != i16::MIN
    }
}

fn saturate_i32(value: f64) -> i32 {
    // `as` saturates and maps NaN to 0, which is what a raw channel should carry.
    value as i32
}

fn saturate_i16(value: f64) -> i16 {
    value as i16
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_rig::TorqueDriveProfile;
    use proptest::prelude::*;

    fn vppm() -> ValveProfile {
        ValveProfile {
            pressure_max_pa: 600_000.0,
            command_max_v: 10.0,
            dac_full_scale_counts: 32767,
            feedback_max_v: 10.0,
            adc_full_scale_counts: 32767,
        }
    }

    #[test]
    fn golden_values_of_the_vppm_and_2500_ppr_encoder() {
        // 000_e3691d2c67c97e6f.txt: VPPM-6L 0-0.6 MPa on 0-10 V; 2500 P/R encoder x4.
        let setpoint = SetpointProfile::new(&Actuator::PamValve(vppm()));
        assert_eq!(setpoint.to_counts(300_000.0), 16384); // 5 V
        assert_eq!(setpoint.to_counts(600_000.0), 32767);
        assert_eq!(setpoint.to_counts(-5.0), 0);
        assert_eq!(setpoint.to_counts(1e9), 32767);
        assert_eq!(setpoint.to_counts(f64::NAN), 0);
        let feedback = PressureFeedbackProfile::new(&vppm());
        assert!((feedback.to_pa(16384) - 300_009.155).abs() < 1e-2);
        assert!(feedback.plausible(0) && feedback.plausible(i16::MAX));
        assert!(!feedback.plausible(-1000), "a broken wire reads below 0 V");
        // A terminal with headroom above 10 V (27648 counts = 10 V) sees an over-range reading.
        let headroom = PressureFeedbackProfile::new(&ValveProfile {
            adc_full_scale_counts: 27648,
            ..vppm()
        });
        assert!(headroom.plausible(28000) && !headroom.plausible(30000));
        let encoder = EncoderProfile::new(&Encoder {
            counts_per_rev: 10_000,
            offset_rad: 0.0,
            inverted: false,
        });
        assert_eq!(encoder.to_counts(17.5f64.to_radians()), 486); // 17.5 deg = 486.1 counts
        assert!((encoder.to_rad(2500) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn cuff_sensor_golden_values_and_saturation() {
        // The ABLE elbow's +/-200 N over 16 bits, 165 mm from the joint, 10 counts of offset.
        let p = CuffSensorProfile::new(&CuffSensor {
            n_per_count: 0.0061,
            offset_counts: 10,
            lever_m: 0.165,
        });
        // -18.93 N (the relaxed forearm of 003 eq. 2) is -3103.3 counts from the offset.
        assert_eq!(p.to_counts(-18.93), -3093);
        assert!((p.to_n(-3093) - -18.9283).abs() < 1e-9);
        assert!((p.to_n(10)).abs() < 1e-12, "the offset count reads 0 N");
        // l F: 100 N at the cuff is 16.5 N m on the joint.
        assert!((p.torque_nm(100.0) - 16.5).abs() < 1e-12);
        // Beyond +/-199.9 N the ADC saturates, and a saturated count is not a force.
        assert_eq!(p.to_counts(500.0), i16::MAX);
        assert_eq!(p.to_counts(-500.0), i16::MIN);
        assert_eq!(p.to_counts(f64::NAN), 0);
        assert!(!p.plausible(i16::MAX) && !p.plausible(i16::MIN));
        assert!(p.plausible(32766) && p.plausible(-32767) && p.plausible(0));
    }

    #[test]
    fn load_cell_golden_values_and_saturation() {
        // gait-2dof-pam: a 3 kN cell through a 12-bit ADC, 0.73 N per count; 5 counts of
        // offset here.
        let p = LoadCellProfile::new(&LoadCells {
            n_per_count: 0.73,
            offset_counts: 5,
        });
        // 412.5 N is 565.07 counts from the offset.
        assert_eq!(p.to_counts(412.5), 570);
        assert!((p.to_n(570) - 412.45).abs() < 1e-9);
        assert!(p.to_n(5).abs() < 1e-12, "the offset count reads 0 N");
        // A slack muscle under the cell's noise reads a little below zero: still a pull.
        assert_eq!(p.to_counts(-1.0), 4);
        assert!((p.to_n(4) - -0.73).abs() < 1e-12);
        // Beyond +/-23.9 kN the 16-bit channel saturates, and a saturated count is no force.
        assert_eq!(p.to_counts(30_000.0), i16::MAX);
        assert_eq!(p.to_counts(-30_000.0), i16::MIN);
        assert_eq!(p.to_counts(f64::NAN), 0);
        assert!(!p.plausible(i16::MAX) && !p.plausible(i16::MIN));
        assert!(p.plausible(32766) && p.plausible(-32767) && p.plausible(0));
    }

    #[test]
    fn nominal_pressure_goes_out_in_pascal_within_one_valves_range() {
        // gait-2dof-pam: ITV2030 0-0.5 MPa on the myRIO's 12-bit 0-5 V output.
        let pair = PamPairProfile {
            valve: ValveProfile {
                pressure_max_pa: 500_000.0,
                command_max_v: 5.0,
                dac_full_scale_counts: 4095,
                feedback_max_v: 5.0,
                adc_full_scale_counts: 4095,
            },
            nominal_pressure_pa: 250_000.0,
        };
        let p = SetpointProfile::nominal_pressure(&pair);
        // One count per pascal: the file's 0.25 MPa goes out as it is.
        assert_eq!(p.to_counts(250_000.0), 250_000);
        assert_eq!(p.to_effort(250_000), 250_000.0);
        assert_eq!(p.to_counts(123_456.4), 123_456);
        // A P0 is a pressure of one valve: [0, 0.5 MPa], not the pair's +/-0.25 MPa of dP.
        assert_eq!(p.to_counts(400_000.0), 400_000);
        assert_eq!(p.to_counts(-1.0), 0);
        assert_eq!(p.to_counts(1e9), 500_000);
        let dp = SetpointProfile::new(&Actuator::PamPair(pair));
        assert_eq!(dp.to_counts(400_000.0), 2047, "dP stops at P0");
    }

    proptest! {
        #[test]
        fn encoder_round_trip_is_within_half_a_count(
            q in -20.0f64..20.0, cpr in 4u32..1_000_000, offset in -3.0f64..3.0, inverted: bool,
        ) {
            let p = EncoderProfile::new(&Encoder { counts_per_rev: cpr, offset_rad: offset, inverted });
            let back = p.to_rad(p.to_counts(q));
            prop_assert!((back - q).abs() <= 0.5 * p.resolution_rad() + 1e-9);
        }

        #[test]
        fn counts_round_trip_exactly(counts in 0i32..=32767) {
            let valve = SetpointProfile::new(&Actuator::PamValve(vppm()));
            prop_assert_eq!(valve.to_counts(valve.to_effort(counts)), counts);
            let drive = SetpointProfile::new(&Actuator::TorqueDrive(TorqueDriveProfile {
                torque_max_nm: 40.0, counts_per_nm: 100.0, position: None
            }));
            let c = counts % 4001 - 2000;
            prop_assert_eq!(drive.to_counts(drive.to_effort(c)), c);
        }

        #[test]
        fn torque_round_trip(counts in -32767i16..32767, offset in -100i16..100) {
            let p = TorqueSensorProfile::new(&TorqueSensor { nm_per_count: 0.001, offset_counts: offset });
            prop_assert_eq!(p.to_counts(p.to_nm(counts)), counts);
        }

        #[test]
        fn cuff_round_trip(
            counts in -32767i16..32767, offset in -100i16..100, inverted: bool,
        ) {
            let n_per_count = if inverted { -0.0061 } else { 0.0061 };
            let p = CuffSensorProfile::new(&CuffSensor { n_per_count, offset_counts: offset, lever_m: 0.165 });
            prop_assert_eq!(p.to_counts(p.to_n(counts)), counts);
            // Within half a count of any force inside the range.
            let force = p.to_n(counts) + 0.3 * n_per_count;
            prop_assert!((p.to_n(p.to_counts(force)) - force).abs() <= 0.5 * 0.0061 + 1e-12);
        }

        #[test]
        fn load_cell_round_trip(
            counts in -32767i16..32767, offset in -100i16..100, n_per_count in 0.01f64..5.0,
        ) {
            let p = LoadCellProfile::new(&LoadCells { n_per_count, offset_counts: offset });
            prop_assert_eq!(p.to_counts(p.to_n(counts)), counts);
            // Within half a count of any force inside the range.
            let force = p.to_n(counts) + 0.3 * n_per_count;
            prop_assert!((p.to_n(p.to_counts(force)) - force).abs() <= 0.5 * n_per_count + 1e-9);
        }
    }
}

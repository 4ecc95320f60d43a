//! Reference trajectories of 000_e3691d2c67c97e6f.txt sec. IV (sine, triangle, swept sine)
//! and a hold, plus the `KIND:key=value,...` text form the command line uses.

use std::f64::consts::PI;

use crate::law::{JointReference, Repetition};

/// A reference trajectory for one joint, SI. `t_s` counts from the trajectory's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory {
    /// Constant position.
    Hold {
        /// Position, rad.
        q_rad: f64,
    },
    /// `offset + amplitude sin(2 pi f t + phase)`.
    Sine {
        /// Amplitude, rad.
        amplitude_rad: f64,
        /// Centre, rad.
        offset_rad: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Phase at t = 0, rad.
        phase_rad: f64,
    },
    /// Triangle wave of the same amplitude, centre and frequency, rising through the centre at t = 0.
    Triangle {
        /// Amplitude, rad.
        amplitude_rad: f64,
        /// Centre, rad.
        offset_rad: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
    },
    /// Linear chirp from `start_hz` to `end_hz` over `sweep_s`, then constant at `end_hz`.
    SweptSine {
        /// Amplitude, rad.
        amplitude_rad: f64,
        /// Centre, rad.
        offset_rad: f64,
        /// Frequency at t = 0, Hz.
        start_hz: f64,
        /// Frequency from `sweep_s` on, Hz.
        end_hz: f64,
        /// Sweep duration, s.
        sweep_s: f64,
    },
}

impl Trajectory {
    /// Reference position and velocity at `t_s`.
    pub fn sample(&self, t_s: f64) -> JointReference {
        match *self {
            Trajectory::Hold { q_rad } => JointReference {
                q_rad,
                dq_rad_s: 0.0,
                repetition: None,
            },
            Trajectory::Sine {
                amplitude_rad,
                offset_rad,
                frequency_hz,
                phase_rad,
            } => {
                let w = 2.0 * PI * frequency_hz;
                JointReference {
                    q_rad: offset_rad + amplitude_rad * (w * t_s + phase_rad).sin(),
                    dq_rad_s: amplitude_rad * w * (w * t_s + phase_rad).cos(),
                    repetition: Repetition::at(t_s, frequency_hz),
                }
            }
            Trajectory::Triangle {
                amplitude_rad,
                offset_rad,
                frequency_hz,
            } => {
                let x = (frequency_hz * t_s).rem_euclid(1.0);
                let slope = 4.0 * amplitude_rad * frequency_hz;
                let (unit, sign) = if x < 0.25 {
                    (4.0 * x, 1.0)
                } else if x < 0.75 {
                    (2.0 - 4.0 * x, -1.0)
                } else {
                    (4.0 * x - 4.0, 1.0)
                };
                JointReference {
                    q_rad: offset_rad + amplitude_rad * unit,
                    dq_rad_s: sign * slope,
                    repetition: Repetition::at(t_s, frequency_hz),
                }
            }
            Trajectory::SweptSine {
                amplitude_rad,
                offset_rad,
                start_hz,
                end_hz,
                sweep_s,
            } => {
                let rate = (end_hz - start_hz) / sweep_s;
                let (phase, frequency) = if t_s <= sweep_s {
                    (
                        2.0 * PI * (start_hz * t_s + 0.5 * rate * t_s * t_s),
                        start_hz + rate * t_s,
                    )
                } else {
                    let at_end = 2.0 * PI * (start_hz * sweep_s + 0.5 * rate * sweep_s * sweep_s);
                    (at_end + 2.0 * PI * end_hz * (t_s - sweep_s), end_hz)
                };
                JointReference {
                    q_rad: offset_rad + amplitude_rad * phase.sin(),
                    dq_rad_s: amplitude_rad * 2.0 * PI * frequency * phase.cos(),
                    repetition: None,
                }
            }
        }
    }

    /// Lowest and highest position the trajectory ever reaches, rad.
    pub fn bounds_rad(&self) -> (f64, f64) {
        match *self {
            Trajectory::Hold { q_rad } => (q_rad, q_rad),
            Trajectory::Sine {
                amplitude_rad,
                offset_rad,
                ..
            }
            | Trajectory::Triangle {
                amplitude_rad,
                offset_rad,
                ..
            }
            | Trajectory::SweptSine {
                amplitude_rad,
                offset_rad,
                ..
            } => (
                offset_rad - amplitude_rad.abs(),
                offset_rad + amplitude_rad.abs(),
            ),
        }
    }
}

/// A trajectory for a named joint, as parsed from `KIND:joint=NAME,key=value,...`.
///
/// Kinds and keys (degrees and hertz, as people write them):
/// - `hold:joint=elbow,q_deg=20`
/// - `sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05[,phase_deg=0]`
/// - `triangle:joint=elbow,amp_deg=10,offset_deg=15,freq_hz=0.05`
/// - `swept:joint=elbow,amp_deg=10,offset_deg=15,start_hz=0.05,end_hz=0.1,sweep_s=60`
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectorySpec {
    /// Joint name.
    pub joint: String,
    /// The trajectory, SI.
    pub trajectory: Trajectory,
}

/// Why a trajectory text was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectorySpecError {
    /// No `KIND:` prefix or an unknown kind.
    #[error("unknown trajectory kind '{kind}' (expected one of: hold, sine, triangle, swept)")]
    UnknownKind {
        /// The kind given.
        kind: String,
    },
    /// A `key=value` item without `=`.
    #[error("'{item}' is not key=value")]
    NotKeyValue {
        /// The item given.
        item: String,
    },
    /// A key this kind does not take.
    #[error("unknown key '{key}' for {kind} (expected: {expected})")]
    UnknownKey {
        /// The key given.
        key: String,
        /// Trajectory kind.
        kind: &'static str,
        /// The keys it takes.
        expected: &'static str,
    },
    /// A required key is missing.
    #[error("missing key '{key}' for {kind}")]
    MissingKey {
        /// The missing key.
        key: &'static str,
        /// Trajectory kind.
        kind: &'static str,
    },
    /// A value that is not a finite number or outside its range.
    #[error("{key}: {reason} (got '{value}')")]
    BadValue {
        /// The key.
        key: String,
        /// The value given.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
}

impl TrajectorySpec {
    /// Parses `KIND:joint=NAME,key=value,...`.
    ///
    /// # Errors
    /// The first problem found, naming the key and the value.
    pub fn parse(text: &str) -> Result<TrajectorySpec, TrajectorySpecError> {
        let (kind, rest) = text.split_once(':').unwrap_or((text, ""));
        let (kind, keys): (&'static str, &'static [&'static str]) = match kind {
            "hold" => ("hold", &["joint", "q_deg"]),
            "sine" => (
                "sine",
                &["joint", "amp_deg", "offset_deg", "freq_hz", "phase_deg"],
            ),
            "triangle" => ("triangle", &["joint", "amp_deg", "offset_deg", "freq_hz"]),
            "swept" => (
                "swept",
                &[
                    "joint",
                    "amp_deg",
                    "offset_deg",
                    "start_hz",
                    "end_hz",
                    "sweep_s",
                ],
            ),
            other => {
                return Err(TrajectorySpecError::UnknownKind {
                    kind: other.to_string(),
                });
            }
        };
        let expected = match kind {
            "hold" => "joint, q_deg",
            "sine" => "joint, amp_deg, offset_deg, freq_hz, phase_deg",
            "triangle" => "joint, amp_deg, offset_deg, freq_hz",
            _ => "joint, amp_deg, offset_deg, start_hz, end_hz, sweep_s",
        };
        let mut values: [Option<&str>; 6] = [None; 6];
        for item in rest.split(',').filter(|item| !item.is_empty()) {
            let (key, value) =
                item.split_once('=')
                    .ok_or_else(|| TrajectorySpecError::NotKeyValue {
                        item: item.to_string(),
                    })?;
            let index = keys.iter().position(|k| *k == key).ok_or_else(|| {
                TrajectorySpecError::UnknownKey {
                    key: key.to_string(),
                    kind,
                    expected,
                }
            })?;
            values[index] = Some(value);
        }
        let get = |key: &'static str| -> Result<&str, TrajectorySpecError> {
            let index = keys.iter().position(|k| *k == key).unwrap_or(0);
            values[index].ok_or(TrajectorySpecError::MissingKey { key, kind })
        };
        let joint = get("joint")?.to_string();
        let number = |key: &'static str, positive: bool| -> Result<f64, TrajectorySpecError> {
            let raw = get(key)?;
            let bad = |reason| TrajectorySpecError::BadValue {
                key: key.to_string(),
                value: raw.to_string(),
                reason,
            };
            let value: f64 = raw.parse().map_err(|_| bad("not a number"))?;
            if !value.is_finite() {
                return Err(bad("must be finite"));
            }
            if positive && value <= 0.0 {
                return Err(bad("must be greater than 0"));
            }
            Ok(value)
        };
        let trajectory = match kind {
            "hold" => Trajectory::Hold {
                q_rad: number("q_deg", false)?.to_radians(),
            },
            "sine" => Trajectory::Sine {
                amplitude_rad: number("amp_deg", false)?.to_radians(),
                offset_rad: number("offset_deg", false)?.to_radians(),
                frequency_hz: number("freq_hz", true)?,
                phase_rad: if values[4].is_some() {
                    number("phase_deg", false)?.to_radians()
                } else {
                    0.0
                },
            },
            "triangle" => Trajectory::Triangle {
                amplitude_rad: number("amp_deg", false)?.to_radians(),
                offset_rad: number("offset_deg", false)?.to_radians(),
                frequency_hz: number("freq_hz", true)?,
            },
            _ => Trajectory::SweptSine {
                amplitude_rad: number("amp_deg", false)?.to_radians(),
                offset_rad: number("offset_deg", false)?.to_radians(),
                start_hz: number("start_hz", true)?,
                end_hz: number("end_hz", true)?,
                sweep_s: number("sweep_s", true)?,
            },
        };
        Ok(TrajectorySpec { joint, trajectory })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_of_the_paper_parses_and_samples() {
        let spec =
            TrajectorySpec::parse("sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05")
                .unwrap();
        assert_eq!(spec.joint, "elbow");
        let at = |t: f64| spec.trajectory.sample(t).q_rad.to_degrees();
        assert!((at(0.0) - 17.5).abs() < 1e-12);
        assert!((at(5.0) - 30.0).abs() < 1e-12); // quarter period of 20 s
        assert!((at(15.0) - 5.0).abs() < 1e-12);
        let (lo, hi) = spec.trajectory.bounds_rad();
        assert!((lo.to_degrees() - 5.0).abs() < 1e-12 && (hi.to_degrees() - 30.0).abs() < 1e-12);
    }

    #[test]
    fn velocity_matches_finite_difference() {
        let kinds = [
            "sine:joint=a,amp_deg=12.5,offset_deg=17.5,freq_hz=0.1,phase_deg=30",
            "triangle:joint=a,amp_deg=10,offset_deg=15,freq_hz=0.05",
            "swept:joint=a,amp_deg=10,offset_deg=15,start_hz=0.05,end_hz=0.1,sweep_s=60",
        ];
        for text in kinds {
            let traj = TrajectorySpec::parse(text).unwrap().trajectory;
            for t in [0.7, 3.3, 12.1, 44.4, 71.0] {
                let h = 1e-6;
                let fd = (traj.sample(t + h).q_rad - traj.sample(t - h).q_rad) / (2.0 * h);
                let dq = traj.sample(t).dq_rad_s;
                assert!((fd - dq).abs() < 1e-6, "{text} at {t}: {fd} vs {dq}");
            }
        }
    }

    #[test]
    fn triangle_reaches_its_corners() {
        let traj = TrajectorySpec::parse("triangle:joint=a,amp_deg=10,offset_deg=15,freq_hz=0.05")
            .unwrap()
            .trajectory;
        let deg = |t: f64| traj.sample(t).q_rad.to_degrees();
        assert!((deg(5.0) - 25.0).abs() < 1e-9);
        assert!((deg(10.0) - 15.0).abs() < 1e-9);
        assert!((deg(15.0) - 5.0).abs() < 1e-9);
        assert!((deg(20.0) - 15.0).abs() < 1e-9);
    }

    #[test]
    fn refusals_name_the_problem() {
        let err = TrajectorySpec::parse("square:joint=a").unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown trajectory kind 'square' (expected one of: hold, sine, triangle, swept)"
        );
        let err =
            TrajectorySpec::parse("sine:joint=a,amp_deg=1,offset_deg=2,freq_hz=0").unwrap_err();
        assert_eq!(err.to_string(), "freq_hz: must be greater than 0 (got '0')");
        let err = TrajectorySpec::parse("sine:joint=a,amp_deg=1,offset_deg=2").unwrap_err();
        assert_eq!(err.to_string(), "missing key 'freq_hz' for sine");
        let err = TrajectorySpec::parse("hold:joint=a,q=3").unwrap_err();
        assert_eq!(
            err.to_string(),
            "unknown key 'q' for hold (expected: joint, q_deg)"
        );
        let err = TrajectorySpec::parse("hold:joint=a,q_deg=nan").unwrap_err();
        assert_eq!(err.to_string(), "q_deg: must be finite (got 'nan')");
    }
}

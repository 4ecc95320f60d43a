//! The supervisor's checks on the state stream: pure, no clock, no I/O.
//!
//! Time comes in as `now_ns` (CLOCK_MONOTONIC, ns) from the caller, so every check can be
//! driven by crafted samples and crafted times in tests.
//!
//! A *session* is one uninterrupted stream of samples from one `exod`: the sequence must be
//! contiguous inside it. A session starts with the first sample after [`Checker::new`] or
//! [`Checker::new_session`], and also when a daemon that stopped cleanly (last state
//! `Disabled` or `Stopped`) comes back with sequence 0: that is a restart, not lost samples.

use std::fmt;

use exo_ipc::{LAYOUT_VERSION, MAX_JOINTS, StateSample, StopState, SupervisorCheck};
use exo_rig::JointLimits;

use crate::following::{FollowingWatch, NotFollowing};

/// One problem the checker found.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Finding {
    /// The sample's `layout_version` is not this build's [`LAYOUT_VERSION`]: its fields cannot
    /// be trusted. Reported as [`SupervisorCheck::NotFinite`] (the IPC contract has no check
    /// of its own for it).
    LayoutMismatch {
        /// The sample's layout version.
        found: u32,
    },
    /// The sample carries another number of joints than the rig file: the supervisor cannot
    /// check them all. Reported as [`SupervisorCheck::NotFinite`].
    JointCount {
        /// The sample's `joint_count`.
        found: u32,
        /// Joints of the rig file.
        expected: usize,
    },
    /// A value of a joint is NaN or infinite.
    NotFinite {
        /// Joint index.
        joint: u8,
        /// Which field of [`exo_ipc::JointSample`].
        field: &'static str,
    },
    /// A joint outside the supervisor's position limits.
    JointLimit {
        /// Joint index.
        joint: u8,
        /// Measured position, rad.
        q_rad: f64,
    },
    /// A joint faster than the supervisor's velocity limit.
    VelocityLimit {
        /// Joint index.
        joint: u8,
        /// Estimated velocity, rad/s.
        dq_rad_s: f64,
    },
    /// Sequence numbers missing (or going backwards) between two samples.
    SequenceGap {
        /// The sequence number that should have come.
        expected: u64,
        /// The one that came.
        got: u64,
    },
    /// No sample for longer than the staleness limit while the rig was enabled or stopping.
    Stale {
        /// Time since the newest sample, ns.
        age_ns: u64,
    },
    /// A joint that does not follow its reference under a law that tracks references.
    NotFollowing(NotFollowing),
}

impl Finding {
    /// The check this finding belongs to, as sent to exod and published in heartbeats.
    pub fn check(self) -> SupervisorCheck {
        match self {
            Finding::LayoutMismatch { .. } | Finding::JointCount { .. } => {
                SupervisorCheck::NotFinite
            }
            Finding::NotFinite { .. } => SupervisorCheck::NotFinite,
            Finding::JointLimit { .. } => SupervisorCheck::JointLimit,
            Finding::VelocityLimit { .. } => SupervisorCheck::VelocityLimit,
            Finding::SequenceGap { .. } => SupervisorCheck::SequenceGap,
            Finding::Stale { .. } => SupervisorCheck::Stale,
            Finding::NotFollowing(_) => SupervisorCheck::FollowingError,
        }
    }

    /// The joint index it is about, `u8::MAX` when it is not about one joint.
    pub fn joint(self) -> u8 {
        match self {
            Finding::NotFinite { joint, .. }
            | Finding::JointLimit { joint, .. }
            | Finding::VelocityLimit { joint, .. } => joint,
            Finding::NotFollowing(how) => how.joint(),
            _ => u8::MAX,
        }
    }
}

impl fmt::Display for Finding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Finding::LayoutMismatch { found } => write!(
                f,
                "sample has message layout v{found}, this supervisor speaks v{LAYOUT_VERSION}"
            ),
            Finding::JointCount { found, expected } => {
                write!(f, "sample has {found} joints, the rig file {expected}")
            }
            Finding::NotFinite { joint, field } => {
                write!(f, "joint {joint}: {field} is not finite")
            }
            Finding::JointLimit { joint, q_rad } => write!(
                f,
                "joint {joint}: position {:.3} deg outside the supervisor's limits",
                q_rad.to_degrees()
            ),
            Finding::VelocityLimit { joint, dq_rad_s } => write!(
                f,
                "joint {joint}: speed {:.3} deg/s above the supervisor's limit",
                dq_rad_s.to_degrees()
            ),
            Finding::SequenceGap { expected, got } => {
                write!(f, "sequence gap: expected sample {expected}, got {got}")
            }
            Finding::Stale { age_ns } => write!(
                f,
                "no state sample for {:.1} ms while the rig is enabled or stopping",
                age_ns as f64 / 1e6
            ),
            Finding::NotFollowing(NotFollowing::Behind { joint, error_rad }) => write!(
                f,
                "joint {joint}: {:.3} deg from its reference, beyond the supervisor's \
                 following limit",
                error_rad.abs().to_degrees()
            ),
            Finding::NotFollowing(NotFollowing::Frozen { joint, travel_rad }) => write!(
                f,
                "joint {joint}: angle reading unchanged while its reference travelled {:.3} deg",
                travel_rad.to_degrees()
            ),
        }
    }
}

/// What one sample showed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Verdict {
    /// What is wrong with the sample itself (layout, joint count, finite, position,
    /// velocity, following): the first problem found, in that order and then joint order.
    /// This is "violation present".
    pub sample: Option<Finding>,
    /// What is wrong with its place in the stream (a sequence gap).
    pub sequence: Option<Finding>,
}

impl Verdict {
    /// The finding to act on: the sample's own problem first (it names a joint), else the gap.
    pub fn first(&self) -> Option<Finding> {
        self.sample.or(self.sequence)
    }
}

/// Whether the stream is still alive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Staleness {
    /// A sample came within the limit, or none came in this session yet.
    Fresh,
    /// No sample for the limit while the rig was enabled or stopping: a fault.
    Stale(Finding),
    /// No sample for the limit, but the last one showed a rig at rest (`Disabled` or
    /// `Stopped`): the daemon stopped cleanly; not a fault.
    Quiet,
}

/// The newest sample of the session, as far as the checks need it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastSeen {
    sequence: u64,
    stop_state: StopState,
    received_ns: u64,
}

/// The supervisor's checks, with its own copy of the limits.
#[derive(Debug, Clone)]
pub struct Checker {
    limits: Vec<JointLimits>,
    following: FollowingWatch,
    stale_after_ns: u64,
    last: Option<LastSeen>,
    last_tick_ns: Option<u64>,
}

impl Checker {
    /// Checks against `limits` and `max_following_error_rad` (rad; one of each per rig
    /// joint, in joint order, at most [`MAX_JOINTS`]); a stream silent for `stale_after_s`
    /// (s, > 0) while enabled is stale.
    pub fn new(
        limits: &[JointLimits],
        max_following_error_rad: &[f64],
        stale_after_s: f64,
    ) -> Checker {
        Checker {
            limits: limits[..limits.len().min(MAX_JOINTS)].to_vec(),
            following: FollowingWatch::new(max_following_error_rad),
            stale_after_ns: (stale_after_s * 1e9) as u64,
            last: None,
            last_tick_ns: None,
        }
    }

    /// Forgets the stream: the next sample starts a new session (after a reconnect).
    pub fn new_session(&mut self) {
        self.last = None;
    }

    /// Sequence number of the newest sample checked, if any in this session.
    pub fn last_sequence(&self) -> Option<u64> {
        self.last.map(|last| last.sequence)
    }

    /// Checks one sample received at `now_ns` and makes it the newest of the session.
    pub fn check(&mut self, sample: &StateSample, now_ns: u64) -> Verdict {
        let sequence = match self.last {
            None => None,
            // A daemon that was at rest and starts again from 0 restarted: new session.
            Some(last)
                if sample.sequence == 0
                    && matches!(last.stop_state, StopState::Disabled | StopState::Stopped) =>
            {
                None
            }
            Some(last) if sample.sequence != last.sequence.wrapping_add(1) => {
                Some(Finding::SequenceGap {
                    expected: last.sequence.wrapping_add(1),
                    got: sample.sequence,
                })
            }
            Some(_) => None,
        };
        let contiguous = self.last.is_some() && sequence.is_none();
        self.last = Some(LastSeen {
            sequence: sample.sequence,
            stop_state: sample.stop_state,
            received_ns: now_ns,
        });
        let own = self.sample_violation(sample);
        let following = if own.is_none() {
            self.following.check(sample, contiguous)
        } else {
            // A sample with a problem of its own is not judged on following (it may not be
            // finite): the travel starts afresh after it.
            self.following.forget();
            None
        };
        Verdict {
            sample: own.or(following.map(Finding::NotFollowing)),
            sequence,
        }
    }

    /// What is wrong with `sample` itself, regardless of the stream; `None` when healthy.
    pub fn sample_violation(&self, sample: &StateSample) -> Option<Finding> {
        if sample.layout_version != LAYOUT_VERSION {
            return Some(Finding::LayoutMismatch {
                found: sample.layout_version,
            });
        }
        if sample.joint_count as usize != self.limits.len() {
            return Some(Finding::JointCount {
                found: sample.joint_count,
                expected: self.limits.len(),
            });
        }
        for (j, (joint, limits)) in sample.joints().iter().zip(&self.limits).enumerate() {
            let index = j as u8;
            let fields = [
                ("q_rad", joint.q_rad),
                ("dq_rad_s", joint.dq_rad_s),
                ("reference_rad", joint.reference_rad),
                ("error_rad", joint.error_rad),
                ("torque_nm", joint.torque_nm),
                ("effort_command", joint.effort_command),
                ("pressure_pa", joint.pressure_pa),
            ];
            if let Some((field, _)) = fields.iter().find(|(_, x)| !x.is_finite()) {
                return Some(Finding::NotFinite {
                    joint: index,
                    field,
                });
            }
            // Written as "inside" (`contains` is false for NaN) so that nothing unchecked passes.
            if !(limits.min_rad..=limits.max_rad).contains(&joint.q_rad) {
                return Some(Finding::JointLimit {
                    joint: index,
                    q_rad: joint.q_rad,
                });
            }
            if !(0.0..=limits.max_velocity_rad_s).contains(&joint.dq_rad_s.abs()) {
                return Some(Finding::VelocityLimit {
                    joint: index,
                    dq_rad_s: joint.dq_rad_s,
                });
            }
        }
        None
    }

    /// Whether the stream went silent, at `now_ns`. Call on every turn of the loop.
    ///
    /// Silence only counts while the supervisor itself was running: if this call comes more
    /// than half the staleness limit after the previous one, the supervisor was paused (a
    /// starved process, a stopped VM), could not have seen samples either, and starts the
    /// silence clock again instead of blaming exod for its own pause.
    pub fn staleness(&mut self, now_ns: u64) -> Staleness {
        let paused = self
            .last_tick_ns
            .replace(now_ns)
            .is_some_and(|previous| now_ns.saturating_sub(previous) > self.stale_after_ns / 2);
        let Some(last) = self.last.as_mut() else {
            return Staleness::Fresh;
        };
        if paused {
            last.received_ns = last.received_ns.max(now_ns);
        }
        let last = *last;
        let age_ns = now_ns.saturating_sub(last.received_ns);
        if age_ns < self.stale_after_ns {
            return Staleness::Fresh;
        }
        match last.stop_state {
            StopState::Enabled | StopState::Stopping => Staleness::Stale(Finding::Stale { age_ns }),
            StopState::Disabled | StopState::Stopped => Staleness::Quiet,
        }
    }
}

#[cfg(test)]
mod tests {
    use exo_ipc::JointSample;

    use super::*;

    const MS: u64 = 1_000_000;

    /// Two joints: [-10, 80] deg at 100 deg/s, and [0, 90] deg at 50 deg/s.
    fn limits() -> Vec<JointLimits> {
        vec![
            JointLimits {
                min_rad: (-10.0f64).to_radians(),
                max_rad: 80.0f64.to_radians(),
                max_velocity_rad_s: 100.0f64.to_radians(),
            },
            JointLimits {
                min_rad: 0.0,
                max_rad: 90.0f64.to_radians(),
                max_velocity_rad_s: 50.0f64.to_radians(),
            },
        ]
    }

    fn checker() -> Checker {
        Checker::new(&limits(), &[10.0f64.to_radians(); 2], 0.050)
    }

    /// A healthy enabled sample: both joints at 20 deg, at rest.
    fn healthy(sequence: u64) -> StateSample {
        let mut sample = StateSample {
            joint_count: 2,
            sequence,
            stop_state: StopState::Enabled,
            ..StateSample::default()
        };
        for joint in &mut sample.joints[..2] {
            *joint = JointSample {
                q_rad: 20.0f64.to_radians(),
                reference_rad: 20.0f64.to_radians(),
                pressure_pa: 200_000.0,
                ..JointSample::default()
            };
        }
        sample
    }

    #[test]
    fn healthy_contiguous_samples_pass() {
        let mut checker = checker();
        for seq in 0..100 {
            let verdict = checker.check(&healthy(seq), seq * MS);
            assert_eq!(verdict, Verdict::default(), "sample {seq}");
        }
        assert_eq!(checker.last_sequence(), Some(99));
        assert_eq!(checker.staleness(99 * MS + 10 * MS), Staleness::Fresh);
    }

    #[test]
    fn position_limit_fires_with_its_joint() {
        let checker = checker();
        let mut sample = healthy(0);
        sample.joints[1].q_rad = 91.0f64.to_radians();
        let finding = checker
            .sample_violation(&sample)
            .expect("joint 1 beyond 90 deg");
        assert_eq!(finding.check(), SupervisorCheck::JointLimit);
        assert_eq!(finding.joint(), 1);
        // Below the lower limit of joint 0.
        let mut sample = healthy(0);
        sample.joints[0].q_rad = (-10.5f64).to_radians();
        let finding = checker
            .sample_violation(&sample)
            .expect("joint 0 below -10 deg");
        assert_eq!(
            (finding.check(), finding.joint()),
            (SupervisorCheck::JointLimit, 0)
        );
        // Exactly on the limit is inside.
        let mut sample = healthy(0);
        sample.joints[0].q_rad = 80.0f64.to_radians();
        assert_eq!(checker.sample_violation(&sample), None);
    }

    #[test]
    fn velocity_limit_fires_in_both_directions() {
        let checker = checker();
        for dq_deg_s in [51.0f64, -51.0] {
            let mut sample = healthy(0);
            sample.joints[1].dq_rad_s = dq_deg_s.to_radians();
            let finding = checker.sample_violation(&sample).expect("too fast");
            assert_eq!(finding.check(), SupervisorCheck::VelocityLimit);
            assert_eq!(finding.joint(), 1);
        }
        let mut sample = healthy(0);
        sample.joints[1].dq_rad_s = 49.0f64.to_radians();
        assert_eq!(checker.sample_violation(&sample), None);
    }

    #[test]
    fn nan_and_infinity_fire_not_finite_with_the_field() {
        let checker = checker();
        let mut sample = healthy(0);
        sample.joints[0].q_rad = f64::NAN;
        assert_eq!(
            checker.sample_violation(&sample),
            Some(Finding::NotFinite {
                joint: 0,
                field: "q_rad"
            })
        );
        let mut sample = healthy(0);
        sample.joints[1].pressure_pa = f64::INFINITY;
        let finding = checker.sample_violation(&sample).expect("inf pressure");
        assert_eq!(
            (finding.check(), finding.joint()),
            (SupervisorCheck::NotFinite, 1)
        );
        // NaN in a joint beyond joint_count is not looked at.
        let mut sample = healthy(0);
        sample.joints[5].q_rad = f64::NAN;
        assert_eq!(checker.sample_violation(&sample), None);
    }

    #[test]
    fn wrong_layout_or_joint_count_cannot_be_checked() {
        let checker = checker();
        let mut sample = healthy(0);
        sample.layout_version = LAYOUT_VERSION + 1;
        let finding = checker.sample_violation(&sample).expect("layout");
        assert!(matches!(finding, Finding::LayoutMismatch { .. }));
        assert_eq!(
            (finding.check(), finding.joint()),
            (SupervisorCheck::NotFinite, u8::MAX)
        );
        let mut sample = healthy(0);
        sample.joint_count = 1;
        assert_eq!(
            checker.sample_violation(&sample),
            Some(Finding::JointCount {
                found: 1,
                expected: 2
            })
        );
    }

    #[test]
    fn gap_is_detected_and_the_stream_resynchronises() {
        let mut checker = checker();
        assert_eq!(checker.check(&healthy(10), 0).first(), None);
        assert_eq!(checker.check(&healthy(11), MS).first(), None);
        let verdict = checker.check(&healthy(14), 2 * MS);
        assert_eq!(
            verdict.sequence,
            Some(Finding::SequenceGap {
                expected: 12,
                got: 14
            })
        );
        assert_eq!(verdict.sample, None, "the sample itself is fine");
        assert_eq!(
            (
                verdict.first().map(Finding::check),
                verdict.first().map(Finding::joint)
            ),
            (Some(SupervisorCheck::SequenceGap), Some(u8::MAX))
        );
        // The next one is contiguous with 14 again.
        assert_eq!(checker.check(&healthy(15), 3 * MS).first(), None);
        // A repeated or backwards sequence is a gap too.
        assert!(checker.check(&healthy(15), 4 * MS).sequence.is_some());
    }

    #[test]
    fn the_sample_problem_comes_before_the_gap() {
        let mut checker = checker();
        checker.check(&healthy(0), 0);
        let mut sample = healthy(5);
        sample.joints[0].q_rad = 2.0;
        let verdict = checker.check(&sample, MS);
        assert!(verdict.sequence.is_some());
        assert_eq!(
            verdict.first().map(Finding::check),
            Some(SupervisorCheck::JointLimit)
        );
    }

    #[test]
    fn restart_from_rest_is_a_new_session_but_not_from_enabled() {
        let mut checker = checker();
        let mut resting = healthy(500);
        resting.stop_state = StopState::Stopped;
        checker.check(&resting, 0);
        let mut again = healthy(0);
        again.stop_state = StopState::Disabled;
        assert_eq!(checker.check(&again, MS).first(), None, "clean restart");
        // From Enabled, back to 0 is lost samples (or a crashed daemon): a gap.
        let mut checker = self::checker();
        checker.check(&healthy(500), 0);
        assert!(checker.check(&healthy(0), MS).sequence.is_some());
        // An explicit new session (after a reconnect) accepts any sequence.
        checker.new_session();
        assert_eq!(checker.check(&healthy(7), 2 * MS).first(), None);
    }

    #[test]
    fn silence_while_enabled_or_stopping_is_stale() {
        for state in [StopState::Enabled, StopState::Stopping] {
            let mut checker = checker();
            let mut sample = healthy(0);
            sample.stop_state = state;
            checker.check(&sample, 1000 * MS);
            assert_eq!(checker.staleness(1049 * MS), Staleness::Fresh);
            let Staleness::Stale(finding) = checker.staleness(1050 * MS) else {
                panic!("50 ms of silence while {state:?} is stale")
            };
            assert_eq!(finding, Finding::Stale { age_ns: 50 * MS });
            assert_eq!(
                (finding.check(), finding.joint()),
                (SupervisorCheck::Stale, u8::MAX)
            );
        }
    }

    #[test]
    fn a_pause_of_the_supervisor_itself_restarts_the_silence_clock() {
        let mut checker = checker();
        checker.check(&healthy(0), 1000 * MS);
        for ms in 1001..=1030 {
            assert_eq!(checker.staleness(ms * MS), Staleness::Fresh);
        }
        // The supervisor did not run for 70 ms (more than half the 50 ms limit): it could not
        // have received samples either, so this is not exod's silence.
        assert_eq!(checker.staleness(1100 * MS), Staleness::Fresh);
        for ms in 1101..1150 {
            assert_eq!(checker.staleness(ms * MS), Staleness::Fresh);
        }
        // 50 ms of silence while the supervisor was running is a fault again.
        assert_eq!(
            checker.staleness(1150 * MS),
            Staleness::Stale(Finding::Stale { age_ns: 50 * MS })
        );
    }

    #[test]
    fn silence_at_rest_is_quiet_and_no_stream_is_fresh() {
        let mut checker = checker();
        assert_eq!(checker.staleness(u64::MAX), Staleness::Fresh);
        for state in [StopState::Disabled, StopState::Stopped] {
            let mut sample = healthy(0);
            sample.stop_state = state;
            checker.new_session();
            checker.check(&sample, 0);
            assert_eq!(checker.staleness(60 * MS), Staleness::Quiet, "{state:?}");
        }
        checker.new_session();
        assert_eq!(checker.staleness(u64::MAX), Staleness::Fresh);
    }
}

//! The supervisor's own following check, on the published samples: while exod is enabled
//! under a law that tracks references, each joint must follow the reference in force.
//!
//! The same two signs as exod's in-loop check (`exo_daemon`'s `following.rs`), computed
//! here from the state stream alone, against the supervisor's own limits: the reference
//! further from the angle than `max_following_error_deg`, or the reference travelling a
//! third of it while the angle reading does not change (a frozen encoder). A check in a
//! second process still stops the rig when exod's own check, or the loop that runs it, does
//! not. Its few lines of bookkeeping are written apart from exod's on purpose: only the
//! rule's constant ([`FROZEN_TRAVEL_SHARE`]) is shared, so that a fault in one
//! implementation does not blind both.

use exo_ipc::{MAX_JOINTS, StateSample, StopState};
use exo_rig::{FROZEN_TRAVEL_SHARE, LawKind};

/// How a joint failed to follow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NotFollowing {
    /// The reference is `error_rad` (reference minus angle) from the angle.
    Behind {
        /// Joint index.
        joint: u8,
        /// Reference minus measured angle, rad.
        error_rad: f64,
    },
    /// The reference travelled `travel_rad` while the angle reading stood still.
    Frozen {
        /// Joint index.
        joint: u8,
        /// Path of the reference since the reading last changed, rad.
        travel_rad: f64,
    },
}

impl NotFollowing {
    /// The joint index.
    pub fn joint(self) -> u8 {
        match self {
            NotFollowing::Behind { joint, .. } | NotFollowing::Frozen { joint, .. } => joint,
        }
    }
}

/// Per-joint state of the check between samples.
#[derive(Debug, Clone)]
pub struct FollowingWatch {
    /// Each joint's limit, rad.
    limit_rad: Vec<f64>,
    /// The previous checked sample's angles and references, rad; `None` when the previous
    /// sample was not checked (or did not come).
    previous: Option<([f64; MAX_JOINTS], [f64; MAX_JOINTS])>,
    /// Path of each joint's reference since its angle reading last changed, rad.
    travel_rad: [f64; MAX_JOINTS],
}

impl FollowingWatch {
    /// The check with one limit per joint, in joint order (at most [`MAX_JOINTS`]), rad.
    pub fn new(limit_rad: &[f64]) -> FollowingWatch {
        FollowingWatch {
            limit_rad: limit_rad[..limit_rad.len().min(MAX_JOINTS)].to_vec(),
            previous: None,
            travel_rad: [0.0; MAX_JOINTS],
        }
    }

    /// Forgets the previous sample: the next one starts the travel afresh (a gap in the
    /// stream, a new session).
    pub fn forget(&mut self) {
        self.previous = None;
        self.travel_rad = [0.0; MAX_JOINTS];
    }

    /// The first joint of `sample` that does not follow its reference, if the sample is
    /// enabled under a law that tracks references. `contiguous`: the sample follows the
    /// previous one without a gap (otherwise the travel starts afresh). The caller has
    /// checked the layout, the joint count and that every value is finite.
    pub fn check(&mut self, sample: &StateSample, contiguous: bool) -> Option<NotFollowing> {
        let tracking = LawKind::ALL
            .get(usize::from(sample.mode))
            .is_some_and(|law| law.tracks_reference());
        if sample.stop_state != StopState::Enabled || !tracking {
            self.forget();
            return None;
        }
        if !contiguous {
            self.forget();
        }
        let joints = sample.joints();
        let n = joints.len().min(self.limit_rad.len());
        let (mut q_now, mut reference_now) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let mut found = None;
        for (j, joint) in joints[..n].iter().enumerate() {
            let (q, reference, limit) = (joint.q_rad, joint.reference_rad, self.limit_rad[j]);
            (q_now[j], reference_now[j]) = (q, reference);
            if let Some((q_before, reference_before)) = &self.previous {
                self.travel_rad[j] = if q == q_before[j] {
                    self.travel_rad[j] + (reference - reference_before[j]).abs()
                } else {
                    0.0
                };
            }
            let joint = j as u8;
            let error_rad = reference - q;
            let finding = if error_rad.abs() > limit {
                Some(NotFollowing::Behind { joint, error_rad })
            } else if self.travel_rad[j] > FROZEN_TRAVEL_SHARE * limit {
                Some(NotFollowing::Frozen {
                    joint,
                    travel_rad: self.travel_rad[j],
                })
            } else {
                None
            };
            found = found.or(finding);
        }
        self.previous = Some((q_now, reference_now));
        found
    }
}

#[cfg(test)]
mod tests {
    use exo_ipc::JointSample;

    use super::*;

    fn law_index(law: LawKind) -> u8 {
        LawKind::ALL.iter().position(|&l| l == law).unwrap() as u8
    }

    /// An enabled pid sample of two joints at `q_deg` with references `reference_deg`.
    fn sample(q_deg: [f64; 2], reference_deg: [f64; 2]) -> StateSample {
        let mut sample = StateSample {
            joint_count: 2,
            mode: law_index(LawKind::Pid),
            stop_state: StopState::Enabled,
            ..StateSample::default()
        };
        for (j, joint) in sample.joints[..2].iter_mut().enumerate() {
            *joint = JointSample {
                q_rad: q_deg[j].to_radians(),
                reference_rad: reference_deg[j].to_radians(),
                ..JointSample::default()
            };
        }
        sample
    }

    fn watch() -> FollowingWatch {
        FollowingWatch::new(&[30.0f64.to_radians(), 10.0f64.to_radians()])
    }

    #[test]
    fn a_joint_further_than_its_limit_from_the_reference_is_behind() {
        let mut watch = watch();
        assert_eq!(watch.check(&sample([0.0, 0.0], [29.9, 9.9]), true), None);
        let Some(NotFollowing::Behind { joint, error_rad }) =
            watch.check(&sample([0.0, 0.0], [29.9, -10.1]), true)
        else {
            panic!("joint 1 is 10.1 deg from its reference, over its 10 deg")
        };
        assert_eq!(joint, 1);
        assert!((error_rad.to_degrees() + 10.1).abs() < 1e-9);
    }

    #[test]
    fn a_reading_that_stands_still_while_the_reference_travels_is_frozen() {
        // Joint 1 (10 deg limit): a 2 deg sine about a frozen reading never comes 10 deg
        // from it, but its path passes a third of the limit in under a period.
        let mut watch = watch();
        let mut tripped = None;
        for k in 0..100 {
            let reference = 2.0 * (k as f64 * std::f64::consts::TAU / 16.0).sin();
            if let Some(finding) = watch.check(&sample([5.0, 0.0], [5.0, reference]), true) {
                tripped = Some((k, finding));
                break;
            }
        }
        let (k, finding) = tripped.expect("the frozen reading trips");
        assert!((6..=9).contains(&k), "after {k} samples");
        let NotFollowing::Frozen { joint, travel_rad } = finding else {
            panic!("{finding:?}")
        };
        assert_eq!(joint, 1);
        assert!(travel_rad.to_degrees() > 10.0 / 3.0);
        // A reading that moves with its reference never trips.
        let mut watch = self::watch();
        for k in 0..1000 {
            let q = 0.01 * k as f64;
            assert_eq!(watch.check(&sample([q, q], [q + 1.0, q + 1.0]), true), None);
        }
    }

    #[test]
    fn a_gap_or_a_sample_not_under_a_tracking_law_starts_the_travel_afresh() {
        let step = |watch: &mut FollowingWatch, reference: f64, contiguous: bool| {
            watch.check(&sample([0.0, 0.0], [0.0, reference]), contiguous)
        };
        // 3 deg of travel, then a gap: the next 3 deg do not add to it.
        let mut watch = watch();
        step(&mut watch, 0.0, true);
        step(&mut watch, 3.0, true);
        assert_eq!(step(&mut watch, 0.0, false), None);
        assert_eq!(step(&mut watch, 3.0, true), None);
        assert!(step(&mut watch, 0.0, true).is_some(), "6 deg since the gap");
        // Under a law that follows the person, or disabled, nothing is checked.
        let mut watch = self::watch();
        for (law, state) in [
            (LawKind::FuzzyZeroForce, StopState::Enabled),
            (LawKind::Pid, StopState::Disabled),
            (LawKind::Pid, StopState::Stopping),
        ] {
            let mut far = sample([0.0, 0.0], [0.0, 45.0]);
            far.mode = law_index(law);
            far.stop_state = state;
            assert_eq!(watch.check(&far, true), None, "{law:?} {state:?}");
        }
        let mut unknown = sample([0.0, 0.0], [0.0, 45.0]);
        unknown.mode = u8::MAX;
        assert_eq!(watch.check(&unknown, true), None, "a mode index no law has");
    }
}

//! The following check: while a law that tracks references drives, each joint must follow
//! its reference.
//!
//! A lead-in (`exo_control::LeadIn`) keeps a new reference from starting away from the
//! joint, so a joint that falls far behind is one whose angle sensor or drive does not do
//! what the law thinks. Two signs of it, both against the joint's
//! `max_following_error_deg`:
//! - the reference is further from the joint's angle than the limit (a drive that lost
//!   power, an arm held back);
//! - the reference has travelled a third of the limit while the angle reading did not
//!   change by a single count (a frozen encoder: its angle may stay close to a small
//!   motion's reference while the law winds up and drives the real arm away). A joint
//!   that sticks at a reversal (a muscle's braid) moves a count again well within that:
//!   no shipped rig's 10 s run under pid stops (ctl/tests/every_rig_runs.rs).

use exo_control::{JointReference, JointState};
use exo_ipc::StopCause;
use exo_rig::{FROZEN_TRAVEL_SHARE, MAX_JOINTS, Rig};

/// Per-joint state of the following check.
#[derive(Debug, Clone)]
pub struct FollowingCheck {
    /// Each joint's `max_following_error_deg`, rad.
    limit_rad: [f64; MAX_JOINTS],
    /// The previous checked cycle's angle reading and reference, rad; `None` when the
    /// previous cycle was not checked.
    previous: Option<([f64; MAX_JOINTS], [f64; MAX_JOINTS])>,
    /// Path the reference travelled since the angle reading last changed, rad.
    travel_rad: [f64; MAX_JOINTS],
}

impl FollowingCheck {
    /// The check of `rig`'s joints.
    pub fn new(rig: &Rig) -> FollowingCheck {
        let mut limit_rad = [f64::INFINITY; MAX_JOINTS];
        for (limit, joint) in limit_rad.iter_mut().zip(&rig.joints) {
            *limit = joint.max_following_error_rad;
        }
        FollowingCheck {
            limit_rad,
            previous: None,
            travel_rad: [0.0; MAX_JOINTS],
        }
    }

    /// This cycle is not checked (no law that tracks references drives): the next checked
    /// cycle starts afresh.
    pub fn pause(&mut self) {
        self.previous = None;
        self.travel_rad = [0.0; MAX_JOINTS];
    }

    /// The first joint that does not follow its reference this cycle, as a stop cause.
    pub fn check(
        &mut self,
        references: &[JointReference],
        joints: &[JointState],
    ) -> Option<StopCause> {
        let n = references.len().min(joints.len()).min(MAX_JOINTS);
        let mut found = None;
        let mut q_now = [0.0; MAX_JOINTS];
        let mut reference_now = [0.0; MAX_JOINTS];
        for j in 0..n {
            let (q, reference) = (joints[j].q_rad, references[j].q_rad);
            (q_now[j], reference_now[j]) = (q, reference);
            if let Some((q_before, reference_before)) = &self.previous {
                self.travel_rad[j] = if q == q_before[j] {
                    self.travel_rad[j] + (reference - reference_before[j]).abs()
                } else {
                    0.0
                };
            }
            let behind = (reference - q).abs() > self.limit_rad[j];
            let still = self.travel_rad[j] > FROZEN_TRAVEL_SHARE * self.limit_rad[j];
            if found.is_none() && (behind || still) {
                found = Some(StopCause::FollowingError { joint: j as u8 });
            }
        }
        self.previous = Some((q_now, reference_now));
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_of(limit_deg: f64) -> FollowingCheck {
        let mut limit_rad = [f64::INFINITY; MAX_JOINTS];
        limit_rad[0] = limit_deg.to_radians();
        FollowingCheck {
            limit_rad,
            previous: None,
            travel_rad: [0.0; MAX_JOINTS],
        }
    }

    fn at(q_deg: f64, reference_deg: f64) -> (JointReference, JointState) {
        (
            JointReference {
                q_rad: reference_deg.to_radians(),
                dq_rad_s: 0.0,
                repetition: None,
            },
            JointState {
                q_rad: q_deg.to_radians(),
                ..JointState::default()
            },
        )
    }

    fn step(check: &mut FollowingCheck, q_deg: f64, reference_deg: f64) -> Option<StopCause> {
        let (reference, state) = at(q_deg, reference_deg);
        check.check(&[reference], &[state])
    }

    #[test]
    fn a_joint_further_than_the_limit_from_its_reference_does_not_follow() {
        let mut check = check_of(10.0);
        assert_eq!(step(&mut check, 0.0, 9.9), None);
        assert_eq!(
            step(&mut check, 0.0, 10.1),
            Some(StopCause::FollowingError { joint: 0 })
        );
    }

    #[test]
    fn a_reading_that_stands_still_while_the_reference_travels_the_limit_is_frozen() {
        // A 4 deg sine about the frozen reading: the distance alone would never trip. Its
        // path does, once it exceeds a third of 30 deg (16 deg a period, about ten steps).
        let mut check = check_of(30.0);
        let mut tripped_at = None;
        for k in 0..100 {
            let reference = 4.0 * (k as f64 * std::f64::consts::TAU / 16.0).sin();
            if step(&mut check, 0.0, reference).is_some() {
                tripped_at = Some(k);
                break;
            }
        }
        let k = tripped_at.expect("the frozen reading trips");
        assert!((9..=12).contains(&k), "after {k} steps");
        // A reading that moves resets the path; a pause forgets it.
        let mut check = check_of(30.0);
        for k in 0..100 {
            let q = k as f64 * 0.5;
            assert_eq!(step(&mut check, q, q + 1.0), None);
        }
        step(&mut check, 0.0, 0.0);
        step(&mut check, 0.0, 9.0);
        check.pause();
        assert_eq!(step(&mut check, 0.0, 9.5), None);
        assert_eq!(step(&mut check, 0.0, 9.5), None);
        assert_eq!(
            step(&mut check, 0.0, 20.0),
            Some(StopCause::FollowingError { joint: 0 })
        );
    }
}

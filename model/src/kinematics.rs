//! Position kinematics of a rig's MDH chain, for trajectories given in the task space.
//!
//! `000_e3691d2c67c97e6f.txt` sec. IV-D tracks "a spatial circular trajectory ... with the help
//! of the kinematics of the robot" and scores it with eq. (11),
//! `Error = sqrt((x - x_d)^2 + (y - y_d)^2 + (z - z_d)^2)`. This module gives what that needs:
//!
//! - [`ArmKinematics::position_m`]: where a tool point fixed in the last link (the hand) is,
//!   in the rig's base frame, from the joint angles (the chain of [`crate::mdh`] on the base
//!   rotation of `[sim.chain]`, built exactly as the simulator builds it);
//! - [`ArmKinematics::jacobian`]: its `3 x n` position Jacobian, column `i = z_i x (p - o_i)`;
//! - [`ArmKinematics::inverse`]: damped least squares inverse position kinematics inside the
//!   joint limits, warm-started from a seed, which either reaches the target within a stated
//!   tolerance or returns [`IkError::Unreached`] — never a silently wrong answer;
//! - [`task_error_m`]: eq. (11).
//!
//! SI inside: angles in rad, lengths in m, positions in the base frame. Nothing allocates.

use core::fmt;

use exo_rig::{MAX_JOINTS, Rig, SimLink};
use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::any_chain::{AnyChain, link_of};
use crate::chain::Link;
use crate::mdh::{MdhJoint, end_pose, forward_kinematics};
use crate::with_chain;

/// A `3 x MAX_JOINTS` position Jacobian, m/rad; the columns past the chain's length are zero.
pub type PositionJacobian = SMatrix<f64, 3, MAX_JOINTS>;

/// The tracking error of `000_e3691d2c67c97e6f.txt` eq. (11) (sec. IV-D): the distance
/// between the actual position `p_m` and the desired one `p_d_m`, m.
pub fn task_error_m(p_m: &Vector3<f64>, p_d_m: &Vector3<f64>) -> f64 {
    (p_m - p_d_m).norm()
}

/// A serial chain of 1 to [`MAX_JOINTS`] joints on a fixed base rotation, with the joint
/// limits and a tool point in the last link's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmKinematics {
    base_rotation: Matrix3<f64>,
    joints: [MdhJoint; MAX_JOINTS],
    len: usize,
    min_rad: [f64; MAX_JOINTS],
    max_rad: [f64; MAX_JOINTS],
    tool_m: Vector3<f64>,
}

/// Why a chain could not be built.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The rig has no `[sim.chain]` of MDH links (independent pendulums have no common
    /// task space).
    NoChain {
        /// The rig's name.
        rig: String,
    },
    /// The joints, limits or tool point are not usable.
    BadChain {
        /// What is wrong.
        reason: &'static str,
    },
}

impl fmt::Display for KinematicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KinematicsError::NoChain { rig } => write!(
                f,
                "rig '{rig}' has no [sim.chain] of MDH links, so no task space to plan in"
            ),
            KinematicsError::BadChain { reason } => write!(f, "kinematic chain: {reason}"),
        }
    }
}

impl std::error::Error for KinematicsError {}

/// Settings of [`ArmKinematics::inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Largest accepted distance between the reached and the target position, m.
    pub tolerance_m: f64,
    /// Damping `lambda` of the least-squares step `J^T (J J^T + lambda^2 I)^-1 e`, m: keeps
    /// the step bounded near a singular pose (the elbow straight).
    pub damping_m: f64,
    /// Largest change of any joint in one iteration, rad.
    pub max_step_rad: f64,
    /// Iterations before giving up.
    pub max_iterations: usize,
}

impl Default for IkOptions {
    /// 1 um tolerance: 400 times finer than one count of a 2500 P/R encoder seen at the hand
    /// of a 0.6 m arm (2 pi / 10000 x 0.6 m = 0.38 mm), so the IK adds nothing measurable.
    fn default() -> Self {
        IkOptions {
            tolerance_m: 1e-6,
            damping_m: 5e-3,
            max_step_rad: 0.2,
            max_iterations: 200,
        }
    }
}

/// Why [`ArmKinematics::inverse`] returned no solution.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum IkError {
    /// The target or the seed is not finite.
    NotFinite,
    /// The closest pose found inside the joint limits misses the target by more than the
    /// tolerance: out of reach, or only reachable outside the limits.
    Unreached {
        /// The target, m.
        target_m: [f64; 3],
        /// The closest position found, m.
        reached_m: [f64; 3],
        /// Its distance from the target (eq. (11)), m.
        error_m: f64,
        /// The tolerance, m.
        tolerance_m: f64,
        /// Which joints ended at a limit.
        at_limit: [bool; MAX_JOINTS],
    },
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::NotFinite => write!(f, "target or seed is not finite"),
            IkError::Unreached {
                reached_m,
                error_m,
                tolerance_m,
                at_limit,
                ..
            } => {
                let [x, y, z] = reached_m.map(|v| v * 1e3);
                write!(
                    f,
                    "the closest point inside the joint limits, ({x:.1}, {y:.1}, {z:.1}) mm, is \
                     {:.3} mm away (tolerance {:.4} mm)",
                    error_m * 1e3,
                    tolerance_m * 1e3
                )?;
                let limited: Vec<String> = (0..MAX_JOINTS)
                    .filter(|&j| at_limit[j])
                    .map(|j| j.to_string())
                    .collect();
                if !limited.is_empty() {
                    write!(f, "; joints at a limit (0-based): {}", limited.join(", "))?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for IkError {}

impl ArmKinematics {
    /// A chain of `joints` (base outwards) with frame 0 at `base_rotation` in the base frame,
    /// joint limits `limits_rad` (`(min, max)` per joint) and the tool point `tool_m` in the
    /// last joint's frame.
    ///
    /// # Errors
    /// [`KinematicsError::BadChain`] for no or too many joints, a limit per joint missing,
    /// `min >= max`, or non-finite values.
    pub fn new(
        base_rotation: &Matrix3<f64>,
        joints: &[MdhJoint],
        limits_rad: &[(f64, f64)],
        tool_m: [f64; 3],
    ) -> Result<ArmKinematics, KinematicsError> {
        let bad = |reason| Err(KinematicsError::BadChain { reason });
        if joints.is_empty() || joints.len() > MAX_JOINTS {
            return bad("needs 1 to 8 joints");
        }
        if limits_rad.len() != joints.len() {
            return bad("needs one (min, max) limit per joint");
        }
        if limits_rad
            .iter()
            .any(|(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo < hi))
        {
            return bad("every limit needs finite min < max");
        }
        if !tool_m.iter().all(|v| v.is_finite()) || !base_rotation.iter().all(|v| v.is_finite()) {
            return bad("tool point and base rotation must be finite");
        }
        let mut arm = ArmKinematics {
            base_rotation: *base_rotation,
            joints: [joints[0]; MAX_JOINTS],
            len: joints.len(),
            min_rad: [0.0; MAX_JOINTS],
            max_rad: [0.0; MAX_JOINTS],
            tool_m: Vector3::from(tool_m),
        };
        arm.joints[..joints.len()].copy_from_slice(joints);
        for (j, &(lo, hi)) in limits_rad.iter().enumerate() {
            arm.min_rad[j] = lo;
            arm.max_rad[j] = hi;
        }
        Ok(arm)
    }

    /// The chain of a rig's `[sim.chain]` and `[[sim.joints]]` links, its joint limits, and
    /// the tool point `tool_m` in the last link's frame (e.g. the hand).
    ///
    /// # Errors
    /// [`KinematicsError::NoChain`] for a rig without a chain of MDH links.
    pub fn from_rig(rig: &Rig, tool_m: [f64; 3]) -> Result<ArmKinematics, KinematicsError> {
        let no_chain = || KinematicsError::NoChain {
            rig: rig.name.clone(),
        };
        let sim = rig.sim.as_ref().ok_or_else(no_chain)?;
        let base = sim.chain.as_ref().ok_or_else(no_chain)?;
        let links: Vec<Link> = sim
            .joints
            .iter()
            .map(|joint| match &joint.link {
                SimLink::Mdh(link) => Some(link_of(link)),
                SimLink::Pendulum(_) => None,
            })
            .collect::<Option<_>>()
            .ok_or_else(no_chain)?;
        // The base rotation exactly as the simulator's chain has it.
        let chain = AnyChain::on_base(&links, base, sim.gravity_m_s2).ok_or_else(no_chain)?;
        let base_rotation = with_chain!(&chain, c => c.base_rotation);
        let joints: Vec<MdhJoint> = links.iter().map(|l| l.joint).collect();
        let limits: Vec<(f64, f64)> = rig
            .joints
            .iter()
            .map(|j| (j.limits.min_rad, j.limits.max_rad))
            .collect();
        ArmKinematics::new(&base_rotation, &joints, &limits, tool_m)
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Never empty: a chain has at least one joint.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// `(min, max)` limit of joint `j`, rad.
    pub fn limits_rad(&self, j: usize) -> (f64, f64) {
        (self.min_rad[j], self.max_rad[j])
    }

    /// Whether the first [`len`](Self::len) entries of `q_rad` are within the limits.
    pub fn within_limits(&self, q_rad: &[f64]) -> bool {
        (0..self.len).all(|j| (self.min_rad[j]..=self.max_rad[j]).contains(&q_rad[j]))
    }

    /// Position of the tool point in the base frame at joint angles `q_rad` (at least
    /// [`len`](Self::len) entries), m.
    pub fn position_m(&self, q_rad: &[f64]) -> Vector3<f64> {
        let (r, p) = end_pose(
            &self.base_rotation,
            &self.joints[..self.len],
            &q_rad[..self.len],
        );
        p + r * self.tool_m
    }

    /// The position Jacobian `d position_m / d q` at `q_rad`, m/rad (m/m for a prismatic
    /// joint): for a revolute joint `i` the column is `z_i x (p - o_i)`, the velocity of the
    /// tool point for a unit rate about the joint's axis `z_i` through its frame origin `o_i`.
    pub fn jacobian(&self, q_rad: &[f64]) -> PositionJacobian {
        let mut frames = [(Matrix3::zeros(), Vector3::zeros()); MAX_JOINTS];
        let n = self.len;
        forward_kinematics(
            &self.base_rotation,
            &self.joints[..n],
            &q_rad[..n],
            &mut frames[..n],
        );
        let (r_n, o_n) = frames[n - 1];
        let tool = o_n + r_n * self.tool_m;
        let mut jacobian = PositionJacobian::zeros();
        for (i, (r_i, o_i)) in frames[..n].iter().enumerate() {
            let axis = r_i.column(2).into_owned();
            let column = if self.joints[i].revolute {
                axis.cross(&(tool - o_i))
            } else {
                axis
            };
            jacobian.set_column(i, &column);
        }
        jacobian
    }

    /// Joint angles (rad; entries past [`len`](Self::len) are 0) that put the tool point at
    /// `target_m`, found by damped least squares from `seed_rad` (clamped into the limits)
    /// and kept inside the joint limits: a joint at a limit that the step would push further
    /// out is frozen for that step, and every step is clamped into the limits.
    ///
    /// # Errors
    /// [`IkError::Unreached`] when the closest pose found is further than
    /// `options.tolerance_m` from the target; [`IkError::NotFinite`] for a non-finite target
    /// or seed.
    pub fn inverse(
        &self,
        target_m: &Vector3<f64>,
        seed_rad: &[f64],
        options: &IkOptions,
    ) -> Result<[f64; MAX_JOINTS], IkError> {
        let n = self.len;
        if !target_m.iter().all(|v| v.is_finite()) || !seed_rad[..n].iter().all(|v| v.is_finite()) {
            return Err(IkError::NotFinite);
        }
        let mut q = [0.0; MAX_JOINTS];
        for j in 0..n {
            q[j] = seed_rad[j].clamp(self.min_rad[j], self.max_rad[j]);
        }
        let damping = Matrix3::identity() * options.damping_m.powi(2);
        let mut error = target_m - self.position_m(&q);
        for _ in 0..options.max_iterations {
            if error.norm() <= options.tolerance_m {
                return Ok(q);
            }
            let mut jacobian = self.jacobian(&q);
            // Descent direction per joint; a joint at a limit it would pass stays put.
            let descent = jacobian.transpose() * error;
            for j in 0..n {
                let at_min = q[j] <= self.min_rad[j] && descent[j] < 0.0;
                let at_max = q[j] >= self.max_rad[j] && descent[j] > 0.0;
                if at_min || at_max {
                    jacobian.column_mut(j).fill(0.0);
                }
            }
            let Some(inverse) = (jacobian * jacobian.transpose() + damping).try_inverse() else {
                break;
            };
            let mut step = jacobian.transpose() * (inverse * error);
            let largest = step.amax();
            if largest > options.max_step_rad {
                step *= options.max_step_rad / largest;
            }
            for j in 0..n {
                q[j] = (q[j] + step[j]).clamp(self.min_rad[j], self.max_rad[j]);
            }
            error = target_m - self.position_m(&q);
        }
        if error.norm() <= options.tolerance_m {
            return Ok(q);
        }
        let reached = self.position_m(&q);
        let mut at_limit = [false; MAX_JOINTS];
        for j in 0..n {
            at_limit[j] = q[j] <= self.min_rad[j] || q[j] >= self.max_rad[j];
        }
        Err(IkError::Unreached {
            target_m: (*target_m).into(),
            reached_m: reached.into(),
            error_m: error.norm(),
            tolerance_m: options.tolerance_m,
            at_limit,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// The arm of config/rigs/upper-limb-pam-3dof.toml with the hand at the forearm's end
    /// (300 mm, twice its centre of mass).
    fn arm() -> ArmKinematics {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
        let rig = Rig::load(&path, &[]).expect("rig file");
        ArmKinematics::from_rig(&rig, [0.3, 0.0, 0.0]).expect("a chain")
    }

    fn deg(q: [f64; 3]) -> [f64; 3] {
        q.map(f64::to_radians)
    }

    /// xorshift64*: reproducible without a dependency.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let unit =
                (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * unit
        }
    }

    #[test]
    fn the_hand_where_the_rig_files_frames_put_it() {
        // Base x forward, y left, z up; upper arm 300 mm, forearm 300 mm; q = 0 hangs.
        let arm = arm();
        let at = |q: [f64; 3]| arm.position_m(&deg(q));
        let close = |a: Vector3<f64>, b: [f64; 3]| (a - Vector3::from(b)).norm() < 1e-12;
        assert!(close(at([0.0, 0.0, 0.0]), [0.0, 0.0, -0.6]));
        assert!(
            close(at([0.0, 90.0, 0.0]), [0.6, 0.0, 0.0]),
            "flexion: forward"
        );
        assert!(
            close(at([90.0, 0.0, 0.0]), [0.0, 0.6, 0.0]),
            "abduction: sideways"
        );
        assert!(
            close(at([0.0, 0.0, 90.0]), [0.3, 0.0, -0.3]),
            "elbow: forearm forward"
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = arm();
        let mut rng = Rng(7);
        for _ in 0..50 {
            let q: [f64; 3] = core::array::from_fn(|_| rng.uniform(-0.1, 1.5));
            let jacobian = arm.jacobian(&q);
            let h = 1e-6;
            for j in 0..3 {
                let (mut plus, mut minus) = (q, q);
                plus[j] += h;
                minus[j] -= h;
                let numeric = (arm.position_m(&plus) - arm.position_m(&minus)) / (2.0 * h);
                let analytic = jacobian.column(j);
                assert!(
                    (numeric - analytic).norm() < 1e-8,
                    "q {q:?}, column {j}: {numeric} vs {analytic}"
                );
            }
            assert_eq!(jacobian.columns(3, MAX_JOINTS - 3).amax(), 0.0);
        }
    }

    #[test]
    fn inverse_round_trips_random_reachable_points() {
        let arm = arm();
        let options = IkOptions::default();
        let mut rng = Rng(42);
        let mid = deg([40.0, 40.0, 40.0]);
        let mut iterations_ok = 0;
        for _ in 0..500 {
            // Elbow bent by at least 5 deg: away from the straight-arm singularity.
            let q = [
                rng.uniform(-5.0, 85.0),
                rng.uniform(-5.0, 85.0),
                rng.uniform(5.0, 85.0),
            ];
            let p = arm.position_m(&deg(q));
            // From the middle of the range, and warm from a pose a few degrees away.
            let near = deg(q.map(|v| v + rng.uniform(-3.0, 3.0)));
            for seed in [mid, near] {
                let solution = arm.inverse(&p, &seed, &options).unwrap_or_else(|e| {
                    panic!("q {q:?} deg, seed {seed:?}: {e}");
                });
                assert!(arm.within_limits(&solution), "{solution:?}");
                let miss = task_error_m(&arm.position_m(&solution), &p);
                assert!(miss <= 1e-6, "q {q:?} deg: missed by {miss} m");
                iterations_ok += 1;
            }
        }
        assert_eq!(iterations_ok, 1000);
    }

    #[test]
    fn inverse_refuses_what_it_cannot_reach() {
        let arm = arm();
        let seed = deg([40.0, 40.0, 40.0]);
        let options = IkOptions::default();
        // Beyond the 0.6 m reach, in a direction the straight arm can point: the closest
        // point is the arm's full reach along it.
        let far = arm.position_m(&deg([20.0, 40.0, 0.0])) * (0.8 / 0.6);
        match arm.inverse(&far, &seed, &options) {
            Err(IkError::Unreached { error_m, .. }) => {
                assert!((error_m - 0.2).abs() < 1e-3, "{error_m}");
            }
            other => panic!("{other:?}"),
        }
        // Within reach of a free arm, but straight up: flexion stops at 85 deg.
        let up = Vector3::new(0.0, 0.0, 0.5);
        assert!(matches!(
            arm.inverse(&up, &seed, &options),
            Err(IkError::Unreached { error_m, .. }) if error_m > 0.1
        ));
        // Within the arm's length but behind the body: needs shoulder extension past -5 deg.
        let behind = Vector3::new(-0.3, 0.0, -0.4);
        let err = arm.inverse(&behind, &seed, &options).unwrap_err();
        let IkError::Unreached {
            error_m, at_limit, ..
        } = err
        else {
            panic!("{err:?}")
        };
        assert!(error_m > 0.05, "{error_m}");
        assert!(at_limit[1], "shoulder flexion at its limit: {at_limit:?}");
        assert!(err.to_string().contains("mm away"), "{err}");
        assert_eq!(
            arm.inverse(&Vector3::new(f64::NAN, 0.0, 0.0), &seed, &options),
            Err(IkError::NotFinite)
        );
    }

    #[test]
    fn task_error_is_the_euclidean_distance_of_eq_11() {
        let e = task_error_m(&Vector3::new(0.1, 0.2, 0.3), &Vector3::new(0.1, 0.23, 0.26));
        assert!((e - 0.05).abs() < 1e-15, "{e}");
    }

    #[test]
    fn a_rig_without_a_chain_has_no_task_space() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
        let rig = Rig::load(&path, &[]).expect("rig file");
        assert_eq!(
            ArmKinematics::from_rig(&rig, [0.3, 0.0, 0.0]),
            Err(KinematicsError::NoChain {
                rig: "virtual-elbow".into()
            })
        );
    }
}

//! Trajectories of the hand in the task space, turned into joint reference tables through
//! the inverse kinematics: the spatial circle of `000_e3691d2c67c97e6f.txt` sec. IV-D
//! (Fig. 14), scored there with eq. (11) ([`task_error_m`]).
//!
//! A [`Circle`] is sampled at the rig's period. Each point is solved by
//! [`ArmKinematics::inverse`] warm-started from the previous one, so the joint path is
//! continuous. Before the circle, a half-cosine ramp in joint space takes the arm from its
//! present pose to the circle's first point, so the table starts where the arm is. A circle
//! any point of which cannot be reached inside the joint limits (or only faster than the
//! joints' speed limits) is refused with the point's time and position: a table is either
//! the circle or nothing.
//!
//! This is planning, done once before a run: it allocates, unlike the laws.

use core::f64::consts::{PI, TAU};

use exo_rig::{MAX_JOINTS, Rig};

pub use exo_model::kinematics::{
    ArmKinematics, IkError, IkOptions, KinematicsError, PositionJacobian, task_error_m,
};
/// The position type of this module's API (crates without nalgebra of their own use it).
pub use nalgebra::Vector3;

use crate::table::{ReferenceTable, TableError};

/// A circle of the tool point: centre, radius, plane and timing.
///
/// The point at time `tau` after the circle's start is
/// `centre + radius (cos(phi) u + sin(phi) v)`, `phi = phase + 2 pi tau / period`, where
/// `u` is the base axis least aligned with the normal (x before y before z on a tie),
/// projected into the plane and normalised, and `v = n x u`: seen from the normal's tip the
/// hand turns counterclockwise, starting (phase 0) at `centre + radius u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre in the base frame, m.
    pub centre_m: [f64; 3],
    /// Radius, m (> 0).
    pub radius_m: f64,
    /// Normal of the circle's plane (any non-zero length; normalised here).
    pub normal: [f64; 3],
    /// Time for one turn, s (> 0).
    pub period_s: f64,
    /// Number of turns (> 0; need not be whole).
    pub periods: f64,
    /// Angle of the first point along the circle, rad.
    pub phase_rad: f64,
}

/// How a task is sampled, and where the arm starts.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSampling {
    /// Time between rows: the rig's control period, s.
    pub dt_s: f64,
    /// Length of the joint-space ramp from `start_rad` to the task's first point, s (> 0).
    pub ramp_s: f64,
    /// The arm's pose when the table starts, rad (first [`ArmKinematics::len`] entries).
    pub start_rad: [f64; MAX_JOINTS],
    /// Speed limit of each joint, rad/s.
    pub max_velocity_rad_s: [f64; MAX_JOINTS],
    /// Joint names, for messages.
    pub joint_names: Vec<String>,
    /// Inverse kinematics settings (tolerance).
    pub ik: IkOptions,
}

impl TaskSampling {
    /// The rig's period, speed limits and names, with the arm starting from its simulator's
    /// `start_deg` (zero for joints without `[sim]`), and a ramp of `ramp_s`.
    pub fn for_rig(rig: &Rig, ramp_s: f64) -> TaskSampling {
        let mut start_rad = [0.0; MAX_JOINTS];
        let mut max_velocity_rad_s = [0.0; MAX_JOINTS];
        for (j, joint) in rig.joints.iter().enumerate() {
            max_velocity_rad_s[j] = joint.limits.max_velocity_rad_s;
            if let Some(sim) = &rig.sim {
                start_rad[j] = sim.joints[j].start_rad;
            }
        }
        TaskSampling {
            dt_s: rig.period_ns as f64 * 1e-9,
            ramp_s,
            start_rad,
            max_velocity_rad_s,
            joint_names: rig.joints.iter().map(|j| j.name.clone()).collect(),
            ik: IkOptions::default(),
        }
    }

    fn name(&self, j: usize) -> String {
        self.joint_names
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("joint {j}"))
    }
}

/// A sampled task: joint references for the table and the Cartesian reference of every row.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskTrajectory {
    /// Row times from 0, one rig period apart, s.
    pub t_s: Vec<f64>,
    /// Joint references per row, rad (first `joints` entries).
    pub q_rad: Vec<[f64; MAX_JOINTS]>,
    /// Desired tool position `(x_d, y_d, z_d)` per row in the base frame, m: the task's point
    /// on the circle, and during the ramp the position of the ramp's joint reference.
    pub p_d_m: Vec<Vector3<f64>>,
    /// Number of joints driven.
    pub joints: usize,
    /// Time the task (the circle) starts, after the ramp, s.
    pub task_start_s: f64,
}

impl TaskTrajectory {
    /// The joint reference table the loop plays (`Command::Table`).
    ///
    /// # Errors
    /// [`TableError`] (cannot happen for a planned trajectory: two rows at least, rising
    /// times, finite values).
    pub fn reference_table(&self) -> Result<ReferenceTable, TableError> {
        let mut driven = [false; MAX_JOINTS];
        driven[..self.joints].fill(true);
        ReferenceTable::new(self.t_s.clone(), self.q_rad.clone(), driven)
    }

    /// Row of time `t_s` (nearest), clamped to the table.
    pub fn row_at(&self, t_s: f64) -> usize {
        let dt = self.t_s[1] - self.t_s[0];
        ((t_s / dt).round().max(0.0) as usize).min(self.t_s.len() - 1)
    }
}

/// Why a task was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// A parameter of the circle or the sampling is unusable.
    #[error("{what}: {reason}")]
    BadParameter {
        /// Which parameter.
        what: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
    /// The start pose is outside a joint's limits.
    #[error(
        "start pose: {joint} at {q_deg:.2} deg is outside its limits {min_deg:.2}..{max_deg:.2} deg"
    )]
    StartOutsideLimits {
        /// Joint name.
        joint: String,
        /// Its start angle, deg.
        q_deg: f64,
        /// Lower limit, deg.
        min_deg: f64,
        /// Upper limit, deg.
        max_deg: f64,
    },
    /// A point of the task cannot be reached inside the joint limits.
    #[error(
        "the point at t = {t_s:.3} s, ({:.1}, {:.1}, {:.1}) mm, is out of reach inside the joint \
         limits: the closest pose found puts the tool at ({:.1}, {:.1}, {:.1}) mm, {:.3} mm \
         away (tolerance {:.4} mm){}",
        target_m[0] * 1e3, target_m[1] * 1e3, target_m[2] * 1e3,
        reached_m[0] * 1e3, reached_m[1] * 1e3, reached_m[2] * 1e3,
        error_m * 1e3, tolerance_m * 1e3,
        if at_limit.is_empty() { String::new() } else { format!("; at a limit: {}", at_limit.join(", ")) }
    )]
    Unreachable {
        /// Time of the point in the table, s.
        t_s: f64,
        /// The point, m.
        target_m: [f64; 3],
        /// The closest position inside the limits, m.
        reached_m: [f64; 3],
        /// Its distance from the point (eq. (11)), m.
        error_m: f64,
        /// The IK tolerance, m.
        tolerance_m: f64,
        /// Names of the joints that ended at a limit.
        at_limit: Vec<String>,
    },
    /// Following the task needs a joint faster than its speed limit.
    #[error(
        "at t = {t_s:.3} s {joint} would move at {velocity_deg_s:.1} deg/s, beyond its limit \
         {max_deg_s:.1} deg/s"
    )]
    TooFast {
        /// Time of the row, s.
        t_s: f64,
        /// Joint name.
        joint: String,
        /// Speed needed, deg/s.
        velocity_deg_s: f64,
        /// Its limit, deg/s.
        max_deg_s: f64,
    },
}

impl Circle {
    /// Checks the parameters; the unit normal and the in-plane axes `(n, u, v)`.
    fn frame(&self) -> Result<[Vector3<f64>; 3], TaskError> {
        let bad = |what, reason| Err(TaskError::BadParameter { what, reason });
        if !self.centre_m.iter().all(|v| v.is_finite()) {
            return bad("centre", "must be finite");
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return bad("radius", "must be a positive number");
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return bad("period", "must be a positive number");
        }
        if !(self.periods.is_finite() && self.periods > 0.0) {
            return bad("periods", "must be a positive number");
        }
        if !self.phase_rad.is_finite() {
            return bad("phase", "must be finite");
        }
        let normal = Vector3::from(self.normal);
        let length = normal.norm();
        if !(length.is_finite() && length > 1e-9) {
            return bad("normal", "must be a finite, non-zero vector");
        }
        let n = normal / length;
        let mut axis = 0;
        for i in 1..3 {
            if n[i].abs() < n[axis].abs() {
                axis = i;
            }
        }
        let e = Vector3::ith(axis, 1.0);
        let u = (e - n * n.dot(&e)).normalize();
        Ok([n, u, n.cross(&u)])
    }

    /// Duration of the circle, s.
    pub fn duration_s(&self) -> f64 {
        self.period_s * self.periods
    }

    /// The point at `tau_s` after the circle's start, m.
    ///
    /// # Errors
    /// [`TaskError::BadParameter`] for an unusable circle.
    pub fn point_m(&self, tau_s: f64) -> Result<Vector3<f64>, TaskError> {
        let [_, u, v] = self.frame()?;
        Ok(self.point_in(&u, &v, tau_s))
    }

    fn point_in(&self, u: &Vector3<f64>, v: &Vector3<f64>, tau_s: f64) -> Vector3<f64> {
        let phi = self.phase_rad + TAU * tau_s / self.period_s;
        Vector3::from(self.centre_m) + self.radius_m * (phi.cos() * u + phi.sin() * v)
    }

    /// The circle for `arm`, sampled by `sampling`: a ramp from `sampling.start_rad` to the
    /// first point, then the circle, one row per `dt_s`.
    ///
    /// # Errors
    /// [`TaskError`]: a bad parameter, a start outside the limits, the first point where
    /// the circle leaves the reachable workspace, or a joint that would be too fast.
    pub fn plan(
        &self,
        arm: &ArmKinematics,
        sampling: &TaskSampling,
    ) -> Result<TaskTrajectory, TaskError> {
        let [_, u, v] = self.frame()?;
        let bad = |what, reason| Err(TaskError::BadParameter { what, reason });
        let dt = sampling.dt_s;
        if !(dt.is_finite() && dt > 0.0) {
            return bad("dt", "must be a positive number");
        }
        if !(sampling.ramp_s.is_finite() && sampling.ramp_s >= dt) {
            return bad("ramp", "must last at least one period");
        }
        let n = arm.len();
        let start = sampling.start_rad;
        for (j, q) in start.iter().enumerate().take(n) {
            let (lo, hi) = arm.limits_rad(j);
            if !(lo..=hi).contains(q) {
                return Err(TaskError::StartOutsideLimits {
                    joint: sampling.name(j),
                    q_deg: q.to_degrees(),
                    min_deg: lo.to_degrees(),
                    max_deg: hi.to_degrees(),
                });
            }
        }

        let ramp_rows = (sampling.ramp_s / dt).round() as usize;
        let circle_rows = (self.duration_s() / dt).round() as usize + 1;
        let rows = ramp_rows + circle_rows;
        let mut out = TaskTrajectory {
            t_s: Vec::with_capacity(rows),
            q_rad: Vec::with_capacity(rows),
            p_d_m: Vec::with_capacity(rows),
            joints: n,
            task_start_s: ramp_rows as f64 * dt,
        };

        let solve = |k: usize, seed: &[f64]| {
            let tau = (k - ramp_rows) as f64 * dt;
            let target = self.point_in(&u, &v, tau);
            arm.inverse(&target, seed, &sampling.ik)
                .map(|q| (q, target))
                .map_err(|e| unreachable(k as f64 * dt, &target, e, sampling))
        };
        // The first point from the start pose; failing that (the straight, singular arm can
        // stall the solver at a limit), from the middle of the joint ranges.
        let mut middle = [0.0; MAX_JOINTS];
        for (j, m) in middle.iter_mut().enumerate().take(n) {
            let (lo, hi) = arm.limits_rad(j);
            *m = 0.5 * (lo + hi);
        }
        let (first, _) = solve(ramp_rows, &start).or_else(|_| solve(ramp_rows, &middle))?;

        for k in 0..ramp_rows {
            let s = 0.5 * (1.0 - (PI * k as f64 / ramp_rows as f64).cos());
            let mut q = [0.0; MAX_JOINTS];
            for j in 0..n {
                q[j] = start[j] + s * (first[j] - start[j]);
            }
            out.t_s.push(k as f64 * dt);
            out.p_d_m.push(arm.position_m(&q));
            out.q_rad.push(q);
        }
        let mut previous = first;
        for k in ramp_rows..rows {
            let (q, target) = solve(k, &previous)?;
            out.t_s.push(k as f64 * dt);
            out.q_rad.push(q);
            out.p_d_m.push(target);
            previous = q;
        }

        for k in 1..rows {
            for j in 0..n {
                let velocity = (out.q_rad[k][j] - out.q_rad[k - 1][j]).abs() / dt;
                if velocity > sampling.max_velocity_rad_s[j] {
                    return Err(TaskError::TooFast {
                        t_s: out.t_s[k],
                        joint: sampling.name(j),
                        velocity_deg_s: velocity.to_degrees(),
                        max_deg_s: sampling.max_velocity_rad_s[j].to_degrees(),
                    });
                }
            }
        }
        Ok(out)
    }
}

/// [`TaskError::Unreachable`] for the point `target` at `t_s`.
fn unreachable(t_s: f64, target: &Vector3<f64>, e: IkError, sampling: &TaskSampling) -> TaskError {
    match e {
        IkError::Unreached {
            reached_m,
            error_m,
            tolerance_m,
            at_limit,
            ..
        } => TaskError::Unreachable {
            t_s,
            target_m: (*target).into(),
            reached_m,
            error_m,
            tolerance_m,
            at_limit: (0..MAX_JOINTS)
                .filter(|&j| at_limit[j])
                .map(|j| sampling.name(j))
                .collect(),
        },
        // Only for a non-finite target or seed, which the checks above exclude.
        _ => TaskError::BadParameter {
            what: "circle",
            reason: "a point is not finite",
        },
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    fn rig() -> Rig {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/upper-limb-pam-3dof.toml");
        Rig::load(&path, &[]).expect("rig file")
    }

    fn arm(rig: &Rig) -> ArmKinematics {
        ArmKinematics::from_rig(rig, [0.3, 0.0, 0.0]).expect("a chain")
    }

    /// A circle the 3-DOF arm reaches with margin (the one of daemon/tests/scenario_000_circle.rs).
    fn circle() -> Circle {
        Circle {
            centre_m: [0.445, 0.105, -0.295],
            radius_m: 0.06,
            normal: [0.8, 0.7, -0.5],
            period_s: 20.0,
            periods: 1.0,
            phase_rad: 0.0,
        }
    }

    #[test]
    fn the_circle_is_in_its_plane_at_its_radius_and_closes() {
        let c = Circle {
            normal: [0.0, 2.0, 2.0],
            ..circle()
        };
        let n = Vector3::new(0.0, 1.0, 1.0).normalize();
        let centre = Vector3::from(c.centre_m);
        for k in 0..40 {
            let p = c.point_m(k as f64 * 0.5).unwrap();
            assert!(((p - centre).norm() - 0.06).abs() < 1e-12);
            assert!((p - centre).dot(&n).abs() < 1e-12);
        }
        let closes = c.point_m(20.0).unwrap() - c.point_m(0.0).unwrap();
        assert!(closes.norm() < 1e-12);
        // Counterclockwise about the normal: (p(0) - c) x (p(T/4) - c) along +n.
        let turn = (c.point_m(0.0).unwrap() - centre).cross(&(c.point_m(5.0).unwrap() - centre));
        assert!((turn.normalize() - n).norm() < 1e-12, "{turn}");
    }

    #[test]
    fn the_table_ramps_from_the_start_then_follows_the_circle() {
        let rig = rig();
        let arm = arm(&rig);
        let sampling = TaskSampling::for_rig(&rig, 5.0);
        let c = circle();
        let task = c.plan(&arm, &sampling).unwrap();
        assert_eq!(task.t_s.len(), 5000 + 20_001);
        assert_eq!(task.task_start_s, 5.0);
        // Starts at the simulator's start pose (all 0), at rest.
        assert_eq!(task.q_rad[0][..3], [0.0; 3]);
        for j in 0..3 {
            let first_velocity = (task.q_rad[1][j] - task.q_rad[0][j]) / sampling.dt_s;
            assert!(first_velocity.abs() < 1e-4, "{first_velocity} rad/s");
        }
        // Every row's joint reference puts the hand on its Cartesian reference.
        let mut largest_miss: f64 = 0.0;
        for (q, p_d) in task.q_rad.iter().zip(&task.p_d_m) {
            assert!(arm.within_limits(q));
            largest_miss = largest_miss.max(task_error_m(&arm.position_m(q), p_d));
        }
        assert!(largest_miss <= 1e-6, "{largest_miss}");
        // From the ramp's end on, the reference is on the circle.
        let centre = Vector3::from(c.centre_m);
        for p in &task.p_d_m[5000..] {
            assert!(((p - centre).norm() - c.radius_m).abs() < 1e-12);
        }
        // The ramp ends where the circle starts; the joint path is continuous throughout.
        let steps = task.q_rad.windows(2).map(|w| {
            (0..3)
                .map(|j| (w[1][j] - w[0][j]).abs())
                .fold(0.0, f64::max)
        });
        let largest_step = steps.fold(0.0, f64::max);
        assert!(largest_step < 1e-3 * 0.5, "{largest_step} rad per ms");
        let table = task.reference_table().unwrap();
        assert_eq!(table.duration_s(), 25.0);
        assert!(table.drives(2) && !table.drives(3));
        assert_eq!(task.row_at(12.3456), 12346);
    }

    #[test]
    fn a_circle_leaving_the_workspace_is_refused_with_its_first_bad_point() {
        let rig = rig();
        let arm = arm(&rig);
        let sampling = TaskSampling::for_rig(&rig, 5.0);
        // Radius 0.25 m about the same centre: part of it lies beyond the arm's 0.6 m reach.
        let big = Circle {
            radius_m: 0.25,
            ..circle()
        };
        let err = big.plan(&arm, &sampling).unwrap_err();
        let TaskError::Unreachable { t_s, target_m, .. } = &err else {
            panic!("{err:?}")
        };
        // The point named is the circle's point at that time, and it really is out of reach.
        let target = Vector3::from(*target_m);
        let tau = t_s - 5.0;
        assert!((big.point_m(tau).unwrap() - target).norm() < 1e-12);
        assert!(
            arm.inverse(&target, &[0.7; 3], &IkOptions::default())
                .is_err()
        );
        let text = err.to_string();
        assert!(text.contains(&format!("t = {t_s:.3} s")), "{text}");
        assert!(text.contains("is out of reach"), "{text}");
    }

    #[test]
    fn bad_parameters_and_start_poses_are_refused() {
        let rig = rig();
        let arm = arm(&rig);
        let sampling = TaskSampling::for_rig(&rig, 5.0);
        let refused = |c: Circle| c.plan(&arm, &sampling).unwrap_err();
        assert!(matches!(
            refused(Circle {
                radius_m: 0.0,
                ..circle()
            }),
            TaskError::BadParameter { what: "radius", .. }
        ));
        assert!(matches!(
            refused(Circle {
                normal: [0.0; 3],
                ..circle()
            }),
            TaskError::BadParameter { what: "normal", .. }
        ));
        assert!(matches!(
            refused(Circle {
                period_s: -1.0,
                ..circle()
            }),
            TaskError::BadParameter { what: "period", .. }
        ));
        let mut outside = sampling.clone();
        outside.start_rad[1] = 100f64.to_radians();
        let err = circle().plan(&arm, &outside).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("start pose: shoulder_flexion at 100.00 deg"),
            "{err}"
        );
        // A one-period ramp from the hanging arm is far beyond the 120 deg/s limits.
        let mut abrupt = sampling.clone();
        abrupt.ramp_s = 0.01;
        assert!(matches!(
            circle().plan(&arm, &abrupt).unwrap_err(),
            TaskError::TooFast { .. }
        ));
    }
}

//! Modified Denavit-Hartenberg (Craig) joint frames and forward kinematics of a serial chain.
//!
//! Convention (J. J. Craig, *Introduction to Robotics*, and the MDH table of
//! `001_39357a64c1087311.txt` Table 1, whose row `i` holds `alpha_{i-1}, a_{i-1}, d_i, theta_i`):
//!
//! ```text
//! T_{i-1,i}(q) = Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Rot_z(theta_i) Trans_z(d_i)
//! revolute:  theta_i = q_i + theta_offset_i,  d_i fixed
//! prismatic: theta_i = theta_offset_i,        d_i = d + q_i
//! ```
//!
//! so the rotation is `R = Rot_x(alpha) Rot_z(theta)` and the origin of frame `i` expressed in
//! frame `i-1` is `p = (a, -sin(alpha) d, cos(alpha) d)` — the position terms of
//! `001_39357a64c1087311.txt` eq. (2). The joint axis is the `z` axis of frame `i`.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// One joint of a serial chain in modified Denavit-Hartenberg (Craig) parameters.
///
/// The fields are the constant parameters; the joint variable `q` (rad for a revolute joint,
/// m for a prismatic one) is added to `theta_offset_rad` or to `d_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MdhJoint {
    /// Link twist `alpha_{i-1}`: rotation about `x_{i-1}` from `z_{i-1}` to `z_i`, rad.
    pub alpha_rad: f64,
    /// Link length `a_{i-1}`: distance along `x_{i-1}` from `z_{i-1}` to `z_i`, m.
    pub a_m: f64,
    /// Link offset `d_i`: distance along `z_i` from `x_{i-1}` to `x_i` (at `q = 0` for a
    /// prismatic joint), m.
    pub d_m: f64,
    /// Joint-angle offset: `theta_i = q_i + theta_offset_rad` for a revolute joint, rad.
    pub theta_offset_rad: f64,
    /// `true` for a revolute joint (`q` in rad), `false` for a prismatic one (`q` in m).
    pub revolute: bool,
}

impl MdhJoint {
    /// A revolute joint from angles in degrees and lengths in millimetres, the units of
    /// `001_39357a64c1087311.txt` Table 1.
    pub fn revolute_deg_mm(alpha_deg: f64, a_mm: f64, d_mm: f64, theta_offset_deg: f64) -> Self {
        MdhJoint {
            alpha_rad: alpha_deg.to_radians(),
            a_m: a_mm * 1e-3,
            d_m: d_mm * 1e-3,
            theta_offset_rad: theta_offset_deg.to_radians(),
            revolute: true,
        }
    }

    /// Rotation `R_{i-1,i}(q)` (maps frame-`i` coordinates to frame `i-1`) and origin
    /// `p_{i-1,i}(q)` of frame `i` in frame `i-1` (m), for joint variable `q` (rad or m).
    #[inline]
    pub fn transform(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let (theta, d) = if self.revolute {
            (q + self.theta_offset_rad, self.d_m)
        } else {
            (self.theta_offset_rad, self.d_m + q)
        };
        let (sa, ca) = self.alpha_rad.sin_cos();
        let (st, ct) = theta.sin_cos();
        // Rot_x(alpha) * Rot_z(theta)
        let r = Matrix3::new(ct, -st, 0.0, st * ca, ct * ca, -sa, st * sa, ct * sa, ca);
        let p = Vector3::new(self.a_m, -sa * d, ca * d);
        (r, p)
    }

    /// [`MdhJoint::transform`] as an `Isometry3` (frame `i` to frame `i-1`).
    pub fn isometry(&self, q: f64) -> Isometry3<f64> {
        let (r, p) = self.transform(q);
        let rot = UnitQuaternion::from_matrix(&r);
        Isometry3::from_parts(Translation3::from(p), rot)
    }
}

/// Forward kinematics of a chain: for each joint `i`, the rotation (frame `i` to base) and the
/// origin of frame `i` in the base frame (m), after a fixed base rotation `base_rotation`
/// (frame 0 to base; the row `s` of `001_39357a64c1087311.txt` Table 1) with the frame-0
/// origin at the base origin.
///
/// `joints`, `q` and `out` must have the same length; extra entries of the longer are ignored.
pub fn forward_kinematics(
    base_rotation: &Matrix3<f64>,
    joints: &[MdhJoint],
    q: &[f64],
    out: &mut [(Matrix3<f64>, Vector3<f64>)],
) {
    let mut r = *base_rotation;
    let mut p = Vector3::zeros();
    for ((joint, &qi), slot) in joints.iter().zip(q).zip(out.iter_mut()) {
        let (ri, pi) = joint.transform(qi);
        p += r * pi;
        r *= ri;
        *slot = (r, p);
    }
}

/// Pose (frame `n` to base) of the last frame of the chain, see [`forward_kinematics`].
pub fn end_pose(
    base_rotation: &Matrix3<f64>,
    joints: &[MdhJoint],
    q: &[f64],
) -> (Matrix3<f64>, Vector3<f64>) {
    let mut r = *base_rotation;
    let mut p = Vector3::zeros();
    for (joint, &qi) in joints.iter().zip(q) {
        let (ri, pi) = joint.transform(qi);
        p += r * pi;
        r *= ri;
    }
    (r, p)
}

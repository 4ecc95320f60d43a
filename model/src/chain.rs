//! Rigid-body dynamics of a serial chain of `N` links in modified Denavit-Hartenberg frames.
//!
//! The equation of motion is `001_39357a64c1087311.txt` eq. (3) without the extra term `xi`
//! (friction lives in [`crate::friction`]; this module has none):
//!
//! ```text
//! tau = M(q) ddq + H(q, dq) + G(q)
//! ```
//!
//! - [`RigidChain::inverse_dynamics`]: recursive Newton-Euler, the forward velocity and
//!   acceleration pass then the backward force/moment pass of `001_39357a64c1087311.txt`
//!   eq. (4) (Craig's outward/inward iterations).
//! - [`RigidChain::mass_matrix`]: the composite-rigid-body algorithm (Walker & Orin 1982,
//!   method 3), independent of the Newton-Euler code so each checks the other.
//! - [`RigidChain::bias`] `= H + G` (Newton-Euler with `ddq = 0`), [`RigidChain::gravity`].
//! - [`RigidChain::forward_dynamics`]: `ddq = M^-1 (tau - H - G)` by a Cholesky solve.
//!
//! The size `N` is a const generic: every vector and matrix lives on the stack, so no method
//! allocates. Joint variables are rad (revolute) or m (prismatic); torques N m (forces N).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::mdh::MdhJoint;

/// A vector of one value per joint (rad, rad/s, rad/s^2 or N m, as named by the method).
pub type JointVector<const N: usize> = SVector<f64, N>;
/// An `N x N` joint-space matrix (the mass matrix, kg m^2 for revolute joints).
pub type JointMatrix<const N: usize> = SMatrix<f64, N, N>;

/// Standard gravity, m/s^2.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// One rigid link: the joint that moves it and its inertial parameters in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// The joint between the previous link (or the base) and this one.
    pub joint: MdhJoint,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the link frame (frame `i` of the MDH convention), m.
    pub com_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, axes of the link frame, kg m^2. Symmetric.
    pub inertia_com_kg_m2: Matrix3<f64>,
}

/// A serial chain of `N` rigid links on a fixed base, with gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidChain<const N: usize> {
    /// The links from the base outwards.
    pub links: [Link; N],
    /// Fixed rotation of MDH frame 0 in the base frame (frame 0 to base), e.g. row `s` of
    /// `001_39357a64c1087311.txt` Table 1. Frame 0 and the base share their origin.
    pub base_rotation: Matrix3<f64>,
    /// Gravitational acceleration in the base frame, m/s^2 (any direction), e.g.
    /// `(0, 0, -9.81)` for a base whose `z` axis points up.
    pub gravity_m_s2: Vector3<f64>,
}

/// Per-link kinematic state of one Newton-Euler forward pass, in link frames (shared with
/// [`crate::regressor`], which needs the same motion of every link).
pub(crate) struct Kinematics<const N: usize> {
    /// `R_{i-1,i}`: frame `i` to frame `i-1`.
    pub(crate) rot: [Matrix3<f64>; N],
    /// Origin of frame `i` in frame `i-1`, m.
    pub(crate) pos: [Vector3<f64>; N],
    /// Angular velocity of link `i` in frame `i`, rad/s.
    pub(crate) omega: [Vector3<f64>; N],
    /// Angular acceleration of link `i` in frame `i`, rad/s^2.
    pub(crate) domega: [Vector3<f64>; N],
    /// Linear acceleration of the origin of frame `i` (gravity included), m/s^2.
    pub(crate) dv: [Vector3<f64>; N],
}

impl<const N: usize> RigidChain<N> {
    /// A chain from its links, the rotation of frame 0 in the base frame and the gravity
    /// vector in the base frame (m/s^2).
    pub fn new(links: [Link; N], base_rotation: Matrix3<f64>, gravity_m_s2: Vector3<f64>) -> Self {
        RigidChain {
            links,
            base_rotation,
            gravity_m_s2,
        }
    }

    /// The MDH joints of the chain, base outwards.
    pub fn joints(&self) -> [MdhJoint; N] {
        self.links.map(|l| l.joint)
    }

    /// Forward velocity/acceleration pass of `001_39357a64c1087311.txt` eq. (4) (Craig 6.45-
    /// 6.49). Gravity enters as an upward acceleration `-g` of the base when `with_gravity`.
    pub(crate) fn forward_pass(
        &self,
        q: &JointVector<N>,
        dq: &JointVector<N>,
        ddq: &JointVector<N>,
        with_gravity: bool,
    ) -> Kinematics<N> {
        let z = Vector3::z();
        let mut k = Kinematics {
            rot: [Matrix3::identity(); N],
            pos: [Vector3::zeros(); N],
            omega: [Vector3::zeros(); N],
            domega: [Vector3::zeros(); N],
            dv: [Vector3::zeros(); N],
        };
        let mut omega = Vector3::zeros();
        let mut domega = Vector3::zeros();
        let mut dv = if with_gravity {
            -(self.base_rotation.transpose() * self.gravity_m_s2)
        } else {
            Vector3::zeros()
        };
        for i in 0..N {
            let joint = &self.links[i].joint;
            let (r, p) = joint.transform(q[i]);
            let rt = r.transpose();
            // Acceleration of the new origin, from the previous link's motion.
            let dv_i = rt * (domega.cross(&p) + omega.cross(&omega.cross(&p)) + dv);
            let omega_prev = rt * omega;
            let domega_prev = rt * domega;
            let (omega_i, domega_i, dv_i) = if joint.revolute {
                let omega_i = omega_prev + dq[i] * z;
                let domega_i = domega_prev + omega_prev.cross(&(dq[i] * z)) + ddq[i] * z;
                (omega_i, domega_i, dv_i)
            } else {
                let dv_i = dv_i + 2.0 * omega_prev.cross(&(dq[i] * z)) + ddq[i] * z;
                (omega_prev, domega_prev, dv_i)
            };
            k.rot[i] = r;
            k.pos[i] = p;
            k.omega[i] = omega_i;
            k.domega[i] = domega_i;
            k.dv[i] = dv_i;
            omega = omega_i;
            domega = domega_i;
            dv = dv_i;
        }
        k
    }

    /// Newton-Euler: forward pass, then the backward force pass of
    /// `001_39357a64c1087311.txt` eq. (4).
    fn rnea(
        &self,
        q: &JointVector<N>,
        dq: &JointVector<N>,
        ddq: &JointVector<N>,
        with_gravity: bool,
    ) -> JointVector<N> {
        let k = self.forward_pass(q, dq, ddq, with_gravity);
        let mut tau = JointVector::<N>::zeros();
        // Force and moment exerted on link i+1 by link i, in frame i+1 (zero past the tip).
        let mut f_next = Vector3::zeros();
        let mut n_next = Vector3::zeros();
        for i in (0..N).rev() {
            let link = &self.links[i];
            let c = link.com_m;
            let inertia = link.inertia_com_kg_m2;
            // Acceleration of the centre of mass, then the inertial force and moment.
            let dvc = k.domega[i].cross(&c) + k.omega[i].cross(&k.omega[i].cross(&c)) + k.dv[i];
            let force = link.mass_kg * dvc;
            let moment = inertia * k.domega[i] + k.omega[i].cross(&(inertia * k.omega[i]));
            // Child transform R_{i,i+1}, p_{i,i+1}.
            let (f_child, n_child) = if i + 1 < N {
                let r = k.rot[i + 1];
                let f = r * f_next;
                (f, r * n_next + k.pos[i + 1].cross(&f))
            } else {
                (Vector3::zeros(), Vector3::zeros())
            };
            let f_i = f_child + force;
            let n_i = n_child + moment + c.cross(&force);
            tau[i] = if link.joint.revolute { n_i.z } else { f_i.z };
            f_next = f_i;
            n_next = n_i;
        }
        tau
    }

    /// Joint torques (N m; N for prismatic joints) that produce acceleration `ddq` (rad/s^2)
    /// at position `q` (rad) and velocity `dq` (rad/s): recursive Newton-Euler,
    /// `001_39357a64c1087311.txt` eq. (3)-(4). Does not allocate.
    pub fn inverse_dynamics(
        &self,
        q: &JointVector<N>,
        dq: &JointVector<N>,
        ddq: &JointVector<N>,
    ) -> JointVector<N> {
        self.rnea(q, dq, ddq, true)
    }

    /// `H(q, dq) + G(q)` of `001_39357a64c1087311.txt` eq. (3): Coriolis, centrifugal and
    /// gravity torques, N m (Newton-Euler with `ddq = 0`).
    pub fn bias(&self, q: &JointVector<N>, dq: &JointVector<N>) -> JointVector<N> {
        self.rnea(q, dq, &JointVector::<N>::zeros(), true)
    }

    /// `M(q) ddq` alone: the torques that give the chain acceleration `ddq` from rest with
    /// no gravity, N m (Newton-Euler with `dq = 0`, gravity off; no mass matrix is formed).
    pub fn inertial(&self, q: &JointVector<N>, ddq: &JointVector<N>) -> JointVector<N> {
        self.rnea(q, &JointVector::<N>::zeros(), ddq, false)
    }

    /// `H(q, dq)` alone: Coriolis and centrifugal torques, N m.
    pub fn coriolis(&self, q: &JointVector<N>, dq: &JointVector<N>) -> JointVector<N> {
        self.rnea(q, dq, &JointVector::<N>::zeros(), false)
    }

    /// `G(q)`: the torques that hold the chain still at `q` against gravity, N m.
    pub fn gravity(&self, q: &JointVector<N>) -> JointVector<N> {
        let zero = JointVector::<N>::zeros();
        self.rnea(q, &zero, &zero, true)
    }

    /// Pose of every link frame in the base frame: rotation (frame `i` to base) and origin, m.
    fn link_poses(&self, q: &JointVector<N>) -> [(Matrix3<f64>, Vector3<f64>); N] {
        let mut poses = [(Matrix3::identity(), Vector3::zeros()); N];
        let mut r = self.base_rotation;
        let mut p = Vector3::zeros();
        for i in 0..N {
            let (ri, pi) = self.links[i].joint.transform(q[i]);
            p += r * pi;
            r *= ri;
            poses[i] = (r, p);
        }
        poses
    }

    /// Centre of mass of every link in the base frame, m.
    pub fn com_positions(&self, q: &JointVector<N>) -> [Vector3<f64>; N] {
        let poses = self.link_poses(q);
        let mut out = [Vector3::zeros(); N];
        for i in 0..N {
            out[i] = poses[i].1 + poses[i].0 * self.links[i].com_m;
        }
        out
    }

    /// Joint-space mass matrix `M(q)` (kg m^2 for revolute joints) by the composite-rigid-body
    /// algorithm: entry `(i, j)`, `i <= j`, is the generalised force at joint `i` needed to
    /// give the composite body of links `j..N` a unit acceleration of joint `j` from rest.
    /// Computed in the base frame from the link poses; shares no code with the Newton-Euler
    /// recursion. Does not allocate.
    pub fn mass_matrix(&self, q: &JointVector<N>) -> JointMatrix<N> {
        let poses = self.link_poses(q);
        let mut m = JointMatrix::<N>::zeros();
        // Composite body j..N: mass, first moment (sum m c), inertia about the base origin.
        let mut mass = 0.0;
        let mut first_moment = Vector3::zeros();
        let mut inertia_origin = Matrix3::zeros();
        for j in (0..N).rev() {
            let link = &self.links[j];
            let (r, p) = poses[j];
            let c = p + r * link.com_m;
            let inertia_c = r * link.inertia_com_kg_m2 * r.transpose();
            mass += link.mass_kg;
            first_moment += link.mass_kg * c;
            inertia_origin += inertia_c + link.mass_kg * parallel_axis(&c);
            if mass <= 0.0 {
                continue;
            }
            let com = first_moment / mass;
            let inertia_com = inertia_origin - mass * parallel_axis(&com);
            let axis_j = r.column(2).into_owned();
            // Force on the composite body (at its COM) and moment about its COM.
            let (force, moment) = if link.joint.revolute {
                (mass * axis_j.cross(&(com - p)), inertia_com * axis_j)
            } else {
                (mass * axis_j, Vector3::zeros())
            };
            for i in 0..=j {
                let (ri, pi) = poses[i];
                let axis_i = ri.column(2).into_owned();
                let value = if self.links[i].joint.revolute {
                    axis_i.dot(&(moment + (com - pi).cross(&force)))
                } else {
                    axis_i.dot(&force)
                };
                m[(i, j)] = value;
                m[(j, i)] = value;
            }
        }
        m
    }

    /// Joint accelerations (rad/s^2) under joint torques `tau` (N m) at `q` (rad), `dq`
    /// (rad/s): `ddq = M^-1 (tau - H - G)` by a Cholesky solve. `None` only if `M` is not
    /// positive definite (non-physical inertial parameters). Does not allocate.
    pub fn forward_dynamics(
        &self,
        q: &JointVector<N>,
        dq: &JointVector<N>,
        tau: &JointVector<N>,
    ) -> Option<JointVector<N>> {
        let m = self.mass_matrix(q);
        let rhs = tau - self.bias(q, dq);
        m.cholesky().map(|ch| ch.solve(&rhs))
    }

    /// Kinetic energy `sum(m v_c^2 / 2 + omega^T I omega / 2)`, J, from the Newton-Euler
    /// velocity pass (not from `M`).
    pub fn kinetic_energy(&self, q: &JointVector<N>, dq: &JointVector<N>) -> f64 {
        let z = Vector3::z();
        let mut omega = Vector3::zeros();
        let mut v = Vector3::zeros();
        let mut energy = 0.0;
        for i in 0..N {
            let link = &self.links[i];
            let (r, p) = link.joint.transform(q[i]);
            let rt = r.transpose();
            v = rt * (v + omega.cross(&p));
            omega = rt * omega;
            if link.joint.revolute {
                omega += dq[i] * z;
            } else {
                v += dq[i] * z;
            }
            let vc = v + omega.cross(&link.com_m);
            energy += 0.5 * link.mass_kg * vc.norm_squared()
                + 0.5 * omega.dot(&(link.inertia_com_kg_m2 * omega));
        }
        energy
    }

    /// Potential energy `-sum(m g . c)` of gravity, J, zero with every centre of mass at the
    /// base origin.
    pub fn potential_energy(&self, q: &JointVector<N>) -> f64 {
        let coms = self.com_positions(q);
        self.links
            .iter()
            .zip(coms.iter())
            .map(|(link, c)| -link.mass_kg * self.gravity_m_s2.dot(c))
            .sum()
    }

    /// Kinetic plus potential energy, J.
    pub fn total_energy(&self, q: &JointVector<N>, dq: &JointVector<N>) -> f64 {
        self.kinetic_energy(q, dq) + self.potential_energy(q)
    }
}

/// `|r|^2 E - r r^T`: the parallel-axis term (per kg) of a point at `r`, m^2.
fn parallel_axis(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * r.norm_squared() - r * r.transpose()
}

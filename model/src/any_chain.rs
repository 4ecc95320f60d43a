//! A [`RigidChain`] of whatever length a rig has (1 to 8 links), for code that learns the
//! length only from a rig file: the simulator's plant and the model-based control laws.
//!
//! The length is a const generic of [`RigidChain`], so every vector and matrix stays on the
//! stack; [`AnyChain`] holds the one of the rig, and [`with_chain!`](crate::with_chain) runs
//! a generic body on it. The slice-based methods here copy in and out of `[f64]`, which is
//! all a caller with a runtime joint count needs. Nothing allocates.

use exo_rig::{ModelConfig, SimChain, SimMdhLink};
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::chain::{JointVector, Link, RigidChain};
use crate::mdh::MdhJoint;

/// A serial chain of 1 to 8 links.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyChain {
    /// 1 link.
    C1(RigidChain<1>),
    /// 2 links.
    C2(RigidChain<2>),
    /// 3 links.
    C3(RigidChain<3>),
    /// 4 links.
    C4(RigidChain<4>),
    /// 5 links.
    C5(RigidChain<5>),
    /// 6 links.
    C6(RigidChain<6>),
    /// 7 links.
    C7(RigidChain<7>),
    /// 8 links.
    C8(RigidChain<8>),
}

/// Runs `$body` with `$c` bound to the `RigidChain<N>` inside an [`AnyChain`].
#[macro_export]
macro_rules! with_chain {
    ($any:expr, $c:ident => $body:expr) => {
        match $any {
            $crate::any_chain::AnyChain::C1($c) => $body,
            $crate::any_chain::AnyChain::C2($c) => $body,
            $crate::any_chain::AnyChain::C3($c) => $body,
            $crate::any_chain::AnyChain::C4($c) => $body,
            $crate::any_chain::AnyChain::C5($c) => $body,
            $crate::any_chain::AnyChain::C6($c) => $body,
            $crate::any_chain::AnyChain::C7($c) => $body,
            $crate::any_chain::AnyChain::C8($c) => $body,
        }
    };
}

impl AnyChain {
    /// The chain of `links` (base outwards) with frame 0 at `base_rotation` in the base frame
    /// and gravity `gravity_m_s2` (base frame, m/s^2); `None` for no or more than 8 links.
    pub fn new(
        links: &[Link],
        base_rotation: &Matrix3<f64>,
        gravity_m_s2: &Vector3<f64>,
    ) -> Option<AnyChain> {
        fn build<const N: usize>(
            links: &[Link],
            rotation: &Matrix3<f64>,
            gravity: &Vector3<f64>,
        ) -> RigidChain<N> {
            RigidChain::new(core::array::from_fn(|i| links[i]), *rotation, *gravity)
        }
        let (r, g) = (base_rotation, gravity_m_s2);
        Some(match links.len() {
            1 => AnyChain::C1(build(links, r, g)),
            2 => AnyChain::C2(build(links, r, g)),
            3 => AnyChain::C3(build(links, r, g)),
            4 => AnyChain::C4(build(links, r, g)),
            5 => AnyChain::C5(build(links, r, g)),
            6 => AnyChain::C6(build(links, r, g)),
            7 => AnyChain::C7(build(links, r, g)),
            8 => AnyChain::C8(build(links, r, g)),
            _ => return None,
        })
    }

    /// The chain of `links` on a rig file's chain base (`[sim.chain]` or `[model]`): frame 0
    /// at `Rz(yaw) Ry(pitch) Rx(roll)`, gravity of `gravity_m_s2` along its (unit)
    /// direction; `None` for no or more than 8 links.
    pub fn on_base(links: &[Link], base: &SimChain, gravity_m_s2: f64) -> Option<AnyChain> {
        let [roll, pitch, yaw] = base.base_rotation_rad;
        let rotation = Rotation3::from_euler_angles(roll, pitch, yaw).into_inner();
        let gravity = Vector3::from(base.gravity_direction) * gravity_m_s2;
        AnyChain::new(links, &rotation, &gravity)
    }

    /// Number of links (joints).
    pub fn len(&self) -> usize {
        with_chain!(self, c => c.links.len())
    }

    /// Never empty: a chain has at least one link.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// `G(q)` into `out`: the joint torques that hold the chain still at `q` (rad) against
    /// gravity, N m. `q` and `out` need at least [`len`](Self::len) entries.
    pub fn gravity_into(&self, q: &[f64], out: &mut [f64]) {
        with_chain!(self, c => {
            let g = c.gravity(&JointVector::from_fn(|i, _| q[i]));
            out[..g.len()].copy_from_slice(g.as_slice());
        })
    }

    /// `M(q) ddq + H(q, dq) + G(q)` into `out`: the joint torques of motion `q`, `dq`, `ddq`
    /// (rad, rad/s, rad/s^2), N m, in one Newton-Euler pass. Slices as for
    /// [`gravity_into`](Self::gravity_into).
    pub fn inverse_dynamics_into(&self, q: &[f64], dq: &[f64], ddq: &[f64], out: &mut [f64]) {
        with_chain!(self, c => {
            let t = c.inverse_dynamics(
                &JointVector::from_fn(|i, _| q[i]),
                &JointVector::from_fn(|i, _| dq[i]),
                &JointVector::from_fn(|i, _| ddq[i]),
            );
            out[..t.len()].copy_from_slice(t.as_slice());
        })
    }

    /// `H(q, dq) + G(q)` into `out`: Coriolis, centrifugal and gravity torques at `q` (rad)
    /// and `dq` (rad/s), N m. Slices as for [`gravity_into`](Self::gravity_into).
    pub fn bias_into(&self, q: &[f64], dq: &[f64], out: &mut [f64]) {
        with_chain!(self, c => {
            let b = c.bias(
                &JointVector::from_fn(|i, _| q[i]),
                &JointVector::from_fn(|i, _| dq[i]),
            );
            out[..b.len()].copy_from_slice(b.as_slice());
        })
    }

    /// `M(q) ddq` into `out`, N m: the inertial torques of acceleration `ddq` (rad/s^2).
    pub fn inertial_into(&self, q: &[f64], ddq: &[f64], out: &mut [f64]) {
        with_chain!(self, c => {
            let t = c.inertial(
                &JointVector::from_fn(|i, _| q[i]),
                &JointVector::from_fn(|i, _| ddq[i]),
            );
            out[..t.len()].copy_from_slice(t.as_slice());
        })
    }

    /// `M(q)` into the top-left `len x len` block of `out` (row-major), kg m^2.
    pub fn mass_matrix_into<const M: usize>(&self, q: &[f64], out: &mut [[f64; M]; M]) {
        with_chain!(self, c => {
            let m = c.mass_matrix(&JointVector::from_fn(|i, _| q[i]));
            for (i, row) in out.iter_mut().enumerate().take(m.nrows()) {
                for (j, slot) in row.iter_mut().enumerate().take(m.ncols()) {
                    *slot = m[(i, j)];
                }
            }
        })
    }
}

/// `|r|^2 E - r r^T`: the parallel-axis term (per kg) of a point at `r`, m^2.
pub fn parallel_axis(r: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * r.norm_squared() - r * r.transpose()
}

/// A revolute MDH link from its table row (`alpha`, `a`, `d`, `theta` offset, rad and m) and
/// inertial parameters: mass (kg), centre of mass in the link frame (m), and the inertia
/// tensor about it as `[ixx, iyy, izz, ixy, ixz, iyz]` (tensor elements, kg m^2).
pub fn revolute_link(
    mdh: [f64; 4],
    mass_kg: f64,
    com_m: [f64; 3],
    inertia_kg_m2: [f64; 6],
) -> Link {
    let [alpha_rad, a_m, d_m, theta_offset_rad] = mdh;
    let i = inertia_kg_m2;
    Link {
        joint: MdhJoint {
            alpha_rad,
            a_m,
            d_m,
            theta_offset_rad,
            revolute: true,
        },
        mass_kg,
        com_m: Vector3::from(com_m),
        inertia_com_kg_m2: Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]),
    }
}

/// The link of a rig file's MDH link (`[[sim.joints]]` of a chain, `[[model.joints]]`).
pub fn link_of(link: &SimMdhLink) -> Link {
    revolute_link(
        [link.alpha_rad, link.a_m, link.d_m, link.theta_offset_rad],
        link.mass_kg,
        link.com_m,
        link.inertia_kg_m2,
    )
}

/// `link` carrying a point mass `mass_kg` at `position_m` (link frame) rigidly: combined
/// mass, centre of mass and inertia about the new centre (parallel-axis theorem).
pub fn with_point_mass(link: Link, mass_kg: f64, position_m: [f64; 3]) -> Link {
    let mass = link.mass_kg + mass_kg;
    if mass <= 0.0 {
        return link;
    }
    let p = Vector3::from(position_m);
    let com = (link.mass_kg * link.com_m + mass_kg * p) / mass;
    let inertia = link.inertia_com_kg_m2
        + link.mass_kg * parallel_axis(&(link.com_m - com))
        + mass_kg * parallel_axis(&(p - com));
    Link {
        mass_kg: mass,
        com_m: com,
        inertia_com_kg_m2: inertia,
        ..link
    }
}

/// The links of a rig's declared `[model]`, its payload at the declared mass.
pub fn declared_links(model: &ModelConfig) -> Vec<Link> {
    let mut links: Vec<_> = model.joints.iter().map(|j| link_of(&j.link)).collect();
    if let Some(payload) = model.payload
        && payload.joint < links.len()
        && payload.mass_kg > 0.0
    {
        links[payload.joint] =
            with_point_mass(links[payload.joint], payload.mass_kg, payload.position_m);
    }
    links
}

/// The chain of a rig's declared `[model]`, without and with 1 kg at its payload's position
/// (`None` when it declares no payload); `None` for a chain of no or more than 8 links.
pub fn declared_chains(model: &ModelConfig) -> Option<(AnyChain, Option<AnyChain>)> {
    // The declared payload's mass is what the laws estimate: the bare chain leaves it out.
    let links: Vec<_> = model.joints.iter().map(|j| link_of(&j.link)).collect();
    let bare = AnyChain::on_base(&links, &model.base, model.gravity_m_s2)?;
    let unit = match model.payload {
        Some(payload) if payload.joint < links.len() => {
            let mut loaded = links.clone();
            loaded[payload.joint] = with_point_mass(links[payload.joint], 1.0, payload.position_m);
            AnyChain::on_base(&loaded, &model.base, model.gravity_m_s2)
        }
        _ => None,
    };
    Some((bare, unit))
}

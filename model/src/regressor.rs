//! The joint-torque regressor of a serial chain: `tau = Y(q, dq, ddq) phi`, linear in the
//! standard inertial parameters `phi` (`001_39357a64c1087311.txt` eq. (5), whose `H` is
//! this `Y`), plus friction columns per joint.
//!
//! Per link `i`, ten parameters in the link's own MDH frame:
//!
//! ```text
//! phi_i = [m, m cx, m cy, m cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]
//! ```
//!
//! `m` the mass (kg), `m c` its first moment (kg m) and `I` the inertia tensor about the
//! **link frame origin** (kg m^2), `I_o = I_c + m (|c|^2 E - c c^T)`: the parallel-axis step
//! of `001_39357a64c1087311.txt` sec. 2.2.2 that makes eq. (4) linear. With `h = m c`, the
//! force and the moment about the frame origin that link `i` needs are
//!
//! ```text
//! f_i = m dv_i + dw_i x h + w_i x (w_i x h)
//! n_i = I_o dw_i + w_i x (I_o w_i) + h x dv_i
//! ```
//!
//! (`w`, `dw`, `dv`: angular velocity and acceleration and the origin's acceleration with
//! gravity, from the same forward pass as [`RigidChain::inverse_dynamics`]). Joint `j`
//! carries the wrenches of links `i >= j`: `tau_j = u . n_i + v . f_i` summed over them, with
//! `u = R_ji^T z` the joint axis and `v = R_ji^T (z x p_ji)` its lever, both in frame `i`
//! (`u = 0`, `v = R_ji^T z` for a prismatic joint). They follow outwards link by link,
//! `u' = R^T u`, `v' = R^T (v + u x p)` with `R`, `p` the next link's MDH transform, so a
//! sample costs `N (N + 1) / 2` small vector steps, no matrix product. Written out:
//!
//! ```text
//! d tau_j / d m   = v . dv
//! d tau_j / d h   = v x dw + (v . w) w - |w|^2 v + dv x u
//! d tau_j / d I_o = sym(u, dw) + sym(u x w, w),  sym(a, b) . I = a^T I b
//! ```
//!
//! Friction columns (the `xi` of eq. (3), with [`crate::friction`]'s sign: it resists the
//! motion, so it adds to the drive torque) follow the `10 N` rigid-body ones, per joint in
//! joint order: viscous `dq`, Coulomb `tanh(dq / v_eps)` (a smoothed `sign(dq)`) and an
//! offset `1`, each only when [`FrictionColumns`] asks for it.

use nalgebra::Vector3;

use crate::any_chain::{AnyChain, parallel_axis};
use crate::chain::{JointVector, Link, RigidChain};
use crate::friction::JointFriction;
use crate::with_chain;

/// Standard inertial parameters per link.
pub const LINK_PARAMETERS: usize = 10;

/// Names of a link's standard parameters in [`link_parameters`] order (Khalil and Dombre's
/// notation); the parameter names of a chain append the link's 1-based index (`ZZ2`).
pub const LINK_PARAMETER_NAMES: [&str; LINK_PARAMETERS] =
    ["M", "MX", "MY", "MZ", "XX", "XY", "XZ", "YY", "YZ", "ZZ"];

/// The ten standard parameters of `link`: mass (kg), first moment (kg m) and the inertia
/// about the link frame origin (kg m^2, tensor elements), in the order of the module doc.
pub fn link_parameters(link: &Link) -> [f64; LINK_PARAMETERS] {
    let m = link.mass_kg;
    let c = link.com_m;
    let io = link.inertia_com_kg_m2 + m * parallel_axis(&c);
    [
        m,
        m * c.x,
        m * c.y,
        m * c.z,
        io[(0, 0)],
        io[(0, 1)],
        io[(0, 2)],
        io[(1, 1)],
        io[(1, 2)],
        io[(2, 2)],
    ]
}

/// `phi` of `chain`: [`link_parameters`] of every link, base outwards (`10 N` values).
pub fn chain_parameters<const N: usize>(chain: &RigidChain<N>) -> Vec<f64> {
    chain.links.iter().flat_map(link_parameters).collect()
}

/// `phi` of a chain of any length (see [`chain_parameters`]): `Y phi` is its
/// [`RigidChain::inverse_dynamics`].
pub fn standard_parameters(chain: &AnyChain) -> Vec<f64> {
    with_chain!(chain, c => chain_parameters(c))
}

/// `sym(a, b)`: the coefficients of `a^T I b` in `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` of a
/// symmetric `I`.
#[inline]
fn sym(a: &Vector3<f64>, b: &Vector3<f64>) -> [f64; 6] {
    [
        a.x * b.x,
        a.x * b.y + a.y * b.x,
        a.x * b.z + a.z * b.x,
        a.y * b.y,
        a.y * b.z + a.z * b.y,
        a.z * b.z,
    ]
}

/// The rigid-body regressor `Y(q, dq, ddq)` of `chain` into `out`: row `j` (joint `j`)
/// starts at `out[j * stride]` and holds the `10 N` columns of [`chain_parameters`]; the
/// entries of a row past `10 N` (friction columns, when `stride` is larger) are left alone.
/// `q` rad, `dq` rad/s, `ddq` rad/s^2; `Y phi` is N m (N for a prismatic joint). Does not
/// allocate.
///
/// # Panics
/// If `stride < 10 N` or `out` is shorter than `(N - 1) stride + 10 N`.
pub fn rigid_body_regressor<const N: usize>(
    chain: &RigidChain<N>,
    q: &JointVector<N>,
    dq: &JointVector<N>,
    ddq: &JointVector<N>,
    out: &mut [f64],
    stride: usize,
) {
    let width = LINK_PARAMETERS * N;
    assert!(stride >= width, "regressor stride {stride} < {width}");
    let k = chain.forward_pass(q, dq, ddq, true);
    let z = Vector3::z();
    for j in 0..N {
        let row = &mut out[j * stride..j * stride + width];
        // Joint j carries no part of the links before it.
        row[..LINK_PARAMETERS * j].fill(0.0);
        let (mut u, mut v) = if chain.links[j].joint.revolute {
            (z, Vector3::zeros())
        } else {
            (Vector3::zeros(), z)
        };
        for i in j..N {
            if i > j {
                // Axis and lever of joint j from frame i-1 into frame i.
                let rt = k.rot[i].transpose();
                v = rt * (v + u.cross(&k.pos[i]));
                u = rt * u;
            }
            let (w, dw, dv) = (&k.omega[i], &k.domega[i], &k.dv[i]);
            let block = &mut row[LINK_PARAMETERS * i..LINK_PARAMETERS * (i + 1)];
            block[0] = v.dot(dv);
            let h = v.cross(dw) + w * v.dot(w) - v * w.norm_squared() + dv.cross(&u);
            block[1] = h.x;
            block[2] = h.y;
            block[3] = h.z;
            let s1 = sym(&u, dw);
            let s2 = sym(&u.cross(w), w);
            for n in 0..6 {
                block[4 + n] = s1[n] + s2[n];
            }
        }
    }
}

/// Which friction columns each joint gets, after the rigid-body ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionColumns {
    /// Viscous: `dq` (its parameter N m s/rad).
    pub viscous: bool,
    /// Coulomb: `tanh(dq / v_eps)` (its parameter N m).
    pub coulomb: bool,
    /// Offset: `1` (its parameter N m): a torque-sensor or drive offset.
    pub offset: bool,
    /// `v_eps` of the Coulomb column, rad/s (as [`JointFriction::smoothing_velocity_rad_s`];
    /// zero selects the discontinuous `sign(dq)`).
    pub coulomb_smoothing_rad_s: f64,
}

impl FrictionColumns {
    /// No friction columns: the rigid body alone.
    pub const NONE: FrictionColumns = FrictionColumns {
        viscous: false,
        coulomb: false,
        offset: false,
        coulomb_smoothing_rad_s: 0.0,
    };

    /// Viscous and smoothed Coulomb columns, no offset, with smoothing `v_eps` (rad/s).
    pub fn viscous_coulomb(coulomb_smoothing_rad_s: f64) -> FrictionColumns {
        FrictionColumns {
            viscous: true,
            coulomb: true,
            offset: false,
            coulomb_smoothing_rad_s,
        }
    }

    /// Columns per joint.
    pub fn per_joint(&self) -> usize {
        usize::from(self.viscous) + usize::from(self.coulomb) + usize::from(self.offset)
    }

    /// The columns of one joint at velocity `dq_rad_s` into `out[..per_joint()]`.
    pub fn row_into(&self, dq_rad_s: f64, out: &mut [f64]) {
        let mut n = 0;
        if self.viscous {
            out[n] = dq_rad_s;
            n += 1;
        }
        if self.coulomb {
            // The same direction law as JointFriction::torque_nm.
            let direction = JointFriction {
                coulomb_nm: 1.0,
                smoothing_velocity_rad_s: self.coulomb_smoothing_rad_s,
                ..JointFriction::NONE
            };
            out[n] = direction.torque_nm(dq_rad_s);
            n += 1;
        }
        if self.offset {
            out[n] = 1.0;
        }
    }

    /// The parameters of these columns for `friction`: its viscous and Coulomb levels, and
    /// a zero offset (the Stribeck excess has no column).
    fn parameters(&self, friction: &JointFriction) -> impl Iterator<Item = f64> {
        [
            (self.viscous, friction.viscous_nm_s_per_rad),
            (self.coulomb, friction.coulomb_nm),
            (self.offset, 0.0),
        ]
        .into_iter()
        .filter_map(|(on, value)| on.then_some(value))
    }

    /// Names of one joint's columns (`FV`, `FC`, `OF`), without the joint's index.
    fn names(&self) -> impl Iterator<Item = &'static str> {
        [
            (self.viscous, "FV"),
            (self.coulomb, "FC"),
            (self.offset, "OF"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
    }
}

/// The regressor of a chain with its friction columns: `joints x columns`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Regressor {
    chain: AnyChain,
    friction: FrictionColumns,
}

impl Regressor {
    /// The regressor of `chain` (only its kinematics, base and gravity matter: `Y` does
    /// not depend on the inertial parameters) with `friction` columns.
    pub fn new(chain: AnyChain, friction: FrictionColumns) -> Regressor {
        Regressor { chain, friction }
    }

    /// The chain.
    pub fn chain(&self) -> &AnyChain {
        &self.chain
    }

    /// The friction columns.
    pub fn friction(&self) -> &FrictionColumns {
        &self.friction
    }

    /// Number of joints (rows per sample).
    pub fn joints(&self) -> usize {
        self.chain.len()
    }

    /// Number of standard parameters: `10 N` rigid-body ones, then the friction columns.
    pub fn columns(&self) -> usize {
        self.joints() * (LINK_PARAMETERS + self.friction.per_joint())
    }

    /// Names of the standard parameters in column order (`M1`, `MX1`, ..., `ZZ5`, `FV1`,
    /// `FC1`, ...; indices 1-based, base outwards).
    pub fn parameter_names(&self) -> Vec<String> {
        let n = self.joints();
        let mut names: Vec<String> = (1..=n)
            .flat_map(|i| LINK_PARAMETER_NAMES.iter().map(move |p| format!("{p}{i}")))
            .collect();
        for j in 1..=n {
            names.extend(self.friction.names().map(|p| format!("{p}{j}")));
        }
        names
    }

    /// The standard parameter vector of the chain (its links' inertial parameters) with
    /// the friction parameters of `friction` (one per joint; missing ones count as none).
    pub fn standard_parameters(&self, friction: &[JointFriction]) -> Vec<f64> {
        let mut phi = standard_parameters(&self.chain);
        for j in 0..self.joints() {
            let f = friction.get(j).copied().unwrap_or(JointFriction::NONE);
            phi.extend(self.friction.parameters(&f));
        }
        phi
    }

    /// `Y(q, dq, ddq)` with friction columns into `out` (`joints x columns`, row-major).
    /// `q` rad, `dq` rad/s, `ddq` rad/s^2, each at least [`joints`](Self::joints) long.
    /// Does not allocate.
    pub fn standard_into(&self, q: &[f64], dq: &[f64], ddq: &[f64], out: &mut [f64]) {
        let stride = self.columns();
        with_chain!(&self.chain, c => rigid_body_regressor(
            c,
            &JointVector::from_fn(|i, _| q[i]),
            &JointVector::from_fn(|i, _| dq[i]),
            &JointVector::from_fn(|i, _| ddq[i]),
            out,
            stride,
        ));
        let n = self.joints();
        let per_joint = self.friction.per_joint();
        for j in 0..n {
            let row = &mut out[j * stride + LINK_PARAMETERS * n..(j + 1) * stride];
            row.fill(0.0);
            self.friction
                .row_into(dq[j], &mut row[j * per_joint..(j + 1) * per_joint]);
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Rotation3};

    use super::*;
    use crate::mdh::MdhJoint;
    use crate::split_mix::SplitMix64;

    /// A chain of `N` links with random MDH rows, random physical inertial parameters and a
    /// tilted base; joint 1 prismatic when `prismatic`.
    fn random_chain<const N: usize>(rng: &mut SplitMix64, prismatic: bool) -> RigidChain<N> {
        let links = core::array::from_fn(|i| {
            let mut u = |lo, hi| rng.uniform(lo, hi);
            // A positive-definite inertia: R diag R^T with random principal moments.
            let rot = Rotation3::from_euler_angles(u(-3.0, 3.0), u(-3.0, 3.0), u(-3.0, 3.0));
            let principal = Matrix3::from_diagonal(&Vector3::new(
                u(0.001, 0.05),
                u(0.001, 0.05),
                u(0.001, 0.05),
            ));
            Link {
                joint: MdhJoint {
                    alpha_rad: u(-3.0, 3.0),
                    a_m: u(-0.3, 0.3),
                    d_m: u(-0.3, 0.3),
                    theta_offset_rad: u(-3.0, 3.0),
                    revolute: !(prismatic && i == 1),
                },
                mass_kg: u(0.2, 3.0),
                com_m: Vector3::new(u(-0.2, 0.2), u(-0.2, 0.2), u(-0.2, 0.2)),
                inertia_com_kg_m2: rot.matrix() * principal * rot.matrix().transpose(),
            }
        });
        let base = Rotation3::from_euler_angles(0.3, -0.2, 0.5).into_inner();
        RigidChain::new(links, base, Vector3::new(0.0, 0.0, -9.81))
    }

    /// `max |Y phi - RNEA|` over `samples` random states of a random chain, N m.
    fn worst_mismatch<const N: usize>(seed: u64, prismatic: bool, samples: usize) -> f64 {
        let mut rng = SplitMix64::new(seed);
        let chain = random_chain::<N>(&mut rng, prismatic);
        let phi = chain_parameters(&chain);
        let mut y = vec![f64::NAN; N * LINK_PARAMETERS * N];
        let mut worst: f64 = 0.0;
        for _ in 0..samples {
            let mut vector = |a: f64| JointVector::<N>::from_fn(|_, _| rng.uniform(-a, a));
            let (q, dq, ddq) = (vector(3.0), vector(2.0), vector(5.0));
            rigid_body_regressor(&chain, &q, &dq, &ddq, &mut y, LINK_PARAMETERS * N);
            let tau = chain.inverse_dynamics(&q, &dq, &ddq);
            for j in 0..N {
                let row = &y[j * LINK_PARAMETERS * N..(j + 1) * LINK_PARAMETERS * N];
                let predicted: f64 = row.iter().zip(&phi).map(|(a, b)| a * b).sum();
                worst = worst.max((predicted - tau[j]).abs());
            }
        }
        worst
    }

    #[test]
    fn y_phi_is_the_newton_euler_torque() {
        for seed in 1..=5 {
            let one = worst_mismatch::<1>(seed, false, 50);
            let three = worst_mismatch::<3>(seed, false, 50);
            let three_prismatic = worst_mismatch::<3>(seed, true, 50);
            let five = worst_mismatch::<5>(seed, false, 50);
            let seven = worst_mismatch::<7>(seed, false, 20);
            for (name, worst) in [
                ("1", one),
                ("3", three),
                ("3 with a prismatic joint", three_prismatic),
                ("5", five),
                ("7", seven),
            ] {
                assert!(worst < 1e-9, "{name} links, seed {seed}: {worst:e} N m");
            }
        }
    }

    #[test]
    fn pendulum_regressor_by_hand() {
        // One link about a horizontal axis: frame 0 is the base turned +90 deg about x, so
        // z0 = -y_base and y0 = z_base (up). With the centre of mass at (cx, cy) the height
        // is cx sin q + cy cos q, so tau = ZZ ddq + g (MX cos q - MY sin q).
        let base = Rotation3::from_axis_angle(&Vector3::x_axis(), core::f64::consts::FRAC_PI_2);
        let link = Link {
            joint: MdhJoint::revolute_deg_mm(0.0, 0.0, 0.0, 0.0),
            mass_kg: 2.0,
            com_m: Vector3::new(0.3, 0.0, 0.0),
            inertia_com_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)),
        };
        let g = 9.81;
        let chain = RigidChain::new([link], base.into_inner(), Vector3::new(0.0, 0.0, -g));
        // phi: ZZ about the axis = 0.03 + 2 * 0.3^2 = 0.21 kg m^2, MX = 0.6 kg m.
        let phi = chain_parameters(&chain);
        assert!((phi[9] - 0.21).abs() < 1e-15 && (phi[1] - 0.6).abs() < 1e-15);
        let (q, dq, ddq) = (0.5_f64, 1.5, -2.0);
        let mut y = [f64::NAN; 10];
        rigid_body_regressor(
            &chain,
            &JointVector::from([q]),
            &JointVector::from([dq]),
            &JointVector::from([ddq]),
            &mut y,
            10,
        );
        let expected = [
            0.0,
            g * q.cos(),
            -g * q.sin(),
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            ddq,
        ];
        for (k, (a, b)) in y.iter().zip(expected).enumerate() {
            assert!((a - b).abs() < 1e-12, "column {k}: {a} vs {b}");
        }
        // tau = 0.21 (-2) + 9.81 * 0.6 cos 0.5 = -0.42 + 5.165451 = 4.745451 N m.
        let tau = chain.inverse_dynamics(
            &JointVector::from([q]),
            &JointVector::from([dq]),
            &JointVector::from([ddq]),
        );
        assert!((tau[0] - 4.745_451).abs() < 1e-6, "{}", tau[0]);
    }

    #[test]
    fn friction_columns_and_names() {
        let mut rng = SplitMix64::new(3);
        let chain = random_chain::<2>(&mut rng, false);
        let friction = FrictionColumns {
            offset: true,
            ..FrictionColumns::viscous_coulomb(0.01)
        };
        let any = AnyChain::new(&chain.links, &chain.base_rotation, &chain.gravity_m_s2).unwrap();
        let regressor = Regressor::new(any, friction);
        assert_eq!(regressor.columns(), 2 * 10 + 2 * 3);
        let names = regressor.parameter_names();
        assert_eq!(names[0], "M1");
        assert_eq!(names[19], "ZZ2");
        assert_eq!(&names[20..], ["FV1", "FC1", "OF1", "FV2", "FC2", "OF2"]);

        let (q, dq, ddq) = ([0.2, -0.4], [0.5, -0.02], [1.0, 2.0]);
        let mut y = vec![f64::NAN; 2 * 26];
        regressor.standard_into(&q, &dq, &ddq, &mut y);
        // Joint 2's friction columns on row 2 only: dq, tanh(-0.02 / 0.01), 1.
        assert_eq!(&y[20..26], [0.5, (50.0f64).tanh(), 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(&y[26 + 20..], [0.0, 0.0, 0.0, -0.02, (-2.0f64).tanh(), 1.0]);

        // With friction parameters, Y phi adds b dq + F_c tanh(dq / v_eps) to the RNEA.
        let f = JointFriction {
            viscous_nm_s_per_rad: 0.3,
            coulomb_nm: 0.5,
            static_nm: 0.5,
            smoothing_velocity_rad_s: 0.01,
            stribeck_velocity_rad_s: 0.0,
        };
        let phi = regressor.standard_parameters(&[f, f]);
        let tau = chain.inverse_dynamics(
            &JointVector::from(q),
            &JointVector::from(dq),
            &JointVector::from(ddq),
        );
        for j in 0..2 {
            let predicted: f64 = y[j * 26..(j + 1) * 26]
                .iter()
                .zip(&phi)
                .map(|(a, b)| a * b)
                .sum();
            let expected = tau[j] + f.torque_nm(dq[j]);
            assert!((predicted - expected).abs() < 1e-12, "joint {j}");
        }
    }
}

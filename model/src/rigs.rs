//! Rigid-body models of the papers' rigs as [`RigidChain`] constructors, with cited values.
//!
//! Where a paper gives a value it is cited by file and table/equation; every other value is a
//! choice, marked "chosen" and argued in a comment.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::chain::{Link, RigidChain};
use crate::mdh::MdhJoint;

/// Gravity used by the rig models, m/s^2 (the papers do not state theirs; chosen).
pub const RIG_GRAVITY_M_S2: f64 = 9.81;

/// Thigh length `l_1`, m: `002_c170167d71e28068.txt` Table 1.
pub const BK_GAIT_L1_M: f64 = 0.4;
/// Thigh mass `m_1`, kg: `002_c170167d71e28068.txt` Table 1.
pub const BK_GAIT_M1_KG: f64 = 3.0;
/// Shank length `l_2`, m: `002_c170167d71e28068.txt` Table 1.
pub const BK_GAIT_L2_M: f64 = 0.38;
/// Shank mass `m_2`, kg: `002_c170167d71e28068.txt` Table 1.
pub const BK_GAIT_M2_KG: f64 = 2.2;
/// Hip-to-thigh-COM distance `l_c1`, m. Not in `002_c170167d71e28068.txt` (Table 1 lists
/// lengths and masses only); chosen as `l_1 / 2`, a uniform brace.
pub const BK_GAIT_LC1_M: f64 = 0.5 * BK_GAIT_L1_M;
/// Knee-to-shank-COM distance `l_c2`, m. Not in `002_c170167d71e28068.txt`; chosen as
/// `l_2 / 2`, a uniform brace.
pub const BK_GAIT_LC2_M: f64 = 0.5 * BK_GAIT_L2_M;

/// The 2-DOF hip/knee BK-Gait orthosis of `002_c170167d71e28068.txt` as a planar chain, with
/// the point masses that the paper's closed form eq. (1) assumes (its `H(q)` has no link
/// inertia about the centre of mass).
///
/// Frames: both joint axes along base `z`; `q_1` (hip) is the thigh's angle from the base `x`
/// axis, `q_2` (knee) the shank's angle from the thigh; gravity is `-9.81` along base `y`, so
/// `G_1 ~ cos(q_1)` as in eq. (1) (where `q_1 = -pi/2` is the leg hanging straight down).
pub fn bk_gait_leg_point_mass() -> RigidChain<2> {
    bk_gait_leg_with_inertia(0.0, 0.0)
}

/// The BK-Gait leg of [`bk_gait_leg_point_mass`] with slender-rod inertias about each centre
/// of mass, `I_zz = m l^2 / 12` (thigh 0.0400 kg m^2, shank 0.0265 kg m^2). The paper gives
/// no inertia; the rod value is chosen as the plausible one for a uniform aluminium brace.
pub fn bk_gait_leg() -> RigidChain<2> {
    bk_gait_leg_with_inertia(
        BK_GAIT_M1_KG * BK_GAIT_L1_M * BK_GAIT_L1_M / 12.0,
        BK_GAIT_M2_KG * BK_GAIT_L2_M * BK_GAIT_L2_M / 12.0,
    )
}

/// The BK-Gait leg with in-plane inertias `izz1`, `izz2` (kg m^2) about the centres of mass.
/// The out-of-plane moments (`I_xx`, `I_yy`) are `I_zz` about the rod's cross axis and a
/// thin-rod 0 about its own axis; they do not enter the planar dynamics.
pub fn bk_gait_leg_with_inertia(izz1_kg_m2: f64, izz2_kg_m2: f64) -> RigidChain<2> {
    let rod = |izz: f64| Matrix3::from_diagonal(&Vector3::new(0.0, izz, izz));
    let hip = MdhJoint {
        alpha_rad: 0.0,
        a_m: 0.0,
        d_m: 0.0,
        theta_offset_rad: 0.0,
        revolute: true,
    };
    let knee = MdhJoint {
        a_m: BK_GAIT_L1_M,
        ..hip
    };
    RigidChain::new(
        [
            Link {
                joint: hip,
                mass_kg: BK_GAIT_M1_KG,
                com_m: Vector3::new(BK_GAIT_LC1_M, 0.0, 0.0),
                inertia_com_kg_m2: rod(izz1_kg_m2),
            },
            Link {
                joint: knee,
                mass_kg: BK_GAIT_M2_KG,
                com_m: Vector3::new(BK_GAIT_LC2_M, 0.0, 0.0),
                inertia_com_kg_m2: rod(izz2_kg_m2),
            },
        ],
        Matrix3::identity(),
        Vector3::new(0.0, -RIG_GRAVITY_M_S2, 0.0),
    )
}

/// The MDH rows of the 5-DOF upper-limb exoskeleton, `001_39357a64c1087311.txt` Table 1
/// (row `i`: `alpha_{i-1}` deg, `a_{i-1}` mm, `d_i` mm, offset of `theta_i` deg).
pub fn arm_5dof_joints() -> [MdhJoint; 5] {
    [
        MdhJoint::revolute_deg_mm(90.0, 0.0, 0.0, -19.14712),
        MdhJoint::revolute_deg_mm(-60.0, 0.0, 0.0, 70.5288),
        MdhJoint::revolute_deg_mm(60.0, 0.0, 102.74, -109.4712),
        MdhJoint::revolute_deg_mm(0.0, 270.0, 0.0, 90.0),
        MdhJoint::revolute_deg_mm(-90.0, 0.0, -195.0, 0.0),
    ]
}

/// Rotation of MDH frame 0 in the base frame of the 5-DOF arm: row `s` of
/// `001_39357a64c1087311.txt` Table 1, `Rot_z(30 deg)` (the `Z_gamma` of eq. (1)).
pub fn arm_5dof_base_rotation() -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians()).into_inner()
}

/// The 5-DOF upper-limb exoskeleton of `001_39357a64c1087311.txt`: kinematics from Table 1,
/// base rotation from its row `s`.
///
/// The paper identifies only base parameters (eq. 5-6) and publishes no masses or inertias,
/// so all inertial values are chosen for a plausible upper-limb exoskeleton (aluminium links
/// with one servo drive and torque sensor each, ~7 kg in all), and gravity (not stated) is
/// chosen as `-9.81` along base `z`:
///
/// | link | mass kg | COM in link frame, m | inertia about COM (diag), kg m^2 | reasoning |
/// |---|---|---|---|---|
/// | 1 | 1.8 | (0, 0.04, 0.02) | (0.004, 0.005, 0.003), `I_xy` -0.0005 | shoulder drive 1 with bracket |
/// | 2 | 1.6 | (0, -0.0445, 0.0257) | (0.003, 0.0025, 0.003) | drive 2, COM half way to frame 3 (`d_3` = 102.74 mm at `alpha_2` = 60 deg) |
/// | 3 | 2.2 | (0.135, 0, 0.01) | (0.002, 0.0134, 0.0134) | upper arm (`a_3` = 270 mm) with elbow drive; rod `m l^2/12` |
/// | 4 | 1.2 | (0, -0.0975, 0) | (0.0038, 0.0008, 0.0038) | forearm; frame 5's origin is at `y_4` = -0.195 m (`d_5` = -195 mm, `alpha_4` = -90 deg); rod |
/// | 5 | 0.5 | (0, 0, 0.03) | (0.0006, 0.0006, 0.0004) | wrist drive and handle (the paper leaves it out of its model as light) |
pub fn arm_5dof() -> RigidChain<5> {
    let j = arm_5dof_joints();
    let diag = |x: f64, y: f64, z: f64| Matrix3::from_diagonal(&Vector3::new(x, y, z));
    let mut inertia1 = diag(0.004, 0.005, 0.003);
    inertia1[(0, 1)] = -0.0005;
    inertia1[(1, 0)] = -0.0005;
    RigidChain::new(
        [
            Link {
                joint: j[0],
                mass_kg: 1.8,
                com_m: Vector3::new(0.0, 0.04, 0.02),
                inertia_com_kg_m2: inertia1,
            },
            Link {
                joint: j[1],
                mass_kg: 1.6,
                com_m: Vector3::new(0.0, -0.0445, 0.0257),
                inertia_com_kg_m2: diag(0.003, 0.0025, 0.003),
            },
            Link {
                joint: j[2],
                mass_kg: 2.2,
                com_m: Vector3::new(0.135, 0.0, 0.01),
                inertia_com_kg_m2: diag(0.002, 0.0134, 0.0134),
            },
            Link {
                joint: j[3],
                mass_kg: 1.2,
                com_m: Vector3::new(0.0, -0.0975, 0.0),
                inertia_com_kg_m2: diag(0.0038, 0.0008, 0.0038),
            },
            Link {
                joint: j[4],
                mass_kg: 0.5,
                com_m: Vector3::new(0.0, 0.0, 0.03),
                inertia_com_kg_m2: diag(0.0006, 0.0006, 0.0004),
            },
        ],
        arm_5dof_base_rotation(),
        Vector3::new(0.0, 0.0, -RIG_GRAVITY_M_S2),
    )
}

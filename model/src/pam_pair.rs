//! Lengths, levers and torque of an antagonistic muscle pair on a disk,
//! 002_c170167d71e28068.txt Fig. 2 and eq. (5)-(9). The simulator moves its muscles with
//! these, and the laws turn the load cells' forces into the pair's torque with them.

use exo_rig::PairGeometry;

/// Which muscle of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Pulls towards `+q`: its `phi` falls as `q` grows.
    Flexor,
    /// Pulls towards `-q`, the flexor's mirror image about the neutral angle.
    Extensor,
}

impl Side {
    fn sign(self) -> f64 {
        match self {
            Side::Flexor => 1.0,
            Side::Extensor => -1.0,
        }
    }
}

/// Length of `side`'s muscle along its line of pull at joint angle `q_rad`, m, and its
/// signed lever: the joint torque per newton of pull, m, positive towards `+q`.
pub fn length_and_lever(geometry: &PairGeometry, side: Side, q_rad: f64) -> (f64, f64) {
    let (big_r, r) = (geometry.disk_radius_m, geometry.anchor_distance_m);
    let sign = side.sign();
    // eq. (5): phi = pi - alpha - gamma - theta (mirrored for the extensor), with theta
    // measured from the pair's neutral angle.
    let theta = q_rad - geometry.neutral_rad;
    let phi = core::f64::consts::PI - geometry.alpha_rad - geometry.gamma_rad - sign * theta;
    // eq. (6): the muscle spans the anchor and the point on the disk.
    let length = (big_r * big_r + r * r - 2.0 * big_r * r * phi.cos()).sqrt();
    // eq. (8)-(9): R sin(beta) is the perpendicular distance of the line of pull from the
    // centre, r R sin(phi) / L (the triangle's area twice), which keeps its sign when phi
    // passes through 0 where arccos would not.
    let lever = r * big_r * phi.sin() / length.max(1e-9);
    (length, sign * lever)
}

/// The pair's torque on the joint from the muscles' pulls `[flexor, extensor]` (N) at
/// `q_rad`, N m in `+q`: eq. (9), `(F_1 sin beta_1 - F_2 sin beta_2) R`.
pub fn torque_nm(geometry: &PairGeometry, forces_n: [f64; 2], q_rad: f64) -> f64 {
    let (_, flexor) = length_and_lever(geometry, Side::Flexor, q_rad);
    let (_, extensor) = length_and_lever(geometry, Side::Extensor, q_rad);
    forces_n[0] * flexor + forces_n[1] * extensor
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hip of config/rigs/gait-2dof-pam.toml: R 30 mm, r 350 mm, alpha + gamma = 90 deg.
    const HIP: PairGeometry = PairGeometry {
        disk_radius_m: 0.030,
        anchor_distance_m: 0.350,
        alpha_rad: core::f64::consts::FRAC_PI_4,
        gamma_rad: core::f64::consts::FRAC_PI_4,
        neutral_rad: 0.0,
    };

    #[test]
    fn levers_by_hand_at_neutral_and_off_it() {
        // q = 0: phi = 90 deg, L = sqrt(0.03^2 + 0.35^2) = 0.351283 m,
        // lever = 0.35 * 0.03 / 0.351283 = 0.0298904 m.
        let (l, lever) = length_and_lever(&HIP, Side::Flexor, 0.0);
        assert!((l - 0.351_283).abs() < 1e-6, "{l}");
        assert!((lever - 0.029_890_4).abs() < 1e-7, "{lever}");
        let (_, extensor) = length_and_lever(&HIP, Side::Extensor, 0.0);
        assert!((extensor + 0.029_890_4).abs() < 1e-7);
        // q = 30 deg: the flexor's phi = 60 deg, L^2 = 0.0009 + 0.1225 - 2 0.03 0.35 0.5
        // = 0.1129, L = 0.336006 m; lever = 0.0105 sin 60 / L = 0.0270628 m.
        let (l, lever) = length_and_lever(&HIP, Side::Flexor, 30f64.to_radians());
        assert!((l - 0.336_006).abs() < 1e-6, "{l}");
        assert!((lever - 0.027_062_8).abs() < 1e-7, "{lever}");
    }

    #[test]
    fn the_lever_is_the_rate_at_which_the_muscle_shortens() {
        // Virtual work: a muscle that pulls towards +q shortens as q grows, -dL/dq = lever.
        for side in [Side::Flexor, Side::Extensor] {
            for q_deg in [-40.0, -10.0, 0.0, 25.0, 60.0] {
                let q = f64::to_radians(q_deg);
                let h = 1e-6;
                let (plus, _) = length_and_lever(&HIP, side, q + h);
                let (minus, _) = length_and_lever(&HIP, side, q - h);
                let (_, lever) = length_and_lever(&HIP, side, q);
                assert!(
                    ((minus - plus) / (2.0 * h) - lever).abs() < 1e-7,
                    "{side:?} {q_deg}"
                );
            }
        }
    }

    #[test]
    fn equal_pulls_cancel_at_neutral_and_a_difference_turns_the_joint() {
        assert!(torque_nm(&HIP, [400.0, 400.0], 0.0).abs() < 1e-12);
        // 100 N more on the flexor: 100 * 0.0298904 = 2.98904 N m towards +q.
        let t = torque_nm(&HIP, [500.0, 400.0], 0.0);
        assert!((t - 2.989_04).abs() < 1e-5, "{t}");
    }
}

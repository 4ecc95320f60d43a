#![doc = r#"
Physics models of the exoskeleton rig: pure functions of state and parameters, in SI units.

Nothing here reads a clock or a file, starts a thread or allocates in a force or torque
function, so the same models serve the simulator (`exo-sim`), the controllers and offline
identification.

- [`pam`]: static force of a McKibben pneumatic artificial muscle
  ([`TonduLopezMuscle`], Tondu & Lopez, IEEE Control Systems 2000).
- [`link`]: one rigid link about a horizontal joint axis with gravity, a return spring and
  friction ([`RigidLink`]).
- [`pam_pair`]: an antagonistic pair's lengths, levers and torque (002 eq. 5-9).
- [`lm`]: Levenberg-Marquardt, the one nonlinear least-squares solver.
- [`torque_net`]: 002's 3-4-1 joint-torque network and its training.
- [`residual`]: whiteness tests of a residual (autocorrelation, Ljung-Box, Newey-West).
- [`regressor`]: the joint-torque regressor linear in the standard inertial parameters
  (001 eq. 5), with friction columns.
- [`base_params`]: base parameters by pivoted QR and their weighted least squares
  (001 eq. 6, 11), on [`triangular`]'s streaming QR of [`motion`] samples.
- [`excitation`]: finite Fourier excitation trajectories of minimal condition number
  (001 eq. 8-10).
- [`zero_phase`]: zero-phase low-pass and differentiation of recorded signals.

Sign convention: joint angle `q` (rad) and velocity `dq` (rad/s) are positive in flexion, the
direction a muscle pulls; every torque a function here returns is named for whether it drives
`+q` or resists it.
"#]

pub mod any_chain;
pub mod base_params;
pub mod chain;
pub mod diagnosis;
pub mod excitation;
pub mod friction;
pub mod hysteresis;
pub mod integrate;
pub mod kinematics;
pub mod link;
pub mod lm;
pub mod mdh;
pub mod motion;
pub mod pam;
pub mod pam_pair;
pub mod regressor;
pub mod residual;
pub mod rigs;
mod split_mix;
pub mod tanh;
pub mod torque_net;
pub mod triangular;
pub mod zero_phase;

pub use link::RigidLink;
pub use pam::TonduLopezMuscle;

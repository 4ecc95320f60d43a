//! The PD family of 004_1d319cf167602594.txt sec. 3, in joint torque on the rig's declared
//! model (`[model]`):
//!
//! | mode                  | law                                                   | 004        |
//! |-----------------------|-------------------------------------------------------|------------|
//! | `pd`                  | `tau = Kp e + Kd de`                                  | eq. (8)    |
//! | `pd-gravity`          | `+ g0(q)`, the model's gravity at the measured pose   | eq. (9)    |
//! | `pd-robust`           | `+ M(q) tau_RB`, a robust compensator                 | eq. (10-11)|
//! | `pd-adaptive-gravity` | `+ Phi_g(q_d) phi_hat + g0(q_d)`, `phi_hat` estimated | eq. (12-13)|
//!
//! `e = q_d - q` and `de = dq_d - dq` (rad, rad/s), with `dq` the daemon's filtered encoder
//! velocity ([`crate::JointState::dq_rad_s`]) and `dq_d` the reference's own. Torques are
//! N m in `+q`. `Kp`, `Kd` are diagonal, per joint, from `[joints.pd]`.
//!
//! # The model
//!
//! The laws use the rig's declared model only, never `[sim]`: its chain (links as in a
//! `[sim.chain]` rig) gives `g0(q)` and `M(q)`, **without** the payload, whose mass the laws
//! do not know. 004's PD + gravity reads the load's mass from a load cell (sec. 3.2, 5.2); the
//! rigs here have none, so `pd-gravity` compensates the known links only and the load is a
//! disturbance to it, as it is to `pd` and `pd-robust`. Only `pd-adaptive-gravity` learns it.
//!
//! # Torque to effort
//!
//! Each joint's actuator is modelled as `torque = passive(q) + k(q) effort` and inverted:
//! `effort = (tau - passive) / k`, clamped to the actuator's range. Without an
//! `actuator_map`, `passive = 0` and `k = torque_per_effort` (its neutral-pose value). With
//! one, both are interpolated at the **reference** angle `q_d`: the passive torque is then a
//! feed-forward, and the actuator's own stiffness about `q_d` stays in the loop. Evaluated at
//! the measured angle, the compensation would cancel that stiffness through the valves' lag:
//! a pair of stiffness `K` behind a lag `T` then feeds back about `-K T dq`, negative damping
//! of the size of the PD's `Kd` on the lift rig (136 N m/rad x 70 ms = 9.5 N m s/rad at its
//! hip, `Kd` 10.2; tried: `pd`'s knee then oscillates into its limit in the lifting task of
//! daemon/tests/scenario_004.rs).
//!
//! # Robust compensator (eq. 10-11)
//!
//! Per joint, with `u = M(q)^-1 tau` the command in joint acceleration and `a = a_N`:
//!
//! ```text
//! dz1 = -g z1 - g^2 e1 + a u
//! dz2 = -g z2 + z1 + 2 g e1
//! tau_RB = g^2 (z2 - e1) / a
//! ```
//!
//! In Laplace terms `z2 - e1 = (a u - s^2 e1) / (s + g)^2`: with `s^2 e1 = u + delta` (the
//! model's acceleration and everything it leaves out, `delta`), `tau_RB = -g^2 / (s + g)^2
//! delta` for `a = 1`, a second-order low-pass estimate of `delta` subtracted from the command.
//! For that `s^2 e1` must have the sign of `u`, so `e1 = q - q_d` here (004 calls `e_i1` the
//! joint's error without a sign; with `e1 = q_d - q` the filter feeds `u` back positively).
//! `e1` includes `-ddq_d` in `delta`: the compensator also supplies the reference's
//! acceleration. The law is `tau = Kp e + Kd de + M(q) tau_RB`: 004 writes
//! `tau = M (tau_RB + tau_N)` with `tau_N` the PD in acceleration; with
//! `tau_N = M^-1 (Kp e + Kd de)` the four laws share one PD in N m, so that they differ in
//! their compensators only.
//!
//! `u` is the torque the clamped effort delivers (no windup at a limit), by the actuator
//! model at the **measured** angle: the actuator's own stiffness then belongs to the input,
//! not to `delta`. Evaluated at `q_d`, the compensator would take the pair's spring about
//! `q_d` for a disturbance and cancel it below `g`, leaving the PD alone on the bare inertia
//! behind the valves' lag, which the lift rig's gains do not stabilise (measured: a 3-5 Hz
//! oscillation of the hip and ankle once the braid's hysteresis is switched off).
//!
//! `a_N`: for `a > 1`, `tau_RB = F (1 - 1/a) u - F delta / a` with `F = g^2 / (s + g)^2`; below
//! `g` the loop then multiplies the PD by `a` (004's "large" `a_N`). With the declared `M`,
//! `a = 1` is the nominal input gain, the default. `g`: above `g`, `tau_RB` tends to
//! `-g^2 e1 / a`, a stiffness `M g^2` acting through the valves' lag; it must stay well below
//! the PD's own, so `g` well below `sqrt(Kp_j / M_jj)`. The default 3 rad/s is half of the
//! slowest of these on the lift rig (ankle 7.0, knee 7.6, hip 9.4 rad/s at the upright pose).
//!
//! # Adaptive desired gravity compensation (eq. 12-13)
//!
//! `Phi_g(q)` is the gravity torque of a 1 kg point mass at `[model.payload]`'s position,
//! `G(q)` of the chain with it minus without (exact: a point mass enters `G` linearly), so
//! `phi_hat` is the payload's mass in kg. `g0(q)` is the chain without it. The estimate is
//!
//! ```text
//! dphi_hat/dt = Gamma Phi_g(q_d)^T [ eps0 e / (1 + |e|) + de ]
//! ```
//!
//! Two departures from eq. (13) as printed, both as in Kelly's law the paper cites ([13]):
//! `Phi_g(q_d)` is inside the integral (outside, a constant integral would move `phi_hat`
//! with the reference; for 004's regulation the two agree), and the velocity term is `+de`:
//! Kelly's regulation law integrates `-dq`, which is `+de` for a constant `q_d`, while `-de`
//! would add the negative stiffness `-Phi Gamma Phi^T` to the PD. The `de` part is summed as
//! `Phi^T (e_k - e_{k-1})`, exact and free of the velocity's noise. `phi_hat` is kept in
//! `[0, 100]` kg (a projection; the rig file's payload range).
//!
//! Defaults: `epsilon_0 = 1/s`, below `min_j Kd_j / M_jj` (2.9/s at the lift rig's ankle), the
//! scale of Kelly's bound on `epsilon_0`; `Gamma = 1 kg^2/(N m rad)`, whose proportional part
//! `Gamma Phi Phi^T` adds ~21 N m/rad at 70 deg of hip flexion on the lift rig (`Phi_j` ~
//! -4.6 N m/kg on every joint), a fifth of the hip's `Kp`; the regulation's estimate then
//! settles with a time constant of ~5 s there.
//!
//! The estimate survives [`ControlLaw::reset`]: 004's two stages (sec. 4) are a regulation
//! that estimates the mass, then tracking that starts from that estimate. It is the
//! parameter `payload_estimate_kg`, readable and writable (to start from a value found
//! earlier, as 004 sec. 5.4 does with 0.95 kg), and [`PdLaw::payload_estimate_kg`].
//!
//! # Bumpless transfer
//!
//! The PD has no state to preload. On reset, `pd`, `pd-gravity` and `pd-adaptive-gravity`
//! add the difference between the effort applied and their own as an offset that decays with
//! a time constant of [`BUMPLESS_DECAY_S`]; `pd-robust` instead starts its filter where its
//! output is the applied torque (its `tau_RB` is an integrator-like state).

use exo_model::any_chain::{AnyChain, declared_chains};
use exo_rig::{
    ActuatorMapPoint, LawKind, MAX_JOINTS, PdAdaptiveSettings, PdGains, PdRobustSettings, Rig,
};

use crate::law::{ControlLaw, LawInput, LawOutput, ParamSpec};

/// Time constant of the offset that makes a reset bumpless, s: long against the valves'
/// ~70 ms so that the command moves smoothly, short against a lifting motion.
pub const BUMPLESS_DECAY_S: f64 = 0.5;

/// Largest payload estimate, kg (the rig file's range for a payload).
const PAYLOAD_MAX_KG: f64 = 100.0;

const GAIN_MAX: f64 = 1e6;

/// The gains every law of the family has.
const KP: ParamSpec = ParamSpec {
    name: "kp_nm_per_rad",
    unit: "N m/rad",
    min: 0.0,
    max: GAIN_MAX,
};
const KD: ParamSpec = ParamSpec {
    name: "kd_nm_s_per_rad",
    unit: "N m s/rad",
    min: 0.0,
    max: GAIN_MAX,
};

/// Parameters of `pd` and `pd-gravity`.
pub(crate) const PD_PARAMS: [ParamSpec; 2] = [KP, KD];

/// Parameters of `pd-robust`: per joint, as 004's `g_i` and `a_i^N`.
pub(crate) const PD_ROBUST_PARAMS: [ParamSpec; 4] = [
    KP,
    KD,
    ParamSpec {
        name: "filter_rad_s",
        unit: "rad/s",
        min: 1e-3,
        max: 1000.0,
    },
    ParamSpec {
        name: "a_n",
        unit: "",
        min: 1e-3,
        max: 1000.0,
    },
];

/// Parameters of `pd-adaptive-gravity`. `gamma`, `epsilon_0_per_s` and `payload_estimate_kg`
/// are law-wide: every joint shows the same value, and setting it on one sets it for all.
pub(crate) const PD_ADAPTIVE_PARAMS: [ParamSpec; 5] = [
    KP,
    KD,
    ParamSpec {
        name: "gamma",
        unit: "kg^2/(N m rad)",
        min: 0.0,
        max: 1e6,
    },
    ParamSpec {
        name: "epsilon_0_per_s",
        unit: "1/s",
        min: 0.0,
        max: 1000.0,
    },
    ParamSpec {
        name: "payload_estimate_kg",
        unit: "kg",
        min: 0.0,
        max: PAYLOAD_MAX_KG,
    },
];

type Vector = [f64; MAX_JOINTS];
type Matrix = [[f64; MAX_JOINTS]; MAX_JOINTS];

/// One joint's actuator as the model has it: `torque = passive(q) + k(q) effort`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ActuatorModel {
    /// The map, sorted by angle; empty: `passive = 0`, `k = torque_per_effort`.
    map: Vec<ActuatorMapPoint>,
    torque_per_effort: f64,
    effort_min: f64,
    effort_max: f64,
}

impl ActuatorModel {
    /// The actuator of `joint` as its `[[model.joints]]` entry `declared` has it.
    pub(crate) fn of(joint: &exo_rig::Joint, declared: &exo_rig::ModelJoint) -> ActuatorModel {
        let (effort_min, effort_max) = joint.actuator.effort_range();
        ActuatorModel {
            map: declared.actuator_map.clone(),
            torque_per_effort: declared.torque_per_effort,
            effort_min,
            effort_max,
        }
    }

    /// `(passive torque N m, torque per effort)` at `q_rad`: linear between the points, the
    /// end values beyond them.
    pub(crate) fn at(&self, q_rad: f64) -> (f64, f64) {
        let map = &self.map;
        let Some(first) = map.first() else {
            return (0.0, self.torque_per_effort);
        };
        let last = map[map.len() - 1];
        if q_rad.is_nan() {
            // No place on the map: NaN, which makes the law's output non-finite and its fault.
            return (f64::NAN, f64::NAN);
        }
        if q_rad <= first.q_rad {
            return (first.passive_nm, first.torque_per_effort);
        }
        if q_rad >= last.q_rad {
            return (last.passive_nm, last.torque_per_effort);
        }
        // The first point past `q_rad`: 1..len - 1, since `q_rad` is inside the map.
        let i = map.partition_point(|p| p.q_rad <= q_rad);
        let (a, b) = (map[i - 1], map[i]);
        let w = (q_rad - a.q_rad) / (b.q_rad - a.q_rad);
        (
            a.passive_nm + w * (b.passive_nm - a.passive_nm),
            a.torque_per_effort + w * (b.torque_per_effort - a.torque_per_effort),
        )
    }

    /// The effort that makes `torque_nm` at `q_rad`, unclamped.
    fn effort(&self, torque_nm: f64, q_rad: f64) -> f64 {
        let (passive, k) = self.at(q_rad);
        (torque_nm - passive) / k
    }

    /// The torque `effort` makes at `q_rad`.
    fn torque(&self, effort: f64, q_rad: f64) -> f64 {
        let (passive, k) = self.at(q_rad);
        passive + k * effort
    }

    fn clamp(&self, effort: f64) -> f64 {
        effort.clamp(self.effort_min, self.effort_max)
    }
}

/// The robust filter of one joint (eq. 11).
#[derive(Debug, Clone, Copy, PartialEq)]
struct RobustFilter {
    g: f64,
    a: f64,
    z1: f64,
    z2: f64,
    /// `e1` of the last step, for a change of `g` or `a` that keeps `tau_RB`.
    last_e1: f64,
}

impl RobustFilter {
    /// `tau_RB` for the joint's `e1 = q - q_d`, rad/s^2.
    fn output(&self, e1: f64) -> f64 {
        self.g * self.g * (self.z2 - e1) / self.a
    }

    /// Starts where `tau_RB = tau_rb` with `z1` at rest for the command `u`.
    fn start(&mut self, e1: f64, u: f64, tau_rb: f64) {
        let g = self.g;
        self.z1 = (self.a * u - g * g * e1) / g;
        self.z2 = e1 + self.a * tau_rb / (g * g);
        self.last_e1 = e1;
    }

    /// New `g` and `a`, with `tau_RB` and `z1`'s rest point kept.
    fn retune(&mut self, g: f64, a: f64) {
        let e1 = self.last_e1;
        let tau_rb = self.output(e1);
        let u = (self.g * self.z1 + self.g * self.g * e1) / self.a;
        (self.g, self.a) = (g, a);
        self.z1 = (a * u - g * g * e1) / g;
        self.z2 = e1 + a * tau_rb / (g * g);
    }

    /// One period of `dt_s` with the command `u` (rad/s^2) that was applied.
    fn advance(&mut self, e1: f64, u: f64, dt_s: f64) {
        let g = self.g;
        let dz1 = -g * self.z1 - g * g * e1 + self.a * u;
        let dz2 = -g * self.z2 + self.z1 + 2.0 * g * e1;
        self.z1 += dt_s * dz1;
        self.z2 += dt_s * dz2;
        self.last_e1 = e1;
    }
}

/// What `pd-adaptive-gravity` estimates (eq. 13).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Estimator {
    gamma: f64,
    epsilon_0: f64,
    estimate_kg: f64,
    previous_error: Vector,
}

/// The PD family on the rig's declared model; which law it is is fixed at construction.
#[derive(Debug, Clone)]
pub struct PdLaw {
    kind: LawKind,
    joint_count: usize,
    gains: [PdGains; MAX_JOINTS],
    actuators: Vec<ActuatorModel>,
    /// The declared chain without the payload.
    bare: AnyChain,
    /// The declared chain with 1 kg at the payload's position; `None` without a payload.
    unit_payload: Option<AnyChain>,
    robust: [RobustFilter; MAX_JOINTS],
    estimator: Estimator,
    /// Bumpless offset per joint, effort units, decaying.
    offset: Vector,
    /// The last mass matrix that factorised, for a pose where the model's does not.
    last_mass_matrix: Matrix,
    /// Where the first non-finite effort since the last reset was put ([`ControlLaw::fault`]):
    /// the first joint with a non-finite input, else the joint of that effort.
    fault_joint: Option<usize>,
}

impl PdLaw {
    /// Law `kind` (one of the PD family) for `rig`; `None` when the rig has no `[model]`.
    ///
    /// # Panics
    /// When `kind` is not of the PD family.
    pub fn new(kind: LawKind, rig: &Rig) -> Option<PdLaw> {
        assert!(kind.needs_model(), "{} is not a PD law", kind.name());
        let model = rig.model.as_ref()?;
        let actuators: Vec<ActuatorModel> = rig
            .joints
            .iter()
            .zip(&model.joints)
            .map(|(joint, m)| ActuatorModel::of(joint, m))
            .collect();
        let mut gains = [PdGains {
            kp_nm_per_rad: 0.0,
            kd_nm_s_per_rad: 0.0,
        }; MAX_JOINTS];
        for (j, joint) in rig.joints.iter().enumerate() {
            gains[j] = rig.pd.joints.get(j).copied().flatten().unwrap_or_else(|| {
                // The P and D parts of the joint's PID, in N m at the neutral pose.
                let k = model.joints[j].torque_per_effort;
                PdGains {
                    kp_nm_per_rad: joint.pid.kp * k,
                    kd_nm_s_per_rad: joint.pid.kd * k,
                }
            });
        }
        let PdRobustSettings { filter_rad_s, a_n } = rig.pd.robust;
        let PdAdaptiveSettings {
            gamma,
            epsilon_0_per_s,
        } = rig.pd.adaptive;
        let (bare, unit_payload) = declared_chains(model)?;
        Some(PdLaw {
            kind,
            joint_count: rig.joints.len().min(model.joints.len()),
            gains,
            actuators,
            bare,
            unit_payload,
            robust: [RobustFilter {
                g: filter_rad_s,
                a: a_n,
                z1: 0.0,
                z2: 0.0,
                last_e1: 0.0,
            }; MAX_JOINTS],
            estimator: Estimator {
                gamma,
                epsilon_0: epsilon_0_per_s,
                estimate_kg: model.payload.map_or(0.0, |p| p.mass_kg),
                previous_error: [0.0; MAX_JOINTS],
            },
            offset: [0.0; MAX_JOINTS],
            last_mass_matrix: identity(),
            fault_joint: None,
        })
    }

    /// The estimate `phi_hat` of the payload's mass, kg (`pd-adaptive-gravity`; the other
    /// laws keep the declared `mass_kg` and never use it).
    pub fn payload_estimate_kg(&self) -> f64 {
        self.estimator.estimate_kg
    }

    /// `Phi_g(q)`: the gravity torque of 1 kg at the payload's position, N m/kg; zero
    /// without a payload.
    fn payload_regressor(&self, q: &Vector, out: &mut Vector) {
        *out = [0.0; MAX_JOINTS];
        if let Some(unit) = &self.unit_payload {
            let mut bare = [0.0; MAX_JOINTS];
            unit.gravity_into(q, out);
            self.bare.gravity_into(q, &mut bare);
            for (o, b) in out.iter_mut().zip(&bare) {
                *o -= b;
            }
        }
    }

    /// `M(q)`, or the last one that factorised when this one does not.
    fn mass_matrix(&mut self, q: &Vector) -> Matrix {
        let mut m = [[0.0; MAX_JOINTS]; MAX_JOINTS];
        self.bare.mass_matrix_into(q, &mut m);
        if cholesky(&m, self.joint_count).is_some() {
            self.last_mass_matrix = m;
        }
        self.last_mass_matrix
    }

    /// The joint torque of the law now (without the bumpless offset), N m, with `phi` the
    /// payload regressor at this cycle's reference if already known. Updates no state but the
    /// remembered mass matrix.
    fn torque(&mut self, input: &LawInput, phi: Option<&Vector>, tau: &mut Vector) {
        let n = self.joint_count.min(input.joint_count);
        let q: Vector = core::array::from_fn(|j| input.state[j].q_rad);
        let q_d: Vector = core::array::from_fn(|j| input.reference[j].q_rad);
        for j in 0..n {
            let e = q_d[j] - q[j];
            let de = input.reference[j].dq_rad_s - input.state[j].dq_rad_s;
            tau[j] = self.gains[j].kp_nm_per_rad * e + self.gains[j].kd_nm_s_per_rad * de;
        }
        match self.kind {
            LawKind::PdGravity => {
                let mut g0 = [0.0; MAX_JOINTS];
                self.bare.gravity_into(&q, &mut g0);
                (0..n).for_each(|j| tau[j] += g0[j]);
            }
            LawKind::PdRobust => {
                let m = self.mass_matrix(&q);
                let tau_rb: Vector = core::array::from_fn(|j| self.robust[j].output(q[j] - q_d[j]));
                for j in 0..n {
                    tau[j] += (0..n).map(|k| m[j][k] * tau_rb[k]).sum::<f64>();
                }
            }
            LawKind::PdAdaptiveGravity => {
                let mut g0 = [0.0; MAX_JOINTS];
                self.bare.gravity_into(&q_d, &mut g0);
                let phi = phi.copied().unwrap_or_else(|| {
                    let mut phi = [0.0; MAX_JOINTS];
                    self.payload_regressor(&q_d, &mut phi);
                    phi
                });
                let estimate = self.estimator.estimate_kg;
                (0..n).for_each(|j| tau[j] += phi[j] * estimate + g0[j]);
            }
            _ => {}
        }
    }

    /// One step of eq. (13) with this cycle's error and `phi = Phi_g(q_d)`.
    fn update_estimate(&mut self, input: &LawInput, phi: &Vector) {
        let n = self.joint_count.min(input.joint_count);
        let e: Vector = core::array::from_fn(|j| {
            if j < n {
                input.reference[j].q_rad - input.state[j].q_rad
            } else {
                0.0
            }
        });
        let norm = e.iter().map(|x| x * x).sum::<f64>().sqrt();
        let est = &mut self.estimator;
        let scale = est.epsilon_0 / (1.0 + norm) * input.dt_s;
        let step: f64 = (0..n)
            .map(|j| phi[j] * (scale * e[j] + (e[j] - est.previous_error[j])))
            .sum();
        let next = est.estimate_kg + est.gamma * step;
        if next.is_finite() {
            est.estimate_kg = next.clamp(0.0, PAYLOAD_MAX_KG);
            est.previous_error = e;
        }
    }
}

impl ControlLaw for PdLaw {
    fn kind(&self) -> LawKind {
        self.kind
    }

    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        let n = self.joint_count.min(input.joint_count);
        self.fault_joint = None;
        self.estimator.previous_error =
            core::array::from_fn(|j| input.reference[j].q_rad - input.state[j].q_rad);
        if self.kind == LawKind::PdRobust {
            // The filter starts at rest for the torque the actuators deliver now (the model at
            // the measured angle), with the `tau_RB` that makes the law command the effort
            // applied now (the model at the reference angle, as every step converts).
            let q: Vector = core::array::from_fn(|j| input.state[j].q_rad);
            let m = self.mass_matrix(&q);
            let mut delivered = [0.0; MAX_JOINTS];
            let mut rest = [0.0; MAX_JOINTS];
            for j in 0..n {
                let q_d = input.reference[j].q_rad;
                let actuator = &self.actuators[j];
                let effort = actuator.clamp(effort_now.effort[j]);
                delivered[j] = actuator.torque(effort, q[j]);
                let e = q_d - q[j];
                let de = input.reference[j].dq_rad_s - input.state[j].dq_rad_s;
                let tau_pd = self.gains[j].kp_nm_per_rad * e + self.gains[j].kd_nm_s_per_rad * de;
                rest[j] = actuator.torque(effort, q_d) - tau_pd;
            }
            let tau_rb = solve(&m, n, &rest).unwrap_or([0.0; MAX_JOINTS]);
            let u = solve(&m, n, &delivered).unwrap_or([0.0; MAX_JOINTS]);
            for j in 0..n {
                let e1 = q[j] - input.reference[j].q_rad;
                self.robust[j].start(e1, u[j], tau_rb[j]);
            }
            self.offset = [0.0; MAX_JOINTS];
            return;
        }
        self.offset = [0.0; MAX_JOINTS];
        let mut tau = [0.0; MAX_JOINTS];
        self.torque(input, None, &mut tau);
        for (j, actuator) in self.actuators.iter().enumerate().take(n) {
            let own = actuator.effort(tau[j], input.reference[j].q_rad);
            let offset = actuator.clamp(effort_now.effort[j]) - own;
            self.offset[j] = if offset.is_finite() { offset } else { 0.0 };
        }
    }

    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        let n = self.joint_count.min(input.joint_count);
        let mut phi = None;
        if self.kind == LawKind::PdAdaptiveGravity {
            let q_d: Vector = core::array::from_fn(|j| input.reference[j].q_rad);
            let mut regressor = [0.0; MAX_JOINTS];
            self.payload_regressor(&q_d, &mut regressor);
            self.update_estimate(input, &regressor);
            phi = Some(regressor);
        }
        let mut tau = [0.0; MAX_JOINTS];
        self.torque(input, phi.as_ref(), &mut tau);
        let decay = (-input.dt_s / BUMPLESS_DECAY_S).exp();
        for (j, actuator) in self.actuators.iter().enumerate().take(n) {
            let effort = actuator.effort(tau[j], input.reference[j].q_rad) + self.offset[j];
            output.effort[j] = if effort.is_finite() {
                actuator.clamp(effort)
            } else {
                // A non-finite input or result: no command, and the law faults (the daemon
                // then sends the stop behaviour's command instead).
                self.fault_joint = self
                    .fault_joint
                    .or_else(|| Some(input.first_non_finite().unwrap_or(j)));
                0.0
            };
            self.offset[j] *= decay;
        }
        if self.kind == LawKind::PdRobust {
            let q: Vector = core::array::from_fn(|j| input.state[j].q_rad);
            let applied: Vector = core::array::from_fn(|j| {
                if j < n {
                    self.actuators[j].torque(output.effort[j], q[j])
                } else {
                    0.0
                }
            });
            let m = self.last_mass_matrix;
            if let Some(u) = solve(&m, n, &applied) {
                for j in 0..n {
                    let e1 = q[j] - input.reference[j].q_rad;
                    if e1.is_finite() && u[j].is_finite() {
                        self.robust[j].advance(e1, u[j], input.dt_s);
                    }
                }
            }
        }
    }

    /// A non-finite effort only. A mass matrix that does not factorise is not a fault: the
    /// last one that did stands in (`mass_matrix`), and the effort stays finite and clamped.
    fn fault(&self) -> bool {
        self.fault_joint.is_some()
    }

    fn fault_joint(&self) -> Option<usize> {
        self.fault_joint
    }

    fn param(&self, joint: usize, param: usize) -> f64 {
        match (self.kind, param) {
            (_, 0) => self.gains[joint].kp_nm_per_rad,
            (_, 1) => self.gains[joint].kd_nm_s_per_rad,
            (LawKind::PdRobust, 2) => self.robust[joint].g,
            (LawKind::PdRobust, _) => self.robust[joint].a,
            (_, 2) => self.estimator.gamma,
            (_, 3) => self.estimator.epsilon_0,
            _ => self.estimator.estimate_kg,
        }
    }

    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        match (self.kind, param) {
            (_, 0) => self.gains[joint].kp_nm_per_rad = value,
            (_, 1) => self.gains[joint].kd_nm_s_per_rad = value,
            // A new `g` or `a` keeps `tau_RB`, so the command does not jump.
            (LawKind::PdRobust, 2) => {
                let a = self.robust[joint].a;
                self.robust[joint].retune(value, a);
            }
            (LawKind::PdRobust, _) => {
                let g = self.robust[joint].g;
                self.robust[joint].retune(g, value);
            }
            (_, 2) => self.estimator.gamma = value,
            (_, 3) => self.estimator.epsilon_0 = value,
            _ => self.estimator.estimate_kg = value,
        }
    }
}

fn identity() -> Matrix {
    core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 1.0 } else { 0.0 }))
}

/// The lower Cholesky factor of the top-left `n x n` block of `m`; `None` unless it is
/// positive definite.
fn cholesky(m: &Matrix, n: usize) -> Option<Matrix> {
    let mut l = [[0.0; MAX_JOINTS]; MAX_JOINTS];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = m[i][i] - s;
                if d <= 0.0 || d.is_nan() {
                    return None;
                }
                l[i][j] = d.sqrt();
            } else {
                l[i][j] = (m[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

/// `m^-1 b` for the top-left `n x n` block of a symmetric positive definite `m`.
fn solve(m: &Matrix, n: usize, b: &Vector) -> Option<Vector> {
    let l = cholesky(m, n)?;
    let mut y = [0.0; MAX_JOINTS];
    for i in 0..n {
        y[i] = (b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0; MAX_JOINTS];
    for i in (0..n).rev() {
        x[i] = (y[i] - (i + 1..n).map(|k| l[k][i] * x[k]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_inverts_a_small_spd_matrix() {
        // [[4, 2], [2, 3]] x = [2, 1]: x = [0.5, 0], by hand.
        let mut m = identity();
        m[0][0] = 4.0;
        m[0][1] = 2.0;
        m[1][0] = 2.0;
        m[1][1] = 3.0;
        let mut b = [0.0; MAX_JOINTS];
        b[0] = 2.0;
        b[1] = 1.0;
        let x = solve(&m, 2, &b).expect("spd");
        assert!((x[0] - 0.5).abs() < 1e-15 && x[1].abs() < 1e-15, "{x:?}");
        m[1][1] = 1.0; // det 0
        assert!(solve(&m, 2, &b).is_none());
    }

    #[test]
    fn actuator_map_interpolates_and_holds_its_ends() {
        let point = |q_deg: f64, passive_nm, torque_per_effort| ActuatorMapPoint {
            q_rad: q_deg.to_radians(),
            passive_nm,
            torque_per_effort,
        };
        let a = ActuatorModel {
            map: vec![point(0.0, 0.0, 4e-4), point(10.0, -20.0, 2e-4)],
            torque_per_effort: 4e-4,
            effort_min: -3e5,
            effort_max: 3e5,
        };
        let (p, k) = a.at(5f64.to_radians());
        assert!((p + 10.0).abs() < 1e-12 && (k - 3e-4).abs() < 1e-18);
        assert_eq!(a.at(-1.0), (0.0, 4e-4));
        assert_eq!(a.at(1.0), (-20.0, 2e-4));
        // 5 N m at 5 deg: (5 + 10) / 3e-4 = 50 kPa, and back.
        let effort = a.effort(5.0, 5f64.to_radians());
        assert!((effort - 5e4).abs() < 1e-6);
        assert!((a.torque(effort, 5f64.to_radians()) - 5.0).abs() < 1e-12);
    }

    #[test]
    fn robust_filter_rests_where_its_output_is_the_command() {
        // At rest (s = 0) with e1 constant: z1 = (a u - g^2 e1) / g, z2 = a u / g^2 + e1, and
        // tau_RB = u, what `start` gives for tau_rb = u.
        let mut f = RobustFilter {
            g: 5.0,
            a: 2.0,
            z1: 0.0,
            z2: 0.0,
            last_e1: 0.0,
        };
        f.start(0.1, 3.0, 3.0);
        let before = (f.z1, f.z2);
        f.advance(0.1, 3.0, 0.005);
        assert!((f.z1 - before.0).abs() < 1e-12 && (f.z2 - before.1).abs() < 1e-12);
        assert!((f.output(0.1) - 3.0).abs() < 1e-12);
        // A new g and a keep the output and the rest point.
        f.retune(8.0, 0.5);
        assert!((f.output(0.1) - 3.0).abs() < 1e-12);
        let before = (f.z1, f.z2);
        f.advance(0.1, 3.0, 0.005);
        assert!((f.z1 - before.0).abs() < 1e-12 && (f.z2 - before.1).abs() < 1e-12);
    }
}

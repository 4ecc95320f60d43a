//! Weight support of the person's segment, 003_52d394c4a6614df2.txt sec. 2, on the cuff's
//! force sensor and the declared model:
//!
//! | mode                  | command                                                   | 003          |
//! |-----------------------|-----------------------------------------------------------|--------------|
//! | `transparent`         | `tau_comp + PI(0 - tau_i)`                                | sec. 2.3     |
//! | `weight-support-bc`   | `tau_comp + PI(tau_w - tau_i)`                            | eq. (7)-(9)  |
//! | `weight-support-fftf` | `... + K_FF,tau tau_w + alpha tau_FF,tau0`                | eq. (10)     |
//! | `weight-support-ffcm` | `... + alpha (K_FF,q q + tau_FF,q0)`                      | eq. (11)-(12)|
//!
//! - `tau_w = alpha l m_eq g sin(q + offset + phi) / cos(phi)`: the support the weight model
//!   asks (eq. 3 and 7, the segment's angle taken from the downward vertical), N m in `+q`
//!   on the person, `l` the cuff sensor's lever ([`exo_rig::CuffSensor`]).
//! - `tau_i`: the support the robot gives, the cuff sensor's torque with the sign turned
//!   (the sensor reports the person's push on the robot, [`crate::JointState::interaction_nm`]).
//! - `tau_comp = H(q, dq) + G(q) + f(dq)` of the declared model (eq. 9 without the inertia,
//!   as 003 runs it: "the angular acceleration thereby estimated is too noisy").
//! - PI: `kp e + ki int e`, `e = tau_w - tau_i` (003 drops the D: "the derivative coefficient
//!   generated instabilities").
//!
//! The feed-forward terms are what the residual diagnosis of recorded runs gives
//! (`exo_model::diagnosis::diagnose_support`, `exoctl model diagnose --support`): FFTF's the
//! line of BC runs' error against `tau_w`, FFCM's the line of FFTF runs' error against `q`.
//! They are learnt at full support and scaled with it: at `alpha = 0` every weight-support
//! mode is `transparent`.
//!
//! Bumpless: on reset the integral starts at zero and the difference between the effort
//! applied and the law's own is an offset that decays with [`BUMPLESS_DECAY_S`], 50 ms: a
//! limp forearm enabled into weight support is caught within a few degrees (its weight
//! accelerates ABLE's elbow at about 35 rad/s^2; over 0.5 s, the PD family's time, it fell
//! into the velocity limit).

use exo_rig::{LawKind, MAX_JOINTS, Rig, WeightSupport};

use crate::declared::{DeclaredDynamics, Vector, positions_and_velocities};
use crate::law::{ControlLaw, FaultLatch, LawInput, LawOutput, ParamSpec, clamp_with_windup};

/// Which of 003's feed-forward terms a weight-support mode adds to its command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FeedForwardTerms {
    /// FFTF's, in the asked support (eq. 10).
    pub theoretical: bool,
    /// FFCM's, in the angle (eq. 11).
    pub angle: bool,
}

impl FeedForwardTerms {
    /// The terms of `kind`: FFTF adds the first, FFCM both (eq. 12), the others none.
    pub fn of(kind: LawKind) -> FeedForwardTerms {
        FeedForwardTerms {
            theoretical: matches!(
                kind,
                LawKind::WeightSupportFftf | LawKind::WeightSupportFfcm
            ),
            angle: kind == LawKind::WeightSupportFfcm,
        }
    }
}

/// Time constant of the bumpless offset, s.
pub const BUMPLESS_DECAY_S: f64 = 0.05;

/// Parameters of the weight-support family, per joint.
pub(crate) const WEIGHT_SUPPORT_PARAMS: [ParamSpec; 3] = [
    ParamSpec {
        name: "kp",
        unit: "E/E",
        min: 0.0,
        max: 100.0,
    },
    ParamSpec {
        name: "ki_per_s",
        unit: "1/s",
        min: 0.0,
        max: 1000.0,
    },
    ParamSpec {
        name: "alpha",
        unit: "",
        min: 0.0,
        max: 1.0,
    },
];

/// The weight-support family on the rig's declared model and cuff sensors.
#[derive(Debug, Clone)]
pub struct WeightSupportLaw {
    kind: LawKind,
    joint_count: usize,
    model: DeclaredDynamics,
    gravity_m_s2: f64,
    lever_m: Vector,
    torque_max_nm: Vector,
    settings: Vec<WeightSupport>,
    /// Integral of the error, N m s.
    integral: Vector,
    /// Bumpless offset, N m, decaying.
    offset: Vector,
    /// Error of the last step, N m.
    error: Vector,
    fault: FaultLatch,
}

impl WeightSupportLaw {
    /// `kind` (one of [`LawKind::is_weight_support`]) for `rig`; `None` unless the rig can
    /// run it ([`LawKind::unmet_need`]).
    ///
    /// # Panics
    /// When `kind` is not of the weight-support family.
    pub fn new(kind: LawKind, rig: &Rig) -> Option<WeightSupportLaw> {
        assert!(
            kind.is_weight_support(),
            "{} is not a weight-support law",
            kind.name()
        );
        if kind.unmet_need(rig).is_some() {
            return None;
        }
        let model = rig.model.as_ref()?;
        let mut lever_m = [0.0; MAX_JOINTS];
        let mut torque_max_nm = [0.0; MAX_JOINTS];
        let mut settings = Vec::with_capacity(rig.joints.len());
        for (j, joint) in rig.joints.iter().enumerate() {
            lever_m[j] = joint.cuff_sensor?.lever_m;
            torque_max_nm[j] = joint.actuator.effort_range().1;
            settings.push(joint.weight_support.clone()?);
        }
        Some(WeightSupportLaw {
            kind,
            joint_count: rig.joints.len().min(model.joints.len()),
            model: DeclaredDynamics::of(model)?,
            gravity_m_s2: model.gravity_m_s2,
            lever_m,
            torque_max_nm,
            settings,
            integral: [0.0; MAX_JOINTS],
            offset: [0.0; MAX_JOINTS],
            error: [0.0; MAX_JOINTS],
            fault: FaultLatch::default(),
        })
    }

    /// The error `tau_w - tau_i` of the last step per joint, N m.
    pub fn error_nm(&self) -> &[f64] {
        &self.error[..self.joint_count]
    }

    /// The support the law aims at on joint `j` at `q_rad`, `tau_w` (0 for `transparent`).
    pub fn target_nm(&self, j: usize, q_rad: f64) -> f64 {
        let ws = &self.settings[j];
        match self.kind {
            LawKind::Transparent => 0.0,
            _ => ws.alpha * ws.weight_torque_nm(q_rad, self.lever_m[j], self.gravity_m_s2),
        }
    }

    /// The feed-forward of eq. (10)-(11) on joint `j` at `q_rad` for the target `tau_w`.
    fn feed_forward_nm(&self, j: usize, q_rad: f64, target_nm: f64) -> f64 {
        let ws = &self.settings[j];
        let terms = FeedForwardTerms::of(self.kind);
        let mut nm = 0.0;
        if terms.theoretical {
            nm += ws.ff_theoretical * target_nm + ws.alpha * ws.ff_theoretical_nm;
        }
        if terms.angle {
            nm += ws.alpha * (ws.ff_position_nm_per_rad * q_rad + ws.ff_position_nm);
        }
        nm
    }

    /// The command before the bumpless offset and the clamp, with `compensation` the model's
    /// `tau_comp`; the step's error into `error`.
    fn command_nm(&mut self, j: usize, input: &LawInput, compensation: f64) -> f64 {
        let state = &input.state[j];
        let target = self.target_nm(j, state.q_rad);
        let error = target + state.interaction_nm;
        self.error[j] = error;
        let ws = &self.settings[j];
        compensation
            + ws.kp * error
            + ws.ki_per_s * self.integral[j]
            + self.feed_forward_nm(j, state.q_rad, target)
    }
}

impl ControlLaw for WeightSupportLaw {
    fn kind(&self) -> LawKind {
        self.kind
    }

    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        self.fault.clear();
        self.integral = [0.0; MAX_JOINTS];
        let mut compensation = [0.0; MAX_JOINTS];
        let (q, dq) = positions_and_velocities(input);
        self.model.bias_into(&q, &dq, &mut compensation);
        for (j, &compensation) in compensation.iter().enumerate().take(self.joint_count) {
            let own = self.command_nm(j, input, compensation);
            let offset = effort_now.effort[j] - own;
            self.offset[j] = if offset.is_finite() { offset } else { 0.0 };
        }
    }

    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        let bad_sensor =
            (0..self.joint_count).find(|&j| !input.state[j].interaction_nm.is_finite());
        if let Some(j) = input.first_non_finite().or(bad_sensor) {
            self.fault.latch(j);
            return;
        }
        let mut compensation = [0.0; MAX_JOINTS];
        let (q, dq) = positions_and_velocities(input);
        self.model.bias_into(&q, &dq, &mut compensation);
        let decay = (-input.dt_s / BUMPLESS_DECAY_S).exp();
        for (j, &compensation) in compensation.iter().enumerate().take(self.joint_count) {
            let tau = self.command_nm(j, input, compensation) + self.offset[j];
            self.offset[j] *= decay;
            let error = self.error[j];
            let (clamped, integrate) = clamp_with_windup(tau, self.torque_max_nm[j], error);
            if integrate {
                self.integral[j] += error * input.dt_s;
            }
            self.fault.put(&mut output.effort[j], j, clamped);
        }
    }

    fn fault(&self) -> bool {
        self.fault.is_latched()
    }

    fn fault_joint(&self) -> Option<usize> {
        self.fault.joint()
    }

    fn param(&self, joint: usize, param: usize) -> f64 {
        let ws = &self.settings[joint];
        match param {
            0 => ws.kp,
            1 => ws.ki_per_s,
            _ => ws.alpha,
        }
    }

    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        let ws = &mut self.settings[joint];
        match param {
            0 => ws.kp = value,
            1 => ws.ki_per_s = value,
            _ => ws.alpha = value,
        }
    }
}

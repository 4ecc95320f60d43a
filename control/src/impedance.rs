//! Impedance control with an estimate of the person's torque, assist-as-needed, of
//! 002_c170167d71e28068.txt sec. 3 (`impedance-aan`), for joints driven by antagonistic
//! muscle pairs with load cells on the muscles.
//!
//! Per joint, every cycle:
//!
//! 1. **The muscles' torque**, eq. (5)-(9): the load cells' pulls times the levers of the
//!    rig's declared geometry (`[joints.pair_geometry]`, [`exo_model::pam_pair`]).
//! 2. **The torque the motion needs**, `M_NN`: the joint's 3-4-1 network
//!    ([`exo_model::torque_net`]) on the filtered angle, velocity and acceleration.
//! 3. **The person's torque**, eq. (4): `M_HM = M_NN - M_PAM`, positive towards `+q`. Both
//!    terms go through the same critically damped filter ([`EstimatorFilter`]): the network
//!    sees the angle's filter and the muscles' torque its own, so a change of the command
//!    moves both alike and the estimate does not read the law's own output.
//! 4. **Impedance**, eq. (11): the part of `M_HM` along the reference's direction of motion
//!    is the help the person gives, `M_assist`; while it is positive the nominal pressure
//!    `P0` of both muscles is lowered by `K_u M_assist`, bounded by the initial pressure (the
//!    rig's `nominal_pressure_mpa`, the stiffest, "strictly guides") above and
//!    `min_nominal_mpa` below, approached with the time constant `smoothing_s`.
//! 5. **Tracking**: the rig's PID (`[joints.pid]`) on the reference, as `pid` runs it, plus,
//!    when the rig declares its model (`[model]`), the pressure difference that model asks
//!    for the reference's motion: eq. (1)'s inverse dynamics `M_INV` (002 sec. 3.2 computes
//!    it beside the network) at the reference's angle, velocity and acceleration, taken
//!    `feedforward_lead_ms` ahead (the regulators' delay and lag) with the acceleration
//!    low-passed at `filter_hz`, through the model's actuator map,
//!    `dP = (M_INV - passive(q) P0 / P0_init) / k(q)` (the pair's
//!    spring grows with `P0`, its torque per pressure difference does not: Tondu-Lopez is
//!    linear in pressure). The difference is kept inside what `P0` leaves both muscles. 002
//!    tracks with an adaptive sliding-mode controller of an earlier paper (its ref. [30])
//!    that it does not give.
//! 6. **Learning**, on a periodic reference (a gait): a feed-forward learnt period by
//!    period from the tracking error ([`crate::repetitive`], `learning_gain` and
//!    `learning_lead_ms`), which takes up the loads the model does not know (elastic
//!    bands, a limb) that the PID alone answers a loop delay late. It starts empty at
//!    every reset.
//!
//! # Compliance
//!
//! Published per joint ([`JointReport::compliance_rad_per_nm`]). Eq. (10) is Choi and Lee's
//! for muscles modelled as springs of stiffness `K_0 + K_1 P` (002 Table 2): for an
//! antagonistic pair on a disk of radius `r` it reads `theta / tau(theta)` with
//! `tau = 2 r^2 (K_0 + K_1 P_0) theta + ...`, the secant of the pair's torque, which is 0 at
//! `theta = 0`. The law publishes the tangent, `1 / (dtau / dq)`:
//!
//! ```text
//! gamma = 1 / sum_s (K_0 + K_1 P_s) l_s(q)^2
//! ```
//!
//! over both muscles `s`, `P_s = P0 +/- dP` the pressures commanded and `l_s` the levers of
//! eq. (9) (`r` for the paper's tangential pull). It is the same where the pressure
//! difference is small, and is defined at every angle. Lowering `P0` raises it.
//!
//! # Bumpless transfer
//!
//! On reset the PID starts from the effort applied less the feed-forward, the filters from
//! the present angle at rest and the present muscle torque, `P0` from the rig's, and the
//! impedance rule is engaged over [`crate::pd::BUMPLESS_DECAY_S`]: the filters need a few
//! time constants before the estimate is right.

use exo_model::{pam_pair, torque_net};
use exo_rig::{Actuator, Impedance, LawKind, MAX_JOINTS, PairGeometry, Rig};

use crate::declared::{DeclaredDynamics, Vector};
use crate::filter::SecondOrderFilter;
use crate::law::{ControlLaw, FaultLatch, JointReport, LawInput, LawOutput, ParamSpec};
use crate::pd::ActuatorModel;
use crate::pid::{PID_PARAMS, PidLaw};
use crate::repetitive::RepetitiveLearning;

/// The law's own parameters, after the PID's.
const OWN_PARAMS: [ParamSpec; 3] = [
    ParamSpec {
        name: "ku",
        unit: "Pa/(N m)",
        min: 0.0,
        max: 1e6,
    },
    ParamSpec {
        name: "min_nominal",
        unit: "Pa",
        min: 1.0,
        max: 1e7,
    },
    ParamSpec {
        name: "learning_gain",
        unit: "",
        min: 0.0,
        max: 5.0,
    },
];

/// The PID's parameters, then `ku`, `min_nominal` and `learning_gain`.
pub(crate) const IMPEDANCE_PARAMS: [ParamSpec; 8] = [
    PID_PARAMS[0],
    PID_PARAMS[1],
    PID_PARAMS[2],
    PID_PARAMS[3],
    PID_PARAMS[4],
    OWN_PARAMS[0],
    OWN_PARAMS[1],
    OWN_PARAMS[2],
];

/// The RMS tracking error a gait period may show above twice the lowest before the learnt
/// feed-forward is taken for diverging, rad: half a degree, under the 1.2 deg RMS that 002
/// Table 3 reports for tracking mode, and above a converged loop's 0.1-0.2 deg.
const LEARNING_ERROR_FLOOR_RAD: f64 = 0.5 * core::f64::consts::PI / 180.0;

/// Reference speed below which the direction of motion fades out of `M_assist`, rad/s: at
/// the turning points of a gait cycle the reference stands still, and a sign there would
/// flip the rule between help and hindrance from one cycle to the next.
const DIRECTION_SPEED_RAD_S: f64 = 0.1;

/// What the estimator sees of the motion and the muscles: the filtered angle, its velocity
/// and acceleration, and the filtered muscle torque, all with the same delay. The law and
/// the offline trainer (`exoctl model torque-net`) filter with it alike, so that a network
/// is trained on what it will be given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorFilter {
    angle: SecondOrderFilter,
    torque: SecondOrderFilter,
    acceleration: f64,
    w_rad_s: f64,
}

/// One step of an [`EstimatorFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered {
    /// The network's inputs ([`torque_net::inputs`] of the filtered motion).
    pub x: [f64; 3],
    /// The filtered muscle torque, N m.
    pub muscle_torque_nm: f64,
}

impl EstimatorFilter {
    /// A filter of cut-off `cutoff_hz` for steps of `dt_s`, at rest at `q_rad` with the
    /// muscles making `muscle_torque_nm`. The cut-off is held below `1 / (4 dt)` rad/s,
    /// where the semi-implicit step stays well damped.
    pub fn new(cutoff_hz: f64, dt_s: f64, q_rad: f64, muscle_torque_nm: f64) -> EstimatorFilter {
        let w = (core::f64::consts::TAU * cutoff_hz).min(0.25 / dt_s.max(1e-9));
        EstimatorFilter {
            angle: SecondOrderFilter::at(q_rad, 0.0),
            torque: SecondOrderFilter::at(muscle_torque_nm, 0.0),
            acceleration: 0.0,
            w_rad_s: w,
        }
    }

    /// Restarts at rest at `q_rad` with `muscle_torque_nm`.
    pub fn restart(&mut self, q_rad: f64, muscle_torque_nm: f64) {
        self.angle = SecondOrderFilter::at(q_rad, 0.0);
        self.torque = SecondOrderFilter::at(muscle_torque_nm, 0.0);
        self.acceleration = 0.0;
    }

    /// One step of `dt_s` with the measured angle and muscle torque.
    pub fn step(&mut self, q_rad: f64, muscle_torque_nm: f64, dt_s: f64) -> Filtered {
        self.acceleration = self.angle.step(q_rad, self.w_rad_s, dt_s);
        self.torque.step(muscle_torque_nm, self.w_rad_s, dt_s);
        Filtered {
            x: torque_net::inputs(self.angle.p, self.angle.v, self.acceleration),
            muscle_torque_nm: self.torque.p,
        }
    }
}

/// Time constants of the estimator's filter before its output follows the motion.
const SETTLE_TIME_CONSTANTS: f64 = 5.0;

/// One recorded cycle of a joint, for training its networks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedCycle {
    /// Measured angle, rad.
    pub q_rad: f64,
    /// The load cells' pulls (flexor, extensor), N.
    pub muscle_force_n: [f64; 2],
    /// Whether the cycle is free motion to learn from (enabled, past the settling); the
    /// filter runs through every cycle and restarts where a usable stretch begins.
    pub usable: bool,
}

/// The training examples of a recorded run of one joint: per usable cycle, the network's
/// inputs and the muscles' torque (eq. 9 on `geometry`), both through the filter the law
/// uses (cut-off `cutoff_hz`, cycles `dt_s` apart). In free motion the muscles' torque is
/// all the torque the motion took, which is what the network learns (002 sec. 3.2).
/// Offline: allocates.
pub fn training_examples(
    geometry: &PairGeometry,
    cutoff_hz: f64,
    dt_s: f64,
    cycles: impl IntoIterator<Item = RecordedCycle>,
) -> Vec<torque_net::TorqueExample> {
    let mut filter = EstimatorFilter::new(cutoff_hz, dt_s, 0.0, 0.0);
    // After a restart the filter settles for a few time constants (1 / w each): those
    // cycles show the filter, not the motion.
    let settle = (SETTLE_TIME_CONSTANTS / (filter.w_rad_s * dt_s)).ceil() as usize;
    let mut since_restart = None;
    let mut examples = Vec::new();
    for cycle in cycles {
        let torque = pam_pair::torque_nm(geometry, cycle.muscle_force_n, cycle.q_rad);
        if !cycle.usable {
            since_restart = None;
        } else if since_restart.is_none() {
            filter.restart(cycle.q_rad, torque);
            since_restart = Some(0);
        }
        let f = filter.step(cycle.q_rad, torque, dt_s);
        if let Some(n) = &mut since_restart {
            *n += 1;
            if *n > settle {
                examples.push(torque_net::TorqueExample {
                    x: f.x,
                    target: f.muscle_torque_nm,
                });
            }
        }
    }
    examples
}

/// One joint's estimator and impedance state.
#[derive(Debug, Clone)]
struct Channel {
    settings: Impedance,
    geometry: PairGeometry,
    /// The rig's nominal pressure: the initial, stiffest, and the rule's upper bound, Pa.
    initial_pa: f64,
    pressure_max_pa: f64,
    filter: EstimatorFilter,
    /// Nominal pressure now, Pa.
    nominal_pa: f64,
    report: JointReport,
}

impl Channel {
    fn muscle_torque_nm(&self, input: &LawInput, j: usize) -> f64 {
        let s = &input.state[j];
        pam_pair::torque_nm(&self.geometry, s.muscle_force_n, s.q_rad)
    }

    /// Tangent compliance at `q_rad` with pressures `P0 +/- dp_pa` (module doc), rad/(N m).
    fn compliance(&self, q_rad: f64, dp_pa: f64) -> f64 {
        let (_, flexor) = pam_pair::length_and_lever(&self.geometry, pam_pair::Side::Flexor, q_rad);
        let (_, extensor) =
            pam_pair::length_and_lever(&self.geometry, pam_pair::Side::Extensor, q_rad);
        let spring =
            |p: f64| self.settings.k0_n_per_m + self.settings.k1_n_per_m_per_pa * p.max(0.0);
        let stiffness = spring(self.nominal_pa + dp_pa) * flexor * flexor
            + spring(self.nominal_pa - dp_pa) * extensor * extensor;
        if stiffness > 0.0 {
            1.0 / stiffness
        } else {
            f64::INFINITY
        }
    }
}

/// The declared model's feed-forward of the tracking (module doc, step 5).
#[derive(Debug, Clone)]
struct FeedForward {
    dynamics: DeclaredDynamics,
    actuators: Vec<ActuatorModel>,
    /// The references' velocities in the previous step, rad/s: their change is the
    /// acceleration the model is evaluated at.
    previous_dq: Vector,
    /// That acceleration through a first-order low-pass of the estimator's cut-off,
    /// rad/s^2: a new trajectory starts with a step of velocity, whose difference in one
    /// cycle would ask the inertia for a kick of the whole pressure range.
    ddq: Vector,
}

impl FeedForward {
    /// The pressure differences for `input`'s references into `out`, Pa, with the present
    /// nominal pressures of `channels`; `first`: no previous step (no acceleration).
    fn pressures(&mut self, input: &LawInput, channels: &[Channel], first: bool, out: &mut Vector) {
        let n = channels.len().min(input.joint_count);
        let (mut q, mut dq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        for j in 0..n {
            q[j] = input.reference[j].q_rad;
            dq[j] = input.reference[j].dq_rad_s;
            if first {
                self.ddq[j] = 0.0;
            } else {
                let raw = (dq[j] - self.previous_dq[j]) / input.dt_s;
                let w = core::f64::consts::TAU * channels[j].settings.filter_hz;
                self.ddq[j] += -(-input.dt_s * w).exp_m1() * (raw - self.ddq[j]);
            }
        }
        self.previous_dq = dq;
        let ddq = self.ddq;
        // Where the reference will be when the pressure difference has arrived.
        for j in 0..n {
            let lead = channels[j].settings.feedforward_lead_s;
            q[j] += lead * (dq[j] + 0.5 * lead * ddq[j]);
            dq[j] += lead * ddq[j];
        }
        let (mut bias, mut inertial) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        self.dynamics.bias_into(&q, &dq, &mut bias);
        self.dynamics.inertial_into(&q, &ddq, &mut inertial);
        for j in 0..n {
            let (passive, k) = self.actuators[j].at(q[j]);
            let stiffening = channels[j].nominal_pa / channels[j].initial_pa;
            out[j] = (bias[j] + inertial[j] - passive * stiffening) / k;
        }
    }
}

/// `impedance-aan` for every joint of a rig (module doc).
#[derive(Debug, Clone)]
pub struct ImpedanceLaw {
    tracking: PidLaw,
    feed_forward: Option<FeedForward>,
    learning: RepetitiveLearning,
    channels: Vec<Channel>,
    /// Time since the last reset, s (the rule's engagement).
    since_reset_s: f64,
    fault: FaultLatch,
}

impl ImpedanceLaw {
    /// The law for `rig`; `None` unless every joint is a pair with load cells, declared
    /// geometry and `[joints.impedance]` ([`LawKind::unmet_need`] says which is missing).
    pub fn new(rig: &Rig) -> Option<ImpedanceLaw> {
        if LawKind::ImpedanceAan.unmet_need(rig).is_some() {
            return None;
        }
        let dt_s = rig.period_ns as f64 * 1e-9;
        let channels = rig
            .joints
            .iter()
            .map(|joint| {
                let Actuator::PamPair(pair) = &joint.actuator else {
                    return None;
                };
                let settings = joint.impedance.clone()?;
                Some(Channel {
                    filter: EstimatorFilter::new(settings.filter_hz, dt_s, 0.0, 0.0),
                    settings,
                    geometry: joint.pair_geometry?,
                    initial_pa: pair.nominal_pressure_pa,
                    pressure_max_pa: pair.valve.pressure_max_pa,
                    nominal_pa: pair.nominal_pressure_pa,
                    report: JointReport::default(),
                })
            })
            .collect::<Option<Vec<_>>>()?;
        let feed_forward = rig.model.as_ref().and_then(|model| {
            Some(FeedForward {
                dynamics: DeclaredDynamics::of(model)?,
                actuators: rig
                    .joints
                    .iter()
                    .zip(&model.joints)
                    .map(|(joint, declared)| ActuatorModel::of(joint, declared))
                    .collect(),
                previous_dq: [0.0; MAX_JOINTS],
                ddq: [0.0; MAX_JOINTS],
            })
        });
        Some(ImpedanceLaw {
            tracking: PidLaw::new(rig),
            feed_forward,
            learning: RepetitiveLearning::new(channels.len(), dt_s, LEARNING_ERROR_FLOOR_RAD),
            channels,
            since_reset_s: 0.0,
            fault: FaultLatch::default(),
        })
    }

    /// The nominal pressure the law sets on `joint` now, Pa.
    pub fn nominal_pressure_pa(&self, joint: usize) -> f64 {
        self.channels[joint].nominal_pa
    }
}

impl ControlLaw for ImpedanceLaw {
    fn kind(&self) -> LawKind {
        LawKind::ImpedanceAan
    }

    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        for j in 0..self.channels.len().min(input.joint_count) {
            let torque = self.channels[j].muscle_torque_nm(input, j);
            let c = &mut self.channels[j];
            c.filter.restart(input.state[j].q_rad, torque);
            c.nominal_pa = c.initial_pa;
            c.report = JointReport::default();
        }
        // The PID starts from the effort applied less the feed-forward it is added to.
        let mut pid_now = *effort_now;
        if let Some(ff) = &mut self.feed_forward {
            let mut dp = [0.0; MAX_JOINTS];
            ff.pressures(input, &self.channels, true, &mut dp);
            for (e, d) in pid_now.effort.iter_mut().zip(dp) {
                *e -= d;
            }
        }
        self.tracking.reset(input, &pid_now);
        self.learning.clear();
        self.since_reset_s = 0.0;
        self.fault.clear();
    }

    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        self.tracking.step(input, output);
        let mut feed_forward = [0.0; MAX_JOINTS];
        if let Some(ff) = &mut self.feed_forward {
            ff.pressures(input, &self.channels, false, &mut feed_forward);
        }
        if let Some(j) = self.tracking.fault_joint() {
            self.fault.latch(j);
        }
        self.since_reset_s += input.dt_s;
        let engaged = 1.0 - (-self.since_reset_s / crate::pd::BUMPLESS_DECAY_S).exp();
        let n = self.channels.len().min(input.joint_count);
        for (j, feed_forward) in feed_forward.iter().enumerate().take(n) {
            let torque = self.channels[j].muscle_torque_nm(input, j);
            let c = &mut self.channels[j];
            let state = &input.state[j];
            let f = c.filter.step(state.q_rad, torque, input.dt_s);
            let needed = torque_net::evaluate(&c.settings.torque_net.weights, f.x);
            // eq. (4): what the motion needs less what the muscles give is the person's.
            let human = needed - f.muscle_torque_nm;
            let dq_ref = input.reference[j].dq_rad_s;
            let direction = dq_ref / dq_ref.abs().max(DIRECTION_SPEED_RAD_S);
            let assist = human * direction;
            // eq. (11): lower P0 by K_u M while the person helps, within the bounds.
            let target = (c.initial_pa - engaged * c.settings.ku_pa_per_nm * assist.max(0.0))
                .clamp(c.settings.min_nominal_pa.min(c.initial_pa), c.initial_pa);
            let approach = if c.settings.smoothing_s > 0.0 {
                -(-input.dt_s / c.settings.smoothing_s).exp_m1()
            } else {
                1.0
            };
            let nominal = c.nominal_pa + approach * (target - c.nominal_pa);
            let reference = &input.reference[j];
            let learnt = self.learning.step(
                j,
                reference.repetition,
                reference.q_rad - state.q_rad,
                c.settings.learning_gain * self.tracking.param(j, 0),
                c.settings.learning_lead_s,
                c.pressure_max_pa,
            );
            // Both muscles keep a pressure in [0, max]: |dP| <= min(P0, max - P0).
            let room = nominal.min(c.pressure_max_pa - nominal).max(0.0);
            let dp = (output.effort[j] + feed_forward + learnt).clamp(-room, room);
            if !(nominal.is_finite() && human.is_finite()) {
                self.fault.latch(j);
                continue;
            }
            c.nominal_pa = nominal;
            c.report = JointReport {
                human_torque_nm: human,
                compliance_rad_per_nm: c.compliance(state.q_rad, dp),
                ..JointReport::default()
            };
            self.fault.put(&mut output.effort[j], j, dp);
            output.nominal_pressure_pa[j] = Some(nominal);
        }
    }

    fn fault(&self) -> bool {
        self.fault.is_latched()
    }

    fn fault_joint(&self) -> Option<usize> {
        self.fault.joint()
    }

    fn param(&self, joint: usize, param: usize) -> f64 {
        let c = &self.channels[joint];
        match param.checked_sub(PID_PARAMS.len()) {
            None => self.tracking.param(joint, param),
            Some(0) => c.settings.ku_pa_per_nm,
            Some(1) => c.settings.min_nominal_pa,
            Some(_) => c.settings.learning_gain,
        }
    }

    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        let c = &mut self.channels[joint];
        match param.checked_sub(PID_PARAMS.len()) {
            None => self.tracking.set_param(joint, param, value),
            Some(0) => c.settings.ku_pa_per_nm = value,
            Some(1) => c.settings.min_nominal_pa = value,
            Some(_) => c.settings.learning_gain = value,
        }
    }

    fn report(&self, joint: usize) -> JointReport {
        self.channels
            .get(joint)
            .map_or_else(JointReport::default, |c| c.report)
    }
}

const _: () = assert!(IMPEDANCE_PARAMS.len() == PID_PARAMS.len() + OWN_PARAMS.len());

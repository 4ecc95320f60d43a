//! Zero-force control of 001_39357a64c1087311.txt sec. 3: the robot in torque mode follows
//! the person, by driving the interaction torque its joint torque sensors and its model see
//! towards zero.
//!
//! | mode               | outer loop on the interaction torque `e`                      | 001          |
//! |--------------------|---------------------------------------------------------------|--------------|
//! | `zero-force-pid`   | `u = kp e + ki sum(e) dt + kd de/dt`, fixed gains             | eq. (14)-(16)|
//! | `fuzzy-zero-force` | the same with `k = k0 (1 + c dk(e, ec))`, `dk` from Tables 3-5 | eq. (17)-(21)|
//!
//! The command is `tau = tau_ff + u`, with `tau_ff = H + G + f` the declared model's
//! Coriolis, gravity and friction at the filtered state (`[model]`: the identified model
//! when the rig file carries one, the nominal otherwise). At the raw state each encoder
//! count would be a velocity jump, and the model's Coulomb friction a push along it.
//!
//! # The interaction torque
//!
//! The torque sensor sits at the drive's output, so the link obeys
//! `M(q) ddq + H + G + f = tau_s + tau_h`, `tau_h` the person's torque, and
//!
//! ```text
//! e = M(q) F[ddq] + F[H + G + f] - F[tau_s]      (= F[tau_h] for an exact model)
//! ```
//!
//! 001's "error between sensor torque data and calculated torque data, representing the
//! additional interactive force provided by the patient" (sec. 4). `F` is one critically
//! damped second-order low-pass (`[control.zero_force] cutoff_hz`), and `F[ddq]` is the
//! acceleration of the angle's own filter, so that every term has the same delay: then a
//! change of the command moves `F[tau_s]` and `M F[ddq]` alike and cancels in `e`, and the
//! loop does not see its own output through the sensor. (Unfiltered, `tau_s` answers the command within a cycle while the
//! acceleration estimate lags, and `kp = 5` on that difference diverges.) The sign is the
//! person's: `e > 0` when they push towards `+q`; eq. (15)-(16) write it sensor minus model.
//! The inertia term is what lets the outer loop lighten the arm: without it `e` would be
//! `tau_h - M ddq`, and `kp e` would add the inertia it takes away.
//!
//! `u` assists the push, `kp` times its size: the person then moves the arm with
//! `1 / (1 + kp)` of the torque the bare robot would need. The gains are SI: `kd` in s
//! (eq. 14's `Kd (e(t) - e(t-1))` per cycle), `ki` per s ([`exo_rig::ZeroForceGains::paper`]
//! says how 001's values are read).
//!
//! # Fuzzy gains
//!
//! `dk` ([`crate::fuzzy`]) is read on the magnitude of the push: the tables are evaluated
//! at `(-|e|, -sign(e) ec)`, their `e <= 0` half. As printed they are odd in sign
//! (`sign dk(-e, -ec) = -sign dk(e, ec)`), so read literally a push in one direction raises
//! the gains that the same push in the other lowers; with the magnitude reading a growing
//! push raises them (PB at NB, NB: a large push that still grows) and a fading one lowers
//! them (NM at ZO, PB), in both directions. `kp = kp0 (1 + c_p dkp)` with `c_p`
//! `[control.fuzzy] kp_change` (and the same for `ki`, `kd`), never below zero.
//!
//! # Bumpless transfer
//!
//! On reset the filters start at the present state, at rest, and the integral at zero. The
//! command starts at the effort applied: that less the model's feed-forward is an offset
//! that decays with [`crate::pd::BUMPLESS_DECAY_S`], and the outer loop is engaged over
//! the same time, its output scaled by `1 - exp(-t / T)`. The estimate needs a few filter
//! time constants to be right: at rest it cannot tell an arm that is held from one that is
//! just let go (enabled from limp, the arm falls at `G / M`, and `e` reads the weight until
//! the fall shows in the acceleration), and `kp` times that first reading would throw it.

use exo_rig::{FuzzySettings, LawKind, MAX_JOINTS, Rig, ZeroForceGains};

use crate::filter::SecondOrderFilter;

use crate::declared::{DeclaredDynamics, Vector, positions_and_velocities};

use crate::fuzzy::FuzzyGainSchedule;
use crate::law::{
    ControlLaw, FaultLatch, JointReport, LawInput, LawOutput, ParamSpec, clamp_with_windup,
};
use crate::pd::BUMPLESS_DECAY_S;

/// Parameters of both zero-force laws, per joint.
pub(crate) const ZERO_FORCE_PARAMS: [ParamSpec; 3] = [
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
        max: 1e4,
    },
    ParamSpec {
        name: "kd_s",
        unit: "s",
        min: 0.0,
        max: 10.0,
    },
];

/// The interaction-torque estimate of the module doc, per joint.
#[derive(Debug, Clone)]
struct InteractionEstimator {
    model: DeclaredDynamics,
    /// Filter corner, rad/s.
    w: f64,
    /// `G` on the joint angle: `p` the angle, `v` the velocity, the step's `a` the
    /// acceleration, all filtered alike.
    angle: [SecondOrderFilter; MAX_JOINTS],
    /// `G` on the model's `H + G + f`, N m.
    bias: [SecondOrderFilter; MAX_JOINTS],
    /// `G` on the sensed torque `tau_s`, N m.
    sensed: [SecondOrderFilter; MAX_JOINTS],
}

impl InteractionEstimator {
    /// Filters at rest at the state of `input`; the feed-forward `H + G + f` there into
    /// `feed_forward`.
    fn start(&mut self, input: &LawInput, feed_forward: &mut Vector) {
        let n = input.joint_count;
        let (q, dq) = positions_and_velocities(input);
        self.model.bias_into(&q, &dq, feed_forward);
        for j in 0..n {
            self.angle[j] = SecondOrderFilter::at(q[j], dq[j]);
            self.bias[j] = SecondOrderFilter::at(feed_forward[j], 0.0);
            self.sensed[j] = SecondOrderFilter::at(input.state[j].torque_nm, 0.0);
        }
    }

    /// One period: the new estimate into `e`, and the model's feed-forward `H + G + f` at
    /// the filtered state into `feed_forward`.
    fn advance(&mut self, input: &LawInput, e: &mut Vector, feed_forward: &mut Vector) {
        let n = input.joint_count;
        let (dt, w) = (input.dt_s, self.w);
        let (q, dq) = positions_and_velocities(input);
        // The estimate filters the model's torque at the measured state, as it filters the
        // sensed torque at that state.
        let mut bias = [0.0; MAX_JOINTS];
        self.model.bias_into(&q, &dq, &mut bias);
        let mut acceleration = [0.0; MAX_JOINTS];
        let mut q_filtered = [0.0; MAX_JOINTS];
        let mut dq_filtered = [0.0; MAX_JOINTS];
        for j in 0..n {
            acceleration[j] = self.angle[j].step(q[j], w, dt);
            q_filtered[j] = self.angle[j].p;
            dq_filtered[j] = self.angle[j].v;
            self.bias[j].step(bias[j], w, dt);
            self.sensed[j].step(input.state[j].torque_nm, w, dt);
        }
        self.model.inertial_into(&q_filtered, &acceleration, e);
        for ((e, bias), sensed) in e.iter_mut().zip(&self.bias).zip(&self.sensed).take(n) {
            *e += bias.p - sensed.p;
        }
        // The feed-forward at the filtered state: the encoder's counts make the measured
        // velocity jump, and the model's Coulomb friction would turn each jump into a push
        // along it.
        self.model
            .bias_into(&q_filtered, &dq_filtered, feed_forward);
    }
}

/// The fuzzy schedule and how far it may move each gain.
#[derive(Debug, Clone)]
struct Schedule {
    rules: FuzzyGainSchedule,
    change: [f64; 3],
}

/// `zero-force-pid` or `fuzzy-zero-force` on the rig's declared model and torque sensors.
#[derive(Debug, Clone)]
pub struct ZeroForceLaw {
    kind: LawKind,
    joint_count: usize,
    gains: [ZeroForceGains; MAX_JOINTS],
    torque_max_nm: Vector,
    estimator: InteractionEstimator,
    schedule: Option<Schedule>,
    /// Interaction torque of the last step, N m.
    interaction: Vector,
    /// Integral of the interaction torque, N m s.
    integral: Vector,
    /// Gains of the last step, `[kp, ki, kd]` per joint.
    gains_now: [[f64; 3]; MAX_JOINTS],
    /// Bumpless offset of the command per joint, N m, decaying.
    offset: Vector,
    /// How far the outer loop is engaged since the last reset, 0 to 1.
    engaged: f64,
    fault: FaultLatch,
}

impl ZeroForceLaw {
    /// `kind` (`zero-force-pid` or `fuzzy-zero-force`) for `rig`; `None` unless the rig can
    /// run it ([`LawKind::unmet_need`]).
    ///
    /// # Panics
    /// When `kind` is not a zero-force law.
    pub fn new(kind: LawKind, rig: &Rig) -> Option<ZeroForceLaw> {
        assert!(
            kind.is_zero_force(),
            "{} is not a zero-force law",
            kind.name()
        );
        if kind.unmet_need(rig).is_some() {
            return None;
        }
        let model = rig.model.as_ref()?;
        let settings = &rig.zero_force;
        let period_s = rig.period_ns as f64 * 1e-9;
        let mut gains = [ZeroForceGains::paper(period_s); MAX_JOINTS];
        let mut torque_max_nm = [0.0; MAX_JOINTS];
        for (j, joint) in rig.joints.iter().enumerate() {
            if let Some(g) = settings.joints.get(j).copied().flatten() {
                gains[j] = g;
            }
            torque_max_nm[j] = joint.actuator.effort_range().1;
        }
        let w = core::f64::consts::TAU * settings.estimator.cutoff_hz;
        let schedule = (kind == LawKind::FuzzyZeroForce).then(|| schedule_of(&settings.fuzzy));
        Some(ZeroForceLaw {
            kind,
            joint_count: rig.joints.len().min(model.joints.len()),
            gains,
            torque_max_nm,
            estimator: InteractionEstimator {
                model: DeclaredDynamics::of(model)?,
                w,
                angle: [SecondOrderFilter::default(); MAX_JOINTS],
                bias: [SecondOrderFilter::default(); MAX_JOINTS],
                sensed: [SecondOrderFilter::default(); MAX_JOINTS],
            },
            schedule,
            interaction: [0.0; MAX_JOINTS],
            integral: [0.0; MAX_JOINTS],
            gains_now: [[0.0; 3]; MAX_JOINTS],
            offset: [0.0; MAX_JOINTS],
            engaged: 0.0,
            fault: FaultLatch::default(),
        })
    }

    /// The interaction torque of the last step per joint, N m (`e` of the module doc).
    pub fn interaction_nm(&self) -> &[f64] {
        &self.interaction[..self.joint_count]
    }

    /// The gains `[kp, ki_per_s, kd_s]` of joint `joint` in the last step (the fuzzy ones
    /// for `fuzzy-zero-force`).
    pub fn gains_now(&self, joint: usize) -> [f64; 3] {
        self.gains_now[joint]
    }

    /// The outer loop's torque `u`, N m, for joint `j` at interaction `e` and its rate `ec`;
    /// updates the gains in use.
    fn outer_loop(&mut self, j: usize, e: f64, ec: f64) -> f64 {
        let g = self.gains[j];
        let mut k = [g.kp, g.ki_per_s, g.kd_s];
        if let Some(schedule) = &self.schedule {
            // The magnitude reading of the module doc.
            let dk = schedule.rules.infer(-e.abs(), -e.signum() * ec);
            for i in 0..3 {
                k[i] = (k[i] * (1.0 + schedule.change[i] * dk[i])).max(0.0);
            }
        }
        self.gains_now[j] = k;
        k[0] * e + k[1] * self.integral[j] + k[2] * ec
    }
}

fn schedule_of(fuzzy: &FuzzySettings) -> Schedule {
    Schedule {
        rules: FuzzyGainSchedule::paper(fuzzy.error_range_nm, fuzzy.rate_range_nm_s),
        change: [fuzzy.kp_change, fuzzy.ki_change, fuzzy.kd_change],
    }
}

impl ControlLaw for ZeroForceLaw {
    fn kind(&self) -> LawKind {
        self.kind
    }

    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput) {
        self.fault.clear();
        let mut feed_forward = [0.0; MAX_JOINTS];
        self.estimator.start(input, &mut feed_forward);
        self.integral = [0.0; MAX_JOINTS];
        self.engaged = 0.0;
        for (j, &feed_forward) in feed_forward.iter().enumerate().take(self.joint_count) {
            // Quasi-static at the start: no acceleration yet. The outer loop's output is
            // not engaged yet; it is evaluated for the gains it would use.
            let e = feed_forward - input.state[j].torque_nm;
            self.interaction[j] = e;
            self.outer_loop(j, e, 0.0);
            let offset = effort_now.effort[j] - feed_forward;
            self.offset[j] = if offset.is_finite() { offset } else { 0.0 };
        }
    }

    fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
        if let Some(j) = input.first_non_finite() {
            self.fault.latch(j);
            return;
        }
        let n = self.joint_count;
        let dt = input.dt_s;
        let mut e = [0.0; MAX_JOINTS];
        let mut feed_forward = [0.0; MAX_JOINTS];
        self.estimator.advance(input, &mut e, &mut feed_forward);
        let decay = (-dt / BUMPLESS_DECAY_S).exp();
        self.engaged = 1.0 - (1.0 - self.engaged) * decay;
        for j in 0..n {
            let ec = (e[j] - self.interaction[j]) / dt;
            self.interaction[j] = e[j];
            self.offset[j] *= decay;
            let loop_nm = self.outer_loop(j, e[j], ec);
            let tau = feed_forward[j] + self.engaged * loop_nm + self.offset[j];
            let (clamped, integrate) = clamp_with_windup(tau, self.torque_max_nm[j], e[j]);
            if integrate {
                self.integral[j] += self.engaged * e[j] * dt;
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
        let g = &self.gains[joint];
        match param {
            0 => g.kp,
            1 => g.ki_per_s,
            _ => g.kd_s,
        }
    }

    fn set_param(&mut self, joint: usize, param: usize, value: f64) {
        let g = &mut self.gains[joint];
        match param {
            0 => g.kp = value,
            1 => g.ki_per_s = value,
            _ => g.kd_s = value,
        }
    }

    /// The interaction torque `e` the outer loop drives to zero (what the person puts on the
    /// joint as the sensors and the model see it), and the loop's `kp` in the last step.
    fn report(&self, joint: usize) -> JointReport {
        if joint >= self.joint_count {
            return JointReport::default();
        }
        JointReport {
            human_torque_nm: self.interaction[joint],
            outer_loop_kp: self.gains_now[joint][0],
            ..JointReport::default()
        }
    }
}

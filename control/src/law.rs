//! The control-law trait every law implements, and its fixed-size inputs and outputs.

use exo_rig::{LawKind, MAX_JOINTS, Rig};

use crate::pid::PidLaw;

/// Measured state of one joint, SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Position, rad.
    pub q_rad: f64,
    /// Velocity, rad/s.
    pub dq_rad_s: f64,
    /// Measured joint torque (0 without a sensor), N m.
    pub torque_nm: f64,
    /// Measured valve pressure (0 for a torque drive), Pa.
    pub pressure_pa: f64,
    /// Torque the person puts on the joint through the cuff, N m in `+q`: the cuff force
    /// sensor's force times its lever, 003_52d394c4a6614df2.txt eq. (3) (0 without a cuff
    /// sensor). Weight, passive and active muscle torque alike: what a weight-support or
    /// transparency law drives to a target, and what a score of the person's effort sums.
    pub interaction_nm: f64,
    /// Pull of the joint's muscles measured by their load cells (flexor, extensor), N
    /// (0 without `[joints.load_cells]`): what 002_c170167d71e28068.txt eq. (9) turns into
    /// the actuator torque.
    pub muscle_force_n: [f64; 2],
}

/// Desired motion of one joint, SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointReference {
    /// Position, rad.
    pub q_rad: f64,
    /// Velocity, rad/s.
    pub dq_rad_s: f64,
    /// Where a reference that repeats itself is in its period; `None` for one that does
    /// not (a hold, a sweep, a table). What a law that learns a periodic motion indexes by.
    pub repetition: Option<Repetition>,
}

/// The place of a periodic reference in its period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Repetition {
    /// The period, s.
    pub period_s: f64,
    /// Time since the present period began, in `[0, period_s)`, s.
    pub at_s: f64,
}

impl Repetition {
    /// The place at `t_s` since the start of a reference of frequency `frequency_hz`;
    /// `None` for a frequency that is not positive and finite.
    pub fn at(t_s: f64, frequency_hz: f64) -> Option<Repetition> {
        (frequency_hz.is_finite() && frequency_hz > 0.0).then(|| {
            let period_s = 1.0 / frequency_hz;
            Repetition {
                period_s,
                at_s: t_s.rem_euclid(period_s),
            }
        })
    }
}

/// What a law sees each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawInput {
    /// Time since the previous step, s (the control period).
    pub dt_s: f64,
    /// Joints in use (the rest of the arrays is ignored).
    pub joint_count: usize,
    /// Measured joint states.
    pub state: [JointState; MAX_JOINTS],
    /// References.
    pub reference: [JointReference; MAX_JOINTS],
}

impl LawInput {
    /// An input for `joint_count` joints at rest, for a `dt_s` period.
    pub fn new(joint_count: usize, dt_s: f64) -> LawInput {
        LawInput {
            dt_s,
            joint_count,
            state: [JointState::default(); MAX_JOINTS],
            reference: [JointReference::default(); MAX_JOINTS],
        }
    }

    /// The first joint in use whose state or reference (angle or velocity) is not finite:
    /// where a law whose joints are coupled (through a model) puts a fault that shows on
    /// every joint's result.
    pub fn first_non_finite(&self) -> Option<usize> {
        (0..self.joint_count.min(MAX_JOINTS)).find(|&j| {
            let (s, r) = (&self.state[j], &self.reference[j]);
            ![s.q_rad, s.dq_rad_s, r.q_rad, r.dq_rad_s]
                .iter()
                .all(|v| v.is_finite())
        })
    }
}

/// What a law commands each cycle: one effort per joint, in the joint actuator's unit
/// (Pa of valve pressure, or N m of drive torque), already inside the actuator's range.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LawOutput {
    /// Effort per joint.
    pub effort: [f64; MAX_JOINTS],
    /// Nominal pressure `P0` of an antagonistic pair, which sets its stiffness
    /// (002_c170167d71e28068.txt sec. 3.4), Pa; `None` keeps the rig file's
    /// `nominal_pressure_mpa`. The daemon clears it before every step, so a law that does not
    /// set it never inherits another's.
    pub nominal_pressure_pa: [Option<f64>; MAX_JOINTS],
}

/// What a law tells about one joint beyond its command, published in the state sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointReport {
    /// The law's estimate of the torque the person puts on the joint, N m in `+q` (0 for a
    /// law that makes none).
    pub human_torque_nm: f64,
    /// The joint's compliance as the law sets it, rad/(N m) (0 for a law that does not
    /// set one).
    pub compliance_rad_per_nm: f64,
    /// The proportional gain of the law's outer loop in this step, 1 (N m per N m of the
    /// person's torque; the fuzzy schedule's for `fuzzy-zero-force`), 0 for a law without
    /// one.
    pub outer_loop_kp: f64,
}

/// The fault of a law ([`ControlLaw::fault`]): latched with the first joint at fault until
/// cleared by a reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) struct FaultLatch {
    latched: bool,
    joint: Option<usize>,
}

impl FaultLatch {
    /// Latches a fault on `joint` (the first one stays).
    pub(crate) fn latch(&mut self, joint: usize) {
        self.latched = true;
        self.joint.get_or_insert(joint);
    }

    /// Writes `effort` into `slot` when it is finite; otherwise leaves `slot` and latches a
    /// fault on `joint`.
    pub(crate) fn put(&mut self, slot: &mut f64, joint: usize, effort: f64) {
        if effort.is_finite() {
            *slot = effort;
        } else {
            self.latch(joint);
        }
    }

    /// Clears it.
    pub(crate) fn clear(&mut self) {
        *self = FaultLatch::default();
    }

    /// Whether a fault is latched.
    pub(crate) fn is_latched(&self) -> bool {
        self.latched
    }

    /// The first joint at fault.
    pub(crate) fn joint(&self) -> Option<usize> {
        self.joint
    }
}

/// `tau` clamped to `+-limit`, and whether the integral of `error` may grow this step: not
/// when the drive is saturated in the direction the error pushes (anti-windup).
pub(crate) fn clamp_with_windup(tau: f64, limit: f64, error: f64) -> (f64, bool) {
    let clamped = tau.clamp(-limit, limit);
    (clamped, tau == clamped || (tau > limit) != (error > 0.0))
}

/// A tunable parameter of a law, the same for every joint. Values are SI; `unit` is written
/// relative to the joint's effort unit (`E`): `E/rad` is Pa/rad for a valve joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Name, as in `pid.<joint>.<name>`.
    pub name: &'static str,
    /// Unit, with `E` standing for the joint's effort unit.
    pub unit: &'static str,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
}

impl ParamSpec {
    /// Whether `value` is allowed (finite and inside the range; NaN is not).
    pub fn allows(&self, value: f64) -> bool {
        value.is_finite() && (self.min..=self.max).contains(&value)
    }

    /// The allowed range as an operator reads it: `in [min, max]`, or `>= min`, `<= max` and
    /// `any` where a bound is only a guard against overflow (1e12 or beyond).
    pub fn range_text(&self) -> String {
        const UNBOUNDED: f64 = 1e12;
        match (self.min <= -UNBOUNDED, self.max >= UNBOUNDED) {
            (true, true) => "any".to_string(),
            (false, true) => format!(">= {}", self.min),
            (true, false) => format!("<= {}", self.max),
            (false, false) => format!("in [{}, {}]", self.min, self.max),
        }
    }
}

/// A control law: a pure, allocation-free state machine.
///
/// The daemon calls [`ControlLaw::reset`] when the law becomes active (start, mode switch,
/// enable), with the present state and the effort the actuators have now, so the first
/// [`ControlLaw::step`] continues from there without a jump (bumpless transfer).
///
/// A law that meets a value it cannot command from (a non-finite input, state or result)
/// latches a fault ([`ControlLaw::fault`]) and never writes a non-finite effort. The daemon
/// reads the flag after every step: a faulted law's output is not sent, and the interlock
/// latches a protective stop (`StopCause::LawFault`).
pub trait ControlLaw: Send {
    /// Which law this is.
    fn kind(&self) -> LawKind;
    /// Re-initialise from the present state and the effort now applied. Clears the fault
    /// ([`ControlLaw::fault`]).
    fn reset(&mut self, input: &LawInput, effort_now: &LawOutput);
    /// One control period. Must not allocate, lock or block.
    fn step(&mut self, input: &LawInput, output: &mut LawOutput);
    /// Whether the law has latched a fault since its last [`ControlLaw::reset`] (which clears
    /// it): a step met a non-finite input or produced a non-finite result, and its output
    /// must not be sent. Reads a flag: no allocation, no lock, no computation.
    fn fault(&self) -> bool;
    /// The first joint whose channel faulted, when the law can tell (`None` without a
    /// fault, or for a fault that is not one joint's).
    fn fault_joint(&self) -> Option<usize> {
        None
    }
    /// Value of parameter `param` (index into [`law_params`]) of `joint`.
    fn param(&self, joint: usize, param: usize) -> f64;
    /// Sets parameter `param` of `joint`; the caller has checked [`ParamSpec::allows`].
    fn set_param(&mut self, joint: usize, param: usize, value: f64);
    /// What the law estimated and set for `joint` in its latest step. Reads fields: no
    /// allocation, no computation.
    fn report(&self, joint: usize) -> JointReport {
        let _ = joint;
        JointReport::default()
    }
}

/// The tunable parameters of law `kind` (the same list for every joint).
pub fn law_params(kind: LawKind) -> &'static [ParamSpec] {
    match kind {
        LawKind::Pid => &crate::pid::PID_PARAMS,
        LawKind::AnnUkf | LawKind::AnnUkfNoXi => &crate::ann_ukf::ANN_UKF_PARAMS,
        LawKind::Pd | LawKind::PdGravity => &crate::pd::PD_PARAMS,
        LawKind::PdRobust => &crate::pd::PD_ROBUST_PARAMS,
        LawKind::PdAdaptiveGravity => &crate::pd::PD_ADAPTIVE_PARAMS,
        LawKind::ZeroForcePid | LawKind::FuzzyZeroForce => &crate::zero_force::ZERO_FORCE_PARAMS,
        LawKind::Transparent
        | LawKind::WeightSupportBc
        | LawKind::WeightSupportFftf
        | LawKind::WeightSupportFfcm => &crate::weight_support::WEIGHT_SUPPORT_PARAMS,
        LawKind::ImpedanceAan => &crate::impedance::IMPEDANCE_PARAMS,
    }
}

/// Whether law `kind` can run on `rig` ([`LawKind::unmet_need`] says why not): the PD family
/// needs the rig's declared model (`[model]`), the zero-force laws that and a torque drive
/// with a torque sensor on every joint, the weight-support laws a torque drive, a cuff
/// sensor and `[joints.weight_support]` on every joint, the ANN laws a single muscle's
/// valve on every joint; `pid` runs on every rig.
pub fn law_available(kind: LawKind, rig: &Rig) -> bool {
    kind.unmet_need(rig).is_none()
}

/// Builds the law `kind` for `rig`, allocating everything it will need; `None` when the law
/// cannot run on the rig ([`law_available`]).
pub fn build_law(kind: LawKind, rig: &Rig) -> Option<Box<dyn ControlLaw>> {
    if !law_available(kind, rig) {
        return None;
    }
    Some(match kind {
        LawKind::Pid => Box::new(PidLaw::new(rig)),
        LawKind::AnnUkf => Box::new(crate::ann_ukf::AnnUkfLaw::new(rig, true)),
        LawKind::AnnUkfNoXi => Box::new(crate::ann_ukf::AnnUkfLaw::new(rig, false)),
        LawKind::Pd | LawKind::PdGravity | LawKind::PdRobust | LawKind::PdAdaptiveGravity => {
            Box::new(crate::pd::PdLaw::new(kind, rig)?)
        }
        LawKind::ZeroForcePid | LawKind::FuzzyZeroForce => {
            Box::new(crate::zero_force::ZeroForceLaw::new(kind, rig)?)
        }
        LawKind::Transparent
        | LawKind::WeightSupportBc
        | LawKind::WeightSupportFftf
        | LawKind::WeightSupportFfcm => {
            Box::new(crate::weight_support::WeightSupportLaw::new(kind, rig)?)
        }
        LawKind::ImpedanceAan => Box::new(crate::impedance::ImpedanceLaw::new(rig)?),
    })
}

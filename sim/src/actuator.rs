//! What drives a joint: valve-fed muscles (one over a pulley, or an antagonistic pair on a
//! disk) or a servo drive in torque mode, each advanced one substep at a time.

use exo_model::TonduLopezMuscle;
use exo_model::hysteresis::{BraidFriction, MuscleMotion};
use exo_model::pam_pair::{self, Side};
use exo_rig::{SimDrive, SimMuscle, SimPamPair};

/// A fixed transport delay of whole substeps: a ring of the last setpoints, allocated once.
#[derive(Debug, Clone)]
pub(crate) struct DelayLine {
    /// The last `len` inputs, oldest at `head`; empty for no delay.
    ring: Box<[f64]>,
    head: usize,
}

impl DelayLine {
    /// A delay of `steps` pushes, holding `initial` (valves start vented: 0).
    pub(crate) fn new(steps: usize, initial: f64) -> DelayLine {
        DelayLine {
            ring: vec![initial; steps].into_boxed_slice(),
            head: 0,
        }
    }

    /// Forgets what is on its way: every slot holds `x`. Allocates nothing.
    pub(crate) fn fill(&mut self, x: f64) {
        self.ring.fill(x);
    }

    /// Pushes this step's input and returns the one of `len` pushes ago. Allocates nothing.
    pub(crate) fn push(&mut self, x: f64) -> f64 {
        let Some(slot) = self.ring.get_mut(self.head) else {
            return x;
        };
        let out = core::mem::replace(slot, x);
        self.head += 1;
        if self.head == self.ring.len() {
            self.head = 0;
        }
        out
    }
}

/// The valve's update for one substep, shared by every valve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ValveStep {
    /// First-order blending factor `1 - exp(-h / tau)`.
    pub(crate) alpha: f64,
    /// Largest pressure change in one substep, Pa (infinite without a rate limit).
    pub(crate) max_dp_pa: f64,
}

/// How a muscle's length and pull depend on the joint angle.
#[derive(Debug, Clone, Copy)]
pub(crate) enum MuscleGeometry {
    /// Over a pulley of radius `r`: `eps = eps_0 + r q / L`, torque `F r`.
    Pulley(SimMuscle),
    /// One side of an antagonistic pair, 002_c170167d71e28068.txt eq. (5)-(9); `flexor`
    /// pulls towards `+q` (its `phi` falls as `q` grows), the extensor towards `-q`.
    PairSide { pair: SimPamPair, flexor: bool },
}

impl MuscleGeometry {
    /// Muscle length along its line of pull at joint angle `q_rad`, and the signed lever: the
    /// joint torque per newton of pull (m, positive towards `+q`).
    fn length_and_lever(&self, q_rad: f64) -> (f64, f64) {
        match *self {
            MuscleGeometry::Pulley(m) => (
                m.pam_length_m * (1.0 - m.precontraction) - m.pulley_radius_m * q_rad,
                m.pulley_radius_m,
            ),
            MuscleGeometry::PairSide { pair, flexor } => {
                let side = if flexor { Side::Flexor } else { Side::Extensor };
                pam_pair::length_and_lever(&pair.geometry, side, q_rad)
            }
        }
    }

    /// Contraction `eps` at joint angle `q_rad`, 1.
    pub(crate) fn contraction(&self, q_rad: f64) -> f64 {
        let (length, _) = self.length_and_lever(q_rad);
        match *self {
            MuscleGeometry::Pulley(m) => 1.0 - length / m.pam_length_m,
            MuscleGeometry::PairSide { pair, .. } => 1.0 - length / pair.rest_length_m,
        }
    }

    /// Joint torque per newton of pull at `q_rad`, m (signed, see `length_and_lever`).
    pub(crate) fn lever_m(&self, q_rad: f64) -> f64 {
        self.length_and_lever(q_rad).1
    }
}

/// A muscle fed by a pressure regulator (transport delay, first-order lag, rate limit), with
/// optional braid friction.
#[derive(Debug, Clone)]
pub(crate) struct Muscle {
    pub(crate) model: TonduLopezMuscle,
    pub(crate) geometry: MuscleGeometry,
    pub(crate) pressure_max_pa: f64,
    /// Muscle pressure now, Pa.
    pub(crate) pressure_pa: f64,
    /// Setpoints on their way through the valve's transport delay.
    pub(crate) delay: DelayLine,
    /// Braid friction (hysteresis), `None` when `[sim.pam.hysteresis]` is disabled.
    pub(crate) friction: Option<BraidFriction>,
    /// Braid friction force now (from the last substep), N; 0 without hysteresis.
    pub(crate) friction_n: f64,
}

impl Muscle {
    /// Pulling force at angle `q_rad` with the present pressure and friction, N (>= 0: the
    /// friction only takes from or adds to the pull; the muscle never pushes).
    pub(crate) fn force_n(&self, q_rad: f64) -> f64 {
        let pull = self
            .model
            .force_n(self.pressure_pa, self.geometry.contraction(q_rad));
        (pull - self.friction_n).max(0.0)
    }

    /// Joint torque in `+q` at angle `q_rad`, N m.
    pub(crate) fn torque_nm(&self, q_rad: f64) -> f64 {
        self.force_n(q_rad) * self.geometry.lever_m(q_rad)
    }

    /// One substep of the valve towards `setpoint_pa`, then of the braid friction at `q_rad`.
    fn substep(&mut self, h_s: f64, valve: ValveStep, setpoint_pa: f64, q_rad: f64) {
        let setpoint = self.delay.push(setpoint_pa);
        let dp =
            (valve.alpha * (setpoint - self.pressure_pa)).clamp(-valve.max_dp_pa, valve.max_dp_pa);
        self.pressure_pa += dp;
        if let Some(friction) = &mut self.friction {
            let motion = MuscleMotion {
                contraction: self.geometry.contraction(q_rad),
                pressure_pa: self.pressure_pa,
            };
            self.friction_n = friction.step(motion, h_s);
        }
    }

    /// Forgets the friction history at angle `q_rad` (after the joint state was forced).
    fn reset_friction(&mut self, q_rad: f64) {
        let contraction = self.geometry.contraction(q_rad);
        if let Some(friction) = &mut self.friction {
            friction.reset(contraction);
        }
        self.friction_n = 0.0;
    }
}

/// A servo drive in cyclic synchronous torque mode behind a gear (001_39357a64c1087311.txt):
/// a current loop of finite bandwidth, torque ripple and cogging with the rotor position,
/// and gear friction that grows with the transmitted torque.
#[derive(Debug, Clone)]
pub(crate) struct Motor {
    pub(crate) torque_max_nm: f64,
    pub(crate) params: SimDrive,
    /// Torque the drive was last told to make (clamped), N m.
    pub(crate) command_nm: f64,
    /// Motor torque now, after the current loop's lag, N m.
    pub(crate) torque_nm: f64,
    /// The current loop's blending factor per substep of the present step,
    /// `1 - exp(-h 2 pi f)` (1: instant).
    pub(crate) alpha: f64,
}

impl Motor {
    /// Torque reaching the link in `+q` at angle `q_rad`, before gear friction, N m:
    /// `tau (1 + a_r sin(N q)) + T_cog sin(N q)`.
    pub(crate) fn torque_at_nm(&self, q_rad: f64) -> f64 {
        let p = &self.params;
        if p.ripple_per_rev == 0.0 {
            return self.torque_nm;
        }
        let s = (p.ripple_per_rev * q_rad).sin();
        self.torque_nm * (1.0 + p.ripple_fraction * s) + p.cogging_nm * s
    }

    /// Gear friction level now: a Coulomb friction proportional to the transmitted torque, N m.
    pub(crate) fn gear_friction_nm(&self) -> f64 {
        self.params.load_friction_fraction * self.torque_nm.abs()
    }
}

/// What drives one joint.
// NOTE: kept unboxed: joints live in one Vec built once, and a box would put a pointer
// chase into every substep.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum Actuator {
    /// One valve and muscle; the effort is its pressure setpoint, Pa.
    Single(Muscle),
    /// Two valves and muscles around the nominal pressure `P0`; the effort is `dP`, Pa.
    Pair {
        flexor: Muscle,
        extensor: Muscle,
        nominal_pa: f64,
    },
    /// Servo drive; the effort is a torque, N m.
    Motor(Motor),
}

/// The setpoints of one joint's actuator for a step, from its effort.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Setpoint {
    /// Pressure setpoints (flexor or single muscle, extensor), Pa; torque command in `[0]`.
    pub(crate) value: [f64; 2],
}

impl Actuator {
    /// Turns an effort into the setpoints of the coming step of substeps `h_s`: pressures
    /// clamped to `[0, pressure_max]`, or a torque clamped to `+/- torque_max`. A non-finite
    /// effort counts as zero (vent, release; a pair returns to its nominal pressure).
    pub(crate) fn begin_step(&mut self, effort: f64, h_s: f64) -> Setpoint {
        let effort = if effort.is_finite() { effort } else { 0.0 };
        match self {
            Actuator::Single(m) => Setpoint {
                value: [effort.clamp(0.0, m.pressure_max_pa), 0.0],
            },
            Actuator::Pair {
                flexor,
                extensor,
                nominal_pa,
            } => Setpoint {
                value: [
                    (*nominal_pa + effort).clamp(0.0, flexor.pressure_max_pa),
                    (*nominal_pa - effort).clamp(0.0, extensor.pressure_max_pa),
                ],
            },
            Actuator::Motor(motor) => {
                let bandwidth = motor.params.bandwidth_hz;
                motor.alpha = if bandwidth > 0.0 {
                    -(-h_s * core::f64::consts::TAU * bandwidth).exp_m1()
                } else {
                    1.0
                };
                motor.command_nm = effort.clamp(-motor.torque_max_nm, motor.torque_max_nm);
                Setpoint {
                    value: [motor.command_nm, 0.0],
                }
            }
        }
    }

    /// Advances the actuator's own state (valves, braid friction, current loop) by one
    /// substep `h_s` (the one given to [`begin_step`](Self::begin_step)) at `q_rad`.
    pub(crate) fn substep(&mut self, h_s: f64, valve: ValveStep, setpoint: Setpoint, q_rad: f64) {
        match self {
            Actuator::Single(m) => m.substep(h_s, valve, setpoint.value[0], q_rad),
            Actuator::Pair {
                flexor, extensor, ..
            } => {
                flexor.substep(h_s, valve, setpoint.value[0], q_rad);
                extensor.substep(h_s, valve, setpoint.value[1], q_rad);
            }
            Actuator::Motor(motor) => {
                motor.torque_nm += motor.alpha * (setpoint.value[0] - motor.torque_nm);
            }
        }
    }

    /// Actuator torque on the link in `+q` at angle `q_rad`, N m (gear friction excluded:
    /// it depends on the velocity and is taken with the joint friction).
    pub(crate) fn torque_nm(&self, q_rad: f64) -> f64 {
        match self {
            Actuator::Single(m) => m.torque_nm(q_rad),
            Actuator::Pair {
                flexor, extensor, ..
            } => flexor.torque_nm(q_rad) + extensor.torque_nm(q_rad),
            Actuator::Motor(motor) => motor.torque_at_nm(q_rad),
        }
    }

    /// Where a motor's own position sensor sees the joint when `transmitted_nm` passes the
    /// gear, rad: ahead of the link by the gear's wind-up (none for a rigid gear, or a
    /// muscle).
    pub(crate) fn drive_position_rad(&self, q_rad: f64, transmitted_nm: f64) -> f64 {
        match self {
            Actuator::Motor(motor) if motor.params.gear_stiffness_nm_per_rad > 0.0 => {
                q_rad + transmitted_nm / motor.params.gear_stiffness_nm_per_rad
            }
            _ => q_rad,
        }
    }

    /// Extra Coulomb friction the actuator adds to the joint now, N m (gear friction).
    pub(crate) fn coulomb_nm(&self) -> f64 {
        match self {
            Actuator::Motor(motor) => motor.gear_friction_nm(),
            _ => 0.0,
        }
    }

    /// The pressure the valve feedback shows: the muscle's, or flexor minus extensor for a
    /// pair, Pa; 0 for a motor.
    pub(crate) fn pressure_pa(&self) -> f64 {
        match self {
            Actuator::Single(m) => m.pressure_pa,
            Actuator::Pair {
                flexor, extensor, ..
            } => flexor.pressure_pa - extensor.pressure_pa,
            Actuator::Motor(_) => 0.0,
        }
    }

    /// The pulls the muscles' load cells carry (flexor or single muscle, extensor), N.
    pub(crate) fn muscle_forces_n(&self, q_rad: f64) -> [f64; 2] {
        match self {
            Actuator::Single(m) => [m.force_n(q_rad), 0.0],
            Actuator::Pair {
                flexor, extensor, ..
            } => [flexor.force_n(q_rad), extensor.force_n(q_rad)],
            Actuator::Motor(_) => [0.0, 0.0],
        }
    }

    /// Sets the nominal pressure `P0` of a pair (Pa, clamped to `[0, pressure_max]`);
    /// ignored by the other kinds.
    pub(crate) fn set_nominal_pressure(&mut self, pressure_pa: f64) {
        if let Actuator::Pair {
            flexor, nominal_pa, ..
        } = self
            && pressure_pa.is_finite()
        {
            *nominal_pa = pressure_pa.clamp(0.0, flexor.pressure_max_pa);
        }
    }

    /// Forgets the muscles' friction history at `q_rad`.
    pub(crate) fn reset_friction(&mut self, q_rad: f64) {
        match self {
            Actuator::Single(m) => m.reset_friction(q_rad),
            Actuator::Pair {
                flexor, extensor, ..
            } => {
                flexor.reset_friction(q_rad);
                extensor.reset_friction(q_rad);
            }
            Actuator::Motor(_) => {}
        }
    }
}

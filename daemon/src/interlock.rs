//! The in-loop interlock: limit checks, the stop latch and the stop behaviour.
//!
//! A control law cannot bypass it: every effort the law computes passes through
//! [`Interlock::filter`] before it reaches the devices, and once a stop is latched only
//! [`Interlock::reset`] (with the cause gone) releases it.
//!
//! ```text
//!  Disabled --enable--> Enabled --trip(cause)--> Stopping --behaviour done--> Stopped
//!     ^                    |                        (ramp runs here)            |
//!     +-----disable--------+                                                     |
//!     +---------------------------- reset (cause gone) -------------------------+
//! ```

use exo_control::JointState;
use exo_ipc::{SensorFault, StopCause, StopState};
use exo_rig::{JointLimits, MAX_JOINTS, Rig, StopBehaviour};

/// Limits, latch and stop behaviour of a rig.
#[derive(Debug, Clone)]
pub struct Interlock {
    limits: [JointLimits; MAX_JOINTS],
    joint_count: usize,
    behaviour: StopBehaviour,
    period_s: f64,
    state: StopState,
    cause: StopCause,
    effort_at_trip: [f64; MAX_JOINTS],
    stopping_s: f64,
    stopping_cycles: u64,
}

impl Interlock {
    /// The interlock of `rig`, starting `Disabled`.
    pub fn new(rig: &Rig) -> Interlock {
        let mut limits = [JointLimits {
            min_rad: 0.0,
            max_rad: 0.0,
            max_velocity_rad_s: 0.0,
        }; MAX_JOINTS];
        for (slot, joint) in limits.iter_mut().zip(&rig.joints) {
            *slot = joint.limits;
        }
        Interlock {
            limits,
            joint_count: rig.joints.len(),
            behaviour: rig.stop,
            period_s: rig.period_ns as f64 * 1e-9,
            state: StopState::Disabled,
            cause: StopCause::None,
            effort_at_trip: [0.0; MAX_JOINTS],
            stopping_s: 0.0,
            stopping_cycles: 0,
        }
    }

    /// Enable/stop state.
    pub fn state(&self) -> StopState {
        self.state
    }

    /// Cause of the latest stop.
    pub fn cause(&self) -> StopCause {
        self.cause
    }

    /// Whether a stop is being applied or is latched.
    pub fn is_stopped(&self) -> bool {
        matches!(self.state, StopState::Stopping | StopState::Stopped)
    }

    /// Lets the law drive the actuators, unless a stop is latched (then returns false).
    pub fn enable(&mut self) -> bool {
        if self.is_stopped() {
            return false;
        }
        self.state = StopState::Enabled;
        true
    }

    /// Back to zero effort with the law idle; a latched stop stays latched.
    pub fn disable(&mut self) {
        if self.state == StopState::Enabled {
            self.state = StopState::Disabled;
        }
    }

    /// Releases a latched stop back to `Disabled`. The caller has checked that its cause is
    /// gone (see `Cycle`'s reset); other limits are checked again on enable.
    pub fn reset(&mut self) {
        if self.is_stopped() {
            self.state = StopState::Disabled;
        }
    }

    /// First limit violation in `joints`, if any. Non-finite readings count as violations.
    pub fn check(&self, joints: &[JointState]) -> Option<StopCause> {
        joints
            .iter()
            .take(self.joint_count)
            .enumerate()
            .find_map(|(j, joint)| self.check_joint(j, joint))
    }

    /// The limit violation of joint `j` in state `joint`, if any.
    pub fn check_joint(&self, j: usize, joint: &JointState) -> Option<StopCause> {
        let limits = self.limits.get(j).filter(|_| j < self.joint_count)?;
        let joint_index = j as u8;
        if !(joint.q_rad.is_finite() && joint.dq_rad_s.is_finite()) {
            return Some(StopCause::SensorInvalid {
                joint: joint_index,
                sensor: SensorFault::NotFinite,
            });
        }
        if !(limits.min_rad..=limits.max_rad).contains(&joint.q_rad) {
            return Some(StopCause::JointLimit { joint: joint_index });
        }
        if joint.dq_rad_s.abs() > limits.max_velocity_rad_s {
            return Some(StopCause::VelocityLimit { joint: joint_index });
        }
        None
    }

    /// Latches a stop (the first cause is kept). `effort_now` is what the actuators have now;
    /// the stop behaviour starts from it. A disabled rig latches too (an explicit stop, a
    /// sensor fault).
    pub fn trip(&mut self, cause: StopCause, effort_now: &[f64]) {
        if self.is_stopped() {
            return;
        }
        self.cause = cause;
        self.state = StopState::Stopping;
        self.stopping_s = 0.0;
        self.stopping_cycles = 0;
        let n = self.joint_count;
        self.effort_at_trip[..n].copy_from_slice(&effort_now[..n]);
    }

    /// Replaces `effort` by what the state allows: zero when disabled, the law's effort when
    /// enabled, the stop behaviour when stopping or stopped. Call once per cycle.
    pub fn filter(&mut self, effort: &mut [f64]) {
        let effort = &mut effort[..self.joint_count];
        match self.state {
            StopState::Enabled => {}
            StopState::Disabled => effort.fill(0.0),
            StopState::Stopping | StopState::Stopped => {
                let scale = match self.behaviour {
                    StopBehaviour::Vent => 0.0,
                    StopBehaviour::Hold => 1.0,
                    StopBehaviour::Ramp { duration_s } => {
                        (1.0 - self.stopping_s / duration_s).max(0.0)
                    }
                };
                for (out, at_trip) in effort.iter_mut().zip(&self.effort_at_trip) {
                    *out = at_trip * scale;
                }
                if self.state == StopState::Stopping {
                    let done = match self.behaviour {
                        StopBehaviour::Vent | StopBehaviour::Hold => true,
                        StopBehaviour::Ramp { duration_s } => {
                            self.stopping_s >= duration_s - 0.5 * self.period_s
                        }
                    };
                    if done {
                        self.state = StopState::Stopped;
                    }
                    self.stopping_s += self.period_s;
                    self.stopping_cycles += 1;
                }
            }
        }
    }

    /// Effort the actuators had when the latest stop tripped (Pa or N m per joint).
    pub fn effort_at_trip(&self) -> &[f64] {
        &self.effort_at_trip[..self.joint_count]
    }

    /// Cycles the latest stop spent in `Stopping` (its behaviour running).
    pub fn stopping_cycles(&self) -> u64 {
        self.stopping_cycles
    }

    /// Cycles the stop behaviour takes from trip to `Stopped`.
    pub fn stop_cycles(&self) -> u64 {
        match self.behaviour {
            StopBehaviour::Vent | StopBehaviour::Hold => 1,
            StopBehaviour::Ramp { duration_s } => (duration_s / self.period_s).round() as u64 + 1,
        }
    }
}

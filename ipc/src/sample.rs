//! The state sample the real-time thread publishes every cycle.

use iceoryx2::prelude::ZeroCopySend;

use crate::{LAYOUT_VERSION, MAX_JOINTS, StopCause, StopState};

/// One joint in a [`StateSample`]. SI units; `effort_command` is in the joint actuator's
/// effort unit (Pa for a valve, N m for a torque drive).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
pub struct JointSample {
    /// Measured position, rad.
    pub q_rad: f64,
    /// Estimated velocity, rad/s.
    pub dq_rad_s: f64,
    /// Reference position, rad.
    pub reference_rad: f64,
    /// Tracking error, reference - measured, rad.
    pub error_rad: f64,
    /// Measured joint torque (0 without a torque sensor), N m.
    pub torque_nm: f64,
    /// Effort sent to the actuator this cycle (after interlocks), Pa or N m.
    pub effort_command: f64,
    /// Measured valve pressure (0 for a torque drive), Pa.
    pub pressure_pa: f64,
    /// Torque the person puts on the joint through the cuff, cuff force times lever
    /// (0 without a cuff sensor), N m in `+q`.
    pub interaction_nm: f64,
    /// Pull of a pair's muscles on their load cells, flexor then extensor (0 without
    /// load cells), N.
    pub muscle_force_n: [f64; 2],
    /// Nominal pressure `P0` of an antagonistic pair sent this cycle, the law's or the rig
    /// file's, as its valves' DAC sets it (0 for a joint that is not a pair), Pa.
    pub nominal_pressure_pa: f64,
    /// The active law's estimate of the torque the person puts on the joint (0 while the
    /// law's output is not applied, or for a law that makes none), N m in `+q`.
    pub human_torque_nm: f64,
    /// The joint's compliance as the active law sets it (0 while the law's output is not
    /// applied, or for a law that sets none), rad/(N m).
    pub compliance_rad_per_nm: f64,
    /// The proportional gain of the active law's outer loop this cycle (the fuzzy
    /// schedule's under `fuzzy-zero-force`; 0 while the law's output is not applied, or for
    /// a law without one), N m per N m.
    pub outer_loop_kp: f64,
}

/// Loop timing of the cycle that produced a sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub struct LoopStats {
    /// How late the thread woke after its deadline, ns.
    pub wake_latency_ns: u64,
    /// Time from wake-up to the end of the work of the previous cycle, ns.
    pub compute_ns: u64,
    /// Cycles so far that finished after their next deadline.
    pub overruns: u64,
    /// Deadlines skipped because the thread woke too late for them.
    pub missed_deadlines: u64,
    /// Samples dropped so far because the ring to the IPC thread was full.
    pub sample_overflows: u64,
    /// Cycles so far in which the bus delivered no valid image.
    pub bus_errors: u64,
    /// Round trip of the bus's latest completed exchange, ns (0 on a bus that does not
    /// measure it, such as the virtual bus).
    pub bus_round_trip_ns: u64,
}

/// Everything one cycle saw and did. Published on `exo/<rig>/state` every cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("exo.StateSample.v9")]
pub struct StateSample {
    /// [`LAYOUT_VERSION`] of the writer.
    pub layout_version: u32,
    /// Valid entries in `joints`.
    pub joint_count: u32,
    /// Cycle number, contiguous from 0; a gap means lost samples.
    pub sequence: u64,
    /// CLOCK_MONOTONIC at the cycle's deadline, ns.
    pub monotonic_ns: u64,
    /// Active control law, as its index in `exo_rig::LawKind::ALL`.
    pub mode: u8,
    /// Enable and stop state.
    pub stop_state: StopState,
    /// Cause of the latest stop.
    pub stop_cause: StopCause,
    /// Send time of the newest supervisor heartbeat exod has seen (CLOCK_MONOTONIC, ns);
    /// 0 before the first.
    pub supervisor_heartbeat_ns: u64,
    /// Loop timing.
    pub stats: LoopStats,
    /// Per joint, in rig order.
    pub joints: [JointSample; MAX_JOINTS],
}

impl Default for StateSample {
    fn default() -> Self {
        StateSample {
            layout_version: LAYOUT_VERSION,
            joint_count: 0,
            sequence: 0,
            monotonic_ns: 0,
            mode: 0,
            stop_state: StopState::Disabled,
            stop_cause: StopCause::None,
            supervisor_heartbeat_ns: 0,
            stats: LoopStats::default(),
            joints: [JointSample::default(); MAX_JOINTS],
        }
    }
}

impl StateSample {
    /// The valid joints.
    pub fn joints(&self) -> &[JointSample] {
        &self.joints[..(self.joint_count as usize).min(MAX_JOINTS)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_the_one_of_this_version() {
        // v9 (seven u64 of loop statistics): fourteen f64 per joint, no padding; a change
        // here is a change of LAYOUT_VERSION.
        assert_eq!(LAYOUT_VERSION, 9);
        assert_eq!(size_of::<LoopStats>(), 7 * 8);
        assert_eq!(size_of::<JointSample>(), 14 * 8);
        assert_eq!(align_of::<JointSample>(), 8);
        assert_eq!(core::mem::offset_of!(JointSample, interaction_nm), 7 * 8);
        assert_eq!(core::mem::offset_of!(JointSample, muscle_force_n), 8 * 8);
        assert_eq!(
            core::mem::offset_of!(JointSample, nominal_pressure_pa),
            10 * 8
        );
        assert_eq!(core::mem::offset_of!(JointSample, human_torque_nm), 11 * 8);
        assert_eq!(
            core::mem::offset_of!(JointSample, compliance_rad_per_nm),
            12 * 8
        );
        assert_eq!(core::mem::offset_of!(JointSample, outer_loop_kp), 13 * 8);
        assert_eq!(
            core::mem::offset_of!(StateSample, joints) + MAX_JOINTS * size_of::<JointSample>(),
            size_of::<StateSample>()
        );
    }
}

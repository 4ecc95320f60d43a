//! The bus trait and its process images.

use exo_rig::MAX_JOINTS;

/// Raw inputs of one cycle, one slot per joint in rig order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputImage {
    /// Frame counter of the bus; it advances by one per fresh image.
    pub frame: u32,
    /// Signed multi-turn encoder count.
    pub encoder_counts: [i32; MAX_JOINTS],
    /// A torque drive's own position count (0 when the drive's position is not read).
    pub drive_position_counts: [i32; MAX_JOINTS],
    /// Pressure feedback ADC count (0 when the joint has no valve).
    pub pressure_counts: [i16; MAX_JOINTS],
    /// Torque-sensor ADC count (0 when the joint has no sensor).
    pub torque_counts: [i16; MAX_JOINTS],
    /// Cuff force-sensor ADC count (0 when the joint has no cuff sensor).
    pub cuff_counts: [i16; MAX_JOINTS],
    /// Load-cell ADC counts of a pair's muscles, flexor then extensor (0 when the joint has
    /// no load cells).
    pub load_cell_counts: [[i16; 2]; MAX_JOINTS],
}

/// Raw outputs of one cycle, one slot per joint in rig order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OutputImage {
    /// Valve-setpoint DAC count, or drive torque count.
    pub command_counts: [i32; MAX_JOINTS],
    /// An antagonistic pair's nominal pressure `P0`, one count per pascal (0 for a joint that
    /// is not a pair). The bus sets the flexor to `P0 + dP` and the extensor to `P0 - dP`,
    /// `dP` from `command_counts`, on the valves' DAC.
    pub nominal_counts: [i32; MAX_JOINTS],
}

/// What can go wrong on a bus. `Copy` and allocation-free: it is raised in the RT thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    /// Fewer devices answered than expected.
    #[error("working counter {received}, expected {expected}")]
    WorkingCounter {
        /// Expected working counter.
        expected: u16,
        /// Received working counter.
        received: u16,
    },
    /// No frame came back in time.
    #[error("bus timeout")]
    Timeout,
    /// A device on the bus is not in its operational state.
    #[error("SubDevice at position {position} is not in OP (AL state {al_state:#04x})")]
    NotOperational {
        /// Position of the first such device in the segment.
        position: u16,
        /// The state it reported (EtherCAT AL state code).
        al_state: u8,
    },
    /// The network link is down.
    #[error("the bus's link is down")]
    LinkDown,
    /// The hardware E-stop chain is open.
    #[error("the hardware E-stop chain is open")]
    EStopOpen,
}

/// A fieldbus as the control loop sees it: one receive and one send per cycle.
///
/// Neither call may allocate, lock or block longer than the bus round trip.
pub trait Bus: Send {
    /// Fills `input` with the newest raw inputs.
    ///
    /// # Errors
    /// [`BusError`] when no valid image could be read this cycle.
    fn receive(&mut self, input: &mut InputImage) -> Result<(), BusError>;

    /// Sends `output` to the devices.
    ///
    /// # Errors
    /// [`BusError`] when the image could not be delivered.
    fn send(&mut self, output: &OutputImage) -> Result<(), BusError>;

    /// The bus's cycle statistics, for buses that keep them.
    fn stats(&self) -> Option<&crate::BusStats> {
        None
    }

    /// How far to move the next cycle's deadline, ns, so that the cycle keeps its phase to a
    /// clock of the bus's own (EtherCAT's distributed clocks); 0 on a bus without one.
    fn deadline_correction_ns(&self) -> i64 {
        0
    }

    /// Simulated buses only: an external torque on `joint` (a person pushing, a disturbance)
    /// for the next `injection.cycles` cycles. Real buses refuse.
    ///
    /// # Errors
    /// [`NotSimulated`] on a bus that drives real hardware.
    fn inject_torque(&mut self, joint: usize, injection: Injection) -> Result<(), NotSimulated> {
        let _ = (joint, injection);
        Err(NotSimulated)
    }
}

/// An external torque applied to a simulated joint: built up linearly over `ramp_cycles`,
/// then held, removed after `cycles` cycles in all.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Injection {
    /// Torque once built up, N m (positive in the joint's positive direction).
    pub torque_nm: f64,
    /// Cycles over which the torque grows from 0 (0 = a step).
    pub ramp_cycles: u64,
    /// Cycles the injection lasts in all.
    pub cycles: u64,
}

impl Injection {
    /// The torque in cycle `elapsed` (0-based) of the injection, N m.
    pub fn torque_at(&self, elapsed: u64) -> f64 {
        if elapsed >= self.cycles {
            0.0
        } else if elapsed < self.ramp_cycles {
            self.torque_nm * (elapsed + 1) as f64 / self.ramp_cycles as f64
        } else {
            self.torque_nm
        }
    }
}

/// A simulator-only request reached a bus that drives real hardware.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("this bus drives real hardware; injection is for the virtual bus only")]
pub struct NotSimulated;

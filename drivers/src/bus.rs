//! The bus trait and its process images.

use exo_rig::MAX_JOINTS;

/// Raw inputs of one cycle, one slot per joint in rig order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputImage {
    /// Frame counter of the bus; it advances by one per fresh image.
    pub frame: u32,
    /// Signed multi-turn encoder count.
    pub encoder_counts: [i32; MAX_JOINTS],
    /// Pressure feedback ADC count (0 when the joint has no valve).
    pub pressure_counts: [i16; MAX_JOINTS],
    /// Torque-sensor ADC count (0 when the joint has no sensor).
    pub torque_counts: [i16; MAX_JOINTS],
}

/// Raw outputs of one cycle, one slot per joint in rig order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OutputImage {
    /// Valve-setpoint DAC count, or drive torque count.
    pub command_counts: [i32; MAX_JOINTS],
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
}

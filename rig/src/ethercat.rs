//! An EtherCAT segment as the rig file describes it (`[bus] kind = "ethercat"` and its
//! `[[bus.subdevices]]`): the SubDevices in segment order, the identity each must show, and
//! which joint signal each terminal channel carries.
//!
//! The process data of each terminal kind is fixed (docs/ethercat.md), little-endian, in
//! channel order: what the rig file chooses is which signal sits on which channel.

/// Most SubDevices a segment may have; fixed so that the cycle works on fixed-size arrays.
pub const MAX_SUBDEVICES: usize = 16;

/// Most channels one analog terminal may have.
pub const MAX_ANALOG_CHANNELS: usize = 8;

/// Most channels one encoder terminal may have.
pub const MAX_ENCODER_CHANNELS: usize = 4;

/// The EtherCAT bus (`[bus] kind = "ethercat"`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EtherCatSegment {
    /// Network interface the segment hangs on (`interface`).
    pub interface: String,
    /// Use the SubDevices' distributed clocks (`distributed_clocks`, default false).
    pub distributed_clocks: bool,
    /// Static drift compensation frames (FRMW of the reference clock's system time) sent at
    /// start-up when `distributed_clocks` (`dc_static_sync_iterations`, 0..=100000, default
    /// 1000).
    pub dc_static_sync_iterations: u32,
    /// A cycle whose frame has not come back after this is a lost frame (`reply_timeout_us`,
    /// 50..=period, default half the period), ns.
    pub reply_timeout_ns: u64,
    /// This many bad cycles in a row (lost frame, wrong working counter, a SubDevice out of
    /// OP) stop the rig (`max_bad_cycles`, 1..=1000, default 3).
    pub max_bad_cycles: u32,
    /// Start-up (scan to OP) must finish within this (`startup_timeout_ms`, default 5000), ns.
    pub startup_timeout_ns: u64,
    /// The SubDevices, index = position in the segment (`[[bus.subdevices]]`).
    pub subdevices: Vec<SubDeviceConfig>,
}

/// One SubDevice of the segment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubDeviceConfig {
    /// Name used in messages (`name`).
    pub name: String,
    /// Position in the segment, 0 next to the MainDevice (`position`).
    pub position: u16,
    /// The identity the SubDevice must report.
    pub identity: SubDeviceIdentity,
    /// What kind of terminal it is and what its channels carry.
    pub terminal: Terminal,
}

/// Vendor, product and revision of a SubDevice, as in its SII EEPROM (`vendor_id`,
/// `product_code`, `revision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SubDeviceIdentity {
    /// EtherCAT vendor ID.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Revision number.
    pub revision: u32,
}

impl std::fmt::Display for SubDeviceIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "vendor {:#010x} product {:#010x} revision {:#010x}",
            self.vendor_id, self.product_code, self.revision
        )
    }
}

/// A terminal kind and the signal of each of its channels (`kind`, `channels`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Terminal {
    /// A bus coupler: no process data (`"coupler"`).
    Coupler,
    /// Analog outputs, one `i16` each, 0..=32767 for 0-10 V (`"analog_output"`).
    AnalogOutput {
        /// Per channel, the joint whose valve setpoint it carries (`"JOINT.valve"`) or `None`
        /// (`""`, unused).
        channels: Vec<Option<usize>>,
    },
    /// Analog inputs, one `i16` each (`"analog_input"`).
    AnalogInput {
        /// Per channel, the signal it carries (`"JOINT.pressure"`, `"JOINT.torque"`,
        /// `"JOINT.cuff"`, `"JOINT.load_cell_flexor"`, `"JOINT.load_cell_extensor"`) or
        /// `None` (`""`).
        channels: Vec<Option<AnalogInputSignal>>,
    },
    /// Incremental encoder inputs, one 16-bit counter each that rolls over (`"encoder"`).
    Encoder {
        /// Per channel, the joint whose encoder it counts (`"JOINT"`) or `None` (`""`).
        channels: Vec<Option<usize>>,
    },
    /// A strain-gauge bridge: one `i32` reading, `offset_counts + gain x` the joint torque
    /// sensor's count (`"strain_gauge"`, `joint`, `offset_counts`, `gain`).
    StrainGauge {
        /// The joint whose torque it measures.
        joint: usize,
        /// Reading at zero torque (`offset_counts`).
        offset_counts: i32,
        /// Bridge counts per torque-sensor count (`gain`, non-zero).
        gain: i32,
    },
    /// Eight digital inputs in one byte (`"digital_input"`).
    DigitalInput {
        /// The input that carries the hardware E-stop chain, high while the chain is closed
        /// (`estop_channel`, 0..=7, optional): low is a protective stop.
        estop_channel: Option<u8>,
    },
}

/// The signal of one analog input channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AnalogInputSignal {
    /// The joint valve's pressure feedback.
    Pressure {
        /// Joint index.
        joint: usize,
    },
    /// The joint torque sensor.
    Torque {
        /// Joint index.
        joint: usize,
    },
    /// The joint's cuff force sensor.
    Cuff {
        /// Joint index.
        joint: usize,
    },
    /// A load cell of the joint's muscle pair (0 the flexor, 1 the extensor).
    LoadCell {
        /// Joint index.
        joint: usize,
        /// 0 the flexor, 1 the extensor.
        muscle: usize,
    },
}

impl Terminal {
    /// Name of the kind in rig files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Terminal::Coupler => "coupler",
            Terminal::AnalogOutput { .. } => "analog_output",
            Terminal::AnalogInput { .. } => "analog_input",
            Terminal::Encoder { .. } => "encoder",
            Terminal::StrainGauge { .. } => "strain_gauge",
            Terminal::DigitalInput { .. } => "digital_input",
        }
    }

    /// Bytes of process data the terminal sends to the MainDevice (its inputs).
    pub fn input_bytes(&self) -> usize {
        match self {
            Terminal::Coupler | Terminal::AnalogOutput { .. } => 0,
            Terminal::AnalogInput { channels } => 2 * channels.len(),
            Terminal::Encoder { channels } => 2 * channels.len(),
            Terminal::StrainGauge { .. } => 4,
            Terminal::DigitalInput { .. } => 1,
        }
    }

    /// Bytes of process data the terminal receives from the MainDevice (its outputs).
    pub fn output_bytes(&self) -> usize {
        match self {
            Terminal::AnalogOutput { channels } => 2 * channels.len(),
            _ => 0,
        }
    }
}

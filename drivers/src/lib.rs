//! The bus and device layer.
//!
//! A [`Bus`] moves fixed-size process images: [`InputImage`] (raw encoder counts, ADC
//! counts) in, [`OutputImage`] (DAC or drive counts) out. [`Devices`] turns raw counts into
//! SI joint states and SI efforts into raw counts, using the device profiles of the rig file,
//! so the same code serves the virtual bus and the real ones.

mod bus;
mod devices;
pub mod ethercat;
mod histogram;
mod profiles;
mod virtual_bus;

pub use bus::{Bus, BusError, Injection, InputImage, NotSimulated, OutputImage};
pub use devices::{DeviceFault, DeviceFaultKind, Devices, JointMeasurement};
pub use ethercat::{BusStats, DcStats, EtherCatBus};
pub use histogram::Histogram;
pub use profiles::{
    CuffSensorProfile, EncoderProfile, LoadCellProfile, PressureFeedbackProfile, SetpointProfile,
    TorqueSensorProfile,
};
pub use virtual_bus::VirtualBus;

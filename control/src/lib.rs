//! Control laws, trajectories and estimators.
//!
//! Everything here is a pure state machine: no I/O, no clock, no threads, no allocation after
//! construction. Time enters only as the `dt_s` and `t_s` arguments the caller passes, so a
//! recording replayed offline gives the same outputs as the live loop.

pub mod ann_ukf;
mod declared;
pub mod filter;
pub mod fuzzy;
pub mod impedance;
pub mod law;
pub mod lead_in;
pub mod metrics;
pub mod pd;
pub mod pid;
pub mod repetitive;
pub mod table;
pub mod task_space;
pub mod trajectory;
pub mod velocity;
pub mod weight_support;
pub mod zero_force;

pub use ann_ukf::{AnnUkfAxis, AnnUkfConfig, AnnUkfLaw};
pub use impedance::{EstimatorFilter, ImpedanceLaw, RecordedCycle, training_examples};
pub use law::{
    ControlLaw, JointReference, JointReport, JointState, LawInput, LawOutput, ParamSpec,
    Repetition, build_law, law_available, law_params,
};
pub use lead_in::LeadIn;
pub use metrics::TrackingMetrics;
pub use pd::PdLaw;
pub use pid::{Pid, PidLaw};
pub use repetitive::RepetitiveLearning;
pub use table::{ReferenceTable, TableError};
pub use task_space::{Circle, TaskError, TaskSampling, TaskTrajectory};
pub use trajectory::{Trajectory, TrajectorySpec, TrajectorySpecError};
pub use velocity::VelocityFilter;
pub use weight_support::{FeedForwardTerms, WeightSupportLaw};
pub use zero_force::ZeroForceLaw;

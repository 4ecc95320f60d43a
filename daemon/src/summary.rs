//! The summary a run leaves behind (`--summary-json`): counts, timing distributions in us,
//! the stop, and per-joint tracking in degrees (human units: this is a report).

use exo_drivers::{BusStats, DcStats, Histogram};
use exo_ipc::StopState;
use exo_rig::{LawKind, Rig, StopBehaviour};
use serde::Serialize;

use crate::cycle::Cycle;
use crate::rt::RtStatus;

/// Degrees per radian (ISE scales with its square).
const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// Quantiles of a duration distribution, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantiles {
    /// Median, us.
    pub p50: f64,
    /// 99th percentile, us.
    pub p99: f64,
    /// Maximum, us.
    pub max: f64,
}

impl Quantiles {
    fn of(histogram: &Histogram) -> Quantiles {
        let us = |ns: u64| ns as f64 / 1_000.0;
        Quantiles {
            p50: us(histogram.quantile_ns(0.50)),
            p99: us(histogram.quantile_ns(0.99)),
            max: us(histogram.max_ns()),
        }
    }
}

/// A fieldbus's cycles: round trips and what went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BusSummary {
    /// Frames exchanged.
    pub cycles: u64,
    /// Round trip of the cycle's frame, send to reply, us.
    pub round_trip_us: Quantiles,
    /// Frames that did not come back in time.
    pub frames_lost: u64,
    /// Cycles with a working counter other than expected.
    pub wkc_errors: u64,
    /// Cycles in which a device was not in its operational state.
    pub not_op_cycles: u64,
    /// Distributed clocks, when the rig has them on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dc: Option<DcSummary>,
}

/// The distributed clocks' side of the cycles: the DC system time each cycle's frame read
/// from the reference clock, and where in the SYNC0 period the frame fell (exod's cycle is
/// phase-locked to mid-period).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DcSummary {
    /// SYNC0's period, us.
    pub sync0_period_us: f64,
    /// The DC system time of the last cycle, ns (ethercrab sets the clocks' offsets from its
    /// `ethercat_now` at start-up, `CLOCK_MONOTONIC` less 946684800 ns).
    pub system_time_ns: u64,
    /// Cycles whose DC time was recorded.
    pub cycles: u64,
    /// Where each cycle's frame passed the reference clock after the last SYNC0 pulse, us.
    pub cycle_start_offset_us: Quantiles,
    /// How much faster the DC clock ran than exod's clock over the run, ppm.
    pub drift_ppm: Option<f64>,
    /// Cycles whose DC time did not advance (the reference clock did not answer).
    pub time_errors: u64,
}

impl DcSummary {
    fn of(dc: &DcStats) -> DcSummary {
        let us = |ns: u64| ns as f64 / 1_000.0;
        DcSummary {
            sync0_period_us: us(dc.sync0_period_ns),
            system_time_ns: dc.system_time_ns,
            cycles: dc.offsets().count(),
            cycle_start_offset_us: Quantiles::of(dc.offsets()),
            drift_ppm: dc.drift_ppm(),
            time_errors: dc.time_errors,
        }
    }
}

impl BusSummary {
    fn of(stats: &BusStats) -> BusSummary {
        BusSummary {
            cycles: stats.cycles,
            round_trip_us: Quantiles::of(stats.round_trips()),
            frames_lost: stats.frames_lost,
            wkc_errors: stats.wkc_errors,
            not_op_cycles: stats.not_op_cycles,
            dc: stats.dc.as_ref().map(DcSummary::of),
        }
    }
}

/// What the real-time set-up achieved.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RtSummary {
    /// mlockall succeeded or was not asked for.
    pub memory_locked: bool,
    /// SCHED_FIFO at the configured priority.
    pub fifo: bool,
    /// Pinned as configured.
    pub pinned: bool,
    /// What failed.
    pub problems: Vec<String>,
}

/// How the run stopped.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StopSummary {
    /// `disabled`, `enabled`, `stopping` or `stopped`.
    pub state: &'static str,
    /// Cause of the stop (`run_complete`, `signal`, `joint_limit`, ...).
    pub cause: &'static str,
    /// Joint the cause refers to, by name.
    pub joint: Option<String>,
    /// The control law that faulted (`law_fault` only; its command was not sent).
    pub law: Option<&'static str>,
    /// What the bus reported (`bus_fault` only: `frame_lost`, `working_counter`,
    /// `not_operational`, `link_down`, `send_failed`).
    pub bus_fault: Option<&'static str>,
    /// Position in the segment of the device at fault (`bus_fault` only, when one device's).
    pub bus_position: Option<u16>,
    /// Configured stop behaviour.
    pub behaviour: &'static str,
    /// Cycles the stop behaviour ran from the trip to `stopped`.
    pub stopping_cycles: u64,
    /// The cycle (0-based) in which the stop tripped; `null` when the rig never stopped.
    pub tripped_at_cycle: Option<u64>,
}

/// One joint at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointSummary {
    /// Joint name.
    pub name: String,
    /// Cycles in which the joint followed a trajectory while enabled.
    pub tracked_cycles: u64,
    /// Tracking RMSE over those cycles, deg (000_e3691d2c67c97e6f.txt eq. (10)).
    pub rmse_deg: f64,
    /// Largest absolute tracking error, deg.
    pub max_error_deg: f64,
    /// Mean absolute tracking error, deg (001_39357a64c1087311.txt eq. (13)).
    pub mae_deg: f64,
    /// Coefficient of determination of the measured angle against the reference,
    /// `1 - SS_res / SS_tot` with `SS_tot` the reference's squared deviations about its mean
    /// (see [`exo_control::metrics`]); `null` with no tracked cycles or a constant reference.
    pub r_squared: Option<f64>,
    /// Integral of the absolute error, deg s (004_1d319cf167602594.txt sec. 4).
    pub iae_deg_s: f64,
    /// Integral of time times the absolute error, deg s^2, with `t` from the joint's first
    /// tracked cycle (004_1d319cf167602594.txt sec. 4).
    pub itae_deg_s2: f64,
    /// Integral of the squared error, deg^2 s (004_1d319cf167602594.txt sec. 4).
    pub ise_deg2_s: f64,
    /// Position in the last cycle, deg.
    pub final_q_deg: f64,
    /// Last commanded valve pressure, MPa (valve joints only).
    pub final_valve_setpoint_mpa: Option<f64>,
    /// Valve pressure commanded when the stop tripped, MPa (valve joints only).
    pub valve_setpoint_at_stop_mpa: Option<f64>,
    /// Last commanded drive torque, N m (torque-drive joints only).
    pub final_torque_command_nm: Option<f64>,
    /// Drive torque commanded when the stop tripped, N m (torque-drive joints only).
    pub torque_command_at_stop_nm: Option<f64>,
}

/// The whole summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Rig name.
    pub rig: String,
    /// Active law at the end.
    pub law: &'static str,
    /// Control period, us.
    pub period_us: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Real-time as configured (SCHED_FIFO and locked memory).
    pub rt: bool,
    /// Detail of the real-time set-up.
    pub rt_detail: RtSummary,
    /// Cycles that finished after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after stalls.
    pub missed_deadlines: u64,
    /// State samples dropped because the ring was full.
    pub sample_overflows: u64,
    /// Failed bus transfers.
    pub bus_errors: u64,
    /// The bus's cycle statistics (EtherCAT; `null` on the virtual bus).
    pub bus: Option<BusSummary>,
    /// Wake-up lateness after the deadline, us.
    pub wake_latency_us: Quantiles,
    /// Work per cycle from wake-up to the end of the cycle, us.
    pub compute_us: Quantiles,
    /// How the run ended.
    pub stop: StopSummary,
    /// Per joint, in rig order.
    pub joints: Vec<JointSummary>,
}

impl Summary {
    /// The summary of a finished (or interrupted) run.
    pub fn new(rig: &Rig, cycle: &Cycle, rt: &RtStatus) -> Summary {
        let last = cycle.last_sample();
        let cause = last.stop_cause;
        let joints = rig
            .joints
            .iter()
            .zip(cycle.tracking())
            .zip(last.joints())
            .zip(cycle.interlock().effort_at_trip())
            .map(|(((joint, tracking), sample), &at_stop)| {
                let is_valve = joint.actuator.valve().is_some();
                let metrics = tracking.metrics();
                JointSummary {
                    name: joint.name.clone(),
                    tracked_cycles: tracking.metrics().samples(),
                    rmse_deg: tracking.rmse_rad().to_degrees(),
                    max_error_deg: tracking.metrics().max_abs().to_degrees(),
                    mae_deg: metrics.mae().to_degrees(),
                    r_squared: metrics.r_squared(),
                    iae_deg_s: metrics.iae().to_degrees(),
                    itae_deg_s2: metrics.itae().to_degrees(),
                    ise_deg2_s: metrics.ise() * DEG_PER_RAD * DEG_PER_RAD,
                    final_q_deg: sample.q_rad.to_degrees(),
                    final_valve_setpoint_mpa: is_valve.then_some(sample.effort_command * 1e-6),
                    valve_setpoint_at_stop_mpa: is_valve.then_some(at_stop * 1e-6),
                    final_torque_command_nm: (!is_valve).then_some(sample.effort_command),
                    torque_command_at_stop_nm: (!is_valve).then_some(at_stop),
                }
            })
            .collect();
        Summary {
            rig: rig.name.clone(),
            law: cycle.law().name(),
            period_us: rig.period_ns as f64 / 1_000.0,
            cycles: cycle.cycles(),
            rt: rt.is_rt(),
            rt_detail: RtSummary {
                memory_locked: rt.memory_locked,
                fifo: rt.fifo,
                pinned: rt.pinned,
                problems: rt.problems.clone(),
            },
            overruns: cycle.accounting().overruns,
            missed_deadlines: cycle.accounting().missed_deadlines,
            sample_overflows: cycle.sample_overflows(),
            bus_errors: cycle.bus_errors(),
            bus: cycle.bus_stats().map(BusSummary::of),
            wake_latency_us: Quantiles::of(&cycle.accounting().wake_latency),
            compute_us: Quantiles::of(&cycle.accounting().compute),
            stop: StopSummary {
                state: stop_state_name(last.stop_state),
                cause: cause.name(),
                joint: cause
                    .joint()
                    .and_then(|j| rig.joints.get(j))
                    .map(|joint| joint.name.clone()),
                law: cause
                    .law()
                    .and_then(|law| LawKind::ALL.get(law))
                    .map(|law| law.name()),
                bus_fault: cause.bus_fault().map(|(fault, _)| fault.name()),
                bus_position: cause.bus_fault().and_then(|(_, position)| position),
                behaviour: match rig.stop {
                    StopBehaviour::Vent => "vent",
                    StopBehaviour::Hold => "hold",
                    StopBehaviour::Ramp { .. } => "ramp",
                },
                stopping_cycles: cycle.interlock().stopping_cycles(),
                tripped_at_cycle: cycle.stop_cycle(),
            },
            joints,
        }
    }
}

/// Name of a stop state for reports.
pub fn stop_state_name(state: StopState) -> &'static str {
    match state {
        StopState::Disabled => "disabled",
        StopState::Enabled => "enabled",
        StopState::Stopping => "stopping",
        StopState::Stopped => "stopped",
    }
}

//! One control cycle, in the order of ARCHITECTURE.md "One cycle": bus receive, devices,
//! commands, trajectory, law, interlocks, bus send, state sample, accounting.
//!
//! [`Cycle`] owns everything the real-time thread touches; all of it is allocated in
//! [`Cycle::new`], so [`Cycle::run`] allocates, locks and logs nothing.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use exo_control::{
    ControlLaw, JointReport, JointState, LawInput, LawOutput, LeadIn, ReferenceTable,
    TrackingMetrics, Trajectory, VelocityFilter, build_law,
};
use exo_drivers::{
    Bus, BusError, DeviceFaultKind, Devices, Histogram, InputImage, JointMeasurement, OutputImage,
};
use exo_ipc::{
    BusFault, JointSample, LAYOUT_VERSION, LoopStats, SensorFault, StateSample, StopCause,
    StopState,
};
use exo_rig::{Actuator, BusConfig, LawKind, MAX_JOINTS, Rig};

use crate::clock::Clock;
use crate::following::FollowingCheck;
use crate::interlock::Interlock;
use crate::link::{Command, Outcome, Refusal, Reply, RtLink};
use crate::torque_check::TorqueCheck;

const _: () = assert!(exo_ipc::MAX_JOINTS == MAX_JOINTS);

/// Cut-off of the encoder velocity filter, Hz: well above the 0.05-0.2 Hz motions of
/// rehabilitation and the rig's ~2 Hz mechanics, well below the 1 kHz quantisation noise.
const VELOCITY_CUTOFF_HZ: f64 = 20.0;

/// Consecutive cycles without a fresh process image that latch a `BusStale` stop, on a bus
/// whose rig file does not set its own limit (EtherCAT's `max_bad_cycles`).
const BUS_STALE_LIMIT: u32 = 3;

/// The stop a bus error latches once it has lasted the stale limit.
fn bus_fault_cause(error: BusError) -> StopCause {
    let (fault, position) = match error {
        BusError::WorkingCounter { .. } => (BusFault::WorkingCounter, u8::MAX),
        BusError::NotOperational { position, .. } => (
            BusFault::NotOperational,
            u8::try_from(position).unwrap_or(u8::MAX),
        ),
        BusError::LinkDown => (BusFault::LinkDown, u8::MAX),
        BusError::EStopOpen => return StopCause::EStop,
        _ => (BusFault::FrameLost, u8::MAX),
    };
    StopCause::BusFault { fault, position }
}

/// The published kind of a device fault.
fn sensor_fault(kind: DeviceFaultKind) -> SensorFault {
    match kind {
        DeviceFaultKind::EncoderJump { .. } => SensorFault::EncoderJump,
        DeviceFaultKind::DrivePositionDisagrees { .. } => SensorFault::EncoderVsDrive,
        DeviceFaultKind::PressureOutOfRange { .. } => SensorFault::PressureOutOfRange,
        DeviceFaultKind::TorqueSaturated { .. } => SensorFault::TorqueSaturated,
        DeviceFaultKind::CuffSaturated { .. } => SensorFault::CuffSaturated,
        DeviceFaultKind::LoadCellSaturated { .. } => SensorFault::LoadCellSaturated,
    }
}

/// Tracking error statistics of one joint while enabled and following a trajectory: the
/// [`TrackingMetrics`] of its reference and measured angle, in rad and s, with the `t` of
/// ITAE measured from the joint's first tracked cycle (cycles not tracked in between, e.g.
/// while disabled, still advance `t`; each tracked cycle counts for one period).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingStats {
    metrics: TrackingMetrics,
    /// Sequence number of the first tracked cycle, the `t = 0` of ITAE.
    first_cycle: Option<u64>,
}

impl TrackingStats {
    /// Counts cycle `cycle` (a sequence number) of `period_s` seconds.
    fn add(&mut self, cycle: u64, period_s: f64, reference_rad: f64, measured_rad: f64) {
        let first = *self.first_cycle.get_or_insert(cycle);
        let t_s = (cycle - first) as f64 * period_s;
        self.metrics
            .push(t_s, reference_rad, measured_rad, period_s);
    }

    /// Root-mean-square error, rad (000_e3691d2c67c97e6f.txt eq. (10)); 0 with no samples.
    pub fn rmse_rad(&self) -> f64 {
        self.metrics.rmse()
    }

    /// All the metrics (RMSE, MAE, max, R^2, IAE, ITAE, ISE), in rad and s.
    pub fn metrics(&self) -> &TrackingMetrics {
        &self.metrics
    }
}

/// Counters of the loop's timing.
#[derive(Debug, Clone)]
pub struct LoopAccounting {
    /// Wake-up lateness after each deadline.
    pub wake_latency: Histogram,
    /// Work time from wake-up to the end of the cycle.
    pub compute: Histogram,
    /// Cycles that finished after the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after a stall.
    pub missed_deadlines: u64,
    consecutive_overruns: u32,
}

/// How a run is to end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunLength {
    /// Until SIGTERM/SIGINT.
    UntilSignal,
    /// Exactly this many cycles; the stop behaviour is applied so that it completes in the
    /// last cycle.
    Cycles(u64),
}

/// Everything the real-time thread owns.
pub struct Cycle {
    period_ns: u64,
    period_s: f64,
    joint_count: usize,
    bus: Box<dyn Bus>,
    devices: Devices,
    /// One slot per law of [`LawKind::ALL`]; `None` for a law the rig cannot run (the PD
    /// family without `[model]`).
    laws: Vec<Option<Box<dyn ControlLaw>>>,
    active_law: usize,
    /// The active law must be reset (bumplessly, from the present effort) once this
    /// cycle's references are known: after an enable or a change of law.
    law_reset_pending: bool,
    velocity: [VelocityFilter; MAX_JOINTS],
    trajectories: [Option<(Trajectory, u64)>; MAX_JOINTS],
    table: Option<(Box<ReferenceTable>, u64)>,
    hold_rad: [f64; MAX_JOINTS],
    /// Each joint's closing gap between where its reference started and where the
    /// reference's formula is: a new trajectory, or an enable, does not jump (`LeadIn`).
    lead_in: [LeadIn; MAX_JOINTS],
    /// Where a joint's next lead-in starts, rad, once this cycle's reference is known.
    lead_in_from_rad: [Option<f64>; MAX_JOINTS],
    /// Each joint's lead-in speed (`[joints.limits] lead_in_deg_s`), rad/s.
    lead_in_rad_s: [f64; MAX_JOINTS],
    interlock: Interlock,
    following: FollowingCheck,
    torque_check: TorqueCheck,
    link: Arc<RtLink>,
    supervisor_required: bool,
    supervisor_timeout_ns: u64,
    /// Heartbeats are judged from this time on: the end of this thread's latest stall.
    heartbeat_grace_from_ns: u64,
    input: InputImage,
    output: OutputImage,
    measured: [JointMeasurement; MAX_JOINTS],
    law_input: LawInput,
    law_output: LawOutput,
    effort: [f64; MAX_JOINTS],
    /// The rig file's nominal pressure `P0` of each antagonistic pair, Pa (0 for a joint that
    /// is not a pair): what a pair is set to whenever a law's own is not applied.
    rig_nominal_pa: [f64; MAX_JOINTS],
    /// The nominal pressure sent this cycle, Pa: the law's or the rig file's.
    nominal_pa: [f64; MAX_JOINTS],
    /// The law's output went to the actuators this cycle (enabled, and it did not fault):
    /// its nominal pressures are the ones sent and its report is the one published.
    law_applied: bool,
    sample: StateSample,
    tracking: [TrackingStats; MAX_JOINTS],
    accounting: LoopAccounting,
    run_length: RunLength,
    sequence: u64,
    last_frame: Option<u32>,
    stale_cycles: u32,
    /// The cycle (sequence number) in which the latest stop tripped.
    stop_cycle: Option<u64>,
    /// Stale cycles in a row that stop the rig.
    stale_limit: u32,
    /// The bus's error in the latest stale cycle, if it gave one.
    last_bus_error: Option<BusError>,
    /// The newest fresh process image had an implausible reading (`Devices::decode`).
    sensor_fault_present: bool,
    bus_errors: u64,
    sample_overflows: u64,
    next_deadline_ns: Option<u64>,
    max_consecutive_overruns: u32,
    exit_requested: bool,
    shutdown_seen: bool,
}

impl Cycle {
    /// Builds the loop for `rig` on `bus`, allocating everything it will ever need.
    /// Every law of [`LawKind::ALL`] the rig can run is built here so that switching later
    /// allocates nothing.
    ///
    /// # Panics
    ///
    /// If `law` cannot run on `rig` (a model-based law without `[model]`): the parser and
    /// `plan::law` refuse that with a reason before a loop is built.
    pub fn new(
        rig: &Rig,
        bus: Box<dyn Bus>,
        law: LawKind,
        link: Arc<RtLink>,
        run_length: RunLength,
    ) -> Cycle {
        let period_s = rig.period_ns as f64 * 1e-9;
        let joint_count = rig.joints.len();
        let laws: Vec<Option<Box<dyn ControlLaw>>> = LawKind::ALL
            .iter()
            .map(|&kind| build_law(kind, rig))
            .collect();
        let mut rig_nominal_pa = [0.0; MAX_JOINTS];
        for (nominal_pa, joint) in rig_nominal_pa.iter_mut().zip(&rig.joints) {
            if let Actuator::PamPair(pair) = &joint.actuator {
                *nominal_pa = pair.nominal_pressure_pa;
            }
        }
        let active_law = LawKind::ALL
            .iter()
            .position(|&k| k == law)
            .filter(|&index| laws[index].is_some())
            .unwrap_or_else(|| {
                panic!(
                    "law {} cannot run on this rig (plan::law refuses it first)",
                    law.name()
                )
            });
        Cycle {
            period_ns: rig.period_ns,
            period_s,
            joint_count,
            bus,
            devices: Devices::new(rig),
            laws,
            active_law,
            law_reset_pending: false,
            velocity: [VelocityFilter::new(VELOCITY_CUTOFF_HZ, period_s); MAX_JOINTS],
            trajectories: [None; MAX_JOINTS],
            table: None,
            hold_rad: [0.0; MAX_JOINTS],
            lead_in: [LeadIn::default(); MAX_JOINTS],
            lead_in_from_rad: [None; MAX_JOINTS],
            lead_in_rad_s: std::array::from_fn(|j| {
                rig.joints.get(j).map_or(1.0, |j| j.lead_in_rad_s)
            }),
            interlock: Interlock::new(rig),
            following: FollowingCheck::new(rig),
            torque_check: TorqueCheck::new(rig),
            link,
            supervisor_required: rig.supervisor.required,
            supervisor_timeout_ns: (rig.supervisor.heartbeat_timeout_s * 1e9) as u64,
            heartbeat_grace_from_ns: 0,
            input: InputImage::default(),
            output: OutputImage::default(),
            measured: [JointMeasurement::default(); MAX_JOINTS],
            law_input: LawInput::new(joint_count, period_s),
            law_output: LawOutput::default(),
            effort: [0.0; MAX_JOINTS],
            rig_nominal_pa,
            nominal_pa: rig_nominal_pa,
            law_applied: false,
            sample: StateSample {
                joint_count: joint_count as u32,
                ..StateSample::default()
            },
            tracking: [TrackingStats::default(); MAX_JOINTS],
            accounting: LoopAccounting {
                wake_latency: Histogram::new(),
                compute: Histogram::new(),
                overruns: 0,
                missed_deadlines: 0,
                consecutive_overruns: 0,
            },
            run_length,
            sequence: 0,
            last_frame: None,
            stale_cycles: 0,
            stale_limit: match &rig.bus {
                BusConfig::EtherCat(segment) => segment.max_bad_cycles,
                _ => BUS_STALE_LIMIT,
            },
            last_bus_error: None,
            sensor_fault_present: false,
            stop_cycle: None,
            bus_errors: 0,
            sample_overflows: 0,
            next_deadline_ns: None,
            max_consecutive_overruns: rig.overrun.max_consecutive,
            exit_requested: false,
            shutdown_seen: false,
        }
    }

    /// Runs cycles on `clock` until the run is over (stop complete after a signal or at the
    /// end of a planned run), or `max_cycles` more cycles have run. Returns whether the run
    /// is over. Allocation-free, lock-free, log-free.
    pub fn run<C: Clock>(&mut self, clock: &mut C, shutdown: &AtomicBool, max_cycles: u64) -> bool {
        for _ in 0..max_cycles {
            if self.is_finished() {
                return true;
            }
            let deadline = *self.next_deadline_ns.get_or_insert_with(|| clock.now_ns());
            clock.sleep_until_ns(deadline);
            let woke = clock.now_ns();
            let stopped_before = self.interlock.is_stopped();
            let cycle = self.sequence;
            if shutdown.load(Ordering::Relaxed) && !self.shutdown_seen {
                self.shutdown_seen = true;
                self.exit_requested = true;
                self.interlock.trip(StopCause::Signal, &self.effort);
            }
            self.step(deadline, woke);
            if !stopped_before && self.interlock.is_stopped() {
                self.stop_cycle = Some(cycle);
            }
            let done = clock.now_ns();
            self.account(deadline, woke, done);
        }
        self.is_finished()
    }

    /// Whether the run is over: an exit was asked for and the stop behaviour is complete.
    pub fn is_finished(&self) -> bool {
        // A planned run lasts its cycles even when a fault stopped the rig earlier.
        let planned_end_reached = match self.run_length {
            RunLength::Cycles(total) => self.sequence >= total || self.shutdown_seen,
            RunLength::UntilSignal => true,
        };
        self.exit_requested && self.interlock.state() == StopState::Stopped && planned_end_reached
    }

    fn step(&mut self, deadline_ns: u64, woke_ns: u64) {
        let n = self.joint_count;
        // A wake-up this late means this thread did not run (a starved CPU, a paused VM): it
        // could not have received heartbeats either, so the supervisor gets a full timeout
        // from now before its silence counts.
        if woke_ns.saturating_sub(deadline_ns) > self.supervisor_timeout_ns / 2 {
            self.heartbeat_grace_from_ns = woke_ns;
        }
        // 2. bus receive, freshness.
        let fresh = match self.bus.receive(&mut self.input) {
            Ok(()) => {
                let fresh = self
                    .last_frame
                    .is_none_or(|last| self.input.frame == last.wrapping_add(1));
                self.last_frame = Some(self.input.frame);
                self.last_bus_error = None;
                fresh
            }
            Err(BusError::EStopOpen) => {
                self.bus_errors += 1;
                self.interlock.trip(StopCause::EStop, &self.effort);
                false
            }
            Err(error) => {
                self.bus_errors += 1;
                self.last_bus_error = Some(error);
                false
            }
        };
        self.stale_cycles = if fresh { 0 } else { self.stale_cycles + 1 };
        if self.stale_cycles >= self.stale_limit {
            let cause = self
                .last_bus_error
                .map_or(StopCause::BusStale, bus_fault_cause);
            self.interlock.trip(cause, &self.effort);
        }

        // 3. devices -> SI joint state, validated.
        if fresh {
            let decoded = self.devices.decode(&self.input, &mut self.measured[..n]);
            self.sensor_fault_present = decoded.is_err();
            match decoded {
                Ok(()) => self.update_state(),
                Err(fault) => self.interlock.trip(
                    StopCause::SensorInvalid {
                        joint: fault.joint as u8,
                        sensor: sensor_fault(fault.kind),
                    },
                    &self.effort,
                ),
            }
        }
        if self.sequence == 0 {
            self.start_from_rest();
        }

        // 4. commands.
        while let Some(request) = self.link.requests.pop() {
            let outcome = self.apply(request.command, deadline_ns);
            // A full reply queue means nobody reads replies; the command took effect anyway.
            let _ = self.link.replies.push(Reply {
                token: request.token,
                outcome,
                sequence: self.sequence,
            });
        }

        // 5. trajectory -> reference.
        // The newer of a joint's trajectory and the table (if it drives the joint) wins.
        for j in 0..n {
            let table = self.table.as_ref().filter(|(table, _)| table.drives(j));
            let since = |start: u64| (self.sequence - start) as f64 * self.period_s;
            let mut reference = match (table, self.trajectories[j]) {
                (Some((table, table_start)), trajectory)
                    if trajectory.is_none_or(|(_, start)| *table_start > start) =>
                {
                    table.sample(j, since(*table_start))
                }
                (_, Some((trajectory, start))) => trajectory.sample(since(start)),
                _ => Trajectory::Hold {
                    q_rad: self.hold_rad[j],
                }
                .sample(0.0),
            };
            if let Some(from_rad) = self.lead_in_from_rad[j].take() {
                self.lead_in[j] = LeadIn::start(from_rad, &reference, self.lead_in_rad_s[j]);
            }
            self.lead_in[j].apply(&mut reference, self.period_s);
            self.law_input.reference[j] = reference;
        }

        // A new law, or an enable, starts from this cycle's references and the present
        // effort: no step in the command, whatever the previous cycle's reference was.
        if self.law_reset_pending {
            self.law_reset_pending = false;
            self.law_output.effort = self.effort;
            if let Some(law) = &mut self.laws[self.active_law] {
                law.reset(&self.law_input, &self.law_output);
            }
        }

        // End of a planned run: start the stop so it completes in the last cycle.
        if let RunLength::Cycles(total) = self.run_length
            && !self.exit_requested
            && self.sequence + self.interlock.stop_cycles() >= total
        {
            self.exit_requested = true;
            self.interlock.trip(StopCause::RunComplete, &self.effort);
        }

        // 6. law (it runs while enabled; otherwise its output is replaced anyway). A law that
        // faulted in this step has its output dropped: `effort` keeps what the actuators have
        // now, the stop behaviour starts from it below, and the interlock's command is sent.
        let mut law_fault = None;
        let mut law_stepped = false;
        if self.interlock.state() == StopState::Enabled
            && let Some(law) = &mut self.laws[self.active_law]
        {
            // A law that sets no nominal pressure leaves the rig file's, never another
            // law's or its own of an earlier step.
            self.law_output.nominal_pressure_pa = [None; MAX_JOINTS];
            law.step(&self.law_input, &mut self.law_output);
            law_stepped = true;
            if law.fault() {
                law_fault = Some(StopCause::LawFault {
                    law: self.active_law as u8,
                    joint: law
                        .fault_joint()
                        .and_then(|j| u8::try_from(j).ok())
                        .unwrap_or(u8::MAX),
                });
            } else {
                self.effort[..n].copy_from_slice(&self.law_output.effort[..n]);
            }
        }

        // 7. interlocks. Limits guard motion the actuators drive: while disabled or stopped
        // the effort is already zero (a vented arm falling back is not a new fault), but a
        // sensor reading that is not finite latches a stop in any state.
        if let Some(cause) = self.interlock.check(&self.law_input.state[..n])
            && (self.interlock.state() == StopState::Enabled
                || matches!(cause, StopCause::SensorInvalid { .. }))
        {
            self.interlock.trip(cause, &self.effort);
        }
        // After the limits: a limit or sensor fault in the same cycle is the cause to report
        // (the law may have faulted on that very reading).
        if let Some(cause) = law_fault {
            self.interlock.trip(cause, &self.effort);
        }
        if self.interlock.state() == StopState::Enabled
            && LawKind::ALL[self.active_law].tracks_reference()
        {
            let references = &self.law_input.reference[..n];
            if let Some(cause) = self.following.check(references, &self.law_input.state[..n]) {
                self.interlock.trip(cause, &self.effort);
            }
        } else {
            self.following.pause();
        }
        if self.interlock.state() == StopState::Enabled {
            if let Some(cause) = self
                .torque_check
                .check(&self.law_input.state[..n], &self.effort[..n])
            {
                self.interlock.trip(cause, &self.effort);
            }
        } else {
            self.torque_check.pause();
        }
        if self.interlock.state() == StopState::Enabled && self.supervisor_silent(deadline_ns) {
            self.interlock
                .trip(StopCause::SupervisorTimeout, &self.effort);
        }
        self.interlock.filter(&mut self.effort);

        // A pair's nominal pressure is the law's only while the law's output is what goes
        // out: a stop, or a law that faulted, returns the pair to the rig file's stiffness.
        self.law_applied =
            law_stepped && law_fault.is_none() && self.interlock.state() == StopState::Enabled;
        for j in 0..n {
            self.nominal_pa[j] = match self.law_output.nominal_pressure_pa[j] {
                Some(pa) if self.law_applied => pa,
                _ => self.rig_nominal_pa[j],
            };
        }

        // 8. devices -> raw outputs, bus send.
        self.devices
            .encode(&self.effort[..n], &self.nominal_pa[..n], &mut self.output);
        if self.bus.send(&self.output).is_err() {
            self.bus_errors += 1;
            let cause = StopCause::BusFault {
                fault: BusFault::SendFailed,
                position: u8::MAX,
            };
            self.interlock.trip(cause, &self.effort);
        }

        // 9. state sample.
        self.record(deadline_ns, woke_ns);
        self.sequence += 1;
    }

    fn update_state(&mut self) {
        for j in 0..self.joint_count {
            let m = self.measured[j];
            let dq = if self.sequence == 0 {
                self.velocity[j].reset(m.q_rad);
                0.0
            } else {
                self.velocity[j].update(m.q_rad)
            };
            self.law_input.state[j] = JointState {
                q_rad: m.q_rad,
                dq_rad_s: dq,
                torque_nm: m.torque_nm,
                pressure_pa: m.pressure_pa,
                interaction_nm: self.devices.interaction_nm(j, &m),
                muscle_force_n: m.muscle_force_n,
            };
        }
    }

    fn start_from_rest(&mut self) {
        for j in 0..self.joint_count {
            self.hold_rad[j] = self.law_input.state[j].q_rad;
        }
    }

    /// Every joint's reference becomes a hold at its present angle: trajectories and the
    /// table are dropped (the table through the return queue, outside the loop).
    fn hold_where_it_is(&mut self) {
        self.start_from_rest();
        self.trajectories = [None; MAX_JOINTS];
        self.retire_table();
        self.lead_in = [LeadIn::default(); MAX_JOINTS];
        self.lead_in_from_rad = [None; MAX_JOINTS];
    }

    /// Whether a trajectory or the table gives joint `j` its reference (not the hold).
    fn driven(&self, j: usize) -> bool {
        self.trajectories[j].is_some()
            || self
                .table
                .as_ref()
                .is_some_and(|(table, _)| table.drives(j))
    }

    /// The law takes over: a joint that holds holds where it is now, and one that follows
    /// a reference leads in to it from there.
    fn take_over_where_it_is(&mut self) {
        for j in 0..self.joint_count {
            let q_rad = self.law_input.state[j].q_rad;
            if !self.driven(j) {
                self.hold_rad[j] = q_rad;
            }
            self.lead_in_from_rad[j] = Some(q_rad);
        }
    }

    /// A new reference for joint `j` while the law drives: it leads in from the reference
    /// in force (last cycle's), so the law sees no step; or from where an enable earlier
    /// in this cycle started it.
    fn lead_in_from_reference(&mut self, j: usize) {
        if self.interlock.state() == StopState::Enabled {
            let in_force = self.law_input.reference[j].q_rad;
            self.lead_in_from_rad[j].get_or_insert(in_force);
        }
    }

    /// Age of the newest supervisor heartbeat at `now_ns`, counted from the end of this
    /// thread's latest stall at the earliest; `u64::MAX` when none came yet.
    fn heartbeat_age_ns(&self, now_ns: u64) -> u64 {
        match self.link.supervisor.heartbeat_ns.load(Ordering::Relaxed) {
            0 => u64::MAX,
            sent => now_ns.saturating_sub(sent.max(self.heartbeat_grace_from_ns)),
        }
    }

    /// The supervisor is required and its heartbeat is older than the timeout.
    fn supervisor_silent(&self, now_ns: u64) -> bool {
        self.supervisor_required && self.heartbeat_age_ns(now_ns) > self.supervisor_timeout_ns
    }

    fn apply(&mut self, command: Command, now_ns: u64) -> Outcome {
        let n = self.joint_count;
        match command {
            Command::Mode(index) => {
                match self.laws.get(index) {
                    Some(Some(_)) if index != self.active_law => {
                        if LawKind::ALL[index].holds_the_pose_after(LawKind::ALL[self.active_law]) {
                            self.hold_where_it_is();
                        }
                        self.active_law = index;
                        self.law_reset_pending = true;
                    }
                    Some(None) => {
                        return Outcome::Refused(Refusal::LawUnavailable(LawKind::ALL[index]));
                    }
                    _ => {}
                }
                Outcome::Done
            }
            Command::Enable => {
                if self.interlock.is_stopped() {
                    return Outcome::Refused(Refusal::StopLatched(self.interlock.cause()));
                }
                // Enabling would latch a stop at once: refuse instead, with the reason.
                if self.interlock.state() != StopState::Enabled
                    && let Some(violation) = self.interlock.check(&self.law_input.state[..n])
                {
                    return Outcome::Refused(Refusal::CausePresent(violation));
                }
                if self.supervisor_required {
                    if self.supervisor_silent(now_ns) {
                        return Outcome::Refused(Refusal::SupervisorSilent {
                            age_ns: self.heartbeat_age_ns(now_ns),
                        });
                    }
                    if self.link.supervisor.latched.load(Ordering::Relaxed) {
                        return Outcome::Refused(Refusal::SupervisorLatched);
                    }
                }
                if self.interlock.state() != StopState::Enabled && self.interlock.enable() {
                    self.take_over_where_it_is();
                    self.law_reset_pending = true;
                }
                Outcome::Done
            }
            Command::Disable => {
                self.interlock.disable();
                Outcome::Done
            }
            Command::Stop(cause) => {
                self.interlock.trip(cause, &self.effort);
                Outcome::Done
            }
            Command::Reset => {
                if !self.interlock.is_stopped() {
                    return Outcome::Done;
                }
                // A latched stop is left only when its own cause is gone; whatever else is
                // wrong is checked on enable.
                let cause = self.interlock.cause();
                let supervisor = &self.link.supervisor;
                let still_present = match cause {
                    // A reading that is still implausible (an encoder still apart from its
                    // drive, a converter still saturated) keeps the stop; the state the
                    // check below sees is the last plausible one.
                    StopCause::SensorInvalid { .. } if self.sensor_fault_present => true,
                    StopCause::JointLimit { joint }
                    | StopCause::VelocityLimit { joint }
                    | StopCause::SensorInvalid { joint, .. } => {
                        let j = joint as usize;
                        j < n
                            && self
                                .interlock
                                .check_joint(j, &self.law_input.state[j])
                                .is_some()
                    }
                    StopCause::Supervisor { .. } => {
                        supervisor.violation_present.load(Ordering::Relaxed)
                            || self.supervisor_silent(now_ns)
                    }
                    StopCause::SupervisorTimeout => self.supervisor_silent(now_ns),
                    // Gone once the law is reset, which the enable that follows does (as
                    // every enable); a law that faults again stops the rig again.
                    StopCause::LawFault { .. } => false,
                    // Gone with the law's drive: the enable that follows leads every
                    // reference in from where its joint is.
                    StopCause::FollowingError { .. } => false,
                    _ => false,
                };
                if still_present {
                    return Outcome::Refused(Refusal::CausePresent(cause));
                }
                self.interlock.reset();
                Outcome::Done
            }
            Command::Trajectory { joint, trajectory } => {
                if joint < n {
                    self.trajectories[joint] = Some((trajectory, self.sequence));
                    self.lead_in_from_reference(joint);
                }
                Outcome::Done
            }
            Command::Table(table) => {
                self.retire_table();
                for j in (0..n).filter(|&j| table.drives(j)) {
                    self.lead_in_from_reference(j);
                }
                self.table = Some((table, self.sequence));
                Outcome::Done
            }
            Command::ParamGet { law, joint, param } => match &self.laws[law] {
                Some(l) => Outcome::Value(l.param(joint, param)),
                None => Outcome::Refused(Refusal::LawUnavailable(LawKind::ALL[law])),
            },
            Command::ParamSet {
                law,
                joint,
                param,
                value,
            } => match &mut self.laws[law] {
                Some(l) => {
                    l.set_param(joint, param, value);
                    Outcome::Done
                }
                None => Outcome::Refused(Refusal::LawUnavailable(LawKind::ALL[law])),
            },
            Command::Inject { joint, injection } => {
                match self.bus.inject_torque(joint, injection) {
                    Ok(()) => Outcome::Done,
                    Err(_) => Outcome::Refused(Refusal::NotSimulated),
                }
            }
        }
    }

    /// Hands the current table back for freeing outside the loop (freeing is a heap
    /// operation the RT thread does not do). If the return queue is full the table is kept
    /// alive here rather than dropped.
    fn retire_table(&mut self) {
        if let Some((table, start)) = self.table.take()
            && let Err(table) = self.link.retired_tables.push(table)
        {
            self.table = Some((table, start));
        }
    }

    fn record(&mut self, deadline_ns: u64, woke_ns: u64) {
        let enabled = self.interlock.state() == StopState::Enabled;
        for j in 0..self.joint_count {
            let state = self.law_input.state[j];
            let reference = self.law_input.reference[j].q_rad;
            let error_rad = reference - state.q_rad;
            if enabled && self.driven(j) {
                self.tracking[j].add(self.sequence, self.period_s, reference, state.q_rad);
            }
            let report = match &self.laws[self.active_law] {
                Some(law) if self.law_applied => law.report(j),
                _ => JointReport::default(),
            };
            self.sample.joints[j] = JointSample {
                q_rad: state.q_rad,
                dq_rad_s: state.dq_rad_s,
                reference_rad: reference,
                error_rad,
                torque_nm: state.torque_nm,
                effort_command: self.effort[j],
                pressure_pa: state.pressure_pa,
                interaction_nm: state.interaction_nm,
                muscle_force_n: state.muscle_force_n,
                nominal_pressure_pa: self
                    .devices
                    .nominal_pressure_of(j, self.output.nominal_counts[j])
                    .unwrap_or(0.0),
                human_torque_nm: report.human_torque_nm,
                compliance_rad_per_nm: report.compliance_rad_per_nm,
                outer_loop_kp: report.outer_loop_kp,
            };
        }
        self.sample.layout_version = LAYOUT_VERSION;
        self.sample.sequence = self.sequence;
        self.sample.monotonic_ns = deadline_ns;
        self.sample.mode = self.active_law as u8;
        self.sample.stop_state = self.interlock.state();
        self.sample.stop_cause = self.interlock.cause();
        self.sample.supervisor_heartbeat_ns =
            self.link.supervisor.heartbeat_ns.load(Ordering::Relaxed);
        self.sample.stats = LoopStats {
            wake_latency_ns: woke_ns.saturating_sub(deadline_ns),
            compute_ns: self.sample.stats.compute_ns,
            overruns: self.accounting.overruns,
            missed_deadlines: self.accounting.missed_deadlines,
            sample_overflows: self.sample_overflows,
            bus_errors: self.bus_errors,
            bus_round_trip_ns: self
                .bus
                .stats()
                .map_or(0, |stats| stats.last_round_trip_ns()),
        };
        if self.link.samples.push(self.sample).is_err() {
            self.sample_overflows += 1;
        }
    }

    /// 10. timing: histograms, overrun policy, next deadline (skipping, never bursting).
    fn account(&mut self, deadline_ns: u64, woke_ns: u64, done_ns: u64) {
        let period = self.period_ns;
        self.accounting
            .wake_latency
            .record(woke_ns.saturating_sub(deadline_ns));
        let compute_ns = done_ns.saturating_sub(woke_ns);
        self.accounting.compute.record(compute_ns);
        self.sample.stats.compute_ns = compute_ns;
        // A bus with a clock of its own (EtherCAT's distributed clocks) keeps the cycle at
        // its phase: a few microseconds at most per cycle.
        let mut next =
            (deadline_ns + period).saturating_add_signed(self.bus.deadline_correction_ns());
        if done_ns > next {
            self.accounting.overruns += 1;
            self.accounting.consecutive_overruns += 1;
            if self.accounting.consecutive_overruns >= self.max_consecutive_overruns {
                self.interlock.trip(StopCause::Overrun, &self.effort);
            }
            // Resume at the first deadline still ahead: the late cycle is not followed by a
            // burst of catch-up cycles.
            let skipped = (done_ns - next) / period + 1;
            next += skipped * period;
            self.accounting.missed_deadlines += skipped;
        } else {
            self.accounting.consecutive_overruns = 0;
        }
        self.next_deadline_ns = Some(next);
    }

    /// Cycles run so far.
    pub fn cycles(&self) -> u64 {
        self.sequence
    }

    /// Timing counters.
    pub fn accounting(&self) -> &LoopAccounting {
        &self.accounting
    }

    /// Tracking statistics per joint.
    pub fn tracking(&self) -> &[TrackingStats] {
        &self.tracking[..self.joint_count]
    }

    /// The last sample (what the loop saw and commanded in its last cycle).
    pub fn last_sample(&self) -> &StateSample {
        &self.sample
    }

    /// Samples dropped because the ring was full.
    pub fn sample_overflows(&self) -> u64 {
        self.sample_overflows
    }

    /// Failed bus receives and sends.
    pub fn bus_errors(&self) -> u64 {
        self.bus_errors
    }

    /// The cycle (0-based sequence number) in which the latest stop tripped.
    pub fn stop_cycle(&self) -> Option<u64> {
        self.stop_cycle
    }

    /// The bus's cycle statistics, for buses that keep them.
    pub fn bus_stats(&self) -> Option<&exo_drivers::BusStats> {
        self.bus.stats()
    }

    /// The interlock (stop state, cause, the effort the stop started from).
    pub fn interlock(&self) -> &Interlock {
        &self.interlock
    }

    /// Active control law.
    pub fn law(&self) -> LawKind {
        LawKind::ALL[self.active_law]
    }
}

#[cfg(test)]
mod tests {
    //! The cycle's reaction to a law fault that goes away, with a stand-in law put into the
    //! cycle's own slot (the laws exod ships fault only on a broken configuration, which
    //! stays broken; `daemon/tests/law_fault.rs` runs one of those).

    use std::path::Path;
    use std::sync::atomic::AtomicU64;

    use exo_drivers::VirtualBus;

    use super::*;
    use crate::clock::ManualClock;

    /// What the stand-in commands while healthy, Pa.
    const GOOD_PA: f64 = 100_000.0;
    /// What it writes in the step that faults, Pa: inside the valve's range, so only the
    /// cycle's handling of the fault keeps it from the bus.
    const FAULTED_PA: f64 = 550_000.0;

    /// Commands [`GOOD_PA`], and faults in its `fault_at`-th step since construction, or
    /// in a step that sees joint 0 above `fault_above_rad`.
    struct Flaky {
        steps: u64,
        fault_at: u64,
        fault_above_rad: f64,
        faulted: bool,
        resets: Arc<AtomicU64>,
    }

    impl Flaky {
        fn new(fault_at: u64, resets: Arc<AtomicU64>) -> Flaky {
            Flaky {
                steps: 0,
                fault_at,
                fault_above_rad: f64::INFINITY,
                faulted: false,
                resets,
            }
        }
    }

    impl ControlLaw for Flaky {
        fn kind(&self) -> LawKind {
            LawKind::Pid
        }

        fn reset(&mut self, _input: &LawInput, _effort_now: &LawOutput) {
            self.faulted = false;
            self.resets.fetch_add(1, Ordering::Relaxed);
        }

        fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
            self.steps += 1;
            if self.steps == self.fault_at || input.state[0].q_rad > self.fault_above_rad {
                self.faulted = true;
            }
            let effort = if self.faulted { FAULTED_PA } else { GOOD_PA };
            output.effort[..input.joint_count].fill(effort);
        }

        fn fault(&self) -> bool {
            self.faulted
        }

        fn fault_joint(&self) -> Option<usize> {
            self.faulted.then_some(0)
        }

        fn param(&self, _joint: usize, _param: usize) -> f64 {
            0.0
        }

        fn set_param(&mut self, _joint: usize, _param: usize, _value: f64) {}
    }

    /// `rig` on its virtual bus under `pid`, until a signal.
    fn pid_cycle(rig: &Rig) -> (Cycle, Arc<RtLink>) {
        let link = Arc::new(RtLink::new());
        let bus = Box::new(VirtualBus::new(rig).expect("sim"));
        let cycle = Cycle::new(
            rig,
            bus,
            LawKind::Pid,
            Arc::clone(&link),
            RunLength::UntilSignal,
        );
        (cycle, link)
    }

    /// The virtual elbow (ramp of 100 ms) with `overrides`, and [`Flaky`] as its `pid`,
    /// faulting in its 50th step.
    fn elbow(overrides: &[&str]) -> (Cycle, Arc<RtLink>, Arc<AtomicU64>) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/virtual-elbow.toml");
        // The stand-in's step of effort swings the light arm faster than its velocity limit.
        let overrides: Vec<String> = ["joints[0].limits.max_velocity_deg_s=1000"]
            .iter()
            .chain(overrides)
            .map(|s| s.to_string())
            .collect();
        let rig = Rig::load(&path, &overrides).expect("rig");
        let (mut cycle, link) = pid_cycle(&rig);
        let resets = Arc::new(AtomicU64::new(0));
        cycle.laws[cycle.active_law] = Some(Box::new(Flaky::new(50, Arc::clone(&resets))));
        (cycle, link, resets)
    }

    /// Runs one cycle with `command` (if any); its reply's outcome.
    fn run(
        cycle: &mut Cycle,
        link: &RtLink,
        clock: &mut ManualClock,
        command: Option<Command>,
    ) -> Option<Outcome> {
        if let Some(command) = command {
            link.push(0, command).expect("queue");
        }
        cycle.run(clock, &AtomicBool::new(false), 1);
        while link.samples.pop().is_some() {}
        link.replies.pop().map(|reply| reply.outcome)
    }

    #[test]
    fn a_transient_law_fault_stops_until_reset_and_enable_resets_the_law() {
        let (mut cycle, link, resets) = elbow(&[]);
        let mut clock = ManualClock::new(0);
        assert_eq!(
            run(&mut cycle, &link, &mut clock, Some(Command::Enable)),
            Some(Outcome::Done)
        );
        assert_eq!(resets.load(Ordering::Relaxed), 1, "reset on enable");
        for _ in 1..49 {
            run(&mut cycle, &link, &mut clock, None);
            assert_eq!(cycle.interlock().state(), StopState::Enabled);
            assert_eq!(cycle.last_sample().joints[0].effort_command, GOOD_PA);
        }
        // Step 50 faults: its output is not sent, the ramp starts from the last good one.
        run(&mut cycle, &link, &mut clock, None);
        let cause = StopCause::LawFault {
            law: cycle.active_law as u8,
            joint: 0,
        };
        assert_eq!(cycle.interlock().cause(), cause);
        assert_eq!(cycle.interlock().state(), StopState::Stopping);
        assert_eq!(cycle.interlock().effort_at_trip(), &[GOOD_PA]);
        assert_eq!(cycle.last_sample().joints[0].effort_command, GOOD_PA);
        for k in 1..=100 {
            run(&mut cycle, &link, &mut clock, None);
            let expected = GOOD_PA * (1.0 - k as f64 / 100.0).max(0.0);
            let sent = cycle.last_sample().joints[0].effort_command;
            assert!((sent - expected).abs() < 1e-6, "{k}: {sent} Pa");
        }
        assert_eq!(cycle.interlock().state(), StopState::Stopped);
        // The law is still faulted, and not stepped while stopped.
        assert!(cycle.laws[cycle.active_law].as_ref().unwrap().fault());

        // Enable needs the reset first.
        assert_eq!(
            run(&mut cycle, &link, &mut clock, Some(Command::Enable)),
            Some(Outcome::Refused(Refusal::StopLatched(cause)))
        );
        assert_eq!(resets.load(Ordering::Relaxed), 1);
        assert_eq!(
            run(&mut cycle, &link, &mut clock, Some(Command::Reset)),
            Some(Outcome::Done)
        );
        assert_eq!(cycle.interlock().state(), StopState::Disabled);
        assert_eq!(cycle.last_sample().joints[0].effort_command, 0.0);
        // The enable resets the law, which clears its fault: it drives again.
        assert_eq!(
            run(&mut cycle, &link, &mut clock, Some(Command::Enable)),
            Some(Outcome::Done)
        );
        assert_eq!(resets.load(Ordering::Relaxed), 2);
        assert!(!cycle.laws[cycle.active_law].as_ref().unwrap().fault());
        for _ in 0..100 {
            run(&mut cycle, &link, &mut clock, None);
            assert_eq!(cycle.interlock().state(), StopState::Enabled);
            assert_eq!(cycle.last_sample().joints[0].effort_command, GOOD_PA);
        }
    }

    /// What [`Stiffener`] is told from outside the cycle.
    #[derive(Default)]
    struct StiffenerControl {
        /// Bits of the nominal pressure it sets on every pair, Pa; NaN sets none.
        nominal_pa_bits: AtomicU64,
        /// Fault in the next step.
        fault: AtomicBool,
    }

    impl StiffenerControl {
        fn set_nominal(&self, nominal_pa: Option<f64>) {
            let bits = nominal_pa.unwrap_or(f64::NAN).to_bits();
            self.nominal_pa_bits.store(bits, Ordering::Relaxed);
        }
    }

    /// The lever of the gait rig's pair disks, m: what [`Stiffener`] multiplies the pulls'
    /// difference by.
    const DISK_M: f64 = 0.03;
    /// The compliance [`Stiffener`] reports, rad/(N m).
    const COMPLIANCE: f64 = 0.05;

    /// A law for the gait rig's pairs: no pressure difference, a nominal pressure as told,
    /// and a report made of the load cells it was given (`r (F_flexor - F_extensor)`, the
    /// muscles' torque at `q = 0`) with a fixed compliance.
    struct Stiffener {
        control: Arc<StiffenerControl>,
        faulted: bool,
        report: [JointReport; MAX_JOINTS],
    }

    impl ControlLaw for Stiffener {
        fn kind(&self) -> LawKind {
            LawKind::Pid
        }

        fn reset(&mut self, _input: &LawInput, _effort_now: &LawOutput) {
            self.faulted = false;
        }

        fn step(&mut self, input: &LawInput, output: &mut LawOutput) {
            let n = input.joint_count;
            self.faulted |= self.control.fault.swap(false, Ordering::Relaxed);
            output.effort[..n].fill(0.0);
            let nominal_pa = f64::from_bits(self.control.nominal_pa_bits.load(Ordering::Relaxed));
            for j in 0..n {
                if !nominal_pa.is_nan() {
                    output.nominal_pressure_pa[j] = Some(nominal_pa);
                }
                let [flexor_n, extensor_n] = input.state[j].muscle_force_n;
                self.report[j] = JointReport {
                    human_torque_nm: DISK_M * (flexor_n - extensor_n),
                    compliance_rad_per_nm: COMPLIANCE,
                    outer_loop_kp: 0.0,
                };
            }
        }

        fn fault(&self) -> bool {
            self.faulted
        }

        fn param(&self, _joint: usize, _param: usize) -> f64 {
            0.0
        }

        fn set_param(&mut self, _joint: usize, _param: usize, _value: f64) {}

        fn report(&self, joint: usize) -> JointReport {
            self.report[joint]
        }
    }

    /// The gait rig (hip and knee pairs at P0 = 0.25 MPa, load cells of 0.73 N per count)
    /// with [`Stiffener`] as its `pid`.
    fn gait() -> (Cycle, Arc<RtLink>, Arc<StiffenerControl>) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/rigs/gait-2dof-pam.toml");
        let rig = Rig::load(&path, &[]).expect("rig");
        let (mut cycle, link) = pid_cycle(&rig);
        let control = Arc::new(StiffenerControl::default());
        control.set_nominal(None);
        cycle.laws[cycle.active_law] = Some(Box::new(Stiffener {
            control: Arc::clone(&control),
            faulted: false,
            report: [JointReport::default(); MAX_JOINTS],
        }));
        (cycle, link, control)
    }

    /// The rig file's 0.25 MPa (the process image carries P0 in pascal).
    const RIG_P0_PA: f64 = 250_000.0;
    /// The law's 0.4 MPa.
    const LAW_P0_PA: f64 = 400_000.0;

    /// The published nominal pressures and reports of the cycle's last sample.
    fn published(cycle: &Cycle) -> [(f64, f64, f64); 2] {
        let joints = cycle.last_sample().joints;
        [0, 1].map(|j| {
            let s = joints[j];
            (
                s.nominal_pressure_pa,
                s.human_torque_nm,
                s.compliance_rad_per_nm,
            )
        })
    }

    #[test]
    fn a_laws_nominal_pressure_holds_only_while_its_output_is_applied() {
        let (mut cycle, link, control) = gait();
        let mut clock = ManualClock::new(0);
        // Disabled: the rig file's P0, no report; the load cells show both muscles pulling.
        for _ in 0..200 {
            run(&mut cycle, &link, &mut clock, None);
        }
        assert_eq!(published(&cycle), [(RIG_P0_PA, 0.0, 0.0); 2]);
        let hip = cycle.last_sample().joints[0];
        println!("hip disabled at 0.25 MPa: pulls {:?} N", hip.muscle_force_n);
        assert!(
            hip.muscle_force_n
                .iter()
                .all(|&f| (500.0..800.0).contains(&f)),
            "{hip:?}"
        );
        let at_rig_p0 = hip.muscle_force_n;

        // Enabled, the law's 0.4 MPa goes out from its first step, with its report made of
        // the very pulls the sample publishes.
        control.set_nominal(Some(400_000.0));
        assert_eq!(
            run(&mut cycle, &link, &mut clock, Some(Command::Enable)),
            Some(Outcome::Done)
        );
        for _ in 0..400 {
            let sample = cycle.last_sample().joints;
            for (j, (p0, human_nm, compliance)) in published(&cycle).into_iter().enumerate() {
                let [flexor_n, extensor_n] = sample[j].muscle_force_n;
                assert!((p0 - LAW_P0_PA).abs() < 1e-9, "joint {j}: {p0} Pa");
                assert_eq!(human_nm, DISK_M * (flexor_n - extensor_n));
                assert_eq!(compliance, COMPLIANCE);
            }
            run(&mut cycle, &link, &mut clock, None);
        }
        // The plant got it: both hip muscles pull about 0.4 / 0.25 times as hard.
        let stiff = cycle.last_sample().joints[0].muscle_force_n;
        println!("hip enabled at 0.4 MPa: pulls {stiff:?} N");
        for muscle in 0..2 {
            let ratio = stiff[muscle] / at_rig_p0[muscle];
            assert!((ratio - 1.6).abs() < 0.1, "muscle {muscle}: x{ratio}");
        }

        // A step that sets no P0 leaves the rig file's, not the law's of the step before.
        control.set_nominal(None);
        run(&mut cycle, &link, &mut clock, None);
        assert_eq!(published(&cycle).map(|(p0, ..)| p0), [RIG_P0_PA; 2]);
        control.set_nominal(Some(400_000.0));
        run(&mut cycle, &link, &mut clock, None);
        assert_eq!(published(&cycle).map(|(p0, ..)| p0), [LAW_P0_PA; 2]);

        // Disabled: back to the rig file's stiffness, no report.
        run(&mut cycle, &link, &mut clock, Some(Command::Disable));
        assert_eq!(published(&cycle), [(RIG_P0_PA, 0.0, 0.0); 2]);

        // A stop returns the pair to the rig file's P0 in the cycle it trips, while the ramp
        // of dP runs.
        run(&mut cycle, &link, &mut clock, Some(Command::Enable));
        assert_eq!(published(&cycle).map(|(p0, ..)| p0), [LAW_P0_PA; 2]);
        run(
            &mut cycle,
            &link,
            &mut clock,
            Some(Command::Stop(StopCause::Command)),
        );
        assert_eq!(cycle.interlock().state(), StopState::Stopping);
        assert_eq!(published(&cycle), [(RIG_P0_PA, 0.0, 0.0); 2]);
        for _ in 0..30 {
            run(&mut cycle, &link, &mut clock, None);
        }
        assert_eq!(cycle.interlock().state(), StopState::Stopped);
        assert_eq!(published(&cycle), [(RIG_P0_PA, 0.0, 0.0); 2]);

        // A law that faults has its P0 dropped with its effort, in the faulting step.
        run(&mut cycle, &link, &mut clock, Some(Command::Reset));
        run(&mut cycle, &link, &mut clock, Some(Command::Enable));
        assert_eq!(published(&cycle).map(|(p0, ..)| p0), [LAW_P0_PA; 2]);
        control.fault.store(true, Ordering::Relaxed);
        run(&mut cycle, &link, &mut clock, None);
        assert!(matches!(
            cycle.interlock().cause(),
            StopCause::LawFault { .. }
        ));
        assert_eq!(published(&cycle), [(RIG_P0_PA, 0.0, 0.0); 2]);
    }

    #[test]
    fn a_limit_in_the_faults_cycle_is_the_cause_reported() {
        // The stand-in faults on the cycle the elbow passes 5 deg, the limit set here: the
        // limit, which a law may well have faulted on, is what the operator is told.
        let (mut cycle, link, _) = elbow(&["joints[0].limits.max_deg=5"]);
        let limit = 5f64.to_radians();
        cycle.laws[cycle.active_law] = Some(Box::new(Flaky {
            fault_above_rad: limit,
            ..Flaky::new(u64::MAX, Arc::new(AtomicU64::new(0)))
        }));
        let mut clock = ManualClock::new(0);
        run(&mut cycle, &link, &mut clock, Some(Command::Enable));
        for _ in 0..5_000 {
            if cycle.interlock().is_stopped() {
                break;
            }
            run(&mut cycle, &link, &mut clock, None);
        }
        assert!(cycle.last_sample().joints[0].q_rad > limit);
        assert!(cycle.laws[cycle.active_law].as_ref().unwrap().fault());
        assert_eq!(
            cycle.interlock().cause(),
            StopCause::JointLimit { joint: 0 }
        );
    }
}

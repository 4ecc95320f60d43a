//! Typed rig description. Every field is SI unless its name says otherwise.

use std::path::PathBuf;

/// Most joints a rig may declare; fixed so the real-time path can use fixed-size arrays.
pub const MAX_JOINTS: usize = 8;

/// A validated rig description.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Rig name (`name`), used for service names and logs; `[a-z0-9-]+`.
    pub name: String,
    /// Where this description came from (the rig file path).
    pub source: PathBuf,
    /// Control period (`period_us`, 100..=100000 us), in ns.
    pub period_ns: u64,
    /// Real-time settings (`[rt]`).
    pub rt: RtSettings,
    /// Which fieldbus carries the process image (`[bus]`).
    pub bus: BusConfig,
    /// Control-law selection (`[control]`).
    pub control: ControlConfig,
    /// What the rig does on a stop, a fault or SIGTERM (`[stop]`).
    pub stop: StopBehaviour,
    /// What the loop does about late cycles (`[overrun]`).
    pub overrun: OverrunPolicy,
    /// Joints in process-image order (`[[joints]]`), 1..=[`MAX_JOINTS`], unique names.
    pub joints: Vec<Joint>,
    /// The independent safety supervisor (`[supervisor]`, optional: defaults apply).
    pub supervisor: SupervisorConfig,
    /// The plant simulated behind the virtual bus (`[sim]`); required when `bus.kind = "virtual"`.
    pub sim: Option<SimConfig>,
    /// The model the controllers and identifiers use (`[model]`, optional): links, actuators
    /// and where an unknown payload sits. Separate from `[sim]`, the simulated truth, so that
    /// `--set sim....` changes the plant and never what the laws believe about it.
    pub model: Option<ModelConfig>,
    /// Gains and settings of the PD family of laws (`[joints.pd]`, `[control.pd_robust]`,
    /// `[control.pd_adaptive]`; all optional).
    pub pd: PdConfig,
    /// Gains and settings of the zero-force laws (`[joints.zero_force]`,
    /// `[control.zero_force]`, `[control.fuzzy]`; all optional).
    pub zero_force: ZeroForceConfig,
}

/// Settings of `exo-supervisor`, and whether `exod` requires it.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisorConfig {
    /// exod stops the rig, and refuses to enable it, without a fresh heartbeat
    /// (`required`, default false).
    pub required: bool,
    /// Heartbeat period of the supervisor (`heartbeat_period_ms`, (0, 1000], default 10), s.
    pub heartbeat_period_s: f64,
    /// A heartbeat older than this stops the rig when required (`heartbeat_timeout_ms`,
    /// greater than the period, at most 10000, default 50), s.
    pub heartbeat_timeout_s: f64,
    /// The supervisor treats a state older than this as a fault (`stale_after_ms`,
    /// (0, 10000], default 50), s.
    pub stale_after_s: f64,
    /// The supervisor's own limits per joint, in joint order (`[[supervisor.joints]]`, matched
    /// by `name`; a joint or a key not listed takes the joint's own limit).
    pub limits: Vec<JointLimits>,
    /// The supervisor's own following limit per joint, in joint order, under the laws that
    /// track references (`[[supervisor.joints]] max_following_error_deg`, (0, 360]; default
    /// the joint's own `[joints.limits] max_following_error_deg`), rad.
    pub max_following_error_rad: Vec<f64>,
    /// Commands run on events (`[supervisor.hooks]`).
    pub hooks: SupervisorHooks,
}

/// Commands the supervisor runs on events, outside any real-time path. Each is an argv
/// (program and arguments, no shell); empty = none. The event is passed in the environment
/// (`EXO_RIG`, `EXO_EVENT`, `EXO_CAUSE`, `EXO_JOINT`, `EXO_MODE`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SupervisorHooks {
    /// On every stop of the rig (`on_stop`).
    pub on_stop: Vec<String>,
    /// On a violation the supervisor itself found (`on_fault`).
    pub on_fault: Vec<String>,
    /// On a change of control law (`on_mode_change`).
    pub on_mode_change: Vec<String>,
    /// A hook still running after this is killed (`timeout_ms`, (0, 600000], default 5000), s.
    pub timeout_s: f64,
}

/// Real-time scheduling of the control thread.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtSettings {
    /// SCHED_FIFO priority (`priority`, 1..=99).
    pub priority: u8,
    /// CPU to pin the control thread to (`cpu`, optional).
    pub cpu: Option<usize>,
    /// Lock all memory with `mlockall` (`lock_memory`, default true).
    pub lock_memory: bool,
}

/// The fieldbus behind the process image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusConfig {
    /// Loopback into the simulator (`kind = "virtual"`).
    Virtual,
    /// EtherCAT on a network interface (`kind = "ethercat"`, `interface = "eth0"`, the
    /// segment in `[[bus.subdevices]]`).
    EtherCat(crate::EtherCatSegment),
    /// CAN through SocketCAN (`kind = "socketcan"`, `interface = "can0"`).
    SocketCan {
        /// CAN interface name.
        interface: String,
    },
}

/// Control-law selection and the parameters of the laws that are not per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlConfig {
    /// Law selected at start (`law`).
    pub law: LawKind,
    /// Parameters of `ann-ukf` and `ann-ukf-noxi` (`[control.ann_ukf]`, optional; every key
    /// defaults to the value of 000_e3691d2c67c97e6f.txt sec. IV-A).
    pub ann_ukf: AnnUkfSettings,
}

/// How the hidden weights of the `ann-ukf` network start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HiddenInit {
    /// All zero, as in 000_e3691d2c67c97e6f.txt sec. IV-A (`"zero"`). The hidden layer then
    /// never learns (every neuron sees the same gradient); only `xi` and the output bias do.
    Zero,
    /// Seven neurons with their centres spread over 0-80 deg (`"spread"`).
    Spread,
    /// Six spread neurons and one on the reference's rate, `tanh(100 (theta_d - theta_d_prev))`
    /// (`"spread_with_rate"`): lets the network lead the valve's lag.
    SpreadWithRate,
}

/// Parameters of the active neural network law (000_e3691d2c67c97e6f.txt eq. (1)-(9)), in
/// the paper's units: degrees in, volts of valve command out, per 1 ms step. The defaults
/// are the paper's; the last five keys are the robustness measures documented in
/// `exo_control::AnnUkfConfig`, off by default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnnUkfSettings {
    /// Process noise of each hidden weight per step (`q_hidden`, default 0.001), per unit of
    /// pre-activation.
    pub q_hidden: f64,
    /// Process noise of each output weight per step (`q_output_v2`, default 0.01), V^2.
    pub q_output_v2: f64,
    /// Process noise of `xi` per step (`q_xi_v2`, default 0.1), V^2.
    pub q_xi_v2: f64,
    /// Initial variance of each hidden weight (`p0_hidden`, default 1).
    pub p0_hidden: f64,
    /// Initial variance of each output weight (`p0_output_v2`, default 1), V^2.
    pub p0_output_v2: f64,
    /// Initial variance of `xi` (`p0_xi_v2`, default 1), V^2.
    pub p0_xi_v2: f64,
    /// Measurement noise variance `R` (`r_v2`, default 1), V^2.
    pub r_v2: f64,
    /// Innovation scale `eta = u_max / theta_max` (`eta_v_per_deg`, default 0.125), V/deg.
    pub eta_v_per_deg: f64,
    /// Largest command (`u_max_v`, default 10), V.
    pub u_max_v: f64,
    /// How the hidden weights start (`initial_hidden`, default `"zero"`).
    pub initial_hidden: HiddenInit,
    /// Angle unit of the hidden weights' noise (`angle_scale_deg`, default 1), deg.
    pub angle_scale_deg: f64,
    /// Ceiling of the covariance diagonal as a multiple of `P0 + Q` (`p_ceiling`, default
    /// infinite: none).
    pub p_ceiling: f64,
    /// Leak time constant of `xi` (`xi_leak_steps`, default infinite: none), steps.
    pub xi_leak_steps: f64,
    /// Bound of the error in the innovation (`innovation_max_deg`, default infinite), deg.
    pub innovation_max_deg: f64,
    /// Ceiling of the update gain (`gain_max_v_per_deg`, default infinite), V/deg.
    pub gain_max_v_per_deg: f64,
}

impl Default for AnnUkfSettings {
    /// The values of 000_e3691d2c67c97e6f.txt sec. IV-A, no robustness measure.
    fn default() -> Self {
        AnnUkfSettings {
            q_hidden: 0.001,
            q_output_v2: 0.01,
            q_xi_v2: 0.1,
            p0_hidden: 1.0,
            p0_output_v2: 1.0,
            p0_xi_v2: 1.0,
            r_v2: 1.0,
            eta_v_per_deg: 10.0 / 80.0,
            u_max_v: 10.0,
            initial_hidden: HiddenInit::Zero,
            angle_scale_deg: 1.0,
            p_ceiling: f64::INFINITY,
            xi_leak_steps: f64::INFINITY,
            innovation_max_deg: f64::INFINITY,
            gain_max_v_per_deg: f64::INFINITY,
        }
    }
}

/// The control laws a rig file may select.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// Per-joint PID (`"pid"`), baseline of 000_e3691d2c67c97e6f.txt.
    Pid,
    /// Active neural network with an unscented Kalman filter (`"ann-ukf"`),
    /// 000_e3691d2c67c97e6f.txt eq. (1)-(9).
    AnnUkf,
    /// The same without the approximation error `xi` (`"ann-ukf-noxi"`), the ablation of
    /// 000_e3691d2c67c97e6f.txt Fig. 11.
    AnnUkfNoXi,
    /// PD in joint torque (`"pd"`), 004_1d319cf167602594.txt eq. (8).
    Pd,
    /// PD plus the declared model's gravity torque at the measured pose (`"pd-gravity"`),
    /// 004_1d319cf167602594.txt eq. (9).
    PdGravity,
    /// PD plus a robust compensator (`"pd-robust"`), 004_1d319cf167602594.txt eq. (10)-(11).
    PdRobust,
    /// PD plus adaptive desired gravity compensation with an estimate of the payload's mass
    /// (`"pd-adaptive-gravity"`), 004_1d319cf167602594.txt eq. (12)-(13).
    PdAdaptiveGravity,
    /// Zero-force control (`"zero-force-pid"`): the interaction torque from the joint torque
    /// sensors and the declared model, driven to zero by a PID that adds to the model's
    /// feed-forward, 001_39357a64c1087311.txt eq. (14)-(16).
    ZeroForcePid,
    /// The same with gains scheduled by a Mamdani fuzzy system (`"fuzzy-zero-force"`),
    /// 001_39357a64c1087311.txt eq. (17)-(21), Tables 3-5.
    FuzzyZeroForce,
    /// Force feedback on the cuff sensor towards zero over the model's compensation of the
    /// robot (`"transparent"`), 003_52d394c4a6614df2.txt sec. 2.3: weight support at
    /// `alpha = 0`.
    Transparent,
    /// Weight support, basic compensation (`"weight-support-bc"`): a PI on the cuff torque
    /// towards the weight model's, 003_52d394c4a6614df2.txt eq. (7)-(9).
    WeightSupportBc,
    /// BC plus the feed-forward learnt on the theoretical torque (`"weight-support-fftf"`),
    /// 003_52d394c4a6614df2.txt eq. (10).
    WeightSupportFftf,
    /// FFTF plus the feed-forward learnt on the angle (`"weight-support-ffcm"`),
    /// 003_52d394c4a6614df2.txt eq. (11)-(12).
    WeightSupportFfcm,
    /// Trajectory tracking whose stiffness yields to the person (`"impedance-aan"`,
    /// assist-as-needed): the person's torque from a network's joint-torque estimate less the
    /// muscles' torque, and the nominal pressure lowered while they help,
    /// 002_c170167d71e28068.txt eq. (4)-(11).
    ImpedanceAan,
}

impl LawKind {
    /// Every law, in the order `list-modes` shows them.
    pub const ALL: [LawKind; 14] = [
        LawKind::Pid,
        LawKind::AnnUkf,
        LawKind::AnnUkfNoXi,
        LawKind::Pd,
        LawKind::PdGravity,
        LawKind::PdRobust,
        LawKind::PdAdaptiveGravity,
        LawKind::ZeroForcePid,
        LawKind::FuzzyZeroForce,
        LawKind::Transparent,
        LawKind::WeightSupportBc,
        LawKind::WeightSupportFftf,
        LawKind::WeightSupportFfcm,
        LawKind::ImpedanceAan,
    ];

    /// The name used in rig files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Pid => "pid",
            LawKind::AnnUkf => "ann-ukf",
            LawKind::AnnUkfNoXi => "ann-ukf-noxi",
            LawKind::Pd => "pd",
            LawKind::PdGravity => "pd-gravity",
            LawKind::PdRobust => "pd-robust",
            LawKind::PdAdaptiveGravity => "pd-adaptive-gravity",
            LawKind::ZeroForcePid => "zero-force-pid",
            LawKind::FuzzyZeroForce => "fuzzy-zero-force",
            LawKind::Transparent => "transparent",
            LawKind::WeightSupportBc => "weight-support-bc",
            LawKind::WeightSupportFftf => "weight-support-fftf",
            LawKind::WeightSupportFfcm => "weight-support-ffcm",
            LawKind::ImpedanceAan => "impedance-aan",
        }
    }

    /// Parses a law name as written in rig files and on the command line.
    pub fn from_name(name: &str) -> Option<LawKind> {
        LawKind::ALL.into_iter().find(|law| law.name() == name)
    }

    /// Whether the law needs the rig's declared model (`[model]`): the PD family works in
    /// joint torque, so even the plain PD needs the actuator model that turns its torque
    /// into an effort; the zero-force laws compute the interaction torque with it.
    pub fn needs_model(self) -> bool {
        matches!(
            self,
            LawKind::Pd
                | LawKind::PdGravity
                | LawKind::PdRobust
                | LawKind::PdAdaptiveGravity
                | LawKind::ZeroForcePid
                | LawKind::FuzzyZeroForce
                | LawKind::Transparent
                | LawKind::WeightSupportBc
                | LawKind::WeightSupportFftf
                | LawKind::WeightSupportFfcm
        )
    }

    /// Whether the law is one of 001's zero-force laws: a PID on the interaction torque the
    /// joint torque sensors and the model give.
    pub fn is_zero_force(self) -> bool {
        matches!(self, LawKind::ZeroForcePid | LawKind::FuzzyZeroForce)
    }

    /// Whether the law is one of 003's weight-support family (`transparent` included): a PI
    /// on the cuff sensor's torque.
    pub fn is_weight_support(self) -> bool {
        matches!(
            self,
            LawKind::Transparent
                | LawKind::WeightSupportBc
                | LawKind::WeightSupportFftf
                | LawKind::WeightSupportFfcm
        )
    }

    /// Whether the law follows the joint references. The zero-force and weight-support
    /// laws do not: they follow the person.
    pub fn tracks_reference(self) -> bool {
        !self.is_zero_force() && !self.is_weight_support()
    }

    /// Whether switching to this law from `previous` makes the rig hold every joint where
    /// it is: from a law that followed the person to one that follows references, the arm
    /// is where the person left it and the references from before are stale.
    pub fn holds_the_pose_after(self, previous: LawKind) -> bool {
        self.tracks_reference() && !previous.tracks_reference()
    }

    /// What `rig` lacks for this law, said so that a person can fix the rig file: the first
    /// need in full (it names the section, the joint and the sensor), then, when there are
    /// more, the sections the rest are in, so that one edit of the file can add them all;
    /// `None` when the law can run.
    pub fn unmet_need(self, rig: &Rig) -> Option<String> {
        let needs = self.unmet_needs(rig);
        let (first, rest) = needs.split_first()?;
        let mut also: Vec<(&str, Vec<&str>)> = Vec::new();
        for need in rest {
            match also
                .iter_mut()
                .find(|(section, _)| *section == need.section)
            {
                Some((_, joints)) => joints.extend(need.joint),
                None => also.push((need.section, need.joint.into_iter().collect())),
            }
        }
        if also.is_empty() {
            return Some(first.message.clone());
        }
        let also: Vec<String> = also
            .iter()
            .map(|(section, joints)| match joints.as_slice() {
                [] => section.to_string(),
                joints => format!("{section} on {}", joints.join(", ")),
            })
            .collect();
        Some(format!(
            "{}; it also lacks {}",
            first.message,
            also.join("; ")
        ))
    }

    /// Every need of [`Self::unmet_need`], in the order a person would fix them.
    fn unmet_needs<'r>(self, rig: &'r Rig) -> Vec<Need<'r>> {
        let file = rig.source.display();
        let name = self.name();
        let mut needs = Vec::new();
        if self.needs_model() && rig.model.is_none() {
            needs.push(Need {
                message: format!(
                    "law '{name}' needs the rig's declared model, and {file} has no [model] \
                     section (the links, actuators and payload the law computes with)"
                ),
                section: "[model]",
                joint: None,
            });
        }
        for joint in &rig.joints {
            let mut need = |section: &'static str, message: String| {
                needs.push(Need {
                    message,
                    section,
                    joint: Some(joint.name.as_str()),
                })
            };
            let j = &joint.name;
            if self.is_weight_support() {
                if joint.cuff_sensor.is_none() {
                    need(
                        "[joints.cuff_sensor]",
                        format!(
                            "law '{name}' needs a force sensor at the cuff of every joint, and \
                             joint '{j}' in {file} has none ([joints.cuff_sensor])"
                        ),
                    );
                }
                if joint.weight_support.is_none() {
                    need(
                        "[joints.weight_support]",
                        format!(
                            "law '{name}' needs the person's weight model and gains of every \
                             joint, and joint '{j}' in {file} has none ([joints.weight_support])"
                        ),
                    );
                }
            }
            // 000's network learns one muscle's valve voltage against its angle; on a torque
            // drive or a pair's pressure difference its output has no meaning.
            if matches!(self, LawKind::AnnUkf | LawKind::AnnUkfNoXi)
                && !matches!(joint.actuator, Actuator::PamValve(_))
            {
                need(
                    "[joints.actuator] kind = \"pam_valve\"",
                    format!(
                        "law '{name}' commands the valve of one muscle per joint in volts, and \
                         joint '{j}' in {file} has another actuator ([joints.actuator] kind = \
                         \"pam_valve\")"
                    ),
                );
            }
            if self == LawKind::ImpedanceAan {
                let missing = [
                    (
                        !matches!(joint.actuator, Actuator::PamPair(_)),
                        "an antagonistic muscle pair",
                        "[joints.actuator] kind = \"pam_pair\"",
                    ),
                    (
                        joint.load_cells.is_none(),
                        "load cells on the muscles",
                        "[joints.load_cells]",
                    ),
                    (
                        joint.pair_geometry.is_none(),
                        "the muscles' geometry",
                        "[joints.pair_geometry]",
                    ),
                    (
                        joint.impedance.is_none(),
                        "a joint-torque estimator and impedance settings",
                        "[joints.impedance]",
                    ),
                ];
                for (lacking, what, section) in missing {
                    if lacking {
                        need(
                            section,
                            format!(
                                "law '{name}' needs {what} on every joint, and joint '{j}' in \
                                 {file} has none ({section})"
                            ),
                        );
                    }
                }
            }
            if self.is_zero_force() && joint.torque_sensor.is_none() {
                need(
                    "[joints.torque_sensor]",
                    format!(
                        "law '{name}' needs a joint torque sensor on every joint, and joint \
                         '{j}' in {file} has none ([joints.torque_sensor])"
                    ),
                );
            }
            if (self.is_zero_force() || self.is_weight_support())
                && !matches!(joint.actuator, Actuator::TorqueDrive(_))
            {
                need(
                    "[joints.actuator] kind = \"torque_drive\"",
                    format!(
                        "law '{name}' commands joint torque and needs a torque drive on every \
                         joint, and joint '{j}' in {file} has another actuator \
                         ([joints.actuator] kind)"
                    ),
                );
            }
        }
        needs
    }
}

/// One thing a law needs that a rig file lacks ([`LawKind::unmet_need`]).
struct Need<'r> {
    /// The whole sentence, naming the law, the file, the joint and the section.
    message: String,
    /// The section (or key) to add.
    section: &'static str,
    /// The joint that lacks it (`None` for the rig as a whole).
    joint: Option<&'r str>,
}

/// What the actuators do when the rig stops (`[stop] behaviour`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopBehaviour {
    /// Command zero effort at once: valves vent, drives release (`"vent"`).
    Vent,
    /// Keep the last commanded effort (`"hold"`).
    Hold,
    /// Ramp the effort linearly from its last value to zero (`"ramp"`, `ramp_ms` 1..=10000).
    Ramp {
        /// Ramp duration, s.
        duration_s: f64,
    },
}

/// What the loop does about cycles that finish after their deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OverrunPolicy {
    /// This many consecutive overrun cycles latch a protective stop
    /// (`max_consecutive`, 1..=10000).
    pub max_consecutive: u32,
}

/// One joint: limits, sensors, actuator and per-law parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Joint name (`name`), unique in the rig, `[a-z0-9_-]+`.
    pub name: String,
    /// Position and velocity limits (`[joints.limits]`).
    pub limits: JointLimits,
    /// Peak speed at which a new reference closes its gap from where the joint is
    /// (`[joints.limits] lead_in_deg_s`, optional, below `max_velocity_deg_s`; default 20
    /// deg/s or half the speed limit, whichever is lower), rad/s. See `exo_control::LeadIn`.
    pub lead_in_rad_s: f64,
    /// Largest distance between a tracking law's reference and the joint while the law
    /// drives (`[joints.limits] max_following_error_deg`, optional, (0, 360], default 30
    /// deg), rad: beyond it the angle sensor or the drive is not what the law thinks, and
    /// the interlock stops the rig (`following_error`). So does a reference that travels
    /// [`FROZEN_TRAVEL_SHARE`] of it while the angle reading stands still.
    pub max_following_error_rad: f64,
    /// Incremental encoder on the joint axis (`[joints.encoder]`).
    pub encoder: Encoder,
    /// What drives the joint (`[joints.actuator]`).
    pub actuator: Actuator,
    /// Joint torque sensor (`[joints.torque_sensor]`, optional).
    pub torque_sensor: Option<TorqueSensor>,
    /// Force sensor at the cuff where the person is strapped to the link
    /// (`[joints.cuff_sensor]`, optional).
    pub cuff_sensor: Option<CuffSensor>,
    /// Load cells in series with the two muscles of an antagonistic pair
    /// (`[joints.load_cells]`, optional, `pam_pair` joints only).
    pub load_cells: Option<LoadCells>,
    /// PID gains (`[joints.pid]`).
    pub pid: PidGains,
    /// The person's weight model and the weight-support gains (`[joints.weight_support]`,
    /// optional).
    pub weight_support: Option<WeightSupport>,
    /// Where an antagonistic pair's muscles run, as measured on the rig
    /// (`[joints.pair_geometry]`, optional; `pam_pair` joints only).
    pub pair_geometry: Option<PairGeometry>,
    /// The joint-torque estimator and impedance rule of 002_c170167d71e28068.txt
    /// (`[joints.impedance]`, optional; `pam_pair` joints only).
    pub impedance: Option<Impedance>,
}

/// The reference's travel, as a share of a joint's `max_following_error_deg`, without a
/// change of the angle reading that counts as a frozen sensor (exod's following check and
/// exo-supervisor's).
pub const FROZEN_TRAVEL_SHARE: f64 = 1.0 / 3.0;

/// Joint limits, checked by the in-loop interlock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest allowed position (`min_deg`), rad.
    pub min_rad: f64,
    /// Highest allowed position (`max_deg`, > `min_deg`), rad.
    pub max_rad: f64,
    /// Largest allowed speed (`max_velocity_deg_s`, > 0), rad/s.
    pub max_velocity_rad_s: f64,
}

/// Incremental encoder read as a signed multi-turn count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    /// Counts per joint revolution after quadrature decoding (`counts_per_rev`, 4..=2^30);
    /// a 2500 P/R encoder decoded x4 gives 10000.
    pub counts_per_rev: u32,
    /// Joint angle when the count is zero (`offset_deg`, default 0), rad.
    pub offset_rad: f64,
    /// Count decreases when the joint angle increases (`inverted`, default false).
    pub inverted: bool,
}

/// What drives a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuator {
    /// A pneumatic artificial muscle fed by a proportional pressure regulator
    /// (`kind = "pam_valve"`, e.g. Festo DMSP + VPPM). Effort unit: Pa (gauge).
    PamValve(ValveProfile),
    /// A servo drive in torque mode (`kind = "torque_drive"`). Effort unit: N m.
    TorqueDrive(TorqueDriveProfile),
    /// An antagonistic pair of muscles, each behind its own regulator of the same type
    /// (`kind = "pam_pair"`, 002_c170167d71e28068.txt sec. 2 and Fig. 2). The effort is the
    /// pressure difference `dP`, Pa: the flexor gets `P0 + dP`, the extensor `P0 - dP`.
    PamPair(PamPairProfile),
}

impl Actuator {
    /// The `kind` written in rig files.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Actuator::PamValve(_) => "pam_valve",
            Actuator::TorqueDrive(_) => "torque_drive",
            Actuator::PamPair(_) => "pam_pair",
        }
    }

    /// SI unit of the effort: `"Pa"` for valves (a pair's pressure difference too), `"N m"`.
    pub fn effort_unit(&self) -> &'static str {
        match self {
            Actuator::PamValve(_) | Actuator::PamPair(_) => "Pa",
            Actuator::TorqueDrive(_) => "N m",
        }
    }

    /// The pressure regulator type behind the joint, if it is pneumatic.
    pub fn valve(&self) -> Option<&ValveProfile> {
        match self {
            Actuator::PamValve(valve) => Some(valve),
            Actuator::PamPair(pair) => Some(&pair.valve),
            Actuator::TorqueDrive(_) => None,
        }
    }

    /// Lowest and highest effort the actuator accepts, in its effort unit (Pa or N m).
    pub fn effort_range(&self) -> (f64, f64) {
        match self {
            Actuator::PamValve(valve) => (0.0, valve.pressure_max_pa),
            Actuator::TorqueDrive(drive) => (-drive.torque_max_nm, drive.torque_max_nm),
            Actuator::PamPair(pair) => {
                let span = pair.max_difference_pa();
                (-span, span)
            }
        }
    }
}

/// Two regulators of one type feeding an antagonistic pair around a nominal pressure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PamPairProfile {
    /// Both regulators (`pressure_max_mpa`, `command_max_v`, ... as for `pam_valve`).
    pub valve: ValveProfile,
    /// Nominal (co-contraction) pressure `P0` of both muscles at zero effort
    /// (`nominal_pressure_mpa`, (0, pressure_max_mpa)), Pa: sets the joint's stiffness,
    /// 002_c170167d71e28068.txt eq. (10).
    pub nominal_pressure_pa: f64,
}

impl PamPairProfile {
    /// Largest `|dP|` that keeps both `P0 + dP` and `P0 - dP` inside `[0, pressure_max]`, Pa.
    pub fn max_difference_pa(&self) -> f64 {
        self.nominal_pressure_pa
            .min(self.valve.pressure_max_pa - self.nominal_pressure_pa)
    }
}

/// Proportional pressure regulator with analog setpoint and analog pressure feedback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveProfile {
    /// Pressure at full-scale command (`pressure_max_mpa`, (0, 1.2] MPa), Pa.
    pub pressure_max_pa: f64,
    /// Setpoint voltage for `pressure_max` (`command_max_v`, (0, 10] V).
    pub command_max_v: f64,
    /// Output-terminal counts at `command_max_v` (`dac_full_scale_counts`, 1..=32767).
    pub dac_full_scale_counts: i16,
    /// Feedback voltage at `pressure_max` (`feedback_max_v`, (0, 10] V).
    pub feedback_max_v: f64,
    /// Input-terminal counts at `feedback_max_v` (`adc_full_scale_counts`, 1..=32767).
    pub adc_full_scale_counts: i16,
}

/// Servo drive in cyclic synchronous torque mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueDriveProfile {
    /// Largest torque the drive may be commanded (`torque_max_nm`, > 0), N m.
    pub torque_max_nm: f64,
    /// Drive counts per N m of torque command (`counts_per_nm`, > 0).
    pub counts_per_nm: f64,
    /// The drive's own position feedback, read beside the joint encoder (optional).
    pub position: Option<DrivePosition>,
}

/// A drive's own position feedback (CiA 402 position actual value: its motor encoder seen
/// through the gear), checked against the joint encoder every cycle: an encoder that
/// freezes or slips no longer agrees with the drive, whatever law runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrivePosition {
    /// Counts of the drive's position per joint revolution, increasing with `+q`
    /// (`[joints.actuator] position_counts_per_rev`, 4..=2^30): motor encoder counts times
    /// the gear ratio.
    pub counts_per_rev: u32,
    /// Largest disagreement between the joint encoder and the drive's position, from
    /// where they stood when the rig started (`max_position_disagreement_deg`, (0, 90],
    /// default 2 deg), rad: the gear's wind-up and lost motion stay well inside it.
    pub max_disagreement_rad: f64,
}

/// Strain-gauge joint torque sensor read through an ADC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueSensor {
    /// Torque per ADC count (`nm_per_count`, non-zero), N m.
    pub nm_per_count: f64,
    /// ADC count at zero torque (`offset_counts`, default 0).
    pub offset_counts: i16,
}

/// Force sensor at the cuff, its normal axis read through an ADC: the interaction force of
/// 003_52d394c4a6614df2.txt eq. (2), positive when the person pushes the link towards `+q`.
/// With the lever it gives the torque the person puts on the robot joint, `l F` (eq. 3),
/// which is what a law or a score of the person's effort needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CuffSensor {
    /// Force per ADC count (`n_per_count`, non-zero), N.
    pub n_per_count: f64,
    /// ADC count at zero force (`offset_counts`, default 0).
    pub offset_counts: i16,
    /// Distance from the robot joint's axis to the cuff, `l` of eq. (2)-(3) (`lever_mm`,
    /// > 0), m.
    pub lever_m: f64,
}

/// The load cells in series with the flexor and the extensor of an antagonistic pair, each
/// read through an ADC with one calibration for both: the muscles' pulls, which
/// 002_c170167d71e28068.txt eq. (9) turns into the actuator torque; positive in tension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCells {
    /// Force per ADC count (`n_per_count`, > 0), N.
    pub n_per_count: f64,
    /// ADC count at zero force (`offset_counts`, default 0).
    pub offset_counts: i16,
}

/// PID gains of one joint, in effort units (Pa for a valve, N m for a torque drive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain (`kp`, >= 0), effort per rad.
    pub kp: f64,
    /// Integral gain (`ki`, >= 0), effort per rad s.
    pub ki: f64,
    /// Derivative gain (`kd`, >= 0), effort s per rad.
    pub kd: f64,
    /// Derivative low-pass cut-off (`derivative_cutoff_hz`, (0, 500], default 50), Hz.
    pub derivative_cutoff_hz: f64,
    /// Effort added to the PID output (`bias`, default 0), effort units.
    pub bias: f64,
}

/// The simulated plant behind the virtual bus.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Seed of every random source in the simulator (`seed`, default 0).
    pub seed: u64,
    /// Gravitational acceleration (`gravity_m_s2`, [0, 20], default 9.81), m/s^2.
    pub gravity_m_s2: f64,
    /// Proportional valve dynamics (`[sim.valve]`), shared by all valves.
    pub valve: SimValve,
    /// Muscle geometry (`[sim.pam]`), shared by all muscles.
    pub pam: SimPam,
    /// Rate-dependent, asymmetric hysteresis of the muscles (`[sim.pam.hysteresis]`, optional,
    /// off by default), shared by all muscles. Kept beside [`SimPam`] rather than inside it so
    /// that `SimPam` stays the Tondu-Lopez geometry alone.
    pub pam_hysteresis: SimPamHysteresis,
    /// The mechanical end stops of every joint (`[sim.end_stops]`, optional).
    pub end_stops: SimEndStops,
    /// The joints form one coupled serial chain in modified Denavit-Hartenberg frames
    /// (`[sim.chain]`); `None`: each joint is an independent link about a horizontal axis.
    pub chain: Option<SimChain>,
    /// One plant per joint (`[[sim.joints]]`), same names and count as `joints`.
    pub joints: Vec<SimJoint>,
    /// External torque pulses (`[[sim.disturbances]]`, optional), e.g. the push at 55 s of
    /// 000_e3691d2c67c97e6f.txt sec. IV.
    pub disturbances: Vec<SimDisturbance>,
}

/// Mechanical end stops: a spring-damper contact past each joint limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimEndStops {
    /// How far beyond the joint limits the stops sit (`margin_deg`, [0, 90], default 10), rad.
    pub margin_rad: f64,
    /// Contact stiffness (`stiffness_nm_per_rad`, (0, 1e5], default 5000), N m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Contact damping (`damping_nm_s_per_rad`, [0, 1000], default 30), N m s/rad.
    pub damping_nm_s_per_rad: f64,
}

impl Default for SimEndStops {
    /// The `[sim.end_stops]` defaults: 10 deg past the limits, 5000 N m/rad, 30 N m s/rad.
    fn default() -> Self {
        SimEndStops {
            margin_rad: 10f64.to_radians(),
            stiffness_nm_per_rad: 5000.0,
            damping_nm_s_per_rad: 30.0,
        }
    }
}

/// The base of a coupled chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimChain {
    /// Fixed rotation of MDH frame 0 in the base frame as roll, pitch, yaw about base x, y, z
    /// (`base_rotation_deg = [roll, pitch, yaw]`, default `[0, 0, 0]`; `R = Rz Ry Rx`), rad.
    pub base_rotation_rad: [f64; 3],
    /// Direction of gravity in the base frame (`gravity_direction`, any non-zero vector,
    /// normalised at load, default `[0, 0, -1]`); its size is `gravity_m_s2`.
    pub gravity_direction: [f64; 3],
}

/// An external torque pulse on one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimDisturbance {
    /// Index of the joint (`joint`, a joint name in the file).
    pub joint: usize,
    /// Start time from the beginning of the run (`at_s`, >= 0), s.
    pub at_s: f64,
    /// How long it lasts, ramps included (`duration_ms`, (0, 600000]), s.
    pub duration_s: f64,
    /// Torque once built up, positive in `+q` (`torque_nm`, [-1000, 1000]), N m.
    pub torque_nm: f64,
    /// Linear build-up and release time (`ramp_ms`, default 0 = a step), s.
    pub ramp_s: f64,
}

/// Pressure response of a proportional pressure regulator: transport delay, then a
/// first-order lag, then a limit on the pressure slope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimValve {
    /// Time constant (`tau_ms`, (0, 1000] ms), s.
    pub tau_s: f64,
    /// Pressure feedback noise, one standard deviation (`noise_kpa`, [0, 50], default 0), Pa.
    pub noise_pa: f64,
    /// Transport delay between a setpoint and the start of the pressure response
    /// (`delay_ms`, [0, 100], default 0 = none), s: the regulator's internal sampling and the
    /// air's travel down the hose.
    pub delay_s: f64,
    /// Largest pressure slope the regulator delivers (`rate_limit_mpa_s`, >= 0, default
    /// 0 = unlimited), Pa/s: its flow capacity into the muscle volume. 0 disables the limit.
    pub rate_limit_pa_s: f64,
}

/// Braid friction of the muscles: a Bouc-Wen friction state driven by the contraction plus a
/// viscous term (`exo_model::hysteresis`). Subtracted from the Tondu-Lopez force while the
/// muscle shortens, added while it lengthens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPamHysteresis {
    /// Whether the muscles have hysteresis at all (`enabled`, default false).
    pub enabled: bool,
    /// Dry friction independent of pressure: braid threads on each other and the braid's
    /// pretension on the tube (`friction_n`, [0, 500] N, default 3), N.
    pub friction_n: f64,
    /// Dry friction that grows with pressure, the tube pressed onto the braid
    /// (`friction_n_per_mpa`, [0, 1000] N/MPa, default 300), N/Pa.
    pub friction_n_per_pa: f64,
    /// Direction asymmetry of the dry friction (`asymmetry`, (-1, 1), default 0.3), 1: the
    /// friction is `(1 + asymmetry)` times the nominal while the muscle shortens and
    /// `(1 - asymmetry)` times while it lengthens (threads scissoring against the tube's folds
    /// one way, sliding back the other).
    pub asymmetry: f64,
    /// Contraction over which the friction builds up after a reversal, the braid's elastic
    /// pre-sliding (`presliding_contraction`, [1e-4, 0.05], default 0.002), 1.
    pub presliding_contraction: f64,
    /// Sharpness of the transition from sticking to sliding, Bouc-Wen `n`
    /// (`exponent`, [1, 10], default 1), 1.
    pub exponent: f64,
    /// Viscous friction on the contraction rate, the rubber tube's viscoelasticity: the part
    /// that widens the loop with frequency (`viscous_n_s`, [0, 5000] N s, default 300), N s.
    pub viscous_n_s: f64,
}

impl Default for SimPamHysteresis {
    /// The `[sim.pam.hysteresis]` defaults: disabled, parameters for the DMSP-20 elbow.
    fn default() -> Self {
        SimPamHysteresis {
            enabled: false,
            friction_n: 3.0,
            friction_n_per_pa: 300.0e-6,
            asymmetry: 0.3,
            presliding_contraction: 0.002,
            exponent: 1.0,
            viscous_n_s: 300.0,
        }
    }
}

/// McKibben-type muscle type (braid and tube) for the Tondu-Lopez force model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPam {
    /// Inner radius at rest (`radius_mm`, (0, 100] mm), m.
    pub radius_m: f64,
    /// Braid angle at rest (`braid_angle_deg`, (5, 45) deg), rad.
    pub braid_angle_rad: f64,
    /// Contraction correction factor k of Tondu-Lopez (`contraction_k`, [1, 3], default 1.25).
    pub contraction_k: f64,
}

/// One simulated joint: its link, friction, spring, actuator physics, sensor effects and what
/// the person and the world add to it. Every optional effect is off by default.
#[derive(Debug, Clone, PartialEq)]
pub struct SimJoint {
    /// The moving body.
    pub link: SimLink,
    /// Joint friction (`viscous_nm_s_per_rad`, `coulomb_nm`, optional `static_nm`,
    /// `stribeck_velocity_deg_s`).
    pub friction: SimFriction,
    /// Return-spring stiffness (`spring_nm_per_rad`, [0, 1000]), N m/rad.
    pub spring_nm_per_rad: f64,
    /// Return-spring torque at q = 0 (`spring_preload_nm`, [0, 100]), N m.
    pub spring_preload_nm: f64,
    /// The physics of the joint's actuator; its kind follows `[joints.actuator] kind`.
    pub actuator: SimActuator,
    /// Sensor imperfections (`[sim.joints.sensors]`, optional).
    pub sensors: SimSensors,
    /// The person's limb segment strapped to this link (`[sim.joints.human]`, optional).
    pub human: Option<SimHuman>,
    /// A point mass carried by this link (`[sim.joints.payload]`, optional).
    pub payload: Option<SimPayload>,
    /// An elastic band across the joint (`[sim.joints.band]`, optional).
    pub band: Option<SimBand>,
    /// Joint angle at simulation start (`start_deg`, within the joint limits), rad.
    pub start_rad: f64,
}

/// The link a joint moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimLink {
    /// An independent link about a horizontal axis (rigs without `[sim.chain]`).
    Pendulum(SimPendulum),
    /// One link of the coupled chain (`[sim.chain]`).
    Mdh(SimMdhLink),
}

/// An independent link about a horizontal axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPendulum {
    /// Link mass (`mass_kg`, (0, 100]), kg.
    pub mass_kg: f64,
    /// Distance joint axis to centre of mass (`com_mm`, [0, 2000] mm), m.
    pub com_m: f64,
    /// Inertia about the centre of mass (`inertia_kg_m2`, [0, 10]), kg m^2.
    pub inertia_kg_m2: f64,
    /// Link angle from the downward vertical at q = 0 (`gravity_offset_deg`, default 0), rad.
    pub gravity_offset_rad: f64,
}

/// One link of a chain: its joint in modified DH (Craig) parameters and its inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimMdhLink {
    /// `mdh = [alpha_deg, a_mm, d_mm, theta_offset_deg]`: the row of an MDH table
    /// (001_39357a64c1087311.txt Table 1): twist `alpha_{i-1}`, rad.
    pub alpha_rad: f64,
    /// Link length `a_{i-1}`, m.
    pub a_m: f64,
    /// Link offset `d_i`, m.
    pub d_m: f64,
    /// Joint-angle offset, `theta_i = q_i + offset`, rad.
    pub theta_offset_rad: f64,
    /// Link mass (`mass_kg`, [0, 100]), kg.
    pub mass_kg: f64,
    /// Centre of mass in the link frame (`com_xyz_mm = [x, y, z]`), m.
    pub com_m: [f64; 3],
    /// Inertia about the centre of mass in link axes
    /// (`inertia_kg_m2 = [ixx, iyy, izz, ixy, ixz, iyz]`), kg m^2.
    pub inertia_kg_m2: [f64; 6],
}

/// Joint friction: viscous, smoothed Coulomb and Stribeck (`exo_model::friction`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimFriction {
    /// Viscous friction (`viscous_nm_s_per_rad`, [0, 100]), N m s/rad.
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction (`coulomb_nm`, [0, 100]), N m.
    pub coulomb_nm: f64,
    /// Breakaway friction (`static_nm`, [0, 100], default = `coulomb_nm`: no Stribeck dip), N m.
    pub static_nm: f64,
    /// Stribeck velocity (`stribeck_velocity_deg_s`, (0, 1000], default 5), rad/s.
    pub stribeck_velocity_rad_s: f64,
}

/// The physics of a joint's actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimActuator {
    /// One muscle over a pulley against the return spring (`pam_valve` joints).
    Muscle(SimMuscle),
    /// An antagonistic pair on a disk (`pam_pair` joints, `[sim.joints.pair]`).
    Pair(SimPamPair),
    /// A servo drive and gear (`torque_drive` joints, `[sim.joints.drive]`, optional).
    Drive(SimDrive),
}

/// One muscle pulling over a pulley.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimMuscle {
    /// Pulley radius the muscle pulls on (`pulley_radius_mm`, (0, 500] mm), m.
    pub pulley_radius_m: f64,
    /// Muscle active length at rest (`pam_length_mm`, (0, 5000] mm), m.
    pub pam_length_m: f64,
    /// Muscle contraction at q = 0 (`pam_precontraction`, [0, 0.3]), 1.
    pub precontraction: f64,
}

/// Geometry of an antagonistic pair, 002_c170167d71e28068.txt Fig. 2 and eq. (5)-(9): each
/// muscle runs from an anchor at distance `r` from the joint centre to a point on the disk of
/// radius `R`; `phi = pi - alpha - gamma -/+ theta` for the flexor/extensor, with
/// `theta = q - neutral`. The simulated pair's (`[sim.joints.pair]`) and the one the rig
/// declares for its laws (`[joints.pair_geometry]`) have the same keys; `exo_model::pam_pair`
/// holds the lengths and levers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairGeometry {
    /// Disk (rotation) radius `R_i` (`disk_radius_mm`, (0, 500]), m.
    pub disk_radius_m: f64,
    /// Distance `r_i` of the muscle anchors from the joint centre (`anchor_distance_mm`,
    /// (0, 5000], > disk radius), m.
    pub anchor_distance_m: f64,
    /// The constant angles `alpha_i` and `gamma_i` of eq. (5) (`alpha_deg`, `gamma_deg`), rad.
    pub alpha_rad: f64,
    /// See `alpha_rad`.
    pub gamma_rad: f64,
    /// Joint angle at which the two sides mirror each other, `theta = q - neutral` in
    /// eq. (5) (`neutral_deg`, [-180, 180], default 0), rad: puts the pair's symmetric pose
    /// where the joint's range needs it (mid-range of a knee that bends 0-90 deg).
    pub neutral_rad: f64,
}

/// The simulated antagonistic pair: its geometry and the muscles' rest length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPamPair {
    /// Where the muscles run (the keys of [`PairGeometry`]).
    pub geometry: PairGeometry,
    /// Length of each muscle unpressurised and unstretched (`rest_length_mm`), m: contraction
    /// is `1 - L / rest_length` with `L` from eq. (6).
    pub rest_length_m: f64,
}

/// Servo drive and gear imperfections of a torque-mode joint (001_39357a64c1087311.txt).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimDrive {
    /// Torque ripple as a fraction of the commanded torque (`ripple_fraction`, [0, 0.5]), 1.
    pub ripple_fraction: f64,
    /// Cogging torque amplitude, present at zero command (`cogging_nm`, [0, 10]), N m.
    pub cogging_nm: f64,
    /// Ripple periods per joint revolution: motor pole pairs times gear ratio
    /// (`ripple_per_rev`, [0, 100000], default 0 = no ripple), 1.
    pub ripple_per_rev: f64,
    /// Gear friction that grows with the transmitted torque, a fraction of `|tau|`
    /// (`load_friction_fraction`, [0, 0.5]), 1.
    pub load_friction_fraction: f64,
    /// Bandwidth of the drive's current loop (`bandwidth_hz`, [0, 10000], 0 = instant), Hz.
    pub bandwidth_hz: f64,
    /// Torsional stiffness of the gear between the drive's position sensor and the link
    /// (`gear_stiffness_nm_per_rad`, [0, 1e7], 0 = rigid), N m/rad: the drive's own position
    /// leads the joint by the transmitted torque over it (the link itself stays rigid).
    pub gear_stiffness_nm_per_rad: f64,
}

/// What the sensors get wrong; every field 0 means a perfect sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimSensors {
    /// Angle offset added to the true angle (`angle_offset_deg`), rad.
    pub angle_offset_rad: f64,
    /// Angle gain error: reads `(1 + e) q` (`angle_gain_error`, [-0.5, 0.5]), 1.
    pub angle_gain_error: f64,
    /// Angle noise, one standard deviation (`angle_noise_deg`, [0, 10]), rad.
    pub angle_noise_rad: f64,
    /// Angle resolution of an analog sensor (potentiometer through an ADC) before the
    /// encoder channel (`angle_resolution_deg`, [0, 10], 0 = none), rad.
    pub angle_resolution_rad: f64,
    /// Angle measurement delay (`angle_delay_ms`, [0, 100]), s.
    pub angle_delay_s: f64,
    /// Backlash between the joint and its angle sensor (`backlash_deg`, [0, 10]), rad.
    pub backlash_rad: f64,
    /// A fault: from this time on the angle reading stops changing, as a frozen encoder's
    /// (`angle_freezes_at_s`, >= 0, 0 = never), s.
    pub angle_freezes_at_s: f64,
    /// A fault: from this time on the torque reading stops changing
    /// (`torque_freezes_at_s`, >= 0, 0 = never), s.
    pub torque_freezes_at_s: f64,
    /// Torque sensor offset (`torque_offset_nm`, [-100, 100]), N m.
    pub torque_offset_nm: f64,
    /// Torque sensor gain error (`torque_gain_error`, [-0.5, 0.5]), 1.
    pub torque_gain_error: f64,
    /// Torque sensor noise, one standard deviation (`torque_noise_nm`, [0, 10]), N m.
    pub torque_noise_nm: f64,
    /// Torque sensor bandwidth, first-order (`torque_bandwidth_hz`, [0, 10000], 0 = unlimited), Hz.
    pub torque_bandwidth_hz: f64,
    /// Torque measurement delay (`torque_delay_ms`, [0, 100]), s.
    pub torque_delay_s: f64,
    /// Pressure feedback offset (`pressure_offset_kpa`, [-100, 100]), Pa.
    pub pressure_offset_pa: f64,
    /// Pressure feedback gain error (`pressure_gain_error`, [-0.5, 0.5]), 1.
    pub pressure_gain_error: f64,
    /// Offset of the force sensors: muscle load cells and the cuff (`force_offset_n`), N.
    pub force_offset_n: f64,
    /// Gain error of the force sensors (`force_gain_error`, [-0.5, 0.5]), 1.
    pub force_gain_error: f64,
    /// Noise of the force sensors, one standard deviation (`force_noise_n`, [0, 100]), N.
    pub force_noise_n: f64,
    /// Resolution of the force sensors (`force_resolution_n`, [0, 10], 0 = none), N.
    pub force_resolution_n: f64,
}

/// The person's limb segment on a link, with the joint misalignment of
/// 003_52d394c4a6614df2.txt eq. (1)-(3), passive visco-elasticity and an active torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimHuman {
    /// Segment mass (forearm and hand, or shank and foot) (`mass_kg`, [0, 50]), kg.
    pub mass_kg: f64,
    /// Distance of the segment's centre of mass from the human joint, `x_g` (`com_mm`), m.
    pub com_m: f64,
    /// Joint misalignment `phi_h` between segment and link (`misalignment_deg`, [-45, 45]), rad.
    pub misalignment_rad: f64,
    /// Segment angle from the downward vertical at `q = 0`, before misalignment
    /// (`angle_offset_deg`, default 0), rad.
    pub angle_offset_rad: f64,
    /// Distance from the human joint to the cuff, `l_i` (`cuff_human_mm`, > 0), m.
    pub cuff_human_m: f64,
    /// Distance from the robot joint to the cuff, `l` (`cuff_robot_mm`, > 0), m.
    pub cuff_robot_m: f64,
    /// Passive joint stiffness (`stiffness_nm_per_rad`, [0, 100]), N m/rad, about `rest_deg`.
    pub stiffness_nm_per_rad: f64,
    /// Passive joint damping (`damping_nm_s_per_rad`, [0, 10]), N m s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Angle the passive stiffness pulls towards (`rest_deg`, default 0), rad.
    pub rest_rad: f64,
    /// The patient's intent: `bias + amplitude sin(2 pi f (t - start))` from `start`
    /// (`intent_nm`, `intent_hz`, `intent_bias_nm`, `intent_start_s`; default none), N m.
    pub intent_amplitude_nm: f64,
    /// Intent frequency, Hz.
    pub intent_frequency_hz: f64,
    /// Constant part of the intent, N m.
    pub intent_bias_nm: f64,
    /// When the intent starts, s: the torque intent and the intended motion both begin here.
    pub intent_start_s: f64,
    /// Stiffness of the person's muscles pulling the joint towards the intended motion `q_h`,
    /// about the human joint (`intent_stiffness_nm_per_rad`, [0, 1000], default 0), N m/rad.
    /// With it the person's torque depends on how the robot moves, as a patient's effort
    /// does: `K_h (q_h(t) - q)`.
    pub intent_stiffness_nm_per_rad: f64,
    /// Damping of the muscles towards the intended velocity, `B_h (dq_h(t) - dq)`
    /// (`intent_damping_nm_s_per_rad`, [0, 100], default 0), N m s/rad.
    pub intent_damping_nm_s_per_rad: f64,
    /// Amplitude `A_h` of the intended motion (`intent_deg`, [0, 180], default 0), rad.
    pub intent_motion_amplitude_rad: f64,
    /// Centre of the intended motion (`intent_centre_deg`, default 0), rad.
    pub intent_motion_centre_rad: f64,
    /// Shape of the intended motion (`intent_profile`, default `"sine"`); its frequency and
    /// start are `intent_frequency_hz` and `intent_start_s`.
    pub intent_profile: SimIntentProfile,
}

/// How the intended joint angle `q_h(t)` of [`SimHuman`] moves, with `c` the centre, `A` the
/// amplitude, `f` the intent frequency and `t_0` its start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimIntentProfile {
    /// `q_h = c + A sin(2 pi f (t - t_0))` from `t_0`, `c` before (`"sine"`).
    Sine,
    /// Point-to-point reaching with holds (`"reach"`): from `t_0`, each period `1/f` the
    /// target goes from `c - A` to `c + A` by a minimum-jerk move, holds, and comes back the
    /// same way in the second half period; `c - A` before `t_0`.
    Reach {
        /// Duration of each move (`intent_move_s`, > 0, default 0.6, at most half a period), s.
        move_s: f64,
    },
}

/// A point mass carried by a link (the dumbbell of 002_c170167d71e28068.txt sec. 3.3, the
/// unknown load `m4` of 004_1d319cf167602594.txt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPayload {
    /// Mass (`mass_kg`, [0, 100]), kg.
    pub mass_kg: f64,
    /// Position in the link frame (`position_mm = [x, y, z]`), m. For an independent link,
    /// `x` runs from the joint axis along the link to its centre of mass and `y` across it
    /// in the plane of motion.
    pub position_m: [f64; 3],
    /// When it is put on, from the start of the run (`from_s`, default 0), s.
    pub from_s: f64,
}

/// An elastic band across a joint, slack on one side of its rest angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimBand {
    /// Stiffness while stretched (`stiffness_nm_per_rad`, (0, 100]), N m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Angle where it starts to stretch (`rest_deg`), rad.
    pub rest_rad: f64,
    /// `true` (`stretched_by = "flexion"`): stretched for `q > rest`, pulling back; `false`
    /// (`"extension"`): stretched for `q < rest`.
    pub stretched_by_flexion: bool,
}

/// The model the controllers and identifiers use (`[model]`): a serial chain in modified DH
/// frames with gravity, each joint's actuator as a torque per unit of effort, and where an
/// unknown payload sits. It is what the laws believe, not what is simulated: the simulator
/// reads `[sim]` only, and nothing here follows a change of `[sim]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelConfig {
    /// The chain's base (`base_rotation_deg`, `gravity_direction`, with the keys, defaults
    /// and meaning of `[sim.chain]`).
    pub base: SimChain,
    /// Gravitational acceleration (`gravity_m_s2`, [0, 20], default 9.81), m/s^2.
    pub gravity_m_s2: f64,
    /// One entry per joint (`[[model.joints]]`), same names and order as `[[joints]]`.
    pub joints: Vec<ModelJoint>,
    /// The point mass whose size the laws do not know (`[model.payload]`, optional).
    pub payload: Option<ModelPayload>,
    /// Velocity below which the joints' Coulomb friction fades to zero, `v_eps` of
    /// `exo_model::friction` (`coulomb_smoothing_deg_s`, (0, 100], default 2), rad/s: a
    /// friction compensation on a noisy velocity must not flip sign at every count.
    pub coulomb_smoothing_rad_s: f64,
}

/// One joint of the declared model: its link and its actuator.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelJoint {
    /// The link (`mdh`, `mass_kg`, `com_xyz_mm`, `inertia_kg_m2`), with the meaning and the
    /// ranges of a `[[sim.joints]]` link of a chain.
    pub link: SimMdhLink,
    /// Joint torque per unit of effort at the neutral pose (`torque_per_effort`, > 0): N m
    /// per Pa of `dP` for a `pam_pair`, per Pa for a `pam_valve`, 1 for a `torque_drive`.
    pub torque_per_effort: f64,
    /// The actuator over the joint's range (`[[model.joints.actuator_map]]`, optional, sorted
    /// by angle); empty: the constant `torque_per_effort` and no torque at zero effort.
    pub actuator_map: Vec<ActuatorMapPoint>,
    /// Viscous friction the model assumes (`viscous_nm_s_per_rad`, [0, 100], default 0),
    /// N m s/rad.
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction the model assumes (`coulomb_nm`, [0, 100], default 0), N m.
    pub coulomb_nm: f64,
}

/// The actuator of a joint at one angle, linear in the effort there:
/// `torque = passive + torque_per_effort * effort`. A pneumatic pair is exactly that
/// (Tondu-Lopez force is linear in pressure); between the points the laws interpolate
/// linearly, beyond them they hold the end values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorMapPoint {
    /// Joint angle (`q_deg`), rad.
    pub q_rad: f64,
    /// Torque at zero effort (`passive_nm`, finite), N m, in `+q`: a pair's stiffness at its
    /// nominal pressure.
    pub passive_nm: f64,
    /// Torque per unit of effort (`torque_per_effort`, > 0), N m per effort unit.
    pub torque_per_effort: f64,
}

/// A point mass of unknown size on one link of the declared model (the load `m4` of
/// 004_1d319cf167602594.txt, which the adaptive law estimates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelPayload {
    /// Index of the joint that moves the link carrying it (`joint`, a joint name).
    pub joint: usize,
    /// Position in that link's frame (`position_mm = [x, y, z]`), m.
    pub position_m: [f64; 3],
    /// The mass assumed before any estimate, `phi_hat(0)` (`mass_kg`, [0, 100], default 0),
    /// kg.
    pub mass_kg: f64,
}

/// Settings of the PD family (`pd`, `pd-gravity`, `pd-robust`, `pd-adaptive-gravity`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PdConfig {
    /// Gains per joint in joint order (`[joints.pd]`, optional per joint); `None`: the P and
    /// D parts of the joint's PID, turned into N m with the model's `torque_per_effort`.
    pub joints: Vec<Option<PdGains>>,
    /// The robust compensator (`[control.pd_robust]`, optional).
    pub robust: PdRobustSettings,
    /// The adaptive gravity compensation (`[control.pd_adaptive]`, optional).
    pub adaptive: PdAdaptiveSettings,
}

/// PD gains of one joint, in joint torque (004_1d319cf167602594.txt eq. (8): `Kp`, `Kd`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdGains {
    /// Proportional gain (`kp_nm_per_rad`, [0, 1e6)), N m/rad.
    pub kp_nm_per_rad: f64,
    /// Derivative gain on the velocity error (`kd_nm_s_per_rad`, [0, 1e6)), N m s/rad.
    pub kd_nm_s_per_rad: f64,
}

/// The robust compensator of 004_1d319cf167602594.txt eq. (11), the same for every joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdRobustSettings {
    /// Filter parameter `g_i` (`filter_rad_s`, (0, 1000], default 3), rad/s: the bandwidth
    /// of the disturbance the compensator cancels.
    pub filter_rad_s: f64,
    /// Nominal input gain `a_i^N` (`a_n`, (0, 1000], default 1), 1.
    pub a_n: f64,
}

impl Default for PdRobustSettings {
    /// `g = 3 rad/s`, `a_N = 1` (see `exo_control::pd` for why).
    fn default() -> Self {
        PdRobustSettings {
            filter_rad_s: 3.0,
            a_n: 1.0,
        }
    }
}

/// The estimator of 004_1d319cf167602594.txt eq. (13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdAdaptiveSettings {
    /// Adaptation gain `Gamma` (`gamma`, [0, 1e6], default 1; 0 holds the estimate),
    /// kg^2/(N m rad).
    pub gamma: f64,
    /// `epsilon_0` (`epsilon_0_per_s`, [0, 1000], default 1), 1/s.
    pub epsilon_0_per_s: f64,
}

impl Default for PdAdaptiveSettings {
    /// `Gamma = 1 kg^2/(N m rad)`, `epsilon_0 = 1/s` (see `exo_control::pd` for why).
    fn default() -> Self {
        PdAdaptiveSettings {
            gamma: 1.0,
            epsilon_0_per_s: 1.0,
        }
    }
}

/// Settings of the zero-force laws (`zero-force-pid`, `fuzzy-zero-force`) of
/// 001_39357a64c1087311.txt sec. 3.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ZeroForceConfig {
    /// Outer-loop gains per joint in joint order (`[joints.zero_force]`, optional per joint);
    /// `None`: [`ZeroForceGains::paper`] at the rig's period.
    pub joints: Vec<Option<ZeroForceGains>>,
    /// The interaction-torque estimator (`[control.zero_force]`, optional).
    pub estimator: InteractionEstimatorSettings,
    /// The fuzzy gain schedule of `fuzzy-zero-force` (`[control.fuzzy]`, optional).
    pub fuzzy: FuzzySettings,
}

/// Gains of the zero-force outer loop of one joint, 001_39357a64c1087311.txt eq. (14): a PID
/// on the interaction torque towards zero, whose output adds to the model's feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroForceGains {
    /// Proportional gain (`kp`, [0, 100]), N m per N m of interaction torque.
    pub kp: f64,
    /// Integral gain (`ki_per_s`, [0, 1e4]), N m per N m s.
    pub ki_per_s: f64,
    /// Derivative gain (`kd_s`, [0, 10]), N m per N m/s.
    pub kd_s: f64,
}

impl ZeroForceGains {
    /// 001 sec. 3's gains, `kp = 5`, `ki = 0.1`, `kd = 5`. `kd` multiplies eq. (14)'s
    /// difference `e(t) - e(t-1)`, so `kd_s = 5 period` at a period of `period_s`. 001 gives
    /// the integral no formula; it is read as a time integral, `ki_per_s = 0.1`. (Read as a
    /// sum per cycle it would be 100/s at 1 ms, and the loop with a person of stiffness `K`
    /// and damping `B` on a link of inertia `J` is then unstable unless
    /// `(1 + kp)^2 B > J ki`: 1.1 N m s/rad on the 5-DOF arm's shoulder, more than a
    /// relaxed arm has.)
    pub fn paper(period_s: f64) -> ZeroForceGains {
        ZeroForceGains {
            kp: 5.0,
            ki_per_s: 0.1,
            kd_s: 5.0 * period_s,
        }
    }
}

/// How the zero-force laws filter the interaction torque they estimate from the joint
/// torque sensors and the declared model (`[control.zero_force]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InteractionEstimatorSettings {
    /// Corner of the critically damped second-order filter on every term of the estimate
    /// (`cutoff_hz`, (0, 500], default 20), Hz.
    pub cutoff_hz: f64,
}

impl Default for InteractionEstimatorSettings {
    fn default() -> Self {
        InteractionEstimatorSettings { cutoff_hz: 20.0 }
    }
}

/// The Mamdani gain schedule of `fuzzy-zero-force`, 001_39357a64c1087311.txt sec. 3 and
/// Tables 3-5 (`[control.fuzzy]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzySettings {
    /// Range of the interaction-torque error `e` (`error_range_nm`, (0, 1000], default 10),
    /// N m: the centres of NB and PB.
    pub error_range_nm: f64,
    /// Range of its rate `ec` (`rate_range_nm_s`, (0, 1e5], default 20), N m/s.
    pub rate_range_nm_s: f64,
    /// Largest change of `kp`, as a fraction of the joint's own `kp` (`kp_change`, [0, 10],
    /// default 1): the centre of PB of the output `dkp`. 001 gives no output universe; by
    /// default it is the gain itself, so PB doubles it and NB takes it away.
    pub kp_change: f64,
    /// Largest change of `ki`, a fraction of the joint's `ki` (`ki_change`, [0, 10], default
    /// 1).
    pub ki_change: f64,
    /// Largest change of `kd`, a fraction of the joint's `kd` (`kd_change`, [0, 10], default
    /// 1).
    pub kd_change: f64,
}

impl Default for FuzzySettings {
    fn default() -> Self {
        FuzzySettings {
            error_range_nm: 10.0,
            rate_range_nm_s: 20.0,
            kp_change: 1.0,
            ki_change: 1.0,
            kd_change: 1.0,
        }
    }
}

/// Weight support of the person's segment on one joint, 003_52d394c4a6614df2.txt sec. 2
/// (`[joints.weight_support]`): the identified weight model, the PI of eq. (8), the level
/// `alpha` of eq. (7) and the feed-forward terms of eq. (10)-(11).
#[derive(Debug, Clone, PartialEq)]
pub struct WeightSupport {
    /// Equivalent mass `m_eq = m x_g / l_i` (`m_eq_kg`, [0, 50]), kg: 003 eq. (5).
    pub m_eq_kg: f64,
    /// Joint misalignment `phi_h` (`misalignment_deg`, [-45, 45]), rad.
    pub misalignment_rad: f64,
    /// The segment's angle from the downward vertical at `q = 0`, before the misalignment
    /// (`angle_offset_deg`, default 0; 90 when `q = 0` is the horizontal, as in 003), rad.
    pub angle_offset_rad: f64,
    /// Proportional gain on the cuff torque's error (`kp`, [0, 100], default 2), 1.
    pub kp: f64,
    /// Integral gain (`ki_per_s`, [0, 1000], default 10), 1/s.
    pub ki_per_s: f64,
    /// Compensation level `alpha` (`alpha`, [0, 1], default 1): 1 carries the whole weight,
    /// 0 is transparent (eq. 7).
    pub alpha: f64,
    /// Feed-forward slope on the theoretical torque, `K_FF,tau` of eq. (10)
    /// (`ff_theoretical`, [-10, 10], default 0), 1.
    pub ff_theoretical: f64,
    /// Its intercept `tau_FF,tau0` (`ff_theoretical_nm`, [-100, 100], default 0), N m.
    pub ff_theoretical_nm: f64,
    /// Feed-forward slope on the angle, `K_FF,q` of eq. (11) (`ff_position_nm_per_deg`,
    /// [-10, 10] N m/deg, default 0), N m/rad.
    pub ff_position_nm_per_rad: f64,
    /// Its intercept `tau_FF,q0` (`ff_position_nm`, [-100, 100], default 0), N m.
    pub ff_position_nm: f64,
    /// Which recordings the feed-forward terms were fitted on (`feedforward_source`,
    /// optional): the provenance 003 sec. 2.2 keeps, written by whoever ran the fit.
    pub feedforward_source: Option<String>,
}

impl WeightSupport {
    /// The support torque the weight model asks at `q_rad`, before `alpha`, with the cuff
    /// `lever_m` out (003 eq. 3 with the angle of the segment from the downward vertical):
    /// `l m_eq g sin(q + offset + phi) / cos(phi)`, N m in `+q` on the person.
    pub fn weight_torque_nm(&self, q_rad: f64, lever_m: f64, gravity_m_s2: f64) -> f64 {
        let phi = self.misalignment_rad;
        self.moment_nm(lever_m, gravity_m_s2) * (q_rad + self.angle_offset_rad + phi).sin()
            / phi.cos()
    }

    /// `l m_eq g`, the weight model's moment (full support, no misalignment), N m.
    pub fn moment_nm(&self, lever_m: f64, gravity_m_s2: f64) -> f64 {
        lever_m * self.m_eq_kg * gravity_m_s2
    }
}

/// Weights of a 3-4-1 network that estimates a joint's torque from its motion,
/// 002_c170167d71e28068.txt sec. 3.2: `M = w2 . logsig(W1 x + b1) + b2` with
/// `x = (q, dq, ddq)` in deg, deg/s, deg/s^2 and `M` in N m. The units are those the
/// published weights imply: the input weights fall by orders of magnitude from `q` to `ddq`
/// (0.25, 0.016, 0.0001 for the hip's first unit), as they must for raw inputs of about
/// 20 deg, 100 deg/s and 1000 deg/s^2; in rad the same weights would leave every unit at
/// its bias.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueNetWeights {
    /// Hidden-layer weights, one row per unit, columns `q`, `dq`, `ddq`.
    pub w1: [[f64; 3]; 4],
    /// Hidden-layer biases.
    pub b1: [f64; 4],
    /// Output weights.
    pub w2: [f64; 4],
    /// Output bias, N m.
    pub b2: f64,
}

impl TorqueNetWeights {
    /// The hip network of 002 sec. 3.2, `w_h1`, `b_h1`, `w_h2`, `b_h2`.
    pub const PUBLISHED_HIP: TorqueNetWeights = TorqueNetWeights {
        w1: [
            [0.2501, -0.0160, 0.0001],
            [0.2824, 0.0654, -0.0004],
            [0.7430, -0.0194, 0.0002],
            [0.0337, 0.0039, 0.0000],
        ],
        b1: [0.7303, 3.1417, 8.0478, -0.9932],
        w2: [3.4649, 0.4422, 2.7205, 13.3358],
        b2: -6.5336,
    };

    /// The knee network of 002 sec. 3.2, `w_k1`, `b_k1`, `w_k2`, `b_k2`.
    pub const PUBLISHED_KNEE: TorqueNetWeights = TorqueNetWeights {
        w1: [
            [-0.0814, -0.0026, -0.0000],
            [-0.0463, -0.0455, -0.0003],
            [-0.0786, -0.0027, -0.0000],
            [-0.0540, 0.0419, 0.0000],
        ],
        b1: [-1.3038, -0.1466, -1.2532, -0.1153],
        w2: [-1.3840, -1.1626, -1.3612, -1.0918],
        b2: 2.1821,
    };
}

/// A network's weights and where they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainedWeights {
    /// The weights.
    pub weights: TorqueNetWeights,
    /// The recording they were trained on (`trained_from`), or the paper for the published
    /// ones: the provenance a reviewer of the rig file needs.
    pub source: String,
}

/// The impedance control of an antagonistic pair, 002_c170167d71e28068.txt sec. 3.3-3.4
/// (`[joints.impedance]`): the torque estimator, the rule of eq. (11) that lowers the
/// nominal pressure when the person helps, and the muscles' spring constants of eq. (10).
#[derive(Debug, Clone, PartialEq)]
pub struct Impedance {
    /// The joint-torque network, `M_NN` of eq. (4) (`[joints.impedance.torque_net]`:
    /// `published = "hip"` or `"knee"`, or trained weights).
    pub torque_net: TrainedWeights,
    /// How far ahead on the reference the declared model's feed-forward is evaluated
    /// (`feedforward_lead_ms`, [0, 500], default 0), s: the regulators' delay and time
    /// constant, which the pressure difference needs to arrive.
    pub feedforward_lead_s: f64,
    /// Repetitive learning of the tracking's feed-forward on a periodic reference
    /// (`learning_gain`, [0, 5], default 0: off): what one period of an error adds to the
    /// learnt feed-forward, as a multiple of the PID's `kp`.
    pub learning_gain: f64,
    /// How far ahead of the error the learnt feed-forward is placed (`learning_lead_ms`,
    /// [0, 1000], default 0), s: the tracking loop's lag at the gait's harmonics.
    pub learning_lead_s: f64,
    /// Cut-off of the critically damped filter on the angle (which gives the estimator's
    /// velocity and acceleration) and on the PAM torque (`filter_hz`, [0.5, 50],
    /// default 5), Hz.
    pub filter_hz: f64,
    /// `K_u` of eq. (11): nominal-pressure reduction per N m of assisting torque
    /// (`ku_kpa_per_nm`, [0, 1000], default 20 kPa/(N m)), Pa/(N m).
    pub ku_pa_per_nm: f64,
    /// Lowest nominal pressure the rule may set (`min_nominal_mpa`, (0, nominal)), Pa; the
    /// rig's `nominal_pressure_mpa` (the initial pressure) is the highest.
    pub min_nominal_pa: f64,
    /// Time constant of the nominal pressure's approach to what eq. (11) asks
    /// (`smoothing_s`, [0, 10], default 0.2), s.
    pub smoothing_s: f64,
    /// Muscle stiffness at zero pressure, `K_0` of 002 Table 2 (`k0_n_per_mm`, [0, 1000],
    /// default 0.691, the hip's), N/m.
    pub k0_n_per_m: f64,
    /// Stiffness per unit of pressure, `K_1` of 002 Table 2 (`k1_n_per_mm_per_100kpa`,
    /// [0, 1000], default 1.096, the hip's), N/m per Pa.
    pub k1_n_per_m_per_pa: f64,
}

//! Rig file -> [`Rig`]: parse, apply overrides, then read and validate every key.
//!
//! Three steps, each in its own module: [`tree`] turns the TOML text into an owned tree whose
//! nodes know their origin, [`overrides`] edits that tree, and the schema below reads it with
//! a [`reader::Table`], which converts units and records every problem it meets. Nothing
//! stops at the first problem: the caller gets all of them, sorted in file order.

mod ethercat;
mod impedance;
mod model;
mod model_file;
mod overrides;
mod reader;
mod sim;
mod supervisor;
mod tree;

use std::path::Path;

pub use model_file::{load_model_file, parse_model_str};

use reader::{IntRange, Issues, Range, Table, TableArray};
use tree::Node;

use crate::errors::{ConfigIssue, Origin, RigErrors};
use crate::types::{
    Actuator, AnnUkfSettings, BusConfig, ControlConfig, CuffSensor, DrivePosition, Encoder,
    FuzzySettings, HiddenInit, Impedance, InteractionEstimatorSettings, Joint, JointLimits,
    LawKind, LoadCells, MAX_JOINTS, OverrunPolicy, PairGeometry, PamPairProfile,
    PdAdaptiveSettings, PdConfig, PdGains, PdRobustSettings, PidGains, Rig, RtSettings,
    StopBehaviour, TorqueDriveProfile, TorqueSensor, ValveProfile, WeightSupport, ZeroForceConfig,
    ZeroForceGains,
};

impl Rig {
    /// Reads and validates a rig file, then applies `overrides` ("key.path=value", the
    /// daemon's `--set`).
    ///
    /// Overrides are applied before validation and checked exactly like the file. On error,
    /// every problem found is returned, in file order, overrides last.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Rig, RigErrors> {
        match std::fs::read_to_string(path) {
            Ok(text) => Rig::parse_str(&text, path, overrides),
            Err(err) => Err(RigErrors {
                issues: vec![ConfigIssue {
                    origin: Origin::File {
                        path: path.to_path_buf(),
                        line: 1,
                    },
                    key_path: String::new(),
                    reason: format!("cannot read file: {err}"),
                }],
            }),
        }
    }

    /// Same as [`Rig::load`], from text already read; `path` is used for messages and
    /// [`Rig::source`].
    pub fn parse_str(text: &str, path: &Path, overrides: &[String]) -> Result<Rig, RigErrors> {
        let mut root = tree::parse_document(text, path).map_err(|issue| RigErrors {
            issues: vec![issue],
        })?;
        let mut issues = Issues::new();
        for arg in overrides {
            overrides::apply(&mut root, arg, &mut issues);
        }
        let rig = read_rig(&root, path, &mut issues);
        sort_in_file_order(&mut issues, overrides);
        match rig {
            Some(rig) if issues.is_empty() => Ok(rig),
            _ => {
                if issues.is_empty() {
                    // Every `None` above records its reason; this only guards against a reader
                    // bug turning into an empty error list.
                    issues.push(ConfigIssue {
                        origin: Origin::File {
                            path: path.to_path_buf(),
                            line: 1,
                        },
                        key_path: String::new(),
                        reason: "internal error: rig rejected without a reason".to_string(),
                    });
                }
                Err(RigErrors { issues })
            }
        }
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|joint| joint.name == name)
    }
}

/// File issues by line (stable, so issues of one line keep the order found), then override
/// issues in the order the overrides were given.
fn sort_in_file_order(issues: &mut [ConfigIssue], overrides: &[String]) {
    issues.sort_by_key(|issue| match &issue.origin {
        Origin::File { line, .. } => (0, *line),
        Origin::Override { arg } => (1, overrides.iter().position(|o| o == arg).unwrap_or(0)),
    });
}

/// Reads the whole rig; `None` if anything is wrong (and then `issues` says what).
fn read_rig(root: &Node, source: &Path, issues: &mut Issues) -> Option<Rig> {
    let mut top = Table::root(root)?;
    let name = read_rig_name(issues, &mut top);
    let period_us: Option<u64> =
        top.req_int(issues, "period_us", IntRange::new(100, 100_000), "us");
    let rt = top.req_table(issues, "rt").and_then(|t| read_rt(issues, t));
    let bus_table = top.req_table(issues, "bus");
    // Whether a law may be selected at start depends on `[model]` being there at all; a
    // `[model]` with problems of its own is reported there.
    let model_given = top.has("model");
    let control = top
        .req_table(issues, "control")
        .and_then(|t| read_control(issues, t, model_given));
    let stop = top
        .req_table(issues, "stop")
        .and_then(|t| read_stop(issues, t));
    let overrun = top
        .req_table(issues, "overrun")
        .and_then(|t| read_overrun(issues, t));
    let joints = top
        .req_table_array(issues, "joints")
        .map(|array| read_joints(issues, array))
        .unwrap_or_default();
    let period_ns = period_us.map(|us| us * 1000);
    let bus = bus_table.and_then(|t| read_bus(issues, t, period_ns, &joints));
    let supervisor = supervisor::read_supervisor_if_any(issues, &mut top, &joints);
    let model = model::read_model_if_any(issues, &mut top, &joints);
    let sim = sim::read_sim_if_any(
        issues,
        &mut top,
        matches!(bus, Some(BusConfig::Virtual)),
        &joints,
    );
    top.finish(issues);

    let ControlParts {
        control,
        pd_robust,
        pd_adaptive,
        estimator,
        fuzzy,
    } = control?;
    let pd = PdConfig {
        joints: joints.iter().map(|j| j.pd).collect::<Option<_>>()?,
        robust: pd_robust,
        adaptive: pd_adaptive,
    };
    let zero_force = ZeroForceConfig {
        joints: joints.iter().map(|j| j.zero_force).collect::<Option<_>>()?,
        estimator,
        fuzzy,
    };
    Some(Rig {
        name: name?,
        source: source.to_path_buf(),
        period_ns: period_us? * 1000,
        rt: rt?,
        bus: bus?,
        control,
        stop: stop?,
        overrun: overrun?,
        joints: build_joints(&joints)?,
        supervisor: supervisor?,
        sim: sim?,
        model: model?,
        pd,
        zero_force,
    })
}

/// The rig name ends up in service names and paths, hence the narrow alphabet.
fn read_rig_name(issues: &mut Issues, top: &mut Table) -> Option<String> {
    let name = top.req_str(issues, "name")?;
    if !is_name(name, false, 64) {
        let reason = format!("must be 1 to 64 characters of a-z, 0-9 and - (got {name:?})");
        top.report(issues, "name", reason);
        return None;
    }
    Some(name.to_string())
}

/// `[a-z0-9-]+` (rig names) or `[a-z0-9_-]+` (joint names), at most `max_len` characters.
fn is_name(name: &str, allow_underscore: bool, max_len: usize) -> bool {
    let allowed = |c: char| {
        c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || (allow_underscore && c == '_')
    };
    !name.is_empty() && name.len() <= max_len && name.chars().all(allowed)
}

fn read_rt(issues: &mut Issues, mut t: Table) -> Option<RtSettings> {
    let priority = t.req_int(issues, "priority", IntRange::new(1, 99), "");
    // Whether the CPU exists is checked where the thread is pinned, not in the file.
    let cpu = t.maybe_int(issues, "cpu", IntRange::at_least(0), "");
    let lock_memory = t.opt_bool(issues, "lock_memory", true);
    t.finish(issues);
    Some(RtSettings {
        priority: priority?,
        cpu: cpu?,
        lock_memory: lock_memory?,
    })
}

fn read_bus(
    issues: &mut Issues,
    mut t: Table,
    period_ns: Option<u64>,
    joints: &[JointParts],
) -> Option<BusConfig> {
    let kind = t.req_choice(issues, "kind", &["virtual", "ethercat", "socketcan"]);
    // `interface` is only asked for by the kinds that have one, so that it is an unknown key
    // of a virtual bus.
    let bus = match kind {
        Some("virtual") => Some(BusConfig::Virtual),
        Some("ethercat") => {
            let interface = read_interface(issues, &mut t);
            ethercat::read_ethercat_bus(issues, &mut t, interface, period_ns, joints)
                .map(BusConfig::EtherCat)
        }
        Some("socketcan") => {
            read_interface(issues, &mut t).map(|interface| BusConfig::SocketCan { interface })
        }
        _ => {
            t.accept_rest();
            None
        }
    };
    t.finish(issues);
    bus
}

fn read_interface(issues: &mut Issues, t: &mut Table) -> Option<String> {
    let interface = t.req_str(issues, "interface")?;
    if interface.is_empty() || interface.contains(char::is_whitespace) {
        let reason = format!("must be a network interface name (got {interface:?})");
        t.report(issues, "interface", reason);
        return None;
    }
    Some(interface.to_string())
}

/// `[control]`, with the law-wide tables of the PD family. A law that needs `[model]` may be
/// selected only when `model_given`.
/// `[control]` and the law settings under it.
struct ControlParts {
    control: ControlConfig,
    pd_robust: PdRobustSettings,
    pd_adaptive: PdAdaptiveSettings,
    estimator: InteractionEstimatorSettings,
    fuzzy: FuzzySettings,
}

fn read_control(issues: &mut Issues, mut t: Table, model_given: bool) -> Option<ControlParts> {
    let name = t.req_str(issues, "law");
    let mut law = name.and_then(LawKind::from_name);
    if let Some(name) = name
        && law.is_none()
    {
        let valid: Vec<&str> = LawKind::ALL.iter().map(|law| law.name()).collect();
        let reason = format!("unknown control law {name:?} (valid: {})", valid.join(", "));
        t.report(issues, "law", reason);
    }
    if let Some(kind) = law
        && kind.needs_model()
        && !model_given
    {
        let reason = format!(
            "law {:?} needs the rig's declared model: add a [model] section (links, \
             actuators, payload)",
            kind.name()
        );
        t.report(issues, "law", reason);
        law = None;
    }
    let ann_ukf = match t.maybe_table(issues, "ann_ukf") {
        Some(Some(a)) => read_ann_ukf(issues, a),
        Some(None) => Some(AnnUkfSettings::default()),
        None => None,
    };
    let robust = t
        .maybe_read(issues, "pd_robust", read_pd_robust)
        .map(Option::unwrap_or_default);
    let adaptive = t
        .maybe_read(issues, "pd_adaptive", read_pd_adaptive)
        .map(Option::unwrap_or_default);
    let estimator = t
        .maybe_read(issues, "zero_force", read_interaction_estimator)
        .map(Option::unwrap_or_default);
    let fuzzy = t
        .maybe_read(issues, "fuzzy", read_fuzzy)
        .map(Option::unwrap_or_default);
    t.finish(issues);
    Some(ControlParts {
        control: ControlConfig {
            law: law?,
            ann_ukf: ann_ukf?,
        },
        pd_robust: robust?,
        pd_adaptive: adaptive?,
        estimator: estimator?,
        fuzzy: fuzzy?,
    })
}

/// `[control.zero_force]`: `cutoff_hz`, optional, default from
/// [`InteractionEstimatorSettings::default`].
fn read_interaction_estimator(
    issues: &mut Issues,
    mut t: Table,
) -> Option<InteractionEstimatorSettings> {
    let d = InteractionEstimatorSettings::default();
    let cutoff = t.opt_f64(
        issues,
        "cutoff_hz",
        Range::open_closed(0.0, 500.0),
        "Hz",
        d.cutoff_hz,
    );
    t.finish(issues);
    Some(InteractionEstimatorSettings { cutoff_hz: cutoff? })
}

/// `[control.fuzzy]`: every key optional, defaults from [`FuzzySettings::default`].
fn read_fuzzy(issues: &mut Issues, mut t: Table) -> Option<FuzzySettings> {
    let d = FuzzySettings::default();
    let error = t.opt_f64(
        issues,
        "error_range_nm",
        Range::open_closed(0.0, 1000.0),
        "N m",
        d.error_range_nm,
    );
    let rate = t.opt_f64(
        issues,
        "rate_range_nm_s",
        Range::open_closed(0.0, 1e5),
        "N m/s",
        d.rate_range_nm_s,
    );
    let change = Range::closed(0.0, 10.0);
    let kp = t.opt_f64(issues, "kp_change", change, "", d.kp_change);
    let ki = t.opt_f64(issues, "ki_change", change, "", d.ki_change);
    let kd = t.opt_f64(issues, "kd_change", change, "", d.kd_change);
    t.finish(issues);
    Some(FuzzySettings {
        error_range_nm: error?,
        rate_range_nm_s: rate?,
        kp_change: kp?,
        ki_change: ki?,
        kd_change: kd?,
    })
}

/// `[control.pd_robust]`: both keys optional, defaults from [`PdRobustSettings::default`].
fn read_pd_robust(issues: &mut Issues, mut t: Table) -> Option<PdRobustSettings> {
    let d = PdRobustSettings::default();
    let filter = t.opt_f64(
        issues,
        "filter_rad_s",
        Range::open_closed(0.0, 1000.0),
        "rad/s",
        d.filter_rad_s,
    );
    let a_n = t.opt_f64(issues, "a_n", Range::open_closed(0.0, 1000.0), "", d.a_n);
    t.finish(issues);
    Some(PdRobustSettings {
        filter_rad_s: filter?,
        a_n: a_n?,
    })
}

/// `[control.pd_adaptive]`: both keys optional, defaults from [`PdAdaptiveSettings::default`].
fn read_pd_adaptive(issues: &mut Issues, mut t: Table) -> Option<PdAdaptiveSettings> {
    let d = PdAdaptiveSettings::default();
    let gamma = t.opt_f64(
        issues,
        "gamma",
        Range::closed(0.0, 1e6),
        "kg^2/(N m rad)",
        d.gamma,
    );
    let epsilon = t.opt_f64(
        issues,
        "epsilon_0_per_s",
        Range::closed(0.0, 1000.0),
        "1/s",
        d.epsilon_0_per_s,
    );
    t.finish(issues);
    Some(PdAdaptiveSettings {
        gamma: gamma?,
        epsilon_0_per_s: epsilon?,
    })
}

/// `[control.ann_ukf]`: every key optional, the paper's value by default.
fn read_ann_ukf(issues: &mut Issues, mut t: Table) -> Option<AnnUkfSettings> {
    let d = AnnUkfSettings::default();
    let variance = Range::closed(0.0, 1e6);
    let mut f = |t: &mut Table, key: &'static str, range: Range, unit: &str, default: f64| {
        t.opt_f64(issues, key, range, unit, default)
    };
    let q_hidden = f(&mut t, "q_hidden", variance, "", d.q_hidden);
    let q_output = f(&mut t, "q_output_v2", variance, "V^2", d.q_output_v2);
    let q_xi = f(&mut t, "q_xi_v2", variance, "V^2", d.q_xi_v2);
    let p0_hidden = f(&mut t, "p0_hidden", variance, "", d.p0_hidden);
    let p0_output = f(&mut t, "p0_output_v2", variance, "V^2", d.p0_output_v2);
    let p0_xi = f(&mut t, "p0_xi_v2", variance, "V^2", d.p0_xi_v2);
    let r = f(&mut t, "r_v2", Range::open_closed(0.0, 1e6), "V^2", d.r_v2);
    let eta = f(
        &mut t,
        "eta_v_per_deg",
        Range::open_closed(0.0, 1e3),
        "V/deg",
        d.eta_v_per_deg,
    );
    let u_max = f(
        &mut t,
        "u_max_v",
        Range::open_closed(0.0, 10.0),
        "V",
        d.u_max_v,
    );
    let scale = f(
        &mut t,
        "angle_scale_deg",
        Range::open_closed(0.0, 360.0),
        "deg",
        d.angle_scale_deg,
    );
    // The robustness measures: absent means off (infinite); a value must be positive.
    let mut measure = |t: &mut Table, key: &'static str, unit: &str| {
        if t.has(key) {
            t.opt_f64(issues, key, Range::above(0.0), unit, f64::INFINITY)
        } else {
            Some(f64::INFINITY)
        }
    };
    let p_ceiling = measure(&mut t, "p_ceiling", "");
    let leak = measure(&mut t, "xi_leak_steps", "steps");
    let innovation = measure(&mut t, "innovation_max_deg", "deg");
    let gain = measure(&mut t, "gain_max_v_per_deg", "V/deg");
    let init = t.opt_choice(
        issues,
        "initial_hidden",
        &["zero", "spread", "spread_with_rate"],
        "zero",
    );
    t.finish(issues);
    Some(AnnUkfSettings {
        q_hidden: q_hidden?,
        q_output_v2: q_output?,
        q_xi_v2: q_xi?,
        p0_hidden: p0_hidden?,
        p0_output_v2: p0_output?,
        p0_xi_v2: p0_xi?,
        r_v2: r?,
        eta_v_per_deg: eta?,
        u_max_v: u_max?,
        initial_hidden: match init? {
            "spread" => HiddenInit::Spread,
            "spread_with_rate" => HiddenInit::SpreadWithRate,
            _ => HiddenInit::Zero,
        },
        angle_scale_deg: scale?,
        p_ceiling: p_ceiling?,
        xi_leak_steps: leak?,
        innovation_max_deg: innovation?,
        gain_max_v_per_deg: gain?,
    })
}

fn read_stop(issues: &mut Issues, mut t: Table) -> Option<StopBehaviour> {
    let behaviour = t.req_choice(issues, "behaviour", &["vent", "hold", "ramp"]);
    // `ramp_ms` is required by a ramp and allowed (still range-checked) with the others, so
    // that `--set stop.behaviour=vent` works on a file written for a ramp.
    let stop = match behaviour {
        Some("ramp") => t
            .req_f64(issues, "ramp_ms", Range::closed(1.0, 10_000.0), "ms")
            .map(|ms| StopBehaviour::Ramp {
                duration_s: ms / 1000.0,
            }),
        Some(other) => {
            t.maybe_f64(issues, "ramp_ms", Range::closed(1.0, 10_000.0), "ms");
            match other {
                "vent" => Some(StopBehaviour::Vent),
                _ => Some(StopBehaviour::Hold),
            }
        }
        None => {
            t.accept_rest();
            None
        }
    };
    t.finish(issues);
    stop
}

fn read_overrun(issues: &mut Issues, mut t: Table) -> Option<OverrunPolicy> {
    let max_consecutive = t.req_int(issues, "max_consecutive", IntRange::new(1, 10_000), "");
    t.finish(issues);
    Some(OverrunPolicy {
        max_consecutive: max_consecutive?,
    })
}

/// What was read of one `[[joints]]` entry: the parts are kept apart because `[sim]` checks
/// names and limits even when another part of the joint is wrong.
struct JointParts {
    name: Option<String>,
    /// `(min_deg, max_deg)`, in the file's unit, for messages about `start_deg`.
    limits_deg: Option<(f64, f64)>,
    limits: Option<JointLimits>,
    /// `[joints.limits] lead_in_deg_s`, rad/s.
    lead_in_rad_s: Option<f64>,
    /// `[joints.limits] max_following_error_deg`, rad.
    max_following_error_rad: Option<f64>,
    encoder: Option<Encoder>,
    /// The actuator's `kind`, kept apart from the actuator so that `[[sim.joints]]` can ask
    /// for that kind's keys even when another actuator value is wrong.
    actuator_kind: Option<ActuatorKind>,
    actuator: Option<Actuator>,
    torque_sensor: Option<Option<TorqueSensor>>,
    cuff_sensor: Option<Option<CuffSensor>>,
    load_cells: Option<Option<LoadCells>>,
    pid: Option<PidGains>,
    /// `[joints.pd]`: `Some(None)` when absent.
    pd: Option<Option<PdGains>>,
    /// `[joints.zero_force]`: `Some(None)` when absent.
    zero_force: Option<Option<ZeroForceGains>>,
    /// `[joints.weight_support]`: `Some(None)` when absent.
    weight_support: Option<Option<WeightSupport>>,
    /// `[joints.pair_geometry]`: `Some(None)` when absent.
    pair_geometry: Option<Option<PairGeometry>>,
    /// `[joints.impedance]`: `Some(None)` when absent.
    impedance: Option<Option<Impedance>>,
}

impl JointParts {
    fn build(&self) -> Option<Joint> {
        Some(Joint {
            name: self.name.clone()?,
            limits: self.limits?,
            lead_in_rad_s: self.lead_in_rad_s?,
            max_following_error_rad: self.max_following_error_rad?,
            encoder: self.encoder?,
            actuator: self.actuator?,
            torque_sensor: self.torque_sensor?,
            cuff_sensor: self.cuff_sensor?,
            load_cells: self.load_cells?,
            pid: self.pid?,
            weight_support: self.weight_support.clone()?,
            pair_geometry: self.pair_geometry?,
            impedance: self.impedance.clone()?,
        })
    }
}

fn build_joints(joints: &[JointParts]) -> Option<Vec<Joint>> {
    joints.iter().map(JointParts::build).collect()
}

fn read_joints(issues: &mut Issues, array: TableArray) -> Vec<JointParts> {
    if !(1..=MAX_JOINTS).contains(&array.len) {
        issues.push(ConfigIssue {
            origin: array.origin.clone(),
            key_path: array.path.clone(),
            reason: format!("must have 1 to {MAX_JOINTS} entries (got {})", array.len),
        });
    }
    let mut joints: Vec<JointParts> = Vec::with_capacity(array.tables.len());
    for table in array.tables {
        let joint = read_joint(issues, table, &joints);
        joints.push(joint);
    }
    joints
}

fn read_joint(issues: &mut Issues, mut t: Table, earlier: &[JointParts]) -> JointParts {
    let name = read_joint_name(issues, &mut t, earlier);
    let LimitParts {
        limits_deg,
        limits,
        lead_in_rad_s,
        max_following_error_rad,
    } = match t.req_table(issues, "limits") {
        Some(limits) => read_limits(issues, limits),
        None => LimitParts {
            limits_deg: None,
            limits: None,
            lead_in_rad_s: None,
            max_following_error_rad: None,
        },
    };
    let encoder = t
        .req_table(issues, "encoder")
        .and_then(|e| read_encoder(issues, e));
    let (actuator_kind, actuator) = match t.req_table(issues, "actuator") {
        Some(a) => read_actuator(issues, a),
        None => (None, None),
    };
    let torque_sensor = match t.maybe_table(issues, "torque_sensor") {
        Some(Some(sensor)) => read_torque_sensor(issues, sensor).map(Some),
        Some(None) => Some(None),
        None => None,
    };
    let cuff_sensor = t.maybe_read(issues, "cuff_sensor", read_cuff_sensor);
    let load_cells = read_pair_section(
        issues,
        &mut t,
        name.as_deref(),
        actuator_kind,
        "load_cells",
        read_load_cells,
    );
    let pid = t.req_table(issues, "pid").and_then(|p| read_pid(issues, p));
    // NOTE: `pd` is asked for only when present, so that the "unknown key (expected one of:
    // ...)" list of a joint without it stays as before (rig/tests/errors.rs pins it).
    let pd = if t.has("pd") {
        t.maybe_read(issues, "pd", read_pd)
    } else {
        Some(None)
    };
    let zero_force = if t.has("zero_force") {
        t.maybe_read(issues, "zero_force", read_zero_force)
    } else {
        Some(None)
    };
    let weight_support = if t.has("weight_support") {
        t.maybe_read(issues, "weight_support", read_weight_support)
    } else {
        Some(None)
    };
    let pair_geometry = read_pair_section(
        issues,
        &mut t,
        name.as_deref(),
        actuator_kind,
        "pair_geometry",
        impedance::read_pair_geometry_table,
    );
    let nominal_pa = match &actuator {
        Some(Actuator::PamPair(pair)) => Some(pair.nominal_pressure_pa),
        _ => None,
    };
    let impedance = read_pair_section(
        issues,
        &mut t,
        name.as_deref(),
        actuator_kind,
        "impedance",
        |i, t| impedance::read_impedance(i, t, nominal_pa),
    );
    t.finish(issues);
    JointParts {
        name,
        limits_deg,
        limits,
        lead_in_rad_s,
        max_following_error_rad,
        encoder,
        actuator_kind,
        actuator,
        torque_sensor,
        cuff_sensor,
        load_cells,
        pid,
        pd,
        zero_force,
        weight_support,
        pair_geometry,
        impedance,
    }
}

/// A section only an antagonistic pair can have (its two muscles' load cells, geometry,
/// impedance): `Some(None)` when absent. Read even on another kind of joint, so that its
/// own problems are reported with the misplacement.
fn read_pair_section<T>(
    issues: &mut Issues,
    t: &mut Table,
    joint: Option<&str>,
    kind: Option<ActuatorKind>,
    key: &'static str,
    read: impl FnOnce(&mut Issues, Table) -> Option<T>,
) -> Option<Option<T>> {
    // NOTE: asked for only when present, as `pd`, so that the "unknown key (expected one
    // of: ...)" list of a joint without them stays short (rig/tests/errors.rs pins it).
    if !t.has(key) {
        return Some(None);
    }
    let section = t.maybe_read(issues, key, read);
    match kind {
        Some(kind) if kind != ActuatorKind::PamPair => {
            let which = joint.map_or_else(|| "this joint".to_string(), |name| format!("{name:?}"));
            let reason = format!(
                "only allowed on a joint with actuator.kind = \"pam_pair\" (an antagonistic \
                 pair of muscles), and joint {which} has kind {:?}",
                kind.name()
            );
            t.report(issues, key, reason);
            None
        }
        _ => section,
    }
}

fn read_joint_name(issues: &mut Issues, t: &mut Table, earlier: &[JointParts]) -> Option<String> {
    let name = t.req_str(issues, "name")?;
    if !is_name(name, true, 64) {
        let reason = format!("must be 1 to 64 characters of a-z, 0-9, _ and - (got {name:?})");
        t.report(issues, "name", reason);
        return None;
    }
    if let Some(first) = earlier.iter().position(|j| j.name.as_deref() == Some(name)) {
        let reason = format!("duplicate joint name {name:?} (also joints[{first}])");
        t.report(issues, "name", reason);
        return None;
    }
    Some(name.to_string())
}

/// Peak speed of the lead-in into a new reference when `lead_in_deg_s` is not given, deg/s
/// (half the joint's speed limit when that is lower).
const DEFAULT_LEAD_IN_DEG_S: f64 = 20.0;

/// The largest distance between a tracking law's reference and its joint when
/// `max_following_error_deg` is not given, deg.
const DEFAULT_MAX_FOLLOWING_ERROR_DEG: f64 = 30.0;

/// What `[joints.limits]` gives, each `None` where it is wrong.
struct LimitParts {
    /// `(min_deg, max_deg)`, in the file's unit, for messages about `start_deg`.
    limits_deg: Option<(f64, f64)>,
    limits: Option<JointLimits>,
    /// `lead_in_deg_s`, rad/s.
    lead_in_rad_s: Option<f64>,
    /// `max_following_error_deg`, rad.
    max_following_error_rad: Option<f64>,
}

/// `[joints.limits]`.
fn read_limits(issues: &mut Issues, mut t: Table) -> LimitParts {
    let min = t.req_f64(issues, "min_deg", Range::FINITE, "deg");
    let max = t.req_f64(issues, "max_deg", Range::FINITE, "deg");
    let velocity = t.req_f64(issues, "max_velocity_deg_s", Range::above(0.0), "deg/s");
    let default_lead_in = velocity.map_or(DEFAULT_LEAD_IN_DEG_S, |v| {
        DEFAULT_LEAD_IN_DEG_S.min(0.5 * v)
    });
    let mut lead_in = t.opt_f64(
        issues,
        "lead_in_deg_s",
        Range::above(0.0),
        "deg/s",
        default_lead_in,
    );
    if let (Some(speed), Some(limit)) = (lead_in, velocity)
        && speed >= limit
    {
        let reason = format!(
            "must be below max_velocity_deg_s (got {speed} >= {limit}): the lead-in into a \
             new reference would trip the speed limit"
        );
        t.report(issues, "lead_in_deg_s", reason);
        lead_in = None;
    }
    let following = t.opt_f64(
        issues,
        "max_following_error_deg",
        Range::open_closed(0.0, 360.0),
        "deg",
        DEFAULT_MAX_FOLLOWING_ERROR_DEG,
    );
    let ordered = match (min, max) {
        (Some(min), Some(max)) if max <= min => {
            let reason = format!("must be greater than min_deg (got {max} <= {min})");
            t.report(issues, "max_deg", reason);
            None
        }
        (Some(min), Some(max)) => Some((min, max)),
        _ => None,
    };
    t.finish(issues);
    let limits = match (ordered, velocity) {
        (Some((min, max)), Some(velocity)) => Some(JointLimits {
            min_rad: min.to_radians(),
            max_rad: max.to_radians(),
            max_velocity_rad_s: velocity.to_radians(),
        }),
        _ => None,
    };
    LimitParts {
        limits_deg: ordered,
        limits,
        lead_in_rad_s: lead_in.map(f64::to_radians),
        max_following_error_rad: following.map(f64::to_radians),
    }
}

fn read_encoder(issues: &mut Issues, mut t: Table) -> Option<Encoder> {
    let counts = t.req_int(
        issues,
        "counts_per_rev",
        IntRange::new(4, 1 << 30),
        "counts",
    );
    let offset = t.opt_f64(issues, "offset_deg", Range::FINITE, "deg", 0.0);
    let inverted = t.opt_bool(issues, "inverted", false);
    t.finish(issues);
    Some(Encoder {
        counts_per_rev: counts?,
        offset_rad: offset?.to_radians(),
        inverted: inverted?,
    })
}

/// The actuator kinds a `[joints.actuator]` may have, in the order messages list them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ActuatorKind {
    PamValve,
    TorqueDrive,
    PamPair,
}

impl ActuatorKind {
    const ALL: [ActuatorKind; 3] = [
        ActuatorKind::PamValve,
        ActuatorKind::TorqueDrive,
        ActuatorKind::PamPair,
    ];
    const NAMES: [&'static str; 3] = ["pam_valve", "torque_drive", "pam_pair"];

    fn from_name(name: &str) -> Option<ActuatorKind> {
        let at = ActuatorKind::NAMES.iter().position(|n| *n == name)?;
        Some(ActuatorKind::ALL[at])
    }

    /// The `kind` as written in rig files.
    fn name(self) -> &'static str {
        match self {
            ActuatorKind::PamValve => "pam_valve",
            ActuatorKind::TorqueDrive => "torque_drive",
            ActuatorKind::PamPair => "pam_pair",
        }
    }

    /// Whether the kind is driven by muscles, which need `[sim.pam]`.
    fn has_muscles(self) -> bool {
        matches!(self, ActuatorKind::PamValve | ActuatorKind::PamPair)
    }
}

/// `[joints.actuator]`: its kind (`None` if missing or unknown) and the actuator (`None` if
/// anything is wrong).
fn read_actuator(issues: &mut Issues, mut t: Table) -> (Option<ActuatorKind>, Option<Actuator>) {
    let kind = t
        .req_choice(issues, "kind", &ActuatorKind::NAMES)
        .and_then(ActuatorKind::from_name);
    // Each kind asks only for its own keys: the other kinds' keys are unknown keys.
    let actuator = match kind {
        Some(ActuatorKind::PamValve) => read_valve(issues, &mut t).map(Actuator::PamValve),
        Some(ActuatorKind::TorqueDrive) => {
            read_torque_drive(issues, &mut t).map(Actuator::TorqueDrive)
        }
        Some(ActuatorKind::PamPair) => read_pam_pair(issues, &mut t).map(Actuator::PamPair),
        None => {
            t.accept_rest();
            None
        }
    };
    t.finish(issues);
    (kind, actuator)
}

/// Analog terminal full scale: a positive 16-bit count.
const FULL_SCALE_COUNTS: IntRange = IntRange::new(1, 32_767);
/// Analog setpoint and feedback voltages.
const VOLTS: Range = Range::open_closed(0.0, 10.0);

fn read_valve(issues: &mut Issues, t: &mut Table) -> Option<ValveProfile> {
    let pressure = t.req_f64(
        issues,
        "pressure_max_mpa",
        Range::open_closed(0.0, 1.2),
        "MPa",
    );
    let command = t.req_f64(issues, "command_max_v", VOLTS, "V");
    let dac = t.req_int(issues, "dac_full_scale_counts", FULL_SCALE_COUNTS, "counts");
    let feedback = t.req_f64(issues, "feedback_max_v", VOLTS, "V");
    let adc = t.req_int(issues, "adc_full_scale_counts", FULL_SCALE_COUNTS, "counts");
    Some(ValveProfile {
        pressure_max_pa: pressure? * 1e6,
        command_max_v: command?,
        dac_full_scale_counts: dac?,
        feedback_max_v: feedback?,
        adc_full_scale_counts: adc?,
    })
}

/// The valve keys plus `nominal_pressure_mpa`, which must leave room both ways: at `P0 = 0`
/// or `P0 = pressure_max` one muscle could never change its pressure.
fn read_pam_pair(issues: &mut Issues, t: &mut Table) -> Option<PamPairProfile> {
    let valve = read_valve(issues, t);
    let nominal = t.req_f64(issues, "nominal_pressure_mpa", Range::above(0.0), "MPa")?;
    if let Some(valve) = valve {
        let max_mpa = valve.pressure_max_pa / 1e6;
        if nominal >= max_mpa {
            let reason = format!("must be less than pressure_max_mpa (got {nominal} >= {max_mpa})");
            t.report(issues, "nominal_pressure_mpa", reason);
            return None;
        }
    }
    Some(PamPairProfile {
        valve: valve?,
        nominal_pressure_pa: nominal * 1e6,
    })
}

fn read_torque_drive(issues: &mut Issues, t: &mut Table) -> Option<TorqueDriveProfile> {
    let torque = t.req_f64(
        issues,
        "torque_max_nm",
        Range::open_closed(0.0, 1000.0),
        "N m",
    );
    let counts = t.req_f64(issues, "counts_per_nm", Range::above(0.0), "counts/(N m)");
    let position = read_drive_position(issues, t);
    Some(TorqueDriveProfile {
        torque_max_nm: torque?,
        counts_per_nm: counts?,
        position: position?,
    })
}

/// `max_position_disagreement_deg` when a drive's position is read and the key is absent,
/// deg.
const DEFAULT_MAX_POSITION_DISAGREEMENT_DEG: f64 = 2.0;

/// A torque drive's `position_counts_per_rev` and `max_position_disagreement_deg`; `Some(None)`
/// when the drive's position is not read.
fn read_drive_position(issues: &mut Issues, t: &mut Table) -> Option<Option<DrivePosition>> {
    let counts = t.maybe_int(
        issues,
        "position_counts_per_rev",
        IntRange::new(4, 1 << 30),
        "counts",
    );
    let disagreement = t.maybe_f64(
        issues,
        "max_position_disagreement_deg",
        Range::open_closed(0.0, 90.0),
        "deg",
    );
    match (counts?, disagreement?) {
        (Some(counts_per_rev), disagreement) => Some(Some(DrivePosition {
            counts_per_rev,
            max_disagreement_rad: disagreement
                .unwrap_or(DEFAULT_MAX_POSITION_DISAGREEMENT_DEG)
                .to_radians(),
        })),
        (None, Some(_)) => {
            t.report(
                issues,
                "max_position_disagreement_deg",
                "needs position_counts_per_rev: without the drive's position there is \
                 nothing to compare the encoder with",
            );
            None
        }
        (None, None) => Some(None),
    }
}

fn read_torque_sensor(issues: &mut Issues, mut t: Table) -> Option<TorqueSensor> {
    let mut scale = t.req_f64(issues, "nm_per_count", Range::FINITE, "N m");
    if scale == Some(0.0) {
        t.report(issues, "nm_per_count", "must be non-zero (got 0)");
        scale = None;
    }
    let offset = read_offset_counts(issues, &mut t);
    t.finish(issues);
    Some(TorqueSensor {
        nm_per_count: scale?,
        offset_counts: offset?,
    })
}

/// An ADC channel's `offset_counts` (16 bit, default 0).
fn read_offset_counts(issues: &mut Issues, t: &mut Table) -> Option<i16> {
    t.opt_int(
        issues,
        "offset_counts",
        IntRange::new(-32_768, 32_767),
        "counts",
        0,
    )
}

/// `[joints.cuff_sensor]`: the scale and offset as for a torque sensor, and the lever that
/// turns its force into the torque on the joint.
fn read_cuff_sensor(issues: &mut Issues, mut t: Table) -> Option<CuffSensor> {
    let mut scale = t.req_f64(issues, "n_per_count", Range::FINITE, "N");
    if scale == Some(0.0) {
        t.report(issues, "n_per_count", "must be non-zero (got 0)");
        scale = None;
    }
    let offset = read_offset_counts(issues, &mut t);
    let lever = t.req_f64(issues, "lever_mm", Range::above(0.0), "mm");
    t.finish(issues);
    Some(CuffSensor {
        n_per_count: scale?,
        offset_counts: offset?,
        lever_m: lever? / 1000.0,
    })
}

/// `[joints.load_cells]`: one scale and offset for both muscles' cells.
fn read_load_cells(issues: &mut Issues, mut t: Table) -> Option<LoadCells> {
    let scale = t.req_f64(issues, "n_per_count", Range::above(0.0), "N");
    let offset = read_offset_counts(issues, &mut t);
    t.finish(issues);
    Some(LoadCells {
        n_per_count: scale?,
        offset_counts: offset?,
    })
}

/// PID gains: non-negative and below an absurd magnitude that would only be a typo.
const GAIN: Range = Range::closed_open(0.0, 1e12);

fn read_pid(issues: &mut Issues, mut t: Table) -> Option<PidGains> {
    let kp = t.req_f64(issues, "kp", GAIN, "");
    let ki = t.req_f64(issues, "ki", GAIN, "");
    let kd = t.req_f64(issues, "kd", GAIN, "");
    let cutoff = t.opt_f64(
        issues,
        "derivative_cutoff_hz",
        Range::open_closed(0.0, 500.0),
        "Hz",
        50.0,
    );
    let bias = t.opt_f64(issues, "bias", Range::FINITE, "", 0.0);
    t.finish(issues);
    Some(PidGains {
        kp: kp?,
        ki: ki?,
        kd: kd?,
        derivative_cutoff_hz: cutoff?,
        bias: bias?,
    })
}

/// `[joints.pd]`: the gains of the PD family in joint torque, both required.
fn read_pd(issues: &mut Issues, mut t: Table) -> Option<PdGains> {
    let gain = Range::closed_open(0.0, 1e6);
    let kp = t.req_f64(issues, "kp_nm_per_rad", gain, "N m/rad");
    let kd = t.req_f64(issues, "kd_nm_s_per_rad", gain, "N m s/rad");
    t.finish(issues);
    Some(PdGains {
        kp_nm_per_rad: kp?,
        kd_nm_s_per_rad: kd?,
    })
}

/// `[joints.zero_force]`: the outer-loop gains of the zero-force laws, all required.
fn read_zero_force(issues: &mut Issues, mut t: Table) -> Option<ZeroForceGains> {
    let kp = t.req_f64(issues, "kp", Range::closed(0.0, 100.0), "");
    let ki = t.req_f64(issues, "ki_per_s", Range::closed(0.0, 1e4), "1/s");
    let kd = t.req_f64(issues, "kd_s", Range::closed(0.0, 10.0), "s");
    t.finish(issues);
    Some(ZeroForceGains {
        kp: kp?,
        ki_per_s: ki?,
        kd_s: kd?,
    })
}

/// `[joints.weight_support]`: the identified weight model is required, the rest has
/// defaults (see [`WeightSupport`]).
fn read_weight_support(issues: &mut Issues, mut t: Table) -> Option<WeightSupport> {
    let m_eq = t.req_f64(issues, "m_eq_kg", Range::closed(0.0, 50.0), "kg");
    let phi = t.req_f64(
        issues,
        "misalignment_deg",
        Range::closed(-45.0, 45.0),
        "deg",
    );
    let offset = t.opt_f64(
        issues,
        "angle_offset_deg",
        Range::closed(-360.0, 360.0),
        "deg",
        0.0,
    );
    let kp = t.opt_f64(issues, "kp", Range::closed(0.0, 100.0), "", 2.0);
    let ki = t.opt_f64(issues, "ki_per_s", Range::closed(0.0, 1000.0), "1/s", 10.0);
    let alpha = t.opt_f64(issues, "alpha", Range::closed(0.0, 1.0), "", 1.0);
    let slope = Range::closed(-10.0, 10.0);
    let torque = Range::closed(-100.0, 100.0);
    let ff_tau = t.opt_f64(issues, "ff_theoretical", slope, "", 0.0);
    let ff_tau0 = t.opt_f64(issues, "ff_theoretical_nm", torque, "N m", 0.0);
    let ff_q = t.opt_f64(issues, "ff_position_nm_per_deg", slope, "N m/deg", 0.0);
    let ff_q0 = t.opt_f64(issues, "ff_position_nm", torque, "N m", 0.0);
    let source = if t.has("feedforward_source") {
        t.req_str(issues, "feedforward_source")
            .map(|s| Some(s.to_string()))
    } else {
        Some(None)
    };
    t.finish(issues);
    Some(WeightSupport {
        m_eq_kg: m_eq?,
        misalignment_rad: phi?.to_radians(),
        angle_offset_rad: offset?.to_radians(),
        kp: kp?,
        ki_per_s: ki?,
        alpha: alpha?,
        ff_theoretical: ff_tau?,
        ff_theoretical_nm: ff_tau0?,
        ff_position_nm_per_rad: ff_q?.to_degrees(),
        ff_position_nm: ff_q0?,
        feedforward_source: source?,
    })
}

/// Why no joint named `name` fits, for a key that refers to a joint by name: the list of
/// joint names. `None` when a joint name is itself invalid (reported at the joint): the list
/// is then incomplete and "unknown" may be wrong, so the caller stays silent.
fn unknown_joint_reason(joints: &[JointParts], name: &str) -> Option<String> {
    let names: Vec<&str> = joints
        .iter()
        .map(|j| j.name.as_deref())
        .collect::<Option<_>>()?;
    let names = if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    };
    Some(format!("unknown joint {name:?} (joints: {names})"))
}

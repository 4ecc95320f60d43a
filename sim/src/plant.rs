//! The simulated plant: every joint of a rig, stepped together with one noise stream.

use exo_model::hysteresis::{BraidFriction, BraidFrictionParams};
use exo_model::{RigidLink, TonduLopezMuscle};
use exo_rig::{Actuator, Joint, Rig, SimConfig, SimJoint};

use crate::error::SimError;
use crate::joint::{
    DelayLine, Drive, END_STOP_DAMPING_NM_S_PER_RAD, END_STOP_STIFFNESS_NM_PER_RAD, JointPlant,
    PamDrive, ValveStep,
};
use crate::rng::SplitMix64;

/// What the sensors of one joint see; SI, joint side, `+q` in flexion.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointReading {
    /// Joint angle, rad (true value; the encoder profile quantises it).
    pub q_rad: f64,
    /// Joint velocity, rad/s (true value).
    pub dq_rad_s: f64,
    /// Valve pressure feedback, Pa gauge: the muscle pressure plus gaussian noise, clamped to
    /// `[0, pressure_max]`; 0 for a torque-drive joint.
    pub pressure_pa: f64,
    /// Joint torque sensor, N m in `+q`: the actuator torque at the joint (muscle force times
    /// pulley radius, or the drive torque) plus gaussian noise.
    pub torque_nm: f64,
}

/// The plant behind the virtual bus: per joint, a rigid link against gravity, a return spring,
/// friction and end stops, driven by a valve-fed muscle or a torque drive.
///
/// Joints are independent (no coupling yet). For each joint, with `q` in flexion:
///
/// ```text
/// valve:    dp/dt = clamp((p_cmd(t - T_d) - p) / tau, -R, R),  p_cmd = clamp(effort, 0, pressure_max)
/// muscle:   eps = precontraction + r q / L,       tau_act = max(F_TonduLopez(p, eps) - F_h, 0) r
/// friction: F_h = Bouc-Wen braid friction of (eps, p) + c_v deps/dt   (exo_model::hysteresis;
///           F_h = 0 unless [sim.pam.hysteresis] is enabled)
/// drive:    tau_act = clamp(effort, -torque_max, torque_max)      (torque-drive joints)
/// link:     J ddq = tau_act + tau_ext - (preload + k q) - m g l_c sin(q + offset)
///                   - b dq - F_c tanh(dq / v_s) - tau_stop(q, dq)
/// stops:    tau_stop = K (q - q_hi) + D dq past q_hi = max_rad + 10 deg (mirror at min_rad - 10 deg),
///           K = 5000 N m/rad, D = 30 N m s/rad, never pulling into the stop
/// ```
///
/// # Integration
///
/// [`step`](Plant::step) splits its `dt` into `ceil(dt / 0.1 ms)` equal substeps. The valve is
/// discretised exactly, `p += (1 - exp(-h / tau)) (p_cmd - p)`, so the pressure is right at any
/// step length; the change is then clamped to `R h` (`rate_limit_pa_s`, none when 0). The
/// transport delay `T_d` (`delay_s`) is a ring of `round(T_d / 0.1 ms)` setpoints, one per
/// substep, allocated in [`new`](Plant::new): exact when the steps are whole multiples of
/// 0.1 ms (the 1 kHz loop), shorter in proportion for a step cut into shorter substeps. The
/// braid friction is stepped once per substep after the valve, from the angle at the start of
/// the substep. The mechanics use semi-implicit (symplectic) Euler: velocity first from the
/// torques at the start of the substep, then position from the new velocity. It costs one
/// torque evaluation per substep like explicit Euler but does not pump energy into an
/// undamped oscillator (explicit Euler grows it by `1 + (h w)^2` per step), which is what
/// the energy and end-stop behaviour rest on; a higher order is not worth it at 0.1 ms, where
/// `h w` stays below 0.04 even in the 5000 N m/rad end stop. The friction and the stop damper
/// are linearised and taken implicitly in the velocity update (see the crate docs).
///
/// # Real time
///
/// [`new`](Plant::new) allocates everything; [`step`](Plant::step) and [`read`](Plant::read)
/// allocate nothing, take no lock, make no syscall and cannot fail.
///
/// # Determinism
///
/// One SplitMix64 stream seeded with `SimConfig::seed`; after every `step` it draws one
/// Box-Muller pair per joint (pressure noise, torque noise) whether or not the noise is
/// enabled. Same rig, seed and call sequence give bit-identical readings.
#[derive(Debug, Clone)]
pub struct Plant {
    joints: Vec<JointPlant>,
    rng: SplitMix64,
    valve_tau_s: f64,
    valve_rate_limit_pa_s: f64,
    time_s: f64,
}

impl Plant {
    /// Integration substep, s (0.1 ms).
    pub const SUBSTEP_S: f64 = 1e-4;
    /// How far the mechanical end stops sit beyond the joint limits (`Joint::limits`), rad
    /// (10 deg).
    pub const END_STOP_MARGIN_RAD: f64 = 10.0 * core::f64::consts::PI / 180.0;
    /// Stiffness of the end stops, N m/rad.
    pub const END_STOP_STIFFNESS_NM_PER_RAD: f64 = END_STOP_STIFFNESS_NM_PER_RAD;
    /// Damping of the end stops, N m s/rad.
    pub const END_STOP_DAMPING_NM_S_PER_RAD: f64 = END_STOP_DAMPING_NM_S_PER_RAD;
    /// Largest natural frequency of a joint the substep accepts, rad/s: `h w <= 0.5` keeps the
    /// symplectic Euler frequency error under 1 % (it is stable up to `h w = 2`).
    pub const MAX_OMEGA_RAD_S: f64 = 0.5 / Self::SUBSTEP_S;

    /// Builds the plant of `rig`: valves at zero pressure, joints at rest at `start_rad`, no
    /// external torque, time zero. Allocates everything the plant will ever need.
    ///
    /// # Errors
    ///
    /// [`SimError::NoSimSection`] without `[sim]`, [`SimError::JointCountMismatch`] if
    /// `[[sim.joints]]` does not pair with `[[joints]]`, [`SimError::BadParameter`] for a
    /// non-finite or out-of-range parameter, [`SimError::TooStiff`] for a joint too stiff for
    /// its inertia at the 0.1 ms substep.
    pub fn new(rig: &Rig) -> Result<Plant, SimError> {
        let sim = rig.sim.as_ref().ok_or(SimError::NoSimSection)?;
        if sim.joints.len() != rig.joints.len() {
            return Err(SimError::JointCountMismatch {
                rig_joints: rig.joints.len(),
                sim_joints: sim.joints.len(),
            });
        }
        check_all(
            || "sim".into(),
            &[("gravity_m_s2", sim.gravity_m_s2, "m/s^2", NON_NEGATIVE)],
        )?;
        check_all(
            || "sim.valve".into(),
            &[
                ("tau_s", sim.valve.tau_s, "s", NON_NEGATIVE),
                ("noise_pa", sim.valve.noise_pa, "Pa", NON_NEGATIVE),
                ("delay_s", sim.valve.delay_s, "s", DELAY),
                (
                    "rate_limit_pa_s",
                    sim.valve.rate_limit_pa_s,
                    "Pa/s",
                    NON_NEGATIVE,
                ),
            ],
        )?;
        let h = &sim.pam_hysteresis;
        if h.enabled {
            check_all(
                || "sim.pam.hysteresis".into(),
                &[
                    ("friction_n", h.friction_n, "N", NON_NEGATIVE),
                    (
                        "friction_n_per_pa",
                        h.friction_n_per_pa,
                        "N/Pa",
                        NON_NEGATIVE,
                    ),
                    ("asymmetry", h.asymmetry, "1", UNIT_OPEN),
                    (
                        "presliding_contraction",
                        h.presliding_contraction,
                        "1",
                        POSITIVE,
                    ),
                    ("exponent", h.exponent, "1", AT_LEAST_ONE),
                    ("viscous_n_s", h.viscous_n_s, "N s", NON_NEGATIVE),
                ],
            )?;
        }
        check_all(
            || "sim.pam".into(),
            &[
                ("radius_m", sim.pam.radius_m, "m", POSITIVE),
                ("contraction_k", sim.pam.contraction_k, "1", POSITIVE),
            ],
        )?;
        let muscle = TonduLopezMuscle::from(&sim.pam);
        let angle = sim.pam.braid_angle_rad;
        if !(angle > 0.0 && angle < core::f64::consts::FRAC_PI_2 && muscle.max_contraction() > 0.0)
        {
            return Err(SimError::BadParameter {
                scope: "sim.pam".into(),
                field: "braid_angle_rad",
                value: angle,
                unit: "rad",
                requirement: "must be in (0, atan(sqrt 2) = 0.9553 rad), else the muscle cannot contract",
            });
        }

        let mut joints = Vec::with_capacity(rig.joints.len());
        for (i, (joint, sj)) in rig.joints.iter().zip(&sim.joints).enumerate() {
            joints.push(build_joint(i, joint, sj, sim, muscle)?);
        }
        let mut plant = Plant {
            joints,
            rng: SplitMix64::new(sim.seed),
            valve_tau_s: sim.valve.tau_s,
            valve_rate_limit_pa_s: sim.valve.rate_limit_pa_s,
            time_s: 0.0,
        };
        plant.draw_noise();
        Ok(plant)
    }

    /// Number of joints, in process-image order (the rig's `joints`).
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Advance the plant by dt_s holding `effort` (one per joint, in the joint actuator's effort
    /// unit: valve pressure setpoint in Pa for `Actuator::PamValve`, torque in N m for
    /// `Actuator::TorqueDrive`) constant.
    ///
    /// `dt_s` (s) is split into `ceil(dt_s / SUBSTEP_S)` equal substeps. Efforts are clamped to
    /// the actuator's range ([`Actuator::effort_range`]); a non-finite effort counts as zero,
    /// and so does a missing one (`effort` shorter than [`joint_count`](Self::joint_count));
    /// extra entries are ignored, so a `[f64; MAX_JOINTS]` buffer works. A `dt_s` that is not
    /// finite and positive does nothing. Then the sensor noise for the following
    /// [`read`](Self::read)s is drawn. Allocates nothing.
    pub fn step(&mut self, dt_s: f64, effort: &[f64]) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        // NOTE: the 1e-9 keeps 1 ms / 0.1 ms (10.000000000000002 in binary) at 10 substeps.
        let n = ((dt_s / Self::SUBSTEP_S - 1e-9).ceil() as usize).max(1);
        let h = dt_s / n as f64;
        // 1 - exp(-h / tau) without cancellation; tau = 0 gives 1 (the valve follows at once).
        let alpha = -(-h / self.valve_tau_s).exp_m1();
        let max_dp_pa = if self.valve_rate_limit_pa_s > 0.0 {
            self.valve_rate_limit_pa_s * h
        } else {
            f64::INFINITY
        };
        let valve = ValveStep { alpha, max_dp_pa };
        for (i, joint) in self.joints.iter_mut().enumerate() {
            let command = joint.command(effort.get(i).copied().unwrap_or(0.0));
            for _ in 0..n {
                joint.substep(h, valve, command);
            }
        }
        self.time_s += dt_s;
        self.draw_noise();
    }

    /// What the sensors see now: true angle and velocity, measured pressure (valve feedback, with
    /// noise_pa gaussian noise, clamped to [0, pressure_max]), measured joint torque (actuator
    /// torque at the joint, with torque_noise_nm noise). Quantisation is NOT done here (the bus's
    /// device profiles do it).
    ///
    /// Fills `out[i]` for every joint `i` that fits; entries past
    /// [`joint_count`](Self::joint_count) are left untouched, so a `[JointReading; MAX_JOINTS]`
    /// buffer works. The noise is drawn once per [`step`](Self::step), so reading twice between
    /// steps gives the same values. Allocates nothing.
    pub fn read(&self, out: &mut [JointReading]) {
        for (joint, reading) in self.joints.iter().zip(out.iter_mut()) {
            let pressure_pa = match &joint.drive {
                Drive::Pam(pam) => {
                    (pam.pressure_pa + joint.pressure_noise_pa).clamp(0.0, pam.pressure_max_pa)
                }
                Drive::Torque { .. } => 0.0,
            };
            *reading = JointReading {
                q_rad: joint.q_rad,
                dq_rad_s: joint.dq_rad_s,
                pressure_pa,
                torque_nm: joint.actuator_torque_nm() + joint.torque_noise_nm,
            };
        }
    }

    /// Simulated time since [`new`](Self::new): the sum of every `dt_s` stepped, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Apply an external torque on joint i from now on (N m), e.g. a human or a disturbance;
    /// default 0. Positive in `+q` (flexion), added to the actuator torque; not seen by the
    /// joint torque sensor.
    ///
    /// # Panics
    ///
    /// If `joint >= joint_count()`.
    pub fn set_external_torque(&mut self, joint: usize, torque_nm: f64) {
        self.joints[joint].external_torque_nm = torque_nm;
    }

    /// Force the joint state (tests, fault injection): angle `q_rad` (rad) and velocity
    /// `dq_rad_s` (rad/s). Pressure, commands and time are kept; the muscle's braid friction
    /// (hysteresis) forgets its history, as if relaxed at the new angle.
    ///
    /// # Panics
    ///
    /// If `joint >= joint_count()`.
    pub fn set_joint_state(&mut self, joint: usize, q_rad: f64, dq_rad_s: f64) {
        let joint = &mut self.joints[joint];
        joint.q_rad = q_rad;
        joint.dq_rad_s = dq_rad_s;
        if let Drive::Pam(pam) = &mut joint.drive {
            pam.reset_friction(q_rad);
        }
    }

    /// Draws the sensor noise of every joint for the readings until the next step: one
    /// Box-Muller pair per joint, in joint order, always (the stream does not depend on
    /// which noises are enabled).
    fn draw_noise(&mut self) {
        for joint in &mut self.joints {
            let (zp, zt) = self.rng.gaussian_pair();
            joint.pressure_noise_pa = zp * joint.pressure_noise_sd_pa;
            joint.torque_noise_nm = zt * joint.torque_noise_sd_nm;
        }
    }
}

/// One joint of the plant from its rig entry `joint` (index `i`) and simulated twin `sj`,
/// validated.
fn build_joint(
    i: usize,
    joint: &Joint,
    sj: &SimJoint,
    sim: &SimConfig,
    muscle: TonduLopezMuscle,
) -> Result<JointPlant, SimError> {
    let js = || format!("sim.joints[{i}]");
    check_all(
        js,
        &[
            ("mass_kg", sj.mass_kg, "kg", NON_NEGATIVE),
            ("com_m", sj.com_m, "m", NON_NEGATIVE),
            ("inertia_kg_m2", sj.inertia_kg_m2, "kg m^2", NON_NEGATIVE),
            ("gravity_offset_rad", sj.gravity_offset_rad, "rad", FINITE),
            (
                "viscous_nm_s_per_rad",
                sj.viscous_nm_s_per_rad,
                "N m s/rad",
                NON_NEGATIVE,
            ),
            ("coulomb_nm", sj.coulomb_nm, "N m", NON_NEGATIVE),
            (
                "spring_nm_per_rad",
                sj.spring_nm_per_rad,
                "N m/rad",
                NON_NEGATIVE,
            ),
            ("spring_preload_nm", sj.spring_preload_nm, "N m", FINITE),
            ("start_rad", sj.start_rad, "rad", FINITE),
            ("torque_noise_nm", sj.torque_noise_nm, "N m", NON_NEGATIVE),
        ],
    )?;
    let limits = || format!("joints[{i}].limits");
    check_all(
        limits,
        &[
            ("min_rad", joint.limits.min_rad, "rad", FINITE),
            ("max_rad", joint.limits.max_rad, "rad", FINITE),
        ],
    )?;
    // NOTE: both limits are known finite here, so a plain comparison cannot meet a NaN.
    if joint.limits.max_rad <= joint.limits.min_rad {
        return Err(SimError::BadParameter {
            scope: limits(),
            field: "max_rad",
            value: joint.limits.max_rad,
            unit: "rad",
            requirement: "must be above min_rad",
        });
    }

    let link = RigidLink::new(sj, sim.gravity_m_s2);
    let inertia = link.inertia_kg_m2;
    if inertia <= 0.0 {
        return Err(SimError::BadParameter {
            scope: js(),
            field: "inertia_kg_m2",
            value: sj.inertia_kg_m2,
            unit: "kg m^2",
            requirement: "the inertia about the axis, I_com + m l_c^2, must be > 0",
        });
    }
    let stop_min_rad = joint.limits.min_rad - Plant::END_STOP_MARGIN_RAD;
    let stop_max_rad = joint.limits.max_rad + Plant::END_STOP_MARGIN_RAD;

    let actuator = || format!("joints[{i}].actuator");
    let (drive, pressure_noise_sd_pa, actuator_stiffness) = match &joint.actuator {
        Actuator::PamValve(valve) => {
            check_all(
                actuator,
                &[("pressure_max_pa", valve.pressure_max_pa, "Pa", POSITIVE)],
            )?;
            check_all(
                js,
                &[
                    ("pulley_radius_m", sj.pulley_radius_m, "m", POSITIVE),
                    ("pam_length_m", sj.pam_length_m, "m", POSITIVE),
                    ("pam_precontraction", sj.pam_precontraction, "1", FINITE),
                ],
            )?;
            let hysteresis = &sim.pam_hysteresis;
            let friction_params = BraidFrictionParams::from(hysteresis);
            let start_contraction =
                sj.pam_precontraction + sj.pulley_radius_m * sj.start_rad / sj.pam_length_m;
            let pam = PamDrive {
                muscle,
                pressure_max_pa: valve.pressure_max_pa,
                pulley_radius_m: sj.pulley_radius_m,
                pam_length_m: sj.pam_length_m,
                precontraction: sj.pam_precontraction,
                pressure_pa: 0.0,
                // NOTE: rounding keeps 5 ms at 50 substeps despite 5e-3 / 1e-4 = 49.99...
                delay: DelayLine::new((sim.valve.delay_s / Plant::SUBSTEP_S).round() as usize),
                friction: hysteresis
                    .enabled
                    .then(|| BraidFriction::new(friction_params, start_contraction)),
                friction_n: 0.0,
            };
            let lever_sq = sj.pulley_radius_m * sj.pulley_radius_m / sj.pam_length_m;
            // The viscous braid friction is taken explicitly (its rate is the last
            // substep's): keep its damping well inside explicit Euler's h c / J < 2.
            let damping = hysteresis.viscous_n_s * lever_sq;
            if hysteresis.enabled && Plant::SUBSTEP_S * damping / inertia > 0.5 {
                return Err(SimError::BadParameter {
                    scope: "sim.pam.hysteresis".into(),
                    field: "viscous_n_s",
                    value: hysteresis.viscous_n_s,
                    unit: "N s",
                    requirement: "its joint damping c_v r^2 / L must stay below 0.5 J / 0.1 ms",
                });
            }
            let friction_stiffness = if hysteresis.enabled {
                friction_params.max_stiffness_n(valve.pressure_max_pa) * lever_sq
            } else {
                0.0
            };
            // d tau / dq = dF/deps (r / L) r, |dF/deps| <= 2 pi r0^2 p_max a k |1 - k eps|,
            // largest at the lower stop (least contraction).
            let eps_low = pam.contraction(stop_min_rad);
            let lever = (1.0 - muscle.contraction_k * eps_low).abs().max(1.0);
            let df_deps = 2.0
                * muscle.area_m2()
                * valve.pressure_max_pa
                * muscle.a()
                * muscle.contraction_k
                * lever;
            let stiffness = df_deps * lever_sq + friction_stiffness;
            (Drive::Pam(pam), sim.valve.noise_pa, stiffness)
        }
        Actuator::TorqueDrive(drive) => {
            check_all(
                actuator,
                &[("torque_max_nm", drive.torque_max_nm, "N m", POSITIVE)],
            )?;
            let drive = Drive::Torque {
                torque_max_nm: drive.torque_max_nm,
                torque_nm: 0.0,
            };
            (drive, 0.0, 0.0)
        }
    };

    let stiffness = END_STOP_STIFFNESS_NM_PER_RAD
        + link.spring_nm_per_rad
        + link.gravity_moment_nm.abs()
        + actuator_stiffness;
    let omega = (stiffness / inertia).sqrt();
    if omega > Plant::MAX_OMEGA_RAD_S {
        return Err(SimError::TooStiff {
            joint: i,
            name: joint.name.clone(),
            stiffness_nm_per_rad: stiffness,
            inertia_kg_m2: inertia,
            omega_rad_s: omega,
            substep_s: Plant::SUBSTEP_S,
            omega_max_rad_s: Plant::MAX_OMEGA_RAD_S,
        });
    }

    Ok(JointPlant {
        link,
        drive,
        stop_min_rad,
        stop_max_rad,
        pressure_noise_sd_pa,
        torque_noise_sd_nm: sj.torque_noise_nm,
        pressure_noise_pa: 0.0,
        torque_noise_nm: 0.0,
        q_rad: sj.start_rad,
        dq_rad_s: 0.0,
        external_torque_nm: 0.0,
    })
}

/// A predicate on a parameter and the sentence that says it.
type Rule = (fn(f64) -> bool, &'static str);

const FINITE: Rule = (f64::is_finite, "must be finite");
const NON_NEGATIVE: Rule = (|v| v.is_finite() && v >= 0.0, "must be finite and >= 0");
const POSITIVE: Rule = (|v| v.is_finite() && v > 0.0, "must be finite and > 0");
const DELAY: Rule = (|v| (0.0..=1.0).contains(&v), "must be in [0, 1] s");
const UNIT_OPEN: Rule = (|v| v > -1.0 && v < 1.0, "must be in (-1, 1)");
const AT_LEAST_ONE: Rule = (|v| v.is_finite() && v >= 1.0, "must be finite and >= 1");

/// `Err(BadParameter)` for the first `(field, value, unit, rule)` whose rule fails; `scope`
/// names where the fields sit and is only called on failure.
fn check_all(
    scope: impl FnOnce() -> String,
    fields: &[(&'static str, f64, &'static str, Rule)],
) -> Result<(), SimError> {
    match fields.iter().find(|(_, value, _, rule)| !(rule.0)(*value)) {
        None => Ok(()),
        Some(&(field, value, unit, (_, requirement))) => Err(SimError::BadParameter {
            scope: scope(),
            field,
            value,
            unit,
            requirement,
        }),
    }
}

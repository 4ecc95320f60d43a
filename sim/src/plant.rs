//! The simulated plant: every joint of a rig, its mechanics, sensors and loads, stepped
//! together with one noise stream.

use exo_model::friction::JointFriction;
use exo_model::hysteresis::{BraidFriction, BraidFrictionParams};
use exo_model::{RigidLink, TonduLopezMuscle};
use exo_rig::{
    Actuator as RigActuator, Joint, Rig, SimActuator, SimConfig, SimDisturbance, SimJoint, SimLink,
};

use crate::actuator::{Actuator, DelayLine, Motor, Muscle, MuscleGeometry, Setpoint, ValveStep};
use crate::chain::{self, AnyChain, ChainMechanics};
use crate::check;
use crate::error::SimError;
use crate::joint::{JointPlant, Stops};
use crate::loads::{Human, disturbance_torque_nm};
use crate::pendulum::{Pendulum, PendulumPayload};
use crate::rng::SplitMix64;
use crate::sensors::{Measured, NoiseDraws, SensorChain, Truth};

/// What the sensors of one joint show; SI, joint side, `+q` in flexion. Each value carries
/// the sensor effects `[sim.joints.sensors]` switches on (none by default); quantisation to
/// encoder counts and ADC codes is the bus's device profiles' job.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointReading {
    /// Joint angle from the angle sensor, rad.
    pub q_rad: f64,
    /// Joint velocity, rad/s (true value, for tests; a controller estimates its own).
    pub dq_rad_s: f64,
    /// A torque drive's own position, its motor encoder seen through the gear, rad: the
    /// true angle plus the gear's wind-up (`[sim.joints.drive] gear_stiffness_nm_per_rad`),
    /// whatever the angle sensor shows. Read by the bus only for a drive with
    /// `position_counts_per_rev`.
    pub drive_q_rad: f64,
    /// Valve pressure feedback, Pa gauge: the muscle's pressure, or flexor minus extensor for
    /// an antagonistic pair, with noise; 0 for a torque drive.
    pub pressure_pa: f64,
    /// Joint torque sensor at the actuator's output, N m in `+q`.
    pub torque_nm: f64,
    /// Load cells on the muscles (flexor or single muscle, extensor), N; 0 without muscles.
    pub muscle_force_n: [f64; 2],
    /// Force/torque sensor at the cuff: the force the person's segment presses normal to
    /// the link, N (positive pushes `+q`); 0 without `[sim.joints.human]`. It holds all the
    /// person exerts (weight, passive visco-elasticity, both intents), so `cuff_robot_m`
    /// times it is the person's torque on the robot joint.
    pub cuff_force_n: f64,
}

/// How the joints move.
#[derive(Debug, Clone)]
enum Mechanics {
    /// Each joint an independent link (no `[sim.chain]`).
    Independent(Vec<Pendulum>),
    /// One coupled chain; the second chain carries the payloads from their `from_s` on.
    Chain {
        bare: Box<AnyChain>,
        loaded: Option<Box<(AnyChain, f64)>>,
    },
}

/// The plant behind the virtual bus: links (independent or one coupled chain), actuators,
/// the person and the world's loads, and the sensors, stepped deterministically.
///
/// Each joint, with `q` in flexion and every torque in `+q`:
///
/// ```text
/// valve:    dp/dt = clamp((p_set(t - T_d) - p) / tau, -R, R)                  (each valve)
/// muscle:   F = max(F_TonduLopez(p, eps(q)) - F_h, 0),  tau = F lever(q)
///           single: eps = eps_0 + r q / L, lever = r;  pair: 002_c170167d71e28068.txt
///           eq. (5)-(9) per side with p = P0 +/- dP;  F_h = Bouc-Wen braid friction
/// drive:    tau = tau_m (1 + a sin(N q)) + T_cog sin(N q),  tau_m lags the command
///           (current loop), gear friction mu |tau_m| joins the Coulomb friction
/// loads:    - (preload + k q) + band(q) + human(q, dq, t) + external(t)
///           human = l F = l tau_h / (l_i cos phi),  tau_h = weight(q) + passive(q, dq)
///                   + intent(t) + K_h (q_h(t) - q) + B_h (dq_h(t) - dq)
/// stops:    contact max(0, K x + D dq) past limit +/- margin
/// links:    independent: J ddq = tau - m g l_c sin(q + offset) - f(dq)
///           chain:       M(q) ddq + H(q, dq) + G(q) = tau - f(dq)   (001_39357a64c1087311.txt eq. 3)
/// ```
///
/// `f` is viscous, smoothed Coulomb and Stribeck friction (`exo_model::friction`). The person
/// is 003_52d394c4a6614df2.txt eq. (1)-(3) ([`crate::loads`]) with an open-loop torque intent
/// and a motion intent `q_h(t)` the muscles pull towards as a spring-damper, so that what the
/// person exerts depends on how the robot moves; the `dq` terms of the person join `f` (taken
/// implicitly), the rest is a torque of `q` and `t`, and [`JointReading::cuff_force_n`] holds
/// all of it. The integrators are in
/// [`crate::pendulum`] (semi-implicit Euler with implicit damping, 0.1 ms substeps) and
/// [`crate::chain`] (RK4 plus an implicit dissipative step, substep from the stiffest mode).
///
/// # Real time
///
/// [`new`](Plant::new) allocates everything; [`step`](Plant::step) and [`read`](Plant::read)
/// allocate nothing, take no lock, make no syscall and cannot fail.
///
/// # Determinism
///
/// One SplitMix64 stream seeded with `SimConfig::seed`; after every `step` it draws three
/// Box-Muller pairs per joint (pressure and torque, angle and cuff, the two load cells)
/// whether or not the noises are enabled. Same rig, seed and call sequence give
/// bit-identical readings; another seed changes the noise and nothing else.
#[derive(Debug, Clone)]
pub struct Plant {
    joints: Vec<JointPlant>,
    sensors: Vec<SensorChain>,
    readings: Vec<JointReading>,
    mechanics: Mechanics,
    disturbances: Vec<SimDisturbance>,
    rng: SplitMix64,
    valve_tau_s: f64,
    valve_rate_limit_pa_s: f64,
    substep_s: f64,
    time_s: f64,
}

impl Plant {
    /// Integration substep of independent joints, s (0.1 ms).
    pub const SUBSTEP_S: f64 = 1e-4;
    /// Largest natural frequency of an independent joint the substep accepts, rad/s:
    /// `h w <= 0.5` keeps the symplectic Euler frequency error under 1 % (it is stable up to
    /// `h w = 2`).
    pub const MAX_OMEGA_RAD_S: f64 = 0.5 / Self::SUBSTEP_S;
    /// Most substeps a chain may need per control period.
    pub const MAX_CHAIN_SUBSTEPS: usize = 50;

    /// Builds the plant of `rig`: valves at zero pressure (pairs at their nominal pressure),
    /// joints at rest at `start_rad`, no external torque, time zero. Allocates everything
    /// the plant will ever need.
    ///
    /// # Errors
    ///
    /// [`SimError::NoSimSection`] without `[sim]`, [`SimError::JointCountMismatch`] if
    /// `[[sim.joints]]` does not pair with `[[joints]]`, [`SimError::BadParameter`] for a
    /// non-finite or out-of-range parameter or a sim joint whose physics does not fit its
    /// actuator, [`SimError::TooStiff`] for a joint too stiff for its inertia.
    pub fn new(rig: &Rig) -> Result<Plant, SimError> {
        let sim = rig.sim.as_ref().ok_or(SimError::NoSimSection)?;
        if sim.joints.len() != rig.joints.len() {
            return Err(SimError::JointCountMismatch {
                rig_joints: rig.joints.len(),
                sim_joints: sim.joints.len(),
            });
        }
        check::sim_section(sim)?;
        let muscle = TonduLopezMuscle::from(&sim.pam);
        let period_s = rig.period_ns as f64 * 1e-9;

        let mut joints = Vec::with_capacity(rig.joints.len());
        let mut sensors = Vec::with_capacity(rig.joints.len());
        let mut stiffness = Vec::with_capacity(rig.joints.len());
        for (i, (joint, sj)) in rig.joints.iter().zip(&sim.joints).enumerate() {
            check::joint(i, joint, sj, sim.chain.is_some())?;
            let plant = build_joint(i, joint, sj, sim, muscle)?;
            stiffness.push(joint_stiffness(&plant, sim));
            let range = match &joint.actuator {
                RigActuator::PamValve(v) => (0.0, v.pressure_max_pa),
                RigActuator::PamPair(p) => (-p.valve.pressure_max_pa, p.valve.pressure_max_pa),
                RigActuator::TorqueDrive(_) => (0.0, 0.0),
            };
            let noise = if range.1 > 0.0 {
                sim.valve.noise_pa
            } else {
                0.0
            };
            sensors.push(SensorChain::new(
                sj.sensors,
                noise,
                range,
                sj.start_rad,
                period_s,
            ));
            joints.push(plant);
        }

        let (mechanics, substep_s) = match &sim.chain {
            None => {
                let pendulums = rig
                    .joints
                    .iter()
                    .zip(&sim.joints)
                    .zip(&joints)
                    .zip(&stiffness)
                    .enumerate()
                    .map(|(i, (((joint, sj), plant), &k))| {
                        build_pendulum(i, joint, sj, plant, k, sim)
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                (Mechanics::Independent(pendulums), Self::SUBSTEP_S)
            }
            Some(base) => build_chain(rig, sim, base, &joints, &stiffness, period_s)?,
        };

        // NOTE: the valve delay lines count substeps, known only now.
        for joint in &mut joints {
            resize_delays(&mut joint.actuator, sim.valve.delay_s, substep_s);
        }
        let n = joints.len();
        let mut plant = Plant {
            joints,
            sensors,
            readings: vec![JointReading::default(); n],
            mechanics,
            disturbances: sim.disturbances.clone(),
            rng: SplitMix64::new(sim.seed),
            valve_tau_s: sim.valve.tau_s,
            valve_rate_limit_pa_s: sim.valve.rate_limit_pa_s,
            substep_s,
            time_s: 0.0,
        };
        plant.sample_sensors();
        Ok(plant)
    }

    /// Number of joints, in process-image order (the rig's `joints`).
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// The integration substep this plant uses, s: 0.1 ms for independent joints, the
    /// control period divided by what the stiffest mode needs for a chain.
    pub fn substep_s(&self) -> f64 {
        self.substep_s
    }

    /// Advance the plant by `dt_s` holding `effort` (one per joint, in the joint actuator's
    /// effort unit: valve pressure setpoint in Pa for `pam_valve`, pressure difference in Pa
    /// for `pam_pair`, torque in N m for `torque_drive`) constant.
    ///
    /// `dt_s` (s) is split into equal substeps of at most [`substep_s`](Self::substep_s).
    /// Efforts are clamped to the actuator's range; a non-finite effort counts as zero, and
    /// so does a missing one (`effort` shorter than [`joint_count`](Self::joint_count));
    /// extra entries are ignored, so a `[f64; MAX_JOINTS]` buffer works. A `dt_s` that is not
    /// finite and positive does nothing. Then the sensors are sampled for the following
    /// [`read`](Self::read)s. Allocates nothing.
    pub fn step(&mut self, dt_s: f64, effort: &[f64]) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        // NOTE: the 1e-9 keeps 1 ms / 0.1 ms (10.000000000000002 in binary) at 10 substeps.
        let n = ((dt_s / self.substep_s - 1e-9).ceil() as usize).max(1);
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
            joint.setpoint = joint
                .actuator
                .begin_step(effort.get(i).copied().unwrap_or(0.0), h);
            let scheduled: f64 = self
                .disturbances
                .iter()
                .filter(|d| d.joint == i)
                .map(|d| disturbance_torque_nm(d, self.time_s))
                .sum();
            joint.external_nm = joint.injected_nm + scheduled;
        }
        for k in 0..n {
            let t = self.time_s + k as f64 * h;
            for joint in &mut self.joints {
                let (setpoint, q) = (joint.setpoint, joint.q_rad);
                joint.actuator.substep(h, valve, setpoint, q);
            }
            match &self.mechanics {
                Mechanics::Independent(pendulums) => {
                    for (pendulum, joint) in pendulums.iter().zip(self.joints.iter_mut()) {
                        pendulum.substep(joint, h, t);
                    }
                }
                Mechanics::Chain { bare, loaded } => {
                    let chain = match loaded.as_deref() {
                        Some((chain, from_s)) if t >= *from_s => chain,
                        _ => &**bare,
                    };
                    chain.substep(&mut self.joints, h, t);
                }
            }
        }
        self.time_s += dt_s;
        self.sample_sensors();
    }

    /// What the sensors showed at the end of the last step (or at [`new`](Self::new)).
    ///
    /// Fills `out[i]` for every joint `i` that fits; entries past
    /// [`joint_count`](Self::joint_count) are left untouched, so a `[JointReading; MAX_JOINTS]`
    /// buffer works. Reading twice between steps gives the same values. Allocates nothing.
    pub fn read(&self, out: &mut [JointReading]) {
        for (reading, slot) in self.readings.iter().zip(out.iter_mut()) {
            *slot = *reading;
        }
    }

    /// Simulated time since [`new`](Self::new): the sum of every `dt_s` stepped, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Apply an external torque on joint `joint` from the next step on (N m), e.g. a person
    /// pushing; default 0. Positive in `+q`, added to the scheduled disturbances; not seen
    /// by the joint torque sensor.
    ///
    /// # Panics
    ///
    /// If `joint >= joint_count()`.
    pub fn set_external_torque(&mut self, joint: usize, torque_nm: f64) {
        self.joints[joint].injected_nm = torque_nm;
    }

    /// Sets the nominal (co-contraction) pressure `P0` of an antagonistic pair, Pa, clamped
    /// to the valves' range; the stiffness input of 002_c170167d71e28068.txt eq. (10)-(11).
    /// Ignored for other actuators.
    ///
    /// # Panics
    ///
    /// If `joint >= joint_count()`.
    pub fn set_nominal_pressure(&mut self, joint: usize, pressure_pa: f64) {
        self.joints[joint]
            .actuator
            .set_nominal_pressure(pressure_pa);
    }

    /// Force the joint state (tests, fault injection): angle `q_rad` (rad) and velocity
    /// `dq_rad_s` (rad/s). Pressures, commands and time are kept; the muscles' braid friction
    /// (hysteresis) and the angle sensor's backlash and delay forget their history, as if
    /// relaxed there; the next [`read`](Self::read) shows the new angle (without angle
    /// noise) and velocity.
    ///
    /// # Panics
    ///
    /// If `joint >= joint_count()`.
    pub fn set_joint_state(&mut self, joint: usize, q_rad: f64, dq_rad_s: f64) {
        let j = &mut self.joints[joint];
        j.q_rad = q_rad;
        j.dq_rad_s = dq_rad_s;
        j.actuator.reset_friction(q_rad);
        let reading = &mut self.readings[joint];
        reading.q_rad = self.sensors[joint].reset_angle(q_rad);
        reading.drive_q_rad = q_rad;
        reading.dq_rad_s = dq_rad_s;
    }

    /// Mechanical energy of the links, J: kinetic, plus the potential of gravity (links,
    /// payloads) and of the return springs. Muscles, bands, the person and the stops are
    /// not in it. For tests of the integrators.
    pub fn energy_j(&self) -> f64 {
        match &self.mechanics {
            Mechanics::Independent(pendulums) => pendulums
                .iter()
                .zip(&self.joints)
                .map(|(p, j)| {
                    0.5 * p.inertia_kg_m2(self.time_s) * j.dq_rad_s * j.dq_rad_s
                        + p.potential_energy_j(j, self.time_s)
                })
                .sum(),
            Mechanics::Chain { bare, loaded } => {
                let chain = match loaded.as_deref() {
                    Some((chain, from_s)) if self.time_s >= *from_s => chain,
                    _ => &**bare,
                };
                let springs: f64 = self
                    .joints
                    .iter()
                    .map(|j| {
                        j.spring_preload_nm * j.q_rad
                            + 0.5 * j.spring_nm_per_rad * j.q_rad * j.q_rad
                    })
                    .sum();
                chain.energy_j(&self.joints) + springs
            }
        }
    }

    /// Samples every joint's sensors: three Box-Muller pairs per joint, in joint order,
    /// always (the stream does not depend on which noises are enabled).
    fn sample_sensors(&mut self) {
        for ((joint, sensors), reading) in self
            .joints
            .iter()
            .zip(self.sensors.iter_mut())
            .zip(self.readings.iter_mut())
        {
            let (pressure, torque) = self.rng.gaussian_pair();
            let (angle, cuff) = self.rng.gaussian_pair();
            let (f0, f1) = self.rng.gaussian_pair();
            let z = NoiseDraws {
                pressure,
                torque,
                angle,
                forces: [f0, f1],
                cuff,
            };
            let (q, dq) = (joint.q_rad, joint.dq_rad_s);
            let transmitted_nm = joint.transmitted_torque_nm(q, dq);
            let truth = Truth {
                q_rad: q,
                pressure_pa: joint.actuator.pressure_pa(),
                torque_nm: transmitted_nm,
                muscle_forces_n: joint.actuator.muscle_forces_n(q),
                cuff_force_n: joint
                    .human
                    .as_ref()
                    .map_or(0.0, |h| h.cuff_force_n(q, dq, self.time_s)),
            };
            let Measured {
                q_rad,
                pressure_pa,
                torque_nm,
                muscle_forces_n,
                cuff_force_n,
            } = sensors.sample(&truth, &z);
            *reading = JointReading {
                q_rad,
                dq_rad_s: dq,
                drive_q_rad: joint.actuator.drive_position_rad(q, transmitted_nm),
                pressure_pa,
                torque_nm,
                muscle_force_n: muscle_forces_n,
                cuff_force_n,
            };
        }
    }
}

/// Velocity scale of the Coulomb and Stribeck smoothing, rad/s ([`RigidLink::COULOMB_SMOOTHING_RAD_S`]).
const SMOOTHING_RAD_S: f64 = RigidLink::COULOMB_SMOOTHING_RAD_S;

/// One joint of the plant from its rig entry `joint` (index `i`) and simulated twin `sj`.
fn build_joint(
    i: usize,
    joint: &Joint,
    sj: &SimJoint,
    sim: &SimConfig,
    muscle: TonduLopezMuscle,
) -> Result<JointPlant, SimError> {
    let margin = sim.end_stops.margin_rad;
    let stops = Stops {
        min_rad: joint.limits.min_rad - margin,
        max_rad: joint.limits.max_rad + margin,
        stiffness_nm_per_rad: sim.end_stops.stiffness_nm_per_rad,
        damping_nm_s_per_rad: sim.end_stops.damping_nm_s_per_rad,
    };
    let hysteresis = &sim.pam_hysteresis;
    let new_muscle = |geometry: MuscleGeometry, pressure_max_pa: f64| {
        let friction = hysteresis.enabled.then(|| {
            BraidFriction::new(
                BraidFrictionParams::from(hysteresis),
                geometry.contraction(sj.start_rad),
            )
        });
        Muscle {
            model: muscle,
            geometry,
            pressure_max_pa,
            pressure_pa: 0.0,
            delay: DelayLine::new(0, 0.0),
            friction,
            friction_n: 0.0,
        }
    };
    let actuator = match (&joint.actuator, &sj.actuator) {
        (RigActuator::PamValve(valve), SimActuator::Muscle(m)) => Actuator::Single(new_muscle(
            MuscleGeometry::Pulley(*m),
            valve.pressure_max_pa,
        )),
        (RigActuator::PamPair(profile), SimActuator::Pair(pair)) => {
            let side = |flexor| MuscleGeometry::PairSide {
                pair: *pair,
                flexor,
            };
            let mut flexor = new_muscle(side(true), profile.valve.pressure_max_pa);
            let mut extensor = new_muscle(side(false), profile.valve.pressure_max_pa);
            // Both muscles start inflated to the nominal pressure, as the rig is set up.
            flexor.pressure_pa = profile.nominal_pressure_pa;
            extensor.pressure_pa = profile.nominal_pressure_pa;
            Actuator::Pair {
                flexor,
                extensor,
                nominal_pa: profile.nominal_pressure_pa,
            }
        }
        (RigActuator::TorqueDrive(drive), SimActuator::Drive(params)) => Actuator::Motor(Motor {
            torque_max_nm: drive.torque_max_nm,
            params: *params,
            command_nm: 0.0,
            torque_nm: 0.0,
            alpha: 1.0,
        }),
        _ => return Err(check::actuator_kind_mismatch(i)),
    };
    let f = &sj.friction;
    Ok(JointPlant {
        actuator,
        setpoint: Setpoint { value: [0.0; 2] },
        friction: JointFriction {
            viscous_nm_s_per_rad: f.viscous_nm_s_per_rad,
            coulomb_nm: f.coulomb_nm,
            static_nm: f.static_nm.max(f.coulomb_nm),
            stribeck_velocity_rad_s: f.stribeck_velocity_rad_s,
            smoothing_velocity_rad_s: SMOOTHING_RAD_S,
        },
        spring_nm_per_rad: sj.spring_nm_per_rad,
        spring_preload_nm: sj.spring_preload_nm,
        band: sj.band,
        human: sj.human.map(|h| Human::new(h, sim.gravity_m_s2)),
        stops,
        external_nm: 0.0,
        injected_nm: 0.0,
        q_rad: sj.start_rad,
        dq_rad_s: 0.0,
    })
}

/// Gives every valve of `actuator` a transport delay of `delay_s` in substeps of `substep_s`.
fn resize_delays(actuator: &mut Actuator, delay_s: f64, substep_s: f64) {
    // NOTE: rounding keeps 5 ms at 50 substeps despite 5e-3 / 1e-4 = 49.99...
    let steps = (delay_s / substep_s).round() as usize;
    let initial = |m: &Muscle| DelayLine::new(steps, m.pressure_pa);
    match actuator {
        Actuator::Single(m) => m.delay = initial(m),
        Actuator::Pair {
            flexor, extensor, ..
        } => {
            flexor.delay = initial(flexor);
            extensor.delay = initial(extensor);
        }
        Actuator::Motor(_) => {}
    }
}

/// Largest stiffness the joint can see apart from its link's gravity, N m/rad: stop, spring,
/// band, the person's segment (its weight, passive stiffness and the muscles' `K_h`) and the
/// actuator (its torque's slope over the whole stroke at full pressure, sampled, plus the
/// braid friction's pre-sliding stiffness, or the drive's ripple).
fn joint_stiffness(joint: &JointPlant, sim: &SimConfig) -> f64 {
    let mut k = joint.stops.stiffness_nm_per_rad + joint.spring_nm_per_rad;
    if let Some(band) = &joint.band {
        k += band.stiffness_nm_per_rad;
    }
    if let Some(human) = &joint.human {
        // Weight, passive stiffness and the muscles' pull towards the intended motion.
        k += human.joint_stiffness_nm_per_rad();
    }
    let (lo, hi) = (joint.stops.min_rad, joint.stops.max_rad);
    let friction = BraidFrictionParams::from(&sim.pam_hysteresis);
    let muscle_k = |m: &Muscle| {
        let full = Muscle {
            pressure_pa: m.pressure_max_pa,
            friction: None,
            friction_n: 0.0,
            ..m.clone()
        };
        let (_, torque_slope) = over_stroke(lo, hi, |q| full.torque_nm(q));
        let braid = if sim.pam_hysteresis.enabled {
            // The friction's pre-sliding slope (N per unit contraction) seen at the joint,
            // through d eps / dq and the lever at their largest over the stroke.
            let (lever, _) = over_stroke(lo, hi, |q| full.geometry.lever_m(q));
            let (_, d_eps_dq) = over_stroke(lo, hi, |q| full.geometry.contraction(q));
            friction.max_stiffness_n(m.pressure_max_pa) * d_eps_dq * lever
        } else {
            0.0
        };
        torque_slope + braid
    };
    k + match &joint.actuator {
        Actuator::Single(m) => muscle_k(m),
        Actuator::Pair {
            flexor, extensor, ..
        } => muscle_k(flexor) + muscle_k(extensor),
        Actuator::Motor(motor) => {
            let p = &motor.params;
            (motor.torque_max_nm * p.ripple_fraction + p.cogging_nm) * p.ripple_per_rev
        }
    }
}

/// Joint damping of the muscles' viscous braid friction, N m s/rad: `c_v (d eps/dq) lever`
/// at their largest over the stroke; 0 without hysteresis. The integrators take it
/// explicitly (its rate is the last substep's), so it bounds the substep like a stiffness.
fn braid_damping(joint: &JointPlant, sim: &SimConfig) -> f64 {
    if !sim.pam_hysteresis.enabled {
        return 0.0;
    }
    let (lo, hi) = (joint.stops.min_rad, joint.stops.max_rad);
    let damping = |m: &Muscle| {
        let (lever, _) = over_stroke(lo, hi, |q| m.geometry.lever_m(q));
        let (_, d_eps_dq) = over_stroke(lo, hi, |q| m.geometry.contraction(q));
        sim.pam_hysteresis.viscous_n_s * d_eps_dq * lever
    };
    match &joint.actuator {
        Actuator::Single(m) => damping(m),
        Actuator::Pair {
            flexor, extensor, ..
        } => damping(flexor) + damping(extensor),
        Actuator::Motor(_) => 0.0,
    }
}

/// Largest `|f|` and largest `|df/dq|` over `[lo, hi]`, sampled at 65 points.
fn over_stroke(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    const SAMPLES: usize = 64;
    let dq = (hi - lo) / SAMPLES as f64;
    let (mut value, mut slope) = (f(lo).abs(), 0.0f64);
    for s in 0..SAMPLES {
        let q = lo + s as f64 * dq;
        let (a, b) = (f(q), f(q + dq));
        value = value.max(b.abs());
        slope = slope.max(((b - a) / dq).abs());
    }
    (value, slope)
}

/// The independent link of joint `i`, checked against the 0.1 ms substep.
fn build_pendulum(
    i: usize,
    joint: &Joint,
    sj: &SimJoint,
    plant: &JointPlant,
    stiffness: f64,
    sim: &SimConfig,
) -> Result<Pendulum, SimError> {
    let gravity_m_s2 = sim.gravity_m_s2;
    let braid_damping = braid_damping(plant, sim);
    let braid_viscous_n_s = sim.pam_hysteresis.viscous_n_s;
    let SimLink::Pendulum(p) = &sj.link else {
        return Err(check::link_kind_mismatch(i));
    };
    let link = RigidLink::new(p, sj, gravity_m_s2);
    let payload = sj.payload.map(|payload| {
        let [x, y, _] = payload.position_m;
        let distance = x.hypot(y);
        PendulumPayload {
            moment_nm: payload.mass_kg * gravity_m_s2 * distance,
            angle_rad: y.atan2(x),
            inertia_kg_m2: payload.mass_kg * distance * distance,
            from_s: payload.from_s,
        }
    });
    let pendulum = Pendulum {
        link,
        payload,
        human_inertia_kg_m2: plant.human.as_ref().map_or(0.0, Human::inertia_kg_m2),
    };
    let inertia = pendulum.inertia_kg_m2(0.0);
    if inertia <= 0.0 {
        return Err(SimError::BadParameter {
            scope: format!("sim.joints[{i}]"),
            field: "inertia_kg_m2",
            value: p.inertia_kg_m2,
            unit: "kg m^2",
            requirement: "the inertia about the axis, I_com + m l_c^2, must be > 0",
        });
    }
    // Keep the explicit braid damping well inside explicit Euler's h c / J < 2.
    if Plant::SUBSTEP_S * braid_damping / inertia > 0.5 {
        return Err(SimError::BadParameter {
            scope: "sim.pam.hysteresis".into(),
            field: "viscous_n_s",
            value: braid_viscous_n_s,
            unit: "N s",
            requirement: "its joint damping c_v (d eps/dq) lever must stay below 0.5 J / 0.1 ms",
        });
    }
    let payload_moment = pendulum.payload.map_or(0.0, |p| p.moment_nm);
    let stiffness = stiffness + link.gravity_moment_nm.abs() + payload_moment;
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
    Ok(pendulum)
}

/// The coupled chain of the rig and the substep its stiffest mode needs.
fn build_chain(
    rig: &Rig,
    sim: &SimConfig,
    base: &exo_rig::SimChain,
    joints: &[JointPlant],
    stiffness: &[f64],
    period_s: f64,
) -> Result<(Mechanics, f64), SimError> {
    let mut links = Vec::with_capacity(sim.joints.len());
    for (i, (sj, plant)) in sim.joints.iter().zip(joints).enumerate() {
        let SimLink::Mdh(link) = &sj.link else {
            return Err(check::link_kind_mismatch(i));
        };
        let human_izz = plant.human.as_ref().map_or(0.0, Human::inertia_kg_m2);
        links.push(chain::model_link(link, human_izz));
    }
    let bad_chain = |requirement| SimError::BadParameter {
        scope: "sim.chain".into(),
        field: "links",
        value: links.len() as f64,
        unit: "1",
        requirement,
    };
    let bare = AnyChain::on_base(&links, base, sim.gravity_m_s2)
        .ok_or_else(|| bad_chain("a chain has 1 to 8 links"))?;
    let loaded = match sim
        .joints
        .iter()
        .filter_map(|sj| sj.payload)
        .map(|p| p.from_s)
        .reduce(f64::max)
    {
        None => None,
        Some(from_s) => {
            let with: Vec<_> = links
                .iter()
                .zip(&sim.joints)
                .map(|(link, sj)| match &sj.payload {
                    Some(payload) => chain::with_payload(*link, payload),
                    None => *link,
                })
                .collect();
            let loaded = AnyChain::on_base(&with, base, sim.gravity_m_s2)
                .ok_or_else(|| bad_chain("a chain has 1 to 8 links"))?;
            Some((loaded, from_s))
        }
    };

    // The stiffest mode at the start pose, with and without the payloads.
    let mut worst = 1usize;
    for chain in core::iter::once(&bare).chain(loaded.as_ref().map(|(c, _)| c)) {
        let mut inverse = vec![0.0; joints.len()];
        if !chain.inverse_inertia_diagonal(joints, &mut inverse) {
            return Err(bad_chain(
                "the mass matrix must be positive definite: give every link mass and inertia",
            ));
        }
        worst = worst.max(chain::substeps_per_period(stiffness, &inverse, period_s));
        for (joint, m_inv) in joints.iter().zip(&inverse) {
            // Explicit braid damping: h c / J <= 0.5.
            let c = braid_damping(joint, sim);
            worst = worst.max((period_s * c * m_inv / 0.5).ceil() as usize);
        }
    }
    if worst > Plant::MAX_CHAIN_SUBSTEPS {
        let i = (0..joints.len())
            .max_by(|&a, &b| stiffness[a].total_cmp(&stiffness[b]))
            .unwrap_or(0);
        let substep_s = period_s / Plant::MAX_CHAIN_SUBSTEPS as f64;
        return Err(SimError::TooStiff {
            joint: i,
            name: rig.joints[i].name.clone(),
            stiffness_nm_per_rad: stiffness[i],
            inertia_kg_m2: f64::NAN,
            omega_rad_s: worst as f64 / period_s,
            substep_s,
            omega_max_rad_s: 1.0 / substep_s,
        });
    }
    Ok((
        Mechanics::Chain {
            bare: Box::new(bare),
            loaded: loaded.map(Box::new),
        },
        period_s / worst as f64,
    ))
}

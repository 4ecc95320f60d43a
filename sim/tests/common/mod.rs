//! The virtual-elbow rig built by hand, for tests that must not wait for the rig parser.

#![allow(dead_code)] // each test binary uses a different part

use std::path::PathBuf;

use exo_rig::{
    Actuator, BusConfig, ControlConfig, Encoder, Joint, JointLimits, LawKind, OverrunPolicy,
    PidGains, Rig, RtSettings, SimActuator, SimConfig, SimEndStops, SimFriction, SimJoint, SimLink,
    SimMuscle, SimPam, SimPamHysteresis, SimPendulum, SimSensors, SimValve, StopBehaviour,
    SupervisorConfig, SupervisorHooks, TorqueSensor, ValveProfile,
};

/// config/rigs/virtual-elbow.toml, converted to SI by hand (deg -> rad, mm -> m, MPa -> Pa,
/// ms -> s, kPa -> Pa). One elbow: Festo DMSP-20 muscle behind a Festo VPPM-6L regulator
/// (0-0.6 MPa), the elbow axis of the rig in 000_e3691d2c67c97e6f.txt sec. II.
pub fn virtual_elbow() -> Rig {
    Rig {
        name: "virtual-elbow".into(),
        source: PathBuf::from("config/rigs/virtual-elbow.toml"),
        period_ns: 1_000_000, // period_us = 1000
        rt: RtSettings {
            priority: 80,
            cpu: Some(1),
            lock_memory: true,
        },
        bus: BusConfig::Virtual,
        control: ControlConfig {
            law: LawKind::Pid,
            ann_ukf: exo_rig::AnnUkfSettings::default(),
        },
        stop: StopBehaviour::Ramp { duration_s: 0.100 }, // ramp_ms = 100
        overrun: OverrunPolicy {
            max_consecutive: 20,
        },
        supervisor: SupervisorConfig {
            required: false,
            heartbeat_period_s: 0.010,
            heartbeat_timeout_s: 0.050,
            stale_after_s: 0.050,
            limits: vec![JointLimits {
                min_rad: (-5.0f64).to_radians(),
                max_rad: 85.0f64.to_radians(),
                max_velocity_rad_s: 120.0f64.to_radians(),
            }],
            max_following_error_rad: vec![30.0f64.to_radians()],
            hooks: SupervisorHooks {
                timeout_s: 5.0,
                ..SupervisorHooks::default()
            },
        },
        joints: vec![Joint {
            name: "elbow".into(),
            limits: JointLimits {
                min_rad: (-5.0f64).to_radians(),
                max_rad: 85.0f64.to_radians(),
                max_velocity_rad_s: 120.0f64.to_radians(),
            },
            lead_in_rad_s: 20.0f64.to_radians(),
            max_following_error_rad: 30.0f64.to_radians(),
            encoder: Encoder {
                counts_per_rev: 10_000,
                offset_rad: 0.0,
                inverted: false,
            },
            actuator: Actuator::PamValve(ValveProfile {
                pressure_max_pa: 0.6e6, // pressure_max_mpa = 0.6
                command_max_v: 10.0,
                dac_full_scale_counts: 32767,
                feedback_max_v: 10.0,
                adc_full_scale_counts: 32767,
            }),
            torque_sensor: Some(TorqueSensor {
                nm_per_count: 0.001,
                offset_counts: 0,
            }),
            cuff_sensor: None,
            load_cells: None,
            weight_support: None,
            pair_geometry: None,
            impedance: None,
            pid: PidGains {
                kp: 34377.5,
                ki: 687549.4,
                kd: 0.0,
                derivative_cutoff_hz: 50.0,
                bias: 0.0,
            },
        }],
        sim: Some(SimConfig {
            seed: 1,
            gravity_m_s2: 9.81,
            valve: SimValve {
                tau_s: 0.030,         // tau_ms = 30
                noise_pa: 500.0,      // noise_kpa = 0.5
                delay_s: 0.0,         // delay_ms absent
                rate_limit_pa_s: 0.0, // rate_limit_mpa_s absent
            },
            pam: SimPam {
                radius_m: 0.010, // radius_mm = 10
                braid_angle_rad: 25.0f64.to_radians(),
                contraction_k: 1.45,
            },
            pam_hysteresis: SimPamHysteresis::default(), // [sim.pam.hysteresis] absent
            end_stops: SimEndStops::default(),           // [sim.end_stops] absent
            chain: None,                                 // [sim.chain] absent
            joints: vec![SimJoint {
                link: SimLink::Pendulum(SimPendulum {
                    mass_kg: 1.5,
                    com_m: 0.150,
                    inertia_kg_m2: 0.01,
                    gravity_offset_rad: 0.0,
                }),
                friction: SimFriction {
                    viscous_nm_s_per_rad: 0.3,
                    coulomb_nm: 0.1,
                    static_nm: 0.1,                               // static_nm absent
                    stribeck_velocity_rad_s: 5.0f64.to_radians(), // stribeck_velocity_deg_s absent
                },
                spring_nm_per_rad: 5.4,
                spring_preload_nm: 0.0,
                actuator: SimActuator::Muscle(SimMuscle {
                    pulley_radius_m: 0.020,
                    pam_length_m: 0.200,
                    precontraction: 0.02,
                }),
                sensors: SimSensors {
                    torque_noise_nm: 0.01,
                    ..SimSensors::default()
                },
                human: None,
                payload: None,
                band: None,
                start_rad: 0.0,
            }],
            disturbances: vec![],
        }),
        model: None,
        pd: exo_rig::PdConfig::default(),
        zero_force: exo_rig::ZeroForceConfig::default(),
    }
}

/// The `[sim]` section of `rig`, mutably (tests tweak it).
pub fn sim_mut(rig: &mut Rig) -> &mut SimConfig {
    rig.sim.as_mut().expect("the test rig has a [sim] section")
}

/// The pendulum link of simulated joint `i`, mutably.
pub fn pendulum_mut(rig: &mut Rig, i: usize) -> &mut exo_rig::SimPendulum {
    match &mut sim_mut(rig).joints[i].link {
        SimLink::Pendulum(p) => p,
        SimLink::Mdh(_) => panic!("joint {i} is not an independent link"),
    }
}

/// The muscle geometry of simulated joint `i`.
pub fn muscle(rig: &Rig, i: usize) -> SimMuscle {
    match rig.sim.as_ref().expect("[sim]").joints[i].actuator {
        SimActuator::Muscle(m) => m,
        _ => panic!("joint {i} has no single muscle"),
    }
}

/// A chain rig of torque-driven joints built from a model chain (links, base rotation,
/// gravity): every joint of the virtual elbow's kind but with a 50 N m drive, limits of
/// +/-`limit_deg`, no friction, no spring. For tests of the chain mechanics.
pub fn chain_rig<const N: usize>(chain: &exo_model::chain::RigidChain<N>, limit_deg: f64) -> Rig {
    use exo_rig::{SimChain, SimDrive, SimMdhLink};
    let mut rig = virtual_elbow();
    let template = rig.joints[0].clone();
    let sim_template = sim_mut(&mut rig).joints[0].clone();
    rig.joints.clear();
    let gravity = chain.gravity_m_s2;
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(chain.base_rotation);
    let (roll, pitch, yaw) = rotation.euler_angles();
    let mut joints = Vec::new();
    let sim = sim_mut(&mut rig);
    sim.gravity_m_s2 = gravity.norm();
    sim.chain = Some(SimChain {
        base_rotation_rad: [roll, pitch, yaw],
        gravity_direction: (gravity / gravity.norm()).into(),
    });
    sim.joints.clear();
    for (i, link) in chain.links.iter().enumerate() {
        let inertia = link.inertia_com_kg_m2;
        sim.joints.push(SimJoint {
            link: SimLink::Mdh(SimMdhLink {
                alpha_rad: link.joint.alpha_rad,
                a_m: link.joint.a_m,
                d_m: link.joint.d_m,
                theta_offset_rad: link.joint.theta_offset_rad,
                mass_kg: link.mass_kg,
                com_m: link.com_m.into(),
                inertia_kg_m2: [
                    inertia[(0, 0)],
                    inertia[(1, 1)],
                    inertia[(2, 2)],
                    inertia[(0, 1)],
                    inertia[(0, 2)],
                    inertia[(1, 2)],
                ],
            }),
            friction: SimFriction::default(),
            spring_nm_per_rad: 0.0,
            spring_preload_nm: 0.0,
            actuator: SimActuator::Drive(SimDrive::default()),
            sensors: SimSensors::default(),
            start_rad: 0.0,
            ..sim_template.clone()
        });
        joints.push(Joint {
            name: format!("j{}", i + 1),
            limits: JointLimits {
                min_rad: -limit_deg.to_radians(),
                max_rad: limit_deg.to_radians(),
                max_velocity_rad_s: 10.0,
            },
            actuator: Actuator::TorqueDrive(exo_rig::TorqueDriveProfile {
                torque_max_nm: 50.0,
                counts_per_nm: 1000.0,
                position: None,
            }),
            ..template.clone()
        });
    }
    rig.joints = joints;
    rig
}

/// Root of `f` in `[lo, hi]` by bisection; `f(lo)` and `f(hi)` must differ in sign.
pub fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let f_lo = f(lo);
    assert!(f_lo * f(hi) < 0.0, "no sign change in [{lo}, {hi}]");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (f(mid) > 0.0) == (f_lo > 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

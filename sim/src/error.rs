//! Why a plant cannot be built from a rig description.

/// A rig description the simulator cannot run. Only [`Plant::new`](crate::Plant::new)
/// returns it; stepping and reading never fail.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The rig has no `[sim]` section (`Rig::sim` is `None`), so there is no plant to run.
    #[error("the rig has no [sim] section: nothing to simulate behind the virtual bus")]
    NoSimSection,
    /// `[[sim.joints]]` and `[[joints]]` do not have the same number of entries.
    #[error(
        "the rig declares {rig_joints} joints but {sim_joints} simulated joints; they must match"
    )]
    JointCountMismatch {
        /// Number of `[[joints]]`.
        rig_joints: usize,
        /// Number of `[[sim.joints]]`.
        sim_joints: usize,
    },
    /// A parameter is not finite or outside the range the physics needs.
    #[error("{scope}.{field} = {value} {unit}: {requirement}")]
    BadParameter {
        /// Where the parameter sits in the rig description, e.g. `sim.valve` or `sim.joints[0]`.
        scope: String,
        /// Field name in the `exo_rig` types (SI), e.g. `tau_s`.
        field: &'static str,
        /// The value received, in `unit`.
        value: f64,
        /// SI unit of `value` (`"1"` for a ratio).
        unit: &'static str,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// A joint is so stiff for its inertia (end stop, spring, gravity and muscle together) that
    /// the fixed integration substep cannot resolve its oscillation.
    #[error(
        "joint {joint} ({name}): stiffness up to {stiffness_nm_per_rad:.1} N m/rad on \
         {inertia_kg_m2} kg m^2 oscillates at {omega_rad_s:.0} rad/s; the {substep_s} s substep \
         resolves at most {omega_max_rad_s:.0} rad/s (raise the inertia)"
    )]
    TooStiff {
        /// Joint index in process-image order.
        joint: usize,
        /// Joint name.
        name: String,
        /// Largest stiffness the joint can see, N m/rad.
        stiffness_nm_per_rad: f64,
        /// Inertia about the joint axis, kg m^2.
        inertia_kg_m2: f64,
        /// Resulting natural frequency, rad/s.
        omega_rad_s: f64,
        /// Integration substep, s.
        substep_s: f64,
        /// Largest natural frequency the substep accepts, rad/s.
        omega_max_rad_s: f64,
    },
}

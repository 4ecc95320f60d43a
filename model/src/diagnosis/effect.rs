//! The named effects a model of one joint's torque (or force) is made of, as specs and
//! reports spell them.

use std::fmt;

/// One effect of the library. The target is the torque the model explains (the drive's
/// torque, or a sensor's), so friction and inertia enter with positive coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Effect {
    /// `I ddq`.
    Inertia,
    /// `G cos(q)`, `q` measured from the horizontal.
    Gravity,
    /// The rig's chain: `M(q) ddq + C(q, dq) dq + g(q)` of the target joint, from the rig
    /// file's `[model]` (001_39357a64c1087311.txt eq. 3).
    RigidBody,
    /// `F_v dq`.
    ViscousFriction,
    /// `F_c tanh(dq / v_eps)`: sign(dq), smoothed.
    CoulombFriction,
    /// `F_s exp(-(dq / v_s)^2) tanh(dq / v_eps)`: the extra friction at low speed.
    Stribeck,
    /// A constant.
    Offset,
    /// Gravity about a misaligned axis, `G cos(q + phi) / cos(phi)` (003_52d394c4a6614df2.txt
    /// eq. 2): with gravity in the model, the column `-G tan(phi) sin(q)`.
    Misalignment,
    /// A point mass at the rig's `[model.payload]` position.
    Payload,
    /// `k q`: the FFCM term of 003_52d394c4a6614df2.txt eq. (11).
    Spring,
    /// `g y_fixed`: a scale error of the declared model's own prediction (the part with
    /// known parameters), the FFTF term of 003_52d394c4a6614df2.txt eq. (10).
    Gain,
    /// The target lags the model by `d` samples.
    TimeDelay,
    /// `b s(t)`, `s` the sign of the last motion: a direction-dependent offset that stays
    /// when the joint stops.
    Backlash,
    /// `a sin(k q) + b cos(k q)` for one `k` of a grid.
    PositionRipple,
}

impl Effect {
    /// Every effect, in the order of preference when two explain the data equally well:
    /// the simpler and the more common first.
    pub const ALL: [Effect; 14] = [
        Effect::Offset,
        Effect::ViscousFriction,
        Effect::CoulombFriction,
        Effect::Gravity,
        Effect::Inertia,
        Effect::Spring,
        Effect::Misalignment,
        Effect::Gain,
        Effect::Payload,
        Effect::RigidBody,
        Effect::TimeDelay,
        Effect::Backlash,
        Effect::Stribeck,
        Effect::PositionRipple,
    ];

    /// The name used in specs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Effect::Inertia => "inertia",
            Effect::Gravity => "gravity",
            Effect::RigidBody => "rigid_body",
            Effect::ViscousFriction => "viscous_friction",
            Effect::CoulombFriction => "coulomb_friction",
            Effect::Stribeck => "stribeck",
            Effect::Offset => "offset",
            Effect::Misalignment => "misalignment",
            Effect::Payload => "payload",
            Effect::Spring => "spring",
            Effect::Gain => "gain",
            Effect::TimeDelay => "time_delay",
            Effect::Backlash => "backlash",
            Effect::PositionRipple => "position_ripple",
        }
    }

    /// The effect of `name`, if the library has one.
    pub fn from_name(name: &str) -> Option<Effect> {
        Effect::ALL.into_iter().find(|e| e.name() == name)
    }

    /// Its place in [`Effect::ALL`]: lower is preferred.
    pub fn preference(self) -> usize {
        Effect::ALL
            .iter()
            .position(|e| *e == self)
            .unwrap_or(usize::MAX)
    }

    /// Effects that only show while the joint moves: not identifiable in a record where it
    /// barely does.
    pub fn needs_motion(self) -> bool {
        matches!(
            self,
            Effect::Inertia
                | Effect::ViscousFriction
                | Effect::CoulombFriction
                | Effect::Stribeck
                | Effect::TimeDelay
                | Effect::Backlash
        )
    }

    /// Effects that need the rig's chain.
    pub fn needs_chain(self) -> bool {
        matches!(self, Effect::RigidBody | Effect::Payload)
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_are_the_specs_vocabulary() {
        let names: Vec<_> = Effect::ALL.iter().map(|e| e.name()).collect();
        for expected in [
            "inertia",
            "gravity",
            "rigid_body",
            "viscous_friction",
            "coulomb_friction",
            "stribeck",
            "offset",
            "misalignment",
            "payload",
            "spring",
            "gain",
            "time_delay",
            "backlash",
            "position_ripple",
        ] {
            assert!(names.contains(&expected), "{expected}");
            assert_eq!(Effect::from_name(expected).unwrap().name(), expected);
        }
        assert_eq!(Effect::from_name("friction"), None);
    }
}

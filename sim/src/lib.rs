#![doc = r#"
The plant behind the virtual bus: what the rig's joints, muscles, valves and sensors do,
stepped deterministically from the rig description's `[sim]` section.

```text
effort (Pa or N m) --> Plant::step(dt) --> Plant::read --> JointReading (rad, rad/s, Pa, N m)
                        valve -> muscle -> link (gravity, spring, friction, end stops)
```

The physics come from `exo-model` ([`exo_model::TonduLopezMuscle`],
[`exo_model::RigidLink`]); the parameters from `exo_rig::SimConfig`, those of the rig of
000_e3691d2c67c97e6f.txt sec. II in `config/rigs/virtual-elbow.toml` (Festo DMSP-20 muscles,
Festo VPPM-6L regulators over 0-0.6 MPa, 1 kHz control). See [`Plant`] for the equations and
the integrator.

Readings are true values plus gaussian noise; quantisation to encoder counts and ADC codes is
the bus's device profiles' job, not the plant's.

The velocity update of each substep takes the velocity-dependent torques (viscous and
smoothed Coulomb friction, end-stop damper) implicitly, linearised about the present
velocity: `dq' = (dq + h/J (tau - f(dq) + c dq)) / (1 + h c / J)` with `c = df/ddq >= 0`.
This is still a semi-implicit Euler step (position from the new velocity), but the
damping can no longer destabilise it; only the stiffness bounds the substep, and
[`Plant::new`] refuses a joint whose stiffest mode the 0.1 ms substep cannot resolve.
"#]

mod error;
mod joint;
mod plant;
mod rng;

pub use error::SimError;
pub use plant::{JointReading, Plant};

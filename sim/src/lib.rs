#![doc = r#"
The plant behind the virtual bus: what the rig's joints, muscles, valves, drives, sensors and
the person in it do, stepped deterministically from the rig description's `[sim]` section.

```text
effort (Pa or N m) --> Plant::step(dt) --> Plant::read --> JointReading (rad, Pa, N m, N)
   actuators (valves + muscles, pairs, drives) -> links (independent or one MDH chain)
   + person, payloads, bands, disturbances -> sensors (offset, gain, delay, backlash, noise)
```

The physics come from `exo-model` (Tondu-Lopez muscles, Bouc-Wen braid friction, rigid
links, Newton-Euler/CRBA chains, Stribeck friction); the parameters from `exo_rig::SimConfig`.
See [`Plant`] for the equations, [`chain`](crate::Plant#integration) and the module docs of
the integrators.

Every effect that a controller's or identifier's model may not know about (hysteresis, valve
delay and rate limit, ripple, gear friction, sensor offset, gain error, delay, backlash, the
person's misalignment, a payload, a band, a push) is switched on in the rig file on its own.
"#]

mod actuator;
mod chain;
mod check;
mod error;
mod joint;
mod loads;
mod pendulum;
mod plant;
mod rng;
mod sensors;

pub use error::SimError;
pub use plant::{JointReading, Plant};

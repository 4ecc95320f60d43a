//! One full control cycle on the virtual bus (bus receive, devices, PID, interlock, bus send
//! with one plant step, state sample), without the sleep.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_daemon::{Command, Cycle, ManualClock, RtLink, RunLength, plan};
use exo_drivers::VirtualBus;
use exo_rig::{LawKind, Rig};

fn bench_cycle(c: &mut Criterion) {
    for rig_file in ["virtual-elbow.toml", "upper-limb-pam-3dof.toml"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs")
            .join(rig_file);
        let rig = Rig::load(&path, &[]).expect("shipped rig file loads");
        let link = Arc::new(RtLink::new());
        for joint in &rig.joints {
            let text = format!(
                "sine:joint={},amp_deg=12.5,offset_deg=17.5,freq_hz=0.05",
                joint.name
            );
            link.push(
                0,
                plan::trajectory_command(&text, &rig).expect("valid trajectory"),
            )
            .expect("queue has room");
        }
        link.push(0, Command::Enable).expect("queue has room");
        let bus = Box::new(VirtualBus::new(&rig).expect("rig has [sim]"));
        let mut cycle = Cycle::new(
            &rig,
            bus,
            LawKind::Pid,
            Arc::clone(&link),
            RunLength::UntilSignal,
        );
        let mut clock = ManualClock::new(0);
        let shutdown = AtomicBool::new(false);
        c.bench_function(&format!("cycle/{}", rig.name), |b| {
            b.iter(|| {
                cycle.run(&mut clock, &shutdown, 1);
                // Keep the ring from filling: a subscriber drains it in the daemon.
                while link.samples.pop().is_some() {}
                while link.replies.pop().is_some() {}
            })
        });
    }
}

criterion_group!(benches, bench_cycle);
criterion_main!(benches);

//! One full control cycle on the virtual bus (bus receive, devices, PID, interlock, bus send
//! with one plant step, state sample), without the sleep.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_daemon::{Offline, RunLength};
use exo_rig::{LawKind, Rig};

fn bench_cycle(c: &mut Criterion) {
    for rig_file in ["virtual-elbow.toml", "upper-limb-pam-3dof.toml"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs")
            .join(rig_file);
        let rig = Rig::load(&path, &[]).expect("shipped rig file loads");
        let sines = exo_daemon::plan::group1_sines(&rig);
        let sines: Vec<&str> = sines.iter().map(String::as_str).collect();
        let mut offline =
            Offline::new(&rig, LawKind::Pid, RunLength::UntilSignal, &sines).expect("offline run");
        c.bench_function(&format!("cycle/{}", rig.name), |b| {
            b.iter(|| {
                offline.run(1);
                // Keep the ring from filling: a subscriber drains it in the daemon.
                while offline.link.samples.pop().is_some() {}
                while offline.link.replies.pop().is_some() {}
            })
        });
    }
}

criterion_group!(benches, bench_cycle);
criterion_main!(benches);

//! How many simulated seconds each shipped rig runs per wall second:
//! `cargo bench -p exo-sim --bench realtime_factor`.
//!
//! One iteration is one simulated second: 1000 steps of 1 ms (the rig's period when it is
//! not 1 ms: `1 s / period` steps) with every actuator at a third of its range. The figure
//! to read is `1 s / time per iteration`, recorded in BENCHMARKS.md.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_rig::{MAX_JOINTS, Rig};
use exo_sim::{JointReading, Plant};

fn rigs() -> Vec<(String, Rig)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/rigs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("config/rigs")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|path| {
            let rig = Rig::load(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (rig.name.clone(), rig)
        })
        .collect()
}

fn one_simulated_second(c: &mut Criterion) {
    for (name, rig) in rigs() {
        let mut plant = Plant::new(&rig).expect("plant");
        let mut effort = [0.0; MAX_JOINTS];
        for (e, joint) in effort.iter_mut().zip(&rig.joints) {
            *e = joint.actuator.effort_range().1 / 3.0;
        }
        let period_s = rig.period_ns as f64 * 1e-9;
        let steps = (1.0 / period_s).round() as usize;
        let mut out = [JointReading::default(); MAX_JOINTS];
        println!("{name}: substep {:.3} ms", plant.substep_s() * 1e3);
        c.bench_function(&format!("{name}/1 simulated second"), |b| {
            b.iter(|| {
                for _ in 0..steps {
                    plant.step(period_s, black_box(&effort));
                    plant.read(&mut out);
                }
                black_box(out[0].q_rad)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = one_simulated_second
}
criterion_main!(benches);

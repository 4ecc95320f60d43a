//! Cost of the EtherCAT process-image mapping per cycle: the outputs of every SubDevice
//! written from the bus's output image and the inputs of every SubDevice read into its
//! input image, for the shipped 3-DOF segment (six SubDevices, 8 output and 17 input bytes):
//! `cargo bench -p exo-drivers --bench process_image`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use exo_drivers::ethercat::{ProcessImageMap, SafetyInputs};
use exo_drivers::{InputImage, OutputImage};
use exo_rig::{BusConfig, Rig};

fn bench_mapping(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/rigs/upper-limb-pam-3dof-ethercat.toml");
    let rig = Rig::load(&path, &[]).expect("shipped rig file loads");
    let BusConfig::EtherCat(segment) = &rig.bus else {
        panic!("an EtherCAT rig");
    };
    let mut map = ProcessImageMap::new(segment);
    // Each SubDevice's process data, as ethercrab's image holds it.
    let mut outputs: Vec<Vec<u8>> = segment
        .subdevices
        .iter()
        .map(|s| vec![0; s.terminal.output_bytes()])
        .collect();
    let inputs: Vec<Vec<u8>> = segment
        .subdevices
        .iter()
        .map(|s| {
            (0..s.terminal.input_bytes())
                .map(|i| i as u8 * 37)
                .collect()
        })
        .collect();
    let mut output = OutputImage::default();
    output.command_counts[..3].copy_from_slice(&[12_000, 15_000, 9_000]);
    let mut input = InputImage::default();
    c.bench_function("ethercat/process_image/upper-limb-pam-3dof", |b| {
        b.iter(|| {
            for (position, bytes) in outputs.iter_mut().enumerate() {
                map.write_outputs(position, black_box(&output), bytes);
            }
            let mut safety = SafetyInputs::default();
            for (position, bytes) in inputs.iter().enumerate() {
                map.read_inputs(position, black_box(bytes), &mut input, &mut safety);
            }
            black_box((&input, safety));
        })
    });
}

criterion_group!(benches, bench_mapping);
criterion_main!(benches);

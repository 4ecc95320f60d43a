//! `Plant::step` and `Plant::read` run in the 1 kHz real-time thread: they must not allocate.
//! Counted with a global allocator that counts only on the thread that armed it.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use exo_sim::{JointReading, Plant};

struct CountingAlloc;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    // `try_with`: no panic if called while the thread-local is being torn down.
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so
// `System`'s guarantees hold; the counting touches only an atomic and a const thread-local
// without destructor, neither of which allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: same contract as `GlobalAlloc::alloc`, passed through.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: same contract as `GlobalAlloc::alloc_zeroed`, passed through.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: same contract as `GlobalAlloc::realloc`, passed through.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as `GlobalAlloc::dealloc`, passed through.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn step_and_read_do_not_allocate() {
    let rig = common::virtual_elbow();
    let mut plant = Plant::new(&rig).unwrap();
    let mut out = [JointReading::default(); exo_rig::MAX_JOINTS];
    let mut effort = [0.0; exo_rig::MAX_JOINTS];

    // Sanity check of the counter itself.
    ARMED.with(|a| a.set(true));
    let v = std::hint::black_box(vec![1u8; 16]);
    ARMED.with(|a| a.set(false));
    drop(v);
    assert_eq!(ALLOCATIONS.swap(0, Ordering::Relaxed), 1);

    ARMED.with(|a| a.set(true));
    for k in 0..2000 {
        effort[0] = if k < 1000 { 0.6e6 } else { 0.1e6 };
        plant.step(0.001, &effort);
        plant.read(&mut out);
        if k == 500 {
            plant.set_external_torque(0, 30.0); // into the end stop
        }
        if k == 1500 {
            plant.set_joint_state(0, -0.5, 3.0); // into the other stop
        }
    }
    plant.step(0.0105, &effort); // an uneven step, 106 substeps
    plant.read(&mut out[..1]);
    ARMED.with(|a| a.set(false));

    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "allocations in step/read"
    );
    assert!(out[0].q_rad.is_finite());
}

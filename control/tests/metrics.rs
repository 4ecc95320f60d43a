//! The tracking metrics (`exo_control::metrics`) against closed forms, streaming against
//! batch, under large offsets, and without allocating.

use std::f64::consts::PI;

use exo_control::TrackingMetrics;
use exo_tests::alloc::{CountingAllocator, allocations_during, counter_works};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn assert_close(what: &str, got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs().max(1e-300),
        "{what}: got {got:e}, want {want:e}"
    );
}

/// A constant error `c` over `n` samples of `dt`: every index has a closed form, and ITAE
/// shows the rectangle rule's `t_k = k dt` exactly: `c dt^2 (0 + 1 + ... + n-1)`.
#[test]
fn a_constant_error_has_closed_forms() {
    let (n, dt, c) = (1000, 0.001, 0.25);
    let reference: Vec<f64> = (0..n).map(|k| (k as f64 * 0.01).sin()).collect();
    let measured: Vec<f64> = reference.iter().map(|r| r - c).collect();
    let m = TrackingMetrics::from_series(&reference, &measured, dt);
    let t_end = n as f64 * dt;
    assert_eq!(m.samples(), n as u64);
    assert_close("rmse", m.rmse(), c, 1e-12);
    assert_close("mae", m.mae(), c, 1e-12);
    assert_close("max", m.max_abs(), c, 1e-12);
    assert_close("iae", m.iae(), c * t_end, 1e-12);
    assert_close("ise", m.ise(), c * c * t_end, 1e-12);
    assert_close("itae", m.itae(), c * t_end * (t_end - dt) / 2.0, 1e-12);
}

/// e(t) = A sin(2 pi f t) over whole periods: RMSE A/sqrt 2, MAE 2A/pi, IAE 2A T/pi,
/// ISE A^2 T/2, ITAE (A/pi) T^2 (each half period weighs its mid time), R^2 against a
/// reference B sin(...) followed with gain (1 - A/B): 1 - A^2/B^2.
#[test]
fn a_sine_error_matches_the_integrals() {
    let (a, b, f, dt, periods): (f64, f64, f64, f64, f64) = (0.02, 0.2, 0.5, 1e-4, 4.0);
    let t_end = periods / f;
    let n = (t_end / dt).round() as usize;
    let reference: Vec<f64> = (0..n)
        .map(|k| b * (2.0 * PI * f * k as f64 * dt).sin())
        .collect();
    let measured: Vec<f64> = reference.iter().map(|r| r * (1.0 - a / b)).collect();
    let m = TrackingMetrics::from_series(&reference, &measured, dt);
    assert_close("rmse", m.rmse(), a / 2f64.sqrt(), 1e-6);
    assert_close("mae", m.mae(), 2.0 * a / PI, 1e-6);
    assert_close("max", m.max_abs(), a, 1e-6);
    assert_close("iae", m.iae(), 2.0 * a * t_end / PI, 1e-6);
    assert_close("ise", m.ise(), a * a * t_end / 2.0, 1e-6);
    assert_close("itae", m.itae(), a * t_end * t_end / PI, 1e-4);
    assert_close(
        "r_squared",
        m.r_squared().unwrap(),
        1.0 - (a * a) / (b * b),
        1e-9,
    );
}

#[test]
fn streaming_gives_the_batch_figures_bit_for_bit() {
    let dt = 0.001;
    let reference: Vec<f64> = (0..5000).map(|k| (k as f64 * 0.003).cos()).collect();
    let measured: Vec<f64> = reference
        .iter()
        .enumerate()
        .map(|(k, r)| r + 0.01 * (k as f64 * 0.07).sin())
        .collect();
    let batch = TrackingMetrics::from_series(&reference, &measured, dt);
    let mut streamed = TrackingMetrics::default();
    let mut sum_sq = 0.0;
    for (k, (&r, &q)) in reference.iter().zip(&measured).enumerate() {
        let e = streamed.push(k as f64 * dt, r, q, dt);
        sum_sq += e * e;
    }
    assert_eq!(streamed, batch);
    // RMSE is exactly the plain sqrt(sum e^2 / N) the loop reported before.
    assert_eq!(streamed.rmse(), (sum_sq / 5000.0).sqrt());
    assert_eq!(streamed.ss_res(), sum_sq);
}

/// A large common offset of reference and measured (1e12: a naive `sum y^2 - N mean^2`
/// would lose every digit) leaves R^2 and the errors exactly as without it.
#[test]
fn a_large_offset_does_not_cancel() {
    let reference = [1.0, 2.0, 3.0, 4.0, 5.0];
    let measured = [1.5, 2.0, 2.5, 4.0, 5.0];
    let plain = TrackingMetrics::from_series(&reference, &measured, 0.01);
    for offset in [1e6, 1e9, 1e12] {
        let r: Vec<f64> = reference.iter().map(|x| x + offset).collect();
        let q: Vec<f64> = measured.iter().map(|x| x + offset).collect();
        let shifted = TrackingMetrics::from_series(&r, &q, 0.01);
        assert_eq!(shifted.ss_tot(), 10.0, "offset {offset:e}");
        assert_eq!(shifted.r_squared(), plain.r_squared(), "offset {offset:e}");
        assert_eq!(shifted.rmse(), plain.rmse(), "offset {offset:e}");
        assert_eq!(shifted.itae(), plain.itae(), "offset {offset:e}");
    }
    assert_close("r_squared", plain.r_squared().unwrap(), 0.95, 1e-12);
}

#[test]
fn unequal_sample_intervals_weigh_each_sample_by_its_own() {
    let mut m = TrackingMetrics::new();
    m.push(0.0, 1.0, 0.0, 0.5); // e = 1 over [0, 0.5)
    m.push(0.5, 0.0, 2.0, 1.5); // e = -2 over [0.5, 2)
    assert_close("iae", m.iae(), 0.5 + 3.0, 1e-15);
    assert_close("ise", m.ise(), 0.5 + 6.0, 1e-15);
    assert_close("itae", m.itae(), 0.5 * 2.0 * 1.5, 1e-15);
    // The per-sample metrics do not weigh by time.
    assert_close("mae", m.mae(), 1.5, 1e-15);
    assert_close("rmse", m.rmse(), 2.5f64.sqrt(), 1e-15);
}

#[test]
#[should_panic(expected = "differ in length")]
fn series_of_different_lengths_are_refused() {
    let _ = TrackingMetrics::from_series(&[1.0, 2.0], &[1.0], 0.001);
}

#[test]
fn pushing_allocates_nothing() {
    assert!(counter_works());
    let mut m = TrackingMetrics::new();
    let allocations = allocations_during(|| {
        for k in 0..10_000 {
            let t = k as f64 * 0.001;
            m.push(t, t.sin(), t.sin() * 0.9, 0.001);
        }
        std::hint::black_box(m.r_squared());
    });
    assert_eq!(allocations, 0);
    assert_eq!(m.samples(), 10_000);
}

//! Thinning a series before it is drawn, so that a record of 10^5 samples gives an SVG a
//! person's viewer opens at once, and what the eye would see is kept.
//!
//! - [`line`]: the first, lowest and highest sample of each pixel column, so a one-sample
//!   spike is still drawn.
//! - [`scatter`]: one point per occupied grid cell, the grid made coarser until the points
//!   fit the cap, so an isolated outlier is always kept and only overlapping points go.
//!
//! Pairs with a non-finite coordinate are skipped.

use std::ops::Range;

/// `(x, y)` pairs of `x` and `y` with both finite, at most `2 * columns` of them: the lowest
/// and highest sample of each of `columns` equal spans of x, in sample order within a span.
/// Below that many samples, every finite pair is kept.
pub(super) fn line(x: &[f64], y: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let finite: Vec<(usize, f64, f64)> = x
        .iter()
        .zip(y)
        .enumerate()
        .filter(|(_, (x, y))| x.is_finite() && y.is_finite())
        .map(|(i, (&x, &y))| (i, x, y))
        .collect();
    let columns = columns.max(1);
    if finite.len() <= 2 * columns {
        return finite.into_iter().map(|(_, x, y)| (x, y)).collect();
    }
    let (x0, x1) = finite.iter().fold(
        (f64::INFINITY, f64::NEG_INFINITY),
        |(lo, hi), &(_, x, _)| (lo.min(x), hi.max(x)),
    );
    let width = x1 - x0;
    // Per column: the (index, x, y) of its lowest and its highest sample.
    type Extremes = ((usize, f64, f64), (usize, f64, f64));
    let mut bins: Vec<Option<Extremes>> = vec![None; columns];
    for &p in &finite {
        let col = if width > 0.0 {
            (((p.1 - x0) / width * columns as f64) as usize).min(columns - 1)
        } else {
            0
        };
        let bin = bins[col].get_or_insert((p, p));
        if p.2 < bin.0.2 {
            bin.0 = p;
        }
        if p.2 > bin.1.2 {
            bin.1 = p;
        }
    }
    let mut out = Vec::with_capacity(2 * columns);
    for (lo, hi) in bins.into_iter().flatten() {
        let (first, second) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
        out.push((first.1, first.2));
        if second.0 != first.0 {
            out.push((second.1, second.2));
        }
    }
    out
}

/// At most `cap` of the finite `points`, one per cell of a grid over `x` by `y` (the plot's
/// axes), the first of each cell in the order given. The grid starts at about two pixels a
/// cell of a 1000 by 600 plot and is made coarser until the occupied cells fit `cap`.
pub(super) fn scatter(
    points: &[(f64, f64)],
    x: &Range<f64>,
    y: &Range<f64>,
    cap: usize,
) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .collect();
    if finite.len() <= cap {
        return finite;
    }
    let (mut cols, mut rows) = (500usize, 300usize);
    loop {
        let kept = one_per_cell(&finite, x, y, cols, rows);
        if kept.len() <= cap || cols * rows <= 1 {
            return kept;
        }
        // A quarter fewer cells each way: the count falls gradually, and ends near the cap.
        cols = (cols * 3 / 4).max(1);
        rows = (rows * 3 / 4).max(1);
    }
}

/// The first point of each occupied cell of a `cols` by `rows` grid over `x` by `y`.
fn one_per_cell(
    points: &[(f64, f64)],
    x: &Range<f64>,
    y: &Range<f64>,
    cols: usize,
    rows: usize,
) -> Vec<(f64, f64)> {
    let cell = |v: f64, r: &Range<f64>, n: usize| {
        let width = r.end - r.start;
        if width > 0.0 {
            // Points outside the range land in the edge cells (the float cast saturates).
            (((v - r.start) / width * n as f64) as usize).min(n - 1)
        } else {
            0
        }
    };
    let mut taken = vec![false; cols * rows];
    let mut kept = Vec::new();
    for &(a, b) in points {
        let index = cell(b, y, rows) * cols + cell(a, x, cols);
        if !taken[index] {
            taken[index] = true;
            kept.push((a, b));
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_keeps_a_one_sample_spike_and_fits_the_columns() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3).collect();
        let mut y: Vec<f64> = x.iter().map(|t| (t * 3.0).sin()).collect();
        y[61_234] = 40.0;
        y[70_000] = -25.0;
        y[5] = f64::NAN;
        let thinned = line(&x, &y, 800);
        assert!(thinned.len() <= 1600, "{} points", thinned.len());
        assert!(thinned.contains(&(x[61_234], 40.0)), "the spike up is kept");
        assert!(
            thinned.contains(&(x[70_000], -25.0)),
            "the spike down is kept"
        );
        assert!(thinned.iter().all(|(a, b)| a.is_finite() && b.is_finite()));
        assert!(
            thinned.windows(2).all(|w| w[0].0 <= w[1].0),
            "still in time order"
        );
        assert_eq!(
            thinned.first().map(|p| p.0),
            Some(0.0),
            "starts at the start"
        );
        assert_eq!(
            thinned.last().map(|p| p.0),
            Some(x[n - 1]),
            "ends at the end"
        );
    }

    #[test]
    fn line_keeps_a_short_series_whole_less_its_nans() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, f64::NAN, 3.0, 4.0];
        assert_eq!(line(&x, &y, 800), vec![(0.0, 1.0), (2.0, 3.0), (3.0, 4.0)]);
    }

    #[test]
    fn scatter_fits_the_cap_and_keeps_an_outlier() {
        // A dense cloud in [0, 1) x [0, 1) and one point far from it.
        let mut points: Vec<(f64, f64)> = (0..50_000)
            .map(|i| {
                let a = (i as f64 * 0.618_034).fract();
                let b = (i as f64 * 0.414_214).fract();
                (a, b)
            })
            .collect();
        points.push((9.5, 9.5));
        points.push((f64::NAN, 1.0));
        let kept = scatter(&points, &(0.0..10.0), &(0.0..10.0), 3000);
        assert!(kept.len() <= 3000, "{} points", kept.len());
        assert!(
            kept.len() > 1000,
            "not thinned far below the cap: {}",
            kept.len()
        );
        assert!(kept.contains(&(9.5, 9.5)), "the outlier is kept");
        assert!(kept.iter().all(|(a, b)| a.is_finite() && b.is_finite()));
    }

    #[test]
    fn scatter_under_the_cap_keeps_every_finite_point() {
        let points = [(0.0, 0.0), (0.0, 0.0), (1.0, f64::INFINITY), (2.0, 1.0)];
        assert_eq!(
            scatter(&points, &(0.0..2.0), &(0.0..1.0), 10),
            vec![(0.0, 0.0), (0.0, 0.0), (2.0, 1.0)]
        );
    }
}

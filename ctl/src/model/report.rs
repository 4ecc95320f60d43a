//! The `--report DIR` of `exoctl model diagnose`: the residual diagnosis laid out for a
//! person who wants to see why an effect was chosen. [`write_report`] writes five SVG plots
//! and `summary.md`, which links them.
//!
//! - `residual_time.svg`: the residual (measured - predicted) before and after, against
//!   time, the held-out part shaded.
//! - `residual_position.svg`, `residual_velocity.svg`: the held-out residual against `q` and
//!   `dq`, where a missing effect shows as a shape (a step at `dq = 0` is Coulomb friction).
//! - `autocorrelation.svg`: the held-out residual's autocorrelation against the lag, with
//!   the band a white residual stays in.
//! - `measured_vs_predicted.svg`: the held-out samples against the identity line.
//!
//! Records run to 10^5 samples: lines keep each pixel column's extremes and scatters keep at
//! most [`SCATTER_CAP`] points a series (see [`thin`]), so an SVG stays well under 1 MB.
//! Text is SVG `<text>`, rendered by the viewer: no font is read here.

mod summary;
mod thin;

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;

use super::rejected;
use crate::error::CtlError;

/// One fitted model's predictions over every kept sample.
#[derive(Debug, Clone, Copy)]
pub struct ReportSeries<'a> {
    /// How the model is named in legends and tables, e.g. "declared + coulomb".
    pub label: &'a str,
    /// The model's prediction of the target at each sample, in the target's unit.
    pub predicted: &'a [f64],
}

/// What the diagnosis found, plotted and summarised by [`write_report`]. The per-sample
/// slices (`t_s`, `position`, `velocity`, `measured`, both `predicted`) have one value per
/// kept sample, all of the same length; non-finite values are skipped.
#[derive(Debug, Clone, Copy)]
pub struct ReportInput<'a> {
    /// The channel explained, e.g. "force".
    pub target: &'a str,
    /// Its unit: "N", "N m", or "" when unknown.
    pub target_unit: &'a str,
    /// Time of each kept sample, s.
    pub t_s: &'a [f64],
    /// `q` at each sample, SI (rad or m).
    pub position: &'a [f64],
    /// "rad" or "m".
    pub position_unit: &'a str,
    /// `dq` at each sample, SI (the position's unit per second).
    pub velocity: &'a [f64],
    /// The target at each sample.
    pub measured: &'a [f64],
    /// The declared model.
    pub before: ReportSeries<'a>,
    /// The declared model with the effects found.
    pub after: ReportSeries<'a>,
    /// Index of the first held-out sample; the held-out part runs to the end.
    pub holdout_from: usize,
    /// Spacing of the autocorrelation lags, s.
    pub acf_lag_s: f64,
    /// Held-out residual autocorrelation before, at lags `1..=len`.
    pub acf_before: &'a [f64],
    /// Held-out residual autocorrelation after, at the same lags.
    pub acf_after: &'a [f64],
    /// Half-width of the 95 % band of a white residual, `1.96 / sqrt(n)`.
    pub acf_band: f64,
    /// The words of the report.
    pub summary: ReportSummary<'a>,
}

/// What `summary.md` says besides the plots.
#[derive(Debug, Clone, Copy)]
pub struct ReportSummary<'a> {
    /// The measured data's file, as given on the command line.
    pub data_file: &'a str,
    /// The model spec's file, as given on the command line.
    pub spec_file: &'a str,
    /// The declared effects, one line each.
    pub declared: &'a [String],
    /// The accepted effects, in the order they were accepted.
    pub found: &'a [FoundEffectLine],
    /// One line per candidate not accepted, with the reason.
    pub rejected: &'a [String],
    /// RMSE of the held-out residual before, in the target's unit.
    pub before_rmse: f64,
    /// NRMSE of the held-out residual before, a fraction (0.12 is printed 12 %).
    pub before_nrmse: f64,
    /// RMSE of the held-out residual after, in the target's unit.
    pub after_rmse: f64,
    /// NRMSE of the held-out residual after, a fraction.
    pub after_nrmse: f64,
    /// The diagnosis's conclusion, one line.
    pub verdict: &'a str,
    /// Ljung-Box p-value of the held-out residual after.
    pub ljung_box_p: f64,
    /// What the verdict rests on (assumptions, settings), one line each.
    pub depends_on: &'a [String],
}

/// One accepted effect, a row of the summary's table.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundEffectLine {
    /// The effect's name, e.g. "coulomb".
    pub effect: String,
    /// Its fitted parameters, name and value.
    pub params: Vec<(String, f64)>,
    /// t-statistic of its coefficient.
    pub t_stat: f64,
    /// How much it lowered the held-out RMSE, a fraction (0.25 is printed 25 %).
    pub holdout_gain: f64,
}

/// The plots, in the order they are written and linked, with their captions.
const PLOTS: [(&str, &str); 5] = [
    ("residual_time.svg", "Residual against time"),
    (
        "residual_position.svg",
        "Held-out residual against position",
    ),
    (
        "residual_velocity.svg",
        "Held-out residual against velocity",
    ),
    (
        "autocorrelation.svg",
        "Autocorrelation of the held-out residual",
    ),
    (
        "measured_vs_predicted.svg",
        "Measured against predicted, held-out",
    ),
];

/// At most this many points per scatter series: about 100 bytes of SVG each.
const SCATTER_CAP: usize = 3000;
/// Image size, px.
const SIZE: (u32, u32) = (1000, 600);
/// Pixel columns of a line plot's area, about: each keeps its lowest and highest sample.
const COLUMNS: usize = 900;

const BEFORE: RGBColor = RGBColor(214, 39, 40);
const AFTER: RGBColor = RGBColor(31, 119, 180);
const GUIDE: RGBColor = RGBColor(90, 90, 90);

type Root<'b> = DrawingArea<SVGBackend<'b>, Shift>;
type Drawn = Result<(), DrawingAreaErrorKind<std::io::Error>>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Writes the report into `dir` (created if needed): the five plots, then `summary.md`.
/// Returns the files written, in that order.
///
/// # Errors
/// [`CtlError::Rejected`] for an empty input, slices of different lengths (naming the
/// field), a `holdout_from` past the end, or a bad lag spacing or band;
/// [`CtlError::File`] when the directory or a file cannot be written;
/// [`CtlError::Plot`] when a plot cannot be drawn.
pub fn write_report(dir: &Path, input: &ReportInput) -> Result<Vec<PathBuf>, CtlError> {
    check(input)?;
    std::fs::create_dir_all(dir).map_err(|source| CtlError::File {
        path: dir.to_path_buf(),
        source,
    })?;
    let data = Data::new(input);
    let draws: [fn(&Root, &Data) -> Drawn; 5] = [
        residual_time,
        residual_position,
        residual_velocity,
        autocorrelation,
        measured_vs_predicted,
    ];
    let mut written = Vec::with_capacity(PLOTS.len() + 1);
    for ((file, _), draw) in PLOTS.iter().zip(draws) {
        let path = dir.join(file);
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            draw(&root, &data)
                .and_then(|()| root.present())
                .map_err(|e| CtlError::Plot {
                    path: path.clone(),
                    detail: e.to_string(),
                })?;
        }
        write(&path, &svg)?;
        written.push(path);
    }
    let path = dir.join("summary.md");
    write(&path, &summary::markdown(input))?;
    written.push(path);
    Ok(written)
}

fn write(path: &Path, text: &str) -> Result<(), CtlError> {
    std::fs::write(path, text).map_err(|source| CtlError::File {
        path: path.to_path_buf(),
        source,
    })
}

/// Refuses what would make a plot wrong or a slice index panic.
fn check(input: &ReportInput) -> Result<(), CtlError> {
    let n = input.t_s.len();
    if n == 0 {
        return Err(rejected(
            "diagnose report: t_s is empty: no sample to plot".into(),
        ));
    }
    for (field, len) in [
        ("position", input.position.len()),
        ("velocity", input.velocity.len()),
        ("measured", input.measured.len()),
        ("before.predicted", input.before.predicted.len()),
        ("after.predicted", input.after.predicted.len()),
    ] {
        if len != n {
            return Err(rejected(format!(
                "diagnose report: {field} has {len} samples but t_s has {n}"
            )));
        }
    }
    if input.holdout_from >= n {
        return Err(rejected(format!(
            "diagnose report: holdout_from is {} but there are {n} samples: nothing is held out",
            input.holdout_from
        )));
    }
    if input.acf_before.is_empty() {
        return Err(rejected(
            "diagnose report: acf_before is empty: no autocorrelation to plot".into(),
        ));
    }
    if input.acf_after.len() != input.acf_before.len() {
        return Err(rejected(format!(
            "diagnose report: acf_after has {} lags but acf_before has {}",
            input.acf_after.len(),
            input.acf_before.len()
        )));
    }
    if !(input.acf_lag_s.is_finite() && input.acf_lag_s > 0.0) {
        return Err(rejected(format!(
            "diagnose report: acf_lag_s must be a positive number of seconds (got {})",
            input.acf_lag_s
        )));
    }
    if !(input.acf_band.is_finite() && input.acf_band >= 0.0) {
        return Err(rejected(format!(
            "diagnose report: acf_band must be finite and not negative (got {})",
            input.acf_band
        )));
    }
    Ok(())
}

/// What the plots share: the residuals, and the axis labels with their units.
struct Data<'a> {
    input: &'a ReportInput<'a>,
    before: Vec<f64>,
    after: Vec<f64>,
    /// " (N)", or "" for an unknown unit.
    target_unit: String,
    position_unit: String,
    velocity_unit: String,
}

impl<'a> Data<'a> {
    fn new(input: &'a ReportInput<'a>) -> Self {
        let residual = |predicted: &[f64]| -> Vec<f64> {
            input
                .measured
                .iter()
                .zip(predicted)
                .map(|(m, p)| m - p)
                .collect()
        };
        let unit = |u: &str| {
            if u.is_empty() {
                String::new()
            } else {
                format!(" ({u})")
            }
        };
        let velocity_unit = if input.position_unit.is_empty() {
            String::new()
        } else {
            format!("{}/s", input.position_unit)
        };
        Data {
            input,
            before: residual(input.before.predicted),
            after: residual(input.after.predicted),
            target_unit: unit(input.target_unit),
            position_unit: unit(input.position_unit),
            velocity_unit: unit(&velocity_unit),
        }
    }

    fn held(&self) -> usize {
        self.input.holdout_from
    }

    fn residual_label(&self) -> String {
        format!(
            "residual of {}, measured - predicted{}",
            self.input.target, self.target_unit
        )
    }

    fn before_label(&self) -> String {
        format!("before: {}", self.input.before.label)
    }

    fn after_label(&self) -> String {
        format!("after: {}", self.input.after.label)
    }
}

/// The chart every plot starts from: white, titled, axes labelled.
fn frame<'a, 'b>(
    root: &'a Root<'b>,
    title: &str,
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, 'b>, DrawingAreaErrorKind<std::io::Error>> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(75)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, position: SeriesLabelPosition) -> Drawn {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(GUIDE)
        .draw()
}

/// A horizontal line at `y`, the width of the chart.
fn horizontal(chart: &mut Chart, x: &Range<f64>, y: f64) -> Drawn {
    chart.draw_series(LineSeries::new([(x.start, y), (x.end, y)], GUIDE.mix(0.6)))?;
    Ok(())
}

fn residual_time(root: &Root, d: &Data) -> Drawn {
    let t = d.input.t_s;
    let before = thin::line(t, &d.before, COLUMNS);
    let after = thin::line(t, &d.after, COLUMNS);
    let x = axis(t.iter().copied(), 0.0);
    let y = with_legend_room(axis(before.iter().chain(&after).map(|p| p.1), 0.05));
    let title = format!("Residual of {} against time", d.input.target);
    let mut chart = frame(
        root,
        &title,
        x.clone(),
        y.clone(),
        "time (s)",
        &d.residual_label(),
    )?;
    // The first finite time from the held-out index on: where the shading starts.
    let held_start = t[d.held()..].iter().copied().find(|v| v.is_finite());
    if let Some(start) = held_start {
        let shade = GUIDE.mix(0.12);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(start, y.start), (x.end, y.end)],
                shade.filled(),
            )))?
            .label("held-out samples")
            .legend(move |(px, py)| {
                Rectangle::new([(px, py - 6), (px + 20, py + 6)], shade.filled())
            });
        chart.draw_series(LineSeries::new([(start, y.start), (start, y.end)], GUIDE))?;
    }
    horizontal(&mut chart, &x, 0.0)?;
    lines(&mut chart, before, after, d, false)?;
    if let Some(start) = held_start {
        // At the bottom, on top of the lines: the legend holds the top right.
        let text = format!("held-out from t = {} s", summary::num(start));
        chart.draw_series(std::iter::once(
            EmptyElement::at((start, y.start))
                + Text::new(text, (6, -22), ("sans-serif", 14).into_font()),
        ))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The before and after series as lines, after drawn on top; with markers for few points.
fn lines(
    chart: &mut Chart,
    before: Vec<(f64, f64)>,
    after: Vec<(f64, f64)>,
    d: &Data,
    markers: bool,
) -> Drawn {
    let size = if markers { 3 } else { 0 };
    for (points, color, label) in [
        (before, BEFORE, d.before_label()),
        (after, AFTER, d.after_label()),
    ] {
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(1)).point_size(size))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(3)));
    }
    Ok(())
}

fn residual_position(root: &Root, d: &Data) -> Drawn {
    let title = format!("Held-out residual of {} against position", d.input.target);
    let x_desc = format!("position q{}", d.position_unit);
    residual_scatter(root, d, d.input.position, &title, &x_desc)
}

fn residual_velocity(root: &Root, d: &Data) -> Drawn {
    let title = format!("Held-out residual of {} against velocity", d.input.target);
    let x_desc = format!("velocity dq{}", d.velocity_unit);
    residual_scatter(root, d, d.input.velocity, &title, &x_desc)
}

/// The held-out residuals before and after against `x`.
fn residual_scatter(root: &Root, d: &Data, x: &[f64], title: &str, x_desc: &str) -> Drawn {
    let from = d.held();
    let pairs = |r: &[f64]| -> Vec<(f64, f64)> {
        x[from..]
            .iter()
            .zip(&r[from..])
            .map(|(&a, &b)| (a, b))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect()
    };
    let (before, after) = (pairs(&d.before), pairs(&d.after));
    let xr = axis(before.iter().chain(&after).map(|p| p.0), 0.03);
    let yr = with_legend_room(axis(before.iter().chain(&after).map(|p| p.1), 0.05));
    let mut chart = frame(
        root,
        title,
        xr.clone(),
        yr.clone(),
        x_desc,
        &d.residual_label(),
    )?;
    horizontal(&mut chart, &xr, 0.0)?;
    scatters(&mut chart, &before, &after, &xr, &yr, d)?;
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The before and after points, thinned, after drawn on top.
fn scatters(
    chart: &mut Chart,
    before: &[(f64, f64)],
    after: &[(f64, f64)],
    x: &Range<f64>,
    y: &Range<f64>,
    d: &Data,
) -> Drawn {
    for (points, color, label) in [
        (before, BEFORE, d.before_label()),
        (after, AFTER, d.after_label()),
    ] {
        let kept = thin::scatter(points, x, y, SCATTER_CAP);
        let style = color.mix(0.5).filled();
        chart
            .draw_series(kept.into_iter().map(|p| Circle::new(p, 2, style)))?
            .label(label)
            .legend(move |(px, py)| Circle::new((px + 10, py), 4, color.filled()));
    }
    Ok(())
}

fn autocorrelation(root: &Root, d: &Data) -> Drawn {
    let lag = d.input.acf_lag_s;
    let series = |acf: &[f64]| -> Vec<(f64, f64)> {
        acf.iter()
            .enumerate()
            .map(|(k, &r)| ((k + 1) as f64 * lag, r))
            .filter(|(_, r)| r.is_finite())
            .collect()
    };
    let (before, after) = (series(d.input.acf_before), series(d.input.acf_after));
    let band = d.input.acf_band;
    let x = 0.0..(d.input.acf_before.len() + 1) as f64 * lag;
    let y = with_legend_room(axis(
        before
            .iter()
            .chain(&after)
            .map(|p| p.1)
            .chain([-band, band]),
        0.08,
    ));
    let title = format!(
        "Autocorrelation of the held-out residual of {}",
        d.input.target
    );
    let mut chart = frame(
        root,
        &title,
        x.clone(),
        y,
        "lag (s)",
        "autocorrelation of the residual",
    )?;
    let shade = RGBColor(44, 160, 44).mix(0.18);
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(x.start, -band), (x.end, band)],
            shade.filled(),
        )))?
        .label(format!(
            "95 % band of a white residual (+/-{})",
            summary::num(band)
        ))
        .legend(move |(px, py)| Rectangle::new([(px, py - 6), (px + 20, py + 6)], shade.filled()));
    horizontal(&mut chart, &x, 0.0)?;
    // Markers: the lags are few and each one is a value of its own.
    let markers = before.len() <= 200;
    lines(&mut chart, before, after, d, markers)?;
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn measured_vs_predicted(root: &Root, d: &Data) -> Drawn {
    let from = d.held();
    let measured = &d.input.measured[from..];
    let pairs = |predicted: &[f64]| -> Vec<(f64, f64)> {
        predicted[from..]
            .iter()
            .zip(measured)
            .map(|(&p, &m)| (p, m))
            .filter(|(p, m)| p.is_finite() && m.is_finite())
            .collect()
    };
    let (before, after) = (
        pairs(d.input.before.predicted),
        pairs(d.input.after.predicted),
    );
    // One range for both axes, so that the identity is the diagonal.
    let r = axis(before.iter().chain(&after).flat_map(|p| [p.0, p.1]), 0.03);
    let title = format!("Measured against predicted {}, held-out", d.input.target);
    let x_desc = format!("predicted {}{}", d.input.target, d.target_unit);
    let y_desc = format!("measured {}{}", d.input.target, d.target_unit);
    let mut chart = frame(root, &title, r.clone(), r.clone(), &x_desc, &y_desc)?;
    chart
        .draw_series(LineSeries::new(
            [(r.start, r.start), (r.end, r.end)],
            GUIDE.stroke_width(1),
        ))?
        .label("identity: measured = predicted")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], GUIDE.stroke_width(2)));
    scatters(&mut chart, &before, &after, &r, &r, d)?;
    // The data lie along the diagonal: the upper left is free.
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// `y` with room above the data for the upper-right legend (three lines, about a sixth of
/// the plot's height), so that it covers no point.
fn with_legend_room(y: Range<f64>) -> Range<f64> {
    y.start..y.end + 0.22 * (y.end - y.start)
}

/// The range of the finite `values`, widened by `pad` of its width each side; a single
/// value gets a range around it, no value at all -1..1.
fn axis(values: impl IntoIterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return -1.0..1.0;
    }
    let width = hi - lo;
    if width <= 1e-12 * lo.abs().max(hi.abs()) {
        let half = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - half)..(hi + half);
    }
    (lo - pad * width)..(hi + pad * width)
}

#[cfg(test)]
mod tests {
    use super::*;
    use exo_model::residual::autocorrelation as acf;

    /// A temp directory of its own per test, removed when dropped.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> Self {
            let dir =
                std::env::temp_dir().join(format!("exoctl-report-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            TempDir(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// A recording of `n` samples at 200 Hz: a sine in position, a force of stiffness,
    /// damping and Coulomb friction with white noise. The declared model lacks the
    /// Coulomb step; the found one has it, so its residual is the noise alone.
    struct Synthetic {
        t: Vec<f64>,
        q: Vec<f64>,
        dq: Vec<f64>,
        measured: Vec<f64>,
        before: Vec<f64>,
        after: Vec<f64>,
        acf_before: Vec<f64>,
        acf_after: Vec<f64>,
        band: f64,
        holdout_from: usize,
    }

    const FC: f64 = 0.35;
    const V_S: f64 = 0.02;

    impl Synthetic {
        fn new(n: usize) -> Self {
            let w = 2.0 * std::f64::consts::PI * 0.5;
            let t: Vec<f64> = (0..n).map(|i| i as f64 / 200.0).collect();
            let q: Vec<f64> = t.iter().map(|t| 0.8 * (w * t).sin()).collect();
            let dq: Vec<f64> = t.iter().map(|t| 0.8 * w * (w * t).cos()).collect();
            // splitmix64 from a fixed seed: the same noise every run, uniform in +/-0.05.
            let mut state: u64 = 0x2545_f491_4f6c_dd1d;
            let mut noise = || {
                state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = state;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^= z >> 31;
                ((z >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1
            };
            let declared: Vec<f64> = q.iter().zip(&dq).map(|(q, v)| 2.0 * q + 0.3 * v).collect();
            let coulomb: Vec<f64> = dq.iter().map(|v| FC * (v / V_S).tanh()).collect();
            let after: Vec<f64> = declared.iter().zip(&coulomb).map(|(d, c)| d + c).collect();
            let measured: Vec<f64> = after.iter().map(|a| a + noise()).collect();
            let holdout_from = n * 3 / 4;
            let held_acf = |model: &[f64]| {
                let r: Vec<f64> = measured[holdout_from..]
                    .iter()
                    .zip(&model[holdout_from..])
                    .map(|(m, p)| m - p)
                    .collect();
                acf(&r, 40)[1..].to_vec()
            };
            let acf_before = held_acf(&declared);
            let acf_after = held_acf(&after);
            let band = 1.96 / ((n - holdout_from) as f64).sqrt();
            Synthetic {
                t,
                q,
                dq,
                measured,
                before: declared,
                after,
                acf_before,
                acf_after,
                band,
                holdout_from,
            }
        }
    }

    fn found() -> Vec<FoundEffectLine> {
        vec![FoundEffectLine {
            effect: "coulomb".into(),
            params: vec![("fc".into(), FC), ("v_s".into(), V_S)],
            t_stat: 41.7,
            holdout_gain: 0.62,
        }]
    }

    /// The input over `s`, with the strings a diagnosis would give.
    fn input<'a>(
        s: &'a Synthetic,
        found: &'a [FoundEffectLine],
        lists: &'a [Vec<String>; 3],
    ) -> ReportInput<'a> {
        ReportInput {
            target: "force",
            target_unit: "N",
            t_s: &s.t,
            position: &s.q,
            position_unit: "rad",
            velocity: &s.dq,
            measured: &s.measured,
            before: ReportSeries {
                label: "declared",
                predicted: &s.before,
            },
            after: ReportSeries {
                label: "declared + coulomb",
                predicted: &s.after,
            },
            holdout_from: s.holdout_from,
            acf_lag_s: 0.005,
            acf_before: &s.acf_before,
            acf_after: &s.acf_after,
            acf_band: s.band,
            summary: ReportSummary {
                data_file: "runs/elbow.csv",
                spec_file: "elbow-model.toml",
                declared: &lists[0],
                found,
                rejected: &lists[1],
                before_rmse: 0.36,
                before_nrmse: 0.19,
                after_rmse: 0.029,
                after_nrmse: 0.015,
                verdict: "explained: the residual after is white",
                ljung_box_p: 0.43,
                depends_on: &lists[2],
            },
        }
    }

    fn lists() -> [Vec<String>; 3] {
        [
            vec!["stiffness".into(), "viscous".into()],
            vec!["stribeck: t-stat 1.2 below 3".into()],
            vec!["held-out split at 75 %".into()],
        ]
    }

    fn read(path: &Path) -> String {
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    #[test]
    fn writes_the_five_plots_and_the_summary() {
        let s = Synthetic::new(20_000);
        let (found, lists) = (found(), lists());
        let dir = TempDir::new("full");
        let nested = dir.0.join("diagnose").join("report");
        let written = write_report(&nested, &input(&s, &found, &lists)).expect("report");
        let names: Vec<String> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "residual_time.svg",
                "residual_position.svg",
                "residual_velocity.svg",
                "autocorrelation.svg",
                "measured_vs_predicted.svg",
                "summary.md"
            ]
        );
        // Each plot: its title and its axes' labels, units included.
        let expected: [(&str, &[&str]); 5] = [
            (
                "Residual of force against time",
                &[
                    "time (s)",
                    "residual of force, measured - predicted (N)",
                    "held-out",
                ],
            ),
            (
                "Held-out residual of force against position",
                &[
                    "position q (rad)",
                    "residual of force, measured - predicted (N)",
                ],
            ),
            (
                "Held-out residual of force against velocity",
                &[
                    "velocity dq (rad/s)",
                    "residual of force, measured - predicted (N)",
                ],
            ),
            (
                "Autocorrelation of the held-out residual of force",
                &["lag (s)", "autocorrelation of the residual", "95 % band"],
            ),
            (
                "Measured against predicted force, held-out",
                &["predicted force (N)", "measured force (N)", "identity"],
            ),
        ];
        for (path, (title, texts)) in written.iter().zip(expected) {
            let svg = read(path);
            let name = path.display();
            assert!(svg.starts_with("<svg"), "{name}: {}", &svg[..40]);
            assert!(svg.trim_end().ends_with("</svg>"), "{name} is closed");
            assert!(svg.contains(title), "{name}: title '{title}'");
            for text in texts {
                assert!(svg.contains(text), "{name}: '{text}'");
            }
            assert!(svg.contains("before: declared"), "{name}: legend");
            assert!(svg.contains("after: declared + coulomb"), "{name}: legend");
            assert!(svg.len() < 1_000_000, "{name}: {} bytes", svg.len());
        }

        let md = read(&written[5]);
        for text in [
            "# Residual diagnosis of force",
            "`runs/elbow.csv`",
            "`elbow-model.toml`",
            "- stiffness",
            "| coulomb | fc = 0.35, v_s = 0.02 | 41.7 | 62 % |",
            "- stribeck: t-stat 1.2 below 3",
            "| before: declared | 0.36 | 19 % |",
            "| after: declared + coulomb | 0.029 | 1.5 % |",
            "**explained: the residual after is white** (Ljung-Box p = 0.43",
            "- held-out split at 75 %",
            "from sample 15000, t = 75 s",
        ] {
            assert!(md.contains(text), "summary.md lacks '{text}':\n{md}");
        }
        for (file, _) in PLOTS {
            assert!(
                md.contains(&format!("]({file})")),
                "summary.md links {file}"
            );
        }
    }

    #[test]
    fn the_plots_show_the_coulomb_step_before_and_not_after() {
        // The residual before is +/-FC away from zero velocity; after, it is the noise.
        let s = Synthetic::new(20_000);
        let from = s.holdout_from;
        let fast: Vec<usize> = (from..s.t.len()).filter(|&i| s.dq[i].abs() > 0.5).collect();
        for &i in &fast {
            let before = s.measured[i] - s.before[i];
            let after = s.measured[i] - s.after[i];
            assert!((before.abs() - FC).abs() < 0.06, "before {before} at {i}");
            assert!(after.abs() <= 0.05, "after {after} at {i}");
        }
        assert!(s.acf_before[0] > 0.9, "the step is autocorrelated");
        // White: near the band at every lag (about 5 % of them just outside, by chance).
        let worst = s.acf_after.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        assert!(worst < 2.0 * s.band, "|r| up to {worst}, band {}", s.band);
    }

    #[test]
    fn a_record_of_a_hundred_thousand_samples_gives_small_svgs() {
        let s = Synthetic::new(100_000);
        let (found, lists) = (found(), lists());
        let dir = TempDir::new("long");
        let written = write_report(&dir.0, &input(&s, &found, &lists)).expect("report");
        for path in &written[..5] {
            let bytes = std::fs::metadata(path).expect("written").len();
            assert!(bytes < 1_000_000, "{}: {bytes} bytes", path.display());
        }
        // The scatter plots hold at most the cap a series: two series and a few legend marks.
        let circles = read(&written[1]).matches("<circle").count();
        assert!(circles <= 2 * SCATTER_CAP + 4, "{circles} points");
        assert!(circles > 1000, "the points are drawn: {circles}");
    }

    #[test]
    fn a_one_sample_spike_is_drawn_on_the_time_plot() {
        let mut s = Synthetic::new(100_000);
        // A residual of -40 N at one sample: the lowest point of the plot, at its bottom edge.
        s.measured[54_321] -= 40.0;
        let (found, lists) = (found(), lists());
        let dir = TempDir::new("spike");
        let written = write_report(&dir.0, &input(&s, &found, &lists)).expect("report");
        let svg = read(&written[0]);
        // The residual line is a polyline; its lowest point (largest y) reaches the plot's
        // bottom, 5 % below the -40 N spike, i.e. far below where the +/-0.4 N residual is.
        let lowest = svg
            .lines()
            .filter(|l| l.starts_with("<polyline") && l.contains("#D62728"))
            .flat_map(|l| {
                let points = l.split("points=\"").nth(1).unwrap_or("");
                points
                    .split('"')
                    .next()
                    .unwrap_or("")
                    .split_whitespace()
                    .filter_map(|p| p.split(',').nth(1)?.parse::<i32>().ok())
                    .collect::<Vec<_>>()
            })
            .max()
            .expect("the before line is drawn");
        assert!(
            lowest > 480,
            "the spike reaches down to y = {lowest} of 600"
        );
    }

    #[test]
    fn nan_samples_are_skipped() {
        let mut s = Synthetic::new(5_000);
        for i in (0..s.t.len()).step_by(97) {
            s.measured[i] = f64::NAN;
        }
        s.dq[4_000] = f64::NAN;
        s.acf_before[3] = f64::NAN;
        let (found, lists) = (found(), lists());
        let dir = TempDir::new("nan");
        let written = write_report(&dir.0, &input(&s, &found, &lists)).expect("report");
        for path in &written[..5] {
            let svg = read(path);
            // A NaN reaching an axis range would print as NaN tick labels.
            assert!(
                !svg.contains("NaN"),
                "{}: no NaN on an axis",
                path.display()
            );
            assert!(svg.contains("<polyline") || svg.contains("<circle"));
        }
    }

    #[test]
    fn mismatched_or_empty_inputs_are_refused_by_name() {
        let s = Synthetic::new(1_000);
        let (found, lists) = (found(), lists());
        let dir = TempDir::new("refused");
        let base = input(&s, &found, &lists);
        let short = &s.dq[..999];
        let refused = |input: ReportInput| -> String {
            match write_report(&dir.0, &input) {
                Err(e @ CtlError::Rejected { .. }) => e.to_string(),
                other => panic!("expected a refusal, got {other:?}"),
            }
        };
        let message = refused(ReportInput {
            velocity: short,
            ..base
        });
        assert_eq!(
            message,
            "diagnose report: velocity has 999 samples but t_s has 1000"
        );
        let message = refused(ReportInput {
            after: ReportSeries {
                label: "after",
                predicted: &s.after[1..],
            },
            ..base
        });
        assert!(message.contains("after.predicted has 999"), "{message}");
        let message = refused(ReportInput { t_s: &[], ..base });
        assert!(message.contains("t_s is empty"), "{message}");
        let message = refused(ReportInput {
            holdout_from: 1000,
            ..base
        });
        assert!(message.contains("holdout_from is 1000"), "{message}");
        let message = refused(ReportInput {
            acf_after: &s.acf_after[1..],
            ..base
        });
        assert!(message.contains("acf_after has 39 lags"), "{message}");
        let message = refused(ReportInput {
            acf_before: &[],
            acf_after: &[],
            ..base
        });
        assert!(message.contains("acf_before is empty"), "{message}");
        let message = refused(ReportInput {
            acf_lag_s: 0.0,
            ..base
        });
        assert!(message.contains("acf_lag_s"), "{message}");
        assert!(!dir.0.exists(), "nothing is written for a refused input");
    }

    #[test]
    fn a_file_in_the_way_of_the_directory_is_a_file_error() {
        let dir = TempDir::new("blocked");
        std::fs::create_dir_all(&dir.0).expect("temp dir");
        let blocker = dir.0.join("report");
        std::fs::write(&blocker, "not a directory").expect("blocker");
        let s = Synthetic::new(1_000);
        let (found, lists) = (found(), lists());
        match write_report(&blocker, &input(&s, &found, &lists)) {
            Err(CtlError::File { path, .. }) => assert_eq!(path, blocker),
            other => panic!("expected a file error, got {other:?}"),
        }
    }

    #[test]
    fn axis_ranges_cover_the_finite_values() {
        assert_eq!(axis([1.0, f64::NAN, 3.0], 0.0), 1.0..3.0);
        assert_eq!(axis([1.0, 3.0], 0.5), 0.0..4.0);
        assert_eq!(axis([f64::NAN], 0.1), -1.0..1.0);
        assert_eq!(axis([0.0, 0.0], 0.1), -1.0..1.0);
        assert_eq!(axis([5.0], 0.1), 4.5..5.5);
    }
}

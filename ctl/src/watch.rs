//! `exoctl watch`: the status, redrawn in place with plain ANSI escapes.
//!
//! Every sample is drained (not only the newest) so that the wake-latency p99 is computed
//! over every cycle of the last second, as exod's own summary does, not over the 20 a
//! second that are drawn. For the same reason the outer loop's `kp`, which the fuzzy
//! schedule may change every cycle, is drawn as its mean over the cycles since the last
//! frame.

use std::io::Write;
use std::time::{Duration, Instant};

use exo_ipc::services::service_name;
use exo_ipc::{IpcError, MAX_JOINTS, StateSample};

use crate::clock::monotonic_ns;
use crate::connection::Connection;
use crate::describe::Describe;
use crate::error::{CtlError, port_error, stdout_error};
use crate::status::StatusReport;

/// Wake latencies kept: one second at 1 kHz.
pub const WINDOW_SAMPLES: usize = 1000;
/// The percentile is taken over samples this close to the newest, ns.
const WINDOW_NS: u64 = 1_000_000_000;
/// No sample for this long means exod is gone.
pub const SILENCE_LIMIT: Duration = Duration::from_secs(1);

const HIDE_CURSOR: &str = "\x1b[?25l";
const SHOW_CURSOR: &str = "\x1b[?25h";
const CLEAR_SCREEN: &str = "\x1b[2J";
const HOME: &str = "\x1b[H";
const CLEAR_TO_EOL: &str = "\x1b[K";
const CLEAR_BELOW: &str = "\x1b[J";

/// The last [`WINDOW_SAMPLES`] wake latencies with their cycle times; fixed storage.
pub struct LatencyWindow {
    /// `(monotonic_ns, wake_latency_ns)`, a ring.
    entries: Box<[(u64, u64); WINDOW_SAMPLES]>,
    next: usize,
    len: usize,
    scratch: Vec<u64>,
}

impl Default for LatencyWindow {
    fn default() -> Self {
        LatencyWindow {
            entries: Box::new([(0, 0); WINDOW_SAMPLES]),
            next: 0,
            len: 0,
            scratch: Vec::with_capacity(WINDOW_SAMPLES),
        }
    }
}

impl LatencyWindow {
    /// Adds one cycle, dropping the oldest when full.
    pub fn push(&mut self, monotonic_ns: u64, wake_latency_ns: u64) {
        self.entries[self.next] = (monotonic_ns, wake_latency_ns);
        self.next = (self.next + 1) % WINDOW_SAMPLES;
        self.len = (self.len + 1).min(WINDOW_SAMPLES);
    }

    /// p99 (nearest rank) of the wake latencies of the second before `newest_ns`, µs;
    /// `None` when empty.
    pub fn p99_us(&mut self, newest_ns: u64) -> Option<f64> {
        let since = newest_ns.saturating_sub(WINDOW_NS);
        self.scratch.clear();
        self.scratch.extend(
            self.entries[..self.len]
                .iter()
                .filter(|(t, _)| *t > since && *t <= newest_ns)
                .map(|(_, latency)| *latency),
        );
        if self.scratch.is_empty() {
            return None;
        }
        self.scratch.sort_unstable();
        let rank = (self.scratch.len() as f64 * 0.99).ceil() as usize;
        Some(self.scratch[rank.clamp(1, self.scratch.len()) - 1] as f64 / 1e3)
    }
}

/// One frame: cursor home, every line cleared to its end, the rest of the screen cleared.
pub fn frame(body: &str) -> String {
    let mut out = String::with_capacity(body.len() + 256);
    out.push_str(HOME);
    for line in body.lines() {
        out.push_str(line);
        out.push_str(CLEAR_TO_EOL);
        out.push('\n');
    }
    out.push_str(CLEAR_BELOW);
    out
}

/// A bar showing where `q_deg` lies between the joint's limits.
pub fn limit_gauge(q_deg: f64, min_deg: f64, max_deg: f64) -> String {
    const WIDTH: usize = 21;
    let mut bar = ['-'; WIDTH];
    let fraction = (q_deg - min_deg) / (max_deg - min_deg);
    let marker = if !fraction.is_finite() {
        '?'
    } else if !(0.0..=1.0).contains(&fraction) {
        '!'
    } else {
        '*'
    };
    let index = (fraction.clamp(0.0, 1.0) * (WIDTH - 1) as f64).round() as usize;
    bar[index.min(WIDTH - 1)] = marker;
    format!(
        "{min_deg:>7.1} |{}| {max_deg:.1}",
        bar.iter().collect::<String>()
    )
}

/// The mean of each joint's outer-loop `kp` over the samples added since the last
/// [`take`](Self::take).
#[derive(Debug, Default)]
pub struct GainMean {
    sum: [f64; MAX_JOINTS],
    count: u32,
}

impl GainMean {
    /// Adds one sample's gains.
    pub fn add(&mut self, sample: &StateSample) {
        for (sum, joint) in self.sum.iter_mut().zip(sample.joints()) {
            *sum += joint.outer_loop_kp;
        }
        self.count += 1;
    }

    /// The means since the last call (`None` when no sample came), and a fresh start.
    pub fn take(&mut self) -> Option<[f64; MAX_JOINTS]> {
        let count = std::mem::take(&mut self.count);
        let sum = std::mem::take(&mut self.sum);
        (count > 0).then(|| sum.map(|s| s / f64::from(count)))
    }
}

fn body(report: &StatusReport, describe: &Describe, p99_us: Option<f64>, hz: f64) -> String {
    let mut text = report.render(p99_us);
    text.push('\n');
    for (joint, described) in report.joints.iter().zip(&describe.joints) {
        if let (Some(min), Some(max)) = (described.min_deg, described.max_deg) {
            text.push_str(&format!(
                "{:<12} {}\n",
                joint.name,
                limit_gauge(joint.q_deg, min, max)
            ));
        }
    }
    text.push_str(&format!("\nrefreshing at {hz} Hz; Ctrl-C to leave\n"));
    text
}

/// `exoctl watch --hz HZ`.
///
/// # Errors
/// Not running (also when exod goes silent for [`SILENCE_LIMIT`]), IPC failures, stdout.
pub fn watch(connection: &Connection, hz: f64) -> Result<(), CtlError> {
    let describe = connection.describe()?;
    let subscriber = connection.subscribe_state()?;
    let service = service_name(connection.rig(), "state");
    let period = Duration::from_secs_f64(1.0 / hz);
    let mut stdout = std::io::stdout().lock();
    write!(stdout, "{HIDE_CURSOR}{CLEAR_SCREEN}").map_err(stdout_error)?;
    let mut window = LatencyWindow::default();
    let mut gains = GainMean::default();
    let mut kp_mean = [0.0; MAX_JOINTS];
    let mut newest: Option<StateSample> = None;
    let mut last_sample_at = Instant::now();
    let result = (|| -> Result<(), CtlError> {
        while connection.wait(period) {
            let mut received = false;
            while let Some(sample) = subscriber
                .receive()
                .map_err(|e| port_error(&service, "cannot receive", e))?
            {
                window.push(sample.monotonic_ns, sample.stats.wake_latency_ns);
                gains.add(&sample);
                newest = Some(*sample);
                received = true;
            }
            if received {
                last_sample_at = Instant::now();
            } else if last_sample_at.elapsed() > SILENCE_LIMIT {
                return Err(CtlError::Ipc(IpcError::NotRunning {
                    rig: connection.rig().to_string(),
                }));
            }
            if let Some(means) = gains.take() {
                kp_mean = means;
            }
            let text = match &newest {
                Some(sample) => {
                    let mut report =
                        StatusReport::new(connection.rig(), &describe, sample, monotonic_ns())?;
                    for (joint, kp) in report.joints.iter_mut().zip(kp_mean) {
                        joint.outer_loop_kp = kp;
                    }
                    body(&report, &describe, window.p99_us(sample.monotonic_ns), hz)
                }
                None => format!("rig {}: waiting for the first sample\n", connection.rig()),
            };
            stdout
                .write_all(frame(&text).as_bytes())
                .and_then(|()| stdout.flush())
                .map_err(stdout_error)?;
        }
        Ok(())
    })();
    // NOTE: give the cursor back whatever ended the loop; a failure to do so is not worth
    // hiding the loop's own error for.
    let _ = write!(stdout, "{SHOW_CURSOR}");
    let _ = stdout.flush();
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p99_is_over_the_last_second_only() {
        let mut w = LatencyWindow::default();
        assert_eq!(w.p99_us(0), None);
        // An old, huge latency that must fall out of the 1 s window.
        w.push(1_000_000, 9_000_000);
        for i in 1..=100u64 {
            w.push(2_000_000_000 + i * 1_000_000, i * 1_000);
        }
        // 100 values 1..=100 us: nearest-rank p99 is the 99th.
        assert_eq!(w.p99_us(2_100_000_000), Some(99.0));
    }

    #[test]
    fn ring_keeps_the_last_thousand() {
        let mut w = LatencyWindow::default();
        for i in 0..(WINDOW_SAMPLES as u64 + 500) {
            // 0.5 ms apart: every entry is inside the last second.
            w.push(i * 500_000, if i < 500 { 1_000_000 } else { 1_000 });
        }
        assert_eq!(w.len, WINDOW_SAMPLES);
        assert_eq!(w.p99_us(1499 * 500_000), Some(1.0));
    }

    #[test]
    fn the_gain_is_the_mean_since_the_last_frame() {
        let mut gains = GainMean::default();
        assert_eq!(gains.take(), None);
        let mut s = StateSample {
            joint_count: 2,
            ..StateSample::default()
        };
        for kp in [1.0, 2.0, 6.0] {
            s.joints[0].outer_loop_kp = kp;
            s.joints[1].outer_loop_kp = 5.0;
            gains.add(&s);
        }
        let means = gains.take().expect("three samples");
        assert_eq!(&means[..2], [3.0, 5.0]);
        assert_eq!(gains.take(), None, "a fresh start after each frame");
    }

    #[test]
    fn frame_clears_each_line_and_below() {
        let f = frame("a\nb\n");
        assert_eq!(f, "\x1b[Ha\x1b[K\nb\x1b[K\n\x1b[J");
    }

    #[test]
    fn gauge_marks_position_and_out_of_range() {
        assert_eq!(
            limit_gauge(45.0, 0.0, 90.0),
            "    0.0 |----------*----------| 90.0"
        );
        assert!(limit_gauge(-5.0, 0.0, 90.0).contains("|!---"));
        assert!(limit_gauge(f64::NAN, 0.0, 90.0).contains('?'));
    }
}

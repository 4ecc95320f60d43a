//! `exoctl latency`: how late state samples reach a subscriber, and how long a command
//! takes to be answered, measured here on this machine.

use std::time::{Duration, Instant};

use crate::clock::monotonic_ns;
use crate::connection::Connection;
use crate::error::{CtlError, port_error};

/// How often the subscriber looks for samples while measuring: short, so that the poll
/// adds little to what is measured.
const POLL: Duration = Duration::from_micros(50);

/// p50, p99 and maximum of a set of durations, us.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Quantiles {
    /// Durations measured.
    pub count: usize,
    /// Median, us.
    pub p50_us: f64,
    /// 99th percentile, us.
    pub p99_us: f64,
    /// Largest, us.
    pub max_us: f64,
}

impl Quantiles {
    /// Quantiles of `ns` (sorted here); all zero when empty.
    pub fn of(mut ns: Vec<u64>) -> Quantiles {
        ns.sort_unstable();
        let at = |q: f64| -> f64 {
            if ns.is_empty() {
                return 0.0;
            }
            let rank = ((q * ns.len() as f64).ceil() as usize).clamp(1, ns.len());
            ns[rank - 1] as f64 / 1e3
        };
        Quantiles {
            count: ns.len(),
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: at(1.0),
        }
    }
}

/// What `exoctl latency` measured.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Latency {
    /// From a cycle's deadline (the sample's `monotonic_ns`) to this process receiving it.
    pub state: Quantiles,
    /// From sending a `Describe` request to having exod's reply.
    pub command_round_trip: Quantiles,
}

/// Receives every sample for `duration`, then makes `requests` command round trips.
///
/// # Errors
/// exod not running, or the ports failing.
pub fn measure(
    connection: &Connection,
    duration: Duration,
    requests: usize,
) -> Result<Latency, CtlError> {
    let subscriber = connection.subscribe_state()?;
    let service = exo_ipc::services::service_name(connection.rig(), "state");
    let receive_error = |e| port_error(&service, "cannot receive", e);
    // What was queued before this call is old: skip it.
    while subscriber.receive().map_err(receive_error)?.is_some() {}
    let mut state = Vec::with_capacity((duration.as_secs_f64() * 1100.0) as usize);
    let started = Instant::now();
    while started.elapsed() < duration {
        while let Some(sample) = subscriber.receive().map_err(receive_error)? {
            state.push(monotonic_ns().saturating_sub(sample.monotonic_ns));
        }
        if !connection.wait(POLL) {
            break;
        }
    }
    if state.is_empty() {
        return Err(CtlError::from(exo_ipc::IpcError::NotRunning {
            rig: connection.rig().to_string(),
        }));
    }
    let mut round_trips = Vec::with_capacity(requests);
    for _ in 0..requests {
        let sent = Instant::now();
        connection.describe()?;
        round_trips.push(sent.elapsed().as_nanos() as u64);
    }
    Ok(Latency {
        state: Quantiles::of(state),
        command_round_trip: Quantiles::of(round_trips),
    })
}

/// Human-readable lines.
pub fn text(latency: &Latency) -> String {
    let line = |name: &str, q: &Quantiles| {
        format!(
            "{name:<30} p50 {:>9.1} us   p99 {:>9.1} us   max {:>10.1} us   ({} measured)\n",
            q.p50_us, q.p99_us, q.max_us, q.count
        )
    };
    line("state, deadline -> subscriber", &latency.state)
        + &line("command round trip (Describe)", &latency.command_round_trip)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_rank() {
        let q = Quantiles::of((1..=100).rev().map(|us| us * 1000).collect());
        assert_eq!(
            (q.count, q.p50_us, q.p99_us, q.max_us),
            (100, 50.0, 99.0, 100.0)
        );
        assert_eq!(Quantiles::of(Vec::new()).count, 0);
    }
}

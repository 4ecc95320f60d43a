//! Durations as people type them on command lines: `30s`, `500ms`, `250us`, `2m`, `1.5h`.

/// Parses a positive, finite duration with a unit suffix (`us`, `ms`, `s`, `m`, `h`) into ns;
/// `None` for anything else (no unit, zero, negative, NaN).
pub fn parse_duration_ns(text: &str) -> Option<u64> {
    let (number, scale_ns) = if let Some(n) = text.strip_suffix("ms") {
        (n, 1e6)
    } else if let Some(n) = text.strip_suffix("us") {
        (n, 1e3)
    } else if let Some(n) = text.strip_suffix('s') {
        (n, 1e9)
    } else if let Some(n) = text.strip_suffix('m') {
        (n, 60e9)
    } else if let Some(n) = text.strip_suffix('h') {
        (n, 3600e9)
    } else {
        return None;
    };
    let value: f64 = number.parse().ok()?;
    // "Inside the range", so that NaN and infinities fail too.
    (value.is_finite() && value > 0.0).then(|| (value * scale_ns).round() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_and_refusals() {
        assert_eq!(parse_duration_ns("30s"), Some(30_000_000_000));
        assert_eq!(parse_duration_ns("500ms"), Some(500_000_000));
        assert_eq!(parse_duration_ns("250us"), Some(250_000));
        assert_eq!(parse_duration_ns("1.5s"), Some(1_500_000_000));
        assert_eq!(parse_duration_ns("2m"), Some(120_000_000_000));
        assert_eq!(parse_duration_ns("1h"), Some(3_600_000_000_000));
        for bad in ["30", "-1s", "0s", "nans", "infs", "s", "1d"] {
            assert_eq!(parse_duration_ns(bad), None, "{bad}");
        }
    }
}

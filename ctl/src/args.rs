//! Arguments exoctl checks or rewrites itself before anything is sent: durations, rates,
//! trajectory specs, parameter values.

use std::ffi::OsStr;
use std::path::Path;

use clap::builder::{PossibleValue, TypedValueParser};
use exo_rig::LawKind;

use crate::error::CtlError;

/// `exoctl mode NAME`: any text is passed on (exod refuses an unknown name, with the
/// closest ones and the laws this rig runs), but the law names are offered to shell
/// completion (`exoctl completions`) and listed in `--help`.
#[derive(Debug, Clone, Copy)]
pub struct LawName;

impl TypedValueParser for LawName {
    type Value = String;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<String, clap::Error> {
        clap::builder::StringValueParser::new().parse_ref(cmd, arg, value)
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            LawKind::ALL
                .iter()
                .map(|law| PossibleValue::new(law.name())),
        ))
    }
}

/// Parses `30s`, `500ms`, `250us`, `2m`, `1.5h` into ns, as `exod --for` does.
///
/// # Errors
/// A message for clap (this is a `value_parser`).
pub fn parse_duration_ns(text: &str) -> Result<u64, String> {
    exo_rig::parse_duration_ns(text)
        .ok_or_else(|| format!("expected a duration like 10s, 500ms or 2m (got '{text}')"))
}

/// Parses `watch --hz`: 0.1..=100.
///
/// # Errors
/// A message for clap.
pub fn parse_hz(text: &str) -> Result<f64, String> {
    let hz: f64 = text
        .parse()
        .map_err(|_| format!("expected a rate in Hz (got '{text}')"))?;
    if (0.1..=100.0).contains(&hz) {
        Ok(hz)
    } else {
        Err(format!("must be within 0.1..=100 Hz (got {hz})"))
    }
}

/// Parses a finite number (parameter values, torques).
///
/// # Errors
/// A message for clap.
pub fn parse_finite(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("expected a finite number (got '{text}')")),
    }
}

/// The spec to send for `exoctl traj SPEC`: `csv:file=PATH` gets PATH replaced by its
/// absolute canonical form (exod runs elsewhere, with another working directory); other
/// kinds pass unchanged, exod checks them.
///
/// # Errors
/// [`CtlError::File`] when PATH cannot be resolved; [`CtlError::BadArgument`] when the
/// resolved path is not UTF-8 or holds a `,` (which would end the value in the spec).
pub fn resolve_trajectory(spec: &str, cwd: &Path) -> Result<String, CtlError> {
    let Some(rest) = spec.strip_prefix("csv:") else {
        return Ok(spec.to_string());
    };
    let mut items = Vec::new();
    for item in rest.split(',').filter(|item| !item.is_empty()) {
        match item.split_once('=') {
            Some(("file", path)) => {
                let given = cwd.join(path);
                let canonical = given.canonicalize().map_err(|source| CtlError::File {
                    path: given.clone(),
                    source,
                })?;
                let text = canonical.to_str().ok_or_else(|| CtlError::BadArgument {
                    what: "traj csv:file",
                    value: canonical.display().to_string(),
                    reason: "the path is not UTF-8",
                })?;
                if text.contains(',') {
                    return Err(CtlError::BadArgument {
                        what: "traj csv:file",
                        value: text.to_string(),
                        reason: "the path holds a ',' which the spec cannot carry",
                    });
                }
                items.push(format!("file={text}"));
            }
            _ => items.push(item.to_string()),
        }
    }
    Ok(format!("csv:{}", items.join(",")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_like_exod() {
        assert_eq!(parse_duration_ns("10s"), Ok(10_000_000_000));
        assert_eq!(parse_duration_ns("500ms"), Ok(500_000_000));
        assert_eq!(parse_duration_ns("250us"), Ok(250_000));
        assert_eq!(parse_duration_ns("1.5s"), Ok(1_500_000_000));
        assert_eq!(parse_duration_ns("2m"), Ok(120_000_000_000));
        for bad in ["10", "s", "-1s", "0s", "NaNs", "infs", "1.5 s"] {
            assert!(parse_duration_ns(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn hz_range_rejects_nan() {
        assert_eq!(parse_hz("20"), Ok(20.0));
        assert!(parse_hz("NaN").is_err());
        assert!(parse_hz("0").is_err());
        assert!(parse_hz("1000").is_err());
    }

    #[test]
    fn finite_only() {
        assert_eq!(parse_finite("-0.5"), Ok(-0.5));
        assert!(parse_finite("inf").is_err());
        assert!(parse_finite("nan").is_err());
    }

    #[test]
    fn csv_path_becomes_canonical_and_other_keys_stay() {
        let dir = std::env::temp_dir().join(format!("exoctl-args-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::write(dir.join("traj.csv"), "t_s,elbow\n0,10\n").unwrap();
        let canonical = dir.join("traj.csv").canonicalize().unwrap();
        let resolved = resolve_trajectory("csv:file=sub/../traj.csv,loop=true", &dir).unwrap();
        assert_eq!(
            resolved,
            format!("csv:file={},loop=true", canonical.display())
        );
        assert!(matches!(
            resolve_trajectory("csv:file=missing.csv", &dir),
            Err(CtlError::File { .. })
        ));
        assert_eq!(
            resolve_trajectory("sine:joint=elbow,amp_deg=5", &dir).unwrap(),
            "sine:joint=elbow,amp_deg=5"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

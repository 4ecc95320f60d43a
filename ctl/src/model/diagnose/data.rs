//! A data file of `exoctl model diagnose`: a CSV with a header of channel names, `t` (or
//! `t_s`) in seconds, as `exoctl record` and `exoctl sim run` write it. Columns whose names
//! end in a unit are converted to SI here, at the edge: `_deg`, `_deg_s`, `_deg_s2` to rad,
//! `_mm` (and `_mm_s`, `_mm_s2`) to m, `_kpa` and `_mpa` to Pa. Everything else is taken as
//! SI already.

use std::path::Path;

use exo_model::diagnosis::Record;

use super::super::recording::Recording;
use super::spec::Spec;
use crate::error::CtlError;

/// The factor that takes column `name` to SI.
pub fn si_factor(name: &str) -> f64 {
    let degrees = std::f64::consts::PI / 180.0;
    [
        ("_deg_s2", degrees),
        ("_deg_s", degrees),
        ("_deg", degrees),
        ("_mm_s2", 1e-3),
        ("_mm_s", 1e-3),
        ("_mm", 1e-3),
        ("_kpa", 1e3),
        ("_mpa", 1e6),
    ]
    .into_iter()
    .find(|(suffix, _)| name.ends_with(suffix))
    .map_or(1.0, |(_, f)| f)
}

/// The SI unit of column `name` once converted, for plots; "" when its name does not say.
pub fn si_unit(name: &str) -> &'static str {
    [
        ("_deg", "rad"),
        ("_rad", "rad"),
        ("_mm", "m"),
        ("_m", "m"),
        ("_nm", "N m"),
        ("_n", "N"),
        ("_kpa", "Pa"),
        ("_mpa", "Pa"),
    ]
    .into_iter()
    .find(|(suffix, _)| name.ends_with(suffix))
    .map_or("", |(_, unit)| unit)
}

/// Reads `path` into the channels `spec` names.
///
/// # Errors
/// [`CtlError::Rejected`] naming the file: unreadable, no time column, a channel the spec
/// names missing, or a value that is not a number (with its line).
pub fn read(path: &Path, spec: &Spec) -> Result<Record, CtlError> {
    let recording = Recording::read(path)?;
    let file = recording.file().to_string();
    let time = recording
        .column("t")
        .or_else(|_| recording.column("t_s"))
        .map_err(|_| CtlError::Rejected {
            message: format!("{file}: no t (or t_s) column, in seconds"),
        })?;
    let column = |name: &str| -> Result<Vec<f64>, CtlError> {
        let index = recording.column(name).map_err(|_| CtlError::Rejected {
            message: format!(
                "{file}: no column '{name}', which the spec {} names",
                spec.file
            ),
        })?;
        let factor = si_factor(name);
        recording
            .rows()
            .map(|row| row.number(index).map(|v| v * factor))
            .collect()
    };
    let columns = |names: &[String]| -> Result<Vec<Vec<f64>>, CtlError> {
        names.iter().map(|n| column(n)).collect()
    };
    let t_s = recording
        .rows()
        .map(|row| row.number(time))
        .collect::<Result<Vec<f64>, CtlError>>()?;
    Ok(Record {
        name: file.clone(),
        t_s,
        target: column(&spec.target)?,
        q: columns(&spec.q)?,
        dq: spec.dq.as_deref().map(columns).transpose()?,
        ddq: spec.ddq.as_deref().map(columns).transpose()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_suffixes_go_to_si() {
        assert!((si_factor("elbow.q_deg") - 0.017453292519943295).abs() < 1e-15);
        assert_eq!(si_factor("elbow.dq_deg_s"), si_factor("elbow.q_deg"));
        assert_eq!(si_factor("x_mm"), 1e-3);
        assert_eq!(si_factor("p_mpa"), 1e6);
        assert_eq!(si_factor("elbow.torque_nm"), 1.0);
        assert_eq!(si_factor("q"), 1.0);
        assert_eq!(si_unit("x_mm"), "m");
        assert_eq!(si_unit("elbow.q_deg"), "rad");
        assert_eq!(si_unit("elbow.torque_nm"), "N m");
        assert_eq!(si_unit("force"), "");
    }
}

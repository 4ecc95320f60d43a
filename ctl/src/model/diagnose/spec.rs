//! The spec file of `exoctl model diagnose` (TOML):
//!
//! ```toml
//! target = "force"                  # the channel to explain
//! declared = ["inertia", "viscous_friction", "offset"]
//! rig = "../rigs/arm.toml"          # optional: a rig or model file, for rigid_body/payload
//! joint = 2                         # with a rig of several joints: the target's (1-based)
//! cutoff_hz = 20                    # optional: the zero-phase filter's cutoff
//! holdout_fraction = 0.3            # optional: the held-out end of a single record
//!
//! [channels]                        # optional: roles to column names
//! q = "q"                           # a list of one per chain joint with a rig
//! dq = "dq"                         # optional: differentiated from q when absent
//! ddq = "ddq"                       # optional: differentiated from dq when absent
//!
//! [fixed]                           # optional: declared effects at known coefficients
//! gravity = 4.1
//!
//! [search]                          # optional: the thresholds (defaults shown)
//! min_holdout_gain = 0.05
//! significance = 0.01
//! max_delay_s = 0.2
//! whiteness_level = 0.01
//! held_is_setpoint = false          # the [fixed] part is a loop's setpoint (a gain of any sign)
//! ```
//!
//! Paths are relative to the spec file. Every error names the file and the key.

use std::path::{Path, PathBuf};

use exo_model::diagnosis::{Effect, SearchSettings};
use toml_edit::{Document, Item, Table, Value};

use crate::error::CtlError;

/// A spec, read.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The file, for messages.
    pub file: String,
    /// Channel to explain.
    pub target: String,
    /// Declared effects.
    pub declared: Vec<Effect>,
    /// Rig or model file, resolved against the spec's folder.
    pub rig: Option<PathBuf>,
    /// The target's joint, 0-based.
    pub joint: Option<usize>,
    /// Column names of the positions (one per chain joint).
    pub q: Vec<String>,
    /// Of the velocities, when recorded.
    pub dq: Option<Vec<String>>,
    /// Of the accelerations, when recorded.
    pub ddq: Option<Vec<String>>,
    /// The filter's cutoff, Hz.
    pub cutoff_hz: Option<f64>,
    /// Held-out fraction of a single record.
    pub holdout_fraction: f64,
    /// Declared effects held at known coefficients.
    pub fixed: Vec<(Effect, Vec<f64>)>,
    /// Thresholds.
    pub search: SearchSettings,
}

struct Reader<'a> {
    file: &'a str,
}

impl Reader<'_> {
    fn bad(&self, key: &str, what: impl std::fmt::Display) -> CtlError {
        CtlError::Rejected {
            message: format!("{}: {key}: {what}", self.file),
        }
    }

    fn string(&self, key: &str, item: &Item) -> Result<String, CtlError> {
        item.as_str()
            .map(str::to_string)
            .ok_or_else(|| self.bad(key, "must be a string"))
    }

    fn number(&self, key: &str, item: &Item, lo: f64, hi: f64) -> Result<f64, CtlError> {
        let v = item
            .as_float()
            .or_else(|| item.as_integer().map(|i| i as f64))
            .ok_or_else(|| self.bad(key, "must be a number"))?;
        if !(v >= lo && v <= hi) {
            return Err(self.bad(key, format!("must be in [{lo}, {hi}] (got {v})")));
        }
        Ok(v)
    }

    fn boolean(&self, key: &str, item: &Item) -> Result<bool, CtlError> {
        item.as_bool()
            .ok_or_else(|| self.bad(key, "must be true or false"))
    }

    fn effect(&self, key: &str, name: &str) -> Result<Effect, CtlError> {
        Effect::from_name(name).ok_or_else(|| {
            let known: Vec<_> = Effect::ALL.iter().map(|e| e.name()).collect();
            self.bad(
                key,
                format!("no effect named '{name}' (known: {})", known.join(", ")),
            )
        })
    }

    /// A string or a list of strings.
    fn names(&self, key: &str, item: &Item) -> Result<Vec<String>, CtlError> {
        if let Some(s) = item.as_str() {
            return Ok(vec![s.to_string()]);
        }
        let array = item
            .as_array()
            .ok_or_else(|| self.bad(key, "must be a column name or a list of them"))?;
        array
            .iter()
            .enumerate()
            .map(|(i, v)| {
                v.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| self.bad(&format!("{key}[{i}]"), "must be a string"))
            })
            .collect()
    }

    fn numbers(&self, key: &str, item: &Item) -> Result<Vec<f64>, CtlError> {
        let one = |v: &Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        if let Some(v) = item.as_value().and_then(one) {
            return Ok(vec![v]);
        }
        let array = item
            .as_array()
            .ok_or_else(|| self.bad(key, "must be a number or a list of numbers"))?;
        array
            .iter()
            .enumerate()
            .map(|(i, v)| {
                one(v)
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| self.bad(&format!("{key}[{i}]"), "must be a number"))
            })
            .collect()
    }

    fn table<'t>(&self, key: &str, item: &'t Item) -> Result<&'t Table, CtlError> {
        item.as_table()
            .ok_or_else(|| self.bad(key, "must be a table"))
    }

    fn unknown(&self, table: &Table, prefix: &str, known: &[&str]) -> Result<(), CtlError> {
        for (key, _) in table.iter() {
            if !known.contains(&key) {
                return Err(self.bad(
                    &format!("{prefix}{key}"),
                    format!("unknown key (known: {})", known.join(", ")),
                ));
            }
        }
        Ok(())
    }
}

impl Spec {
    /// Reads the spec at `path`.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] naming the file, the key and what is wrong.
    pub fn read(path: &Path) -> Result<Spec, CtlError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CtlError::Rejected {
            message: format!("{file}: cannot read: {e}"),
        })?;
        Spec::parse(&text, path)
    }

    /// Reads a spec from `text`, as if from `path`.
    ///
    /// # Errors
    /// See [`Spec::read`].
    pub fn parse(text: &str, path: &Path) -> Result<Spec, CtlError> {
        let file = path.display().to_string();
        let r = Reader { file: &file };
        let doc = Document::parse(text).map_err(|e| CtlError::Rejected {
            message: format!("{file}: not TOML: {}", e.to_string().trim()),
        })?;
        let top = doc.as_table();
        r.unknown(
            top,
            "",
            &[
                "target",
                "declared",
                "rig",
                "joint",
                "cutoff_hz",
                "holdout_fraction",
                "channels",
                "fixed",
                "search",
            ],
        )?;
        let target = match top.get("target") {
            Some(item) => r.string("target", item)?,
            None => return Err(r.bad("target", "missing: name the channel to explain")),
        };
        let declared = match top.get("declared") {
            Some(item) => {
                let names = r.names("declared", item)?;
                let mut effects = Vec::new();
                for (i, name) in names.iter().enumerate() {
                    let e = r.effect(&format!("declared[{i}]"), name)?;
                    if effects.contains(&e) {
                        return Err(r.bad(&format!("declared[{i}]"), format!("'{name}' twice")));
                    }
                    effects.push(e);
                }
                effects
            }
            None => Vec::new(),
        };
        let folder = path.parent().unwrap_or(Path::new("."));
        let rig = top
            .get("rig")
            .map(|item| r.string("rig", item).map(|s| folder.join(s)))
            .transpose()?;
        let joint = top
            .get("joint")
            .map(|item| r.number("joint", item, 1.0, 8.0).map(|v| v as usize - 1))
            .transpose()?;
        if let Some(item) = top.get("joint")
            && item.as_integer().is_none()
        {
            return Err(r.bad("joint", "must be a whole number (1 for the first joint)"));
        }
        let cutoff_hz = top
            .get("cutoff_hz")
            .map(|item| r.number("cutoff_hz", item, 1e-3, 1e6))
            .transpose()?;
        let holdout_fraction = top
            .get("holdout_fraction")
            .map(|item| r.number("holdout_fraction", item, 0.05, 0.9))
            .transpose()?
            .unwrap_or(0.3);

        let (mut q, mut dq, mut ddq) = (vec!["q".to_string()], None, None);
        if let Some(item) = top.get("channels") {
            let channels = r.table("channels", item)?;
            r.unknown(channels, "channels.", &["q", "dq", "ddq"])?;
            if let Some(item) = channels.get("q") {
                q = r.names("channels.q", item)?;
            }
            dq = channels
                .get("dq")
                .map(|item| r.names("channels.dq", item))
                .transpose()?;
            ddq = channels
                .get("ddq")
                .map(|item| r.names("channels.ddq", item))
                .transpose()?;
            for (key, list) in [("channels.dq", &dq), ("channels.ddq", &ddq)] {
                if let Some(list) = list
                    && list.len() != q.len()
                {
                    return Err(r.bad(
                        key,
                        format!("{} names for {} positions", list.len(), q.len()),
                    ));
                }
            }
        }

        let mut fixed = Vec::new();
        if let Some(item) = top.get("fixed") {
            let table = r.table("fixed", item)?;
            for (name, item) in table.iter() {
                let key = format!("fixed.{name}");
                let effect = r.effect(&key, name)?;
                if !declared.contains(&effect) {
                    return Err(r.bad(&key, "holds an effect that is not declared"));
                }
                fixed.push((effect, r.numbers(&key, item)?));
            }
        }

        let mut search = SearchSettings::default();
        if let Some(item) = top.get("search") {
            let table = r.table("search", item)?;
            r.unknown(
                table,
                "search.",
                &[
                    "min_holdout_gain",
                    "significance",
                    "max_delay_s",
                    "whiteness_level",
                    "held_is_setpoint",
                ],
            )?;
            let read = |key: &str, lo: f64, hi: f64, default: f64| -> Result<f64, CtlError> {
                table
                    .get(key)
                    .map(|item| r.number(&format!("search.{key}"), item, lo, hi))
                    .transpose()
                    .map(|v| v.unwrap_or(default))
            };
            search.min_holdout_gain = read("min_holdout_gain", 0.0, 0.9, search.min_holdout_gain)?;
            search.significance = read("significance", 1e-12, 0.5, search.significance)?;
            search.max_delay_s = read("max_delay_s", 0.0, 10.0, search.max_delay_s)?;
            search.whiteness_level = read("whiteness_level", 1e-12, 0.5, search.whiteness_level)?;
            if let Some(item) = table.get("held_is_setpoint") {
                search.held_is_setpoint = r.boolean("search.held_is_setpoint", item)?;
            }
        }
        Ok(Spec {
            file,
            target,
            declared,
            rig,
            joint,
            q,
            dq,
            ddq,
            cutoff_hz,
            holdout_fraction,
            fixed,
            search,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Spec, String> {
        Spec::parse(text, Path::new("specs/s.toml")).map_err(|e| e.to_string())
    }

    #[test]
    fn a_full_spec_reads() {
        let s = parse(
            r#"
target = "tau2"
declared = ["rigid_body", "viscous_friction"]
rig = "../models/panda.toml"
joint = 2
cutoff_hz = 15
[channels]
q = ["q1", "q2"]
dq = ["dq1", "dq2"]
[search]
min_holdout_gain = 0.05
held_is_setpoint = true
"#,
        )
        .unwrap();
        assert_eq!(s.target, "tau2");
        assert_eq!(s.declared, [Effect::RigidBody, Effect::ViscousFriction]);
        assert_eq!(s.rig, Some(PathBuf::from("specs/../models/panda.toml")));
        assert_eq!(s.joint, Some(1));
        assert_eq!(s.q, ["q1", "q2"]);
        assert_eq!(s.ddq, None);
        assert_eq!(s.cutoff_hz, Some(15.0));
        assert_eq!(s.search.min_holdout_gain, 0.05);
        assert_eq!(s.search.significance, 0.01);
        assert!(s.search.held_is_setpoint);
        assert!(!parse("target = \"f\"").unwrap().search.held_is_setpoint);
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let err = parse("declared = [\"inertia\"]").unwrap_err();
        assert!(err.contains("specs/s.toml: target: missing"), "{err}");
        let err = parse("target = \"f\"\ndeclared = [\"inertia\", \"friction\"]").unwrap_err();
        assert!(
            err.contains("declared[1]: no effect named 'friction'"),
            "{err}"
        );
        let err = parse("target = \"f\"\n[search]\nsignificance = 2").unwrap_err();
        assert!(err.contains("search.significance: must be in"), "{err}");
        let err = parse("target = \"f\"\n[search]\nheld_is_setpoint = 1").unwrap_err();
        assert!(
            err.contains("search.held_is_setpoint: must be true or false"),
            "{err}"
        );
        let err =
            parse("target = \"f\"\ndeclared = [\"gravity\"]\n[fixed]\nspring = 1").unwrap_err();
        assert!(
            err.contains("fixed.spring: holds an effect that is not declared"),
            "{err}"
        );
        let err = parse("target = \"f\"\ntargte = 1").unwrap_err();
        assert!(err.contains("targte: unknown key"), "{err}");
        let err = parse("target = \"f\"\n[channels]\nq = [\"a\", \"b\"]\ndq = \"x\"").unwrap_err();
        assert!(
            err.contains("channels.dq: 1 names for 2 positions"),
            "{err}"
        );
    }
}

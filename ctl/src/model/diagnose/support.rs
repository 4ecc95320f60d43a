//! `exoctl model diagnose --support TERM`: the diagnosis of a weight-support run's error
//! ([`exo_model::diagnosis::diagnose_support`]) on a recording, and the rig-file lines of
//! the feed-forward term it learns (003_52d394c4a6614df2.txt sec. 2.2: FFTF's on BC runs,
//! FFCM's on FFTF runs), with `feedforward_source` naming the recording.
//!
//! The recording is what `exoctl record` or `exoctl sim run` writes. The rows used are the
//! longest stretch enabled under one weight-support mode (not `transparent`) from `--from`
//! on, with `<joint>.q_deg` and `<joint>.interaction_nm` (the cuff sensor). The asked
//! support is the rig file's weight model at its `alpha`, as the run had it; the term the
//! recorded mode already added is in the support given, so the lines printed are that
//! term plus what the run still fell short by.

use std::path::Path;

use clap::ValueEnum;
use exo_control::FeedForwardTerms;
use exo_model::diagnosis::{
    Effect, Preparation, SearchSettings, SupportDiagnosis, SupportRun, SupportSetpoint,
    SupportTerm, diagnose_support,
};
use exo_rig::{LawKind, Rig};

use super::super::recording::Recording;
use super::super::{JointChoice, rejected};
use super::spec::Spec;
use crate::error::CtlError;

/// Which feed-forward term to learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Term {
    /// FFTF (eq. 10), on a BC run: `ff_theoretical`, `ff_theoretical_nm`.
    Theoretical,
    /// FFCM (eq. 11), on an FFTF run: `ff_position_nm_per_deg`, `ff_position_nm`.
    Angle,
}

/// A run read from a recording, and the mode it was recorded under.
struct Read {
    run: SupportRun,
    law: LawKind,
}

impl Read {
    /// Its first and last time, s.
    fn span_s(&self) -> (f64, f64) {
        let t = &self.run.t_s;
        (t[0], t[t.len() - 1])
    }
}

/// The longest stretch of `joint`'s rows enabled under one weight-support mode from
/// `from_s` on.
fn read_run(rig: &Rig, joint: usize, path: &Path, from_s: f64) -> Result<Read, CtlError> {
    let name = &rig.joints[joint].name;
    let recording = Recording::read(path)?;
    let (t, mode, state) = (
        recording.column("t_s")?,
        recording.column("mode")?,
        recording.column("state")?,
    );
    let q = recording.column(&format!("{name}.q_deg"))?;
    let push = recording.column(&format!("{name}.interaction_nm"))?;
    let mut stretches: Vec<Read> = Vec::new();
    let mut open = false;
    for row in recording.rows() {
        let t_s = row.number(t)?;
        let usable = LawKind::from_name(row.text(mode)).filter(|law| {
            law.is_weight_support()
                && *law != LawKind::Transparent
                && row.text(state) == "enabled"
                && t_s >= from_s
        });
        let Some(law) = usable else {
            open = false;
            continue;
        };
        if !(open && stretches.last().is_some_and(|s| s.law == law)) {
            stretches.push(Read {
                run: SupportRun {
                    name: recording.file().to_string(),
                    t_s: Vec::new(),
                    q_rad: Vec::new(),
                    support_nm: Vec::new(),
                },
                law,
            });
        }
        open = true;
        let run = &mut stretches.last_mut().expect("pushed above").run;
        run.t_s.push(t_s);
        run.q_rad.push(row.number(q)?.to_radians());
        run.support_nm.push(-row.number(push)?);
    }
    // The longest; the first of equals.
    stretches
        .into_iter()
        .rev()
        .max_by_key(|s| s.run.t_s.len())
        .ok_or_else(|| {
            rejected(format!(
                "{}: no rows enabled under a weight-support mode (bc, fftf, ffcm) from {from_s} s",
                recording.file()
            ))
        })
}

/// What the support mode prints, with the labels the diagnosis's own printers use.
pub struct Support {
    pub diagnosis: SupportDiagnosis,
    /// Labels for the printers: the target, the rig file, the position column.
    pub spec: Spec,
    /// The `[joints.weight_support]` lines.
    pub lines: String,
    /// The first line: what was read.
    pub header: String,
}

/// Runs the support diagnosis of `term` on `data` (held out: its end, or `validate`).
///
/// # Errors
/// [`CtlError::Rejected`] for a joint without a weight model or cuff sensor, a recording
/// without usable rows or a column, and what the diagnosis refuses.
pub fn run(
    rig: &Rig,
    rig_file: &Path,
    joint: Option<&str>,
    term: Term,
    data: &Path,
    validate: Option<&Path>,
    from_s: f64,
) -> Result<Support, CtlError> {
    let joint = JointChoice(joint).index(rig)?;
    let j = &rig.joints[joint];
    let ws = j.weight_support.as_ref().ok_or_else(|| {
        rejected(format!(
            "joint '{}' has no [joints.weight_support] in the rig file",
            j.name
        ))
    })?;
    let lever_m = j
        .cuff_sensor
        .ok_or_else(|| rejected(format!("joint '{}' has no [joints.cuff_sensor]", j.name)))?
        .lever_m;
    let gravity = rig.model.as_ref().map_or(9.81, |m| m.gravity_m_s2);
    let setpoint = SupportSetpoint::of(ws, lever_m, gravity);
    let fit = read_run(rig, joint, data, from_s)?;
    let held_out = validate
        .map(|path| read_run(rig, joint, path, from_s))
        .transpose()?;
    if let (Some(v), Some(path)) = (&held_out, validate)
        && v.law != fit.law
    {
        // The term the recorded mode adds is in the support given: the two runs' errors
        // are not the same error.
        return Err(rejected(format!(
            "--validate {}: recorded under {}, --data under {}: hold out a run of the same mode",
            path.display(),
            v.law.name(),
            fit.law.name()
        )));
    }
    let support_term = match term {
        Term::Theoretical => SupportTerm::Theoretical,
        Term::Angle => SupportTerm::Angle,
    };
    let preparation = Preparation {
        cutoff_hz: None,
        holdout_fraction: 0.3,
    };
    let diagnosis = diagnose_support(
        &setpoint,
        support_term,
        &fit.run,
        held_out.as_ref().map(|r| &r.run),
        preparation,
        SearchSettings::default(),
    )
    .map_err(|e| rejected(format!("exoctl model diagnose --support: {e}")))?;

    // The recorded mode's own term is in the support given: the printed term adds to it.
    let recorded = FeedForwardTerms::of(fit.law);
    let (slope, intercept_nm) = (diagnosis.slope, diagnosis.intercept_nm);
    let keys = match term {
        Term::Theoretical => {
            let (k, nm) = if recorded.theoretical {
                (ws.ff_theoretical, ws.ff_theoretical_nm)
            } else {
                (0.0, 0.0)
            };
            format!(
                "ff_theoretical = {:.6}\nff_theoretical_nm = {:.6}",
                k + slope,
                nm + intercept_nm
            )
        }
        Term::Angle => {
            let (k, nm) = if recorded.angle {
                (ws.ff_position_nm_per_rad, ws.ff_position_nm)
            } else {
                (0.0, 0.0)
            };
            format!(
                "ff_position_nm_per_deg = {:.6}\nff_position_nm = {:.6}",
                (k + slope).to_radians(),
                nm + intercept_nm
            )
        }
    };
    let (before, with) = (&diagnosis.as_recorded.before, &diagnosis.with_term.before);
    let validated = match (&held_out, validate) {
        (Some(v), Some(path)) => {
            let (from, to) = v.span_s();
            format!(
                "held out: {} ({}, {from:.1}-{to:.1} s)",
                path.display(),
                v.law.name()
            )
        }
        _ => "held out: its last 30 %".to_string(),
    };
    let (from, to) = fit.span_s();
    let source = format!(
        "{} ({}, {from:.1}-{to:.1} s, alpha {}; {validated}): held-out MAE {:.4} -> {:.4} N m",
        data.display(),
        fit.law.name(),
        ws.alpha,
        before.mae,
        with.mae
    );
    let advice = if with.mae < before.mae {
        String::new()
    } else {
        format!(
            "# the term does not lower the held-out error here (MAE {:.4} -> {:.4} N m): it is \
             not worth adding\n",
            before.mae, with.mae
        )
    };
    let lines = format!(
        "{advice}# add to [joints.weight_support] of joint {}\n{keys}\nfeedforward_source = {source:?}",
        j.name
    );
    let header = format!(
        "support error of joint {} in {} under {}, {from:.1}-{to:.1} s (the support given, \
         -{}.interaction_nm, against the weight model's at alpha {}); {validated}",
        j.name,
        data.display(),
        fit.law.name(),
        j.name,
        ws.alpha
    );
    let spec = Spec {
        file: rig_file.display().to_string(),
        target: format!("{}.support_nm", j.name),
        declared: vec![Effect::Gravity, Effect::Misalignment],
        rig: None,
        joint: None,
        q: vec![format!("{}.q_deg", j.name)],
        dq: None,
        ddq: None,
        cutoff_hz: None,
        holdout_fraction: preparation.holdout_fraction,
        fixed: Vec::new(),
        search: SearchSettings::default(),
    };
    Ok(Support {
        diagnosis,
        spec,
        lines,
        header,
    })
}

//! `exoctl model diagnose`: the residual diagnosis of [`exo_model::diagnosis`] on a data
//! file and a spec, printed for a person, as JSON for tools, and as a report folder.
//!
//! The JSON's field names are stable:
//! `{"target", "samples": {"fit", "holdout"}, "declared": [..], "before": {"rmse", "mae",
//! "nrmse", "params"}, "found": [{"effect", "params", "t_stat", "holdout_gain"}], "after":
//! {..}, "residual": {"verdict", "ljung_box_p", "depends_on", ..}, "candidates": [..],
//! "preparation": {..}}`. Errors are held-out errors in the target's unit (SI), `nrmse` is
//! `rmse / rms(target)` on the same samples; `params` are SI.
//!
//! With `--support` (a weight-support run of the `--rig` file, [`support`]) it is
//! `{"support": {"term", "slope", "intercept_nm", "lines"}, "as_recorded": {..},
//! "with_term": {..}}`, each diagnosis as above. `slope` and `intercept_nm` are the fitted
//! line to add at full support (`slope` a ratio for `theoretical`, N m/rad for `angle`);
//! `lines` are the rig-file lines printed, which add it to the term the run already had.

mod data;
mod spec;
mod support;

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args;
use exo_model::any_chain::declared_chains;
use exo_model::diagnosis::{
    ChainModel, Diagnosis, DiagnosisSpec, Effect, Outcome, Parameters, Preparation, diagnose,
};
use serde_json::{Map, Value, json};

use super::rejected;
use super::report::{FoundEffectLine, ReportInput, ReportSeries, ReportSummary, write_report};
use crate::args::parse_duration_ns;
use crate::error::CtlError;
use spec::Spec;
use support::Term;

/// `exoctl model diagnose` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct DiagnoseArgs {
    /// The measured data: CSV with a header of channel names, `t` (or `t_s`) in seconds.
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// What to explain and the declared model (TOML; docs/diagnosis.md gives the keys).
    #[arg(long, value_name = "SPEC.toml", required_unless_present = "support")]
    pub spec: Option<PathBuf>,
    /// Instead of a spec: the support error of a weight-support run of the --rig FILE, and
    /// the feed-forward term it teaches (003 sec. 2.2): theoretical (FFTF) on a BC run,
    /// angle (FFCM) on an FFTF run. Prints the rig-file lines.
    #[arg(long, value_enum, value_name = "TERM", conflicts_with = "spec")]
    pub support: Option<Term>,
    /// With --support: the joint (default: the rig's only joint).
    #[arg(long, requires = "support")]
    pub joint: Option<String>,
    /// With --support: skip each recording's first part (the settling), e.g. 3s.
    #[arg(long, value_name = "DURATION", value_parser = parse_duration_ns, requires = "support")]
    pub from: Option<u64>,
    /// With --support: override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "support")]
    pub overrides: Vec<String>,
    /// A second record to hold out (default: the last 30 % in time of --data).
    #[arg(long, value_name = "FILE2.csv")]
    pub validate: Option<PathBuf>,
    /// Print the diagnosis as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write plots and a markdown summary into DIR.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

/// Runs the diagnosis; `rig_file` is the --rig FILE that --support reads.
///
/// # Errors
/// [`CtlError::Rejected`] for a spec, rig or data file at fault (naming it), and data that
/// cannot carry a diagnosis.
pub fn run(rig_file: Option<&str>, args: &DiagnoseArgs) -> Result<String, CtlError> {
    let Some(spec_file) = &args.spec else {
        return run_support(rig_file, args);
    };
    let spec = Spec::read(spec_file)?;
    let chain = match &spec.rig {
        Some(path) => {
            let model = exo_rig::load_model_file(path)
                .map_err(|errors| rejected(errors.report("exoctl model diagnose", path)))?;
            let (chain, unit_payload) = declared_chains(&model).ok_or_else(|| {
                rejected(format!("{}: [model]: no chain to build", path.display()))
            })?;
            Some(ChainModel {
                chain,
                unit_payload,
            })
        }
        None => None,
    };
    let joint = match (spec.joint, &chain) {
        (Some(j), _) => j,
        (None, Some(c)) if c.chain.len() > 1 => {
            return Err(rejected(format!(
                "{}: joint: the rig's chain has {} joints; say which the target belongs to \
                 (1-based)",
                spec.file,
                c.chain.len()
            )));
        }
        (None, _) => 0,
    };
    if joint >= spec.q.len() {
        return Err(rejected(format!(
            "{}: joint: {} but [channels] q names {} position(s)",
            spec.file,
            joint + 1,
            spec.q.len()
        )));
    }
    let record = data::read(&args.data, &spec)?;
    let validate = args
        .validate
        .as_ref()
        .map(|path| data::read(path, &spec))
        .transpose()?;
    let diagnosis_spec = DiagnosisSpec {
        declared: spec.declared.clone(),
        fixed: spec.fixed.clone(),
        chain,
        joint,
        preparation: Preparation {
            cutoff_hz: spec.cutoff_hz,
            holdout_fraction: spec.holdout_fraction,
        },
        search: spec.search,
    };
    let d = diagnose(&diagnosis_spec, &record, validate.as_ref())
        .map_err(|e| rejected(format!("exoctl model diagnose: {e}")))?;
    if let Some(dir) = &args.report {
        report(dir, args, &spec, joint, &d)?;
    }
    if args.json {
        let value = to_json(args, &spec, &d);
        return Ok(serde_json::to_string_pretty(&value).expect("JSON of numbers and strings"));
    }
    Ok(text(args, &spec, &d))
}

/// `--support`: the support error of a weight-support run, and the feed-forward lines.
fn run_support(rig_file: Option<&str>, args: &DiagnoseArgs) -> Result<String, CtlError> {
    let name = "exoctl model diagnose --support";
    let rig_file = PathBuf::from(
        rig_file.ok_or_else(|| rejected(format!("{name} needs --rig FILE (a rig file)")))?,
    );
    let rig = exo_rig::Rig::load(&rig_file, &args.overrides)
        .map_err(|errors| rejected(errors.report(name, &rig_file)))?;
    let term = args.support.expect("run_support runs with --support");
    let from_s = args.from.unwrap_or(0) as f64 * 1e-9;
    let s = support::run(
        &rig,
        &rig_file,
        args.joint.as_deref(),
        term,
        &args.data,
        args.validate.as_deref(),
        from_s,
    )?;
    let d = &s.diagnosis;
    if let Some(dir) = &args.report {
        report(&dir.join("as_recorded"), args, &s.spec, 0, &d.as_recorded)?;
        report(&dir.join("with_term"), args, &s.spec, 0, &d.with_term)?;
    }
    if args.json {
        let value = json!({
            "support": {
                "term": format!("{term:?}").to_lowercase(),
                "slope": number(d.slope),
                "intercept_nm": number(d.intercept_nm),
                "lines": s.lines,
            },
            "as_recorded": to_json(args, &s.spec, &d.as_recorded),
            "with_term": to_json(args, &s.spec, &d.with_term),
        });
        return Ok(serde_json::to_string_pretty(&value).expect("JSON of numbers and strings"));
    }
    let indent = |text: String| -> String {
        text.lines()
            .map(|l| format!("  {l}"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let term_name = match term {
        Term::Theoretical => "the theoretical term (FFTF, 003 eq. 10) declared",
        Term::Angle => "the angle term (FFCM, 003 eq. 11) declared",
    };
    Ok(format!(
        "{}\nthe error as recorded:\n{}\nwith {term_name}:\n{}\n{}",
        s.header,
        indent(text(args, &s.spec, &d.as_recorded)),
        indent(text(args, &s.spec, &d.with_term)),
        s.lines
    ))
}

fn params_json(params: &[(String, f64)]) -> Value {
    Value::Object(
        params
            .iter()
            .map(|(k, v)| (k.clone(), number(*v)))
            .collect::<Map<_, _>>(),
    )
}

fn model_json(params: &Parameters) -> Value {
    Value::Object(
        params
            .iter()
            .map(|(e, p)| (e.name().to_string(), params_json(p)))
            .collect::<Map<_, _>>(),
    )
}

/// A number, or null when not finite (JSON has no NaN).
fn number(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

fn to_json(args: &DiagnoseArgs, spec: &Spec, d: &Diagnosis) -> Value {
    let errors = |e: &exo_model::diagnosis::Errors, p: &Parameters| {
        json!({"rmse": number(e.rmse), "mae": number(e.mae), "nrmse": number(e.nrmse),
               "params": model_json(p)})
    };
    let depends = |r: &exo_model::diagnosis::ResidualTests| -> Vec<&str> {
        r.depends_on.iter().map(|(v, _)| v.name()).collect()
    };
    let explained = |r: &exo_model::diagnosis::ResidualTests| {
        Value::Object(
            r.depends_on
                .iter()
                .map(|(v, share)| (v.name().to_string(), number(*share)))
                .collect(),
        )
    };
    json!({
        "target": spec.target,
        "data": args.data.display().to_string(),
        "validate": args.validate.as_ref().map(|p| p.display().to_string()),
        "spec": spec.file,
        "samples": {"fit": d.fit_samples, "holdout": d.holdout_samples},
        "declared": d.declared.iter().map(|e| e.name()).collect::<Vec<_>>(),
        "declared_dropped": d.declared_dropped.iter()
            .map(|(e, why)| json!({"effect": e.name(), "reason": why}))
            .collect::<Vec<_>>(),
        "before": errors(&d.before, &d.before_params),
        "found": d.found.iter().map(|f| json!({
            "effect": f.effect.name(),
            "params": params_json(&f.params),
            "t_stat": number(f.t_stat),
            "holdout_gain": number(f.holdout_gain),
        })).collect::<Vec<_>>(),
        "after": errors(&d.after, &d.after_params),
        "residual": {
            "verdict": d.verdict.name(),
            "noise_floor": number(d.noise_floor),
            "rmse_over_noise_floor": number(d.after.rmse / d.noise_floor),
            "ljung_box_p": number(d.residual_after.ljung_box_p),
            "depends_on": depends(&d.residual_after),
            "explained": explained(&d.residual_after),
            "lags": d.residual_after.lags,
            "thinning_step": d.residual_after.step,
            "tested_samples": d.residual_after.tested,
            "cross_correlation": d.residual_after.cross_correlation.iter()
                .map(|(c, v, lag)| json!({"channel": c, "value": number(*v), "lag": lag}))
                .collect::<Vec<_>>(),
            "before": {
                "ljung_box_p": number(d.residual_before.ljung_box_p),
                "depends_on": depends(&d.residual_before),
                "explained": explained(&d.residual_before),
            },
        },
        "candidates": d.considered.iter().map(|c| {
            let (outcome, reason) = outcome(&c.outcome);
            json!({"effect": c.effect.name(), "outcome": outcome, "reason": reason,
                   "holdout_gain": number(c.holdout_gain), "t_stat": number(c.t_stat)})
        }).collect::<Vec<_>>(),
        "preparation": {
            "rate_hz": number(d.rate_hz),
            "cutoff_hz": d.cutoff_hz.map(number),
            "edge_samples": d.edge_dropped,
            "stride": d.stride,
        },
    })
}

fn outcome(o: &Outcome) -> (&'static str, Option<&str>) {
    match o {
        Outcome::Accepted => ("accepted", None),
        Outcome::Rejected(why) => ("rejected", Some(why)),
        Outcome::NotIdentifiable(why) => ("not_identifiable", Some(why)),
    }
}

fn format_params(params: &[(String, f64)]) -> String {
    params
        .iter()
        .map(|(k, v)| format!("{k} {v:.6}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn text(args: &DiagnoseArgs, spec: &Spec, d: &Diagnosis) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} in {}: {} samples fitted, {} held out ({})",
        spec.target,
        args.data.display(),
        d.fit_samples,
        d.holdout_samples,
        match &args.validate {
            Some(v) => format!("from {}", v.display()),
            None => format!("the last {:.0} %", 100.0 * spec.holdout_fraction),
        }
    );
    let names = |e: &[Effect]| e.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ");
    let _ = writeln!(out, "declared: {}", names(&d.declared));
    for (e, why) in &d.declared_dropped {
        let _ = writeln!(out, "  dropped {e}: {why}");
    }
    let _ = writeln!(
        out,
        "before: RMSE {:.6}, MAE {:.6}, NRMSE {:.2} %",
        d.before.rmse,
        d.before.mae,
        100.0 * d.before.nrmse
    );
    if d.found.is_empty() {
        let _ = writeln!(out, "found: nothing");
    }
    for f in &d.found {
        let _ = writeln!(
            out,
            "found {}: {} (t {:.1}, held-out RMSE -{:.1} %)",
            f.effect,
            format_params(&f.params),
            f.t_stat,
            100.0 * f.holdout_gain
        );
    }
    let _ = writeln!(
        out,
        "after: RMSE {:.6}, MAE {:.6}, NRMSE {:.2} %",
        d.after.rmse,
        d.after.mae,
        100.0 * d.after.nrmse
    );
    for (e, p) in &d.after_params {
        let _ = writeln!(out, "  {e}: {}", format_params(p));
    }
    let depends: Vec<String> = d
        .residual_after
        .depends_on
        .iter()
        .map(|(v, share)| format!("{} ({:.0} %)", v.name(), 100.0 * share))
        .collect();
    let _ = writeln!(
        out,
        "residual: {} (Ljung-Box p {:.3} over {} lags, every {} samples; RMSE {:.2} x the \
         noise floor {:.6}){}",
        d.verdict.name(),
        d.residual_after.ljung_box_p,
        d.residual_after.lags,
        d.residual_after.step,
        d.after.rmse / d.noise_floor,
        d.noise_floor,
        if depends.is_empty() {
            String::new()
        } else {
            format!("; depends on {}", depends.join(", "))
        }
    );
    out.trim_end().to_string()
}

fn report(
    dir: &std::path::Path,
    args: &DiagnoseArgs,
    spec: &Spec,
    joint: usize,
    d: &Diagnosis,
) -> Result<(), CtlError> {
    let declared: Vec<String> = d.declared.iter().map(|e| e.name().to_string()).collect();
    let found: Vec<FoundEffectLine> = d
        .found
        .iter()
        .map(|f| FoundEffectLine {
            effect: f.effect.name().to_string(),
            params: f.params.clone(),
            t_stat: f.t_stat,
            holdout_gain: f.holdout_gain,
        })
        .collect();
    let rejected_lines: Vec<String> = d
        .considered
        .iter()
        .filter_map(|c| match &c.outcome {
            Outcome::Rejected(why) | Outcome::NotIdentifiable(why) => {
                Some(format!("{}: {why}", c.effect))
            }
            _ => None,
        })
        .chain(
            d.declared_dropped
                .iter()
                .map(|(e, why)| format!("{e} (declared): {why}")),
        )
        .collect();
    let depends: Vec<String> = d
        .residual_after
        .depends_on
        .iter()
        .map(|(v, _)| v.name().to_string())
        .collect();
    let after_label = if d.found.is_empty() {
        "declared (nothing found)".to_string()
    } else {
        format!(
            "declared + {}",
            d.found
                .iter()
                .map(|f| f.effect.name())
                .collect::<Vec<_>>()
                .join(" + ")
        )
    };
    let data_file = args.data.display().to_string();
    let tested = d.residual_after.tested.max(1) as f64;
    let input = ReportInput {
        target: &spec.target,
        target_unit: data::si_unit(&spec.target),
        t_s: &d.series.t_s,
        position: &d.series.q,
        position_unit: data::si_unit(&spec.q[joint]),
        velocity: &d.series.dq,
        measured: &d.series.measured,
        before: ReportSeries {
            label: "declared",
            predicted: &d.series.before,
        },
        after: ReportSeries {
            label: &after_label,
            predicted: &d.series.after,
        },
        holdout_from: d.series.holdout_from,
        acf_lag_s: (d.residual_after.step * d.stride) as f64 / d.rate_hz,
        acf_before: &d.residual_before.autocorrelation,
        acf_after: &d.residual_after.autocorrelation,
        acf_band: 1.96 / tested.sqrt(),
        summary: ReportSummary {
            data_file: &data_file,
            spec_file: &spec.file,
            declared: &declared,
            found: &found,
            rejected: &rejected_lines,
            before_rmse: d.before.rmse,
            before_nrmse: d.before.nrmse,
            after_rmse: d.after.rmse,
            after_nrmse: d.after.nrmse,
            verdict: d.verdict.name(),
            ljung_box_p: d.residual_after.ljung_box_p,
            depends_on: &depends,
        },
    };
    write_report(dir, &input).map(|_| ())
}

//! `summary.md`: the diagnosis in words, for a person who opens the report directory first
//! and the plots second.

use std::fmt::Write as _;

use super::{PLOTS, ReportInput};

/// The markdown text of `summary.md`.
pub(super) fn markdown(input: &ReportInput) -> String {
    let s = &input.summary;
    let unit = if input.target_unit.is_empty() {
        String::new()
    } else {
        format!(" ({})", input.target_unit)
    };
    let n = input.t_s.len();
    let held = n - input.holdout_from;
    let mut md = String::new();
    // Writing to a String cannot fail: the results are ignored.
    let _ = writeln!(md, "# Residual diagnosis of {}\n", input.target);
    let _ = writeln!(md, "- data: `{}`", s.data_file);
    let _ = writeln!(md, "- model spec: `{}`", s.spec_file);
    let _ = write!(
        md,
        "- samples: {n}, of which the last {held} are held out (from sample {}",
        input.holdout_from
    );
    match input.t_s.get(input.holdout_from).filter(|t| t.is_finite()) {
        Some(t) => {
            let _ = writeln!(md, ", t = {} s)", num(*t));
        }
        None => md.push_str(")\n"),
    }

    md.push_str("\n## Declared effects\n\n");
    list(&mut md, s.declared);

    md.push_str("\n## Found effects\n\n");
    if s.found.is_empty() {
        md.push_str("None: no candidate was accepted.\n");
    } else {
        md.push_str("| effect | parameters | t-stat | held-out gain |\n");
        md.push_str("| --- | --- | --- | --- |\n");
        for e in s.found {
            let params: Vec<String> = e
                .params
                .iter()
                .map(|(name, value)| format!("{name} = {}", num(*value)))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} % |",
                cell(&e.effect),
                cell(&params.join(", ")),
                num(e.t_stat),
                num(e.holdout_gain * 100.0)
            );
        }
    }

    md.push_str("\n## Rejected candidates\n\n");
    list(&mut md, s.rejected);

    md.push_str("\n## Fit on the held-out samples\n\n");
    let _ = writeln!(md, "| model | RMSE{unit} | NRMSE |");
    md.push_str("| --- | --- | --- |\n");
    for (name, label, rmse, nrmse) in [
        ("before", input.before.label, s.before_rmse, s.before_nrmse),
        ("after", input.after.label, s.after_rmse, s.after_nrmse),
    ] {
        let _ = writeln!(
            md,
            "| {name}: {} | {} | {} % |",
            cell(label),
            num(rmse),
            num(nrmse * 100.0)
        );
    }

    md.push_str("\n## Verdict\n\n");
    let _ = writeln!(
        md,
        "**{}** (Ljung-Box p = {} on the held-out residual after)\n",
        s.verdict,
        num(s.ljung_box_p)
    );
    if s.depends_on.is_empty() {
        md.push_str("Depends on: nothing listed.\n");
    } else {
        md.push_str("Depends on:\n\n");
        list(&mut md, s.depends_on);
    }

    md.push_str("\n## Plots\n\n");
    for (file, caption) in PLOTS {
        let _ = writeln!(md, "![{caption}]({file})\n");
    }
    md
}

/// A bulleted list, or "None." for no line.
fn list(md: &mut String, lines: &[String]) {
    if lines.is_empty() {
        md.push_str("None.\n");
    }
    for line in lines {
        let _ = writeln!(md, "- {line}");
    }
}

/// A table cell: a `|` would end it early.
fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// Four significant digits, trailing zeros dropped; exponent form outside 1e-3..1e6.
pub(super) fn num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    if (-3..6).contains(&magnitude) {
        let decimals = (3 - magnitude).max(0) as usize;
        trim_zeros(&format!("{v:.decimals$}")).to_string()
    } else {
        let text = format!("{v:.3e}");
        match text.split_once('e') {
            Some((mantissa, exponent)) => format!("{}e{exponent}", trim_zeros(mantissa)),
            None => text,
        }
    }
}

/// `1.2500` -> `1.25`, `3.000` -> `3`; integers unchanged.
fn trim_zeros(text: &str) -> &str {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_four_significant_digits() {
        assert_eq!(num(0.35), "0.35");
        assert_eq!(num(12.345_67), "12.35");
        assert_eq!(num(-1234.56), "-1235");
        assert_eq!(num(100.0), "100");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(2.5e-7), "2.5e-7");
        assert_eq!(num(1.0e9), "1e9");
        assert_eq!(num(f64::NAN), "NaN");
    }

    #[test]
    fn a_bar_in_a_name_does_not_split_the_table_cell() {
        assert_eq!(cell("a|b"), "a\\|b");
    }
}

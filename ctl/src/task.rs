//! `exoctl task circle`: the hand's spatial circle of `000_e3691d2c67c97e6f.txt` sec. IV-D as a
//! joint reference table, planned offline through the rig's inverse kinematics
//! (`exo_control::task_space`).
//!
//! The CSV has `t_s`, one `<joint>_deg` column per joint (what `exoctl traj csv:file=FILE`,
//! `exod --traj csv:file=FILE` and `exoctl sim run` play) and the Cartesian reference
//! `x_d_mm, y_d_mm, z_d_mm` of each row, which the players ignore and eq. (11) needs.
//! Here --rig names a rig FILE, as for `exoctl sim run`.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use exo_control::task_space::{ArmKinematics, Circle, TaskError, TaskSampling, TaskTrajectory};
use exo_rig::{MAX_JOINTS, Rig};

use crate::args::parse_finite;
use crate::error::CtlError;

/// `exoctl task` subcommands.
#[derive(Debug, Subcommand)]
pub enum TaskAction {
    /// Write a circle of the hand (a tool point on the last link) as a joint reference table:
    /// a half-cosine ramp in joint space from the start pose to the circle's first point,
    /// then the circle, one row per control period, each row solved by the inverse
    /// kinematics. Refused, with the time and position of the first bad point, when any
    /// point is out of reach inside the joint limits. Positions are in the rig's base frame
    /// ([sim.chain]). Play the file with `exoctl traj csv:file=FILE`.
    Circle(CircleArgs),
}

/// `exoctl task circle` arguments.
#[derive(Debug, Clone, PartialEq, Args)]
pub struct CircleArgs {
    /// Override a rig-file value, validated like the file (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Centre of the circle in the base frame, mm.
    #[arg(long = "centre-mm", value_name = "X,Y,Z", value_parser = parse_xyz,
          allow_hyphen_values = true)]
    pub centre_mm: [f64; 3],
    /// Radius, mm (> 0).
    #[arg(long = "radius-mm", value_name = "R", value_parser = parse_finite,
          allow_negative_numbers = true)]
    pub radius_mm: f64,
    /// Normal of the circle's plane (any length but zero); the hand turns counterclockwise
    /// seen from its tip.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_xyz, allow_hyphen_values = true)]
    pub normal: [f64; 3],
    /// Time for one turn, s (> 0).
    #[arg(long = "period-s", value_name = "T", value_parser = parse_finite,
          allow_negative_numbers = true)]
    pub period_s: f64,
    /// Number of turns (> 0).
    #[arg(long, value_name = "N", value_parser = parse_finite, allow_negative_numbers = true)]
    pub periods: f64,
    /// Where on the circle to start, deg: 0 is the point along the base axis least aligned
    /// with the normal.
    #[arg(long = "phase-deg", value_name = "DEG", default_value_t = 0.0,
          value_parser = parse_finite, allow_negative_numbers = true)]
    pub phase_deg: f64,
    /// Tool point (the hand) in the last link's frame, mm.
    #[arg(long = "tool-mm", value_name = "X,Y,Z", value_parser = parse_xyz,
          allow_hyphen_values = true)]
    pub tool_mm: [f64; 3],
    /// The arm's pose when the table starts, one angle per joint, deg (default: the rig
    /// file's [sim] start_deg). Give the present pose (exoctl status) for a real rig.
    #[arg(long = "start-deg", value_name = "Q1,Q2,...", value_parser = parse_angles,
          allow_hyphen_values = true)]
    pub start_deg: Option<JointAngles>,
    /// Length of the ramp from the start pose to the circle, s.
    #[arg(long = "ramp-s", value_name = "S", default_value_t = 5.0,
          value_parser = parse_finite, allow_negative_numbers = true)]
    pub ramp_s: f64,
    /// CSV file to write (replaced if it exists).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

/// Joint angles given on the command line, deg.
#[derive(Debug, Clone, PartialEq)]
pub struct JointAngles(pub Vec<f64>);

/// Parses `X,Y,Z`: three finite numbers.
///
/// # Errors
/// A message for clap.
pub fn parse_xyz(text: &str) -> Result<[f64; 3], String> {
    let values = parse_numbers(text)?;
    <[f64; 3]>::try_from(values.as_slice())
        .map_err(|_| format!("expected three numbers X,Y,Z (got '{text}')"))
}

/// Parses `Q1,Q2,...`: one finite number per joint.
///
/// # Errors
/// A message for clap.
pub fn parse_angles(text: &str) -> Result<JointAngles, String> {
    let values = parse_numbers(text)?;
    if values.is_empty() || values.len() > MAX_JOINTS {
        return Err(format!(
            "expected 1 to {MAX_JOINTS} comma-separated angles (got '{text}')"
        ));
    }
    Ok(JointAngles(values))
}

fn parse_numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(',')
        .map(|item| match item.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "'{}' is not a finite number (in '{text}')",
                item.trim()
            )),
        })
        .collect()
}

/// Runs `action` on the rig file `rig_file`; returns the summary to print.
///
/// # Errors
/// [`CtlError::BadArgument`] naming the argument at fault; [`CtlError::Rejected`] for a
/// refused rig file, a rig without a chain, or a circle the arm cannot follow;
/// [`CtlError::File`] when the CSV cannot be written.
pub fn run(rig_file: Option<String>, action: &TaskAction) -> Result<String, CtlError> {
    let TaskAction::Circle(args) = action;
    let Some(rig_file) = rig_file else {
        return Err(CtlError::Rejected {
            message: "exoctl task circle needs --rig FILE (a rig file)".into(),
        });
    };
    let rig_file = PathBuf::from(rig_file);
    let rejected = |message: String| CtlError::Rejected { message };
    let rig = Rig::load(&rig_file, &args.overrides)
        .map_err(|errors| rejected(errors.report("exoctl task circle", &rig_file)))?;
    let (circle, sampling) = circle_and_sampling(args, &rig)?;
    let tool_m = args.tool_mm.map(|v| v * 1e-3);
    let arm = ArmKinematics::from_rig(&rig, tool_m)
        .map_err(|e| rejected(format!("exoctl task circle: {e}")))?;
    let task = circle.plan(&arm, &sampling).map_err(|e| match e {
        TaskError::BadParameter { what, reason } => bad_argument(what, reason, args),
        other => rejected(format!(
            "exoctl task circle: {other}; nothing written (choose a smaller --radius-mm or \
             another --centre-mm)"
        )),
    })?;

    write_csv(&args.out, &rig, &task)?;
    Ok(summary(args, &rig, &sampling, &task))
}

/// The circle and its sampling from the arguments, each checked with the argument's name.
fn circle_and_sampling(args: &CircleArgs, rig: &Rig) -> Result<(Circle, TaskSampling), CtlError> {
    let positive = |what: &'static str, value: f64| {
        if value > 0.0 {
            Ok(value)
        } else {
            Err(CtlError::BadArgument {
                what,
                value: value.to_string(),
                reason: "must be positive",
            })
        }
    };
    let circle = Circle {
        centre_m: args.centre_mm.map(|v| v * 1e-3),
        radius_m: positive("--radius-mm", args.radius_mm)? * 1e-3,
        normal: args.normal,
        period_s: positive("--period-s", args.period_s)?,
        periods: positive("--periods", args.periods)?,
        phase_rad: args.phase_deg.to_radians(),
    };
    if args.normal.iter().all(|v| *v == 0.0) {
        return Err(CtlError::BadArgument {
            what: "--normal",
            value: "0,0,0".into(),
            reason: "must not be the zero vector",
        });
    }
    let mut sampling = TaskSampling::for_rig(rig, positive("--ramp-s", args.ramp_s)?);
    if let Some(JointAngles(start_deg)) = &args.start_deg {
        if start_deg.len() != rig.joints.len() {
            return Err(CtlError::BadArgument {
                what: "--start-deg",
                value: join(start_deg),
                reason: "needs exactly one angle per joint of the rig",
            });
        }
        for (slot, q) in sampling.start_rad.iter_mut().zip(start_deg) {
            *slot = q.to_radians();
        }
    }
    Ok((circle, sampling))
}

/// [`CtlError::BadArgument`] for a parameter the planner refused.
fn bad_argument(what: &'static str, reason: &'static str, args: &CircleArgs) -> CtlError {
    let (what, value) = match what {
        "centre" => ("--centre-mm", join(&args.centre_mm)),
        "radius" => ("--radius-mm", args.radius_mm.to_string()),
        "normal" => ("--normal", join(&args.normal)),
        "period" => ("--period-s", args.period_s.to_string()),
        "periods" => ("--periods", args.periods.to_string()),
        "phase" => ("--phase-deg", args.phase_deg.to_string()),
        "ramp" => ("--ramp-s", args.ramp_s.to_string()),
        other => (other, String::new()),
    };
    CtlError::BadArgument {
        what,
        value,
        reason,
    }
}

fn join(values: &[f64]) -> String {
    values
        .iter()
        .map(f64::to_string)
        .collect::<Vec<_>>()
        .join(",")
}

/// Writes the table: `t_s`, `<joint>_deg` per joint, `x_d_mm,y_d_mm,z_d_mm`.
fn write_csv(path: &Path, rig: &Rig, task: &TaskTrajectory) -> Result<(), CtlError> {
    let file_error = |source| CtlError::File {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(file_error)?;
    let mut out = BufWriter::new(file);
    let mut header = vec!["t_s".to_string()];
    header.extend(rig.joints.iter().map(|j| format!("{}_deg", j.name)));
    header.extend(["x_d_mm", "y_d_mm", "z_d_mm"].map(String::from));
    writeln!(out, "{}", header.join(",")).map_err(file_error)?;
    let mut line = String::new();
    for ((t, q), p) in task.t_s.iter().zip(&task.q_rad).zip(&task.p_d_m) {
        use std::fmt::Write as _;
        line.clear();
        let _ = write!(line, "{t:.6}");
        for q in &q[..task.joints] {
            let _ = write!(line, ",{:.6}", q.to_degrees());
        }
        for v in p.iter() {
            let _ = write!(line, ",{:.4}", v * 1e3);
        }
        writeln!(out, "{line}").map_err(file_error)?;
    }
    out.flush().map_err(file_error)
}

fn summary(args: &CircleArgs, rig: &Rig, sampling: &TaskSampling, task: &TaskTrajectory) -> String {
    let start: Vec<String> = sampling.start_rad[..task.joints]
        .iter()
        .map(|q| format!("{:.1}", q.to_degrees()))
        .collect();
    let first_circle_row = task.row_at(task.task_start_s);
    let ranges: Vec<String> = rig
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let (lo, hi) = task.q_rad[first_circle_row..]
                .iter()
                .fold((f64::MAX, f64::MIN), |(lo, hi), q| {
                    (lo.min(q[j]), hi.max(q[j]))
                });
            format!(
                "{} {:.1}..{:.1} deg",
                joint.name,
                lo.to_degrees(),
                hi.to_degrees()
            )
        })
        .collect();
    format!(
        "{} rows written to {}: a {:.3} s ramp from ({}) deg, then {} turns of {} s, radius {} mm \
         about ({}) mm\non the circle: {}\nplay it with: exoctl traj csv:file={}\n",
        task.t_s.len(),
        args.out.display(),
        task.task_start_s,
        start.join(", "),
        args.periods,
        args.period_s,
        args.radius_mm,
        join(&args.centre_mm),
        ranges.join(", "),
        args.out.display()
    )
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;
    use crate::cli::{Cli, Command};

    fn rig_file() -> String {
        format!(
            "{}/../config/rigs/upper-limb-pam-3dof.toml",
            env!("CARGO_MANIFEST_DIR")
        )
    }

    fn temp_csv(tag: &str) -> PathBuf {
        std::env::temp_dir().join(format!("exoctl-task-{tag}-{}.csv", std::process::id()))
    }

    /// `exoctl --rig RIG task circle ...` parsed; `extra` flag-value pairs replace the
    /// defaults of the same flag or are added.
    fn parse(out: &Path, extra: &[&str]) -> (Option<String>, TaskAction) {
        let mut flags = vec![
            ("--centre-mm", "445,105,-295"),
            ("--radius-mm", "60"),
            ("--normal", "0.8,0.7,-0.5"),
            ("--period-s", "2"),
            ("--periods", "1"),
            ("--tool-mm", "300,0,0"),
            ("--out", out.to_str().unwrap()),
        ];
        for pair in extra.chunks(2) {
            match flags.iter_mut().find(|(flag, _)| *flag == pair[0]) {
                Some(slot) => slot.1 = pair[1],
                None => flags.push((pair[0], pair[1])),
            }
        }
        let rig = rig_file();
        let mut argv = vec!["exoctl", "--rig", &rig, "task", "circle"];
        argv.extend(flags.iter().flat_map(|(flag, value)| [*flag, *value]));
        let cli = Cli::try_parse_from(argv).expect("parses");
        let Command::Task { action } = cli.command else {
            panic!("task")
        };
        (cli.rig, action)
    }

    #[test]
    fn vectors_and_angles_are_parsed_or_refused_by_name() {
        assert_eq!(parse_xyz("1,-2.5, 3"), Ok([1.0, -2.5, 3.0]));
        assert!(parse_xyz("1,2").unwrap_err().contains("three numbers"));
        assert!(
            parse_xyz("1,x,3")
                .unwrap_err()
                .contains("'x' is not a finite number")
        );
        assert!(parse_xyz("1,NaN,3").is_err());
        assert_eq!(
            parse_angles("0,-5,10"),
            Ok(JointAngles(vec![0.0, -5.0, 10.0]))
        );
        let err = Cli::try_parse_from([
            "exoctl",
            "task",
            "circle",
            "--centre-mm",
            "1,2",
            "--radius-mm",
            "1",
            "--normal",
            "1,0,0",
            "--period-s",
            "1",
            "--periods",
            "1",
            "--tool-mm",
            "0,0,0",
            "--out",
            "x.csv",
        ])
        .unwrap_err()
        .to_string();
        assert!(err.contains("--centre-mm"), "{err}");
    }

    #[test]
    fn writes_a_table_exod_plays_with_the_cartesian_reference_beside_it() {
        let out = temp_csv("ok");
        let (rig, action) = parse(&out, &["--ramp-s", "1", "--start-deg", "0,0,0"]);
        let summary = run(rig, &action).expect("written");
        assert!(summary.starts_with("3001 rows written to "), "{summary}");
        assert!(
            summary.contains("play it with: exoctl traj csv:file="),
            "{summary}"
        );

        let text = std::fs::read_to_string(&out).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("t_s,shoulder_abduction_deg,shoulder_flexion_deg,elbow_deg,x_d_mm,y_d_mm,z_d_mm")
        );
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 3001);
        assert_eq!(rows[0][..4], [0.0; 4], "starts at the given pose, t = 0");
        // From 1 s on, x_d is on the 60 mm circle about the centre.
        for row in &rows[1000..] {
            let d = [row[4] - 445.0, row[5] - 105.0, row[6] + 295.0];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((r - 60.0).abs() < 1e-3, "{row:?}: {r} mm");
        }

        // exod's own reader takes it (the x_d columns are ignored) and plays the angles.
        let rig = Rig::load(Path::new(&rig_file()), &[]).unwrap();
        let table = exo_daemon::plan::table_from_csv(&out, &rig).expect("a playable table");
        assert!((table.duration_s() - 3.0).abs() < 1e-9);
        assert!((0..3).all(|j| table.drives(j)));
        let mid = &rows[2000];
        for j in 0..3 {
            let q = table.sample(j, 2.0).q_rad.to_degrees();
            assert!(
                (q - mid[j + 1]).abs() < 1e-9,
                "joint {j}: {q} vs {}",
                mid[j + 1]
            );
        }
        std::fs::remove_file(&out).unwrap();
    }

    #[test]
    fn refusals_name_the_argument_or_the_point() {
        let out = temp_csv("bad");
        let (rig, action) = parse(&out, &["--radius-mm", "-5"]);
        let err = run(rig, &action).unwrap_err();
        assert_eq!(err.to_string(), "--radius-mm: must be positive (got '-5')");
        assert_eq!(err.exit_code(), crate::error::exit::USAGE);

        let (rig, action) = parse(&out, &["--start-deg", "0,0"]);
        let err = run(rig, &action).unwrap_err().to_string();
        assert!(
            err.starts_with("--start-deg: needs exactly one angle per joint"),
            "{err}"
        );

        let (rig, action) = parse(&out, &["--normal", "0,0,0"]);
        let err = run(rig, &action).unwrap_err().to_string();
        assert!(
            err.starts_with("--normal: must not be the zero vector"),
            "{err}"
        );

        // A 250 mm circle leaves the arm's reach: refused with the first point out of it.
        let (rig, action) = parse(&out, &["--radius-mm", "250"]);
        let err = run(rig, &action).unwrap_err().to_string();
        assert!(
            err.starts_with("exoctl task circle: the point at t = "),
            "{err}"
        );
        assert!(err.contains("is out of reach"), "{err}");
        assert!(!out.exists(), "nothing written");

        let (_, action) = parse(&out, &[]);
        let err = run(None, &action).unwrap_err().to_string();
        assert!(err.contains("needs --rig FILE"), "{err}");

        let elbow = format!(
            "{}/../config/rigs/virtual-elbow.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let err = run(Some(elbow), &action).unwrap_err().to_string();
        assert!(err.contains("has no [sim.chain]"), "{err}");
    }
}

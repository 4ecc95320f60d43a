//! The support error of a weight-support law as a diagnosis, and the feed-forward terms of
//! 003_52d394c4a6614df2.txt sec. 2.2 taken from it: FFTF (eq. 10), a line in the support
//! the weight model asks, learnt on BC runs, and FFCM (eq. 11), a line in the angle, learnt
//! on FFTF runs.
//!
//! - The target is the support the robot gave: the cuff sensor's torque on the joint with its
//!   sign turned.
//! - The held model is the support the law asked, `alpha l m_eq g sin(q + offset + phi) /
//!   cos(phi)` (003 eq. 3 and 7). With the angle from the horizontal, `q_h = q + offset -
//!   90 deg`, it is `G cos(q_h + phi) / cos(phi)`, `G = alpha l m_eq g`: the library's
//!   `gravity` and `misalignment`, held.
//! - The search runs with [`SearchSettings::held_is_setpoint`]: the residual is the loop's
//!   error, and its terms have no physical sign.
//!
//! Two diagnoses are made. The first is of the error as recorded: what it depends on. The
//! second declares 003's term (`gain` and `offset` for FFTF, `spring` and `offset` for
//! FFCM), fitted on the fit part. Its `before` is the held-out error with the term, and its
//! search says what the term leaves. The line to add to the command is the fitted one with
//! its sign turned: the law adds what the support fell short by.

use exo_rig::WeightSupport;

use super::{Diagnosis, DiagnosisError, DiagnosisSpec, Effect, Preparation, Record};
use super::{SearchSettings, diagnose};

/// Which of 003's feed-forward terms to learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupportTerm {
    /// FFTF (eq. 10): a line in the asked support, `K_FF,tau tau_w + tau_FF,tau0`.
    Theoretical,
    /// FFCM (eq. 11): a line in the angle, `K_FF,q q + tau_FF,q0`.
    Angle,
}

/// The support a weight-support law asked while the run was recorded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportSetpoint {
    /// `l m_eq g`, the weight model's moment at full support, N m.
    pub moment_nm: f64,
    /// `phi`, the misalignment of the person's joint, rad.
    pub misalignment_rad: f64,
    /// The segment's angle from the downward vertical at `q = 0`, rad.
    pub angle_offset_rad: f64,
    /// The compensation level `alpha` of the run (eq. 7), in (0, 1].
    pub alpha: f64,
}

/// One recorded run under a weight-support law, every row enabled under it.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportRun {
    /// Name for messages (the file).
    pub name: String,
    /// Time, s, uniform.
    pub t_s: Vec<f64>,
    /// Joint angle, rad.
    pub q_rad: Vec<f64>,
    /// The support the robot gave, N m in `+q` on the person.
    pub support_nm: Vec<f64>,
}

/// What the diagnosis of a run gives.
#[derive(Debug, Clone)]
pub struct SupportDiagnosis {
    /// The error as recorded: its held-out size in `before`, what the search found in it.
    pub as_recorded: Diagnosis,
    /// With the term declared: the held-out error with it in `before`, what is left after it.
    pub with_term: Diagnosis,
    /// The line to add to the command, in the rig file's units at full support: `K_FF,tau`
    /// (a ratio, multiplying the asked support, which holds `alpha`) or `K_FF,q` (N m/rad).
    pub slope: f64,
    /// Its intercept at full support, N m (the law multiplies it by `alpha`).
    pub intercept_nm: f64,
}

impl SupportSetpoint {
    /// What the weight model `ws` asks through a cuff of lever `lever_m` under gravity
    /// `gravity_m_s2`, at its `alpha`.
    pub fn of(ws: &WeightSupport, lever_m: f64, gravity_m_s2: f64) -> SupportSetpoint {
        SupportSetpoint {
            moment_nm: ws.moment_nm(lever_m, gravity_m_s2),
            misalignment_rad: ws.misalignment_rad,
            angle_offset_rad: ws.angle_offset_rad,
            alpha: ws.alpha,
        }
    }

    /// What turns the joint's angle into the segment's angle from the horizontal, `q_h = q
    /// + offset - 90 deg`, the angle of the library's `gravity` and `spring` columns, rad.
    fn horizontal_offset_rad(&self) -> f64 {
        self.angle_offset_rad - std::f64::consts::FRAC_PI_2
    }
}

impl SupportRun {
    fn record(&self, setpoint: &SupportSetpoint) -> Record {
        let to_horizontal = setpoint.horizontal_offset_rad();
        Record {
            name: self.name.clone(),
            t_s: self.t_s.clone(),
            target: self.support_nm.clone(),
            q: vec![self.q_rad.iter().map(|q| q + to_horizontal).collect()],
            dq: None,
            ddq: None,
        }
    }
}

/// Diagnoses the support error of `fit` (held out: its end, or `validate`) and learns `term`.
///
/// # Errors
/// [`DiagnosisError::Spec`] for an `alpha` outside (0, 1] (nothing asked, nothing to learn
/// from) and a term the run cannot identify (e.g. an angle line on a run that hardly
/// moves); what [`diagnose`] refuses.
pub fn diagnose_support(
    setpoint: &SupportSetpoint,
    term: SupportTerm,
    fit: &SupportRun,
    validate: Option<&SupportRun>,
    preparation: Preparation,
    search: SearchSettings,
) -> Result<SupportDiagnosis, DiagnosisError> {
    let alpha = setpoint.alpha;
    if !(alpha > 0.0 && alpha <= 1.0) {
        return Err(DiagnosisError::Spec(format!(
            "alpha {alpha}: the run must be recorded with some support, 0 < alpha <= 1"
        )));
    }
    let g = alpha * setpoint.moment_nm;
    let held = vec![
        (Effect::Gravity, vec![g]),
        (
            Effect::Misalignment,
            vec![-g * setpoint.misalignment_rad.tan()],
        ),
    ];
    let spec = |declared: Vec<Effect>| DiagnosisSpec {
        declared,
        fixed: held.clone(),
        chain: None,
        joint: 0,
        preparation,
        search: SearchSettings {
            held_is_setpoint: true,
            ..search
        },
    };
    let fit_record = fit.record(setpoint);
    let validate_record = validate.map(|v| v.record(setpoint));
    let run = |declared| diagnose(&spec(declared), &fit_record, validate_record.as_ref());
    let as_recorded = run(vec![Effect::Gravity, Effect::Misalignment])?;
    let line = match term {
        SupportTerm::Theoretical => Effect::Gain,
        SupportTerm::Angle => Effect::Spring,
    };
    let with_term = run(vec![
        Effect::Gravity,
        Effect::Misalignment,
        line,
        Effect::Offset,
    ])?;
    let coefficient = |effect: Effect| -> Result<f64, DiagnosisError> {
        let dropped = with_term
            .declared_dropped
            .iter()
            .find(|(e, _)| *e == effect);
        if let Some((_, why)) = dropped {
            return Err(DiagnosisError::Spec(format!(
                "{}: the {effect} of the {} term cannot be fitted: {why}",
                fit.name,
                match term {
                    SupportTerm::Theoretical => "theoretical",
                    SupportTerm::Angle => "angle",
                }
            )));
        }
        Ok(with_term
            .before_params
            .iter()
            .find(|(e, _)| *e == effect)
            .and_then(|(_, p)| p.first())
            .map_or(0.0, |(_, v)| *v))
    };
    // The residual (given - asked) is `c_line x + c_offset`; the law adds its negative.
    let (c_line, c_offset) = (coefficient(line)?, coefficient(Effect::Offset)?);
    let (slope, intercept_nm) = match term {
        SupportTerm::Theoretical => (-c_line, -c_offset / alpha),
        SupportTerm::Angle => {
            // The spring's column is the angle from the horizontal.
            let to_horizontal = setpoint.horizontal_offset_rad();
            (
                -c_line / alpha,
                -(c_offset + c_line * to_horizontal) / alpha,
            )
        }
    };
    Ok(SupportDiagnosis {
        as_recorded,
        with_term,
        slope,
        intercept_nm,
    })
}

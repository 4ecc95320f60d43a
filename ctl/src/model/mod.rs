//! `exoctl model ...`: models fitted on recorded runs, printed as the rig-file lines that
//! use them. Here --rig names a rig FILE.

mod diagnose;
mod excite;
mod identify;
mod recording;
mod report;
mod torque_net;
mod weight;

use std::path::PathBuf;

use clap::Subcommand;
use exo_rig::Rig;

pub use diagnose::DiagnoseArgs;
pub use excite::ExciteArgs;
pub use identify::IdentifyArgs;
pub use torque_net::TorqueNetArgs;
pub use weight::WeightArgs;

use crate::error::CtlError;

/// `exoctl model` subcommands.
#[derive(Debug, Subcommand)]
pub enum ModelAction {
    /// Train the joint-torque networks of impedance-aan (002 sec. 3.2) on recorded runs in
    /// free motion (Levenberg-Marquardt). Prints each joint's [joints.impedance.torque_net]
    /// with the fit on the runs and on --validate.
    TorqueNet(TorqueNetArgs),
    /// Fit a declared model to measured data, test its held-out residual, name the effects
    /// it lacks from a library (inertia, gravity, friction, misalignment, delay ...), refit
    /// and report the error before and after (003 sec. 2.2). With --spec, --rig is not
    /// used: the spec names its rig or model file. With --support, the support error of a
    /// weight-support run of the --rig FILE, and the feed-forward lines it teaches: FFTF's
    /// on a BC run, FFCM's on an FFTF run.
    Diagnose(DiagnoseArgs),
    /// Design an excitation trajectory for rigid-body identification (001 sec. 2.2.3): a
    /// Fourier series per joint within the limits, of small condition number. Writes the
    /// table `exoctl traj csv:file=FILE` plays.
    Excite(ExciteArgs),
    /// Identify the rigid-body base parameters and joint friction from recorded runs on an
    /// excitation (001 sec. 2.2.4, weighted least squares); --validate predicts another run.
    Identify(IdentifyArgs),
    /// Identify the person's weight model on static postures (003 eq. 5: m_eq and the
    /// misalignment angle, by Levenberg-Marquardt) and print the [joints.weight_support]
    /// lines, with the fit without the angle beside it.
    Weight(WeightArgs),
}

impl ModelAction {
    fn name(&self) -> &'static str {
        match self {
            ModelAction::TorqueNet(_) => "exoctl model torque-net",
            ModelAction::Diagnose(_) => "exoctl model diagnose",
            ModelAction::Excite(_) => "exoctl model excite",
            ModelAction::Identify(_) => "exoctl model identify",
            ModelAction::Weight(_) => "exoctl model weight",
        }
    }

    fn overrides(&self) -> &[String] {
        match self {
            ModelAction::TorqueNet(args) => &args.overrides,
            ModelAction::Diagnose(_) => &[],
            ModelAction::Excite(args) => &args.overrides,
            ModelAction::Identify(args) => &args.overrides,
            ModelAction::Weight(args) => &args.overrides,
        }
    }
}

pub(crate) fn rejected(message: String) -> CtlError {
    CtlError::Rejected { message }
}

/// `--joint NAME`, or none given.
pub(crate) struct JointChoice<'a>(pub Option<&'a str>);

impl JointChoice<'_> {
    /// The joint's index; with no name, the rig's only joint.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] for an unknown name, or no name on a rig of several joints.
    pub fn index(&self, rig: &Rig) -> Result<usize, CtlError> {
        match self.0 {
            Some(name) => rig
                .joint_index(name)
                .ok_or_else(|| rejected(format!("--joint {name}: no such joint in the rig file"))),
            None if rig.joints.len() == 1 => Ok(0),
            None => Err(rejected(
                "--joint: the rig has several joints; name one".into(),
            )),
        }
    }
}

/// Runs an `exoctl model` subcommand on the rig file `rig_file`.
///
/// # Errors
/// A missing or rejected rig file, and what the subcommand refuses.
pub fn run(rig_file: Option<String>, action: &ModelAction) -> Result<String, CtlError> {
    if let ModelAction::Diagnose(args) = action {
        return diagnose::run(rig_file.as_deref(), args);
    }
    let name = action.name();
    let rig_file = PathBuf::from(
        rig_file.ok_or_else(|| rejected(format!("{name} needs --rig FILE (a rig file)")))?,
    );
    let rig = Rig::load(&rig_file, action.overrides())
        .map_err(|errors| rejected(errors.report(name, &rig_file)))?;
    match action {
        ModelAction::TorqueNet(args) => torque_net::run(&rig, args),
        ModelAction::Diagnose(args) => diagnose::run(rig_file.to_str(), args),
        ModelAction::Excite(args) => excite::run(&rig, args),
        ModelAction::Identify(args) => identify::run(&rig, args),
        ModelAction::Weight(args) => weight::run(&rig, args),
    }
}

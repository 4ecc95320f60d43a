//! exod's description of its rig: the JSON text of the reply to `CommandKind::Describe`.
//!
//! ```text
//! {"rig":"virtual-elbow","period_us":1000.0,"laws":["pid"],
//!  "joints":[{"name":"elbow","actuator":"pam_valve","min_deg":0.0,"max_deg":90.0,
//!              "cuff_sensor":false,"load_cells":false}],
//!  "supervisor_required":false}
//! ```
//!
//! Unknown keys are ignored, so a newer exod can add some without breaking this exoctl.

use serde::{Deserialize, Serialize};

use crate::error::CtlError;

/// The rig as exod runs it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Describe {
    /// Rig name from the rig file.
    pub rig: String,
    /// Control period, µs (1000 at 1 kHz); finite and > 0.
    pub period_us: f64,
    /// Control laws exod offers, in `LawKind::ALL` order.
    pub laws: Vec<String>,
    /// Joints in rig order, the order of `StateSample::joints`.
    pub joints: Vec<DescribedJoint>,
    /// Whether exod stops the rig when the supervisor's heartbeat stops.
    pub supervisor_required: bool,
}

/// One joint of [`Describe`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DescribedJoint {
    /// Joint name, unique in the rig.
    pub name: String,
    /// What drives it; decides the unit of `effort_command`.
    pub actuator: ActuatorKind,
    /// Lower position limit, deg (joint side).
    #[serde(default)]
    pub min_deg: Option<f64>,
    /// Upper position limit, deg (joint side).
    #[serde(default)]
    pub max_deg: Option<f64>,
    /// Whether the joint has a force sensor at the cuff (`interaction_nm` means something).
    #[serde(default)]
    pub cuff_sensor: bool,
    /// Whether the joint's muscles pull on load cells (`muscle_force_n` means something).
    #[serde(default)]
    pub load_cells: bool,
}

/// The actuator families of `exo_rig::Actuator`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActuatorKind {
    /// Proportional pressure valve feeding a pneumatic muscle; effort in Pa.
    PamValve,
    /// Torque-controlled drive; effort in N m.
    TorqueDrive,
    /// Antagonistic pair of muscles on two valves; effort is the pressure difference, Pa.
    PamPair,
}

impl ActuatorKind {
    /// The unit exoctl shows efforts in: `MPa` for a valve, `N m` for a drive.
    pub fn effort_unit(self) -> &'static str {
        match self {
            ActuatorKind::PamValve | ActuatorKind::PamPair => "MPa",
            ActuatorKind::TorqueDrive => "N m",
        }
    }

    /// An effort as sent in a sample (Pa or N m), in [`ActuatorKind::effort_unit`].
    pub fn effort_in_unit(self, effort_si: f64) -> f64 {
        match self {
            ActuatorKind::PamValve | ActuatorKind::PamPair => effort_si / 1e6,
            ActuatorKind::TorqueDrive => effort_si,
        }
    }
}

impl Describe {
    /// Parses the reply text.
    ///
    /// # Errors
    /// [`CtlError::BadDescribe`] for invalid JSON, missing keys or a period that is not a
    /// finite positive number.
    pub fn parse(text: &str) -> Result<Describe, CtlError> {
        let describe: Describe = serde_json::from_str(text).map_err(|e| CtlError::BadDescribe {
            detail: e.to_string(),
        })?;
        // NOTE: written as "inside the range" so that a NaN period fails too.
        if !(describe.period_us.is_finite() && describe.period_us > 0.0) {
            return Err(CtlError::BadDescribe {
                detail: format!("period_us must be > 0 (got {})", describe.period_us),
            });
        }
        Ok(describe)
    }

    /// Name of joint `index`, or `joint<index>` when exod's description has no such joint.
    pub fn joint_name(&self, index: usize) -> String {
        self.joints
            .get(index)
            .map_or_else(|| format!("joint{index}"), |j| j.name.clone())
    }

    /// Checks that a sample carries exactly the described joints.
    ///
    /// # Errors
    /// [`CtlError::JointCountMismatch`].
    pub fn check_joint_count(&self, sample_joints: usize) -> Result<(), CtlError> {
        if sample_joints == self.joints.len() {
            Ok(())
        } else {
            Err(CtlError::JointCountMismatch {
                described: self.joints.len(),
                sampled: sample_joints,
            })
        }
    }

    /// Cycles in `duration_ns` at this rig's period, rounded to the nearest.
    pub fn cycles_in(&self, duration_ns: u64) -> u64 {
        (duration_ns as f64 / (self.period_us * 1e3)).round() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ELBOW: &str = r#"{"rig":"virtual-elbow","period_us":1000.0,"laws":["pid"],
        "joints":[{"name":"elbow","actuator":"pam_valve","min_deg":0.0,"max_deg":90.0},
                  {"name":"wrist","actuator":"torque_drive"}],
        "supervisor_required":true,"future_key":[1,2]}"#;

    #[test]
    fn parses_exods_shape_and_ignores_unknown_keys() {
        let d = Describe::parse(ELBOW).unwrap();
        assert_eq!(d.rig, "virtual-elbow");
        assert_eq!(d.period_us, 1000.0);
        assert_eq!(d.laws, ["pid"]);
        assert_eq!(d.joints[0].actuator, ActuatorKind::PamValve);
        assert_eq!(d.joints[0].max_deg, Some(90.0));
        assert_eq!(d.joints[1].actuator, ActuatorKind::TorqueDrive);
        assert_eq!(d.joints[1].min_deg, None);
        assert!(d.supervisor_required);
        assert_eq!(d.joint_name(1), "wrist");
        assert_eq!(d.joint_name(7), "joint7");
        assert_eq!(d.cycles_in(1_000_000_000), 1000);
        assert_eq!(d.cycles_in(1_500_000), 2);
    }

    #[test]
    fn rejects_bad_period_and_unknown_actuator() {
        let nan = ELBOW.replace("1000.0", "-1");
        assert!(matches!(
            Describe::parse(&nan),
            Err(CtlError::BadDescribe { detail }) if detail.contains("period_us")
        ));
        let hydraulic = ELBOW.replace("torque_drive", "hydraulic");
        assert!(matches!(
            Describe::parse(&hydraulic),
            Err(CtlError::BadDescribe { .. })
        ));
    }

    #[test]
    fn effort_units() {
        assert_eq!(ActuatorKind::PamValve.effort_in_unit(250_000.0), 0.25);
        assert_eq!(ActuatorKind::TorqueDrive.effort_in_unit(1.5), 1.5);
        assert_eq!(ActuatorKind::PamValve.effort_unit(), "MPa");
        assert_eq!(ActuatorKind::TorqueDrive.effort_unit(), "N m");
    }
}

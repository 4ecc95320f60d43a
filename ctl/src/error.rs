//! Everything that can make `exoctl` fail, and the exit code each failure maps to.
//!
//! Messages are written for the operator: every variant's `Display` is printed as it is, on
//! stderr, with nothing added (no `Debug` dump, no backtrace).

use std::io;
use std::path::PathBuf;

use exo_ipc::IpcError;

/// Exit codes, as documented in `exoctl --help` and ctl/README.md.
pub mod exit {
    /// The command did what was asked.
    pub const OK: u8 = 0;
    /// exod refused the command; the reason was printed.
    pub const REFUSED: u8 = 1;
    /// Bad command line, argument or file (nothing was sent to exod).
    pub const USAGE: u8 = 2;
    /// exod is not running for the rig (or no rig is running at all).
    pub const NOT_RUNNING: u8 = 3;
    /// IPC failure: layout mismatch, permission, no answer, lost samples.
    pub const IPC: u8 = 4;
}

/// Why a subcommand failed.
#[derive(Debug, thiserror::Error)]
pub enum CtlError {
    /// The rig's services could not be reached; the message is exo-ipc's own.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// No `--rig` given and no rig's state service exists on this machine.
    #[error("exod is not running (no rig found)")]
    NoRigRunning,
    /// No `--rig` given and more than one rig is running.
    #[error(
        "several rigs are running: {}; choose one with --rig NAME (or EXO_RIG=NAME)",
        .rigs.join(", ")
    )]
    SeveralRigs {
        /// The rigs found, sorted.
        rigs: Vec<String>,
    },
    /// A request got no reply in time.
    #[error("exod did not answer the {what} request on {service} within {timeout_ms} ms")]
    NoAnswer {
        /// Service name.
        service: String,
        /// The command asked (`describe`, `enable`, ...).
        what: &'static str,
        /// How long exoctl waited, ms.
        timeout_ms: u64,
    },
    /// exod refused the command.
    #[error("refused: {reason}")]
    Refused {
        /// exod's reason, as sent.
        reason: String,
    },
    /// A text argument does not fit in one message.
    #[error("{what} is too long for one command ({len} bytes; at most {max})")]
    TextTooLong {
        /// Which argument.
        what: &'static str,
        /// Its length, bytes.
        len: usize,
        /// [`exo_ipc::TEXT_CAPACITY`].
        max: usize,
    },
    /// An argument exoctl checks itself before sending anything.
    #[error("{what}: {reason} (got '{value}')")]
    BadArgument {
        /// Which argument.
        what: &'static str,
        /// What was given.
        value: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A rig file, law, trajectory or run length exoctl refuses itself (`sim run`).
    #[error("{message}")]
    Rejected {
        /// Every problem, in words.
        message: String,
    },
    /// A file exoctl reads or writes.
    #[error("{}: {source}", .path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// A plot of a report could not be drawn.
    #[error("{}: cannot draw the plot: {detail}", .path.display())]
    Plot {
        /// The SVG file.
        path: PathBuf,
        /// What the plotting library said.
        detail: String,
    },
    /// exod's `Describe` reply could not be understood.
    #[error("exod's rig description (Describe) is not understood by this exoctl: {detail}")]
    BadDescribe {
        /// What serde or the range check said.
        detail: String,
    },
    /// `Describe` and the state samples disagree on the joints.
    #[error(
        "exod describes {described} joints but its state samples carry {sampled}; \
         install exod and exoctl from the same build"
    )]
    JointCountMismatch {
        /// Joints in `Describe`.
        described: usize,
        /// `StateSample::joint_count`.
        sampled: usize,
    },
    /// `record` saw a sequence gap; what came before it was written.
    #[error(
        "{}: recording stopped, {lost} samples lost between sequence {after} and {next} \
         ({rows} rows written before the gap)",
        .path.display()
    )]
    LostSamples {
        /// The CSV file.
        path: PathBuf,
        /// Samples missing.
        lost: u64,
        /// Last sequence written.
        after: u64,
        /// First sequence after the gap.
        next: u64,
        /// Data rows written.
        rows: u64,
    },
    /// `record` saw the sequence go backwards: a new exod instance.
    #[error(
        "{}: recording stopped, the sequence went back from {after} to {next} (exod restarted?) \
         ({rows} rows written)",
        .path.display()
    )]
    SequenceRestarted {
        /// The CSV file.
        path: PathBuf,
        /// Last sequence written.
        after: u64,
        /// The sequence received.
        next: u64,
        /// Data rows written.
        rows: u64,
    },
    /// Writing to stdout failed (other than a closed pipe, which ends quietly).
    #[error("cannot write to standard output: {source}")]
    Stdout {
        /// What the OS said.
        source: io::Error,
    },
}

impl CtlError {
    /// The process exit code for this failure (see [`exit`]).
    pub fn exit_code(&self) -> u8 {
        match self {
            CtlError::Refused { .. } => exit::REFUSED,
            CtlError::SeveralRigs { .. }
            | CtlError::TextTooLong { .. }
            | CtlError::BadArgument { .. }
            | CtlError::Rejected { .. }
            | CtlError::File { .. }
            | CtlError::Plot { .. }
            | CtlError::Stdout { .. } => exit::USAGE,
            CtlError::NoRigRunning | CtlError::Ipc(IpcError::NotRunning { .. }) => {
                exit::NOT_RUNNING
            }
            CtlError::Ipc(_)
            | CtlError::NoAnswer { .. }
            | CtlError::BadDescribe { .. }
            | CtlError::JointCountMismatch { .. }
            | CtlError::LostSamples { .. }
            | CtlError::SequenceRestarted { .. } => exit::IPC,
        }
    }

    /// Whether this is stdout having been closed by the reader (`exoctl watch | head`).
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, CtlError::Stdout { source } if source.kind() == io::ErrorKind::BrokenPipe)
    }
}

/// `IpcError::Other` for an iceoryx2 port operation that failed after the service opened.
pub fn port_error(service: &str, doing: &str, error: impl std::fmt::Display) -> CtlError {
    CtlError::Ipc(IpcError::Other {
        service: service.to_string(),
        detail: format!("{doing}: {error}"),
    })
}

/// Maps a write to stdout.
pub fn stdout_error(source: io::Error) -> CtlError {
    CtlError::Stdout { source }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_documented_table() {
        let not_running = CtlError::Ipc(IpcError::NotRunning { rig: "r".into() });
        assert_eq!(not_running.exit_code(), 3);
        assert_eq!(
            not_running.to_string(),
            "exod is not running for rig 'r'",
            "exo-ipc's message is printed unchanged"
        );
        assert_eq!(CtlError::NoRigRunning.exit_code(), 3);
        let layout = CtlError::Ipc(IpcError::LayoutMismatch {
            service: "exo/r/state".into(),
            version: 1,
        });
        assert_eq!(layout.exit_code(), 4);
        assert_eq!(
            CtlError::Refused {
                reason: "no".into()
            }
            .exit_code(),
            1
        );
        assert_eq!(
            CtlError::SeveralRigs {
                rigs: vec!["a".into(), "b".into()]
            }
            .exit_code(),
            2
        );
        let no_answer = CtlError::NoAnswer {
            service: "exo/r/command".into(),
            what: "enable",
            timeout_ms: 2000,
        };
        assert_eq!(no_answer.exit_code(), 4);
        assert!(no_answer.to_string().starts_with("exod did not answer"));
    }

    #[test]
    fn several_rigs_lists_them() {
        let e = CtlError::SeveralRigs {
            rigs: vec!["left-arm".into(), "virtual-elbow".into()],
        };
        assert_eq!(
            e.to_string(),
            "several rigs are running: left-arm, virtual-elbow; choose one with --rig NAME \
             (or EXO_RIG=NAME)"
        );
    }
}

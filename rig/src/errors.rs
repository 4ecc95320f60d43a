//! Errors of loading a rig description: every problem found, each with where and why.

use std::fmt;
use std::path::PathBuf;

/// Where a value (or a missing value) came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A line of a rig file (1-based).
    File {
        /// The rig file, as given.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
    },
    /// A command-line override, as typed (`sim.valve.tau_ms=40`).
    Override {
        /// The override argument.
        arg: String,
    },
}

/// One problem in a rig description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigIssue {
    /// Where the offending value is (or where the missing key should be).
    pub origin: Origin,
    /// Key path, e.g. `joints[0].limits.max_deg`; empty for a syntax error of the whole file.
    pub key_path: String,
    /// What is wrong, with the value received.
    pub reason: String,
}

impl fmt::Display for ConfigIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Origin::File { path, line } => write!(f, "{}:{line}: ", path.display())?,
            Origin::Override { arg } => write!(f, "--set {arg}: ")?,
        }
        if self.key_path.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{}: {}", self.key_path, self.reason)
        }
    }
}

/// Every problem found in a rig description; never empty.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct RigErrors {
    /// The problems, in file order, overrides last.
    pub issues: Vec<ConfigIssue>,
}

impl RigErrors {
    /// What a program prints when it refuses a rig file: a headline naming the file and the
    /// number of problems, then one line per problem.
    pub fn report(&self, program: &str, path: &std::path::Path) -> String {
        let n = self.issues.len();
        let plural = if n == 1 { "" } else { "s" };
        format!(
            "{program}: {} rejected ({n} problem{plural}):\n{self}",
            path.display()
        )
    }
}

impl fmt::Display for RigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, issue) in self.issues.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{issue}")?;
        }
        Ok(())
    }
}

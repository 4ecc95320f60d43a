//! A reference trajectory given as a table of samples (a CSV file of references), followed by
//! linear interpolation and held at its last value after the end.

use exo_rig::MAX_JOINTS;

use crate::law::JointReference;

/// Positions over time for some of the rig's joints.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTable {
    t_s: Vec<f64>,
    q_rad: Vec<[f64; MAX_JOINTS]>,
    joints: [bool; MAX_JOINTS],
}

/// Why a table was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TableError {
    /// Fewer than two rows.
    #[error("a reference table needs at least two rows")]
    TooShort,
    /// Times not strictly increasing, not starting at a finite value, or a non-finite position.
    #[error("row {row}: {reason}")]
    BadRow {
        /// 0-based data row.
        row: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

impl ReferenceTable {
    /// A table with times `t_s` (strictly increasing, s) and one position row per time
    /// (rad; only the entries of `joints` are used).
    ///
    /// # Errors
    /// [`TableError`] for fewer than two rows, non-increasing times or non-finite values.
    pub fn new(
        t_s: Vec<f64>,
        q_rad: Vec<[f64; MAX_JOINTS]>,
        joints: [bool; MAX_JOINTS],
    ) -> Result<ReferenceTable, TableError> {
        if t_s.len() < 2 || q_rad.len() != t_s.len() {
            return Err(TableError::TooShort);
        }
        for (row, t) in t_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(TableError::BadRow {
                    row,
                    reason: "time is not finite",
                });
            }
            if row > 0 && *t <= t_s[row - 1] {
                return Err(TableError::BadRow {
                    row,
                    reason: "times must increase strictly",
                });
            }
            let used = q_rad[row].iter().zip(&joints).filter(|(_, used)| **used);
            if used.clone().any(|(q, _)| !q.is_finite()) {
                return Err(TableError::BadRow {
                    row,
                    reason: "position is not finite",
                });
            }
        }
        Ok(ReferenceTable { t_s, q_rad, joints })
    }

    /// Whether the table drives joint `joint`.
    pub fn drives(&self, joint: usize) -> bool {
        self.joints.get(joint).copied().unwrap_or(false)
    }

    /// Lowest and highest position of `joint`, rad.
    pub fn bounds_rad(&self, joint: usize) -> (f64, f64) {
        self.q_rad
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), row| {
                (lo.min(row[joint]), hi.max(row[joint]))
            })
    }

    /// Duration from the first to the last row, s.
    pub fn duration_s(&self) -> f64 {
        self.t_s[self.t_s.len() - 1] - self.t_s[0]
    }

    /// Reference of `joint` at `t_s` after the table's start (the first row's time is its
    /// zero): linear between rows, the first row before it, the last row after it.
    /// Allocation-free, O(log rows).
    pub fn sample(&self, joint: usize, t_s: f64) -> JointReference {
        let t = self.t_s[0] + t_s;
        let last = self.t_s.len() - 1;
        if t <= self.t_s[0] {
            return JointReference {
                q_rad: self.q_rad[0][joint],
                dq_rad_s: 0.0,
                repetition: None,
            };
        }
        if t >= self.t_s[last] {
            return JointReference {
                q_rad: self.q_rad[last][joint],
                dq_rad_s: 0.0,
                repetition: None,
            };
        }
        // First row with time > t; the segment is [upper - 1, upper].
        let upper = self.t_s.partition_point(|&row_t| row_t <= t);
        let (t0, t1) = (self.t_s[upper - 1], self.t_s[upper]);
        let (q0, q1) = (self.q_rad[upper - 1][joint], self.q_rad[upper][joint]);
        let slope = (q1 - q0) / (t1 - t0);
        JointReference {
            q_rad: q0 + slope * (t - t0),
            dq_rad_s: slope,
            repetition: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(q: f64) -> [f64; MAX_JOINTS] {
        let mut r = [0.0; MAX_JOINTS];
        r[0] = q;
        r
    }

    #[test]
    fn interpolates_holds_and_refuses_bad_tables() {
        let mut joints = [false; MAX_JOINTS];
        joints[0] = true;
        let table = ReferenceTable::new(
            vec![1.0, 2.0, 4.0],
            vec![row(0.0), row(1.0), row(0.0)],
            joints,
        )
        .unwrap();
        assert_eq!(table.sample(0, 0.5).q_rad, 0.5);
        assert_eq!(table.sample(0, 0.5).dq_rad_s, 1.0);
        assert_eq!(table.sample(0, 2.0).q_rad, 0.5);
        assert_eq!(table.sample(0, 2.0).dq_rad_s, -0.5);
        assert_eq!(table.sample(0, 10.0).q_rad, 0.0);
        assert_eq!(table.sample(0, -1.0).q_rad, 0.0);
        assert_eq!(table.duration_s(), 3.0);
        assert_eq!(table.bounds_rad(0), (0.0, 1.0));
        assert!(table.drives(0) && !table.drives(1));
        assert_eq!(
            ReferenceTable::new(vec![0.0, 0.0], vec![row(0.0), row(1.0)], joints).unwrap_err(),
            TableError::BadRow {
                row: 1,
                reason: "times must increase strictly"
            }
        );
        assert_eq!(
            ReferenceTable::new(vec![0.0], vec![row(0.0)], joints).unwrap_err(),
            TableError::TooShort
        );
        assert!(
            ReferenceTable::new(vec![0.0, 1.0], vec![row(0.0), row(f64::NAN)], joints).is_err()
        );
    }
}

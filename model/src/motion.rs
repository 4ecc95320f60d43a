//! Sampled joint motion: positions, velocities and accelerations of every joint at a series
//! of instants, the input of the regressor stacked over a run (`001_39357a64c1087311.txt`
//! eq. (7)).
//!
//! Stored sample-major (the joints of one sample side by side), so one sample is three
//! slices, as [`crate::regressor`] takes them.

/// Positions (rad), velocities (rad/s) and accelerations (rad/s^2) of `joints` joints at a
/// series of samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Motion {
    joints: usize,
    q_rad: Vec<f64>,
    dq_rad_s: Vec<f64>,
    ddq_rad_s2: Vec<f64>,
}

impl Motion {
    /// No samples yet of `joints` joints.
    pub fn new(joints: usize) -> Motion {
        Motion {
            joints,
            ..Motion::default()
        }
    }

    /// Appends one sample; each slice holds at least [`joints`](Self::joints) values (extra
    /// ones are ignored).
    pub fn push(&mut self, q_rad: &[f64], dq_rad_s: &[f64], ddq_rad_s2: &[f64]) {
        let n = self.joints;
        self.q_rad.extend_from_slice(&q_rad[..n]);
        self.dq_rad_s.extend_from_slice(&dq_rad_s[..n]);
        self.ddq_rad_s2.extend_from_slice(&ddq_rad_s2[..n]);
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.q_rad.len().checked_div(self.joints).unwrap_or(0)
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Positions of sample `k`, rad.
    pub fn q(&self, k: usize) -> &[f64] {
        &self.q_rad[k * self.joints..(k + 1) * self.joints]
    }

    /// Velocities of sample `k`, rad/s.
    pub fn dq(&self, k: usize) -> &[f64] {
        &self.dq_rad_s[k * self.joints..(k + 1) * self.joints]
    }

    /// Accelerations of sample `k`, rad/s^2.
    pub fn ddq(&self, k: usize) -> &[f64] {
        &self.ddq_rad_s2[k * self.joints..(k + 1) * self.joints]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_come_back_as_pushed() {
        let mut m = Motion::new(2);
        assert!(m.is_empty());
        m.push(&[1.0, 2.0, 99.0], &[3.0, 4.0], &[5.0, 6.0]);
        m.push(&[7.0, 8.0], &[9.0, 10.0], &[11.0, 12.0]);
        assert_eq!(m.len(), 2);
        assert_eq!(m.q(1), &[7.0, 8.0]);
        assert_eq!(m.dq(0), &[3.0, 4.0]);
        assert_eq!(m.ddq(1), &[11.0, 12.0]);
        assert_eq!(Motion::new(0).len(), 0);
    }
}

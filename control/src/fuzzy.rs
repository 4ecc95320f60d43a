//! The Mamdani fuzzy system that schedules the gains of `fuzzy-zero-force`,
//! 001_39357a64c1087311.txt sec. 3: inputs the interaction-torque error `e` and its rate
//! `ec`, outputs the gain changes `dkp`, `dki`, `dkd`.
//!
//! - Seven sets NB, NM, NS, ZO, PS, PM, PB on each input, triangular (eq. 17), centred at
//!   `k r / 3` for `k = -3..3` over the input's range `r` ("each breakpoint is set to 1/3
//!   of the maximum"), each foot on its neighbours' centres. An input beyond its range is
//!   taken at the range (NB and PB are shoulders), so every input has memberships summing
//!   to 1, in at most two adjacent sets.
//! - Rules: Tables 3-5, `E` rows NB..PB, `EC` columns NB..PB. The paper prints the three
//!   tables identical; they are kept as three tables so that a rig may differ.
//! - Min implication (eq. 19-20), max aggregation (eq. 21), and max-membership
//!   defuzzification: the output is the centre of the output set with the greatest
//!   aggregated membership, the mean of the centres on a tie.
//!
//! Everything but the two memberships of each input is fixed at construction: set centres
//! and reciprocal widths are constants, rules are indices, and one inference fires at most
//! four rules per table. Outputs are normalised to [-1, 1] (PB = 1); the law scales them.

/// Number of linguistic values per variable.
pub const SETS: usize = 7;

/// Linguistic values, as indices: NB = 0 ... ZO = 3 ... PB = 6.
const NB: u8 = 0;
const NM: u8 = 1;
const NS: u8 = 2;
const ZO: u8 = 3;
const PS: u8 = 4;
const PM: u8 = 5;
const PB: u8 = 6;

/// A rule table: `[E][EC]` gives the consequent set, both inputs NB..PB.
pub type RuleTable = [[u8; SETS]; SETS];

/// Table 3 of 001: `dkp`.
pub const TABLE_3_DKP: RuleTable = [
    [PB, PB, PM, PM, PS, ZO, ZO],
    [PB, PB, PM, PS, PS, ZO, NS],
    [PM, PM, PM, PS, ZO, NS, NS],
    [PM, PM, PS, ZO, NS, NM, NM],
    [PS, PS, ZO, NS, NS, NM, NM],
    [PS, ZO, NS, NM, NM, NM, NB],
    [ZO, ZO, NM, NM, NM, NB, NB],
];
/// Table 4 of 001: `dki` (printed the same as Table 3).
pub const TABLE_4_DKI: RuleTable = TABLE_3_DKP;
/// Table 5 of 001: `dkd` (printed the same as Table 3).
pub const TABLE_5_DKD: RuleTable = TABLE_3_DKP;

/// Memberships of one input: set `index` has `1 - upper`, set `index + 1` has `upper`
/// (eq. 17 on the two sets whose triangles cover the input).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Membership {
    index: usize,
    upper: f64,
}

/// Fuzzifies `x` over `[-range, range]` (saturated there).
fn fuzzify(x: f64, range: f64) -> Membership {
    // Position in set widths from NB's centre: 0 at -range, 6 at +range.
    let position = ((x / range + 1.0) * 3.0).clamp(0.0, 6.0);
    let index = (position.floor() as usize).min(SETS - 2);
    Membership {
        index,
        upper: position - index as f64,
    }
}

/// The fuzzy gain schedule: three rule tables over `e` and `ec`.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyGainSchedule {
    tables: [RuleTable; 3],
    error_range: f64,
    rate_range: f64,
}

impl FuzzyGainSchedule {
    /// 001's Tables 3-5 over `e` in `[-error_range, error_range]` (N m) and `ec` in
    /// `[-rate_range, rate_range]` (N m/s); both ranges must be positive.
    pub fn paper(error_range: f64, rate_range: f64) -> FuzzyGainSchedule {
        FuzzyGainSchedule::new(
            [TABLE_3_DKP, TABLE_4_DKI, TABLE_5_DKD],
            error_range,
            rate_range,
        )
    }

    /// Rule tables for `dkp`, `dki`, `dkd` (entries 0..7) over the given ranges.
    pub fn new(tables: [RuleTable; 3], error_range: f64, rate_range: f64) -> FuzzyGainSchedule {
        assert!(
            error_range > 0.0 && rate_range > 0.0,
            "ranges must be positive"
        );
        assert!(
            tables
                .iter()
                .flatten()
                .flatten()
                .all(|&c| usize::from(c) < SETS),
            "a consequent outside NB..PB"
        );
        FuzzyGainSchedule {
            tables,
            error_range,
            rate_range,
        }
    }

    /// `[dkp, dki, dkd]` at `e`, `ec`, each in [-1, 1] (the centre of the chosen output set
    /// over PB's). A non-finite input gives NaN.
    pub fn infer(&self, e: f64, ec: f64) -> [f64; 3] {
        if !(e.is_finite() && ec.is_finite()) {
            return [f64::NAN; 3];
        }
        let me = fuzzify(e, self.error_range);
        let mc = fuzzify(ec, self.rate_range);
        let degree = |m: Membership, k: usize| if k == 0 { 1.0 - m.upper } else { m.upper };
        self.tables.map(|table| {
            // Aggregated membership of each output set: max over the (at most four) rules
            // that fire, each of strength min(mu_E, mu_EC).
            let mut strength = [0.0f64; SETS];
            for i in 0..2 {
                for j in 0..2 {
                    let w = degree(me, i).min(degree(mc, j));
                    let out = usize::from(table[me.index + i][mc.index + j]);
                    strength[out] = strength[out].max(w);
                }
            }
            defuzzify_max_membership(&strength)
        })
    }
}

/// The mean of the centres (in PB units, NB = -1) of the sets with the greatest membership.
fn defuzzify_max_membership(strength: &[f64; SETS]) -> f64 {
    let best = strength.iter().copied().fold(0.0f64, f64::max);
    let (mut sum, mut count) = (0.0, 0.0);
    for (k, &s) in strength.iter().enumerate() {
        if s == best {
            sum += (k as f64 - 3.0) / 3.0;
            count += 1.0;
        }
    }
    sum / count
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangular membership of eq. (17), `f(x; a, b, c)`, written out as printed.
    fn triangle(x: f64, a: f64, b: f64, c: f64) -> f64 {
        if x <= a || x >= c {
            0.0
        } else if x <= b {
            (x - a) / (b - a)
        } else {
            (c - x) / (c - b)
        }
    }

    #[test]
    fn fuzzification_is_eq_17_on_the_two_covering_sets() {
        let r = 10.0;
        for &x in &[-10.0, -9.0, -4.0, -3.3, 0.0, 0.7, 5.0, 9.99, 10.0] {
            let m = fuzzify(x, r);
            for k in 0..SETS {
                let b = (k as f64 - 3.0) * r / 3.0;
                let mu = if k == 0 && x <= b || k == SETS - 1 && x >= b {
                    1.0 // the shoulders
                } else {
                    triangle(x, b - r / 3.0, b, b + r / 3.0)
                };
                let got = if k == m.index {
                    1.0 - m.upper
                } else if k == m.index + 1 {
                    m.upper
                } else {
                    0.0
                };
                assert!((got - mu).abs() < 1e-12, "x {x} set {k}: {got} vs {mu}");
            }
        }
        // Beyond the range: all in the end set.
        assert_eq!(
            fuzzify(-25.0, r),
            Membership {
                index: 0,
                upper: 0.0
            }
        );
        assert_eq!(
            fuzzify(25.0, r),
            Membership {
                index: 5,
                upper: 1.0
            }
        );
    }

    #[test]
    fn inference_by_hand() {
        let f = FuzzyGainSchedule::paper(10.0, 20.0);
        // At the centres the single rule fires: e = ZO, ec = ZO -> ZO; e = NB, ec = NB -> PB;
        // e = PB, ec = PB -> NB; e = NS, ec = PM -> NS (row 3, column 6).
        assert_eq!(f.infer(0.0, 0.0), [0.0; 3]);
        assert_eq!(f.infer(-10.0, -20.0), [1.0; 3]);
        assert_eq!(f.infer(10.0, 20.0), [-1.0; 3]);
        assert_eq!(f.infer(-10.0 / 3.0, 40.0 / 3.0), [-1.0 / 3.0; 3]);
        // e = 1 N m: ZO 0.7, PS 0.3; ec = -5 N m/s: NS 0.75, ZO 0.25. Rules:
        // (ZO, NS) = PS at min(0.7, 0.75) = 0.7, (ZO, ZO) = ZO at 0.25,
        // (PS, NS) = ZO at 0.3, (PS, ZO) = NS at 0.25. PS wins: dk = 1/3.
        let out = f.infer(1.0, -5.0);
        assert!(
            out.iter().all(|&v| (v - 1.0 / 3.0).abs() < 1e-12),
            "{out:?}"
        );
        // e = -5 N m: NM 0.5, NS 0.5; ec = 0: ZO only. (NM, ZO) = PS, (NS, ZO) = PS: PS.
        assert_eq!(f.infer(-5.0, 0.0), [1.0 / 3.0; 3]);
        // e = -5/3 N m: NS 0.5, ZO 0.5; ec = 0: (NS, ZO) = PS, (ZO, ZO) = ZO, a tie: the
        // mean of the two centres.
        let tie = f.infer(-5.0 / 3.0, 0.0);
        assert!(
            tie.iter().all(|&v| (v - 1.0 / 6.0).abs() < 1e-12),
            "{tie:?}"
        );
        // Saturation: far beyond the ranges is the corner rule.
        assert_eq!(f.infer(-1e9, -1e9), [1.0; 3]);
        assert!(f.infer(f64::NAN, 0.0).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn the_printed_tables_are_odd_in_sign() {
        // sign dk(-e, -ec) = -sign dk(e, ec) on every rule (the sizes differ in 8 of 49): a
        // push one way raises the gain that the same push the other way lowers, which is
        // why the law reads the tables on the push's magnitude.
        let mut sizes_differ = 0;
        for i in 0..SETS {
            for j in 0..SETS {
                let a = i32::from(TABLE_3_DKP[i][j]) - 3;
                let b = i32::from(TABLE_3_DKP[SETS - 1 - i][SETS - 1 - j]) - 3;
                assert_eq!(a.signum(), -b.signum(), "E {i} EC {j}");
                sizes_differ += usize::from(a != -b);
            }
        }
        assert_eq!(sizes_differ, 8);
    }
}

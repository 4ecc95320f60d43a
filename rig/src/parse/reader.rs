//! Typed reads from a [`Node`] table that record every problem instead of stopping.
//!
//! A [`Table`] remembers which keys the schema asked for, so that [`Table::finish`] can report
//! every other key as unknown, listing the expected ones. Reads return `None` when the value
//! is missing or wrong; the issue is recorded already, so callers only propagate the `None`.

use std::fmt;

use super::tree::{Kind, Node};
use crate::errors::{ConfigIssue, Origin};

/// Every issue found so far, in the order found (sorted by origin at the end).
pub(crate) type Issues = Vec<ConfigIssue>;

/// One end of a [`Range`].
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bound {
    /// No limit (but the value must still be finite).
    Unbounded,
    /// The end belongs to the range.
    Inclusive(f64),
    /// The end does not belong to the range.
    Exclusive(f64),
}

/// Allowed values of a float key; never contains NaN or infinities.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Range {
    lo: Bound,
    hi: Bound,
}

impl Range {
    /// Any finite number.
    pub const FINITE: Range = Range {
        lo: Bound::Unbounded,
        hi: Bound::Unbounded,
    };

    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range {
            lo: Bound::Inclusive(lo),
            hi: Bound::Inclusive(hi),
        }
    }

    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Range {
        Range {
            lo: Bound::Exclusive(lo),
            hi: Bound::Inclusive(hi),
        }
    }

    /// `[lo, hi)`.
    pub const fn closed_open(lo: f64, hi: f64) -> Range {
        Range {
            lo: Bound::Inclusive(lo),
            hi: Bound::Exclusive(hi),
        }
    }

    /// `(lo, hi)`.
    pub const fn open(lo: f64, hi: f64) -> Range {
        Range {
            lo: Bound::Exclusive(lo),
            hi: Bound::Exclusive(hi),
        }
    }

    /// Finite and `> lo`.
    pub const fn above(lo: f64) -> Range {
        Range {
            lo: Bound::Exclusive(lo),
            hi: Bound::Unbounded,
        }
    }

    /// Finite and `>= lo`.
    pub const fn at_least(lo: f64) -> Range {
        Range {
            lo: Bound::Inclusive(lo),
            hi: Bound::Unbounded,
        }
    }

    /// Written as "inside every bound" so that NaN, which fails every comparison, is outside.
    pub fn contains(self, x: f64) -> bool {
        let above_lo = match self.lo {
            Bound::Unbounded => true,
            Bound::Inclusive(lo) => x >= lo,
            Bound::Exclusive(lo) => x > lo,
        };
        let below_hi = match self.hi {
            Bound::Unbounded => true,
            Bound::Inclusive(hi) => x <= hi,
            Bound::Exclusive(hi) => x < hi,
        };
        x.is_finite() && above_lo && below_hi
    }

    /// "in (0, 1000] ms", "a finite number > 0 deg/s", "a finite number".
    fn describe(self, unit: &str) -> String {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        match (self.lo, self.hi) {
            (Bound::Unbounded, Bound::Unbounded) => "a finite number".to_string(),
            (Bound::Unbounded, Bound::Inclusive(hi)) => format!("a finite number <= {hi}{unit}"),
            (Bound::Unbounded, Bound::Exclusive(hi)) => format!("a finite number < {hi}{unit}"),
            (Bound::Inclusive(lo), Bound::Unbounded) => format!("a finite number >= {lo}{unit}"),
            (Bound::Exclusive(lo), Bound::Unbounded) => format!("a finite number > {lo}{unit}"),
            (lo, hi) => format!("in {}, {}{unit}", LoBound(lo), HiBound(hi)),
        }
    }
}

/// Writes a lower bound as `[lo` or `(lo`.
struct LoBound(Bound);

impl fmt::Display for LoBound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Bound::Inclusive(x) => write!(f, "[{}", Readable(x)),
            Bound::Exclusive(x) => write!(f, "({}", Readable(x)),
            Bound::Unbounded => write!(f, "(-inf"),
        }
    }
}

/// Writes an upper bound as `hi]` or `hi)`.
struct HiBound(Bound);

impl fmt::Display for HiBound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Bound::Inclusive(x) => write!(f, "{}]", Readable(x)),
            Bound::Exclusive(x) => write!(f, "{})", Readable(x)),
            Bound::Unbounded => write!(f, "inf)"),
        }
    }
}

/// A bound as a person reads it: `1e12`, not `1000000000000`.
struct Readable(f64);

impl fmt::Display for Readable {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.abs() >= 1e7 {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// Allowed values of an integer key: `lo..=hi`, or `>= lo` without `hi`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IntRange {
    lo: i64,
    hi: Option<i64>,
}

impl IntRange {
    /// `lo..=hi`.
    pub const fn new(lo: i64, hi: i64) -> IntRange {
        IntRange { lo, hi: Some(hi) }
    }

    /// `lo..`.
    pub const fn at_least(lo: i64) -> IntRange {
        IntRange { lo, hi: None }
    }

    fn contains(self, x: i64) -> bool {
        x >= self.lo && self.hi.is_none_or(|hi| x <= hi)
    }

    /// "in [1, 99]", ">= 0".
    fn describe(self, unit: &str) -> String {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        match self.hi {
            Some(hi) => format!("in [{}, {hi}]{unit}", self.lo),
            None => format!(">= {}{unit}", self.lo),
        }
    }
}

/// A table being read: its key path, its entries and the keys asked for so far.
pub(crate) struct Table<'a> {
    /// Key path of the table, `joints[0].limits`; empty for the root.
    path: String,
    origin: &'a Origin,
    entries: &'a [(String, Node)],
    /// Keys the schema asked for, in the order asked: the "expected one of" list.
    asked: Vec<&'static str>,
    /// Set when the table's schema is unknown (bad `kind`): its keys are then not reported.
    accept_rest: bool,
}

/// An array of tables being read.
pub(crate) struct TableArray<'a> {
    /// Key path of the array, `joints`.
    pub path: String,
    /// Where the array is (its first `[[header]]`).
    pub origin: &'a Origin,
    /// How many elements the array has, tables or not.
    pub len: usize,
    /// The elements that are tables (the others are reported already).
    pub tables: Vec<Table<'a>>,
}

impl<'a> Table<'a> {
    /// The root table of a document; `None` only if the tree's root is not a table.
    pub fn root(node: &'a Node) -> Option<Table<'a>> {
        Table::new(String::new(), node)
    }

    fn new(path: String, node: &'a Node) -> Option<Table<'a>> {
        match &node.kind {
            Kind::Table(entries) => Some(Table {
                path,
                origin: &node.origin,
                entries,
                asked: Vec::new(),
                accept_rest: false,
            }),
            _ => None,
        }
    }

    /// Key path of this table, e.g. `supervisor.joints[1]`; empty for the root.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Key path of `key` in this table, e.g. `joints[0].limits.max_deg`.
    pub fn path_of(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    /// Whether `key` is present (without asking for it).
    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_some()
    }

    fn get(&self, key: &str) -> Option<&'a Node> {
        self.entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, node)| node)
    }

    /// Asks for `key`: it becomes a known key of this table.
    fn take(&mut self, key: &'static str) -> Option<&'a Node> {
        if !self.asked.contains(&key) {
            self.asked.push(key);
        }
        self.get(key)
    }

    /// Records an issue about `key`, at its value, or at the table when the key is absent.
    pub fn report(&self, issues: &mut Issues, key: &str, reason: impl Into<String>) {
        let origin = self.get(key).map_or(self.origin, |node| &node.origin);
        issues.push(ConfigIssue {
            origin: origin.clone(),
            key_path: self.path_of(key),
            reason: reason.into(),
        });
    }

    /// Records that the required `key` is absent (at the table's header line).
    pub fn missing(&self, issues: &mut Issues, key: &str) {
        self.report(issues, key, "missing required key");
    }

    fn wrong_type(&self, issues: &mut Issues, key: &str, node: &Node, expected: &str) {
        self.report(
            issues,
            key,
            format!("expected {expected}, got {}", node.describe()),
        );
    }

    /// A number (float or integer) in `range`; `Some(None)` when absent.
    pub fn maybe_f64(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
    ) -> Option<Option<f64>> {
        let Some(node) = self.take(key) else {
            return Some(None);
        };
        match number(node, range, unit) {
            Ok(x) => Some(Some(x)),
            Err(reason) => {
                self.report(issues, key, reason);
                None
            }
        }
    }

    /// A required number in `range`.
    pub fn req_f64(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
    ) -> Option<f64> {
        let value = self.maybe_f64(issues, key, range, unit)?;
        self.required(issues, key, value)
    }

    /// An optional number in `range`, `default` when absent.
    pub fn opt_f64(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
        default: f64,
    ) -> Option<f64> {
        self.maybe_f64(issues, key, range, unit)
            .map(|x| x.unwrap_or(default))
    }

    /// An array of exactly `N` numbers, each in `range` (`com_xyz_mm = [0, 0, 120]`);
    /// `Some(None)` when absent. A wrong length is reported at the array, a wrong element at
    /// the element (`key[1]`), so that a multi-line array points at the right line.
    pub fn maybe_f64_array<const N: usize>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
    ) -> Option<Option<[f64; N]>> {
        let Some(node) = self.take(key) else {
            return Some(None);
        };
        let Kind::Array(items) = &node.kind else {
            self.wrong_type(issues, key, node, &format!("an array of {N} numbers"));
            return None;
        };
        if items.len() != N {
            let plural = if items.len() == 1 { "" } else { "s" };
            let reason = format!(
                "must be an array of {N} numbers (got {} element{plural})",
                items.len()
            );
            self.report(issues, key, reason);
            return None;
        }
        let path = self.path_of(key);
        let mut values = [0.0; N];
        let mut ok = true;
        for (i, (item, value)) in items.iter().zip(&mut values).enumerate() {
            match number(item, range, unit) {
                Ok(x) => *value = x,
                Err(reason) => {
                    ok = false;
                    issues.push(ConfigIssue {
                        origin: item.origin.clone(),
                        key_path: format!("{path}[{i}]"),
                        reason,
                    });
                }
            }
        }
        ok.then_some(Some(values))
    }

    /// A required array of exactly `N` numbers in `range`.
    pub fn req_f64_array<const N: usize>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
    ) -> Option<[f64; N]> {
        let value = self.maybe_f64_array(issues, key, range, unit)?;
        self.required(issues, key, value)
    }

    /// An optional array of exactly `N` numbers in `range`, `default` when absent.
    pub fn opt_f64_array<const N: usize>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: Range,
        unit: &str,
        default: [f64; N],
    ) -> Option<[f64; N]> {
        self.maybe_f64_array(issues, key, range, unit)
            .map(|x| x.unwrap_or(default))
    }

    /// An integer (floats are refused) in `range`, converted to `T`; `Some(None)` when absent.
    pub fn maybe_int<T: TryFrom<i64>>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: IntRange,
        unit: &str,
    ) -> Option<Option<T>> {
        let Some(node) = self.take(key) else {
            return Some(None);
        };
        let Kind::Integer(i) = node.kind else {
            self.wrong_type(issues, key, node, "an integer");
            return None;
        };
        // The range always fits `T`, except `usize` on a 16/32-bit target: same message.
        match T::try_from(i) {
            Ok(value) if range.contains(i) => Some(Some(value)),
            _ => {
                let reason = format!("must be {} (got {i})", range.describe(unit));
                self.report(issues, key, reason);
                None
            }
        }
    }

    /// A required integer in `range`.
    pub fn req_int<T: TryFrom<i64>>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: IntRange,
        unit: &str,
    ) -> Option<T> {
        let value = self.maybe_int(issues, key, range, unit)?;
        self.required(issues, key, value)
    }

    /// An optional integer in `range`, `default` when absent.
    pub fn opt_int<T: TryFrom<i64>>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        range: IntRange,
        unit: &str,
        default: T,
    ) -> Option<T> {
        self.maybe_int(issues, key, range, unit)
            .map(|x| x.unwrap_or(default))
    }

    /// An optional boolean, `default` when absent.
    pub fn opt_bool(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        default: bool,
    ) -> Option<bool> {
        match self.take(key) {
            None => Some(default),
            Some(Node {
                kind: Kind::Boolean(b),
                ..
            }) => Some(*b),
            Some(node) => {
                self.wrong_type(issues, key, node, "a boolean");
                None
            }
        }
    }

    /// A required string.
    pub fn req_str(&mut self, issues: &mut Issues, key: &'static str) -> Option<&'a str> {
        let s = self.maybe_str(issues, key)?;
        self.required(issues, key, s)
    }

    /// A string; `Some(None)` when absent.
    pub fn maybe_str(&mut self, issues: &mut Issues, key: &'static str) -> Option<Option<&'a str>> {
        match self.take(key) {
            None => Some(None),
            Some(Node {
                kind: Kind::String(s),
                ..
            }) => Some(Some(s)),
            Some(node) => {
                self.wrong_type(issues, key, node, "a string");
                None
            }
        }
    }

    /// A required string that must be one of `choices`.
    pub fn req_choice(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        choices: &[&'static str],
    ) -> Option<&'static str> {
        let value = self.req_str(issues, key)?;
        let choice = choices.iter().find(|c| **c == value).copied();
        if choice.is_none() {
            let reason = format!("must be one of: {} (got {value:?})", choices.join(", "));
            self.report(issues, key, reason);
        }
        choice
    }

    /// An optional string that must be one of `choices`, `default` when absent.
    pub fn opt_choice(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        choices: &[&'static str],
        default: &'static str,
    ) -> Option<&'static str> {
        if self.take(key).is_none() {
            return Some(default);
        }
        self.req_choice(issues, key, choices)
    }

    /// A sub-table; `Some(None)` when absent.
    pub fn maybe_table(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
    ) -> Option<Option<Table<'a>>> {
        let Some(node) = self.take(key) else {
            return Some(None);
        };
        let table = Table::new(self.path_of(key), node);
        if table.is_none() {
            self.wrong_type(issues, key, node, "a table");
            return None;
        }
        Some(table)
    }

    /// An optional sub-table, read by `read`: `Some(None)` when absent, `None` when it is
    /// not a table or `read` found a problem in it.
    pub fn maybe_read<T>(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
        read: impl FnOnce(&mut Issues, Table<'a>) -> Option<T>,
    ) -> Option<Option<T>> {
        match self.maybe_table(issues, key)? {
            Some(table) => read(issues, table).map(Some),
            None => Some(None),
        }
    }

    /// A required sub-table.
    pub fn req_table(&mut self, issues: &mut Issues, key: &'static str) -> Option<Table<'a>> {
        let table = self.maybe_table(issues, key)?;
        self.required(issues, key, table)
    }

    /// A required array of tables (`[[key]]`, or an inline array of inline tables).
    pub fn req_table_array(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
    ) -> Option<TableArray<'a>> {
        let array = self.maybe_table_array(issues, key)?;
        self.required(issues, key, array)
    }

    /// An array of tables; `Some(None)` when absent.
    pub fn maybe_table_array(
        &mut self,
        issues: &mut Issues,
        key: &'static str,
    ) -> Option<Option<TableArray<'a>>> {
        let Some(node) = self.take(key) else {
            return Some(None);
        };
        let Kind::Array(items) = &node.kind else {
            self.wrong_type(issues, key, node, "an array of tables");
            return None;
        };
        let path = self.path_of(key);
        let mut tables = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let item_path = format!("{path}[{i}]");
            match Table::new(item_path.clone(), item) {
                Some(table) => tables.push(table),
                None => issues.push(ConfigIssue {
                    origin: item.origin.clone(),
                    key_path: item_path,
                    reason: format!("expected a table, got {}", item.describe()),
                }),
            }
        }
        Some(Some(TableArray {
            path,
            origin: &node.origin,
            len: items.len(),
            tables,
        }))
    }

    /// An optional array of strings, `[]` when absent. Every element that is not a string
    /// is reported, at the element.
    pub fn opt_str_array(&mut self, issues: &mut Issues, key: &'static str) -> Option<Vec<String>> {
        let Some(node) = self.take(key) else {
            return Some(Vec::new());
        };
        let Kind::Array(items) = &node.kind else {
            self.wrong_type(issues, key, node, "an array of strings");
            return None;
        };
        let path = self.path_of(key);
        let mut strings = Vec::with_capacity(items.len());
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match &item.kind {
                Kind::String(s) => strings.push(s.clone()),
                _ => {
                    ok = false;
                    issues.push(ConfigIssue {
                        origin: item.origin.clone(),
                        key_path: format!("{path}[{i}]"),
                        reason: format!("expected a string, got {}", item.describe()),
                    });
                }
            }
        }
        ok.then_some(strings)
    }

    /// Stops reporting unknown keys: used when the schema of the table is unknown because
    /// its `kind` is wrong, where every other key would be noise.
    pub fn accept_rest(&mut self) {
        self.accept_rest = true;
    }

    /// Reports every key that was not asked for.
    pub fn finish(self, issues: &mut Issues) {
        if self.accept_rest {
            return;
        }
        for (key, node) in self.entries {
            if !self.asked.contains(&key.as_str()) {
                issues.push(ConfigIssue {
                    origin: node.origin.clone(),
                    key_path: self.path_of(key),
                    reason: format!("unknown key (expected one of: {})", self.asked.join(", ")),
                });
            }
        }
    }

    /// Turns "absent" into a missing-key issue.
    fn required<T>(&self, issues: &mut Issues, key: &str, value: Option<T>) -> Option<T> {
        if value.is_none() {
            self.missing(issues, key);
        }
        value
    }
}

/// The number `node` holds, if it is one and lies in `range`; else the reason it is refused.
fn number(node: &Node, range: Range, unit: &str) -> Result<f64, String> {
    let x = match node.kind {
        Kind::Float(x) => x,
        // Integers are fine where floats are expected (`min_deg = 0`); rig values are far
        // below 2^53, so the conversion is exact.
        Kind::Integer(i) => i as f64,
        _ => return Err(format!("expected a number, got {}", node.describe())),
    };
    if !range.contains(x) {
        return Err(format!("must be {} (got {x})", range.describe(unit)));
    }
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_reject_nan_and_infinities() {
        for range in [
            Range::FINITE,
            Range::above(0.0),
            Range::closed(0.0, 1.0),
            Range::open(5.0, 45.0),
        ] {
            assert!(!range.contains(f64::NAN));
            assert!(!range.contains(f64::INFINITY));
            assert!(!range.contains(f64::NEG_INFINITY));
        }
    }

    #[test]
    fn ranges_respect_open_and_closed_ends() {
        assert!(Range::open_closed(0.0, 1000.0).contains(1000.0));
        assert!(!Range::open_closed(0.0, 1000.0).contains(0.0));
        assert!(Range::closed_open(0.0, 1e12).contains(0.0));
        assert!(!Range::closed_open(0.0, 1e12).contains(1e12));
        assert!(!Range::open(5.0, 45.0).contains(45.0));
        assert!(IntRange::new(1, 99).contains(99));
        assert!(!IntRange::new(1, 99).contains(0));
        assert!(IntRange::at_least(0).contains(i64::MAX));
    }

    #[test]
    fn ranges_describe_themselves_with_unit() {
        assert_eq!(
            Range::open_closed(0.0, 1000.0).describe("ms"),
            "in (0, 1000] ms"
        );
        assert_eq!(Range::open(5.0, 45.0).describe("deg"), "in (5, 45) deg");
        assert_eq!(Range::closed(0.0, 0.3).describe(""), "in [0, 0.3]");
        assert_eq!(
            Range::above(0.0).describe("deg/s"),
            "a finite number > 0 deg/s"
        );
        assert_eq!(Range::FINITE.describe("deg"), "a finite number");
        assert_eq!(
            IntRange::new(100, 100_000).describe("us"),
            "in [100, 100000] us"
        );
        assert_eq!(IntRange::at_least(0).describe(""), ">= 0");
    }
}

//! `key.path=value` overrides (the daemon's `--set`), applied to the tree before validation.
//!
//! Overrides only edit the tree; checking the result is the reader's job, so an overridden
//! value goes through exactly the checks a value in the file does, and its issues name the
//! override instead of a line.

use super::reader::Issues;
use super::tree::{self, Kind, Node};
use crate::errors::{ConfigIssue, Origin};

/// One dotted-path segment: `joints[elbow]` is key `joints` with a name selector.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    key: String,
    selector: Option<Selector>,
}

/// Which element of an array a segment picks.
#[derive(Debug, Clone, PartialEq)]
enum Selector {
    /// `joints[0]`.
    Index(usize),
    /// `joints[elbow]`: the element whose `name` is `elbow`.
    Name(String),
}

/// Applies one override to `root`; a malformed override is recorded and changes nothing.
pub(crate) fn apply(root: &mut Node, arg: &str, issues: &mut Issues) {
    let origin = Origin::Override {
        arg: arg.to_string(),
    };
    let mut report = |key_path: &str, reason: String| {
        issues.push(ConfigIssue {
            origin: origin.clone(),
            key_path: key_path.to_string(),
            reason,
        });
    };
    let Some((path, value)) = arg.split_once('=') else {
        report(
            "",
            "malformed override (expected key.path=value)".to_string(),
        );
        return;
    };
    let path = path.trim();
    let segments = match parse_path(path) {
        Ok(segments) => segments,
        Err(reason) => return report(path, reason),
    };
    let value = match parse_value(value.trim(), &origin) {
        Ok(value) => value,
        Err(reason) => return report(path, reason),
    };
    if let Err(reason) = set(root, &segments, value, &origin) {
        report(path, reason);
    }
}

/// Parses `a.b[0].c` / `a[name].c` into segments.
fn parse_path(path: &str) -> Result<Vec<Segment>, String> {
    if path.is_empty() {
        return Err("malformed override: empty key path".to_string());
    }
    path.split('.').map(parse_segment).collect()
}

fn parse_segment(text: &str) -> Result<Segment, String> {
    let (key, selector) = match text.split_once('[') {
        None => (text, None),
        Some((key, rest)) => {
            let inside = rest.strip_suffix(']').ok_or_else(|| {
                format!("malformed key path: `{text}` (expected `key[index]` or `key[name]`)")
            })?;
            (key, Some(parse_selector(inside)?))
        }
    };
    if key.is_empty()
        || !key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        return Err(format!("malformed key path: bad key `{key}` in `{text}`"));
    }
    Ok(Segment {
        key: key.to_string(),
        selector,
    })
}

fn parse_selector(inside: &str) -> Result<Selector, String> {
    if !inside.is_empty() && inside.chars().all(|c| c.is_ascii_digit()) {
        return inside
            .parse()
            .map(Selector::Index)
            .map_err(|_| format!("malformed key path: index `{inside}` is too large"));
    }
    if inside.is_empty() || inside.contains(['[', ']']) {
        return Err(format!("malformed key path: bad selector `[{inside}]`"));
    }
    Ok(Selector::Name(inside.to_string()))
}

/// Parses the value as TOML; a bare word that is not TOML is taken as a string, so that
/// `stop.behaviour=vent` needs no shell-quoted quotes.
fn parse_value(text: &str, origin: &Origin) -> Result<Node, String> {
    match text.parse::<toml_edit::Value>() {
        Ok(value) => Ok(tree::from_override_value(&value, origin)),
        Err(_) if is_bare_word(text) => Ok(Node {
            origin: origin.clone(),
            kind: Kind::String(text.to_string()),
        }),
        Err(err) => Err(format!("invalid value: {}", err.message())),
    }
}

/// A word without spaces or TOML punctuation, so that a mistyped TOML value (an unclosed
/// string, an array) is reported instead of silently becoming a string.
fn is_bare_word(text: &str) -> bool {
    !text.is_empty()
        && !text
            .chars()
            .any(|c| c.is_whitespace() || "\"'[]{}=,#".contains(c))
}

/// Sets the value at `segments`, creating missing tables on the way.
fn set(root: &mut Node, segments: &[Segment], value: Node, origin: &Origin) -> Result<(), String> {
    let mut node = root;
    let mut walked = String::new();
    for (i, segment) in segments.iter().enumerate() {
        let last = i + 1 == segments.len();
        let Kind::Table(entries) = &mut node.kind else {
            return Err(format!("`{walked}` is not a table"));
        };
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(&segment.key);
        let position = entries.iter().position(|(k, _)| *k == segment.key);
        if last && segment.selector.is_none() {
            match position {
                Some(at) => entries[at].1 = value,
                None => entries.push((segment.key.clone(), value)),
            }
            return Ok(());
        }
        let at = match position {
            Some(at) => at,
            None if segment.selector.is_some() => return Err(format!("no array `{walked}`")),
            None => {
                entries.push((segment.key.clone(), Node::empty_table(origin.clone())));
                entries.len() - 1
            }
        };
        node = &mut entries[at].1;
        if let Some(selector) = &segment.selector {
            let Kind::Array(items) = &mut node.kind else {
                return Err(format!("`{walked}` is not an array"));
            };
            let index = select(items, selector, &walked)?;
            walked.push_str(&format!("[{index}]"));
            node = &mut items[index];
            if last {
                *node = value;
                return Ok(());
            }
        }
    }
    Ok(())
}

/// The index `selector` picks in `items` (the array at `walked`).
fn select(items: &[Node], selector: &Selector, walked: &str) -> Result<usize, String> {
    match selector {
        Selector::Index(index) if *index < items.len() => Ok(*index),
        Selector::Index(index) => {
            let entries = if items.len() == 1 { "entry" } else { "entries" };
            Err(format!(
                "index {index} out of range (`{walked}` has {} {entries})",
                items.len()
            ))
        }
        Selector::Name(name) => items
            .iter()
            .position(|item| has_name(item, name))
            .ok_or_else(|| format!("no entry of `{walked}` has name = {name:?}")),
    }
}

fn has_name(item: &Node, name: &str) -> bool {
    let Kind::Table(entries) = &item.kind else {
        return false;
    };
    entries
        .iter()
        .any(|(k, v)| k == "name" && matches!(&v.kind, Kind::String(s) if s == name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_into_segments() {
        let segments = parse_path("sim.joints[0].mass_kg").expect("valid");
        assert_eq!(
            segments,
            [
                Segment {
                    key: "sim".into(),
                    selector: None
                },
                Segment {
                    key: "joints".into(),
                    selector: Some(Selector::Index(0))
                },
                Segment {
                    key: "mass_kg".into(),
                    selector: None
                },
            ]
        );
        let segments = parse_path("joints[elbow].pid.kp").expect("valid");
        assert_eq!(segments[0].selector, Some(Selector::Name("elbow".into())));
    }

    #[test]
    fn malformed_paths_are_refused() {
        for path in ["", "a..b", "joints[0", "joints[]", "a b", "joints[0]x"] {
            assert!(parse_path(path).is_err(), "{path:?} accepted");
        }
    }

    #[test]
    fn values_are_toml_or_bare_words() {
        let origin = Origin::Override { arg: "x".into() };
        let kind = |text| parse_value(text, &origin).map(|node| node.kind);
        assert!(matches!(kind("40"), Ok(Kind::Integer(40))));
        assert!(matches!(kind("0.5"), Ok(Kind::Float(x)) if x == 0.5));
        assert!(matches!(kind("true"), Ok(Kind::Boolean(true))));
        assert!(matches!(kind("\"ramp\""), Ok(Kind::String(s)) if s == "ramp"));
        assert!(matches!(kind("vent"), Ok(Kind::String(s)) if s == "vent"));
        assert!(kind("\"unclosed").is_err());
        assert!(kind("").is_err());
    }
}

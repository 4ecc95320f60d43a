//! A small owned TOML tree whose every node knows where it came from.
//!
//! `toml_edit` keeps byte spans, but overrides must be able to add and replace nodes that have
//! no span at all. Converting once into this tree gives every node an [`Origin`] (file line
//! or `--set` argument), so the reader never has to care where a value came from.

use std::ops::Range;
use std::path::Path;

use toml_edit::{Item, Value};

use crate::errors::{ConfigIssue, Origin};

/// One TOML value with where it came from.
#[derive(Debug, Clone)]
pub(crate) struct Node {
    /// The line of the value, of the table header, or the override that set it.
    pub origin: Origin,
    /// The value itself.
    pub kind: Kind,
}

/// The TOML value kinds; arrays of tables and inline arrays are both [`Kind::Array`].
#[derive(Debug, Clone)]
pub(crate) enum Kind {
    /// A table (header, inline or implicit), entries in document order.
    Table(Vec<(String, Node)>),
    /// An array, of values or of tables.
    Array(Vec<Node>),
    /// A string.
    String(String),
    /// An integer.
    Integer(i64),
    /// A float, possibly `nan` or `inf`.
    Float(f64),
    /// A boolean.
    Boolean(bool),
    /// A date-time, kept as text: no rig key takes one, it only appears in messages.
    Datetime(String),
}

impl Node {
    /// An empty table, as created by an override that names a missing table.
    pub fn empty_table(origin: Origin) -> Node {
        Node {
            origin,
            kind: Kind::Table(Vec::new()),
        }
    }

    /// What this value is, with the value, for "expected X, got Y" messages.
    pub fn describe(&self) -> String {
        match &self.kind {
            Kind::Table(_) => "a table".to_string(),
            Kind::Array(_) => "an array".to_string(),
            Kind::String(s) => format!("a string ({s:?})"),
            Kind::Integer(i) => format!("an integer ({i})"),
            // Debug keeps the point (`1000.0`), so a float that looks whole is still visibly one.
            Kind::Float(x) => format!("a float ({x:?})"),
            Kind::Boolean(b) => format!("a boolean ({b})"),
            Kind::Datetime(d) => format!("a datetime ({d})"),
        }
    }
}

/// Parses a rig file into a tree; a syntax error is one issue at the line of the error.
pub(crate) fn parse_document(text: &str, path: &Path) -> Result<Node, ConfigIssue> {
    let file = FileLines::new(text, path);
    let doc = toml_edit::Document::parse(text).map_err(|err| {
        let offset = err.span().map_or(0, |span| span.start);
        ConfigIssue {
            origin: file.origin(offset),
            key_path: String::new(),
            reason: format!("syntax error: {}", err.message()),
        }
    })?;
    let converter = Converter { file: Some(&file) };
    let root_origin = file.origin(0);
    Ok(converter.table(doc.as_table(), &root_origin))
}

/// Converts a value parsed from an override; every node gets the override's origin.
pub(crate) fn from_override_value(value: &Value, origin: &Origin) -> Node {
    Converter { file: None }.value(value, origin)
}

/// Maps byte offsets of one file to [`Origin::File`] lines.
struct FileLines<'a> {
    path: &'a Path,
    /// Byte offset where each line starts; the first line starts at 0.
    line_starts: Vec<usize>,
}

impl<'a> FileLines<'a> {
    fn new(text: &str, path: &'a Path) -> FileLines<'a> {
        let newlines = text.match_indices('\n').map(|(at, _)| at + 1);
        FileLines {
            path,
            line_starts: std::iter::once(0).chain(newlines).collect(),
        }
    }

    /// The origin of the byte at `offset` (1-based line).
    fn origin(&self, offset: usize) -> Origin {
        Origin::File {
            path: self.path.to_path_buf(),
            line: self.line_starts.partition_point(|&start| start <= offset),
        }
    }
}

/// Converts `toml_edit` items into [`Node`]s.
struct Converter<'a> {
    /// The file the spans point into; `None` for override values, which have no file.
    file: Option<&'a FileLines<'a>>,
}

impl Converter<'_> {
    /// The origin of something at `span`, or `fallback` when it has no span.
    fn origin(&self, span: Option<Range<usize>>, fallback: &Origin) -> Origin {
        match (self.file, span) {
            (Some(file), Some(span)) => file.origin(span.start),
            _ => fallback.clone(),
        }
    }

    /// `None` for [`Item::None`], which the parser does not produce but the type allows.
    fn item(&self, item: &Item, fallback: &Origin) -> Option<Node> {
        match item {
            Item::None => None,
            Item::Value(value) => Some(self.value(value, fallback)),
            Item::Table(table) => Some(self.table(table, fallback)),
            Item::ArrayOfTables(array) => {
                let origin = self.origin(array.span(), fallback);
                let items = array.iter().map(|t| self.table(t, &origin)).collect();
                Some(Node {
                    origin,
                    kind: Kind::Array(items),
                })
            }
        }
    }

    /// A `[header]` table has the header's span; implicit and dotted tables have none, and
    /// then the key's line (passed as `fallback`) stands in.
    fn table(&self, table: &toml_edit::Table, fallback: &Origin) -> Node {
        let origin = self.origin(table.span(), fallback);
        let entries = table
            .iter()
            .filter_map(|(key, item)| {
                let key_origin = self.origin(table.key(key).and_then(|k| k.span()), &origin);
                let node = self.item(item, &key_origin)?;
                Some((key.to_string(), node))
            })
            .collect();
        Node {
            origin,
            kind: Kind::Table(entries),
        }
    }

    fn value(&self, value: &Value, fallback: &Origin) -> Node {
        let origin = self.origin(value.span(), fallback);
        let kind = match value {
            Value::String(s) => Kind::String(s.value().clone()),
            Value::Integer(i) => Kind::Integer(*i.value()),
            Value::Float(x) => Kind::Float(*x.value()),
            Value::Boolean(b) => Kind::Boolean(*b.value()),
            Value::Datetime(d) => Kind::Datetime(d.value().to_string()),
            Value::Array(array) => {
                Kind::Array(array.iter().map(|v| self.value(v, &origin)).collect())
            }
            Value::InlineTable(table) => Kind::Table(
                table
                    .iter()
                    .map(|(key, v)| {
                        let key_origin =
                            self.origin(table.key(key).and_then(|k| k.span()), &origin);
                        (key.to_string(), self.value(v, &key_origin))
                    })
                    .collect(),
            ),
        };
        Node { origin, kind }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(node: &Node) -> usize {
        match node.origin {
            Origin::File { line, .. } => line,
            Origin::Override { .. } => 0,
        }
    }

    fn get<'a>(node: &'a Node, key: &str) -> &'a Node {
        match &node.kind {
            Kind::Table(entries) => &entries.iter().find(|(k, _)| k == key).expect(key).1,
            _ => panic!("not a table"),
        }
    }

    #[test]
    fn values_and_tables_carry_their_lines() {
        let text = "a = 1\n\n[t]\nx = 2.5\n\n[[arr]]\ny = \"s\"\n[[arr]]\ny = true\n";
        let root = parse_document(text, Path::new("f.toml")).expect("parses");
        assert_eq!(line(&root), 1);
        assert_eq!(line(get(&root, "a")), 1);
        assert_eq!(line(get(&root, "t")), 3);
        assert_eq!(line(get(get(&root, "t"), "x")), 4);
        let Kind::Array(arr) = &get(&root, "arr").kind else {
            panic!("arr is an array")
        };
        assert_eq!(arr.iter().map(line).collect::<Vec<_>>(), [6, 8]);
        assert_eq!(line(get(&arr[1], "y")), 9);
    }

    #[test]
    fn implicit_and_dotted_tables_use_the_key_line() {
        let text = "\n[a.b]\nc = 1\n[d]\ne.f = 2\n";
        let root = parse_document(text, Path::new("f.toml")).expect("parses");
        assert_eq!(line(get(&root, "a")), 2);
        assert_eq!(line(get(&root, "d")), 4);
        assert_eq!(line(get(get(&root, "d"), "e")), 5);
    }

    #[test]
    fn syntax_error_is_one_issue_at_its_line() {
        let err = parse_document("a = 1\nb = = 2\n", Path::new("f.toml")).expect_err("invalid");
        assert_eq!(
            err.origin,
            Origin::File {
                path: "f.toml".into(),
                line: 2
            }
        );
        assert!(err.reason.starts_with("syntax error: "), "{}", err.reason);
        assert!(!err.reason.contains('\n'), "{}", err.reason);
    }

    #[test]
    fn describe_names_kind_and_value() {
        let root = parse_document("s = \"ten\"\nf = nan\n", Path::new("f.toml")).expect("parses");
        assert_eq!(get(&root, "s").describe(), "a string (\"ten\")");
        assert_eq!(get(&root, "f").describe(), "a float (NaN)");
        let root = parse_document("f = 1000.0\n", Path::new("f.toml")).expect("parses");
        assert_eq!(get(&root, "f").describe(), "a float (1000.0)");
    }
}

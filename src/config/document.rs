//! A TOML document that remembers where every key was written.
//!
//! Every config file of hexcue (daemon config, tunings, geometry, experiment plans) is read
//! through this one reader, so that each refusal names the file, the line and the key: a missing
//! key, an unknown key, a value of the wrong type, a number out of range. `--set SECTION.KEY=VALUE`
//! overrides are applied on top of the file and are reported as coming from the command line.

use std::cell::RefCell;
use std::collections::BTreeSet;

use toml::de::{DeTable, DeValue};

use crate::error::InputError;

/// Where a value came from: a line of a file or a `--set` argument.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    Line(usize),
    Override(String),
}

/// An owned TOML value with its origin.
#[derive(Debug, Clone)]
pub struct Node {
    pub origin: Origin,
    pub value: Value,
}

#[derive(Debug, Clone)]
pub enum Value {
    Float(f64),
    Integer(i64),
    Str(String),
    Bool(bool),
    Array(Vec<Node>),
    Table(Vec<(String, Node)>),
}

impl Value {
    fn type_name(&self) -> &'static str {
        match self {
            Value::Float(_) => "a float",
            Value::Integer(_) => "an integer",
            Value::Str(_) => "a string",
            Value::Bool(_) => "a boolean",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }
}

/// A parsed document: the file name (for messages) and its root table.
#[derive(Debug, Clone)]
pub struct Document {
    pub source: String,
    root: Node,
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

fn parse_number(raw: &str) -> Option<f64> {
    let cleaned: String = raw.chars().filter(|&c| c != '_').collect();
    match cleaned.as_str() {
        "inf" | "+inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        "nan" | "+nan" | "-nan" => Some(f64::NAN),
        s => s.parse().ok(),
    }
}

fn convert(text: &str, value: &DeValue<'_>, line: usize) -> Value {
    match value {
        DeValue::String(s) => Value::Str(s.to_string()),
        DeValue::Integer(i) => {
            let cleaned: String = i.as_str().chars().filter(|&c| c != '_').collect();
            let parsed = i64::from_str_radix(
                cleaned.trim_start_matches("0x").trim_start_matches("0o").trim_start_matches("0b"),
                i.radix(),
            );
            match parsed {
                Ok(v) => Value::Integer(v),
                // Beyond i64: keep its magnitude, so that range checks name the number.
                Err(_) if i.radix() == 10 => Value::Float(cleaned.parse().unwrap_or(f64::NAN)),
                Err(_) => Value::Float(f64::NAN),
            }
        }
        DeValue::Float(f) => Value::Float(parse_number(f.as_str()).unwrap_or(f64::NAN)),
        DeValue::Boolean(b) => Value::Bool(*b),
        DeValue::Datetime(d) => Value::Str(d.to_string()),
        DeValue::Array(items) => Value::Array(
            items
                .iter()
                .map(|item| {
                    let l = line_of(text, item.span().start);
                    Node {
                        origin: Origin::Line(l),
                        value: convert(text, item.get_ref(), l),
                    }
                })
                .collect(),
        ),
        DeValue::Table(t) => Value::Table(convert_table(text, t, line)),
    }
}

fn convert_table(text: &str, table: &DeTable<'_>, _line: usize) -> Vec<(String, Node)> {
    let mut entries: Vec<(usize, String, Node)> = table
        .iter()
        .map(|(k, v)| {
            let l = line_of(text, k.span().start);
            (
                k.span().start,
                k.get_ref().to_string(),
                Node {
                    origin: Origin::Line(l),
                    value: convert(text, v.get_ref(), l),
                },
            )
        })
        .collect();
    entries.sort_by_key(|e| e.0);
    entries.into_iter().map(|(_, k, n)| (k, n)).collect()
}

impl Document {
    /// Parse `text`, naming it `source` in every message.
    pub fn parse(source: impl Into<String>, text: &str) -> Result<Self, InputError> {
        let source = source.into();
        let table = DeTable::parse(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            let message = e.message().trim().replace('\n', " ");
            InputError::new(source.clone(), format!("not valid TOML: {message}")).at_line(line)
        })?;
        let root = Node {
            origin: Origin::Line(1),
            value: Value::Table(convert_table(text, table.get_ref(), 1)),
        };
        Ok(Self { source, root })
    }

    /// Read a file from disk and parse it.
    pub fn read(path: &std::path::Path) -> Result<Self, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path.display().to_string(), format!("cannot read: {e}")))?;
        Self::parse(path.display().to_string(), &text)
    }

    /// Apply `SECTION.KEY=VALUE` (the value in TOML syntax; a bare word is taken as a string).
    pub fn apply_override(&mut self, assignment: &str) -> Result<(), InputError> {
        let origin = format!("--set {assignment}");
        let (path, raw) = assignment
            .split_once('=')
            .ok_or_else(|| InputError::new(origin.clone(), "expected SECTION.KEY=VALUE"))?;
        let path: Vec<&str> = path.trim().split('.').collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(InputError::new(origin, "expected SECTION.KEY=VALUE"));
        }
        let raw = raw.trim();
        let value = match DeValue::parse(raw) {
            Ok(v) => convert(raw, v.get_ref(), 1),
            Err(_) => Value::Str(raw.to_string()),
        };
        let mut table = &mut self.root;
        for (i, key) in path.iter().enumerate() {
            let Value::Table(entries) = &mut table.value else {
                return Err(InputError::new(origin, format!("`{}` is not a table", path[..i].join("."))));
            };
            let last = i + 1 == path.len();
            let pos = entries.iter().position(|(k, _)| k == key);
            let idx = match pos {
                Some(p) => p,
                None => {
                    let v = if last { Value::Bool(false) } else { Value::Table(Vec::new()) };
                    entries.push((
                        key.to_string(),
                        Node {
                            origin: Origin::Override(origin.clone()),
                            value: v,
                        },
                    ));
                    entries.len() - 1
                }
            };
            if last {
                entries[idx].1 = Node {
                    origin: Origin::Override(origin.clone()),
                    value: value.clone(),
                };
                return Ok(());
            }
            table = &mut entries[idx].1;
        }
        Ok(())
    }

    /// A reader of the root table.
    pub fn root(&self) -> TableReader<'_> {
        TableReader::new(self, &self.root, String::new())
    }
}

/// Levenshtein distance between two short keys.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (above + 1).min(row[j] + 1).min(diagonal + usize::from(ca != *cb));
            diagonal = above;
        }
    }
    row[b.len()]
}

/// Reads the keys of one table and remembers which were read, so that [`TableReader::finish`]
/// can refuse the ones nobody asked for.
pub struct TableReader<'a> {
    doc: &'a Document,
    node: &'a Node,
    path: String,
    used: RefCell<BTreeSet<String>>,
}

impl<'a> TableReader<'a> {
    fn new(doc: &'a Document, node: &'a Node, path: String) -> Self {
        Self {
            doc,
            node,
            path,
            used: RefCell::new(BTreeSet::new()),
        }
    }

    fn entries(&self) -> &'a [(String, Node)] {
        match &self.node.value {
            Value::Table(e) => e,
            _ => &[],
        }
    }

    /// The dotted name of a key of this table, as messages show it.
    pub fn key_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{}", self.path, key)
        }
    }

    /// An error about `key` (or about this table, if the key is absent), naming its origin.
    pub fn error_at(&self, key: &str, message: impl Into<String>) -> InputError {
        let origin = self.get(key).map(|n| &n.origin).unwrap_or(&self.node.origin);
        self.error_with_origin(origin, key, message)
    }

    fn error_with_origin(&self, origin: &Origin, key: &str, message: impl Into<String>) -> InputError {
        let e = match origin {
            Origin::Line(l) => InputError::new(self.doc.source.clone(), message).at_line(*l),
            Origin::Override(o) => InputError::new(o.clone(), message),
        };
        e.field(self.key_path(key))
    }

    fn get(&self, key: &str) -> Option<&'a Node> {
        self.entries().iter().find(|(k, _)| k == key).map(|(_, n)| n)
    }

    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_some()
    }

    /// The line a key was written on, if it came from the file.
    pub fn line_of(&self, key: &str) -> Option<usize> {
        match self.get(key).map(|n| &n.origin) {
            Some(Origin::Line(l)) => Some(*l),
            _ => None,
        }
    }

    fn take(&self, key: &str) -> Option<&'a Node> {
        let n = self.get(key);
        if n.is_some() {
            self.used.borrow_mut().insert(key.to_string());
        }
        n
    }

    fn missing(&self, key: &str) -> InputError {
        self.error_with_origin(&self.node.origin, key, "missing required key")
    }

    /// A required table is absent. If this table has a table spelt nearly like it (a typo such
    /// as `[lop]` for `[loop]`), that one is named, where it was written, rather than only the
    /// absence.
    fn missing_table(&self, key: &str) -> InputError {
        let near = self
            .entries()
            .iter()
            .filter(|(k, n)| matches!(n.value, Value::Table(_)) && k != key && edit_distance(k, key) <= 2.min(key.len().saturating_sub(2)))
            .min_by_key(|(k, _)| edit_distance(k, key));
        match near {
            Some((k, node)) => self.error_with_origin(
                &node.origin,
                k,
                format!("unknown key; did you mean `{key}`? (`{}` is required)", self.key_path(key)),
            ),
            None => self.error_with_origin(&self.node.origin, key, "missing required key"),
        }
    }

    fn number(&self, key: &str, node: &Node) -> Result<f64, InputError> {
        match node.value {
            Value::Float(v) => Ok(v),
            Value::Integer(v) => Ok(v as f64),
            ref other => Err(self.error_with_origin(&node.origin, key, format!("expected a number, found {}", other.type_name()))),
        }
    }

    /// A required finite number.
    pub fn f64(&self, key: &str) -> Result<f64, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing(key))?;
        let v = self.number(key, node)?;
        if !v.is_finite() {
            return Err(self.error_with_origin(&node.origin, key, format!("must be a finite number, found {v}")));
        }
        Ok(v)
    }

    /// An optional finite number.
    pub fn opt_f64(&self, key: &str) -> Result<Option<f64>, InputError> {
        if self.has(key) {
            self.f64(key).map(Some)
        } else {
            Ok(None)
        }
    }

    /// A finite number, or `default` when the key is absent.
    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64, InputError> {
        Ok(self.opt_f64(key)?.unwrap_or(default))
    }

    /// A required integer.
    pub fn i64(&self, key: &str) -> Result<i64, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing(key))?;
        match node.value {
            Value::Integer(v) => Ok(v),
            Value::Float(v) if v.fract() == 0.0 && v.is_finite() => Ok(v as i64),
            ref other => Err(self.error_with_origin(&node.origin, key, format!("expected an integer, found {}", other.type_name()))),
        }
    }

    pub fn i64_or(&self, key: &str, default: i64) -> Result<i64, InputError> {
        if self.has(key) {
            self.i64(key)
        } else {
            Ok(default)
        }
    }

    pub fn bool_or(&self, key: &str, default: bool) -> Result<bool, InputError> {
        match self.take(key) {
            None => Ok(default),
            Some(node) => match node.value {
                Value::Bool(b) => Ok(b),
                ref other => Err(self.error_with_origin(&node.origin, key, format!("expected true or false, found {}", other.type_name()))),
            },
        }
    }

    /// A required string.
    pub fn str(&self, key: &str) -> Result<&'a str, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing(key))?;
        match &node.value {
            Value::Str(s) => Ok(s),
            other => Err(self.error_with_origin(&node.origin, key, format!("expected a string, found {}", other.type_name()))),
        }
    }

    pub fn opt_str(&self, key: &str) -> Result<Option<&'a str>, InputError> {
        if self.has(key) {
            self.str(key).map(Some)
        } else {
            Ok(None)
        }
    }

    /// A required array of finite numbers.
    pub fn f64_array(&self, key: &str) -> Result<Vec<f64>, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing(key))?;
        self.numbers_of(key, node)
    }

    fn numbers_of(&self, key: &str, node: &Node) -> Result<Vec<f64>, InputError> {
        let Value::Array(items) = &node.value else {
            return Err(self.error_with_origin(&node.origin, key, format!("expected an array, found {}", node.value.type_name())));
        };
        items
            .iter()
            .map(|item| {
                let v = self.number(key, item)?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(self.error_with_origin(&item.origin, key, format!("must be finite, found {v}")))
                }
            })
            .collect()
    }

    /// An optional array of strings (`None` when the key is absent). An item that is not a
    /// string is refused naming its own line.
    pub fn opt_str_array(&self, key: &str) -> Result<Option<Vec<&'a str>>, InputError> {
        let Some(node) = self.take(key) else {
            return Ok(None);
        };
        let Value::Array(items) = &node.value else {
            return Err(self.error_with_origin(
                &node.origin,
                key,
                format!("expected an array of strings, found {}", node.value.type_name()),
            ));
        };
        items
            .iter()
            .map(|item| match &item.value {
                Value::Str(s) => Ok(s.as_str()),
                other => Err(self.error_with_origin(&item.origin, key, format!("expected a string, found {}", other.type_name()))),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// A required array of arrays of finite numbers, each of length `width`.
    pub fn f64_rows(&self, key: &str, width: usize) -> Result<Vec<Vec<f64>>, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing(key))?;
        let Value::Array(rows) = &node.value else {
            return Err(self.error_with_origin(
                &node.origin,
                key,
                format!("expected an array of arrays, found {}", node.value.type_name()),
            ));
        };
        rows.iter()
            .map(|row| {
                let v = self.numbers_of(key, row)?;
                if v.len() != width {
                    return Err(self.error_with_origin(&row.origin, key, format!("expected {width} numbers, found {}", v.len())));
                }
                Ok(v)
            })
            .collect()
    }

    /// A required sub-table.
    pub fn table(&self, key: &str) -> Result<TableReader<'a>, InputError> {
        let node = self.take(key).ok_or_else(|| self.missing_table(key))?;
        match node.value {
            Value::Table(_) => Ok(TableReader::new(self.doc, node, self.key_path(key))),
            ref other => Err(self.error_with_origin(&node.origin, key, format!("expected a table, found {}", other.type_name()))),
        }
    }

    pub fn opt_table(&self, key: &str) -> Result<Option<TableReader<'a>>, InputError> {
        if self.has(key) {
            self.table(key).map(Some)
        } else {
            Ok(None)
        }
    }

    /// The keys of this table, in file order.
    pub fn keys(&self) -> Vec<&'a str> {
        self.entries().iter().map(|(k, _)| k.as_str()).collect()
    }

    /// Refuse any key that was not read, naming it and its line.
    pub fn finish(&self) -> Result<(), InputError> {
        let used = self.used.borrow();
        for (key, node) in self.entries() {
            if !used.contains(key) {
                return Err(self.error_with_origin(&node.origin, key, "unknown key"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n\n[surge]\nkf = 0.5\nomega_hp = 4\nbogus = 1\n";

    #[test]
    fn reports_unknown_key_with_line() {
        let doc = Document::parse("t.toml", TEXT).unwrap();
        let root = doc.root();
        assert_eq!(root.str("name").unwrap(), "x");
        let s = root.table("surge").unwrap();
        assert_eq!(s.f64("kf").unwrap(), 0.5);
        assert_eq!(s.f64("omega_hp").unwrap(), 4.0);
        let e = s.finish().unwrap_err();
        assert_eq!(e.to_string(), "t.toml:6: surge.bogus: unknown key");
    }

    #[test]
    fn a_misspelt_section_is_named_where_it_was_written() {
        let doc = Document::parse("c.toml", "[service]\nx = 1\n\n[lop]\nrate_hz = 180\n").unwrap();
        let e = doc.root().table("loop").err().unwrap();
        assert_eq!(e.line, Some(4), "{e}");
        assert!(e.to_string().contains("lop: unknown key; did you mean `loop`?"), "{e}");
    }

    #[test]
    fn reports_missing_key_at_table() {
        let doc = Document::parse("t.toml", TEXT).unwrap();
        let e = doc.root().table("surge").unwrap().f64("zeta_hp").unwrap_err();
        assert_eq!(e.to_string(), "t.toml:3: surge.zeta_hp: missing required key");
    }

    #[test]
    fn override_replaces_and_is_named() {
        let mut doc = Document::parse("t.toml", TEXT).unwrap();
        doc.apply_override("surge.kf=nan").unwrap();
        let e = doc.root().table("surge").unwrap().f64("kf").unwrap_err();
        assert_eq!(e.to_string(), "--set surge.kf=nan: surge.kf: must be a finite number, found NaN");
    }

    #[test]
    fn syntax_error_has_line() {
        let e = Document::parse("t.toml", "a = 1\nb = = 2\n").unwrap_err();
        assert_eq!(e.line, Some(2));
    }
}

//! Where every key of a spec is: a map from the dotted key path to the line and column of the
//! key and of its value, built from the spans `toml_edit` keeps when it parses the text.
//!
//! Owns: the [`Spans`] of a parsed spec (tables, inline tables, arrays and their elements, as
//! `tables.columns.id.unit` or `controller.emit[1]`), the reverse lookup from a byte offset to
//! the innermost key there (for the errors serde reports with a span only), and the key of
//! the line a syntax error is on. Must not: judge any value, or scan TOML by hand (the
//! grammar is `toml_edit`'s).

use std::collections::BTreeMap;
use std::ops::Range;
use toml_edit::{ImDocument, Item, Key, Table, Value};

/// A 1-based line and column (the column in characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Pos {
    pub line: usize,
    pub column: usize,
}

/// One key of the spec.
#[derive(Clone, Debug, PartialEq)]
struct Entry {
    /// The key path without array indices (`controller.emit` for `controller.emit[1]`): the
    /// field a diagnostic names.
    field: String,
    /// Byte ranges of the key (the last part of a dotted key or header) and of the value (for
    /// a table with a header, from its `[` to the end of its keys).
    key: Option<Range<usize>>,
    value: Option<Range<usize>>,
    key_pos: Option<Pos>,
    value_pos: Option<Pos>,
}

/// The positions of every key of one spec text. Empty for a spec built in code.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Spans {
    entries: BTreeMap<String, Entry>,
    /// Tables opened by a header (`[a.b]`, `[[a]]`), by the byte offset of the header.
    headers: Vec<(usize, String)>,
}

impl Spans {
    /// The positions of every key of `doc`, parsed from `text`.
    pub(crate) fn of(doc: &ImDocument<String>, text: &str) -> Spans {
        let mut b = Builder {
            lines: Lines::new(text),
            spans: Spans::default(),
        };
        b.table_keys("", "", doc.as_table());
        b.spans.headers.sort();
        b.spans
    }

    /// The spans of any TOML text (not necessarily a valid spec: tools and tests that edit a
    /// spec find its keys here); `None` when it does not parse or nests deeper than a spec
    /// may.
    pub fn parse(text: &str) -> Option<Spans> {
        if super::depth::nesting_beyond(text, super::load::MAX_NESTING).is_some() {
            return None;
        }
        let doc = ImDocument::parse(text.to_string()).ok()?;
        Some(Spans::of(&doc, text))
    }

    /// Every key path (`tables.columns.id.unit`, `controller.emit[1]`) and where its key is
    /// written (an array element: where its value is), in key order.
    pub fn keys(&self) -> impl Iterator<Item = (&str, Pos)> {
        self.entries
            .iter()
            .filter_map(|(k, e)| Some((k.as_str(), e.key_pos.or(e.value_pos)?)))
    }

    /// Where `key` is set: the start of its value (the `[` of a table's header), else of the
    /// key itself; `None` when the spec does not set it. Array elements are `key[k]`.
    pub fn at(&self, key: &str) -> Option<Pos> {
        let e = self.entries.get(key)?;
        e.value_pos.or(e.key_pos)
    }

    /// [`Spans::at`] of `key`, or of its nearest enclosing key the spec sets (a value of
    /// another shape than the schema's, such as an array where a table was expected, has
    /// no keys of its own).
    pub(crate) fn nearest(&self, key: &str) -> Option<Pos> {
        let mut k = key;
        loop {
            if let Some(p) = self.at(k) {
                return Some(p);
            }
            k = &k[..k.rfind(['.', '['])?];
        }
    }

    /// Where the key `key` itself is written (for a dotted key or header, its last part).
    pub fn key_at(&self, key: &str) -> Option<Pos> {
        let e = self.entries.get(key)?;
        e.key_pos.or(e.value_pos)
    }

    /// The field (the key path without array indices) of the innermost key or value that
    /// holds byte `offset`; empty when none does (the top level).
    pub(crate) fn field_at(&self, offset: usize) -> String {
        let holds = |r: &Option<Range<usize>>| {
            r.as_ref()
                .filter(|r| r.start <= offset && offset < r.end.max(r.start + 1))
                .map(|r| r.end - r.start)
        };
        self.entries
            .values()
            .filter_map(|e| {
                let width = [holds(&e.key), holds(&e.value)]
                    .into_iter()
                    .flatten()
                    .min()?;
                Some((width, std::cmp::Reverse(e.field.len()), &e.field))
            })
            .min()
            .map(|(_, _, f)| f.clone())
            .unwrap_or_default()
    }

    /// The table of the last header that starts before byte `offset` (empty: the top level).
    fn table_before(&self, offset: usize) -> &str {
        self.headers
            .iter()
            .rev()
            .find(|(at, _)| *at < offset)
            .map_or("", |(_, f)| f.as_str())
    }
}

/// 1-based line and column (in characters) of a byte offset of `src`. Offsets past the end
/// give the position just after the last character.
pub(crate) fn line_col(src: &str, offset: usize) -> Pos {
    Lines::new(src).pos(offset)
}

/// The field of the line holding byte `offset` of `text`, a text that does not parse as a
/// whole: the table of the last header before that line (from `toml_edit` on the text up to
/// the line, when that parses) with the key the line starts with, or the header the line is.
/// Empty when neither is known (inside a value that spans lines).
pub(crate) fn field_of_line(text: &str, offset: usize) -> String {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let start = text[..offset].rfind('\n').map_or(0, |p| p + 1);
    let end = text[start..].find('\n').map_or(text.len(), |p| start + p);
    let Ok(doc) = ImDocument::parse(text[..start].to_string()) else {
        return String::new();
    };
    let spans = Spans::of(&doc, &text[..start]);
    let line = text[start..end].trim_start();
    // A header: `[a.b]` or `[[a.b]]`.
    if let Some(inner) = line.strip_prefix('[') {
        let inner = inner.strip_prefix('[').unwrap_or(inner);
        return inner
            .split_once(']')
            .and_then(|(k, _)| dotted(k))
            .unwrap_or_default();
    }
    let table = spans.table_before(start);
    match line.split_once('=').and_then(|(k, _)| dotted(k)) {
        Some(k) if table.is_empty() => k,
        Some(k) => format!("{table}.{k}"),
        None => table.to_string(),
    }
}

/// The dotted key `repr` (as written before `=` or inside a header) by `toml_edit`'s key
/// grammar, its parts joined as [`Spans`] names them.
fn dotted(repr: &str) -> Option<String> {
    let keys = Key::parse(repr.trim()).ok()?;
    Some(keys.iter().map(segment).collect::<Vec<_>>().join("."))
}

/// A key as a path segment: bare when TOML allows it bare, else quoted.
fn segment(k: &Key) -> String {
    let s = k.get();
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        s.to_string()
    } else {
        format!("{s:?}")
    }
}

/// The start offset of every line, for byte offset to line and column.
struct Lines<'a> {
    text: &'a str,
    starts: Vec<usize>,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(k, _)| k + 1))
            .collect();
        Lines { text, starts }
    }

    fn pos(&self, offset: usize) -> Pos {
        let mut off = offset.min(self.text.len());
        while !self.text.is_char_boundary(off) {
            off -= 1;
        }
        let line = self.starts.partition_point(|&s| s <= off);
        let start = self.starts[line - 1];
        Pos {
            line,
            column: self.text[start..off].chars().count() + 1,
        }
    }
}

struct Builder<'a> {
    lines: Lines<'a>,
    spans: Spans,
}

impl Builder<'_> {
    fn insert(
        &mut self,
        path: String,
        field: &str,
        key: Option<Range<usize>>,
        value: Option<Range<usize>>,
    ) {
        let entry = Entry {
            field: field.to_string(),
            key_pos: key.as_ref().map(|r| self.lines.pos(r.start)),
            value_pos: value.as_ref().map(|r| self.lines.pos(r.start)),
            key,
            value,
        };
        self.spans.entries.insert(path, entry);
    }

    /// The keys of a table (the document, a header table or a dotted key's implicit table).
    fn table_keys(&mut self, path: &str, field: &str, t: &Table) {
        for (name, item) in t.iter() {
            let key = t.get_key_value(name).and_then(|(k, _)| k.span());
            let (p, f) = child(path, field, t.get_key_value(name).map(|(k, _)| k), name);
            self.item(p, &f, key, item);
        }
    }

    fn item(&mut self, path: String, field: &str, key: Option<Range<usize>>, item: &Item) {
        match item {
            Item::None => {}
            Item::Value(v) => self.value(path, field, key, v),
            Item::Table(t) => {
                if let (Some(s), false) = (t.span(), t.is_dotted()) {
                    self.spans.headers.push((s.start, field.to_string()));
                }
                self.insert(path.clone(), field, key, t.span());
                self.table_keys(&path, field, t);
            }
            Item::ArrayOfTables(a) => {
                self.insert(path.clone(), field, key, a.span());
                for (k, t) in a.iter().enumerate() {
                    if let Some(s) = t.span() {
                        self.spans.headers.push((s.start, field.to_string()));
                    }
                    let p = format!("{path}[{k}]");
                    self.insert(p.clone(), field, None, t.span());
                    self.table_keys(&p, field, t);
                }
            }
        }
    }

    fn value(&mut self, path: String, field: &str, key: Option<Range<usize>>, v: &Value) {
        self.insert(path.clone(), field, key, v.span());
        match v {
            Value::Array(a) => {
                for (k, e) in a.iter().enumerate() {
                    self.value(format!("{path}[{k}]"), field, None, e);
                }
            }
            Value::InlineTable(t) => {
                for (name, e) in t.iter() {
                    let k = t.get_key_value(name).map(|(k, _)| k);
                    let (p, f) = child(&path, field, k, name);
                    self.value(p, &f, k.and_then(Key::span), e);
                }
            }
            _ => {}
        }
    }
}

/// The path and field of key `name` (parsed as `key`) below `path` and `field`.
fn child(path: &str, field: &str, key: Option<&Key>, name: &str) -> (String, String) {
    let seg = key.map_or_else(|| name.to_string(), segment);
    let join = |a: &str| {
        if a.is_empty() {
            seg.clone()
        } else {
            format!("{a}.{seg}")
        }
    };
    (join(path), join(field))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spans(src: &str) -> Spans {
        Spans::of(
            &ImDocument::parse(src.to_string()).expect("test text parses"),
            src,
        )
    }

    fn at(s: &Spans, key: &str) -> (usize, usize) {
        let p = s.at(key).unwrap_or_else(|| panic!("no {key}"));
        (p.line, p.column)
    }

    const SRC: &str = "# top\n[a]\nx = 1.0 # c\ny = \"s#t\"\n[b.c]\nid = { name = \"id_A\", unit = 3 }\n\
                       r = [1.0, \"q\"]\n\"quoted key\".z = 2\nm = \"\"\"\nmulti\n\"\"\"\n[[t]]\np = 1\n\
                       [[t]]\np = 2\n[b]\nlate = 5\n";

    #[test]
    fn every_key_with_its_line_and_column() {
        let s = spans(SRC);
        assert_eq!(at(&s, "a"), (2, 1));
        assert_eq!(at(&s, "a.x"), (3, 5));
        assert_eq!(s.key_at("a.x").map(|p| p.column), Some(1));
        assert_eq!(at(&s, "a.y"), (4, 5));
        assert_eq!(at(&s, "b.c"), (5, 1));
        assert_eq!(at(&s, "b.c.id"), (6, 6));
        assert_eq!(at(&s, "b.c.id.name"), (6, 15));
        assert_eq!(at(&s, "b.c.id.unit"), (6, 30));
        assert_eq!(at(&s, "b.c.r"), (7, 5));
        assert_eq!(at(&s, "b.c.r[1]"), (7, 11));
        assert_eq!(at(&s, "b.c.\"quoted key\".z"), (8, 18));
        // A dotted key's implicit table is located at its key.
        assert_eq!(at(&s, "b.c.\"quoted key\""), (8, 1));
        assert_eq!(at(&s, "b.c.m"), (9, 5));
        assert_eq!(at(&s, "t"), (12, 1));
        assert_eq!(at(&s, "t[1]"), (14, 1));
        assert_eq!(at(&s, "t[1].p"), (15, 5));
        assert_eq!(at(&s, "b"), (16, 1));
        assert_eq!(at(&s, "b.late"), (17, 8));
        assert_eq!(s.at("b.nothing"), None);
    }

    #[test]
    fn offsets_to_the_innermost_field() {
        let s = spans(SRC);
        let field = |needle: &str| s.field_at(SRC.find(needle).expect("needle"));
        assert_eq!(field("x ="), "a.x");
        assert_eq!(field("1.0 #"), "a.x");
        assert_eq!(field("\"s#t\""), "a.y");
        assert_eq!(field("[b.c]"), "b.c");
        assert_eq!(field("id_A"), "b.c.id.name");
        assert_eq!(field("3 }"), "b.c.id.unit");
        assert_eq!(field("{ name"), "b.c.id");
        // Array elements belong to the array's key.
        assert_eq!(field("\"q\""), "b.c.r");
        assert_eq!(field("z ="), "b.c.\"quoted key\".z");
        assert_eq!(field("multi"), "b.c.m");
        assert_eq!(field("p = 2"), "t.p");
        assert_eq!(field("# top"), "");
    }

    #[test]
    fn the_key_of_a_line_that_does_not_parse() {
        let f = |src: &str, needle: &str| field_of_line(src, src.find(needle).expect("needle"));
        assert_eq!(f("[a]\nx = 1\nname = \"open\n", "\"open"), "a.name");
        assert_eq!(f("[a]\nx = 1\nx = 2\n", "x = 2"), "a.x");
        assert_eq!(f("[a]\n[b.c]\nk.v = = 1\n", "= = 1"), "b.c.k.v");
        assert_eq!(f("top = \n", "\n"), "top");
        assert_eq!(f("[a]\n[b.c\n", "[b.c"), "");
        assert_eq!(f("[a]\n[b . c]]\n", "[b"), "b.c");
        // Inside a value that spans lines the prefix does not parse: no field.
        assert_eq!(f("[a]\nx = [\n1,,\n]\n", "1,,"), "");
    }

    #[test]
    fn lines_and_columns_in_characters() {
        let src = "ab\ncdé\nf";
        let p = |off: usize| {
            let p = line_col(src, off);
            (p.line, p.column)
        };
        assert_eq!(p(0), (1, 1));
        assert_eq!(p(3), (2, 1));
        assert_eq!(p(src.find('f').unwrap_or(0)), (3, 1));
        assert_eq!(p(999), (3, 2));
        // Inside a multi-byte character: the character's own column.
        assert_eq!(p(6), (2, 3));
    }
}

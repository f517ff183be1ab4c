//! Source locations in a TOML text: byte offset to 1-based line and column, and the dotted
//! key path (`tables.columns.id.unit`) of the key or value at a byte offset.
//!
//! The `toml` crate reports a byte span for every error but not (publicly) the key path, so
//! the path is recovered here with a small scanner that understands just enough TOML: table
//! headers, dotted and quoted keys, strings, inline tables, arrays and comments. It never
//! fails: on text it does not understand it returns the path found so far.

/// 1-based line and column (in characters) of a byte offset. Offsets past the end give the
/// position just after the last character.
pub(crate) fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let mut off = offset.min(src.len());
    while off > 0 && !src.is_char_boundary(off) {
        off -= 1;
    }
    let before = &src[..off];
    let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |p| p + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// The dotted key path at a byte offset: the key itself when the offset is on a key, the
/// key a value belongs to when it is on a value (array elements belong to the array's key),
/// the table's path when it is on a table header or between key/value pairs.
pub(crate) fn key_path_at(src: &str, offset: usize) -> Vec<String> {
    let mut s = Scanner {
        b: src.as_bytes(),
        i: 0,
        target: offset,
        depth: 0,
    };
    s.document()
}

struct Scanner<'a> {
    b: &'a [u8],
    i: usize,
    target: usize,
    /// Nesting of `value` calls: past [`MAX_SCAN_DEPTH`] the scanner stops (the key path
    /// found so far is the answer), so that no input can exhaust the stack.
    depth: usize,
}

const MAX_SCAN_DEPTH: usize = 64;

/// A key part and the byte range it occupies.
type Part = (String, usize, usize);

impl Scanner<'_> {
    fn peek(&self) -> Option<u8> {
        self.b.get(self.i).copied()
    }

    fn at(&self, k: usize) -> Option<u8> {
        self.b.get(self.i + k).copied()
    }

    fn hit(&self, start: usize, end: usize) -> bool {
        self.target >= start && self.target < end
    }

    /// Spaces and tabs.
    fn skip_blank(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t')) {
            self.i += 1;
        }
    }

    /// Spaces, tabs, newlines and comments.
    fn skip_space(&mut self) {
        loop {
            match self.peek() {
                Some(b' ' | b'\t' | b'\r' | b'\n') => self.i += 1,
                Some(b'#') => self.skip_line(),
                _ => return,
            }
        }
    }

    fn skip_line(&mut self) {
        while let Some(c) = self.peek() {
            self.i += 1;
            if c == b'\n' {
                return;
            }
        }
    }

    fn document(&mut self) -> Vec<String> {
        let mut header: Vec<String> = Vec::new();
        loop {
            self.skip_space();
            if self.i >= self.b.len() || self.i > self.target {
                return header;
            }
            let start = self.i;
            if self.peek() == Some(b'[') {
                self.i += 1;
                if self.peek() == Some(b'[') {
                    self.i += 1;
                }
                self.skip_blank();
                let parts = self.key_parts();
                while matches!(self.peek(), Some(b']' | b' ' | b'\t')) {
                    self.i += 1;
                }
                let names: Vec<String> = parts.iter().map(|p| p.0.clone()).collect();
                if self.hit(start, self.i) {
                    return match parts.iter().position(|p| self.hit(p.1, p.2)) {
                        Some(k) => names[..=k].to_vec(),
                        None => names,
                    };
                }
                header = names;
                if parts.is_empty() {
                    // Not a header we understand: give up on this line.
                    self.skip_line();
                }
                continue;
            }
            let parts = self.key_parts();
            if parts.is_empty() {
                self.skip_line();
                if self.hit(start, self.i) {
                    return header;
                }
                continue;
            }
            let mut path = header.clone();
            for (k, p) in parts.iter().enumerate() {
                path.push(p.0.clone());
                if self.hit(p.1, p.2) {
                    let mut out = header.clone();
                    out.extend(parts[..=k].iter().map(|p| p.0.clone()));
                    return out;
                }
            }
            self.skip_blank();
            if self.peek() == Some(b'=') {
                self.i += 1;
                self.skip_blank();
                if let Some(found) = self.value(&path) {
                    return found;
                }
            }
            if self.hit(start, self.i) {
                return path;
            }
            // Rest of the line (a trailing comment, or text we did not understand).
            self.skip_blank();
            if self.peek() == Some(b'#') || !matches!(self.peek(), Some(b'\n') | None) {
                self.skip_line();
            }
            if self.hit(start, self.i) {
                return path;
            }
        }
    }

    /// A dotted key: `a`, `a.b`, `"quoted key".c`. Empty when there is no key here.
    fn key_parts(&mut self) -> Vec<Part> {
        let mut parts = Vec::new();
        loop {
            self.skip_blank();
            let start = self.i;
            let name = match self.peek() {
                Some(q @ (b'"' | b'\'')) => {
                    self.i += 1;
                    let mut name = Vec::new();
                    while let Some(c) = self.peek() {
                        if c == b'\n' {
                            break;
                        }
                        self.i += 1;
                        if c == q {
                            break;
                        }
                        if c == b'\\' && q == b'"' {
                            if let Some(n) = self.peek() {
                                name.push(n);
                                self.i += 1;
                            }
                            continue;
                        }
                        name.push(c);
                    }
                    String::from_utf8_lossy(&name).into_owned()
                }
                Some(c) if c.is_ascii_alphanumeric() || c == b'_' || c == b'-' => {
                    while matches!(self.peek(), Some(c) if c.is_ascii_alphanumeric() || c == b'_' || c == b'-')
                    {
                        self.i += 1;
                    }
                    String::from_utf8_lossy(&self.b[start..self.i]).into_owned()
                }
                _ => return parts,
            };
            parts.push((name, start, self.i));
            self.skip_blank();
            if self.peek() == Some(b'.') {
                self.i += 1;
            } else {
                return parts;
            }
        }
    }

    /// Skip one value; `Some(path)` if the target lies inside it.
    fn value(&mut self, path: &[String]) -> Option<Vec<String>> {
        if self.depth >= MAX_SCAN_DEPTH {
            return Some(path.to_vec());
        }
        self.depth += 1;
        let found = self.value_inner(path);
        self.depth -= 1;
        found
    }

    fn value_inner(&mut self, path: &[String]) -> Option<Vec<String>> {
        let start = self.i;
        match self.peek() {
            Some(b'"' | b'\'') => self.string(),
            Some(b'{') => {
                self.i += 1;
                loop {
                    self.skip_space();
                    match self.peek() {
                        None => break,
                        Some(b'}') => {
                            self.i += 1;
                            break;
                        }
                        Some(b',') => {
                            self.i += 1;
                            continue;
                        }
                        _ => {}
                    }
                    let parts = self.key_parts();
                    if parts.is_empty() {
                        // Not understood: stop at the end of the line.
                        self.skip_line();
                        break;
                    }
                    let mut inner = path.to_vec();
                    for (k, p) in parts.iter().enumerate() {
                        inner.push(p.0.clone());
                        if self.hit(p.1, p.2) {
                            let mut out = path.to_vec();
                            out.extend(parts[..=k].iter().map(|p| p.0.clone()));
                            return Some(out);
                        }
                    }
                    self.skip_blank();
                    if self.peek() == Some(b'=') {
                        self.i += 1;
                        self.skip_blank();
                        if let Some(found) = self.value(&inner) {
                            return Some(found);
                        }
                    } else {
                        self.skip_line();
                        break;
                    }
                }
            }
            Some(b'[') => {
                self.i += 1;
                loop {
                    self.skip_space();
                    match self.peek() {
                        None => break,
                        Some(b']') => {
                            self.i += 1;
                            break;
                        }
                        Some(b',') => {
                            self.i += 1;
                            continue;
                        }
                        _ => {}
                    }
                    let before = self.i;
                    if let Some(found) = self.value(path) {
                        return Some(found);
                    }
                    if self.i == before {
                        self.i += 1;
                    }
                }
            }
            _ => {
                while let Some(c) = self.peek() {
                    if matches!(c, b',' | b']' | b'}' | b'\n' | b'#') {
                        break;
                    }
                    self.i += 1;
                }
            }
        }
        if self.hit(start, self.i.max(start + 1)) {
            return Some(path.to_vec());
        }
        None
    }

    /// Skip a basic, literal or multi-line string.
    fn string(&mut self) {
        let q = match self.peek() {
            Some(q) => q,
            None => return,
        };
        let triple = self.at(1) == Some(q) && self.at(2) == Some(q);
        if triple {
            self.i += 3;
            while self.i < self.b.len() {
                if self.peek() == Some(b'\\') && q == b'"' {
                    self.i += 2;
                    continue;
                }
                if self.peek() == Some(q) && self.at(1) == Some(q) && self.at(2) == Some(q) {
                    self.i += 3;
                    // Up to two more quotes belong to the content.
                    while self.peek() == Some(q) {
                        self.i += 1;
                    }
                    return;
                }
                self.i += 1;
            }
        } else {
            self.i += 1;
            while let Some(c) = self.peek() {
                if c == b'\n' {
                    return;
                }
                self.i += 1;
                if c == b'\\' && q == b'"' {
                    self.i += 1;
                    continue;
                }
                if c == q {
                    return;
                }
            }
        }
    }
}

/// The byte offset where arrays, inline tables or dotted keys first nest deeper than `max`, or
/// `None` when they never do. A linear scan that understands strings, comments and table
/// headers, run before the toml parser (which recurses once per level, so that a deep enough
/// input would overflow the stack).
pub(crate) fn nesting_beyond(src: &str, max: usize) -> Option<usize> {
    #[derive(Clone, Copy, PartialEq)]
    enum Ctx {
        Array,
        /// An inline table; `true` while a key is being read (before its `=`).
        Inline(bool),
    }
    let b = src.as_bytes();
    let mut stack: Vec<Ctx> = Vec::new();
    // At the top level: reading a key (line start until `=`).
    let mut top_key = true;
    let mut dots = 0usize;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let in_key = match stack.last() {
            None => top_key,
            Some(Ctx::Inline(k)) => *k,
            Some(Ctx::Array) => false,
        };
        match c {
            b'#' => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'"' | b'\'' => {
                i = skip_string(b, i);
                continue;
            }
            b'\n' if stack.is_empty() => {
                top_key = true;
                dots = 0;
            }
            b'[' if stack.is_empty() && top_key => {
                // A table header: its dotted parts nest tables.
                let mut parts = 1;
                i += 1;
                while i < b.len() && b[i] != b'\n' {
                    match b[i] {
                        b'"' | b'\'' => {
                            i = skip_string(b, i);
                            continue;
                        }
                        b'.' => {
                            parts += 1;
                            if parts > max {
                                return Some(i);
                            }
                        }
                        b']' => {}
                        b'#' => break,
                        _ => {}
                    }
                    i += 1;
                }
                continue;
            }
            b'.' if in_key => {
                dots += 1;
                if stack.len() + dots >= max {
                    return Some(i);
                }
            }
            b'=' if in_key => {
                match stack.last_mut() {
                    None => top_key = false,
                    Some(Ctx::Inline(k)) => *k = false,
                    _ => {}
                }
                dots = 0;
            }
            b'[' | b'{' if !in_key => {
                stack.push(if c == b'[' {
                    Ctx::Array
                } else {
                    Ctx::Inline(true)
                });
                dots = 0;
                if stack.len() > max {
                    return Some(i);
                }
            }
            b']' | b'}' if !stack.is_empty() => {
                stack.pop();
            }
            b',' => {
                if let Some(Ctx::Inline(k)) = stack.last_mut() {
                    *k = true;
                    dots = 0;
                }
            }
            _ => {}
        }
        i += 1;
    }
    None
}

/// The end of the string that starts at `i` (basic, literal or multi-line).
fn skip_string(b: &[u8], i: usize) -> usize {
    let q = b[i];
    let triple = b.get(i + 1) == Some(&q) && b.get(i + 2) == Some(&q);
    let mut j = if triple { i + 3 } else { i + 1 };
    while j < b.len() {
        let c = b[j];
        if c == b'\\' && q == b'"' {
            j += 2;
            continue;
        }
        if triple {
            if c == q && b.get(j + 1) == Some(&q) && b.get(j + 2) == Some(&q) {
                j += 3;
                while b.get(j) == Some(&q) {
                    j += 1;
                }
                return j;
            }
        } else if c == q {
            return j + 1;
        } else if c == b'\n' {
            return j;
        }
        j += 1;
    }
    j
}

/// The byte offset of the table header `[a.b]` (or `[[a.b]]` with `double`) for the key path
/// `path`, or of the line `a = ...` that defines it; `None` when neither is found.
pub(crate) fn header_offset(src: &str, path: &[&str], double: bool) -> Option<usize> {
    let dotted = path.join(".");
    let mut off = 0;
    let mut first_key = None;
    for line in src.split_inclusive('\n') {
        let t = line.trim_start();
        let lead = line.len() - t.len();
        let header = if double {
            t.strip_prefix("[[")
                .and_then(|r| r.split_once("]]"))
                .map(|x| x.0)
        } else {
            t.strip_prefix('[')
                .and_then(|r| r.split_once(']'))
                .map(|x| x.0)
        };
        if let Some(h) = header {
            if h.split('.').map(str::trim).collect::<Vec<_>>().join(".") == dotted {
                return Some(off + lead);
            }
        }
        if first_key.is_none() {
            let last = path.last().copied().unwrap_or("");
            if t.split(['=', ' ', '\t']).next() == Some(last) && t.contains('=') {
                first_key = Some(off + lead);
            }
        }
        off += line.len();
    }
    first_key
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(src: &str, needle: &str) -> String {
        let off = src.find(needle).expect("needle in test text");
        key_path_at(src, off).join(".")
    }

    #[test]
    fn paths() {
        let src =
            "# top\n[a]\nx = 1.0 # c\ny = \"s#t\"\n[b.c]\nid = { name = \"id_A\", unit = 3 }\n\
                   r = [1.0, \"q\"]\n\"quoted key\".z = 2\nm = \"\"\"\nmulti\n\"\"\"\nlast = 5\n";
        assert_eq!(path(src, "x ="), "a.x");
        assert_eq!(path(src, "1.0 #"), "a.x");
        assert_eq!(path(src, "\"s#t\""), "a.y");
        assert_eq!(path(src, "[b.c]"), "b.c");
        assert_eq!(path(src, "b.c]"), "b");
        assert_eq!(path(src, "c]"), "b.c");
        assert_eq!(path(src, "id_A"), "b.c.id.name");
        assert_eq!(path(src, "3 }"), "b.c.id.unit");
        assert_eq!(path(src, "{ name"), "b.c.id");
        assert_eq!(path(src, "\"q\""), "b.c.r");
        assert_eq!(path(src, "z ="), "b.c.quoted key.z");
        assert_eq!(path(src, "multi"), "b.c.m");
        assert_eq!(path(src, "last"), "b.c.last");
        assert_eq!(path(src, "# top"), "");
    }

    #[test]
    fn nesting() {
        assert_eq!(
            nesting_beyond("a = [[1], [2]]\nb = { c = { d = 1 } }\n", 3),
            None
        );
        let deep = format!("a = {}1{}", "[".repeat(50_000), "]".repeat(50_000));
        assert_eq!(nesting_beyond(&deep, 16), Some(4 + 16));
        // The key-path scanner stops descending instead of exhausting the stack.
        assert_eq!(key_path_at(&format!("[t]\n{deep}"), 30), vec!["t", "a"]);
        let inline = format!("a = {}", "{ b = ".repeat(100));
        assert!(nesting_beyond(&inline, 16).is_some());
        let dotted = format!("{} = 1", vec!["k"; 100].join("."));
        assert!(nesting_beyond(&dotted, 16).is_some());
        let header = format!("[{}]", vec!["k"; 100].join("."));
        assert!(nesting_beyond(&header, 16).is_some());
        // Brackets in strings and comments do not count; table headers are not nesting.
        assert_eq!(
            nesting_beyond("[a]\nx = \"[[[[[[\" # {{{{{{\n[[b]]\n", 2),
            None
        );
        // Numbers with dots are values, not dotted keys.
        assert_eq!(nesting_beyond("x = [1.5, 2.5, { a = 1.0 }]\n", 3), None);
    }

    #[test]
    fn headers() {
        let src = "[a]\nx = 1\n[[machine]]\np = 2\n";
        assert_eq!(header_offset(src, &["machine"], true), Some(10));
        assert_eq!(header_offset(src, &["a"], false), Some(0));
        assert_eq!(header_offset("machine = 3\n", &["machine"], false), Some(0));
    }

    #[test]
    fn lines() {
        let src = "ab\ncdé\nf";
        assert_eq!(line_col(src, 0), (1, 1));
        assert_eq!(line_col(src, 3), (2, 1));
        assert_eq!(line_col(src, src.find('f').unwrap_or(0)), (3, 1));
        assert_eq!(line_col(src, 999), (3, 2));
    }
}

//! The compiler crate stays readable: no function in `compiler/src` is longer than
//! [`MAX_LINES`] lines (from its `fn` line to its closing brace), counted on the source with
//! comments, strings and character literals blanked out so that their braces do not count.

use std::path::{Path, PathBuf};

const MAX_LINES: usize = 200;

/// The source with comments, string literals (plain and raw) and character literals replaced
/// by blanks; newlines are kept, so line numbers stay.
fn blank_literals(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let keep_newlines = |seg: &[u8], out: &mut Vec<u8>| {
        out.extend(seg.iter().map(|&c| if c == b'\n' { b'\n' } else { b' ' }));
    };
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            let end = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            keep_newlines(&rest[..end], &mut out);
            i += end;
        } else if rest.starts_with(b"/*") {
            let end = rest
                .windows(2)
                .skip(2)
                .position(|w| w == b"*/")
                .map_or(rest.len(), |p| p + 4);
            keep_newlines(&rest[..end], &mut out);
            i += end;
        } else if b[i] == b'r'
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
            && rest.get(1).is_some_and(|&c| c == b'"' || c == b'#')
        {
            let hashes = rest[1..].iter().take_while(|&&c| c == b'#').count();
            if rest.get(1 + hashes) != Some(&b'"') {
                out.push(b[i]);
                i += 1;
                continue;
            }
            let mut close = vec![b'"'];
            close.extend(std::iter::repeat_n(b'#', hashes));
            let body = 2 + hashes;
            let end = rest[body..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(rest.len(), |p| body + p + close.len());
            keep_newlines(&rest[..end], &mut out);
            i += end;
        } else if b[i] == b'"' {
            let mut j = 1;
            while j < rest.len() && rest[j] != b'"' {
                j += if rest[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(rest.len());
            keep_newlines(&rest[..end], &mut out);
            i += end;
        } else if b[i] == b'\'' {
            // a character literal ('x', '\n', '\u{..}'), not a lifetime ('a)
            let end = if rest.get(1) == Some(&b'\\') {
                rest.iter().skip(2).position(|&c| c == b'\'').map(|p| p + 3)
            } else if rest.get(2) == Some(&b'\'') {
                Some(3)
            } else {
                None
            };
            match end {
                Some(e) => {
                    keep_newlines(&rest[..e], &mut out);
                    i += e;
                }
                None => {
                    out.push(b[i]);
                    i += 1;
                }
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// (name, first line, length in lines) of every function with a body.
fn functions(src: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = src.lines().collect();
    let mut out = vec![];
    for (i, line) in lines.iter().enumerate() {
        let Some(name) = fn_name(line) else { continue };
        let (mut depth, mut started) = (0i64, false);
        for (j, l) in lines.iter().enumerate().skip(i) {
            if !started && l.contains(';') && !l.contains('{') {
                break; // a declaration without a body
            }
            for c in l.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        started = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if started && depth == 0 {
                out.push((name.clone(), i + 1, j - i + 1));
                break;
            }
        }
    }
    out
}

/// The name of the function a line declares (`fn name`, after any qualifiers).
fn fn_name(line: &str) -> Option<String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let k = words.iter().position(|w| *w == "fn")?;
    let qualifiers = [
        "pub",
        "pub(crate)",
        "pub(super)",
        "const",
        "unsafe",
        "async",
        "extern",
    ];
    if !words[..k]
        .iter()
        .all(|w| qualifiers.contains(w) || w.starts_with("pub(") || w.starts_with('"'))
    {
        return None;
    }
    let name: String = words
        .get(k + 1)?
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect();
    (!name.is_empty()).then_some(name)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_scanner_measures_what_it_should() {
    let src = "fn a() {\n    let s = \"}}}\";\n    // }\n    let c = '}';\n}\nfn b();\npub(crate) fn c<'a>(x: &'a str) {\n    if true {\n    }\n}\n";
    let f = functions(&blank_literals(src));
    assert_eq!(f, vec![("a".into(), 1, 5), ("c".into(), 7, 4)]);
}

#[test]
fn no_function_in_the_compiler_is_longer_than_the_limit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = vec![];
    rust_files(&root, &mut files);
    files.sort();
    assert!(files.len() > 20, "the scan found the compiler's sources");
    let mut long = vec![];
    let mut counted = 0;
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        for (name, line, len) in functions(&blank_literals(&src)) {
            counted += 1;
            if len > MAX_LINES {
                long.push(format!("{}:{line}: fn {name} is {len} lines", f.display()));
            }
        }
    }
    assert!(
        counted > 500,
        "the scan found the compiler's functions ({counted})"
    );
    assert!(
        long.is_empty(),
        "functions longer than {MAX_LINES} lines (split them by what they do):\n{}",
        long.join("\n")
    );
}

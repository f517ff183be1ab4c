//! The nesting guard: a linear scan that finds where arrays, inline tables or dotted keys
//! nest deeper than a spec needs, run before the TOML parser (which recurses once per level:
//! at its own limit of 80 levels it needs more stack than a test thread or a proc-macro may
//! have, so a deep enough input would overflow the stack before the parser refused it).
//!
//! Owns: that scan (strings, comments and table headers understood so that brackets inside
//! them do not count). Must not: locate keys (that is `spans`, from the parser's spans) or
//! check anything else.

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nesting() {
        assert_eq!(
            nesting_beyond("a = [[1], [2]]\nb = { c = { d = 1 } }\n", 3),
            None
        );
        let deep = format!("a = {}1{}", "[".repeat(50_000), "]".repeat(50_000));
        assert_eq!(nesting_beyond(&deep, 16), Some(4 + 16));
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
}

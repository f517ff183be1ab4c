//! The tokens of the text form: atoms, quoted strings and punctuation, each with its line
//! and column; `;` comments are dropped.

use crate::error::{Diagnostic, Result};

/// A 1-based line and column (in characters).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pos {
    pub line: usize,
    pub col: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    /// A maximal run of characters that are not white space, punctuation, `"` or `;`:
    /// a keyword, a reference (`v12`, `a0`, `t1`), a number, a format (`Q8.23`), a bare name.
    Atom(String),
    /// A quoted string, escapes resolved.
    Str(String),
    /// One of `= , : [ ] ( ) { }`.
    Punct(char),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub pos: Pos,
}

const PUNCT: &[char] = &['=', ',', ':', '[', ']', '(', ')', '{', '}'];

fn is_atom_char(c: char) -> bool {
    !(c.is_whitespace() || PUNCT.contains(&c) || c == '"' || c == ';')
}

/// The tokens of `text`.
pub fn tokens(text: &str) -> Result<Vec<Token>> {
    let mut out = vec![];
    for (l, line) in text.lines().enumerate() {
        let chars: Vec<char> = line.chars().collect();
        let mut k = 0;
        while k < chars.len() {
            let c = chars[k];
            let pos = Pos {
                line: l + 1,
                col: k + 1,
            };
            if c.is_whitespace() {
                k += 1;
            } else if c == ';' {
                break;
            } else if PUNCT.contains(&c) {
                out.push(Token {
                    tok: Tok::Punct(c),
                    pos,
                });
                k += 1;
            } else if c == '"' {
                let (s, next) = string(&chars, k + 1, pos)?;
                out.push(Token {
                    tok: Tok::Str(s),
                    pos,
                });
                k = next;
            } else {
                let start = k;
                while k < chars.len() && is_atom_char(chars[k]) {
                    k += 1;
                }
                out.push(Token {
                    tok: Tok::Atom(chars[start..k].iter().collect()),
                    pos,
                });
            }
        }
    }
    Ok(out)
}

/// A string's body from `chars[k..]` (after the opening quote): the text and the index
/// after the closing quote.
fn string(chars: &[char], mut k: usize, start: Pos) -> Result<(String, usize)> {
    let mut s = String::new();
    let bad = |col: usize, m: &str| Err(Diagnostic::input(m.to_string()).at(start.line, col));
    while k < chars.len() {
        match chars[k] {
            '"' => return Ok((s, k + 1)),
            '\\' => {
                let Some(&e) = chars.get(k + 1) else {
                    return bad(k + 1, "a string ends in `\\`");
                };
                k += 2;
                match e {
                    '\\' => s.push('\\'),
                    '"' => s.push('"'),
                    'n' => s.push('\n'),
                    'r' => s.push('\r'),
                    't' => s.push('\t'),
                    'u' => {
                        // \u{HEX}
                        let close = chars[k..].iter().position(|&c| c == '}');
                        let ok = chars.get(k) == Some(&'{') && close.is_some();
                        let code = close
                            .filter(|_| ok)
                            .map(|e| chars[k + 1..k + e].iter().collect::<String>())
                            .and_then(|h| u32::from_str_radix(&h, 16).ok())
                            .and_then(char::from_u32);
                        match code {
                            Some(c) => s.push(c),
                            None => return bad(k - 1, "expected `\\u{HEX}` with a character code"),
                        }
                        k += close.unwrap_or(0) + 1;
                    }
                    _ => return bad(k - 1, &format!("unknown escape `\\{e}` in a string")),
                }
            }
            c => {
                s.push(c);
                k += 1;
            }
        }
    }
    bad(
        start.col,
        "a string is not closed on its line (a `\"` is missing)",
    )
}

/// `s` as a quoted string the lexer reads back as `s`.
pub fn quote(s: &str) -> String {
    let mut o = String::with_capacity(s.len() + 2);
    o.push('"');
    for c in s.chars() {
        match c {
            '\\' => o.push_str("\\\\"),
            '"' => o.push_str("\\\""),
            '\n' => o.push_str("\\n"),
            '\r' => o.push_str("\\r"),
            '\t' => o.push_str("\\t"),
            c if c.is_control() => o.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// Whether `s` may be written without quotes: an identifier (`[A-Za-z_][A-Za-z0-9_]*`).
pub fn is_ident(s: &str) -> bool {
    let mut cs = s.chars();
    cs.next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && cs.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// A name or unit: bare where it is an identifier, else quoted.
pub fn word(s: &str) -> String {
    if is_ident(s) {
        s.to_string()
    } else {
        quote(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_round_trip() {
        for s in [
            "",
            "a b",
            "q\"uote",
            "back\\slash",
            "tab\tnew\nline\r",
            "\u{1b}[0m",
            "µ°",
        ] {
            let t = tokens(&quote(s)).unwrap();
            assert_eq!(t.len(), 1);
            assert_eq!(t[0].tok, Tok::Str(s.to_string()), "{s:?}");
        }
    }

    #[test]
    fn positions_and_comments() {
        let t = tokens("v1 = add v0, v0 ; sum\n  x=\"a;b\"").unwrap();
        let kinds: Vec<_> = t
            .iter()
            .map(|t| (t.tok.clone(), t.pos.line, t.pos.col))
            .collect();
        assert_eq!(kinds[0], (Tok::Atom("v1".into()), 1, 1));
        assert_eq!(kinds[4], (Tok::Punct(','), 1, 12));
        assert_eq!(kinds[6], (Tok::Atom("x".into()), 2, 3));
        assert_eq!(kinds[8], (Tok::Str("a;b".into()), 2, 5));
        assert_eq!(t.len(), 9);
    }

    #[test]
    fn unclosed_string_is_located() {
        let e = tokens("a\n  b \"open").unwrap_err();
        assert_eq!((e.line, e.column), (Some(2), Some(5)));
    }
}

//! Errors as values with context.
//!
//! Every problem with user input (the spec, the tables) is a [`Diagnostic`] that names the
//! file, the line and column where known, and the field. The CLI prints it and exits with
//! code 2. Internal failures (a bug, an I/O failure on output) use [`Kind::Internal`] and exit 1.
//! Nothing in this crate panics on user input.

use std::fmt;
use std::path::{Path, PathBuf};

/// Whether the user can fix the problem by editing an input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Bad spec or bad tables: exit code 2.
    Input,
    /// Anything else (I/O on output, an invariant violated): exit code 1.
    Internal,
}

/// One error with its location.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub kind: Kind,
    pub file: Option<PathBuf>,
    /// 1-based line.
    pub line: Option<usize>,
    /// 1-based column.
    pub column: Option<usize>,
    /// The spec key (dotted, `current_controller.kp_d`) or the table column name.
    pub field: Option<String>,
    pub message: String,
}

impl Diagnostic {
    pub fn input(message: impl Into<String>) -> Self {
        Diagnostic {
            kind: Kind::Input,
            file: None,
            line: None,
            column: None,
            field: None,
            message: message.into(),
        }
    }
    pub fn internal(message: impl Into<String>) -> Self {
        Diagnostic {
            kind: Kind::Internal,
            ..Diagnostic::input(message)
        }
    }
    pub fn file(mut self, file: impl AsRef<Path>) -> Self {
        self.file = Some(file.as_ref().to_path_buf());
        self
    }
    pub fn at(mut self, line: usize, column: usize) -> Self {
        self.line = Some(line);
        self.column = Some(column);
        self
    }
    pub fn line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
    /// The process exit code the CLI uses for this error.
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            Kind::Input => 2,
            Kind::Internal => 1,
        }
    }
}

impl Diagnostic {
    /// The diagnostic without its leading `error: `: for tools that add their own (a
    /// `compile_error!`, a build script's `cargo:warning=`).
    pub fn located_message(&self) -> String {
        let s = self.to_string();
        s.strip_prefix("error: ").map(str::to_string).unwrap_or(s)
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "error: ")?;
        if let Some(file) = &self.file {
            write!(f, "{}", one_line(&file.display().to_string()))?;
            if let Some(l) = self.line {
                write!(f, ":{l}")?;
                if let Some(c) = self.column {
                    write!(f, ":{c}")?;
                }
            }
            write!(f, ": ")?;
        }
        if let Some(field) = &self.field {
            write!(f, "`{}`: ", one_line(field))?;
        }
        write!(f, "{}", one_line(&self.message))
    }
}

/// Text from an input (a CSV field, a header name) may hold line breaks and other control
/// characters: a message stays on one line, with them escaped.
fn one_line(s: &str) -> std::borrow::Cow<'_, str> {
    if s.chars().any(char::is_control) {
        s.chars()
            .map(|c| {
                if c.is_control() {
                    c.escape_default().to_string()
                } else {
                    c.to_string()
                }
            })
            .collect::<String>()
            .into()
    } else {
        s.into()
    }
}

impl std::error::Error for Diagnostic {}

pub type Result<T, E = Diagnostic> = std::result::Result<T, E>;

/// A finding that does not stop compilation (a duplicate resolved by rule, a snapped grid).
#[derive(Clone, Debug, PartialEq)]
pub struct Note {
    pub file: Option<PathBuf>,
    pub line: Option<usize>,
    pub message: String,
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "note: ")?;
        if let Some(file) = &self.file {
            write!(f, "{}", one_line(&file.display().to_string()))?;
            if let Some(l) = self.line {
                write!(f, ":{l}")?;
            }
            write!(f, ": ")?;
        }
        write!(f, "{}", one_line(&self.message))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_stay_on_one_line() {
        let d = Diagnostic::input("cannot read \"1\n2\" as a number")
            .file("a\nb.csv")
            .at(3, 4)
            .field("x\ry");
        let s = d.to_string();
        assert!(!s.contains('\n') && !s.contains('\r'), "{s}");
        assert_eq!(
            s,
            "error: a\\nb.csv:3:4: `x\\ry`: cannot read \"1\\n2\" as a number"
        );
    }
}

//! Error types shared by the parsers: every message names the input, the line and column, and
//! what was expected against what was found.

use std::fmt;

/// A problem at a place in a text input (landmarks, config, lecture logs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// The file (or `<stdin>`, `<attachment landmarks.json>`) the text came from.
    pub source: String,
    /// 1-based line; 0 when the problem is not at a line (an empty file, say).
    pub line: usize,
    /// 1-based column; 0 when unknown.
    pub column: usize,
    pub message: String,
}

impl ParseError {
    pub fn new(
        source: impl Into<String>,
        line: usize,
        column: usize,
        message: impl Into<String>,
    ) -> Self {
        ParseError {
            source: source.into(),
            line,
            column,
            message: message.into(),
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (0, _) => write!(f, "{}: {}", self.source, self.message),
            (l, 0) => write!(f, "{}:{}: {}", self.source, l, self.message),
            (l, c) => write!(f, "{}:{}:{}: {}", self.source, l, c, self.message),
        }
    }
}

impl std::error::Error for ParseError {}

//! The library's errors: [`Error`], what the front door ([`crate::run`], [`crate::run_bytes`],
//! [`crate::one_log::correct_log`], [`crate::batch::run_batch`]) returns, wrapping the error of
//! the module that failed; [`ParseError`], shared by the parsers (every message names the
//! input, the line and column, and what was expected against what was found); and [`Chain`],
//! an error with its causes as one line.
//!
//! Every error names the file (the record, the channel) it is about. An error caused by
//! another (an I/O error, say) gives it as its [`source`](std::error::Error::source) rather
//! than in its own message: `{}` is the outermost message, `{:#}` of an [`Error`] (or
//! [`Chain`]) the whole chain, `outer: inner: cause`, as the binary prints an error.

use std::fmt;

use crate::batch::BatchError;
use crate::config::ConfigError;
use crate::import::ImportError;
use crate::io::bag::BagError;
use crate::io::readback::ReadbackError;
use crate::io::source::SourceError;
use crate::landmarks::LandmarksError;
use crate::one_log::OverwriteError;
use crate::pipeline::PipelineError;
use crate::simulate::SimulateError;

/// Why a call of the library failed: the error of the module that failed.
#[derive(Debug)]
pub enum Error {
    /// The config file.
    Config(ConfigError),
    /// The landmark map file.
    Landmarks(LandmarksError),
    /// The input log could not be opened or read.
    Source(SourceError),
    /// The output would overwrite the input.
    Overwrite(OverwriteError),
    /// The run stopped.
    Pipeline(PipelineError),
    /// The output's bag folder (`--bag`).
    Bag(BagError),
    /// A batch could not run or write its total.
    Batch(BatchError),
    /// `posefix import`.
    Import(ImportError),
    /// Reading an output back (`posefix eval`, `posefix plot`).
    Readback(ReadbackError),
    /// `posefix simulate`.
    Simulate(SimulateError),
}

impl Error {
    /// The module's error this one is.
    fn inner(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        match self {
            Error::Config(e) => e,
            Error::Landmarks(e) => e,
            Error::Source(e) => e,
            Error::Overwrite(e) => e,
            Error::Pipeline(e) => e,
            Error::Bag(e) => e,
            Error::Batch(e) => e,
            Error::Import(e) => e,
            Error::Readback(e) => e,
            Error::Simulate(e) => e,
        }
    }
}

/// `{}`: the module error's message; `{:#}`: with its causes, `outer: inner: cause`.
impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if f.alternate() {
            write!(f, "{}", Chain(self.inner()))
        } else {
            write!(f, "{}", self.inner())
        }
    }
}

/// The causes of the module's error (the error is the module's, as if it were returned alone).
impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.inner().source()
    }
}

macro_rules! from_module_errors {
    ($($variant:ident($error:ty)),* $(,)?) => {
        $(impl From<$error> for Error {
            fn from(e: $error) -> Self {
                Error::$variant(e)
            }
        })*
    };
}

from_module_errors!(
    Config(ConfigError),
    Landmarks(LandmarksError),
    Source(SourceError),
    Overwrite(OverwriteError),
    Pipeline(PipelineError),
    Bag(BagError),
    Batch(BatchError),
    Import(ImportError),
    Readback(ReadbackError),
    Simulate(SimulateError),
);

/// An error and its causes on one line, `outer: inner: cause` (as the binary prints an
/// error): for the messages that carry an error into a summary or a report.
pub struct Chain<'a>(pub &'a (dyn std::error::Error + 'static));

impl fmt::Display for Chain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut cause = self.0.source();
        while let Some(e) = cause {
            write!(f, ": {e}")?;
            cause = e.source();
        }
        Ok(())
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::sink::SinkError;
    use std::error::Error as _;

    fn cannot_create() -> Error {
        let sink = SinkError::Create {
            path: "out/.x.tmp".into(),
            source: std::io::Error::other("disk full"),
        };
        Error::Pipeline(PipelineError::Sink(sink))
    }

    #[test]
    fn the_alternate_form_is_the_chain_of_causes() {
        let e = cannot_create();
        assert_eq!(e.to_string(), "cannot create out/.x.tmp");
        assert_eq!(format!("{e:#}"), "cannot create out/.x.tmp: disk full");
        assert_eq!(Chain(&e).to_string(), format!("{e:#}"));
        assert_eq!(
            e.source().map(|s| s.to_string()).as_deref(),
            Some("disk full")
        );
    }

    #[test]
    fn messages_name_what_they_are_about() {
        let e = PipelineError::NoLandmarks.to_string();
        assert!(e.ends_with("attach it to the log as landmarks.json"), "{e}");
        let e = PipelineError::NoTopic {
            flag: "--scan-topic",
            topic: "/scan2".into(),
        };
        assert_eq!(
            e.to_string(),
            "--scan-topic /scan2: the input has no channel of that topic with a type posefix reads"
        );
    }
}

//! The one error type of the library, and the exit code each kind maps to.
//!
//! Every failure carries a message that names what went wrong and where (file, line or byte offset,
//! field), built up as it travels: a reader says "byte 84: header promises 10 triangles",
//! the loader prefixes the path, the pipeline prefixes the stage. `main` prints it once and exits
//! with [`Error::exit_code`].

use std::fmt;

/// What kind of failure this is; decides the process exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad input or usage: a malformed file, a value out of range, an unwritable output path. Exit 2.
    Input,
    /// A machine refused the job, or the job was stopped or aborted. Exit 3.
    Refused,
    /// Anything else (an I/O failure that is nobody's input mistake, an internal error). Exit 1.
    Other,
}

/// A failure with a human-readable message that says what and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    /// The kind, which picks the exit code.
    pub kind: ErrorKind,
    /// The full message, context first: `scan.stl: line 12: expected "vertex"`.
    pub message: String,
}

/// Shorthand for results in this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Bad input or usage (exit 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Input, message: message.into() }
    }

    /// A refusal or abort by or of the machine (exit 3).
    pub fn refused(message: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Refused, message: message.into() }
    }

    /// Any other failure (exit 1).
    pub fn other(message: impl Into<String>) -> Self {
        Self { kind: ErrorKind::Other, message: message.into() }
    }

    /// Prefixes the message with where it happened (a path, a stage name), keeping the kind.
    pub fn context(mut self, prefix: impl fmt::Display) -> Self {
        self.message = format!("{prefix}: {}", self.message);
        self
    }

    /// The process exit code for this error: 2 input, 3 refused/aborted, 1 other.
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            ErrorKind::Input => 2,
            ErrorKind::Refused => 3,
            ErrorKind::Other => 1,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

/// Extension for adding context to any result whose error converts into [`Error`].
pub trait Context<T> {
    /// Prefixes the error's message with `prefix` (a path, a stage name).
    fn context(self, prefix: impl fmt::Display) -> Result<T>;
}

impl<T> Context<T> for Result<T> {
    fn context(self, prefix: impl fmt::Display) -> Result<T> {
        self.map_err(|e| e.context(prefix))
    }
}

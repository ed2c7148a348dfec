//! The host's error: what failed, with the context it failed in, and the exit status it
//! maps to.
//!
//! An [`Error`] is a kind (a usage error, a failure, a stop by signal) and a chain of
//! messages, outermost first: `Error::failed("cannot read x").context("config")` prints as
//! `config: cannot read x`. The command line prints it once, prefixed `error: `, and exits with
//! [`Error::exit_code`]. [`Context`] adds context to any `Result` whose error displays.

use std::fmt;

/// What kind of failure an [`Error`] is, which decides the exit status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// Bad arguments, parameters or input files: nothing was started (exit 2).
    Usage,
    /// Something failed at run time: the robot, the probe, the log (exit 1).
    Failed,
    /// The run was stopped by this signal (exit 128 + the signal number, as a shell reports a
    /// process ended by it).
    Signal(i32),
}

/// An error with its context chain. See the module header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    /// Outermost context first; the innermost message last.
    chain: Vec<String>,
}

impl Error {
    /// A usage error (exit 2).
    #[must_use]
    pub fn usage(message: impl fmt::Display) -> Self {
        Self { kind: ErrorKind::Usage, chain: vec![message.to_string()] }
    }

    /// A run-time failure (exit 1).
    #[must_use]
    pub fn failed(message: impl fmt::Display) -> Self {
        Self { kind: ErrorKind::Failed, chain: vec![message.to_string()] }
    }

    /// The run was stopped by signal `signal` (exit 128 + `signal`).
    #[must_use]
    pub fn signal(signal: i32, message: impl fmt::Display) -> Self {
        Self { kind: ErrorKind::Signal(signal), chain: vec![message.to_string()] }
    }

    /// The same error, inside `context`.
    #[must_use]
    pub fn context(mut self, context: impl fmt::Display) -> Self {
        self.chain.insert(0, context.to_string());
        self
    }

    /// Its kind.
    #[must_use]
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The process exit status for it: 2 usage, 1 failure, 128 + N stopped by signal N.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self.kind {
            ErrorKind::Usage => crate::cmd::EXIT_USAGE,
            ErrorKind::Failed => crate::cmd::EXIT_FAILURE,
            ErrorKind::Signal(n) => u8::try_from(128 + n.clamp(1, 127)).unwrap_or(crate::cmd::EXIT_FAILURE),
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.chain.join(": "))
    }
}

impl std::error::Error for Error {}

/// Context for any `Result` whose error displays: `.usage_in("config")?` makes a usage error
/// `config: <the error>`, `.failed_in(..)` a failure, `.context(..)` wraps an [`Error`].
pub trait Context<T> {
    /// The error as a usage error inside `context`.
    ///
    /// # Errors
    /// The wrapped error.
    fn usage_in(self, context: impl fmt::Display) -> Result<T, Error>;
    /// The error as a failure inside `context`.
    ///
    /// # Errors
    /// The wrapped error.
    fn failed_in(self, context: impl fmt::Display) -> Result<T, Error>;
}

impl<T, E: fmt::Display> Context<T> for Result<T, E> {
    fn usage_in(self, context: impl fmt::Display) -> Result<T, Error> {
        self.map_err(|e| Error::usage(e).context(context))
    }
    fn failed_in(self, context: impl fmt::Display) -> Result<T, Error> {
        self.map_err(|e| Error::failed(e).context(context))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_prints_its_context_outermost_first_and_keeps_its_kind() {
        let e: Result<(), _> = Err("no such file");
        let e = e.usage_in("surface.points").unwrap_err().context("config c.toml");
        assert_eq!(e.to_string(), "config c.toml: surface.points: no such file");
        assert_eq!(e.kind(), ErrorKind::Usage);
    }

    #[test]
    fn exit_statuses_are_2_for_usage_1_for_failure_and_128_plus_the_signal() {
        assert_eq!(Error::usage("x").exit_code(), 2);
        assert_eq!(Error::failed("x").exit_code(), 1);
        assert_eq!(Error::signal(2, "x").exit_code(), 130);
        assert_eq!(Error::signal(15, "x").exit_code(), 143);
    }
}

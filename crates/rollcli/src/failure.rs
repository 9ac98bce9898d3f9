//! How a command fails, and the exit code each failure gets.

use crate::config::ConfigError;

/// An error with the exit code it deserves.
pub enum Failure {
    /// Bad input: usage, a study file, a directory that cannot be used (exit 2; nothing
    /// is written).
    Input(anyhow::Error),
    /// A failure while working: I/O, a full disk (exit 1).
    Runtime(anyhow::Error),
    /// Stopped by a signal (exit 128 + its number: 130 SIGINT, 143 SIGTERM, 129
    /// SIGHUP; the checkpoint is kept for `--resume`).
    Interrupted(i32),
}

impl Failure {
    /// Bad input, from a message.
    pub fn input(msg: impl Into<String>) -> Self {
        Failure::Input(anyhow::anyhow!(msg.into()))
    }
}

impl From<ConfigError> for Failure {
    fn from(e: ConfigError) -> Self {
        Failure::Input(e.into())
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Runtime(e)
    }
}

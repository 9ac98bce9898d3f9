//! SIGINT, SIGTERM and SIGHUP: each raises one flag that the sweep checks between
//! batches of samples and between the steps of finishing, and records which signal it
//! was, for the exit code 128 + its number (130, 143, 129), as a shell reports a
//! process killed by it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The signals that stop a sweep with a final checkpoint.
#[cfg(unix)]
const STOP_SIGNALS: [i32; 3] = [
    signal_hook::consts::SIGINT,
    signal_hook::consts::SIGTERM,
    signal_hook::consts::SIGHUP,
];
#[cfg(not(unix))]
const STOP_SIGNALS: [i32; 2] = [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM];

/// The stop flag and the signal that raised it.
pub struct Signals {
    stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
}

/// The work stopped because a signal asked it to (an error, to unwind through anyhow).
#[derive(Debug, thiserror::Error)]
#[error("interrupted")]
pub struct Interrupted;

impl Signals {
    /// Installs the handlers (the signals' default action, ending the process, is
    /// replaced by raising the flag).
    pub fn install() -> anyhow::Result<Self> {
        let s = Self {
            stop: Arc::new(AtomicBool::new(false)),
            which: Arc::new(AtomicUsize::new(0)),
        };
        for sig in STOP_SIGNALS {
            signal_hook::flag::register_usize(sig, Arc::clone(&s.which), sig as usize)?;
            signal_hook::flag::register(sig, Arc::clone(&s.stop))?;
        }
        Ok(s)
    }

    /// The flag the work checks.
    pub fn flag(&self) -> &AtomicBool {
        &self.stop
    }

    /// Whether a signal arrived.
    pub fn raised(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// The signal that arrived (SIGINT if the flag was raised otherwise).
    pub fn signal(&self) -> i32 {
        match self.which.load(Ordering::Relaxed) {
            0 => signal_hook::consts::SIGINT,
            n => n as i32,
        }
    }
}

/// The name of a stop signal.
pub fn name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGTERM => "SIGTERM",
        #[cfg(unix)]
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "SIGINT",
    }
}

//! The process-wide stop request: set from a signal handler (the command line registers SIGINT and
//! SIGTERM), read by long loops at their safe points (the experiment runner between jobs), which then
//! stop, leave what is finished valid and say the outputs are incomplete.
//!
//! A plain atomic, so that a signal handler may store into it (async-signal-safe) and any thread may
//! read it; nothing here installs a handler, so without one [`requested`] is always `None`.

use std::sync::atomic::{AtomicUsize, Ordering};

/// The number of the signal that asked to stop, 0 while none did.
static SIGNAL: AtomicUsize = AtomicUsize::new(0);

/// The flag a signal handler stores its signal number into.
pub fn flag() -> &'static AtomicUsize {
    &SIGNAL
}

/// The signal that asked the process to stop, if one did.
pub fn requested() -> Option<Signal> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        n => Some(Signal(n as i32)),
    }
}

/// A stop request by signal number (2 = SIGINT, 15 = SIGTERM).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signal(pub i32);

impl Signal {
    /// The signal's name, as `manifest.json` and `summary.json` record it.
    pub fn name(self) -> String {
        match self.0 {
            2 => "SIGINT".into(),
            15 => "SIGTERM".into(),
            n => format!("signal {n}"),
        }
    }

    /// The shell's exit status of a process ended by this signal: 128 + its number (130, 143).
    pub fn exit_code(self) -> u8 {
        (128 + self.0).clamp(0, 255) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_exit_codes_follow_the_shell() {
        assert_eq!(Signal(2).name(), "SIGINT");
        assert_eq!(Signal(15).exit_code(), 143);
        assert_eq!(Signal(2).exit_code(), 130);
        assert_eq!(Signal(1).name(), "signal 1");
    }
}

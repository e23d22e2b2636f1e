//! SIGINT and SIGTERM for the long commands (`run`, `experiment`, `compare`): the first one asks them
//! to stop at their next safe point ([`vicalib_shared::interrupt`]), so that what is finished is
//! written valid and marked incomplete; a second one ends the process at once (exit 128 + signal).
//!
//! `signal-hook` installs the handlers: it keeps them async-signal-safe (an atomic store) without
//! `unsafe` here.

use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::AtomicBool;
use vicalib_shared::interrupt;

/// True once a first signal arrived: arms the immediate exit on the second.
static ARMED: AtomicBool = AtomicBool::new(false);

/// Installs the handlers of SIGINT and SIGTERM.
pub fn install() -> Result<(), String> {
    for signal in [SIGINT, SIGTERM] {
        let register = || -> std::io::Result<()> {
            // Order matters: the shutdown checks the flag set by the first signal.
            signal_hook::flag::register_conditional_shutdown(signal, 128 + signal, &ARMED)?;
            signal_hook::flag::register(signal, &ARMED)?;
            signal_hook::flag::register_usize(signal, interrupt::flag(), signal as usize)?;
            Ok(())
        };
        register().map_err(|e| format!("installing the handler of signal {signal}: {e}"))?;
    }
    Ok(())
}

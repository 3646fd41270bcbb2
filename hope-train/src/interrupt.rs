//! Ctrl-C: the first SIGINT asks the run to stop after its current step (it then writes a
//! checkpoint and returns [`TrainError::Interrupted`](crate::TrainError::Interrupted)); a second
//! one ends the process at once with status 130.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::{Result, TrainError};

/// Exit status of a process ended by SIGINT (128 + 2).
pub const SIGINT_EXIT_CODE: i32 = 130;

/// Installs the SIGINT handlers and returns the flag a run polls after each step.
pub fn on_sigint() -> Result<Arc<AtomicBool>> {
    use signal_hook::consts::SIGINT;
    let flag = Arc::new(AtomicBool::new(false));
    let err = |e: std::io::Error| TrainError::Device(format!("installing the SIGINT handler: {e}"));
    // Order matters: the conditional shutdown sees the flag before this SIGINT sets it.
    signal_hook::flag::register_conditional_shutdown(SIGINT, SIGINT_EXIT_CODE, flag.clone())
        .map_err(err)?;
    signal_hook::flag::register(SIGINT, flag.clone()).map_err(err)?;
    Ok(flag)
}

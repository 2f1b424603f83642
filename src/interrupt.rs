//! The process's request to stop: set once by the binary's SIGINT/SIGTERM
//! handler, read by every long loop of the library (a run's steps, a
//! study's points, rows, probes and levels, a benchmark's timed steps).
//! One flag for the whole process, so that no loop can be missed by a
//! caller that forgot to pass its own: a run stops after the step it is
//! taking, a study after the run it is in, and each keeps what it finished.
//!
//! Nothing in the library sets it; only [`request`] does, which the
//! binary calls from its signal handler.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

fn flag_cell() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// The process-wide flag, for the options that take one (a run's
/// `interrupt`); setting it is [`request`].
pub fn flag() -> Arc<AtomicBool> {
    flag_cell().clone()
}

/// Asks every loop of the process to stop (SIGINT, SIGTERM).
pub fn request() {
    flag_cell().store(true, Ordering::Relaxed);
}

/// True once [`request`] was called.
pub fn requested() -> bool {
    flag_cell().load(Ordering::Relaxed)
}

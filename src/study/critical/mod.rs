//! Critical twist by bisection on the intrinsic twist τ, in two readings
//! (docs/claims.md, "A critical twist").
//!
//! - **Contact**: a probe *buckles* when the final state of its run (at rest,
//!   or at the end time) has at least one self-contact site (shape loop,
//!   plectoneme or loop+plectoneme, docs/method.md §7); it *relaxes* when it
//!   ends straight, ring or helix.
//! - **Departure**: a probe *departs* from the helix of eq. 23 when its final
//!   elastic energy is above `departure` (default 2 %) of the energy of the
//!   straight, untwisted start against the same intrinsic strains,
//!   `E_ref = ½ L (a1 κ1² + a2 κ2² + a3 τ²)`. The eq. 23 helix (the straight
//!   rod for κ = 0) is the one state of zero elastic energy, so this reads
//!   "the final state is not the helix" and "the energy jumps" at once; a
//!   curved rod can leave the helix without touching itself.
//!
//! Assuming one transition in `[lo, hi]` for each reading, bisection keeps
//! `lo` relaxed and `hi` buckled until `hi - lo <= tol`; τc is reported as
//! the midpoint with bounds `[lo, hi]`. The departure reading is bisected
//! first, then the contact reading from the same bracket, every probe run
//! once (the two share the probes where their paths agree).
//!
//! The modules, one job each: [`bisection`] (the options, the rule and the
//! bisection of one (κ, μ) pair, its result and record), [`probe`] (one
//! probe's run, its record and the probe files that let a study continue),
//! [`map`] (the κ × μ map with its shards, its results file and merge),
//! [`scan`] (probes at a list of twists, paper Fig. 5), [`text`] (the
//! tables), [`figures`] (Figs. 5 and 8).

pub mod bisection;
pub mod figures;
pub mod map;
pub mod probe;
pub mod scan;
pub mod settings;
#[cfg(test)]
mod tests;
pub mod text;

pub use bisection::*;
pub use figures::*;
pub use map::*;
pub use probe::*;
pub use scan::*;
pub use settings::*;
pub use text::*;

use crate::error::StudyError;
use std::path::Path;

/// The stated rule, printed with every result.
pub const RULE: &str = "contact reading: buckled = the final state (at rest, or at the end time) has >= 1 \
self-contact site (loop/plectoneme/loop+plectoneme); relaxed = straight, ring or helix. \
departure reading: departed = the final elastic energy is above `departure` of E_ref = L/2 (a1 k1^2 + a2 k2^2 + a3 tau^2), \
the energy of the straight untwisted start (the eq. 23 helix has none); \
for a straight rod whose ends both hold their triads (it cannot spin its twist out), departed = the final shape is not straight. \
Each reading's bisection keeps lo relaxed and hi buckled until hi - lo <= tol; tau_c = (lo + hi)/2 +- (hi - lo)/2. \
A probe the instability guard stops is rerun at half the time step (at most twice).";

/// The departure reading's default threshold: the final elastic energy as
/// a fraction of `E_ref` above which a probe has left the eq. 23 helix.
/// A relaxed probe at rest keeps only what the fluid cannot relax (the
/// seed's wavelengths shorter than the kernel, the reason R1 leaves the
/// noise out); a buckled one keeps the bend and twist of its loop. 2 % is
/// a stated choice between the two, not a fit (docs/claims.md, "A critical
/// twist").
pub const DEPARTURE: f64 = 0.02;

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

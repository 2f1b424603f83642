//! What a recorder is ([`Recorder`]) and what it receives: the run's facts
//! when it begins ([`RunFacts`], in [`super::facts`]), one [`Frame`] per due
//! instant, and how the run ended ([`RunEnd`]); the entity names both
//! formats share.

use super::facts::RunFacts;
use crate::diagnostics::Diagnostics;
use crate::error::RecordError;
use crate::rod::{ElasticEnergy, Rod, RodLoads};

/// Entity paths (Rerun) and topic stems (MCAP) shared by all recorders.
pub mod names {
    /// Rod centerline (line strip).
    pub const CENTERLINE: &str = "rod/centerline";
    /// Twist ribbon between `X_k` and `X_k + w D1_k`.
    pub const RIBBON: &str = "rod/ribbon";
    /// Triads as arrows, at every point (hidden at first in the viewers).
    pub const TRIADS: &str = "rod/triads";
    /// Triads at every few points, long enough to read (shown at first).
    pub const TRIAD_SAMPLE: &str = "rod/triad_sample";
    /// Self-contact sites, a labelled point each.
    pub const CONTACTS: &str = "rod/contacts";
    /// The centerline coloured by the twist density (hidden at first).
    pub const TWIST_DENSITY: &str = "rod/twist_density";
    /// The centerline coloured by the curvature (hidden at first).
    pub const CURVATURE: &str = "rod/curvature";
    // The scalar streams' names are in [`schema::FIELDS`].
}

/// Energies of one state, g cm²/s².
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Elastic parts.
    pub elastic: ElasticEnergy,
    /// Fluid kinetic energy; `None` where the fluid has none to record
    /// (Stokes flow has no inertia and no grid): absent, not zero.
    pub kinetic: Option<f64>,
}

impl Energies {
    /// Elastic plus kinetic (the elastic energy alone in Stokes flow).
    pub fn total(&self) -> f64 {
        self.elastic.total() + self.kinetic.unwrap_or(0.0)
    }
}

/// One recorded instant: borrowed read-only from the model, with the clock.
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    /// Steps taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The time step that led here (0 for the initial frame), s.
    pub dt: f64,
    /// Rod state.
    pub rod: &'a Rod,
    /// Strains and midpoint triads of this state.
    pub loads: &'a RodLoads,
    /// Energies.
    pub energies: Energies,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
    /// Write energies and diagnostics for this frame.
    pub scalars: bool,
    /// Draw the rod for this frame (centerline, ribbon, triads; Rerun's
    /// geometry with its strains, Foxglove's `/rod`).
    pub drawing: bool,
    /// Write the full-precision state for this frame (MCAP's `/rod/state`,
    /// a memory recorder's geometry frames).
    pub state: bool,
}

/// How the run ended, told to every recorder in `finish`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEnd {
    /// Last recorded step.
    pub step: u64,
    /// Last recorded time, s.
    pub time: f64,
    /// `None` for a normal end, else the reason the run stopped early.
    pub error: Option<String>,
}

/// A sink for frames. `finish` is called on every exit path.
pub trait Recorder {
    /// Called once before the first frame.
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError>;
    /// Called for every due frame, in step order.
    fn record(&mut self, frame: &Frame) -> Result<(), RecordError>;
    /// Makes everything written so far readable (bounded loss on a crash).
    fn flush(&mut self) -> Result<(), RecordError> {
        Ok(())
    }
    /// Completes the recording.
    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError>;
    /// The file written, if any.
    fn path(&self) -> Option<&std::path::Path> {
        None
    }
}

/// Fails with [`RecordError::NonFinite`] unless every value is finite.
/// Refuses a frame whose positions, triads or strains are not all finite.
pub(crate) fn ensure_geometry_finite(
    path: &std::path::Path,
    frame: &Frame,
) -> Result<(), RecordError> {
    let rod = frame.rod;
    ensure_finite(
        path,
        frame.step,
        "rod position",
        rod.positions.iter().flat_map(|x| x.to_array()),
    )?;
    ensure_finite(
        path,
        frame.step,
        "triad",
        rod.triads.iter().flat_map(|d| d.to_cols_array()),
    )?;
    ensure_finite(
        path,
        frame.step,
        "strain",
        frame.loads.strains.iter().flat_map(|o| o.to_array()),
    )
}

pub(crate) fn ensure_finite(
    path: &std::path::Path,
    step: u64,
    what: &str,
    values: impl IntoIterator<Item = f64>,
) -> Result<(), RecordError> {
    if values.into_iter().all(f64::is_finite) {
        Ok(())
    } else {
        Err(RecordError::NonFinite {
            path: path.to_path_buf(),
            step,
            what: what.to_string(),
        })
    }
}

//! What a recorder is ([`Recorder`]) and what it receives: the run's facts
//! when it begins ([`RunInfo`]), one [`Frame`] per due instant, and how the
//! run ended ([`RunEnd`]); the entity names both formats share.

use crate::diagnostics::Diagnostics;
use crate::error::RecordError;
use crate::grid::Grid;
use crate::rod::{ElasticEnergy, Rod, RodLoads};

/// Entity paths (Rerun) and topic stems (MCAP) shared by all recorders.
pub mod names {
    /// Rod centerline (line strip).
    pub const CENTERLINE: &str = "rod/centerline";
    /// Twist ribbon between `X_k` and `X_k + w D1_k`.
    pub const RIBBON: &str = "rod/ribbon";
    /// Triads as arrows.
    pub const TRIADS: &str = "rod/triads";
    // The scalar streams' names are in [`schema::FIELDS`].
}

/// Which streams a scene records; what no stream needs is not computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Streams {
    /// `rod/centerline`.
    pub centerline: bool,
    /// `rod/ribbon`.
    pub ribbon: bool,
    /// `rod/triads`.
    pub triads: bool,
    /// `energy/*`.
    pub energies: bool,
    /// `diagnostics/*` that cost O(M) (twist, errors, curvature).
    pub diagnostics: bool,
    /// Writhe and contact sites, O(M²).
    pub topology: bool,
}

impl Default for Streams {
    fn default() -> Self {
        Streams {
            centerline: true,
            ribbon: true,
            triads: true,
            energies: true,
            diagnostics: true,
            topology: true,
        }
    }
}

impl Streams {
    /// Names accepted in `record.streams`.
    pub const NAMES: [&'static str; 6] = [
        "centerline",
        "ribbon",
        "triads",
        "energies",
        "diagnostics",
        "topology",
    ];

    /// No stream at all.
    pub fn none() -> Self {
        Streams {
            centerline: false,
            ribbon: false,
            triads: false,
            energies: false,
            diagnostics: false,
            topology: false,
        }
    }

    /// Turns on the stream called `name`; false if the name is unknown.
    pub fn enable(&mut self, name: &str) -> bool {
        match name {
            "centerline" => self.centerline = true,
            "ribbon" => self.ribbon = true,
            "triads" => self.triads = true,
            "energies" => self.energies = true,
            "diagnostics" => self.diagnostics = true,
            "topology" => self.topology = true,
            _ => return false,
        }
        true
    }

    /// The enabled stream names.
    pub fn enabled(&self) -> Vec<&'static str> {
        let flags = [
            self.centerline,
            self.ribbon,
            self.triads,
            self.energies,
            self.diagnostics,
            self.topology,
        ];
        Self::NAMES
            .iter()
            .zip(flags)
            .filter(|(_, f)| *f)
            .map(|(n, _)| *n)
            .collect()
    }

    /// True if any geometry stream is on.
    pub fn geometry(&self) -> bool {
        self.centerline || self.ribbon || self.triads
    }
}

/// What a recorder learns when the run begins.
#[derive(Clone, Debug)]
pub struct RunInfo {
    /// Scene name.
    pub scene_name: String,
    /// One-line description of the scene.
    pub description: String,
    /// The resolved scene as TOML (written into every recording).
    pub scene_toml: String,
    /// The fluid grid.
    pub grid: Grid,
    /// Kernel width `c`, cm.
    pub kernel_width: f64,
    /// Rest length of a rod segment `ds`, cm.
    pub spacing: f64,
    /// Time scheme (its scene-file name, `euler` or `midpoint`).
    pub scheme: String,
    /// Number of rod points.
    pub n_points: usize,
    /// True for a closed rod: recorders draw the segment `M - 1 → 0`.
    pub closed: bool,
    /// Width of the twist ribbon, cm.
    pub ribbon_width: f64,
    /// Length at which triad arrows are drawn, cm.
    pub triad_length: f64,
    /// Recorded streams.
    pub streams: Streams,
    /// Geometry cadence, steps.
    pub every: u64,
    /// Program version.
    pub version: String,
}

/// Energies of one state, g cm²/s².
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// Elastic parts.
    pub elastic: ElasticEnergy,
    /// Fluid kinetic energy.
    pub kinetic: f64,
}

impl Energies {
    /// Elastic plus kinetic.
    pub fn total(&self) -> f64 {
        self.elastic.total() + self.kinetic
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
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError>;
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

//! Recorders: sinks that receive the run's frames (Rerun, MCAP, memory).
//!
//! The [`crate::simulation::Simulation`] decides when a frame is due; a
//! recorder only writes what it is given. Rerun entity paths and MCAP topics
//! share the names in [`names`]; the scalar streams are the table
//! [`crate::stream::FIELDS`].

pub mod mcap_log;
pub mod memory;
pub mod rrd;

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
    // The scalar streams' names are in [`crate::stream::FIELDS`].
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
    /// Fluid model (its scene-file name, `navier-stokes` or `stokes`): a
    /// Stokes recording has no grid, so no fluid kinetic energy.
    pub fluid_model: String,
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

impl RunInfo {
    /// True when the run's fluid lives on a grid (`navier-stokes`), so its
    /// recording holds the fluid kinetic energy.
    pub fn fluid_grid(&self) -> bool {
        self.fluid_model != "stokes"
    }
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
    /// Write geometry for this frame.
    pub geometry: bool,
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

/// The two file formats a run can record to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Rerun `.rrd`.
    Rerun,
    /// MCAP `.mcap` (Foxglove).
    Mcap,
}

impl Format {
    /// The format named by `path`'s extension (case-insensitive), if any.
    pub fn of(path: &std::path::Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "rrd" => Some(Format::Rerun),
            "mcap" => Some(Format::Mcap),
            _ => None,
        }
    }

    /// Short name for messages (`rerun`, `mcap`).
    pub fn name(&self) -> &'static str {
        match self {
            Format::Rerun => "rerun",
            Format::Mcap => "mcap",
        }
    }
}

fn io_error(path: &std::path::Path, e: &std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// The recording a resumed run writes for its scene's output `path`, when
/// it continues from step `step`: a new piece beside the first, which
/// `inspect`, `render` and `plot` read together with it
/// (`recordings/loop.rrd` → `recordings/loop-from-300.rrd`).
pub fn piece_name(path: &std::path::Path, step: u64) -> std::path::PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-from-{step}.{}", ext.to_string_lossy()),
        None => format!("{stem}-from-{step}"),
    };
    path.with_file_name(name)
}

/// A recorder for `path`, chosen by its extension (`.rrd` or `.mcap`);
/// missing parent directories are created. The file itself is created when
/// the run begins.
pub fn open_recorder(path: &std::path::Path) -> Result<Box<dyn Recorder>, RecordError> {
    let format = Format::of(path).ok_or_else(|| RecordError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io_error(parent, &e))?;
    }
    Ok(match format {
        Format::Rerun => Box::new(rrd::RerunRecorder::new(path)),
        Format::Mcap => Box::new(mcap_log::McapRecorder::new(path)),
    })
}

/// Checks before a run that `path` (named by `flag`: `--out` or
/// `record.outputs`) names a known format and can be written
/// ([`crate::output::prepare_output`]: its folders are made). An existing
/// file at `path` is left untouched.
pub fn check_writable(flag: &str, path: &std::path::Path) -> Result<(), RecordError> {
    Format::of(path).ok_or_else(|| RecordError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    crate::output::prepare_output(flag, path)?;
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::piece_name;
    use std::path::Path;

    #[test]
    fn a_resumed_run_writes_its_piece_beside_the_first() {
        assert_eq!(
            piece_name(Path::new("recordings/loop.rrd"), 300),
            Path::new("recordings/loop-from-300.rrd")
        );
        assert_eq!(piece_name(Path::new("run"), 7), Path::new("run-from-7"));
    }
}

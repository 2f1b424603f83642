//! A recording read back: its run's facts, geometry frames and scalar rows
//! ([`Recording`]), whichever format it came from.

use crate::diagnostics::{shape_report, ShapeReport};
use crate::record::schema::{GeometryFrame, ScalarRow};
use crate::record::Format;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The run's facts a recording stores at its start (`ibrod` entity of a
/// Rerun file, `scene` metadata of an MCAP file); each `None` where the
/// file predates it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunMeta {
    /// Kernel width `c`, cm.
    pub kernel_width: Option<f64>,
    /// Rest segment length `ds`, cm.
    pub spacing: Option<f64>,
    /// Grid points per side.
    pub grid_n: Option<usize>,
    /// Side of the periodic box, cm.
    pub box_side: Option<f64>,
    /// Time scheme (`euler`, `midpoint`).
    pub scheme: Option<String>,
}

/// What drawing a recorded rod needs of its run, cm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawFacts {
    /// Kernel width `c` (the tube radius and contact distance).
    pub kernel_width: f64,
    /// Rest segment length `ds`.
    pub spacing: f64,
    /// Side of the periodic box.
    pub box_side: f64,
    /// Twist ribbon width.
    pub ribbon_width: f64,
    /// Triad arrow length.
    pub triad_length: f64,
}

impl Recording {
    /// The facts [`DrawFacts`] lists, from the recording's metadata; a file
    /// without them (written by an older ibrod) falls back to validating its
    /// embedded scene, which fails if the scene no longer validates.
    pub fn draw_facts(&self) -> Result<DrawFacts, crate::error::SceneError> {
        let m = &self.run;
        if let (Some(c), Some(ds), Some(side), Some(w), Some(l)) = (
            m.kernel_width,
            m.spacing,
            m.box_side,
            self.ribbon_width,
            self.triad_length,
        ) {
            return Ok(DrawFacts {
                kernel_width: c,
                spacing: ds,
                box_side: side,
                ribbon_width: w,
                triad_length: l,
            });
        }
        let scene =
            crate::scene::Scene::from_toml(&self.scene_toml, &self.path.display().to_string())
                .and_then(|s| s.validate())?;
        let model = &scene.model;
        Ok(DrawFacts {
            kernel_width: model.kernel_cells as f64 * model.grid.h,
            spacing: model.geometry.spacing(),
            box_side: model.grid.side,
            ribbon_width: scene.ribbon_width,
            triad_length: scene.triad_length,
        })
    }

    /// The shape of recorded frame `frame` ([`shape_report`], the same
    /// description a run's summary gives of its final state), with the
    /// kernel width and spacing of `facts`.
    pub fn shape_of(&self, frame: &GeometryFrame, facts: &DrawFacts) -> ShapeReport {
        shape_report(
            &frame.positions,
            &frame.strains,
            facts.spacing,
            facts.kernel_width,
            self.closed,
        )
    }

    /// [`Recording::shape_of`] with the recording's own facts; `None` when
    /// it has none (an older file whose scene no longer validates).
    pub(crate) fn shape_of_frame(&self, frame: &GeometryFrame) -> Option<ShapeReport> {
        self.draw_facts()
            .ok()
            .map(|facts| self.shape_of(frame, &facts))
    }

    /// The last geometry frame and its shape.
    pub(crate) fn last_shape(&self) -> Option<(&GeometryFrame, ShapeReport)> {
        let f = self.geometry.last()?;
        Some((f, self.shape_of_frame(f)?))
    }
}

/// The twist-ribbon vertices of one geometry frame: `X_0, X_0 + w D1_0, X_1, ...`.
#[derive(Clone, Debug, PartialEq)]
pub struct RibbonFrame {
    /// Step.
    pub step: u64,
    /// Vertices, two per point.
    pub vertices: Vec<DVec3>,
}

/// A recording read back from a file.
#[derive(Clone, Debug)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: Format,
    /// Scene name.
    pub scene_name: String,
    /// Scene description.
    pub description: String,
    /// The resolved scene as TOML.
    pub scene_toml: String,
    /// Version of the program that wrote it.
    pub version: String,
    /// Recorded streams (names of [`crate::record::Streams::NAMES`]).
    pub streams: Vec<String>,
    /// Rerun entity paths or MCAP topics present, sorted.
    pub channels: Vec<String>,
    /// Triad arrow length, cm (if known).
    pub triad_length: Option<f64>,
    /// Ribbon width, cm (if known).
    pub ribbon_width: Option<f64>,
    /// The run's facts stored at the start of the recording (absent in
    /// files written before ibrod stored them).
    pub run: RunMeta,
    /// True for a closed rod (segment `M - 1 → 0`); `positions` hold each
    /// point once.
    pub closed: bool,
    /// Geometry frames in step order. Rerun files give f32 values widened
    /// to f64; MCAP files give the full precision.
    pub geometry: Vec<GeometryFrame>,
    /// Ribbon vertices of the frames that have a ribbon, in step order.
    pub ribbons: Vec<RibbonFrame>,
    /// Scalar rows in step order (values not recorded are zero / `None`).
    pub scalars: Vec<ScalarRow>,
    /// True when the file has no footer (the writer was killed).
    pub truncated: bool,
    /// The error the run stopped with, if it recorded one.
    pub run_error: Option<String>,
}

impl Recording {
    pub(crate) fn empty(path: &Path, format: Format) -> Self {
        Recording {
            path: path.to_path_buf(),
            format,
            scene_name: String::new(),
            description: String::new(),
            scene_toml: String::new(),
            version: String::new(),
            streams: Vec::new(),
            channels: Vec::new(),
            triad_length: None,
            ribbon_width: None,
            run: RunMeta::default(),
            closed: false,
            geometry: Vec::new(),
            ribbons: Vec::new(),
            scalars: Vec::new(),
            truncated: false,
            run_error: None,
        }
    }

    /// Time range over all rows and frames, s.
    pub fn time_range(&self) -> Option<(f64, f64)> {
        self.range_of(|r| r.time, |g| g.time, f64::min, f64::max)
    }

    /// Step range over all rows and frames.
    pub fn step_range(&self) -> Option<(u64, u64)> {
        self.range_of(|r| r.step, |g| g.step, u64::min, u64::max)
    }

    /// The smallest and largest of `row(r)` and `frame(g)` over all rows
    /// and frames.
    fn range_of<T: Copy>(
        &self,
        row: impl Fn(&ScalarRow) -> T,
        frame: impl Fn(&GeometryFrame) -> T,
        min: fn(T, T) -> T,
        max: fn(T, T) -> T,
    ) -> Option<(T, T)> {
        let all = self
            .scalars
            .iter()
            .map(row)
            .chain(self.geometry.iter().map(frame));
        all.fold(None, |acc, t| match acc {
            None => Some((t, t)),
            Some((a, b)) => Some((min(a, t), max(b, t))),
        })
    }

    /// The scalar row of `step`, if recorded.
    pub fn scalar_row(&self, step: u64) -> Option<&ScalarRow> {
        self.scalars
            .binary_search_by_key(&step, |r| r.step)
            .ok()
            .map(|i| &self.scalars[i])
    }

    /// The geometry frame of exactly `step`.
    pub fn frame_at_step(&self, step: u64) -> Option<&GeometryFrame> {
        self.geometry.iter().find(|g| g.step == step)
    }

    /// The geometry frame nearest to time `t`.
    pub fn frame_near_time(&self, t: f64) -> Option<&GeometryFrame> {
        self.geometry
            .iter()
            .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
    }
}

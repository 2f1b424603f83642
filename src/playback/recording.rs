//! A recording read back: its run's facts, geometry frames and scalar rows
//! ([`Recording`]), whichever format it came from.

use crate::diagnostics::{shape_report, ShapeReport};
use crate::error::RecordError;
use crate::record::facts::{current_keys, RunFacts, TOML_KEY};
use crate::record::schema::{GeometryFrame, ScalarRow};
use crate::record::Format;
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

impl DrawFacts {
    /// What drawing needs of the run's facts.
    pub fn of(facts: &RunFacts) -> DrawFacts {
        DrawFacts {
            kernel_width: facts.kernel_width,
            spacing: facts.spacing,
            box_side: facts.box_side,
            ribbon_width: facts.ribbon_width,
            triad_length: facts.triad_length,
        }
    }
}

/// The run's facts of a recording from the map of texts it stores
/// ([`RunFacts::texts`]), and whether they are complete. A field the file
/// lacks (an older ibrod stored fewer) is taken from the file's own scene
/// when that still validates; a field neither has is left at
/// [`RunFacts::unknown`]'s value and the facts are incomplete. A field the
/// file holds that does not read as its type is refused.
pub(crate) fn facts_of(
    path: &Path,
    stored: &BTreeMap<String, String>,
) -> Result<(RunFacts, bool), RecordError> {
    let mut texts = match stored.get(TOML_KEY) {
        Some(toml) => crate::scene::Scene::from_toml(toml, &path.display().to_string())
            .and_then(|s| s.validate())
            .map(|scene| {
                // The program that wrote the file is not the one reading it.
                let facts = RunFacts {
                    version: String::new(),
                    ..scene.run_facts()
                };
                facts.texts()
            })
            .unwrap_or_default(),
        None => BTreeMap::new(),
    };
    texts.extend(current_keys(stored));
    if let Ok(facts) = RunFacts::from_texts(&texts) {
        return Ok((facts, true));
    }
    let mut all = RunFacts::unknown().texts();
    all.extend(texts);
    RunFacts::from_texts(&all)
        .map(|facts| (facts, false))
        .map_err(|e| RecordError::Malformed {
            path: path.to_path_buf(),
            reason: format!("the run's facts: {e}"),
        })
}

impl Recording {
    /// The facts [`DrawFacts`] lists, from the recording's facts (completed
    /// from its scene where an older file lacks some); a file whose facts
    /// are incomplete fails with the error of its scene, or with a scene
    /// error saying none was stored.
    pub fn draw_facts(&self) -> Result<DrawFacts, crate::error::SceneError> {
        if self.facts_complete {
            return Ok(DrawFacts::of(&self.facts));
        }
        let origin = self.path.display().to_string();
        crate::scene::Scene::from_toml(&self.facts.scene_toml, &origin)
            .and_then(|s| s.validate())?;
        Err(crate::error::SceneError::Parse {
            origin,
            message: "the recording stores neither the run's facts nor a scene".into(),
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
            self.facts.closed,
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
    /// The run's facts stored at the start of the recording (see
    /// [`facts_of`]): scene name and TOML, version, streams, grid, kernel
    /// width, whether the rod is closed (segment `M - 1 → 0`; `positions`
    /// hold each point once), ...
    pub facts: RunFacts,
    /// True when every fact was stored (or completed from the stored
    /// scene); false leaves the missing ones at [`RunFacts::unknown`].
    pub facts_complete: bool,
    /// Rerun entity paths or MCAP topics present, sorted.
    pub channels: Vec<String>,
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
            facts: RunFacts::unknown(),
            facts_complete: false,
            channels: Vec::new(),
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

    /// The geometry frame nearest to time `t`, when `t` is within the
    /// recorded frames (up to half a frame's interval before the first or
    /// after the last); otherwise why not, in words: a time past the end of
    /// the run is refused, not answered with the last frame.
    pub fn frame_in_time(&self, t: f64) -> Result<&GeometryFrame, String> {
        let (Some(first), Some(last)) = (self.geometry.first(), self.geometry.last()) else {
            return Err("the recording has no geometry frames".into());
        };
        let n = self.geometry.len();
        let (before, after) = if n > 1 {
            (
                0.5 * (self.geometry[1].time - first.time),
                0.5 * (last.time - self.geometry[n - 2].time),
            )
        } else {
            (0.0, 0.0)
        };
        let slack = 1e-9 * last.time.abs().max(1.0);
        if !(t >= first.time - before - slack && t <= last.time + after + slack) {
            return Err(format!(
                "outside the recording: its geometry frames span t = {:.4} to {:.4} s (steps {} to {})",
                first.time, last.time, first.step, last.step
            ));
        }
        self.frame_near_time(t)
            .ok_or_else(|| "the recording has no geometry frames".into())
    }

    /// The geometry frame nearest to time `t`.
    pub fn frame_near_time(&self, t: f64) -> Option<&GeometryFrame> {
        self.geometry
            .iter()
            .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
    }
}

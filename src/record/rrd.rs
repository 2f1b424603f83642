//! Rerun (.rrd) recorder.
//!
//! Timelines: `step` (sequence) and `sim_time` (a duration timeline shown in
//! seconds). The wall-clock `log_time` timeline is switched off and no
//! recording start time is written, so the logged content depends only on the
//! run (Rerun's row and chunk ids still carry their own clocks, so the bytes
//! differ between runs).
//!
//! Entities, see [`crate::record::names`] for the shared ones:
//! - `rod/centerline` LineStrips3D, `rod/ribbon` Mesh3D, `rod/triads` Arrows3D
//!   (per point D1 red, D2 green, D3 blue, in that order, of length
//!   `triad_length`), `rod/strains` (per segment `[Ω1, Ω2, Ω3]` as an
//!   `AnyValues` component `strains`, f32), on every geometry frame;
//! - the scalar fields of [`crate::record::schema::FIELDS`] (`energy/<part>`,
//!   `diagnostics/<name>`, `time/step`) as Scalars on every scalar frame;
//! - static: `box` (Boxes3D, the periodic cube), view coordinates at `/`,
//!   SeriesLines styles, `scene` (TextDocument with the resolved scene TOML),
//!   `ibrod` (the run's facts, [`crate::record::RunFacts::texts`], a text
//!   component each: scene name, version, triad length, ...), and a
//!   blueprint (3D view of `rod/**` and `box` beside a time series view of
//!   `energy/**`);
//! - `log` (TextLog) when the run stopped with an error.

use super::facts::{RunFacts, TOML_KEY};
use super::sink::{ensure_finite, ensure_geometry_finite, names, Frame, Recorder, RunEnd};
use crate::error::RecordError;
use crate::record::schema::{Group, ScalarRow, FIELDS};
use glam::DVec3;
use rerun::blueprint::{Blueprint, Horizontal, Spatial3DView, TimeSeriesView};
use rerun::{
    AnyValues, Arrows3D, Boxes3D, Color, EntityPath, LineStrips3D, Mesh3D, RecordingStream,
    RecordingStreamBuilder, Scalars, SeriesLines, TextDocument, TextLog, ViewCoordinates,
};
use std::path::{Path, PathBuf};

/// Application id of every ibrod recording.
pub const APPLICATION_ID: &str = "ibrod";
/// The sequence timeline.
pub const TIMELINE_STEP: &str = "step";
/// The simulated-time timeline (a duration, in seconds).
pub const TIMELINE_TIME: &str = "sim_time";
/// Per-segment strains.
pub const STRAINS: &str = "rod/strains";
/// Component name of the strains in [`STRAINS`].
pub const STRAINS_COMPONENT: &str = "strains";
/// Static outline of the periodic box.
pub const BOX: &str = "box";
/// Static resolved scene (TextDocument).
pub const SCENE: &str = "scene";
/// Static run facts (AnyValues).
pub const RUN_INFO: &str = "ibrod";
/// Error log at the end of a failed run.
pub const LOG: &str = "log";

const D_COLORS: [[u8; 3]; 3] = [[230, 40, 40], [40, 200, 40], [50, 90, 240]];
const CENTERLINE_COLOR: [u8; 3] = [240, 200, 60];
const RIBBON_COLOR: [u8; 4] = [90, 170, 230, 255];

/// Writes a run to a Rerun `.rrd` file.
pub struct RerunRecorder {
    path: PathBuf,
    rec: Option<RecordingStream>,
    info: Option<RunFacts>,
    /// The entity path of each [`FIELDS`] entry.
    scalar_paths: Vec<EntityPath>,
    // Scratch buffers, reused across frames.
    points: Vec<[f32; 3]>,
    ribbon: Vec<[f32; 3]>,
    ribbon_indices: Vec<[u32; 3]>,
    origins: Vec<[f32; 3]>,
    vectors: Vec<[f32; 3]>,
    colors: Vec<Color>,
    strains: Vec<[f32; 3]>,
}

fn f32x3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn color(c: [u8; 3]) -> Color {
    Color::from_rgb(c[0], c[1], c[2])
}

impl RerunRecorder {
    /// A recorder that will write `path` when the run begins.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RerunRecorder {
            path: path.into(),
            rec: None,
            info: None,
            scalar_paths: FIELDS.iter().map(|f| EntityPath::from(f.path)).collect(),
            points: Vec::new(),
            ribbon: Vec::new(),
            ribbon_indices: Vec::new(),
            origins: Vec::new(),
            vectors: Vec::new(),
            colors: Vec::new(),
            strains: Vec::new(),
        }
    }

    fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Rerun {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    /// An error of the Rerun SDK in words. Its file writer runs on a thread
    /// of its own and passes on only an OS error met while flushing ("…
    /// (os error 28)": said in words); one it met while writing ends the
    /// thread with "shut down prematurely" and nothing more, so a full disk
    /// is then found by probing the file's folder.
    fn sdk_err(&self, e: impl std::fmt::Display) -> RecordError {
        let text = e.to_string();
        let words = crate::output::text_in_words(&text);
        let reason = if words != text {
            words
        } else {
            match crate::output::space_probe(&self.path) {
                Some(io) => format!("{} ({text})", crate::output::in_words(&io)),
                None => text,
            }
        };
        RecordError::Rerun {
            path: self.path.clone(),
            reason,
        }
    }

    fn stream(&self) -> Result<&RecordingStream, RecordError> {
        self.rec
            .as_ref()
            .ok_or_else(|| self.err("the recording was not begun (or is already finished)"))
    }

    /// The blueprint: the 3D view of the rod beside the energy plot.
    fn blueprint() -> Blueprint {
        let view3d = Spatial3DView::new("rod")
            .with_origin("/")
            .with_contents(["+ /rod/**", "+ /box"]);
        let energy = TimeSeriesView::new("energy")
            .with_origin("/energy")
            .with_contents(["+ /energy/**"]);
        Blueprint::new(
            Horizontal::new([view3d.into(), energy.into()]).with_column_shares([0.6, 0.4]),
        )
        .with_auto_views(false)
    }

    fn log_static(&self, info: &RunFacts) -> Result<(), RecordError> {
        let rec = self.stream()?;
        rec.log_static("/", &ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(|e| self.sdk_err(e))?;
        let s = info.box_side as f32;
        rec.log_static(
            BOX,
            &Boxes3D::from_mins_and_sizes([[0.0f32, 0.0, 0.0]], [[s, s, s]])
                .with_colors([Color::from_rgb(160, 160, 160)]),
        )
        .map_err(|e| self.sdk_err(e))?;
        rec.log_static(SCENE, &TextDocument::new(info.scene_toml.as_str()))
            .map_err(|e| self.sdk_err(e))?;
        // The facts' map, a text component each; the scene TOML is the
        // `scene` document above.
        let mut facts = AnyValues::default();
        for (name, text) in info.texts() {
            if name != TOML_KEY {
                let name =
                    rerun::ComponentIdentifier::try_new(&name).map_err(|e| self.sdk_err(e))?;
                facts = facts.with_component::<rerun::components::Text>(name, [text]);
            }
        }
        rec.log_static(RUN_INFO, &facts)
            .map_err(|e| self.sdk_err(e))?;
        for (path, f) in self.scalar_paths.iter().zip(&FIELDS) {
            if f.recorded(&info.streams, info.closed) {
                let mut style = SeriesLines::new().with_names([f.name]);
                if let Some(c) = f.color {
                    style = style.with_colors([color(c)]);
                }
                rec.log_static(path.clone(), &style)
                    .map_err(|e| self.sdk_err(e))?;
            }
        }
        Ok(())
    }

    fn log_geometry(&mut self, info: &RunFacts, frame: &Frame) -> Result<(), RecordError> {
        let rod = frame.rod;
        ensure_geometry_finite(&self.path, frame)?;
        let Some(rec) = self.rec.clone() else {
            return Err(self.err("the recording was not begun (or is already finished)"));
        };
        let streams = info.streams;
        if streams.centerline {
            self.points.clear();
            self.points.extend(rod.positions.iter().map(|x| f32x3(*x)));
            if rod.closed {
                // The closing segment M-1 → 0 (readers drop the repeated point).
                self.points.push(f32x3(rod.positions[0]));
            }
            rec.log(
                names::CENTERLINE,
                &LineStrips3D::new([self.points.iter().copied()])
                    .with_colors([color(CENTERLINE_COLOR)]),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        if streams.ribbon {
            let w = info.ribbon_width;
            self.ribbon.clear();
            self.ribbon_indices.clear();
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                self.ribbon.push(f32x3(*x));
                self.ribbon.push(f32x3(*x + w * d.x_axis));
            }
            for k in 0..rod.n_segments() as u32 {
                let a = 2 * k;
                // The closing segment's quad joins the last pair to the first.
                let b = 2 * rod.next(k as usize) as u32;
                self.ribbon_indices.push([a, a + 1, b]);
                self.ribbon_indices.push([a + 1, b + 1, b]);
            }
            let c = RIBBON_COLOR;
            rec.log(
                names::RIBBON,
                &Mesh3D::new(self.ribbon.iter().copied())
                    .with_triangle_indices(self.ribbon_indices.iter().copied())
                    .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(
                        c[0], c[1], c[2], c[3],
                    )),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        if streams.triads {
            let l = info.triad_length;
            self.origins.clear();
            self.vectors.clear();
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                for axis in [d.x_axis, d.y_axis, d.z_axis] {
                    self.origins.push(f32x3(*x));
                    self.vectors.push(f32x3(l * axis));
                }
            }
            if self.colors.len() != self.vectors.len() {
                self.colors = (0..self.vectors.len())
                    .map(|i| color(D_COLORS[i % 3]))
                    .collect();
            }
            rec.log(
                names::TRIADS,
                &Arrows3D::from_vectors(self.vectors.iter().copied())
                    .with_origins(self.origins.iter().copied())
                    .with_colors(self.colors.iter().copied()),
            )
            .map_err(|e| self.sdk_err(e))?;
        }
        self.strains.clear();
        self.strains
            .extend(frame.loads.strains.iter().map(|o| f32x3(*o)));
        rec.log(
            STRAINS,
            &AnyValues::default().with_component::<rerun::components::Vector3D>(
                STRAINS_COMPONENT,
                self.strains.iter().copied(),
            ),
        )
        .map_err(|e| self.sdk_err(e))?;
        Ok(())
    }

    fn log_scalars(&self, info: &RunFacts, frame: &Frame) -> Result<(), RecordError> {
        let rec = self.stream()?;
        let row = ScalarRow::of_frame(frame, &info.streams, info.closed);
        for group in [Group::Energies, Group::Diagnostics] {
            let what = if group == Group::Energies {
                "energy"
            } else {
                "diagnostic"
            };
            ensure_finite(
                &self.path,
                frame.step,
                what,
                row.recorded()
                    .filter(|(f, _)| (f.group == Group::Energies) == (group == Group::Energies))
                    .map(|(_, v)| v),
            )?;
        }
        for (path, v) in self.scalar_paths.iter().zip(row.values) {
            if let Some(v) = v {
                rec.log(path.clone(), &Scalars::single(v))
                    .map_err(|e| self.sdk_err(e))?;
            }
        }
        Ok(())
    }
}

impl Recorder for RerunRecorder {
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError> {
        let rec = RecordingStreamBuilder::new(APPLICATION_ID)
            // Ignore the RERUN environment variable: a file was asked for.
            .enabled(true)
            // An explicit id suppresses the automatic properties chunk, which
            // would carry the wall-clock start time.
            .recording_id(rerun::external::re_log_types::RecordingId::random())
            .with_blueprint(Self::blueprint())
            .save(&self.path)
            .map_err(|e| self.sdk_err(e))?;
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        rec.send_recording_name(info.scene_name.as_str())
            .map_err(|e| self.sdk_err(e))?;
        self.rec = Some(rec);
        self.info = Some(info.clone());
        self.log_static(info)?;
        // The static entities (scene, triad length, ...) go to the file
        // first, so that even a killed run's file can be read back.
        self.flush()
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let Some(info) = self.info.clone() else {
            return Err(self.err("record called before begin"));
        };
        {
            let rec = self.stream()?;
            rec.set_time_sequence(TIMELINE_STEP, frame.step as i64);
            rec.set_duration_secs(TIMELINE_TIME, frame.time);
        }
        if frame.drawing && info.streams.geometry() {
            self.log_geometry(&info, frame)?;
        }
        if frame.scalars {
            self.log_scalars(&info, frame)?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        match &self.rec {
            Some(rec) => rec.flush_blocking().map_err(|e| self.sdk_err(e)),
            None => Ok(()),
        }
    }

    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError> {
        let Some(rec) = self.rec.take() else {
            return Ok(());
        };
        let mut result = Ok(());
        if let Some(error) = &end.error {
            rec.set_time_sequence(TIMELINE_STEP, end.step as i64);
            if end.time.is_finite() {
                rec.set_duration_secs(TIMELINE_TIME, end.time);
            }
            result = rec
                .log(
                    LOG,
                    &TextLog::new(format!("run stopped: {error}"))
                        .with_level(rerun::TextLogLevel::ERROR),
                )
                .map_err(|e| self.sdk_err(e));
        }
        let flushed = rec.flush_blocking().map_err(|e| self.sdk_err(e));
        // Dropping the last handle closes the file sink, which writes the footer.
        drop(rec);
        result.and(flushed)
    }

    fn path(&self) -> Option<&Path> {
        Some(&self.path)
    }
}

//! Reading recordings back (both formats) and `ibrod inspect`.
//!
//! [`read_recording`] turns a `.rrd` or `.mcap` file into one [`Recording`]
//! (of the row and frame types of [`crate::stream`]); [`inspect`] renders the text
//! (or JSON) that `ibrod inspect FILE` prints. A file without its footer,
//! as left by a killed run, reads as far as it goes and is reported with
//! `truncated: true`, not as an error.

pub mod mcap_read;
pub mod rrd_read;

use crate::diagnostics::{shape_report, ShapeReport};
use crate::error::RecordError;
use crate::record::Format;
use crate::stream::{GeometryFrame, Group, ScalarRow, Topic, FIELDS};
use glam::DVec3;
use serde_json::{json, Value};
use std::fmt::Write as _;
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
    /// Fluid model (`navier-stokes`, `stokes`).
    pub fluid_model: Option<String>,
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
    fn shape_of_frame(&self, frame: &GeometryFrame) -> Option<ShapeReport> {
        self.draw_facts()
            .ok()
            .map(|facts| self.shape_of(frame, &facts))
    }

    /// The last geometry frame and its shape.
    fn last_shape(&self) -> Option<(&GeometryFrame, ShapeReport)> {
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
    fn empty(path: &Path, format: Format) -> Self {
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

/// Reads a `.rrd` or `.mcap` recording, chosen by extension.
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    match Format::of(path) {
        Some(Format::Rerun) => rrd_read::read(path),
        Some(Format::Mcap) => mcap_read::read(path),
        None => Err(RecordError::UnknownFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Reads the pieces of one run (a run and the runs resumed from its
/// checkpoints, in any order) as one timeline: the pieces are ordered by
/// their first step, and each piece contributes the rows and frames after
/// the last step of the piece before it (a resumed run's first frame repeats
/// the step it resumed at). Every piece must record the same resolved scene.
/// One path reads as [`read_recording`].
pub fn read_pieces(paths: &[PathBuf]) -> Result<Recording, RecordError> {
    let mut pieces = Vec::with_capacity(paths.len());
    for p in paths {
        pieces.push(read_recording(p)?);
    }
    join_pieces(pieces)
}

/// Joins recordings read by [`read_pieces`] (see there).
pub fn join_pieces(mut pieces: Vec<Recording>) -> Result<Recording, RecordError> {
    let first_step = |r: &Recording| r.step_range().map(|(a, _)| a).unwrap_or(0);
    pieces.sort_by_key(first_step);
    let mut pieces = pieces.into_iter();
    let Some(mut whole) = pieces.next() else {
        return Err(RecordError::Io {
            path: PathBuf::new(),
            reason: "no recording given".into(),
        });
    };
    for piece in pieces {
        if piece.scene_toml != whole.scene_toml {
            return Err(RecordError::Io {
                path: piece.path.clone(),
                reason: format!(
                    "not a piece of the same run as {}: the recorded scenes differ",
                    whole.path.display()
                ),
            });
        }
        let last = whole.step_range().map(|(_, b)| b).unwrap_or(0);
        whole
            .scalars
            .extend(piece.scalars.into_iter().filter(|r| r.step > last));
        whole
            .geometry
            .extend(piece.geometry.into_iter().filter(|g| g.step > last));
        whole
            .ribbons
            .extend(piece.ribbons.into_iter().filter(|g| g.step > last));
        whole.truncated = piece.truncated;
        whole.run_error = piece.run_error;
    }
    Ok(whole)
}

/// What `ibrod inspect` prints.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InspectOptions {
    /// `--step N`: the geometry frame of step N.
    pub step: Option<u64>,
    /// `--time T`: the geometry frame nearest to T seconds.
    pub time: Option<f64>,
    /// `--point K`: point K, through all frames (or in the chosen frame).
    pub point: Option<usize>,
    /// `--json`: machine-readable output at full precision.
    pub json: bool,
}

/// The text of `ibrod inspect FILE` with `options`.
pub fn inspect(path: &Path, options: &InspectOptions) -> Result<String, RecordError> {
    let rec = read_recording(path)?;
    inspect_recording(&rec, options)
}

/// Like [`inspect`], for a recording already read.
pub fn inspect_recording(rec: &Recording, options: &InspectOptions) -> Result<String, RecordError> {
    let query = |reason: String| RecordError::Query {
        path: rec.path.clone(),
        reason,
    };
    let frame = match (options.step, options.time) {
        (Some(_), Some(_)) => return Err(query("give --step or --time, not both".to_string())),
        (Some(step), None) => Some(rec.frame_at_step(step).ok_or_else(|| {
            query(format!(
                "no geometry frame at step {step}; recorded steps: {}",
                step_list(rec)
            ))
        })?),
        (None, Some(t)) => {
            if !t.is_finite() {
                return Err(query(format!("--time {t} is not a time")));
            }
            Some(
                rec.frame_near_time(t)
                    .ok_or_else(|| query("the recording has no geometry frames".to_string()))?,
            )
        }
        (None, None) => None,
    };
    if let Some(k) = options.point {
        let n = rec.geometry.first().map(|g| g.positions.len()).unwrap_or(0);
        if k >= n {
            return Err(query(format!(
                "--point {k}: the rod has {n} points (0..{})",
                n.saturating_sub(1)
            )));
        }
    }
    let mut out = String::new();
    if options.json {
        let v = match (frame, options.point) {
            (Some(f), point) => frame_json(rec, f, point),
            (None, Some(k)) => point_json(rec, k),
            (None, None) => summary_json(rec),
        };
        out = serde_json::to_string_pretty(&v).map_err(|e| query(e.to_string()))?;
        out.push('\n');
        return Ok(out);
    }
    if rec.truncated {
        let _ = writeln!(out, "{}", truncation_warning(rec));
    }
    match (frame, options.point) {
        (Some(f), point) => frame_text(&mut out, rec, f, point),
        (None, Some(k)) => point_text(&mut out, rec, k),
        (None, None) => summary_text(&mut out, rec),
    }
    Ok(out)
}

fn step_list(rec: &Recording) -> String {
    let steps: Vec<String> = rec.geometry.iter().map(|g| g.step.to_string()).collect();
    if steps.len() <= 12 {
        steps.join(", ")
    } else {
        format!(
            "{}, ..., {} ({} frames)",
            steps[..6].join(", "),
            steps[steps.len() - 3..].join(", "),
            steps.len()
        )
    }
}

fn truncation_warning(rec: &Recording) -> String {
    let last = match (rec.step_range(), rec.time_range()) {
        (Some((_, s)), Some((_, t))) => format!("; it ends at step {s} (t = {t:.6} s)"),
        _ => String::new(),
    };
    format!("WARNING: {} is truncated (no footer: the writing run was killed or is still running){last}", rec.path.display())
}

fn summary_text(out: &mut String, rec: &Recording) {
    let _ = writeln!(
        out,
        "file:      {} ({})",
        rec.path.display(),
        rec.format.name()
    );
    let _ = writeln!(
        out,
        "scene:     {}{}",
        rec.scene_name,
        if rec.description.is_empty() {
            String::new()
        } else {
            format!(" — {}", rec.description)
        }
    );
    if !rec.version.is_empty() {
        let _ = writeln!(out, "written by ibrod {}", rec.version);
    }
    let n = rec.geometry.first().map(|g| g.positions.len()).unwrap_or(0);
    match (rec.geometry.first(), rec.geometry.last()) {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                out,
                "geometry:  {} frames of {n} points{}, steps {}..{}, t = {:.6}..{:.6} s",
                rec.geometry.len(),
                if rec.closed { " (closed rod)" } else { "" },
                a.step,
                b.step,
                a.time,
                b.time
            );
        }
        _ => {
            let _ = writeln!(out, "geometry:  none");
        }
    }
    match (rec.scalars.first(), rec.scalars.last()) {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                out,
                "scalars:   {} rows, steps {}..{}, t = {:.6}..{:.6} s",
                rec.scalars.len(),
                a.step,
                b.step,
                a.time,
                b.time
            );
        }
        _ => {
            let _ = writeln!(out, "scalars:   none");
        }
    }
    if let Some((a, b)) = rec.time_range() {
        let _ = writeln!(out, "time:      {a:.6} .. {b:.6} s");
    }
    let _ = writeln!(
        out,
        "streams:   {}",
        if rec.streams.is_empty() {
            "(unknown)".to_string()
        } else {
            rec.streams.join(", ")
        }
    );
    let label = match rec.format {
        Format::Rerun => "entities",
        Format::Mcap => "topics",
    };
    let _ = writeln!(
        out,
        "{label}:{}{}",
        " ".repeat(10usize.saturating_sub(label.len() + 1)),
        rec.channels.join(", ")
    );
    if let Some((f, r)) = rec.last_shape() {
        let _ = write!(out, "last frame (step {}): ", f.step);
        shape_line(out, &r);
    }
    if let Some(last) = rec.scalars.last() {
        let _ = write!(out, "energies at step {}:", last.step);
        for (f, v) in last.recorded().filter(|(f, _)| f.group == Group::Energies) {
            let _ = write!(out, " {}={v:.6e}", f.name);
        }
        let _ = writeln!(out);
    }
    if let Some(err) = &rec.run_error {
        let _ = writeln!(out, "run error: {err}");
    }
    if rec.truncated {
        let _ = writeln!(out, "truncated: yes");
    }
}

/// `shape: loop (1 contact site at points 31-68), mean curvature … 1/cm`
/// and the helix fit of a helix or ring.
fn shape_line(out: &mut String, r: &ShapeReport) {
    let _ = write!(
        out,
        "shape: {}, mean curvature {:.6e} 1/cm",
        r.describe(),
        r.mean_curvature
    );
    if let Some(h) = &r.helix {
        let _ = write!(
            out,
            ", helix radius {:.6e} cm, rise {:.6e} cm/rad",
            h.radius, h.rise_per_radian
        );
    }
    let _ = writeln!(out);
}

/// [`ShapeReport`] as JSON.
fn shape_json(r: &ShapeReport) -> Value {
    json!({
        "shape": r.shape.name(),
        "contact_sites": crate::stream::contact_sites_json(&r.contacts),
        "mean_curvature": r.mean_curvature,
        "helix": r.helix.as_ref().map(crate::stream::helix_json),
    })
}

fn v3(v: DVec3) -> String {
    format!("{:>13.6e} {:>13.6e} {:>13.6e}", v.x, v.y, v.z)
}

fn frame_text(out: &mut String, rec: &Recording, f: &GeometryFrame, point: Option<usize>) {
    let _ = writeln!(
        out,
        "step {}  t = {:.9} s  ({} points, {})",
        f.step,
        f.time,
        f.positions.len(),
        rec.format.name()
    );
    let _ = writeln!(
        out,
        "{:>5} | {:^41} | {:^41} | {:^41} | {:^41} | {:^41}",
        "k", "X (cm)", "D1", "D2", "D3", "Omega1..3 of segment k (1/cm)"
    );
    let range: Vec<usize> = match point {
        Some(k) => vec![k],
        None => (0..f.positions.len()).collect(),
    };
    for k in range {
        let _ = writeln!(out, "{k:>5} | {}", point_columns(f, k));
    }
    if let Some(r) = rec.shape_of_frame(f) {
        shape_line(out, &r);
    }
    match rec.scalar_row(f.step) {
        Some(r) => {
            let _ = write!(out, "energies:");
            for (f, v) in r.recorded().filter(|(f, _)| f.group == Group::Energies) {
                let _ = write!(out, " {}={v:.9e}", f.name);
            }
            let _ = writeln!(out);
            let _ = write!(out, "diagnostics:");
            for (f, v) in r.recorded().filter(|(f, _)| f.group != Group::Energies) {
                if f.integer {
                    let _ = write!(out, " {}={v}", f.name);
                } else {
                    let _ = write!(out, " {}={v:.9e}", f.name);
                }
            }
            let _ = writeln!(out);
        }
        None => {
            let _ = writeln!(out, "energies: not recorded at step {}", f.step);
        }
    }
}

/// `X | D1 | D2 | D3 | Ω` of point `k` of a frame; `-` where the frame has
/// no such point (`--point` is checked against the first frame only, and a
/// frame of a damaged file may hold fewer points).
fn point_columns(f: &GeometryFrame, k: usize) -> String {
    let dash = || format!("{:>41}", "-");
    let (d1, d2, d3) = match f.triads.get(k) {
        Some(d) => (v3(d.x_axis), v3(d.y_axis), v3(d.z_axis)),
        None => (dash(), dash(), dash()),
    };
    let strain = f.strains.get(k).map(|o| v3(*o)).unwrap_or_else(dash);
    let x = f.positions.get(k).map(|x| v3(*x)).unwrap_or_else(dash);
    format!("{x} | {d1:>41} | {d2:>41} | {d3:>41} | {strain:>41}")
}

fn point_text(out: &mut String, rec: &Recording, k: usize) {
    let _ = writeln!(
        out,
        "point {k} through {} frames ({})",
        rec.geometry.len(),
        rec.format.name()
    );
    let _ = writeln!(
        out,
        "{:>8} {:>14} | {:^41} | {:^41} | {:^41} | {:^41} | {:^41}",
        "step", "t (s)", "X (cm)", "D1", "D2", "D3", "Omega1..3 (1/cm)"
    );
    for f in &rec.geometry {
        let _ = writeln!(
            out,
            "{:>8} {:>14.9} | {}",
            f.step,
            f.time,
            point_columns(f, k)
        );
    }
}

fn a3(v: DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

/// A row as JSON: its energies and diagnostics by name, `null` where not
/// recorded (a closed-rod-only field is left out for an open rod).
fn row_json(r: &ScalarRow) -> Value {
    let mut energies = serde_json::Map::new();
    let mut diagnostics = serde_json::Map::new();
    for (f, v) in FIELDS.iter().zip(r.values) {
        let into = match f.topic {
            Topic::Energy => &mut energies,
            Topic::Diagnostics => &mut diagnostics,
        };
        if v.is_some() || !f.closed_only {
            let v = match v {
                Some(v) if f.integer => json!(v as u64),
                v => json!(v),
            };
            into.insert(f.name.to_string(), v);
        }
    }
    json!({
        "step": r.step,
        "time": r.time,
        "energies": energies,
        "diagnostics": diagnostics,
    })
}

fn point_value(f: &GeometryFrame, k: usize) -> Value {
    json!({
        "k": k,
        "position": f.positions.get(k).map(|x| a3(*x)),
        "d1": f.triads.get(k).map(|d| a3(d.x_axis)),
        "d2": f.triads.get(k).map(|d| a3(d.y_axis)),
        "d3": f.triads.get(k).map(|d| a3(d.z_axis)),
        "strain": f.strains.get(k).map(|o| a3(*o)),
    })
}

fn header_json(rec: &Recording) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    m.insert("file".into(), json!(rec.path.display().to_string()));
    m.insert("format".into(), json!(rec.format.name()));
    m.insert("scene".into(), json!(rec.scene_name));
    m.insert("truncated".into(), json!(rec.truncated));
    if rec.closed {
        m.insert("closed".into(), json!(true));
    }
    m
}

fn frame_json(rec: &Recording, f: &GeometryFrame, point: Option<usize>) -> Value {
    let mut m = header_json(rec);
    m.insert("step".into(), json!(f.step));
    m.insert("time".into(), json!(f.time));
    let points: Vec<Value> = match point {
        Some(k) => vec![point_value(f, k)],
        None => (0..f.positions.len()).map(|k| point_value(f, k)).collect(),
    };
    m.insert("points".into(), Value::Array(points));
    if let Some(r) = rec.shape_of_frame(f) {
        m.insert("shape".into(), shape_json(&r));
    }
    m.insert(
        "scalars".into(),
        rec.scalar_row(f.step).map(row_json).unwrap_or(Value::Null),
    );
    Value::Object(m)
}

fn point_json(rec: &Recording, k: usize) -> Value {
    let mut m = header_json(rec);
    m.insert("point".into(), json!(k));
    let frames: Vec<Value> = rec
        .geometry
        .iter()
        .map(|f| {
            let mut v = point_value(f, k);
            if let Value::Object(o) = &mut v {
                o.insert("step".into(), json!(f.step));
                o.insert("time".into(), json!(f.time));
            }
            v
        })
        .collect();
    m.insert("frames".into(), Value::Array(frames));
    Value::Object(m)
}

fn summary_json(rec: &Recording) -> Value {
    let mut m = header_json(rec);
    m.insert("description".into(), json!(rec.description));
    m.insert("version".into(), json!(rec.version));
    m.insert("streams".into(), json!(rec.streams));
    m.insert("channels".into(), json!(rec.channels));
    m.insert(
        "points".into(),
        json!(rec.geometry.first().map(|g| g.positions.len()).unwrap_or(0)),
    );
    m.insert("geometry_frames".into(), json!(rec.geometry.len()));
    if let Some((f, r)) = rec.last_shape() {
        m.insert(
            "last_frame".into(),
            json!({"step": f.step, "shape": shape_json(&r)}),
        );
    }
    m.insert(
        "geometry_steps".into(),
        json!(rec.geometry.iter().map(|g| g.step).collect::<Vec<_>>()),
    );
    m.insert("scalar_rows".into(), json!(rec.scalars.len()));
    m.insert(
        "step_range".into(),
        json!(rec.step_range().map(|(a, b)| [a, b])),
    );
    m.insert(
        "time_range".into(),
        json!(rec.time_range().map(|(a, b)| [a, b])),
    );
    m.insert("run_error".into(), json!(rec.run_error));
    m.insert(
        "last_scalars".into(),
        rec.scalars.last().map(row_json).unwrap_or(Value::Null),
    );
    m.insert("scene_toml".into(), json!(rec.scene_toml));
    Value::Object(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    fn sample() -> Recording {
        let mut rec = Recording::empty(Path::new("x.mcap"), Format::Mcap);
        rec.scene_name = "demo".into();
        for (i, step) in [0u64, 3, 6].into_iter().enumerate() {
            rec.geometry.push(GeometryFrame {
                step,
                time: step as f64 * 0.02,
                positions: vec![
                    DVec3::new(i as f64, 0.0, 0.0),
                    DVec3::new(i as f64, 1.0, 0.0),
                ],
                triads: vec![DMat3::IDENTITY; 2],
                strains: vec![DVec3::new(0.1, 0.2, 0.3)],
            });
        }
        rec
    }

    #[test]
    fn a_file_without_run_metadata_falls_back_to_its_scene() {
        let mut rec = sample();
        rec.scene_toml = String::new();
        // No metadata: the default scene's c and ds.
        let scene = crate::scene::Scene::from_toml("", "t")
            .and_then(|s| s.validate())
            .expect("defaults");
        let facts = rec.draw_facts().expect("the scene validates");
        assert_eq!(
            facts.kernel_width,
            scene.model.kernel_cells as f64 * scene.model.grid.h
        );
        assert_eq!(facts.spacing, scene.model.geometry.spacing());
        rec.scene_toml = "[rod]\nretired_key = 1\n".into();
        assert!(rec.draw_facts().is_err(), "nothing to fall back to");
        rec.run = RunMeta {
            kernel_width: Some(0.5),
            spacing: Some(0.25),
            box_side: Some(8.0),
            ..RunMeta::default()
        };
        rec.ribbon_width = Some(0.1);
        rec.triad_length = Some(0.2);
        let f = rec.draw_facts().expect("from the metadata");
        assert_eq!((f.kernel_width, f.spacing, f.box_side), (0.5, 0.25, 8.0));
    }

    #[test]
    fn inspect_selects_frames_and_points() {
        let rec = sample();
        let o = InspectOptions {
            step: Some(3),
            ..Default::default()
        };
        let text = inspect_recording(&rec, &o).expect("step 3 exists");
        assert!(text.contains("step 3"), "{text}");
        let o = InspectOptions {
            step: Some(4),
            ..Default::default()
        };
        assert!(matches!(
            inspect_recording(&rec, &o),
            Err(RecordError::Query { .. })
        ));
        let o = InspectOptions {
            time: Some(0.11),
            json: true,
            ..Default::default()
        };
        let v: Value =
            serde_json::from_str(&inspect_recording(&rec, &o).expect("time")).expect("json");
        assert_eq!(v["step"], 6);
        let o = InspectOptions {
            point: Some(1),
            json: true,
            ..Default::default()
        };
        let v: Value =
            serde_json::from_str(&inspect_recording(&rec, &o).expect("point")).expect("json");
        assert_eq!(v["frames"].as_array().map(Vec::len), Some(3));
        assert_eq!(v["frames"][2]["position"][0], 2.0);
        assert!(v["frames"][0]["strain"].is_null());
        let o = InspectOptions {
            point: Some(2),
            ..Default::default()
        };
        assert!(inspect_recording(&rec, &o).is_err());
    }

    #[test]
    fn a_later_frame_with_fewer_points_does_not_panic_inspect() {
        let mut rec = sample();
        rec.geometry[2].positions.truncate(1);
        rec.geometry[2].triads.truncate(1);
        for (step, json) in [(6, false), (6, true)] {
            let o = InspectOptions {
                step: Some(step),
                point: Some(1),
                json,
                ..Default::default()
            };
            let text = inspect_recording(&rec, &o).expect("no panic");
            assert!(text.contains('-') || text.contains("null"), "{text}");
        }
        let o = InspectOptions {
            point: Some(1),
            ..Default::default()
        };
        inspect_recording(&rec, &o).expect("no panic");
    }

    #[test]
    fn pieces_of_a_resumed_run_join_after_the_previous_last_step() {
        let mut a = sample();
        a.scalars = [0u64, 3, 6]
            .iter()
            .map(|&step| ScalarRow {
                step,
                time: step as f64,
                ..Default::default()
            })
            .collect();
        let mut b = a.clone();
        for g in &mut b.geometry {
            g.step += 6;
        }
        for r in &mut b.scalars {
            r.step += 6;
        }
        b.truncated = true;
        // Joined in step order whatever the order given; step 6 only once.
        let joined = join_pieces(vec![b.clone(), a.clone()]).expect("join");
        let steps: Vec<u64> = joined.scalars.iter().map(|r| r.step).collect();
        assert_eq!(steps, [0, 3, 6, 9, 12]);
        assert!(joined.truncated, "the last piece decides");
        let mut other = b;
        other.scene_toml = "name = \"other\"".into();
        assert!(join_pieces(vec![a, other]).is_err());
    }

    #[test]
    fn truncated_files_are_flagged() {
        let mut rec = sample();
        rec.truncated = true;
        let text = inspect_recording(&rec, &InspectOptions::default()).expect("summary");
        assert!(text.starts_with("WARNING"), "{text}");
        let v: Value = serde_json::from_str(
            &inspect_recording(
                &rec,
                &InspectOptions {
                    json: true,
                    ..Default::default()
                },
            )
            .expect("json"),
        )
        .expect("parses");
        assert_eq!(v["truncated"], true);
    }
}

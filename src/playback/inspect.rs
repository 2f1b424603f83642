//! `ibrod inspect`: a recording read back ([`super::Recording`]) as text or
//! JSON: its summary, one frame, or one point through every frame.

use super::read_recording;
use super::recording::Recording;
use crate::diagnostics::{ContactSite, ShapeReport};
use crate::error::RecordError;
use crate::record::schema::{GeometryFrame, Group, HelixRecord, ScalarRow, Topic, FIELDS};
use crate::record::Format;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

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
                rec.frame_in_time(t)
                    .map_err(|why| query(format!("--time {t}: {why}")))?,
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
        out = match (frame, options.point) {
            (Some(f), point) => serde_json::to_string_pretty(&FrameRecord::of(rec, f, point)),
            (None, Some(k)) => serde_json::to_string_pretty(&PointTrack::of(rec, k)),
            (None, None) => serde_json::to_string_pretty(&SummaryRecord::of(rec)),
        }
        .map_err(|e| query(e.to_string()))?;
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
        rec.facts.scene_name,
        if rec.facts.description.is_empty() {
            String::new()
        } else {
            format!(" — {}", rec.facts.description)
        }
    );
    if !rec.facts.version.is_empty() {
        let _ = writeln!(out, "written by ibrod {}", rec.facts.version);
    }
    if !rec.facts.started_from.is_empty() {
        let _ = writeln!(out, "started from {}", rec.facts.started_from);
    }
    let n = rec.geometry.first().map(|g| g.positions.len()).unwrap_or(0);
    match (rec.geometry.first(), rec.geometry.last()) {
        (Some(a), Some(b)) => {
            let _ = writeln!(
                out,
                "geometry:  {} frames of {n} points{}, steps {}..{}, t = {:.6}..{:.6} s",
                rec.geometry.len(),
                if rec.facts.closed {
                    " (closed rod)"
                } else {
                    ""
                },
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
    let streams = rec.facts.streams.enabled();
    let _ = writeln!(
        out,
        "streams:   {}",
        if streams.is_empty() {
            "(unknown)".to_string()
        } else {
            streams.join(", ")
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

/// A frame's shape ([`ShapeReport`]) in `ibrod inspect --json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeRecord {
    /// Shape class name.
    pub shape: String,
    /// Self-contact sites.
    pub contact_sites: Vec<ContactSite>,
    /// Mean curvature, 1/cm.
    pub mean_curvature: f64,
    /// The helix fit of a helix or ring.
    pub helix: Option<HelixRecord>,
}

impl From<&ShapeReport> for ShapeRecord {
    fn from(r: &ShapeReport) -> ShapeRecord {
        ShapeRecord {
            shape: r.shape.name().to_string(),
            contact_sites: r.contacts.clone(),
            mean_curvature: r.mean_curvature,
            helix: r.helix.as_ref().map(HelixRecord::from),
        }
    }
}

/// A recorded value of a [`FIELDS`] entry: a count as an integer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FieldValue {
    /// A count ([`crate::record::schema::Field::integer`]).
    Count(u64),
    /// Any other value.
    Value(f64),
}

/// A scalar row in `ibrod inspect --json`: its energies and diagnostics by
/// field name, `null` where not recorded (a closed-rod-only field is left
/// out for an open rod).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowRecord {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// The `/energy` fields.
    pub energies: BTreeMap<String, Option<FieldValue>>,
    /// The `/diagnostics` fields.
    pub diagnostics: BTreeMap<String, Option<FieldValue>>,
    /// The `/ends` fields of a held or loaded rod (absent for a free rod).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ends: BTreeMap<String, Option<FieldValue>>,
}

impl From<&ScalarRow> for RowRecord {
    fn from(r: &ScalarRow) -> RowRecord {
        let mut row = RowRecord {
            step: r.step,
            time: r.time,
            energies: BTreeMap::new(),
            diagnostics: BTreeMap::new(),
            ends: BTreeMap::new(),
        };
        for (f, v) in FIELDS.iter().zip(r.values) {
            let into = match f.topic {
                Topic::Energy => &mut row.energies,
                Topic::Diagnostics => &mut row.diagnostics,
                Topic::Ends => &mut row.ends,
            };
            // A free rod's recording has no ends' fields at all.
            if v.is_some() || !(f.closed_only || f.topic == Topic::Ends) {
                let v = v.filter(|v| v.is_finite()).map(|v| {
                    if f.integer {
                        FieldValue::Count(v as u64)
                    } else {
                        FieldValue::Value(v)
                    }
                });
                into.insert(f.name.to_string(), v);
            }
        }
        row
    }
}

/// Point `k` of a frame in `ibrod inspect --json`; `null` where the frame
/// has no such point or part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointRecord {
    /// Point index.
    pub k: usize,
    /// `X_k`, cm.
    pub position: Option<[f64; 3]>,
    /// `D1_k`.
    pub d1: Option<[f64; 3]>,
    /// `D2_k`.
    pub d2: Option<[f64; 3]>,
    /// `D3_k`.
    pub d3: Option<[f64; 3]>,
    /// Strain `[Ω1, Ω2, Ω3]` of segment `k`, 1/cm.
    pub strain: Option<[f64; 3]>,
}

impl PointRecord {
    fn of(f: &GeometryFrame, k: usize) -> PointRecord {
        PointRecord {
            k,
            position: f.positions.get(k).map(|x| x.to_array()),
            d1: f.triads.get(k).map(|d| d.x_axis.to_array()),
            d2: f.triads.get(k).map(|d| d.y_axis.to_array()),
            d3: f.triads.get(k).map(|d| d.z_axis.to_array()),
            strain: f.strains.get(k).map(|o| o.to_array()),
        }
    }
}

/// What every `ibrod inspect --json` answer starts with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InspectHeader {
    /// The file.
    pub file: String,
    /// `rerun` or `mcap`.
    pub format: String,
    /// Scene name.
    pub scene: String,
    /// True when the file has no footer.
    pub truncated: bool,
    /// Present (true) for a closed rod.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub closed: bool,
}

impl InspectHeader {
    fn of(rec: &Recording) -> InspectHeader {
        InspectHeader {
            file: rec.path.display().to_string(),
            format: rec.format.name().to_string(),
            scene: rec.facts.scene_name.clone(),
            truncated: rec.truncated,
            closed: rec.facts.closed,
        }
    }
}

/// `ibrod inspect FILE --step N --json` (or `--time T`): one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// The file.
    #[serde(flatten)]
    pub header: InspectHeader,
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Every point (or the one `--point` asked for).
    pub points: Vec<PointRecord>,
    /// The frame's shape, when the recording's facts allow it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<ShapeRecord>,
    /// The scalar row of the same step, if recorded.
    pub scalars: Option<RowRecord>,
}

impl FrameRecord {
    fn of(rec: &Recording, f: &GeometryFrame, point: Option<usize>) -> FrameRecord {
        FrameRecord {
            header: InspectHeader::of(rec),
            step: f.step,
            time: f.time,
            points: match point {
                Some(k) => vec![PointRecord::of(f, k)],
                None => (0..f.positions.len())
                    .map(|k| PointRecord::of(f, k))
                    .collect(),
            },
            shape: rec.shape_of_frame(f).as_ref().map(ShapeRecord::from),
            scalars: rec.scalar_row(f.step).map(RowRecord::from),
        }
    }
}

/// One frame of [`PointTrack`]: the point, with the frame's step and time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackedPoint {
    /// The point.
    #[serde(flatten)]
    pub point: PointRecord,
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
}

/// `ibrod inspect FILE --point K --json`: one point through every frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointTrack {
    /// The file.
    #[serde(flatten)]
    pub header: InspectHeader,
    /// Point index.
    pub point: usize,
    /// The point in every geometry frame.
    pub frames: Vec<TrackedPoint>,
}

impl PointTrack {
    fn of(rec: &Recording, k: usize) -> PointTrack {
        PointTrack {
            header: InspectHeader::of(rec),
            point: k,
            frames: rec
                .geometry
                .iter()
                .map(|f| TrackedPoint {
                    point: PointRecord::of(f, k),
                    step: f.step,
                    time: f.time,
                })
                .collect(),
        }
    }
}

/// The last frame's shape in [`SummaryRecord`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LastFrame {
    /// Step.
    pub step: u64,
    /// Shape.
    pub shape: ShapeRecord,
}

/// `ibrod inspect FILE --json`: what the recording holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryRecord {
    /// The file.
    #[serde(flatten)]
    pub header: InspectHeader,
    /// Scene description.
    pub description: String,
    /// The ibrod version that wrote it.
    pub version: String,
    /// Recorded streams (empty when unknown).
    pub streams: Vec<String>,
    /// Rerun entity paths or MCAP topics present.
    pub channels: Vec<String>,
    /// Points of the first geometry frame.
    pub points: usize,
    /// Number of geometry frames.
    pub geometry_frames: usize,
    /// The last frame's shape, when the recording's facts allow it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_frame: Option<LastFrame>,
    /// The step of every geometry frame.
    pub geometry_steps: Vec<u64>,
    /// Number of scalar rows.
    pub scalar_rows: usize,
    /// First and last step.
    pub step_range: Option<[u64; 2]>,
    /// First and last time, s.
    pub time_range: Option<[f64; 2]>,
    /// The error the run stopped with, if it recorded one.
    pub run_error: Option<String>,
    /// The last scalar row.
    pub last_scalars: Option<RowRecord>,
    /// The resolved scene as TOML.
    pub scene_toml: String,
}

impl SummaryRecord {
    fn of(rec: &Recording) -> SummaryRecord {
        SummaryRecord {
            header: InspectHeader::of(rec),
            description: rec.facts.description.clone(),
            version: rec.facts.version.clone(),
            streams: rec
                .facts
                .streams
                .enabled()
                .into_iter()
                .map(String::from)
                .collect(),
            channels: rec.channels.clone(),
            points: rec.geometry.first().map(|g| g.positions.len()).unwrap_or(0),
            geometry_frames: rec.geometry.len(),
            last_frame: rec.last_shape().map(|(f, r)| LastFrame {
                step: f.step,
                shape: ShapeRecord::from(&r),
            }),
            geometry_steps: rec.geometry.iter().map(|g| g.step).collect(),
            scalar_rows: rec.scalars.len(),
            step_range: rec.step_range().map(|(a, b)| [a, b]),
            time_range: rec.time_range().map(|(a, b)| [a, b]),
            run_error: rec.run_error.clone(),
            last_scalars: rec.scalars.last().map(RowRecord::from),
            scene_toml: rec.facts.scene_toml.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::playback::tests::sample;
    use serde_json::Value;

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
    fn every_json_answer_reads_back_through_its_record() {
        let mut rec = sample();
        rec.facts = crate::scene::Scene::load("loop")
            .and_then(|s| s.validate())
            .expect("preset")
            .run_facts();
        rec.facts_complete = true;
        rec.facts.closed = true;
        rec.scalars.push(ScalarRow {
            step: 3,
            time: 0.06,
            values: {
                let mut v = [Some(0.5); FIELDS.len()];
                v[crate::record::schema::Quantity::Writhe as usize] = None;
                v[crate::record::schema::Quantity::ContactSites as usize] = Some(2.0);
                v
            },
        });
        let json = |o: InspectOptions| inspect_recording(&rec, &o).expect("answer");
        let frame = json(InspectOptions {
            step: Some(3),
            json: true,
            ..Default::default()
        });
        let back: FrameRecord = serde_json::from_str(&frame).expect("a frame record");
        assert_eq!(back, FrameRecord::of(&rec, &rec.geometry[1], None));
        assert!(back.header.closed && back.shape.is_some());
        let row = back.scalars.expect("the row of step 3");
        assert_eq!(row.diagnostics["contact_sites"], Some(FieldValue::Count(2)));
        assert_eq!(row.diagnostics["writhe"], None);
        assert_eq!(row.energies["bend"], Some(FieldValue::Value(0.5)));
        let v: Value = serde_json::from_str(&frame).unwrap();
        assert_eq!(v["scalars"]["diagnostics"]["contact_sites"], 2);
        assert_eq!(
            v["points"][1]["position"],
            serde_json::json!([1.0, 1.0, 0.0])
        );
        let track = json(InspectOptions {
            point: Some(1),
            json: true,
            ..Default::default()
        });
        let back: PointTrack = serde_json::from_str(&track).expect("a point track");
        assert_eq!(back, PointTrack::of(&rec, 1));
        let summary = json(InspectOptions {
            json: true,
            ..Default::default()
        });
        let back: SummaryRecord = serde_json::from_str(&summary).expect("a summary record");
        assert_eq!(back, SummaryRecord::of(&rec));
        assert_eq!(back.step_range, Some([0, 6]));
        assert_eq!(back.streams.len(), 6);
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

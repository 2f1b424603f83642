//! `ibrod inspect`: a recording read back ([`super::Recording`]) as text or
//! JSON: its summary, one frame, or one point through every frame.

use super::read_recording;
use super::recording::Recording;
use crate::diagnostics::ShapeReport;
use crate::error::RecordError;
use crate::record::schema::{GeometryFrame, Group, ScalarRow, Topic, FIELDS};
use crate::record::Format;
use glam::DVec3;
use serde_json::{json, Value};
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
        "contact_sites": crate::record::schema::contact_sites_json(&r.contacts),
        "mean_curvature": r.mean_curvature,
        "helix": r.helix.as_ref().map(crate::record::schema::helix_json),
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
    use crate::playback::tests::sample;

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

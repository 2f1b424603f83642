//! Reading ibrod's Rerun files with Rerun's own decoder (`re_log_encoding`).
//!
//! Positions come from `rod/centerline` (else the triad origins, else the
//! ribbon), triads from `rod/triads` (arrow vector / triad length), strains
//! from `rod/strains`; all were f32 in the file.

use super::recording::{facts_of, Recording, RibbonFrame};
use crate::error::RecordError;
use crate::record::facts::TOML_KEY;
use crate::record::rrd::{
    LOG, RUN_INFO, SCENE, STRAINS, STRAINS_COMPONENT, TIMELINE_STEP, TIMELINE_TIME,
};
use crate::record::schema::{field_at_path, GeometryFrame, ScalarRow};
use crate::record::{names, Format};
use glam::{DMat3, DVec3};
use re_log_encoding::DecoderApp;
use rerun::archetypes::{Arrows3D, LineStrips3D, Mesh3D, Scalars, TextDocument, TextLog};
use rerun::components::{LineStrip3D, Position3D, Scalar, Text, Vector3D};
use rerun::log::{Chunk, LogMsg};
use rerun::{Component, ComponentIdentifier, TimelineName};
use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

#[derive(Default)]
struct FrameParts {
    time: f64,
    centerline: Option<Vec<DVec3>>,
    origins: Option<Vec<DVec3>>,
    vectors: Option<Vec<DVec3>>,
    ribbon: Option<Vec<DVec3>>,
    strains: Option<Vec<DVec3>>,
}

fn malformed(path: &Path, reason: impl std::fmt::Display) -> RecordError {
    RecordError::Malformed {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

fn widen(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// `(step, time)` per row holding `component`, then the component batches.
fn rows_of<C: Component>(
    chunk: &Chunk,
    component: ComponentIdentifier,
) -> Vec<(Option<u64>, f64, Vec<C>)> {
    let steps: Vec<Option<u64>> = if chunk.is_static() {
        chunk
            .iter_component_indices(TimelineName::from(TIMELINE_STEP), component)
            .map(|_| None)
            .collect()
    } else {
        chunk
            .iter_component_indices(TimelineName::from(TIMELINE_STEP), component)
            .map(|(t, _)| Some(t.as_i64().max(0) as u64))
            .collect()
    };
    let times: Vec<f64> = chunk
        .iter_component_indices(TimelineName::from(TIMELINE_TIME), component)
        .map(|(t, _)| {
            if t.is_static() {
                0.0
            } else {
                t.as_i64() as f64 * 1e-9
            }
        })
        .collect();
    let values: Vec<Vec<C>> = chunk
        .iter_component::<C>(component)
        .map(|v| v.to_vec())
        .collect();
    steps
        .into_iter()
        .zip(values)
        .enumerate()
        .map(|(i, (s, v))| (s, times.get(i).copied().unwrap_or(0.0), v))
        .collect()
}

/// A number stored as a Rerun scalar by an older ibrod, as the text the
/// run's facts hold: a whole number without a fraction (`120`, `1`).
fn number_text(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        format!("{}", v as i64)
    } else {
        format!("{v:?}")
    }
}

/// Reads a `.rrd` recording written by [`crate::record::rrd::RerunRecorder`].
pub fn read(path: &Path) -> Result<Recording, RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    })?;
    let mut decoder = DecoderApp::decode_lazy(BufReader::new(file));
    let mut rec = Recording::empty(path, Format::Rerun);
    let mut frames: BTreeMap<u64, FrameParts> = BTreeMap::new();
    let mut rows: BTreeMap<u64, ScalarRow> = BTreeMap::new();
    let mut entities: BTreeSet<String> = BTreeSet::new();
    let mut decode_error = None;
    let mut stored: BTreeMap<String, String> = BTreeMap::new();
    let mut messages = 0usize;
    let c_strips = LineStrips3D::descriptor_strips().component;
    let c_vertices = Mesh3D::descriptor_vertex_positions().component;
    let c_vectors = Arrows3D::descriptor_vectors().component;
    let c_origins = Arrows3D::descriptor_origins().component;
    let c_scalars = Scalars::descriptor_scalars().component;
    let c_doc = TextDocument::descriptor_text().component;
    let c_log = TextLog::descriptor_text().component;
    let c_strains = ComponentIdentifier::from(STRAINS_COMPONENT);
    for msg in decoder.by_ref() {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                decode_error = Some(e.to_string());
                break;
            }
        };
        messages += 1;
        let LogMsg::ArrowMsg(store, arrow) = msg else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| malformed(path, e))?;
        let entity = chunk.entity_path().to_string();
        let text = |c: ComponentIdentifier| -> Option<String> {
            rows_of::<Text>(&chunk, c)
                .into_iter()
                .next()
                .and_then(|(_, _, v)| v.first().map(|t| t.0.as_str().to_string()))
        };
        let vecs3 = |rows: Vec<(Option<u64>, f64, Vec<Vector3D>)>| {
            rows.into_iter()
                .map(|(s, t, v)| (s, t, v.iter().map(|x| widen(x.0 .0)).collect::<Vec<_>>()))
        };
        let pos3 = |rows: Vec<(Option<u64>, f64, Vec<Position3D>)>| {
            rows.into_iter()
                .map(|(s, t, v)| (s, t, v.iter().map(|x| widen(x.0 .0)).collect::<Vec<_>>()))
        };
        if !entity.starts_with("/__") {
            entities.insert(entity.trim_start_matches('/').to_string());
        }
        let e = entity.trim_start_matches('/');
        if e == SCENE {
            if let Some(t) = text(c_doc) {
                stored.insert(TOML_KEY.to_string(), t);
            }
        } else if e == RUN_INFO {
            // A text component per fact; a file from before the facts were
            // texts holds its numbers as scalars.
            for d in chunk.component_descriptors() {
                let value = if d.component_type == Some(Text::name()) {
                    text(d.component)
                } else if d.component_type == Some(Scalar::name()) {
                    rows_of::<Scalar>(&chunk, d.component)
                        .into_iter()
                        .next()
                        .and_then(|(_, _, v)| v.first().map(|s| number_text(s.0 .0)))
                } else {
                    None
                };
                if let Some(v) = value {
                    stored.insert(d.component.as_str().to_string(), v);
                }
            }
        } else if e == LOG {
            if let Some(t) = text(c_log) {
                rec.run_error = Some(t.trim_start_matches("run stopped: ").to_string());
            }
        } else if e == names::CENTERLINE {
            for (s, t, strips) in rows_of::<LineStrip3D>(&chunk, c_strips) {
                let Some(s) = s else { continue };
                let f = frames.entry(s).or_default();
                f.time = t;
                f.centerline = Some(
                    strips
                        .first()
                        .map(|l| l.0.iter().map(|p| widen(p.0)).collect())
                        .unwrap_or_default(),
                );
            }
        } else if e == names::RIBBON {
            for (s, t, v) in pos3(rows_of::<Position3D>(&chunk, c_vertices)) {
                let Some(s) = s else { continue };
                let f = frames.entry(s).or_default();
                f.time = t;
                f.ribbon = Some(v);
            }
        } else if e == names::TRIADS {
            for (s, t, v) in vecs3(rows_of::<Vector3D>(&chunk, c_vectors)) {
                let Some(s) = s else { continue };
                let f = frames.entry(s).or_default();
                f.time = t;
                f.vectors = Some(v);
            }
            for (s, t, v) in pos3(rows_of::<Position3D>(&chunk, c_origins)) {
                let Some(s) = s else { continue };
                let f = frames.entry(s).or_default();
                f.time = t;
                f.origins = Some(v);
            }
        } else if e == STRAINS {
            for (s, t, v) in vecs3(rows_of::<Vector3D>(&chunk, c_strains)) {
                let Some(s) = s else { continue };
                let f = frames.entry(s).or_default();
                f.time = t;
                f.strains = Some(v);
            }
        } else if let Some(field) = field_at_path(e) {
            for (s, t, v) in rows_of::<Scalar>(&chunk, c_scalars) {
                let (Some(s), Some(v)) = (s, v.first()) else {
                    continue;
                };
                let r = rows.entry(s).or_insert_with(|| ScalarRow::new(s, t));
                r.time = t;
                r.set(field.quantity, Some(v.0 .0));
            }
        }
    }
    let has_footer = decoder
        .rrd_manifests()
        .map(|m| !m.is_empty())
        .unwrap_or(false);
    if messages == 0 {
        return Err(malformed(
            path,
            decode_error.unwrap_or_else(|| "not a Rerun recording (no messages)".to_string()),
        ));
    }
    rec.truncated = decode_error.is_some() || !has_footer;
    (rec.facts, rec.facts_complete) = facts_of(path, &stored)?;
    // A killed run can leave the last frame half written (its entities are
    // separate chunks): keep only frames with every recorded geometry part
    // (or, if the streams are unknown, every part that any frame has).
    let parts = |f: &FrameParts| {
        [
            f.centerline.is_some(),
            f.ribbon.is_some(),
            f.vectors.is_some() && f.origins.is_some(),
            f.strains.is_some(),
        ]
    };
    let streams = rec.facts.streams;
    let seen = if streams.enabled().is_empty() {
        frames.values().fold([false; 4], |acc, f| {
            let p = parts(f);
            [acc[0] | p[0], acc[1] | p[1], acc[2] | p[2], acc[3] | p[3]]
        })
    } else {
        [streams.centerline, streams.ribbon, streams.triads, true]
    };
    frames.retain(|_, f| parts(f).iter().zip(seen).all(|(have, want)| *have || !want));
    let length = Some(rec.facts.triad_length).filter(|l| *l > 0.0);
    if rec.facts.closed {
        // The centerline strip of a closed rod repeats X_0 at its end (the
        // drawn closing segment); the frame holds each point once.
        for (step, f) in frames.iter_mut() {
            if let Some(c) = f.centerline.as_mut() {
                if c.len() < 2 || c.first() != c.last() {
                    return Err(malformed(
                        path,
                        format!("step {step}: the closed rod's centerline does not end at its first point"),
                    ));
                }
                c.pop();
            }
        }
    }
    rec.geometry = frames
        .iter()
        .map(|(&step, f)| {
            let positions = f
                .centerline
                .clone()
                .or_else(|| {
                    f.origins
                        .as_ref()
                        .map(|o| o.iter().step_by(3).copied().collect())
                })
                .or_else(|| {
                    f.ribbon
                        .as_ref()
                        .map(|r| r.iter().step_by(2).copied().collect())
                })
                .unwrap_or_default();
            let triads = match (&f.vectors, length) {
                (Some(v), Some(l)) => v
                    .chunks_exact(3)
                    .map(|d| DMat3::from_cols(d[0] / l, d[1] / l, d[2] / l))
                    .collect(),
                _ => Vec::new(),
            };
            GeometryFrame {
                step,
                time: f.time,
                positions,
                triads,
                strains: f.strains.clone().unwrap_or_default(),
            }
        })
        .collect();
    rec.ribbons = frames
        .into_iter()
        .filter_map(|(step, f)| f.ribbon.map(|vertices| RibbonFrame { step, vertices }))
        .collect();
    rec.scalars = rows.into_values().collect();
    rec.channels = entities.into_iter().collect();
    Ok(rec)
}

//! Reading ibrod's MCAP files: `/rod/state` (full precision), `/rod` (ribbon),
//! `/energy`, `/diagnostics` and the `scene` metadata record (the run's
//! facts, [`crate::record::RunFacts::texts`]).

use super::recording::{facts_of, Recording, RibbonFrame};
use crate::error::RecordError;
use crate::record::mcap_log::{
    RodState, METADATA_SCENE, TOPIC_DIAGNOSTICS, TOPIC_ENERGY, TOPIC_SCENE, TOPIC_STATE,
};
use crate::record::schema::{GeometryFrame, ScalarRow, Topic, FIELDS};
use crate::record::{names, Format};
use glam::{DMat3, DVec3};
use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// True when `bytes` end with a footer record and the closing magic.
pub fn has_footer(bytes: &[u8]) -> bool {
    bytes.len() >= 16 && bytes.ends_with(mcap::MAGIC) && mcap::read::footer(bytes).is_ok()
}

/// Reads an MCAP recording written by [`crate::record::mcap_log::McapRecorder`].
pub fn read(path: &Path) -> Result<Recording, RecordError> {
    let bytes = std::fs::read(path).map_err(|e| RecordError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    })?;
    read_bytes(path, &bytes)
}

fn malformed(path: &Path, reason: impl std::fmt::Display) -> RecordError {
    RecordError::Malformed {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// Fills `rows` from one `/energy` or `/diagnostics` message: each field of
/// `topic` in [`FIELDS`] found under its key.
fn read_scalars(
    path: &Path,
    topic: Topic,
    name: &str,
    data: &[u8],
    rows: &mut BTreeMap<u64, ScalarRow>,
) -> Result<(), RecordError> {
    let m: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(data).map_err(|e| malformed(path, format!("{name}: {e}")))?;
    let (Some(step), Some(time)) = (
        m.get("step").and_then(|v| v.as_u64()),
        m.get("time").and_then(|v| v.as_f64()),
    ) else {
        return Err(malformed(
            path,
            format!("{name}: a message without step and time"),
        ));
    };
    let row = rows
        .entry(step)
        .or_insert_with(|| ScalarRow::new(step, time));
    row.time = time;
    for f in FIELDS.iter().filter(|f| f.topic == topic) {
        if let Some(v) = m.get(f.name) {
            let v = v
                .as_f64()
                .ok_or_else(|| malformed(path, format!("{name}: `{}` is not a number", f.name)))?;
            row.set(f.quantity, Some(v));
        }
    }
    Ok(())
}

/// Like [`read`], from the file's bytes.
pub fn read_bytes(path: &Path, bytes: &[u8]) -> Result<Recording, RecordError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(malformed(path, "not an MCAP file (no magic bytes)"));
    }
    let complete = has_footer(bytes);
    let records = if complete {
        ChunkFlattener::new(bytes)
    } else {
        ChunkFlattener::new_with_options(bytes, Options::IgnoreEndMagic.into())
    }
    .map_err(|e| malformed(path, e))?;
    let mut rec = Recording::empty(path, Format::Mcap);
    rec.truncated = !complete;
    let mut topics: HashMap<u16, String> = HashMap::new();
    let mut seen_topics: BTreeSet<String> = BTreeSet::new();
    let mut geometry: BTreeMap<u64, GeometryFrame> = BTreeMap::new();
    let mut rows: BTreeMap<u64, ScalarRow> = BTreeMap::new();
    let mut ribbons: BTreeMap<u64, Vec<DVec3>> = BTreeMap::new();
    let mut stamps: HashMap<u64, u64> = HashMap::new(); // ns -> step, for /rod messages
    let mut scene_updates: Vec<(u64, Vec<u8>)> = Vec::new();
    let mut stored: BTreeMap<String, String> = BTreeMap::new();
    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                if complete {
                    return Err(malformed(path, e));
                }
                // The tail of a killed run: a partial record or chunk.
                break;
            }
        };
        match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic.clone());
            }
            Record::Metadata(m) if m.name == METADATA_SCENE => stored = m.metadata,
            Record::Metadata(m) if m.name == "run_end" => {
                rec.run_error = m.metadata.get("error").cloned();
            }
            Record::Message { header, data } => {
                let Some(topic) = topics.get(&header.channel_id) else {
                    return Err(malformed(
                        path,
                        format!("message on unknown channel {}", header.channel_id),
                    ));
                };
                seen_topics.insert(topic.clone());
                match topic.as_str() {
                    TOPIC_STATE => {
                        let s: RodState = serde_json::from_slice(&data)
                            .map_err(|e| malformed(path, format!("{TOPIC_STATE}: {e}")))?;
                        stamps.insert(header.log_time, s.step);
                        geometry.insert(
                            s.step,
                            GeometryFrame {
                                step: s.step,
                                time: s.time,
                                positions: s
                                    .positions
                                    .iter()
                                    .map(|p| DVec3::from_array(*p))
                                    .collect(),
                                triads: s
                                    .triads
                                    .iter()
                                    .map(|d| {
                                        DMat3::from_cols(
                                            DVec3::from_array(d[0]),
                                            DVec3::from_array(d[1]),
                                            DVec3::from_array(d[2]),
                                        )
                                    })
                                    .collect(),
                                strains: s.strains.iter().map(|o| DVec3::from_array(*o)).collect(),
                            },
                        );
                    }
                    TOPIC_SCENE => scene_updates.push((header.log_time, data.into_owned())),
                    TOPIC_ENERGY => {
                        read_scalars(path, Topic::Energy, TOPIC_ENERGY, &data, &mut rows)?
                    }
                    TOPIC_DIAGNOSTICS => read_scalars(
                        path,
                        Topic::Diagnostics,
                        TOPIC_DIAGNOSTICS,
                        &data,
                        &mut rows,
                    )?,
                    _ => {}
                }
            }
            Record::DataEnd(_) => break,
            _ => {}
        }
    }
    // Ribbons from the Foxglove scene (the /rod message of a frame precedes
    // its /rod/state message and shares its log time).
    for (ns, data) in scene_updates {
        let Some(&step) = stamps.get(&ns) else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_slice(&data)
            .map_err(|e| malformed(path, format!("{TOPIC_SCENE}: {e}")))?;
        let Some(entities) = v["entities"].as_array() else {
            continue;
        };
        for e in entities {
            if e["id"] == names::RIBBON {
                if let Some(points) = e["triangles"][0]["points"].as_array() {
                    let vertices = points
                        .iter()
                        .map(|p| {
                            DVec3::new(
                                p["x"].as_f64().unwrap_or(f64::NAN),
                                p["y"].as_f64().unwrap_or(f64::NAN),
                                p["z"].as_f64().unwrap_or(f64::NAN),
                            )
                        })
                        .collect();
                    ribbons.insert(step, vertices);
                }
            }
        }
    }
    (rec.facts, rec.facts_complete) = facts_of(path, &stored)?;
    rec.channels = seen_topics.into_iter().collect();
    rec.geometry = geometry.into_values().collect();
    rec.ribbons = ribbons
        .into_iter()
        .map(|(step, vertices)| RibbonFrame { step, vertices })
        .collect();
    rec.scalars = rows.into_values().collect();
    Ok(rec)
}

//! Reading ibrod's MCAP files: `/rod/state` (full precision), `/rod` (ribbon),
//! `/energy`, `/diagnostics` and the `scene` metadata record (the run's
//! facts, [`crate::record::RunFacts::texts`]).

use super::recording::{facts_of, Recording, RibbonFrame};
use crate::error::RecordError;
use crate::record::mcap_log::{
    RodState, METADATA_SCENE, TOPIC_DIAGNOSTICS, TOPIC_ENDS, TOPIC_ENERGY, TOPIC_SCENE, TOPIC_STATE,
};
use crate::record::schema::{GeometryFrame, ScalarRow, Topic, FIELDS};
use crate::record::{names, Format};
use glam::{DMat3, DVec3};
use mcap::read::{LinearReader, Options};
use mcap::records::Record;
use std::collections::VecDeque;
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

/// The largest ratio of a chunk's uncompressed size to its compressed size
/// that a reader accepts (beyond 1 MiB). ibrod's chunks compress JSON by
/// well under 100×; a damaged header can declare exabytes, which the
/// decompressor would try to allocate before reading a byte.
const MAX_CHUNK_RATIO: u64 = 1024;

/// The records of an MCAP file with its chunks' records in their place, as
/// `mcap::read::ChunkFlattener` gives them, but with every length a damaged
/// file could inflate checked before it is allocated: a chunk's declared
/// uncompressed size against its compressed bytes ([`MAX_CHUNK_RATIO`]), the
/// decompressed size and CRC against the header, and each record's length
/// against the chunk's bytes.
struct Flattener<'a> {
    outer: LinearReader<'a>,
    pending: VecDeque<Result<Record<'static>, String>>,
}

impl Flattener<'_> {
    /// The records of one chunk.
    fn chunk(&mut self, header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<(), String> {
        let size = header.uncompressed_size;
        let room = (data.len() as u64)
            .saturating_mul(MAX_CHUNK_RATIO)
            .saturating_add(1 << 20);
        if size > room {
            return Err(format!(
                "a chunk declares {size} bytes uncompressed from {} compressed",
                data.len()
            ));
        }
        let raw = match header.compression.as_str() {
            "" => data.to_vec(),
            "zstd" => zstd::bulk::decompress(data, size as usize)
                .map_err(|e| format!("a chunk does not decompress: {e}"))?,
            other => return Err(format!("a chunk compressed with unsupported `{other}`")),
        };
        if raw.len() as u64 != size {
            return Err(format!(
                "a chunk decompresses to {} bytes, its header says {size}",
                raw.len()
            ));
        }
        if header.uncompressed_crc != 0 && crc32fast::hash(&raw) != header.uncompressed_crc {
            return Err("a chunk's CRC does not match its contents".into());
        }
        for r in LinearReader::sans_magic(&raw) {
            let r = r.map(Record::into_owned).map_err(|e| e.to_string());
            let failed = r.is_err();
            self.pending.push_back(r);
            if failed {
                break;
            }
        }
        Ok(())
    }
}

impl Iterator for Flattener<'_> {
    type Item = Result<Record<'static>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(r) = self.pending.pop_front() {
                return Some(r);
            }
            match self.outer.next()? {
                Ok(Record::Chunk { header, data }) => {
                    if let Err(e) = self.chunk(&header, &data) {
                        return Some(Err(e));
                    }
                }
                other => return Some(other.map(Record::into_owned).map_err(|e| e.to_string())),
            }
        }
    }
}

/// Like [`read`], from the file's bytes.
pub fn read_bytes(path: &Path, bytes: &[u8]) -> Result<Recording, RecordError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(malformed(path, "not an MCAP file (no magic bytes)"));
    }
    let complete = has_footer(bytes);
    let records = Flattener {
        outer: if complete {
            LinearReader::new(bytes)
        } else {
            LinearReader::new_with_options(bytes, Options::IgnoreEndMagic.into())
        }
        .map_err(|e| malformed(path, e))?,
        pending: VecDeque::new(),
    };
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
                    TOPIC_ENDS => read_scalars(path, Topic::Ends, TOPIC_ENDS, &data, &mut rows)?,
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

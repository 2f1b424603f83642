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

/// The length of the longest prefix of an `.rrd` file whose frames all fit
/// in the file. Rerun's decoder allocates a message's buffer from the length
/// its frame header declares before reading it, so a damaged length (a flipped
/// high bit) would ask for exabytes; the decoder is given only the frames that
/// fit, and the file then reads as truncated where the damage starts. The
/// walk follows the RRF2 framing: a 12-byte stream header, 16-byte message
/// headers (kind, length), and a 32-byte stream footer after the end message;
/// where it cannot follow, the rest is left to the decoder to refuse.
fn plausible_prefix(file: &mut std::fs::File, size: u64) -> std::io::Result<u64> {
    use std::io::{Read, Seek, SeekFrom};
    const STREAM_HEADER: u64 = 12;
    const MESSAGE_HEADER: u64 = 16;
    const STREAM_FOOTER: u64 = 32;
    const END: u64 = 0;
    const ARROW_MSG: u64 = 2;
    const KINDS: u64 = 4;
    #[derive(PartialEq)]
    enum Next {
        StreamHeader,
        Message,
        Footer,
    }
    let mut read_at = |pos: u64, buf: &mut [u8]| -> std::io::Result<()> {
        file.seek(SeekFrom::Start(pos))?;
        file.read_exact(buf)
    };
    let (mut pos, mut next) = (0u64, Next::StreamHeader);
    let found = loop {
        match next {
            Next::StreamHeader => {
                if pos + STREAM_HEADER > size {
                    break size;
                }
                let mut fourcc = [0u8; 4];
                read_at(pos, &mut fourcc)?;
                if fourcc != re_log_encoding::RRD_FOURCC {
                    break size;
                }
                pos += STREAM_HEADER;
                next = Next::Message;
            }
            Next::Message => {
                if pos + MESSAGE_HEADER > size {
                    break size;
                }
                let mut header = [0u8; 16];
                read_at(pos, &mut header)?;
                let kind = u64::from_le_bytes(header[..8].try_into().unwrap_or_default());
                let len = u64::from_le_bytes(header[8..].try_into().unwrap_or_default());
                if kind >= KINDS {
                    // The decoder takes this for a new stream's header.
                    next = Next::StreamHeader;
                    continue;
                }
                if len > size - pos - MESSAGE_HEADER {
                    break pos;
                }
                if kind == ARROW_MSG {
                    let mut body = vec![0u8; len as usize];
                    read_at(pos + MESSAGE_HEADER, &mut body)?;
                    if !arrow_msg_fits(&body) {
                        break pos;
                    }
                }
                pos += MESSAGE_HEADER + len;
                if kind == END {
                    next = Next::Footer;
                }
            }
            Next::Footer => {
                if pos + STREAM_FOOTER > size {
                    break size;
                }
                pos += STREAM_FOOTER;
                next = Next::StreamHeader;
            }
        }
    };
    file.seek(SeekFrom::Start(0))?;
    Ok(found)
}

/// Whether an `ArrowMsg` frame's declared sizes fit its bytes. Inside a
/// frame, the decoder allocates the decompressed payload from its declared
/// size and each Arrow IPC message's body from the length its metadata
/// declares, both before reading; an allocation that fails aborts the
/// process rather than unwinding. So the payload's size is held to what LZ4
/// can expand to (255 bytes per byte), and every IPC message's metadata and
/// body must lie inside the decompressed payload.
fn arrow_msg_fits(body: &[u8]) -> bool {
    use re_log_encoding::external::lz4_flex;
    use re_protos::common::v1alpha1::Compression;
    use re_protos::external::prost::Message;
    use re_protos::log_msg::v1alpha1::ArrowMsg;
    use rerun::external::arrow::ipc::root_as_message;
    const LZ4_MAX_RATIO: u64 = 255;
    let Ok(msg) = ArrowMsg::decode(body) else {
        return false;
    };
    let expanded;
    let ipc: &[u8] = if msg.compression == Compression::Lz4 as i32 {
        let bound = (msg.payload.len() as u64).saturating_mul(LZ4_MAX_RATIO) + 64;
        if msg.uncompressed_size > bound {
            return false;
        }
        let mut out = vec![0u8; msg.uncompressed_size as usize];
        if lz4_flex::block::decompress_into(&msg.payload, &mut out).is_err() {
            return false;
        }
        expanded = out;
        &expanded
    } else {
        &msg.payload
    };
    // The IPC stream: [0xFFFFFFFF] metadata length (i32), metadata, body;
    // a zero length ends it.
    let mut at = 0usize;
    loop {
        let word = |i: usize| -> Option<u32> {
            Some(u32::from_le_bytes(ipc.get(i..i + 4)?.try_into().ok()?))
        };
        let Some(mut meta_len) = word(at) else {
            return true;
        };
        at += 4;
        if meta_len == u32::MAX {
            let Some(l) = word(at) else {
                return false;
            };
            meta_len = l;
            at += 4;
        }
        if meta_len == 0 {
            return true;
        }
        let meta_len = meta_len as usize;
        let Some(meta) = ipc.get(at..at.saturating_add(meta_len)) else {
            return false;
        };
        let Ok(message) = root_as_message(meta) else {
            return false;
        };
        at += meta_len;
        let body_len = message.bodyLength();
        if body_len < 0 || body_len as u64 > (ipc.len() - at) as u64 {
            return false;
        }
        at += body_len as usize;
    }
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

/// The file at `path` cut to its frames that fit ([`plausible_prefix`]),
/// for the decoder, and whether anything was cut.
fn open_frames_that_fit(path: &Path) -> Result<(std::io::Take<std::fs::File>, bool), RecordError> {
    use std::io::Read;
    let io = |e: std::io::Error| RecordError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let fits = plausible_prefix(&mut file, size).map_err(io)?;
    Ok((file.take(fits), fits < size))
}

/// Reads a `.rrd` recording written by [`crate::record::rrd::RerunRecorder`].
pub fn read(path: &Path) -> Result<Recording, RecordError> {
    let (frames_that_fit, cut) = open_frames_that_fit(path)?;
    let mut decoder = DecoderApp::decode_lazy(BufReader::new(frames_that_fit));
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
    rec.truncated = decode_error.is_some() || !has_footer || cut;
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

/// One view of a recording's blueprint, as far as ibrod sets it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BlueprintView {
    /// View class (`3D`, `TimeSeries`, ...).
    pub class: String,
    /// Display name.
    pub name: String,
    /// The eye's position and look target (3D views), if set.
    pub eye: Option<(DVec3, DVec3)>,
    /// Entities whose visibility the view sets, with the value.
    pub visibility: BTreeMap<String, bool>,
    /// The view's default arrow radius (scene units), if set.
    pub arrow_radius: Option<f64>,
    /// The view's contents, its query expressions (`+ /rod/**`).
    pub contents: Vec<String>,
}

/// The viewer setup a recording's blueprint store asks for.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewerBlueprint {
    /// The views, by their blueprint id.
    pub views: Vec<BlueprintView>,
    /// True if the file activates the blueprint.
    pub activated: bool,
    /// The timeline the time panel starts on, if set.
    pub timeline: Option<String>,
}

impl ViewerBlueprint {
    /// The first view of class `class`.
    pub fn view(&self, class: &str) -> Option<&BlueprintView> {
        self.views.iter().find(|v| v.class == class)
    }
}

/// Reads the blueprint store of a `.rrd` file (written by
/// [`crate::record::rrd::RerunRecorder`]).
pub fn read_blueprint(path: &Path) -> Result<ViewerBlueprint, RecordError> {
    use rerun::components::{Name, Radius, Visible};
    use rerun::external::re_sdk_types::blueprint::archetypes::{
        EntityBehavior, EyeControls3D, TimePanelBlueprint, ViewBlueprint, ViewContents,
    };
    use rerun::external::re_sdk_types::blueprint::components::{
        QueryExpression, TimelineName as PanelTimeline, ViewClass,
    };
    let (frames_that_fit, _) = open_frames_that_fit(path)?;
    let last = |chunk: &Chunk, c: ComponentIdentifier| -> Option<Vec<_>> {
        chunk
            .iter_component::<Position3D>(c)
            .last()
            .map(|v| v.to_vec())
    };
    let mut views: BTreeMap<String, BlueprintView> = BTreeMap::new();
    let mut out = ViewerBlueprint::default();
    for msg in DecoderApp::decode_lazy(BufReader::new(frames_that_fit)) {
        let msg = msg.map_err(|e| malformed(path, e))?;
        let arrow = match msg {
            LogMsg::BlueprintActivationCommand(_) => {
                out.activated = true;
                continue;
            }
            LogMsg::ArrowMsg(store, arrow) if store.kind() == rerun::StoreKind::Blueprint => arrow,
            _ => continue,
        };
        let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| malformed(path, e))?;
        let entity = chunk.entity_path().to_string();
        let parts: Vec<&str> = entity.trim_start_matches('/').split('/').collect();
        if parts == ["time_panel"] {
            let timeline = TimePanelBlueprint::descriptor_timeline().component;
            if let Some(t) = chunk.iter_component::<PanelTimeline>(timeline).last() {
                out.timeline = t.first().map(|t| t.0.to_string());
            }
            continue;
        }
        let ["view", id, rest @ ..] = parts.as_slice() else {
            continue;
        };
        let view = views.entry(id.to_string()).or_default();
        match rest {
            [] => {
                let class = ViewBlueprint::descriptor_class_identifier().component;
                if let Some(c) = chunk.iter_component::<ViewClass>(class).last() {
                    view.class = c.first().map(|c| c.0.to_string()).unwrap_or_default();
                }
                let name = ViewBlueprint::descriptor_display_name().component;
                if let Some(n) = chunk.iter_component::<Name>(name).last() {
                    view.name = n.first().map(|n| n.0.to_string()).unwrap_or_default();
                }
            }
            ["ViewContents"] => {
                let query = ViewContents::descriptor_query().component;
                if let Some(q) = chunk.iter_component::<QueryExpression>(query).last() {
                    view.contents = q.iter().map(|q| q.0.to_string()).collect();
                }
            }
            ["EyeControls3D"] => {
                let position = last(&chunk, EyeControls3D::descriptor_position().component);
                let target = last(&chunk, EyeControls3D::descriptor_look_target().component);
                if let (Some(p), Some(t)) = (position, target) {
                    if let (Some(p), Some(t)) = (p.first(), t.first()) {
                        view.eye = Some((widen(p.0 .0), widen(t.0 .0)));
                    }
                }
            }
            ["defaults"] => {
                let radii = Arrows3D::descriptor_radii().component;
                if let Some(r) = chunk.iter_component::<Radius>(radii).last() {
                    view.arrow_radius = r.first().map(|r| r.0 .0 as f64);
                }
            }
            ["ViewContents", "overrides", target @ .., "visualizers"] if !target.is_empty() => {
                let visible = EntityBehavior::descriptor_visible().component;
                if let Some(v) = chunk.iter_component::<Visible>(visible).last() {
                    if let Some(v) = v.first() {
                        view.visibility.insert(target.join("/"), v.0 .0);
                    }
                }
            }
            _ => {}
        }
    }
    out.views = views
        .into_values()
        .filter(|v| !v.class.is_empty())
        .collect();
    Ok(out)
}

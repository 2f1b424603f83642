//! MCAP recorder (Foxglove).
//!
//! Topics (JSON messages, `jsonschema` schemas):
//! - `/rod`: `foxglove.SceneUpdate` with the entities `rod/centerline` (a
//!   LINE_STRIP line), `rod/ribbon` (a triangle list between `X_k` and
//!   `X_k + w D1_k`), `rod/triad_sample` (arrows D1 red, D2 green, D3 blue
//!   at every few points, [`crate::record::drawing::sample_points`], three
//!   kernel widths long), `rod/contacts` (a sphere and a text label midway
//!   between the two points of each self-contact site, with the topology
//!   stream) and `box` (the periodic cube's edges);
//! - `/rod/triads`: the entity `rod/triads`, a LINE_LIST of
//!   `X_k → X_k + l D_i,k` at every point, coloured D1 red, D2 green, D3
//!   blue (a topic of its own, so a 3D panel shows it only when asked);
//! - `/rod/twist_density`, `/rod/curvature`: the entities of the same
//!   names, the centerline as a LINE_STRIP with a colour per point on the
//!   run's fixed scale ([`crate::record::drawing::ColorScales`]);
//!
//!   all in frame `world`; the schema is Foxglove's official one
//!   ([`SCENE_UPDATE_SCHEMA`]);
//! - `/rod/state`: [`RodState`], positions, triads and strains at full f64
//!   precision.
//! - `/energy` and `/diagnostics`: a [`ScalarMessage`] each, the fields of
//!   [`crate::record::schema::FIELDS`] on that topic.
//!
//! Log time = publish time = simulated time in ns. The run's facts
//! ([`crate::record::RunFacts::mcap_texts`]: the resolved scene under `toml`, the
//! scene name under `name`, version, grid, kernel width, ...) are the Metadata record
//! named `scene`. Nothing depends on the wall clock: the same
//! run gives the same bytes.

use super::drawing::{
    contact_label, contact_point, contact_radius, contact_sites, point_value, sample_length,
    sample_points, sample_radius, ColorScales, LineField, CONTACT_COLOR, TRIAD_COLORS,
};
use super::facts::RunFacts;
use super::sink::{ensure_finite, ensure_geometry_finite, names, Frame, Recorder, RunEnd};
use crate::error::RecordError;
use crate::record::schema::{ScalarRow, Topic};
use glam::{DQuat, DVec3};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Foxglove's official `foxglove.SceneUpdate` JSON schema
/// (foxglove/foxglove-sdk, `schemas/jsonschema/SceneUpdate.json`).
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("schemas/foxglove.SceneUpdate.json");

/// Topic of the Foxglove scene.
pub const TOPIC_SCENE: &str = "/rod";
/// Topic of the triads at every point.
pub const TOPIC_TRIADS: &str = "/rod/triads";
/// Topic of the centerline coloured by the twist density.
pub const TOPIC_TWIST_DENSITY: &str = "/rod/twist_density";
/// Topic of the centerline coloured by the curvature.
pub const TOPIC_CURVATURE: &str = "/rod/curvature";
/// Topic of the full-precision rod state.
pub const TOPIC_STATE: &str = "/rod/state";
/// Topic of the energies.
pub const TOPIC_ENERGY: &str = "/energy";
/// Topic of the diagnostics.
pub const TOPIC_DIAGNOSTICS: &str = "/diagnostics";
/// Topic of the ends of a held or loaded rod.
pub const TOPIC_ENDS: &str = "/ends";
/// Name of the metadata record holding the scene.
pub const METADATA_SCENE: &str = "scene";
/// Schema name of [`RodState`].
pub const SCHEMA_STATE: &str = "ibrod.RodState";
/// Schema name of the `/energy` message.
pub const SCHEMA_ENERGY: &str = "ibrod.Energy";
/// Schema name of the `/diagnostics` message.
pub const SCHEMA_DIAGNOSTICS: &str = "ibrod.Diagnostics";
/// Schema name of the `/ends` message.
pub const SCHEMA_ENDS: &str = "ibrod.Ends";
/// Foxglove frame id of every entity.
pub const FRAME_ID: &str = "world";

const STATE_SCHEMA: &str = r#"{
  "title": "ibrod.RodState",
  "description": "Rod state at full f64 precision: points X_k, triads [D1, D2, D3]_k and segment strains [Omega1, Omega2, Omega3]_k",
  "type": "object",
  "properties": {
    "step": { "type": "integer", "minimum": 0 },
    "time": { "type": "number", "description": "simulated time, s" },
    "positions": { "type": "array", "items": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 }, "description": "X_k, cm" },
    "triads": { "type": "array", "items": { "type": "array", "items": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 }, "minItems": 3, "maxItems": 3 }, "description": "[D1, D2, D3] per point" },
    "strains": { "type": "array", "items": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 }, "description": "per segment, 1/cm" }
  },
  "required": ["step", "time", "positions", "triads", "strains"]
}"#;

const ENERGY_SCHEMA: &str = r#"{
  "title": "ibrod.Energy",
  "description": "Energies of one state, g cm^2/s^2",
  "type": "object",
  "properties": {
    "step": { "type": "integer", "minimum": 0 },
    "time": { "type": "number" },
    "bend": { "type": "number" },
    "twist": { "type": "number" },
    "shear": { "type": "number" },
    "stretch": { "type": "number" },
    "elastic": { "type": "number" },
    "kinetic": { "type": "number", "description": "fluid kinetic energy; absent in Stokes flow (fluid.model = stokes)" },
    "total": { "type": "number" }
  },
  "required": ["step", "time", "bend", "twist", "shear", "stretch", "elastic", "total"]
}"#;

const DIAGNOSTICS_SCHEMA: &str = r#"{
  "title": "ibrod.Diagnostics",
  "description": "Scalar diagnostics of one state; writhe and contact_sites only when the topology stream is recorded",
  "type": "object",
  "properties": {
    "step": { "type": "integer", "minimum": 0 },
    "time": { "type": "number" },
    "twist": { "type": "number", "description": "turns" },
    "excess_twist": { "type": "number", "description": "turns" },
    "writhe": { "type": "number" },
    "contact_sites": { "type": "integer", "minimum": 0 },
    "orthonormality_error": { "type": "number" },
    "stretch_error": { "type": "number" },
    "tangent_misalignment": { "type": "number" },
    "max_curvature": { "type": "number", "description": "1/cm" },
    "linking": { "type": "number", "description": "linking number Lk = twist + writhe of a closed rod (absent for an open rod)" },
    "time_step": { "type": "number", "description": "the step dt that led to this state, s (absent for the initial state)" }
  },
  "required": ["step", "time"]
}"#;

const ENDS_SCHEMA: &str = r#"{
  "title": "ibrod.Ends",
  "description": "The ends of a held or loaded open rod (docs/ends.md); forces and torques are the external ones on the end points, along the pulling axis (the rod's initial end-to-end direction)",
  "type": "object",
  "properties": {
    "step": { "type": "integer", "minimum": 0 },
    "time": { "type": "number" },
    "tether_energy": { "type": "number", "description": "the tether springs' energy, g cm^2/s^2" },
    "work": { "type": "number", "description": "work done on the rod by the end loads, the body force and the moving tethers so far, g cm^2/s^2" },
    "contact_energy": { "type": "number", "description": "the strands' repulsion energy, g cm^2/s^2; only with ends.contact_diameter > 0" },
    "start_force": { "type": "number", "description": "dyn" },
    "end_force": { "type": "number", "description": "dyn" },
    "start_torque": { "type": "number", "description": "dyn cm" },
    "end_torque": { "type": "number", "description": "dyn cm" },
    "extension": { "type": "number", "description": "end-to-end extension along the pulling axis, cm" },
    "imposed_turns": { "type": "number", "description": "turns imposed on the end triads" },
    "open_twist": { "type": "number", "description": "twist of the open rod: the angle the D1 ribbon turns through about the rod polygon, turns" },
    "open_writhe": { "type": "number", "description": "writhe of the rod closed far away along the pulling axis, turns; only when the topology stream is recorded" },
    "open_linking": { "type": "number", "description": "twist + writhe with that closure, turns" }
  },
  "required": ["step", "time"]
}"#;

// ---------------------------------------------------------------------------
// Foxglove message types (foxglove.SceneUpdate and what it contains), written
// from the official JSON schema. Unused primitive lists are always empty.

/// Never constructed: the element type of primitive lists ibrod leaves empty.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub enum Unused {}

/// `time` / `duration` of the Foxglove schemas.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FoxgloveTime {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds, `0..1e9`.
    pub nsec: u32,
}

impl FoxgloveTime {
    /// From nanoseconds.
    pub fn from_nanos(ns: u64) -> Self {
        FoxgloveTime {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `foxglove.Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `foxglove.Point3`.
pub type Point3 = Vector3;

impl From<DVec3> for Vector3 {
    fn from(v: DVec3) -> Self {
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

/// `foxglove.Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `foxglove.Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
}

/// `foxglove.Color`, components in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FoxgloveColor {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Alpha.
    pub a: f64,
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> FoxgloveColor {
    FoxgloveColor { r, g, b, a }
}

/// An opaque Foxglove colour from 8-bit RGB.
pub fn rgb8(c: [u8; 3]) -> FoxgloveColor {
    rgba(
        c[0] as f64 / 255.0,
        c[1] as f64 / 255.0,
        c[2] as f64 / 255.0,
        1.0,
    )
}

/// `foxglove.LineType`: LINE_STRIP.
pub const LINE_STRIP: u8 = 0;
/// `foxglove.LineType`: LINE_LIST.
pub const LINE_LIST: u8 = 2;

/// Thickness of the drawn centerline, cm: a quarter of the ribbon width
/// `w` (at least 1e-3 cm).
pub fn centerline_thickness(ribbon_width: f64) -> f64 {
    (0.25 * ribbon_width).max(1e-3)
}

/// Thickness of the drawn triad lines, cm: half the centerline's. The Rerun
/// recorder's triad arrows have half this as their radius: the same lines.
pub fn triad_thickness(ribbon_width: f64) -> f64 {
    0.5 * centerline_thickness(ribbon_width)
}

/// `foxglove.LinePrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinePrimitive {
    /// [`LINE_STRIP`], 1 (loop) or [`LINE_LIST`].
    #[serde(rename = "type")]
    pub kind: u8,
    /// Origin.
    pub pose: Pose,
    /// Thickness, cm (or pixels if `scale_invariant`).
    pub thickness: f64,
    /// Thickness in screen pixels.
    pub scale_invariant: bool,
    /// Points.
    pub points: Vec<Point3>,
    /// Colour of the whole line when `colors` is empty.
    pub color: FoxgloveColor,
    /// Per-point colours.
    pub colors: Vec<FoxgloveColor>,
    /// Indices into `points` (empty: all in order).
    pub indices: Vec<u32>,
}

/// `foxglove.ArrowPrimitive`: an arrow along the pose's +x axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArrowPrimitive {
    /// Position of the tail and orientation (+x along the arrow).
    pub pose: Pose,
    /// Length of the shaft, cm.
    pub shaft_length: f64,
    /// Diameter of the shaft, cm.
    pub shaft_diameter: f64,
    /// Length of the head, cm.
    pub head_length: f64,
    /// Diameter of the head, cm.
    pub head_diameter: f64,
    /// Colour.
    pub color: FoxgloveColor,
}

impl ArrowPrimitive {
    /// The arrow `from → from + vector` of shaft diameter `diameter`: a
    /// quarter of it head, the head twice as wide as the shaft.
    pub fn new(from: DVec3, vector: DVec3, diameter: f64, color: FoxgloveColor) -> Self {
        let len = vector.length();
        let q = match vector.try_normalize() {
            Some(d) => DQuat::from_rotation_arc(DVec3::X, d),
            None => DQuat::IDENTITY,
        };
        ArrowPrimitive {
            pose: Pose {
                position: from.into(),
                orientation: Quaternion {
                    x: q.x,
                    y: q.y,
                    z: q.z,
                    w: q.w,
                },
            },
            shaft_length: 0.75 * len,
            shaft_diameter: diameter,
            head_length: 0.25 * len,
            head_diameter: 2.0 * diameter,
            color,
        }
    }
}

/// `foxglove.SpherePrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpherePrimitive {
    /// Centre.
    pub pose: Pose,
    /// Diameters along x, y, z, cm.
    pub size: Vector3,
    /// Colour.
    pub color: FoxgloveColor,
}

/// `foxglove.TextPrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextPrimitive {
    /// Position of the text.
    pub pose: Pose,
    /// Always face the camera.
    pub billboard: bool,
    /// Font size (pixels when `scale_invariant`).
    pub font_size: f64,
    /// Constant size on screen.
    pub scale_invariant: bool,
    /// Colour.
    pub color: FoxgloveColor,
    /// The text.
    pub text: String,
}

/// `foxglove.TriangleListPrimitive`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriangleListPrimitive {
    /// Origin.
    pub pose: Pose,
    /// Vertices.
    pub points: Vec<Point3>,
    /// Colour of the whole surface.
    pub color: FoxgloveColor,
    /// Per-vertex colours.
    pub colors: Vec<FoxgloveColor>,
    /// Triangles as index triples.
    pub indices: Vec<u32>,
}

/// `foxglove.KeyValuePair`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KeyValuePair {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `foxglove.SceneEntity` (ibrod uses arrows, spheres, lines, triangles and
/// texts).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneEntity {
    /// Time of the entity.
    pub timestamp: FoxgloveTime,
    /// Frame of reference.
    pub frame_id: String,
    /// Identifier, replaced by the next entity with the same id.
    pub id: String,
    /// Zero: until replaced.
    pub lifetime: FoxgloveTime,
    /// Follow `frame_id`.
    pub frame_locked: bool,
    /// Key/value metadata.
    pub metadata: Vec<KeyValuePair>,
    /// Arrows.
    pub arrows: Vec<ArrowPrimitive>,
    /// Cubes (unused).
    pub cubes: Vec<Unused>,
    /// Spheres.
    pub spheres: Vec<SpherePrimitive>,
    /// Cylinders (unused).
    pub cylinders: Vec<Unused>,
    /// Lines.
    pub lines: Vec<LinePrimitive>,
    /// Triangle lists.
    pub triangles: Vec<TriangleListPrimitive>,
    /// Texts.
    pub texts: Vec<TextPrimitive>,
    /// Models (unused).
    pub models: Vec<Unused>,
}

impl SceneEntity {
    fn new(id: &str, timestamp: FoxgloveTime) -> Self {
        SceneEntity {
            timestamp,
            frame_id: FRAME_ID.to_string(),
            id: id.to_string(),
            lifetime: FoxgloveTime::default(),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneUpdate` (no deletions).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SceneUpdate {
    /// Deletions (unused).
    pub deletions: Vec<Unused>,
    /// Entities to add or replace.
    pub entities: Vec<SceneEntity>,
}

// ---------------------------------------------------------------------------
// ibrod's own messages.

/// `/rod/state`: the full-precision state of one geometry frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RodState {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Points `X_k`.
    pub positions: Vec<[f64; 3]>,
    /// Triads `[D1, D2, D3]_k`.
    pub triads: Vec<[[f64; 3]; 3]>,
    /// Segment strains `[Ω1, Ω2, Ω3]`.
    pub strains: Vec<[f64; 3]>,
}

/// An `/energy` or `/diagnostics` message: `step`, `time`, then the
/// topic's recorded fields of [`crate::record::schema::FIELDS`] in table order
/// (absent fields are left out; counts are JSON integers).
pub struct ScalarMessage<'a> {
    /// The topic.
    pub topic: Topic,
    /// The row.
    pub row: &'a ScalarRow,
}

impl Serialize for ScalarMessage<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("step", &self.row.step)?;
        m.serialize_entry("time", &self.row.time)?;
        for (f, v) in self.row.recorded().filter(|(f, _)| f.topic == self.topic) {
            if f.integer {
                m.serialize_entry(f.name, &(v.max(0.0) as u64))?;
            } else {
                m.serialize_entry(f.name, &v)?;
            }
        }
        m.end()
    }
}

// ---------------------------------------------------------------------------

struct Channels {
    scene: u16,
    state: u16,
    energy: u16,
    diagnostics: u16,
    triads: u16,
    twist_density: u16,
    curvature: u16,
    /// `/ends`, only in a recording of a held or loaded rod (a free rod's
    /// recording has no such channel).
    ends: Option<u16>,
}

/// Writes a run to an MCAP file.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    channels: Option<Channels>,
    info: Option<RunFacts>,
    sequence: [u32; 8],
    buffer: Vec<u8>,
    /// The coloured centerlines' scales, fixed at the first drawn state.
    scales: Option<ColorScales>,
}

/// Simulated time in whole nanoseconds (the MCAP log time).
pub fn time_to_nanos(time: f64) -> u64 {
    (time * 1e9).round().max(0.0) as u64
}

fn box_edges(side: f64) -> Vec<Point3> {
    let c = |i: u32| Vector3 {
        x: if i & 1 != 0 { side } else { 0.0 },
        y: if i & 2 != 0 { side } else { 0.0 },
        z: if i & 4 != 0 { side } else { 0.0 },
    };
    let mut points = Vec::with_capacity(24);
    for a in 0..8u32 {
        for bit in [1u32, 2, 4] {
            if a & bit == 0 {
                points.push(c(a));
                points.push(c(a | bit));
            }
        }
    }
    points
}

impl McapRecorder {
    /// A recorder that will write `path` when the run begins.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        McapRecorder {
            path: path.into(),
            writer: None,
            channels: None,
            info: None,
            sequence: [0; 8],
            buffer: Vec::new(),
            scales: None,
        }
    }

    /// The writer options: zstd, single-threaded (mcap's zstd otherwise
    /// uses a thread per core), 1 MiB chunks, full indexes.
    pub fn write_options() -> WriteOptions {
        WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .profile("")
            .chunk_size(Some(WriteOptions::DEFAULT_CHUNK_SIZE))
    }

    fn err(&self, e: impl std::fmt::Display) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    /// A writer's error in words (a full disk: "no space left on device").
    fn fail(&self, e: impl std::error::Error + 'static) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            reason: crate::output::error_in_words(&e),
        }
    }

    fn write_json<T: Serialize>(
        &mut self,
        which: usize,
        channel: u16,
        time: f64,
        message: &T,
    ) -> Result<(), RecordError> {
        self.buffer.clear();
        serde_json::to_writer(&mut self.buffer, message).map_err(|e| self.fail(e))?;
        let ns = time_to_nanos(time);
        let header = MessageHeader {
            channel_id: channel,
            sequence: self.sequence[which],
            log_time: ns,
            publish_time: ns,
        };
        self.sequence[which] = self.sequence[which].wrapping_add(1);
        let Some(writer) = self.writer.as_mut() else {
            return Err(RecordError::Mcap {
                path: self.path.clone(),
                reason: "the recording is not open".to_string(),
            });
        };
        let result = writer.write_to_known_channel(&header, &self.buffer);
        result.map_err(|e| RecordError::Mcap {
            path: self.path.clone(),
            reason: crate::output::error_in_words(&e),
        })
    }

    fn scene_update(&self, info: &RunFacts, frame: &Frame) -> SceneUpdate {
        let rod = frame.rod;
        let stamp = FoxgloveTime::from_nanos(time_to_nanos(frame.time));
        let mut entities = Vec::with_capacity(4);
        let thickness = centerline_thickness(info.ribbon_width);
        if info.streams.centerline {
            let mut e = SceneEntity::new(names::CENTERLINE, stamp);
            e.lines.push(LinePrimitive {
                kind: LINE_STRIP,
                pose: Pose::IDENTITY,
                thickness,
                scale_invariant: false,
                // A closed rod repeats X_0 to draw the closing segment.
                points: rod
                    .positions
                    .iter()
                    .chain(rod.closed.then(|| &rod.positions[0]))
                    .map(|x| (*x).into())
                    .collect(),
                color: rgba(0.94, 0.78, 0.24, 1.0),
                colors: Vec::new(),
                indices: Vec::new(),
            });
            entities.push(e);
        }
        if info.streams.ribbon {
            let w = info.ribbon_width;
            let mut e = SceneEntity::new(names::RIBBON, stamp);
            let mut points = Vec::with_capacity(2 * rod.positions.len());
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                points.push((*x).into());
                points.push((*x + w * d.x_axis).into());
            }
            let mut indices = Vec::with_capacity(6 * rod.n_segments());
            for k in 0..rod.n_segments() as u32 {
                let a = 2 * k;
                // The closing segment's quad joins the last pair to the first.
                let b = 2 * rod.next(k as usize) as u32;
                indices.extend_from_slice(&[a, a + 1, b, a + 1, b + 1, b]);
            }
            e.triangles.push(TriangleListPrimitive {
                pose: Pose::IDENTITY,
                points,
                color: rgba(0.35, 0.67, 0.9, 1.0),
                colors: Vec::new(),
                indices,
            });
            entities.push(e);
        }
        if info.streams.triads {
            let l = sample_length(info.kernel_width);
            let diameter = 2.0 * sample_radius(info.kernel_width);
            let mut e = SceneEntity::new(names::TRIAD_SAMPLE, stamp);
            for k in sample_points(rod.positions.len()) {
                let (x, d) = (rod.positions[k], rod.triads[k]);
                for (axis, c) in [d.x_axis, d.y_axis, d.z_axis].into_iter().zip(TRIAD_COLORS) {
                    e.arrows
                        .push(ArrowPrimitive::new(x, l * axis, diameter, rgb8(c)));
                }
            }
            entities.push(e);
        }
        if info.streams.topology {
            let mut e = SceneEntity::new(names::CONTACTS, stamp);
            let r = contact_radius(info.kernel_width);
            for site in contact_sites(rod, info.kernel_width) {
                let at = contact_point(rod, &site);
                let pose = |p: DVec3| Pose {
                    position: p.into(),
                    ..Pose::IDENTITY
                };
                e.spheres.push(SpherePrimitive {
                    pose: pose(at),
                    size: DVec3::splat(2.0 * r).into(),
                    color: rgb8(CONTACT_COLOR),
                });
                e.texts.push(TextPrimitive {
                    pose: pose(at + DVec3::new(0.0, 0.0, 2.0 * r)),
                    billboard: true,
                    font_size: 14.0,
                    scale_invariant: true,
                    color: rgb8(CONTACT_COLOR),
                    text: contact_label(&site),
                });
            }
            entities.push(e);
        }
        let mut b = SceneEntity::new("box", stamp);
        b.lines.push(LinePrimitive {
            kind: LINE_LIST,
            pose: Pose::IDENTITY,
            thickness: 1.0,
            scale_invariant: true,
            points: box_edges(info.box_side),
            color: rgba(0.63, 0.63, 0.63, 1.0),
            colors: Vec::new(),
            indices: Vec::new(),
        });
        entities.push(b);
        SceneUpdate {
            deletions: Vec::new(),
            entities,
        }
    }

    /// The updates of the other scene topics, by their index: 0 the triads
    /// at every point ([`TOPIC_TRIADS`]), 1 and 2 the centerline coloured
    /// by the twist density and the curvature ([`TOPIC_TWIST_DENSITY`],
    /// [`TOPIC_CURVATURE`]), each written when its stream is recorded.
    fn more_updates(
        &self,
        info: &RunFacts,
        frame: &Frame,
        scales: &ColorScales,
    ) -> Vec<(usize, SceneUpdate)> {
        let rod = frame.rod;
        let stamp = FoxgloveTime::from_nanos(time_to_nanos(frame.time));
        let mut out = Vec::new();
        let update = |e: SceneEntity| SceneUpdate {
            deletions: Vec::new(),
            entities: vec![e],
        };
        if info.streams.triads {
            let l = info.triad_length;
            let mut e = SceneEntity::new(names::TRIADS, stamp);
            let colors = TRIAD_COLORS.map(rgb8);
            let mut points = Vec::with_capacity(6 * rod.positions.len());
            let mut point_colors = Vec::with_capacity(6 * rod.positions.len());
            for (x, d) in rod.positions.iter().zip(&rod.triads) {
                for (axis, c) in [d.x_axis, d.y_axis, d.z_axis].into_iter().zip(colors) {
                    points.push((*x).into());
                    points.push((*x + l * axis).into());
                    point_colors.push(c);
                    point_colors.push(c);
                }
            }
            e.lines.push(LinePrimitive {
                kind: LINE_LIST,
                pose: Pose::IDENTITY,
                thickness: triad_thickness(info.ribbon_width),
                scale_invariant: false,
                points,
                color: colors[0],
                colors: point_colors,
                indices: Vec::new(),
            });
            out.push((0, update(e)));
        }
        if info.streams.centerline {
            let strains = &frame.loads.strains;
            for (i, (field, id)) in LineField::ALL
                .into_iter()
                .zip([names::TWIST_DENSITY, names::CURVATURE])
                .enumerate()
            {
                let m = rod.positions.len();
                let value = |k| point_value(field, strains, m, rod.closed, k);
                let mut points: Vec<Point3> = rod.positions.iter().map(|x| (*x).into()).collect();
                let mut colors: Vec<FoxgloveColor> = (0..m)
                    .map(|k| rgb8(scales.color(field, value(k))))
                    .collect();
                if rod.closed && m > 0 {
                    points.push(rod.positions[0].into());
                    colors.push(colors[0]);
                }
                let mut e = SceneEntity::new(id, stamp);
                e.lines.push(LinePrimitive {
                    kind: LINE_STRIP,
                    pose: Pose::IDENTITY,
                    thickness: 0.7 * info.kernel_width,
                    scale_invariant: false,
                    points,
                    color: rgb8(scales.color(field, 0.0)),
                    colors,
                    indices: Vec::new(),
                });
                out.push((1 + i, update(e)));
            }
        }
        out
    }

    /// Reorders the Schema and Channel records of the summary section by id
    /// and fixes the summary CRC. The mcap crate writes them in `HashMap`
    /// order, which differs between runs; the reordering keeps every group's
    /// length, so all offsets stay valid.
    fn canonicalize_summary(&self) -> Result<(), RecordError> {
        let io = |e: std::io::Error| RecordError::Io {
            path: self.path.clone(),
            reason: crate::output::error_in_words(&e),
        };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&self.path)
            .map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        // Footer record (opcode, length, summary_start, summary_offset_start, crc) + magic.
        const TAIL: u64 = 1 + 8 + 8 + 8 + 4 + 8;
        if len < TAIL + 8 {
            return Err(self.err("file too short for a footer"));
        }
        let mut tail = [0u8; TAIL as usize];
        file.seek(SeekFrom::Start(len - TAIL)).map_err(io)?;
        file.read_exact(&mut tail).map_err(io)?;
        let u64_at =
            |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
        if tail[0] != 0x02 || &tail[(TAIL - 8) as usize..] != mcap::MAGIC {
            return Err(self.err("no footer after finishing"));
        }
        let summary_start = u64_at(&tail, 9);
        let stored_crc = u32::from_le_bytes(tail[25..29].try_into().unwrap_or([0; 4]));
        if summary_start == 0 || summary_start >= len - TAIL {
            return Ok(());
        }
        let footer_start = len - TAIL;
        let mut summary = vec![0u8; (footer_start - summary_start) as usize];
        file.seek(SeekFrom::Start(summary_start)).map_err(io)?;
        file.read_exact(&mut summary).map_err(io)?;
        let crc_of = |summary: &[u8]| {
            let mut h = crc32fast::Hasher::new();
            h.update(summary);
            h.update(&tail[..25]);
            h.finalize()
        };
        if stored_crc != 0 && crc_of(&summary) != stored_crc {
            return Err(self.err("summary CRC does not match before canonicalization"));
        }
        // Split into records.
        let mut records: Vec<(u8, std::ops::Range<usize>)> = Vec::new();
        let mut i = 0;
        while i < summary.len() {
            if i + 9 > summary.len() {
                return Err(self.err("truncated record in the summary"));
            }
            let op = summary[i];
            let n = u64_at(&summary, i + 1) as usize;
            let end = i + 9 + n;
            if end > summary.len() {
                return Err(self.err("truncated record in the summary"));
            }
            records.push((op, i..end));
            i = end;
        }
        let id_of = |r: &std::ops::Range<usize>| {
            u16::from_le_bytes([summary[r.start + 9], summary[r.start + 10]])
        };
        let mut out = Vec::with_capacity(summary.len());
        let mut k = 0;
        while k < records.len() {
            let op = records[k].0;
            let mut j = k;
            while j < records.len() && records[j].0 == op {
                j += 1;
            }
            let mut group: Vec<std::ops::Range<usize>> =
                records[k..j].iter().map(|(_, r)| r.clone()).collect();
            // 0x03 Schema, 0x04 Channel: both start with a u16 id.
            if op == 0x03 || op == 0x04 {
                group.sort_by_key(|r| id_of(r));
            }
            for r in group {
                out.extend_from_slice(&summary[r]);
            }
            k = j;
        }
        if out != summary {
            file.seek(SeekFrom::Start(summary_start)).map_err(io)?;
            file.write_all(&out).map_err(io)?;
            if stored_crc != 0 {
                let crc = crc_of(&out);
                file.seek(SeekFrom::Start(footer_start + 25)).map_err(io)?;
                file.write_all(&crc.to_le_bytes()).map_err(io)?;
            }
            file.flush().map_err(io)?;
        }
        Ok(())
    }
}

impl Recorder for McapRecorder {
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError> {
        let file = File::create(&self.path).map_err(|e| RecordError::Io {
            path: self.path.clone(),
            reason: crate::output::error_in_words(&e),
        })?;
        let mut w = Self::write_options()
            .create(BufWriter::new(file))
            .map_err(|e| self.fail(e))?;
        let meta = info.mcap_texts();
        w.write_metadata(&Metadata {
            name: METADATA_SCENE.to_string(),
            metadata: meta,
        })
        .map_err(|e| self.fail(e))?;
        let no_meta = BTreeMap::new();
        let channel = |w: &mut Writer<BufWriter<File>>,
                       schema: &str,
                       data: &str,
                       topic: &str|
         -> mcap::McapResult<u16> {
            let id = w.add_schema(schema, "jsonschema", data.as_bytes())?;
            w.add_channel(id, topic, "json", &no_meta)
        };
        let channels = (|| -> mcap::McapResult<Channels> {
            Ok(Channels {
                scene: channel(
                    &mut w,
                    "foxglove.SceneUpdate",
                    SCENE_UPDATE_SCHEMA,
                    TOPIC_SCENE,
                )?,
                state: channel(&mut w, SCHEMA_STATE, STATE_SCHEMA, TOPIC_STATE)?,
                energy: channel(&mut w, SCHEMA_ENERGY, ENERGY_SCHEMA, TOPIC_ENERGY)?,
                diagnostics: channel(
                    &mut w,
                    SCHEMA_DIAGNOSTICS,
                    DIAGNOSTICS_SCHEMA,
                    TOPIC_DIAGNOSTICS,
                )?,
                triads: channel(
                    &mut w,
                    "foxglove.SceneUpdate",
                    SCENE_UPDATE_SCHEMA,
                    TOPIC_TRIADS,
                )?,
                twist_density: channel(
                    &mut w,
                    "foxglove.SceneUpdate",
                    SCENE_UPDATE_SCHEMA,
                    TOPIC_TWIST_DENSITY,
                )?,
                curvature: channel(
                    &mut w,
                    "foxglove.SceneUpdate",
                    SCENE_UPDATE_SCHEMA,
                    TOPIC_CURVATURE,
                )?,
                ends: if info.streams.ends {
                    Some(channel(&mut w, SCHEMA_ENDS, ENDS_SCHEMA, TOPIC_ENDS)?)
                } else {
                    None
                },
            })
        })()
        .map_err(|e| self.fail(e))?;
        w.flush().map_err(|e| self.fail(e))?;
        self.writer = Some(w);
        self.channels = Some(channels);
        self.info = Some(info.clone());
        self.sequence = [0; 8];
        self.scales = None;
        Ok(())
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        let (Some(info), Some(ch)) = (self.info.clone(), self.channels.as_ref()) else {
            return Err(self.err("record called before begin"));
        };
        let (scene_ch, state_ch, energy_ch, diag_ch, ends_ch) =
            (ch.scene, ch.state, ch.energy, ch.diagnostics, ch.ends);
        let more = [ch.triads, ch.twist_density, ch.curvature];
        if !frame.time.is_finite() || frame.time < 0.0 {
            return Err(RecordError::NonFinite {
                path: self.path.clone(),
                step: frame.step,
                what: "time".to_string(),
            });
        }
        if (frame.drawing || frame.state) && info.streams.geometry() {
            ensure_geometry_finite(&self.path, frame)?;
        }
        if frame.drawing && info.streams.geometry() {
            let update = self.scene_update(&info, frame);
            self.write_json(0, scene_ch, frame.time, &update)?;
            if self.scales.is_none() {
                self.scales = Some(ColorScales::new(&frame.loads.strains, info.kernel_width));
            }
            let scales = self
                .scales
                .unwrap_or(ColorScales::new(&[], info.kernel_width));
            for (i, update) in self.more_updates(&info, frame, &scales) {
                self.write_json(4 + i, more[i], frame.time, &update)?;
            }
        }
        if frame.state && info.streams.geometry() {
            let rod = frame.rod;
            let state = RodState {
                step: frame.step,
                time: frame.time,
                positions: rod.positions.iter().map(|x| x.to_array()).collect(),
                triads: rod
                    .triads
                    .iter()
                    .map(|d| {
                        [
                            d.x_axis.to_array(),
                            d.y_axis.to_array(),
                            d.z_axis.to_array(),
                        ]
                    })
                    .collect(),
                strains: frame.loads.strains.iter().map(|o| o.to_array()).collect(),
            };
            self.write_json(1, state_ch, frame.time, &state)?;
        }
        if frame.scalars {
            let row = ScalarRow::of_frame(frame, &info.streams, info.closed);
            for (topic, sequence, channel, what) in [
                (Topic::Energy, 2, Some(energy_ch), "energy"),
                (Topic::Diagnostics, 3, Some(diag_ch), "diagnostic"),
                (Topic::Ends, 7, ends_ch, "end"),
            ] {
                let Some(channel) = channel.filter(|_| topic.enabled(&info.streams)) else {
                    continue;
                };
                ensure_finite(
                    &self.path,
                    frame.step,
                    what,
                    row.recorded()
                        .filter(|(f, _)| f.topic == topic)
                        .map(|(_, v)| v),
                )?;
                let m = ScalarMessage { topic, row: &row };
                self.write_json(sequence, channel, frame.time, &m)?;
            }
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        match self.writer.as_mut() {
            Some(w) => w.flush().map_err(|e| RecordError::Mcap {
                path: self.path.clone(),
                reason: crate::output::error_in_words(&e),
            }),
            None => Ok(()),
        }
    }

    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError> {
        let Some(mut w) = self.writer.take() else {
            return Ok(());
        };
        let mut result = Ok(());
        if let Some(error) = &end.error {
            let mut meta = BTreeMap::new();
            meta.insert("error".to_string(), error.clone());
            meta.insert("step".to_string(), end.step.to_string());
            meta.insert("time".to_string(), format!("{:?}", end.time));
            result = w
                .write_metadata(&Metadata {
                    name: "run_end".to_string(),
                    metadata: meta,
                })
                .map_err(|e| self.fail(e));
        }
        w.finish().map_err(|e| self.fail(e))?;
        let mut inner = w.into_inner();
        inner.flush().map_err(|e| RecordError::Io {
            path: self.path.clone(),
            reason: crate::output::error_in_words(&e),
        })?;
        drop(inner);
        self.canonicalize_summary()?;
        result
    }

    fn path(&self) -> Option<&Path> {
        Some(&self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_has_twelve_axis_aligned_edges() {
        let p = box_edges(2.0);
        assert_eq!(p.len(), 24);
        for e in p.chunks(2) {
            let d = [e[1].x - e[0].x, e[1].y - e[0].y, e[1].z - e[0].z];
            assert_eq!(d.iter().filter(|v| **v != 0.0).count(), 1);
            assert_eq!(d.iter().sum::<f64>(), 2.0);
        }
    }

    #[test]
    fn nanoseconds_and_foxglove_time() {
        assert_eq!(time_to_nanos(0.02), 20_000_000);
        assert_eq!(
            FoxgloveTime::from_nanos(1_500_000_000),
            FoxgloveTime {
                sec: 1,
                nsec: 500_000_000
            }
        );
    }

    #[test]
    fn the_json_schemas_list_the_fields_of_their_topic() {
        use crate::record::schema::FIELDS;
        for (schema, topic) in [
            (ENERGY_SCHEMA, Topic::Energy),
            (DIAGNOSTICS_SCHEMA, Topic::Diagnostics),
            (ENDS_SCHEMA, Topic::Ends),
        ] {
            let v: serde_json::Value = serde_json::from_str(schema).expect("parses");
            let mut have: Vec<&str> = v["properties"]
                .as_object()
                .expect("properties")
                .keys()
                .map(String::as_str)
                .collect();
            let mut want: Vec<&str> = vec!["step", "time"];
            want.extend(FIELDS.iter().filter(|f| f.topic == topic).map(|f| f.name));
            have.sort();
            want.sort();
            assert_eq!(have, want, "{topic:?}");
        }
    }

    #[test]
    fn official_schema_is_embedded() {
        let v: serde_json::Value =
            serde_json::from_str(SCENE_UPDATE_SCHEMA).expect("schema parses");
        assert_eq!(v["title"], "foxglove.SceneUpdate");
        for s in [STATE_SCHEMA, ENERGY_SCHEMA, DIAGNOSTICS_SCHEMA, ENDS_SCHEMA] {
            serde_json::from_str::<serde_json::Value>(s).expect("own schema parses");
        }
    }
}

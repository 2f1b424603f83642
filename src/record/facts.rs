//! The run's facts ([`RunFacts`]): what every recorder receives when the run
//! begins and what every recording stores at its start, so that a reader
//! can draw and describe the rod without the scene (whose schema may have
//! moved on since the file was written).
//!
//! Both formats store the same map of texts ([`RunFacts::texts`]), a field
//! each under its name: a string as it is, an integer or boolean as its
//! JSON text (`64`, `true`), a length as Rust's shortest round-trip text
//! (`0.15625`, `1e-5`), so the Rerun viewer (the `ibrod` entity's
//! components) and Foxglove (the `scene` metadata record) show readable
//! values. The scene TOML is the map's `toml` entry; the Rerun recorder
//! logs it as the `scene` text document instead, where the viewer shows it
//! as a document. The MCAP record keeps the scene name under `name`
//! ([`RunFacts::mcap_texts`]), as MCAP files always had it. [`RunFacts::from_texts`] reads the map back
//! through the same serde derive.

use crate::model::FluidModel;
use serde::de::{self, IntoDeserializer, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;

/// Which streams a scene records; what no stream needs is not computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Streams {
    /// `rod/centerline`.
    pub centerline: bool,
    /// `rod/ribbon`.
    pub ribbon: bool,
    /// `rod/triads`.
    pub triads: bool,
    /// `energy/*`.
    pub energies: bool,
    /// `diagnostics/*` that cost O(M) (twist, errors, curvature).
    pub diagnostics: bool,
    /// Writhe and contact sites, O(M²).
    pub topology: bool,
    /// `ends/*` and the tether and load energies: on for a rod whose ends
    /// are held or loaded (set from the scene's `[ends]`, not a
    /// `record.streams` name).
    pub ends: bool,
}

impl Default for Streams {
    fn default() -> Self {
        Streams {
            centerline: true,
            ribbon: true,
            triads: true,
            energies: true,
            diagnostics: true,
            topology: true,
            ends: false,
        }
    }
}

/// The name under which a recording's facts list the ends' streams
/// ([`Streams::ends`]); not a `record.streams` name (the scene's `[ends]`
/// turns them on).
pub const ENDS_STREAM: &str = "ends";

impl Streams {
    /// Names accepted in `record.streams`.
    pub const NAMES: [&'static str; 6] = [
        "centerline",
        "ribbon",
        "triads",
        "energies",
        "diagnostics",
        "topology",
    ];

    /// No stream at all.
    pub fn none() -> Self {
        Streams {
            centerline: false,
            ribbon: false,
            triads: false,
            energies: false,
            diagnostics: false,
            topology: false,
            ends: false,
        }
    }

    /// Turns on the stream called `name`; false if the name is unknown.
    pub fn enable(&mut self, name: &str) -> bool {
        match name {
            "centerline" => self.centerline = true,
            "ribbon" => self.ribbon = true,
            "triads" => self.triads = true,
            "energies" => self.energies = true,
            "diagnostics" => self.diagnostics = true,
            "topology" => self.topology = true,
            ENDS_STREAM => self.ends = true,
            _ => return false,
        }
        true
    }

    /// The enabled stream names.
    pub fn enabled(&self) -> Vec<&'static str> {
        let flags = [
            self.centerline,
            self.ribbon,
            self.triads,
            self.energies,
            self.diagnostics,
            self.topology,
        ];
        Self::NAMES
            .iter()
            .zip(flags)
            .filter(|(_, f)| *f)
            .map(|(n, _)| *n)
            .chain(self.ends.then_some(ENDS_STREAM))
            .collect()
    }

    /// True if any geometry stream is on.
    pub fn geometry(&self) -> bool {
        self.centerline || self.ribbon || self.triads
    }
}

/// The facts of a run that a recording stores at its start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunFacts {
    /// Scene name (`name` in files written before the facts were one map).
    pub scene_name: String,
    /// One-line description of the scene.
    pub description: String,
    /// The program version that wrote the recording.
    pub version: String,
    /// Time scheme (its scene-file name, `euler`, `midpoint` or
    /// `trapezoidal`).
    pub scheme: String,
    /// Fluid model (stored as its scene-file name); `navier-stokes` for a
    /// file that predates the creeping-flow engine.
    #[serde(default)]
    pub fluid_model: FluidModel,
    /// Recorded streams (stored as the comma-separated names).
    pub streams: Streams,
    /// Number of rod points.
    pub n_points: usize,
    /// True for a closed rod: recorders draw the segment `M - 1 → 0`.
    pub closed: bool,
    /// The drawing's cadence in steps (0 when it runs on another schedule).
    pub every: u64,
    /// Grid points per side.
    pub grid_n: usize,
    /// Side of the periodic box, cm.
    pub box_side: f64,
    /// Kernel width `c`, cm.
    pub kernel_width: f64,
    /// Rest length of a rod segment `ds`, cm.
    pub spacing: f64,
    /// Width of the twist ribbon, cm.
    pub ribbon_width: f64,
    /// Length at which triad arrows are drawn, cm.
    pub triad_length: f64,
    /// The resolved scene as TOML.
    #[serde(rename = "toml")]
    pub scene_toml: String,
    /// The state the run started from, when not the scene's own start
    /// (`FILE at step N (t = T s)`, from `--from` or `rod.initial`); empty
    /// and not stored otherwise.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub started_from: String,
}

/// The map key of [`RunFacts::scene_toml`].
pub const TOML_KEY: &str = "toml";

/// Keys of the facts' map as older files spelled them, and their names now.
const RENAMED: [(&str, &str); 1] = [("name", "scene_name")];

/// A stored map with the keys of older files renamed to today's
/// ([`RENAMED`]; a key stored under both names keeps today's).
pub fn current_keys(texts: &BTreeMap<String, String>) -> BTreeMap<String, String> {
    let mut out = texts.clone();
    for (old, new) in RENAMED {
        if let Some(v) = out.remove(old) {
            out.entry(new.to_string()).or_insert(v);
        }
    }
    out
}

impl RunFacts {
    /// The facts of a recording that stores none: empty texts, no streams,
    /// zero sizes.
    pub fn unknown() -> RunFacts {
        RunFacts {
            scene_name: String::new(),
            description: String::new(),
            version: String::new(),
            scheme: String::new(),
            fluid_model: FluidModel::default(),
            streams: Streams::none(),
            n_points: 0,
            closed: false,
            every: 0,
            grid_n: 0,
            box_side: 0.0,
            kernel_width: 0.0,
            spacing: 0.0,
            ribbon_width: 0.0,
            triad_length: 0.0,
            scene_toml: String::new(),
            started_from: String::new(),
        }
    }

    /// The viscosity `fluid.viscosity` of the stored scene, g/(cm s)
    /// (written as a float or an integer); `None` when the scene does not
    /// read or names none.
    pub fn viscosity(&self) -> Option<f64> {
        let table = self.scene_toml.parse::<toml::Table>().ok()?;
        let v = table.get("fluid")?.get("viscosity")?;
        v.as_float().or(v.as_integer().map(|i| i as f64))
    }

    /// True when the run's fluid has inertia (a velocity kept on the
    /// grid), so its recording holds the fluid kinetic energy.
    pub fn fluid_inertia(&self) -> bool {
        self.fluid_model.has_inertia()
    }

    /// The facts as the map both formats store: a field each under its
    /// name, a string as it is, any other value as its JSON text.
    pub fn texts(&self) -> BTreeMap<String, String> {
        let value = serde_json::to_value(self).unwrap_or_default();
        let serde_json::Value::Object(fields) = value else {
            return BTreeMap::new();
        };
        fields
            .into_iter()
            .map(|(k, v)| {
                let text = match v {
                    serde_json::Value::String(s) => s,
                    // Rust's shortest round-trip text (`10.0`, `1e-5`),
                    // as every ibrod recording has stored its lengths.
                    serde_json::Value::Number(n) if n.is_f64() => {
                        format!("{:?}", n.as_f64().unwrap_or_default())
                    }
                    other => other.to_string(),
                };
                (k, text)
            })
            .collect()
    }

    /// The facts' map as the MCAP `scene` metadata record stores it: the
    /// scene name under `name` ([`RENAMED`]), as in every MCAP file ibrod
    /// has written, the rest as [`RunFacts::texts`].
    pub fn mcap_texts(&self) -> BTreeMap<String, String> {
        let mut texts = self.texts();
        for (old, new) in RENAMED {
            if let Some(v) = texts.remove(new) {
                texts.insert(old.to_string(), v);
            }
        }
        texts
    }

    /// The facts from a stored map of texts ([`RunFacts::texts`]); extra
    /// entries are ignored. Fails, naming the field, when one is missing or
    /// does not read as its type.
    pub fn from_texts(texts: &BTreeMap<String, String>) -> Result<RunFacts, String> {
        let texts = current_keys(texts);
        let entries = texts.iter().map(|(k, v)| (k.as_str(), FactText(v)));
        let map = de::value::MapDeserializer::<_, serde_json::Error>::new(entries);
        RunFacts::deserialize(map).map_err(|e| e.to_string())
    }
}

impl Serialize for Streams {
    /// As the comma-separated names of the enabled streams.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.enabled().join(","))
    }
}

impl<'de> Deserialize<'de> for Streams {
    /// From the comma-separated names [`Streams::NAMES`].
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        let mut streams = Streams::none();
        for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if !streams.enable(name) {
                return Err(de::Error::custom(format!(
                    "unknown stream `{name}` (the streams are {})",
                    Streams::NAMES.join(", ")
                )));
            }
        }
        Ok(streams)
    }
}

/// One stored text, deserialized as the type its field asks for: a string
/// field takes the text as it is; any other type reads it as JSON text. A
/// Rerun file from before the facts were texts stored its numbers as
/// scalars, which the reader turns into their text, `closed` as `1` or `0`:
/// a boolean also reads from those.
struct FactText<'a>(&'a str);

impl<'de> IntoDeserializer<'de, serde_json::Error> for FactText<'_> {
    type Deserializer = Self;
    fn into_deserializer(self) -> Self {
        self
    }
}

impl FactText<'_> {
    fn json(&self) -> Result<serde_json::Value, serde_json::Error> {
        serde_json::from_str(self.0)
    }
}

impl<'de> Deserializer<'de> for FactText<'_> {
    type Error = serde_json::Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.json() {
            Ok(j) => j.deserialize_any(v).map_err(de::Error::custom),
            Err(_) => v.visit_str(self.0),
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_str(self.0)
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        v.visit_str(self.0)
    }

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        match self.0.trim() {
            "true" | "1" => v.visit_bool(true),
            "false" | "0" => v.visit_bool(false),
            other => Err(de::Error::invalid_value(
                de::Unexpected::Str(other),
                &"true or false",
            )),
        }
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Self::Error> {
        if self.0 == "null" {
            v.visit_none()
        } else {
            v.visit_some(self)
        }
    }

    /// A unit variant by its name (the fluid model).
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Self::Error> {
        v.visit_enum(de::value::StrDeserializer::<serde_json::Error>::new(self.0))
    }

    serde::forward_to_deserialize_any! {
        i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char bytes byte_buf
        unit unit_struct newtype_struct seq tuple tuple_struct map struct
        identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> RunFacts {
        RunFacts {
            scene_name: "loop".into(),
            description: "a twisted rod, 42".into(),
            version: "0.1.0".into(),
            scheme: "midpoint".into(),
            fluid_model: FluidModel::Stokes,
            streams: Streams {
                ribbon: false,
                ..Streams::default()
            },
            n_points: 120,
            closed: true,
            every: 10,
            grid_n: 64,
            box_side: 10.0,
            kernel_width: 0.15625,
            spacing: 0.1 + 0.2,
            ribbon_width: 0.1,
            triad_length: 0.25,
            scene_toml: "[rod]\npoints = 120\n".into(),
            started_from: String::new(),
        }
    }

    #[test]
    fn the_facts_read_back_from_their_texts_and_the_texts_are_readable() {
        let f = facts();
        let t = f.texts();
        assert_eq!(t["scene_name"], "loop");
        assert_eq!(
            t["streams"],
            "centerline,triads,energies,diagnostics,topology"
        );
        assert_eq!(t["closed"], "true");
        assert_eq!(t["grid_n"], "64");
        assert_eq!(t["box_side"], "10.0");
        assert_eq!(t["spacing"], "0.30000000000000004");
        assert_eq!(t[TOML_KEY], "[rod]\npoints = 120\n");
        let mut tiny = f.clone();
        tiny.spacing = 1e-5;
        tiny.box_side = 1e16;
        assert_eq!(tiny.texts()["spacing"], "1e-5");
        assert_eq!(tiny.texts()["box_side"], "1e16");
        assert_eq!(RunFacts::from_texts(&tiny.texts()).unwrap(), tiny);
        let m = f.mcap_texts();
        assert_eq!((m["name"].as_str(), m.get("scene_name")), ("loop", None));
        assert_eq!(RunFacts::from_texts(&m).unwrap(), f);
        assert_eq!(t.len(), 16);
        assert_eq!(RunFacts::from_texts(&t).unwrap(), f);
        // A string that reads as JSON stays a string.
        let mut odd = f.clone();
        odd.scene_name = "42".into();
        odd.description = "true".into();
        assert_eq!(RunFacts::from_texts(&odd.texts()).unwrap(), odd);
        // A missing or unreadable field is named.
        let mut t2 = t.clone();
        t2.remove("kernel_width");
        let e = RunFacts::from_texts(&t2).unwrap_err();
        assert!(e.contains("missing field `kernel_width`"), "{e}");
        t2.insert("kernel_width".into(), "wide".into());
        assert!(RunFacts::from_texts(&t2).is_err());
    }

    #[test]
    fn facts_as_older_files_stored_them_read_back() {
        let f = facts();
        // MCAP metadata: `name`, numbers in Rust's Debug text.
        let mut t = f.texts();
        let name = t.remove("scene_name").unwrap();
        t.insert("name".into(), name);
        assert_eq!(RunFacts::from_texts(&t).unwrap(), f);
        // Rerun scalars turned into text, `closed` as 1 or 0.
        let mut t = f.texts();
        t.insert("closed".into(), "1".into());
        t.insert("box_side".into(), "10".into());
        assert_eq!(RunFacts::from_texts(&t).unwrap(), f);
        // Files from before the creeping-flow engine name no fluid model:
        // they ran the Navier-Stokes engine.
        let mut t = f.texts();
        t.remove("fluid_model");
        let read = RunFacts::from_texts(&t).unwrap();
        assert_eq!(read.fluid_model, FluidModel::NavierStokes);
        // The stored scene's viscosity, written either way.
        for (toml, mu) in [
            ("[fluid]\nviscosity = 10", Some(10.0)),
            ("[fluid]\nviscosity = 0.5", Some(0.5)),
            ("", None),
        ] {
            let f = RunFacts {
                scene_toml: toml.into(),
                ..facts()
            };
            assert_eq!(f.viscosity(), mu, "{toml}");
        }
        // A name that is no fluid model is refused, naming the names.
        let mut t = f.texts();
        t.insert("fluid_model".into(), "stokez".into());
        let e = RunFacts::from_texts(&t).unwrap_err();
        assert!(e.contains("stokez") && e.contains("navier-stokes"), "{e}");
        assert!(read.fluid_inertia());
    }
}

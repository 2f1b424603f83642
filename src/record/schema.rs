//! The recorded streams' one schema, and the frame and row types that
//! recordings hold.
//!
//! [`FIELDS`] lists every scalar stream once: its name, where each format
//! puts it, its unit, the scene option that turns it on and how to get it
//! from a state. Both writers ([`crate::record::rrd`],
//! [`crate::record::mcap_log`]), both readers ([`crate::playback`]),
//! `inspect`, the energy plot and the sweep's records iterate this table;
//! adding a diagnostic means adding one [`Quantity`] and one row here.
//!
//! [`ScalarRow`] holds one value per field, `None` where the field was not
//! recorded (its stream was off, or it does not apply, like the linking
//! number of an open rod); [`GeometryFrame`] holds one recorded rod state.

use super::facts::Streams;
use super::sink::{Energies, Frame};
use crate::diagnostics::{Diagnostics, EndDiagnostics, HelixFit};
use crate::rod::ElasticEnergy;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Which `record.streams` option turns a field on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// `energies`.
    Energies,
    /// `diagnostics` (the O(M) ones).
    Diagnostics,
    /// `topology` (writhe, contacts, linking; O(M²)).
    Topology,
    /// On whenever scalars are recorded (the time step).
    Clock,
    /// The ends of a held or loaded rod ([`Streams::ends`]).
    Ends,
}

impl Group {
    /// True if `streams` records this group.
    pub fn enabled(self, streams: &Streams) -> bool {
        match self {
            Group::Energies => streams.energies,
            Group::Diagnostics => streams.diagnostics,
            Group::Topology => streams.topology,
            Group::Clock => true,
            Group::Ends => streams.ends,
        }
    }
}

/// The MCAP topic whose JSON message carries a field (as key [`Field::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    /// `/energy`.
    Energy,
    /// `/diagnostics`.
    Diagnostics,
    /// `/ends`: the ends of a held or loaded rod, with the tethers' energy
    /// and the loads' work.
    Ends,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 3] = [Topic::Energy, Topic::Diagnostics, Topic::Ends];

    /// True if a message of this topic is written for `streams`. (The time
    /// step rides on `/diagnostics`, so an MCAP file without that topic has
    /// no time step; a Rerun file has it whenever it has scalars.)
    pub fn enabled(self, streams: &Streams) -> bool {
        match self {
            Topic::Energy => streams.energies,
            Topic::Diagnostics => streams.diagnostics || streams.topology,
            Topic::Ends => streams.ends,
        }
    }
}

/// What a field's getter reads: the scalars of one state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Energies.
    pub energies: Energies,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
    /// The time step that led to this state (0 for the initial state), s.
    pub dt: f64,
}

impl Sample {
    /// The scalars of a recorded frame.
    pub fn of(frame: &Frame) -> Sample {
        Sample {
            energies: frame.energies,
            diagnostics: frame.diagnostics,
            dt: frame.dt,
        }
    }
}

/// Names of the scalar fields; `FIELDS[q as usize]` describes `q`.
#[allow(missing_docs)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Quantity {
    EnergyBend,
    EnergyTwist,
    EnergyShear,
    EnergyStretch,
    EnergyElastic,
    EnergyKinetic,
    EnergyTotal,
    Twist,
    ExcessTwist,
    Writhe,
    ContactSites,
    OrthonormalityError,
    StretchError,
    TangentMisalignment,
    MaxCurvature,
    Linking,
    TimeStep,
    TetherEnergy,
    LoadWork,
    ContactEnergy,
    StartForce,
    EndForce,
    StartTorque,
    EndTorque,
    Extension,
    ImposedTurns,
    OpenTwist,
    OpenWrithe,
    OpenLinking,
}

/// One scalar stream.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// Which quantity (its index in [`FIELDS`]).
    pub quantity: Quantity,
    /// Short name: the key in the MCAP message and the series name.
    pub name: &'static str,
    /// Rerun entity path.
    pub path: &'static str,
    /// MCAP topic.
    pub topic: Topic,
    /// Unit, for plots and documentation.
    pub unit: &'static str,
    /// The stream option that turns it on.
    pub group: Group,
    /// Only a closed rod has it (the linking number).
    pub closed_only: bool,
    /// Only a fluid on the grid has it (the kinetic energy; Stokes flow has
    /// none, and its getter gives `None`).
    pub grid_only: bool,
    /// A count, written as a JSON integer.
    pub integer: bool,
    /// Series colour in the Rerun viewer, if it has its own.
    pub color: Option<[u8; 3]>,
    /// The value of a state (`None` where the state has none, e.g. a writhe
    /// not computed at this step).
    pub get: fn(&Sample) -> Option<f64>,
}

impl Field {
    /// True if a recording with `streams` of a rod (`closed` or not) holds
    /// this field.
    pub fn recorded(&self, streams: &Streams, closed: bool) -> bool {
        self.group.enabled(streams) && (closed || !self.closed_only)
    }
}

const ENERGY: &str = "g cm²/s²";

macro_rules! field {
    ($q:ident, $name:literal, $path:literal, $topic:ident, $unit:expr, $group:ident, $get:expr) => {
        Field {
            quantity: Quantity::$q,
            name: $name,
            path: $path,
            topic: Topic::$topic,
            unit: $unit,
            group: Group::$group,
            closed_only: false,
            grid_only: false,
            integer: false,
            color: None,
            get: $get,
        }
    };
}

/// The ends' value `get` of a state (`None` for a free rod).
fn ends_of(s: &Sample, get: fn(&EndDiagnostics) -> f64) -> Option<f64> {
    s.diagnostics.ends.as_ref().map(get)
}

/// Every scalar field, in the order both formats have always written them
/// (energies, diagnostics, the time step, then the ends of a held or loaded
/// rod).
pub const FIELDS: [Field; 29] = [
    Field {
        color: Some([31, 119, 180]),
        ..field!(
            EnergyBend,
            "bend",
            "energy/bend",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.elastic.bend)
        )
    },
    Field {
        color: Some([255, 127, 14]),
        ..field!(
            EnergyTwist,
            "twist",
            "energy/twist",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.elastic.twist)
        )
    },
    Field {
        color: Some([44, 160, 44]),
        ..field!(
            EnergyShear,
            "shear",
            "energy/shear",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.elastic.shear)
        )
    },
    Field {
        color: Some([148, 103, 189]),
        ..field!(
            EnergyStretch,
            "stretch",
            "energy/stretch",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.elastic.stretch)
        )
    },
    Field {
        color: Some([127, 127, 127]),
        ..field!(
            EnergyElastic,
            "elastic",
            "energy/elastic",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.elastic.total())
        )
    },
    Field {
        color: Some([214, 39, 40]),
        grid_only: true,
        ..field!(
            EnergyKinetic,
            "kinetic",
            "energy/kinetic",
            Energy,
            ENERGY,
            Energies,
            |s| s.energies.kinetic
        )
    },
    Field {
        color: Some([20, 20, 20]),
        ..field!(
            EnergyTotal,
            "total",
            "energy/total",
            Energy,
            ENERGY,
            Energies,
            |s| Some(s.energies.total())
        )
    },
    Field {
        color: Some([255, 127, 14]),
        ..field!(
            Twist,
            "twist",
            "diagnostics/twist",
            Diagnostics,
            "turns",
            Diagnostics,
            |s| Some(s.diagnostics.twist)
        )
    },
    field!(
        ExcessTwist,
        "excess_twist",
        "diagnostics/excess_twist",
        Diagnostics,
        "turns",
        Diagnostics,
        |s| Some(s.diagnostics.excess_twist)
    ),
    Field {
        color: Some([31, 119, 180]),
        ..field!(
            Writhe,
            "writhe",
            "diagnostics/writhe",
            Diagnostics,
            "turns",
            Topology,
            |s| s.diagnostics.writhe
        )
    },
    Field {
        integer: true,
        ..field!(
            ContactSites,
            "contact_sites",
            "diagnostics/contact_sites",
            Diagnostics,
            "",
            Topology,
            |s| s.diagnostics.contact_sites.map(|c| c as f64)
        )
    },
    field!(
        OrthonormalityError,
        "orthonormality_error",
        "diagnostics/orthonormality_error",
        Diagnostics,
        "",
        Diagnostics,
        |s| Some(s.diagnostics.orthonormality_error)
    ),
    field!(
        StretchError,
        "stretch_error",
        "diagnostics/stretch_error",
        Diagnostics,
        "",
        Diagnostics,
        |s| Some(s.diagnostics.stretch_error)
    ),
    field!(
        TangentMisalignment,
        "tangent_misalignment",
        "diagnostics/tangent_misalignment",
        Diagnostics,
        "",
        Diagnostics,
        |s| Some(s.diagnostics.tangent_misalignment)
    ),
    field!(
        MaxCurvature,
        "max_curvature",
        "diagnostics/max_curvature",
        Diagnostics,
        "1/cm",
        Diagnostics,
        |s| Some(s.diagnostics.max_curvature)
    ),
    Field {
        closed_only: true,
        color: Some([20, 20, 20]),
        ..field!(
            Linking,
            "linking",
            "diagnostics/linking",
            Diagnostics,
            "turns",
            Topology,
            |s| s.diagnostics.linking
        )
    },
    field!(
        TimeStep,
        "time_step",
        "time/step",
        Diagnostics,
        "s",
        Clock,
        |s| (s.dt > 0.0 && s.dt.is_finite()).then_some(s.dt)
    ),
    field!(
        TetherEnergy,
        "tether_energy",
        "energy/tether",
        Ends,
        ENERGY,
        Ends,
        |s| ends_of(s, |e| e.tether_energy)
    ),
    field!(LoadWork, "work", "energy/work", Ends, ENERGY, Ends, |s| {
        ends_of(s, |e| e.work)
    }),
    field!(
        ContactEnergy,
        "contact_energy",
        "energy/contact",
        Ends,
        ENERGY,
        Ends,
        |s| s.diagnostics.ends.as_ref().and_then(|e| e.contact_energy)
    ),
    field!(
        StartForce,
        "start_force",
        "ends/start_force",
        Ends,
        "dyn",
        Ends,
        |s| ends_of(s, |e| e.start_force)
    ),
    field!(
        EndForce,
        "end_force",
        "ends/end_force",
        Ends,
        "dyn",
        Ends,
        |s| ends_of(s, |e| e.end_force)
    ),
    field!(
        StartTorque,
        "start_torque",
        "ends/start_torque",
        Ends,
        "dyn cm",
        Ends,
        |s| ends_of(s, |e| e.start_torque)
    ),
    field!(
        EndTorque,
        "end_torque",
        "ends/end_torque",
        Ends,
        "dyn cm",
        Ends,
        |s| ends_of(s, |e| e.end_torque)
    ),
    field!(
        Extension,
        "extension",
        "ends/extension",
        Ends,
        "cm",
        Ends,
        |s| ends_of(s, |e| e.extension)
    ),
    field!(
        ImposedTurns,
        "imposed_turns",
        "ends/imposed_turns",
        Ends,
        "turns",
        Ends,
        |s| ends_of(s, |e| e.imposed_turns)
    ),
    field!(
        OpenTwist,
        "open_twist",
        "ends/twist",
        Ends,
        "turns",
        Ends,
        |s| ends_of(s, |e| e.twist)
    ),
    field!(
        OpenWrithe,
        "open_writhe",
        "ends/writhe",
        Ends,
        "turns",
        Ends,
        |s| s.diagnostics.ends.and_then(|e| e.writhe)
    ),
    field!(
        OpenLinking,
        "open_linking",
        "ends/linking",
        Ends,
        "turns",
        Ends,
        |s| s.diagnostics.ends.and_then(|e| e.linking)
    ),
];

/// Number of scalar fields.
pub const FIELD_COUNT: usize = FIELDS.len();

/// The fields of one group, in table order.
pub fn fields_of(group: Group) -> impl Iterator<Item = &'static Field> {
    FIELDS.iter().filter(move |f| f.group == group)
}

/// Energies as a record: each energy field of [`FIELDS`] by name (the run
/// summary's and a sweep record's `energy`: `bend`, `twist`, `shear`,
/// `stretch`, `elastic`, `kinetic`, `total`), `null` for a value that is
/// not finite; a field the state does not have (the kinetic energy of
/// Stokes flow) is left out.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct EnergyMap(pub BTreeMap<String, Option<f64>>);

impl EnergyMap {
    /// The energy fields of `e`.
    pub fn of(e: Energies) -> EnergyMap {
        let sample = Sample {
            energies: e,
            ..Default::default()
        };
        EnergyMap(
            fields_of(Group::Energies)
                .filter_map(|f| {
                    let v = (f.get)(&sample)?;
                    Some((f.name.to_string(), Some(v).filter(|v| v.is_finite())))
                })
                .collect(),
        )
    }

    /// The energy named `name` ([`Field::name`]), if present.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.get(name).copied().flatten()
    }
}

/// A helix fit as a record: radius, `pitch` (the paper's, rise per
/// radian, cm), misfit and axis (run summaries, `ibrod inspect --json`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HelixRecord {
    /// Radius, cm.
    pub radius: f64,
    /// Rise per radian, cm.
    pub pitch: f64,
    /// Root-mean-square radial misfit over the radius.
    pub misfit: f64,
    /// Unit axis direction.
    pub axis: [f64; 3],
}

impl From<&HelixFit> for HelixRecord {
    fn from(h: &HelixFit) -> HelixRecord {
        HelixRecord {
            radius: h.radius,
            pitch: h.rise_per_radian,
            misfit: h.misfit,
            axis: h.axis.to_array(),
        }
    }
}

/// The field at Rerun entity path `path` (with or without the leading `/`).
pub fn field_at_path(path: &str) -> Option<&'static Field> {
    let p = path.trim_start_matches('/');
    FIELDS.iter().find(|f| f.path == p)
}

impl Field {
    /// Its name as a column of a table (`ibrod export`) and in `plot
    /// --field`: `energy_<name>` for an energy (`energy_twist`), the name
    /// itself for a diagnostic or an end's stream (`twist`, `writhe`,
    /// `time_step`, `tether_energy`, `start_force`).
    pub fn column(&self) -> String {
        match self.topic {
            Topic::Energy => format!("energy_{}", self.name),
            Topic::Diagnostics | Topic::Ends => self.name.to_string(),
        }
    }
}

/// The field a user names: its path (`diagnostics/writhe`), its
/// [`Field::column`] (`writhe`, `energy_bend`), or `link` for `linking`.
pub fn field_named(name: &str) -> Option<&'static Field> {
    let name = if name == "link" { "linking" } else { name };
    field_at_path(name).or_else(|| FIELDS.iter().find(|f| f.column() == name))
}

impl Quantity {
    /// Its row in [`FIELDS`].
    pub fn field(self) -> &'static Field {
        &FIELDS[self as usize]
    }
}

/// One scalar row of a recording: a value per [`FIELDS`] entry, `None`
/// where the field was not recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarRow {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Values in [`FIELDS`] order.
    pub values: [Option<f64>; FIELD_COUNT],
}

impl Default for ScalarRow {
    fn default() -> Self {
        ScalarRow::new(0, 0.0)
    }
}

impl ScalarRow {
    /// A row at `step`, `time` with nothing recorded.
    pub fn new(step: u64, time: f64) -> Self {
        ScalarRow {
            step,
            time,
            values: [None; FIELD_COUNT],
        }
    }

    /// The row a recording with `streams` holds for `sample`: each field
    /// its group turns on, the others absent.
    pub fn of(step: u64, time: f64, sample: &Sample, streams: &Streams, closed: bool) -> Self {
        let mut row = ScalarRow::new(step, time);
        for (v, f) in row.values.iter_mut().zip(&FIELDS) {
            if f.recorded(streams, closed) {
                *v = (f.get)(sample);
            }
        }
        row
    }

    /// The row a recording with `streams` holds for a recorded `frame`.
    pub fn of_frame(frame: &Frame, streams: &Streams, closed: bool) -> Self {
        ScalarRow::of(frame.step, frame.time, &Sample::of(frame), streams, closed)
    }

    /// The value of `q`, if recorded.
    pub fn get(&self, q: Quantity) -> Option<f64> {
        self.values[q as usize]
    }

    /// Sets the value of `q`.
    pub fn set(&mut self, q: Quantity, v: Option<f64>) {
        self.values[q as usize] = v;
    }

    /// The energies, if recorded (each elastic part, and the kinetic energy
    /// where the fluid has one).
    pub fn energies(&self) -> Option<Energies> {
        use Quantity::*;
        Some(Energies {
            elastic: ElasticEnergy {
                bend: self.get(EnergyBend)?,
                twist: self.get(EnergyTwist)?,
                shear: self.get(EnergyShear)?,
                stretch: self.get(EnergyStretch)?,
            },
            kinetic: self.get(EnergyKinetic),
        })
    }

    /// The recorded fields with their values, in table order.
    pub fn recorded(&self) -> impl Iterator<Item = (&'static Field, f64)> + '_ {
        FIELDS
            .iter()
            .zip(self.values)
            .filter_map(|(f, v)| v.map(|v| (f, v)))
    }
}

/// One geometry frame.
#[derive(Clone, Debug, PartialEq)]
pub struct GeometryFrame {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Points.
    pub positions: Vec<DVec3>,
    /// Triads (columns D1, D2, D3).
    pub triads: Vec<DMat3>,
    /// Segment strains.
    pub strains: Vec<DVec3>,
}

impl GeometryFrame {
    /// The frame of a closed rod as an open polyline that ends where it
    /// starts: point and triad 0 repeated at the end, so that a renderer of
    /// open rods draws the closing segment `M - 1 → 0`.
    pub fn with_closing_segment(&self) -> GeometryFrame {
        let mut f = self.clone();
        if let Some(x) = self.positions.first() {
            f.positions.push(*x);
        }
        if let Some(d) = self.triads.first() {
            if self.triads.len() == self.positions.len() {
                f.triads.push(*d);
            }
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_quantity_indexes_its_own_row_and_paths_are_unique() {
        for (i, f) in FIELDS.iter().enumerate() {
            assert_eq!(f.quantity as usize, i, "{}", f.path);
            assert_eq!(field_at_path(f.path).map(|g| g.quantity), Some(f.quantity));
        }
        let mut keys: Vec<(bool, &str)> = FIELDS
            .iter()
            .map(|f| (f.topic == Topic::Energy, f.name))
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), FIELD_COUNT, "an MCAP key used twice in a topic");
        let mut columns: Vec<String> = FIELDS.iter().map(|f| f.column()).collect();
        columns.sort();
        columns.dedup();
        assert_eq!(columns.len(), FIELD_COUNT, "a column name used twice");
        for f in &FIELDS {
            assert_eq!(
                field_named(&f.column()).map(|g| g.quantity),
                Some(f.quantity)
            );
        }
        assert_eq!(
            field_named("twist").map(|f| f.path),
            Some("diagnostics/twist")
        );
        assert_eq!(
            field_named("link").map(|f| f.quantity),
            Some(Quantity::Linking)
        );
        assert!(field_named("bend").is_none(), "an energy is energy_bend");
    }

    #[test]
    fn a_row_holds_only_what_its_streams_record() {
        let sample = Sample {
            dt: 0.01,
            diagnostics: Diagnostics {
                writhe: Some(0.5),
                linking: Some(1.5),
                contact_sites: Some(2),
                ..Default::default()
            },
            ..Default::default()
        };
        let mut streams = Streams::none();
        streams.energies = true;
        let row = ScalarRow::of(3, 0.03, &sample, &streams, true);
        assert!(row.energies().is_some());
        assert_eq!(row.get(Quantity::Twist), None);
        assert_eq!(row.get(Quantity::Writhe), None);
        assert_eq!(row.get(Quantity::TimeStep), Some(0.01));
        let row = ScalarRow::of(3, 0.03, &sample, &Streams::default(), false);
        assert_eq!(row.get(Quantity::Linking), None, "open rod");
        assert_eq!(row.get(Quantity::ContactSites), Some(2.0));
    }
}

//! Scene files: TOML schema with defaults from the paper's Table I,
//! `--set key=value` overrides, and validation into typed parameters.
//!
//! Flow: preset or file → [`Scene::load`] → [`Scene::set`] per override →
//! [`Scene::validate`] → [`ValidScene`] (plain `Copy` structs the solver uses).
//! Solvers never see TOML or strings.

use crate::error::SceneError;
use crate::fluid::FluidParams;
use crate::grid::Grid;
use crate::model::{FluidModel, ModelConfig, RodGeometry, Scheme, CREEPING_REYNOLDS};
use crate::record::Streams;
use crate::rod::ends::{EndCondition, EndKind, Ends};
use crate::rod::RodMaterial;
use crate::settle::{auto_window, SettleRule};
use crate::simulation::{RecordSchedules, Schedule, Schedules};
use crate::time_step::TimeStep;
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The kind of value a key takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A number; strings like `"4pi"`, `"0.5pi"`, `"pi/2"` are accepted.
    Number,
    /// A whole number.
    Integer,
    /// Two numbers `[a, b]`; a single number `x` means `[x, x]` (`[x, 0]` for curvature).
    Pair,
    /// Three numbers `[x, y, z]`.
    Vector3,
    /// A number or `"auto"`.
    NumberOrAuto,
    /// A time step: a number, `"auto"` or `"limit"`.
    Step,
    /// A number in cm or a multiple of the mesh width like `"2h"`.
    Width,
    /// A string.
    Text,
    /// A list of strings.
    List,
    /// `true` or `false`.
    Bool,
    /// When an output runs: a whole number of steps (`10`), or a text
    /// `"10 steps"`, `"0.5 s"` (simulated), `"60 s wall"` (also `min`, `h`),
    /// `"never"`.
    Schedule,
}

/// The range or set of values a key allows, checked for every key before
/// the cross-key rules of [`Scene::validate`].
#[derive(Clone, Copy, Debug)]
pub enum Check {
    /// Nothing beyond its kind (or only a cross-key rule).
    Kind,
    /// A positive, finite number (each number of a pair).
    Positive,
    /// A finite number (each number of a pair or vector).
    Finite,
    /// A number in `[lo, hi]` (or `[lo, hi)` with `hi_open`), with a note on
    /// its unit for the message.
    Range {
        /// Smallest value allowed.
        lo: f64,
        /// Largest value (or the bound it must stay below).
        hi: f64,
        /// `hi` itself is not allowed.
        hi_open: bool,
        /// Said after the range in the message (may be empty).
        note: &'static str,
    },
    /// A whole number from `lo` to `hi` (even with `even`).
    Whole {
        /// Smallest value.
        lo: i64,
        /// Largest value (`i64::MAX`: no bound).
        hi: i64,
        /// Only even numbers.
        even: bool,
    },
    /// One of these words.
    OneOf(&'static [&'static str]),
    /// Each item one of these words.
    EachOf(&'static [&'static str]),
    /// The name of a time-stepping scheme ([`Scheme::ALL`]).
    Scheme,
    /// A schedule of at least one step, or a positive time.
    Schedule,
    /// A schedule, or `"drawing"`: the same as `record.every`.
    ScheduleOrDrawing,
    /// A non-empty name without slashes.
    Name,
    /// Each item a path ending in one of these extensions.
    Extensions(&'static [&'static str]),
}

/// One key of the schema.
#[derive(Clone, Copy, Debug)]
pub struct KeySpec {
    /// Dotted key, e.g. `rod.twist`.
    pub key: &'static str,
    /// Value kind.
    pub kind: Kind,
    /// Unit (empty if none).
    pub unit: &'static str,
    /// Default as TOML text.
    pub default: &'static str,
    /// What the key means.
    pub doc: &'static str,
    /// What values it allows.
    pub check: Check,
}

/// Every key a scene file may hold, with its default (paper Table I).
pub const SCHEMA: &[KeySpec] = &[
    KeySpec {
        key: "name",
        kind: Kind::Text,
        unit: "",
        default: "\"custom\"",
        doc: "scene name (recordings default to recordings/<name>.rrd)",
        check: Check::Name,
    },
    KeySpec {
        key: "description",
        kind: Kind::Text,
        unit: "",
        default: "\"\"",
        doc: "one line saying what the scene shows",
        check: Check::Kind,
    },
    KeySpec {
        key: "fluid.density",
        kind: Kind::Number,
        unit: "g/cm³",
        default: "1.0",
        doc: "fluid density ρ",
        check: Check::Positive,
    },
    KeySpec {
        key: "fluid.viscosity",
        kind: Kind::Number,
        unit: "g/(cm s)",
        default: "0.01",
        doc: "dynamic viscosity μ",
        check: Check::Positive,
    },
    KeySpec {
        key: "fluid.advection",
        kind: Kind::Text,
        unit: "",
        default: "\"on\"",
        doc: "advection term ρ S_h(u): \"on\", \"off\" (unsteady Stokes), or \"auto\" (off when the Reynolds estimate ρ a k²/μ² is below 0.1, a the largest bending/twist modulus, k = max(|κ|, |τ|, 1/L))",
        check: Check::OneOf(&["on", "off", "auto"]),
    },
    KeySpec {
        key: "fluid.box",
        kind: Kind::Number,
        unit: "cm",
        default: "10.0",
        doc: "side Lb of the periodic box",
        check: Check::Positive,
    },
    KeySpec {
        key: "fluid.grid",
        kind: Kind::Integer,
        unit: "cells",
        default: "64",
        doc: "cells N per side (even)",
        check: Check::Whole {
            lo: 8,
            hi: 1024,
            even: true,
        },
    },
    KeySpec {
        key: "fluid.model",
        kind: Kind::Text,
        unit: "",
        default: "\"navier-stokes\"",
        doc: "the fluid and its engine: \"navier-stokes\" (periodic box on the grid, immersed boundary coupling: the paper's method), \"stokes\" (unbounded creeping flow by regularized Stokeslets and rotlets over the rod's points; no grid, no box, no density: docs/stokes.md) or \"stokes-periodic\" (creeping flow in the same periodic box: the steady Stokes equations on the grid with the immersed boundary kernel; no density, no velocity kept between steps)",
        check: Check::OneOf(&FluidModel::NAMES),
    },
    KeySpec {
        key: "rod.length",
        kind: Kind::Number,
        unit: "cm",
        default: "6.0",
        doc: "rest length L",
        check: Check::Positive,
    },
    KeySpec {
        key: "rod.points",
        kind: Kind::Integer,
        unit: "",
        default: "120",
        doc: "number of rod points M",
        check: Check::Whole {
            lo: 3,
            hi: 100_000,
            even: false,
        },
    },
    KeySpec {
        key: "rod.closed",
        kind: Kind::Bool,
        unit: "",
        default: "false",
        doc: "closed rod: segment M-1 → 0 closes it, rod.length is the rest circumference 2π r0, ds = L/M, and the initial state is the twisted ring of Lim et al. (2008)",
        check: Check::Kind,
    },
    KeySpec {
        key: "rod.ring_twist_turns",
        kind: Kind::Number,
        unit: "turns",
        default: "0.0",
        doc: "turns p of twist in the closed ring's initial triads, a whole number (rod.closed = true only; rod.twist = τ makes the excess twist p - τ r0)",
        check: Check::Range {
            lo: -1e6,
            hi: 1e6,
            hi_open: false,
            note: "turns",
        },
    },
    KeySpec {
        key: "rod.ring_seed",
        kind: Kind::Number,
        unit: "cm",
        default: "0.0",
        doc: "out-of-plane displacement δ cos 2θ of the closed ring's points, a seed of Michell's mode (rod.closed = true only)",
        check: Check::Range {
            lo: -0.5,
            hi: 0.5,
            hi_open: false,
            note: "cm",
        },
    },
    KeySpec {
        key: "rod.initial",
        kind: Kind::Text,
        unit: "",
        default: "\"\"",
        doc: "a long-form CSV file (columns step, point, x, y, z, d1x … d3z, one step: what ibrod export writes with --fields positions,triads) whose centerline and triads the run starts from instead of the straight rod or the ring, relative to the working directory; rod.points and rod.closed must fit it; empty: the scene's own start",
        check: Check::Kind,
    },
    KeySpec {
        key: "rod.bending_modulus",
        kind: Kind::Pair,
        unit: "g cm³/s²",
        default: "[0.3, 0.3]",
        doc: "bending moduli [a1, a2]",
        check: Check::Positive,
    },
    KeySpec {
        key: "rod.twist_modulus",
        kind: Kind::Number,
        unit: "g cm³/s²",
        default: "0.2",
        doc: "twist modulus a3",
        check: Check::Positive,
    },
    KeySpec {
        key: "rod.shear_modulus",
        kind: Kind::Pair,
        unit: "g cm/s²",
        default: "[54.0, 54.0]",
        doc: "shear moduli [b1, b2]",
        check: Check::Positive,
    },
    KeySpec {
        key: "rod.stretch_modulus",
        kind: Kind::Number,
        unit: "g cm/s²",
        default: "54.0",
        doc: "stretch modulus b3",
        check: Check::Positive,
    },
    KeySpec {
        key: "rod.curvature",
        kind: Kind::Pair,
        unit: "1/cm",
        default: "[0.0, 0.0]",
        doc: "intrinsic curvature [κ1, κ2]",
        check: Check::Finite,
    },
    KeySpec {
        key: "rod.twist",
        kind: Kind::Number,
        unit: "1/cm",
        default: "0.0",
        doc: "intrinsic twist τ (\"4pi\" accepted)",
        check: Check::Finite,
    },
    KeySpec {
        key: "rod.perturbation",
        kind: Kind::Number,
        unit: "",
        default: "1e-4",
        doc: "initial perturbation ε",
        check: Check::Range {
            lo: 0.0,
            hi: 0.5,
            hi_open: true,
            note: "",
        },
    },
    KeySpec {
        key: "rod.offset",
        kind: Kind::Vector3,
        unit: "cm",
        default: "[0.0, 0.0, 0.0]",
        doc: "offset [x, y, z] of the rod's centre from the box centre (each within ±box/2)",
        check: Check::Finite,
    },
    KeySpec {
        key: "rod.noise",
        kind: Kind::Number,
        unit: "cm, rad",
        default: "0.0",
        doc: "amplitude of a random perturbation of every point (cm) and triad (radians), on top of ε; a seed with every wavelength",
        check: Check::Range {
            lo: 0.0,
            hi: 0.1,
            hi_open: false,
            note: "cm for positions, radians for triads",
        },
    },
    KeySpec {
        key: "rod.noise_seed",
        kind: Kind::Integer,
        unit: "",
        default: "1",
        doc: "seed of rod.noise (SplitMix64; the same seed gives the same bits)",
        check: Check::Whole {
            lo: 0,
            hi: i64::MAX,
            even: false,
        },
    },
    KeySpec {
        key: "ends.start.kind",
        kind: Kind::Text,
        unit: "",
        default: "\"free\"",
        doc: "what holds the end at point 0 (an open rod only; docs/ends.md): \"free\" (nothing: the paper's rod), \"held\" (the point tethered where it started), \"clamped\" (point and triad tethered where they started), \"driven\" (point and triad tethered to targets that move: the point at ends.start.speed, the triad turned by ends.start.turns), \"turned\" (the triad tethered and turned, the point free: a magnetic bead pulled by ends.start.force), \"pulled\" (as turned, the point held on the pulling axis and free along it: a bead the rod cannot pass round)",
        check: Check::OneOf(&EndKind::NAMES),
    },
    KeySpec {
        key: "ends.start.speed",
        kind: Kind::Vector3,
        unit: "cm/s",
        default: "[0.0, 0.0, 0.0]",
        doc: "velocity [x, y, z] of a driven end's target point",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.start.turns",
        kind: Kind::Number,
        unit: "turns",
        default: "0.0",
        doc: "turns imposed on a driven, turned or pulled end's triad about the end's initial tangent, positive when they add twist (right-handed about the outward tangent)",
        check: Check::Range {
            lo: -1e6,
            hi: 1e6,
            hi_open: false,
            note: "turns",
        },
    },
    KeySpec {
        key: "ends.start.turn_time",
        kind: Kind::Number,
        unit: "s",
        default: "1.0",
        doc: "time over which ends.start.turns are imposed at a steady rate (0: at once)",
        check: Check::Range {
            lo: 0.0,
            hi: 1e12,
            hi_open: false,
            note: "s",
        },
    },
    KeySpec {
        key: "ends.start.force",
        kind: Kind::Vector3,
        unit: "dyn",
        default: "[0.0, 0.0, 0.0]",
        doc: "force [x, y, z] applied to the end point (g cm/s²), with any end kind",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.start.torque",
        kind: Kind::Vector3,
        unit: "dyn cm",
        default: "[0.0, 0.0, 0.0]",
        doc: "torque [x, y, z] applied to the end triad (g cm²/s²), with any end kind",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.start.ramp",
        kind: Kind::Number,
        unit: "s",
        default: "0.0",
        doc: "the end's force and torque rise linearly from zero over this time (0: constant from the start)",
        check: Check::Range {
            lo: 0.0,
            hi: 1e12,
            hi_open: false,
            note: "s",
        },
    },
    KeySpec {
        key: "ends.end.kind",
        kind: Kind::Text,
        unit: "",
        default: "\"free\"",
        doc: "what holds the end at point M-1 (an open rod only; docs/ends.md): \"free\" (nothing: the paper's rod), \"held\" (the point tethered where it started), \"clamped\" (point and triad tethered where they started), \"driven\" (point and triad tethered to targets that move: the point at ends.end.speed, the triad turned by ends.end.turns), \"turned\" (the triad tethered and turned, the point free: a magnetic bead pulled by ends.end.force), \"pulled\" (as turned, the point held on the pulling axis and free along it: a bead the rod cannot pass round)",
        check: Check::OneOf(&EndKind::NAMES),
    },
    KeySpec {
        key: "ends.end.speed",
        kind: Kind::Vector3,
        unit: "cm/s",
        default: "[0.0, 0.0, 0.0]",
        doc: "velocity [x, y, z] of a driven end's target point",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.end.turns",
        kind: Kind::Number,
        unit: "turns",
        default: "0.0",
        doc: "turns imposed on a driven, turned or pulled end's triad about the end's initial tangent, positive when they add twist (right-handed about the outward tangent)",
        check: Check::Range {
            lo: -1e6,
            hi: 1e6,
            hi_open: false,
            note: "turns",
        },
    },
    KeySpec {
        key: "ends.end.turn_time",
        kind: Kind::Number,
        unit: "s",
        default: "1.0",
        doc: "time over which ends.end.turns are imposed at a steady rate (0: at once)",
        check: Check::Range {
            lo: 0.0,
            hi: 1e12,
            hi_open: false,
            note: "s",
        },
    },
    KeySpec {
        key: "ends.end.force",
        kind: Kind::Vector3,
        unit: "dyn",
        default: "[0.0, 0.0, 0.0]",
        doc: "force [x, y, z] applied to the end point (g cm/s²), with any end kind",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.end.torque",
        kind: Kind::Vector3,
        unit: "dyn cm",
        default: "[0.0, 0.0, 0.0]",
        doc: "torque [x, y, z] applied to the end triad (g cm²/s²), with any end kind",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.end.ramp",
        kind: Kind::Number,
        unit: "s",
        default: "0.0",
        doc: "the end's force and torque rise linearly from zero over this time (0: constant from the start)",
        check: Check::Range {
            lo: 0.0,
            hi: 1e12,
            hi_open: false,
            note: "s",
        },
    },
    KeySpec {
        key: "ends.body_force",
        kind: Kind::Vector3,
        unit: "dyn/cm",
        default: "[0.0, 0.0, 0.0]",
        doc: "uniform body force [x, y, z] per unit length on an open rod (gravity-like)",
        check: Check::Finite,
    },
    KeySpec {
        key: "ends.stiffness",
        kind: Kind::NumberOrAuto,
        unit: "dyn/cm",
        default: "\"auto\"",
        doc: "stiffness k of a held point's tether spring; \"auto\": max(b1, b2, b3)/ds, one segment's stretch stiffness, so a held point moves by |F| ds/b under a force F and the stable step is the rod's",
        check: Check::Positive,
    },
    KeySpec {
        key: "ends.rotational_stiffness",
        kind: Kind::NumberOrAuto,
        unit: "dyn cm/rad",
        default: "\"auto\"",
        doc: "stiffness k_r of a clamped triad's tether spring; \"auto\": max(a1, a2, a3)/ds, one segment's bending or twist stiffness",
        check: Check::Positive,
    },
    KeySpec {
        key: "ends.contact_diameter",
        kind: Kind::Number,
        unit: "cm",
        default: "0.0",
        doc: "diameter d of the strands' repulsion on an open rod: segments whose gap along the rod is at least π d/2 push apart while closer than d, and at a held, clamped, driven or pulled end a plane across the pulling axis (the surface, the bead) keeps the other points d/2 away (0: strands pass through each other, the paper's rod; docs/ends.md)",
        check: Check::Range {
            lo: 0.0,
            hi: 1e3,
            hi_open: false,
            note: "cm",
        },
    },
    KeySpec {
        key: "ends.contact_stiffness",
        kind: Kind::NumberOrAuto,
        unit: "dyn/cm",
        default: "\"auto\"",
        doc: "stiffness k of one pair of touching segments (energy ½ k (d - r)² at distance r < d); \"auto\": max(b1, b2, b3)/ds, a held point's tether",
        check: Check::Positive,
    },
    KeySpec {
        key: "kernel.width",
        kind: Kind::Width,
        unit: "cm",
        default: "0.15625",
        doc: "kernel width c, an integer multiple of h (\"2h\" accepted)",
        check: Check::Kind,
    },
    KeySpec {
        key: "stokes.blob",
        kind: Kind::NumberOrAuto,
        unit: "cm",
        default: "\"auto\"",
        doc: "regularization length ε of the creeping-flow engine's blob (fluid.model = \"stokes\"); \"auto\": the kernel width c times the calibrated ratio (docs/stokes.md), so the rod is the same rod in both engines",
        check: Check::Positive,
    },
    KeySpec {
        key: "time.step",
        kind: Kind::Step,
        unit: "s",
        default: "0.02",
        doc: "time step dt, or \"auto\" (the fitted estimate of the stable step, halved), or \"limit\" (0.8 of the linear stability limit, evaluated along the run)",
        check: Check::Positive,
    },
    KeySpec {
        key: "time.end",
        kind: Kind::Number,
        unit: "s",
        default: "5.0",
        doc: "simulated end time",
        check: Check::Positive,
    },
    KeySpec {
        key: "time.scheme",
        kind: Kind::Text,
        unit: "",
        default: "\"midpoint\"",
        doc: "time-stepping scheme: midpoint (Peskin's second order, two fluid solves per step; the default), euler (the paper's first order, which needs about half the step) or trapezoidal (IBAMR's second-order predictor-corrector, one fluid solve per step; in creeping flow, Heun's method)",
        check: Check::Scheme,
    },
    KeySpec {
        key: "time.settle",
        kind: Kind::Number,
        unit: "",
        default: "0.0",
        doc: "end the run when the rod is at rest (docs/method.md §7): at two window boundaries in a row, the elastic energy, the writhe and the shape (the points after the superposition that removes a rigid motion) each moved by at most this fraction of their scale over the last window and all a geometric decay projects after it, and the kinetic energy is at most a tenth of the elastic energy (or of this fraction of the elastic energy at the start); a rigid drift of the rod counts only through the fluid's energy; time.end is the cap; 0: off",
        check: Check::Range {
            lo: 0.0,
            hi: 1.0,
            hi_open: true,
            note: "the change still ahead, as a fraction of the scale of the elastic energy, the writhe and the shape (0: off)",
        },
    },
    KeySpec {
        key: "time.settle_window",
        kind: Kind::NumberOrAuto,
        unit: "s",
        default: "\"auto\"",
        doc: "the settle rule's window W (with time.settle): the elastic energy, the writhe, the rod's points and the kinetic energy are sampled every W seconds of simulated time; \"auto\": max(1 s, 5 μ·s), as every time of a creeping rod grows like μ",
        check: Check::Positive,
    },
    KeySpec {
        key: "record.every",
        kind: Kind::Schedule,
        unit: "",
        default: "10",
        doc: "when the rod is drawn (Rerun's geometry, Foxglove's /rod) and its writhe and contact sites evaluated: N steps, \"0.5 s\" of simulated time or \"60 s wall\"; the first and last state always",
        check: Check::Schedule,
    },
    KeySpec {
        key: "record.state_every",
        kind: Kind::Schedule,
        unit: "",
        default: "\"drawing\"",
        doc: "when the full-precision state is written (MCAP's /rod/state): a schedule like record.every, or \"drawing\" for record.every's",
        check: Check::ScheduleOrDrawing,
    },
    KeySpec {
        key: "record.scalars_every",
        kind: Kind::Schedule,
        unit: "",
        default: "1",
        doc: "when energies and diagnostics are written: a schedule like record.every",
        check: Check::Schedule,
    },
    KeySpec {
        key: "record.flush_every",
        kind: Kind::Schedule,
        unit: "",
        default: "\"10 s wall\"",
        doc: "when recordings are flushed to disk (what a killed run can lose): a schedule like record.every",
        check: Check::Schedule,
    },
    KeySpec {
        key: "record.streams",
        kind: Kind::List,
        unit: "",
        default:
            "[\"centerline\", \"ribbon\", \"triads\", \"energies\", \"diagnostics\", \"topology\"]",
        doc: "streams to record",
        check: Check::EachOf(&Streams::NAMES),
    },
    KeySpec {
        key: "record.ribbon_width",
        kind: Kind::Number,
        unit: "cm",
        default: "0.1",
        doc: "width w of the D1 twist ribbon",
        check: Check::Positive,
    },
    KeySpec {
        key: "record.triad_length",
        kind: Kind::Number,
        unit: "cm",
        default: "0.15",
        doc: "length of the drawn triad arrows",
        check: Check::Positive,
    },
    KeySpec {
        key: "record.outputs",
        kind: Kind::List,
        unit: "",
        default: "[]",
        doc: "recording files (.rrd, .mcap); empty: recordings/<name>.rrd",
        check: Check::Extensions(&["rrd", "mcap"]),
    },
    KeySpec {
        key: "checkpoint.file",
        kind: Kind::Text,
        unit: "",
        default: "\"\"",
        doc: "checkpoint file written at the end of the run, when it is stopped and on checkpoint.every (--checkpoint FILE); empty: none",
        check: Check::Kind,
    },
    KeySpec {
        key: "checkpoint.every",
        kind: Kind::Schedule,
        unit: "",
        default: "\"never\"",
        doc: "when the checkpoint is also written while the run goes: a schedule like record.every (--checkpoint-every S: S seconds of wall time)",
        check: Check::Schedule,
    },
];

/// Preset scenes shipped in `assets/scenes/`, compiled into the binary.
pub const PRESETS: &[(&str, &str)] = &[
    ("loop", include_str!("../assets/scenes/loop.toml")),
    ("straight", include_str!("../assets/scenes/straight.toml")),
    ("ring", include_str!("../assets/scenes/ring.toml")),
    (
        "twisted-ring",
        include_str!("../assets/scenes/twisted-ring.toml"),
    ),
    (
        "twisted-ring-coil",
        include_str!("../assets/scenes/twisted-ring-coil.toml"),
    ),
    ("helix", include_str!("../assets/scenes/helix.toml")),
    (
        "plectoneme",
        include_str!("../assets/scenes/plectoneme.toml"),
    ),
    (
        "buckled-helix",
        include_str!("../assets/scenes/buckled-helix.toml"),
    ),
    (
        "convergence",
        include_str!("../assets/scenes/convergence.toml"),
    ),
    (
        "stokes-plectoneme",
        include_str!("../assets/scenes/stokes-plectoneme.toml"),
    ),
    (
        "stokes-twisted-ring",
        include_str!("../assets/scenes/stokes-twisted-ring.toml"),
    ),
    ("tweezers", include_str!("../assets/scenes/tweezers.toml")),
    ("greenhill", include_str!("../assets/scenes/greenhill.toml")),
];

/// The TOML text of preset `name`.
pub fn preset_text(name: &str) -> Result<&'static str, SceneError> {
    PRESETS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
        .ok_or_else(|| unknown_preset(name))
}

fn unknown_preset(name: &str) -> SceneError {
    // The nearest preset when a slip of the keys away (a third of its
    // letters at most), or one whose name holds the name given.
    let best = PRESETS
        .iter()
        .map(|(n, _)| (edit_distance(name, n), *n))
        .filter(|(d, n)| 3 * d <= n.len() || (name.len() > 2 && n.contains(name)))
        .min();
    SceneError::UnknownPreset {
        name: name.to_string(),
        suggestion: best
            .map(|(_, n)| format!(", nor a preset: did you mean `{n}`?"))
            .unwrap_or_default(),
        presets: PRESETS
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// A scene: every key with a value (defaults filled in), plus where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    values: BTreeMap<&'static str, toml::Value>,
    /// File or preset the scene came from.
    pub origin: String,
}

/// A validated scene: typed parameters for the model, the clock and the recorders.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidScene {
    /// Scene name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Model parameters.
    pub model: ModelConfig,
    /// Time step policy.
    pub time_step: TimeStep,
    /// End time, s.
    pub end_time: f64,
    /// When each output runs.
    pub schedules: Schedules,
    /// Recorded streams.
    pub streams: Streams,
    /// Ribbon width, cm.
    pub ribbon_width: f64,
    /// Triad arrow length, cm.
    pub triad_length: f64,
    /// Output files.
    pub outputs: Vec<PathBuf>,
    /// The checkpoint file (`checkpoint.file`), if any.
    pub checkpoint_file: Option<PathBuf>,
    /// When the checkpoint is written while the run goes (`checkpoint.every`).
    pub checkpoint_every: Schedule,
    /// The settle rule (`time.settle`, `time.settle_window`), if on.
    pub settle: Option<SettleRule>,
    /// The CSV file the rod starts from (`rod.initial`), if any.
    pub initial: Option<PathBuf>,
    /// The resolved scene as TOML.
    pub toml: String,
}

impl ValidScene {
    /// The facts recorders receive and recordings store for a run of this
    /// scene.
    pub fn run_facts(&self) -> crate::record::RunFacts {
        let m = &self.model;
        crate::record::RunFacts {
            scene_name: self.name.clone(),
            description: self.description.clone(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            scheme: m.scheme.name().to_string(),
            fluid_model: m.fluid_model,
            streams: self.streams,
            n_points: m.geometry.points,
            closed: m.geometry.closed,
            every: self.schedules.record.drawing.steps().unwrap_or(0),
            grid_n: m.grid.n,
            box_side: m.grid.side,
            kernel_width: m.kernel_cells as f64 * m.grid.h,
            spacing: m.geometry.spacing(),
            ribbon_width: self.ribbon_width,
            triad_length: self.triad_length,
            scene_toml: self.toml.clone(),
            started_from: String::new(),
        }
    }
}

fn spec(key: &str) -> Option<&'static KeySpec> {
    SCHEMA.iter().find(|s| s.key == key)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            cur.push(
                (prev[j] + (ca != *cb) as usize)
                    .min(prev[j + 1] + 1)
                    .min(cur[j] + 1),
            );
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Keys that scene files of earlier versions had, with what replaced them.
pub const RETIRED: &[(&str, &str)] = &[
    (
        "time.settle_speed",
        "the settle rule now watches the elastic energy and the writhe: set time.settle and time.settle_window",
    ),
    (
        "time.settle_every",
        "the settle rule now samples every time.settle_window",
    ),
    (
        "time.settle_after",
        "the settle rule tests at the boundaries of time.settle_window, a rod still growing out of a quiet start is not at rest: set time.settle_window",
    ),
];

fn suggestion(key: &str) -> String {
    if let Some((_, instead)) = RETIRED.iter().find(|(k, _)| *k == key) {
        return format!(" (removed: {instead})");
    }
    let last = key.rsplit('.').next().unwrap_or(key);
    let best = SCHEMA
        .iter()
        .map(|s| {
            let sl = s.key.rsplit('.').next().unwrap_or(s.key);
            (
                edit_distance(key, s.key).min(edit_distance(last, sl) + 1),
                s.key,
            )
        })
        .min();
    match best {
        Some((d, k)) if d <= 4 || k.ends_with(last) => format!(", did you mean `{k}`?"),
        _ => String::new(),
    }
}

/// A number as written in a scene or on the command line: plain (`1e-3`)
/// or a multiple of π (`4pi`, `0.5π`, `-pi`, `3*pi`, `pi/2`).
struct NumberText {
    /// The number, or π's coefficient before the division.
    coefficient: f64,
    /// The divisor after `/` (1 without one).
    divisor: f64,
    /// A multiple of π.
    pi: bool,
}

fn number_text(s: &str) -> Option<NumberText> {
    let t: String = s.trim().to_lowercase().replace('π', "pi").replace(' ', "");
    if let Ok(v) = t.parse::<f64>() {
        return Some(NumberText {
            coefficient: v,
            divisor: 1.0,
            pi: false,
        });
    }
    let (num, divisor) = match t.split_once('/') {
        Some((a, b)) => (a.to_string(), b.parse::<f64>().ok()?),
        None => (t.clone(), 1.0),
    };
    let coeff = num.strip_suffix("pi")?.trim_end_matches('*');
    let coefficient = if coeff.is_empty() {
        1.0
    } else if coeff == "-" {
        -1.0
    } else {
        coeff.parse::<f64>().ok()?
    };
    Some(NumberText {
        coefficient,
        divisor,
        pi: true,
    })
}

/// Parses `"4pi"`, `"0.5π"`, `"pi/2"`, `"3*pi"`, `"1e-3"`.
pub fn parse_number_text(s: &str) -> Option<f64> {
    let n = number_text(s)?;
    Some(if n.pi {
        n.coefficient * std::f64::consts::PI / n.divisor
    } else {
        n.coefficient
    })
}

/// The same texts as [`parse_number_text`], in their own unit: `"4pi"` is
/// `(4, true)` (four times π), `"pi/2"` `(0.5, true)`, `"0.1"` `(0.1,
/// false)`. A sweep steps through a range of π multiples in π's unit.
pub fn split_pi(s: &str) -> Option<(f64, bool)> {
    let n = number_text(s)?;
    Some((n.coefficient / n.divisor, n.pi))
}

fn describe(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("\"{s}\""),
        // Very large or small numbers in exponent form, not hundreds of digits.
        toml::Value::Float(x) if x.is_finite() && *x != 0.0 && !(1e-6..1e15).contains(&x.abs()) => {
            format!("{x:e}")
        }
        other => other.to_string(),
    }
}

/// `v` as TOML that reads back as `v`, bit for bit: strings escaped,
/// very large or small numbers in exponent form.
fn toml_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) if x.is_finite() && *x != 0.0 && !(1e-6..1e15).contains(&x.abs()) => {
            format!("{x:e}")
        }
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_text).collect::<Vec<_>>().join(", ")
        ),
        other => other.to_string(),
    }
}

impl Scene {
    /// The scene with every key at its default.
    pub fn defaults() -> Self {
        let values = SCHEMA
            .iter()
            .map(|s| {
                (
                    s.key,
                    toml::from_str::<toml::Table>(&format!("v = {}", s.default))
                        .expect("schema defaults are valid TOML")["v"]
                        .clone(),
                )
            })
            .collect();
        Scene {
            values,
            origin: "defaults".to_string(),
        }
    }

    /// A preset by name or a TOML file by path.
    pub fn load(name_or_path: &str) -> Result<Self, SceneError> {
        if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::from_toml(text, &format!("preset `{name_or_path}`"));
        }
        let path = Path::new(name_or_path);
        if path.exists() || name_or_path.ends_with(".toml") {
            let text = std::fs::read_to_string(path).map_err(|e| SceneError::Unreadable {
                path: path.to_path_buf(),
                reason: crate::output::plain(&e),
            })?;
            return Self::from_toml(&text, &path.display().to_string());
        }
        Err(unknown_preset(name_or_path))
    }

    /// Parses scene TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, SceneError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|r| text[..r.start.min(text.len())].lines().count().max(1));
            let first = e.message().trim().replace('\n', "; ");
            SceneError::Parse {
                origin: origin.to_string(),
                message: match line {
                    Some(l) => format!("line {l}: {first}"),
                    None => first,
                },
            }
        })?;
        let mut scene = Scene::defaults();
        scene.origin = origin.to_string();
        let mut flat = Vec::new();
        flatten("", &table, &mut flat);
        for (key, value) in flat {
            let s = spec(&key).ok_or_else(|| SceneError::UnknownKey {
                origin: origin.to_string(),
                suggestion: suggestion(&key),
                key: key.clone(),
            })?;
            scene.values.insert(s.key, check_kind(s, value)?);
        }
        Ok(scene)
    }

    /// Applies `KEY=VALUE`, the value parsed as TOML (bare words as strings).
    pub fn set(&mut self, arg: &str) -> Result<(), SceneError> {
        let (key, raw) = arg.split_once('=').ok_or_else(|| SceneError::BadOverride {
            arg: arg.to_string(),
        })?;
        let key = key.trim();
        let s = spec(key).ok_or_else(|| SceneError::UnknownKey {
            origin: "--set".to_string(),
            suggestion: suggestion(key),
            key: key.to_string(),
        })?;
        let raw = raw.trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|t| t.get("v").cloned())
            .unwrap_or_else(|| toml::Value::String(raw.to_string()));
        self.values.insert(s.key, check_kind(s, value)?);
        Ok(())
    }

    /// Sets `key` to `value`, checked against the key's kind (its range is
    /// checked by [`Scene::validate`]).
    pub fn set_value(&mut self, key: &str, value: toml::Value) -> Result<(), SceneError> {
        let s = spec(key).ok_or_else(|| SceneError::UnknownKey {
            origin: "set_value".to_string(),
            suggestion: suggestion(key),
            key: key.to_string(),
        })?;
        self.values.insert(s.key, check_kind(s, value)?);
        Ok(())
    }

    /// The value of a key.
    pub fn get(&self, key: &str) -> Option<&toml::Value> {
        self.values.get(key)
    }

    /// Every key's value as a text that is the same for the same value
    /// however it was written (`"4pi"` and `12.566370614359172`, `32` and
    /// `32.0`, `1.5` and `[1.5, 0]` for the curvature): numbers as the exact
    /// decimal of their `f64`, everything else as TOML.
    pub fn value_texts(&self) -> BTreeMap<&'static str, String> {
        let exact = |x: f64| format!("{x:?}");
        SCHEMA
            .iter()
            .map(|spec| {
                let v = &self.values[spec.key];
                let text = match (spec.kind, v) {
                    (Kind::Pair, _) => {
                        let [a, b] = self.pair(spec.key);
                        format!("[{}, {}]", exact(a), exact(b))
                    }
                    (Kind::Vector3, toml::Value::Array(a)) => format!(
                        "[{}]",
                        a.iter()
                            .map(|x| value_number(x).map_or(x.to_string(), exact))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    (Kind::Number | Kind::NumberOrAuto | Kind::Step | Kind::Width, _) => {
                        value_number(v).map_or(v.to_string(), exact)
                    }
                    _ => v.to_string(),
                };
                (spec.key, text)
            })
            .collect()
    }

    /// The keys whose values differ from Table I's defaults, as
    /// [`Scene::value_texts`]: what makes this scene this scene.
    pub fn non_default_texts(&self) -> BTreeMap<String, String> {
        let defaults = Scene::defaults().value_texts();
        self.value_texts()
            .into_iter()
            .filter(|(k, v)| defaults.get(k) != Some(v))
            .map(|(k, v)| (k.to_string(), v))
            .collect()
    }

    /// The resolved scene as TOML text, sections in schema order.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        let mut section = "";
        // The ends of a rod that is free and unloaded are not written: a
        // free rod's resolved scene reads as it did before rods had ends.
        let defaults = Scene::defaults();
        let ends_default = SCHEMA
            .iter()
            .filter(|s| s.key.starts_with("ends."))
            .all(|s| self.values[s.key] == defaults.values[s.key]);
        for s in SCHEMA {
            if ends_default && s.key.starts_with("ends.") {
                continue;
            }
            // An empty rod.initial is left out: the resolved text (and so the
            // run key of every scene that has none) is the same as without the key.
            if s.key == "rod.initial" && self.text(s.key).is_empty() {
                continue;
            }
            let (sec, leaf) = s.key.rsplit_once('.').unwrap_or(("", s.key));
            if sec != section {
                out.push_str(&format!("\n[{sec}]\n"));
                section = sec;
            }
            out.push_str(&format!("{leaf} = {}\n", toml_text(&self.values[s.key])));
        }
        out
    }

    /// The value of number key `key` (every number key's kind is checked
    /// when it is set).
    pub(crate) fn number(&self, key: &'static str) -> f64 {
        value_number(&self.values[key]).expect("checked by check_kind")
    }

    fn integer(&self, key: &'static str) -> i64 {
        self.values[key]
            .as_integer()
            .expect("checked by check_value")
    }

    fn vector(&self, key: &'static str) -> DVec3 {
        let v: Vec<f64> = self.values[key]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|x| value_number(x).unwrap_or(f64::NAN))
                    .collect()
            })
            .unwrap_or_default();
        DVec3::new(v[0], v[1], v[2])
    }

    fn schedule(&self, key: &'static str) -> Schedule {
        parse_schedule(&self.values[key]).expect("checked by check_value")
    }

    fn text(&self, key: &'static str) -> String {
        self.values[key].as_str().unwrap_or_default().to_string()
    }

    fn list(&self, key: &'static str) -> Vec<String> {
        self.values[key]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    }

    fn pair(&self, key: &'static str) -> [f64; 2] {
        match &self.values[key] {
            toml::Value::Array(a) => [
                value_number(&a[0]).unwrap_or(0.0),
                value_number(&a[1]).unwrap_or(0.0),
            ],
            v => {
                let x = value_number(v).unwrap_or(0.0);
                if key == "rod.curvature" {
                    [x, 0.0]
                } else {
                    [x, x]
                }
            }
        }
    }

    /// Checks every value against its key's [`Check`], then the rules
    /// that tie keys together, and builds the typed parameters.
    pub fn validate(&self) -> Result<ValidScene, SceneError> {
        for spec in SCHEMA {
            check_value(spec, &self.values[spec.key])?;
        }
        let invalid = |key: &str, allowed: String| SceneError::Invalid {
            key: key.to_string(),
            value: describe(&self.values[key]),
            allowed,
        };
        let side = self.number("fluid.box");
        let n = self.number("fluid.grid") as usize;
        let grid = Grid::new(n, side);
        // The box's constraints (the rod fits in it, the grid holds the
        // kernel's stencil) are the grid engine's: the creeping-flow engine
        // has no box. Its keys are checked all the same (above).
        let boxed = self.text("fluid.model") != "stokes";
        let length = self.number("rod.length");
        let perturbation = self.number("rod.perturbation");
        let (width, cells) = self.kernel_width(&grid, boxed)?;
        let closed = self.values["rod.closed"].as_bool().unwrap_or(false);
        let ring_twist_turns = self.number("rod.ring_twist_turns");
        let ring_seed = self.number("rod.ring_seed");
        if ring_twist_turns.fract() != 0.0 {
            return Err(invalid(
                "rod.ring_twist_turns",
                "must be a whole number of turns (a closed rod's triads must join at the closing segment); for a non-integer excess twist set rod.twist (the excess is p - τ r0)".into(),
            ));
        }
        for (key, v) in [
            ("rod.ring_seed", ring_seed),
            ("rod.ring_twist_turns", ring_twist_turns),
        ] {
            if !closed && v != 0.0 {
                return Err(invalid(
                    key,
                    "applies to a closed rod only: set rod.closed = true or leave it at 0".into(),
                ));
            }
        }
        if boxed && closed {
            let diameter = length / std::f64::consts::PI;
            if diameter + 4.0 * width >= side {
                return Err(SceneError::Invalid {
                    key: "rod.length".into(),
                    value: length.to_string(),
                    allowed: format!(
                        "a closed rod's rest circumference L gives a ring of diameter L/π = {diameter} cm, which plus the kernel support ({} cm) must fit in the box of {side} cm",
                        diameter + 4.0 * width
                    ),
                });
            }
        } else if boxed && !closed && length * (1.0 + perturbation) + 4.0 * width >= side {
            return Err(SceneError::Invalid {
                key: "rod.length".into(),
                value: length.to_string(),
                allowed: format!(
                    "the rod plus the kernel support ({} cm) must fit in the box of {side} cm",
                    length * (1.0 + perturbation) + 4.0 * width
                ),
            });
        }
        let offset = self.vector("rod.offset");
        if boxed && offset.abs().max_element() > 0.5 * side {
            return Err(invalid(
                "rod.offset",
                format!(
                    "each component must be a finite number of cm within ±{} (half the box)",
                    0.5 * side
                ),
            ));
        }
        let time_step = match &self.values["time.step"] {
            toml::Value::String(s) if s == "auto" => TimeStep::auto(),
            toml::Value::String(s) if s == "limit" => TimeStep::limit(),
            v => TimeStep::Fixed(value_number(v).unwrap_or(f64::NAN)),
        };
        // A run takes whole steps: one longer than the run would end after
        // no step, or one step past its end.
        let end = self.number("time.end");
        if let TimeStep::Fixed(dt) = time_step {
            if dt > end {
                return Err(invalid(
                    "time.step",
                    format!("is longer than the run (time.end = {end} s); a run takes whole steps: give a step of at most time.end, or \"auto\" or \"limit\""),
                ));
            }
        }
        let settle_fraction = self.number("time.settle");
        let settle = (settle_fraction > 0.0).then(|| SettleRule {
            tolerance: settle_fraction,
            window: match &self.values["time.settle_window"] {
                toml::Value::String(s) if s == "auto" => {
                    auto_window(self.number("fluid.viscosity"))
                }
                v => value_number(v).unwrap_or(f64::NAN),
            },
        });
        let scheme = Scheme::from_name(&self.text("time.scheme")).unwrap_or_default();
        let fluid_model = FluidModel::from_name(&self.text("fluid.model")).unwrap_or_default();
        let blob = match &self.values["stokes.blob"] {
            toml::Value::String(s) if s == "auto" => crate::stokes::BLOB_PER_KERNEL_WIDTH * width,
            v => match value_number(v) {
                Some(e) if e > 0.0 && e.is_finite() => e,
                _ => {
                    return Err(invalid(
                        "stokes.blob",
                        "must be a positive length in cm or \"auto\"".into(),
                    ))
                }
            },
        };
        if fluid_model == FluidModel::Stokes {
            let points = self.number("rod.points");
            let ds = if closed {
                length / points.max(1.0)
            } else {
                length / (points.max(2.0) - 1.0)
            };
            let least = crate::stokes::MIN_BLOB_PER_SPACING * ds;
            if blob < least {
                return Err(invalid(
                    "stokes.blob",
                    format!(
                        "must be at least {} of the point spacing ({ds:.4} cm), {least:.4} cm: below about half of it the creeping-flow step does not hold (or use fewer rod.points)",
                        crate::stokes::MIN_BLOB_PER_SPACING
                    ),
                ));
            }
        }
        let ends = self.ends(closed)?;
        let mut streams = Streams::none();
        for name in self.list("record.streams") {
            streams.enable(&name);
        }
        streams.ends = !ends.is_free();
        let name = self.text("name");
        let mut outputs: Vec<PathBuf> = self
            .list("record.outputs")
            .into_iter()
            .map(PathBuf::from)
            .collect();
        if outputs.is_empty() {
            outputs.push(PathBuf::from(format!("recordings/{name}.rrd")));
        }
        let drawing = self.schedule("record.every");
        let schedules = Schedules {
            record: RecordSchedules {
                scalars: self.schedule("record.scalars_every"),
                drawing,
                state: match &self.values["record.state_every"] {
                    toml::Value::String(s) if s.trim() == "drawing" => drawing,
                    _ => self.schedule("record.state_every"),
                },
            },
            flush: self.schedule("record.flush_every"),
            ..Schedules::default()
        };
        let initial = Some(self.text("rod.initial"))
            .filter(|f| !f.is_empty())
            .map(PathBuf::from);
        if let Some(p) = &initial {
            if p.extension().and_then(|e| e.to_str()) != Some("csv") {
                return Err(invalid(
                    "rod.initial",
                    "must name a .csv file (the long form `ibrod export` writes) or be empty"
                        .into(),
                ));
            }
        }
        let checkpoint_file = Some(self.text("checkpoint.file"))
            .filter(|f| !f.is_empty())
            .map(PathBuf::from);
        let advection = self.text("fluid.advection");
        let curvature = self.pair("rod.curvature");
        let material = RodMaterial {
            bending_modulus: self.pair("rod.bending_modulus"),
            twist_modulus: self.number("rod.twist_modulus"),
            shear_modulus: self.pair("rod.shear_modulus"),
            stretch_modulus: self.number("rod.stretch_modulus"),
            intrinsic: DVec3::new(curvature[0], curvature[1], self.number("rod.twist")),
        };
        let mut valid = ValidScene {
            name,
            description: self.text("description"),
            model: ModelConfig {
                grid,
                kernel_cells: cells,
                fluid: FluidParams {
                    density: self.number("fluid.density"),
                    viscosity: self.number("fluid.viscosity"),
                    advection: advection != "off",
                },
                material,
                geometry: RodGeometry {
                    length,
                    points: self.number("rod.points") as usize,
                    perturbation,
                    offset,
                    noise: self.number("rod.noise"),
                    noise_seed: self.integer("rod.noise_seed") as u64,
                    closed,
                    ring_twist_turns,
                    ring_seed,
                },
                scheme,
                fluid_model,
                blob,
                ends,
            },
            time_step,
            end_time: self.number("time.end"),
            schedules,
            streams,
            ribbon_width: self.number("record.ribbon_width"),
            triad_length: self.number("record.triad_length"),
            outputs,
            checkpoint_file,
            checkpoint_every: self.schedule("checkpoint.every"),
            settle,
            initial,
            toml: self.to_toml(),
        };
        if advection == "auto" {
            valid.model.fluid.advection = valid.model.reynolds_estimate() >= CREEPING_REYNOLDS;
        }
        Ok(valid)
    }

    /// The end conditions and loads (`ends.*`), checked against each other
    /// and against the rod (a closed rod has no ends).
    fn ends(&self, closed: bool) -> Result<Ends, SceneError> {
        let invalid = |key: &str, allowed: &str| SceneError::Invalid {
            key: key.to_string(),
            value: describe(&self.values[key]),
            allowed: allowed.to_string(),
        };
        let end = |which: &str| -> Result<EndCondition, SceneError> {
            let key = |leaf: &str| -> &'static str {
                let k = format!("ends.{which}.{leaf}");
                spec(&k).map(|s| s.key).expect("an ends key of the schema")
            };
            let kind = EndKind::from_name(&self.text(key("kind"))).unwrap_or_default();
            let c = EndCondition {
                kind,
                speed: self.vector(key("speed")),
                turns: self.number(key("turns")),
                turn_time: self.number(key("turn_time")),
                force: self.vector(key("force")),
                torque: self.vector(key("torque")),
                ramp: self.number(key("ramp")),
            };
            if c.speed != DVec3::ZERO && kind != EndKind::Driven {
                return Err(invalid(
                    key("speed"),
                    "applies to a driven end only: set the end's kind to \"driven\" or leave the speed at [0, 0, 0]",
                ));
            }
            if c.turns != 0.0 && !kind.turns() {
                return Err(invalid(
                    key("turns"),
                    "applies to a driven, turned or pulled end only: set the end's kind to \"driven\", \"turned\" or \"pulled\" or leave the turns at 0",
                ));
            }
            Ok(c)
        };
        let stiffness = |key: &'static str| match &self.values[key] {
            toml::Value::String(s) if s == "auto" => None,
            v => value_number(v),
        };
        let ends = Ends {
            start: end("start")?,
            end: end("end")?,
            body_force: self.vector("ends.body_force"),
            stiffness: stiffness("ends.stiffness"),
            rotational_stiffness: stiffness("ends.rotational_stiffness"),
            contact_diameter: self.number("ends.contact_diameter"),
            contact_stiffness: stiffness("ends.contact_stiffness"),
        };
        if closed && !ends.is_free() {
            let key = SCHEMA
                .iter()
                .filter(|s| s.key.starts_with("ends."))
                .find(|s| self.values[s.key] != Scene::defaults().values[s.key])
                .map_or("ends.start.kind", |s| s.key);
            return Err(invalid(
                key,
                "applies to an open rod only (a closed rod has no ends): set rod.closed = false or leave the ends free and unloaded",
            ));
        }
        Ok(ends)
    }

    /// The kernel width `c` in cm and in cells of `grid`: a multiple of `h`
    /// that fits the grid (`kernel.width`, with `fluid.grid` and `fluid.box`;
    /// the stencil must fit only a grid that is allocated, `boxed`).
    fn kernel_width(&self, grid: &Grid, boxed: bool) -> Result<(f64, usize), SceneError> {
        let n = grid.n;
        let invalid = |allowed: String| SceneError::Invalid {
            key: "kernel.width".into(),
            value: describe(&self.values["kernel.width"]),
            allowed,
        };
        let width = match &self.values["kernel.width"] {
            toml::Value::String(s) if s.trim().ends_with('h') => {
                let m = s.trim().trim_end_matches('h');
                let m = if m.is_empty() {
                    Some(1.0)
                } else {
                    m.parse::<f64>().ok()
                };
                match m {
                    Some(m) if m >= 1.0 && m.fract() == 0.0 => m * grid.h,
                    _ => {
                        return Err(invalid(
                            "a multiple of h must be a whole number like \"1h\", \"2h\"".into(),
                        ))
                    }
                }
            }
            v => value_number(v).unwrap_or(f64::NAN),
        };
        let ratio = width / grid.h;
        let cells = ratio.round();
        if width.is_nan()
            || width <= 0.0
            || cells < 1.0
            || (ratio - cells).abs() > 1e-9 * ratio.max(1.0)
        {
            let lo = (ratio.floor().max(1.0)) * grid.h;
            let hi = (ratio.floor().max(0.0) + 1.0) * grid.h;
            let nearest = if lo == hi {
                format!("nearest valid width: {lo} cm")
            } else {
                format!("nearest valid widths: {lo} and {hi} cm")
            };
            return Err(invalid(format!(
                "must be an integer multiple of h = box/grid = {} cm; {nearest}",
                grid.h
            )));
        }
        // A kernel wider than the grid cannot fit (and would overflow the
        // stencil size below).
        if cells > n as f64 {
            return Err(invalid(format!(
                "is {cells:e} cells wide; the {n}-cell grid allows at most {} (it needs twice the stencil 4c/h + 2)",
                (n / 2).saturating_sub(2) / 4
            )));
        }
        let cells = cells as usize;
        let stencil = 4 * cells + 2;
        if boxed && n < 2 * stencil {
            return Err(SceneError::Invalid {
                key: "fluid.grid".into(),
                value: n.to_string(),
                allowed: format!("is too small for kernel.width = {width} cm: the grid needs at least {} cells (twice the kernel stencil of {stencil})", 2 * stencil),
            });
        }
        Ok((width, cells))
    }
}

/// Checks `v` against what `spec` allows ([`KeySpec::check`]).
fn check_value(spec: &KeySpec, v: &toml::Value) -> Result<(), SceneError> {
    let numbers: Vec<f64> = match v {
        toml::Value::Array(a) => a
            .iter()
            .map(|x| value_number(x).unwrap_or(f64::NAN))
            .collect(),
        other => value_number(other).into_iter().collect(),
    };
    let ok = match spec.check {
        Check::Kind | Check::Name | Check::Extensions(_) | Check::EachOf(_) => true,
        Check::Positive => {
            v.as_str() == Some("auto")
                || (spec.kind == Kind::Step && v.as_str() == Some("limit"))
                || numbers.iter().all(|x| *x > 0.0 && x.is_finite())
        }
        Check::Finite => numbers.iter().all(|x| x.is_finite()),
        Check::Range {
            lo, hi, hi_open, ..
        } => numbers
            .iter()
            .all(|&x| x >= lo && if hi_open { x < hi } else { x <= hi }),
        Check::Whole { lo, hi, even } => match v {
            toml::Value::Integer(i) => *i >= lo && *i <= hi && (!even || i % 2 == 0),
            _ => false,
        },
        Check::OneOf(words) => v.as_str().is_some_and(|s| words.contains(&s)),
        Check::Scheme => v.as_str().and_then(Scheme::from_name).is_some(),
        Check::Schedule => parse_schedule(v).is_some(),
        Check::ScheduleOrDrawing => {
            v.as_str().is_some_and(|s| s.trim() == "drawing") || parse_schedule(v).is_some()
        }
    };
    let invalid = |value: String, allowed: String| SceneError::Invalid {
        key: spec.key.to_string(),
        value,
        allowed,
    };
    if !ok {
        return Err(invalid(describe(v), allowed(spec)));
    }
    // Checks on each item of a list name the item.
    let items: Vec<&str> = v
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
        .unwrap_or_default();
    match spec.check {
        Check::Name => {
            let name = v.as_str().unwrap_or_default();
            if name.is_empty() || name.contains(['/', '\\']) {
                return Err(invalid(describe(v), allowed(spec)));
            }
        }
        Check::EachOf(words) => {
            if let Some(bad) = items.iter().find(|i| !words.contains(i)) {
                return Err(invalid(format!("\"{bad}\""), allowed(spec)));
            }
        }
        Check::Extensions(exts) => {
            for item in items {
                let ext = Path::new(item)
                    .extension()
                    .and_then(|e| e.to_str())
                    .unwrap_or("");
                if !exts.contains(&ext) {
                    return Err(invalid(format!("\"{item}\""), allowed(spec)));
                }
            }
        }
        _ => {}
    }
    Ok(())
}

/// `"a"`, `"a" or "b"`, `"a", "b" or "c"`.
fn word_list(words: &[&str]) -> String {
    let quoted: Vec<String> = words.iter().map(|w| format!("\"{w}\"")).collect();
    match quoted.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
    }
}

/// What `spec` allows, in words, for a refusal.
fn allowed(spec: &KeySpec) -> String {
    let pair = matches!(spec.kind, Kind::Pair);
    match spec.check {
        Check::Kind => "is not allowed here".into(),
        Check::Positive if pair => "must be two positive numbers [x, y] (or one for both)".into(),
        Check::Positive if matches!(spec.kind, Kind::Step) => {
            "must be a positive number of seconds, \"auto\" or \"limit\"".into()
        }
        Check::Positive if matches!(spec.kind, Kind::NumberOrAuto) && spec.unit == "s" => {
            "must be a positive number of seconds or \"auto\"".into()
        }
        Check::Positive if matches!(spec.kind, Kind::NumberOrAuto) && spec.unit == "cm" => {
            "must be a positive length in cm or \"auto\"".into()
        }
        Check::Positive if matches!(spec.kind, Kind::NumberOrAuto) => {
            format!("must be a positive number in {} or \"auto\"", spec.unit)
        }
        Check::Positive => "must be a positive number".into(),
        Check::Finite if pair => "must be finite numbers [x, y] (or one number)".into(),
        Check::Finite if matches!(spec.kind, Kind::Vector3) => {
            "each component must be a finite number".into()
        }
        Check::Finite => "must be a finite number".into(),
        Check::Range {
            lo,
            hi,
            hi_open,
            note,
        } => {
            let close = if hi_open { ')' } else { ']' };
            if note.is_empty() {
                format!("must be in [{lo}, {hi}{close}")
            } else {
                format!("must be in [{lo}, {hi}{close} ({note})")
            }
        }
        Check::Whole { lo, hi, even } => {
            let what = if even {
                "an even whole number"
            } else {
                "a whole number"
            };
            if hi == i64::MAX {
                format!("must be {what} >= {lo}")
            } else {
                format!("must be {what} from {lo} to {hi}")
            }
        }
        Check::OneOf(words) => format!("must be {}", word_list(words)),
        Check::EachOf(words) => format!("each stream must be one of {}", words.join(", ")),
        Check::Scheme => {
            let names: Vec<&str> = Scheme::ALL.iter().map(|s| s.name()).collect();
            format!("must be {}", word_list(&names))
        }
        Check::Schedule => SCHEDULE_FORMS.into(),
        Check::ScheduleOrDrawing => format!("{SCHEDULE_FORMS}, or \"drawing\""),
        Check::Name => "must be a non-empty name without slashes".into(),
        Check::Extensions(exts) => {
            let e: Vec<String> = exts.iter().map(|e| format!(".{e}")).collect();
            format!("each output must end in {}", e.join(" or "))
        }
    }
}

const SCHEDULE_FORMS: &str = "must be a whole number of steps >= 1 (10, \"10 steps\"), a positive simulated time (\"0.5 s\"), a wall time (\"60 s wall\", \"10 min wall\", \"1 h wall\") or \"never\"";

/// A schedule as a scene writes it ([`Kind::Schedule`]); `None` when the
/// value is none of the forms, or is zero or negative.
pub fn parse_schedule(v: &toml::Value) -> Option<Schedule> {
    match v {
        toml::Value::Integer(n) if *n >= 1 => Some(Schedule::Steps(*n as u64)),
        toml::Value::String(s) => parse_schedule_text(s),
        _ => None,
    }
}

/// [`parse_schedule`] of a text: `10`, `10 steps`, `1 step`, `0.5 s`,
/// `60 s wall`, `10 min wall`, `1 h wall`, `never`.
pub fn parse_schedule_text(text: &str) -> Option<Schedule> {
    let t = text.trim().to_lowercase();
    if t == "never" {
        return Some(Schedule::Never);
    }
    let words: Vec<&str> = t.split_whitespace().collect();
    let positive = |w: &str| w.parse::<f64>().ok().filter(|x| *x > 0.0 && x.is_finite());
    let whole = |w: &str| w.parse::<u64>().ok().filter(|n| *n >= 1);
    match words.as_slice() {
        [n] => whole(n).map(Schedule::Steps),
        [n, "step" | "steps"] => whole(n).map(Schedule::Steps),
        [x, "s"] => positive(x).map(Schedule::SimTime),
        [x, unit, "wall"] => {
            let scale = match *unit {
                "s" => 1.0,
                "min" => 60.0,
                "h" => 3600.0,
                _ => return None,
            };
            positive(x)
                .filter(|x| x * scale < 1e9)
                .map(|x| Schedule::WallTime(Duration::from_secs_f64(x * scale)))
        }
        _ => None,
    }
}

fn flatten(prefix: &str, table: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            // Sections nest where the schema does (`[ends.start]`).
            toml::Value::Table(t)
                if spec(&key).is_none()
                    && (prefix.is_empty()
                        || SCHEMA.iter().any(|s| s.key.starts_with(&format!("{key}.")))) =>
            {
                flatten(&key, t, out)
            }
            _ => out.push((key, v.clone())),
        }
    }
}

fn value_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::String(s) => parse_number_text(s),
        _ => None,
    }
}

fn check_kind(s: &KeySpec, v: toml::Value) -> Result<toml::Value, SceneError> {
    let bad = |allowed: &str| SceneError::Invalid {
        key: s.key.to_string(),
        value: describe(&v),
        allowed: allowed.to_string(),
    };
    let ok = match s.kind {
        Kind::Number => value_number(&v).is_some(),
        Kind::Integer => matches!(v, toml::Value::Integer(_)),
        Kind::Pair => match &v {
            toml::Value::Array(a) => a.len() == 2 && a.iter().all(|x| value_number(x).is_some()),
            other => value_number(other).is_some(),
        },
        Kind::Vector3 => v
            .as_array()
            .is_some_and(|a| a.len() == 3 && a.iter().all(|x| value_number(x).is_some())),
        Kind::NumberOrAuto => v.as_str() == Some("auto") || value_number(&v).is_some(),
        Kind::Step => matches!(v.as_str(), Some("auto" | "limit")) || value_number(&v).is_some(),
        Kind::Width => {
            value_number(&v).is_some() || v.as_str().is_some_and(|t| t.trim().ends_with('h'))
        }
        Kind::Text => v.is_str(),
        Kind::List => v.as_array().is_some_and(|a| a.iter().all(|x| x.is_str())),
        Kind::Bool => v.is_bool(),
        Kind::Schedule => matches!(v, toml::Value::Integer(_) | toml::Value::String(_)),
    };
    if ok {
        return Ok(v);
    }
    Err(bad(match s.kind {
        Kind::Number => "must be a number (\"4pi\" style allowed)",
        Kind::Integer => "must be a whole number",
        Kind::Pair => "must be a number or a pair [x, y]",
        Kind::Vector3 => "must be three numbers [x, y, z]",
        Kind::NumberOrAuto => "must be a number or \"auto\"",
        Kind::Step => "must be a number of seconds, \"auto\" or \"limit\"",
        Kind::Width => "must be a width in cm or a multiple of h like \"2h\"",
        Kind::Text => "must be a string",
        Kind::List => "must be a list of strings",
        Kind::Bool => "must be true or false",
        Kind::Schedule => SCHEDULE_FORMS,
    }))
}

/// The scene reference as Markdown, generated from [`SCHEMA`] and
/// [`PRESETS`]: the text of `docs/scenes.md` (`ibrod scenes --reference
/// --markdown` prints it; `tests/suite/docs.rs` fails when the file and this
/// text differ).
pub fn reference_markdown() -> String {
    let mut out = String::new();
    out.push_str(REFERENCE_HEAD);
    out.push_str("\n## Keys\n\n");
    out.push_str("| key | kind | unit | default | meaning |\n|---|---|---|---|---|\n");
    for s in SCHEMA {
        out.push_str(&format!(
            "| `{}` | {} | {} | `{}` | {} |\n",
            s.key,
            kind_name(s.kind),
            table_cell(s.unit),
            s.default,
            table_cell(s.doc)
        ));
    }
    out.push_str("\n## Presets\n\n");
    out.push_str(
        "Each preset is a scene file in `assets/scenes/`, compiled into the binary; \
`ibrod scenes` lists them and `ibrod scenes --show loop` prints one.\n\n",
    );
    out.push_str("| preset | file | what it shows |\n|---|---|---|\n");
    for (name, text) in PRESETS {
        let description = Scene::from_toml(text, name)
            .ok()
            .and_then(|s| {
                s.get("description")
                    .and_then(|v| v.as_str())
                    .map(String::from)
            })
            .unwrap_or_default();
        out.push_str(&format!(
            "| `{name}` | [`assets/scenes/{name}.toml`](../assets/scenes/{name}.toml) | {} |\n",
            table_cell(&description)
        ));
    }
    out.push_str(REFERENCE_NOTES);
    out
}

/// The words for a [`Kind`] in the reference.
fn kind_name(kind: Kind) -> &'static str {
    match kind {
        Kind::Number => "number",
        Kind::Integer => "integer",
        Kind::Pair => "pair",
        Kind::Vector3 => "3-vector",
        Kind::NumberOrAuto => "number or `\"auto\"`",
        Kind::Step => "number, `\"auto\"` or `\"limit\"`",
        Kind::Width => "width",
        Kind::Text => "string",
        Kind::List => "list of strings",
        Kind::Bool => "bool",
        Kind::Schedule => "schedule",
    }
}

/// `text` made safe for a Markdown table cell (`|` escaped).
fn table_cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The opening of [`reference_markdown`].
const REFERENCE_HEAD: &str = r#"# Scene files

<!-- Generated by `ibrod scenes --reference --markdown` from the scene schema
(src/scene.rs, SCHEMA and PRESETS); tests/suite/docs.rs fails when this file and the
schema disagree. Edit the schema, then regenerate:
cargo run --release -- scenes --reference --markdown > docs/scenes.md -->

A scene is a TOML file. Every key is optional and defaults to the paper's
Table I ([method.md §6](method.md#6-parameters)); a preset or a file names
only what it changes. `ibrod run FILE.toml` runs a file, `ibrod run NAME` a
preset, and `--set KEY=VALUE` overrides any key with the same parsing as the
file (`--set rod.twist=4pi --set fluid.grid=32`). Unknown keys are refused
with the closest key suggested; every value is checked, and a bad one gets
one line naming the key, the value and what is allowed (exit code 2). The
resolved scene is written into every recording.

```toml
name = "loop"
description = "κ = 0, τ = 4π, μ = 0.01"
[fluid]
viscosity = 0.01
[rod]
twist = "4pi"
noise = 1e-4
[time]
step = 0.02
end = 6.0
```

Kinds: a *number* also accepts the strings `"4pi"`, `"0.5pi"`, `"pi/2"`; a
*pair* `[a, b]` also accepts one number `x`, meaning `[x, x]` (`[x, 0]` for
`rod.curvature`); a *width* is a length in cm or a whole multiple of the
mesh width written `"2h"`.
"#;

/// The closing notes of [`reference_markdown`].
const REFERENCE_NOTES: &str = r#"
## Notes

- `kernel.width` is fixed in centimetres, as in the paper's convergence
  test, and must be a whole multiple of h = `fluid.box` / `fluid.grid`; so
  `--set fluid.grid=32` also needs `--set kernel.width=0.3125` (or `"1h"`).
  The error message names the nearest valid widths.
- `time.step = "auto"` takes half of the scheme's estimated stable step
  (a formula fitted to the measured stability maps), re-evaluated every
  step and capped by the advective limit h / max|U|; every stored result
  runs with it. `time.step = "limit"` takes 0.8 of the scheme's linear
  stability limit about the rod's state, evaluated again along the run,
  capped by the advective and a turn limit and halved while the total
  energy rises: within 1.5x of the measured limit, often several times
  `"auto"`'s step, and stable is not accurate where a buckled rod's end
  state depends on the step ([stability.md](stability.md)).
- `time.scheme` is `"midpoint"` (two fluid solves a step; runs Table I's
  dt = 0.02 s at 64³) or `"euler"` (one solve; its stable step grows with μ,
  so it is the cheaper scheme at μ ≥ 1); both in
  [method.md §4](method.md#4-one-time-step).
- `record.streams` names any of `centerline`, `ribbon`, `triads`,
  `energies`, `diagnostics`, `topology` ([recordings.md](recordings.md));
  what no stream needs is not computed. The topology stream (writhe and
  contact sites, O(M²)) is evaluated on the drawing's schedule
  (`record.every`), and at every scalar row of a closed rod.
- A schedule (`record.every`, `record.state_every`, `record.scalars_every`,
  `record.flush_every`, `checkpoint.every`) is a whole
  number of steps (`10`, `"10 steps"`), simulated time (`"0.5 s"`: at the
  first step that reaches each multiple of 0.5 s), wall time (`"60 s wall"`,
  `"10 min wall"`, `"1 h wall"`) or `"never"`. A recording always holds the
  run's first and last state. With the flush on a step schedule the same
  scene gives the same MCAP bytes; on the default `"10 s wall"` the chunk
  boundaries follow the wall clock ([recordings.md](recordings.md)).
- `fluid.advection = "auto"` turns the advection term off only when the a
  priori estimate ρ a k²/μ² is below 0.1; it overestimates the Reynolds
  number of a run (4.7e5 for the loop scene, which reaches about 500), so
  it keeps advection on for every preset ([performance.md](performance.md)).
- `rod.closed = true` makes a closed rod and starts it as the twisted ring
  of Lim, Ferent, Wang & Peskin (2008): [method.md §8](method.md#8-closed-rods).
  `rod.ring_twist_turns` must then be a whole number; a non-integer excess
  twist is set with `rod.twist`.
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_misspelt_preset_is_answered_with_the_nearest_one() {
        let says = |name: &str| {
            Scene::load(name)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        assert!(
            says("lop").contains("did you mean `loop`?"),
            "{}",
            says("lop")
        );
        assert!(says("helx").contains("did you mean `helix`?"));
        assert!(says("coil").contains("did you mean `twisted-ring-coil`?"));
        let far = says("nothing-like-it");
        assert!(
            far.contains("unknown scene") && !far.contains("did you mean"),
            "{far}"
        );
    }

    /// Every numeric key, in a file or a `--set`, under either engine:
    /// a value that is no number (`nan`, `inf`, `1e309`) is refused in one
    /// line naming the key, and so is a zero or a negative number where
    /// the key takes none; nothing panics.
    #[test]
    fn every_numeric_key_refuses_non_finite_values_under_both_engines() {
        let numeric = |k: Kind| {
            matches!(
                k,
                Kind::Number
                    | Kind::Integer
                    | Kind::Pair
                    | Kind::Vector3
                    | Kind::NumberOrAuto
                    | Kind::Step
                    | Kind::Width
            )
        };
        for engine in ["navier-stokes", "stokes"] {
            for spec in SCHEMA.iter().filter(|s| numeric(s.kind)) {
                for bad in ["nan", "inf", "-inf", "1e309", "\"1e309\"", "\"nan\""] {
                    let value = match spec.kind {
                        Kind::Pair => format!("[{bad}, 1]"),
                        Kind::Vector3 => format!("[0, {bad}, 0]"),
                        _ => bad.to_string(),
                    };
                    let mut scene = Scene::load("straight").unwrap();
                    scene.set(&format!("fluid.model={engine}")).unwrap();
                    let refusal = match scene.set(&format!("{}={value}", spec.key)) {
                        Err(e) => e.to_string(),
                        Ok(()) => match scene.validate() {
                            Err(e) => e.to_string(),
                            Ok(_) => panic!("{engine}: {} = {value} accepted", spec.key),
                        },
                    };
                    assert!(
                        refusal.starts_with(spec.key) && refusal.lines().count() == 1,
                        "{engine}: {} = {value}: {refusal}",
                        spec.key
                    );
                }
                for edge in ["0", "-1", "-0.5"] {
                    let mut scene = Scene::load("straight").unwrap();
                    scene.set(&format!("fluid.model={engine}")).unwrap();
                    let _ = scene
                        .set(&format!("{}={edge}", spec.key))
                        .and_then(|_| scene.validate().map(|_| ()));
                }
            }
        }
    }

    /// A key of one engine is checked under the other too, and constrains
    /// only its own engine: the creeping-flow engine has no box to fit in.
    #[test]
    fn keys_of_one_engine_are_checked_under_both_and_constrain_their_own() {
        let with = |sets: &[&str]| {
            let mut s = Scene::load("straight").unwrap();
            for a in sets {
                s.set(a).unwrap();
            }
            s.validate()
        };
        let e = with(&["stokes.blob=-1"]).unwrap_err().to_string();
        assert!(
            e.starts_with("stokes.blob = -1: must be a positive length in cm"),
            "{e}"
        );
        assert!(with(&["stokes.blob=0"]).is_err());
        assert!(with(&["fluid.model=stokes", "stokes.blob=-1"]).is_err());
        // The grid's box: a 12 cm rod, an offset past half the box, a grid
        // too small for the kernel, a ring wider than the box.
        for sets in [
            &["rod.length=12"][..],
            &["rod.offset=[7, 0, 0]"],
            &["fluid.grid=16", "kernel.width=2.5"],
            &["rod.closed=true", "rod.length=40", "rod.points=200"],
        ] {
            assert!(with(sets).is_err(), "{sets:?} on the grid");
            let mut stokes = vec!["fluid.model=stokes"];
            stokes.extend(sets);
            with(&stokes).unwrap_or_else(|e| panic!("{sets:?} in creeping flow: {e}"));
        }
        // A step longer than the run.
        let e = with(&["time.step=10", "time.end=6"])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("time.step = 10: is longer than the run (time.end = 6 s)"),
            "{e}"
        );
        with(&["time.step=6", "time.end=6"]).unwrap();
        with(&["time.step=\"auto\"", "time.end=0.001"]).unwrap();
        // The step at the limit; a word it does not know names the three.
        let s = with(&["time.step=\"limit\""]).unwrap();
        assert_eq!(s.time_step, crate::time_step::TimeStep::limit());
        let s = with(&["time.step=\"auto\""]).unwrap();
        assert_eq!(s.time_step, crate::time_step::TimeStep::auto());
        let e = Scene::load("straight")
            .unwrap()
            .set("time.step=\"fast\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("time.step") && e.contains("\"auto\"") && e.contains("\"limit\""),
            "{e}"
        );
    }

    #[test]
    fn pi_expressions_parse() {
        let pi = std::f64::consts::PI;
        assert_eq!(parse_number_text("4pi"), Some(4.0 * pi));
        assert_eq!(parse_number_text("0.5pi"), Some(0.5 * pi));
        assert_eq!(parse_number_text("pi/2"), Some(pi / 2.0));
        assert_eq!(parse_number_text("3*pi"), Some(3.0 * pi));
        assert_eq!(parse_number_text("1e-3"), Some(1e-3));
        assert_eq!(parse_number_text("four"), None);
    }

    #[test]
    fn the_model_defaults_are_the_scene_schema_defaults() {
        let v = Scene::defaults().validate().expect("defaults valid");
        assert_eq!(v.model, ModelConfig::default());
        assert_eq!(v.model.scheme, Scheme::default());
    }

    #[test]
    fn defaults_are_table_one_and_validate() {
        let v = Scene::defaults().validate().expect("defaults valid");
        assert_eq!(v.model.grid.n, 64);
        assert_eq!(v.model.kernel_cells, 1);
        assert_eq!(v.model.geometry.points, 120);
        assert_eq!(v.model.material.shear_modulus, [54.0, 54.0]);
        assert_eq!(v.model.geometry.offset, DVec3::ZERO);
    }

    #[test]
    fn the_offset_moves_the_initial_rod_and_nothing_else() {
        use crate::model::Model;
        let mut s = Scene::defaults();
        s.set("fluid.grid=32").unwrap();
        s.set("kernel.width=0.3125").unwrap();
        let centred = Model::new(s.validate().unwrap().model);
        s.set("rod.offset=[0.05, -0.1, 0.02]").unwrap();
        let moved = Model::new(s.validate().unwrap().model);
        let shift = DVec3::new(0.05, -0.1, 0.02);
        for (a, b) in centred.rod().positions.iter().zip(&moved.rod().positions) {
            assert!((*b - *a - shift).length() < 1e-14);
        }
        assert_eq!(centred.rod().triads, moved.rod().triads);
    }

    #[test]
    fn every_preset_validates() {
        for (name, _) in PRESETS {
            let s = Scene::load(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn advection_auto_is_on_for_every_preset_and_off_in_creeping_flow() {
        // The creeping-flow engine has no advection term to keep or leave out.
        let grid_presets = PRESETS.iter().filter(|(n, _)| {
            let v = Scene::load(n).unwrap().validate().unwrap();
            !v.model.fluid_model.is_creeping()
        });
        for (name, _) in grid_presets {
            let mut s = Scene::load(name).unwrap();
            assert!(
                s.validate().unwrap().model.fluid.advection,
                "{name}: default on"
            );
            s.set("fluid.advection=auto").unwrap();
            let v = s.validate().unwrap();
            assert!(
                v.model.fluid.advection,
                "{name}: auto must be on (Re estimate {})",
                v.model.reynolds_estimate()
            );
        }
        let mut s = Scene::load("plectoneme").unwrap();
        s.set("fluid.advection=auto").unwrap();
        for (mu, on) in [(1.0, true), (10.0, true), (100.0, false)] {
            s.set(&format!("fluid.viscosity={mu}")).unwrap();
            assert_eq!(s.validate().unwrap().model.fluid.advection, on, "μ = {mu}");
        }
        s.set("fluid.advection=off").unwrap();
        s.set("fluid.viscosity=0.01").unwrap();
        assert!(!s.validate().unwrap().model.fluid.advection);
        s.set("fluid.advection=maybe").unwrap();
        let e = s.validate().unwrap_err().to_string();
        assert!(
            e.contains("fluid.advection") && e.contains("maybe") && e.contains("auto"),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_suggest_the_closest() {
        let e = Scene::from_toml("[rod]\ntwsit = 1.0\n", "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rod.twsit") && e.contains("rod.twist"), "{e}");
    }

    #[test]
    fn kernel_width_names_nearest_valid_widths() {
        let mut s = Scene::defaults();
        s.set("fluid.grid=32").unwrap();
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains("kernel.width") && e.contains("0.3125"), "{e}");
    }
}

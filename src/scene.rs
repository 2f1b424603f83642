//! Scene files: TOML schema with defaults from the paper's Table I,
//! `--set key=value` overrides, and validation into typed parameters.
//!
//! Flow: preset or file → [`Scene::load`] → [`Scene::set`] per override →
//! [`Scene::validate`] → [`ValidScene`] (plain `Copy` structs the solver uses).
//! Solvers never see TOML or strings.

use crate::error::SceneError;
use crate::fluid::FluidParams;
use crate::grid::Grid;
use crate::model::{ModelConfig, RodGeometry, Scheme, CREEPING_REYNOLDS};
use crate::record::Streams;
use crate::rod::RodMaterial;
use crate::simulation::TimeStep;
use glam::DVec3;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// A number in cm or a multiple of the mesh width like `"2h"`.
    Width,
    /// A string.
    Text,
    /// A list of strings.
    List,
    /// `true` or `false`.
    Bool,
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
}

/// Every key a scene file may hold, with its default (paper Table I).
pub const SCHEMA: &[KeySpec] = &[
    KeySpec {
        key: "name",
        kind: Kind::Text,
        unit: "",
        default: "\"custom\"",
        doc: "scene name (recordings default to recordings/<name>.rrd)",
    },
    KeySpec {
        key: "description",
        kind: Kind::Text,
        unit: "",
        default: "\"\"",
        doc: "one line saying what the scene shows",
    },
    KeySpec {
        key: "fluid.density",
        kind: Kind::Number,
        unit: "g/cm³",
        default: "1.0",
        doc: "fluid density ρ",
    },
    KeySpec {
        key: "fluid.viscosity",
        kind: Kind::Number,
        unit: "g/(cm s)",
        default: "0.01",
        doc: "dynamic viscosity μ",
    },
    KeySpec {
        key: "fluid.advection",
        kind: Kind::Text,
        unit: "",
        default: "\"on\"",
        doc: "advection term ρ S_h(u): \"on\", \"off\" (unsteady Stokes), or \"auto\" (off when the Reynolds estimate ρ a k²/μ² is below 0.1, a the largest bending/twist modulus, k = max(|κ|, |τ|, 1/L))",
    },
    KeySpec {
        key: "fluid.box",
        kind: Kind::Number,
        unit: "cm",
        default: "10.0",
        doc: "side Lb of the periodic box",
    },
    KeySpec {
        key: "fluid.grid",
        kind: Kind::Integer,
        unit: "cells",
        default: "64",
        doc: "cells N per side (even)",
    },
    KeySpec {
        key: "rod.length",
        kind: Kind::Number,
        unit: "cm",
        default: "6.0",
        doc: "rest length L",
    },
    KeySpec {
        key: "rod.points",
        kind: Kind::Integer,
        unit: "",
        default: "120",
        doc: "number of rod points M",
    },
    KeySpec {
        key: "rod.closed",
        kind: Kind::Bool,
        unit: "",
        default: "false",
        doc: "closed rod: segment M-1 → 0 closes it, rod.length is the rest circumference 2π r0, ds = L/M, and the initial state is the twisted ring of Lim et al. (2008)",
    },
    KeySpec {
        key: "rod.ring_twist_turns",
        kind: Kind::Number,
        unit: "turns",
        default: "0.0",
        doc: "turns p of twist in the closed ring's initial triads, a whole number (rod.closed = true only; rod.twist = τ makes the excess twist p - τ r0)",
    },
    KeySpec {
        key: "rod.ring_seed",
        kind: Kind::Number,
        unit: "cm",
        default: "0.0",
        doc: "out-of-plane displacement δ cos 2θ of the closed ring's points, a seed of Michell's mode (rod.closed = true only)",
    },
    KeySpec {
        key: "rod.bending_modulus",
        kind: Kind::Pair,
        unit: "g cm³/s²",
        default: "[0.3, 0.3]",
        doc: "bending moduli [a1, a2]",
    },
    KeySpec {
        key: "rod.twist_modulus",
        kind: Kind::Number,
        unit: "g cm³/s²",
        default: "0.2",
        doc: "twist modulus a3",
    },
    KeySpec {
        key: "rod.shear_modulus",
        kind: Kind::Pair,
        unit: "g cm/s²",
        default: "[54.0, 54.0]",
        doc: "shear moduli [b1, b2]",
    },
    KeySpec {
        key: "rod.stretch_modulus",
        kind: Kind::Number,
        unit: "g cm/s²",
        default: "54.0",
        doc: "stretch modulus b3",
    },
    KeySpec {
        key: "rod.curvature",
        kind: Kind::Pair,
        unit: "1/cm",
        default: "[0.0, 0.0]",
        doc: "intrinsic curvature [κ1, κ2]",
    },
    KeySpec {
        key: "rod.twist",
        kind: Kind::Number,
        unit: "1/cm",
        default: "0.0",
        doc: "intrinsic twist τ (\"4pi\" accepted)",
    },
    KeySpec {
        key: "rod.perturbation",
        kind: Kind::Number,
        unit: "",
        default: "1e-4",
        doc: "initial perturbation ε",
    },
    KeySpec {
        key: "rod.offset",
        kind: Kind::Vector3,
        unit: "cm",
        default: "[0.0, 0.0, 0.0]",
        doc: "offset [x, y, z] of the rod's centre from the box centre (each within ±box/2)",
    },
    KeySpec {
        key: "rod.noise",
        kind: Kind::Number,
        unit: "cm, rad",
        default: "0.0",
        doc: "amplitude of a random perturbation of every point (cm) and triad (radians), on top of ε; a seed with every wavelength",
    },
    KeySpec {
        key: "rod.noise_seed",
        kind: Kind::Integer,
        unit: "",
        default: "1",
        doc: "seed of rod.noise (SplitMix64; the same seed gives the same bits)",
    },
    KeySpec {
        key: "kernel.width",
        kind: Kind::Width,
        unit: "cm",
        default: "0.15625",
        doc: "kernel width c, an integer multiple of h (\"2h\" accepted)",
    },
    KeySpec {
        key: "time.step",
        kind: Kind::NumberOrAuto,
        unit: "s",
        default: "0.02",
        doc: "time step dt, or \"auto\"",
    },
    KeySpec {
        key: "time.end",
        kind: Kind::Number,
        unit: "s",
        default: "5.0",
        doc: "simulated end time",
    },
    KeySpec {
        key: "time.scheme",
        kind: Kind::Text,
        unit: "",
        default: "\"midpoint\"",
        doc: "time-stepping scheme: midpoint (Peskin's second order, two fluid solves per step; the default), euler (the paper's first order, which needs about half the step) or trapezoidal (IBAMR's second-order predictor-corrector, one fluid solve per step)",
    },
    KeySpec {
        key: "time.settle",
        kind: Kind::Number,
        unit: "",
        default: "0.0",
        doc: "end the run when the rod is at rest: the elastic energy changed by less than this fraction of itself over the last tenth of the run, and every point moves slower than time.settle_speed; time.end is the cap; 0: off",
    },
    KeySpec {
        key: "time.settle_speed",
        kind: Kind::Number,
        unit: "cm/s",
        default: "1e-3",
        doc: "peak rod point speed below which a settling rod counts as at rest (with time.settle)",
    },
    KeySpec {
        key: "record.every",
        kind: Kind::Integer,
        unit: "steps",
        default: "10",
        doc: "geometry every N steps (energies every step)",
    },
    KeySpec {
        key: "record.streams",
        kind: Kind::List,
        unit: "",
        default:
            "[\"centerline\", \"ribbon\", \"triads\", \"energies\", \"diagnostics\", \"topology\"]",
        doc: "streams to record",
    },
    KeySpec {
        key: "record.ribbon_width",
        kind: Kind::Number,
        unit: "cm",
        default: "0.1",
        doc: "width w of the D1 twist ribbon",
    },
    KeySpec {
        key: "record.triad_length",
        kind: Kind::Number,
        unit: "cm",
        default: "0.15",
        doc: "length of the drawn triad arrows",
    },
    KeySpec {
        key: "record.outputs",
        kind: Kind::List,
        unit: "",
        default: "[]",
        doc: "recording files (.rrd, .mcap); empty: recordings/<name>.rrd",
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
    SceneError::UnknownPreset {
        name: name.to_string(),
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
    /// Geometry cadence, steps.
    pub every: u64,
    /// Recorded streams.
    pub streams: Streams,
    /// Ribbon width, cm.
    pub ribbon_width: f64,
    /// Triad arrow length, cm.
    pub triad_length: f64,
    /// Output files.
    pub outputs: Vec<PathBuf>,
    /// The settle criterion (`time.settle`), if on.
    pub settle: Option<crate::simulation::Settle>,
    /// The resolved scene as TOML.
    pub toml: String,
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

fn suggestion(key: &str) -> String {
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

    /// The value of a key.
    pub fn get(&self, key: &str) -> Option<&toml::Value> {
        self.values.get(key)
    }

    /// The resolved scene as TOML text, sections in schema order.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        let mut section = "";
        for s in SCHEMA {
            let (sec, leaf) = s.key.rsplit_once('.').unwrap_or(("", s.key));
            if sec != section {
                out.push_str(&format!("\n[{sec}]\n"));
                section = sec;
            }
            out.push_str(&format!("{leaf} = {}\n", describe(&self.values[s.key])));
        }
        out
    }

    fn number(&self, key: &'static str) -> f64 {
        value_number(&self.values[key]).expect("checked by check_kind")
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

    /// Checks every value and builds the typed parameters.
    pub fn validate(&self) -> Result<ValidScene, SceneError> {
        let invalid = |key: &str, value: String, allowed: String| SceneError::Invalid {
            key: key.to_string(),
            value,
            allowed,
        };
        // The number at `key` when `ok` holds for it; else the key, its
        // value and `allowed`.
        let number_where = |key: &'static str,
                            ok: &dyn Fn(f64) -> bool,
                            allowed: &str|
         -> Result<f64, SceneError> {
            let v = self.number(key);
            if ok(v) {
                Ok(v)
            } else {
                Err(invalid(key, describe(&self.values[key]), allowed.into()))
            }
        };
        let positive = |key: &'static str| {
            number_where(
                key,
                &|v| v > 0.0 && v.is_finite(),
                "must be a positive number",
            )
        };
        let density = positive("fluid.density")?;
        let viscosity = positive("fluid.viscosity")?;
        let side = positive("fluid.box")?;
        let n = self.number("fluid.grid");
        if n < 8.0 || n % 2.0 != 0.0 || n > 1024.0 {
            return Err(invalid(
                "fluid.grid",
                describe(&self.values["fluid.grid"]),
                "must be an even whole number from 8 to 1024".into(),
            ));
        }
        let n = n as usize;
        let grid = Grid::new(n, side);
        let length = positive("rod.length")?;
        let points = self.number("rod.points");
        if points < 3.0 || points > 100_000.0 {
            return Err(invalid(
                "rod.points",
                describe(&self.values["rod.points"]),
                "must be a whole number from 3 to 100000".into(),
            ));
        }
        let points = points as usize;
        for key in ["rod.bending_modulus", "rod.shear_modulus"] {
            let p = self.pair(key);
            if !(p[0] > 0.0 && p[1] > 0.0 && p[0].is_finite() && p[1].is_finite()) {
                return Err(invalid(
                    key,
                    describe(&self.values[key]),
                    "must be two positive numbers [x, y] (or one for both)".into(),
                ));
            }
        }
        let twist_modulus = positive("rod.twist_modulus")?;
        let stretch_modulus = positive("rod.stretch_modulus")?;
        let curvature = self.pair("rod.curvature");
        let twist = self.number("rod.twist");
        if !curvature.iter().all(|c| c.is_finite()) || !twist.is_finite() {
            return Err(invalid(
                "rod.twist",
                describe(&self.values["rod.twist"]),
                "must be finite".into(),
            ));
        }
        let perturbation = number_where(
            "rod.perturbation",
            &|v| (0.0..0.5).contains(&v),
            "must be in [0, 0.5)",
        )?;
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
                            "kernel.width",
                            describe(&self.values["kernel.width"]),
                            "a multiple of h must be a whole number like \"1h\", \"2h\"".into(),
                        ))
                    }
                }
            }
            v => value_number(v).unwrap_or(f64::NAN),
        };
        let ratio = width / grid.h;
        let cells = ratio.round();
        if !(width > 0.0) || cells < 1.0 || (ratio - cells).abs() > 1e-9 * ratio.max(1.0) {
            let lo = (ratio.floor().max(1.0)) * grid.h;
            let hi = (ratio.floor().max(0.0) + 1.0) * grid.h;
            let nearest = if lo == hi {
                format!("nearest valid width: {lo} cm")
            } else {
                format!("nearest valid widths: {lo} and {hi} cm")
            };
            return Err(invalid(
                "kernel.width",
                describe(&self.values["kernel.width"]),
                format!(
                    "must be an integer multiple of h = box/grid = {} cm; {nearest}",
                    grid.h
                ),
            ));
        }
        // A kernel wider than the grid cannot fit (and would overflow the
        // stencil size below).
        if cells > n as f64 {
            return Err(invalid(
                "kernel.width",
                describe(&self.values["kernel.width"]),
                format!(
                    "is {cells:e} cells wide; the {n}-cell grid allows at most {} (it needs twice the stencil 4c/h + 2)",
                    (n / 2).saturating_sub(2) / 4
                ),
            ));
        }
        let cells = cells as usize;
        let stencil = 4 * cells + 2;
        if n < 2 * stencil {
            return Err(invalid(
                "fluid.grid",
                n.to_string(),
                format!("is too small for kernel.width = {width} cm: the grid needs at least {} cells (twice the kernel stencil of {stencil})", 2 * stencil),
            ));
        }
        let closed = self.values["rod.closed"].as_bool().unwrap_or(false);
        let ring_twist_turns = self.number("rod.ring_twist_turns");
        if !ring_twist_turns.is_finite() || ring_twist_turns.abs() > 1e6 {
            return Err(invalid(
                "rod.ring_twist_turns",
                describe(&self.values["rod.ring_twist_turns"]),
                "must be a finite number of turns".into(),
            ));
        }
        let ring_seed = self.number("rod.ring_seed");
        if !ring_seed.is_finite() || ring_seed.abs() > 0.5 {
            return Err(invalid(
                "rod.ring_seed",
                describe(&self.values["rod.ring_seed"]),
                "must be a number of cm within ±0.5".into(),
            ));
        }
        if ring_twist_turns.fract() != 0.0 {
            return Err(invalid(
                "rod.ring_twist_turns",
                describe(&self.values["rod.ring_twist_turns"]),
                "must be a whole number of turns (a closed rod's triads must join at the closing segment); for a non-integer excess twist set rod.twist (the excess is p - τ r0)".into(),
            ));
        }
        if !closed && ring_seed != 0.0 {
            return Err(invalid(
                "rod.ring_seed",
                describe(&self.values["rod.ring_seed"]),
                "applies to a closed rod only: set rod.closed = true or leave it at 0".into(),
            ));
        }
        if !closed && ring_twist_turns != 0.0 {
            return Err(invalid(
                "rod.ring_twist_turns",
                describe(&self.values["rod.ring_twist_turns"]),
                "applies to a closed rod only: set rod.closed = true or leave it at 0".into(),
            ));
        }
        if closed {
            let diameter = length / std::f64::consts::PI;
            if diameter + 4.0 * width >= side {
                return Err(invalid(
                    "rod.length",
                    length.to_string(),
                    format!(
                        "a closed rod's rest circumference L gives a ring of diameter L/π = {diameter} cm, which plus the kernel support ({} cm) must fit in the box of {side} cm",
                        diameter + 4.0 * width
                    ),
                ));
            }
        } else if length * (1.0 + perturbation) + 4.0 * width >= side {
            return Err(invalid(
                "rod.length",
                length.to_string(),
                format!(
                    "the rod plus the kernel support ({} cm) must fit in the box of {side} cm",
                    length * (1.0 + perturbation) + 4.0 * width
                ),
            ));
        }
        let offset = {
            let a = self.values["rod.offset"]
                .as_array()
                .cloned()
                .unwrap_or_default();
            let v: Vec<f64> = a
                .iter()
                .map(|x| value_number(x).unwrap_or(f64::NAN))
                .collect();
            let o = DVec3::new(v[0], v[1], v[2]);
            if !o.is_finite() || o.abs().max_element() > 0.5 * side {
                return Err(invalid(
                    "rod.offset",
                    describe(&self.values["rod.offset"]),
                    format!(
                        "each component must be a finite number of cm within ±{} (half the box)",
                        0.5 * side
                    ),
                ));
            }
            o
        };
        let noise = number_where(
            "rod.noise",
            &|v| (0.0..=0.1).contains(&v),
            "must be in [0, 0.1] (cm for positions, radians for triads)",
        )?;
        let noise_seed = match &self.values["rod.noise_seed"] {
            toml::Value::Integer(i) if *i >= 0 => *i as u64,
            v => {
                return Err(invalid(
                    "rod.noise_seed",
                    describe(v),
                    "must be a whole number >= 0".into(),
                ))
            }
        };
        let time_step = match &self.values["time.step"] {
            toml::Value::String(s) if s == "auto" => TimeStep::auto(),
            v => match value_number(v) {
                Some(dt) if dt > 0.0 && dt.is_finite() => TimeStep::Fixed(dt),
                _ => {
                    return Err(invalid(
                        "time.step",
                        describe(v),
                        "must be a positive number of seconds or \"auto\"".into(),
                    ))
                }
            },
        };
        let end_time = positive("time.end")?;
        let settle_fraction = number_where(
            "time.settle",
            &|v| (0.0..1.0).contains(&v),
            "must be in [0, 1): the relative change of the elastic energy over the last tenth of the run (0: off)",
        )?;
        let settle_speed = number_where(
            "time.settle_speed",
            &|v| v > 0.0 && v.is_finite(),
            "must be a positive speed in cm/s",
        )?;
        let settle = (settle_fraction > 0.0).then_some(crate::simulation::Settle {
            energy_change: settle_fraction,
            speed: settle_speed,
        });
        let scheme = match Scheme::from_name(&self.text("time.scheme")) {
            Some(s) => s,
            None => {
                return Err(invalid(
                    "time.scheme",
                    format!("\"{}\"", self.text("time.scheme")),
                    "must be \"euler\", \"midpoint\" or \"trapezoidal\"".into(),
                ))
            }
        };
        let every = self.number("record.every");
        if every < 1.0 {
            return Err(invalid(
                "record.every",
                describe(&self.values["record.every"]),
                "must be a whole number ≥ 1".into(),
            ));
        }
        let mut streams = Streams::none();
        for name in self.list("record.streams") {
            if !streams.enable(&name) {
                return Err(invalid(
                    "record.streams",
                    format!("\"{name}\""),
                    format!("each stream must be one of {}", Streams::NAMES.join(", ")),
                ));
            }
        }
        let ribbon_width = positive("record.ribbon_width")?;
        let triad_length = positive("record.triad_length")?;
        let name = self.text("name");
        if name.is_empty() || name.contains(['/', '\\']) {
            return Err(invalid(
                "name",
                format!("\"{name}\""),
                "must be a non-empty name without slashes".into(),
            ));
        }
        let mut outputs: Vec<PathBuf> = self
            .list("record.outputs")
            .into_iter()
            .map(PathBuf::from)
            .collect();
        if outputs.is_empty() {
            outputs.push(PathBuf::from(format!("recordings/{name}.rrd")));
        }
        for p in &outputs {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            if ext != "rrd" && ext != "mcap" {
                return Err(invalid(
                    "record.outputs",
                    format!("\"{}\"", p.display()),
                    "each output must end in .rrd or .mcap".into(),
                ));
            }
        }
        let advection = self.text("fluid.advection");
        if !["on", "off", "auto"].contains(&advection.as_str()) {
            return Err(invalid(
                "fluid.advection",
                format!("\"{advection}\""),
                "must be \"on\", \"off\" or \"auto\"".into(),
            ));
        }
        let material = RodMaterial {
            bending_modulus: self.pair("rod.bending_modulus"),
            twist_modulus,
            shear_modulus: self.pair("rod.shear_modulus"),
            stretch_modulus,
            intrinsic: DVec3::new(curvature[0], curvature[1], twist),
        };
        let mut valid = ValidScene {
            name,
            description: self.text("description"),
            model: ModelConfig {
                grid,
                kernel_cells: cells,
                fluid: FluidParams {
                    density,
                    viscosity,
                    advection: advection != "off",
                },
                material,
                geometry: RodGeometry {
                    length,
                    points,
                    perturbation,
                    offset,
                    noise,
                    noise_seed,
                    closed,
                    ring_twist_turns,
                    ring_seed,
                },
                scheme,
            },
            time_step,
            end_time,
            every: every as u64,
            streams,
            ribbon_width,
            triad_length,
            outputs,
            settle,
            toml: self.to_toml(),
        };
        if advection == "auto" {
            valid.model.fluid.advection = valid.model.reynolds_estimate() >= CREEPING_REYNOLDS;
        }
        Ok(valid)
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
            toml::Value::Table(t) if prefix.is_empty() && spec(&key).is_none() => {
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
        Kind::Width => {
            value_number(&v).is_some() || v.as_str().is_some_and(|t| t.trim().ends_with('h'))
        }
        Kind::Text => v.is_str(),
        Kind::List => v.as_array().is_some_and(|a| a.iter().all(|x| x.is_str())),
        Kind::Bool => v.is_bool(),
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
        Kind::Width => "must be a width in cm or a multiple of h like \"2h\"",
        Kind::Text => "must be a string",
        Kind::List => "must be a list of strings",
        Kind::Bool => "must be true or false",
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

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
        for (name, _) in PRESETS {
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

//! Reproduction of the paper's claims R1–R13 (`docs/claims.md`): one function
//! per row, one set of settings for every row of a mode, a verdict per row
//! and the command that reproduces it. Only post-processing lives here.
//!
//! Settings (the same for every row of a mode):
//! - `quick`: 32³ grid, c = 0.3125 cm (= h), 60 rod points, the midpoint
//!   scheme at dt = 0.02 s (Table I's step); runs
//!   end at 20 s (μ < 1) or 40 s (μ ≥ 1); bisections to 0.25π. Rows R1–R7,
//!   R9, R11, R12 (R12 on 16/32/64 grids). Criteria are the paper's, except
//!   R2 (10 % instead of 5 %) and R7 (no b × 10 check); a coarser, thicker rod
//!   is expected to move τc, which the verdict reports as `partial`.
//! - `full`: Table I: 64³, c = h = 0.15625 cm, 120 points, the midpoint
//!   scheme at Table I's dt = 0.02 s; runs
//!   end at 20 s (μ < 1) or 60 s (μ ≥ 1); bisections to 0.05π (R8, R10, R13:
//!   0.125π). Every row, with the criteria of `docs/claims.md`.
//!
//! Both modes seed Table I's amplitude 1e-4 twice: as the uniform tilt ε and
//! as `rod.noise` on every point and triad (a seed with every wavelength).
//! `--set KEY=VALUE` overrides apply to every run after the mode's settings,
//! e.g. `--set rod.noise=0` for the tilt alone. A run the instability
//! guard stops is rerun at half the time step (at most twice); a row whose
//! runs still fail reports the failure as its result.

use crate::diagnostics::{describe_shape, fit_helix, HelixFit};
use crate::error::{RecordError, StudyError};
use crate::model::Scheme;
use crate::record::{Frame, Recorder, RunEnd, RunFacts, Streams};
use crate::run::{simulation, with_step_halving, RunOptions};
use crate::scene::Scene;
use crate::simulation::RunSummary;
use crate::study::converge::{converge, ConvergeOptions};
use crate::study::critical::{critical_twist, CriticalOptions, CriticalResult};
use crate::study::sweep::clean_number;
use crate::time_step::TimeStep;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Which settings and rows (`quick`, `full` in results files).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// 32³, a subset of rows, minutes.
    Quick,
    /// Table I, every row, hours.
    Full,
}

/// A row's verdict (as JSON, its [`Verdict::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// The criterion holds.
    #[serde(rename = "reproduced")]
    Reproduced,
    /// Part of the criterion holds (or only the trend).
    #[serde(rename = "partial")]
    Partial,
    /// The criterion fails.
    #[serde(rename = "not reproduced")]
    NotReproduced,
}

impl Verdict {
    /// Lowercase name.
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Partial => "partial",
            Verdict::NotReproduced => "not reproduced",
        }
    }

    fn of(ok: bool) -> Verdict {
        if ok {
            Verdict::Reproduced
        } else {
            Verdict::NotReproduced
        }
    }
}

/// One row of the table (a JSON object of these fields; `figures` a map of
/// name to value, absent in rows written before figures existed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowResult {
    /// `R1` … `R13`.
    pub row: String,
    /// What the paper reports.
    pub paper: String,
    /// What ibrod finds.
    pub ibrod: String,
    /// The verdict.
    pub verdict: Verdict,
    /// The criterion applied.
    pub criterion: String,
    /// Wall time, s.
    pub seconds: f64,
    /// Commands that reproduce the row's runs.
    pub commands: Vec<String>,
    /// The row's key figures (τc, radius, pitch, contact count, peak-bend
    /// time, …) by name, for `tests/suite/validate.rs` to pin; a figure that was
    /// not measured is absent.
    #[serde(default, with = "figure_map")]
    pub figures: Vec<Figure>,
}

/// [`RowResult::figures`] as a JSON map of name to value, in the row's
/// order; a `null` value (a figure that was not finite) reads as absent.
mod figure_map {
    use super::Figure;
    use serde::ser::SerializeMap;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(figures: &[Figure], s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(figures.len()))?;
        for f in figures {
            m.serialize_entry(&f.name, &f.value)?;
        }
        m.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Figure>, D::Error> {
        struct Figures;
        impl<'de> serde::de::Visitor<'de> for Figures {
            type Value = Vec<Figure>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a map of figure names to numbers")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Vec<Figure>, A::Error> {
                let mut out = Vec::new();
                while let Some((name, value)) = map.next_entry::<String, Option<f64>>()? {
                    if let Some(value) = value {
                        out.push(Figure { name, value });
                    }
                }
                Ok(out)
            }
        }
        d.deserialize_map(Figures)
    }
}

/// One named figure of a row, e.g. `tau_c/pi` = 3.758.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Name, e.g. `k1/radius`.
    pub name: String,
    /// Value.
    pub value: f64,
}

/// The settings of a mode.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The mode.
    pub mode: Mode,
    /// Cells per side.
    pub grid: usize,
    /// Kernel width c, cm.
    pub kernel_width: f64,
    /// Rod points.
    pub points: usize,
    /// Time step, s.
    pub dt: f64,
    /// Time-stepping scheme (`time.scheme`).
    pub scheme: Scheme,
    /// End time of runs with μ < 1, s.
    pub t_end: f64,
    /// End time of the long runs at μ < 1 (R1, the relaxed probe of R3), s.
    pub t_end_viscous: f64,
    /// Runs to rest at μ < 1 (R9, R11) end when they settle, capped at
    /// this time, s.
    pub rest_cap: f64,
    /// The cap of a bisection's probe at μ < 1 (R6, R8, R10), s: long
    /// enough for a relaxed probe to come to rest by the rule of four
    /// conditions (52-170 s on the full settings' grid, docs/validation.md
    /// "Figs. 5 and 8 at 64³") and the cap of the Fig. 8 map's probes, so
    /// that `--probes` shares them.
    pub rest_probe_cap: f64,
    /// Runs with μ ≥ 1 go until they settle, capped at this many seconds per
    /// unit of μ (the relaxation time grows like μ).
    pub viscous_cap: f64,
    /// The cap of a bisection's probe at μ ≥ 1, s per unit of μ: below the
    /// runs' cap, since a buckled rod takes about 700 μ·s to come to rest
    /// (docs/validation.md, "Why runs do not settle") and a bisection at
    /// μ ≥ 1 runs about seven probes.
    pub viscous_probe_cap: f64,
    /// Bisection tolerance, units of π.
    pub tol: f64,
    /// Bisection tolerance of the many-bisection rows (R8, R10, R13), units of π.
    pub tol_coarse: f64,
    /// The user's overrides (`KEY=VALUE`), applied to every run after the
    /// mode's settings and before each row's own keys.
    pub extra: Vec<String>,
    /// Where bisection probes keep their checkpoints and results
    /// (`--probes DIR`, shared with `critical-twist --probes`); not part of
    /// the settings' key.
    pub probes: Option<std::path::PathBuf>,
}

/// The settle rule's tolerance of every run to rest (`time.settle`).
pub const SETTLE_TOLERANCE: f64 = 1e-3;

/// The settle tolerance of R11's helices. Their rest state is eq. 23's
/// helix, of zero elastic energy, so the energy left is quadratic in the
/// distance from it: at 1e-3 of the starting energy the rule stops a helix
/// whose radius is still 7 % wide and widening (docs/validation.md, R11),
/// while at 1e-4 the radii the rule stops at are within 0.3 % of eq. 23's.
pub const HELIX_SETTLE_TOLERANCE: f64 = 1e-4;

impl Settings {
    /// The settings of `mode`.
    pub fn of(mode: Mode) -> Settings {
        match mode {
            Mode::Quick => Settings {
                mode,
                grid: 32,
                kernel_width: 0.3125,
                points: 60,
                dt: 0.02,
                scheme: Scheme::Midpoint,
                t_end: 20.0,
                t_end_viscous: 40.0,
                rest_cap: 20.0,
                rest_probe_cap: 20.0,
                viscous_cap: 40.0,
                viscous_probe_cap: 40.0,
                tol: 0.25,
                tol_coarse: 0.25,
                extra: Vec::new(),
                probes: None,
            },
            Mode::Full => Settings {
                mode,
                grid: 64,
                kernel_width: 0.15625,
                points: 120,
                dt: 0.02,
                scheme: Scheme::Midpoint,
                t_end: 20.0,
                t_end_viscous: 60.0,
                rest_cap: 600.0,
                rest_probe_cap: 600.0,
                viscous_cap: 1000.0,
                viscous_probe_cap: 200.0,
                tol: 0.05,
                tol_coarse: 0.125,
                extra: Vec::new(),
                probes: None,
            },
        }
    }

    /// The overrides every run of this mode starts from.
    pub fn sets(&self) -> Vec<String> {
        let mut v = vec![
            format!("fluid.grid={}", self.grid),
            format!("kernel.width={}", self.kernel_width),
            format!("rod.points={}", self.points),
            format!("time.step={}", self.dt),
            format!("time.scheme={}", self.scheme.name()),
            // Table I's amplitude, as the tilt ε and as noise on every point
            // and triad (a seed with every wavelength), whatever the preset says.
            "rod.perturbation=1e-4".to_string(),
            "rod.noise=1e-4".to_string(),
        ];
        v.extend(self.extra.iter().cloned());
        v
    }

    /// The cap of a run to rest at viscosity `mu` (see
    /// [`Settings::rest_sets`]); with `probe`, of a bisection's probe.
    pub fn rest_end(&self, mu: f64, probe: bool) -> f64 {
        if mu < 1.0 {
            if probe {
                self.rest_probe_cap
            } else {
                self.rest_cap
            }
        } else if probe {
            self.viscous_probe_cap * mu
        } else {
            self.viscous_cap * mu
        }
    }

    /// The keys of a run to rest at viscosity `mu`: it ends when the settle
    /// rule (docs/method.md §7, "At rest") says the rod is at rest, with
    /// `time.settle = 1e-3` and the window `"auto"` (max(1 s, 5 μ·s)). At
    /// μ ≥ 1 the rod creeps to rest over a time that grows like μ, so the
    /// run takes the scheme and step whose stability limit grows with μ:
    /// `euler` at `time.step = "auto"`. The midpoint scheme's limit hardly
    /// grows with μ (its Crank-Nicolson half damps the stiff viscous modes
    /// weakly: 0.06-0.16× euler's limit at μ ≥ 100 in `ibrod stability`),
    /// and in a creeping flow there is no fast transient for its second
    /// order to pay off.
    pub fn rest_sets(&self, mu: f64) -> Vec<String> {
        let mut v = Vec::new();
        if mu >= 1.0 {
            v.push("time.scheme=euler".to_string());
            v.push("time.step=auto".to_string());
        }
        v.push(format!("time.settle={SETTLE_TOLERANCE}"));
        v.push("time.settle_window=auto".to_string());
        v
    }

    /// One line stating the settings.
    pub fn text(&self) -> String {
        let extra = if self.extra.is_empty() {
            String::new()
        } else {
            format!("; overrides {}", self.extra.join(", "))
        };
        format!(
            "settings ({}): {}³ grid, c = {} cm, {} rod points, tilt and noise 1e-4, {} scheme, dt = {} s, end {} s (long runs {} s); runs to rest (R6, R8-R11): settle {SETTLE_TOLERANCE:e} (R11 {HELIX_SETTLE_TOLERANCE:e}), window max(1 s, 5 mu s), cap {} s at mu < 1 ({} s a probe); mu >= 1: euler, auto step, cap {} mu s ({} mu s a probe); bisection tol {}pi ({}pi for R8/R10/R13){extra}",
            if self.mode == Mode::Quick { "quick" } else { "full" },
            self.grid, self.kernel_width, self.points, self.scheme.name(), self.dt, self.t_end, self.t_end_viscous, self.rest_cap, self.rest_probe_cap, self.viscous_cap, self.viscous_probe_cap, self.tol, self.tol_coarse
        )
    }
}

/// The ids of the rows run by `mode`, in table order ([`ROWS`]).
pub fn rows_of(mode: Mode) -> Vec<&'static str> {
    ROWS.iter()
        .filter(|r| r.in_mode(mode))
        .map(|r| r.id)
        .collect()
}

/// The settings of the closed-ring rows C1–C3: IBAMR ex4's
/// ring (r0 = 2.5 cm, ε = 1e-3 in the twist angle, a = 0.3, a3 = 0.2,
/// b = 54, μ = 0.01) at 64³ with c = h, 200 points, midpoint, dt = 0.02 s (full),
/// or at 32³ with c = h = 0.3125 cm and 100 points (quick).
#[derive(Clone, Debug, PartialEq)]
pub struct RingSettings {
    /// Cells per side.
    pub grid: usize,
    /// Kernel width c, cm.
    pub kernel_width: f64,
    /// Ring points.
    pub points: usize,
    /// Time step, s.
    pub dt: f64,
    /// End time of C1 (stable ring), s.
    pub t_stable: f64,
    /// End time of the C2 probes, s.
    pub t_probe: f64,
    /// End time of C3 (the coiling ring), s.
    pub t_buckle: f64,
    /// Bisection bracket and tolerance of C2, turns.
    pub bisection: (f64, f64, f64),
}

impl RingSettings {
    /// The ring settings of `mode`.
    pub fn of(mode: Mode) -> RingSettings {
        match mode {
            Mode::Quick => RingSettings {
                grid: 32,
                kernel_width: 0.3125,
                points: 100,
                dt: 0.02,
                t_stable: RING_T_STABLE,
                t_probe: RING_T_PROBE,
                t_buckle: RING_T_BUCKLE,
                bisection: (1.5, 5.0, 0.25),
            },
            Mode::Full => RingSettings {
                grid: 64,
                kernel_width: 0.15625,
                points: 200,
                dt: 0.02,
                t_stable: RING_T_STABLE,
                t_probe: RING_T_PROBE,
                t_buckle: RING_T_BUCKLE,
                bisection: (1.5, 5.0, 0.125),
            },
        }
    }

    /// The overrides of every ring run (the user's `--set`s last).
    pub fn sets(&self, extra: &[String]) -> Vec<String> {
        let mut v = vec![
            format!("fluid.grid={}", self.grid),
            format!("kernel.width={}", self.kernel_width),
            format!("rod.points={}", self.points),
            format!("time.step={}", self.dt),
            format!("time.scheme={}", Scheme::Midpoint.name()),
        ];
        v.extend(extra.iter().cloned());
        v
    }
}

/// End time of C1's stable ring, s.
pub const RING_T_STABLE: f64 = 10.0;
/// End time of C2's probes, s.
pub const RING_T_PROBE: f64 = 30.0;
/// End time of C3's coiling ring, s.
pub const RING_T_BUCKLE: f64 = 100.0;
/// C2's seed of Michell's mode, `rod.ring_seed`, cm.
pub const C2_SEED: f64 = 1e-3;
/// Turns of twist of C1's stable ring (below Michell's 2.598).
pub const RING_P_STABLE: f64 = 2.0;
/// Turns of twist of C3's coiling ring (IBAMR ex4).
pub const RING_P_COIL: f64 = 5.0;
/// C1: largest allowed `| r̄ - r1 | / r1` over the run.
pub const C1_RADIUS_TOLERANCE: f64 = 1e-3;
/// C3: largest allowed `| Lk(t) - Lk(0) |`, turns.
pub const C3_LINKING_TOLERANCE: f64 = 0.05;

mod report;
mod rows;
mod runs;

pub use report::{
    merge_reports, validate, validate_study, Report, ReportRecord, RowLine, ValidateOptions,
};
pub use rows::{find_row, run_row, Row, ROWS};
use runs::*;

//! Reproduction of the paper's claims R1–R13 (`results.md`): one function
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
//!   0.125π). Every row, with the criteria of `results.md`.
//!
//! Both modes seed Table I's amplitude 1e-4 twice: as the uniform tilt ε and
//! as `rod.noise` on every point and triad (a seed with every wavelength).
//! `--set KEY=VALUE` overrides apply to every run after the mode's settings,
//! e.g. `--set rod.noise=0` for the tilt alone. A run the instability
//! guard stops is rerun at half the time step (at most twice); a row whose
//! runs still fail reports the failure as its result.

use crate::diagnostics::{fit_helix, HelixFit};
use crate::error::{RecordError, StudyError};
use crate::model::Scheme;
use crate::record::{Frame, Recorder, RunEnd, RunInfo, Streams};
use crate::scene::Scene;
use crate::simulation::RunSummary;
use crate::simulation::TimeStep;
use crate::study::converge::{converge, ConvergeOptions};
use crate::study::critical::{critical_twist, CriticalOptions, CriticalResult};
use crate::study::sweep::clean_number;
use crate::study::{run_info, simulation, with_step_halving, RunOptions};
use glam::DVec3;
use serde_json::{json, Value};
use std::time::Instant;

/// Which settings and rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// 32³, a subset of rows, minutes.
    Quick,
    /// Table I, every row, hours.
    Full,
}

/// A row's verdict.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The criterion holds.
    Reproduced,
    /// Part of the criterion holds (or only the trend).
    Partial,
    /// The criterion fails.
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

/// One row of the table.
#[derive(Clone, Debug)]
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
    /// time, …) by name, for `tests/validate.rs` to pin; a figure that was
    /// not measured is absent.
    pub figures: Vec<Figure>,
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
    /// Runs with μ ≥ 1 go until they settle, capped at this many seconds per
    /// unit of μ (the relaxation time grows like μ).
    pub viscous_cap: f64,
    /// Bisection tolerance, units of π.
    pub tol: f64,
    /// Bisection tolerance of the many-bisection rows (R8, R10, R13), units of π.
    pub tol_coarse: f64,
    /// The user's overrides (`KEY=VALUE`), applied to every run after the
    /// mode's settings and before each row's own keys.
    pub extra: Vec<String>,
}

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
                viscous_cap: 40.0,
                tol: 0.25,
                tol_coarse: 0.25,
                extra: Vec::new(),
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
                viscous_cap: 100.0,
                tol: 0.05,
                tol_coarse: 0.125,
                extra: Vec::new(),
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

    /// The end time for viscosity `mu` (for μ ≥ 1 the cap of a run that
    /// ends when it settles, see [`Settings::viscous_sets`]).
    pub fn end_for(&self, mu: f64) -> f64 {
        if mu < 1.0 {
            self.t_end
        } else {
            self.viscous_cap * mu
        }
    }

    /// The keys of a run at viscosity `mu`. At μ ≥ 1 the rod creeps to rest
    /// over a time that grows like μ, so the run goes until it settles
    /// (elastic energy changing by less than 1e-3 of itself over the last
    /// tenth of the run, every point slower than 1e-3/μ cm/s) with the
    /// scheme and step whose stability limit grows with μ: `euler` at
    /// `time.step = "auto"`. The midpoint scheme's limit hardly grows with μ
    /// (its Crank-Nicolson half damps the stiff viscous modes weakly: 0.06-0.16×
    /// euler's limit at μ ≥ 100 in `ibrod stability`), and in a creeping flow
    /// there is no fast transient for its second order to pay off.
    pub fn viscous_sets(&self, mu: f64) -> Vec<String> {
        if mu < 1.0 {
            return Vec::new();
        }
        vec![
            "time.scheme=euler".to_string(),
            "time.step=auto".to_string(),
            "time.settle=1e-3".to_string(),
            format!("time.settle_speed={}", clean_number(1e-3 / mu)),
        ]
    }

    /// One line stating the settings.
    pub fn text(&self) -> String {
        let extra = if self.extra.is_empty() {
            String::new()
        } else {
            format!("; overrides {}", self.extra.join(", "))
        };
        format!(
            "settings ({}): {}³ grid, c = {} cm, {} rod points, tilt and noise 1e-4, {} scheme, dt = {} s, end {} s (mu < 1; long runs {} s); mu >= 1: euler, auto step, until settled (cap {} mu s); bisection tol {}pi ({}pi for R8/R10/R13){extra}",
            if self.mode == Mode::Quick { "quick" } else { "full" },
            self.grid, self.kernel_width, self.points, self.scheme.name(), self.dt, self.t_end, self.t_end_viscous, self.viscous_cap, self.tol, self.tol_coarse
        )
    }
}

/// The rows run by `mode`.
pub fn rows_of(mode: Mode) -> Vec<&'static str> {
    match mode {
        Mode::Quick => vec![
            "R1", "R2", "R3", "R4", "R5", "R6", "R7", "R9", "R11", "R12", "C1", "C2", "C3",
        ],
        Mode::Full => vec![
            "R1", "R2", "R3", "R4", "R5", "R6", "R7", "R8", "R9", "R10", "R11", "R12", "R13", "C1",
            "C2", "C3",
        ],
    }
}

/// The settings of the closed-ring rows C1–C3 (issue 14): IBAMR ex4's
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

fn ring_mode(st: &Settings) -> RingSettings {
    RingSettings::of(st.mode)
}

fn c1(st: &Settings) -> Result<RowOut, StudyError> {
    let rs = ring_mode(st);
    let r = crate::study::ring::run_ring(
        "twisted-ring",
        &rs.sets(&st.extra),
        RING_P_STABLE,
        rs.t_stable,
        false,
    )?;
    let rel = r.max_radius_error / r.equilibrium_radius;
    let ok = rel < C1_RADIUS_TOLERANCE && !r.buckled();
    // The discrete ring at rest has chords ds = 2π r0/M, so its points sit
    // on the circle of radius r1 (π/M)/sin(π/M).
    let m = rs.points as f64;
    let discrete =
        r.equilibrium_radius * (std::f64::consts::PI / m) / (std::f64::consts::PI / m).sin();
    Ok(RowOut::new(
        format!(
            "p = {RING_P_STABLE} < 2.598: stays a circle of radius r1 = r0 cos β = {:.10} cm",
            r.equilibrium_radius
        ),
        format!(
            "mean radius {:.7} cm at {} s ({:+.1e} cm from r1, {:+.1e} cm from the discrete ring's r1 (π/M)/sin(π/M) = {discrete:.7}), max |r̄ - r1| over the run {:.2e} cm ({:.1e} r1), radial spread {:.1e} cm, out of plane {:.1e} cm",
            r.last.mean_radius,
            rs.t_stable,
            r.last.mean_radius - r.equilibrium_radius,
            r.last.mean_radius - discrete,
            r.max_radius_error,
            rel,
            r.last.radial_spread,
            r.max_out_of_plane
        ),
        Verdict::of(ok),
        format!("max |r̄(t) - r1| < {C1_RADIUS_TOLERANCE:e} r1 and no buckling (out of plane < 0.1 r0)"),
        vec![r.command],
    )
    .with([
        ("mean_radius".into(), r.last.mean_radius),
        ("max_radius_error/r1".into(), rel),
        ("max_out_of_plane".into(), r.max_out_of_plane),
    ]))
}

fn c2(st: &Settings) -> Result<RowOut, StudyError> {
    use crate::study::ring::{critical_ring_twist, michell_threshold};
    let rs = ring_mode(st);
    let (lo, hi, tol) = rs.bisection;
    let mut sets = rs.sets(&st.extra);
    sets.insert(0, format!("rod.ring_seed={C2_SEED}"));
    let r = critical_ring_twist("twisted-ring", &sets, RING_P_COIL, lo, hi, tol, rs.t_probe)?;
    let tc = michell_threshold(0.3, 0.2);
    let probes: Vec<String> = r
        .probes
        .iter()
        .map(|(p, b, g, z)| format!("{p}{}(σ {g:+.3}/s, z {z:.1e})", if *b { "↑" } else { "○" }))
        .collect();
    let mut figures = Vec::new();
    let (text, verdict) = match r.bracket {
        Some((a, b)) => {
            let mid = 0.5 * (a + b);
            let rate = |x: f64| {
                r.probes
                    .iter()
                    .find(|q| q.0 == x)
                    .map(|q| q.2)
                    .unwrap_or(f64::NAN)
            };
            let (ga, gb) = (rate(a), rate(b));
            let zero = a + (b - a) * ga / (ga - gb);
            let within = a <= tc + tol && b >= tc - tol;
            figures.push(("threshold".to_string(), mid));
            figures.push(("threshold_interpolated".to_string(), zero));
            (
                format!(
                    "excess twist at threshold {mid:.3} [{a:.3}, {b:.3}] turns ({:+.1} % from Michell; σ = 0 at {zero:.3} by linear interpolation between the bracket's ends); probes x(unstable ↑ / stable ○, growth rate, max out-of-plane cm): {}",
                    100.0 * (mid - tc) / tc,
                    probes.join(" ")
                ),
                if within {
                    Verdict::Reproduced
                } else if b > tc {
                    Verdict::Partial
                } else {
                    Verdict::NotReproduced
                },
            )
        }
        None => (
            format!("not bracketed in [{lo}, {hi}]: {}", probes.join(" ")),
            Verdict::NotReproduced,
        ),
    };
    Ok(RowOut::new(
        format!("Michell: Tw_c = √3 a/a3 = {tc:.3} turns (inextensible, unshearable, no fluid)"),
        text,
        verdict,
        format!(
            "bisection over the excess twist x = p - τ r0 (p = {RING_P_COIL} turns, τ = (p - x)/r0); bracket within {tol} turns of 2.598 (partial: above it); unstable = the out-of-plane excursion z grows over [T/2, T] (least-squares slope of ln z > 0, T = {} s) or exceeds 0.1 r0; probes seeded with rod.ring_seed = {C2_SEED} cm",
            rs.t_probe
        ),
        r.commands,
    )
    .with(figures))
}

fn c3(st: &Settings) -> Result<RowOut, StudyError> {
    let rs = ring_mode(st);
    let r = crate::study::ring::run_ring(
        "twisted-ring-coil",
        &rs.sets(&st.extra),
        RING_P_COIL,
        rs.t_buckle,
        true,
    )?;
    let Some(lk) = r.linking else {
        return Ok(RowOut::new(
            String::new(),
            "no linking number recorded".into(),
            Verdict::NotReproduced,
            String::new(),
            vec![r.command],
        ));
    };
    let ok = lk.max_drift < C3_LINKING_TOLERANCE && r.buckled();
    Ok(RowOut::new(
        format!("p = {RING_P_COIL}: the ring buckles and coils; Lk = Tw + Wr is conserved"),
        format!(
            "Lk(0) = {:.4}, max |Lk - Lk(0)| = {:.2e} over {} s; Wr in [{:.3}, {:.3}], Tw in [{:.3}, {:.3}]; max out of plane {:.2} cm",
            lk.initial,
            lk.max_drift,
            rs.t_buckle,
            lk.writhe_range.0,
            lk.writhe_range.1,
            lk.twist_range.0,
            lk.twist_range.1,
            r.max_out_of_plane
        ),
        Verdict::of(ok),
        format!("max |Lk(t) - Lk(0)| < {C3_LINKING_TOLERANCE} turns while the ring buckles (out of plane > 0.1 r0)"),
        vec![r.command],
    )
    .with([
        ("linking_drift".into(), lk.max_drift),
        ("writhe_max".into(), lk.writhe_range.1),
        ("max_out_of_plane".into(), r.max_out_of_plane),
    ]))
}

/// Records the energies of every step.
#[derive(Default)]
struct EnergyTrace {
    /// `(t, elastic, bend)`.
    samples: Vec<(f64, f64, f64)>,
}

impl Recorder for EnergyTrace {
    fn begin(&mut self, _: &RunInfo) -> Result<(), RecordError> {
        Ok(())
    }
    fn record(&mut self, f: &Frame) -> Result<(), RecordError> {
        if f.scalars {
            self.samples
                .push((f.time, f.energies.elastic.total(), f.energies.elastic.bend));
        }
        Ok(())
    }
    fn finish(&mut self, _: &RunEnd) -> Result<(), RecordError> {
        Ok(())
    }
}

/// A finished run with what the rows post-process.
struct Run {
    summary: RunSummary,
    /// Rest length L, cm.
    length: f64,
    positions: Vec<DVec3>,
    start_elastic: f64,
    trace: Vec<(f64, f64, f64)>,
    command: String,
}

fn run(
    st: &Settings,
    preset: &str,
    extra: &[String],
    until: f64,
    trace: bool,
) -> Result<Run, StudyError> {
    let mut scene = Scene::load(preset)?;
    let mut all = st.sets();
    all.extend(extra.iter().cloned());
    for a in &all {
        scene.set(a)?;
    }
    let scene = scene.validate()?;
    let opts = RunOptions {
        until: Some(until),
        ..Default::default()
    };
    let ((summary, positions, start_elastic, tr), dt) = with_step_halving(&scene, |sc| {
        let mut sim = simulation(sc, &opts)?;
        sim.streams = Streams::none();
        sim.track_writhe = false;
        let start_elastic = sim.model.elastic_energy().total();
        let mut tr = EnergyTrace::default();
        let summary = if trace {
            sim.run(&run_info(sc), &mut [&mut tr], None)?
        } else {
            sim.run(&run_info(sc), &mut [], None)?
        };
        Ok((
            summary,
            sim.model.rod().positions.clone(),
            start_elastic,
            tr,
        ))
    })?;
    if dt != scene.time_step {
        if let TimeStep::Fixed(dt) = dt {
            all.push(format!("time.step={dt}"));
        }
    }
    let command = format!(
        "ibrod run {preset} {} --until {until}",
        all.iter()
            .map(|a| format!("--set '{a}'"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok(Run {
        summary,
        length: scene.model.geometry.length,
        positions,
        start_elastic,
        trace: tr.samples,
        command,
    })
}

fn twist_set(tau_over_pi: f64) -> String {
    format!("rod.twist={}pi", clean_number(tau_over_pi))
}

fn bisect(
    st: &Settings,
    kappa: f64,
    mu: f64,
    lo: f64,
    hi: f64,
    tol: f64,
    extra: &[String],
) -> Result<(CriticalResult, String), StudyError> {
    let mut sets = st.sets();
    sets.extend(st.viscous_sets(mu));
    sets.extend(extra.iter().cloned());
    let until = st.end_for(mu);
    let o = CriticalOptions {
        scene: "straight".into(),
        kappa,
        viscosity: mu,
        lo,
        hi,
        tol,
        sets: sets.clone(),
        until: Some(until),
        ..Default::default()
    };
    let r = critical_twist(&o, &mut |_| {})?;
    let cmd = format!(
        "ibrod critical-twist --kappa {kappa} --viscosity {mu} --lo {lo}pi --hi {hi}pi --tol {tol}pi {} --until {until}",
        sets.iter()
            .map(|a| format!("--set '{a}'"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    Ok((r, cmd))
}

fn tc_text(r: &CriticalResult) -> String {
    match (r.bracket, &r.note) {
        (Some((l, h)), _) => format!("τc = {:.3}π [{:.3}π, {:.3}π]", 0.5 * (l + h), l, h),
        (None, Some(n)) => format!("τc not bracketed ({n})"),
        _ => "τc ?".into(),
    }
}

/// `, settled at 412 s` / `, not settled by 1000 s` for a run with a
/// settle criterion; empty otherwise.
fn settle_text(s: &RunSummary) -> String {
    match s.settled {
        Some(true) => format!(", settled at {:.0} s", s.time),
        Some(false) => format!(", not settled by {:.0} s", s.time),
        None => String::new(),
    }
}

fn sites_text(s: &RunSummary) -> String {
    let v: Vec<String> = s
        .contacts
        .iter()
        .map(|c| format!("{}-{}", c.first, c.second))
        .collect();
    format!(
        "{} ({} site{}{})",
        s.shape,
        s.contacts.len(),
        if s.contacts.len() == 1 { "" } else { "s" },
        if v.is_empty() {
            String::new()
        } else {
            format!(" at {}", v.join(","))
        }
    )
}

/// What a row function finds, before the wall time is added.
struct RowOut {
    paper: String,
    ibrod: String,
    verdict: Verdict,
    criterion: String,
    commands: Vec<String>,
    figures: Vec<Figure>,
}

impl RowOut {
    fn new(
        paper: String,
        ibrod: String,
        verdict: Verdict,
        criterion: String,
        commands: Vec<String>,
    ) -> RowOut {
        RowOut {
            paper,
            ibrod,
            verdict,
            criterion,
            commands,
            figures: Vec::new(),
        }
    }

    /// Adds key figures (`name`, value); a non-finite value is left out, so
    /// a figure that was not measured is absent rather than NaN.
    fn with(mut self, figures: impl IntoIterator<Item = (String, f64)>) -> RowOut {
        self.figures.extend(
            figures
                .into_iter()
                .filter(|(_, v)| v.is_finite())
                .map(|(name, value)| Figure { name, value }),
        );
        self
    }
}

fn r1(st: &Settings) -> Result<RowOut, StudyError> {
    // The relaxation is exponential and slow (the shear mode decays by
    // rotational drag alone), so this row runs as long as the viscous rows.
    // The tilt ε alone: the noise's wavelengths shorter than the kernel are
    // invisible to the fluid (spreading and interpolation average them out),
    // so their elastic energy hardly relaxes (64³, noise 1e-4: E/E(0) = 0.66
    // after 60 s) and "E → 0" would test the seed, not the relaxation.
    let r = run(
        st,
        "straight",
        &[twist_set(0.0), "rod.noise=0".to_string()],
        st.t_end_viscous,
        false,
    )?;
    let e = r.summary.energies.elastic.total();
    let k = r.summary.diagnostics.max_curvature;
    let ok = k < 1e-3 && e < 1e-6 * r.start_elastic;
    Ok(RowOut::new(
        "relaxes to straight, E → 0".into(),
        format!(
            "{} at {} s, max curvature {k:.2e} /cm, E {e:.2e} (start {:.2e}, ratio {:.1e})",
            r.summary.shape,
            st.t_end_viscous,
            r.start_elastic,
            e / r.start_elastic
        ),
        Verdict::of(ok),
        "max curvature < 1e-3 /cm and E_elastic < 1e-6 E_elastic(0)".into(),
        vec![r.command],
    )
    .with([
        ("log10_max_curvature".into(), k.log10()),
        ("log10_elastic_ratio".into(), (e / r.start_elastic).log10()),
    ]))
}

fn r2(st: &Settings) -> Result<RowOut, StudyError> {
    let tol = if st.mode == Mode::Quick { 0.10 } else { 0.05 };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut figures = Vec::new();
    for kappa in [1.0, 1.5] {
        let r = run(
            st,
            "ring",
            &[format!("rod.curvature=[{kappa}, 0.0]"), twist_set(0.0)],
            st.t_end,
            false,
        )?;
        let fit = fit_helix(&r.positions);
        let rad = fit.map(|f| f.radius).unwrap_or(f64::NAN);
        let err = (rad * kappa - 1.0).abs();
        ok &= err <= tol;
        figures.push((format!("k{kappa}/radius"), rad));
        parts.push(format!(
            "κ={kappa}: {}, r = {rad:.4} (1/κ = {:.4}, {:+.1} %)",
            r.summary.shape,
            1.0 / kappa,
            100.0 * (rad * kappa - 1.0)
        ));
        cmds.push(r.command);
    }
    Ok(RowOut::new(
        "ring of radius 1/κ (κ = 1, 1.5)".into(),
        parts.join("; "),
        Verdict::of(ok),
        format!("fitted radius within {:.0} % of 1/κ for both", tol * 100.0),
        cmds,
    )
    .with(figures))
}

fn straight_below(
    st: &Settings,
    r: &CriticalResult,
) -> Result<Option<(bool, String, String)>, StudyError> {
    // The highest relaxed probe, run on to the long end time (a transient
    // buckle that unwinds leaves the rod slightly curved at the probe's end):
    // straight, with twist ≈ τL/2π turns.
    if r.bracket.is_none() {
        return Ok(None);
    }
    let Some(p) = r
        .probes
        .iter()
        .filter(|p| !p.buckled)
        .max_by(|a, b| a.tau_over_pi.total_cmp(&b.tau_over_pi))
    else {
        return Ok(None);
    };
    let tau = p.tau_over_pi;
    let run = run(st, "straight", &[twist_set(tau)], st.t_end_viscous, false)?;
    let s = &run.summary;
    // q = τL/2π with τ = tau·π.
    let turns = tau * run.length / 2.0;
    let tw = s.diagnostics.twist;
    let ok = s.shape.name() == "straight" && (tw - turns).abs() <= 0.25;
    Ok(Some((
        ok,
        format!(
            "at τ = {tau:.3}π the rod ends {} at {} s with Tw = {tw:.2} turns (τL/2π = {turns:.2})",
            s.shape.name(),
            st.t_end_viscous
        ),
        run.command,
    )))
}

fn r3(st: &Settings) -> Result<RowOut, StudyError> {
    let (r, cmd) = bisect(st, 0.0, 0.01, 2.0, 5.0, st.tol, &[])?;
    let below = straight_below(st, &r)?;
    let mut cmds = vec![cmd];
    cmds.extend(below.as_ref().map(|b| b.2.clone()));
    let verdict = match (r.tau_c(), &below) {
        (Some(t), Some((true, _, _))) if (3.5..=4.1).contains(&t) => Verdict::Reproduced,
        (Some(_), _) => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "3.79π < τc < 3.80π (κ = 0, μ = 0.01)".into(),
        format!(
            "{}; {}",
            tc_text(&r),
            below.as_ref().map(|b| b.1.clone()).unwrap_or_default()
        ),
        verdict,
        format!(
            "τc in [3.5π, 4.1π], and the highest relaxed probe run on to {} s ends straight with Tw within 0.25 turns of τL/2π (partial: bracketed elsewhere, or not straight)",
            st.t_end_viscous
        ),
        cmds,
    )
    .with([("tau_c/pi".into(), r.tau_c().unwrap_or(f64::NAN))]))
}

fn r4(st: &Settings) -> Result<RowOut, StudyError> {
    let r = run(st, "loop", &[twist_set(4.0)], st.t_end, true)?;
    let s = &r.summary;
    let m = r.positions.len();
    let mid = s.contacts.iter().any(|c| {
        let centre = 0.5 * (c.first + c.second) as f64 / (m - 1) as f64;
        (centre - 0.5).abs() < 1.0 / 6.0
    });
    let rises = r
        .trace
        .windows(2)
        .filter(|w| w[1].1 > w[0].1 * (1.0 + 1e-9) + 1e-12)
        .count();
    let largest_rise = r
        .trace
        .windows(2)
        .map(|w| w[1].1 - w[0].1)
        .fold(0.0, f64::max);
    let e = &s.energies.elastic;
    let negligible = (e.shear + e.stretch) < 0.05 * e.total().max(1e-12);
    let shape_ok = s.contacts.len() == 1 && mid;
    let monotone = rises == 0;
    let verdict = match (shape_ok, monotone && negligible) {
        (true, true) => Verdict::Reproduced,
        (false, false) => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "loop in the middle; bend rises t≈1–2 s; E_elastic monotone".into(),
        format!(
            "{}; peak bend {:.3} at t = {:.2} s; elastic rose in {rises} of {} steps (largest rise {:.2e}, {:.2} % of E(0) = {:.2}); shear+stretch {:.1e} of {:.3e}",
            sites_text(s),
            s.peak_bend.0,
            s.peak_bend.1,
            r.trace.len().saturating_sub(1),
            largest_rise,
            100.0 * largest_rise / r.start_elastic.max(1e-300),
            r.start_elastic,
            e.shear + e.stretch,
            e.total()
        ),
        verdict,
        "one contact site within L/6 of the middle, elastic energy never rising, shear+stretch < 5 % (partial: one of the two)".into(),
        vec![r.command],
    )
    .with([
        ("contact_sites".into(), s.contacts.len() as f64),
        ("peak_bend".into(), s.peak_bend.0),
        ("peak_bend_time".into(), s.peak_bend.1),
        ("elastic_rises".into(), rises as f64),
        ("elastic_energy".into(), e.total()),
    ]))
}

fn r5(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut n_ok = 0;
    let taus = [4.25, 4.5, 4.75];
    let mut figures = Vec::new();
    for t in taus {
        let r = run(st, "loop", &[twist_set(t)], st.t_end, false)?;
        figures.push((
            format!("{t}pi/contact_sites"),
            r.summary.contacts.len() as f64,
        ));
        figures.push((
            format!("{t}pi/writhe"),
            r.summary.diagnostics.writhe.unwrap_or(f64::NAN),
        ));
        if r.summary.contacts.len() >= 2 {
            n_ok += 1;
        }
        parts.push(format!("{t}π: {}", sites_text(&r.summary)));
        cmds.push(r.command);
    }
    let verdict = match n_ok {
        3 => Verdict::Reproduced,
        0 => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "τ = 4.25π…4.75π: several contact sites".into(),
        parts.join("; "),
        verdict,
        ">= 2 contact sites at each of 4.25π, 4.5π, 4.75π (partial: some)".into(),
        cmds,
    )
    .with(figures))
}

fn r6(st: &Settings) -> Result<RowOut, StudyError> {
    let (r, cmd) = bisect(st, 1.5, 0.01, 1.5, 4.0, st.tol, &[])?;
    let verdict = match r.tau_c() {
        Some(t) if (2.5..=3.0).contains(&t) => Verdict::Reproduced,
        Some(_) => Verdict::Partial,
        None => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "κ = 1.5: τc ≈ 2.75π".into(),
        tc_text(&r),
        verdict,
        "τc in [2.5π, 3.0π] (partial: bracketed elsewhere)".into(),
        vec![cmd],
    )
    .with([("tau_c/pi".into(), r.tau_c().unwrap_or(f64::NAN))]))
}

fn helix_point(
    st: &Settings,
    kappa: f64,
    tau: f64,
    mu: f64,
    extra: &[String],
) -> Result<(Option<HelixFit>, String, String), StudyError> {
    let mut sets = vec![
        format!("rod.curvature=[{kappa}, 0.0]"),
        twist_set(tau),
        format!("fluid.viscosity={mu}"),
    ];
    sets.extend(st.viscous_sets(mu));
    sets.extend(extra.iter().cloned());
    let r = run(st, "helix", &sets, st.end_for(mu), false)?;
    let fit = fit_helix(&r.positions);
    Ok((
        fit,
        format!("{}{}", r.summary.shape.name(), settle_text(&r.summary)),
        r.command,
    ))
}

fn r7(st: &Settings) -> Result<RowOut, StudyError> {
    let cases: Vec<(f64, f64)> = match st.mode {
        Mode::Quick => vec![(1.0, 0.5), (1.0, 1.0)],
        Mode::Full => vec![
            (0.5, 0.5),
            (0.5, 1.0),
            (1.0, 0.5),
            (1.0, 1.0),
            (1.5, 0.5),
            (1.5, 1.0),
        ],
    };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut gap_b54 = 0.0;
    let mut figures = Vec::new();
    for (k, t) in &cases {
        let tau = t * std::f64::consts::PI;
        let (r_th, p_th) = (k / (k * k + tau * tau), tau / (k * k + tau * tau));
        let (fit, shape, cmd) = helix_point(st, *k, *t, 0.01, &[])?;
        let (r, p) = fit
            .map(|f| (f.radius, f.pitch))
            .unwrap_or((f64::NAN, f64::NAN));
        let (er, ep) = (r / r_th - 1.0, p / p_th - 1.0);
        ok &= er.abs() <= 0.1 && ep.abs() <= 0.1;
        if (*k, *t) == (1.0, 1.0) {
            gap_b54 = er.abs().max(ep.abs());
        }
        figures.push((format!("k{k}_t{t}pi/radius"), r));
        figures.push((format!("k{k}_t{t}pi/pitch"), p));
        parts.push(format!(
            "κ={k},τ={t}π: {shape} r {r:.4} ({:+.1} %) p {p:.4} ({:+.1} %)",
            100.0 * er,
            100.0 * ep
        ));
        cmds.push(cmd);
    }
    let mut verdict = Verdict::of(ok);
    if st.mode == Mode::Full {
        // b × 10 at κ = 1, τ = π: the gap to theory should shrink.
        let stiff = vec![
            "rod.shear_modulus=[540.0, 540.0]".to_string(),
            "rod.stretch_modulus=540.0".to_string(),
            "time.step=0.0025".to_string(),
        ];
        let (fit, shape, cmd) = helix_point(st, 1.0, 1.0, 0.01, &stiff)?;
        let tau = std::f64::consts::PI;
        let (r_th, p_th) = (1.0 / (1.0 + tau * tau), tau / (1.0 + tau * tau));
        let (r, p) = fit
            .map(|f| (f.radius, f.pitch))
            .unwrap_or((f64::NAN, f64::NAN));
        let gap = (r / r_th - 1.0).abs().max((p / p_th - 1.0).abs());
        parts.push(format!(
            "b=540 (dt 0.0025): {shape} r {r:.4} p {p:.4}, gap {:.1} % vs {:.1} % at b=54",
            100.0 * gap,
            100.0 * gap_b54
        ));
        cmds.push(cmd);
        if ok && !(gap < gap_b54) {
            verdict = Verdict::Partial;
        }
    }
    Ok(RowOut::new(
        "r = κ/(κ²+τ²), p = τ/(κ²+τ²), slightly above theory".into(),
        parts.join("; "),
        verdict,
        match st.mode {
            Mode::Quick => "radius and pitch within 10 % of eq. 23 (the b × 10 check is full only)".into(),
            Mode::Full => "within 10 % at b = 54 for κ = 0.5, 1, 1.5 and τ = 0.5π, π; gap shrinks at b = 540 (partial: not)".into(),
        },
        cmds,
    )
    .with(figures))
}

fn r8(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    // τc per κ, or the upper bound lo when the first probe already buckled
    // (then the jump at τc is not seen, so the row is at best partial).
    let mut tcs = Vec::new();
    let mut jumps = true;
    let mut bounded_only = false;
    for k in [0.0, 0.5, 1.5, 2.5] {
        // Fig. 5 and results.md R8 span τ = π … 4.75π; below π a κ = 2.5 rod
        // coils more than twice round a 2.5 cm circle and touches itself.
        let (r, cmd) = bisect(st, k, 0.01, 1.0, 5.0, st.tol_coarse, &[])?;
        // The energy jump across the bracket.
        if r.bracket.is_some() {
            let lo = r
                .probes
                .iter()
                .filter(|p| !p.buckled)
                .max_by(|a, b| a.tau_over_pi.total_cmp(&b.tau_over_pi));
            let hi = r
                .probes
                .iter()
                .filter(|p| p.buckled)
                .min_by(|a, b| a.tau_over_pi.total_cmp(&b.tau_over_pi));
            if let (Some(l), Some(h)) = (lo, hi) {
                jumps &= h.energy > 2.0 * l.energy;
                parts.push(format!(
                    "κ={k}: {} (E {:.3} → {:.3})",
                    tc_text(&r),
                    l.energy,
                    h.energy
                ));
            }
        } else {
            parts.push(format!("κ={k}: {}", tc_text(&r)));
        }
        match (r.tau_c(), r.upper_bound()) {
            (Some(tc), _) => tcs.push(Some(tc)),
            (None, Some(b)) => {
                bounded_only = true;
                tcs.push(Some(b));
            }
            (None, None) => tcs.push(None),
        }
        cmds.push(cmd);
    }
    let all: Option<Vec<f64>> = tcs.iter().copied().collect();
    let ordered = all
        .as_ref()
        .is_some_and(|v| v.windows(2).all(|w| w[1] <= w[0]));
    let verdict = match (ordered, jumps && !bounded_only) {
        (true, true) => Verdict::Reproduced,
        (true, false) | (false, true) if all.is_some() => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "larger κ bifurcates at smaller τ; energy jumps at τc".into(),
        parts.join("; "),
        verdict,
        "τc non-increasing in κ (0, 0.5, 1.5, 2.5) and E(buckled) > 2 E(relaxed) across each bracket (partial: ordered, but a jump is missing or a τc is only bounded above)".into(),
        cmds,
    )
    .with(
        [0.0, 0.5, 1.5, 2.5]
            .iter()
            .zip(&tcs)
            .map(|(k, t)| (format!("k{k}/tau_c/pi"), t.unwrap_or(f64::NAN))),
    ))
}

fn r9(st: &Settings) -> Result<RowOut, StudyError> {
    let mus: Vec<f64> = match st.mode {
        Mode::Quick => vec![0.1, 1.0],
        Mode::Full => vec![0.01, 0.1, 1.0, 10.0, 100.0],
    };
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut ok = true;
    let mut figures = Vec::new();
    for mu in mus {
        let mut sets = vec![twist_set(4.0), format!("fluid.viscosity={mu}")];
        sets.extend(st.viscous_sets(mu));
        let r = run(st, "loop", &sets, st.end_for(mu), false)?;
        let n = r.summary.contacts.len();
        if r.summary.settled.is_some() {
            figures.push((format!("mu{mu}/time"), r.summary.time));
        }
        ok &= if mu < 1.0 { n == 1 } else { n >= 2 };
        figures.push((format!("mu{mu}/contact_sites"), n as f64));
        figures.push((format!("mu{mu}/log10_reynolds"), r.summary.reynolds.log10()));
        parts.push(format!(
            "μ={mu}: {}, Re {:.2e}{}",
            sites_text(&r.summary),
            r.summary.reynolds,
            settle_text(&r.summary)
        ));
        cmds.push(r.command);
    }
    Ok(RowOut::new(
        "loop for μ < 1, plectoneme for μ ≥ 1; Re ~1e3 → 1e-3".into(),
        parts.join("; "),
        Verdict::of(ok),
        "one contact site for μ < 1 and >= 2 for μ >= 1".into(),
        cmds,
    )
    .with(figures))
}

fn r10(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut t = Vec::new();
    let mut figures = Vec::new();
    for (k, mu) in [(0.0, 0.1), (0.0, 10.0), (1.5, 10.0)] {
        let (r, cmd) = bisect(st, k, mu, 1.0, 5.0, st.tol_coarse, &[])?;
        parts.push(format!("κ={k},μ={mu}: {}", tc_text(&r)));
        figures.push((
            format!("k{k}_mu{mu}/tau_c/pi"),
            r.tau_c().unwrap_or(f64::NAN),
        ));
        t.push(r.tau_c());
        cmds.push(cmd);
    }
    let verdict = match (t[0], t[1], t[2]) {
        (Some(a), Some(b), Some(c)) if (2.7..=3.3).contains(&b) && b < a && c < b => {
            Verdict::Reproduced
        }
        (Some(a), Some(b), _) if b < a => Verdict::Partial,
        _ => Verdict::NotReproduced,
    };
    Ok(RowOut::new(
        "τc ≈ 3.8π at μ ≤ 0.1 dropping to ≈ 3π at large μ; smaller for larger κ".into(),
        parts.join("; "),
        verdict,
        "τc(κ=0, μ=10) in [2.7π, 3.3π], below τc(κ=0, μ=0.1), and τc(κ=1.5, μ=10) below it (partial: the drop only)".into(),
        cmds,
    )
    .with(figures))
}

fn r11(st: &Settings) -> Result<RowOut, StudyError> {
    let mus: Vec<f64> = match st.mode {
        Mode::Quick => vec![0.01, 0.1, 1.0],
        Mode::Full => vec![0.01, 0.1, 1.0, 10.0],
    };
    let mut rs = Vec::new();
    let mut ps = Vec::new();
    let mut figures = Vec::new();
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    for mu in &mus {
        let (fit, shape, cmd) = helix_point(st, 1.0, 0.5, *mu, &[])?;
        let (r, p) = fit
            .map(|f| (f.radius, f.pitch))
            .unwrap_or((f64::NAN, f64::NAN));
        rs.push(r);
        ps.push(p);
        figures.push((format!("mu{mu}/radius"), r));
        figures.push((format!("mu{mu}/pitch"), p));
        parts.push(format!("μ={mu}: {shape}; r {r:.4} p {p:.4}"));
        cmds.push(cmd);
    }
    let spread = |v: &[f64]| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        (hi - lo) / (0.5 * (hi + lo))
    };
    let (sr, sp) = (spread(&rs), spread(&ps));
    parts.push(format!(
        "spread r {:.2} %, p {:.2} %",
        100.0 * sr,
        100.0 * sp
    ));
    let verdict = if sr <= 0.01 && sp <= 0.01 {
        Verdict::Reproduced
    } else if sr <= 0.05 && sp <= 0.05 {
        Verdict::Partial
    } else {
        Verdict::NotReproduced
    };
    Ok(RowOut::new(
        "helix r, p independent of μ within 1 % (κ = 1)".into(),
        parts.join("; "),
        verdict,
        "spread (max-min)/mean of r and p <= 1 % at κ = 1, τ = 0.5π (partial: <= 5 %)".into(),
        cmds,
    )
    .with(figures))
}

fn r12(st: &Settings) -> Result<RowOut, StudyError> {
    let grids = match st.mode {
        Mode::Quick => vec![16, 32, 64],
        Mode::Full => vec![64, 128, 256],
    };
    let o = ConvergeOptions {
        scene: "convergence".into(),
        sets: st.extra.clone(),
        grids: grids.clone(),
        steps: Vec::new(),
        time: Some(0.28),
        schemes: Vec::new(),
    };
    let r = converge(&o, &mut |_| {})?;
    let ratios = r.ratios();
    let ok = ratios
        .iter()
        .all(|(c, _)| c.iter().all(|x| (1.7..=2.5).contains(x)));
    let text = ratios
        .iter()
        .map(|(c, t)| {
            format!(
                "ratios u {:.2}, v {:.2}, w {:.2} (total {:.2})",
                c[0], c[1], c[2], t
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    Ok(RowOut::new(
        "ratios 1.98, 2.02, 2.28 (64/128/256)".into(),
        format!(
            "{} grids {}: {text}",
            if st.mode == Mode::Quick {
                "reduced"
            } else {
                "paper"
            },
            grids
                .iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join("/")
        ),
        Verdict::of(ok),
        "every component ratio in [1.7, 2.5] (convergence preset: c = 0.625 cm fixed, M and dt scaled from 120 and 0.001 s at 64³)".into(),
        vec![format!(
            "ibrod converge convergence --grids {} --time 0.28",
            grids
                .iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )],
    )
    .with(ratios.iter().enumerate().flat_map(|(i, (c, t))| {
        [
            (format!("{i}/ratio_u"), c[0]),
            (format!("{i}/ratio_v"), c[1]),
            (format!("{i}/ratio_w"), c[2]),
            (format!("{i}/ratio_total"), *t),
        ]
    })))
}

fn r13(st: &Settings) -> Result<RowOut, StudyError> {
    let mut parts = Vec::new();
    let mut cmds = Vec::new();
    let mut fits = Vec::new();
    for l in [4.0, 6.0, 8.0] {
        // Same spacing as the mode's 6 cm rod.
        let m = ((st.points - 1) as f64 * l / 6.0).round() as usize + 1;
        let extra = vec![format!("rod.length={l}"), format!("rod.points={m}")];
        let (r, cmd) = bisect(st, 0.0, 0.01, 1.0, 8.0, st.tol_coarse, &extra)?;
        parts.push(format!("L={l}: {}", tc_text(&r)));
        if let Some(t) = r.tau_c() {
            fits.push((l, t * std::f64::consts::PI));
        }
        cmds.push(cmd);
    }
    let (r, cmd) = bisect(
        st,
        0.0,
        0.01,
        1.0,
        8.0,
        st.tol_coarse,
        &[format!("kernel.width={}", 2.0 * st.kernel_width)],
    )?;
    parts.push(format!("c={}: {}", 2.0 * st.kernel_width, tc_text(&r)));
    cmds.push(cmd);
    let tc_thick = r.tau_c().map(|t| t * std::f64::consts::PI);
    let falls_with_l = fits.len() == 3 && fits.windows(2).all(|w| w[1].1 < w[0].1);
    // Least squares τc = C / L.
    let c = if fits.is_empty() {
        f64::NAN
    } else {
        fits.iter().map(|(l, t)| t / l).sum::<f64>()
            / fits.iter().map(|(l, _)| 1.0 / (l * l)).sum::<f64>()
    };
    let tc6 = fits.iter().find(|(l, _)| *l == 6.0).map(|x| x.1);
    let falls_with_c = matches!((tc_thick, tc6), (Some(a), Some(b)) if a < b);
    parts.push(format!("fit τc = C/L: C = {c:.3} (paper ≈ 9.3)"));
    let verdict = match (falls_with_l, falls_with_c) {
        (true, true) => Verdict::Reproduced,
        (false, false) => Verdict::NotReproduced,
        _ => Verdict::Partial,
    };
    Ok(RowOut::new(
        "τc ∝ 1/L (C ≈ 9.3); τc falls as c grows".into(),
        parts.join("; "),
        verdict,
        "τc decreasing in L (4, 6, 8 cm) and smaller at 2c than at c (partial: one of the two); C reported".into(),
        cmds,
    )
    .with(
        fits.iter()
            .map(|(l, t)| (format!("L{l}/tau_c/pi"), t / std::f64::consts::PI))
            .chain([
                ("c2/tau_c/pi".to_string(), tc_thick.unwrap_or(f64::NAN) / std::f64::consts::PI),
                ("C".to_string(), c),
            ]),
    ))
}

/// Runs one row.
pub fn run_row(st: &Settings, row: &str) -> Result<RowResult, StudyError> {
    let started = Instant::now();
    let out = match row {
        "R1" => r1(st),
        "R2" => r2(st),
        "R3" => r3(st),
        "R4" => r4(st),
        "R5" => r5(st),
        "R6" => r6(st),
        "R7" => r7(st),
        "R8" => r8(st),
        "R9" => r9(st),
        "R10" => r10(st),
        "R11" => r11(st),
        "R12" => r12(st),
        "R13" => r13(st),
        "C1" => c1(st),
        "C2" => c2(st),
        "C3" => c3(st),
        other => {
            return Err(StudyError::BadFlag {
                flag: "--rows".into(),
                value: other.into(),
                allowed: "rows are R1 … R13 and C1 … C3".into(),
            })
        }
    };
    // A run that fails even at a quarter of the step (or cannot write) is
    // this row's result, not the end of the table; user errors still stop.
    let out = match out {
        Err(StudyError::Sim(e)) => RowOut::new(
            String::new(),
            format!("a run failed: {e}"),
            Verdict::NotReproduced,
            String::new(),
            vec![format!("ibrod validate --rows {row}")],
        ),
        other => other?,
    };
    Ok(RowResult {
        row: row.into(),
        paper: out.paper,
        ibrod: out.ibrod,
        verdict: out.verdict,
        criterion: out.criterion,
        seconds: started.elapsed().as_secs_f64(),
        commands: out.commands,
        figures: out.figures,
    })
}

/// The validation table.
#[derive(Clone, Debug)]
pub struct Report {
    /// The settings used for every row.
    pub settings: Settings,
    /// The rows.
    pub rows: Vec<RowResult>,
}

impl Report {
    /// True when every row is reproduced.
    pub fn all_pass(&self) -> bool {
        self.rows.iter().all(|r| r.verdict == Verdict::Reproduced)
    }

    /// The table as text, with the criteria and commands below it.
    pub fn text(&self) -> String {
        let mut s = format!("{}\n", self.settings.text());
        if self.rows.iter().any(|r| r.row.starts_with('C')) {
            let rs = RingSettings::of(self.settings.mode);
            s += &format!(
                "closed-ring rows C1-C3: {}³ grid, c = {} cm, {} ring points, dt = {} s, r0 = 2.5 cm, ε = 1e-3; C1 to {} s, C2 probes to {} s, C3 to {} s\n",
                rs.grid, rs.kernel_width, rs.points, rs.dt, rs.t_stable, rs.t_probe, rs.t_buckle
            );
        }
        s += "\n";
        s += "row  verdict         time s  paper | ibrod\n";
        for r in &self.rows {
            s += &format!(
                "{:<4} {:<15} {:>6.0}  {}\n                             ibrod: {}\n",
                r.row,
                r.verdict.name(),
                r.seconds,
                r.paper,
                r.ibrod
            );
        }
        s += "\ncriteria and commands:\n";
        for r in &self.rows {
            s += &format!("{}: {}\n", r.row, r.criterion);
            for c in &r.commands {
                s += &format!("    {c}\n");
            }
        }
        let n = self
            .rows
            .iter()
            .filter(|r| r.verdict == Verdict::Reproduced)
            .count();
        s += &format!("\n{n} of {} rows reproduced\n", self.rows.len());
        s
    }

    /// The table as JSON.
    pub fn json(&self) -> Value {
        json!({
            "settings": self.settings.text(),
            "rows": self.rows.iter().map(RowResult::json).collect::<Vec<_>>(),
        })
    }
}

impl RowResult {
    /// The row as JSON.
    pub fn json(&self) -> Value {
        json!({
            "row": self.row, "paper": self.paper, "ibrod": self.ibrod, "verdict": self.verdict.name(),
            "criterion": self.criterion, "seconds": self.seconds, "commands": self.commands,
            "figures": self.figures.iter().map(|f| (f.name.clone(), json!(f.value))).collect::<serde_json::Map<_, _>>()})
    }

    /// A row read back from [`RowResult::json`].
    pub fn from_json(v: &Value) -> Option<RowResult> {
        let verdict = [
            Verdict::Reproduced,
            Verdict::Partial,
            Verdict::NotReproduced,
        ]
        .into_iter()
        .find(|x| Some(x.name()) == v["verdict"].as_str())?;
        Some(RowResult {
            row: v["row"].as_str()?.into(),
            paper: v["paper"].as_str()?.into(),
            ibrod: v["ibrod"].as_str()?.into(),
            verdict,
            criterion: v["criterion"].as_str()?.into(),
            seconds: v["seconds"].as_f64()?,
            commands: v["commands"]
                .as_array()?
                .iter()
                .filter_map(|c| c.as_str().map(String::from))
                .collect(),
            // Rows written before figures existed read back without them.
            figures: v["figures"]
                .as_object()
                .map(|m| {
                    m.iter()
                        .filter_map(|(name, x)| {
                            Some(Figure {
                                name: name.clone(),
                                value: x.as_f64()?,
                            })
                        })
                        .collect()
                })
                .unwrap_or_default(),
        })
    }
}

/// How `ibrod validate` runs: which rows, which shard of them, and where
/// finished rows are kept.
#[derive(Clone, Debug)]
pub struct ValidateOptions {
    /// Quick or full settings.
    pub mode: Mode,
    /// Only these rows (empty: the mode's rows).
    pub only: Vec<String>,
    /// `--set` overrides for every run.
    pub extra: Vec<String>,
    /// `(I, N)`: run only the rows at positions `i % N == I` of the list.
    pub shard: (usize, usize),
    /// JSON-lines file of finished rows: rows found there with the same
    /// settings are not run again; finished rows are appended.
    pub out: Option<std::path::PathBuf>,
}

fn io_error(path: &std::path::Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Runs the rows of `mode` (or only `only`, if not empty); `log` is told each
/// row as it finishes.
pub fn validate(
    mode: Mode,
    only: &[String],
    extra: &[String],
    log: &mut dyn FnMut(&RowResult),
) -> Result<Report, StudyError> {
    let o = ValidateOptions {
        mode,
        only: only.to_vec(),
        extra: extra.to_vec(),
        shard: (0, 1),
        out: None,
    };
    validate_study(&o, log)
}

/// Joins the results files of shards of one validation into one report, the
/// rows in table order. Every file must hold the same settings.
pub fn merge_reports(inputs: &[std::path::PathBuf]) -> Result<Report, StudyError> {
    let mut settings: Option<(Settings, String)> = None;
    let mut rows: Vec<RowResult> = Vec::new();
    let first = inputs
        .first()
        .map(|p| p.as_path())
        .unwrap_or(std::path::Path::new(""));
    {
        let p = first;
        for line in crate::study::sweep::read_shards(inputs)? {
            let key = line["key"].as_str().unwrap_or_default().to_string();
            let mode = if line["mode"].as_str() == Some("quick") {
                Mode::Quick
            } else {
                Mode::Full
            };
            let mut st = Settings::of(mode);
            st.extra = line["extra"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|s| s.as_str().map(String::from))
                        .collect()
                })
                .unwrap_or_default();
            match &settings {
                None => settings = Some((st, key.clone())),
                Some((_, k)) if *k != key => {
                    return Err(io_error(
                        p,
                        "the shard files hold rows made with different settings",
                    ))
                }
                _ => {}
            }
            let row = RowResult::from_json(&line["result"])
                .ok_or_else(|| io_error(p, "unreadable row result"))?;
            rows.push(row);
        }
    }
    let Some((settings, _)) = settings else {
        return Err(io_error(
            inputs
                .first()
                .map(|p| p.as_path())
                .unwrap_or(std::path::Path::new("")),
            "no rows",
        ));
    };
    let order = rows_of(Mode::Full);
    rows.sort_by_key(|r| order.iter().position(|o| *o == r.row).unwrap_or(usize::MAX));
    Ok(Report { settings, rows })
}

/// [`validate`] with shards and a results file (`ibrod validate --shard
/// --out`): rows already in the file with these settings are read back.
pub fn validate_study(
    o: &ValidateOptions,
    log: &mut dyn FnMut(&RowResult),
) -> Result<Report, StudyError> {
    let (mode, only, extra) = (o.mode, &o.only, &o.extra);
    let mut st = Settings::of(mode);
    st.extra = extra.to_vec();
    // Bad overrides fail here, before any row runs.
    let mut probe = Scene::load("straight")?;
    for a in &st.extra {
        probe.set(a)?;
    }
    probe.validate()?;
    let rows: Vec<String> = if only.is_empty() {
        rows_of(mode).iter().map(|r| r.to_string()).collect()
    } else {
        only.iter().map(|r| r.trim().to_uppercase()).collect()
    };
    let known = rows_of(Mode::Full);
    if let Some(bad) = rows.iter().find(|r| !known.contains(&r.as_str())) {
        return Err(StudyError::BadFlag {
            flag: "--rows".into(),
            value: bad.clone(),
            allowed: "rows are R1 … R13 and C1 … C3".into(),
        });
    }
    let key = crate::study::run_key_of_text(&st.text());
    let previous = match &o.out {
        Some(p) => crate::study::sweep::read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = o.shard;
    let mut out = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if i % sn != si {
            continue;
        }
        if let Some(line) = previous.iter().find(|l| l["id"].as_str() == Some(r)) {
            let path = o.out.as_deref().unwrap_or(std::path::Path::new(""));
            if line["key"].as_str() != Some(&key) {
                return Err(io_error(
                    path,
                    format!("holds row {r} made with other settings; use another --out, or delete the file to start over"),
                ));
            }
            if let Some(row) = RowResult::from_json(&line["result"]) {
                log(&row);
                out.push(row);
                continue;
            }
        }
        let row = run_row(&st, r)?;
        if let Some(p) = &o.out {
            let line = json!({"id": r, "key": key,
                "mode": if mode == Mode::Quick { "quick" } else { "full" },
                "extra": st.extra, "result": row.json()});
            crate::study::sweep::append_result(p, &line)?;
        }
        log(&row);
        out.push(row);
    }
    Ok(Report {
        settings: st,
        rows: out,
    })
}

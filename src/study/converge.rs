//! The paper's grid-convergence test (§III, docs/method.md §3): each refinement
//! doubles N, doubles the rod points and halves the time step, with the kernel
//! width c fixed in cm. Velocity fields at time T are compared between
//! successive grids by restricting the finer grid to the coarser grid's points
//! (collocated at `x_j = j h`, so every second point), in the discrete L2 norm
//! `‖e‖ = (Σ_j |e_j|² h³)^½` of the coarser grid.
//!
//! The creeping-flow engine (`fluid.model = "stokes"`, docs/stokes.md) has
//! no grid: its studies refine the time step or the blob `ε` (each level
//! half the previous, on the scene's points), and compare the rod points
//! at time T in `‖e‖ = (Σ_k |X_k - X'_k|² ds)^½`.

use crate::error::StudyError;
use crate::grid::{Grid, VectorField};
use crate::render::{group_style, plot_lines, Axes, Image, Series};
use crate::run::{simulation, RunOptions};
use crate::scene::Scene;
use crate::time_step::TimeStep;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What to compare.
#[derive(Clone, Debug)]
pub struct ConvergeOptions {
    /// Preset name or scene file (its grid, points and step are the reference
    /// the other grids are scaled from).
    pub scene: String,
    /// Further overrides.
    pub sets: Vec<String>,
    /// Grids, each twice the previous (refined with the step, the paper's test).
    pub grids: Vec<usize>,
    /// Time steps, s, on the scene's own grid (a temporal study instead of
    /// the grid study; each step half the previous). Empty: the grid study.
    pub steps: Vec<f64>,
    /// Blobs `ε`, cm, of the creeping-flow engine, each half the previous,
    /// on the scene's points and step (a study in the regularization
    /// instead of the grid study). Empty: not a blob study.
    pub blobs: Vec<f64>,
    /// Comparison time, s (default: the scene's end time).
    pub time: Option<f64>,
    /// Time-stepping schemes to compare, each a whole study (`time.scheme`
    /// values; empty: the scene's own).
    pub schemes: Vec<String>,
    /// `Some(K)`: the kernel width is `c = K h` on every grid (it shrinks
    /// with h, the usual IB refinement); `None`: `c` stays fixed in cm, the
    /// scene's (the paper's test).
    pub kernel_cells: Option<usize>,
}

/// One grid's run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GridRun {
    /// Time-stepping scheme (not in its JSON record: the result says it once).
    #[serde(skip)]
    pub scheme: &'static str,
    /// Cells per side.
    pub grid: usize,
    /// Rod points.
    pub points: usize,
    /// Time step, s.
    pub dt: f64,
    /// Blob `ε` of the creeping-flow engine, cm (`None` on the grid).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub blob: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// Time reached, s.
    pub time: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
}

/// The comparison of two successive levels (grids, or steps on one grid).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Difference {
    /// Coarser grid.
    pub coarse: usize,
    /// Finer grid.
    pub fine: usize,
    /// Step of the coarser level, s.
    pub coarse_dt: f64,
    /// Step of the finer level, s.
    pub fine_dt: f64,
    /// Blob of the coarser level, cm (creeping flow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coarse_blob: Option<f64>,
    /// Blob of the finer level, cm (creeping flow).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fine_blob: Option<f64>,
    /// `‖u_N − u_2N‖` per component x, y, z, cm/s · cm^{3/2} (creeping
    /// flow: `‖X − X'‖` of the rod points, cm^{3/2}).
    pub components: [f64; 3],
    /// The norm of the whole vector difference.
    pub total: f64,
}

/// What a convergence study refines, level by level (in its record, the
/// lowercase name).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refines {
    /// The paper's test: grid, points and step together (`--grids`).
    Grid,
    /// The time step alone, on the scene's grid (`--time-steps`).
    Step,
    /// The blob of the creeping-flow engine alone (`--blobs`).
    Blob,
}

/// The convergence study's result.
#[derive(Clone, Debug)]
pub struct ConvergeResult {
    /// Time-stepping scheme.
    pub scheme: &'static str,
    /// Comparison time, s.
    pub time: f64,
    /// Kernel width, cm (of the first level when it follows the grid).
    pub kernel_width: f64,
    /// `Some(K)` when the kernel width is `K h` on every grid.
    pub kernel_cells: Option<usize>,
    /// The runs.
    pub runs: Vec<GridRun>,
    /// Differences of the levels that ran one after the other (without a
    /// failed level, `differences[i]` compares `runs[i]` with `runs[i + 1]`).
    pub differences: Vec<Difference>,
    /// What the study refines.
    pub refines: Refines,
    /// True when the rod points are compared (creeping flow), not the
    /// fluid velocity on the grid.
    pub compares_points: bool,
    /// The levels whose runs failed (the study goes on with the next level
    /// and compares only levels that ran one after the other), joined by `; `.
    pub failed: Option<String>,
    /// True when SIGINT or SIGTERM stopped the study: the levels in
    /// `runs` finished, the rest did not run.
    pub interrupted: bool,
}

impl ConvergeResult {
    /// Successive pairs of differences that share a level (a failed level
    /// breaks the chain).
    fn chained(&self) -> impl Iterator<Item = &[Difference]> {
        self.differences.windows(2).filter(|w| {
            w[0].fine == w[1].coarse
                && w[0].fine_dt == w[1].coarse_dt
                && w[0].fine_blob == w[1].coarse_blob
        })
    }

    /// Ratios of successive differences per component and total:
    /// `‖u_N − u_2N‖ / ‖u_2N − u_4N‖` (≈ 2 for first order).
    pub fn ratios(&self) -> Vec<([f64; 3], f64)> {
        self.chained()
            .map(|w| {
                (
                    [0, 1, 2].map(|c| w[0].components[c] / w[1].components[c]),
                    w[0].total / w[1].total,
                )
            })
            .collect()
    }

    /// Human-readable report with the work-precision table.
    pub fn text(&self) -> String {
        let mut s = if self.refines == Refines::Blob {
            format!(
                "convergence of scheme {} at t = {} s in the blob ε of the creeping-flow engine: ε halves; rod points compared\n",
                self.scheme, self.time
            )
        } else if self.compares_points {
            format!(
                "temporal convergence of scheme {} at t = {} s in creeping flow (ε = {} cm): the step halves; rod points compared\n",
                self.scheme,
                self.time,
                self.runs.first().and_then(|r| r.blob).unwrap_or(f64::NAN)
            )
        } else if self.refines == Refines::Step {
            format!(
                "temporal convergence of scheme {} at t = {} s on one grid ({}³, c = {} cm): the step halves\n",
                self.scheme,
                self.time,
                self.runs.first().map_or("?".to_string(), |r| r.grid.to_string()),
                self.kernel_width
            )
        } else {
            format!(
                "convergence of scheme {} at t = {} s, kernel width {}; finer grid restricted to every second point\n",
                self.scheme,
                self.time,
                match self.kernel_cells {
                    Some(k) => format!("c = {k}h on every grid"),
                    None => format!("c = {} cm fixed", self.kernel_width),
                }
            )
        };
        let level = |grid: usize, dt: f64, blob: Option<f64>| match self.refines {
            Refines::Blob => format!("ε {:.3e}", blob.unwrap_or(f64::NAN)),
            Refines::Step => format!("dt {dt:.2e}"),
            Refines::Grid => format!("{grid}"),
        };
        let v = if self.compares_points { "X" } else { "u" };
        s += &format!(
            "levels                   ‖Δ{v}_x‖        ‖Δ{v}_y‖        ‖Δ{v}_z‖        ‖Δ{v}‖\n"
        );
        for d in &self.differences {
            s += &format!(
                "{:<24} {:<12.5e}  {:<12.5e}  {:<12.5e}  {:<12.5e}\n",
                format!(
                    "{} → {}",
                    level(d.coarse, d.coarse_dt, d.coarse_blob),
                    level(d.fine, d.fine_dt, d.fine_blob)
                ),
                d.components[0],
                d.components[1],
                d.components[2],
                d.total
            );
        }
        for (w, (c, t)) in self.chained().zip(self.ratios()) {
            s += &format!(
                "ratio {} / {} / {}  x {:.3}  y {:.3}  z {:.3}  total {:.3}\n",
                level(w[0].coarse, w[0].coarse_dt, w[0].coarse_blob),
                level(w[0].fine, w[0].fine_dt, w[0].fine_blob),
                level(w[1].fine, w[1].fine_dt, w[1].fine_blob),
                c[0],
                c[1],
                c[2],
                t
            );
        }
        s += &format!(
            "work-precision: {:<5} M     dt          steps   wall s     error ‖{v} − {v}_next‖\n",
            if self.compares_points { "ε" } else { "N" }
        );
        for r in &self.runs {
            let err = self
                .differences
                .iter()
                .find(|d| d.coarse == r.grid && d.coarse_dt == r.dt && d.coarse_blob == r.blob)
                .map(|d| format!("{:.5e}", d.total))
                .unwrap_or_else(|| "(finest)".into());
            let first = match r.blob {
                Some(e) => format!("{e:.3e}"),
                None => r.grid.to_string(),
            };
            s += &format!(
                "                {:<5} {:<5} {:<10.3e}  {:<6}  {:<9.2}  {}\n",
                first, r.points, r.dt, r.steps, r.wall_seconds, err
            );
        }
        if self.interrupted {
            s += "interrupted (SIGINT or SIGTERM): the levels in the table finished, the rest did not run\n";
        }
        if let Some(f) = &self.failed {
            s += &format!(
                "failed: {f}; {}\n",
                if self.runs.is_empty() {
                    "no level finished"
                } else {
                    "the levels in the table finished"
                }
            );
        }
        s
    }

    /// The result as a record (`ibrod converge --json`).
    pub fn record(&self) -> ConvergeRecord {
        ConvergeRecord {
            scheme: self.scheme.to_string(),
            refines: self.refines,
            compares_points: self.compares_points,
            time: self.time,
            kernel_width: self.kernel_width,
            kernel_cells: self.kernel_cells,
            runs: self.runs.clone(),
            differences: self.differences.clone(),
            ratios: self
                .ratios()
                .into_iter()
                .map(|(components, total)| Ratio { components, total })
                .collect(),
            failed: self.failed.clone(),
            interrupted: self.interrupted,
        }
    }
}

/// The ratio of two successive differences, per component and in total.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ratio {
    /// x, y, z.
    pub components: [f64; 3],
    /// Of the total.
    pub total: f64,
}

/// A [`ConvergeResult`] as JSON: the study's settings, every level's run,
/// the differences of successive levels and their ratios.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConvergeRecord {
    /// Time-stepping scheme.
    pub scheme: String,
    /// What the study refines (`grid`, `step` or `blob`).
    pub refines: Refines,
    /// True when the rod points are compared (creeping flow), not the fluid
    /// velocity on the grid.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub compares_points: bool,
    /// Comparison time, s.
    pub time: f64,
    /// Kernel width, cm (on the coarsest level).
    pub kernel_width: f64,
    /// `c = K h` on every level, if asked for.
    pub kernel_cells: Option<usize>,
    /// Every level's run.
    pub runs: Vec<GridRun>,
    /// Successive differences.
    pub differences: Vec<Difference>,
    /// Ratios of successive differences.
    pub ratios: Vec<Ratio>,
    /// Why a level failed, if one did.
    pub failed: Option<String>,
    /// True when SIGINT or SIGTERM stopped the study before its last level.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
}

/// Several schemes' studies (`ibrod converge --schemes a,b --json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ConvergeSchemes {
    /// A study each.
    pub schemes: Vec<ConvergeRecord>,
}

/// `‖coarse − R fine‖` per component, with `R` taking every second point
/// when the fine grid is twice the coarse one (the identity on equal grids).
pub fn restricted_difference(
    coarse: &VectorField,
    cg: &Grid,
    fine: &VectorField,
    fg: &Grid,
) -> [f64; 3] {
    let n = cg.n;
    let r = fg.n / cg.n;
    let vol = cg.cell_volume();
    [0, 1, 2].map(|c| {
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let d = coarse.comps[c][cg.index(i, j, l)]
                        - fine.comps[c][fg.index(r * i, r * j, r * l)];
                    sum += d * d;
                }
            }
        }
        (sum * vol).sqrt()
    })
}

/// `‖X − X'‖ = (Σ_k |X_k − X'_k|² ds)^½` per component of two rods of the
/// same points.
pub fn points_difference(a: &[DVec3], b: &[DVec3], spacing: f64) -> [f64; 3] {
    [0, 1, 2].map(|c| {
        let sum: f64 = a.iter().zip(b).map(|(x, y)| (x[c] - y[c]).powi(2)).sum();
        (sum * spacing).sqrt()
    })
}

fn bad(value: String, allowed: &str) -> StudyError {
    StudyError::BadFlag {
        flag: "--grids".into(),
        value,
        allowed: allowed.into(),
    }
}

/// Runs the study once per scheme of `o.schemes` (once with the scene's
/// own scheme when empty); `log` is told each grid's run as it finishes.
/// With several schemes the runs are interleaved, level by level (each
/// scheme's run at a level, then the next level), so that a machine whose
/// load drifts slows every scheme alike and the wall times compare.
pub fn converge_schemes(
    o: &ConvergeOptions,
    log: &mut dyn FnMut(&GridRun),
) -> Result<Vec<ConvergeResult>, StudyError> {
    if o.schemes.is_empty() {
        return Ok(vec![converge(o, log)?]);
    }
    let each: Vec<ConvergeOptions> = o
        .schemes
        .iter()
        .map(|scheme| {
            let mut one = o.clone();
            one.sets.push(format!("time.scheme={scheme}"));
            one
        })
        .collect();
    // Every scheme's scene is checked before the first study runs.
    let mut studies = each.iter().map(Study::new).collect::<Result<Vec<_>, _>>()?;
    for study in &studies {
        study.check_levels()?;
    }
    let levels = studies.first().map_or(0, |s| s.levels.len());
    'levels: for level in 0..levels {
        for study in &mut studies {
            if !study.run_level(level, log)? {
                break 'levels;
            }
        }
    }
    let interrupted = crate::interrupt::requested();
    Ok(studies
        .into_iter()
        .map(|s| ConvergeResult {
            interrupted,
            ..s.finish()
        })
        .collect())
}

/// Runs the study; `log` is told each grid's run as it finishes.
pub fn converge(
    o: &ConvergeOptions,
    log: &mut dyn FnMut(&GridRun),
) -> Result<ConvergeResult, StudyError> {
    let mut study = Study::new(o)?;
    study.check_levels()?;
    for level in 0..study.levels.len() {
        if !study.run_level(level, log)? {
            break;
        }
    }
    Ok(ConvergeResult {
        interrupted: crate::interrupt::requested(),
        ..study.finish()
    })
}

/// One scheme's study, run level by level.
struct Study {
    o: ConvergeOptions,
    base: Scene,
    scheme: &'static str,
    /// The scene's grid, for the kernel width that follows the grid.
    side: f64,
    n0: f64,
    /// The scene's kernel width, cm.
    c: f64,
    time: f64,
    refines: Refines,
    /// The creeping-flow engine: the rod points are compared.
    stokes: bool,
    /// (N, M, dt, ε) per level: the paper's test refines the first three;
    /// the temporal study keeps the scene's grid and points, the blob study
    /// its grid, points and step.
    levels: Vec<Level>,
    runs: Vec<GridRun>,
    differences: Vec<Difference>,
    failed: Option<String>,
    previous: Option<(Level, Compared)>,
}

impl Study {
    /// Checks the options and the scene, and lists the levels.
    fn new(o: &ConvergeOptions) -> Result<Study, StudyError> {
        let refines = match (o.steps.is_empty(), o.blobs.is_empty()) {
            (true, true) => Refines::Grid,
            (false, true) => Refines::Step,
            (true, false) => Refines::Blob,
            (false, false) => {
                return Err(StudyError::BadFlag {
                    flag: "--blobs".into(),
                    value: list_text(&o.blobs),
                    allowed:
                        "refine either the step (--time-steps) or the blob (--blobs), not both"
                            .into(),
                })
            }
        };
        if refines == Refines::Blob {
            let halving = o
                .blobs
                .windows(2)
                .all(|w| ((w[1] * 2.0 - w[0]) / w[0]).abs() < 1e-9);
            if o.blobs.len() < 2 || !halving || !o.blobs.iter().all(|e| *e > 0.0 && e.is_finite()) {
                return Err(StudyError::BadFlag {
                    flag: "--blobs".into(),
                    value: list_text(&o.blobs),
                    allowed: "give at least two positive blobs in cm, each half the previous (e.g. 0.4,0.2,0.1)".into(),
                });
            }
        } else if refines == Refines::Step {
            let list = o
                .steps
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(",");
            let halving = o
                .steps
                .windows(2)
                .all(|w| ((w[1] * 2.0 - w[0]) / w[0]).abs() < 1e-9);
            if o.steps.len() < 2 || !halving || !o.steps.iter().all(|d| *d > 0.0 && d.is_finite()) {
                return Err(StudyError::BadFlag {
                    flag: "--time-steps".into(),
                    value: list,
                    allowed: "give at least two positive steps, each half the previous (e.g. 0.01,0.005,0.0025)".into(),
                });
            }
        } else {
            let list = o
                .grids
                .iter()
                .map(|g| g.to_string())
                .collect::<Vec<_>>()
                .join(",");
            if o.grids.len() < 2 || o.grids.windows(2).any(|w| w[1] != 2 * w[0]) {
                return Err(bad(
                    list,
                    "give at least two grids, each twice the previous (e.g. 32,64,128)",
                ));
            }
        }
        if o.kernel_cells == Some(0) {
            return Err(StudyError::BadFlag {
                flag: "--kernel-cells".into(),
                value: "0".into(),
                allowed: "a whole number of cells, at least 1".into(),
            });
        }
        let mut base = Scene::load(&o.scene)?;
        for a in &o.sets {
            base.set(a)?;
        }
        if refines == Refines::Blob {
            base.set("fluid.model=stokes")?;
        }
        let reference = base.validate()?;
        // A creeping-flow engine keeps no fluid velocity: its rod points
        // are compared, which the paper's grid refinement (the points
        // doubling) cannot do.
        let stokes = reference.model.fluid_model.is_creeping();
        if stokes && refines == Refines::Grid {
            return Err(bad(
                list_text(&o.grids),
                "a creeping-flow engine keeps no fluid velocity on a grid to compare: refine the step (--time-steps), or in unbounded flow the blob (--blobs)",
            ));
        }
        let TimeStep::Fixed(dt0) = reference.time_step else {
            return Err(StudyError::BadFlag {
                flag: "time.step".into(),
                value: "auto".into(),
                allowed: "the convergence test needs a fixed time step".into(),
            });
        };
        let n0 = reference.model.grid.n as f64;
        let m0 = reference.model.geometry.points as f64;
        let c = reference.model.kernel_cells as f64 * reference.model.grid.h;
        let time = o.time.unwrap_or(reference.end_time);
        if !(time > 0.0 && time.is_finite()) {
            return Err(StudyError::BadFlag {
                flag: "--until".into(),
                value: format!("{time}"),
                allowed: "must be a positive number of seconds".into(),
            });
        }
        let (n, m) = (n0 as usize, m0 as usize);
        let levels: Vec<Level> = match refines {
            Refines::Blob => o.blobs.iter().map(|&e| (n, m, dt0, Some(e))).collect(),
            Refines::Step => o.steps.iter().map(|&dt| (n, m, dt, None)).collect(),
            Refines::Grid => o
                .grids
                .iter()
                .map(|&n| {
                    // The paper's test doubles the points (n_r = 120, 240,
                    // 480; docs/claims.md R12), so the spacing L/(M-1) shrinks by
                    // 119/239 (0.498), not exactly one half.
                    let ratio = n as f64 / n0;
                    (n, (m0 * ratio).round() as usize, dt0 / ratio, None)
                })
                .collect(),
        };
        Ok(Study {
            o: o.clone(),
            base,
            scheme: reference.model.scheme.name(),
            side: reference.model.grid.side,
            n0,
            c,
            time,
            refines,
            stokes,
            levels,
            runs: Vec::new(),
            differences: Vec::new(),
            failed: None,
            previous: None,
        })
    }

    /// Checks every level's scene, before the first level runs: a level
    /// its scene refuses (a grid past `fluid.grid`'s range, a kernel width
    /// that is no multiple of its `h`) is refused now, not after the
    /// levels before it ran.
    fn check_levels(&self) -> Result<(), StudyError> {
        for level in 0..self.levels.len() {
            self.level_scene(level)?;
        }
        Ok(())
    }

    /// The scene of level `level`.
    fn level_scene(&self, level: usize) -> Result<crate::scene::ValidScene, StudyError> {
        let (n, m, dt, blob) = self.levels[level];
        let mut s = self.base.clone();
        s.set(&format!("fluid.grid={n}"))?;
        s.set(&format!("rod.points={m}"))?;
        s.set(&format!("time.step={dt:e}"))?;
        if let Some(e) = blob {
            s.set(&format!("stokes.blob={e:e}"))?;
        }
        let width = match self.o.kernel_cells {
            Some(k) => k as f64 * self.side / n as f64,
            None => self.c,
        };
        s.set(&format!("kernel.width={width}"))?;
        Ok(s.validate()?)
    }

    /// Runs level `level` and compares it with the level before, if that
    /// one ran (a coarse step past the stability limit leaves the finer
    /// levels to compare). False when SIGINT or SIGTERM stopped the run:
    /// the level is dropped and the study ends.
    fn run_level(
        &mut self,
        level: usize,
        log: &mut dyn FnMut(&GridRun),
    ) -> Result<bool, StudyError> {
        let (n, m, dt, _) = self.levels[level];
        let scene = self.level_scene(level)?;
        let opts = RunOptions {
            until: Some(self.time),
            ..Default::default()
        };
        let mut sim = simulation(&scene, &opts)?;
        sim.streams = crate::record::Streams::none();
        sim.track_writhe = false;
        let summary = match sim.run(&scene.run_facts(), &mut [], None) {
            Ok(s) if s.stopped_early.as_deref() == Some(crate::simulation::INTERRUPTED) => {
                return Ok(false)
            }
            Ok(s) => s,
            Err(e) => {
                let this = format!(
                    "scheme {}, level N = {n}, M = {m}, dt = {dt:e} s: {e}",
                    scene.model.scheme.name()
                );
                self.failed = Some(match self.failed.take() {
                    Some(earlier) => format!("{earlier}; {this}"),
                    None => this,
                });
                self.previous = None;
                return Ok(true);
            }
        };
        let run = GridRun {
            scheme: scene.model.scheme.name(),
            grid: n,
            points: m,
            dt,
            blob: scene.model.stokes_blob(),
            steps: summary.steps,
            time: summary.time,
            wall_seconds: summary.wall_seconds,
        };
        log(&run);
        self.runs.push(run);
        let grid = scene.model.grid;
        let compared = match sim.model.fluid() {
            Some(fluid) => Compared::Velocity(grid, fluid.velocity().clone()),
            None => Compared::Points(sim.model.rod().positions.clone()),
        };
        let spacing = sim.model.rod().spacing;
        drop(sim);
        if let Some(((cn, _, cdt, cblob), before)) = &self.previous {
            let comps = match (before, &compared) {
                (Compared::Velocity(cg, cu), Compared::Velocity(g, u)) => {
                    restricted_difference(cu, cg, u, g)
                }
                (Compared::Points(a), Compared::Points(b)) => points_difference(a, b, spacing),
                _ => [f64::NAN; 3],
            };
            self.differences.push(Difference {
                coarse: *cn,
                fine: n,
                coarse_dt: *cdt,
                fine_dt: dt,
                coarse_blob: *cblob,
                fine_blob: scene.model.stokes_blob(),
                components: comps,
                total: comps.iter().map(|x| x * x).sum::<f64>().sqrt(),
            });
        }
        let level = (n, m, dt, scene.model.stokes_blob());
        self.previous = Some((level, compared));
        Ok(true)
    }

    fn finish(self) -> ConvergeResult {
        let o = &self.o;
        ConvergeResult {
            scheme: self.scheme,
            time: self.time,
            kernel_width: match o.kernel_cells {
                Some(k) => k as f64 * self.side / o.grids.first().map_or(self.n0, |&g| g as f64),
                None => self.c,
            },
            kernel_cells: o.kernel_cells,
            runs: self.runs,
            differences: self.differences,
            refines: self.refines,
            compares_points: self.stokes,
            failed: self.failed,
            interrupted: false,
        }
    }
}

/// Work against precision of a convergence study, a line a scheme: each
/// level's L2 velocity difference to the next finer level against the
/// level's wall time (log-log).
pub fn plot_work_precision(results: &[ConvergeResult]) -> Image {
    let series: Vec<Series> = results
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let pts: Vec<(f64, f64)> = r
                .differences
                .iter()
                .filter_map(|d| {
                    r.runs
                        .iter()
                        .find(|g| {
                            g.grid == d.coarse && g.dt == d.coarse_dt && g.blob == d.coarse_blob
                        })
                        .map(|g| (g.wall_seconds.max(1e-3), d.total))
                })
                .collect();
            let (marker, color) = group_style(k);
            Series::from_points(r.scheme, &pts)
                .marker(marker)
                .color(color)
        })
        .collect();
    let axes = Axes {
        title: "work-precision".into(),
        x_label: "wall time of the run (s)".into(),
        y_label: if results.iter().any(|r| r.compares_points) {
            "L2 difference of the rod points".into()
        } else {
            "L2 velocity difference".into()
        },
        log_x: true,
        log_y: true,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
}

/// Cells per side, points, step (s) and blob (cm, creeping flow) of a level.
type Level = (usize, usize, f64, Option<f64>);

/// What a level leaves to compare with the next.
enum Compared {
    /// The fluid velocity on the level's grid.
    Velocity(Grid, VectorField),
    /// The rod points (creeping flow).
    Points(Vec<DVec3>),
}

fn list_text<T: std::fmt::Display>(v: &[T]) -> String {
    v.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schemes_runs_are_interleaved_level_by_level() {
        let o = ConvergeOptions {
            scene: "convergence".into(),
            sets: ["fluid.grid=16", "kernel.width=0.625", "rod.points=30"]
                .map(String::from)
                .to_vec(),
            grids: Vec::new(),
            steps: vec![0.02, 0.01],
            blobs: Vec::new(),
            time: Some(0.04),
            schemes: ["euler", "trapezoidal"].map(String::from).to_vec(),
            kernel_cells: None,
        };
        let mut order = Vec::new();
        let results = converge_schemes(&o, &mut |r| order.push((r.scheme, r.dt))).unwrap();
        assert_eq!(
            order,
            [
                ("euler", 0.02),
                ("trapezoidal", 0.02),
                ("euler", 0.01),
                ("trapezoidal", 0.01)
            ]
        );
        assert_eq!(results.len(), 2);
        for r in &results {
            assert_eq!(r.differences.len(), 1, "{}", r.scheme);
        }
    }
}

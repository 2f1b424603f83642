//! The paper's grid-convergence test (§III, method.md §3): each refinement
//! doubles N, doubles the rod points and halves the time step, with the kernel
//! width c fixed in cm. Velocity fields at time T are compared between
//! successive grids by restricting the finer grid to the coarser grid's points
//! (collocated at `x_j = j h`, so every second point), in the discrete L2 norm
//! `‖e‖ = (Σ_j |e_j|² h³)^½` of the coarser grid.

use crate::error::StudyError;
use crate::grid::{Grid, VectorField};
use crate::scene::Scene;
use crate::simulation::TimeStep;
use crate::study::{run_info, simulation, RunOptions};
use serde_json::{json, Value};

/// What to compare.
#[derive(Clone, Debug)]
pub struct ConvergeOptions {
    /// Preset name or scene file (its grid, points and step are the reference
    /// the other grids are scaled from).
    pub scene: String,
    /// Further overrides.
    pub sets: Vec<String>,
    /// Grids, each twice the previous.
    pub grids: Vec<usize>,
    /// Comparison time, s (default: the scene's end time).
    pub time: Option<f64>,
}

/// One grid's run.
#[derive(Clone, Debug)]
pub struct GridRun {
    /// Cells per side.
    pub grid: usize,
    /// Rod points.
    pub points: usize,
    /// Time step, s.
    pub dt: f64,
    /// Steps taken.
    pub steps: u64,
    /// Time reached, s.
    pub time: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
}

/// The comparison of two successive grids.
#[derive(Clone, Debug)]
pub struct Difference {
    /// Coarser grid.
    pub coarse: usize,
    /// Finer grid.
    pub fine: usize,
    /// `‖u_N − u_2N‖` per component x, y, z, cm/s · cm^{3/2}.
    pub components: [f64; 3],
    /// The norm of the whole vector difference.
    pub total: f64,
}

/// The convergence study's result.
#[derive(Clone, Debug)]
pub struct ConvergeResult {
    /// Comparison time, s.
    pub time: f64,
    /// Kernel width, cm.
    pub kernel_width: f64,
    /// The runs.
    pub runs: Vec<GridRun>,
    /// Successive differences.
    pub differences: Vec<Difference>,
}

impl ConvergeResult {
    /// Ratios of successive differences per component and total:
    /// `‖u_N − u_2N‖ / ‖u_2N − u_4N‖` (≈ 2 for first order).
    pub fn ratios(&self) -> Vec<([f64; 3], f64)> {
        self.differences
            .windows(2)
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
        let mut s = format!(
            "convergence at t = {} s, kernel width c = {} cm fixed; finer grid restricted to every second point\n",
            self.time, self.kernel_width
        );
        s += "N → 2N        ‖Δu_x‖        ‖Δu_y‖        ‖Δu_z‖        ‖Δu‖\n";
        for d in &self.differences {
            s += &format!(
                "{:>4} → {:<4}  {:<12.5e}  {:<12.5e}  {:<12.5e}  {:<12.5e}\n",
                d.coarse, d.fine, d.components[0], d.components[1], d.components[2], d.total
            );
        }
        for (w, (c, t)) in self.differences.windows(2).zip(self.ratios()) {
            s += &format!(
                "ratio {}/{}/{}  x {:.3}  y {:.3}  z {:.3}  total {:.3}\n",
                w[0].coarse, w[0].fine, w[1].fine, c[0], c[1], c[2], t
            );
        }
        s += "work-precision: N     M     dt          steps   wall s     error ‖u_N − u_2N‖\n";
        for r in &self.runs {
            let err = self
                .differences
                .iter()
                .find(|d| d.coarse == r.grid)
                .map(|d| format!("{:.5e}", d.total))
                .unwrap_or_else(|| "(finest)".into());
            s += &format!(
                "                {:<5} {:<5} {:<10.3e}  {:<6}  {:<9.2}  {}\n",
                r.grid, r.points, r.dt, r.steps, r.wall_seconds, err
            );
        }
        s
    }

    /// The result as JSON.
    pub fn json(&self) -> Value {
        json!({
            "time": self.time, "kernel_width": self.kernel_width,
            "runs": self.runs.iter().map(|r| json!({"grid": r.grid, "points": r.points, "dt": r.dt,
                "steps": r.steps, "time": r.time, "wall_seconds": r.wall_seconds})).collect::<Vec<_>>(),
            "differences": self.differences.iter().map(|d| json!({"coarse": d.coarse, "fine": d.fine,
                "components": d.components, "total": d.total})).collect::<Vec<_>>(),
            "ratios": self.ratios().iter().map(|(c, t)| json!({"components": c, "total": t})).collect::<Vec<_>>(),
        })
    }
}

/// `‖coarse − R fine‖` per component, with `R` taking every second point.
pub fn restricted_difference(
    coarse: &VectorField,
    cg: &Grid,
    fine: &VectorField,
    fg: &Grid,
) -> [f64; 3] {
    let n = cg.n;
    let vol = cg.cell_volume();
    [0, 1, 2].map(|c| {
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let d = coarse.comps[c][cg.index(i, j, l)]
                        - fine.comps[c][fg.index(2 * i, 2 * j, 2 * l)];
                    sum += d * d;
                }
            }
        }
        (sum * vol).sqrt()
    })
}

fn bad(value: String, allowed: &str) -> StudyError {
    StudyError::BadFlag {
        flag: "--grids".into(),
        value,
        allowed: allowed.into(),
    }
}

/// Runs the study; `log` is told each grid's run as it finishes.
pub fn converge(
    o: &ConvergeOptions,
    log: &mut dyn FnMut(&GridRun),
) -> Result<ConvergeResult, StudyError> {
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
    let mut base = Scene::load(&o.scene)?;
    for a in &o.sets {
        base.set(a)?;
    }
    let reference = base.validate()?;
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
            flag: "--time".into(),
            value: format!("{time}"),
            allowed: "must be a positive number of seconds".into(),
        });
    }
    let mut runs = Vec::new();
    let mut differences = Vec::new();
    let mut previous: Option<(Grid, VectorField)> = None;
    for &n in &o.grids {
        let ratio = n as f64 / n0;
        let m = (m0 * ratio).round() as usize;
        let dt = dt0 / ratio;
        let mut s = base.clone();
        s.set(&format!("fluid.grid={n}"))?;
        s.set(&format!("rod.points={m}"))?;
        s.set(&format!("time.step={dt:e}"))?;
        s.set(&format!("kernel.width={c}"))?;
        let scene = s.validate()?;
        let opts = RunOptions {
            until: Some(time),
            ..Default::default()
        };
        let mut sim = simulation(&scene, &opts);
        sim.streams = crate::record::Streams::none();
        sim.track_writhe = false;
        let summary = sim.run(&run_info(&scene), &mut [], None)?;
        let run = GridRun {
            grid: n,
            points: m,
            dt,
            steps: summary.steps,
            time: summary.time,
            wall_seconds: summary.wall_seconds,
        };
        log(&run);
        runs.push(run);
        let grid = scene.model.grid;
        let u = sim.model.fluid().velocity().clone();
        drop(sim);
        if let Some((cg, cu)) = &previous {
            let comps = restricted_difference(cu, cg, &u, &grid);
            differences.push(Difference {
                coarse: cg.n,
                fine: n,
                components: comps,
                total: comps.iter().map(|x| x * x).sum::<f64>().sqrt(),
            });
        }
        previous = Some((grid, u));
    }
    Ok(ConvergeResult {
        time,
        kernel_width: c,
        runs,
        differences,
    })
}

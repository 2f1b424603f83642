//! Starting states: a run that begins from a given rod instead of the
//! scene's straight rod or twisted ring. The rod's points and triads come
//! from a frame of a recording (`ibrod run --from FILE`, read by
//! `playback::start_state`), from a checkpoint (with the fluid velocity,
//! when the grids match), or from a long-form CSV file of the kind
//! `ibrod export` writes (`rod.initial = "FILE.csv"`, or `--from FILE.csv`).
//!
//! The scene's parameters (twist, viscosity, moduli, ...) are the new run's;
//! only the state is taken. [`StartState::checked`] refuses, in one line
//! naming the file, a state that does not fit the scene: another number of
//! points, an open rod for a closed scene or the reverse, triads that are
//! not right-handed orthonormal frames, values that are not finite.

use crate::checkpoint::Checkpoint;
use crate::error::StartError;
use crate::model::{Model, ModelConfig, ModelState};
use crate::rod::Rod;
use crate::scene::{Scene, ValidScene};
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};

/// A frame of a long-form CSV: its step, its time and its points' rows
/// (index, position, triad).
type CsvFrame = (u64, f64, Vec<(usize, DVec3, DMat3)>);

/// Triads further than this from orthonormal (the largest entry of
/// `DᵀD - I`) are refused. A file of f64 triads is orthonormal to round-off
/// (1e-15); an f32 recording (.rrd) or a hand-written file with six or more
/// digits is within it, and is projected onto the nearest frames
/// ([`ROUND_OFF`]).
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-5;

/// Triads this close to orthonormal are taken bit for bit; those further
/// off (but within [`ORTHONORMAL_TOLERANCE`]) are made orthonormal by
/// Gram-Schmidt from `D3` (the tangent frame's axis), then `D1`.
pub const ROUND_OFF: f64 = 1e-12;

/// Which frame of a file with several to start from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pick {
    /// The frame of exactly this step.
    Step(u64),
    /// The frame nearest this simulated time, s (within the file's span).
    Time(f64),
    /// The last frame.
    Last,
}

impl Pick {
    /// The flag that asks for it, for messages.
    pub fn flag(&self) -> String {
        match self {
            Pick::Step(n) => format!("--step {n}"),
            Pick::Time(t) => format!("--time {t}"),
            Pick::Last => "--last".into(),
        }
    }
}

/// The fluid of a checkpoint a run may start with.
#[derive(Clone, Debug, PartialEq)]
pub struct StartFluid {
    /// Cells per side of the grid it lives on.
    pub grid: usize,
    /// Side of the periodic box, cm.
    pub side: f64,
    /// The velocity components on the grid.
    pub velocity: [Vec<f64>; 3],
    /// The rod points' velocities `U_k` and spins `W_k` of the last step
    /// (the automatic time step reads them).
    pub point_velocity: Vec<DVec3>,
    /// See `point_velocity`.
    pub spin: Vec<DVec3>,
}

/// A rod state to start a run from, and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct StartState {
    /// Where the file was named (`--from`, `rod.initial`), for messages.
    pub flag: String,
    /// The file (the first piece of a recording of several).
    pub path: PathBuf,
    /// The step of the source frame.
    pub step: u64,
    /// The simulated time of the source frame, s.
    pub time: f64,
    /// Rod points, cm.
    pub positions: Vec<DVec3>,
    /// Triads (columns `D1, D2, D3`).
    pub triads: Vec<DMat3>,
    /// Whether the source rod was closed, when the file says.
    pub closed: Option<bool>,
    /// The fluid, from a checkpoint.
    pub fluid: Option<StartFluid>,
    /// What [`StartState::checked`] did beyond taking the state as it is
    /// (the triads projected, the fluid left at rest), for the facts.
    pub notes: Vec<String>,
}

impl StartState {
    fn refuse(&self, reason: impl Into<String>) -> StartError {
        StartError {
            flag: self.flag.clone(),
            path: self.path.clone(),
            reason: reason.into(),
        }
    }

    /// The state checked against `scene`: its point count, closedness and
    /// triads; the fluid kept only when the scene's engine keeps a velocity
    /// on a grid of the same size and box.
    pub fn checked(mut self, scene: &ValidScene) -> Result<StartState, StartError> {
        let g = &scene.model.geometry;
        let m = self.positions.len();
        if m != g.points {
            return Err(self.refuse(format!(
                "the state has {m} points, the scene {} (rod.points); set rod.points = {m}",
                g.points
            )));
        }
        if self.triads.len() != m {
            return Err(self.refuse(format!(
                "the state has {} triads for {m} points",
                self.triads.len()
            )));
        }
        match self.closed {
            Some(c) if c != g.closed => {
                let word = |c: bool| if c { "closed" } else { "open" };
                return Err(self.refuse(format!(
                    "the state is of an {} rod, the scene's rod is {} (rod.closed = {})",
                    word(c),
                    word(g.closed),
                    g.closed
                )));
            }
            None if g.closed && m > 2 => {
                // A file that does not say: a closed rod's ends are a
                // segment apart.
                let ds = g.spacing();
                let gap = (self.positions[m - 1] - self.positions[0]).length();
                if gap > 3.0 * ds {
                    return Err(self.refuse(format!(
                        "the centerline does not close: its ends are {gap:.4} cm apart, a \
                         closed rod's segments {ds:.4} cm (rod.closed = true)"
                    )));
                }
            }
            _ => {}
        }
        if let Some(k) = self.positions.iter().position(|x| !x.is_finite()) {
            return Err(self.refuse(format!("point {k} is not finite")));
        }
        let mut worst = (0.0f64, 0usize);
        for (k, d) in self.triads.iter().enumerate() {
            let e = orthonormality(d);
            if e.is_nan() || e > ORTHONORMAL_TOLERANCE {
                return Err(self.refuse(format!(
                    "the triad of point {k} is not orthonormal (largest entry of DᵀD - I \
                     {e:.2e}; allowed {ORTHONORMAL_TOLERANCE:e})"
                )));
            }
            if d.determinant() < 0.0 {
                return Err(self.refuse(format!(
                    "the triad of point {k} is left-handed (D3 = -D1 × D2); triads are \
                     right-handed"
                )));
            }
            if e > worst.0 {
                worst = (e, k);
            }
        }
        if worst.0 > ROUND_OFF {
            for d in &mut self.triads {
                *d = orthonormalized(d);
            }
            self.notes.push(format!(
                "triads made orthonormal (they were off by up to {:.1e})",
                worst.0
            ));
        }
        if let Some(f) = &self.fluid {
            let grid = scene.model.fluid_cells();
            let side = scene.model.grid.side;
            let fits = scene.model.fluid_model.has_inertia()
                && f.grid == grid
                && f.side == side
                && f.point_velocity.len() == m
                && f.spin.len() == m;
            if !fits {
                self.notes.push(if scene.model.fluid_model.has_inertia() {
                    format!(
                        "fluid at rest: the checkpoint's grid is {}³ in a {} cm box, the scene's {grid}³ in {side} cm",
                        f.grid, f.side
                    )
                } else {
                    "fluid not taken: the scene's engine keeps no velocity".to_string()
                });
                self.fluid = None;
            }
        }
        Ok(self)
    }

    /// The frame picked from `frames` (`(step, time, index)` in step
    /// order), or why there is none.
    pub fn pick_frame(frames: &[(u64, f64)], pick: Pick, what: &str) -> Result<usize, String> {
        let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
            return Err(format!("it holds no {what}"));
        };
        let span = || {
            format!(
                "its {what} are at steps {} to {} (t = {} to {} s, {} of them)",
                first.0,
                last.0,
                first.1,
                last.1,
                frames.len()
            )
        };
        match pick {
            Pick::Last => Ok(frames.len() - 1),
            Pick::Step(n) => frames
                .iter()
                .position(|f| f.0 == n)
                .ok_or_else(|| format!("--step {n}: no frame of that step; {}", span())),
            Pick::Time(t) => {
                let slack = 1e-9 * last.1.abs().max(1.0);
                if !(t >= first.1 - slack && t <= last.1 + slack) {
                    return Err(format!("--time {t}: outside the file; {}", span()));
                }
                Ok(frames
                    .iter()
                    .enumerate()
                    .min_by(|a, b| (a.1 .1 - t).abs().total_cmp(&(b.1 .1 - t).abs()))
                    .map_or(0, |(i, _)| i))
            }
        }
    }

    /// The state as the facts of the new run say it: `FILE at step N (t = T s)`.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "{} at step {} (t = {:.6} s)",
            self.path.display(),
            self.step,
            self.time
        );
        if self.fluid.is_some() {
            s.push_str(" with its fluid");
        }
        for n in &self.notes {
            s.push_str("; ");
            s.push_str(n);
        }
        s
    }

    /// A model of `config` in this state at time zero: the rod's points and
    /// triads, and the fluid with the last point velocities when the state
    /// holds them ([`StartState::checked`] against the same scene first).
    pub fn model(&self, config: ModelConfig) -> Model {
        let rod = Rod {
            spacing: config.geometry.spacing(),
            closed: config.geometry.closed,
            positions: self.positions.clone(),
            triads: self.triads.clone(),
        };
        let mut model = Model::with_rod(config, rod);
        if let Some(f) = &self.fluid {
            let state = ModelState {
                time: 0.0,
                steps: 0,
                positions: self.positions.clone(),
                triads: self.triads.clone(),
                velocity: f.point_velocity.clone(),
                spin: f.spin.clone(),
                fluid: f.velocity.clone(),
                advection_history: None,
                end_work: 0.0,
            };
            // Sizes were checked by `checked`; a mismatch leaves the fluid at rest.
            let _ = model.restore(&state);
        }
        model
    }
}

/// The largest entry of `DᵀD - I`.
pub fn orthonormality(d: &DMat3) -> f64 {
    let e = d.transpose() * *d - DMat3::IDENTITY;
    e.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// The right-handed orthonormal frame nearest `d` by Gram-Schmidt: `D3`
/// normalised, `D1` made perpendicular to it, `D2 = D3 × D1`.
pub fn orthonormalized(d: &DMat3) -> DMat3 {
    let d3 = d.z_axis.normalize();
    let d1 = (d.x_axis - d.x_axis.dot(d3) * d3).normalize();
    DMat3::from_cols(d1, d3.cross(d1), d3)
}

/// The starting state of checkpoint `c` read from `path`: its rod, its
/// point velocities and its fluid (used only where the new scene's grid is
/// the same).
pub fn from_checkpoint(c: &Checkpoint, path: &Path, flag: &str) -> StartState {
    let source = Scene::from_toml(&c.header.scene_toml, &path.display().to_string())
        .and_then(|s| s.validate())
        .ok();
    let s = &c.state;
    let fluid = source
        .as_ref()
        .filter(|sc| sc.model.fluid_model.has_inertia() && c.header.grid > 0)
        .map(|sc| StartFluid {
            grid: c.header.grid,
            side: sc.model.grid.side,
            velocity: s.fluid.clone(),
            point_velocity: s.velocity.clone(),
            spin: s.spin.clone(),
        });
    StartState {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        step: c.header.steps,
        time: f64::from_bits(c.header.time_bits),
        positions: s.positions.clone(),
        triads: s.triads.clone(),
        closed: source.map(|sc| sc.model.geometry.closed),
        fluid,
        notes: Vec::new(),
    }
}

/// The columns a CSV start file needs (`time` is optional): the long form
/// of `ibrod export --fields positions,triads`.
pub const CSV_COLUMNS: [&str; 14] = [
    "step", "point", "x", "y", "z", "d1x", "d1y", "d1z", "d2x", "d2y", "d2z", "d3x", "d3y", "d3z",
];

/// The frame `pick` of a long-form CSV file (one line per step and point,
/// columns [`CSV_COLUMNS`] in any order, others ignored); with no pick the
/// file must hold one step.
pub fn read_csv(path: &Path, flag: &str, pick: Option<Pick>) -> Result<StartState, StartError> {
    let refuse = |reason: String| StartError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path)
        .map_err(|e| refuse(format!("cannot be read: {}", crate::output::plain(&e))))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(refuse(
            "is empty; it needs a header line and a line per point".into(),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| names.iter().position(|n| *n == name);
    let mut at = [0usize; 14];
    for (i, c) in CSV_COLUMNS.iter().enumerate() {
        at[i] = col(c).ok_or_else(|| {
            refuse(format!(
                "has no column `{c}`; a start file has the columns {} (as an export with \
                 --fields positions,triads writes them)",
                CSV_COLUMNS.join(",")
            ))
        })?;
    }
    let time_at = col("time");
    // (step, time, [(point, x, D)])
    let mut frames: Vec<CsvFrame> = Vec::new();
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let line_no = i + 1;
        let num = |j: usize| -> Result<f64, StartError> {
            let cell = cells.get(j).copied().unwrap_or("");
            cell.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    refuse(format!(
                        "line {line_no}: `{}` = `{cell}` is not a finite number",
                        names[j]
                    ))
                })
        };
        let whole = |j: usize| -> Result<u64, StartError> {
            let cell = cells.get(j).copied().unwrap_or("");
            cell.parse::<u64>().map_err(|_| {
                refuse(format!(
                    "line {line_no}: `{}` = `{cell}` is not a whole number",
                    names[j]
                ))
            })
        };
        let step = whole(at[0])?;
        let point = whole(at[1])? as usize;
        let v = |a: usize| -> Result<DVec3, StartError> {
            Ok(DVec3::new(num(at[a])?, num(at[a + 1])?, num(at[a + 2])?))
        };
        let x = v(2)?;
        let d = DMat3::from_cols(v(5)?, v(8)?, v(11)?);
        let time = match time_at {
            Some(j) => num(j)?,
            None => 0.0,
        };
        match frames.last_mut() {
            Some(f) if f.0 == step => f.2.push((point, x, d)),
            _ => {
                if frames.iter().any(|f| f.0 == step) {
                    return Err(refuse(format!(
                        "line {line_no}: the lines of step {step} are not together"
                    )));
                }
                frames.push((step, time, vec![(point, x, d)]));
            }
        }
    }
    if frames.is_empty() {
        return Err(refuse(
            "holds no point: a line per point follows the header".into(),
        ));
    }
    let index = match pick {
        Some(p) => {
            let mut order: Vec<(u64, f64)> = frames.iter().map(|f| (f.0, f.1)).collect();
            order.sort_by_key(|f| f.0);
            frames.sort_by_key(|f| f.0);
            StartState::pick_frame(&order, p, "steps").map_err(refuse)?
        }
        None if frames.len() > 1 => {
            return Err(refuse(format!(
                "holds {} steps ({} to {}); a start file holds one (export one with --step N)",
                frames.len(),
                frames.iter().map(|f| f.0).min().unwrap_or(0),
                frames.iter().map(|f| f.0).max().unwrap_or(0)
            )))
        }
        None => 0,
    };
    let (step, time, mut rows) = frames.swap_remove(index);
    rows.sort_by_key(|r| r.0);
    for (k, r) in rows.iter().enumerate() {
        if r.0 != k {
            return Err(refuse(format!(
                "step {step}: the points are not numbered 0 to {} once each (point {} {})",
                rows.len() - 1,
                if r.0 < k { r.0 } else { k },
                if r.0 < k { "twice" } else { "missing" }
            )));
        }
    }
    Ok(StartState {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        step,
        time,
        positions: rows.iter().map(|r| r.1).collect(),
        triads: rows.iter().map(|r| r.2).collect(),
        closed: None,
        fluid: None,
        notes: Vec::new(),
    })
}

/// The state of the scene's `rod.initial` file, checked against the scene,
/// if it names one.
pub fn initial_state(scene: &ValidScene) -> Result<Option<StartState>, StartError> {
    match &scene.initial {
        Some(p) => read_csv(p, "rod.initial", None)
            .and_then(|s| s.checked(scene))
            .map(Some),
        None => Ok(None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gram_schmidt_gives_a_right_handed_frame_near_the_given_one() {
        let q = glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        let exact = DMat3::from_quat(q);
        let mut off = exact;
        off.x_axis += DVec3::new(1e-7, -2e-7, 0.0);
        off.z_axis *= 1.0 + 3e-7;
        let fixed = orthonormalized(&off);
        assert!(orthonormality(&off) > 1e-7);
        assert!(orthonormality(&fixed) < 1e-15);
        assert!((fixed - exact)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-6));
        assert!(fixed.determinant() > 0.0);
    }

    #[test]
    fn a_frame_is_picked_by_step_time_or_last_and_a_missing_one_is_named() {
        let frames = [(0, 0.0), (10, 0.5), (20, 1.0)];
        assert_eq!(StartState::pick_frame(&frames, Pick::Last, "frames"), Ok(2));
        assert_eq!(
            StartState::pick_frame(&frames, Pick::Step(10), "frames"),
            Ok(1)
        );
        assert_eq!(
            StartState::pick_frame(&frames, Pick::Time(0.7), "frames"),
            Ok(1)
        );
        let e = StartState::pick_frame(&frames, Pick::Step(15), "frames").unwrap_err();
        assert!(
            e.contains("--step 15") && e.contains("steps 0 to 20"),
            "{e}"
        );
        assert!(StartState::pick_frame(&frames, Pick::Time(2.0), "frames").is_err());
        assert!(StartState::pick_frame(&[], Pick::Last, "frames").is_err());
    }
}

//! The clock, stop criteria, the non-finite guard and the recorders on their
//! schedules (docs/architecture.md, "Output on schedules"). Only this layer decides when output is due.

use crate::checkpoint::{self, Checkpoint, CheckpointHeader, RunProgress};
use crate::diagnostics::{
    self, shape_report, ContactSite, Diagnostics, HelixFit, Shape, ShapeReport,
};
use crate::error::{RecordError, SimError};
use crate::model::{Model, ModelConfig, Scheme};
use crate::record::{Energies, Frame, Recorder, RunEnd, RunInfo, Streams};
use crate::rod::Rod;
use crate::step_limit::{advective_time_step, stable_time_step, AUTO_SAFETY};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The reason [`RunSummary::stopped_early`] gives when the interrupt flag
/// (SIGINT, SIGTERM) stopped a run.
pub const INTERRUPTED: &str = "interrupted (SIGINT or SIGTERM)";

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TimeStep {
    /// A fixed step, s.
    Fixed(f64),
    /// `safety ×` the smaller of the elastic estimate and the advective limit,
    /// re-evaluated every step.
    Auto {
        /// Factor applied to the estimate.
        safety: f64,
    },
}

impl TimeStep {
    /// The automatic step with the default safety factor.
    pub fn auto() -> Self {
        TimeStep::Auto {
            safety: AUTO_SAFETY,
        }
    }
}

/// When the run stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopCriteria {
    /// Simulated end time, s.
    pub end_time: f64,
    /// Largest number of steps.
    pub max_steps: Option<u64>,
    /// Largest wall time.
    pub wall_time: Option<Duration>,
}

/// Guard thresholds for runaway states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guard {
    /// Stop when the total energy exceeds `factor × max(E(0), floor)`.
    pub energy_factor: f64,
    /// Energy floor, g cm²/s².
    pub energy_floor: f64,
}

impl Default for Guard {
    fn default() -> Self {
        Guard {
            energy_factor: 1e3,
            energy_floor: 1e-2,
        }
    }
}

/// Progress reported to an optional observer after every step.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Steps taken.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Target end time, s.
    pub end_time: f64,
    /// Total energy, g cm²/s².
    pub energy: f64,
    /// Current step, s.
    pub dt: f64,
}

/// When a run counts as at rest and ends before its end time (`time.settle`):
/// the elastic energy changed by less than `energy_change` of itself since
/// 0.9 t (the last tenth of the run), and no rod point moves faster than
/// `speed`. Checked every step once t ≥ 1 s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settle {
    /// Largest relative change of the elastic energy over the last tenth.
    pub energy_change: f64,
    /// Largest rod point speed, cm/s.
    pub speed: f64,
}

/// The reason [`RunSummary::stopped_early`] gives for a run that settled.
pub const SETTLED: &str = "settled (at rest)";

/// Where and how often a run writes its checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointPlan {
    /// The checkpoint file (replaced atomically each time).
    pub path: PathBuf,
    /// Wall-clock interval between checkpoints; `None`: only at the end.
    pub every: Option<Duration>,
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Energies of the final state.
    pub energies: Energies,
    /// Diagnostics of the final state (with writhe and contacts).
    pub diagnostics: Diagnostics,
    /// Shape class of the final state.
    pub shape: Shape,
    /// Contact sites of the final state.
    pub contacts: Vec<ContactSite>,
    /// Helix fit of the final state when it is a helix or ring.
    pub helix: Option<HelixFit>,
    /// Peak rod point speed over the run, cm/s.
    pub peak_speed: f64,
    /// Reynolds number `ρ U L / μ` from the peak speed and rod length.
    pub reynolds: f64,
    /// Smallest and largest step used, s.
    pub dt_range: (f64, f64),
    /// Peak bending energy and when it happened.
    pub peak_bend: (f64, f64),
    /// Extreme (largest magnitude) writhe over the geometry-cadence frames
    /// (every `every` steps, the first and the last).
    pub extreme_writhe: Option<f64>,
    /// Linking number `Lk = Tw + Wr` of the initial state (closed rods).
    pub initial_linking: Option<f64>,
    /// Why the run stopped early (wall time, interrupt), if it did.
    pub stopped_early: Option<String>,
    /// The step and time this run continued from, when it resumed a checkpoint.
    pub resumed_from: Option<(u64, f64)>,
    /// With a settle criterion: `Some(true)` if the run ended at rest (at
    /// [`RunSummary::time`]), `Some(false)` if it reached its end time first.
    pub settled: Option<bool>,
}

/// `, or --set time.scheme=euler (estimated stable step 1.5e0 s)` when the
/// other scheme's estimate for `cfg` is more than twice this one's (the
/// midpoint scheme at high viscosity, euler at low); empty otherwise.
pub fn other_scheme_hint(cfg: &ModelConfig) -> String {
    let this = stable_time_step(cfg);
    Scheme::ALL
        .into_iter()
        .filter(|s| *s != cfg.scheme)
        .map(|scheme| (scheme, stable_time_step(&ModelConfig { scheme, ..*cfg })))
        .filter(|(_, dt)| *dt > 2.0 * this)
        .map(|(scheme, dt)| {
            format!(
                ", or --set time.scheme={} (estimated stable step {dt:.3e} s)",
                scheme.name()
            )
        })
        .collect()
}

/// The clock, the stop criteria and the recording schedule around a [`Model`].
pub struct Simulation {
    /// The physics.
    pub model: Model,
    /// Time-step policy.
    pub time_step: TimeStep,
    /// Stop criteria.
    pub stop: StopCriteria,
    /// Geometry every this many steps (first and last always).
    pub every: u64,
    /// Streams the recorders want.
    pub streams: Streams,
    /// Guard thresholds.
    pub guard: Guard,
    /// Set from another thread (Ctrl-C) to stop after the current step.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Recorders are flushed at least this often (crash-safety bound).
    pub flush_interval: Duration,
    /// Writhe is tracked for the summary's extreme even if not recorded
    /// (like the topology stream, at the geometry cadence: steps that are
    /// multiples of `every`, the first and the last).
    pub track_writhe: bool,
    /// Checkpoints to write (at a wall-clock cadence and at the end).
    pub checkpoint: Option<CheckpointPlan>,
    /// End the run when the rod is at rest.
    pub settle: Option<Settle>,
    /// Checkpoints written by the last [`Simulation::run`].
    pub checkpoints_written: u64,
    /// Accumulated figures of the run this one continues (set by
    /// [`Simulation::resume`]).
    resumed: Option<RunProgress>,
    resumed_step: (u64, f64),
    previous: Rod,
}

impl Simulation {
    /// A simulation of `model` with a fixed time step and end time.
    pub fn new(model: Model, time_step: TimeStep, stop: StopCriteria) -> Self {
        let previous = model.rod().clone();
        Simulation {
            model,
            time_step,
            stop,
            every: 1,
            streams: Streams::default(),
            guard: Guard::default(),
            interrupt: None,
            flush_interval: Duration::from_secs(1),
            track_writhe: false,
            checkpoint: None,
            settle: None,
            checkpoints_written: 0,
            resumed: None,
            resumed_step: (0, 0.0),
            previous,
        }
    }

    /// A simulation that continues the run of `checkpoint`: `model` is built
    /// from the checkpoint's scene; its state and the run's accumulated
    /// figures are restored, so the steps that follow, and the summary, are
    /// those of a run that never stopped. Returns `None` when the
    /// checkpoint's sizes do not fit `model`.
    pub fn resume(
        mut model: Model,
        checkpoint: &Checkpoint,
        time_step: TimeStep,
        stop: StopCriteria,
    ) -> Option<Self> {
        if !model.restore(&checkpoint.state) {
            return None;
        }
        let mut sim = Simulation::new(model, time_step, stop);
        sim.resumed = Some(checkpoint.header.progress);
        sim.resumed_step = (checkpoint.header.steps, checkpoint.state.time);
        Some(sim)
    }

    fn write_checkpoint(&mut self, info: &RunInfo, progress: RunProgress) -> Result<(), SimError> {
        let Some(plan) = &self.checkpoint else {
            return Ok(());
        };
        let state = self.model.state();
        let c = Checkpoint {
            header: CheckpointHeader {
                ibrod_version: info.version.clone(),
                scene_toml: info.scene_toml.clone(),
                steps: state.steps,
                time_bits: state.time.to_bits(),
                grid: self.model.config().grid.n,
                points: state.positions.len(),
                time_step: self.time_step,
                progress: RunProgress {
                    dt_min: progress.dt_min.min(f64::MAX),
                    ..progress
                },
                advection_history_dt_bits: state
                    .advection_history
                    .as_ref()
                    .map(|(dt, _)| dt.to_bits()),
            },
            state,
        };
        checkpoint::write(&plan.path, &c)?;
        self.checkpoints_written += 1;
        Ok(())
    }

    fn energies(&self) -> Energies {
        Energies {
            elastic: self.model.elastic_energy(),
            kinetic: self.model.kinetic_energy(),
        }
    }

    fn diagnostics(&self, expensive: bool) -> Diagnostics {
        let m = &self.model;
        diagnostics::diagnostics(
            m.rod(),
            m.loads(),
            m.config().material.intrinsic.z,
            m.kernel().width,
            expensive,
        )
    }

    /// The largest rod point speed `max |U_k|` of the last step, cm/s.
    fn peak_point_speed(&self) -> f64 {
        self.model
            .point_velocities()
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max)
    }

    fn next_dt(&self) -> f64 {
        match self.time_step {
            TimeStep::Fixed(dt) => dt,
            TimeStep::Auto { safety } => {
                let cfg = self.model.config();
                let speed = self.peak_point_speed();
                safety * stable_time_step(cfg).min(advective_time_step(cfg.grid.h, speed))
            }
        }
    }

    /// Runs to the stop criteria, calling every recorder; `progress` (if any)
    /// is told after every step. Recorders are finished on every exit path.
    pub fn run(
        &mut self,
        info: &RunInfo,
        recorders: &mut [&mut dyn Recorder],
        mut progress: Option<&mut dyn FnMut(&Progress)>,
    ) -> Result<RunSummary, SimError> {
        let start = Instant::now();
        for r in recorders.iter_mut() {
            r.begin(info)?;
        }
        let result = self.run_loop(info, recorders, &mut progress, start);
        let end = match &result {
            Ok(s) => RunEnd {
                step: self.model.steps(),
                time: self.model.time(),
                error: s.stopped_early.clone(),
            },
            Err(e) => RunEnd {
                step: self.model.steps(),
                time: self.model.time(),
                error: Some(e.to_string()),
            },
        };
        let mut finish_error: Option<RecordError> = None;
        for r in recorders.iter_mut() {
            if let Err(e) = r.finish(&end) {
                finish_error.get_or_insert(e);
            }
        }
        match (result, finish_error) {
            (Err(e), _) => Err(e),
            (Ok(_), Some(e)) => Err(e.into()),
            (Ok(mut s), None) => {
                s.wall_seconds = start.elapsed().as_secs_f64();
                Ok(s)
            }
        }
    }

    /// Sends the current state to every recorder; `energies` are the
    /// current state's (computed once per step by the caller: the kinetic
    /// energy is a pass over the whole grid).
    fn emit(
        &self,
        recorders: &mut [&mut dyn Recorder],
        dt: f64,
        (scalars, geometry): (bool, bool),
        energies: Energies,
        diag: Diagnostics,
    ) -> Result<Energies, SimError> {
        let frame = Frame {
            step: self.model.steps(),
            time: self.model.time(),
            dt,
            rod: self.model.rod(),
            loads: self.model.loads(),
            energies,
            diagnostics: diag,
            scalars,
            geometry,
        };
        for r in recorders.iter_mut() {
            r.record(&frame)?;
        }
        Ok(energies)
    }

    fn run_loop(
        &mut self,
        info: &RunInfo,
        recorders: &mut [&mut dyn Recorder],
        progress: &mut Option<&mut dyn FnMut(&Progress)>,
        start: Instant,
    ) -> Result<RunSummary, SimError> {
        let topology = self.streams.topology || self.track_writhe;
        let diag0 = self.diagnostics(topology);
        let e0 = self.emit(
            recorders,
            0.0,
            (true, self.streams.geometry()),
            self.energies(),
            diag0,
        )?;
        let fresh = RunProgress {
            energy_cap: self.guard.energy_factor * e0.total().max(self.guard.energy_floor),
            peak_speed: 0.0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            peak_bend: e0.elastic.bend,
            peak_bend_time: 0.0,
            extreme_writhe: diag0.writhe,
        };
        let acc = self.resumed.unwrap_or(fresh);
        let energy_cap = acc.energy_cap;
        let mut last_flush = Instant::now();
        let mut last_checkpoint = Instant::now();
        let mut peak_speed: f64 = acc.peak_speed;
        let mut dt_range = (acc.dt_min, acc.dt_max);
        let mut peak_bend = (acc.peak_bend, acc.peak_bend_time);
        let mut extreme_writhe = acc.extreme_writhe;
        let mut stopped_early = None;
        self.checkpoints_written = 0;
        // (t, E_elastic) of every step, for the settle criterion.
        let mut history: Vec<(f64, f64)> = Vec::new();
        let mut settled = self.settle.map(|_| false);
        let progress_of = |peak_speed: f64,
                           dt_range: (f64, f64),
                           peak_bend: (f64, f64),
                           extreme_writhe: Option<f64>| RunProgress {
            energy_cap,
            peak_speed,
            dt_min: dt_range.0,
            dt_max: dt_range.1,
            peak_bend: peak_bend.0,
            peak_bend_time: peak_bend.1,
            extreme_writhe,
        };
        let mut last_geometry_step = 0;
        let end_time = self.stop.end_time;
        loop {
            let t = self.model.time();
            let steps = self.model.steps();
            if let Some(max) = self.stop.max_steps {
                if steps >= max {
                    break;
                }
            }
            let dt = self.next_dt();
            if t + 0.5 * dt > end_time {
                break;
            }
            if let Some(w) = self.stop.wall_time {
                if start.elapsed() >= w {
                    stopped_early = Some(format!(
                        "wall time limit of {:.1} s reached",
                        w.as_secs_f64()
                    ));
                    break;
                }
            }
            if self
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
            {
                stopped_early = Some(INTERRUPTED.to_string());
                break;
            }
            self.previous.clone_from(self.model.rod());
            // The step runs on a worker of the rayon pool (`scope` moves it
            // there when the caller is not one): its parallel passes then
            // start where they are called, instead of each waking a worker
            // and waiting for it (about twenty times a step). Where the
            // work runs changes no value.
            let model = &mut self.model;
            rayon::scope(|_| model.step(dt));
            dt_range = (dt_range.0.min(dt), dt_range.1.max(dt));
            let energies = self.energies();
            if let Some(what) = self.unstable(&energies, energy_cap) {
                // Keep the last good geometry in the recordings.
                if last_geometry_step != steps && self.streams.geometry() {
                    self.record_previous(recorders, steps, t)?;
                }
                let cfg = *self.model.config();
                let stable_dt = stable_time_step(&cfg);
                return Err(SimError::Unstable {
                    step: self.model.steps(),
                    time: self.model.time(),
                    what,
                    stable_dt,
                    suggested: stable_dt * AUTO_SAFETY,
                    scheme: cfg.scheme.name(),
                    hint: other_scheme_hint(&cfg),
                });
            }
            let steps = self.model.steps();
            let is_last = self.stop.max_steps.is_some_and(|m| steps >= m)
                || self.model.time() + 0.5 * self.next_dt() > end_time;
            // The O(M²) topology (exact writhe, contact sites) only at the
            // geometry cadence: every step it cost about 15 % of a 64³ step.
            // A closed rod's linking number Lk = Tw + Wr is reported every
            // step (the invariant is checked step by step), so its
            // writhe is needed every step.
            let frame_due = steps % self.every == 0 || is_last;
            let geometry = self.streams.geometry() && frame_due;
            let topology_due = frame_due || self.model.config().geometry.closed;
            let diag = self.diagnostics(topology && topology_due);
            self.emit(recorders, dt, (true, geometry), energies, diag)?;
            if geometry {
                last_geometry_step = steps;
            }
            peak_speed = peak_speed.max(self.peak_point_speed());
            if energies.elastic.bend > peak_bend.0 {
                peak_bend = (energies.elastic.bend, self.model.time());
            }
            if let Some(w) = diag.writhe {
                if extreme_writhe.is_none_or(|e: f64| w.abs() > e.abs()) {
                    extreme_writhe = Some(w);
                }
            }
            if let Some(every) = self.checkpoint.as_ref().and_then(|c| c.every) {
                if last_checkpoint.elapsed() >= every {
                    let p = progress_of(peak_speed, dt_range, peak_bend, extreme_writhe);
                    self.write_checkpoint(info, p)?;
                    last_checkpoint = Instant::now();
                }
            }
            if last_flush.elapsed() >= self.flush_interval {
                for r in recorders.iter_mut() {
                    r.flush()?;
                }
                last_flush = Instant::now();
            }
            if let Some(p) = progress.as_mut() {
                p(&Progress {
                    step: steps,
                    time: self.model.time(),
                    end_time,
                    energy: energies.total(),
                    dt,
                });
            }
            if let Some(settle) = self.settle {
                let now = self.model.time();
                let e = energies.elastic.total();
                history.push((now, e));
                if now >= 1.0 {
                    let i = history.partition_point(|(t, _)| *t < 0.9 * now);
                    let e_ref = history[i.min(history.len() - 1)].1;
                    if (e - e_ref).abs() <= settle.energy_change * e.abs()
                        && self.peak_point_speed() < settle.speed
                    {
                        settled = Some(true);
                        stopped_early = Some(SETTLED.to_string());
                        break;
                    }
                }
            }
        }
        let p = progress_of(peak_speed, dt_range, peak_bend, extreme_writhe);
        self.write_checkpoint(info, p)?;
        if self.streams.geometry() && last_geometry_step != self.model.steps() {
            self.emit(
                recorders,
                0.0,
                (false, true),
                self.energies(),
                Diagnostics::default(),
            )?;
        }
        let diag = self.diagnostics(true);
        let rod = self.model.rod();
        let ShapeReport {
            contacts,
            shape,
            helix,
            ..
        } = shape_report(
            &rod.positions,
            &self.model.loads().strains,
            rod.spacing,
            self.model.kernel().width,
            rod.closed,
        );
        let cfg = self.model.config();
        let reynolds = cfg.fluid.density * peak_speed * cfg.geometry.length / cfg.fluid.viscosity;
        Ok(RunSummary {
            steps: self.model.steps(),
            time: self.model.time(),
            wall_seconds: 0.0,
            energies: self.energies(),
            diagnostics: diag,
            shape,
            contacts,
            helix,
            peak_speed,
            reynolds,
            dt_range: if dt_range.1 > 0.0 {
                dt_range
            } else {
                (0.0, 0.0)
            },
            peak_bend,
            extreme_writhe,
            initial_linking: diag0.linking,
            stopped_early,
            settled,
            resumed_from: self.resumed.map(|_| self.resumed_step),
        })
    }

    fn unstable(&self, energies: &Energies, cap: f64) -> Option<String> {
        let total = energies.total();
        if !total.is_finite() || !self.model.rod().is_finite() {
            return Some("the state became non-finite".to_string());
        }
        if total > cap {
            return Some(format!(
                "the total energy grew to {total:.3e} (over {cap:.3e}, {}× its start)",
                self.guard.energy_factor
            ));
        }
        None
    }

    fn record_previous(
        &mut self,
        recorders: &mut [&mut dyn Recorder],
        step: u64,
        time: f64,
    ) -> Result<(), SimError> {
        let rod = &self.previous;
        let mut loads = crate::rod::RodLoads::for_rod(rod);
        loads.compute(rod, &self.model.config().material);
        let frame = Frame {
            step,
            time,
            dt: 0.0,
            rod,
            loads: &loads,
            energies: Energies::default(),
            diagnostics: Diagnostics::default(),
            scalars: false,
            geometry: true,
        };
        for r in recorders.iter_mut() {
            r.record(&frame)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn config(viscosity: f64, scheme: &str) -> ModelConfig {
        let mut s = Scene::load("loop").unwrap();
        s.set(&format!("fluid.viscosity={viscosity}")).unwrap();
        s.set(&format!("time.scheme={scheme}")).unwrap();
        s.validate().unwrap().model
    }

    #[test]
    fn the_guard_suggests_the_scheme_whose_limit_is_larger() {
        // μ = 100: the midpoint limit hardly grows with μ, euler's does.
        let hint = other_scheme_hint(&config(100.0, "midpoint"));
        assert!(hint.contains("--set time.scheme=euler"), "{hint}");
        assert!(other_scheme_hint(&config(100.0, "euler")).is_empty());
        // μ = 0.01: the midpoint scheme reaches further.
        let hint = other_scheme_hint(&config(0.01, "euler"));
        assert!(hint.contains("--set time.scheme=midpoint"), "{hint}");
        assert!(other_scheme_hint(&config(0.01, "midpoint")).is_empty());
        // The trapezoidal scheme's viscous limit is the shortest.
        let hint = other_scheme_hint(&config(100.0, "trapezoidal"));
        assert!(hint.contains("--set time.scheme=euler"), "{hint}");
        assert!(other_scheme_hint(&config(0.01, "trapezoidal")).is_empty());
    }
}

//! The clock, stop criteria, the non-finite guard and the recorders on their
//! schedules (docs/architecture.md, "Output on schedules"). Only this layer decides when output is due.

pub mod schedule;

pub use schedule::{Due, Schedule};

use crate::checkpoint::{self, Checkpoint, CheckpointHeader, RunPlan, RunProgress};
use crate::diagnostics::{
    self, shape_report, ContactSite, Diagnostics, HelixFit, Shape, ShapeReport,
};
use crate::error::{RecordError, SimError};
use crate::model::{Model, ModelConfig};
use crate::record::{Energies, Frame, Recorder, RunEnd, RunFacts, Streams};
use crate::rod::Rod;
use crate::settle::{carried_kinetic_energy, Sample, SettleReport, SettleRule, SettleState};
use crate::time_step::{
    linear_stable_step, other_scheme_hint, stable_time_step, StepPolicy, TimeStep, AUTO_SAFETY,
    LIMIT_SAFETY,
};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The reason [`RunSummary::stopped_early`] gives when the interrupt flag
/// (SIGINT, SIGTERM) stopped a run.
pub const INTERRUPTED: &str = "interrupted (SIGINT or SIGTERM)";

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

/// Guard thresholds for runaway states. No force drives the rod and the
/// viscous fluid only takes energy from it, so the total energy (elastic
/// and kinetic) can only fall: a total that grows is the scheme's
/// instability, caught either way it shows, a climb past a cap or a fast
/// rise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guard {
    /// Stop when the total energy exceeds `factor × max(E(0), floor)`.
    pub energy_factor: f64,
    /// Energy floor, g cm²/s².
    pub energy_floor: f64,
    /// Stop when the total energy rises by this factor within
    /// [`Guard::growth_steps`] steps (once it is above a hundredth of
    /// `max(E(0), floor)`, so that the rounding noise of a rod at rest
    /// does not count).
    pub growth_factor: f64,
    /// The steps over which a rise counts, at most [`GROWTH_WINDOW`].
    pub growth_steps: usize,
}

/// Why a run stops before its next step.
enum Stop {
    /// At its end time or step count: a normal end.
    Finished,
    /// Stopped early, for the reason given.
    Early(String),
}
/// The most steps [`Guard::growth_steps`] may span.
pub const GROWTH_WINDOW: usize = 8;

impl Default for Guard {
    fn default() -> Self {
        Guard {
            energy_factor: 1e3,
            energy_floor: 1e-2,
            growth_factor: 10.0,
            growth_steps: 5,
        }
    }
}

/// The total energies of the last few states (the guard's memory of a
/// fast rise), in a fixed array: a step allocates nothing.
#[derive(Clone, Copy, Debug)]
struct Recent {
    energies: [f64; GROWTH_WINDOW],
    len: usize,
    next: usize,
}

impl Recent {
    fn new() -> Self {
        Recent {
            energies: [0.0; GROWTH_WINDOW],
            len: 0,
            next: 0,
        }
    }

    /// Keeps `e`, forgetting the oldest beyond the last `span` energies.
    fn push(&mut self, e: f64, span: usize) {
        let span = span.clamp(1, GROWTH_WINDOW);
        self.energies[self.next % span] = e;
        self.next = (self.next + 1) % span;
        self.len = (self.len + 1).min(span);
    }

    /// The smallest kept energy and how many steps back it is, if any.
    fn lowest(&self, span: usize) -> Option<(f64, usize)> {
        let span = span.clamp(1, GROWTH_WINDOW);
        (0..self.len)
            .map(|back| {
                let i = (self.next + span - 1 - back) % span;
                (self.energies[i], back + 1)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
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
    /// The largest number of steps, if the run has one.
    pub max_steps: Option<u64>,
    /// The step and simulated time this run started at (where a resumed
    /// run resumed), s.
    pub start: (u64, f64),
    /// Wall time since this run started, s.
    pub wall_seconds: f64,
    /// The settle rule's forecast of when the run comes to rest, s
    /// ([`crate::settle::SettleReport::projected_rest`]), where it has one.
    pub projected_rest: Option<f64>,
}

/// The reason [`RunSummary::stopped_early`] gives for a run that settled.
pub const SETTLED: &str = "settled (at rest)";

/// Where and how often a run writes its checkpoint, and what a resumed run
/// needs to finish the run as it was asked.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointPlan {
    /// The checkpoint file (replaced atomically each time).
    pub path: PathBuf,
    /// When to write it while the run goes; it is also written at the end
    /// and when the run is stopped.
    pub schedule: Schedule,
    /// The recordings of the run, as first asked for (a resumed run writes
    /// its pieces beside them).
    pub outputs: Vec<PathBuf>,
    /// The run's summary file, rewritten by a resumed run.
    pub summary_json: Option<PathBuf>,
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
    /// Linking number `Lk = Tw + Wr` of the initial state (closed rods;
    /// an open rod with held or loaded ends: with the closure of
    /// [`crate::diagnostics::ends::closed_writhe`]).
    pub initial_linking: Option<f64>,
    /// Why the run stopped early (wall time, interrupt), if it did.
    pub stopped_early: Option<String>,
    /// The step and time this run continued from, when it resumed a checkpoint.
    pub resumed_from: Option<(u64, f64)>,
    /// With a settle criterion: `Some(true)` if the run ended at rest (at
    /// [`RunSummary::time`]), `Some(false)` if it reached its end time first.
    pub settled: Option<bool>,
    /// With a settle criterion: what the elastic energy and the writhe were
    /// doing at the last window boundary.
    pub settle_report: Option<SettleReport>,
}

/// When each output of a recorder runs. A recorder also gets the run's
/// first state and its last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordSchedules {
    /// Energies and diagnostics (`energy/*`, `diagnostics/*`, `time/step`).
    pub scalars: Schedule,
    /// The drawn rod: centerline, ribbon, triads (Rerun's geometry, with
    /// its per-segment strains; Foxglove's `/rod`). The O(M²) writhe and
    /// contact sites are evaluated on this schedule too (every scalar row
    /// for a closed rod, whose linking number is tracked step by step).
    pub drawing: Schedule,
    /// The full-precision state (MCAP's `/rod/state`; the geometry frames a
    /// [`crate::record::memory::MemoryRecorder`] keeps).
    pub state: Schedule,
}

impl Default for RecordSchedules {
    /// Scalars every step, the rod every 10 steps.
    fn default() -> Self {
        RecordSchedules {
            scalars: Schedule::EVERY_STEP,
            drawing: Schedule::Steps(10),
            state: Schedule::Steps(10),
        }
    }
}

/// The schedules of a run's outputs and callbacks other than recording.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedules {
    /// Recording, for every recorder [`Simulation::run`] is given.
    pub record: RecordSchedules,
    /// Recorders flush what they hold (the crash-safety bound).
    pub flush: Schedule,
    /// The progress callback.
    pub progress: Schedule,
}

impl Default for Schedules {
    fn default() -> Self {
        Schedules {
            record: RecordSchedules::default(),
            flush: Schedule::WallTime(Duration::from_secs(10)),
            progress: Schedule::EVERY_STEP,
        }
    }
}

/// A recorder and when its outputs run.
pub struct Output<'a> {
    /// The sink.
    pub recorder: &'a mut dyn Recorder,
    /// Its schedules.
    pub schedules: RecordSchedules,
}

/// An output's schedules with their state, and what it last wrote.
struct OutputDue {
    scalars: Due,
    drawing: Due,
    state: Due,
    last_drawing: Option<u64>,
    last_state: Option<u64>,
}

/// What one frame carries to one output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Parts {
    scalars: bool,
    drawing: bool,
    state: bool,
}

impl Parts {
    fn any(&self) -> bool {
        self.scalars || self.drawing || self.state
    }
}

/// The clock, the stop criteria and the output schedules around a [`Model`].
pub struct Simulation {
    /// The physics.
    pub model: Model,
    /// Time-step policy.
    pub time_step: TimeStep,
    /// Stop criteria.
    pub stop: StopCriteria,
    /// When outputs and callbacks run.
    pub schedules: Schedules,
    /// Streams the recorders want.
    pub streams: Streams,
    /// Guard thresholds.
    pub guard: Guard,
    /// Set from another thread to stop after the current step (the
    /// process's [`crate::interrupt`] request stops every run too).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Writhe is tracked for the summary's extreme even if not recorded (on
    /// the drawing schedule, like the topology stream).
    pub track_writhe: bool,
    /// Checkpoints to write (on their schedule, at the end and when stopped).
    pub checkpoint: Option<CheckpointPlan>,
    /// End the run when the rod is at rest (the rule of [`crate::settle`],
    /// tested at its window boundaries).
    pub settle: Option<SettleRule>,
    /// Checkpoints written by the last [`Simulation::run`].
    pub checkpoints_written: u64,
    /// Accumulated figures of the run this one continues (set by
    /// [`Simulation::resume`]).
    resumed: Option<RunProgress>,
    resumed_step: (u64, f64),
    previous: Rod,
    /// The automatic step's estimator and state (a checkpoint holds it).
    policy: StepPolicy,
}

/// The figures a run accumulates for its summary as it goes.
struct Tally {
    progress: RunProgress,
}

impl Tally {
    fn add_step(&mut self, dt: f64, speed: f64, energies: &Energies, time: f64) {
        let p = &mut self.progress;
        p.dt_min = p.dt_min.min(dt);
        p.dt_max = p.dt_max.max(dt);
        p.peak_speed = p.peak_speed.max(speed);
        if energies.elastic.bend > p.peak_bend {
            p.peak_bend = energies.elastic.bend;
            p.peak_bend_time = time;
        }
    }

    fn add_writhe(&mut self, writhe: Option<f64>) {
        if let Some(w) = writhe {
            let e = &mut self.progress.extreme_writhe;
            if e.is_none_or(|e: f64| w.abs() > e.abs()) {
                *e = Some(w);
            }
        }
    }
}

impl Simulation {
    /// A simulation of `model` with a time-step policy and stop criteria,
    /// every output on its default schedule.
    pub fn new(model: Model, time_step: TimeStep, stop: StopCriteria) -> Self {
        let previous = model.rod().clone();
        Simulation {
            model,
            time_step,
            stop,
            schedules: Schedules::default(),
            streams: Streams::default(),
            guard: Guard::default(),
            interrupt: None,
            track_writhe: false,
            checkpoint: None,
            settle: None,
            checkpoints_written: 0,
            resumed: None,
            resumed_step: (0, 0.0),
            previous,
            policy: StepPolicy::default(),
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
        sim.resumed = Some(checkpoint.header.progress.clone());
        sim.resumed_step = (checkpoint.header.steps, checkpoint.state.time);
        sim.policy = StepPolicy::resume(checkpoint.header.step_estimate.clone());
        Some(sim)
    }

    fn write_checkpoint(
        &mut self,
        info: &RunFacts,
        progress: &RunProgress,
    ) -> Result<(), SimError> {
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
                grid: self.model.config().fluid_cells(),
                points: state.positions.len(),
                time_step: self.time_step,
                progress: RunProgress {
                    dt_min: progress.dt_min.min(f64::MAX),
                    ..progress.clone()
                },
                plan: Some(RunPlan {
                    end_time: self.stop.end_time,
                    max_steps: self.stop.max_steps,
                    outputs: plan.outputs.clone(),
                    summary_json: plan.summary_json.clone(),
                }),
                advection_history_dt_bits: state
                    .advection_history
                    .as_ref()
                    .map(|(dt, _)| dt.to_bits()),
                step_estimate: self.policy.estimate().cloned(),
                end_work_bits: (state.end_work != 0.0).then(|| state.end_work.to_bits()),
            },
            state,
        };
        checkpoint::write(&plan.path, &c)?;
        self.checkpoints_written += 1;
        Ok(())
    }

    /// What the settle rule samples of the current state, with the
    /// energies `energies` and the writhe `writhe` (the kinetic energy of
    /// the fluid the rod carries in creeping flow, which has no fluid).
    fn settle_sample(&self, energies: &Energies, writhe: f64) -> Sample<'_> {
        let m = &self.model;
        Sample {
            elastic: energies.elastic.total(),
            writhe,
            points: &m.rod().positions,
            kinetic: energies.kinetic.unwrap_or_else(|| {
                carried_kinetic_energy(
                    m.config().fluid.density,
                    m.kernel().width,
                    m.rod().spacing,
                    m.point_velocities(),
                )
            }),
        }
    }

    fn energies(&self) -> Energies {
        Energies {
            elastic: self.model.elastic_energy(),
            kinetic: self.model.kinetic_energy(),
        }
    }

    fn diagnostics(&self, expensive: bool) -> Diagnostics {
        let m = &self.model;
        let mut d = diagnostics::diagnostics(
            m.rod(),
            m.loads(),
            m.config().material.intrinsic.z,
            m.kernel().width,
            expensive,
        );
        d.ends = m.end_loads().map(|loads| {
            diagnostics::end_diagnostics(
                m.rod(),
                m.end_tethers(),
                &loads,
                m.end_work(),
                m.time(),
                expensive,
            )
        });
        d
    }

    /// The largest rod point speed `max |U_k|` of the last step, cm/s.
    fn peak_point_speed(&self) -> f64 {
        self.model
            .point_velocities()
            .iter()
            .map(|v| v.length())
            .fold(0.0, f64::max)
    }

    fn next_dt(&mut self) -> f64 {
        self.policy.next(&self.time_step, &self.model)
    }

    /// Runs to the stop criteria with every recorder on
    /// [`Schedules::record`]; `progress` (if any) is told on
    /// [`Schedules::progress`]. Recorders are finished on every exit path.
    pub fn run(
        &mut self,
        info: &RunFacts,
        recorders: &mut [&mut dyn Recorder],
        progress: Option<&mut dyn FnMut(&Progress)>,
    ) -> Result<RunSummary, SimError> {
        let schedules = self.schedules.record;
        let mut outputs: Vec<Output> = recorders
            .iter_mut()
            .map(|r| Output {
                recorder: &mut **r,
                schedules,
            })
            .collect();
        self.run_outputs(info, &mut outputs, progress)
    }

    /// [`Simulation::run`] with a schedule of its own for each recorder.
    pub fn run_outputs(
        &mut self,
        info: &RunFacts,
        outputs: &mut [Output],
        mut progress: Option<&mut dyn FnMut(&Progress)>,
    ) -> Result<RunSummary, SimError> {
        let start = Instant::now();
        for o in outputs.iter_mut() {
            o.recorder.begin(info)?;
        }
        let result = self.run_loop(info, outputs, &mut progress, start);
        let end = RunEnd {
            step: self.model.steps(),
            time: self.model.time(),
            error: match &result {
                Ok(s) => s.stopped_early.clone(),
                Err(e) => Some(e.to_string()),
            },
        };
        let mut finish_error: Option<RecordError> = None;
        for o in outputs.iter_mut() {
            if let Err(e) = o.recorder.finish(&end) {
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

    /// Sends the current state to each output with the parts `parts[i]`
    /// says it is due (outputs with nothing due get no call).
    fn emit(
        &self,
        outputs: &mut [Output],
        dues: &mut [OutputDue],
        parts: &[Parts],
        dt: f64,
        energies: Energies,
        diag: Diagnostics,
    ) -> Result<(), SimError> {
        let step = self.model.steps();
        for ((o, d), p) in outputs.iter_mut().zip(dues.iter_mut()).zip(parts) {
            if !p.any() {
                continue;
            }
            let frame = Frame {
                step,
                time: self.model.time(),
                dt,
                rod: self.model.rod(),
                loads: self.model.loads(),
                energies,
                diagnostics: diag,
                scalars: p.scalars,
                drawing: p.drawing,
                state: p.state,
            };
            o.recorder.record(&frame)?;
            if p.drawing {
                d.last_drawing = Some(step);
            }
            if p.state {
                d.last_state = Some(step);
            }
        }
        Ok(())
    }

    /// Why the run stops before taking a step of `dt` from the current
    /// state, if it does (`None`: it goes on).
    fn stop_reason(&self, dt: f64, start: Instant) -> Option<Stop> {
        if self
            .stop
            .max_steps
            .is_some_and(|max| self.model.steps() >= max)
        {
            return Some(Stop::Finished);
        }
        if self.model.time() + 0.5 * dt > self.stop.end_time {
            return Some(Stop::Finished);
        }
        if let Some(w) = self.stop.wall_time {
            if start.elapsed() >= w {
                return Some(Stop::Early(format!(
                    "wall time limit of {:.1} s reached",
                    w.as_secs_f64()
                )));
            }
        }
        if crate::interrupt::requested()
            || self
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            return Some(Stop::Early(INTERRUPTED.to_string()));
        }
        None
    }

    fn run_loop(
        &mut self,
        info: &RunFacts,
        outputs: &mut [Output],
        progress: &mut Option<&mut dyn FnMut(&Progress)>,
        start: Instant,
    ) -> Result<RunSummary, SimError> {
        let topology = self.streams.topology || self.track_writhe;
        let geometry = self.streams.geometry();
        let closed = self.model.config().geometry.closed;
        let (t0, now) = (self.model.time(), Instant::now());
        let first_step = self.model.steps();
        let mut dues: Vec<OutputDue> = outputs
            .iter()
            .map(|o| OutputDue {
                scalars: Due::new(o.schedules.scalars, t0, now),
                drawing: Due::new(o.schedules.drawing, t0, now),
                state: Due::new(o.schedules.state, t0, now),
                last_drawing: None,
                last_state: None,
            })
            .collect();
        let mut topology_due = Due::new(self.schedules.record.drawing, t0, now);
        let mut flush_due = Due::new(self.schedules.flush, t0, now);
        let mut progress_due = Due::new(self.schedules.progress, t0, now);
        let mut checkpoint_due = Due::new(
            self.checkpoint
                .as_ref()
                .map_or(Schedule::Never, |c| c.schedule),
            t0,
            now,
        );
        // The first state, to every output; a resumed run's earlier piece
        // holds the frames of its schedules up to the checkpoint, so a
        // resumed run draws its first state only where a schedule puts a
        // frame (the pieces then join into the unbroken run's frames).
        let diag0 = self.diagnostics(topology);
        let e0 = self.energies();
        let step0 = self.model.steps();
        let resumed = self.resumed.is_some();
        let firsts: Vec<Parts> = dues
            .iter()
            .map(|d| Parts {
                scalars: true,
                drawing: geometry && (!resumed || d.drawing.holds(step0, t0)),
                state: geometry && (!resumed || d.state.holds(step0, t0)),
            })
            .collect();
        self.emit(outputs, &mut dues, &firsts, 0.0, e0, diag0)?;
        let fresh = RunProgress {
            energy_cap: self.guard.energy_factor * e0.total().max(self.guard.energy_floor),
            peak_speed: 0.0,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            peak_bend: e0.elastic.bend,
            peak_bend_time: 0.0,
            extreme_writhe: diag0.writhe,
            settle: None,
        };
        let mut tally = Tally {
            progress: self.resumed.clone().unwrap_or(fresh),
        };
        let energy_cap = tally.progress.energy_cap;
        let mut recent = Recent::new();
        recent.push(self.guarded(&e0), self.guard.growth_steps);
        self.checkpoints_written = 0;
        if let Some(rule) = self.settle {
            let points = &self.model.rod().positions;
            if !tally
                .progress
                .settle
                .as_ref()
                .is_some_and(|s| s.carries(points))
            {
                let wr = diagnostics::rod_writhe(self.model.rod());
                let length = self.model.config().geometry.length;
                let start = SettleState::start_at(&rule, t0, &self.settle_sample(&e0, wr), length);
                tally.progress.settle = Some(start);
            }
        }
        let mut settled = self.settle.map(|_| false);
        let mut parts = vec![Parts::default(); outputs.len()];
        let stopped_early = loop {
            let (t, steps) = (self.model.time(), self.model.steps());
            let dt = self.next_dt();
            match self.stop_reason(dt, start) {
                Some(Stop::Finished) => break None,
                Some(Stop::Early(why)) => break Some(why),
                None => {}
            }
            self.previous.clone_from(self.model.rod());
            // The step runs on a worker of the rayon pool (`scope` moves it
            // there when the caller is not one): its parallel passes then
            // start where they are called, instead of each waking a worker
            // and waiting for it (about twenty times a step). Where the
            // work runs changes no value.
            let model = &mut self.model;
            rayon::scope(|_| model.step(dt));
            let energies = self.energies();
            self.policy.observe(self.guarded(&energies));
            let unstable = self.unstable(&energies, energy_cap, &recent);
            recent.push(self.guarded(&energies), self.guard.growth_steps);
            if let Some(what) = unstable {
                // Keep the last good geometry in the recordings.
                if geometry {
                    self.record_previous(outputs, &dues, steps, t)?;
                }
                let cfg = *self.model.config();
                // The estimate the run stepped with: the linear one for
                // "limit" (its last evaluation), else the fitted one.
                let (stable_dt, safety, estimate): (f64, f64, fn(&ModelConfig) -> f64) =
                    match (self.time_step, self.policy.estimate()) {
                        (TimeStep::Limit { .. }, Some(e)) => {
                            (e.stable(), LIMIT_SAFETY, linear_stable_step)
                        }
                        _ => (stable_time_step(&cfg), AUTO_SAFETY, stable_time_step),
                    };
                return Err(SimError::Unstable {
                    step: self.model.steps(),
                    time: self.model.time(),
                    what,
                    stable_dt,
                    suggested: stable_dt * safety,
                    scheme: cfg.scheme.name(),
                    hint: other_scheme_hint(&cfg, stable_dt, estimate),
                    auto: self.time_step.is_automatic(),
                });
            }
            let (time, steps, now) = (self.model.time(), self.model.steps(), Instant::now());
            let is_last = self.stop.max_steps.is_some_and(|m| steps >= m)
                || time + 0.5 * self.next_dt() > self.stop.end_time;
            for (p, d) in parts.iter_mut().zip(dues.iter_mut()) {
                *p = Parts {
                    scalars: d.scalars.check(steps, time, now) || is_last,
                    drawing: (d.drawing.check(steps, time, now) || is_last) && geometry,
                    state: (d.state.check(steps, time, now) || is_last) && geometry,
                };
            }
            // The O(M²) topology (exact writhe, contact sites) only on its
            // schedule: every step it cost about 15 % of a 64³ step. A closed
            // rod's linking number Lk = Tw + Wr is reported with every
            // scalar row (the invariant is checked step by step), so its
            // writhe is needed then.
            let topology_now = topology_due.check(steps, time, now) || is_last || closed;
            let want_scalars = parts.iter().any(|p| p.scalars);
            let diag = if want_scalars || (topology && topology_now) {
                self.diagnostics(topology && topology_now)
            } else {
                Diagnostics::default()
            };
            self.emit(outputs, &mut dues, &parts, dt, energies, diag)?;
            tally.add_step(dt, self.peak_point_speed(), &energies, time);
            tally.add_writhe(diag.writhe);
            // The settle rule samples before a checkpoint is written, so
            // that a run resumed from it goes on from the same state.
            let mut at_rest = false;
            if let (Some(rule), Some(state)) = (self.settle, tally.progress.settle.as_mut()) {
                if state.due(&rule, time) {
                    // The exact writhe, O(M²), once a window.
                    let wr = diagnostics::rod_writhe(self.model.rod());
                    at_rest = state.observe(&rule, &self.settle_sample(&energies, wr));
                }
            }
            if checkpoint_due.check(steps, time, now) {
                // The recordings first: on disk they then hold every step
                // the checkpoint holds, and the pieces of a killed run that
                // was resumed from it join without a gap.
                for o in outputs.iter_mut() {
                    o.recorder.flush()?;
                }
                self.write_checkpoint(info, &tally.progress)?;
            }
            if flush_due.check(steps, time, now) {
                for o in outputs.iter_mut() {
                    o.recorder.flush()?;
                }
            }
            if let Some(p) = progress.as_mut() {
                if progress_due.check(steps, time, now) || is_last {
                    let settle = self.settle.zip(tally.progress.settle.as_ref());
                    p(&Progress {
                        step: steps,
                        time,
                        end_time: self.stop.end_time,
                        energy: energies.total(),
                        dt,
                        max_steps: self.stop.max_steps,
                        start: (first_step, t0),
                        wall_seconds: now.duration_since(start).as_secs_f64(),
                        projected_rest: settle.and_then(|(r, s)| s.report(&r).projected_rest),
                    });
                }
            }
            if at_rest {
                settled = Some(true);
                break Some(SETTLED.to_string());
            }
        };
        self.write_checkpoint(info, &tally.progress)?;
        // The last state, drawn, where a run stopped early left it undrawn.
        if geometry {
            let steps = self.model.steps();
            let last: Vec<Parts> = dues
                .iter()
                .map(|d| Parts {
                    scalars: false,
                    drawing: d.last_drawing != Some(steps),
                    state: d.last_state != Some(steps),
                })
                .collect();
            self.emit(
                outputs,
                &mut dues,
                &last,
                0.0,
                self.energies(),
                Diagnostics::default(),
            )?;
        }
        let initial_linking = diag0.linking.or(diag0.ends.and_then(|e| e.linking));
        Ok(self.summary(initial_linking, &tally.progress, stopped_early, settled))
    }

    /// The summary of the state reached, with the run's accumulated figures.
    fn summary(
        &self,
        initial_linking: Option<f64>,
        acc: &RunProgress,
        stopped_early: Option<String>,
        settled: Option<bool>,
    ) -> RunSummary {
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
        let reynolds =
            cfg.fluid.density * acc.peak_speed * cfg.geometry.length / cfg.fluid.viscosity;
        RunSummary {
            steps: self.model.steps(),
            time: self.model.time(),
            wall_seconds: 0.0,
            energies: self.energies(),
            diagnostics: diag,
            shape,
            contacts,
            helix,
            peak_speed: acc.peak_speed,
            reynolds,
            dt_range: if acc.dt_max > 0.0 {
                (acc.dt_min, acc.dt_max)
            } else {
                (0.0, 0.0)
            },
            peak_bend: (acc.peak_bend, acc.peak_bend_time),
            extreme_writhe: acc.extreme_writhe,
            initial_linking,
            stopped_early,
            settled,
            settle_report: match (self.settle, &acc.settle) {
                (Some(rule), Some(state)) => Some(state.report(&rule)),
                _ => None,
            },
            resumed_from: self.resumed.as_ref().map(|_| self.resumed_step),
        }
    }

    /// What the guard watches: the total energy less the work the end
    /// loads and moving tethers have done (`E - W`, which only falls in a
    /// viscous fluid but for the tethers' springs; `E` for a free rod).
    fn guarded(&self, energies: &Energies) -> f64 {
        energies.total() - self.model.end_work()
    }

    fn unstable(&self, energies: &Energies, cap: f64, recent: &Recent) -> Option<String> {
        let g = &self.guard;
        let total = self.guarded(energies);
        if !total.is_finite() || !self.model.rod().is_finite() {
            return Some("the state became non-finite".to_string());
        }
        if total > cap {
            let what = if self.model.end_work() == 0.0 {
                "the total energy"
            } else {
                "the total energy less the loads' work"
            };
            return Some(format!(
                "{what} grew to {total:.3e} (over {cap:.3e}, {}× its start)",
                g.energy_factor
            ));
        }
        // The cap is `factor × max(E(0), floor)`, which a resumed run keeps.
        let significant = 1e-2 * cap / g.energy_factor;
        if let Some((low, back)) = recent.lowest(g.growth_steps) {
            if total > significant && total > g.growth_factor * low.max(0.0) {
                return Some(format!(
                    "the total energy rose {:.0}× in {back} step{} (from {low:.3e} to {total:.3e}; a rod in a viscous fluid only loses energy)",
                    total / low,
                    if back == 1 { "" } else { "s" }
                ));
            }
        }
        None
    }

    /// The last good state (before the step the guard refused), drawn for
    /// each output that did not draw it already.
    fn record_previous(
        &self,
        outputs: &mut [Output],
        dues: &[OutputDue],
        step: u64,
        time: f64,
    ) -> Result<(), SimError> {
        let rod = &self.previous;
        let mut loads = crate::rod::RodLoads::for_rod(rod);
        loads.compute(rod, &self.model.config().material);
        for (o, d) in outputs.iter_mut().zip(dues) {
            let parts = Parts {
                scalars: false,
                drawing: d.last_drawing != Some(step),
                state: d.last_state != Some(step),
            };
            if !parts.any() {
                continue;
            }
            let frame = Frame {
                step,
                time,
                dt: 0.0,
                rod,
                loads: &loads,
                energies: Energies::default(),
                diagnostics: Diagnostics::default(),
                scalars: false,
                drawing: parts.drawing,
                state: parts.state,
            };
            o.recorder.record(&frame)?;
        }
        Ok(())
    }
}

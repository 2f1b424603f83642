//! Running one scene: the driver behind `ibrod run` and behind every run a
//! study makes. It builds the [`Simulation`] of a validated scene with its
//! recorders, resumes checkpoints, halves the step of a run the guard
//! stopped, and writes the summary every run reports.

use crate::checkpoint::Checkpoint;
use crate::diagnostics::ContactSite;
use crate::error::{CheckpointError, SimError, StartError};
use crate::model::Model;
use crate::record::live::LiveLink;
use crate::record::schema::{EnergyMap, HelixRecord};
use crate::record::{open_live_recorder, open_recorder, Recorder};
use crate::scene::Scene;
use crate::scene::ValidScene;
use crate::simulation::{CheckpointPlan, Progress, RunSummary, Schedule, Simulation, StopCriteria};
use crate::start::StartState;
use crate::time_step::TimeStep;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// How to run a validated scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Override of the end time, s.
    pub until: Option<f64>,
    /// Largest number of steps.
    pub steps: Option<u64>,
    /// Recording files (empty: none).
    pub outputs: Vec<PathBuf>,
    /// Ctrl-C flag.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Wall-time limit, s.
    pub wall_time: Option<f64>,
    /// Checkpoints to write.
    pub checkpoint: Option<CheckpointPlan>,
    /// The checkpoint this run continues from (its scene must be `scene`:
    /// see [`resumed_scene`]).
    pub resume: Option<Checkpoint>,
    /// A live stream to a viewer, beside the files (its recorder never
    /// stops the run).
    pub live: Option<LiveLink>,
    /// The state a new run starts from instead of the scene's own start
    /// (checked against `scene` by [`StartState::checked`]); without it, the
    /// scene's `rod.initial` file when it names one. A resume ignores it.
    pub start: Option<StartState>,
}

/// The state a run of `scene` with `opts` starts from, when not the scene's
/// own: `opts.start`, else the scene's `rod.initial` file; none for a resume.
pub fn start_state(
    scene: &ValidScene,
    opts: &RunOptions,
) -> Result<Option<StartState>, StartError> {
    match (&opts.resume, &opts.start) {
        (Some(_), _) => Ok(None),
        (None, Some(s)) => Ok(Some(s.clone())),
        (None, None) => crate::start::initial_state(scene),
    }
}

/// The scene of a checkpoint, as the run that wrote it used it (its resolved
/// TOML, and the time-step policy the run had, which a study may have
/// halved).
pub fn resumed_scene(
    c: &Checkpoint,
    path: &std::path::Path,
) -> Result<ValidScene, CheckpointError> {
    let invalid = |reason: String| CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let mut scene = Scene::from_toml(&c.header.scene_toml, &path.display().to_string())
        .and_then(|s| s.validate())
        .map_err(|e| invalid(format!("its scene no longer validates: {e}")))?;
    let grid = scene.model.fluid_cells();
    if grid != c.header.grid || scene.model.geometry.points != c.header.points {
        return Err(invalid(format!(
            "its scene has grid {grid} and {} points, its state grid {} and {} points",
            scene.model.geometry.points, c.header.grid, c.header.points
        )));
    }
    let m = &scene.model;
    let needs_history =
        m.scheme == crate::model::Scheme::Trapezoidal && m.fluid.advection && c.header.steps > 0;
    if needs_history && c.state.advection_history.is_none() {
        return Err(invalid(
            "it holds no advection history, which the trapezoidal scheme needs to continue \
             (a checkpoint of format version 1, or written by another scheme)"
                .into(),
        ));
    }
    scene.time_step = c.header.time_step;
    Ok(scene)
}

/// How a resumed run goes on where the command line does not say: to the
/// end time and step count of the run that wrote the checkpoint, writing
/// its recordings as pieces beside that run's (`part.mcap` →
/// `part-from-80.mcap`), so the resume command alone finishes the run as it
/// was asked.
#[derive(Clone, Debug, PartialEq)]
pub struct Resumption {
    /// End time, s.
    pub until: f64,
    /// Largest number of steps (a total count), if any.
    pub steps: Option<u64>,
    /// The recordings this piece writes.
    pub outputs: Vec<PathBuf>,
    /// The run's recordings as first asked for (kept in the next checkpoint).
    pub base_outputs: Vec<PathBuf>,
    /// The run's summary file, which the resumed run rewrites (unless the
    /// command line names another).
    pub summary_json: Option<PathBuf>,
    /// The recordings that hold the run up to the checkpoint (its first
    /// pieces, and those of earlier resumes): no output of the resumed
    /// run may be one of them.
    pub earlier_pieces: Vec<PathBuf>,
}

/// The [`Resumption`] of checkpoint `c` of `scene`, with what the command
/// line gave (`until`, `steps`, `out`) taking precedence.
pub fn resumption(
    c: &Checkpoint,
    scene: &ValidScene,
    until: Option<f64>,
    steps: Option<u64>,
    out: &[PathBuf],
) -> Resumption {
    let plan = c.header.plan.as_ref();
    let base_outputs = if !out.is_empty() {
        out.to_vec()
    } else {
        plan.map_or_else(|| scene.outputs.clone(), |p| p.outputs.clone())
    };
    let outputs = if !out.is_empty() {
        out.to_vec()
    } else {
        base_outputs
            .iter()
            .map(|p| crate::record::piece_name(p, c.header.steps))
            .collect()
    };
    let first_pieces = plan.map_or_else(|| scene.outputs.clone(), |p| p.outputs.clone());
    Resumption {
        until: until.or(plan.map(|p| p.end_time)).unwrap_or(scene.end_time),
        steps: steps.or(plan.and_then(|p| p.max_steps)),
        outputs,
        base_outputs,
        summary_json: plan.and_then(|p| p.summary_json.clone()),
        earlier_pieces: first_pieces
            .iter()
            .flat_map(|p| crate::record::pieces_before(p, c.header.steps))
            .collect(),
    }
}

/// Refuses an output of a resumed run (named by `flag`) that is one of the
/// recordings holding the run up to its checkpoint
/// ([`Resumption::earlier_pieces`]): writing it would lose those steps.
pub fn check_not_an_earlier_piece(
    flag: &str,
    path: &std::path::Path,
    r: &Resumption,
    step: u64,
) -> Result<(), crate::output::OutputError> {
    let id = crate::output::identity(path);
    match r
        .earlier_pieces
        .iter()
        .find(|p| crate::output::identity(p) == id)
    {
        Some(piece) => Err(crate::output::OutputError {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            reason: format!(
                "is {}, a recording of this run before step {step}, where the resume starts; \
                 a resumed run writes a new piece (by default {})",
                piece.display(),
                crate::record::piece_name(
                    r.base_outputs.first().map_or(path, |p| p.as_path()),
                    step
                )
                .display()
            ),
        }),
        None => Ok(()),
    }
}

/// Why a run of `scene` cannot end at `end` seconds, if it cannot: a run
/// takes whole steps, so an end time shorter than one fixed step would end
/// after no step, or after one step past it (the auto step adapts).
pub fn end_time_fault(scene: &ValidScene, end: f64) -> Option<String> {
    match scene.time_step {
        TimeStep::Fixed(dt) if end < dt => Some(format!(
            "is shorter than one step (time.step = {dt} s); give a longer time or a smaller time.step"
        )),
        _ => None,
    }
}

/// A simulation of `scene` ready to run.
pub fn simulation(scene: &ValidScene, opts: &RunOptions) -> Result<Simulation, SimError> {
    let start = start_state(scene, opts)?;
    simulation_from(scene, opts, start.as_ref())
}

/// [`simulation`] from the state [`start_state`] gave.
fn simulation_from(
    scene: &ValidScene,
    opts: &RunOptions,
    start: Option<&StartState>,
) -> Result<Simulation, SimError> {
    let stop = StopCriteria {
        end_time: opts.until.unwrap_or(scene.end_time),
        max_steps: opts.steps,
        wall_time: opts.wall_time.map(std::time::Duration::from_secs_f64),
    };
    let model = match start {
        Some(s) => s.model(scene.model),
        None => Model::new(scene.model),
    };
    let mut sim = match &opts.resume {
        // Sizes were checked against the scene by `resumed_scene`.
        Some(c) => Simulation::resume(model, c, scene.time_step, stop).ok_or_else(|| {
            CheckpointError::Invalid {
                path: "(resume)".into(),
                reason: format!(
                    "its state does not fit the scene (grid {}, {} points)",
                    scene.model.fluid_cells(),
                    scene.model.geometry.points
                ),
            }
        })?,
        None => Simulation::new(model, scene.time_step, stop),
    };
    sim.checkpoint = opts.checkpoint.clone();
    sim.settle = scene.settle;
    sim.schedules = scene.schedules;
    sim.streams = scene.streams;
    sim.interrupt = opts.interrupt.clone();
    sim.track_writhe = true;
    Ok(sim)
}

/// Runs `scene` with recorders for `opts.outputs` (and `opts.live`); returns the summary and
/// the files written with their sizes in bytes. With no outputs, no
/// geometry or topology stream is computed except for the final summary.
pub fn run_scene(
    scene: &ValidScene,
    opts: &RunOptions,
    progress: Option<&mut dyn FnMut(&Progress)>,
) -> Result<(RunSummary, Vec<(PathBuf, u64)>), SimError> {
    let start = start_state(scene, opts)?;
    let mut sim = simulation_from(scene, opts, start.as_ref())?;
    let mut facts = scene.run_facts();
    if let Some(s) = &start {
        facts.started_from = s.describe();
    }
    let mut boxes: Vec<Box<dyn Recorder>> = Vec::new();
    for p in &opts.outputs {
        boxes.push(open_recorder(p)?);
    }
    if let Some(link) = &opts.live {
        boxes.push(open_live_recorder(link));
    }
    if boxes.is_empty() {
        sim.streams = crate::record::Streams::none();
        sim.track_writhe = false;
    }
    let mut refs: Vec<&mut dyn Recorder> = boxes
        .iter_mut()
        .map(|b| b.as_mut() as &mut dyn Recorder)
        .collect();
    let summary = sim.run(&facts, &mut refs, progress)?;
    drop(refs);
    drop(boxes);
    let files = opts
        .outputs
        .iter()
        .map(|p| {
            (
                p.clone(),
                std::fs::metadata(p).map(|m| m.len()).unwrap_or(0),
            )
        })
        .collect();
    Ok((summary, files))
}

/// A stable key of everything that decides a run's result: the resolved
/// scene, the time-step policy (a study may have halved the scene's step)
/// and the end time. Studies keep it beside each result, so a resumed study
/// reuses only results made with the same settings; it also names a study
/// point's checkpoint. (64-bit FNV-1a, printed as 16 hex digits.)
pub fn run_key(scene: &ValidScene, until: Option<f64>) -> String {
    run_key_of_text(&format!(
        "{}\n#end={:016x}\n#time_step={:?}",
        scene.toml,
        until.unwrap_or(scene.end_time).to_bits(),
        scene.time_step
    ))
}

/// The 64-bit FNV-1a hash of `text` as 16 hex digits (stable across builds
/// and platforms, unlike `std`'s hasher).
pub fn run_key_of_text(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Runs `scene` like [`run_scene`], continuing from the checkpoint in
/// `dir` when one of this run ([`run_key`]) is there, writing one there every
/// `every` seconds of wall time and when interrupted, and removing it when
/// the run ends. With no `dir` it is [`run_scene`].
pub fn run_resumable(
    scene: &ValidScene,
    opts: &RunOptions,
    dir: Option<&std::path::Path>,
    every: Option<std::time::Duration>,
) -> Result<(RunSummary, Vec<(PathBuf, u64)>), SimError> {
    let Some(dir) = dir else {
        return run_scene(scene, opts, None);
    };
    let path = dir.join(format!("{}.ckpt", run_key(scene, opts.until)));
    let mut opts = opts.clone();
    opts.resume = if path.exists() {
        let c = crate::checkpoint::read(&path)?;
        if c.header.scene_toml != scene.toml || c.header.time_step != scene.time_step {
            return Err(CheckpointError::Invalid {
                path,
                reason: "holds another run (its scene differs from this point's)".into(),
            }
            .into());
        }
        Some(c)
    } else {
        std::fs::create_dir_all(dir).map_err(|e| CheckpointError::Io {
            path: dir.to_path_buf(),
            reason: crate::output::plain(&e),
        })?;
        None
    };
    opts.checkpoint = Some(CheckpointPlan {
        path: path.clone(),
        schedule: every.map_or(Schedule::Never, Schedule::WallTime),
        outputs: opts.outputs.clone(),
        summary_json: None,
    });
    let r = run_scene(scene, &opts, None);
    let interrupted = matches!(&r, Ok((s, _)) if s.stopped_early.as_deref() == Some(crate::simulation::INTERRUPTED));
    if !interrupted {
        let _ = std::fs::remove_file(&path);
    }
    r
}

/// How many times a study halves a fixed time step when the instability
/// guard stops a run.
pub const STEP_HALVINGS: u32 = 2;

/// Runs `f` on `scene`, and again at half its fixed time step (at most
/// [`STEP_HALVINGS`] times) while the instability guard stops it; returns
/// the result and the time step that held. A study compares the outcomes of
/// many runs, so one run that is unstable at the scene's step is rerun
/// smaller rather than ending the study; the step used is reported.
pub fn with_step_halving<T>(
    scene: &ValidScene,
    mut f: impl FnMut(&ValidScene) -> Result<T, SimError>,
) -> Result<(T, TimeStep), SimError> {
    let mut s = scene.clone();
    let mut left = STEP_HALVINGS;
    loop {
        match f(&s) {
            Err(e @ SimError::Unstable { .. }) if left > 0 => match s.time_step {
                TimeStep::Fixed(dt) => {
                    s.time_step = TimeStep::Fixed(0.5 * dt);
                    left -= 1;
                }
                _ => return Err(e),
            },
            r => return r.map(|v| (v, s.time_step)),
        }
    }
}

/// Human-readable multi-line summary of a run; `replaced` are the files
/// that existed before the run and were written over (said on their line).
pub fn summary_text(
    scene: &ValidScene,
    s: &RunSummary,
    files: &[(PathBuf, u64)],
    replaced: &[PathBuf],
) -> String {
    let e = &s.energies;
    let mut out = String::new();
    // Rates are of the steps this process ran (a resumed run started later).
    let (ran, t0) = match s.resumed_from {
        Some((n, t)) => (s.steps - n, t),
        None => (s.steps, 0.0),
    };
    let rate = ran as f64 / s.wall_seconds.max(1e-9);
    out += &format!("scene        {} — {}\n", scene.name, scene.description);
    out += &format!(
        "run          {} steps to t = {:.4} s in {:.2} s wall ({:.1} steps/s, {:.3} sim s per wall s)\n",
        s.steps,
        s.time,
        s.wall_seconds,
        rate,
        (s.time - t0) / s.wall_seconds.max(1e-9)
    );
    if scene.time_step.is_automatic() {
        out += &format!(
            "time step    {}: {:.3e} .. {:.3e} s\n",
            if matches!(scene.time_step, TimeStep::Limit { .. }) {
                "limit"
            } else {
                "auto"
            },
            s.dt_range.0,
            s.dt_range.1
        );
    }
    if let Some(why) = &s.stopped_early {
        out += &format!("stopped      early: {why}\n");
    }
    match s.settled {
        Some(true) => out += &format!("settled      at rest at t = {:.4} s\n", s.time),
        Some(false) => {
            out += &format!(
                "settled      no: not at rest by t = {:.4} s (the end time)\n",
                s.time
            )
        }
        None => {}
    }
    if let Some(r) = &s.settle_report {
        out += &format!("at rest?     {}\n", r.text());
    }
    if let Some((step, t)) = s.resumed_from {
        out += &format!("resumed      from a checkpoint at step {step} (t = {t:.4} s)\n");
    }
    out += &format!(
        "energy       bend {:.6e}  twist {:.6e}  shear {:.3e}  stretch {:.3e}  elastic {:.6e}{}\n",
        e.elastic.bend,
        e.elastic.twist,
        e.elastic.shear,
        e.elastic.stretch,
        e.elastic.total(),
        match e.kinetic {
            Some(k) => format!("  kinetic {k:.3e}"),
            None => String::new(),
        }
    );
    out += &format!(
        "shape        {}\n",
        crate::diagnostics::describe_shape(s.shape, &s.contacts)
    );
    if let Some(h) = &s.helix {
        out += &format!(
            "helix        radius {:.5} cm, pitch {:.5} cm/rad (misfit {:.1e})\n",
            h.radius, h.rise_per_radian, h.misfit
        );
    }
    let d = &s.diagnostics;
    out += &format!(
        "twist        Tw {:.4} turns (excess {:+.4}), writhe {:.4}\n",
        d.twist,
        d.excess_twist,
        d.writhe.unwrap_or(f64::NAN)
    );
    if let Some(lk) = d.linking {
        out += &format!(
            "linking      Lk = Tw + Wr {:.6} (closed rod; initial {:.6})\n",
            lk,
            s.initial_linking.unwrap_or(f64::NAN)
        );
    }
    if let Some(ends) = &d.ends {
        out += &format!(
            "ends         force {:.4e} dyn at the start, {:.4e} dyn at the end; torque {:.4e}, {:.4e} dyn cm (along the pulling axis)\n",
            ends.start_force, ends.end_force, ends.start_torque, ends.end_torque
        );
        out += &format!(
            "             extension {:.6} cm, imposed turns {:.4}, Lk = Tw + Wr {:.4} + {:.4} = {:.4} (closed far along the axis; initial {:.4})\n",
            ends.extension,
            ends.imposed_turns,
            ends.twist,
            ends.writhe.unwrap_or(f64::NAN),
            ends.linking.unwrap_or(f64::NAN),
            s.initial_linking.unwrap_or(f64::NAN)
        );
        out += &format!(
            "             tether energy {:.6e}, work of the loads {:.6e} g cm²/s²\n",
            ends.tether_energy, ends.work
        );
        if let Some(c) = ends.contact_energy {
            out += &format!("             strands' repulsion energy {c:.6e} g cm²/s²\n");
        }
    }
    out += &format!(
        "errors       triad orthonormality {:.2e}, stretch {:.2e}, tangent misalignment {:.2e}\n",
        d.orthonormality_error, d.stretch_error, d.tangent_misalignment
    );
    out += &format!(
        "flow         peak rod speed {:.4e} cm/s, Re = {:.3e}\n",
        s.peak_speed, s.reynolds
    );
    for (p, size) in files {
        out += &format!(
            "wrote        {} ({:.1} KiB{})\n",
            p.display(),
            *size as f64 / 1024.0,
            if replaced.contains(p) {
                ", replacing the file that was there"
            } else {
                ""
            }
        );
    }
    out
}

/// The step and time a resumed run continued from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResumedFrom {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
}

/// The peak bending energy of a run and when it happened.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeakBend {
    /// Bending energy, g cm²/s².
    pub energy: f64,
    /// Time, s.
    pub time: f64,
}

/// A file a run wrote, with its size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WrittenFile {
    /// The path.
    pub path: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// True when it replaced a file that was there before the run.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub replaced: bool,
}

/// The summary of a run as JSON (`ibrod run --summary-json`): what
/// [`summary_text`] says, at full precision. A value that is not finite
/// (no step taken) is `null`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Scene name.
    pub scene: String,
    /// Steps taken (counted from the start of a resumed run).
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    /// Wall time of this process, s.
    pub wall_seconds: f64,
    /// Steps this process ran per wall second.
    pub steps_per_second: f64,
    /// Smallest step used, s.
    pub dt_min: Option<f64>,
    /// Largest step used, s.
    pub dt_max: Option<f64>,
    /// Why the run stopped early, if it did.
    pub stopped_early: Option<String>,
    /// With a settle criterion: whether the run ended at rest.
    pub settled: Option<bool>,
    /// With a settle criterion: the rule's view of the last window boundary
    /// (written, not read back: an infinite decay time is written as null).
    #[serde(default, skip_deserializing)]
    pub settle: Option<crate::settle::SettleReport>,
    /// Where a resumed run continued from.
    pub resumed_from: Option<ResumedFrom>,
    /// Final energies by field name.
    pub energy: EnergyMap,
    /// Peak bending energy over the run.
    pub peak_bend: PeakBend,
    /// Largest-magnitude writhe over the drawn frames.
    pub extreme_writhe: Option<f64>,
    /// Final shape class.
    pub shape: String,
    /// Final contact sites.
    pub contact_sites: Vec<ContactSite>,
    /// Helix fit of a final helix or ring.
    pub helix: Option<HelixRecord>,
    /// Final twist, turns.
    pub twist: f64,
    /// Final excess twist, turns.
    pub excess_twist: f64,
    /// Final writhe, turns.
    pub writhe: Option<f64>,
    /// `max |DᵀD - I|`.
    pub orthonormality_error: f64,
    /// `max | |X'| - 1 |`.
    pub stretch_error: f64,
    /// `max (1 - D3·X'/|X'|)`.
    pub tangent_misalignment: f64,
    /// Largest curvature, 1/cm.
    pub max_curvature: f64,
    /// Peak rod point speed, cm/s.
    pub peak_speed: f64,
    /// Reynolds number of the peak speed.
    pub reynolds: f64,
    /// Recordings written.
    pub files: Vec<WrittenFile>,
    /// Final linking number (closed rods only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linking: Option<f64>,
    /// Initial linking number (closed rods only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_linking: Option<f64>,
    /// The ends of a held or loaded open rod (absent for a free rod).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ends: Option<EndsRecord>,
}

/// The ends of a held or loaded open rod at the end of a run
/// (docs/ends.md): the external loads on the end points along the pulling
/// axis, the extension, the imposed turns, and `Tw`, `Wr`, `Lk` of the rod
/// closed far along the axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EndsRecord {
    /// Force on point 0 along the axis, dyn.
    pub start_force: f64,
    /// Force on point `M - 1` along the axis, dyn.
    pub end_force: f64,
    /// Torque on triad 0 along the axis, dyn cm.
    pub start_torque: f64,
    /// Torque on triad `M - 1` along the axis, dyn cm.
    pub end_torque: f64,
    /// End-to-end extension along the axis, cm.
    pub extension: f64,
    /// Turns imposed on the end triads.
    pub imposed_turns: f64,
    /// Twist as the triads' angles about their tangents, turns.
    pub twist: f64,
    /// Writhe with the closure, turns.
    pub writhe: Option<f64>,
    /// `Lk = Tw + Wr` with the closure, turns.
    pub linking: Option<f64>,
    /// The same at the start of the run, turns.
    pub initial_linking: Option<f64>,
    /// The tethers' spring energy, g cm²/s².
    pub tether_energy: f64,
    /// The work done on the rod by its loads and moving tethers, g cm²/s².
    pub work: f64,
    /// The strands' repulsion energy, g cm²/s² (with the repulsion only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_energy: Option<f64>,
}

/// The summary of a run as a [`RunReport`] (`replaced` as for
/// [`summary_text`]).
pub fn run_report(
    scene: &ValidScene,
    s: &RunSummary,
    files: &[(PathBuf, u64)],
    replaced: &[PathBuf],
) -> RunReport {
    let d = &s.diagnostics;
    let finite = |v: f64| Some(v).filter(|v| v.is_finite());
    RunReport {
        scene: scene.name.clone(),
        steps: s.steps,
        time: s.time,
        wall_seconds: s.wall_seconds,
        steps_per_second: (s.steps - s.resumed_from.map_or(0, |r| r.0)) as f64
            / s.wall_seconds.max(1e-9),
        dt_min: finite(s.dt_range.0),
        dt_max: finite(s.dt_range.1),
        stopped_early: s.stopped_early.clone(),
        settled: s.settled,
        settle: s.settle_report,
        resumed_from: s
            .resumed_from
            .map(|(step, time)| ResumedFrom { step, time }),
        energy: EnergyMap::of(s.energies),
        peak_bend: PeakBend {
            energy: s.peak_bend.0,
            time: s.peak_bend.1,
        },
        extreme_writhe: s.extreme_writhe,
        shape: s.shape.name().to_string(),
        contact_sites: s.contacts.clone(),
        helix: s.helix.as_ref().map(HelixRecord::from),
        twist: d.twist,
        excess_twist: d.excess_twist,
        writhe: d.writhe,
        orthonormality_error: d.orthonormality_error,
        stretch_error: d.stretch_error,
        tangent_misalignment: d.tangent_misalignment,
        max_curvature: d.max_curvature,
        peak_speed: s.peak_speed,
        reynolds: s.reynolds,
        files: files
            .iter()
            .map(|(p, n)| WrittenFile {
                path: p.display().to_string(),
                bytes: *n,
                replaced: replaced.contains(p),
            })
            .collect(),
        linking: d.linking,
        initial_linking: d.linking.and(s.initial_linking),
        ends: d.ends.map(|e| EndsRecord {
            start_force: e.start_force,
            end_force: e.end_force,
            start_torque: e.start_torque,
            end_torque: e.end_torque,
            extension: e.extension,
            imposed_turns: e.imposed_turns,
            twist: e.twist,
            writhe: e.writhe,
            linking: e.linking,
            initial_linking: e.linking.and(s.initial_linking),
            tether_energy: e.tether_energy,
            work: e.work,
            contact_energy: e.contact_energy,
        }),
    }
}

/// The `ibrod run` command line that repeats a study's run of `preset` with
/// `sets` to `until` seconds.
pub fn run_command(preset: &str, sets: &[String], until: f64) -> String {
    format!(
        "ibrod run {preset} {} --until {until}",
        sets.iter()
            .map(|a| format!("--set '{a}'"))
            .collect::<Vec<_>>()
            .join(" ")
    )
}

/// The line a run whose standard error is not a terminal prints on its
/// progress schedule: the simulated time of the end time, the steps, the
/// rate (steps and simulated seconds per wall second, over this run), the
/// settle rule's forecast of rest where it has one, and the wall time left
/// until the end time, the forecast of rest (while it lies ahead) or the
/// step count, whichever comes first.
pub fn progress_line(p: &Progress) -> String {
    let (step0, t0) = p.start;
    let wall = p.wall_seconds;
    let steps = p.step.saturating_sub(step0);
    let mut line = format!(
        "progress: t = {} s of {} s, step {}",
        sig3(p.time),
        sig3(p.end_time),
        p.step
    );
    if let Some(m) = p.max_steps {
        line.push_str(&format!(" of {m}"));
    }
    if !(wall > 0.0 && steps > 0) {
        return line + ", ETA unknown";
    }
    let (step_rate, sim_rate) = (steps as f64 / wall, (p.time - t0) / wall);
    line.push_str(&format!(
        ", {} steps/s ({} s simulated per s)",
        sig3(step_rate),
        sig3(sim_rate)
    ));
    let mut target = p.end_time;
    if let Some(rest) = p.projected_rest {
        line.push_str(&format!(
            ", at rest by about {} s (settle forecast)",
            sig3(rest)
        ));
        if rest > p.time {
            target = target.min(rest);
        }
    }
    let mut eta = (target - p.time).max(0.0) / sim_rate;
    if let Some(m) = p.max_steps {
        eta = eta.min(m.saturating_sub(p.step) as f64 / step_rate);
    }
    if eta.is_finite() {
        line + &format!(", ETA {}", wall_text(eta))
    } else {
        line + ", ETA unknown"
    }
}

/// `v` with three significant digits (at least the units).
fn sig3(v: f64) -> String {
    let a = v.abs();
    if a >= 100.0 || a == 0.0 {
        format!("{v:.0}")
    } else if a >= 1e-3 {
        let mut d = 2 - a.log10().floor() as i32;
        // 99.96 rounds to 100, which has one digit more before the point.
        if (a * 10f64.powi(d)).round() >= 1000.0 {
            d -= 1;
        }
        format!("{v:.*}", d.max(0) as usize)
    } else {
        format!("{v:.2e}")
    }
}

/// A wall-clock duration as `42 s`, `5 min 07 s` or `3 h 02 min`.
fn wall_text(seconds: f64) -> String {
    let s = seconds.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod progress_tests {
    use super::*;

    fn at(step: u64, time: f64, wall_seconds: f64) -> Progress {
        Progress {
            step,
            time,
            end_time: 6.0,
            energy: 0.0,
            dt: 0.02,
            max_steps: None,
            start: (0, 0.0),
            wall_seconds,
            projected_rest: None,
        }
    }

    #[test]
    fn the_progress_line_gives_the_rate_and_the_time_left() {
        // 100 steps of 0.02 s in 4 s of wall time: 25 steps/s, 0.5 s per s;
        // 4 s simulated left to the end: 8 s.
        let p = at(100, 2.0, 4.0);
        assert_eq!(
            progress_line(&p),
            "progress: t = 2.00 s of 6.00 s, step 100, 25.0 steps/s (0.500 s simulated per s), ETA 8 s"
        );
        // The settle rule expects rest at 3 s: the ETA is to then.
        let rest = Progress {
            projected_rest: Some(3.0),
            ..p
        };
        assert!(
            progress_line(&rest).ends_with(", at rest by about 3.00 s (settle forecast), ETA 2 s")
        );
        // A step count that comes first: 20 more steps at 25 steps/s.
        let capped = Progress {
            max_steps: Some(120),
            ..p
        };
        assert!(progress_line(&capped).contains("step 100 of 120"));
        assert!(progress_line(&capped).ends_with("ETA 1 s"));
        // A resumed run's rate counts its own steps from where it resumed.
        let resumed = Progress {
            start: (50, 1.0),
            ..p
        };
        assert!(progress_line(&resumed).contains("12.5 steps/s (0.250 s simulated per s)"));
        assert!(progress_line(&resumed).ends_with("ETA 16 s"));
        // Long runs in minutes and hours; nothing done yet: no ETA.
        assert!(progress_line(&at(1, 0.02, 10.0)).ends_with("ETA 49 min 50 s"));
        assert!(progress_line(&Progress {
            end_time: 600.0,
            ..at(1, 0.02, 10.0)
        })
        .ends_with("ETA 83 h 19 min"));
        assert!(progress_line(&at(0, 0.0, 0.0)).ends_with("ETA unknown"));
        // Three significant digits after rounding: 99.99 s is 100 s.
        let near = Progress {
            time: 99.99,
            end_time: 100.0,
            ..p
        };
        assert!(progress_line(&near).starts_with("progress: t = 100 s of 100 s,"));
        assert_eq!(
            (sig3(0.0123456), sig3(9.996), sig3(-2.5e-4)),
            ("0.0123".into(), "10.0".into(), "-2.50e-4".into())
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn unstable() -> SimError {
        SimError::Unstable {
            step: 1,
            time: 0.0,
            what: String::new(),
            stable_dt: 0.0,
            suggested: 0.0,
            scheme: "euler",
            hint: String::new(),
            auto: false,
        }
    }

    #[test]
    fn a_run_report_reads_back_through_its_record() {
        let scene = Scene::load("twisted-ring")
            .and_then(|s| s.validate())
            .unwrap();
        let opts = RunOptions {
            steps: Some(2),
            ..Default::default()
        };
        let (s, files) = run_scene(&scene, &opts, None).expect("two steps");
        let report = run_report(&scene, &s, &files, &[]);
        let text = serde_json::to_string_pretty(&report).unwrap();
        let back: RunReport = serde_json::from_str(&text).unwrap();
        assert_eq!(back, report);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["steps"], 2);
        assert_eq!(v["energy"]["total"], s.energies.total());
        assert_eq!(v["linking"], s.diagnostics.linking.unwrap());
        assert_eq!(v["resumed_from"], serde_json::Value::Null);
    }

    #[test]
    fn an_unstable_run_is_rerun_at_half_the_step_at_most_twice() {
        let scene = Scene::load("loop").unwrap().validate().unwrap();
        assert_eq!(scene.time_step, TimeStep::Fixed(0.02));
        // Holds below 0.008 s: 0.02 → 0.01 → 0.005.
        let mut tried = Vec::new();
        let (v, dt) = with_step_halving(&scene, |s| {
            let TimeStep::Fixed(dt) = s.time_step else {
                unreachable!()
            };
            tried.push(dt);
            if dt > 0.008 {
                Err(unstable())
            } else {
                Ok(7)
            }
        })
        .unwrap();
        assert_eq!((v, dt), (7, TimeStep::Fixed(0.005)));
        assert_eq!(tried, vec![0.02, 0.01, 0.005]);
        // Never stable: the third failure is returned.
        let mut n = 0;
        let r: Result<((), TimeStep), SimError> = with_step_halving(&scene, |_| {
            n += 1;
            Err(unstable())
        });
        assert!(matches!(r, Err(SimError::Unstable { .. })));
        assert_eq!(n, 3);
    }
}

//! `ibrod run` and `ibrod scenes`.
use super::*;
use anyhow::Result;
use clap::Args;
use ibrod::run::RunOptions;
use ibrod::scene::{Scene, PRESETS, SCHEMA};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Default)]
pub struct RunArgs {
    /// Preset name or path to a scene TOML file (default: loop).
    scene: Option<String>,
    /// Override a scene key, e.g. --set rod.twist=4pi (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Recording file (.rrd or .mcap); repeatable; replaces record.outputs.
    #[arg(long = "out", visible_alias = "save", value_name = "FILE")]
    out: Vec<PathBuf>,
    /// End time in seconds (overrides time.end).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::seconds)]
    until: Option<f64>,
    /// Stop after N steps.
    #[arg(long, value_name = "N", allow_hyphen_values = true, value_parser = values::count_u64)]
    steps: Option<u64>,
    /// No progress bar or progress lines, and no summary on stdout.
    #[arg(long)]
    quiet: bool,
    /// When standard error is not a terminal (a log file, a Slurm job):
    /// a progress line every S seconds of wall time (default 30).
    #[arg(long, value_name = "S", allow_hyphen_values = true, value_parser = values::positive)]
    progress_every: Option<f64>,
    /// Write the summary as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::threads)]
    threads: Option<usize>,
    /// Write a checkpoint to FILE (atomically) at the end of the run, when
    /// stopped by SIGINT/SIGTERM, and every --checkpoint-every seconds.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Wall-clock seconds between checkpoints (needs --checkpoint, or --resume).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true, value_parser = values::seconds)]
    checkpoint_every: Option<f64>,
    /// Continue the run saved in a checkpoint FILE (no SCENE or --set: the
    /// scene is the checkpoint's). Checkpoints go on to the same FILE unless
    /// --checkpoint says otherwise; recordings default to new files named
    /// NAME-from-STEP.rrd.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scene", "set"])]
    resume: Option<PathBuf>,
    #[command(flatten)]
    live: super::live::LiveArgs,
    /// Start from the rod (points and triads) of a frame of FILE instead of
    /// the scene's start, with the scene's and --set's parameters: a
    /// recording (.rrd, .mcap; repeat --from for the pieces of a resumed
    /// run), a long-form CSV (as ibrod export writes), or a checkpoint (its
    /// fluid too, when the grids match). The frame: --step, --time or
    /// --last (the default).
    #[arg(long = "from", value_name = "FILE", conflicts_with = "resume")]
    from: Vec<PathBuf>,
    /// With --from: the frame of this step.
    #[arg(long = "step", value_name = "N", requires = "from", conflicts_with_all = ["from_time", "last"], allow_hyphen_values = true, value_parser = values::index_u64)]
    from_step: Option<u64>,
    /// With --from: the frame nearest this simulated time, s.
    #[arg(long = "time", value_name = "T", requires = "from", conflicts_with = "last", allow_hyphen_values = true, value_parser = values::time)]
    from_time: Option<f64>,
    /// With --from: the last frame (the default).
    #[arg(long, requires = "from")]
    last: bool,
}

/// Wall seconds between progress lines in a log, without --progress-every.
const PROGRESS_EVERY: f64 = 30.0;

/// Exit code of a run or study stopped by SIGINT or SIGTERM before its end
/// (after the current step, with its checkpoint and recordings finished):
/// 128 + SIGINT, as shells report an interrupted command.
pub const EXIT_INTERRUPTED: u8 = 130;

#[derive(Args)]
pub struct ScenesArgs {
    /// Print every scene key with its unit and default.
    #[arg(long)]
    reference: bool,
    /// With --reference: print the reference as Markdown (the text of
    /// docs/scenes.md).
    #[arg(long, requires = "reference")]
    markdown: bool,
    /// Print a preset's TOML.
    #[arg(long, value_name = "NAME")]
    show: Option<String>,
}

pub fn run(args: RunArgs) -> Result<ExitCode> {
    threads(args.threads)?;
    let resume = match &args.resume {
        Some(p) => {
            Some(ibrod::checkpoint::read(p).map_err(|e| BadInput(format!("--resume: {e}")))?)
        }
        None => None,
    };
    let mut scene = match (&resume, &args.resume) {
        (Some(c), Some(p)) => {
            ibrod::run::resumed_scene(c, p).map_err(|e| BadInput(format!("--resume: {e}")))?
        }
        _ => load_scene(args.scene.as_deref(), &args.set)?,
    };
    let start = if args.from.is_empty() {
        ibrod::start::initial_state(&scene)
    } else {
        let pick = match (args.from_step, args.from_time) {
            (Some(n), _) => Some(ibrod::start::Pick::Step(n)),
            (None, Some(t)) => Some(ibrod::start::Pick::Time(t)),
            (None, None) => args.last.then_some(ibrod::start::Pick::Last),
        };
        ibrod::playback::start_from(&args.from, pick, "--from")
            .and_then(|s| s.checked(&scene))
            .map(Some)
    }
    .map_err(|e| BadInput(e.to_string()))?;
    if let Some(s) = args.checkpoint_every {
        if !(s > 0.0 && s.is_finite()) {
            return Err(BadInput(format!(
                "--checkpoint-every {s}: must be a positive number of seconds"
            ))
            .into());
        }
        if args.checkpoint.is_none() && args.resume.is_none() && scene.checkpoint_file.is_none() {
            return Err(BadInput(format!(
                "--checkpoint-every {s}: needs --checkpoint FILE (or --resume FILE)"
            ))
            .into());
        }
    }
    let checkpoint_path = args
        .checkpoint
        .clone()
        .or_else(|| args.resume.clone())
        .or_else(|| scene.checkpoint_file.clone());
    let checkpoint_flag = if args.checkpoint.is_some() {
        "--checkpoint"
    } else if args.resume.is_some() {
        "--resume"
    } else {
        "checkpoint.file"
    };
    if let Some(t) = args.until {
        if let Some(why) = ibrod::run::end_time_fault(&scene, t) {
            return Err(BadInput(format!("--until {t}: {why}")).into());
        }
    }
    let progress_every = args.progress_every.unwrap_or(PROGRESS_EVERY);
    if !(progress_every > 0.0 && progress_every.is_finite()) {
        return Err(BadInput(format!(
            "--progress-every {progress_every}: must be a positive number of seconds"
        ))
        .into());
    }
    let resumption = resume
        .as_ref()
        .map(|c| ibrod::run::resumption(c, &scene, args.until, args.steps, &args.out));
    let (until, steps, outputs, base_outputs) = match &resumption {
        Some(r) => (
            Some(r.until),
            r.steps,
            r.outputs.clone(),
            r.base_outputs.clone(),
        ),
        None => {
            let outputs = if args.out.is_empty() {
                scene.outputs.clone()
            } else {
                args.out.clone()
            };
            (args.until, args.steps, outputs.clone(), outputs)
        }
    };
    // A resumed run rewrites the summary file of the run it continues.
    let (summary_json, summary_flag) = match (&args.summary_json, &resumption) {
        (Some(p), _) => (Some(p.clone()), "--summary-json"),
        (None, Some(r)) => (r.summary_json.clone(), "--resume (its --summary-json)"),
        (None, None) => (None, "--summary-json"),
    };
    let outputs_flag = if args.out.is_empty() {
        "record.outputs"
    } else {
        "--out"
    };
    for p in &outputs {
        ibrod::record::check_writable(outputs_flag, p)?;
    }
    // Every output once, none of them a piece of the run before the resume,
    // none being written by another ibrod.
    let mut all: Vec<(&str, Option<&std::path::Path>)> = outputs
        .iter()
        .map(|p| (outputs_flag, Some(p.as_path())))
        .collect();
    all.push((checkpoint_flag, checkpoint_path.as_deref()));
    all.push((summary_flag, summary_json.as_deref()));
    if let (Some(r), Some(c)) = (&resumption, &resume) {
        for (flag, p) in all.iter().filter_map(|(f, p)| p.map(|p| (*f, p))) {
            if flag != "--resume" {
                ibrod::run::check_not_an_earlier_piece(flag, p, r, c.header.steps)?;
            }
        }
    }
    // Nothing is written over what the run reads: its scene file, or the
    // checkpoint it resumes when its checkpoints go to another file.
    let mut inputs = scene_file(args.scene.as_deref());
    inputs.extend(args.from.iter().cloned());
    inputs.extend(scene.initial.iter().cloned());
    if let (Some(r), Some(_)) = (&args.resume, &args.checkpoint) {
        inputs.push(r.clone());
    }
    for (flag, p) in all.iter().filter_map(|(f, p)| p.map(|p| (*f, p))) {
        if flag != "--resume" {
            ibrod::output::not_an_input(flag, p, &inputs, "a file the run reads")?;
        }
    }
    let _locks = check_outputs(&all)?;
    check_formats(&[("--summary-json", args.summary_json.as_deref(), &["json"])])?;
    let replaced: Vec<PathBuf> = outputs
        .iter()
        .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.len() > 0))
        .cloned()
        .collect();
    let interrupt = ibrod::interrupt::flag();
    let live = args.live.open(args.quiet)?;
    let opts = RunOptions {
        live: live.as_ref().map(|l| l.link()),
        until,
        steps,
        outputs,
        interrupt: Some(interrupt.clone()),
        wall_time: None,
        checkpoint: checkpoint_path.map(|path| ibrod::simulation::CheckpointPlan {
            path,
            schedule: args.checkpoint_every.map_or(scene.checkpoint_every, |s| {
                ibrod::simulation::Schedule::WallTime(std::time::Duration::from_secs_f64(s))
            }),
            outputs: base_outputs,
            summary_json: summary_json.clone(),
        }),
        resume,
        start,
    };
    let end = opts.until.unwrap_or(scene.end_time);
    let terminal = std::io::stderr().is_terminal();
    // The bar is redrawn ten times a second; a log gets a line every
    // --progress-every seconds. Both on the simulation's progress schedule.
    scene.schedules.progress = ibrod::simulation::Schedule::WallTime(if terminal {
        std::time::Duration::from_millis(100)
    } else {
        std::time::Duration::from_secs_f64(progress_every)
    });
    let bar = (!args.quiet && terminal).then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {msg} (ETA {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let mut on_progress = |p: &ibrod::simulation::Progress| {
        if let Some(b) = &bar {
            b.set_position(((p.time / end).min(1.0) * 1000.0) as u64);
            let rate = p.step.saturating_sub(p.start.0) as f64 / p.wall_seconds.max(1e-9);
            b.set_message(format!(
                "t = {:.3}/{end} s  {rate:.1} steps/s  E = {:.4e}",
                p.time, p.energy
            ));
        } else if !args.quiet {
            eprintln!("{}", ibrod::run::progress_line(p));
        }
    };
    let result = ibrod::run::run_scene(&scene, &opts, Some(&mut on_progress));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let (summary, files) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ibrod: {e}");
            // Only the guard keeps a last good frame; a recorder that failed
            // has finished what it could.
            if matches!(e, ibrod::error::SimError::Unstable { .. }) {
                for p in &opts.outputs {
                    eprintln!(
                        "ibrod: {} was finished with the last good frame",
                        p.display()
                    );
                }
            } else {
                // A recorder or the checkpoint failed (a full disk, say):
                // each recording is read back to say what it holds, whole
                // (its footer written) or truncated, since a full disk can
                // cut a file whose writer reported no error; a checkpoint
                // written before the failure continues the run.
                use ibrod::playback::FileState;
                for p in &opts.outputs {
                    let name = p.display();
                    match ibrod::playback::file_state(p) {
                        FileState::Complete {
                            last_step: Some(s),
                        } => eprintln!(
                            "ibrod: {name} is complete (finished where the run stopped): it holds the run to step {s}"
                        ),
                        FileState::Complete { last_step: None } => eprintln!(
                            "ibrod: {name} is complete and empty: the run stopped before its first frame"
                        ),
                        FileState::Truncated {
                            last_step: Some(s),
                        } => eprintln!(
                            "ibrod: {name} is truncated (no footer): it holds the run to step {s}"
                        ),
                        FileState::Truncated { last_step: None } => {
                            eprintln!("ibrod: {name} is truncated (no footer) and holds no step")
                        }
                        FileState::Unreadable(why) => {
                            eprintln!("ibrod: {name} holds nothing readable ({why})")
                        }
                        FileState::Missing => {
                            eprintln!("ibrod: {name} was not written: the run stopped before it began")
                        }
                    }
                }
                if let Some(plan) = &opts.checkpoint {
                    if let Ok(c) = ibrod::checkpoint::read(&plan.path) {
                        eprintln!(
                            "ibrod: checkpoint {} at step {} (t = {:.4} s); continue with: ibrod run --resume {}",
                            plan.path.display(),
                            c.header.steps,
                            f64::from_bits(c.header.time_bits),
                            plan.path.display()
                        );
                    }
                }
            }
            return Ok(ExitCode::from(1));
        }
    };
    if !args.quiet {
        let text = ibrod::run::summary_text(&scene, &summary, &files, &replaced);
        // With --stdout, standard output carries the recording.
        if args.live.stdout {
            eprint!("{text}");
        } else {
            print!("{text}");
        }
    }
    if let Some(p) = &summary_json {
        let report = ibrod::run::run_report(&scene, &summary, &files, &replaced);
        let text = serde_json::to_string_pretty(&report)?;
        ibrod::output::write_atomic(summary_flag, p, text.as_bytes())?;
    }
    if let Some(stream) = live {
        args.live
            .finish(stream, &interrupt, summary.stopped_early.is_some());
    }
    if let Some(why) = &summary.stopped_early {
        eprintln!("ibrod: stopped early ({why}); recordings were finished properly");
        if let Some(plan) = &opts.checkpoint {
            eprintln!(
                "ibrod: checkpoint {} at step {} (t = {:.4} s); continue with: ibrod run --resume {}",
                plan.path.display(),
                summary.steps,
                summary.time,
                plan.path.display()
            );
        }
        if why == ibrod::simulation::INTERRUPTED {
            return Ok(ExitCode::from(EXIT_INTERRUPTED));
        }
    }
    Ok(ExitCode::SUCCESS)
}

pub fn scenes(args: ScenesArgs) -> Result<ExitCode> {
    if let Some(name) = args.show {
        let text = ibrod::scene::preset_text(&name)?;
        print!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    if args.markdown {
        print!("{}", ibrod::scene::reference_markdown());
        return Ok(ExitCode::SUCCESS);
    }
    if args.reference {
        // Columns as wide as their widest entry.
        let width = |f: fn(&ibrod::scene::KeySpec) -> &str, head: &str| {
            SCHEMA
                .iter()
                .map(|s| f(s).chars().count())
                .max()
                .unwrap_or(0)
                .max(head.len())
        };
        let (k, u, d) = (
            width(|s| s.key, "key"),
            width(|s| s.unit, "unit"),
            width(|s| s.default, "default"),
        );
        println!("{:<k$} {:<u$} {:<d$} meaning", "key", "unit", "default");
        for s in SCHEMA {
            println!("{:<k$} {:<u$} {:<d$} {}", s.key, s.unit, s.default, s.doc);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let width = PRESETS.iter().map(|(n, _)| n.len()).max().unwrap_or(0);
    for (name, _) in PRESETS {
        let scene = Scene::load(name)?;
        let desc = scene
            .get("description")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        println!("{name:<width$}  {desc}");
    }
    Ok(ExitCode::SUCCESS)
}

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
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Args, Default)]
pub struct RunArgs {
    /// Preset name or path to a scene TOML file (default: loop).
    scene: Option<String>,
    /// Override a scene key, e.g. --set rod.twist=4pi (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Recording file (.rrd or .mcap); repeatable; replaces record.outputs.
    #[arg(long = "out", value_name = "FILE")]
    out: Vec<PathBuf>,
    /// End time in seconds (overrides time.end).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    until: Option<f64>,
    /// Stop after N steps.
    #[arg(long, value_name = "N")]
    steps: Option<u64>,
    /// No progress bar and no summary on stdout.
    #[arg(long)]
    quiet: bool,
    /// Write the summary as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
    /// Write a checkpoint to FILE (atomically) at the end of the run, when
    /// stopped by SIGINT/SIGTERM, and every --checkpoint-every seconds.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Wall-clock seconds between checkpoints (needs --checkpoint, or --resume).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    checkpoint_every: Option<f64>,
    /// Continue the run saved in a checkpoint FILE (no SCENE or --set: the
    /// scene is the checkpoint's). Checkpoints go on to the same FILE unless
    /// --checkpoint says otherwise; recordings default to new files named
    /// `<name>-from-<step>.rrd`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scene", "set"])]
    resume: Option<PathBuf>,
}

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
    let scene = match (&resume, &args.resume) {
        (Some(c), Some(p)) => {
            ibrod::run::resumed_scene(c, p).map_err(|e| BadInput(format!("--resume: {e}")))?
        }
        _ => load_scene(args.scene.as_deref(), &args.set)?,
    };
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
    check_outputs(&[
        (checkpoint_flag, checkpoint_path.as_deref()),
        ("--summary-json", args.summary_json.as_deref()),
    ])?;
    if let Some(t) = args.until {
        if !(t > 0.0 && t.is_finite()) {
            return Err(
                BadInput(format!("--until {t}: must be a positive number of seconds")).into(),
            );
        }
    }
    if args.steps == Some(0) {
        return Err(BadInput("--steps 0: must be at least 1".into()).into());
    }
    let (until, steps, outputs, base_outputs) = match &resume {
        Some(c) => {
            let r = ibrod::run::resumption(c, &scene, args.until, args.steps, &args.out);
            (Some(r.until), r.steps, r.outputs, r.base_outputs)
        }
        None => {
            let outputs = if args.out.is_empty() {
                scene.outputs.clone()
            } else {
                args.out.clone()
            };
            (args.until, args.steps, outputs.clone(), outputs)
        }
    };
    let outputs_flag = if args.out.is_empty() {
        "record.outputs"
    } else {
        "--out"
    };
    for p in &outputs {
        ibrod::record::check_writable(outputs_flag, p)?;
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // A second Ctrl-C while finishing is ignored; the files are being closed.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    }
    let opts = RunOptions {
        until,
        steps,
        outputs,
        interrupt: Some(interrupt),
        wall_time: None,
        checkpoint: checkpoint_path.map(|path| ibrod::simulation::CheckpointPlan {
            path,
            schedule: args.checkpoint_every.map_or(scene.checkpoint_every, |s| {
                ibrod::simulation::Schedule::WallTime(std::time::Duration::from_secs_f64(s))
            }),
            outputs: base_outputs,
        }),
        resume,
    };
    let end = opts.until.unwrap_or(scene.end_time);
    let bar = (!args.quiet && std::io::stderr().is_terminal()).then(|| {
        let b = ProgressBar::new(1000);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {msg} (ETA {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    });
    let mut last = std::time::Instant::now();
    let started = std::time::Instant::now();
    let mut on_progress = |p: &ibrod::simulation::Progress| {
        if let Some(b) = &bar {
            if last.elapsed().as_millis() >= 100 {
                last = std::time::Instant::now();
                b.set_position(((p.time / end).min(1.0) * 1000.0) as u64);
                let rate = p.step as f64 / started.elapsed().as_secs_f64().max(1e-9);
                b.set_message(format!(
                    "t = {:.3}/{end} s  {rate:.1} steps/s  E = {:.4e}",
                    p.time, p.energy
                ));
            }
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
                // the failed recording holds the run to its last flush, the
                // others were finished when the run stopped, and a
                // checkpoint written before the failure continues it.
                // A refused non-finite value still finishes its file.
                let failed = match &e {
                    ibrod::error::SimError::Record(r)
                        if !matches!(r, ibrod::error::RecordError::NonFinite { .. }) =>
                    {
                        r.path()
                    }
                    _ => None,
                };
                let (cut, finished): (Vec<&std::path::PathBuf>, Vec<_>) = opts
                    .outputs
                    .iter()
                    .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.len() > 0))
                    .partition(|p| Some(p.as_path()) == failed);
                for p in cut {
                    eprintln!("ibrod: {} holds the run up to its last flush", p.display());
                }
                if !finished.is_empty() {
                    let names: Vec<String> =
                        finished.iter().map(|p| p.display().to_string()).collect();
                    eprintln!(
                        "ibrod: {} {} finished where the run stopped",
                        names.join(", "),
                        if names.len() == 1 { "was" } else { "were" }
                    );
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
        print!("{}", ibrod::run::summary_text(&scene, &summary, &files));
    }
    if let Some(p) = &args.summary_json {
        let text = serde_json::to_string_pretty(&ibrod::run::run_report(&scene, &summary, &files))?;
        ibrod::output::write_atomic("--summary-json", p, text.as_bytes())?;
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
        println!("{:<22} {:<10} {:<40} meaning", "key", "unit", "default");
        for s in SCHEMA {
            println!("{:<22} {:<10} {:<40} {}", s.key, s.unit, s.default, s.doc);
        }
        return Ok(ExitCode::SUCCESS);
    }
    for (name, _) in PRESETS {
        let scene = Scene::load(name)?;
        let desc = scene
            .get("description")
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string();
        println!("{name:<18} {desc}");
    }
    Ok(ExitCode::SUCCESS)
}

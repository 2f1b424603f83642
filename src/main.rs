//! The `ibrod` command line: parses, validates and wires; no physics here.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use ibrod::error::{RecordError, SceneError};
use ibrod::scene::{Scene, ValidScene, PRESETS, SCHEMA};
use ibrod::study::{self, RunOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "ibrod",
    version,
    about = "Elastic rod with intrinsic curvature and twist in a viscous fluid (generalized immersed boundary method)",
    long_about = "ibrod simulates a Kirchhoff rod with intrinsic curvature and twist immersed in a periodic \
viscous incompressible fluid (Lim, Phys. Fluids 2010) and records every step to Rerun (.rrd) or MCAP files.\n\n\
Examples:\n  ibrod run                       # the loop preset -> recordings/loop.rrd\n  \
ibrod run helix --out recordings/helix.mcap\n  ibrod run loop --set rod.twist=4.5pi --set fluid.grid=32 --set kernel.width=0.3125\n  \
ibrod scenes --reference"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write recordings.
    #[command(
        after_help = "Examples:\n  ibrod run\n  ibrod run plectoneme --out recordings/p.rrd --out recordings/p.mcap\n  \
ibrod run assets/scenes/helix.toml --set rod.twist=0.5pi --until 5\n  ibrod run loop --steps 100 --quiet --summary-json summary.json"
    )]
    Run(RunArgs),
    /// List the preset scenes (or every scene key with --reference).
    #[command(
        after_help = "Examples:\n  ibrod scenes\n  ibrod scenes --reference\n  ibrod scenes --show loop"
    )]
    Scenes(ScenesArgs),
    /// List a recording (.rrd or .mcap) or print one frame or one point.
    #[command(
        after_help = "Examples:\n  ibrod inspect recordings/loop.rrd\n  ibrod inspect recordings/loop.mcap --time 2.5\n  \
ibrod inspect recordings/loop.rrd --step 100 --json\n  ibrod inspect recordings/loop.mcap --point 60"
    )]
    Inspect(InspectArgs),
    /// Time the step of the loop scene by stage against its FFT floor.
    #[command(
        after_help = "Examples:\n  ibrod bench\n  ibrod bench --grid 128 --threads 2\n  ibrod bench --grid 32 --json"
    )]
    Bench(BenchArgs),
}

#[derive(Args)]
struct InspectArgs {
    /// Recording file (.rrd or .mcap).
    file: PathBuf,
    /// Print the geometry frame of step N.
    #[arg(long, value_name = "N", conflicts_with = "time")]
    step: Option<u64>,
    /// Print the geometry frame nearest to T seconds.
    #[arg(long, value_name = "T")]
    time: Option<f64>,
    /// Follow point K through all frames (or show it in the chosen frame).
    #[arg(long, value_name = "K")]
    point: Option<usize>,
    /// Machine-readable output at full precision.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct BenchArgs {
    /// Cells per side.
    #[arg(long, default_value_t = 64)]
    grid: usize,
    /// Rod points.
    #[arg(long, default_value_t = 120)]
    points: usize,
    /// Threads; several values (comma-separated) are measured in one run.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    threads: Vec<usize>,
    /// Timed steps (the median is reported).
    #[arg(long, default_value_t = 40)]
    steps: usize,
    /// Skip timing the recorders.
    #[arg(long)]
    no_recording: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Default)]
struct RunArgs {
    /// Preset name or path to a scene TOML file (default: loop).
    scene: Option<String>,
    /// Override a scene key, e.g. --set rod.twist=4pi (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Recording file (.rrd or .mcap); repeatable; replaces record.outputs.
    #[arg(long = "out", value_name = "FILE")]
    out: Vec<PathBuf>,
    /// End time in seconds (overrides time.end).
    #[arg(long, value_name = "T")]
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
}

#[derive(Args)]
struct ScenesArgs {
    /// Print every scene key with its unit and default.
    #[arg(long)]
    reference: bool,
    /// Print a preset's TOML.
    #[arg(long, value_name = "NAME")]
    show: Option<String>,
}

/// An error that is the user's input: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct BadInput(String);

fn load_scene(name: Option<&str>, sets: &[String]) -> Result<ValidScene, SceneError> {
    let mut scene = Scene::load(name.unwrap_or("loop"))?;
    for s in sets {
        scene.set(s)?;
    }
    scene.validate()
}

fn threads(n: Option<usize>) -> Result<()> {
    if let Some(t) = n {
        if t == 0 {
            return Err(BadInput("--threads 0: must be at least 1".into()).into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .map_err(|e| BadInput(format!("--threads {t}: {e}")))?;
    }
    Ok(())
}

fn cmd_run(args: RunArgs) -> Result<ExitCode> {
    threads(args.threads)?;
    let scene = load_scene(args.scene.as_deref(), &args.set)?;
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
    let outputs = if args.out.is_empty() {
        scene.outputs.clone()
    } else {
        args.out.clone()
    };
    for p in &outputs {
        ibrod::record::check_writable(p)?;
    }
    if let Some(p) = &args.summary_json {
        std::fs::write(p, b"").map_err(|e| RecordError::Io {
            path: p.clone(),
            reason: e.to_string(),
        })?;
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        // A second Ctrl-C while finishing is ignored; the files are being closed.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    }
    let opts = RunOptions {
        until: args.until,
        steps: args.steps,
        outputs,
        interrupt: Some(interrupt),
        wall_time: None,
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
    let result = study::run_scene(&scene, &opts, Some(&mut on_progress));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let (summary, files) = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ibrod: {e}");
            for p in &opts.outputs {
                eprintln!(
                    "ibrod: {} was finished with the last good frame",
                    p.display()
                );
            }
            return Ok(ExitCode::from(1));
        }
    };
    if !args.quiet {
        print!("{}", study::summary_text(&scene, &summary, &files));
    }
    if let Some(p) = &args.summary_json {
        let text = serde_json::to_string_pretty(&study::summary_json(&scene, &summary, &files))?;
        std::fs::write(p, text).map_err(|e| RecordError::Io {
            path: p.clone(),
            reason: e.to_string(),
        })?;
    }
    if let Some(why) = &summary.stopped_early {
        eprintln!("ibrod: stopped early ({why}); recordings were finished properly");
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_scenes(args: ScenesArgs) -> Result<ExitCode> {
    if let Some(name) = args.show {
        let (_, text) =
            PRESETS
                .iter()
                .find(|(n, _)| *n == name)
                .ok_or_else(|| SceneError::UnknownPreset {
                    name: name.clone(),
                    presets: PRESETS
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
        print!("{text}");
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
        println!("{name:<14} {desc}");
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_inspect(args: InspectArgs) -> Result<ExitCode> {
    let opts = ibrod::playback::InspectOptions {
        step: args.step,
        time: args.time,
        point: args.point,
        json: args.json,
    };
    print!("{}", ibrod::playback::inspect(&args.file, &opts)?);
    Ok(ExitCode::SUCCESS)
}

fn cmd_bench(args: BenchArgs) -> Result<ExitCode> {
    if args.steps == 0 || args.threads.contains(&0) {
        return Err(BadInput("--steps and --threads must be at least 1".into()).into());
    }
    let mut reports = Vec::new();
    for &t in &args.threads {
        let opts = ibrod::study::bench::BenchOptions {
            grid: args.grid,
            points: args.points,
            threads: t,
            steps: args.steps,
            recording: !args.no_recording,
            ..Default::default()
        };
        ibrod::study::bench::bench_scene(&opts)?;
        let report = ibrod::study::bench::bench(&opts).map_err(|e| anyhow::anyhow!("{e}"))?;
        if !args.json {
            print!("{}", report.text());
        }
        reports.push(report);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&reports.iter().map(|r| r.json()).collect::<Vec<_>>())?
        );
    } else if reports.len() > 1 {
        let one = reports[0].step;
        for r in &reports[1..] {
            println!(
                "speed-up {} threads over {}: {:.2}x",
                r.options.threads,
                reports[0].options.threads,
                one / r.step
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => cmd_run(a),
        Command::Scenes(a) => cmd_scenes(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Inspect(a) => cmd_inspect(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let user = e.is::<SceneError>() || e.is::<RecordError>() || e.is::<BadInput>();
            eprintln!("ibrod: {e}");
            ExitCode::from(if user { 2 } else { 1 })
        }
    }
}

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
    /// Render a frame of a recording to PNG (or all frames to a GIF), without a screen.
    #[command(
        after_help = "Examples:\n  ibrod render recordings/loop.rrd --last -o loop.png\n  \
ibrod render recordings/loop.mcap --time 2 --view side -o loop-2s.png --triads\n  \
ibrod render recordings/loop.rrd --gif loop.gif --fps 15 --every 2"
    )]
    Render(RenderArgs),
    /// Plot the energy curves of a recording (paper Fig. 3).
    #[command(
        after_help = "Examples:\n  ibrod plot recordings/loop.rrd -o energy.png\n  ibrod plot recordings/loop.mcap -o energy-log.png --log"
    )]
    Plot(PlotArgs),
    /// Run a scene over the cartesian product of varied keys (JSON lines + CSV; resumable; shards).
    #[command(
        after_help = "Examples:\n  ibrod sweep loop --vary rod.twist=1pi..4.75pi:0.25pi --vary fluid.viscosity=0.01,0.1,1,10 --out results.jsonl --csv results.csv\n  \
ibrod sweep straight --vary rod.twist=3pi..4.5pi:0.5pi --set fluid.grid=32 --set kernel.width=0.3125 --jobs 2\n  \
ibrod sweep loop --vary rod.twist=1pi..4pi:1pi --shard 0/4 --out shard0.jsonl   # SLURM_ARRAY_TASK_ID/COUNT by default\n  \
ibrod sweep merge shard0.jsonl shard1.jsonl -o all.jsonl --csv all.csv\n\n\
Each point runs without recordings on a one-thread solver pool (bit-identical to --threads 1); --jobs points run at once.\n\
Each result line is written and flushed when its point finishes; rerunning the same command skips points already in --out
(a point that failed, e.g. unstable after two step halvings, counts as done: delete its line to retry it)."
    )]
    Sweep(SweepArgs),
    /// Find the critical twist by bisection between \"relaxes\" and \"buckles\".
    #[command(
        after_help = "Examples:\n  ibrod critical-twist --kappa 0 --viscosity 0.01\n  \
ibrod critical-twist --kappa 1.5 --viscosity 0.01 --lo 2pi --hi 3.5pi --tol 0.05pi\n  \
ibrod critical-twist --kappa 0 --viscosity 10 --set fluid.grid=32 --set kernel.width=0.3125 --set rod.points=60 --json\n\n\
Rule: a probe buckles when its final state has at least one self-contact site (loop, plectoneme, loop+plectoneme);\n\
it relaxes when it ends straight, ring or helix. Bisection stops when hi - lo <= tol; tau_c is the midpoint."
    )]
    CriticalTwist(CriticalArgs),
    /// Grid-convergence test: L2 norms of velocity differences between successive grids (paper §III).
    #[command(
        after_help = "Examples:\n  ibrod converge convergence --grids 32,64,128\n  ibrod converge convergence --grids 32,64,128 --schemes euler,midpoint --plot wp.png\n  ibrod converge loop --steps 0.01,0.005,0.0025,0.00125 --schemes euler,midpoint --time 1\n  ibrod converge convergence --grids 64,128,256 --time 0.28 --json\n\n\
Each refinement doubles fluid.grid and rod.points and halves time.step relative to the scene; kernel.width stays fixed in cm.\n\
The finer field is restricted to the coarser grid's points (every second point) and compared in the discrete L2 norm."
    )]
    Converge(ConvergeArgs),
    /// Reproduce the paper's claims R1-R13 and print a verdict per row.
    #[command(
        after_help = "Examples:\n  ibrod validate --quick\n  ibrod validate --full --json > validate.json\n  ibrod validate --full --rows R1,R4,R9\n\n\
--quick: 32³ grid, kernel.width 0.3125 cm, 60 rod points, dt 0.01 s, a subset of rows with looser criteria (a few minutes).\n\
--full: Table I (64³, c = h = 0.15625 cm, 120 points, dt 0.01 s); may take hours."
    )]
    Validate(ValidateArgs),
    /// Plot a sweep's results (JSON lines) against a varied key, one line per group.
    #[command(
        after_help = "Examples:\n  ibrod plot-sweep fig5.jsonl --x rod.twist --y energy.total --group rod.curvature --over-pi -o fig5.png\n  \
ibrod plot-sweep fig6.jsonl --x rod.twist --y helix_radius --group rod.curvature --over-pi --theory radius -o fig6r.png"
    )]
    PlotSweep(PlotSweepArgs),
    /// Measure the largest stable time step by bisection beside its estimate.
    #[command(
        after_help = "Examples:\n  ibrod stability\n  ibrod stability --grids 32 --moduli 54 --viscosities 0.01,1 --widths 1\n  ibrod stability --json > map.json"
    )]
    Stability(StabilityArgs),
    /// Time the step of the loop scene by stage against its FFT floor.
    #[command(
        after_help = "Examples:\n  ibrod bench\n  ibrod bench --grid 128 --threads 2\n  ibrod bench --schemes euler,midpoint --threads 1,2\n  ibrod bench --grid 32 --json\n  ibrod bench --fft-only --grid 128 --steps 20\n  ibrod bench --set fluid.advection=off"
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
struct RenderArgs {
    /// Recording file (.rrd or .mcap).
    file: PathBuf,
    /// Render the geometry frame of step N.
    #[arg(long, value_name = "N", conflicts_with_all = ["time", "last"])]
    step: Option<u64>,
    /// Render the geometry frame nearest to T seconds.
    #[arg(long, value_name = "T", conflicts_with = "last")]
    time: Option<f64>,
    /// Render the last frame (the default).
    #[arg(long)]
    last: bool,
    /// Output PNG.
    #[arg(short = 'o', long = "output", value_name = "PNG")]
    output: Option<PathBuf>,
    /// Also (or instead) write an animation of every K-th frame.
    #[arg(long, value_name = "GIF")]
    gif: Option<PathBuf>,
    /// Frames per second of the GIF.
    #[arg(long, default_value_t = 12.0)]
    fps: f64,
    /// Use every K-th geometry frame in the GIF.
    #[arg(long, default_value_t = 1)]
    every: usize,
    /// Draw the triads.
    #[arg(long)]
    triads: bool,
    /// Draw the D1 ribbon instead of the twist line.
    #[arg(long)]
    ribbon: bool,
    /// Camera preset: side, top or iso.
    #[arg(long, default_value = "iso")]
    view: String,
    /// Camera azimuth in degrees (replaces the preset's).
    #[arg(long)]
    azimuth: Option<f64>,
    /// Camera elevation in degrees (replaces the preset's).
    #[arg(long)]
    elevation: Option<f64>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 800)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 600)]
    height: u32,
}

#[derive(Args)]
struct PlotArgs {
    /// Recording file (.rrd or .mcap).
    file: PathBuf,
    /// Output PNG.
    #[arg(short = 'o', long = "output", value_name = "PNG")]
    output: PathBuf,
    /// Logarithmic energy axis.
    #[arg(long)]
    log: bool,
}

#[derive(Args)]
struct PlotSweepArgs {
    /// Results file written by `ibrod sweep --out` (JSON lines).
    file: PathBuf,
    /// Varied key on the x axis, e.g. rod.twist.
    #[arg(long)]
    x: String,
    /// Result field on the y axis (dotted path), e.g. energy.total, helix_radius, helix_pitch, reynolds.
    #[arg(long)]
    y: String,
    /// Varied key that splits the points into lines, e.g. rod.curvature.
    #[arg(long)]
    group: Option<String>,
    /// Divide x by π (for twist axes).
    #[arg(long)]
    over_pi: bool,
    /// Dashed theory lines: `radius` (κ/(κ²+τ²)) or `pitch` (τ/(κ²+τ²)), κ from the group key.
    #[arg(long)]
    theory: Option<String>,
    /// Logarithmic x axis.
    #[arg(long)]
    log_x: bool,
    /// Logarithmic y axis.
    #[arg(long)]
    log_y: bool,
    /// Title.
    #[arg(long, default_value = "")]
    title: String,
    /// Output PNG.
    #[arg(short = 'o', long = "output")]
    output: PathBuf,
}

#[derive(Args)]
struct StabilityArgs {
    /// Grids (cells per side).
    #[arg(long, value_delimiter = ',', default_value = "32,64")]
    grids: Vec<usize>,
    /// Shear = stretch moduli b.
    #[arg(long, value_delimiter = ',', default_value = "54,540,5400")]
    moduli: Vec<f64>,
    /// Viscosities μ.
    #[arg(long, value_delimiter = ',', default_value = "0.001,0.01,1,100,1000")]
    viscosities: Vec<f64>,
    /// Kernel widths in cells (c = K h).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    widths: Vec<usize>,
    /// Steps per probe run.
    #[arg(long, default_value_t = 300)]
    steps: u64,
    /// Geometric bisection steps after bracketing.
    #[arg(long, default_value_t = 4)]
    iterations: usize,
    /// Print JSON lines instead of a table.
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
    /// Time-stepping schemes (comma-separated), each measured in the same run.
    #[arg(long, value_delimiter = ',', default_value = "euler")]
    schemes: Vec<String>,
    /// Override a key of the benchmarked loop scene, e.g. --set
    /// fluid.advection=off (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Time only the 3D real transforms (one forward and one inverse,
    /// `--steps` times per thread count), e.g. to compare with FFTW
    /// (`scripts/fftw-compare.py`).
    #[arg(long)]
    fft_only: bool,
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

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Preset name or scene TOML file (default: loop).
    scene: Option<String>,
    /// Varied key: KEY=LO..HI:STEP or KEY=V1,V2,... (repeatable; cartesian product).
    #[arg(long = "vary", value_name = "KEY=VALUES")]
    vary: Vec<String>,
    /// Fixed override for every point, e.g. --set fluid.grid=32 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Results as JSON lines (appended; points already there are skipped).
    #[arg(long, value_name = "FILE", default_value = "results.jsonl")]
    out: PathBuf,
    /// Also write all results as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Points run concurrently (each on one solver thread; default: all cores).
    #[arg(long, value_name = "J")]
    jobs: Option<usize>,
    /// Run only points with index % N == I (default: SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// End time in seconds (overrides time.end).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    until: Option<f64>,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join shard result files into one.
    Merge(MergeArgs),
}

#[derive(Args)]
struct MergeArgs {
    /// Shard results (.jsonl).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Merged JSON-lines file.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    output: PathBuf,
    /// Also write the merged results as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

#[derive(Args)]
struct CriticalArgs {
    /// Intrinsic curvature kappa, 1/cm (several, comma-separated: one bisection each).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    kappa: Vec<f64>,
    /// Fluid viscosity mu, g/(cm s) (several, comma-separated: one bisection each).
    #[arg(long, value_delimiter = ',', default_value = "0.01")]
    viscosity: Vec<f64>,
    /// Plot τc/π against μ (log scale), one line per κ (paper Fig. 8).
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
    /// Lower bound of tau (e.g. 2pi).
    #[arg(long, default_value = "2pi")]
    lo: String,
    /// Upper bound of tau (e.g. 5pi).
    #[arg(long, default_value = "5pi")]
    hi: String,
    /// Stop when the bracket is this narrow (e.g. 0.05pi).
    #[arg(long, default_value = "0.05pi")]
    tol: String,
    /// Scene the probes start from (default: straight).
    #[arg(long, default_value = "straight")]
    scene: String,
    /// Override a scene key for every probe (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// End time of every probe, s (overrides time.end).
    #[arg(long, value_name = "T")]
    until: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ConvergeArgs {
    /// Preset name or scene TOML file (default: convergence).
    scene: Option<String>,
    /// Grids, each twice the previous.
    #[arg(long, value_delimiter = ',', default_value = "32,64,128")]
    grids: Vec<usize>,
    /// Comparison time, s (default: the scene's end time).
    #[arg(long, value_name = "T")]
    time: Option<f64>,
    /// Refine only the time step on the scene's grid, e.g. 0.01,0.005,0.0025 (replaces --grids).
    #[arg(long, value_delimiter = ',', value_name = "DT,DT")]
    steps: Vec<f64>,
    /// Time-stepping schemes, one whole study each (default: the scene's time.scheme).
    #[arg(long, value_delimiter = ',', value_name = "S,S")]
    schemes: Vec<String>,
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Plot the error of each grid (its difference to the next finer one) against its wall time.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
}

#[derive(Args)]
struct ValidateArgs {
    /// The quick subset (32³; a few minutes).
    #[arg(long, conflicts_with = "full")]
    quick: bool,
    /// Every row at Table I settings (hours).
    #[arg(long)]
    full: bool,
    /// Only these rows, e.g. R1,R4.
    #[arg(long, value_delimiter = ',')]
    rows: Vec<String>,
    /// Override a scene key in every run, after the mode's settings, e.g.
    /// --set rod.perturbation=0.01 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T")]
    threads: Option<usize>,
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

/// Shape class of a recorded frame, from its contacts and curvature.
fn frame_shape(
    frame: &ibrod::record::memory::GeometryFrame,
    spacing: f64,
    width: f64,
) -> ibrod::diagnostics::Shape {
    let sites = ibrod::diagnostics::contact_sites(&frame.positions, spacing, width);
    let mean = frame
        .strains
        .iter()
        .map(|o| (o.x * o.x + o.y * o.y).sqrt())
        .sum::<f64>()
        / frame.strains.len().max(1) as f64;
    ibrod::diagnostics::classify(&frame.positions, &sites, mean)
}

fn cmd_render(args: RenderArgs) -> Result<ExitCode> {
    use ibrod::render::{
        caption_lines, render_frame, render_frame_with, write_gif, Camera, RenderStyle, View,
    };
    if args.output.is_none() && args.gif.is_none() {
        return Err(BadInput("render: give -o OUT.png and/or --gif OUT.gif".into()).into());
    }
    if !(args.fps > 0.0 && args.fps <= 100.0)
        || args.every == 0
        || args.width < 64
        || args.height < 64
    {
        return Err(BadInput(
            "render: --fps must be in (0, 100], --every ≥ 1, --width/--height ≥ 64".into(),
        )
        .into());
    }
    let preset = args.view.parse().map_err(|_| {
        BadInput(format!(
            "--view {}: must be one of side, top, iso",
            args.view
        ))
    })?;
    let rec = ibrod::playback::read_recording(&args.file)?;
    if rec.geometry.is_empty() {
        return Err(BadInput(format!(
            "{}: the recording has no geometry frames (record.streams needs centerline)",
            args.file.display()
        ))
        .into());
    }
    let scene = Scene::from_toml(&rec.scene_toml, &args.file.display().to_string())
        .and_then(|s| s.validate())?;
    let width = scene.model.kernel_cells as f64 * scene.model.grid.h;
    let spacing = scene.model.geometry.length / (scene.model.geometry.points - 1) as f64;
    let style = RenderStyle {
        tube_radius: width,
        triads: args.triads,
        ribbon: args.ribbon,
        twist_line: !args.ribbon,
        ribbon_width: Some(scene.ribbon_width),
        triad_length: Some(scene.triad_length),
        box_side: Some(scene.model.grid.side),
        ..RenderStyle::default()
    };
    let view = View {
        preset,
        azimuth_deg: args.azimuth,
        elevation_deg: args.elevation,
        width: args.width,
        height: args.height,
    };
    let row_at = |step: u64| rec.scalars.iter().find(|r| r.step == step);
    let caption = |f: &ibrod::record::memory::GeometryFrame| {
        caption_lines(
            &rec.scene_name,
            f,
            row_at(f.step),
            Some(frame_shape(f, spacing, width)),
        )
    };
    if let Some(out) = &args.output {
        let frame = match (args.step, args.time) {
            (Some(n), _) => rec.geometry.iter().find(|f| f.step == n).ok_or_else(|| {
                BadInput(format!(
                    "--step {n}: no geometry frame at that step (steps {}..={})",
                    rec.geometry[0].step,
                    rec.geometry[rec.geometry.len() - 1].step
                ))
            })?,
            (None, Some(t)) => rec
                .geometry
                .iter()
                .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
                .unwrap_or(&rec.geometry[0]),
            _ => &rec.geometry[rec.geometry.len() - 1],
        };
        render_frame(frame, &view, &style, &caption(frame)).write_png(out)?;
        println!(
            "wrote {} (step {}, t = {:.4} s)",
            out.display(),
            frame.step,
            frame.time
        );
    }
    if let Some(gif) = &args.gif {
        let lines = caption(&rec.geometry[0]).len();
        let cam = Camera::for_frames(&rec.geometry, &view, &style, lines);
        let n = write_gif(
            rec.geometry
                .iter()
                .step_by(args.every)
                .map(|f| render_frame_with(f, &cam, &style, &caption(f))),
            args.fps,
            gif,
        )?;
        println!("wrote {} ({n} frames)", gif.display());
    }
    if rec.truncated {
        eprintln!(
            "ibrod: warning: {} was not finished (truncated); rendered what it holds",
            args.file.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_plot(args: PlotArgs) -> Result<ExitCode> {
    let rec = ibrod::playback::read_recording(&args.file)?;
    if rec.scalars.is_empty() {
        return Err(BadInput(format!(
            "{}: the recording has no energy rows (record.streams needs energies)",
            args.file.display()
        ))
        .into());
    }
    let title = format!("{}: energy vs time", rec.scene_name);
    ibrod::render::plot_energy(&rec.scalars, args.log, &title).write_png(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

fn cmd_plot_sweep(args: PlotSweepArgs) -> Result<ExitCode> {
    use ibrod::render::{plot_lines, Axes, Marker, Series};
    let text = std::fs::read_to_string(&args.file).map_err(|e| RecordError::Io {
        path: args.file.clone(),
        reason: e.to_string(),
    })?;
    let value_of = |rec: &serde_json::Value, key: &str| -> Option<f64> {
        rec["values"]
            .as_array()?
            .iter()
            .find(|v| v["key"] == key)
            .and_then(|v| v["number"].as_f64())
    };
    let field = |rec: &serde_json::Value| -> Option<f64> {
        args.y
            .split('.')
            .try_fold(rec, |v, k| v.get(k))
            .and_then(|v| v.as_f64().or_else(|| v.as_u64().map(|u| u as f64)))
    };
    let scale = if args.over_pi {
        std::f64::consts::PI
    } else {
        1.0
    };
    let mut groups: Vec<(f64, Vec<(f64, f64)>)> = Vec::new();
    let mut seen = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let Ok(rec) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        seen += 1;
        let Some(x) = value_of(&rec, &args.x) else {
            return Err(BadInput(format!(
                "--x {}: not a varied key of {}",
                args.x,
                args.file.display()
            ))
            .into());
        };
        let g = match &args.group {
            Some(k) => value_of(&rec, k).ok_or_else(|| {
                BadInput(format!(
                    "--group {k}: not a varied key of {}",
                    args.file.display()
                ))
            })?,
            None => 0.0,
        };
        if let Some(y) = field(&rec) {
            match groups.iter_mut().find(|(v, _)| *v == g) {
                Some((_, pts)) => pts.push((x / scale, y)),
                None => groups.push((g, vec![(x / scale, y)])),
            }
        }
    }
    if seen == 0 {
        return Err(BadInput(format!("{}: no result lines", args.file.display())).into());
    }
    let markers = [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Cross,
    ];
    let mut series = Vec::new();
    groups.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (k, (g, mut pts)) in groups.into_iter().enumerate() {
        let color = ibrod::render::PALETTE[k % ibrod::render::PALETTE.len()];
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let label = match &args.group {
            Some(key) => format!("{} = {g}", key.rsplit('.').next().unwrap_or(key)),
            None => args.y.clone(),
        };
        if let Some(th) = &args.theory {
            let curve: Vec<(f64, f64)> = (0..=100)
                .map(|t| {
                    let lo = pts.first().map(|p| p.0).unwrap_or(0.0);
                    let hi = pts.last().map(|p| p.0).unwrap_or(1.0);
                    let x = lo + (hi - lo) * t as f64 / 100.0;
                    let tau = x * scale;
                    let d = g * g + tau * tau;
                    (x, if th == "pitch" { tau / d } else { g / d })
                })
                .collect();
            if th != "radius" && th != "pitch" {
                return Err(BadInput(format!("--theory {th}: must be radius or pitch")).into());
            }
            series.push(
                Series::from_points(format!("theory κ = {g}"), &curve)
                    .dashed()
                    .color(color),
            );
        }
        series.push(
            Series::from_points(label, &pts)
                .marker(markers[k % markers.len()])
                .color(color),
        );
    }
    let axes = Axes {
        title: args.title.clone(),
        x_label: if args.over_pi {
            format!("{} / π", args.x)
        } else {
            args.x.clone()
        },
        y_label: args.y.clone(),
        log_x: args.log_x,
        log_y: args.log_y,
        ..Axes::default()
    };
    plot_lines(&series, &axes).write_png(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

fn cmd_stability(args: StabilityArgs) -> Result<ExitCode> {
    use ibrod::study::stability::{case_scene, measure, StabilityCase, StabilityRow};
    if args.steps == 0 {
        return Err(BadInput("--steps 0: must be at least 1".into()).into());
    }
    let mut cases = Vec::new();
    for &grid in &args.grids {
        for &kernel_cells in &args.widths {
            for &modulus in &args.moduli {
                for &viscosity in &args.viscosities {
                    let case = StabilityCase {
                        modulus,
                        viscosity,
                        grid,
                        kernel_cells,
                    };
                    case_scene(&case, 0.01)?;
                    cases.push(case);
                }
            }
        }
    }
    if !args.json {
        println!(
            "stability map: loop scene, {} fixed steps per probe, bisection ×{}",
            args.steps, args.iterations
        );
        println!("{}", StabilityRow::header());
    }
    let mut missed = 0;
    let mut too_large = 0;
    for case in &cases {
        let row = measure(case, args.steps, args.iterations)?;
        missed += usize::from(!row.estimate_ok());
        too_large += usize::from(row.estimate_too_large());
        if args.json {
            println!("{}", row.json());
        } else {
            println!("{}", row.text());
        }
    }
    if !args.json {
        println!(
            "{} of {} estimates within [limit/3, limit]; {too_large} above the limit",
            cases.len() - missed,
            cases.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_bench(args: BenchArgs) -> Result<ExitCode> {
    if args.steps == 0 || args.threads.contains(&0) {
        return Err(BadInput("--steps and --threads must be at least 1".into()).into());
    }
    let mut schemes = Vec::new();
    for name in &args.schemes {
        let scheme = ibrod::model::Scheme::from_name(name).ok_or_else(|| {
            BadInput(format!(
                "--schemes {name}: must be euler or midpoint (comma-separated)"
            ))
        })?;
        schemes.push(scheme);
    }
    if args.fft_only {
        if args.grid < 4 || args.grid % 2 != 0 {
            return Err(BadInput(format!(
                "--grid {}: must be an even number of at least 4",
                args.grid
            ))
            .into());
        }
        let mut all = Vec::new();
        for &t in &args.threads {
            let times = ibrod::study::bench::fft_times(args.grid, t, args.steps)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            if !args.json {
                print!("{}", times.text());
            }
            all.push(times.json());
        }
        if args.json {
            println!("{}", serde_json::to_string_pretty(&all)?);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let mut reports = Vec::new();
    for &scheme in &schemes {
        for &t in &args.threads {
            let opts = ibrod::study::bench::BenchOptions {
                grid: args.grid,
                points: args.points,
                threads: t,
                steps: args.steps,
                recording: !args.no_recording,
                scheme,
                sets: args.set.clone(),
                ..Default::default()
            };
            ibrod::study::bench::bench_scene(&opts)?;
            let report = ibrod::study::bench::bench(&opts).map_err(|e| anyhow::anyhow!("{e}"))?;
            if !args.json {
                print!("{}", report.text());
            }
            reports.push(report);
        }
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&reports.iter().map(|r| r.json()).collect::<Vec<_>>())?
        );
    } else {
        let find = |scheme, threads| {
            reports
                .iter()
                .find(|r| r.options.scheme == scheme && r.options.threads == threads)
        };
        for r in &reports {
            let (scheme, threads) = (r.options.scheme, r.options.threads);
            if let Some(one) =
                find(scheme, args.threads[0]).filter(|o| o.options.threads != threads)
            {
                println!(
                    "{}: speed-up {} threads over {}: {:.2}x",
                    scheme.name(),
                    threads,
                    one.options.threads,
                    one.step / r.step
                );
            }
            if let Some(base) = find(schemes[0], threads).filter(|b| b.options.scheme != scheme) {
                println!(
                    "{} step / {} step at {} thread(s): {:.2}",
                    scheme.name(),
                    base.options.scheme.name(),
                    threads,
                    r.step / base.step
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn study_err(e: ibrod::error::StudyError) -> anyhow::Error {
    if e.is_user() {
        BadInput(e.to_string()).into()
    } else {
        anyhow::anyhow!("{e}")
    }
}

fn pi_multiple(flag: &str, s: &str) -> Result<f64> {
    ibrod::scene::parse_number_text(s)
        .map(|v| v / std::f64::consts::PI)
        .ok_or_else(|| {
            BadInput(format!(
                "{flag} {s}: expected a twist like 2pi, 0.05pi or 6.28"
            ))
            .into()
        })
}

fn cmd_sweep(args: SweepArgs) -> Result<ExitCode> {
    use ibrod::study::sweep;
    if let Some(SweepCommand::Merge(m)) = args.command {
        let n = sweep::merge(&m.inputs, &m.output, m.csv.as_deref()).map_err(study_err)?;
        println!("merged {n} points into {}", m.output.display());
        return Ok(ExitCode::SUCCESS);
    }
    let vary = args
        .vary
        .iter()
        .map(|v| sweep::Vary::parse(v))
        .collect::<Result<Vec<_>, _>>()
        .map_err(study_err)?;
    let shard = match &args.shard {
        Some(s) => sweep::parse_shard(s).map_err(study_err)?,
        None => sweep::slurm_shard()
            .transpose()
            .map_err(study_err)?
            .unwrap_or((0, 1)),
    };
    if args.jobs == Some(0) {
        return Err(BadInput("--jobs 0: must be at least 1".into()).into());
    }
    if let Some(t) = args.until {
        if !(t > 0.0 && t.is_finite()) {
            return Err(
                BadInput(format!("--until {t}: must be a positive number of seconds")).into(),
            );
        }
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    }
    let opts = sweep::SweepOptions {
        scene: args.scene.unwrap_or_else(|| "loop".into()),
        sets: args.set,
        vary,
        out: args.out,
        csv: args.csv,
        jobs: args.jobs.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        }),
        shard,
        until: args.until,
        interrupt: Some(interrupt),
    };
    let r = sweep::run_sweep(&opts, &|line| eprintln!("{line}")).map_err(study_err)?;
    println!(
        "sweep: {} points in total, {} in shard {}/{}, {} already done, {} run now ({} failed){}; results in {}{}",
        r.total,
        r.in_shard,
        shard.0,
        shard.1,
        r.skipped,
        r.ran,
        r.failed,
        if r.interrupted { ", interrupted: rerun to resume" } else { "" },
        opts.out.display(),
        opts.csv.as_ref().map(|c| format!(" and {}", c.display())).unwrap_or_default()
    );
    Ok(if r.interrupted {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

fn cmd_critical(args: CriticalArgs) -> Result<ExitCode> {
    use ibrod::render::{plot_lines, Axes, Marker, Series, PALETTE};
    threads(args.threads)?;
    let (lo, hi, tol) = (
        pi_multiple("--lo", &args.lo)?,
        pi_multiple("--hi", &args.hi)?,
        pi_multiple("--tol", &args.tol)?,
    );
    let json = args.json;
    let mut results = Vec::new();
    for &kappa in &args.kappa {
        for &viscosity in &args.viscosity {
            let opts = ibrod::study::critical::CriticalOptions {
                scene: args.scene.clone(),
                kappa,
                viscosity,
                lo,
                hi,
                tol,
                sets: args.set.clone(),
                until: args.until,
            };
            let r = ibrod::study::critical::critical_twist(&opts, &mut |p| {
                if !json {
                    eprintln!(
                        "κ = {kappa}, μ = {viscosity}: probe tau = {:.4}pi -> {} ({} contact sites) in {:.1} s",
                        p.tau_over_pi, p.shape, p.contacts, p.wall_seconds
                    )
                }
            })
            .map_err(study_err)?;
            if json {
                println!("{}", serde_json::to_string(&r.json())?);
            } else {
                print!("{}", r.text());
            }
            results.push((kappa, viscosity, r));
        }
    }
    if let Some(out) = &args.plot {
        let mut series = Vec::new();
        for (k, &kappa) in args.kappa.iter().enumerate() {
            let pts: Vec<(f64, f64)> = results
                .iter()
                .filter(|(kk, _, _)| *kk == kappa)
                .filter_map(|(_, mu, r)| r.tau_c().map(|t| (*mu, t)))
                .collect();
            series.push(
                Series::from_points(format!("κ = {kappa}"), &pts)
                    .marker(
                        [
                            Marker::Circle,
                            Marker::Square,
                            Marker::Triangle,
                            Marker::Cross,
                        ][k % 4],
                    )
                    .color(PALETTE[k % PALETTE.len()]),
            );
        }
        let axes = Axes {
            title: "critical twist vs viscosity".into(),
            x_label: "viscosity μ (g/(cm s))".into(),
            y_label: "τc / π".into(),
            log_x: true,
            ..Axes::default()
        };
        plot_lines(&series, &axes).write_png(out)?;
        if !json {
            println!("wrote {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_converge(args: ConvergeArgs) -> Result<ExitCode> {
    threads(args.threads)?;
    let opts = ibrod::study::converge::ConvergeOptions {
        scene: args.scene.unwrap_or_else(|| "convergence".into()),
        sets: args.set,
        grids: args.grids,
        steps: args.steps,
        time: args.time,
        schemes: args.schemes,
    };
    let json = args.json;
    let results = ibrod::study::converge::converge_schemes(&opts, &mut |g| {
        if !json {
            eprintln!(
                "{}: grid {}³, {} points, dt {:.3e}: {} steps in {:.1} s",
                g.scheme, g.grid, g.points, g.dt, g.steps, g.wall_seconds
            )
        }
    })
    .map_err(study_err)?;
    if json {
        let v: Vec<_> = results.iter().map(|r| r.json()).collect();
        let out = match v.as_slice() {
            [one] => one.clone(),
            _ => serde_json::json!({ "schemes": v }),
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        for r in &results {
            print!("{}", r.text());
        }
    }
    if let Some(out) = &args.plot {
        use ibrod::render::{plot_lines, Axes, Marker, Series};
        let markers = [Marker::Circle, Marker::Square, Marker::Triangle];
        let series: Vec<Series> = results
            .iter()
            .zip(markers.iter().cycle())
            .map(|(r, m)| {
                let pts: Vec<(f64, f64)> = r
                    .differences
                    .iter()
                    .filter_map(|d| {
                        r.runs
                            .iter()
                            .find(|g| g.grid == d.coarse && g.dt == d.coarse_dt)
                            .map(|g| (g.wall_seconds.max(1e-3), d.total))
                    })
                    .collect();
                Series::from_points(r.scheme, &pts).marker(*m)
            })
            .collect();
        let axes = Axes {
            title: "work-precision".into(),
            x_label: "wall time of the run (s)".into(),
            y_label: "L2 velocity difference".into(),
            log_x: true,
            log_y: true,
            ..Axes::default()
        };
        plot_lines(&series, &axes).write_png(out)?;
        if !json {
            println!("wrote {}", out.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_validate(args: ValidateArgs) -> Result<ExitCode> {
    use ibrod::study::validate;
    threads(args.threads)?;
    let mode = if args.full {
        validate::Mode::Full
    } else {
        validate::Mode::Quick
    };
    let json = args.json;
    // Each row on stderr as it finishes (stdout stays clean JSON with --json).
    let report = validate::validate(mode, &args.rows, &args.sets, &mut |row| {
        if json {
            eprintln!(
                "{} {} in {:.0} s: {}",
                row.row,
                row.verdict.name(),
                row.seconds,
                row.ibrod
            )
        } else {
            eprintln!("{} {} in {:.0} s", row.row, row.verdict.name(), row.seconds)
        }
    })
    .map_err(study_err)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report.json())?);
    } else {
        print!("{}", report.text());
    }
    Ok(if report.all_pass() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e)
            if matches!(
                e.kind(),
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
            ) =>
        {
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            // One line: clap's first line, without the usage block.
            let text = e.render().to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("invalid arguments")
                .trim_start_matches("error: ");
            eprintln!("ibrod: {first} (see ibrod --help)");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => cmd_run(a),
        Command::Scenes(a) => cmd_scenes(a),
        Command::Bench(a) => cmd_bench(a),
        Command::Stability(a) => cmd_stability(a),
        Command::PlotSweep(a) => cmd_plot_sweep(a),
        Command::Sweep(a) => cmd_sweep(a),
        Command::CriticalTwist(a) => cmd_critical(a),
        Command::Converge(a) => cmd_converge(a),
        Command::Validate(a) => cmd_validate(a),
        Command::Inspect(a) => cmd_inspect(a),
        Command::Render(a) => cmd_render(a),
        Command::Plot(a) => cmd_plot(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let user = e.is::<SceneError>()
                || e.is::<RecordError>()
                || e.is::<BadInput>()
                || e.is::<ibrod::render::RenderError>();
            eprintln!("ibrod: {e}");
            ExitCode::from(if user { 2 } else { 1 })
        }
    }
}

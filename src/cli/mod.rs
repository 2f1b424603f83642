//! The `ibrod` command line: one module per group of commands. Each parses,
//! validates and wires: it calls the library and prints, and makes no
//! decision a test cannot reach in the library.

pub mod export;
pub mod live;
pub mod perf;
pub mod run;
pub mod studies;
pub mod values;
pub mod view;

use anyhow::Result;
use clap::{Parser, Subcommand};
use ibrod::error::{RecordError, SceneError};
use ibrod::model::FluidModel;
use ibrod::scene::{Scene, ValidScene};
use std::process::ExitCode;

use export::ExportArgs;
use perf::{BenchArgs, CalibrateArgs, StabilityArgs};
use run::{RunArgs, ScenesArgs};
use studies::{ConvergeArgs, CriticalArgs, SweepArgs, ValidateArgs};
use view::{InspectArgs, PlotArgs, PlotSweepArgs, RenderArgs};

#[derive(Parser)]
#[command(
    name = "ibrod",
    version,
    about = "Elastic rod with intrinsic curvature and twist in a viscous fluid (generalized immersed boundary method)",
    long_about = "ibrod simulates a Kirchhoff rod with intrinsic curvature and twist immersed in a viscous \
incompressible fluid (Lim, Phys. Fluids 2010): the paper's periodic box, with inertia (Navier-Stokes) or in creeping flow, \
or unbounded creeping flow (fluid.model); it records every step to Rerun (.rrd) or MCAP files.\n\n\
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
        after_help = "Examples:\n  ibrod scenes\n  ibrod scenes --reference\n  ibrod scenes --reference --markdown > docs/scenes.md\n  ibrod scenes --show loop"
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
    /// Plot the energy curves of a recording (paper Fig. 3), its topology or any recorded quantities against time.
    #[command(
        after_help = "Examples:\n  ibrod plot recordings/loop.rrd -o energy.png\n  ibrod plot recordings/loop.mcap -o energy-log.png --log-y\n  \
ibrod plot recordings/loop.mcap --topology -o topology.png\n  ibrod plot recordings/loop.mcap --field twist,writhe -o tw-wr.png\n  \
ibrod plot --runs a.mcap b.mcap --field energy/elastic --label 'mu = 0.01' --label 'mu = 0.1' -o runs.png
  ibrod plot --runs t1.mcap t2.mcap --field ends/extension --against ends/imposed_turns -o hat.png"
    )]
    Plot(PlotArgs),
    /// Export a recording's numbers: positions, triads, strains, energies, diagnostics as CSV, NumPy (.npz) or Parquet.
    #[command(
        after_help = "Examples:\n  ibrod export recordings/loop.mcap -o loop.csv\n  \
ibrod export recordings/loop.mcap --fields energies,diagnostics -o loop-energy.parquet\n  \
ibrod export recordings/loop.rrd -o loop.npz --every 5 --time 1..3\n  \
ibrod export part.mcap part-from-150.mcap -o whole.npz   # the pieces of a resumed run, as one\n\n\
A .csv or .parquet file holds one table: one row per frame and point (step, time, point, x, y, z, d1x ... d3z,\n\
omega1, omega2, omega3), or one row per scalar row (step, time, energy_bend, ..., writhe, ...). An .npz file\n\
holds both as arrays (positions: frames x points x 3). Columns: docs/analysis.md."
    )]
    Export(ExportArgs),
    /// Run a scene over the cartesian product of varied keys (JSON lines + CSV; resumable; shards).
    #[command(
        after_help = "Examples:\n  ibrod sweep loop --vary rod.twist=1pi..4.75pi:0.25pi --vary fluid.viscosity=0.01,0.1,1,10 --out results.jsonl --csv results.csv\n  \
ibrod sweep straight --vary rod.twist=3pi..4.5pi:0.5pi --set fluid.grid=32 --set kernel.width=0.3125 --threads 2\n  \
ibrod sweep loop --vary rod.twist=1pi..4pi:1pi --shard 0/4 --out shard0.jsonl   # SLURM_ARRAY_TASK_ID/COUNT by default\n  \
ibrod sweep merge shard0.jsonl shard1.jsonl -o all.jsonl --csv all.csv\n\n\
Each point runs without recordings on a one-thread solver pool (bit-identical to --threads 1); --threads points run at once.\n\
Each result line is written and flushed when its point finishes; rerunning the same command skips points already in --out
(a point that failed, e.g. unstable after two step halvings, counts as done: delete its line to retry it)."
    )]
    Sweep(SweepArgs),
    /// Find the critical twist by bisection between "relaxes" and "buckles".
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
        after_help = "Examples:\n  ibrod converge convergence --grids 32,64,128\n  ibrod converge convergence --grids 32,64,128 --schemes euler,midpoint --plot wp.png\n  ibrod converge loop --time-steps 0.01,0.005,0.0025,0.00125 --schemes euler,midpoint --until 1\n  ibrod converge convergence --grids 64,128,256 --until 0.28 --json\n\n\
Each refinement doubles fluid.grid and rod.points and halves time.step relative to the scene; kernel.width stays fixed in cm (or c = K h on every grid with --kernel-cells K).\n\
The finer field is restricted to the coarser grid's points (every second point) and compared in the discrete L2 norm."
    )]
    Converge(ConvergeArgs),
    /// Reproduce the paper's claims R1-R13 and the closed-ring checks C1-C3, and print a verdict per row.
    #[command(
        after_help = "Examples:\n  ibrod validate --quick\n  ibrod validate --full --json > validate.json\n  ibrod validate --full --rows R1,R4,R9\n\n\
--quick: 32³ grid, kernel.width 0.3125 cm, 60 rod points, midpoint scheme at dt 0.02 s, a subset of rows with looser criteria (a few minutes).\n\
--full: Table I (64³, c = h = 0.15625 cm, 120 points, midpoint scheme at dt 0.02 s, tilt and noise 1e-4; runs at μ ≥ 1: euler at the auto step until at rest, capped at 1000 μ·s (μ in g/(cm s) times seconds: 1000 s at μ = 1), a bisection probe at 200 μ·s); may take hours."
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
    /// Time the step of the loop scene by stage against its FFT floor (the time of the step's 3D transforms alone).
    #[command(
        after_help = "Examples:\n  ibrod bench\n  ibrod bench --grid 128 --threads 2\n  ibrod bench --schemes euler,midpoint --threads 1,2\n  ibrod bench --grid 32 --json\n  ibrod bench --fft-only --grid 128 --timed-steps 20\n  ibrod bench --set fluid.advection=off"
    )]
    Bench(BenchArgs),
    /// The drag of a straight rod in both engines (the immersed boundary rod
    /// in periodic boxes, extrapolated to no box) and the blob ε that makes
    /// the creeping-flow rod the same rod.
    #[command(
        after_help = "Examples:\n  ibrod calibrate\n  ibrod calibrate --boxes 10,20 --kernel-cells 2 --json"
    )]
    Calibrate(CalibrateArgs),
}

/// An error that is the user's input: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

pub fn load_scene(name: Option<&str>, sets: &[String]) -> Result<ValidScene, SceneError> {
    let mut scene = Scene::load(name.unwrap_or("loop"))?;
    for s in sets {
        scene.set(s)?;
    }
    scene.validate()
}

pub fn threads(n: Option<usize>) -> Result<()> {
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

/// Checks the output paths of a command (flag, path) before any work
/// starts: each can be written ([`ibrod::output::prepare_output`]), no two
/// are one file, and no other ibrod is writing one of them. Returns their
/// locks, to be held until the command ends.
pub fn check_outputs(
    list: &[(&str, Option<&std::path::Path>)],
) -> Result<Vec<ibrod::output::Lock>, ibrod::output::OutputError> {
    let given: Vec<(&str, &std::path::Path)> = list
        .iter()
        .filter_map(|(f, p)| p.map(|p| (*f, p)))
        .collect();
    for (flag, path) in &given {
        ibrod::output::prepare_output(flag, path)?;
    }
    ibrod::output::distinct(&given)?;
    ibrod::output::lock_all(&given)
}

/// Refuses an output whose name is not of the format it is written in:
/// each (flag, path, extensions) ([`ibrod::output::require_extension`]).
pub fn check_formats(
    list: &[(&str, Option<&std::path::Path>, &[&str])],
) -> Result<(), ibrod::output::OutputError> {
    for (flag, path, exts) in list {
        if let Some(p) = path {
            ibrod::output::require_extension(flag, p, exts)?;
        }
    }
    Ok(())
}

/// The scene file a command reads, when SCENE names a file rather than a
/// preset: no output may write over it.
pub fn scene_file(scene: Option<&str>) -> Vec<std::path::PathBuf> {
    scene
        .map(std::path::PathBuf::from)
        .filter(|p| p.is_file())
        .into_iter()
        .collect()
}

/// Writes a picture as PNG to `path` (named by `flag`) whole or not at all
/// ([`ibrod::output::write_atomic`]).
pub fn write_png(flag: &str, path: &std::path::Path, image: &ibrod::render::Image) -> Result<()> {
    let mut bytes = Vec::new();
    image
        .encode_png(&mut bytes)
        .map_err(|e| anyhow::anyhow!("{flag} {}: {e}", path.display()))?;
    ibrod::output::write_atomic(flag, path, &bytes)?;
    Ok(())
}

pub fn study_err(e: ibrod::error::StudyError) -> anyhow::Error {
    if e.is_user() {
        BadInput(e.to_string()).into()
    } else {
        anyhow::anyhow!("{e}")
    }
}

pub fn pi_multiple(flag: &str, s: &str) -> Result<f64> {
    ibrod::scene::parse_number_text(s)
        .map(|v| v / std::f64::consts::PI)
        .ok_or_else(|| {
            BadInput(format!(
                "{flag} {s}: expected a twist like 2pi, 0.05pi or 6.28"
            ))
            .into()
        })
}

/// clap reports a value it took for an argument (a negative count such as
/// `--steps -4`) without the flag it was meant for; name the flag, from the
/// command line, as `--steps -4: `.
/// clap's refusal in one line that names the flag: for a value clap took
/// for an unknown argument (a negative number, which clap reads as a flag),
/// `--steps -4: must not be negative`; otherwise clap's first line, after
/// the flag the stray value followed.
fn clap_refusal(e: &clap::Error) -> String {
    use clap::error::{ContextKind, ContextValue};
    let text = e.render().to_string();
    let mut lines = text.lines();
    let mut first = lines
        .next()
        .unwrap_or("invalid arguments")
        .trim_start_matches("error: ")
        .to_string();
    // A line that ends in a colon lists what it means on the lines below
    // (the missing arguments): keep them on the one line.
    if first.ends_with(':') {
        let items: Vec<&str> = lines
            .take_while(|l| !l.trim().is_empty())
            .map(str::trim)
            .collect();
        first = format!("{first} {}", items.join(", "));
    }
    // A value a flag's parser refused ([`values`]): `--until nan: must be …`,
    // the same words for `--until=nan` and `--until nan`.
    if e.kind() == clap::error::ErrorKind::ValueValidation {
        if let (Some(ContextValue::String(arg)), Some(ContextValue::String(value))) = (
            e.get(ContextKind::InvalidArg),
            e.get(ContextKind::InvalidValue),
        ) {
            let flag = arg.split_whitespace().next().unwrap_or(arg);
            let why = std::error::Error::source(e).map_or(first, |s| s.to_string());
            return format!("{} {value}: {why}", flag.trim_end_matches(','));
        }
    }
    let Some(ContextValue::String(arg)) = e.get(ContextKind::InvalidArg) else {
        return first;
    };
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == arg) {
        Some(i) if i > 1 && args[i - 1].starts_with("--") && !arg.starts_with("--") => {
            let flag = &args[i - 1];
            if arg.parse::<f64>().is_ok_and(|v| v < 0.0) {
                format!("{flag} {arg}: must not be negative")
            } else {
                format!("{flag} {arg}: {first}")
            }
        }
        _ => first,
    }
}

/// The environment variable that makes `ibrod` parse its command line and
/// exit without running anything: 0 when clap accepts it, 2 with clap's
/// one-line refusal otherwise (`tests/suite/docs.rs` checks every command the
/// documentation quotes this way).
pub const PARSE_ONLY: &str = "IBROD_PARSE_ONLY";

/// True when [`PARSE_ONLY`] is set to anything but empty or `0`.
fn parse_only() -> bool {
    std::env::var_os(PARSE_ONLY).is_some_and(|v| !v.is_empty() && v != "0")
}

/// The exit code of a command whose output was cut short by its reader
/// (`ibrod inspect … | head`): 128 + SIGPIPE, as shells report a command
/// the closed pipe ended.
pub const EXIT_BROKEN_PIPE: i32 = 141;

/// Ends the process quietly when standard output or error is a pipe its
/// reader closed. Rust ignores SIGPIPE, so the print macros panic on the
/// closed pipe instead; this hook turns that one panic, wherever in the
/// commands a print meets it, into a quiet exit.
fn quiet_on_broken_pipe() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let text = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.starts_with("failed printing to std") && text.contains("Broken pipe") {
            std::process::exit(EXIT_BROKEN_PIPE);
        }
        previous(info);
    }));
}

/// Parse the command line, run the command, map errors to exit codes
/// (2: the input; 1: the run).
pub fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let cli = match Cli::try_parse() {
        Ok(_) if parse_only() => return ExitCode::SUCCESS,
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
            // One line, without the usage block.
            eprintln!("ibrod: {} (see ibrod --help)", clap_refusal(&e));
            return ExitCode::from(2);
        }
    };
    // One handler for the process (SIGINT, SIGTERM): every long loop of
    // the library reads the request, stops after its step and keeps what
    // it finished; the command exits 130.
    let _ = ctrlc::set_handler(ibrod::interrupt::request);
    let result = match cli.command.unwrap_or(Command::Run(RunArgs::default())) {
        Command::Run(a) => run::run(a),
        Command::Scenes(a) => run::scenes(a),
        Command::Bench(a) => perf::bench(a),
        Command::Stability(a) => perf::stability(a),
        Command::Calibrate(a) => perf::calibrate(a),
        Command::PlotSweep(a) => view::plot_sweep(a),
        Command::Sweep(a) => studies::sweep(a),
        Command::CriticalTwist(a) => studies::critical(a),
        Command::Converge(a) => studies::converge(a),
        Command::Validate(a) => studies::validate(a),
        Command::Inspect(a) => view::inspect(a),
        Command::Render(a) => view::render(a),
        Command::Plot(a) => view::plot(a),
        Command::Export(a) => export::export(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let user = e.is::<SceneError>()
                || e.is::<ibrod::error::CheckpointError>()
                || e.is::<ibrod::error::StartError>()
                || e.is::<RecordError>()
                || e.is::<ibrod::output::OutputError>()
                || e.is::<BadInput>()
                || e.is::<ibrod::render::RenderError>();
            eprintln!("ibrod: {e}");
            ExitCode::from(if user { 2 } else { 1 })
        }
    }
}

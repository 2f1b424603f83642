//! The `ibrod` command line: one module per group of commands. Each parses,
//! validates and wires: it calls the library and prints, and makes no
//! decision a test cannot reach in the library.

pub mod perf;
pub mod run;
pub mod studies;
pub mod view;

use anyhow::Result;
use clap::{Parser, Subcommand};
use ibrod::error::{RecordError, SceneError};
use ibrod::model::FluidModel;
use ibrod::scene::{Scene, ValidScene};
use std::process::ExitCode;

use perf::{BenchArgs, CalibrateArgs, StabilityArgs};
use run::{RunArgs, ScenesArgs};
use studies::{ConvergeArgs, CriticalArgs, SweepArgs, ValidateArgs};
use view::{InspectArgs, PlotArgs, PlotSweepArgs, RenderArgs};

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
        after_help = "Examples:\n  ibrod converge convergence --grids 32,64,128\n  ibrod converge convergence --grids 32,64,128 --schemes euler,midpoint --plot wp.png\n  ibrod converge loop --steps 0.01,0.005,0.0025,0.00125 --schemes euler,midpoint --time 1\n  ibrod converge convergence --grids 64,128,256 --time 0.28 --json\n\n\
Each refinement doubles fluid.grid and rod.points and halves time.step relative to the scene; kernel.width stays fixed in cm (or c = K h on every grid with --kernel-cells K).\n\
The finer field is restricted to the coarser grid's points (every second point) and compared in the discrete L2 norm."
    )]
    Converge(ConvergeArgs),
    /// Reproduce the paper's claims R1-R13 and print a verdict per row.
    #[command(
        after_help = "Examples:\n  ibrod validate --quick\n  ibrod validate --full --json > validate.json\n  ibrod validate --full --rows R1,R4,R9\n\n\
--quick: 32³ grid, kernel.width 0.3125 cm, 60 rod points, midpoint scheme at dt 0.02 s, a subset of rows with looser criteria (a few minutes).\n\
--full: Table I (64³, c = h = 0.15625 cm, 120 points, midpoint scheme at dt 0.02 s, tilt and noise 1e-4; runs at μ ≥ 1: euler at the auto step until at rest, capped at 1000 μ s, a bisection probe at 200 μ s); may take hours."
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

/// Checks each given output path (flag, path) before any work starts
/// ([`ibrod::output::prepare_output`]).
pub fn check_outputs(
    list: &[(&str, Option<&std::path::Path>)],
) -> Result<(), ibrod::output::OutputError> {
    for (flag, path) in list {
        if let Some(p) = path {
            ibrod::output::prepare_output(flag, p)?;
        }
    }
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

/// Parse the command line, run the command, map errors to exit codes
/// (2: the input; 1: the run).
pub fn main() -> ExitCode {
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
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let user = e.is::<SceneError>()
                || e.is::<ibrod::error::CheckpointError>()
                || e.is::<RecordError>()
                || e.is::<ibrod::output::OutputError>()
                || e.is::<BadInput>()
                || e.is::<ibrod::render::RenderError>();
            eprintln!("ibrod: {e}");
            ExitCode::from(if user { 2 } else { 1 })
        }
    }
}

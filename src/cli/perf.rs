//! The solver's limits: `bench` and `stability`.
use super::*;
use anyhow::Result;
use clap::Args;
use std::process::ExitCode;

#[derive(Args)]
pub struct StabilityArgs {
    /// Grids (cells per side).
    #[arg(long, value_delimiter = ',', default_value = "32,64", allow_hyphen_values = true, value_parser = values::count)]
    grids: Vec<usize>,
    /// Shear = stretch moduli b.
    #[arg(long, value_delimiter = ',', default_value = "54,540,5400", allow_hyphen_values = true, value_parser = values::positive)]
    moduli: Vec<f64>,
    /// Viscosities μ.
    #[arg(long, value_delimiter = ',', default_value = "0.001,0.01,1,100,1000", allow_hyphen_values = true, value_parser = values::positive)]
    viscosities: Vec<f64>,
    /// Kernel widths in cells (c = K h).
    #[arg(long, value_delimiter = ',', default_value = "1,2", allow_hyphen_values = true, value_parser = values::count)]
    widths: Vec<usize>,
    /// Time-stepping schemes (comma-separated): one map each.
    #[arg(long, value_delimiter = ',', default_value = "euler,midpoint")]
    schemes: Vec<String>,
    /// Fluid models (comma-separated: navier-stokes, stokes or
    /// stokes-periodic): one map each; with the creeping-flow models the
    /// kernel width sets the default blob.
    #[arg(long, value_delimiter = ',', default_value = "navier-stokes")]
    fluid_models: Vec<FluidModel>,
    /// Scenes probed (comma-separated): `loop` (the loop scene) and
    /// `twisted-ring` (the closed ring).
    #[arg(long, value_delimiter = ',', default_value = "loop")]
    scenes: Vec<String>,
    /// Steps per probe run: long enough for the slow instabilities (a
    /// creeping rod's limit falls as it deforms; above the inertial limit
    /// the Crank-Nicolson schemes' viscous modes grow slowly, over 10 000
    /// steps and more at μ = 100), so that a probe's verdict is the run's.
    #[arg(long = "probe-steps", alias = "steps", default_value_t = 3000, allow_hyphen_values = true, value_parser = values::count_u64)]
    steps: u64,
    /// Geometric bisection steps after bracketing.
    #[arg(long, default_value_t = 4, allow_hyphen_values = true, value_parser = values::index)]
    iterations: usize,
    /// Print JSON lines instead of a table.
    #[arg(long)]
    json: bool,
    /// Measure nothing: read a map written with --json and score it with
    /// today's estimate and automatic step.
    #[arg(long, value_name = "JSONL")]
    rescore: Option<std::path::PathBuf>,
}

#[derive(Args)]
pub struct CalibrateArgs {
    /// Viscosity μ, g/(cm s).
    #[arg(long, default_value_t = 100.0, allow_hyphen_values = true, value_parser = values::positive)]
    viscosity: f64,
    /// Sides of the periodic boxes, cm, at the same mesh width (the
    /// largest, 256³, takes a few minutes and about 1.5 GB).
    #[arg(long, value_delimiter = ',', default_value = "10,15,20,30,40", allow_hyphen_values = true, value_parser = values::positive)]
    boxes: Vec<f64>,
    /// Mesh width h, cm.
    #[arg(long, default_value_t = 0.15625, allow_hyphen_values = true, value_parser = values::positive)]
    mesh_width: f64,
    /// Kernel width c = K h.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = values::count)]
    kernel_cells: usize,
    /// Rod points.
    #[arg(long, default_value_t = 120, allow_hyphen_values = true, value_parser = values::count)]
    points: usize,
    /// Worker threads (default: all cores).
    #[arg(long, allow_hyphen_values = true, value_parser = values::threads)]
    threads: Option<usize>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Cells per side.
    #[arg(long, default_value_t = 64, allow_hyphen_values = true, value_parser = values::count)]
    grid: usize,
    /// Rod points.
    #[arg(long, default_value_t = 120, allow_hyphen_values = true, value_parser = values::count)]
    points: usize,
    /// Threads; several values (comma-separated) are measured in one run.
    #[arg(long, value_delimiter = ',', default_value = "1", allow_hyphen_values = true, value_parser = values::threads)]
    threads: Vec<usize>,
    /// Timed steps (the median is reported).
    #[arg(long = "timed-steps", alias = "steps", default_value_t = 40, allow_hyphen_values = true, value_parser = values::count)]
    steps: usize,
    /// Skip timing the recorders.
    #[arg(long)]
    no_recording: bool,
    /// Time-stepping schemes (comma-separated), each measured in the same
    /// run; the default is the loop scene's own.
    #[arg(long, value_delimiter = ',', default_value = "midpoint")]
    schemes: Vec<String>,
    /// Override a key of the benchmarked loop scene, e.g. --set
    /// fluid.advection=off (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Time only the 3D real transforms (one forward and one inverse,
    /// --timed-steps times per thread count), e.g. to compare with FFTW
    /// (assets/bench/fftw-compare.py).
    #[arg(long)]
    fft_only: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// The most geometric bisection steps `stability` takes.
const MAX_BISECTIONS: usize = 52;

/// The largest grid side a command allocates (`fluid.grid`'s range).
const MAX_GRID: usize = 1024;

/// `--schemes euler,midpoint,trapezoidal` as schemes, or one line naming the bad one.
fn parse_schemes(names: &[String]) -> Result<Vec<ibrod::model::Scheme>> {
    names
        .iter()
        .map(|name| {
            ibrod::model::Scheme::from_name(name).ok_or_else(|| {
                BadInput(format!(
                    "--schemes {name}: must be euler, midpoint or trapezoidal (comma-separated)"
                ))
                .into()
            })
        })
        .collect()
}

pub fn stability(args: StabilityArgs) -> Result<ExitCode> {
    use ibrod::study::stability::{
        case_scene, measure, StabilityCase, StabilityRecord, StabilityRow,
    };
    if args.steps == 0 {
        return Err(BadInput("--probe-steps 0: must be at least 1".into()).into());
    }
    // A geometric bisection of a bracket [dt, 2 dt] stops moving in f64
    // after 52 halvings of its log ratio.
    if args.iterations > MAX_BISECTIONS {
        return Err(BadInput(format!(
            "--iterations {}: must be at most {MAX_BISECTIONS} (the bracket no longer narrows in f64 after that)",
            args.iterations
        ))
        .into());
    }
    if let Some(path) = &args.rescore {
        let text = std::fs::read_to_string(path)
            .map_err(|e| BadInput(format!("--rescore {}: {e}", path.display())))?;
        let mut rows = Vec::new();
        for (i, line) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let bad = |reason: String| {
                BadInput(format!(
                    "--rescore {}: line {} is not a row of `ibrod stability --json`: {reason}",
                    path.display(),
                    i + 1
                ))
            };
            let record: StabilityRecord =
                serde_json::from_str(line).map_err(|e| bad(ibrod::output::plain(&e)))?;
            let row = record.rescored().map_err(|e| bad(e.to_string()))?;
            rows.push(row);
        }
        print_stability(&rows, args.json, false)?;
        return Ok(ExitCode::SUCCESS);
    }
    let schemes = parse_schemes(&args.schemes)?;
    let mut rings = Vec::new();
    for name in &args.scenes {
        rings.push(match name.as_str() {
            "loop" => false,
            "twisted-ring" => true,
            _ => {
                return Err(BadInput(format!(
                    "--scenes {name}: must be loop or twisted-ring (comma-separated)"
                ))
                .into())
            }
        });
    }
    let mut cases = Vec::new();
    for ((&ring, &fluid_model), &scheme) in rings
        .iter()
        .flat_map(|r| args.fluid_models.iter().map(move |e| (r, e)))
        .flat_map(|re| schemes.iter().map(move |s| (re, s)))
    {
        for &grid in &args.grids {
            for &kernel_cells in &args.widths {
                for &modulus in &args.moduli {
                    for &viscosity in &args.viscosities {
                        let case = StabilityCase {
                            modulus,
                            viscosity,
                            grid,
                            kernel_cells,
                            scheme,
                            fluid_model,
                            ring,
                        };
                        case_scene(&case, 0.01)?;
                        cases.push(case);
                    }
                }
            }
        }
    }
    let mut rows = Vec::new();
    if !args.json {
        println!(
            "stability map: {} fixed steps per probe (stable: finite, total energy within {}% of its start), bisection ×{}",
            args.steps,
            100.0 * ibrod::study::stability::ENERGY_RISE,
            args.iterations
        );
        println!("{}", StabilityRow::header());
    }
    for case in &cases {
        let row = measure(case, args.steps, args.iterations)?;
        // A row whose probes a signal stopped is not a measurement.
        if ibrod::interrupt::requested() {
            break;
        }
        // Each row as it is measured (a map takes a while).
        if args.json {
            println!("{}", serde_json::to_string(&row.record())?);
        } else {
            println!("{}", row.text());
        }
        rows.push(row);
    }
    print_stability(&rows, args.json, true)?;
    Ok(interrupted_or(ExitCode::SUCCESS))
}

/// The table of `rows` (unless `rows_printed`: they went out one by one as
/// they were measured) and the closing count.
fn print_stability(
    rows: &[ibrod::study::stability::StabilityRow],
    json: bool,
    rows_printed: bool,
) -> Result<()> {
    use ibrod::study::stability::StabilityRow;
    if !rows_printed {
        if !json {
            println!("{}", StabilityRow::header());
        }
        for row in rows {
            if json {
                println!("{}", serde_json::to_string(&row.record())?);
            } else {
                println!("{}", row.text());
            }
        }
    }
    if !json {
        let missed = rows.iter().filter(|r| !r.estimate_ok()).count();
        let too_large = rows.iter().filter(|r| r.estimate_too_large()).count();
        println!(
            "{} of {} steps at the limit (time.step = \"limit\") within [measured/{}, measured]; {too_large} above the measured limit",
            rows.len() - missed,
            rows.len(),
            ibrod::study::stability::TIGHT_MARGIN
        );
        let margins = rows.iter().map(|r| r.auto_margin());
        let (lo, hi) = margins.fold((f64::INFINITY, 0.0_f64), |(lo, hi), m| {
            (lo.min(m), hi.max(m))
        });
        if !rows.is_empty() {
            println!(
                "time.step = \"auto\" (the fitted estimate, halved) steps {lo:.2}x to {hi:.2}x below the measured limit"
            );
        }
    }
    Ok(())
}

pub fn calibrate(args: CalibrateArgs) -> Result<ExitCode> {
    threads(args.threads)?;
    let o = ibrod::study::calibrate::CalibrateOptions {
        viscosity: args.viscosity,
        mesh_width: args.mesh_width,
        kernel_cells: args.kernel_cells,
        points: args.points,
        boxes: args.boxes,
        ..Default::default()
    };
    if !(o.viscosity > 0.0 && o.viscosity.is_finite()) {
        return Err(BadInput(format!("--viscosity {}: must be positive", o.viscosity)).into());
    }
    if o.mesh_width.is_nan() || o.mesh_width <= 0.0 || o.kernel_cells == 0 || o.points < 3 {
        return Err(BadInput(
            "--mesh-width must be positive, --kernel-cells at least 1, --points at least 3".into(),
        )
        .into());
    }
    if o.points > 100_000 {
        return Err(BadInput(format!(
            "--points {}: must be at most 100000 (rod.points's range)",
            o.points
        ))
        .into());
    }
    for &side in &o.boxes {
        let cells = side / o.mesh_width;
        let fits = side > o.length + 4.0 * o.kernel_cells as f64 * o.mesh_width;
        if cells > MAX_GRID as f64 {
            return Err(BadInput(format!(
                "--boxes {side}: is {cells:.0} mesh widths of {} cm; a box may be at most {MAX_GRID} cells a side",
                o.mesh_width
            ))
            .into());
        }
        if !fits
            || (cells - cells.round()).abs() > 1e-9
            || !(cells.round() as usize).is_multiple_of(2)
        {
            return Err(BadInput(format!(
                "--boxes {side}: each box must be an even number of mesh widths ({} cm) and hold the {} cm rod with its kernel",
                o.mesh_width, o.length
            ))
            .into());
        }
    }
    let json = args.json;
    let c = ibrod::study::calibrate::calibrate(&o, &mut |b| {
        if !json {
            eprintln!("box {} cm ({}³) measured", b.side, b.grid);
        }
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&c)?);
    } else {
        print!("{}", c.text());
    }
    Ok(interrupted_or(ExitCode::SUCCESS))
}

/// 130 when SIGINT or SIGTERM stopped the command (what finished was
/// printed), else `code`.
fn interrupted_or(code: ExitCode) -> ExitCode {
    if ibrod::interrupt::requested() {
        eprintln!("ibrod: interrupted (SIGINT or SIGTERM); what finished is printed above");
        ExitCode::from(super::run::EXIT_INTERRUPTED)
    } else {
        code
    }
}

pub fn bench(args: BenchArgs) -> Result<ExitCode> {
    if args.steps == 0 || args.threads.contains(&0) {
        return Err(BadInput("--timed-steps and --threads must be at least 1".into()).into());
    }
    let schemes = parse_schemes(&args.schemes)?;
    if args.fft_only {
        if args.grid < 4 || !args.grid.is_multiple_of(2) || args.grid > MAX_GRID {
            return Err(BadInput(format!(
                "--grid {}: must be an even number from 4 to {MAX_GRID}",
                args.grid
            ))
            .into());
        }
        let mut all = Vec::new();
        for &t in &args.threads {
            let times = ibrod::study::bench::fft_times(args.grid, t, args.steps)
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            if ibrod::interrupt::requested() {
                break;
            }
            if !args.json {
                print!("{}", times.text());
            }
            all.push(times.record());
        }
        if args.json {
            println!("{}", serde_json::to_string_pretty(&all)?);
        }
        return Ok(interrupted_or(ExitCode::SUCCESS));
    }
    let mut reports = Vec::new();
    'all: for &scheme in &schemes {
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
            // A measurement a signal cut short is dropped.
            if ibrod::interrupt::requested() {
                break 'all;
            }
            if !args.json {
                print!("{}", report.text());
            }
            reports.push(report);
        }
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&reports.iter().map(|r| r.record()).collect::<Vec<_>>())?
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
    Ok(interrupted_or(ExitCode::SUCCESS))
}

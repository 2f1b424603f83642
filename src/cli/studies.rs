//! The studies: `sweep`, `critical-twist`, `converge`, `validate`.
use super::*;
use anyhow::Result;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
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
    /// Worker threads: points run concurrently, each on one solver thread
    /// (default: all cores).
    #[arg(long = "threads", alias = "jobs", value_name = "T", allow_hyphen_values = true, value_parser = values::threads)]
    jobs: Option<usize>,
    /// Run only points with index % N == I (default: SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// End time in seconds (overrides time.end).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::seconds)]
    until: Option<f64>,
    /// Wall-clock seconds between a running point's checkpoints (in
    /// OUT.checkpoints/; an interrupted point continues from it).
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 60.0,
        allow_hyphen_values = true,
        value_parser = values::seconds
    )]
    checkpoint_every: f64,
    /// A continuation: run the points of the one --vary in order, each
    /// from the state the one before ended in (the first as the scene
    /// starts), each to rest by time.settle; one chain, in one process (no
    /// --shard). Its end states stay in OUT.checkpoints/.
    #[arg(long = "continue")]
    continuation: bool,
    /// With --continue: up the list, then back down it to its first value.
    #[arg(long, requires = "continuation")]
    there_and_back: bool,
}

#[derive(Subcommand)]
pub enum SweepCommand {
    /// Join shard result files into one.
    Merge(MergeArgs),
}

#[derive(Args)]
pub struct MergeArgs {
    /// Shard results (.jsonl).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Merged JSON-lines file.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE")]
    output: PathBuf,
    /// Also write the merged results as CSV.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
}

#[derive(Subcommand)]
pub enum CriticalCommand {
    /// Join the results files of shards into one table, JSON and plot.
    Merge(CriticalMergeArgs),
}

#[derive(Args)]
pub struct CriticalMergeArgs {
    /// Shard results (.jsonl, written by critical-twist --out).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Also write the merged results as JSON lines.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE")]
    output: Option<PathBuf>,
    /// Plot τc/π against μ, one line per κ.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// The inputs are several studies made with other settings on purpose
    /// (other engines, caps, lists of κ or μ): nothing is compared, and a
    /// pair made with two settings is kept for each. Without it, a file
    /// made with other settings than the first is refused.
    #[arg(long)]
    studies: bool,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct CriticalArgs {
    #[command(subcommand)]
    command: Option<CriticalCommand>,
    /// Results as JSON lines, one per (κ, μ) pair (appended; pairs already
    /// there with the same settings are not run again; an interrupted probe
    /// continues from its checkpoint in FILE.checkpoints/).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Run only pairs with index % N == I, pairs in --kappa-major order
    /// (default: SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set; needs --out).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Intrinsic curvature kappa, 1/cm (several, comma-separated: one bisection each).
    #[arg(long, value_delimiter = ',', default_value = "0", allow_hyphen_values = true, value_parser = values::finite)]
    kappa: Vec<f64>,
    /// Fluid viscosity mu, g/(cm s) (several, comma-separated: one bisection each).
    #[arg(long, value_delimiter = ',', default_value = "0.01", allow_hyphen_values = true, value_parser = values::positive)]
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
    /// Preset name or scene TOML file the probes start from (default:
    /// straight).
    #[arg(value_name = "SCENE")]
    scene_arg: Option<String>,
    /// The scene as a flag (the positional SCENE is the usual form).
    #[arg(long = "scene", hide = true, conflicts_with = "scene_arg")]
    scene_flag: Option<String>,
    /// Override a scene key for every probe (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// End time of every probe, s (overrides time.end).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::seconds)]
    until: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::threads)]
    threads: Option<usize>,
    /// The departure reading's threshold: a probe has left the eq. 23
    /// helix when its final elastic energy is above this fraction of
    /// E_ref = L/2 (a1 κ1² + a2 κ2² + a3 τ²), the elastic energy of the
    /// straight untwisted rod it starts as.
    #[arg(long, value_name = "F", default_value_t = ibrod::study::critical::DEPARTURE, allow_hyphen_values = true, value_parser = values::non_negative)]
    departure: f64,
    /// Instead of bisecting, probe every pair at each of these twists
    /// (LO..HI:STEP or V1,V2,..., e.g. 1pi..4.75pi:0.25pi; paper Fig. 5):
    /// a table of the energy at rest with both readings; --plot draws the
    /// energy against τ.
    #[arg(long, value_name = "TWISTS")]
    scan: Option<String>,
    /// Keep each probe's checkpoint and result in DIR instead of
    /// FILE.checkpoints/: maps, scans and validate --probes that share DIR
    /// run a probe of the same scene and end time once.
    #[arg(long, value_name = "DIR")]
    probes: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct ConvergeArgs {
    /// Preset name or scene TOML file (default: convergence).
    scene: Option<String>,
    /// Grids, each twice the previous.
    #[arg(long, value_delimiter = ',', default_value = "32,64,128", allow_hyphen_values = true, value_parser = values::count)]
    grids: Vec<usize>,
    /// End time of every run, where the fields are compared, s (default:
    /// the scene's end time).
    #[arg(long = "until", alias = "time", value_name = "T", allow_hyphen_values = true, value_parser = values::seconds)]
    time: Option<f64>,
    /// Refine only the time step on the scene's grid, s, e.g.
    /// 0.01,0.005,0.0025 (replaces --grids).
    #[arg(long = "time-steps", alias = "steps", value_delimiter = ',', value_name = "DT,DT", allow_hyphen_values = true, value_parser = values::seconds)]
    steps: Vec<f64>,
    /// Refine only the blob ε (cm) of the creeping-flow engine on the
    /// scene's points and step, e.g. 0.4,0.2,0.1 (sets fluid.model=stokes;
    /// replaces --grids).
    #[arg(long, value_delimiter = ',', value_name = "EPS,EPS", allow_hyphen_values = true, value_parser = values::positive)]
    blobs: Vec<f64>,
    /// Time-stepping schemes, one study each, their runs interleaved level by level (default: the scene's time.scheme).
    #[arg(long, value_delimiter = ',', value_name = "S,S")]
    schemes: Vec<String>,
    /// Override a scene key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::threads)]
    threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Plot the error of each grid (its difference to the next finer one) against its wall time.
    #[arg(long, value_name = "PNG")]
    plot: Option<PathBuf>,
    /// Kernel width c = K h on every grid (it shrinks with the grid) instead
    /// of the scene's width fixed in cm.
    #[arg(long, value_name = "K", allow_hyphen_values = true, value_parser = values::count)]
    kernel_cells: Option<usize>,
}

#[derive(Subcommand)]
pub enum ValidateCommand {
    /// Join the results files of shards into one table.
    Merge(ValidateMergeArgs),
}

#[derive(Args)]
pub struct ValidateMergeArgs {
    /// Shard results (.jsonl, written by validate --out).
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ValidateArgs {
    #[command(subcommand)]
    command: Option<ValidateCommand>,
    /// Finished rows as JSON lines (appended; rows already there with the
    /// same settings are read back, not run again).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Run only the rows at positions i % N == I of the row list (default:
    /// SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set; needs --out).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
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
    /// Keep each bisection probe's checkpoint and result in DIR, shared
    /// with critical-twist --probes DIR: a probe already run there (the
    /// same scene and end time) is read back, not run again.
    #[arg(long, value_name = "DIR")]
    probes: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::threads)]
    threads: Option<usize>,
}

pub fn sweep(args: SweepArgs) -> Result<ExitCode> {
    use ibrod::study::sweep;
    if let Some(SweepCommand::Merge(m)) = args.command {
        let _locks = check_outputs(&[("-o", Some(&m.output)), ("--csv", m.csv.as_deref())])?;
        check_formats(&[
            ("-o", Some(&m.output), &["jsonl"]),
            ("--csv", m.csv.as_deref(), &["csv"]),
        ])?;
        ibrod::output::not_an_input("-o", &m.output, &m.inputs, "a shard it reads")?;
        if let Some(csv) = &m.csv {
            ibrod::output::not_an_input("--csv", csv, &m.inputs, "a shard it reads")?;
        }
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
    // A sweep always writes a file (--out has a default).
    let shard = ibrod::study::sweep::resolve_shard(args.shard.as_deref(), true, "results")
        .map_err(study_err)?;
    let _locks = check_outputs(&[("--out", Some(&args.out)), ("--csv", args.csv.as_deref())])?;
    check_formats(&[
        ("--out", Some(&args.out), &["jsonl"]),
        ("--csv", args.csv.as_deref(), &["csv"]),
    ])?;
    let inputs = scene_file(args.scene.as_deref());
    ibrod::output::not_an_input("--out", &args.out, &inputs, "the scene file")?;
    if let Some(csv) = &args.csv {
        ibrod::output::not_an_input("--csv", csv, &inputs, "the scene file")?;
    }
    if !(args.checkpoint_every > 0.0 && args.checkpoint_every.is_finite()) {
        return Err(BadInput(format!(
            "--checkpoint-every {}: must be a positive number of seconds",
            args.checkpoint_every
        ))
        .into());
    }
    if args.jobs == Some(0) {
        return Err(BadInput("--threads 0: must be at least 1".into()).into());
    }
    if let Some(t) = args.until {
        if !(t > 0.0 && t.is_finite()) {
            return Err(
                BadInput(format!("--until {t}: must be a positive number of seconds")).into(),
            );
        }
    }
    let interrupt = ibrod::interrupt::flag();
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
        checkpoint_every: Some(args.checkpoint_every),
        chain: match (args.continuation, args.there_and_back) {
            (false, _) => None,
            (true, false) => Some(sweep::Chain::Up),
            (true, true) => Some(sweep::Chain::ThereAndBack),
        },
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
        ExitCode::from(super::run::EXIT_INTERRUPTED)
    } else {
        ExitCode::SUCCESS
    })
}

/// The shard of a study: `--shard I/N`, else the Slurm array variables, else all.
/// Prints a scan's table and draws the Fig. 5 plot.
fn scan_report(
    points: &[ibrod::study::critical::ScanPoint],
    json: bool,
    plot: Option<&std::path::Path>,
) -> Result<()> {
    if json {
        for p in points {
            println!(
                "{}",
                serde_json::json!({"kappa": p.kappa, "viscosity": p.viscosity, "probe": p.probe.json()})
            );
        }
    } else {
        print!("{}", ibrod::study::critical::scan_text(points));
    }
    if let Some(out) = plot {
        ibrod::study::critical::plot_scan(points, false).write_png(out)?;
        if !json {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}

/// Prints the bisections' results and draws the Fig. 8 plot.
fn critical_report(
    results: &[ibrod::study::critical::CriticalResult],
    json: bool,
    plot: Option<&std::path::Path>,
) -> Result<()> {
    for r in results {
        if json {
            println!("{}", serde_json::to_string(r)?);
        } else {
            print!("{}", r.text());
        }
    }
    if let Some(out) = plot {
        ibrod::study::critical::plot_critical(results).write_png(out)?;
        if !json {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}

pub fn critical(args: CriticalArgs) -> Result<ExitCode> {
    use ibrod::study::critical;
    if let Some(CriticalCommand::Merge(m)) = args.command {
        let _locks = check_outputs(&[("-o", m.output.as_deref()), ("--plot", m.plot.as_deref())])?;
        check_formats(&[
            ("-o", m.output.as_deref(), &["jsonl"]),
            ("--plot", m.plot.as_deref(), &["png"]),
        ])?;
        for (flag, out) in [("-o", &m.output), ("--plot", &m.plot)] {
            if let Some(out) = out {
                ibrod::output::not_an_input(flag, out, &m.inputs, "a shard it reads")?;
            }
        }
        let scan = if m.studies {
            critical::merge_scan_studies(&m.inputs)
        } else {
            critical::merge_scan(&m.inputs)
        }
        .map_err(study_err)?;
        if !scan.is_empty() {
            if let Some(out) = &m.output {
                ibrod::study::results::write_results("-o", out, &scan).map_err(study_err)?;
            }
            let points: Vec<_> = scan.iter().map(|r| r.point()).collect();
            scan_report(&points, m.json, m.plot.as_deref())?;
            return Ok(ExitCode::SUCCESS);
        }
        let records = if m.studies {
            critical::merge_map_studies(&m.inputs)
        } else {
            critical::merge_map(&m.inputs)
        }
        .map_err(study_err)?;
        if let Some(out) = &m.output {
            ibrod::study::results::write_results("-o", out, &records).map_err(study_err)?;
        }
        let results: Vec<_> = records.into_iter().map(|r| r.result).collect();
        critical_report(&results, m.json, m.plot.as_deref())?;
        return Ok(ExitCode::SUCCESS);
    }
    threads(args.threads)?;
    let (lo, hi, tol) = (
        pi_multiple("--lo", &args.lo)?,
        pi_multiple("--hi", &args.hi)?,
        pi_multiple("--tol", &args.tol)?,
    );
    let shard =
        ibrod::study::sweep::resolve_shard(args.shard.as_deref(), args.out.is_some(), "results")
            .map_err(study_err)?;
    let _locks = check_outputs(&[
        ("--out", args.out.as_deref()),
        ("--plot", args.plot.as_deref()),
    ])?;
    let interrupt = ibrod::interrupt::flag();
    let json = args.json;
    let map = critical::CriticalMap {
        base: critical::CriticalOptions {
            scene: args
                .scene_arg
                .clone()
                .or_else(|| args.scene_flag.clone())
                .unwrap_or_else(|| "straight".into()),
            lo,
            hi,
            tol,
            sets: args.set.clone(),
            until: args.until,
            interrupt: Some(interrupt),
            departure: args.departure,
            ..Default::default()
        },
        kappas: args.kappa.clone(),
        viscosities: args.viscosity.clone(),
        shard,
        out: args.out.clone(),
        probes: args.probes.clone(),
    };
    if let Some(dir) = &map.probes {
        std::fs::create_dir_all(dir).map_err(|e| RecordError::Io {
            path: dir.clone(),
            reason: e.to_string(),
        })?;
    }
    if let Some(spec) = &args.scan {
        let taus = ibrod::study::sweep::Vary::parse(&format!("rod.twist={spec}"))
            .map_err(|_| {
                BadInput(format!(
                    "--scan {spec}: expected LO..HI:STEP or V1,V2,... of twists (e.g. 1pi..4.75pi:0.25pi)"
                ))
            })?
            .values
            .iter()
            .map(|v| pi_multiple("--scan", v))
            .collect::<Result<Vec<f64>>>()?;
        let report = critical::run_scan(&map, &taus, &mut |p| {
            if !json {
                eprintln!(
                    "κ = {}, μ = {}: probe tau = {:.4}pi -> {} ({} contact sites, E/E_ref {:.2e}) in {:.1} s",
                    p.kappa,
                    p.viscosity,
                    p.probe.tau_over_pi,
                    p.probe.shape,
                    p.probe.contacts,
                    p.probe.elastic / p.probe.reference_energy,
                    p.probe.wall_seconds
                )
            }
        })
        .map_err(study_err)?;
        scan_report(&report.points, json, args.plot.as_deref())?;
        if report.interrupted {
            eprintln!("ibrod: interrupted; run the same command again to continue");
            return Ok(ExitCode::from(super::run::EXIT_INTERRUPTED));
        }
        return Ok(ExitCode::SUCCESS);
    }
    let report = critical::run_map(&map, &mut |o, p| {
        if !json {
            eprintln!(
                "κ = {}, μ = {}: probe tau = {:.4}pi -> {} ({} contact sites) in {:.1} s",
                o.kappa, o.viscosity, p.tau_over_pi, p.shape, p.contacts, p.wall_seconds
            )
        }
    })
    .map_err(study_err)?;
    critical_report(&report.results, json, args.plot.as_deref())?;
    if report.interrupted {
        eprintln!("ibrod: interrupted; run the same command again to continue");
        return Ok(ExitCode::from(super::run::EXIT_INTERRUPTED));
    }
    Ok(ExitCode::SUCCESS)
}

pub fn converge(args: ConvergeArgs) -> Result<ExitCode> {
    threads(args.threads)?;
    let _locks = check_outputs(&[("--plot", args.plot.as_deref())])?;
    if let Some(p) = &args.plot {
        ibrod::output::require_extension("--plot", p, &["png"])?;
    }
    let opts = ibrod::study::converge::ConvergeOptions {
        scene: args.scene.unwrap_or_else(|| "convergence".into()),
        sets: args.set,
        grids: args.grids,
        steps: args.steps,
        blobs: args.blobs,
        time: args.time,
        schemes: args.schemes,
        kernel_cells: args.kernel_cells,
    };
    let json = args.json;
    let results = ibrod::study::converge::converge_schemes(&opts, &mut |g| {
        if !json {
            eprintln!(
                "{}: {}, {} points, dt {:.3e}: {} steps in {:.1} s",
                g.scheme,
                match g.blob {
                    Some(e) => format!("creeping flow, ε = {e:.3e} cm"),
                    None => format!("grid {}³", g.grid),
                },
                g.points,
                g.dt,
                g.steps,
                g.wall_seconds
            )
        }
    })
    .map_err(study_err)?;
    if json {
        let mut records: Vec<_> = results.iter().map(|r| r.record()).collect();
        let text = match records.len() {
            1 => serde_json::to_string_pretty(&records.remove(0))?,
            _ => serde_json::to_string_pretty(&ibrod::study::converge::ConvergeSchemes {
                schemes: records,
            })?,
        };
        println!("{text}");
    } else {
        for r in &results {
            print!("{}", r.text());
        }
    }
    if let Some(out) = &args.plot {
        write_png(
            "--plot",
            out,
            &ibrod::study::converge::plot_work_precision(&results),
        )?;
        if !json {
            println!("wrote {}", out.display());
        }
    }
    if results.iter().any(|r| r.interrupted) {
        eprintln!("ibrod: converge: interrupted; the levels printed finished");
        return Ok(ExitCode::from(super::run::EXIT_INTERRUPTED));
    }
    if results.iter().any(|r| r.failed.is_some()) {
        for r in results.iter().filter_map(|r| r.failed.as_ref()) {
            eprintln!("ibrod: converge: {r}");
        }
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

pub fn validate(args: ValidateArgs) -> Result<ExitCode> {
    use ibrod::study::validate;
    let print = |report: &validate::Report, json: bool| -> Result<ExitCode> {
        if json {
            println!("{}", serde_json::to_string_pretty(&report.record())?);
        } else {
            print!("{}", report.text());
        }
        Ok(if report.interrupted {
            ExitCode::from(super::run::EXIT_INTERRUPTED)
        } else if report.all_pass() {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        })
    };
    if let Some(ValidateCommand::Merge(m)) = &args.command {
        let report = validate::merge_reports(&m.inputs).map_err(study_err)?;
        return print(&report, m.json);
    }
    threads(args.threads)?;
    let mode = if args.full {
        validate::Mode::Full
    } else {
        validate::Mode::Quick
    };
    let shard =
        ibrod::study::sweep::resolve_shard(args.shard.as_deref(), args.out.is_some(), "rows")
            .map_err(study_err)?;
    let _locks = check_outputs(&[("--out", args.out.as_deref())])?;
    check_formats(&[("--out", args.out.as_deref(), &["jsonl"])])?;
    let json = args.json;
    let opts = validate::ValidateOptions {
        mode,
        only: args.rows.clone(),
        extra: args.sets.clone(),
        shard,
        out: args.out.clone(),
        probes: args.probes.clone(),
    };
    // Each row on stderr as it finishes (stdout stays clean JSON with --json).
    let report = validate::validate_study(&opts, &mut |row| {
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
    print(&report, json)
}

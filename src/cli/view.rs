//! Reading recordings back: `inspect`, `render`, `plot`, `plot-sweep`.
use super::*;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct InspectArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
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
    /// What the run still does: N rows of energies, twist, writhe, drift,
    /// turn and shape speed between recorded states, and each quantity's
    /// decay time over the run's last half.
    #[arg(long, value_name = "N", conflicts_with_all = ["step", "time", "point", "json"])]
    motion: Option<usize>,
}

#[derive(Args)]
pub struct RenderArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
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
pub struct PlotArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
    /// Output PNG.
    #[arg(short = 'o', long = "output", value_name = "PNG")]
    output: PathBuf,
    /// Logarithmic energy axis (with --runs: the y axis).
    #[arg(long)]
    log: bool,
    /// Each file is a run of its own: one line each of --field against
    /// time, labelled by the run's viscosity and ending in a marker at its
    /// last row (where a run to rest stopped).
    #[arg(long)]
    runs: bool,
    /// The recorded quantity to draw with --runs, by its stream path, e.g.
    /// diagnostics/writhe, energy/elastic.
    #[arg(
        long,
        value_name = "PATH",
        default_value = "diagnostics/writhe",
        requires = "runs"
    )]
    field: String,
    /// Logarithmic time axis (with --runs).
    #[arg(long, requires = "runs")]
    log_x: bool,
}

#[derive(Args)]
pub struct PlotSweepArgs {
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

/// The largest picture side `render` draws (a 8192² RGB frame is 192 MiB).
const MAX_PIXELS: u32 = 8192;

pub fn inspect(args: InspectArgs) -> Result<ExitCode> {
    let opts = ibrod::playback::inspect::InspectOptions {
        step: args.step,
        time: args.time,
        point: args.point,
        json: args.json,
    };
    let rec = ibrod::playback::read_pieces(&args.files)?;
    if let Some(n) = args.motion {
        let mu = rec.facts.viscosity();
        print!("{}", ibrod::playback::motion::motion_text(&rec, n, mu));
        return Ok(ExitCode::SUCCESS);
    }
    print!(
        "{}",
        ibrod::playback::inspect::inspect_recording(&rec, &opts)?
    );
    Ok(ExitCode::SUCCESS)
}

pub fn render(args: RenderArgs) -> Result<ExitCode> {
    use ibrod::render::{
        caption_lines, render_frame, render_frame_with, write_gif, Camera, RenderStyle, View,
    };
    if args.output.is_none() && args.gif.is_none() {
        return Err(BadInput("render: give -o OUT.png and/or --gif OUT.gif".into()).into());
    }
    check_outputs(&[
        ("-o", args.output.as_deref()),
        ("--gif", args.gif.as_deref()),
    ])?;
    for (flag, v) in [("--width", args.width), ("--height", args.height)] {
        if !(64..=MAX_PIXELS).contains(&v) {
            return Err(BadInput(format!(
                "render {flag} {v}: must be between 64 and {MAX_PIXELS} pixels"
            ))
            .into());
        }
    }
    if !(args.fps > 0.0 && args.fps <= 100.0) {
        return Err(BadInput(format!("render --fps {}: must be in (0, 100]", args.fps)).into());
    }
    if args.every == 0 {
        return Err(BadInput("render --every 0: must be at least 1".into()).into());
    }
    let preset = args.view.parse().map_err(|_| {
        BadInput(format!(
            "--view {}: must be one of side, top, iso",
            args.view
        ))
    })?;
    let rec = read_with(
        &args.files,
        |r| !r.geometry.is_empty(),
        "no geometry frames (record.streams needs centerline)",
    )?;
    // From the recording's facts (an older file: completed from its scene).
    let facts = rec.draw_facts()?;
    let style = RenderStyle {
        tube_radius: facts.kernel_width,
        triads: args.triads,
        ribbon: args.ribbon,
        twist_line: !args.ribbon,
        ribbon_width: Some(facts.ribbon_width),
        triad_length: Some(facts.triad_length),
        box_side: Some(facts.box_side),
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
    let caption = |f: &ibrod::record::schema::GeometryFrame| {
        let shape = rec.shape_of(f, &facts);
        caption_lines(
            &rec.facts.scene_name,
            f,
            row_at(f.step),
            Some((shape.shape, &shape.contacts)),
        )
    };
    // A closed rod is drawn with its closing segment M-1 → 0.
    let drawn = |f: &ibrod::record::schema::GeometryFrame| {
        if rec.facts.closed {
            f.with_closing_segment()
        } else {
            f.clone()
        }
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
        render_frame(&drawn(frame), &view, &style, &caption(frame)).write_png(out)?;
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
                .map(|f| render_frame_with(&drawn(f), &cam, &style, &caption(f))),
            args.fps,
            gif,
        )?;
        println!("wrote {} ({n} frames)", gif.display());
    }
    if rec.truncated {
        eprintln!(
            "ibrod: warning: {} was not finished (truncated); rendered what it holds",
            args.files[0].display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The recording in `files` (pieces of one run), refused with "the
/// recording has `missing`" unless `has` holds for it.
fn read_with(
    files: &[PathBuf],
    has: impl Fn(&ibrod::playback::Recording) -> bool,
    missing: &str,
) -> Result<ibrod::playback::Recording> {
    let rec = ibrod::playback::read_pieces(files)?;
    if !has(&rec) {
        return Err(BadInput(format!(
            "{}: the recording has {missing}",
            files[0].display()
        ))
        .into());
    }
    Ok(rec)
}

pub fn plot(args: PlotArgs) -> Result<ExitCode> {
    check_outputs(&[("-o", Some(&args.output))])?;
    if args.runs {
        return plot_runs(args);
    }
    let rec = read_with(
        &args.files,
        |r| !r.scalars.is_empty(),
        "no energy rows (record.streams needs energies)",
    )?;
    let title = format!("{}: energy vs time", rec.facts.scene_name);
    ibrod::render::plot_energy(&rec.scalars, args.log, &title).write_png(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// `plot --runs`: one line per recording of the field asked for.
fn plot_runs(args: PlotArgs) -> Result<ExitCode> {
    use ibrod::record::schema::FIELDS;
    let Some(field) = FIELDS.iter().find(|f| f.path == args.field) else {
        let known: Vec<&str> = FIELDS.iter().map(|f| f.path).collect();
        return Err(BadInput(format!(
            "--field: unknown stream \"{}\"; known: {}",
            args.field,
            known.join(", ")
        ))
        .into());
    };
    let mut runs = Vec::new();
    for file in &args.files {
        let rec = read_with(
            std::slice::from_ref(file),
            |r| {
                r.scalars
                    .iter()
                    .any(|row| row.get(field.quantity).is_some())
            },
            &format!("no rows of {}", field.path),
        )?;
        runs.push((run_label(&rec.facts), rec.scalars));
    }
    let title = format!("{} vs time", field.path);
    ibrod::render::plot_runs(&runs, field.quantity, (args.log_x, args.log), &title)
        .write_png(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// `μ = 0.1` (with `, stokes` for the creeping-flow engine), from the
/// scene a recording stores; the scene's name where it names no viscosity.
fn run_label(facts: &ibrod::record::RunFacts) -> String {
    match facts.viscosity() {
        Some(mu) if facts.fluid_model != FluidModel::default() => {
            format!("μ = {mu}, {}", facts.fluid_model)
        }
        Some(mu) => format!("μ = {mu}"),
        None => facts.scene_name.clone(),
    }
}

pub fn plot_sweep(args: PlotSweepArgs) -> Result<ExitCode> {
    check_outputs(&[("-o", Some(&args.output))])?;
    use ibrod::study::sweep_plot::{read_sweep, sweep_lines, SweepPlot, Theory};
    let plot = SweepPlot {
        x: args.x,
        y: args.y,
        group: args.group,
        over_pi: args.over_pi,
        theory: args
            .theory
            .as_deref()
            .map(Theory::parse)
            .transpose()
            .map_err(study_err)?,
    };
    let records = read_sweep(&args.file).map_err(study_err)?;
    let lines = sweep_lines(&records, &plot).map_err(study_err)?;
    ibrod::study::sweep_plot::plot_sweep(&lines, &plot, &args.title, args.log_x, args.log_y)
        .write_png(&args.output)?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

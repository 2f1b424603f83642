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
    #[arg(long, value_name = "N", conflicts_with = "time", allow_hyphen_values = true, value_parser = values::index_u64)]
    step: Option<u64>,
    /// Print the geometry frame nearest to T seconds.
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = values::time)]
    time: Option<f64>,
    /// Follow point K through all frames (or show it in the chosen frame).
    #[arg(long, value_name = "K", allow_hyphen_values = true, value_parser = values::index)]
    point: Option<usize>,
    /// Machine-readable output at full precision.
    #[arg(long)]
    json: bool,
    /// What the run still does: N rows of energies, twist, writhe, drift,
    /// turn and shape speed between recorded states, and each quantity's
    /// decay time over the run's last half.
    #[arg(long, value_name = "N", conflicts_with_all = ["step", "time", "point", "json"], allow_hyphen_values = true, value_parser = values::count)]
    motion: Option<usize>,
}

#[derive(Args)]
pub struct RenderArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
    /// Render the geometry frame of step N.
    #[arg(long, value_name = "N", conflicts_with_all = ["time", "last"], allow_hyphen_values = true, value_parser = values::index_u64)]
    step: Option<u64>,
    /// Render the geometry frame nearest to T seconds.
    #[arg(long, value_name = "T", conflicts_with = "last", allow_hyphen_values = true, value_parser = values::time)]
    time: Option<f64>,
    /// Render the last frame (the default).
    #[arg(long)]
    last: bool,
    /// Output PNG.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "PNG")]
    output: Option<PathBuf>,
    /// Also (or instead) write an animation of every K-th frame.
    #[arg(long, value_name = "GIF")]
    gif: Option<PathBuf>,
    /// Frames per second of the GIF.
    #[arg(long, default_value_t = 12.0, allow_hyphen_values = true, value_parser = values::positive)]
    fps: f64,
    /// Use every K-th geometry frame in the GIF.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = values::count)]
    every: usize,
    /// Draw the triads: arrows D1 (red), D2 (green), D3 (blue) at every few
    /// points, standing on the tube where it faces the camera.
    #[arg(long)]
    triads: bool,
    /// Triad arrow length in tube radii (implies --triads).
    #[arg(long, value_name = "R", allow_hyphen_values = true, value_parser = values::positive)]
    triad_length: Option<f64>,
    /// A triad at every K-th point (implies --triads; default: about 24
    /// along the rod, every point of a --closeup window).
    #[arg(long, value_name = "K", allow_hyphen_values = true, value_parser = values::count)]
    triad_every: Option<usize>,
    /// Draw the D1 ribbon: a band on the tube's surface centred on the
    /// twist line.
    #[arg(long)]
    ribbon: bool,
    /// Ribbon width around the tube's surface in tube radii (implies
    /// --ribbon; its share of the circumference is R/2π).
    #[arg(long, value_name = "R", allow_hyphen_values = true, value_parser = values::positive)]
    ribbon_width: Option<f64>,
    /// Leave out the twist line (the stripe along X + r D1).
    #[arg(long)]
    no_twist_line: bool,
    /// Colour the tube by a field along the rod, with its colour scale:
    /// twist (density Ω3, 1/cm), curvature (1/cm), strain (|X' - D3|,
    /// dimensionless) or none.
    #[arg(long, value_name = "FIELD", default_value = "none")]
    color_by: String,
    /// Leave out the periodic box's edges.
    #[arg(long)]
    no_box: bool,
    /// Frame the points K-W ... K+W with a triad at each (a GIF follows
    /// them through the frames at one scale).
    #[arg(long, value_name = "K", allow_hyphen_values = true, value_parser = values::index)]
    closeup: Option<usize>,
    /// Half-width W of the --closeup window, points.
    #[arg(
        long,
        value_name = "W",
        default_value_t = 5,
        requires = "closeup",
        allow_hyphen_values = true,
        value_parser = values::index
    )]
    window: usize,
    /// Camera preset: side, top or iso.
    #[arg(long, default_value = "iso")]
    view: String,
    /// Camera azimuth in degrees (replaces the preset's).
    #[arg(long, allow_hyphen_values = true, value_parser = values::finite)]
    azimuth: Option<f64>,
    /// Camera elevation in degrees (replaces the preset's).
    #[arg(long, allow_hyphen_values = true, value_parser = values::finite)]
    elevation: Option<f64>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 800, allow_hyphen_values = true, value_parser = values::pixels)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 600, allow_hyphen_values = true, value_parser = values::pixels)]
    height: u32,
}

#[derive(Args)]
pub struct PlotArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
    /// Output PNG.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "PNG")]
    output: PathBuf,
    /// Logarithmic y axis (the energies', or the --field's).
    #[arg(long = "log-y", alias = "log")]
    log: bool,
    /// Each file is a run of its own: one line each of --field against
    /// time, labelled by the run's viscosity and ending in a marker at its
    /// last row (where a run to rest stopped).
    #[arg(long)]
    runs: bool,
    /// The recorded quantities to draw against time, by name (twist,
    /// writhe, linking or link, energy_elastic, ...) or stream path
    /// (diagnostics/writhe): a comma-separated list of one run's, or one
    /// with --runs (default there: diagnostics/writhe); with --runs also
    /// the helix fitted to each recorded state, helix/radius and
    /// helix/pitch (over eq. 23's) or helix/misfit.
    #[arg(long, value_name = "LIST")]
    field: Option<String>,
    /// One run's topology against time: twist Tw, writhe Wr and the linking
    /// number Lk = Tw + Wr of a closed rod (of an open rod: Tw + Wr).
    #[arg(long, conflicts_with_all = ["runs", "field"])]
    topology: bool,
    /// With --runs: each run's legend text, in the order of the files
    /// (repeatable; default: the run's viscosity).
    #[arg(long, value_name = "TEXT", requires = "runs")]
    label: Vec<String>,
    /// Logarithmic time axis (with --runs).
    #[arg(long, requires = "runs")]
    log_x: bool,
    /// With --runs: draw --field against this recorded quantity instead of
    /// time, by name or stream path (e.g. ends/imposed_turns: a hat curve).
    #[arg(long, value_name = "FIELD", requires = "runs")]
    against: Option<String>,
}

#[derive(Args)]
pub struct PlotSweepArgs {
    /// Results file written by ibrod sweep --out (JSON lines).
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
    /// Dashed theory lines: radius (κ/(κ²+τ²)) or pitch (τ/(κ²+τ²)), κ from the group key.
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
    #[arg(short = 'o', long = "out", alias = "output")]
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
    use ibrod::record::schema::GeometryFrame;
    use ibrod::render::{
        caption_lines, render_marked, value_range, write_gif, Camera, ColorBy, RenderStyle, View,
    };
    if args.output.is_none() && args.gif.is_none() {
        return Err(BadInput("render: give -o OUT.png and/or --gif OUT.gif".into()).into());
    }
    let _locks = check_outputs(&[
        ("-o", args.output.as_deref()),
        ("--gif", args.gif.as_deref()),
    ])?;
    if let Some(p) = &args.output {
        ibrod::output::require_extension("-o", p, &["png"])?;
    }
    if let Some(p) = &args.gif {
        ibrod::output::require_extension("--gif", p, &["gif"])?;
    }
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
    if let Some(l) = args.triad_length {
        if !(l > 0.0 && l <= 100.0) {
            return Err(BadInput(format!(
                "render --triad-length {l}: must be in (0, 100] tube radii"
            ))
            .into());
        }
    }
    if args.triad_every == Some(0) {
        return Err(BadInput("render --triad-every 0: must be at least 1".into()).into());
    }
    if let Some(w) = args.ribbon_width {
        if !(w > 0.0 && w <= std::f64::consts::TAU) {
            return Err(BadInput(format!(
                "render --ribbon-width {w}: must be in (0, 2π] tube radii (the whole circumference)"
            ))
            .into());
        }
    }
    if args.window == 0 {
        return Err(BadInput("render --window 0: must be at least 1 point".into()).into());
    }
    let preset = args.view.parse().map_err(|_| {
        BadInput(format!(
            "--view {}: must be one of side, top, iso",
            args.view
        ))
    })?;
    let color_by: ColorBy = args.color_by.parse().map_err(|_| {
        BadInput(format!(
            "--color-by {}: must be one of twist, curvature, strain, none",
            args.color_by
        ))
    })?;
    let rec = read_with(
        &args.files,
        |r| !r.geometry.is_empty(),
        "no geometry frames (record.streams needs centerline)",
    )?;
    let points = rec.geometry[0].positions.len();
    let window = match args.closeup {
        Some(k) if k >= points => {
            return Err(BadInput(format!(
                "render --closeup {k}: the rod has points 0..={}",
                points.saturating_sub(1)
            ))
            .into())
        }
        Some(k) => Some((
            k.saturating_sub(args.window),
            (k + args.window).min(points - 1),
        )),
        None => None,
    };
    let triads = args.triads
        || args.triad_length.is_some()
        || args.triad_every.is_some()
        || window.is_some();
    if triads
        && rec
            .geometry
            .iter()
            .any(|f| f.triads.len() != f.positions.len())
    {
        return Err(BadInput(format!(
            "render --triads: {} holds no triads (record.streams needs triads)",
            args.files[0].display()
        ))
        .into());
    }
    // From the recording's facts (an older file: completed from its scene).
    let facts = rec.draw_facts()?;
    let mut style = RenderStyle {
        tube_radius: facts.kernel_width,
        triads,
        triad_length: args.triad_length.unwrap_or(ibrod::render::TRIAD_LENGTH),
        triad_every: args.triad_every.unwrap_or(0),
        triad_points: window,
        ribbon: args.ribbon || args.ribbon_width.is_some(),
        ribbon_width: args.ribbon_width.unwrap_or(ibrod::render::RIBBON_WIDTH),
        twist_line: !args.no_twist_line,
        color_by,
        spacing: facts.spacing,
        box_side: (!args.no_box).then_some(facts.box_side),
        ..RenderStyle::default()
    };
    if color_by != ColorBy::None
        && ibrod::render::point_values(&rec.geometry[0], color_by, facts.spacing).is_none()
    {
        return Err(BadInput(format!(
            "render --color-by {color_by}: {} holds no {} to colour by",
            args.files[0].display(),
            if color_by == ColorBy::Strain {
                "triads"
            } else {
                "strains"
            }
        ))
        .into());
    }
    let view = View {
        preset,
        azimuth_deg: args.azimuth,
        elevation_deg: args.elevation,
        width: args.width,
        height: args.height,
    };
    let row_at = |step: u64| rec.scalars.iter().find(|r| r.step == step);
    let shape_of = |f: &GeometryFrame| rec.shape_of(f, &facts);
    let caption = |f: &GeometryFrame, contacts: &[ibrod::diagnostics::ContactSite]| {
        let shape = shape_of(f);
        let mut lines = caption_lines(
            &rec.facts.scene_name,
            f,
            row_at(f.step),
            Some((shape.shape, contacts)),
        );
        if let Some((a, b)) = window {
            lines.push(format!("close-up of points {a}-{b}"));
        }
        lines
    };
    // A closed rod is drawn with its closing segment M-1 → 0.
    let drawn = |f: &GeometryFrame| {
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
                .frame_in_time(t)
                .map_err(|why| BadInput(format!("--time {t}: {why}")))?,
            _ => &rec.geometry[rec.geometry.len() - 1],
        };
        let contacts = shape_of(frame).contacts;
        let lines = caption(frame, &contacts);
        let f = drawn(frame);
        let cam = match window {
            Some(w) => Camera::closeup(&f, w, &view, &style, lines.len()),
            None => Camera::for_frame(&f, &view, &style, lines.len()),
        };
        write_png(
            "-o",
            out,
            &render_marked(&f, &cam, &style, &lines, &contacts),
        )?;
        println!(
            "wrote {} (step {}, t = {:.4} s)",
            out.display(),
            frame.step,
            frame.time
        );
    }
    if let Some(gif) = &args.gif {
        let frames: Vec<&GeometryFrame> = rec.geometry.iter().step_by(args.every).collect();
        // One colour scale for the whole animation.
        if color_by != ColorBy::None {
            style.color_range = value_range(frames.iter().flat_map(|f| {
                ibrod::render::point_values(f, color_by, facts.spacing).unwrap_or_default()
            }));
        }
        let lines = caption(frames[0], &shape_of(frames[0]).contacts).len();
        let drawn_frames: Vec<GeometryFrame> = frames.iter().map(|f| drawn(f)).collect();
        let cams = match window {
            Some(w) => Camera::closeups(&drawn_frames, w, &view, &style, lines),
            None => vec![Camera::for_frames(&drawn_frames, &view, &style, lines); frames.len()],
        };
        // Into a temporary file, renamed when whole.
        let tmp = ibrod::output::temporary_path(gif);
        let n = write_gif(
            frames
                .iter()
                .zip(&drawn_frames)
                .zip(&cams)
                .map(|((f, d), cam)| {
                    let contacts = shape_of(f).contacts;
                    render_marked(d, cam, &style, &caption(f, &contacts), &contacts)
                }),
            args.fps,
            &tmp,
        )
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })?;
        ibrod::output::commit("--gif", &tmp, gif)?;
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
    let _locks = check_outputs(&[("-o", Some(&args.output))])?;
    ibrod::output::require_extension("-o", &args.output, &["png"])?;
    if args.runs {
        return plot_runs(args);
    }
    if args.topology {
        use ibrod::record::schema::Quantity;
        let rec = read_with(
            &args.files,
            |r| {
                r.scalars
                    .iter()
                    .any(|row| row.get(Quantity::Twist).is_some())
                    && r.scalars
                        .iter()
                        .any(|row| row.get(Quantity::Writhe).is_some())
            },
            "no twist and writhe rows (record.streams needs diagnostics and topology)",
        )?;
        let title = format!("{}: topology vs time", rec.facts.scene_name);
        ibrod::render::plot_topology(&rec.scalars, &title).write_png(&args.output)?;
        println!("wrote {}", args.output.display());
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(list) = &args.field {
        let fields = list
            .split(',')
            .map(|name| named_field(name.trim()))
            .collect::<Result<Vec<_>>>()?;
        let rec = ibrod::playback::read_pieces(&args.files)?;
        for f in &fields {
            if !rec.scalars.iter().any(|row| row.get(f.quantity).is_some()) {
                return Err(BadInput(format!(
                    "{}: the recording has no rows of {}",
                    args.files[0].display(),
                    f.path
                ))
                .into());
            }
        }
        let names: Vec<String> = fields.iter().map(|f| f.column()).collect();
        let title = format!("{}: {} vs time", rec.facts.scene_name, names.join(", "));
        let quantities: Vec<_> = fields.iter().map(|f| f.quantity).collect();
        ibrod::render::plot_fields(&rec.scalars, &quantities, args.log, &title)
            .write_png(&args.output)?;
        println!("wrote {}", args.output.display());
        return Ok(ExitCode::SUCCESS);
    }
    let rec = read_with(
        &args.files,
        |r| !r.scalars.is_empty(),
        "no energy rows (record.streams needs energies)",
    )?;
    let title = format!("{}: energy vs time", rec.facts.scene_name);
    write_png(
        "-o",
        &args.output,
        &ibrod::render::plot_energy(&rec.scalars, args.log, &title),
    )?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// The stream `--field` names ([`ibrod::record::schema::field_named`]),
/// refused in one line that lists the known ones.
fn named_field(name: &str) -> Result<&'static ibrod::record::schema::Field> {
    field_or_refusal(name, "")
}

/// [`named_field`] for `plot --runs`, whose refusal also lists the fitted
/// helix's fields that only `--runs` draws.
fn named_run_field(name: &str) -> Result<&'static ibrod::record::schema::Field> {
    let helix: Vec<&str> = ibrod::playback::helix::HelixField::ALL
        .iter()
        .map(|(_, p)| *p)
        .collect();
    field_or_refusal(
        name,
        &format!(", and, fitted to each recorded state, {}", helix.join(", ")),
    )
}

fn field_or_refusal(name: &str, more: &str) -> Result<&'static ibrod::record::schema::Field> {
    use ibrod::record::schema::{field_named, FIELDS};
    field_named(name).ok_or_else(|| {
        let known: Vec<&str> = FIELDS.iter().map(|f| f.path).collect();
        BadInput(format!(
            "--field: unknown stream \"{name}\"; known: {}{more} (or their names: writhe, energy_bend, ...)",
            known.join(", ")
        ))
        .into()
    })
}

/// `plot --runs`: one line per recording of the field asked for.
fn plot_runs(args: PlotArgs) -> Result<ExitCode> {
    let name = args.field.as_deref().unwrap_or("diagnostics/writhe");
    if name.contains(',') {
        return Err(BadInput(format!(
            "--field {name}: --runs draws one field of each run; give one"
        ))
        .into());
    }
    if !args.label.is_empty() && args.label.len() != args.files.len() {
        return Err(BadInput(format!(
            "--label: {} labels for {} runs; give one per file, in their order",
            args.label.len(),
            args.files.len()
        ))
        .into());
    }
    if let Some(helix) = ibrod::playback::helix::HelixField::parse(name) {
        if args.against.is_some() {
            return Err(BadInput(format!("--against: {name} is drawn against time only")).into());
        }
        return plot_helix_runs(&args, name, helix);
    }
    let field = named_run_field(name)?;
    let against = args.against.as_deref().map(named_field).transpose()?;
    let mut runs = Vec::new();
    for (k, file) in args.files.iter().enumerate() {
        let rec = read_with(
            std::slice::from_ref(file),
            |r| {
                r.scalars
                    .iter()
                    .any(|row| row.get(field.quantity).is_some())
            },
            &format!("no rows of {}", field.path),
        )?;
        let label = args
            .label
            .get(k)
            .cloned()
            .unwrap_or_else(|| run_label(&rec.facts));
        runs.push((label, rec.scalars));
    }
    let title = match against {
        Some(a) => format!("{} vs {}", field.path, a.path),
        None => format!("{} vs time", field.path),
    };
    write_png(
        "-o",
        &args.output,
        &ibrod::render::plot_runs(
            &runs,
            field.quantity,
            against.map(|a| a.quantity),
            (args.log_x, args.log),
            &title,
        ),
    )?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// `plot --runs --field helix/...`: one line per recording of the helix
/// fitted to each of its geometry frames, labelled by the rod's twist (or
/// `--label`).
fn plot_helix_runs(
    args: &PlotArgs,
    name: &str,
    field: ibrod::playback::helix::HelixField,
) -> Result<ExitCode> {
    let mut lines = Vec::new();
    for (k, file) in args.files.iter().enumerate() {
        let rec = read_with(
            std::slice::from_ref(file),
            |r| !r.geometry.is_empty(),
            "no geometry frames (record.streams needs the centerline)",
        )?;
        let points = ibrod::playback::helix::helix_series(&rec, field)
            .map_err(|why| BadInput(format!("{}: {why}", file.display())))?;
        let label = args
            .label
            .get(k)
            .cloned()
            .unwrap_or_else(|| twist_label(&rec.facts));
        lines.push((label, points));
    }
    let title = format!("{name} vs time");
    write_png(
        "-o",
        &args.output,
        &ibrod::render::plot_run_lines(
            &lines,
            ("t (s)", field.label()),
            (args.log_x, args.log),
            &title,
        ),
    )?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// `τ = 2.5π, μ = 0.01`: the rod's twist (the scene's `rod.twist` as
/// written) and the viscosity, from the scene a recording stores.
fn twist_label(facts: &ibrod::record::RunFacts) -> String {
    let tau = facts.scene_toml.parse::<toml::Table>().ok().and_then(|t| {
        match t.get("rod")?.get("twist")? {
            toml::Value::String(s) => Some(s.replace("pi", "π")),
            v => v
                .as_float()
                .or(v.as_integer().map(|i| i as f64))
                .map(|x| format!("{x}")),
        }
    });
    match tau {
        Some(tau) => format!("τ = {tau}, {}", run_label(facts)),
        None => run_label(facts),
    }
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
    let _locks = check_outputs(&[("-o", Some(&args.output))])?;
    ibrod::output::require_extension("-o", &args.output, &["png"])?;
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
    write_png(
        "-o",
        &args.output,
        &ibrod::study::sweep_plot::plot_sweep(&lines, &plot, &args.title, args.log_x, args.log_y),
    )?;
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

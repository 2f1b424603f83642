//! `ibrod export`: a recording's numbers as CSV, NumPy or Parquet.
use super::*;
use anyhow::Result;
use clap::Args;
use ibrod::playback::export::{self, ExportFormat, Part, Selection, Span};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ExportArgs {
    /// Recording file (.rrd or .mcap); several files are the pieces of one
    /// run resumed from checkpoints, read as one timeline.
    #[arg(required = true, num_args = 1..)]
    files: Vec<PathBuf>,
    /// Output file: .csv or .parquet (one table) or .npz (NumPy arrays).
    #[arg(short = 'o', long = "out", alias = "output", value_name = "OUT")]
    output: PathBuf,
    /// Comma-separated: positions, triads, strains (one row per frame and
    /// point), energies, diagnostics (one row per scalar row). A .csv or
    /// .parquet file holds one of the two kinds. Default: positions,
    /// triads, strains; for .npz, all five.
    #[arg(long, value_name = "LIST")]
    fields: Option<String>,
    /// Every K-th recorded frame and scalar row of the range, from its first.
    #[arg(long, value_name = "K", default_value_t = 1, allow_hyphen_values = true, value_parser = super::values::count)]
    every: usize,
    /// Steps to export: N, or a range A..B (A.. and ..B leave an end open).
    #[arg(long, value_name = "A..B", conflicts_with = "time")]
    step: Option<String>,
    /// Simulated times to export, s: a range T0..T1 (T0.. and ..T1 leave an
    /// end open).
    #[arg(long, value_name = "T0..T1")]
    time: Option<String>,
}

pub fn export(args: ExportArgs) -> Result<ExitCode> {
    let bad = |e: export::ExportError| -> anyhow::Error { BadInput(e.to_string()).into() };
    let format = ExportFormat::of(&args.output).ok_or_else(|| {
        BadInput(format!(
            "-o {}: unknown format; use a .csv, .npz or .parquet file name",
            args.output.display()
        ))
    })?;
    let parts = match &args.fields {
        Some(list) => Part::parse_list(list).map_err(bad)?,
        None => format.default_parts(),
    };
    let sel = Selection {
        parts,
        every: args.every,
        steps: args
            .step
            .as_deref()
            .map(Span::parse_steps)
            .transpose()
            .map_err(bad)?
            .unwrap_or_default(),
        times: args
            .time
            .as_deref()
            .map(Span::parse_times)
            .transpose()
            .map_err(bad)?
            .unwrap_or_default(),
    };
    check_outputs(&[("-o", Some(&args.output))])?;
    let rec = ibrod::playback::read_pieces(&args.files)?;
    let out = export::export(&rec, format, &sel, &args.output).map_err(bad)?;
    ibrod::output::write_atomic("-o", &args.output, &out.bytes)?;
    let c = out.counts;
    let mut held = Vec::new();
    let plural = |n: usize| if n == 1 { "" } else { "s" };
    if c.frames > 0 {
        held.push(format!(
            "{} frame{} of {} points",
            c.frames,
            plural(c.frames),
            c.points
        ));
    }
    if c.rows > 0 {
        held.push(format!("{} scalar row{}", c.rows, plural(c.rows)));
    }
    let steps = c
        .steps
        .map_or(String::new(), |(a, b)| format!(", steps {a}..{b}"));
    println!(
        "wrote {} ({}{steps}; {} bytes)",
        args.output.display(),
        held.join(" and "),
        out.bytes.len()
    );
    if rec.truncated {
        eprintln!(
            "ibrod: warning: the recording was not finished (truncated); exported what it holds"
        );
    }
    Ok(ExitCode::SUCCESS)
}

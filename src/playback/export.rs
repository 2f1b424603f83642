//! `ibrod export`: a recording's states and scalars as numbers for other
//! tools, in CSV, NumPy (`.npz`) or Parquet files (docs/analysis.md).
//!
//! A recording holds two kinds of rows: geometry frames (the rod's points,
//! triads and segment strains at the drawing's or the state's cadence) and
//! scalar rows (energies and diagnostics, usually every step). A CSV or a
//! Parquet file is one table, so it holds one kind: the *point table*, one
//! row per frame and point (`step, time, point, x, y, z, d1x … d3z, omega1,
//! omega2, omega3`), or the *step table*, one row per scalar row (`step,
//! time, energy_bend, …, writhe, …`). An `.npz` file holds both, as arrays
//! shaped by frame and point. [`Selection`] picks the parts, a step or time
//! range and every K-th row; [`export`] turns a [`Recording`] (the pieces of
//! a resumed run already joined by [`super::read_pieces`]) into the bytes of
//! the file.

use super::recording::Recording;
use crate::record::schema::{Field, GeometryFrame, ScalarRow, Topic, FIELDS};
use std::path::Path;

/// A file format `export` writes, chosen by the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportFormat {
    /// `.csv`: one table, a header line and comma-separated numbers.
    Csv,
    /// `.npz`: NumPy's zip of `.npy` arrays (`numpy.load`).
    Npz,
    /// `.parquet`: one table in Apache Parquet (pyarrow, polars, pandas).
    Parquet,
}

impl ExportFormat {
    /// The format of `path` by its extension, if it is one of the three.
    pub fn of(path: &Path) -> Option<ExportFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "csv" => Some(ExportFormat::Csv),
            "npz" => Some(ExportFormat::Npz),
            "parquet" => Some(ExportFormat::Parquet),
            _ => None,
        }
    }

    /// True when a file of this format holds one table (CSV, Parquet).
    pub fn is_table(self) -> bool {
        self != ExportFormat::Npz
    }

    /// The parts exported when `--fields` is not given: everything a file
    /// of this format holds (a table: the point table's parts).
    pub fn default_parts(self) -> Vec<Part> {
        if self.is_table() {
            vec![Part::Positions, Part::Triads, Part::Strains]
        } else {
            Part::ALL.to_vec()
        }
    }
}

/// What can be exported (`--fields`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Part {
    /// The points `X_k`, cm (columns `x, y, z`).
    Positions,
    /// The triads `D1, D2, D3` of each point (columns `d1x … d3z`).
    Triads,
    /// The strains `Ω1, Ω2, Ω3` of each segment, 1/cm (columns `omega1,
    /// omega2, omega3`; segment k runs from point k to point k + 1).
    Strains,
    /// The energies of [`FIELDS`] (columns `energy_bend`, …), g cm²/s².
    Energies,
    /// The diagnostics of [`FIELDS`] and the time step (columns `twist`,
    /// `writhe`, …, `time_step`).
    Diagnostics,
}

impl Part {
    /// Every part, in the order of their columns.
    pub const ALL: [Part; 5] = [
        Part::Positions,
        Part::Triads,
        Part::Strains,
        Part::Energies,
        Part::Diagnostics,
    ];

    /// The name `--fields` takes.
    pub fn name(self) -> &'static str {
        match self {
            Part::Positions => "positions",
            Part::Triads => "triads",
            Part::Strains => "strains",
            Part::Energies => "energies",
            Part::Diagnostics => "diagnostics",
        }
    }

    /// True for a part of the geometry frames (one value per point or
    /// segment), false for a part of the scalar rows.
    pub fn per_point(self) -> bool {
        matches!(self, Part::Positions | Part::Triads | Part::Strains)
    }

    /// The parts of a comma-separated list such as `positions,triads`, in
    /// column order, each once.
    pub fn parse_list(text: &str) -> Result<Vec<Part>, ExportError> {
        let mut parts = Vec::new();
        for word in text.split(',').map(str::trim) {
            let part = Part::ALL
                .into_iter()
                .find(|p| p.name() == word)
                .ok_or_else(|| ExportError::BadFlag {
                    flag: "--fields",
                    value: text.to_string(),
                    allowed: format!(
                        "unknown field \"{word}\"; a comma-separated list of {}",
                        Part::ALL.map(Part::name).join(", ")
                    ),
                })?;
            parts.push(part);
        }
        parts.sort();
        parts.dedup();
        Ok(parts)
    }
}

/// An inclusive range `lo..hi` of steps or times; either end may be open.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Span<T> {
    /// The first value kept, if bounded below.
    pub lo: Option<T>,
    /// The last value kept, if bounded above.
    pub hi: Option<T>,
}

impl Span<u64> {
    /// `--step N` (that step alone), `A..B`, `A..` or `..B`.
    pub fn parse_steps(text: &str) -> Result<Span<u64>, ExportError> {
        let bad = || ExportError::BadFlag {
            flag: "--step",
            value: text.to_string(),
            allowed: "expected a step N or a range A..B of steps (either end may be left out)"
                .into(),
        };
        let num = |s: &str| -> Result<Option<u64>, ExportError> {
            let s = s.trim();
            if s.is_empty() {
                return Ok(None);
            }
            s.parse().map(Some).map_err(|_| bad())
        };
        let span = match text.split_once("..") {
            Some((a, b)) => Span {
                lo: num(a)?,
                hi: num(b)?,
            },
            None => {
                let n = num(text)?.ok_or_else(bad)?;
                Span {
                    lo: Some(n),
                    hi: Some(n),
                }
            }
        };
        if matches!((span.lo, span.hi), (Some(a), Some(b)) if a > b) {
            return Err(ExportError::BadFlag {
                flag: "--step",
                value: text.to_string(),
                allowed: "the range ends before it starts".into(),
            });
        }
        Ok(span)
    }

    /// True when `step` lies in the range.
    pub fn contains(&self, step: u64) -> bool {
        self.lo.is_none_or(|a| step >= a) && self.hi.is_none_or(|b| step <= b)
    }
}

/// Relative slack on a time bound, so that a recorded time summed from
/// steps (0.99999999 s) counts as the 1 s a user types.
const TIME_SLACK: f64 = 1e-9;

impl Span<f64> {
    /// `--time T0..T1` (seconds; `T0..` or `..T1` leave an end open).
    pub fn parse_times(text: &str) -> Result<Span<f64>, ExportError> {
        let bad = |allowed: &str| ExportError::BadFlag {
            flag: "--time",
            value: text.to_string(),
            allowed: allowed.to_string(),
        };
        let shape = "expected a range T0..T1 of seconds (either end may be left out)";
        let (a, b) = text.split_once("..").ok_or_else(|| bad(shape))?;
        let num = |s: &str| -> Result<Option<f64>, ExportError> {
            let s = s.trim();
            if s.is_empty() {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(bad(shape)),
            }
        };
        let span = Span {
            lo: num(a)?,
            hi: num(b)?,
        };
        if matches!((span.lo, span.hi), (Some(a), Some(b)) if a > b) {
            return Err(bad("the range ends before it starts"));
        }
        Ok(span)
    }

    /// True when `t` lies in the range (to within a billionth of a second
    /// per second of the bound).
    pub fn contains(&self, t: f64) -> bool {
        let slack = |v: f64| TIME_SLACK * v.abs().max(1.0);
        self.lo.is_none_or(|a| t >= a - slack(a)) && self.hi.is_none_or(|b| t <= b + slack(b))
    }
}

/// What to export of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// The parts, in column order ([`Part::parse_list`]).
    pub parts: Vec<Part>,
    /// Every K-th frame and scalar row of the range, from the first.
    pub every: usize,
    /// The steps kept.
    pub steps: Span<u64>,
    /// The times kept, s.
    pub times: Span<f64>,
}

impl Selection {
    /// Everything of `parts`, every row.
    pub fn all(parts: Vec<Part>) -> Selection {
        Selection {
            parts,
            every: 1,
            steps: Span::default(),
            times: Span::default(),
        }
    }

    fn has(&self, p: Part) -> bool {
        self.parts.contains(&p)
    }

    fn keeps(&self, step: u64, time: f64) -> bool {
        self.steps.contains(step) && self.times.contains(time)
    }

    /// The frames of `rec` this selection keeps.
    fn frames<'a>(&self, rec: &'a Recording) -> Vec<&'a GeometryFrame> {
        rec.geometry
            .iter()
            .filter(|f| self.keeps(f.step, f.time))
            .step_by(self.every.max(1))
            .collect()
    }

    /// The scalar rows of `rec` this selection keeps.
    fn rows<'a>(&self, rec: &'a Recording) -> Vec<&'a ScalarRow> {
        rec.scalars
            .iter()
            .filter(|r| self.keeps(r.step, r.time))
            .step_by(self.every.max(1))
            .collect()
    }
}

/// Why an export was refused: a flag, or what the recording lacks.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A flag's value.
    #[error("{flag} {value}: {allowed}")]
    BadFlag {
        /// The flag.
        flag: &'static str,
        /// Its value as given.
        value: String,
        /// What it allows.
        allowed: String,
    },
    /// The recording does not hold what was asked for.
    #[error("{path}: {reason}")]
    Lacks {
        /// The recording (its first piece).
        path: std::path::PathBuf,
        /// What it lacks, and what would record it.
        reason: String,
    },
    /// The export does not fit the format.
    #[error("{path}: {reason}")]
    TooLarge {
        /// The output file.
        path: std::path::PathBuf,
        /// The size and the limit.
        reason: String,
    },
}

/// The values of one column.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// Integers (steps, point numbers, counts); `None` where not recorded.
    Int(Vec<Option<i64>>),
    /// Numbers; `None` where not recorded.
    Float(Vec<Option<f64>>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::Int(v) => v.len(),
            Values::Float(v) => v.len(),
        }
    }
}

/// One column of a table: its name, unit and values.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Its name in the file's header.
    pub name: String,
    /// Unit (empty: a count or a pure number).
    pub unit: &'static str,
    /// Its values, one per row.
    pub values: Values,
}

/// One table: columns of equal length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// The columns, in order.
    pub columns: Vec<Column>,
}

impl Table {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    fn int(&mut self, name: &str, unit: &'static str, v: Vec<Option<i64>>) {
        self.columns.push(Column {
            name: name.to_string(),
            unit,
            values: Values::Int(v),
        });
    }

    fn float(&mut self, name: &str, unit: &'static str, v: Vec<Option<f64>>) {
        self.columns.push(Column {
            name: name.to_string(),
            unit,
            values: Values::Float(v),
        });
    }
}

/// The names of the triad columns, `d1x … d3z` (D_i's components, D1 first).
pub const TRIAD_COLUMNS: [&str; 9] = [
    "d1x", "d1y", "d1z", "d2x", "d2y", "d2z", "d3x", "d3y", "d3z",
];

/// The names of the strain columns.
pub const STRAIN_COLUMNS: [&str; 3] = ["omega1", "omega2", "omega3"];

/// The scalar fields of `parts` that `rec` holds in any row, in table order.
fn scalar_fields(rec: &Recording, parts: &Selection) -> Vec<&'static Field> {
    FIELDS
        .iter()
        .filter(|f| match f.topic {
            Topic::Energy => parts.has(Part::Energies),
            Topic::Diagnostics => parts.has(Part::Diagnostics),
            // A held or loaded rod's ends, their tethers' energy and the
            // loads' work go with either table of scalars.
            Topic::Ends => parts.has(Part::Energies) || parts.has(Part::Diagnostics),
        })
        .filter(|f| rec.scalars.iter().any(|r| r.get(f.quantity).is_some()))
        .collect()
}

/// What an export holds, for the line the command prints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportCounts {
    /// Geometry frames exported.
    pub frames: usize,
    /// Points per frame.
    pub points: usize,
    /// Scalar rows exported.
    pub rows: usize,
    /// The first and last step exported.
    pub steps: Option<(u64, u64)>,
}

/// The refusal of a recording that lacks what `sel` asks for.
fn lacks(rec: &Recording, reason: String) -> ExportError {
    ExportError::Lacks {
        path: rec.path.clone(),
        reason,
    }
}

/// The range a recording spans, for a refusal of an empty selection.
fn span_text(rec: &Recording) -> String {
    match (rec.step_range(), rec.time_range()) {
        (Some((a, b)), Some((t0, t1))) => format!("steps {a}..{b}, t = {t0}..{t1} s"),
        _ => "nothing".into(),
    }
}

/// The frames `sel` keeps, checked to hold each per-point part it asks for.
fn checked_frames<'a>(
    rec: &'a Recording,
    sel: &Selection,
) -> Result<Vec<&'a GeometryFrame>, ExportError> {
    let wanted: Vec<Part> = sel
        .parts
        .iter()
        .copied()
        .filter(|p| p.per_point())
        .collect();
    if wanted.is_empty() {
        return Ok(Vec::new());
    }
    if rec.geometry.is_empty() {
        return Err(lacks(
            rec,
            format!(
                "--fields {}: the recording has no geometry frames (record.streams needs \
                 centerline; an MCAP file needs record.state_every)",
                wanted
                    .iter()
                    .map(|p| p.name())
                    .collect::<Vec<_>>()
                    .join(",")
            ),
        ));
    }
    let frames = sel.frames(rec);
    if frames.is_empty() {
        return Err(lacks(
            rec,
            format!(
                "no geometry frame in the range asked for (the recording holds {})",
                span_text(rec)
            ),
        ));
    }
    let m = frames[0].positions.len();
    let segments = if rec.facts.closed {
        m
    } else {
        m.saturating_sub(1)
    };
    for f in &frames {
        if f.positions.len() != m {
            return Err(lacks(
                rec,
                format!(
                    "step {}: {} points, where the first frame exported has {m}",
                    f.step,
                    f.positions.len()
                ),
            ));
        }
        if sel.has(Part::Triads) && f.triads.len() != m {
            return Err(lacks(
                rec,
                format!(
                    "--fields triads: the recording holds no triads at step {} \
                     (record.streams needs triads)",
                    f.step
                ),
            ));
        }
        if sel.has(Part::Strains) && f.strains.len() != segments {
            return Err(lacks(
                rec,
                format!(
                    "--fields strains: the recording holds {} strains at step {}, not one per \
                     segment ({segments})",
                    f.strains.len(),
                    f.step
                ),
            ));
        }
    }
    Ok(frames)
}

/// The rows `sel` keeps and their fields, checked to be there.
fn checked_rows<'a>(
    rec: &'a Recording,
    sel: &Selection,
) -> Result<(Vec<&'a ScalarRow>, Vec<&'static Field>), ExportError> {
    let wanted: Vec<Part> = sel
        .parts
        .iter()
        .copied()
        .filter(|p| !p.per_point())
        .collect();
    if wanted.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let fields = scalar_fields(rec, sel);
    for p in &wanted {
        let topic = if *p == Part::Energies {
            Topic::Energy
        } else {
            Topic::Diagnostics
        };
        if !fields.iter().any(|f| f.topic == topic) {
            return Err(lacks(
                rec,
                format!(
                    "--fields {}: the recording holds none (record.streams needs {})",
                    p.name(),
                    p.name()
                ),
            ));
        }
    }
    let rows = sel.rows(rec);
    if rows.is_empty() {
        return Err(lacks(
            rec,
            format!(
                "no scalar row in the range asked for (the recording holds {})",
                span_text(rec)
            ),
        ));
    }
    Ok((rows, fields))
}

/// The point table of `rec`: one row per kept frame and point, with the
/// columns `step, time, point` and those of the per-point parts of `sel`.
/// Segment k's strains sit on point k's row (an open rod's last point has
/// none).
pub fn point_table(rec: &Recording, sel: &Selection) -> Result<Table, ExportError> {
    let frames = checked_frames(rec, sel)?;
    let mut t = Table::default();
    let each = |get: &dyn Fn(&GeometryFrame, usize) -> Option<f64>| -> Vec<Option<f64>> {
        frames
            .iter()
            .flat_map(|f| (0..f.positions.len()).map(move |k| get(f, k)))
            .collect()
    };
    let each_int = |get: &dyn Fn(&GeometryFrame, usize) -> i64| -> Vec<Option<i64>> {
        frames
            .iter()
            .flat_map(|f| (0..f.positions.len()).map(move |k| Some(get(f, k))))
            .collect()
    };
    t.int("step", "", each_int(&|f, _| f.step as i64));
    t.float("time", "s", each(&|f, _| Some(f.time)));
    t.int("point", "", each_int(&|_, k| k as i64));
    if sel.has(Part::Positions) {
        for (c, name) in ["x", "y", "z"].into_iter().enumerate() {
            t.float(name, "cm", each(&|f, k| Some(f.positions[k][c])));
        }
    }
    if sel.has(Part::Triads) {
        for (i, name) in TRIAD_COLUMNS.into_iter().enumerate() {
            let (d, c) = (i / 3, i % 3);
            t.float(name, "", each(&|f, k| Some(f.triads[k].col(d)[c])));
        }
    }
    if sel.has(Part::Strains) {
        for (c, name) in STRAIN_COLUMNS.into_iter().enumerate() {
            t.float(name, "1/cm", each(&|f, k| f.strains.get(k).map(|s| s[c])));
        }
    }
    Ok(t)
}

/// The step table of `rec`: one row per kept scalar row, with the columns
/// `step, time` and each field of the scalar parts of `sel` the recording
/// holds ([`Field::column`]); a value not recorded at a row (the writhe
/// between drawings) is absent.
pub fn step_table(rec: &Recording, sel: &Selection) -> Result<Table, ExportError> {
    let (rows, fields) = checked_rows(rec, sel)?;
    let mut t = Table::default();
    t.int(
        "step",
        "",
        rows.iter().map(|r| Some(r.step as i64)).collect(),
    );
    t.float("time", "s", rows.iter().map(|r| Some(r.time)).collect());
    for f in fields {
        let name = f.column();
        let values = rows.iter().map(|r| r.get(f.quantity));
        if f.integer {
            t.int(&name, f.unit, values.map(|v| v.map(|v| v as i64)).collect());
        } else {
            t.float(&name, f.unit, values.collect());
        }
    }
    Ok(t)
}

/// The table a CSV or Parquet file of `sel` holds: the point table or the
/// step table. Parts of both kinds are refused (they have different rows).
pub fn table(rec: &Recording, sel: &Selection) -> Result<Table, ExportError> {
    let (points, steps): (Vec<Part>, Vec<Part>) = sel.parts.iter().partition(|p| p.per_point());
    match (points.is_empty(), steps.is_empty()) {
        (false, true) => point_table(rec, sel),
        (true, false) => step_table(rec, sel),
        _ => Err(ExportError::BadFlag {
            flag: "--fields",
            value: sel
                .parts
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(","),
            allowed: "a .csv or .parquet file holds one table: per-point fields (positions, \
                      triads, strains) or per-step fields (energies, diagnostics), not both \
                      (export them to two files, or to one .npz)"
                .into(),
        }),
    }
}

/// What [`export`] made: the file's bytes and what they hold.
#[derive(Clone, Debug)]
pub struct Exported {
    /// The file.
    pub bytes: Vec<u8>,
    /// What it holds.
    pub counts: ExportCounts,
}

/// The file of `format` that holds `sel` of `rec` (`out` names the output
/// in refusals).
pub fn export(
    rec: &Recording,
    format: ExportFormat,
    sel: &Selection,
    out: &Path,
) -> Result<Exported, ExportError> {
    if sel.parts.is_empty() {
        return Err(ExportError::BadFlag {
            flag: "--fields",
            value: String::new(),
            allowed: "name at least one field".into(),
        });
    }
    if sel.every == 0 {
        return Err(ExportError::BadFlag {
            flag: "--every",
            value: "0".into(),
            allowed: "must be at least 1".into(),
        });
    }
    let frames = checked_frames(rec, sel)?;
    let (rows, _) = checked_rows(rec, sel)?;
    let first_last = frames
        .iter()
        .map(|f| f.step)
        .chain(rows.iter().map(|r| r.step))
        .fold(None, |acc: Option<(u64, u64)>, s| match acc {
            None => Some((s, s)),
            Some((a, b)) => Some((a.min(s), b.max(s))),
        });
    let counts = ExportCounts {
        frames: frames.len(),
        points: frames.first().map_or(0, |f| f.positions.len()),
        rows: rows.len(),
        steps: first_last,
    };
    let bytes = match format {
        ExportFormat::Csv => csv(&table(rec, sel)?),
        ExportFormat::Parquet => parquet(&table(rec, sel)?, rec, out)?,
        ExportFormat::Npz => npz(rec, sel, out)?,
    };
    Ok(Exported { bytes, counts })
}

/// A table as CSV: a header line, then a line per row; numbers at full
/// precision (the shortest text that reads back as the same f64), an
/// absent value as an empty field.
pub fn csv(t: &Table) -> Vec<u8> {
    use std::fmt::Write as _;
    let mut s = String::new();
    let names: Vec<&str> = t.columns.iter().map(|c| c.name.as_str()).collect();
    s.push_str(&names.join(","));
    s.push('\n');
    for i in 0..t.rows() {
        for (j, c) in t.columns.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            match &c.values {
                Values::Int(v) => {
                    if let Some(x) = v[i] {
                        let _ = write!(s, "{x}");
                    }
                }
                Values::Float(v) => {
                    if let Some(x) = v[i].filter(|x| x.is_finite()) {
                        let _ = write!(s, "{x:?}");
                    }
                }
            }
        }
        s.push('\n');
    }
    s.into_bytes()
}

/// A table as one Parquet file (uncompressed, one row group), each column
/// with its unit in the field's metadata (`unit`), and the recording's
/// scene and the version that exported it in the schema's and the file's
/// key-value metadata (`ibrod.scene`, `ibrod.version`).
fn parquet(t: &Table, rec: &Recording, out: &Path) -> Result<Vec<u8>, ExportError> {
    use parquet::arrow::ArrowWriter;
    use parquet::file::metadata::KeyValue;
    use parquet::file::properties::WriterProperties;
    use rerun::external::arrow::array::{ArrayRef, Float64Array, Int64Array, RecordBatch};
    use rerun::external::arrow::datatypes::{DataType, Field as ArrowField, Schema};
    use std::sync::Arc;
    let fail = |e: parquet::errors::ParquetError| ExportError::TooLarge {
        path: out.to_path_buf(),
        reason: format!("cannot write Parquet: {e}"),
    };
    let mut fields = Vec::new();
    let mut arrays: Vec<ArrayRef> = Vec::new();
    for c in &t.columns {
        let (dt, array, nullable): (DataType, ArrayRef, bool) = match &c.values {
            Values::Int(v) => (
                DataType::Int64,
                Arc::new(Int64Array::from(v.clone())),
                v.iter().any(Option::is_none),
            ),
            Values::Float(v) => {
                let v: Vec<Option<f64>> = v.iter().map(|x| x.filter(|x| x.is_finite())).collect();
                let nullable = v.iter().any(Option::is_none);
                (DataType::Float64, Arc::new(Float64Array::from(v)), nullable)
            }
        };
        let mut f = ArrowField::new(&c.name, dt, nullable);
        if !c.unit.is_empty() {
            f = f.with_metadata([("unit".to_string(), c.unit.to_string())].into());
        }
        fields.push(f);
        arrays.push(array);
    }
    let facts = [
        ("ibrod.scene".to_string(), rec.facts.scene_toml.clone()),
        (
            "ibrod.version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
    ];
    let schema = Arc::new(Schema::new(fields).with_metadata(facts.clone().into()));
    let batch =
        RecordBatch::try_new(schema.clone(), arrays).map_err(|e| ExportError::TooLarge {
            path: out.to_path_buf(),
            reason: format!("cannot build the table: {e}"),
        })?;
    let mut bytes = Vec::new();
    let props = WriterProperties::builder()
        .set_key_value_metadata(Some(
            facts
                .into_iter()
                .map(|(k, v)| KeyValue::new(k, v))
                .collect(),
        ))
        .build();
    let mut w = ArrowWriter::try_new(&mut bytes, schema, Some(props)).map_err(fail)?;
    w.write(&batch).map_err(fail)?;
    w.close().map_err(fail)?;
    Ok(bytes)
}

/// One array of an `.npz` file: its name, shape and data.
struct NpyArray {
    name: String,
    shape: Vec<usize>,
    data: NpyData,
}

enum NpyData {
    F64(Vec<f64>),
    I64(Vec<i64>),
    /// A 0-d unicode string (`<U n`, UTF-32).
    Text(String),
}

impl NpyArray {
    fn f64(name: &str, shape: Vec<usize>, data: Vec<f64>) -> Self {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        NpyArray {
            name: name.to_string(),
            shape,
            data: NpyData::F64(data),
        }
    }

    fn i64(name: &str, data: Vec<i64>) -> Self {
        NpyArray {
            name: name.to_string(),
            shape: vec![data.len()],
            data: NpyData::I64(data),
        }
    }

    /// The `.npy` file: the magic, version 1.0, the header (padded so that
    /// the data start at a multiple of 64 bytes, as numpy writes it) and
    /// the data, little-endian, C order.
    fn to_npy(&self) -> Vec<u8> {
        let (descr, shape) = match &self.data {
            NpyData::F64(_) => ("<f8".to_string(), self.shape.clone()),
            NpyData::I64(_) => ("<i8".to_string(), self.shape.clone()),
            NpyData::Text(s) => (format!("<U{}", s.chars().count().max(1)), Vec::new()),
        };
        let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
        let shape_text = match dims.len() {
            1 => format!("({},)", dims[0]),
            _ => format!("({})", dims.join(", ")),
        };
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
        // magic (6) + version (2) + header length (2) + header + '\n'.
        let unpadded = 10 + header.len() + 1;
        header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
        header.push('\n');
        let mut out = Vec::with_capacity(10 + header.len());
        out.extend_from_slice(b"\x93NUMPY\x01\x00");
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        match &self.data {
            NpyData::F64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::I64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::Text(s) => {
                s.chars()
                    .for_each(|c| out.extend_from_slice(&(c as u32).to_le_bytes()));
                if s.is_empty() {
                    out.extend_from_slice(&[0; 4]);
                }
            }
        }
        out
    }
}

/// The arrays of an `.npz` export of `sel`: `frame_step`, `frame_time`
/// (F), `positions` (F, M, 3), `triads` (F, M, 3, 3) with `triads[f, k, i]`
/// the vector D_{i+1}, `strains` (F, S, 3) for the frames; `step`, `time`
/// and a column per scalar field (R) for the scalar rows, NaN where a value
/// was not recorded; `scene`, the recorded scene's TOML.
fn npz_arrays(rec: &Recording, sel: &Selection) -> Result<Vec<NpyArray>, ExportError> {
    let frames = checked_frames(rec, sel)?;
    let (rows, fields) = checked_rows(rec, sel)?;
    let mut arrays = Vec::new();
    if !frames.is_empty() {
        let (n, m) = (frames.len(), frames[0].positions.len());
        arrays.push(NpyArray::i64(
            "frame_step",
            frames.iter().map(|f| f.step as i64).collect(),
        ));
        arrays.push(NpyArray::f64(
            "frame_time",
            vec![n],
            frames.iter().map(|f| f.time).collect(),
        ));
        if sel.has(Part::Positions) {
            let data = frames
                .iter()
                .flat_map(|f| f.positions.iter().flat_map(|p| p.to_array()))
                .collect();
            arrays.push(NpyArray::f64("positions", vec![n, m, 3], data));
        }
        if sel.has(Part::Triads) {
            let data = frames
                .iter()
                .flat_map(|f| {
                    f.triads
                        .iter()
                        .flat_map(|d| [d.x_axis, d.y_axis, d.z_axis].map(|v| v.to_array()))
                        .flatten()
                })
                .collect();
            arrays.push(NpyArray::f64("triads", vec![n, m, 3, 3], data));
        }
        if sel.has(Part::Strains) {
            let s = frames[0].strains.len();
            let data = frames
                .iter()
                .flat_map(|f| f.strains.iter().flat_map(|o| o.to_array()))
                .collect();
            arrays.push(NpyArray::f64("strains", vec![n, s, 3], data));
        }
    }
    if !rows.is_empty() {
        arrays.push(NpyArray::i64(
            "step",
            rows.iter().map(|r| r.step as i64).collect(),
        ));
        arrays.push(NpyArray::f64(
            "time",
            vec![rows.len()],
            rows.iter().map(|r| r.time).collect(),
        ));
        for f in fields {
            let data = rows
                .iter()
                .map(|r| r.get(f.quantity).unwrap_or(f64::NAN))
                .collect();
            arrays.push(NpyArray::f64(&f.column(), vec![rows.len()], data));
        }
    }
    arrays.push(NpyArray {
        name: "scene".into(),
        shape: Vec::new(),
        data: NpyData::Text(rec.facts.scene_toml.clone()),
    });
    Ok(arrays)
}

fn npz(rec: &Recording, sel: &Selection, out: &Path) -> Result<Vec<u8>, ExportError> {
    let files: Vec<(String, Vec<u8>)> = npz_arrays(rec, sel)?
        .into_iter()
        .map(|a| (format!("{}.npy", a.name), a.to_npy()))
        .collect();
    stored_zip(&files).ok_or_else(|| ExportError::TooLarge {
        path: out.to_path_buf(),
        reason: "the arrays pass the 4 GiB of a zip file without its 64-bit extension; \
                 export fewer frames (--every, --step or --time)"
            .into(),
    })
}

/// A zip archive of `files` (name, bytes), stored without compression, as
/// `numpy.savez` writes one: a local header and the bytes of each file,
/// then the central directory. The date is fixed (1980-01-01), so the same
/// export gives the same bytes. `None` when it would pass 4 GiB.
fn stored_zip(files: &[(String, Vec<u8>)]) -> Option<Vec<u8>> {
    const DOS_DATE: u16 = (1 << 5) | 1; // 1980-01-01
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in files {
        let offset = u32::try_from(out.len()).ok()?;
        let size = u32::try_from(data.len()).ok()?;
        let crc = crc32fast::hash(data);
        let name_len = u16::try_from(name.len()).ok()?;
        // Local file header.
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        for v in [20u16, 0, 0, 0, DOS_DATE] {
            out.extend_from_slice(&v.to_le_bytes()); // version, flags, method, time, date
        }
        for v in [crc, size, size] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&name_len.to_le_bytes());
        out.extend_from_slice(&0u16.to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(data);
        // Its central directory entry.
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        for v in [20u16, 20, 0, 0, 0, DOS_DATE] {
            central.extend_from_slice(&v.to_le_bytes()); // made by, needed, flags, method, time, date
        }
        for v in [crc, size, size] {
            central.extend_from_slice(&v.to_le_bytes());
        }
        for v in [name_len, 0, 0, 0, 0] {
            central.extend_from_slice(&v.to_le_bytes()); // name, extra, comment, disk, internal
        }
        central.extend_from_slice(&0u32.to_le_bytes()); // external attributes
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
    }
    let cd_offset = u32::try_from(out.len()).ok()?;
    let cd_size = u32::try_from(central.len()).ok()?;
    let count = u16::try_from(files.len()).ok()?;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    for v in [0u16, 0, count, count] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&cd_size.to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    u32::try_from(out.len()).ok()?;
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::schema::Quantity;

    fn recording() -> Recording {
        let mut rec = crate::playback::tests::sample();
        rec.scalars = (0..7u64)
            .map(|step| {
                let mut r = ScalarRow::new(step, step as f64 * 0.02);
                r.set(Quantity::EnergyBend, Some(step as f64));
                r.set(Quantity::Twist, Some(0.5));
                r.set(Quantity::Writhe, (step % 3 == 0).then_some(-0.25));
                r.set(Quantity::ContactSites, (step % 3 == 0).then_some(1.0));
                r
            })
            .collect();
        rec
    }

    #[test]
    fn lists_and_ranges_parse_and_refuse_in_one_line() {
        assert_eq!(
            Part::parse_list("triads, positions,triads").unwrap(),
            [Part::Positions, Part::Triads]
        );
        let e = Part::parse_list("positions,speed").unwrap_err().to_string();
        assert!(
            e.starts_with("--fields positions,speed: unknown field \"speed\""),
            "{e}"
        );
        assert_eq!(
            Span::parse_steps("10..").unwrap(),
            Span {
                lo: Some(10),
                hi: None
            }
        );
        assert_eq!(Span::parse_steps("7").unwrap().hi, Some(7));
        assert!(Span::parse_steps("9..3").is_err());
        assert!(Span::parse_steps("-1..3").is_err());
        let t = Span::parse_times("..1.5").unwrap();
        assert!(t.contains(1.5 - 1e-12) && t.contains(0.0) && !t.contains(1.51));
        assert!(Span::parse_times("2").is_err(), "a time is a range");
        assert!(Span::parse_times("nan..1").is_err());
    }

    #[test]
    fn the_step_table_holds_what_was_recorded_and_nothing_else() {
        let rec = recording();
        let sel = Selection {
            every: 2,
            ..Selection::all(vec![Part::Energies, Part::Diagnostics])
        };
        let t = step_table(&rec, &sel).unwrap();
        let names: Vec<&str> = t.columns.iter().map(|c| c.name.as_str()).collect();
        // Only the fields some row holds; the energy of twist and the
        // diagnostic twist apart.
        assert_eq!(
            names,
            [
                "step",
                "time",
                "energy_bend",
                "twist",
                "writhe",
                "contact_sites"
            ]
        );
        assert_eq!(t.rows(), 4, "steps 0, 2, 4, 6");
        let writhe = &t.columns[4].values;
        assert_eq!(
            *writhe,
            Values::Float(vec![Some(-0.25), None, None, Some(-0.25)])
        );
        assert_eq!(
            t.columns[5].values,
            Values::Int(vec![Some(1), None, None, Some(1)])
        );
        let csv = String::from_utf8(csv(&t)).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "step,time,energy_bend,twist,writhe,contact_sites");
        assert_eq!(lines[1], "0,0.0,0.0,0.5,-0.25,1");
        assert_eq!(lines[2], "2,0.04,2.0,0.5,,");
    }

    #[test]
    fn the_point_table_has_a_row_per_frame_and_point() {
        let rec = recording();
        let sel = Selection {
            steps: Span::parse_steps("3..").unwrap(),
            ..Selection::all(ExportFormat::Csv.default_parts())
        };
        let t = point_table(&rec, &sel).unwrap();
        assert_eq!(t.rows(), 4, "frames 3 and 6, two points each");
        assert_eq!(t.columns.len(), 3 + 3 + 9 + 3);
        let by_name = |n: &str| &t.columns.iter().find(|c| c.name == n).unwrap().values;
        assert_eq!(
            *by_name("step"),
            Values::Int(vec![Some(3), Some(3), Some(6), Some(6)])
        );
        assert_eq!(
            *by_name("x"),
            Values::Float(vec![Some(1.0), Some(1.0), Some(2.0), Some(2.0)])
        );
        assert_eq!(*by_name("d2y"), Values::Float(vec![Some(1.0); 4]));
        assert_eq!(*by_name("d2x"), Values::Float(vec![Some(0.0); 4]));
        // One segment of an open rod of two points: on point 0 only.
        assert_eq!(
            *by_name("omega3"),
            Values::Float(vec![Some(0.3), None, Some(0.3), None])
        );
    }

    #[test]
    fn tables_of_two_kinds_and_missing_parts_are_refused() {
        let rec = recording();
        let both = Selection::all(vec![Part::Positions, Part::Energies]);
        let e = table(&rec, &both).unwrap_err().to_string();
        assert!(
            e.starts_with("--fields positions,energies: a .csv or .parquet"),
            "{e}"
        );
        let mut bare = rec.clone();
        bare.geometry.iter_mut().for_each(|g| g.triads.clear());
        let e = point_table(&bare, &Selection::all(vec![Part::Triads]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds no triads"), "{e}");
        let e = step_table(
            &rec,
            &Selection {
                times: Span::parse_times("5..6").unwrap(),
                ..Selection::all(vec![Part::Energies])
            },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("no scalar row in the range") && e.contains("steps 0..6"),
            "{e}"
        );
    }

    #[test]
    fn an_npy_header_is_what_numpy_writes() {
        let a = NpyArray::f64("a", vec![2, 3], vec![0.0; 6]).to_npy();
        let len = u16::from_le_bytes([a[8], a[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        let header = std::str::from_utf8(&a[10..10 + len]).unwrap();
        assert!(
            header.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }"),
            "{header}"
        );
        assert!(header.ends_with('\n'));
        assert_eq!(a.len(), 10 + len + 48);
        let one = NpyArray::i64("b", vec![1, 2]).to_npy();
        assert!(String::from_utf8_lossy(&one).contains("'shape': (2,), }"));
        let text = NpyArray {
            name: "s".into(),
            shape: vec![],
            data: NpyData::Text("κ".into()),
        }
        .to_npy();
        assert!(String::from_utf8_lossy(&text).contains("'descr': '<U1'"));
        assert!(String::from_utf8_lossy(&text).contains("'shape': (), }"));
        assert_eq!(&text[text.len() - 4..], &('κ' as u32).to_le_bytes());
    }
}

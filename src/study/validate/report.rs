//! The table: rows run or read back from a results file, merged shards,
//! text and JSON.

use super::*;
use crate::study::results::{append_result, read_results, read_shards, ResultLine};

/// The validation table.
#[derive(Clone, Debug)]
pub struct Report {
    /// The settings used for every row.
    pub settings: Settings,
    /// The rows.
    pub rows: Vec<RowResult>,
    /// True when SIGINT or SIGTERM stopped the validation: `rows` are the
    /// rows that finished; the row that was running is not among them.
    pub interrupted: bool,
}

impl Report {
    /// True when every row is reproduced.
    pub fn all_pass(&self) -> bool {
        self.rows.iter().all(|r| r.verdict == Verdict::Reproduced)
    }

    /// The table as text, with the criteria and commands below it.
    pub fn text(&self) -> String {
        let mut s = format!("{}\n", self.settings.text());
        if self.rows.iter().any(|r| r.row.starts_with('C')) {
            let rs = RingSettings::of(self.settings.mode);
            s += &format!(
                "closed-ring rows C1-C3: {}³ grid, c = {} cm, {} ring points, dt = {} s, r0 = 2.5 cm, ε = 1e-3; C1 to {} s, C2 probes to {} s, C3 to {} s\n",
                rs.grid, rs.kernel_width, rs.points, rs.dt, rs.t_stable, rs.t_probe, rs.t_buckle
            );
        }
        s += "\n";
        s += "row  verdict         time s  paper | ibrod\n";
        for r in &self.rows {
            s += &format!(
                "{:<4} {:<15} {:>6.0}  {}\n                             ibrod: {}\n",
                r.row,
                r.verdict.name(),
                r.seconds,
                r.paper,
                r.ibrod
            );
        }
        s += "\ncriteria and commands:\n";
        for r in &self.rows {
            s += &format!("{}: {}\n", r.row, r.criterion);
            for c in &r.commands {
                s += &format!("    {c}\n");
            }
        }
        let n = self
            .rows
            .iter()
            .filter(|r| r.verdict == Verdict::Reproduced)
            .count();
        s += &format!("\n{n} of {} rows reproduced\n", self.rows.len());
        if self.interrupted {
            s += "interrupted (SIGINT or SIGTERM): the rows above finished, the rest did not run\n";
        }
        s
    }

    /// The table as JSON (`ibrod validate --json`).
    pub fn record(&self) -> ReportRecord {
        ReportRecord {
            settings: self.settings.text(),
            rows: self.rows.clone(),
            interrupted: self.interrupted,
        }
    }
}

/// The validation table as JSON: the settings' line and every row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReportRecord {
    /// [`Settings::text`].
    pub settings: String,
    /// The rows, in table order.
    pub rows: Vec<RowResult>,
    /// True when SIGINT or SIGTERM stopped the validation before its last row.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub interrupted: bool,
}

/// One line of a validation's results file: a finished row with the key
/// and the mode and overrides of its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowLine {
    /// The row's id, `R4`.
    pub id: String,
    /// The key of the settings' text ([`crate::run::run_key_of_text`]).
    pub key: String,
    /// The mode.
    pub mode: Mode,
    /// The `--set` overrides.
    #[serde(default)]
    pub extra: Vec<String>,
    /// ibrod's version (absent in lines of older ibrods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// The row.
    pub result: RowResult,
}

impl ResultLine for RowLine {
    const WHAT: &'static str = "validation row";
    fn id(&self) -> &str {
        &self.id
    }
    /// The mode, each `--set` key (its last value, the number as a number:
    /// `4pi` is `12.566…`), the version, and last the key of the whole
    /// settings' text, which catches what the others do not name.
    fn settings(&self) -> Vec<(String, String)> {
        let mode = match self.mode {
            Mode::Quick => "--quick",
            Mode::Full => "--full",
        };
        let mut out = vec![("the mode".to_string(), mode.to_string())];
        let mut sets: Vec<(String, String)> = Vec::new();
        for a in &self.extra {
            let (k, v) = a.split_once('=').unwrap_or((a.as_str(), ""));
            let v = crate::scene::parse_number_text(v)
                .map_or_else(|| v.trim().to_string(), |x| format!("{x:?}"));
            let k = format!("--set {}", k.trim());
            sets.retain(|(n, _)| *n != k);
            sets.push((k, v));
        }
        sets.sort();
        out.extend(sets);
        out.push((
            "ibrod version".to_string(),
            self.version
                .clone()
                .unwrap_or_else(|| "(not recorded: a line of an older ibrod)".into()),
        ));
        out.push(("the settings (their key)".to_string(), self.key.clone()));
        out
    }
}

/// How `ibrod validate` runs: which rows, which shard of them, and where
/// finished rows are kept.
#[derive(Clone, Debug)]
pub struct ValidateOptions {
    /// Quick or full settings.
    pub mode: Mode,
    /// Only these rows (empty: the mode's rows).
    pub only: Vec<String>,
    /// `--set` overrides for every run.
    pub extra: Vec<String>,
    /// `(I, N)`: run only the rows at positions `i % N == I` of the list.
    pub shard: (usize, usize),
    /// JSON-lines file of finished rows: rows found there with the same
    /// settings are not run again; finished rows are appended.
    pub out: Option<std::path::PathBuf>,
    /// Where the bisections keep each probe's checkpoint and result
    /// (`--probes DIR`): a probe of the same scene and end time that
    /// `critical-twist --probes DIR` already ran is read back, not run again.
    pub probes: Option<std::path::PathBuf>,
}

fn io_error(path: &std::path::Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// Runs the rows of `mode` (or only `only`, if not empty); `log` is told each
/// row as it finishes.
pub fn validate(
    mode: Mode,
    only: &[String],
    extra: &[String],
    log: &mut dyn FnMut(&RowResult),
) -> Result<Report, StudyError> {
    let o = ValidateOptions {
        mode,
        only: only.to_vec(),
        extra: extra.to_vec(),
        shard: (0, 1),
        out: None,
        probes: None,
    };
    validate_study(&o, log)
}

/// Joins the results files of shards of one validation into one report, the
/// rows in table order. Every row must have been made with the same
/// settings (mode, `--set`, version: [`RowLine`]'s settings); a line that
/// is not a row's record, or files with none, are refused
/// ([`read_shards`]).
pub fn merge_reports(inputs: &[std::path::PathBuf]) -> Result<Report, StudyError> {
    let lines: Vec<RowLine> = read_shards(inputs)?;
    let first = &lines[0];
    let mut settings = Settings::of(first.mode);
    settings.extra = first.extra.clone();
    let mut rows: Vec<RowResult> = lines.into_iter().map(|l| l.result).collect();
    rows.sort_by_key(|r| {
        ROWS.iter()
            .position(|o| o.id == r.row)
            .unwrap_or(usize::MAX)
    });
    Ok(Report {
        settings,
        rows,
        interrupted: false,
    })
}

/// [`validate`] with shards and a results file (`ibrod validate --shard
/// --out`): rows already in the file with these settings are read back.
pub fn validate_study(
    o: &ValidateOptions,
    log: &mut dyn FnMut(&RowResult),
) -> Result<Report, StudyError> {
    let (mode, only, extra) = (o.mode, &o.only, &o.extra);
    let mut st = Settings::of(mode);
    st.extra = extra.to_vec();
    st.probes = o.probes.clone();
    // Bad overrides fail here, before any row runs.
    let mut probe = Scene::load("straight")?;
    for a in &st.extra {
        probe.set(a)?;
    }
    probe.validate()?;
    let rows: Vec<&Row> = if only.is_empty() {
        ROWS.iter().filter(|r| r.in_mode(mode)).collect()
    } else {
        only.iter().map(|r| find_row(r)).collect::<Result<_, _>>()?
    };
    let key = crate::run::run_key_of_text(&st.text());
    let previous: Vec<RowLine> = match &o.out {
        Some(p) => read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = o.shard;
    let mut out = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if i % sn != si {
            continue;
        }
        if crate::interrupt::requested() {
            break;
        }
        if let Some(line) = previous.iter().find(|l| l.id == r.id) {
            let path = o.out.as_deref().unwrap_or(std::path::Path::new(""));
            if line.key != key {
                return Err(io_error(
                    path,
                    format!(
                        "holds row {} made with other settings; use another --out, or delete the file to start over",
                        r.id
                    ),
                ));
            }
            log(&line.result);
            out.push(line.result.clone());
            continue;
        }
        // A row whose runs a signal stopped is not a result: it is dropped
        // and the rows before it are kept.
        let row = match run_row(&st, r.id) {
            Err(StudyError::Interrupted) => break,
            _ if crate::interrupt::requested() => break,
            r => r?,
        };
        if let Some(p) = &o.out {
            let line = RowLine {
                id: r.id.to_string(),
                key: key.clone(),
                mode,
                extra: st.extra.clone(),
                version: Some(env!("CARGO_PKG_VERSION").to_string()),
                result: row,
            };
            append_result(p, &line)?;
            log(&line.result);
            out.push(line.result);
        } else {
            log(&row);
            out.push(row);
        }
    }
    Ok(Report {
        settings: st,
        rows: out,
        interrupted: crate::interrupt::requested(),
    })
}

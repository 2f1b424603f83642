//! The table: rows run or read back from a results file, merged shards,
//! text and JSON.

use super::*;

/// The validation table.
#[derive(Clone, Debug)]
pub struct Report {
    /// The settings used for every row.
    pub settings: Settings,
    /// The rows.
    pub rows: Vec<RowResult>,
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
        s
    }

    /// The table as JSON.
    pub fn json(&self) -> Value {
        json!({
            "settings": self.settings.text(),
            "rows": self.rows.iter().map(RowResult::json).collect::<Vec<_>>(),
        })
    }
}

impl RowResult {
    /// The row as JSON.
    pub fn json(&self) -> Value {
        json!({
            "row": self.row, "paper": self.paper, "ibrod": self.ibrod, "verdict": self.verdict.name(),
            "criterion": self.criterion, "seconds": self.seconds, "commands": self.commands,
            "figures": self.figures.iter().map(|f| (f.name.clone(), json!(f.value))).collect::<serde_json::Map<_, _>>()})
    }

    /// A row read back from [`RowResult::json`].
    pub fn from_json(v: &Value) -> Option<RowResult> {
        let verdict = [
            Verdict::Reproduced,
            Verdict::Partial,
            Verdict::NotReproduced,
        ]
        .into_iter()
        .find(|x| Some(x.name()) == v["verdict"].as_str())?;
        Some(RowResult {
            row: v["row"].as_str()?.into(),
            paper: v["paper"].as_str()?.into(),
            ibrod: v["ibrod"].as_str()?.into(),
            verdict,
            criterion: v["criterion"].as_str()?.into(),
            seconds: v["seconds"].as_f64()?,
            commands: v["commands"]
                .as_array()?
                .iter()
                .filter_map(|c| c.as_str().map(String::from))
                .collect(),
            // Rows written before figures existed read back without them.
            figures: v["figures"]
                .as_object()
                .map(|m| {
                    m.iter()
                        .filter_map(|(name, x)| {
                            Some(Figure {
                                name: name.clone(),
                                value: x.as_f64()?,
                            })
                        })
                        .collect()
                })
                .unwrap_or_default(),
        })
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
    };
    validate_study(&o, log)
}

/// Joins the results files of shards of one validation into one report, the
/// rows in table order. Every file must hold the same settings.
pub fn merge_reports(inputs: &[std::path::PathBuf]) -> Result<Report, StudyError> {
    let mut settings: Option<(Settings, String)> = None;
    let mut rows: Vec<RowResult> = Vec::new();
    let first = inputs
        .first()
        .map(|p| p.as_path())
        .unwrap_or(std::path::Path::new(""));
    {
        let p = first;
        for line in crate::study::sweep::read_shards(inputs)? {
            let key = line["key"].as_str().unwrap_or_default().to_string();
            let mode = if line["mode"].as_str() == Some("quick") {
                Mode::Quick
            } else {
                Mode::Full
            };
            let mut st = Settings::of(mode);
            st.extra = line["extra"]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|s| s.as_str().map(String::from))
                        .collect()
                })
                .unwrap_or_default();
            match &settings {
                None => settings = Some((st, key.clone())),
                Some((_, k)) if *k != key => {
                    return Err(io_error(
                        p,
                        "the shard files hold rows made with different settings",
                    ))
                }
                _ => {}
            }
            let row = RowResult::from_json(&line["result"])
                .ok_or_else(|| io_error(p, "unreadable row result"))?;
            rows.push(row);
        }
    }
    let Some((settings, _)) = settings else {
        return Err(io_error(
            inputs
                .first()
                .map(|p| p.as_path())
                .unwrap_or(std::path::Path::new("")),
            "no rows",
        ));
    };
    let order = rows_of(Mode::Full);
    rows.sort_by_key(|r| order.iter().position(|o| *o == r.row).unwrap_or(usize::MAX));
    Ok(Report { settings, rows })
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
    // Bad overrides fail here, before any row runs.
    let mut probe = Scene::load("straight")?;
    for a in &st.extra {
        probe.set(a)?;
    }
    probe.validate()?;
    let rows: Vec<String> = if only.is_empty() {
        rows_of(mode).iter().map(|r| r.to_string()).collect()
    } else {
        only.iter().map(|r| r.trim().to_uppercase()).collect()
    };
    let known = rows_of(Mode::Full);
    if let Some(bad) = rows.iter().find(|r| !known.contains(&r.as_str())) {
        return Err(StudyError::BadFlag {
            flag: "--rows".into(),
            value: bad.clone(),
            allowed: "rows are R1 … R13 and C1 … C3".into(),
        });
    }
    let key = crate::run::run_key_of_text(&st.text());
    let previous = match &o.out {
        Some(p) => crate::study::sweep::read_results(p)?,
        None => Vec::new(),
    };
    let (si, sn) = o.shard;
    let mut out = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if i % sn != si {
            continue;
        }
        if let Some(line) = previous.iter().find(|l| l["id"].as_str() == Some(r)) {
            let path = o.out.as_deref().unwrap_or(std::path::Path::new(""));
            if line["key"].as_str() != Some(&key) {
                return Err(io_error(
                    path,
                    format!("holds row {r} made with other settings; use another --out, or delete the file to start over"),
                ));
            }
            if let Some(row) = RowResult::from_json(&line["result"]) {
                log(&row);
                out.push(row);
                continue;
            }
        }
        let row = run_row(&st, r)?;
        if let Some(p) = &o.out {
            let line = json!({"id": r, "key": key,
                "mode": if mode == Mode::Quick { "quick" } else { "full" },
                "extra": st.extra, "result": row.json()});
            crate::study::sweep::append_result(p, &line)?;
        }
        log(&row);
        out.push(row);
    }
    Ok(Report {
        settings: st,
        rows: out,
    })
}

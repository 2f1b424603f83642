//! The results files of the studies (sweep, critical-twist, validate): JSON
//! lines, one typed record a line, each identified by its `id`. A record is
//! appended and flushed when its part of the study finishes, so a study
//! killed mid-way leaves whole records and at most a last line cut short.
//!
//! A study that continues from its results file reads every whole line
//! ([`read_results`]) and cuts a last line that was cut short before it
//! appends ([`append_result`]). A merge reads the files strictly
//! ([`read_shards`]): ibrod writes every line of a results file, so a line
//! that is not a record of the study, or a file with no record at all, is
//! damage (or the wrong file), refused naming the file and the line.

use crate::error::StudyError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::HashSet;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// One record of a study's results file.
pub trait ResultLine: Serialize + DeserializeOwned {
    /// What a line holds, for messages ("sweep result").
    const WHAT: &'static str;
    /// The record's identity (a sweep point's `key=value,…`, a pair's
    /// `kappa=…,viscosity=…`, a row's `R4`).
    fn id(&self) -> &str;
    /// What a merge keeps one record of: the id, unless records of the
    /// same id made with other settings are distinct results (a critical
    /// twist's pair on the grid and in creeping flow).
    fn merge_id(&self) -> String {
        self.id().to_string()
    }
}

fn io(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// A serde error's text without serde_json's " at line 1 column N" (every
/// record is one line; the line number is the file's, said by the caller).
fn reason_of(e: &serde_json::Error) -> String {
    let text = e.to_string();
    match text.rfind(" at line ") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}

/// How a reader treats a last line without its newline (one cut short when
/// the study writing it was stopped).
#[derive(Clone, Copy, PartialEq)]
enum Torn {
    /// Skipped: the study continues and writes that record again.
    Skip,
    /// Refused: a merge of a shard that did not finish.
    Refuse,
}

fn parse_lines<T: ResultLine>(path: &Path, text: &str, torn: Torn) -> Result<Vec<T>, StudyError> {
    let mut out = Vec::new();
    let ends_whole = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let last_torn = i + 1 == lines.len() && !ends_whole;
        match serde_json::from_str::<T>(line) {
            Ok(r) => out.push(r),
            Err(_) if last_torn && torn == Torn::Skip => {}
            Err(e) => {
                let reason = if last_torn {
                    format!(
                        "cut short ({}): the study writing it was stopped mid-line; \
                         run that study again to finish it",
                        reason_of(&e)
                    )
                } else {
                    reason_of(&e)
                };
                return Err(StudyError::BadLine {
                    path: path.to_path_buf(),
                    line: i + 1,
                    what: T::WHAT,
                    reason,
                });
            }
        }
    }
    Ok(out)
}

fn read_text(path: &Path, what: &'static str) -> Result<String, StudyError> {
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let line = e.as_bytes()[..e.utf8_error().valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        StudyError::BadLine {
            path: path.to_path_buf(),
            line,
            what,
            reason: "not UTF-8 text".into(),
        }
    })
}

/// The records of a results file a study continues from: every line must
/// be a record, except a last line cut short, which is skipped (the study
/// runs that part again). A missing file reads as empty.
pub fn read_results<T: ResultLine>(path: &Path) -> Result<Vec<T>, StudyError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    parse_lines(path, &read_text(path, T::WHAT)?, Torn::Skip)
}

/// The records of a study's shard files, every id once (a record found
/// twice keeps its first), in the order read. Every line of every file must
/// be a whole record; a missing file is an error (a shard that never ran
/// must not pass for an empty one), and so are files that hold no record
/// at all.
pub fn read_shards<T: ResultLine>(inputs: &[PathBuf]) -> Result<Vec<T>, StudyError> {
    let mut seen = HashSet::new();
    let mut all = Vec::new();
    for p in inputs {
        if !p.exists() {
            return Err(io(p, "no such file"));
        }
        for r in parse_lines::<T>(p, &read_text(p, T::WHAT)?, Torn::Refuse)? {
            if seen.insert(r.merge_id()) {
                all.push(r);
            }
        }
    }
    if all.is_empty() {
        let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        return Err(StudyError::Io {
            path: PathBuf::from(names.join(", ")),
            reason: format!("no {} line in {}", T::WHAT, plural(inputs.len())),
        });
    }
    Ok(all)
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        "the file"
    } else {
        "these files"
    }
}

/// Opens a results file to append to, created if missing, with a last line
/// that was cut short removed (so every line stays a whole record).
pub fn open_for_append(path: &Path) -> Result<std::fs::File, StudyError> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .read(true)
        .append(true)
        .open(path)
        .map_err(|e| io(path, e))?;
    let len = f.metadata().map_err(|e| io(path, e))?.len();
    if len > 0 {
        let mut last = [0u8; 1];
        f.seek(SeekFrom::Start(len - 1))
            .and_then(|_| f.read_exact(&mut last))
            .map_err(|e| io(path, e))?;
        if last[0] != b'\n' {
            let text = std::fs::read(path).map_err(|e| io(path, e))?;
            let keep = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            f.set_len(keep as u64).map_err(|e| io(path, e))?;
        }
    }
    Ok(f)
}

/// Writes one record as a line to `f` and flushes it (one write of the whole
/// line, so a record is in the file whole or cut short at its end).
pub fn write_line<T: Serialize>(
    f: &mut std::fs::File,
    path: &Path,
    record: &T,
) -> Result<(), StudyError> {
    let mut line = serde_json::to_string(record).map_err(|e| io(path, e))?;
    line.push('\n');
    f.write_all(line.as_bytes())
        .and_then(|_| f.flush())
        .map_err(|e| io(path, e))
}

/// Appends one record to a results file and flushes it.
pub fn append_result<T: Serialize>(path: &Path, record: &T) -> Result<(), StudyError> {
    let mut f = open_for_append(path)?;
    write_line(&mut f, path, record)
}

/// Writes `records` as a whole results file (named by `flag`), atomically.
pub fn write_results<T: Serialize>(
    flag: &str,
    path: &Path,
    records: &[T],
) -> Result<(), StudyError> {
    let mut text = String::new();
    for r in records {
        text += &serde_json::to_string(r).map_err(|e| io(path, e))?;
        text.push('\n');
    }
    crate::output::write_atomic(flag, path, text.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Rec {
        id: String,
        x: f64,
    }

    impl ResultLine for Rec {
        const WHAT: &'static str = "test result";
        fn id(&self) -> &str {
            &self.id
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ibrod-results-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn rec(id: &str, x: f64) -> Rec {
        Rec { id: id.into(), x }
    }

    #[test]
    fn a_cut_last_line_is_skipped_on_resume_cut_before_appending_and_refused_by_a_merge() {
        let d = scratch("torn");
        let p = d.join("r.jsonl");
        append_result(&p, &rec("a", 1.0)).unwrap();
        // A study stopped in the middle of its second line.
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"{\"id\":\"b\",\"x\"").unwrap();
        drop(f);
        assert_eq!(read_results::<Rec>(&p).unwrap(), vec![rec("a", 1.0)]);
        let e = read_shards::<Rec>(std::slice::from_ref(&p))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!(
                "{}:2: not a test result line: cut short",
                p.display()
            )),
            "{e}"
        );
        // Appending cuts the torn tail first: every line is whole again.
        append_result(&p, &rec("b", 2.0)).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "{\"id\":\"a\",\"x\":1.0}\n{\"id\":\"b\",\"x\":2.0}\n"
        );
        assert_eq!(read_shards::<Rec>(&[p.clone()]).unwrap().len(), 2);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_bad_line_or_a_file_without_records_is_refused_naming_the_file_and_line() {
        let d = scratch("bad");
        let p = d.join("r.jsonl");
        std::fs::write(
            &p,
            "{\"id\":\"a\",\"x\":1}\n\n{\"id\":\"b\"}\n{\"id\":\"c\",\"x\":3}\n",
        )
        .unwrap();
        let want = format!(
            "{}:3: not a test result line: missing field `x`",
            p.display()
        );
        assert_eq!(read_results::<Rec>(&p).unwrap_err().to_string(), want);
        assert_eq!(
            read_shards::<Rec>(&[p.clone()]).unwrap_err().to_string(),
            want
        );
        let empty = d.join("empty.jsonl");
        std::fs::write(&empty, "").unwrap();
        assert_eq!(
            read_shards::<Rec>(&[empty.clone()])
                .unwrap_err()
                .to_string(),
            format!("{}: no test result line in the file", empty.display())
        );
        // An empty shard beside a full one is a shard with no part of the study.
        let good = d.join("good.jsonl");
        write_results("-o", &good, &[rec("a", 1.0), rec("b", 2.0)]).unwrap();
        assert_eq!(read_shards::<Rec>(&[empty, good.clone()]).unwrap().len(), 2);
        // A file of something else.
        let csv = d.join("r.csv");
        std::fs::write(&csv, "point,shape\n0,loop\n").unwrap();
        assert_eq!(
            read_shards::<Rec>(&[good, csv.clone()])
                .unwrap_err()
                .to_string(),
            format!(
                "{}:1: not a test result line: expected value",
                csv.display()
            )
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}

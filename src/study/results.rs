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

use crate::error::{MixedSettings, StudyError};
use crate::scene::Scene;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The first record of a merge: its file, its line and its settings.
type FirstRecord = (PathBuf, usize, Vec<(String, String)>);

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
    /// The settings the record was made with beyond its id, as (name,
    /// value) texts, most telling first: the scene's keys, the flags, the
    /// version. A merge refuses records whose settings differ, naming the
    /// first that does ([`read_shards`]). Empty: the records are not
    /// compared.
    fn settings(&self) -> Vec<(String, String)> {
        Vec::new()
    }
}

/// The settings of a line written before ibrod recorded them: one
/// setting, so that such lines merge with each other and not with lines
/// that name theirs.
pub fn unrecorded_settings() -> Vec<(String, String)> {
    vec![(
        "the settings".to_string(),
        "(not recorded: a line of an older ibrod)".to_string(),
    )]
}

/// What of a study's scene a merge compares: the keys that differ from
/// Table I's defaults after `--set` ([`Scene::non_default_texts`]), but the
/// `varied` keys and `time.end`, and the end time every run ran to, s
/// (`until`, else `time.end`).
pub fn compared_scene(
    s: &Scene,
    varied: &[&str],
    until: Option<f64>,
) -> (BTreeMap<String, String>, f64) {
    let mut scene = s.non_default_texts();
    for v in varied {
        scene.remove(*v);
    }
    // The end is compared as the end every run ran to.
    scene.remove("time.end");
    let end_time = match until {
        Some(t) => t,
        None => s
            .value_texts()
            .get("time.end")
            .and_then(|t| crate::scene::parse_number_text(t))
            .unwrap_or(f64::NAN),
    };
    (scene, end_time)
}

/// The end time of [`compared_scene`] as a setting.
pub fn named_end_time(end_time: f64) -> (String, String) {
    (
        "the end time (--until)".to_string(),
        format!("{end_time:?} s"),
    )
}

/// The scene of [`compared_scene`] as settings: every key of the schema
/// but the `varied` ones and `time.end`, a key at its default named by
/// its default.
pub fn named_scene(scene: &BTreeMap<String, String>, varied: &[&str]) -> Vec<(String, String)> {
    static DEFAULTS: std::sync::OnceLock<BTreeMap<&'static str, String>> =
        std::sync::OnceLock::new();
    let defaults = DEFAULTS.get_or_init(|| Scene::defaults().value_texts());
    let mut out = Vec::new();
    for (key, default) in defaults {
        if *key == "time.end" || varied.contains(key) {
            continue;
        }
        let value = match scene.get(*key) {
            Some(v) => v.clone(),
            None => format!("{default} (the default)"),
        };
        out.push((key.to_string(), value));
    }
    out
}

/// The first setting in which `b` differs from `a`, with `a`'s value and
/// `b`'s: of the first differing setting in each list's own order (most
/// telling first), the one nearer its list's head, so that a setting only
/// one list names counts where that list puts it. A setting one list
/// lacks reads as `(not given)`.
pub fn first_difference(
    a: &[(String, String)],
    b: &[(String, String)],
) -> Option<(String, String, String)> {
    const ABSENT: &str = "(not given)";
    let find = |list: &[(String, String)], name: &str| {
        list.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone())
    };
    let first_in = |x: &[(String, String)], y: &[(String, String)]| {
        x.iter()
            .enumerate()
            .find(|(_, (n, v))| find(y, n).as_ref() != Some(v))
            .map(|(i, (n, _))| (i, n.clone()))
    };
    let name = match (first_in(a, b), first_in(b, a)) {
        (Some(p), Some(q)) if q.0 < p.0 => q.1,
        (Some(p), _) => p.1,
        (None, Some(q)) => q.1,
        (None, None) => return None,
    };
    Some((
        name.clone(),
        find(a, &name).unwrap_or_else(|| ABSENT.into()),
        find(b, &name).unwrap_or_else(|| ABSENT.into()),
    ))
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
    Ok(parse_numbered(path, text, torn)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// [`parse_lines`] with each record's line number (from 1).
fn parse_numbered<T: ResultLine>(
    path: &Path,
    text: &str,
    torn: Torn,
) -> Result<Vec<(usize, T)>, StudyError> {
    let mut out = Vec::new();
    let ends_whole = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let last_torn = i + 1 == lines.len() && !ends_whole;
        match serde_json::from_str::<T>(line) {
            Ok(r) => out.push((i + 1, r)),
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

/// The records of a study's shard files, every id once, in the order
/// first read. Every record must have been made with the settings of the
/// first ([`ResultLine::settings`]): a record of another study is refused
/// naming the setting that differs, its file and line. A record found
/// twice with the same settings (a shard run again) is kept once, the same
/// one whatever the order of the files (the smaller of the two lines as
/// text), so that any order of the shards merges the same. Every line of
/// every file must be a whole record; a missing file is an error (a shard
/// that never ran must not pass for an empty one), and so are files that
/// hold no record at all.
pub fn read_shards<T: ResultLine>(inputs: &[PathBuf]) -> Result<Vec<T>, StudyError> {
    let mut at: HashMap<String, usize> = HashMap::new();
    let mut all: Vec<(String, T)> = Vec::new();
    let mut first: Option<FirstRecord> = None;
    for p in inputs {
        if !p.exists() {
            return Err(io(p, "no such file"));
        }
        for (line, r) in parse_numbered::<T>(p, &read_text(p, T::WHAT)?, Torn::Refuse)? {
            let settings = r.settings();
            match &first {
                None => first = Some((p.clone(), line, settings)),
                Some((first_path, first_line, want)) => {
                    if let Some((setting, first_value, value)) = first_difference(want, &settings) {
                        return Err(StudyError::MixedSettings(Box::new(MixedSettings {
                            setting,
                            path: p.clone(),
                            line,
                            value,
                            first: first_path.clone(),
                            first_line: *first_line,
                            first_value,
                        })));
                    }
                }
            }
            let text = serde_json::to_string(&r).map_err(|e| io(p, e))?;
            match at.get(&r.merge_id()) {
                Some(&i) if text < all[i].0 => all[i] = (text, r),
                Some(_) => {}
                None => {
                    at.insert(r.merge_id(), all.len());
                    all.push((text, r));
                }
            }
        }
    }
    let all: Vec<T> = all.into_iter().map(|(_, r)| r).collect();
    if all.is_empty() {
        let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        return Err(StudyError::Io {
            path: PathBuf::from(names.join(", ")),
            reason: format!("no {} line in {}", T::WHAT, plural(inputs.len())),
        });
    }
    Ok(all)
}

/// The records of the results files of several studies, made with other
/// settings on purpose: as [`read_shards`], but no settings are compared,
/// so that each record keeps its own; a record of the same
/// [`ResultLine::merge_id`] found twice is kept once.
pub fn read_studies<T: ResultLine>(inputs: &[PathBuf]) -> Result<Vec<T>, StudyError> {
    Ok(read_shards::<Apart<T>>(inputs)?
        .into_iter()
        .map(|a| a.0)
        .collect())
}

/// A record read by [`read_studies`]: its settings not compared.
#[derive(Serialize, serde::Deserialize)]
#[serde(transparent)]
struct Apart<T>(T);

impl<T: ResultLine> ResultLine for Apart<T> {
    const WHAT: &'static str = T::WHAT;
    fn id(&self) -> &str {
        self.0.id()
    }
    fn merge_id(&self) -> String {
        self.0.merge_id()
    }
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
        assert_eq!(
            read_shards::<Rec>(std::slice::from_ref(&p)).unwrap().len(),
            2
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A record with settings, for the merge rule.
    #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
    struct Made {
        id: String,
        x: f64,
        made: Vec<(String, String)>,
    }

    impl ResultLine for Made {
        const WHAT: &'static str = "test result";
        fn id(&self) -> &str {
            &self.id
        }
        fn settings(&self) -> Vec<(String, String)> {
            self.made.clone()
        }
    }

    fn below(seed: &mut u64, n: usize) -> usize {
        ((crate::testing::lcg(seed) * n as f64) as usize).min(n - 1)
    }

    /// A study's records spread over 1 to 4 shard files, some records in
    /// two shards (a shard run again: the same settings, another wall
    /// time), written into `d`; returns the files.
    fn shards(seed: &mut u64, d: &Path, made: &[(String, String)]) -> Vec<PathBuf> {
        let n_files = 1 + below(seed, 4);
        let mut lines = vec![String::new(); n_files];
        for k in 0..1 + below(seed, 12) {
            let copies = if below(seed, 4) == 0 { 2 } else { 1 };
            for _ in 0..copies {
                let r = Made {
                    id: format!("p{k}"),
                    x: crate::testing::lcg(seed),
                    made: made.to_vec(),
                };
                lines[below(seed, n_files)] += &(serde_json::to_string(&r).unwrap() + "\n");
            }
        }
        // A shard with no record of its own still holds one line.
        let files: Vec<PathBuf> = (0..n_files)
            .map(|i| d.join(format!("s{i}.jsonl")))
            .collect();
        for (f, text) in files.iter().zip(&lines) {
            let text = if text.is_empty() { &lines[0] } else { text };
            std::fs::write(f, if text.is_empty() { "\n" } else { text }).unwrap();
        }
        files
    }

    fn shuffled(seed: &mut u64, files: &[PathBuf]) -> Vec<PathBuf> {
        let mut v = files.to_vec();
        for i in (1..v.len()).rev() {
            v.swap(i, below(seed, i + 1));
        }
        v
    }

    #[test]
    fn any_order_of_the_shards_merges_the_same() {
        let mut seed = 33;
        for case in 0..60 {
            let d = scratch(&format!("perm-{case}"));
            let made: Vec<(String, String)> = (0..1 + below(&mut seed, 4))
                .map(|i| (format!("key{i}"), format!("{}", below(&mut seed, 3))))
                .collect();
            let files = shards(&mut seed, &d, &made);
            let merged = |files: &[PathBuf]| {
                let mut all: Vec<Made> = read_shards(files).unwrap();
                all.sort_by(|a, b| a.id.cmp(&b.id));
                all
            };
            let first = merged(&files);
            // Every id once.
            let mut ids: Vec<&str> = first.iter().map(|r| r.id.as_str()).collect();
            ids.dedup();
            assert_eq!(ids.len(), first.len());
            for _ in 0..6 {
                assert_eq!(merged(&shuffled(&mut seed, &files)), first, "case {case}");
            }
            let _ = std::fs::remove_dir_all(&d);
        }
    }

    #[test]
    fn a_record_made_with_any_other_setting_is_refused_naming_it_in_any_order() {
        let mut seed = 7;
        for case in 0..60 {
            let d = scratch(&format!("mixed-{case}"));
            let made: Vec<(String, String)> = (0..1 + below(&mut seed, 4))
                .map(|i| (format!("key{i}"), format!("{}", below(&mut seed, 3))))
                .collect();
            let mut files = shards(&mut seed, &d, &made);
            // One more shard: one record made with one setting changed, or
            // with a setting the others do not have.
            let mut other = made.clone();
            let changed = if below(&mut seed, 3) == 0 {
                other.push(("extra".into(), "1".into()));
                "extra".to_string()
            } else {
                let i = below(&mut seed, other.len());
                other[i].1 += "-other";
                other[i].0.clone()
            };
            let stray = Made {
                id: format!("p{}", below(&mut seed, 3)),
                x: 0.5,
                made: other,
            };
            let path = d.join("stray.jsonl");
            std::fs::write(&path, serde_json::to_string(&stray).unwrap() + "\n").unwrap();
            files.push(path);
            for _ in 0..6 {
                let order = shuffled(&mut seed, &files);
                match read_shards::<Made>(&order) {
                    Err(StudyError::MixedSettings(m)) => {
                        assert_eq!(m.setting, changed, "case {case}")
                    }
                    other => panic!("case {case}: {other:?}"),
                }
            }
            let _ = std::fs::remove_dir_all(&d);
        }
    }

    #[test]
    fn a_mix_is_refused_in_one_line_naming_the_setting_both_files_and_values() {
        let d = scratch("mixed-text");
        let rec = |id: &str, grid: &str| Made {
            id: id.into(),
            x: 1.0,
            made: vec![("fluid.grid".into(), grid.into())],
        };
        let (a, b) = (d.join("a.jsonl"), d.join("b.jsonl"));
        write_results("-o", &a, &[rec("p0", "32")]).unwrap();
        write_results("-o", &b, &[rec("p1", "32"), rec("p0", "64")]).unwrap();
        let e = read_shards::<Made>(&[a.clone(), b.clone()])
            .unwrap_err()
            .to_string();
        assert_eq!(e.lines().count(), 1, "one line: {e}");
        assert!(
            e.starts_with(&format!(
                "{}:2 was made with fluid.grid = 64, but {}:1 with fluid.grid = 32: ",
                b.display(),
                a.display()
            )),
            "{e}"
        );
        // The same point with the same settings is kept once.
        write_results("-o", &b, &[rec("p1", "32"), rec("p0", "32")]).unwrap();
        assert_eq!(read_shards::<Made>(&[a, b]).unwrap().len(), 2);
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
            read_shards::<Rec>(std::slice::from_ref(&p))
                .unwrap_err()
                .to_string(),
            want
        );
        let empty = d.join("empty.jsonl");
        std::fs::write(&empty, "").unwrap();
        assert_eq!(
            read_shards::<Rec>(std::slice::from_ref(&empty))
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

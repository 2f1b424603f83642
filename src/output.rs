//! Output paths, checked before any work starts: a run or study must not
//! compute for an hour and then fail on a file it cannot write, and the
//! refusal names the flag (or scene key), the path and the reason in words
//! ("`--out a/b.rrd`: a is a file, not a folder"), not a bare OS error.

use std::io::ErrorKind;
use std::path::{Path, PathBuf};

/// An output path that cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("{flag} {path}: {reason}")]
pub struct OutputError {
    /// The flag or scene key that named the path, e.g. `--out`.
    pub flag: String,
    /// The path as given.
    pub path: PathBuf,
    /// Why it cannot be written.
    pub reason: String,
}

/// Makes sure a file can be written at `path`, named by `flag`: it is not a
/// folder, its folder exists (missing folders are created) and a file can
/// be created in it (a probe file is created and removed). An existing file
/// at `path` is left untouched, but must be writable.
pub fn prepare_output(flag: &str, path: &Path) -> Result<(), OutputError> {
    let fail = |reason: String| OutputError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason,
    };
    if path.as_os_str().is_empty() {
        return Err(fail("an empty path; give a file name".into()));
    }
    if path.is_dir() {
        return Err(fail("is a folder; give a file name".into()));
    }
    let folder = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("."),
    };
    // The nearest existing ancestor must be a folder.
    if let Some(existing) = folder.ancestors().find(|a| a.exists()) {
        if !existing.is_dir() {
            return Err(fail(format!(
                "{} is a file, not a folder",
                existing.display()
            )));
        }
    }
    std::fs::create_dir_all(&folder).map_err(|e| {
        fail(format!(
            "cannot create the folder {}: {}",
            folder.display(),
            in_words(&e)
        ))
    })?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let probe = folder.join(format!(".{name}.ibrod-probe-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| {
            fail(format!(
                "cannot create a file in {}: {}",
                folder.display(),
                in_words(&e)
            ))
        })?;
    let _ = std::fs::remove_file(&probe);
    if path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| fail(format!("cannot write the existing file: {}", in_words(&e))))?;
    }
    Ok(())
}

/// The identity of an output path, for telling whether two paths name one
/// file: the canonical path of the file when it exists, else of its folder
/// (which [`prepare_output`] made) joined with its name. `a.rrd`,
/// `./a.rrd` and `../here/a.rrd` are one file; so are a link and its target.
pub fn identity(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    in_its_folder(path)
}

/// `path` as its canonical folder joined with its name (a link stays the
/// link: its lock file lies beside it, not beside what it points to).
fn in_its_folder(path: &Path) -> PathBuf {
    let folder = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("."),
    };
    let name = path.file_name().map(PathBuf::from).unwrap_or_default();
    std::fs::canonicalize(&folder).unwrap_or(folder).join(name)
}

/// Refuses two outputs of one command that are one file (`--summary-json`
/// equal to `--out`, say): the later one, named by its flag, with the flag
/// of the first. `outputs` are (flag, path) in the order of the command line.
pub fn distinct(outputs: &[(&str, &Path)]) -> Result<(), OutputError> {
    let ids: Vec<PathBuf> = outputs.iter().map(|(_, p)| identity(p)).collect();
    for (j, (flag, path)) in outputs.iter().enumerate() {
        if let Some(i) = ids[..j].iter().position(|id| *id == ids[j]) {
            let (first_flag, first_path) = outputs[i];
            let also = if first_path.as_os_str() == path.as_os_str() {
                format!("is also {first_flag}")
            } else {
                format!("is also {first_flag} {}", first_path.display())
            };
            return Err(OutputError {
                flag: flag.to_string(),
                path: path.to_path_buf(),
                reason: format!("{also}; give each output its own file"),
            });
        }
    }
    Ok(())
}

/// Refuses an output (named by `flag`) that is one of the files a command
/// reads (`inputs`, named by `what`): a merge must not write over a shard.
pub fn not_an_input(
    flag: &str,
    path: &Path,
    inputs: &[PathBuf],
    what: &str,
) -> Result<(), OutputError> {
    let id = identity(path);
    match inputs.iter().find(|p| identity(p) == id) {
        Some(input) => Err(OutputError {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            reason: format!("is also {what} ({}); write to a new file", input.display()),
        }),
        None => Ok(()),
    }
}

/// A file this process writes, held for it alone: another ibrod that asks
/// for the same file is refused while this lock lives. The lock is the
/// operating system's advisory lock on a small file beside the output
/// (`.NAME.ibrod-lock`), so it ends with the process however it ends (a
/// killed run holds no file); the lock file is removed when the lock is
/// dropped.
#[derive(Debug)]
pub struct Lock {
    file: std::fs::File,
    path: PathBuf,
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Removed while still held, so no other process's lock is removed.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// The lock file of output `path`.
pub fn lock_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.ibrod-lock"))
}

/// Takes the lock of output `path` (named by `flag`; its folder exists,
/// [`prepare_output`]), or refuses it when another process holds it: one
/// file, one writer.
pub fn lock(flag: &str, path: &Path) -> Result<Lock, OutputError> {
    use std::io::{Read, Seek, Write};
    let fail = |reason: String| OutputError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason,
    };
    let lock_file = lock_path(&in_its_folder(path));
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&lock_file)
        .map_err(|e| {
            fail(format!(
                "cannot create its lock file {}: {}",
                lock_file.display(),
                in_words(&e)
            ))
        })?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let who = match holder.trim().parse::<u32>() {
                Ok(pid) => format!("another ibrod (process {pid})"),
                Err(_) => "another ibrod".to_string(),
            };
            return Err(fail(format!(
                "{who} is writing it; wait for it to finish, or give another file"
            )));
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(fail(format!("cannot lock it: {}", in_words(&e))));
        }
    }
    // Who holds it, for the refusal another process prints.
    let _ = file
        .set_len(0)
        .and_then(|_| file.rewind())
        .and_then(|_| write!(file, "{}", std::process::id()))
        .and_then(|_| file.flush());
    Ok(Lock {
        file,
        path: lock_file,
    })
}

/// [`lock`] of each (flag, path), refusing the first that another process
/// holds; the locks live as long as the returned list.
pub fn lock_all(outputs: &[(&str, &Path)]) -> Result<Vec<Lock>, OutputError> {
    outputs
        .iter()
        .map(|(flag, path)| lock(flag, path))
        .collect()
}

/// Refuses a `path` (named by `flag`) whose extension is none of `allowed`
/// (lower case, without the dot): a file is written in the format its name
/// says, or not at all.
pub fn require_extension(flag: &str, path: &Path, allowed: &[&str]) -> Result<(), OutputError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if ext.as_deref().is_some_and(|e| allowed.contains(&e)) {
        return Ok(());
    }
    let names: Vec<String> = allowed.iter().map(|e| format!(".{e}")).collect();
    Err(OutputError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason: format!(
            "{}; ibrod writes this output as {} only",
            match &ext {
                Some(e) => format!("a .{e} file name"),
                None => "a file name without an extension".to_string(),
            },
            names.join(" or ")
        ),
    })
}

/// Writes `bytes` to `path` (named by `flag`) whole or not at all: into a
/// temporary file beside it, then renamed over it, so a reader (or a crash)
/// never sees a half-written file.
pub fn write_atomic(flag: &str, path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let fail = |e: std::io::Error| OutputError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason: format!("cannot write: {}", in_words(&e)),
    };
    let tmp = temporary_path(path);
    std::fs::write(&tmp, bytes).map_err(fail)?;
    commit(flag, &tmp, path)
}

/// The temporary file beside `path` that an atomic write fills before
/// [`commit`] renames it over `path` (one per process).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.ibrod-tmp-{}", std::process::id()))
}

/// Renames the finished temporary file `tmp` over `path` (named by
/// `flag`), or removes it when that fails.
pub fn commit(flag: &str, tmp: &Path, path: &Path) -> Result<(), OutputError> {
    std::fs::rename(tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(tmp);
        OutputError {
            flag: flag.to_string(),
            path: path.to_path_buf(),
            reason: format!("cannot write: {}", in_words(&e)),
        }
    })
}

/// An I/O error in words (the OS text without its "(os error N)").
pub fn in_words(e: &std::io::Error) -> String {
    match e.kind() {
        ErrorKind::PermissionDenied => "permission denied".into(),
        ErrorKind::ReadOnlyFilesystem => "the file system is read-only".into(),
        ErrorKind::StorageFull => "no space left on device".into(),
        ErrorKind::QuotaExceeded => "disk quota exceeded".into(),
        _ => plain(e),
    }
}

/// A library's error in words: the [`in_words`] of the I/O error at its
/// root when it has one (a writer's "I/O error from writing" says no more
/// than that; its source says why), else the OS error its text ends with
/// ("… (os error 28)"), else its text.
pub fn error_in_words(e: &(dyn std::error::Error + 'static)) -> String {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if let Some(io) = c.downcast_ref::<std::io::Error>() {
            return in_words(io);
        }
        cause = c.source();
    }
    text_in_words(&e.to_string())
}

/// An error text in words: the [`in_words`] of the OS error it ends with
/// ("Failed to write: No space left on device (os error 28)" → "no space
/// left on device"), else the text.
pub fn text_in_words(text: &str) -> String {
    let code = text
        .rfind("(os error ")
        .and_then(|i| text[i + 10..].split(')').next())
        .and_then(|n| n.trim().parse::<i32>().ok());
    match code {
        Some(n) => in_words(&std::io::Error::from_raw_os_error(n)),
        None => text.to_string(),
    }
}

/// Whether the folder of `path` takes a small file (64 KiB, synced to
/// disk): the error that refuses it, if any. A writer that stopped without
/// saying why (a background thread's error lost) is explained by this: a
/// full disk refuses the probe too.
pub fn space_probe(path: &Path) -> Option<std::io::Error> {
    use std::io::Write;
    let folder = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("."),
    };
    let probe = folder.join(format!(".ibrod-space-probe-{}", std::process::id()));
    let result = std::fs::File::create(&probe).and_then(|mut f| {
        f.write_all(&[0u8; 64 * 1024])?;
        f.sync_all()
    });
    let _ = std::fs::remove_file(&probe);
    result.err()
}

/// An error's text without the " (os error N)" the standard library
/// appends to OS errors: the words are the user's, the number is not.
pub fn plain(e: &dyn std::fmt::Display) -> String {
    let text = e.to_string();
    match text.find(" (os error") {
        Some(i) if text.ends_with(')') => text[..i].to_string(),
        _ => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ibrod-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn refusals_name_the_flag_the_path_and_the_reason() {
        let d = scratch("refusals");
        std::fs::write(d.join("a-file"), "x").unwrap();
        let under_file = d.join("a-file/sub/run.rrd");
        let e = prepare_output("--out", &under_file)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "--out {}: {} is a file, not a folder",
                under_file.display(),
                d.join("a-file").display()
            )
        );
        let e = prepare_output("--csv", &d).unwrap_err().to_string();
        assert_eq!(
            e,
            format!("--csv {}: is a folder; give a file name", d.display())
        );
        assert!(!e.contains("os error"));
        // Missing folders are made; nothing is left behind but them.
        let deep = d.join("x/y/z.json");
        prepare_output("--summary-json", &deep).unwrap();
        assert!(d.join("x/y").is_dir() && !deep.exists());
        assert_eq!(std::fs::read_dir(d.join("x/y")).unwrap().count(), 0);
        // An atomic write replaces the file and leaves no temporary behind.
        write_atomic("--summary-json", &deep, b"{}").unwrap();
        write_atomic("--summary-json", &deep, b"{\"a\": 1}").unwrap();
        assert_eq!(std::fs::read(&deep).unwrap(), b"{\"a\": 1}");
        assert_eq!(std::fs::read_dir(d.join("x/y")).unwrap().count(), 1);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn two_outputs_that_are_one_file_are_refused_naming_both_flags() {
        let d = scratch("distinct");
        let a = d.join("run.mcap");
        let dotted = d.join(".").join("run.mcap");
        let other = d.join("run.rrd");
        distinct(&[("--out", &a), ("--out", &other)]).unwrap();
        let e = distinct(&[
            ("--out", &a),
            ("--out", &other),
            ("--summary-json", &dotted),
        ])
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            format!(
                "--summary-json {}: is also --out {}; give each output its own file",
                dotted.display(),
                a.display()
            )
        );
        let e = distinct(&[("--out", &a), ("--out", &a)])
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("is also --out; give each output its own file"),
            "{e}"
        );
        // An existing file through a link is the file.
        std::fs::write(&a, "x").unwrap();
        let link = d.join("link.mcap");
        std::os::unix::fs::symlink(&a, &link).unwrap();
        assert!(distinct(&[("--out", &a), ("--checkpoint", &link)]).is_err());
        // A merge's output must not be one of its shards.
        let shard = d.join("s0.jsonl");
        let e = not_an_input(
            "-o",
            &shard,
            &[a.clone(), shard.clone()],
            "a shard it reads",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            format!(
                "-o {}: is also a shard it reads ({}); write to a new file",
                shard.display(),
                shard.display()
            )
        );
        not_an_input("-o", &d.join("all.jsonl"), &[shard], "a shard it reads").unwrap();
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_locked_output_is_refused_to_a_second_writer_until_it_is_released() {
        let d = scratch("lock");
        let out = d.join("run.rrd");
        let held = lock("--out", &out).unwrap();
        assert!(lock_path(&in_its_folder(&out)).exists());
        // Another open file description is another writer (as another
        // process is), whatever the path's spelling.
        let e = lock("--out", &d.join(".").join("run.rrd"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&format!("another ibrod (process {})", std::process::id()))
                && e.contains("is writing it"),
            "{e}"
        );
        drop(held);
        assert!(
            !lock_path(&in_its_folder(&out)).exists(),
            "the lock file goes with the lock"
        );
        let again = lock_all(&[("--out", &out), ("--csv", &d.join("r.csv"))]).unwrap();
        assert_eq!(again.len(), 2);
        drop(again);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_output_is_written_in_the_format_its_name_says_or_refused() {
        require_extension("-o", Path::new("a/b.PNG"), &["png"]).unwrap();
        let e = require_extension("-o", Path::new("x.jpg"), &["png"])
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "-o x.jpg: a .jpg file name; ibrod writes this output as .png only"
        );
        let e = require_extension("--gif", Path::new("anim"), &["gif"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("without an extension"), "{e}");
    }

    #[test]
    fn a_full_disk_is_said_in_words_from_an_error_a_source_or_a_text() {
        let full = std::io::Error::from_raw_os_error(28);
        assert_eq!(in_words(&full), "no space left on device");
        // The MCAP writer's error says only "I/O error from writing"; its
        // source is the OS error.
        let mcap = mcap::McapError::Io(std::io::Error::from_raw_os_error(28));
        assert!(!mcap.to_string().contains("space"));
        assert_eq!(error_in_words(&mcap), "no space left on device");
        // Rerun's file sink passes a text.
        assert_eq!(
            text_in_words(
                "Failed to encode LogMsg: Failed to write: No space left on device (os error 28)"
            ),
            "no space left on device"
        );
        assert_eq!(
            text_in_words("shut down prematurely"),
            "shut down prematurely"
        );
        // A folder that takes files passes the probe and keeps nothing.
        let d = scratch("probe");
        assert!(space_probe(&d.join("run.rrd")).is_none());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        let _ = std::fs::remove_dir_all(&d);
    }
}

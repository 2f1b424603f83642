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

/// Writes `bytes` to `path` (named by `flag`) whole or not at all: into a
/// temporary file beside it, then renamed over it, so a reader (or a crash)
/// never sees a half-written file.
pub fn write_atomic(flag: &str, path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let fail = |e: std::io::Error| OutputError {
        flag: flag.to_string(),
        path: path.to_path_buf(),
        reason: format!("cannot write: {}", in_words(&e)),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.ibrod-tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(fail)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fail(e)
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

//! Recorders: sinks that receive the run's frames (Rerun, MCAP, memory).
//!
//! The [`crate::simulation::Simulation`] decides when a frame is due; a
//! recorder only writes what it is given. Rerun entity paths and MCAP topics
//! share the names in [`names`]; the scalar streams are the table
//! [`schema::FIELDS`].

pub mod drawing;
pub mod facts;
pub mod live;
pub mod mcap_log;
pub mod memory;
pub mod rrd;
pub mod schema;
pub mod sink;

use crate::error::RecordError;
pub use facts::{RunFacts, Streams};
pub use sink::{names, Energies, Frame, Recorder, RunEnd};

/// The two file formats a run can record to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Rerun `.rrd`.
    Rerun,
    /// MCAP `.mcap` (Foxglove).
    Mcap,
}

impl Format {
    /// The format named by `path`'s extension (case-insensitive), if any.
    pub fn of(path: &std::path::Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "rrd" => Some(Format::Rerun),
            "mcap" => Some(Format::Mcap),
            _ => None,
        }
    }

    /// Short name for messages (`rerun`, `mcap`).
    pub fn name(&self) -> &'static str {
        match self {
            Format::Rerun => "rerun",
            Format::Mcap => "mcap",
        }
    }
}

fn io_error(path: &std::path::Path, e: &std::io::Error) -> RecordError {
    RecordError::Io {
        path: path.to_path_buf(),
        reason: crate::output::plain(&e),
    }
}

/// The recording a resumed run writes for its scene's output `path`, when
/// it continues from step `step`: a new piece beside the first, which
/// `inspect`, `render` and `plot` read together with it
/// (`recordings/loop.rrd` → `recordings/loop-from-300.rrd`).
pub fn piece_name(path: &std::path::Path, step: u64) -> std::path::PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-from-{step}.{}", ext.to_string_lossy()),
        None => format!("{stem}-from-{step}"),
    };
    path.with_file_name(name)
}

/// The pieces of a run whose first recording is `path` that cover the
/// steps before `step`: `path` itself and every `STEM-from-K.EXT` beside
/// it with `K < step` (the pieces earlier resumes wrote). A run resumed at
/// `step` must write none of them: they hold the run up to it.
pub fn pieces_before(path: &std::path::Path, step: u64) -> Vec<std::path::PathBuf> {
    let mut out = vec![path.to_path_buf()];
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
    let folder = match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => std::path::PathBuf::from("."),
    };
    let prefix = format!("{stem}-from-");
    let Ok(entries) = std::fs::read_dir(&folder) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let rest = match &ext {
            Some(ext) => name
                .strip_prefix(&prefix)
                .and_then(|r| r.strip_suffix(&format!(".{ext}"))),
            None => name.strip_prefix(&prefix),
        };
        if rest
            .and_then(|k| k.parse::<u64>().ok())
            .is_some_and(|k| k < step)
        {
            out.push(path.with_file_name(name));
        }
    }
    out.sort();
    out
}

/// A recorder for `path`, chosen by its extension (`.rrd` or `.mcap`);
/// missing parent directories are created. The file itself is created when
/// the run begins.
pub fn open_recorder(path: &std::path::Path) -> Result<Box<dyn Recorder>, RecordError> {
    let format = Format::of(path).ok_or_else(|| RecordError::UnknownFormat {
        flag: "recording".into(),
        path: path.to_path_buf(),
    })?;
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| io_error(parent, &e))?;
    }
    Ok(match format {
        Format::Rerun => Box::new(rrd::RerunRecorder::new(path)),
        Format::Mcap => Box::new(mcap_log::McapRecorder::new(path)),
    })
}

/// A recorder that streams a run live into `link`'s stream (Rerun's
/// entities and blueprint, as in an `.rrd`); its errors never stop the run
/// ([`live::LiveRecorder`]).
pub fn open_live_recorder(link: &live::LiveLink) -> Box<dyn Recorder> {
    Box::new(live::LiveRecorder::new(
        Box::new(rrd::RerunRecorder::live(link.clone())),
        link.clone(),
    ))
}

/// Checks before a run that `path` (named by `flag`: `--out` or
/// `record.outputs`) names a known format and can be written
/// ([`crate::output::prepare_output`]: its folders are made). An existing
/// file at `path` is left untouched.
pub fn check_writable(flag: &str, path: &std::path::Path) -> Result<(), RecordError> {
    Format::of(path).ok_or_else(|| RecordError::UnknownFormat {
        flag: flag.to_string(),
        path: path.to_path_buf(),
    })?;
    crate::output::prepare_output(flag, path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::piece_name;
    use std::path::Path;

    #[test]
    fn a_resumed_run_writes_its_piece_beside_the_first() {
        assert_eq!(
            piece_name(Path::new("recordings/loop.rrd"), 300),
            Path::new("recordings/loop-from-300.rrd")
        );
        assert_eq!(piece_name(Path::new("run"), 7), Path::new("run-from-7"));
    }
}

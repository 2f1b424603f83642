//! Error types of the library, each carrying the context a user needs.

use std::path::PathBuf;
use thiserror::Error;

/// A scene file, preset or override that cannot be used.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("cannot read scene file {path}: {reason}")]
    Unreadable {
        /// File.
        path: PathBuf,
        /// OS error text.
        reason: String,
    },
    /// TOML syntax or type error.
    #[error("{origin}: {message}")]
    Parse {
        /// File or override that was being read.
        origin: String,
        /// What was wrong, with the key.
        message: String,
    },
    /// A key that the schema does not have.
    #[error("{origin}: unknown key `{key}`{suggestion}")]
    UnknownKey {
        /// File or override.
        origin: String,
        /// The key as written (dotted).
        key: String,
        /// ", did you mean `...`?" or empty.
        suggestion: String,
    },
    /// A value of the right type outside what is allowed.
    #[error("{key} = {value}: {allowed}")]
    Invalid {
        /// Dotted key.
        key: String,
        /// The value as given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A preset name that does not exist.
    #[error("unknown scene `{name}`: not a file{suggestion}, and the presets are {presets}")]
    UnknownPreset {
        /// Name given.
        name: String,
        /// ", nor a preset: did you mean `...`?" or empty.
        suggestion: String,
        /// Comma-separated preset list.
        presets: String,
    },
    /// A malformed `--set` argument.
    #[error("--set {arg}: expected KEY=VALUE with KEY like rod.twist")]
    BadOverride {
        /// The argument.
        arg: String,
    },
}

/// A recording that cannot be written or read.
#[derive(Debug, Error)]
pub enum RecordError {
    /// File system error with the path.
    #[error("{path}: {reason}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error text.
        reason: String,
    },
    /// An output path that cannot be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// An output file name whose extension names no format.
    #[error("{flag} {path}: unknown format; use a .rrd (Rerun) or .mcap (MCAP) file name")]
    UnknownFormat {
        /// The flag or scene key that named it (`--out`, `record.outputs`).
        flag: String,
        /// File.
        path: PathBuf,
    },
    /// An error from the Rerun SDK.
    #[error("rerun recording {path}: {reason}")]
    Rerun {
        /// File.
        path: PathBuf,
        /// SDK message.
        reason: String,
    },
    /// An error from the MCAP writer or reader.
    #[error("mcap recording {path}: {reason}")]
    Mcap {
        /// File.
        path: PathBuf,
        /// Library message.
        reason: String,
    },
    /// A value that cannot be written (NaN or infinite), refused rather than recorded.
    #[error("{path}: refusing to record a non-finite {what} at step {step}")]
    NonFinite {
        /// File.
        path: PathBuf,
        /// Step of the frame.
        step: u64,
        /// Which quantity.
        what: String,
    },
    /// An inspect query that the recording cannot answer (no such step, point).
    #[error("{path}: {reason}")]
    Query {
        /// File.
        path: PathBuf,
        /// What was asked and what is there.
        reason: String,
    },
    /// A recording that is not what ibrod writes.
    #[error("{path}: {reason}")]
    Malformed {
        /// File.
        path: PathBuf,
        /// What is missing or wrong.
        reason: String,
    },
}

impl RecordError {
    /// The recording the error is about (none for an output path refused
    /// before any recording began).
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            RecordError::Io { path, .. }
            | RecordError::UnknownFormat { path, .. }
            | RecordError::Rerun { path, .. }
            | RecordError::Mcap { path, .. }
            | RecordError::NonFinite { path, .. }
            | RecordError::Query { path, .. }
            | RecordError::Malformed { path, .. } => Some(path),
            RecordError::Output(_) => None,
        }
    }
}

/// A run that could not continue.
#[derive(Debug, Error)]
pub enum SimError {
    /// Non-finite or runaway state.
    #[error(
        "unstable at step {step} (t = {time:.6} s): {what}; {}",
        unstable_advice(*.stable_dt, *.suggested, .scheme, .hint, *.auto)
    )]
    Unstable {
        /// Step at which it was detected.
        step: u64,
        /// Time at which it was detected.
        time: f64,
        /// What grew or became non-finite.
        what: String,
        /// Estimated stable step, s.
        stable_dt: f64,
        /// A step to suggest, s.
        suggested: f64,
        /// The scheme the estimate is for.
        scheme: &'static str,
        /// `, or --set time.scheme=euler (…)` when the other scheme's
        /// estimate is more than twice as large; empty otherwise.
        hint: String,
        /// The run chose its step (`time.step = "auto"` or `"limit"`), so the
        /// advice is a fixed step below the estimate.
        auto: bool,
    },
    /// A recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A checkpoint could not be written.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The starting state could not be read or used.
    #[error(transparent)]
    Start(#[from] StartError),
}

/// What a run the guard stopped can do next: a smaller fixed step (only a
/// value `time.step` accepts, a positive finite number, written so that it
/// reads back), or the automatic step.
fn unstable_advice(stable_dt: f64, suggested: f64, scheme: &str, hint: &str, auto: bool) -> String {
    let usable = |v: f64| v > 0.0 && v.is_finite();
    match (usable(stable_dt) && usable(suggested), auto) {
        (true, false) => format!(
            "the estimated stable time step of the {scheme} scheme is {stable_dt:.3e} s \
             (try --set time.step={suggested:.3e} or --set time.step=auto{hint})"
        ),
        (true, true) => format!(
            "the automatic step did not hold; the estimated stable time step of the {scheme} scheme is {stable_dt:.3e} s \
             (try a fixed step below it, --set time.step={:.3e}{hint})",
            0.5 * suggested
        ),
        (false, false) => format!("try a smaller --set time.step, or --set time.step=auto{hint}"),
        (false, true) => format!(
            "the automatic step did not hold (try a fixed --set time.step smaller than the steps it took{hint})"
        ),
    }
}

/// A checkpoint file that cannot be written, read or used.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// The file system refused.
    #[error("checkpoint {path}: {reason}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error text.
        reason: String,
    },
    /// The file is not a checkpoint this ibrod can continue from.
    #[error("checkpoint {path}: {reason}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

/// A starting state (`ibrod run --from`, `rod.initial`) that cannot be
/// used: the file, where it was named, and what is wrong.
#[derive(Debug, Error)]
#[error("{flag} {path}: {reason}")]
pub struct StartError {
    /// Where the file was named: `--from` or `rod.initial`.
    pub flag: String,
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it, and what is allowed.
    pub reason: String,
}

/// A study (sweep, critical twist, convergence, validation) that cannot run.
#[derive(Debug, Error)]
pub enum StudyError {
    /// A flag value that cannot be used.
    #[error("{flag} {value}: {allowed}")]
    BadFlag {
        /// The flag, e.g. `--vary`.
        flag: String,
        /// The value as given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// An output path that cannot be written.
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    /// A results file that cannot be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS or parse error text.
        reason: String,
    },
    /// A line of a results file that is not a record of the study.
    #[error("{path}:{line}: not a {what} line: {reason}")]
    BadLine {
        /// File.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// What the line should hold, e.g. `sweep result`.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A scene built from the study's settings is invalid.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A run of the study failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A checkpoint of the study could not be used.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// Stopped by SIGINT or SIGTERM; finished parts are kept.
    #[error("interrupted (SIGINT or SIGTERM)")]
    Interrupted,
    /// Two records of a merge made with different settings: shards of
    /// different studies, which a merge refuses to mix (boxed: the error
    /// of every study's result stays small).
    #[error("{0}")]
    MixedSettings(Box<MixedSettings>),
}

/// Where two records of a merge differ in their settings.
#[derive(Debug, Error)]
#[error(
    "{path}:{line} was made with {setting} = {value}, but {first}:{first_line} with {setting} = {first_value}: \
     a merge joins the shards of one study only, all made with the same settings; \
     merge each study's shards on their own"
)]
pub struct MixedSettings {
    /// The setting that differs (a scene key, a flag, `ibrod version`).
    pub setting: String,
    /// The file of the record that differs.
    pub path: PathBuf,
    /// Its line, from 1.
    pub line: usize,
    /// Its value of the setting.
    pub value: String,
    /// The file of the first record of the merge.
    pub first: PathBuf,
    /// Its line.
    pub first_line: usize,
    /// Its value of the setting.
    pub first_value: String,
}

impl StudyError {
    /// True when the error is the user's input (exit code 2).
    pub fn is_user(&self) -> bool {
        matches!(
            self,
            StudyError::BadFlag { .. }
                | StudyError::Output(_)
                | StudyError::Scene(_)
                | StudyError::Io { .. }
                | StudyError::BadLine { .. }
                | StudyError::Checkpoint(_)
                | StudyError::MixedSettings { .. }
        )
    }
}

/// A live stream to a Rerun viewer that cannot be opened (`ibrod run
/// --connect`, `--serve-web`, `--stdout`, `--spawn`): the user's input.
#[derive(Debug, Error)]
#[error("{}{reason}", if value.is_empty() { format!("{flag}: ") } else { format!("{flag} {value}: ") })]
pub struct LiveError {
    /// The flag.
    pub flag: String,
    /// Its value (empty for a switch).
    pub value: String,
    /// What is wrong and what is allowed.
    pub reason: String,
}

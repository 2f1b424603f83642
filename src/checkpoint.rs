//! Checkpoints: the complete state a run continues from, bit for bit.
//!
//! A checkpoint holds the fluid velocity, the rod's points and triads, the
//! interpolated point velocities and spins (the automatic time step reads
//! them), the trapezoidal scheme's advection history (its Adams-Bashforth
//! term reads the previous step's advection), the clock and step count, the
//! run's accumulated summary figures (peaks, extremes, the guard's energy
//! cap) and the resolved scene with ibrod's version. Resuming rebuilds the model from the scene and restores
//! that state; the steps after it are the same arithmetic as in a run that
//! never stopped, so the result is bit-identical.
//!
//! File layout (little-endian), versioned and checked:
//!
//! ```text
//! b"IBRODCKP"  u32 format version  u64 header length  header (JSON, UTF-8)
//! payload: f64 × (3 N³ + 3 M + 9 M + 3 M + 3 M)  (u; X; D columns; U; W)
//!          (N = 0, no u, for the creeping-flow engine)
//!          then f64 × 3 N³ (S_h(u^{n-1})) when the header's
//!          `advection_history_dt_bits` is set
//! u32 CRC-32 of every byte before it
//! ```
//!
//! Version 1 (no advection history, no such header field) is read too: it
//! continues the `euler` and `midpoint` schemes bit for bit. Versions 1
//! and 2 kept a settle state of the elastic energy and the writhe alone;
//! version 3's also holds the rod's points at the last window boundary and
//! the kinetic energy (the rule of docs/method.md §7). An older state is read,
//! and a run resumed from it starts the settle rule afresh at its resume
//! ([`SettleState::carries`]).
//!
//! Files are written atomically: to `FILE.tmp` in the same directory, synced,
//! then renamed over `FILE`, so a crash leaves the previous checkpoint intact.

use crate::error::CheckpointError;
use crate::model::ModelState;
use crate::settle::SettleState;
use crate::time_step::{StepEstimate, TimeStep};
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The file's first eight bytes.
pub const MAGIC: &[u8; 8] = b"IBRODCKP";
/// The layout version this build writes (it reads this one and versions 1
/// and 2).
pub const FORMAT_VERSION: u32 = 3;

/// Figures a run accumulates over its steps for the summary, and the guard's
/// threshold, so that a resumed run reports what an unbroken one would.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunProgress {
    /// The guard's total-energy cap, fixed from the first state of the run.
    pub energy_cap: f64,
    /// Peak rod point speed so far, cm/s.
    pub peak_speed: f64,
    /// Smallest step used so far, s (infinite before the first step).
    pub dt_min: f64,
    /// Largest step used so far, s.
    pub dt_max: f64,
    /// Peak bending energy so far, g cm²/s².
    pub peak_bend: f64,
    /// When the peak bending energy happened, s.
    pub peak_bend_time: f64,
    /// Extreme (largest magnitude) writhe so far.
    pub extreme_writhe: Option<f64>,
    /// The settle rule's samples so far, when the run has one (absent in
    /// files written before ibrod kept them, and without the points in
    /// files before version 3: a resumed run then starts the rule
    /// afresh).
    #[serde(default)]
    pub settle: Option<SettleState>,
}

/// What the run that wrote a checkpoint was asked to do, so that resuming
/// from it alone finishes that run: its end, and its recordings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    /// Simulated end time, s.
    pub end_time: f64,
    /// Largest number of steps, if the run had one.
    pub max_steps: Option<u64>,
    /// The recordings as first asked for; a resumed run writes its pieces
    /// beside them ([`crate::record::piece_name`]).
    pub outputs: Vec<PathBuf>,
    /// The run's `--summary-json` file, which a resumed run rewrites with
    /// the whole run's summary (absent in files written before ibrod kept it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub summary_json: Option<PathBuf>,
}

/// The metadata part of a checkpoint (the header).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    /// ibrod's version that wrote the file.
    pub ibrod_version: String,
    /// The resolved scene (TOML) the run was made from.
    pub scene_toml: String,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time as IEEE-754 bits (exact).
    pub time_bits: u64,
    /// Grid cells per side of the stored fluid velocity; 0 for the
    /// creeping-flow engine, which has none (no fluid arrays in the payload).
    pub grid: usize,
    /// Rod points.
    pub points: usize,
    /// The time-step policy the run used (a study may have halved the
    /// scene's step).
    pub time_step: TimeStep,
    /// Accumulated run figures.
    pub progress: RunProgress,
    /// The run's end and recordings (absent in files written before ibrod
    /// kept them: a resume then ends at the scene's end time).
    #[serde(default)]
    pub plan: Option<RunPlan>,
    /// The trapezoidal scheme's step `dt_{n-1}` before its stored advection
    /// history, as IEEE-754 bits; set when the payload holds the history
    /// (set by [`encode`] from the state).
    #[serde(default)]
    pub advection_history_dt_bits: Option<u64>,
    /// The automatic step's last estimate and when the next is due (absent
    /// for a fixed step, and in files written before ibrod kept it: the
    /// resumed run then evaluates the estimate at its first step).
    #[serde(default)]
    pub step_estimate: Option<StepEstimate>,
    /// The work done by the rod's end loads so far as IEEE-754 bits (absent
    /// for a free rod, and in files written before ibrod had end loads;
    /// set by [`encode`] from the state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_work_bits: Option<u64>,
}

/// A checkpoint in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The resolved scene, version, clock and accumulated figures.
    pub header: CheckpointHeader,
    /// The model state.
    pub state: ModelState,
}

fn io_err(path: &Path, e: std::io::Error) -> CheckpointError {
    CheckpointError::Io {
        path: path.to_path_buf(),
        reason: crate::output::in_words(&e),
    }
}

fn bad(path: &Path, reason: impl Into<String>) -> CheckpointError {
    CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// The temporary file a checkpoint is written to before the rename.
pub fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Encodes a checkpoint into bytes (layout in the module doc).
pub fn encode(c: &Checkpoint) -> Vec<u8> {
    let s = &c.state;
    let header = CheckpointHeader {
        advection_history_dt_bits: s.advection_history.as_ref().map(|(dt, _)| dt.to_bits()),
        end_work_bits: (s.end_work != 0.0).then(|| s.end_work.to_bits()),
        ..c.header.clone()
    };
    let header = serde_json::to_vec(&header).unwrap_or_default();
    let history = s.advection_history.as_ref().map(|(_, h)| h);
    let n_f64 = s.fluid.iter().map(Vec::len).sum::<usize>()
        + 3 * s.positions.len()
        + 9 * s.triads.len()
        + 3 * s.velocity.len()
        + 3 * s.spin.len()
        + history.map_or(0, |h| h.iter().map(Vec::len).sum());
    let mut out = Vec::with_capacity(8 + 4 + 8 + header.len() + 8 * n_f64 + 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    let mut put = |v: f64| out.extend_from_slice(&v.to_le_bytes());
    for comp in &s.fluid {
        for &v in comp {
            put(v);
        }
    }
    for x in &s.positions {
        put(x.x);
        put(x.y);
        put(x.z);
    }
    for d in &s.triads {
        for v in d.to_cols_array() {
            put(v);
        }
    }
    for list in [&s.velocity, &s.spin] {
        for x in list.iter() {
            put(x.x);
            put(x.y);
            put(x.z);
        }
    }
    for comp in history.into_iter().flatten() {
        for &v in comp {
            put(v);
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Decodes and checks a checkpoint read from `path` (the path is only for
/// messages): magic, version, CRC, lengths and finiteness.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(bad(path, "not an ibrod checkpoint (wrong magic bytes)"));
    }
    if bytes.len() < 8 + 4 + 8 + 4 {
        return Err(bad(path, "truncated checkpoint (shorter than its header)"));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or_default());
    if !(1..=FORMAT_VERSION).contains(&version) {
        return Err(bad(
            path,
            format!("checkpoint format version {version}; this ibrod reads versions 1 to {FORMAT_VERSION}"),
        ));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().unwrap_or_default());
    if crc32fast::hash(body) != stored {
        return Err(bad(
            path,
            "checksum mismatch: the file is truncated or corrupt",
        ));
    }
    let header_len = u64::from_le_bytes(body[12..20].try_into().unwrap_or_default()) as usize;
    let payload_start = 20usize
        .checked_add(header_len)
        .filter(|&e| e <= body.len())
        .ok_or_else(|| bad(path, "header length runs past the end of the file"))?;
    let header: CheckpointHeader = serde_json::from_slice(&body[20..payload_start])
        .map_err(|e| bad(path, format!("unreadable header: {e}")))?;
    if version == 1 && header.advection_history_dt_bits.is_some() {
        return Err(bad(path, "a version-1 header with an advection history"));
    }
    let history_dt = header.advection_history_dt_bits.map(f64::from_bits);
    let n3 = header
        .grid
        .checked_pow(3)
        .ok_or_else(|| bad(path, "grid size overflows"))?;
    let m = header.points;
    let fields = if history_dt.is_some() { 6 } else { 3 };
    let expected = n3
        .checked_mul(fields)
        .and_then(|a| m.checked_mul(18).and_then(|b| a.checked_add(b)))
        .and_then(|n| n.checked_mul(8))
        .ok_or_else(|| bad(path, "sizes overflow"))?;
    let payload = &body[payload_start..];
    if payload.len() != expected {
        return Err(bad(
            path,
            format!(
                "payload of {} bytes where grid {} and {m} points need {expected}",
                payload.len(),
                header.grid
            ),
        ));
    }
    let mut values = payload
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or_default()));
    let mut next = || values.next().unwrap_or(f64::NAN);
    let fluid = [(); 3].map(|_| (0..n3).map(|_| next()).collect::<Vec<f64>>());
    let vec3s = |count: usize, next: &mut dyn FnMut() -> f64| {
        (0..count)
            .map(|_| {
                let x = next();
                let y = next();
                let z = next();
                DVec3::new(x, y, z)
            })
            .collect::<Vec<_>>()
    };
    let positions = vec3s(m, &mut next);
    let triads = (0..m)
        .map(|_| {
            let mut a = [0.0; 9];
            for v in a.iter_mut() {
                *v = next();
            }
            DMat3::from_cols_array(&a)
        })
        .collect::<Vec<_>>();
    let velocity = vec3s(m, &mut next);
    let spin = vec3s(m, &mut next);
    let advection_history = history_dt.map(|dt| {
        (
            dt,
            [(); 3].map(|_| (0..n3).map(|_| next()).collect::<Vec<f64>>()),
        )
    });
    let state = ModelState {
        time: f64::from_bits(header.time_bits),
        steps: header.steps,
        positions,
        triads,
        velocity,
        spin,
        fluid,
        advection_history,
        end_work: header.end_work_bits.map_or(0.0, f64::from_bits),
    };
    if !state.is_finite() {
        return Err(bad(path, "the stored state holds non-finite numbers"));
    }
    Ok(Checkpoint { header, state })
}

/// Writes `c` to `path` atomically (temporary file, sync, rename).
pub fn write(path: &Path, c: &Checkpoint) -> Result<(), CheckpointError> {
    let tmp = temporary_path(path);
    let bytes = encode(c);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io_err(path, e)
    })
}

/// Reads and checks the checkpoint at `path`.
pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    decode(&bytes, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let m = 3;
        let n = 2;
        let state = ModelState {
            time: 0.1 + 0.2,
            steps: 30,
            positions: (0..m)
                .map(|k| DVec3::new(k as f64, 0.5, -1.0 / 3.0))
                .collect(),
            triads: vec![DMat3::IDENTITY; m],
            velocity: vec![DVec3::new(1e-300, -2.0, 3.0); m],
            spin: vec![DVec3::splat(std::f64::consts::PI); m],
            fluid: [(); 3].map(|_| (0..n * n * n).map(|j| j as f64 * 0.1).collect()),
            advection_history: None,
            end_work: 0.0,
        };
        Checkpoint {
            header: CheckpointHeader {
                ibrod_version: "0.1.0".into(),
                scene_toml: "name = \"x\"\n".into(),
                steps: 30,
                time_bits: state.time.to_bits(),
                grid: n,
                points: m,
                time_step: TimeStep::Fixed(0.01),
                progress: RunProgress {
                    energy_cap: 1e3,
                    peak_speed: 0.25,
                    dt_min: 0.01,
                    dt_max: 0.01,
                    peak_bend: 1.5,
                    peak_bend_time: 2.2,
                    extreme_writhe: Some(-0.7),
                    settle: Some(crate::settle::SettleState::start(
                        &crate::settle::Sample {
                            elastic: 95.0 / 7.0,
                            writhe: 0.1,
                            points: &[DVec3::new(1.5, 0.1 + 0.2, -1.0 / 3.0); 2],
                            kinetic: 1e-3 / 3.0,
                        },
                        6.0,
                    )),
                },
                plan: Some(RunPlan {
                    end_time: 3.0,
                    max_steps: None,
                    outputs: vec!["part.mcap".into()],
                    summary_json: Some("part.json".into()),
                }),
                advection_history_dt_bits: None,
                step_estimate: None,
                end_work_bits: None,
            },
            state,
        }
    }

    /// [`sample`] with the trapezoidal scheme's advection history.
    fn sample_with_history() -> Checkpoint {
        let mut c = sample();
        let cells = c.header.grid.pow(3);
        let h = [(); 3].map(|_| (0..cells).map(|j| -(j as f64) / 7.0).collect());
        c.state.advection_history = Some((0.01 + 1e-17, h));
        c.header.advection_history_dt_bits = Some((0.01f64 + 1e-17).to_bits());
        c
    }

    #[test]
    fn a_checkpoint_round_trips_bit_for_bit() {
        for c in [sample(), sample_with_history()] {
            let back = decode(&encode(&c), Path::new("x.ckpt")).unwrap();
            assert_eq!(back, c);
            assert_eq!(back.state.time.to_bits(), (0.1f64 + 0.2).to_bits());
        }
    }

    /// The layout of format version 1: the same payload without any
    /// advection history, and a header without its field.
    fn encode_version_1(c: &Checkpoint) -> Vec<u8> {
        assert!(c.state.advection_history.is_none());
        let mut bytes = encode(c);
        bytes.truncate(bytes.len() - 4);
        let header_len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
        let mut header: serde_json::Value =
            serde_json::from_slice(&bytes[20..20 + header_len]).unwrap();
        header
            .as_object_mut()
            .unwrap()
            .remove("advection_history_dt_bits");
        let header = serde_json::to_vec(&header).unwrap();
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&1u32.to_le_bytes());
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&bytes[20 + header_len..]);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    #[test]
    fn a_version_1_checkpoint_is_still_read() {
        let c = sample();
        let back = decode(&encode_version_1(&c), Path::new("x.ckpt")).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn truncated_corrupt_and_foreign_files_are_refused() {
        let bytes = encode(&sample());
        let p = Path::new("x.ckpt");
        for cut in [0, 5, 19, bytes.len() / 2, bytes.len() - 1] {
            let e = decode(&bytes[..cut], p).unwrap_err().to_string();
            assert!(e.contains("x.ckpt"), "{e}");
        }
        let mut flipped = bytes.clone();
        flipped[40] ^= 1;
        assert!(decode(&flipped, p)
            .unwrap_err()
            .to_string()
            .contains("checksum"));
        let e = decode(b"RIFF\0\0\0\0 some other file", p).unwrap_err();
        assert!(e.to_string().contains("not an ibrod checkpoint"), "{e}");
        let mut future = bytes.clone();
        future[8] = 9;
        assert!(decode(&future, p)
            .unwrap_err()
            .to_string()
            .contains("version 9"));
        // A history promised by the header but missing from the payload.
        let mut c = sample_with_history();
        let full = encode(&c);
        c.state.advection_history = None;
        let short = encode(&c);
        let header_len = |b: &[u8]| u64::from_le_bytes(b[12..20].try_into().unwrap()) as usize;
        let (hl, sl) = (header_len(&full), header_len(&short));
        let mut lying = full[..20 + hl].to_vec();
        lying.extend_from_slice(&short[20 + sl..short.len() - 4]);
        let crc = crc32fast::hash(&lying);
        lying.extend_from_slice(&crc.to_le_bytes());
        let e = decode(&lying, p).unwrap_err().to_string();
        assert!(e.contains("payload of"), "{e}");
    }
}

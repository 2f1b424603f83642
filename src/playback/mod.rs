//! Reading recordings back (both formats).
//!
//! [`read_recording`] turns a `.rrd` or `.mcap` file into one [`Recording`]
//! (of the row and frame types of [`crate::record::schema`]); [`inspect`]
//! renders the text (or JSON) that `ibrod inspect FILE` prints. A file without its footer,
//! as left by a killed run, reads as far as it goes and is reported with
//! `truncated: true`, not as an error.

pub mod export;
pub mod helix;
pub mod inspect;
pub mod mcap_read;
pub mod motion;
pub mod recording;
pub mod rrd_read;

pub use recording::{DrawFacts, Recording, RibbonFrame};

use crate::error::RecordError;
use crate::record::Format;
use std::path::{Path, PathBuf};

thread_local! {
    /// Set while [`without_panics`] runs: the panic hook stays quiet then.
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, turning a panic inside it (a decoding library's, on damaged
/// input) into `Err(message)` without printing it: a reader refuses such a
/// file in one line instead. Panics elsewhere print as before.
pub(crate) fn without_panics<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    result.map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "the decoder failed".to_string())
    })
}

/// Reads a `.rrd` or `.mcap` recording, chosen by extension.
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    // A decoding library may panic on damaged bytes: refuse the file instead.
    let read = || match Format::of(path) {
        Some(Format::Rerun) => rrd_read::read(path),
        Some(Format::Mcap) => mcap_read::read(path),
        None => Err(RecordError::Malformed {
            path: path.to_path_buf(),
            reason: "not a recording: ibrod reads .rrd (Rerun) and .mcap (MCAP) files".into(),
        }),
    };
    without_panics(read).unwrap_or_else(|why| {
        Err(RecordError::Malformed {
            path: path.to_path_buf(),
            reason: format!("not a readable recording: {why}"),
        })
    })
}

/// What a recording holds after its run stopped on a fault (a full disk,
/// a recorder that failed), as read back from the file.
#[derive(Clone, Debug, PartialEq)]
pub enum FileState {
    /// Finished: its footer is written; it holds the run to this step.
    Complete {
        /// Its last step, if it holds any.
        last_step: Option<u64>,
    },
    /// No footer: it holds the run to this step and reads as truncated.
    Truncated {
        /// Its last whole step, if any.
        last_step: Option<u64>,
    },
    /// It does not read as a recording at all.
    Unreadable(String),
    /// There is no such file: the run stopped before it began to write it.
    Missing,
}

/// The [`FileState`] of the recording at `path`.
pub fn file_state(path: &Path) -> FileState {
    // A device (a link to /dev/full, say) is not read back: it never ends.
    match std::fs::metadata(path) {
        Err(_) if std::fs::symlink_metadata(path).is_err() => return FileState::Missing,
        Ok(m) if m.is_file() => {}
        _ => return FileState::Unreadable("not a regular file".into()),
    }
    match read_recording(path) {
        Ok(r) => {
            let last_step = r.step_range().map(|(_, b)| b);
            if r.truncated {
                FileState::Truncated { last_step }
            } else {
                FileState::Complete { last_step }
            }
        }
        Err(e) => FileState::Unreadable(e.to_string()),
    }
}

/// Reads the blueprint store of a `.rrd` recording
/// ([`rrd_read::read_blueprint`]), refusing a file whose bytes make the
/// decoder panic, as [`read_recording`] does.
pub fn read_blueprint(path: &Path) -> Result<rrd_read::ViewerBlueprint, RecordError> {
    without_panics(|| rrd_read::read_blueprint(path)).unwrap_or_else(|why| {
        Err(RecordError::Malformed {
            path: path.to_path_buf(),
            reason: format!("not a readable recording: {why}"),
        })
    })
}

/// Reads the pieces of one run (a run and the runs resumed from its
/// checkpoints, in any order) as one timeline: the pieces are ordered by
/// their first step, and each piece contributes the rows and frames after
/// the last row (or frame) of the pieces before it, stream by stream (a
/// resumed run's first frame repeats the step it resumed at). Every piece must record the same resolved scene.
/// One path reads as [`read_recording`].
pub fn read_pieces(paths: &[PathBuf]) -> Result<Recording, RecordError> {
    let mut pieces = Vec::with_capacity(paths.len());
    for p in paths {
        pieces.push(read_recording(p)?);
    }
    join_pieces(pieces)
}

/// Joins recordings read by [`read_pieces`] (see there).
pub fn join_pieces(mut pieces: Vec<Recording>) -> Result<Recording, RecordError> {
    let first_step = |r: &Recording| r.step_range().map(|(a, _)| a).unwrap_or(0);
    pieces.sort_by_key(first_step);
    let mut pieces = pieces.into_iter();
    let Some(mut whole) = pieces.next() else {
        return Err(RecordError::Io {
            path: PathBuf::new(),
            reason: "no recording given".into(),
        });
    };
    for piece in pieces {
        if piece.facts.scene_toml != whole.facts.scene_toml {
            return Err(RecordError::Io {
                path: piece.path.clone(),
                reason: format!(
                    "not a piece of the same run as {}: the recorded scenes differ",
                    whole.path.display()
                ),
            });
        }
        // Each stream goes on after its own last step: a piece cut short
        // by a killed run may end its streams at different steps (its last
        // flush held a frame but not the row of that step, or the other
        // way round), and the next piece holds what the first lost.
        let after = |last: Option<u64>| move |step: u64| last.is_none_or(|l| step > l);
        let rows = after(whole.scalars.iter().map(|r| r.step).max());
        whole
            .scalars
            .extend(piece.scalars.into_iter().filter(|r| rows(r.step)));
        let frames = after(whole.geometry.iter().map(|g| g.step).max());
        whole
            .geometry
            .extend(piece.geometry.into_iter().filter(|g| frames(g.step)));
        let ribbons = after(whole.ribbons.iter().map(|g| g.step).max());
        whole
            .ribbons
            .extend(piece.ribbons.into_iter().filter(|g| ribbons(g.step)));
        whole.truncated = piece.truncated;
        whole.run_error = piece.run_error;
    }
    Ok(whole)
}

/// The starting state (`ibrod run --from`) of frame `pick` of a recording
/// (its pieces read as one, [`read_pieces`]); `flag` names where the file
/// was given. An MCAP file's frames are its `/rod/state` messages, at full
/// precision (`record.state_every`); a Rerun file's are its drawings, whose
/// f32 triads [`crate::start::StartState::checked`] makes orthonormal
/// again. A recording without triads at the frame is refused, in one line.
pub fn start_state(
    paths: &[PathBuf],
    pick: crate::start::Pick,
    flag: &str,
) -> Result<crate::start::StartState, crate::error::StartError> {
    let first = paths.first().cloned().unwrap_or_default();
    let refuse = |reason: String| crate::error::StartError {
        flag: flag.to_string(),
        path: first.clone(),
        reason,
    };
    let rec = read_pieces(paths).map_err(|e| refuse(format!("cannot be read ({e})")))?;
    let rerun = rec.format == Format::Rerun;
    let what = if rerun {
        "drawn frames (record.every)"
    } else {
        "full-precision states (/rod/state, record.state_every)"
    };
    if rec.geometry.is_empty() {
        return Err(refuse(if rerun {
            "holds no drawn frame of the rod (record.streams needs centerline and triads)".into()
        } else {
            "holds no full-precision state (/rod/state): the run recorded none \
             (record.state_every)"
                .into()
        }));
    }
    let frames: Vec<(u64, f64)> = rec.geometry.iter().map(|g| (g.step, g.time)).collect();
    let i = crate::start::StartState::pick_frame(&frames, pick, what).map_err(refuse)?;
    let g = &rec.geometry[i];
    if g.triads.len() != g.positions.len() {
        return Err(refuse(format!(
            "holds no triads at step {} (record.streams needs triads; an .mcap recording \
             holds the full-precision state)",
            g.step
        )));
    }
    let mut notes = Vec::new();
    if rerun {
        notes.push("f32 values of a Rerun recording".to_string());
    }
    Ok(crate::start::StartState {
        flag: flag.to_string(),
        path: first.clone(),
        step: g.step,
        time: g.time,
        positions: g.positions.clone(),
        triads: g.triads.clone(),
        closed: rec.facts_complete.then_some(rec.facts.closed),
        fluid: None,
        notes,
    })
}

/// The starting state in `paths` for `ibrod run --from`: a recording's
/// frame (`.rrd`, `.mcap`, its pieces as one), a CSV file's step
/// ([`crate::start::read_csv`]), or else a checkpoint's state with its
/// fluid (`pick` must then be its step or time, or the last).
pub fn start_from(
    paths: &[PathBuf],
    pick: Option<crate::start::Pick>,
    flag: &str,
) -> Result<crate::start::StartState, crate::error::StartError> {
    use crate::start::Pick;
    let first = paths.first().cloned().unwrap_or_default();
    let refuse = |reason: String| crate::error::StartError {
        flag: flag.to_string(),
        path: first.clone(),
        reason,
    };
    let ext = first.extension().and_then(|e| e.to_str()).unwrap_or("");
    let one = || {
        if paths.len() > 1 {
            Err(refuse(
                "only the pieces of a recording are read as one; give one CSV file or checkpoint"
                    .into(),
            ))
        } else {
            Ok(())
        }
    };
    if Format::of(&first).is_some() {
        return start_state(paths, pick.unwrap_or(Pick::Last), flag);
    }
    if ext == "csv" {
        one()?;
        return crate::start::read_csv(&first, flag, Some(pick.unwrap_or(Pick::Last)));
    }
    one()?;
    let c = crate::checkpoint::read(&first).map_err(|e| {
        refuse(format!(
            "is not a recording (.rrd, .mcap), a CSV file (.csv) or a checkpoint ({e})"
        ))
    })?;
    let s = crate::start::from_checkpoint(&c, &first, flag);
    let fits = match pick {
        None | Some(Pick::Last) => true,
        Some(Pick::Step(n)) => n == s.step,
        Some(Pick::Time(t)) => (t - s.time).abs() <= 1e-9 * s.time.abs().max(1.0),
    };
    if !fits {
        let p = pick.map(|p| p.flag()).unwrap_or_default();
        return Err(refuse(format!(
            "{p}: a checkpoint holds one state, at step {} (t = {} s)",
            s.step, s.time
        )));
    }
    Ok(s)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::record::schema::{GeometryFrame, ScalarRow};
    use crate::record::RunFacts;
    use glam::DMat3;
    use glam::DVec3;

    pub(super) fn sample() -> Recording {
        let mut rec = Recording::empty(Path::new("x.mcap"), Format::Mcap);
        rec.facts.scene_name = "demo".into();
        for (i, step) in [0u64, 3, 6].into_iter().enumerate() {
            rec.geometry.push(GeometryFrame {
                step,
                time: step as f64 * 0.02,
                positions: vec![
                    DVec3::new(i as f64, 0.0, 0.0),
                    DVec3::new(i as f64, 1.0, 0.0),
                ],
                triads: vec![DMat3::IDENTITY; 2],
                strains: vec![DVec3::new(0.1, 0.2, 0.3)],
            });
        }
        rec
    }

    #[test]
    fn facts_a_file_lacks_are_taken_from_its_scene_and_drawing_needs_them() {
        let path = Path::new("x.mcap");
        let scene = crate::scene::Scene::load("loop")
            .and_then(|s| s.validate())
            .expect("preset");
        let written = scene.run_facts();
        // Every fact stored: read back as written.
        let (facts, complete) = recording::facts_of(path, &written.texts()).expect("facts");
        assert!(complete);
        assert_eq!(facts, written);
        // An older file: the scene and a few facts; the rest from its scene,
        // the version unknown.
        let mut old = std::collections::BTreeMap::new();
        for k in ["toml", "name", "triad_length", "closed"] {
            let key = if k == "name" { "scene_name" } else { k };
            old.insert(k.to_string(), written.texts()[key].clone());
        }
        old.insert("ribbon_width".into(), "0.5".into());
        let (facts, complete) = recording::facts_of(path, &old).expect("facts");
        assert!(complete);
        assert_eq!(facts.ribbon_width, 0.5, "the file's own value wins");
        assert_eq!(facts.kernel_width, written.kernel_width);
        assert_eq!(facts.version, "");
        // A scene that no longer validates, facts missing: incomplete, and
        // drawing fails with the scene's error.
        old.insert("toml".into(), "[rod]\nretired_key = 1\n".into());
        let (facts, complete) = recording::facts_of(path, &old).expect("facts");
        assert!(!complete);
        assert_eq!(facts.scene_name, written.scene_name);
        assert_eq!(facts.kernel_width, 0.0);
        let mut rec = sample();
        (rec.facts, rec.facts_complete) = (facts, complete);
        let e = rec.draw_facts().unwrap_err().to_string();
        assert!(e.contains("retired_key"), "{e}");
        // No facts at all, no scene.
        let (facts, complete) =
            recording::facts_of(path, &Default::default()).expect("nothing is no error");
        assert!(!complete);
        assert_eq!(facts, RunFacts::unknown());
        // A fact that does not read as its type is refused.
        let mut bad = written.texts();
        bad.insert("n_points".into(), "many".into());
        let e = recording::facts_of(path, &bad).unwrap_err().to_string();
        assert!(e.starts_with("x.mcap: the run's facts: "), "{e}");
        // Complete facts draw.
        (rec.facts, rec.facts_complete) = (written.clone(), true);
        let f = rec.draw_facts().expect("from the facts");
        assert_eq!(f, DrawFacts::of(&written));
    }

    #[test]
    fn pieces_of_a_resumed_run_join_after_the_previous_last_step() {
        let mut a = sample();
        a.scalars = [0u64, 3, 6]
            .iter()
            .map(|&step| ScalarRow {
                step,
                time: step as f64,
                ..Default::default()
            })
            .collect();
        let mut b = a.clone();
        for g in &mut b.geometry {
            g.step += 6;
        }
        for r in &mut b.scalars {
            r.step += 6;
        }
        b.truncated = true;
        // Joined in step order whatever the order given; step 6 only once.
        let joined = join_pieces(vec![b.clone(), a.clone()]).expect("join");
        let steps: Vec<u64> = joined.scalars.iter().map(|r| r.step).collect();
        assert_eq!(steps, [0, 3, 6, 9, 12]);
        assert!(joined.truncated, "the last piece decides");
        let mut other = b;
        other.facts.scene_toml = "name = \"other\"".into();
        assert!(join_pieces(vec![a, other]).is_err());
    }
}

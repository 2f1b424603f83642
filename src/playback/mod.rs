//! Reading recordings back (both formats).
//!
//! [`read_recording`] turns a `.rrd` or `.mcap` file into one [`Recording`]
//! (of the row and frame types of [`crate::record::schema`]); [`inspect`]
//! renders the text (or JSON) that `ibrod inspect FILE` prints. A file without its footer,
//! as left by a killed run, reads as far as it goes and is reported with
//! `truncated: true`, not as an error.

pub mod inspect;
pub mod mcap_read;
pub mod motion;
pub mod recording;
pub mod rrd_read;

pub use recording::{DrawFacts, Recording, RibbonFrame, RunMeta};

use crate::error::RecordError;
use crate::record::Format;
use std::path::{Path, PathBuf};

/// Reads a `.rrd` or `.mcap` recording, chosen by extension.
pub fn read_recording(path: &Path) -> Result<Recording, RecordError> {
    match Format::of(path) {
        Some(Format::Rerun) => rrd_read::read(path),
        Some(Format::Mcap) => mcap_read::read(path),
        None => Err(RecordError::UnknownFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Reads the pieces of one run (a run and the runs resumed from its
/// checkpoints, in any order) as one timeline: the pieces are ordered by
/// their first step, and each piece contributes the rows and frames after
/// the last step of the piece before it (a resumed run's first frame repeats
/// the step it resumed at). Every piece must record the same resolved scene.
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
        if piece.scene_toml != whole.scene_toml {
            return Err(RecordError::Io {
                path: piece.path.clone(),
                reason: format!(
                    "not a piece of the same run as {}: the recorded scenes differ",
                    whole.path.display()
                ),
            });
        }
        let last = whole.step_range().map(|(_, b)| b).unwrap_or(0);
        whole
            .scalars
            .extend(piece.scalars.into_iter().filter(|r| r.step > last));
        whole
            .geometry
            .extend(piece.geometry.into_iter().filter(|g| g.step > last));
        whole
            .ribbons
            .extend(piece.ribbons.into_iter().filter(|g| g.step > last));
        whole.truncated = piece.truncated;
        whole.run_error = piece.run_error;
    }
    Ok(whole)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::record::schema::{GeometryFrame, ScalarRow};
    use glam::DMat3;
    use glam::DVec3;

    pub(super) fn sample() -> Recording {
        let mut rec = Recording::empty(Path::new("x.mcap"), Format::Mcap);
        rec.scene_name = "demo".into();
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
    fn a_file_without_run_metadata_falls_back_to_its_scene() {
        let mut rec = sample();
        rec.scene_toml = String::new();
        // No metadata: the default scene's c and ds.
        let scene = crate::scene::Scene::from_toml("", "t")
            .and_then(|s| s.validate())
            .expect("defaults");
        let facts = rec.draw_facts().expect("the scene validates");
        assert_eq!(
            facts.kernel_width,
            scene.model.kernel_cells as f64 * scene.model.grid.h
        );
        assert_eq!(facts.spacing, scene.model.geometry.spacing());
        rec.scene_toml = "[rod]\nretired_key = 1\n".into();
        assert!(rec.draw_facts().is_err(), "nothing to fall back to");
        rec.run = RunMeta {
            kernel_width: Some(0.5),
            spacing: Some(0.25),
            box_side: Some(8.0),
            ..RunMeta::default()
        };
        rec.ribbon_width = Some(0.1);
        rec.triad_length = Some(0.2);
        let f = rec.draw_facts().expect("from the metadata");
        assert_eq!((f.kernel_width, f.spacing, f.box_side), (0.5, 0.25, 8.0));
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
        other.scene_toml = "name = \"other\"".into();
        assert!(join_pieces(vec![a, other]).is_err());
    }
}

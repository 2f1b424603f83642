//! A recorder that keeps every frame in memory (tests, studies), as the
//! rows and frames a file with the same streams reads back as.

use super::facts::RunFacts;
use super::sink::{Frame, Recorder, RunEnd};
use crate::error::RecordError;
pub use crate::record::schema::{GeometryFrame, ScalarRow};

/// Keeps everything it is given.
#[derive(Clone, Debug, Default)]
pub struct MemoryRecorder {
    /// What `begin` received.
    pub info: Option<RunFacts>,
    /// Scalar rows in order.
    pub scalars: Vec<ScalarRow>,
    /// Geometry frames in order.
    pub geometry: Vec<GeometryFrame>,
    /// What `finish` received.
    pub end: Option<RunEnd>,
}

impl Recorder for MemoryRecorder {
    fn begin(&mut self, info: &RunFacts) -> Result<(), RecordError> {
        self.info = Some(info.clone());
        Ok(())
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if frame.scalars {
            // What a file with the same streams would hold.
            let (streams, closed) = self
                .info
                .as_ref()
                .map(|i| (i.streams, i.closed))
                .unwrap_or((Default::default(), frame.rod.closed));
            let row = ScalarRow::of_frame(frame, &streams, closed);
            // A file holds no row where nothing was recorded.
            if row.recorded().next().is_some() {
                self.scalars.push(row);
            }
        }
        if frame.state {
            self.geometry.push(GeometryFrame {
                step: frame.step,
                time: frame.time,
                positions: frame.rod.positions.clone(),
                triads: frame.rod.triads.clone(),
                strains: frame.loads.strains.clone(),
            });
        }
        Ok(())
    }

    fn finish(&mut self, end: &RunEnd) -> Result<(), RecordError> {
        self.end = Some(end.clone());
        Ok(())
    }
}

//! A recorder that keeps every frame in memory (tests, studies).

use super::{Energies, Frame, Recorder, RunEnd, RunInfo};
use crate::diagnostics::Diagnostics;
use crate::error::RecordError;
use glam::{DMat3, DVec3};

/// One scalar row.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScalarRow {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Energies.
    pub energies: Energies,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
}

/// One geometry frame.
#[derive(Clone, Debug, PartialEq)]
pub struct GeometryFrame {
    /// Step.
    pub step: u64,
    /// Time, s.
    pub time: f64,
    /// Points.
    pub positions: Vec<DVec3>,
    /// Triads (columns D1, D2, D3).
    pub triads: Vec<DMat3>,
    /// Segment strains.
    pub strains: Vec<DVec3>,
}

/// Keeps everything it is given.
#[derive(Clone, Debug, Default)]
pub struct MemoryRecorder {
    /// What `begin` received.
    pub info: Option<RunInfo>,
    /// Scalar rows in order.
    pub scalars: Vec<ScalarRow>,
    /// Geometry frames in order.
    pub geometry: Vec<GeometryFrame>,
    /// What `finish` received.
    pub end: Option<RunEnd>,
}

impl Recorder for MemoryRecorder {
    fn begin(&mut self, info: &RunInfo) -> Result<(), RecordError> {
        self.info = Some(info.clone());
        Ok(())
    }

    fn record(&mut self, frame: &Frame) -> Result<(), RecordError> {
        if frame.scalars {
            self.scalars.push(ScalarRow {
                step: frame.step,
                time: frame.time,
                energies: frame.energies,
                diagnostics: frame.diagnostics,
            });
        }
        if frame.geometry {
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

//! The stages of one step and their clock, for benchmarks: off, a step
//! reads no clock at all.

use std::time::{Duration, Instant};

/// The stages of one step, in the order of the bench table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Strains, forces and moments of the rod.
    RodLoads,
    /// Kernel stencils at the rod's points (the spreading of force and
    /// torque itself is done plane by plane inside the forward transforms'
    /// first pass and counted there).
    Spread,
    /// Forward 3D transforms of the right-hand side, with the explicit
    /// right-hand side (advection), the spreading and the Fourier solve
    /// (projection and viscous solve) fused in.
    ForwardTransforms,
    /// Inverse 3D transforms of the velocity.
    InverseTransforms,
    /// Interpolation of velocity and angular velocity.
    Interpolate,
    /// Moving points and rotating triads.
    RodUpdate,
    /// The creeping-flow engine's pairwise sums of regularized Stokeslets
    /// and rotlets.
    PairSums,
}

impl Stage {
    /// Every stage, in the order of the bench table (the step itself runs
    /// them in the order of its scheme).
    pub const ALL: [Stage; 7] = [
        Stage::RodLoads,
        Stage::Spread,
        Stage::ForwardTransforms,
        Stage::InverseTransforms,
        Stage::Interpolate,
        Stage::RodUpdate,
        Stage::PairSums,
    ];

    /// Short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            Stage::Spread => "spreading",
            Stage::ForwardTransforms => "forward transforms",
            Stage::InverseTransforms => "inverse transforms",
            Stage::Interpolate => "interpolation",
            Stage::RodUpdate => "rod update",
            Stage::RodLoads => "rod loads",
            Stage::PairSums => "pair sums",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Time spent in each stage of the step, accumulated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Per stage, in [`Stage::ALL`] order.
    pub total: [Duration; Stage::ALL.len()],
}

impl StageTimes {
    /// Time spent in `stage`.
    pub fn get(&self, stage: Stage) -> Duration {
        self.total[stage.index()]
    }
}

/// The stage clock of a model: when timing is on, each [`Timer::lap`]
/// adds the time since the previous lap (or [`Timer::start`]) to a stage.
#[derive(Clone, Debug, Default)]
pub struct Timer {
    times: Option<StageTimes>,
    last: Option<Instant>,
}

impl Timer {
    /// Turns timing on (zeroed) or off.
    pub fn set(&mut self, on: bool) {
        self.times = on.then(StageTimes::default);
        self.last = None;
    }

    /// The accumulated times, when timing is on.
    pub fn times(&self) -> Option<&StageTimes> {
        self.times.as_ref()
    }

    /// Starts the clock of one step (nothing when timing is off).
    pub fn start(&mut self) {
        if self.times.is_some() {
            self.last = Some(Instant::now());
        }
    }

    /// Adds the time since the last lap to `stage`.
    pub fn lap(&mut self, stage: Stage) {
        if let (Some(t0), Some(t)) = (self.last, self.times.as_mut()) {
            let now = Instant::now();
            t.total[stage.index()] += now - t0;
            self.last = Some(now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_sits_at_its_place_in_the_table() {
        for (k, s) in Stage::ALL.iter().enumerate() {
            assert_eq!(s.index(), k, "{}", s.name());
        }
    }

    #[test]
    fn a_timer_that_is_off_adds_nothing() {
        let mut t = Timer::default();
        t.start();
        t.lap(Stage::Spread);
        assert!(t.times().is_none());
        t.set(true);
        t.start();
        std::thread::sleep(Duration::from_millis(2));
        t.lap(Stage::Spread);
        let times = *t.times().unwrap();
        assert!(times.get(Stage::Spread) >= Duration::from_millis(2));
        assert_eq!(times.get(Stage::PairSums), Duration::ZERO);
    }
}

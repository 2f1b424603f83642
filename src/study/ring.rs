//! Studies of the closed twisted ring: one run with its ring
//! shape and linking-number trace, and the critical twist of Michell's
//! instability by bisection over the turns of twist `p`.
//!
//! Rule: a probe is *unstable* when the largest out-of-plane excursion
//! `z(t)` of its points grows over the second half of the run (the
//! least-squares slope `σ` of `ln z` over `[T/2, T]` is positive) or when a
//! point leaves the ring's mean plane by more than [`BUCKLED_OUT_OF_PLANE`]
//! of the rest radius `r0`; it is *stable* otherwise. The probes of the
//! bisection seed Michell's mode with `rod.ring_seed` so that a slowly
//! growing mode is not hidden below the decaying response to `ε`. Bisection
//! keeps `lo` stable and `hi` unstable until `hi - lo <= tol`.
//!
//! A closed rod's triads must join, so the turns `p` of the ring are a whole
//! number; the bisection varies the *excess* twist `x = p - τ r0` through the
//! intrinsic twist `τ = (p - x)/r0` at a fixed `p` (the twist moment is
//! `a3 (Ω3 - τ)`, and Michell's threshold is one on the excess twist).

use crate::diagnostics::{ring_shape, RingShape};
use crate::error::{RecordError, StudyError};
use crate::record::{Frame, Recorder, RunEnd, RunFacts, Streams};
use crate::rod::initial::ring_equilibrium_radius;
use crate::run::{simulation, with_step_halving, RunOptions};
use crate::scene::{Scene, ValidScene};
use crate::simulation::RunSummary;
use crate::time_step::TimeStep;

/// Out-of-plane excursion, as a fraction of `r0`, above which a ring has
/// buckled.
pub const BUCKLED_OUT_OF_PLANE: f64 = 0.1;

/// Michell's threshold `Tw_c = √3 a / a3` in turns (Michell 1889; Zajac
/// 1962; for an inextensible, unshearable ring in vacuum).
pub fn michell_threshold(bending_modulus: f64, twist_modulus: f64) -> f64 {
    3f64.sqrt() * bending_modulus / twist_modulus
}

/// What a ring run reports beyond its [`RunSummary`].
#[derive(Clone, Debug)]
pub struct RingRun {
    /// The run's summary.
    pub summary: RunSummary,
    /// Turns of twist `p` of the initial state.
    pub twist_turns: f64,
    /// Rest radius `r0 = L / 2π`, cm.
    pub rest_radius: f64,
    /// Equilibrium radius `r1 = r0 cos β` of the initial state, cm.
    pub equilibrium_radius: f64,
    /// Ring shape of the final state.
    pub last: RingShape,
    /// Largest out-of-plane excursion over the run, cm.
    pub max_out_of_plane: f64,
    /// Largest `| r̄(t) - r1 |` of the mean radius over the run, cm.
    pub max_radius_error: f64,
    /// Growth rate `σ` of the out-of-plane excursion over the second half
    /// of the run, 1/s (least-squares slope of `ln z(t)`).
    pub growth_rate: f64,
    /// Linking trace (when tracked).
    pub linking: Option<LinkingTrace>,
    /// The time step that held, s.
    pub time_step: f64,
    /// The command that reproduces the run.
    pub command: String,
}

impl RingRun {
    /// True when the ring left its plane by more than
    /// [`BUCKLED_OUT_OF_PLANE`]` · r0`.
    pub fn buckled(&self) -> bool {
        self.max_out_of_plane > BUCKLED_OUT_OF_PLANE * self.rest_radius
    }

    /// True when the ring buckled or its out-of-plane excursion grows.
    pub fn unstable(&self) -> bool {
        self.buckled() || self.growth_rate > 0.0
    }
}

/// `Tw`, `Wr` and `Lk = Tw + Wr` over a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkingTrace {
    /// `Lk` of the initial state.
    pub initial: f64,
    /// Largest `| Lk(t) - Lk(0) |`.
    pub max_drift: f64,
    /// Smallest and largest writhe.
    pub writhe_range: (f64, f64),
    /// Smallest and largest twist, turns.
    pub twist_range: (f64, f64),
}

/// Follows the ring's shape and linking number through a run.
#[derive(Default)]
struct RingProbe {
    r1: f64,
    max_out_of_plane: f64,
    max_radius_error: f64,
    last: Option<RingShape>,
    linking: Option<LinkingTrace>,
    /// `(t, z)` of every step.
    excursions: Vec<(f64, f64)>,
}

/// Least-squares slope of `ln z` against `t` over the samples with
/// `t >= from` and `z > 0`.
fn log_slope(samples: &[(f64, f64)], from: f64) -> f64 {
    let pts: Vec<(f64, f64)> = samples
        .iter()
        .filter(|(t, z)| *t >= from && *z > 0.0)
        .map(|(t, z)| (*t, z.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (mt, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / n, b + y / n));
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |(a, b), (t, y)| {
        (a + (t - mt) * (y - my), b + (t - mt) * (t - mt))
    });
    sxy / sxx
}

impl Recorder for RingProbe {
    fn begin(&mut self, _: &RunFacts) -> Result<(), RecordError> {
        Ok(())
    }

    fn record(&mut self, f: &Frame) -> Result<(), RecordError> {
        if !f.scalars {
            return Ok(());
        }
        if let Some(s) = ring_shape(&f.rod.positions) {
            self.max_out_of_plane = self.max_out_of_plane.max(s.out_of_plane);
            self.excursions.push((f.time, s.out_of_plane));
            self.max_radius_error = self.max_radius_error.max((s.mean_radius - self.r1).abs());
            self.last = Some(s);
        }
        let d = f.diagnostics;
        if let (Some(lk), Some(wr)) = (d.linking, d.writhe) {
            let tw = d.twist;
            let t = self.linking.get_or_insert(LinkingTrace {
                initial: lk,
                max_drift: 0.0,
                writhe_range: (wr, wr),
                twist_range: (tw, tw),
            });
            t.max_drift = t.max_drift.max((lk - t.initial).abs());
            t.writhe_range = (t.writhe_range.0.min(wr), t.writhe_range.1.max(wr));
            t.twist_range = (t.twist_range.0.min(tw), t.twist_range.1.max(tw));
        }
        Ok(())
    }

    fn finish(&mut self, _: &RunEnd) -> Result<(), RecordError> {
        Ok(())
    }
}

/// Runs the closed-ring `preset` with the overrides `sets` and
/// `rod.ring_twist_turns = p` until `until` s; the linking number is
/// computed every step when `track_linking` (O(M²) per step).
pub fn run_ring(
    preset: &str,
    sets: &[String],
    p: f64,
    until: f64,
    track_linking: bool,
) -> Result<RingRun, StudyError> {
    let mut scene = Scene::load(preset)?;
    let mut all = sets.to_vec();
    all.push(format!("rod.ring_twist_turns={p}"));
    for a in &all {
        scene.set(a)?;
    }
    let scene: ValidScene = scene.validate()?;
    if !scene.model.geometry.closed {
        return Err(StudyError::BadFlag {
            flag: "scene".into(),
            value: preset.into(),
            allowed: "a ring study needs a closed rod (rod.closed = true)".into(),
        });
    }
    let g = scene.model.geometry;
    let r0 = g.ring_rest_radius();
    let r1 = ring_equilibrium_radius(&scene.model.material, r0, p);
    let opts = RunOptions {
        until: Some(until),
        ..Default::default()
    };
    let ((summary, probe), dt) = with_step_halving(&scene, |sc| {
        let mut sim = simulation(sc, &opts)?;
        sim.streams = Streams::none();
        sim.track_writhe = track_linking;
        let mut probe = RingProbe {
            r1,
            ..RingProbe::default()
        };
        let summary = sim.run(&sc.run_facts(), &mut [&mut probe], None)?;
        Ok((summary, probe))
    })?;
    let time_step = match dt {
        TimeStep::Fixed(dt) => dt,
        TimeStep::Auto { .. } | TimeStep::Limit { .. } => f64::NAN,
    };
    if dt != scene.time_step {
        all.push(format!("time.step={time_step}"));
    }
    let command = crate::run::run_command(preset, &all, until);
    let last = probe.last.ok_or_else(|| StudyError::BadFlag {
        flag: "scene".into(),
        value: preset.into(),
        allowed: "the ring's points must not be collinear".into(),
    })?;
    Ok(RingRun {
        summary,
        twist_turns: p,
        rest_radius: r0,
        equilibrium_radius: r1,
        last,
        max_out_of_plane: probe.max_out_of_plane,
        max_radius_error: probe.max_radius_error,
        growth_rate: log_slope(&probe.excursions, 0.5 * until),
        linking: probe.linking,
        time_step,
        command,
    })
}

/// The result of [`critical_ring_twist`].
#[derive(Clone, Debug)]
pub struct RingCritical {
    /// `[lo, hi]`: `lo` circular, `hi` buckled (`None` if the ends did not
    /// bracket a transition).
    pub bracket: Option<(f64, f64)>,
    /// Every probe `(x, unstable, growth rate σ in 1/s, max out-of-plane
    /// excursion in cm)`, `x` the excess twist in turns.
    pub probes: Vec<(f64, bool, f64, f64)>,
    /// Commands of the probes.
    pub commands: Vec<String>,
}

/// Bisection over the excess twist `x = p - τ r0` in `[lo, hi]` (turns) to
/// width `tol` with the rule of the module docs; every probe runs `preset`
/// with `sets`, `p` turns and `rod.twist = (p - x)/r0` until `until` s.
pub fn critical_ring_twist(
    preset: &str,
    sets: &[String],
    p: f64,
    lo: f64,
    hi: f64,
    tol: f64,
    until: f64,
) -> Result<RingCritical, StudyError> {
    let mut scene = Scene::load(preset)?;
    for a in sets {
        scene.set(a)?;
    }
    let r0 = scene.validate()?.model.geometry.ring_rest_radius();
    let mut out = RingCritical {
        bracket: None,
        probes: Vec::new(),
        commands: Vec::new(),
    };
    let probe = |x: f64, out: &mut RingCritical| -> Result<bool, StudyError> {
        let mut s = sets.to_vec();
        s.push(format!("rod.twist={}", (p - x) / r0));
        let r = run_ring(preset, &s, p, until, false)?;
        let b = r.unstable();
        out.probes.push((x, b, r.growth_rate, r.max_out_of_plane));
        out.commands.push(r.command);
        Ok(b)
    };
    if probe(lo, &mut out)? || !probe(hi, &mut out)? {
        return Ok(out);
    }
    let (mut a, mut b) = (lo, hi);
    while b - a > tol {
        let mid = 0.5 * (a + b);
        if probe(mid, &mut out)? {
            b = mid;
        } else {
            a = mid;
        }
    }
    out.bracket = Some((a, b));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_slope_of_an_exponential() {
        let s: Vec<(f64, f64)> = (0..50)
            .map(|k| (k as f64 * 0.1, 1e-3 * (0.7 * k as f64 * 0.1).exp()))
            .collect();
        assert!((log_slope(&s, 2.0) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn michell_threshold_for_the_lim_moduli() {
        assert!((michell_threshold(0.3, 0.2) - 2.598076211353316).abs() < 1e-12);
    }
}

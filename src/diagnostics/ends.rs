//! What the ends of a held or loaded open rod do (docs/ends.md): the loads
//! on them along the pulling axis, the end-to-end extension, the imposed
//! turns, and the writhe and linking number of the open rod closed far
//! away (pure functions).

use crate::rod::ends::{EndLoads, EndTethers};
use crate::rod::{Rod, RodLoads};
use glam::{DQuat, DVec3};
use std::f64::consts::TAU;

/// The ends' scalars of one state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EndDiagnostics {
    /// The external force on point 0 along the pulling axis `e`, dyn.
    pub start_force: f64,
    /// The external force on point `M - 1` along `e`, dyn.
    pub end_force: f64,
    /// The external torque on triad 0 along `e`, dyn cm.
    pub start_torque: f64,
    /// The external torque on triad `M - 1` along `e`, dyn cm.
    pub end_torque: f64,
    /// The tethers' spring energy, g cm²/s².
    pub tether_energy: f64,
    /// The work done on the rod by its loads and moving tethers so far,
    /// g cm²/s².
    pub work: f64,
    /// The strands' repulsion energy, g cm²/s² (`None` without it).
    pub contact_energy: Option<f64>,
    /// `(X_{M-1} - X_0) · e`, cm.
    pub extension: f64,
    /// Turns imposed on the ends so far.
    pub imposed_turns: f64,
    /// The open rod's twist [`rotation_twist`], turns.
    pub twist: f64,
    /// Writhe of the rod closed far away ([`closed_writhe`]), when the
    /// O(M²) diagnostics run.
    pub writhe: Option<f64>,
    /// `Lk = Tw + Wr` with that closure and the twist [`rotation_twist`].
    pub linking: Option<f64>,
}

/// The twist of the rod as the angles its triads turn through about their
/// tangent: `Tw = (1/2π) Σ ψ_k`, with `ψ_k` the rotation vector of
/// `D_{k+1} D_kᵀ` along the segment's midpoint tangent `D3_{k+1/2}`, in
/// turns. For a straight rod twisted by `ψ` per segment the strain's
/// `Ω3 ds = 2 sin(ψ/2)` ([`super::twist`]) falls short of `ψ` by `ψ³/24`,
/// a hundredth of a turn per turn at ten segments a turn; the linking
/// number of an open rod, which must change by exactly the turns its ends
/// make, adds these angles.
pub fn rotation_twist(rod: &Rod, loads: &RodLoads) -> f64 {
    let total: f64 = (0..rod.n_segments())
        .map(|k| {
            let r = rod.triads[rod.next(k)] * rod.triads[k].transpose();
            let mut q = DQuat::from_mat3(&r);
            if q.w < 0.0 {
                q = -q;
            }
            q.to_scaled_axis().dot(loads.mid_triads[k].z_axis)
        })
        .sum();
    total / TAU
}

/// How far the closure reaches, in rod lengths.
pub const CLOSURE_REACH: f64 = 10.0;

/// The writhe of the open rod closed far away: from the last point the
/// closure runs out at 45° to the pulling axis `e`, to `X_{M-1} + R (e + p)`,
/// across to `X_0 + R (-e + p)` and back in to the first point, with
/// `R` = [`CLOSURE_REACH`] rod lengths and `p` the direction perpendicular
/// to `e` nearest the rod's `x` axis (a closure that left along the axis
/// would lie on the line of a straight rod, where the segment pairs' solid
/// angles are ill-conditioned). With both ends held on the axis the
/// closure neither moves nor meets the rod, so `Lk = Tw + Wr` changes
/// only by the turns of the end triads about their tangents
/// (Călugăreanu-White for the closed curve; the closure's straight sides
/// add no twist of their own and its corners stay as they are). The writhe
/// of [`super::writhe_closed`] over the rod's points and the two far
/// corners. O(M²).
pub fn closed_writhe(rod: &Rod, axis: DVec3) -> f64 {
    let m = rod.n_points();
    let reach = CLOSURE_REACH * rod.length().max(rod.spacing);
    let side = (DVec3::X - DVec3::X.dot(axis) * axis)
        .try_normalize()
        .unwrap_or_else(|| axis.any_orthonormal_vector());
    let (first, last) = (rod.positions[0], rod.positions[m - 1]);
    let mut points = rod.positions.clone();
    points.push(last + reach * (axis + side));
    points.push(first + reach * (side - axis));
    super::writhe_closed(&points)
}

/// The ends' scalars of `rod` (with `rod_loads`, its midpoint triads) at
/// time `time`: `loads` on its ends, `work` done so far; the writhe and
/// linking number only when `expensive`.
pub fn end_diagnostics(
    rod: &Rod,
    rod_loads: &RodLoads,
    tethers: &EndTethers,
    loads: &EndLoads,
    work: f64,
    time: f64,
    expensive: bool,
) -> EndDiagnostics {
    let e = tethers.axis();
    let tw = rotation_twist(rod, rod_loads);
    let wr = expensive.then(|| closed_writhe(rod, e));
    EndDiagnostics {
        start_force: loads.start.total_force().dot(e),
        end_force: loads.end.total_force().dot(e),
        start_torque: loads.start.total_torque().dot(e),
        end_torque: loads.end.total_torque().dot(e),
        tether_energy: loads.tether_energy,
        work,
        contact_energy: tethers
            .contact()
            .is_on()
            .then(|| tethers.contact().energy(rod)),
        extension: tethers.extension(rod),
        imposed_turns: tethers.imposed_turns(time),
        twist: tw,
        writhe: wr,
        linking: wr.map(|w| tw + w),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::initial::perturbed_straight;

    /// A straight rod closed far away is a planar curve: no writhe. A rod
    /// wound once round the axis (a helix of one turn with straight ends on
    /// the axis) has the writhe of that turn, whatever the closure's reach.
    #[test]
    fn the_closure_adds_no_writhe_of_its_own() {
        let mut rod = perturbed_straight(4.0, 40, 0.0, DVec3::splat(5.0));
        assert!(closed_writhe(&rod, DVec3::Z).abs() < 1e-12);
        // Jitter off the closure's plane leaves it next to nothing.
        let mut seed = 5;
        for x in &mut rod.positions {
            *x += 1e-3 * DVec3::new(0.0, crate::testing::lcg(&mut seed) - 0.5, 0.0);
        }
        let jittered = closed_writhe(&rod, DVec3::Z);
        assert!(jittered.abs() < 1e-3, "{jittered}");
        let mut coil = rod.clone();
        for (k, x) in coil.positions.iter_mut().enumerate() {
            let s = k as f64 / 39.0;
            let bump = (std::f64::consts::PI * s).sin().powi(2);
            let t = std::f64::consts::TAU * s;
            *x += 0.3 * bump * DVec3::new(t.cos() - 1.0, t.sin(), 0.0);
        }
        let wr = closed_writhe(&coil, DVec3::Z);
        assert!(wr.abs() > 0.01, "{wr}");
        let mut far = coil.clone();
        far.spacing *= 3.0; // a closure three times as far
        let wr_far = closed_writhe(&far, DVec3::Z);
        assert!((wr - wr_far).abs() < 0.01 * wr.abs(), "{wr} vs {wr_far}");
    }
}

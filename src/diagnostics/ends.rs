//! What the ends of a held or loaded open rod do (docs/ends.md): the loads
//! on them along the pulling axis, the end-to-end extension, the imposed
//! turns, and the writhe and linking number of the open rod closed far
//! away (pure functions).

use crate::rod::ends::{EndLoads, EndTethers};
use crate::rod::Rod;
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
    /// The open rod's twist [`ribbon_twist`], turns.
    pub twist: f64,
    /// Writhe of the rod closed far away ([`closed_writhe`]), when the
    /// O(M²) diagnostics run.
    pub writhe: Option<f64>,
    /// `Lk = Tw + Wr` with that closure and the twist [`ribbon_twist`].
    pub linking: Option<f64>,
}

/// The twist of the D1 ribbon about the rod's polygon, in turns: the
/// angle `D1` turns through about the curve itself, the quantity that
/// Călugăreanu-White's `Lk = Tw + Wr` adds to the polygon's writhe. Along
/// segment `k` it is the angle from `D1_k` to `D1_{k+1}`, both projected
/// across the segment's tangent `t_k`, about `t_k`; at an interior point
/// `k` it is the angle from `D1_k` projected across `t_{k-1}` and carried
/// to `t_k` by the least rotation (parallel transport through the corner)
/// to `D1_k` projected across `t_k`. The sum runs from the first triad's
/// `D1` to the last's, so it follows the end triads' turns exactly. The
/// triads' own axis `D3` is not the curve's tangent where the rod shears:
/// angles taken about it (or the strain `Ω3`) miss a part of the ribbon's
/// twist that grows with shear times bend (in a plectoneme pressed
/// together, a tenth of the writhe); for a straight rod twisted by `ψ` per
/// segment both give `ψ`, where `Ω3 ds = 2 sin(ψ/2)` falls short.
pub fn ribbon_twist(rod: &Rod) -> f64 {
    let (x, d) = (&rod.positions, &rod.triads);
    let across = |v: DVec3, t: DVec3| (v - v.dot(t) * t).normalize_or_zero();
    let angle = |a: DVec3, b: DVec3, t: DVec3| a.cross(b).dot(t).atan2(a.dot(b));
    let mut total = 0.0;
    let mut before: Option<(DVec3, DVec3)> = None;
    for k in 0..x.len().saturating_sub(1) {
        let t = (x[k + 1] - x[k]).normalize_or_zero();
        let a = across(d[k].x_axis, t);
        if let Some((t0, u0)) = before {
            let carried = DQuat::from_rotation_arc(t0, t) * u0;
            total += angle(carried, a, t);
        }
        let b = across(d[k + 1].x_axis, t);
        total += angle(a, b, t);
        before = Some((t, b));
    }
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

/// The ends' scalars of `rod` at time `time`: `loads` on its ends, `work` done so far; the writhe and
/// linking number only when `expensive`.
pub fn end_diagnostics(
    rod: &Rod,
    tethers: &EndTethers,
    loads: &EndLoads,
    work: f64,
    time: f64,
    expensive: bool,
) -> EndDiagnostics {
    let e = tethers.axis();
    let tw = ribbon_twist(rod);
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
    use glam::DMat3;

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

    /// The ribbon's twist: a straight rod twisted by `ψ` per segment has
    /// `ψ` a segment; a coiled rod whose `D1` is carried along the curve
    /// by parallel transport has none, however far its triads shear off
    /// the tangent (a turn of each triad about its own `D1`).
    #[test]
    fn the_ribbon_twist_follows_the_curve_not_the_triads_axis() {
        let m = 30;
        let mut rod = perturbed_straight(3.0, m, 0.0, DVec3::ZERO);
        let psi = 0.4;
        for (k, d) in rod.triads.iter_mut().enumerate() {
            *d = DMat3::from_axis_angle(d.z_axis, psi * k as f64) * *d;
        }
        let tw = ribbon_twist(&rod);
        let want = psi * (m - 1) as f64 / TAU;
        assert!((tw - want).abs() < 1e-12, "{tw} vs {want}");
        // A helix, D1 transported along it, each triad then tilted by 0.1
        // rad about its D1 (a shear that leaves D1 where it was).
        let mut coil = rod.clone();
        for (k, x) in coil.positions.iter_mut().enumerate() {
            let s = 0.5 * k as f64;
            *x = DVec3::new(0.5 * s.cos(), 0.5 * s.sin(), 0.1 * s);
        }
        let tangent = |k: usize| (coil.positions[k + 1] - coil.positions[k]).normalize();
        let mut u = tangent(0).any_orthonormal_vector();
        for k in 0..m {
            let t = tangent(k.min(m - 2));
            if k > 0 && k < m - 1 {
                u = DQuat::from_rotation_arc(tangent(k - 1), t) * u;
            }
            let frame = DMat3::from_cols(u, t.cross(u), t);
            coil.triads[k] = DMat3::from_axis_angle(u, 0.1) * frame;
        }
        let tw = ribbon_twist(&coil);
        assert!(tw.abs() < 1e-12, "{tw}");
    }
}

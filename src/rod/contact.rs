//! Repulsion between strands of an open rod that come closer than a
//! contact diameter `d` (docs/ends.md, "Strands that do not cross"): without
//! it the discrete rod passes through itself, as the paper's does.
//!
//! Each pair of segments far enough apart along the rod that a smooth bend
//! cannot bring them within `d` of each other (their gap along the rod at
//! least `π d / 2`, half a turn of a hairpin of diameter `d`) repels with
//! the energy `V = ½ k (d - r)²` while their closest distance `r` is below
//! `d`. The force on each segment is the exact gradient of `V`, shared
//! between its two points by the closest point's weights (the closest
//! points' parameters are held at their minimizer: the gradient of a
//! minimum over a box is that of the minimand there). The forces of a pair
//! are equal and opposite along one line, so they add no net force and no
//! net moment. Where two segments are parallel their closest points are
//! not unique and the distance has no gradient; the force is then that of
//! one choice of closest points ([`closest_parameters`]), still along
//! the line between them.
//!
//! An end whose point is held ([`SelfContact::walls`]) also stands for what
//! holds it: the surface a tethered end is fixed to, the bead that pulls
//! it. Each is a plane through the end point across the pulling axis, on
//! the side away from the rod, that the other points may not come within
//! `d / 2` of: the energy `½ k (d/2 - h)²` with `h` the point's height
//! above the plane, its force on the point and the opposite force on the
//! end point (the support takes the push). Without the planes a loop can
//! slip over an end, behind it, and the rod loses a turn of writhe that
//! no strand crossing would allow.

use super::Rod;
use glam::DVec3;
use std::f64::consts::PI;

/// The contact repulsion of a rod: diameter and stiffness.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SelfContact {
    /// Contact diameter `d`, cm (0: no contact force).
    pub diameter: f64,
    /// Spring stiffness `k` of one pair of segments, dyn/cm.
    pub stiffness: f64,
    /// The planes at the ends, by the unit normal pointing into the rod's
    /// side (`e` at point 0, `-e` at point `M - 1`, for the pulling axis
    /// `e`); `None`: no plane.
    pub walls: [Option<DVec3>; 2],
}

/// The closest points of segments `p0 p1` and `q0 q1`: their parameters
/// `(s, t)` in `[0, 1]` (the points `p0 + s (p1 - p0)`, `q0 + t (q1 - q0)`).
/// Parallel segments take `s = 0` where the distance is the same along an
/// overlap.
pub fn closest_parameters(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (f64, f64) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e) = (d1.length_squared(), d2.length_squared());
    let (b, c, f) = (d1.dot(d2), d1.dot(r), d2.dot(r));
    if a <= 0.0 || e <= 0.0 {
        // A point: not a segment of a rod whose stretch the loads resist.
        let s = if a > 0.0 {
            (-c / a).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let t = if e > 0.0 {
            (f / e).clamp(0.0, 1.0)
        } else {
            0.0
        };
        return (s, t);
    }
    let denom = a * e - b * b;
    let mut s = if denom > 1e-14 * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

impl SelfContact {
    /// True when strands repel.
    pub fn is_on(&self) -> bool {
        self.diameter > 0.0
    }

    /// The least number of segments between two segments that may touch:
    /// their gap along the rod `(j - i - 1) ds` must reach `π d / 2`.
    pub fn gap(&self, ds: f64) -> usize {
        ((PI * self.diameter / (2.0 * ds)).ceil() as usize).max(1)
    }

    /// Calls `each(i, j, s, t, r, n)` for every pair of segments `i < j`
    /// of the open rod `rod` closer than the diameter: `s`, `t` the closest
    /// points' parameters, `r` their distance and `n` the unit vector from
    /// segment `j`'s point to segment `i`'s.
    fn each_touching(&self, rod: &Rod, mut each: impl FnMut(usize, usize, f64, f64, f64, DVec3)) {
        if !self.is_on() {
            return;
        }
        let x = &rod.positions;
        let segments = x.len().saturating_sub(1);
        let gap = self.gap(rod.spacing);
        let d = self.diameter;
        for i in 0..segments {
            let (p0, p1) = (x[i], x[i + 1]);
            let (pm, pl) = (0.5 * (p0 + p1), (p1 - p0).length());
            for j in (i + 1 + gap)..segments {
                let (q0, q1) = (x[j], x[j + 1]);
                // The closest distance is at least the midpoints' less
                // the half lengths.
                let reach = d + 0.5 * (pl + (q1 - q0).length());
                if (0.5 * (q0 + q1) - pm).length_squared() >= reach * reach {
                    continue;
                }
                let (s, t) = closest_parameters(p0, p1, q0, q1);
                let v = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0));
                let r = v.length();
                if r < d && r > 0.0 {
                    each(i, j, s, t, r, v / r);
                }
            }
        }
    }

    /// Calls `each(end, k, depth, n)` for every point `k` closer than
    /// `d / 2` to the plane at the end point `end` (`depth = d/2 - h > 0`,
    /// `n` the plane's normal). Points within `d` of the end along the rod
    /// are its own and are skipped.
    fn each_against_a_wall(&self, rod: &Rod, mut each: impl FnMut(usize, usize, f64, DVec3)) {
        if !self.is_on() || rod.closed {
            return;
        }
        let x = &rod.positions;
        let m = x.len();
        let skip = ((self.diameter / rod.spacing).ceil() as usize).max(1);
        for (end, normal) in [(0, self.walls[0]), (m - 1, self.walls[1])] {
            let Some(n) = normal else { continue };
            for (k, xk) in x.iter().enumerate() {
                if k.abs_diff(end) < skip {
                    continue;
                }
                let depth = 0.5 * self.diameter - (*xk - x[end]).dot(n);
                if depth > 0.0 {
                    each(end, k, depth, n);
                }
            }
        }
    }

    /// Adds the repulsion of `rod`'s touching strands and of the planes at
    /// its ends to the forces on its points (`force[k]` on point `k`, dyn).
    pub fn add_forces(&self, rod: &Rod, force: &mut [DVec3]) {
        let (d, k) = (self.diameter, self.stiffness);
        self.each_touching(rod, |i, j, s, t, r, n| {
            let f = k * (d - r) * n;
            force[i] += (1.0 - s) * f;
            force[i + 1] += s * f;
            force[j] -= (1.0 - t) * f;
            force[j + 1] -= t * f;
        });
        self.each_against_a_wall(rod, |end, p, depth, n| {
            let f = k * depth * n;
            force[p] += f;
            force[end] -= f;
        });
    }

    /// The repulsion's energy `Σ ½ k (d - r)²` over touching pairs and
    /// `Σ ½ k (d/2 - h)²` over points against the planes, g cm²/s².
    pub fn energy(&self, rod: &Rod) -> f64 {
        let (d, k) = (self.diameter, self.stiffness);
        let mut e = 0.0;
        self.each_touching(rod, |_, _, _, _, r, _| e += 0.5 * k * (d - r) * (d - r));
        self.each_against_a_wall(rod, |_, _, depth, _| e += 0.5 * k * depth * depth);
        e
    }

    /// The number of points pressed against the planes at the ends.
    pub fn points_against_walls(&self, rod: &Rod) -> usize {
        let mut n = 0;
        self.each_against_a_wall(rod, |_, _, _, _| n += 1);
        n
    }

    /// The number of touching pairs of segments.
    pub fn touching_pairs(&self, rod: &Rod) -> usize {
        let mut n = 0;
        self.each_touching(rod, |_, _, _, _, _, _| n += 1);
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rod::initial::perturbed_straight;

    /// A hairpin: two legs `2 rad` apart joined by a half circle, each
    /// point moved by up to `jitter / 2` cm in each direction.
    fn hairpin(points: usize, rad: f64, jitter: f64) -> Rod {
        let mut rod = perturbed_straight(3.0, points, 0.0, DVec3::ZERO);
        let ds = rod.spacing;
        let mut seed = 11;
        for (k, x) in rod.positions.iter_mut().enumerate() {
            let s = k as f64 * ds;
            // Out along z, round the half circle, back.
            let len = 0.5 * (3.0 - PI * rad);
            let mut wobble = || jitter * (crate::testing::lcg(&mut seed) - 0.5);
            let j = DVec3::new(wobble(), wobble(), wobble());
            *x = j + if s < len {
                DVec3::new(-rad, 0.0, s)
            } else if s < len + PI * rad {
                let a = (s - len) / rad;
                DVec3::new(-rad * a.cos(), 0.0, len + rad * a.sin())
            } else {
                DVec3::new(rad, 0.0, len - (s - len - PI * rad))
            };
        }
        rod
    }

    /// `f` is minus the energy's gradient at `rod`, by central differences.
    fn assert_forces_are_minus_the_gradient(contact: &SelfContact, rod: &Rod, f: &[DVec3]) {
        let eps = 1e-7;
        let mut worst: f64 = 0.0;
        let scale = f.iter().map(|f| f.length()).fold(0.0, f64::max);
        for (k, fk) in f.iter().enumerate() {
            for c in 0..3 {
                let (mut p, mut m) = (rod.clone(), rod.clone());
                p.positions[k][c] += eps;
                m.positions[k][c] -= eps;
                let grad = (contact.energy(&p) - contact.energy(&m)) / (2.0 * eps);
                worst = worst.max((fk[c] + grad).abs());
            }
        }
        assert!(worst < 1e-6 * scale, "{worst:e} against {scale:e}");
    }

    /// Brute force: the closest parameters minimize the distance over a
    /// fine grid of the unit square.
    #[test]
    fn closest_parameters_minimize_the_distance() {
        let mut seed = 3;
        let mut r = || {
            DVec3::new(
                crate::testing::lcg(&mut seed) - 0.5,
                crate::testing::lcg(&mut seed) - 0.5,
                crate::testing::lcg(&mut seed) - 0.5,
            )
        };
        for _ in 0..200 {
            let (p0, p1, q0, q1) = (r(), r(), r(), r());
            let (s, t) = closest_parameters(p0, p1, q0, q1);
            let dist = |s: f64, t: f64| ((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))).length();
            let best = dist(s, t);
            let mut brute = f64::INFINITY;
            for a in 0..=200 {
                for b in 0..=200 {
                    brute = brute.min(dist(a as f64 / 200.0, b as f64 / 200.0));
                }
            }
            assert!(best <= brute + 1e-12, "{best} vs {brute}");
        }
        // Parallel segments.
        let (s, t) = closest_parameters(DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Y + DVec3::X);
        assert_eq!((s, t), (0.0, 0.0));
    }

    /// The forces are minus the gradient of the energy, add to no net
    /// force or moment, and vanish for a rod whose strands are apart.
    #[test]
    fn forces_are_minus_the_energy_gradient_and_balance() {
        // Jittered off parallel: the closest points of two parallel
        // segments are not unique, and the distance has no gradient there.
        let rod = hairpin(31, 0.04, 1e-2);
        let contact = SelfContact {
            diameter: 0.1,
            stiffness: 50.0,
            walls: [None; 2],
        };
        assert!(contact.touching_pairs(&rod) > 10);
        let mut f = vec![DVec3::ZERO; rod.n_points()];
        contact.add_forces(&rod, &mut f);
        let net: DVec3 = f.iter().sum();
        let moment: DVec3 = rod.positions.iter().zip(&f).map(|(x, f)| x.cross(*f)).sum();
        assert!(
            net.length() < 1e-12 && moment.length() < 1e-12,
            "{net} {moment}"
        );
        assert_forces_are_minus_the_gradient(&contact, &rod, &f);
        let apart = perturbed_straight(3.0, 31, 0.0, DVec3::ZERO);
        assert_eq!(contact.touching_pairs(&apart), 0);
        assert_eq!(contact.energy(&apart), 0.0);
        // Neighbours along the rod never touch, however tight the bend.
        let off = SelfContact::default();
        assert!(!off.is_on() && off.energy(&rod) == 0.0);
    }

    /// A smooth bend of diameter `D >= d` never touches itself (the gap
    /// along the rod covers the part of the bend closer than `d`: the chord
    /// `D sin(s / D)` is at least `d` for `s <= π d / 2`); legs pressed
    /// closer than `d` do.
    #[test]
    fn a_hairpin_touches_only_when_its_legs_are_closer_than_the_diameter() {
        let d = 0.1;
        let contact = SelfContact {
            diameter: d,
            stiffness: 1.0,
            walls: [None; 2],
        };
        let wide = hairpin(301, 0.5 * 1.02 * d, 0.0);
        assert_eq!(contact.touching_pairs(&wide), 0);
        let narrow = hairpin(301, 0.5 * 0.9 * d, 0.0);
        assert!(contact.touching_pairs(&narrow) > 100);
    }

    /// The planes at the ends: a point pushed behind one is pushed back
    /// along its normal, the end point takes the opposite push, the forces
    /// are minus the gradient of the energy, and a straight rod is clear
    /// of both planes.
    #[test]
    fn the_planes_at_the_ends_push_back_and_their_forces_are_the_gradient() {
        let straight = perturbed_straight(3.0, 31, 0.0, DVec3::ZERO);
        let e = (straight.positions[30] - straight.positions[0]).normalize();
        let contact = SelfContact {
            diameter: 0.1,
            stiffness: 50.0,
            walls: [Some(e), Some(-e)],
        };
        assert_eq!(contact.points_against_walls(&straight), 0);
        assert_eq!(contact.energy(&straight), 0.0);
        // Fold points 20.. back past the start, off the axis.
        let mut rod = straight.clone();
        let mut seed = 5;
        for k in 20..31 {
            let j = 1e-2 * (crate::testing::lcg(&mut seed) - 0.5);
            rod.positions[k] = straight.positions[0] + DVec3::new(0.3, j, -0.02 * (k - 19) as f64);
        }
        assert!(contact.points_against_walls(&rod) >= 10);
        let mut f = vec![DVec3::ZERO; rod.n_points()];
        contact.add_forces(&rod, &mut f);
        assert!(
            f[25].dot(e) > 0.0 && f[0].dot(e) < 0.0,
            "{} {}",
            f[25],
            f[0]
        );
        let net: DVec3 = f.iter().sum();
        assert!(net.length() < 1e-12, "{net}");
        assert_forces_are_minus_the_gradient(&contact, &rod, &f);
    }
}

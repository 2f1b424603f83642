//! Derived quantities of a rod state (docs/method.md §7); pure functions.

pub mod ends;
pub mod helix;
pub mod motion;
pub mod ring;
pub mod shape;

use crate::rod::{Rod, RodLoads};
pub use ends::{end_diagnostics, EndDiagnostics};
use glam::DVec3;
pub use helix::{fit_helix, HelixFit};
pub use motion::{rigid_motion, RigidMotion};
pub use ring::{ring_shape, RingShape};
pub use shape::{
    classify, contact_sites, contact_sites_closed, count_sites, describe_shape, mean_curvature,
    rod_contact_sites, shape_report, site_labels, ContactSite, Shape, ShapeReport,
};
use std::f64::consts::PI;

/// Twist `Tw = (1/2π) Σ Ω3 ds` over the segments (the closing one
/// included for a closed rod), in turns (docs/method.md §7).
pub fn twist(loads: &RodLoads, spacing: f64) -> f64 {
    loads.strains.iter().map(|o| o.z).sum::<f64>() * spacing / (2.0 * PI)
}

/// Writhe of the open centerline, the Gauss double integral
/// `Wr = (1/4π) ∬ (t(s) × t(s'))·(r(s) - r(s')) / |r(s) - r(s')|³ ds ds'`
/// over the polygon of the points, each pair of non-adjacent segments
/// integrated exactly as the signed solid angle it subtends (Klenin &
/// Langowski, Biopolymers 54, 2000). A midpoint rule would blow up like
/// 1/d² where two strands of a loop pass at a distance d below the segment
/// length; the solid angle stays within ±2π. Adjacent segments contribute
/// nothing (they are coplanar). O(M²).
pub fn writhe(positions: &[DVec3]) -> f64 {
    let s = positions.len().saturating_sub(1);
    let mut total = 0.0;
    for i in 0..s {
        for j in (i + 2)..s {
            total += segment_solid_angle(
                positions[i],
                positions[i + 1],
                positions[j],
                positions[j + 1],
            );
        }
    }
    // Each unordered pair counted once; the double integral counts it twice.
    2.0 * total / (4.0 * PI)
}

/// Writhe of the closed polygon `X_0 → X_1 → … → X_{M-1} → X_0`: the Gauss
/// double integral of [`writhe`] over the `M` segments, the closing one
/// included, each pair of segments that share no point counted exactly as
/// its signed solid angle. With [`twist`] it gives the linking number
/// `Lk = Tw + Wr` (Călugăreanu-White), an invariant of a closed rod that
/// does not pass through itself.
pub fn writhe_closed(positions: &[DVec3]) -> f64 {
    let m = positions.len();
    if m < 4 {
        return 0.0;
    }
    let p = |k: usize| positions[k % m];
    let mut total = 0.0;
    for i in 0..m {
        // Segment m-1 shares point 0 with segment 0.
        let last = if i == 0 { m - 1 } else { m };
        for j in (i + 2)..last {
            total += segment_solid_angle(p(i), p(i + 1), p(j), p(j + 1));
        }
    }
    2.0 * total / (4.0 * PI)
}

/// Writhe of `rod`: [`writhe_closed`] for a closed rod, else [`writhe`].
pub fn rod_writhe(rod: &Rod) -> f64 {
    if rod.closed {
        writhe_closed(&rod.positions)
    } else {
        writhe(&rod.positions)
    }
}

/// Signed solid angle subtended by segment `p3 → p4` as seen along segment
/// `p1 → p2`, i.e. `∫∫ (t1 × t2)·(r1 - r2)/|r1 - r2|³` over both segments.
fn segment_solid_angle(p1: DVec3, p2: DVec3, p3: DVec3, p4: DVec3) -> f64 {
    let (r13, r14, r23, r24) = (p3 - p1, p4 - p1, p3 - p2, p4 - p2);
    let unit = |v: DVec3| {
        let l = v.length();
        if l > 0.0 {
            Some(v / l)
        } else {
            None
        }
    };
    let (Some(n1), Some(n2), Some(n3), Some(n4)) = (
        unit(r13.cross(r14)),
        unit(r14.cross(r24)),
        unit(r24.cross(r23)),
        unit(r23.cross(r13)),
    ) else {
        // Coplanar or touching segments: zero solid angle.
        return 0.0;
    };
    let a = |x: f64| x.clamp(-1.0, 1.0).asin();
    let omega = a(n1.dot(n2)) + a(n2.dot(n3)) + a(n3.dot(n4)) + a(n4.dot(n1));
    // The sign of the Gauss integrand (t1 × t2)·(r1 - r2) for these segments.
    omega * (p4 - p3).cross(p2 - p1).dot(r13).signum()
}

/// Largest bending curvature `sqrt(Ω1² + Ω2²)` over the segments, 1/cm.
pub fn max_curvature(loads: &RodLoads) -> f64 {
    loads
        .strains
        .iter()
        .map(|o| (o.x * o.x + o.y * o.y).sqrt())
        .fold(0.0, f64::max)
}

/// `max | |X'| - 1 |` over the segments.
pub fn stretch_error(loads: &RodLoads) -> f64 {
    loads
        .tangents
        .iter()
        .map(|t| (t.length() - 1.0).abs())
        .fold(0.0, f64::max)
}

/// `max (1 - D3·X'/|X'|)` over the segments, with the midpoint `D3`.
pub fn tangent_misalignment(loads: &RodLoads) -> f64 {
    loads
        .tangents
        .iter()
        .zip(&loads.mid_triads)
        .map(|(t, d)| 1.0 - d.z_axis.dot(*t) / t.length().max(f64::MIN_POSITIVE))
        .fold(0.0, f64::max)
}

/// Scalar diagnostics of one state; `None` where a stream did not ask for it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Twist in turns.
    pub twist: f64,
    /// Excess twist `Tw - τL/2π`, turns.
    pub excess_twist: f64,
    /// Writhe (computed only when asked for).
    pub writhe: Option<f64>,
    /// Linking number `Lk = Tw + Wr` of a closed rod (when the writhe is
    /// computed; `None` for an open rod, whose `Tw + Wr` is no invariant).
    pub linking: Option<f64>,
    /// Number of self-contact sites (computed only when asked for).
    pub contact_sites: Option<usize>,
    /// `max |DᵀD - I|`.
    pub orthonormality_error: f64,
    /// `max | |X'| - 1 |`.
    pub stretch_error: f64,
    /// `max (1 - D3·X'/|X'|)`.
    pub tangent_misalignment: f64,
    /// Largest curvature, 1/cm.
    pub max_curvature: f64,
    /// What the ends of a held or loaded open rod do (`None` for a free
    /// rod).
    pub ends: Option<EndDiagnostics>,
}

/// Evaluates the diagnostics; the O(M²) ones only when `expensive` is set.
pub fn diagnostics(
    rod: &Rod,
    loads: &RodLoads,
    intrinsic_twist: f64,
    kernel_width: f64,
    expensive: bool,
) -> Diagnostics {
    let tw = twist(loads, rod.spacing);
    let wr = expensive.then(|| rod_writhe(rod));
    Diagnostics {
        twist: tw,
        excess_twist: tw - intrinsic_twist * rod.length() / (2.0 * PI),
        writhe: wr,
        linking: wr.filter(|_| rod.closed).map(|w| tw + w),
        contact_sites: expensive.then(|| rod_contact_sites(rod, kernel_width).len()),
        orthonormality_error: rod.orthonormality_error(),
        stretch_error: stretch_error(loads),
        tangent_misalignment: tangent_misalignment(loads),
        max_curvature: max_curvature(loads),
        ends: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writhe_of_a_planar_curve_is_zero_and_of_a_helix_matches_the_closed_form_sign() {
        let planar: Vec<DVec3> = (0..50)
            .map(|k| DVec3::new((k as f64 * 0.1).cos(), (k as f64 * 0.1).sin(), 0.0))
            .collect();
        assert!(writhe(&planar).abs() < 1e-12);
        let helix = |hand: f64| -> Vec<DVec3> {
            (0..400)
                .map(|k| {
                    let t = k as f64 * 0.05;
                    DVec3::new(t.cos(), hand * t.sin(), 0.3 * t)
                })
                .collect()
        };
        let right = writhe(&helix(1.0));
        let left = writhe(&helix(-1.0));
        assert!(right > 0.5, "{right}");
        assert!((right + left).abs() < 1e-9);
        // Well-separated strands: the exact segment integral agrees with the
        // midpoint rule.
        let mid = midpoint_writhe(&helix(1.0));
        assert!((right - mid).abs() < 1e-2 * mid.abs(), "{right} vs {mid}");
    }

    /// The Gauss integral by the midpoint rule over segment pairs.
    fn midpoint_writhe(p: &[DVec3]) -> f64 {
        let mut total = 0.0;
        for i in 0..p.len() - 1 {
            for j in 0..p.len() - 1 {
                let d = 0.5 * (p[i] + p[i + 1]) - 0.5 * (p[j] + p[j + 1]);
                if i != j {
                    total += (p[i + 1] - p[i]).cross(p[j + 1] - p[j]).dot(d) / d.length().powi(3);
                }
            }
        }
        total / (4.0 * PI)
    }

    #[test]
    fn writhe_stays_bounded_where_two_strands_nearly_touch() {
        // A planar loop lifted so that the strands cross 1e-4 cm apart: the
        // writhe is that of one crossing (|Wr| < 1), however close they pass.
        let loop_curve = |gap: f64| -> Vec<DVec3> {
            (0..=300)
                .map(|k| {
                    let t = -3.0 + 6.0 * k as f64 / 300.0;
                    // x = t² - 1 crosses itself at t = ±1 (where y = 0).
                    let lift = gap * (t / 1.0).tanh();
                    DVec3::new(t * t - 1.0, t * t * t - t, lift)
                })
                .collect()
        };
        let near = writhe(&loop_curve(1e-4));
        let far = writhe(&loop_curve(1e-2));
        assert!(near.abs() < 1.0 && near.abs() > 0.1, "{near}");
        assert!((near - far).abs() < 0.05, "{near} vs {far}");
    }

    /// A (2,3) torus knot: non-planar, closed, strands well apart.
    fn trefoil(n: usize, start: usize) -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let t = std::f64::consts::TAU * ((k + start) % n) as f64 / n as f64;
                let r = 2.0 + 0.8 * (3.0 * t).cos();
                DVec3::new(
                    r * (2.0 * t).cos(),
                    r * (2.0 * t).sin(),
                    0.8 * (3.0 * t).sin(),
                )
            })
            .collect()
    }

    #[test]
    fn closed_writhe_includes_the_closing_segment() {
        let circle: Vec<DVec3> = (0..60)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 60.0;
                DVec3::new(t.cos(), t.sin(), 0.0)
            })
            .collect();
        assert!(writhe_closed(&circle).abs() < 1e-12);
        let w = writhe_closed(&trefoil(400, 0));
        // Where the curve starts does not matter for a closed curve (the
        // closing segment is an ordinary one) ...
        for start in [1, 137, 399] {
            let ws = writhe_closed(&trefoil(400, start));
            assert!((ws - w).abs() < 1e-9, "{ws} vs {w}");
        }
        // ... the mirror image has the opposite writhe ...
        let mirror: Vec<DVec3> = trefoil(400, 0)
            .iter()
            .map(|p| DVec3::new(p.x, p.y, -p.z))
            .collect();
        assert!((writhe_closed(&mirror) + w).abs() < 1e-9);
        // ... and the exact segment integral agrees with the midpoint rule
        // over the closed polygon.
        let p = trefoil(400, 0);
        let mut closed = p.clone();
        closed.push(p[0]);
        let mid = midpoint_writhe(&closed);
        assert!(w.abs() > 1.0, "{w}");
        assert!((w - mid).abs() < 2e-2 * w.abs(), "{w} vs {mid}");
    }

    #[test]
    fn closed_contacts_use_the_periodic_arc_distance() {
        let ring: Vec<DVec3> = (0..100)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 100.0;
                2.5 * DVec3::new(t.cos(), t.sin(), 0.0)
            })
            .collect();
        let ds = std::f64::consts::TAU * 2.5 / 100.0;
        // Open: the two ends touch, one contact site; closed: neighbours.
        assert_eq!(contact_sites(&ring, ds, 0.3125).len(), 1);
        assert!(contact_sites_closed(&ring, ds, 0.3125).is_empty());
    }
}

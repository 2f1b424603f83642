//! What the viewers draw beyond the state itself, the same in Rerun and in
//! Foxglove: the triads shown at first (a sample, at a readable length),
//! the self-contact sites, the centerline coloured by a field, and the
//! colours of all of them. `ibrod render` uses the same colours.

use crate::diagnostics::{rod_contact_sites, ContactSite};
use crate::rod::Rod;
use glam::DVec3;

/// Colours of the directors D1, D2, D3 (red, green, blue) in every
/// picture and viewer: Rerun's arrows, Foxglove's lines and arrows,
/// `ibrod render`'s triads.
pub const TRIAD_COLORS: [[u8; 3]; 3] = [[230, 40, 40], [40, 200, 40], [50, 90, 240]];

/// Colour of the contact-site marks in every picture and viewer.
pub const CONTACT_COLOR: [u8; 3] = [200, 30, 160];

/// About this many sampled triads are shown along the rod.
pub const SAMPLE_COUNT: usize = 24;

/// The sampled triads stand at every this many points of a rod of
/// `points` points (from point 0).
pub fn sample_every(points: usize) -> usize {
    (points / SAMPLE_COUNT).max(1)
}

/// The indices of the sampled triads of a rod of `points` points.
pub fn sample_points(points: usize) -> impl Iterator<Item = usize> {
    (0..points).step_by(sample_every(points))
}

/// Length of the sampled triads' arrows, cm: three kernel widths `c` (the
/// drawn tube's radius), as `ibrod render` draws them.
pub fn sample_length(kernel_width: f64) -> f64 {
    3.0 * kernel_width
}

/// Radius of the sampled triads' arrows, cm: a twentieth of their length.
pub fn sample_radius(kernel_width: f64) -> f64 {
    sample_length(kernel_width) / 20.0
}

/// Radius of a contact-site mark, cm: one kernel width, the distance below
/// which two points of a site lie is two.
pub fn contact_radius(kernel_width: f64) -> f64 {
    kernel_width
}

/// The self-contact sites of `rod` (those its summary reports), for the
/// viewers' marks.
pub fn contact_sites(rod: &Rod, kernel_width: f64) -> Vec<ContactSite> {
    rod_contact_sites(rod, kernel_width)
}

/// Where a contact site is marked: midway between its two points.
pub fn contact_point(rod: &Rod, site: &ContactSite) -> DVec3 {
    0.5 * (rod.positions[site.first] + rod.positions[site.second])
}

/// A contact site's label, `points 31-68`.
pub fn contact_label(site: &ContactSite) -> String {
    format!("points {}-{}", site.first, site.second)
}

/// The fields the viewers can colour the centerline by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineField {
    /// The twist density `Ω₃`, 1/cm.
    TwistDensity,
    /// The curvature `√(Ω₁² + Ω₂²)`, 1/cm.
    Curvature,
}

impl LineField {
    /// Both fields.
    pub const ALL: [LineField; 2] = [LineField::TwistDensity, LineField::Curvature];

    /// The field's value on a segment of strains `omega`.
    pub fn of(self, omega: DVec3) -> f64 {
        match self {
            LineField::TwistDensity => omega.z,
            LineField::Curvature => omega.x.hypot(omega.y),
        }
    }
}

/// The field at point `k` of a rod of `points` points (`closed` or not)
/// with segment strains `strains`: the mean over the segments that meet
/// there (an open rod's end point has one).
pub fn point_value(
    field: LineField,
    strains: &[DVec3],
    points: usize,
    closed: bool,
    k: usize,
) -> f64 {
    let before = match k {
        0 if closed => strains.len().checked_sub(1),
        0 => None,
        k => Some(k - 1),
    };
    let at = (k < strains.len() && k < points).then_some(k);
    let (sum, n) = [before, at]
        .into_iter()
        .flatten()
        .fold((0.0, 0usize), |(s, n), j| (s + field.of(strains[j]), n + 1));
    sum / n.max(1) as f64
}

/// The colour scales of the coloured centerlines, fixed for a run so that
/// a colour means the same value in every frame, 1/cm: the twist density
/// from `Ω̄₃ − 1/2c` to `Ω̄₃ + 1/2c` (`Ω̄₃` the mean twist density of the
/// first drawn state, the rod's own twist when it starts relaxed), the
/// curvature from 0 to `1/c` (a bend as tight as the tube is thick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorScales {
    /// Twist density range, 1/cm.
    pub twist: (f64, f64),
    /// Curvature range, 1/cm.
    pub curvature: (f64, f64),
}

impl ColorScales {
    /// The scales of a run whose first drawn state has segment strains
    /// `strains`, with kernel width `kernel_width` (cm).
    pub fn new(strains: &[DVec3], kernel_width: f64) -> Self {
        let n = strains.len().max(1) as f64;
        let mean = strains.iter().map(|o| o.z).sum::<f64>() / n;
        let inv_c = 1.0 / kernel_width.max(1e-9);
        ColorScales {
            twist: (mean - 0.5 * inv_c, mean + 0.5 * inv_c),
            curvature: (0.0, inv_c),
        }
    }

    /// The range of `field`.
    pub fn range(&self, field: LineField) -> (f64, f64) {
        match field {
            LineField::TwistDensity => self.twist,
            LineField::Curvature => self.curvature,
        }
    }

    /// The colour of `value` of `field` on its scale.
    pub fn color(&self, field: LineField, value: f64) -> [u8; 3] {
        let (lo, hi) = self.range(field);
        colormap((value - lo) / (hi - lo))
    }
}

/// Anchors of the colour scale: viridis (van der Walt & Smith), whose
/// lightness rises monotonically from the low end (dark violet) to the
/// high end (yellow), so the order of the values reads in grey too.
const VIRIDIS: [[f64; 3]; 9] = [
    [68.0, 1.0, 84.0],
    [71.0, 44.0, 122.0],
    [59.0, 81.0, 139.0],
    [44.0, 113.0, 142.0],
    [33.0, 144.0, 141.0],
    [39.0, 173.0, 129.0],
    [92.0, 200.0, 99.0],
    [170.0, 220.0, 50.0],
    [253.0, 231.0, 37.0],
];

/// The colour of `t` in `[0, 1]` on the scale (clamped; NaN maps to 0).
pub fn colormap(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|c| (a[c] + f * (b[c] - a[c])).round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_scales_and_the_colour_map() {
        assert_eq!(sample_every(120), 5);
        assert_eq!(sample_points(120).count(), 24);
        assert_eq!(sample_points(10).count(), 10);
        let s = ColorScales::new(&[DVec3::new(0.0, 0.0, 4.0); 3], 0.25);
        assert_eq!(s.twist, (2.0, 6.0));
        assert_eq!(s.curvature, (0.0, 4.0));
        assert_eq!(s.color(LineField::TwistDensity, 2.0), colormap(0.0));
        assert_eq!(s.color(LineField::Curvature, 9.0), colormap(1.0));
        assert_eq!(LineField::Curvature.of(DVec3::new(3.0, 4.0, 9.0)), 5.0);
        let strains = [1.0, 2.0, 4.0].map(|z| DVec3::new(0.0, 0.0, z));
        let open: Vec<f64> = (0..4)
            .map(|k| point_value(LineField::TwistDensity, &strains, 4, false, k))
            .collect();
        assert_eq!(open, [1.0, 1.5, 3.0, 4.0]);
        let closed: Vec<f64> = (0..3)
            .map(|k| point_value(LineField::TwistDensity, &strains, 3, true, k))
            .collect();
        assert_eq!(closed, [2.5, 1.5, 3.0]);
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;
        let mut last = -1.0;
        for i in 0..=50 {
            let l = lum(colormap(i as f64 / 50.0));
            assert!(l > last, "lightness falls at {i}");
            last = l;
        }
        assert_eq!(colormap(f64::NAN), colormap(0.0));
    }
}

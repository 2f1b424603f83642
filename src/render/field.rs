//! Fields along the rod that a picture can colour the tube by
//! (`render --color-by`), and the colour scale they are drawn in.
//!
//! Each field is defined per segment `k → k+1` (where the rod's strains
//! live) and carried to the points as the mean of the segments that meet
//! there:
//! - twist density `Ω₃` (1/cm), the third strain;
//! - curvature `√(Ω₁² + Ω₂²)` (1/cm);
//! - the shear–stretch strain `|X′ − D³|` (dimensionless), with
//!   `X′ = (X_{k+1} − X_k)/ds` and `D³` of the segment's midpoint triad
//!   (the rotation halfway from `D_k` to `D_{k+1}`): the length of the
//!   vector `(D¹·X′, D²·X′, D³·X′ − 1)` whose squares the shear and stretch
//!   energies weigh, zero for an inextensible, unsheared rod.

use super::image::Rgb;
use crate::record::schema::GeometryFrame;
use glam::{DQuat, DVec3};
use std::fmt;
use std::str::FromStr;

/// What the tube is coloured by.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColorBy {
    /// One colour ([`super::RenderStyle::tube_color`]).
    #[default]
    None,
    /// Twist density `Ω₃`, 1/cm.
    Twist,
    /// Curvature `√(Ω₁² + Ω₂²)`, 1/cm.
    Curvature,
    /// Shear–stretch strain `|X′ − D³|`, dimensionless.
    Strain,
}

impl ColorBy {
    /// The names accepted by [`FromStr`].
    pub const NAMES: [&'static str; 4] = ["twist", "curvature", "strain", "none"];

    /// The colour bar's title, e.g. `twist density Ω₃`.
    pub fn title(self) -> &'static str {
        match self {
            ColorBy::None => "",
            ColorBy::Twist => "twist density Ω₃",
            ColorBy::Curvature => "curvature √(Ω₁² + Ω₂²)",
            ColorBy::Strain => "strain |X′ − D³|",
        }
    }

    /// The field's unit as the colour bar writes it.
    pub fn unit(self) -> &'static str {
        match self {
            ColorBy::None => "",
            ColorBy::Twist | ColorBy::Curvature => "1/cm",
            ColorBy::Strain => "dimensionless",
        }
    }
}

impl fmt::Display for ColorBy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ColorBy::None => "none",
            ColorBy::Twist => "twist",
            ColorBy::Curvature => "curvature",
            ColorBy::Strain => "strain",
        })
    }
}

impl FromStr for ColorBy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "none" => Ok(ColorBy::None),
            "twist" => Ok(ColorBy::Twist),
            "curvature" => Ok(ColorBy::Curvature),
            "strain" => Ok(ColorBy::Strain),
            _ => Err(format!(
                "unknown field `{s}`; expected one of twist, curvature, strain, none"
            )),
        }
    }
}

/// The field `by` on each segment of `frame` (rest spacing `spacing`, cm),
/// or `None` when the frame lacks what it needs (strains for twist and
/// curvature, triads for the strain) or `by` is [`ColorBy::None`].
pub fn segment_values(frame: &GeometryFrame, by: ColorBy, spacing: f64) -> Option<Vec<f64>> {
    let segments = frame.positions.len().saturating_sub(1);
    match by {
        ColorBy::None => None,
        ColorBy::Twist | ColorBy::Curvature => {
            if frame.strains.len() < segments || segments == 0 {
                return None;
            }
            Some(
                frame.strains[..segments]
                    .iter()
                    .map(|o| match by {
                        ColorBy::Twist => o.z,
                        _ => o.x.hypot(o.y),
                    })
                    .collect(),
            )
        }
        ColorBy::Strain => {
            if frame.triads.len() != frame.positions.len()
                || segments == 0
                || !spacing.is_finite()
                || spacing <= 0.0
            {
                return None;
            }
            Some(
                (0..segments)
                    .map(|k| {
                        let x = (frame.positions[k + 1] - frame.positions[k]) / spacing;
                        let (a, b) = (frame.triads[k], frame.triads[k + 1]);
                        let q = DQuat::from_mat3(&a)
                            .normalize()
                            .slerp(DQuat::from_mat3(&b).normalize(), 0.5);
                        (x - q * DVec3::Z).length()
                    })
                    .collect(),
            )
        }
    }
}

/// [`segment_values`] carried to the points: each point takes the mean of
/// the segments that meet there (an end point its one segment).
pub fn point_values(frame: &GeometryFrame, by: ColorBy, spacing: f64) -> Option<Vec<f64>> {
    let seg = segment_values(frame, by, spacing)?;
    let m = frame.positions.len();
    Some(
        (0..m)
            .map(|k| match (k.checked_sub(1).map(|j| seg[j]), seg.get(k)) {
                (Some(a), Some(b)) => 0.5 * (a + b),
                (Some(a), None) => a,
                (None, Some(b)) => *b,
                (None, None) => 0.0,
            })
            .collect(),
    )
}

/// The smallest and largest finite value, widened to a span of at least
/// `1e-9` of their size (or `1e-12`) so that a uniform field still maps.
pub fn value_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) =
        values
            .into_iter()
            .filter(|v| v.is_finite())
            .fold(None, |acc: Option<(f64, f64)>, v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })?;
    let min_span = (1e-9 * lo.abs().max(hi.abs())).max(1e-12);
    if hi - lo < min_span {
        let mid = 0.5 * (lo + hi);
        Some((mid - 0.5 * min_span, mid + 0.5 * min_span))
    } else {
        Some((lo, hi))
    }
}

/// The colour of `t` in `[0, 1]` on the scale every picture and viewer
/// uses (viridis: its lightness rises monotonically from the low end, dark
/// violet, to the high end, yellow); clamped, NaN maps to 0.
pub fn colormap(t: f64) -> Rgb {
    crate::record::drawing::colormap(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    fn twisted(rates: &[f64], ds: f64) -> GeometryFrame {
        // A straight rod along z whose D1 turns by rates[k] ds over segment k.
        let mut angle = 0.0;
        let mut triads = vec![DMat3::from_rotation_z(0.0)];
        for r in rates {
            angle += r * ds;
            triads.push(DMat3::from_rotation_z(angle));
        }
        GeometryFrame {
            step: 0,
            time: 0.0,
            positions: (0..=rates.len())
                .map(|k| DVec3::new(0.0, 0.0, k as f64 * ds))
                .collect(),
            triads,
            strains: rates.iter().map(|r| DVec3::new(0.0, 0.0, *r)).collect(),
        }
    }

    #[test]
    fn fields_per_segment_and_per_point() {
        let f = twisted(&[1.0, 2.0, 4.0], 0.1);
        assert_eq!(
            segment_values(&f, ColorBy::Twist, 0.1),
            Some(vec![1.0, 2.0, 4.0])
        );
        assert_eq!(
            point_values(&f, ColorBy::Twist, 0.1),
            Some(vec![1.0, 1.5, 3.0, 4.0])
        );
        assert_eq!(
            segment_values(&f, ColorBy::Curvature, 0.1),
            Some(vec![0.0; 3])
        );
        // A straight, unstretched, unsheared rod has no strain; stretched
        // by 2 % it has 0.02 on every segment.
        let s = segment_values(&f, ColorBy::Strain, 0.1).expect("triads");
        assert!(s.iter().all(|v| v.abs() < 1e-12), "{s:?}");
        let s = segment_values(&f, ColorBy::Strain, 0.1 / 1.02).expect("triads");
        assert!(s.iter().all(|v| (v - 0.02).abs() < 1e-12), "{s:?}");
        assert_eq!(segment_values(&f, ColorBy::None, 0.1), None);
        let mut bare = f.clone();
        bare.strains.clear();
        assert_eq!(segment_values(&bare, ColorBy::Twist, 0.1), None);
    }

    #[test]
    fn sheared_segment_strain_is_the_angle_to_first_order() {
        // D3 tilted by a small angle from the segment: |X' - D3| = 2 sin(a/2).
        let a = 0.01;
        let tilt = DMat3::from_rotation_x(a);
        let f = GeometryFrame {
            step: 0,
            time: 0.0,
            positions: vec![DVec3::ZERO, DVec3::new(0.0, 0.0, 0.1)],
            triads: vec![tilt, tilt],
            strains: vec![],
        };
        let s = segment_values(&f, ColorBy::Strain, 0.1).expect("triads")[0];
        assert!((s - 2.0 * (0.5 * a).sin()).abs() < 1e-12, "{s}");
    }

    #[test]
    fn ranges_widen_and_names_parse() {
        assert_eq!(value_range([3.0, f64::NAN, -1.0, 2.0]), Some((-1.0, 3.0)));
        let (lo, hi) = value_range([5.0, 5.0]).expect("finite");
        assert!(lo < 5.0 && hi > 5.0);
        assert_eq!(value_range([f64::NAN]), None);
        assert_eq!("Curvature".parse::<ColorBy>(), Ok(ColorBy::Curvature));
        assert!("color".parse::<ColorBy>().is_err());
    }
}

//! View presets and the orthographic camera that frames the rod.

use glam::DVec3;
use std::fmt;
use std::str::FromStr;

/// A named viewing direction; azimuth and elevation can override it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ViewPreset {
    /// Looking along +y: x to the right, z up (azimuth −90°, elevation 0°).
    Side,
    /// Looking down −z: x to the right, y up (azimuth −90°, elevation 90°).
    Top,
    /// Isometric-like, from the (+x, −y, +z) octant, z up
    /// (azimuth −45°, elevation 35.26°).
    #[default]
    Iso,
}

impl ViewPreset {
    /// The names accepted by [`FromStr`].
    pub const NAMES: [&'static str; 3] = ["side", "top", "iso"];

    /// The preset's (azimuth, elevation) in degrees.
    pub fn angles_deg(self) -> (f64, f64) {
        match self {
            ViewPreset::Side => (-90.0, 0.0),
            ViewPreset::Top => (-90.0, 90.0),
            ViewPreset::Iso => (-45.0, (1.0f64 / 2.0f64.sqrt()).atan().to_degrees()),
        }
    }
}

impl fmt::Display for ViewPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ViewPreset::Side => "side",
            ViewPreset::Top => "top",
            ViewPreset::Iso => "iso",
        })
    }
}

impl FromStr for ViewPreset {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "side" => Ok(ViewPreset::Side),
            "top" => Ok(ViewPreset::Top),
            "iso" => Ok(ViewPreset::Iso),
            _ => Err(format!(
                "unknown view `{s}`; expected one of side, top, iso"
            )),
        }
    }
}

/// Where the camera looks from and how large the picture is.
///
/// The camera sits in the direction
/// `(cos e cos a, cos e sin a, sin e)` from the target (azimuth `a` about +z
/// from +x, elevation `e` above the xy-plane), screen-right is
/// `(−sin a, cos a, 0)`; `azimuth_deg` / `elevation_deg` override the
/// preset's angles when set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Base direction.
    pub preset: ViewPreset,
    /// Azimuth in degrees, overriding the preset's.
    pub azimuth_deg: Option<f64>,
    /// Elevation in degrees, overriding the preset's (clamped to ±90°).
    pub elevation_deg: Option<f64>,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
}

impl Default for View {
    fn default() -> Self {
        View {
            preset: ViewPreset::Iso,
            azimuth_deg: None,
            elevation_deg: None,
            width: 800,
            height: 600,
        }
    }
}

impl View {
    /// The effective (azimuth, elevation) in degrees.
    pub fn angles_deg(&self) -> (f64, f64) {
        let (a, e) = self.preset.angles_deg();
        (
            self.azimuth_deg.unwrap_or(a),
            self.elevation_deg.unwrap_or(e).clamp(-90.0, 90.0),
        )
    }
}

/// An orthographic camera: world points map to continuous pixel coordinates
/// (`x` right, `y` down, pixel `(i, j)` covering `[i, i+1) × [j, j+1)`) and a
/// depth that grows toward the viewer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World point at the image centre.
    pub target: DVec3,
    /// Unit world vector pointing screen-right.
    pub right: DVec3,
    /// Unit world vector pointing screen-up.
    pub up: DVec3,
    /// Unit world vector from the scene toward the viewer.
    pub toward: DVec3,
    /// Pixels per cm.
    pub scale: f64,
    /// Pixel position `(x, y)` of `target`.
    pub center_px: (f64, f64),
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
}

/// Fraction of the half-size of the image the bounding sphere fills.
const FILL: f64 = 0.9;

impl Camera {
    /// A camera looking at `target` from `view`'s direction with `scale`
    /// pixels per cm, `target` at the image centre.
    pub fn new(view: &View, target: DVec3, scale: f64) -> Self {
        let (a, e) = view.angles_deg();
        let (a, e) = (a.to_radians(), e.to_radians());
        let toward = DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
        let right = DVec3::new(-a.sin(), a.cos(), 0.0);
        let up = toward.cross(right).normalize();
        let (width, height) = (view.width.max(1), view.height.max(1));
        let center_px = (0.5 * width as f64, 0.5 * height as f64);
        Camera {
            target,
            right,
            up,
            toward,
            scale,
            center_px,
            width,
            height,
        }
    }

    /// A camera that frames the bounding sphere of `points` (centre of
    /// their bounding box, radius = farthest point plus `pad` cm). With no
    /// points it frames a unit sphere at the origin.
    pub fn fit(points: impl IntoIterator<Item = DVec3>, pad: f64, view: &View) -> Self {
        Camera::fit_below(points, pad, view, 0)
    }

    /// Like [`Camera::fit`], but frames the sphere in the part of the image
    /// below the top `top_px` rows (kept for a caption; at most 40 % of the
    /// height is given up).
    pub fn fit_below(
        points: impl IntoIterator<Item = DVec3>,
        pad: f64,
        view: &View,
        top_px: u32,
    ) -> Self {
        Camera::fit_in(points, pad, view, top_px, 0)
    }

    /// Like [`Camera::fit_below`], and also leaving the rightmost
    /// `right_px` columns free (for a colour scale; at most 40 % of the
    /// width is given up).
    pub fn fit_in(
        points: impl IntoIterator<Item = DVec3>,
        pad: f64,
        view: &View,
        top_px: u32,
        right_px: u32,
    ) -> Self {
        let pts: Vec<DVec3> = points.into_iter().filter(|p| p.is_finite()).collect();
        let (centre, radius) = bounding_sphere(&pts);
        let radius = (radius + pad.max(0.0)).max(1e-6);
        let (w, h) = (view.width.max(1) as f64, view.height.max(1) as f64);
        let top = (top_px as f64).min(0.4 * h);
        let right = (right_px as f64).min(0.4 * w);
        let half = 0.5 * (w - right).min(h - top);
        let mut cam = Camera::new(view, centre, FILL * half / radius);
        cam.center_px = (0.5 * (w - right), 0.5 * (top + h));
        cam
    }

    /// Continuous pixel coordinates `(x, y)` of a world point.
    pub fn project(&self, p: DVec3) -> (f64, f64) {
        let d = p - self.target;
        (
            self.center_px.0 + self.scale * d.dot(self.right),
            self.center_px.1 - self.scale * d.dot(self.up),
        )
    }

    /// Depth of a world point, cm; larger is nearer the viewer.
    pub fn depth(&self, p: DVec3) -> f64 {
        (p - self.target).dot(self.toward)
    }

    /// The same view at `k` times the resolution (for supersampling).
    pub fn scaled(&self, k: u32) -> Self {
        let k = k.max(1);
        let kf = k as f64;
        Camera {
            scale: self.scale * kf,
            center_px: (self.center_px.0 * kf, self.center_px.1 * kf),
            width: self.width * k,
            height: self.height * k,
            ..*self
        }
    }
}

/// Centre of the bounding box and the largest distance from it.
fn bounding_sphere(pts: &[DVec3]) -> (DVec3, f64) {
    if pts.is_empty() {
        return (DVec3::ZERO, 1.0);
    }
    let (lo, hi) = pts.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let c = 0.5 * (lo + hi);
    let r = pts.iter().map(|p| (*p - c).length()).fold(0.0, f64::max);
    (c, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_orient_the_screen() {
        let v = View {
            preset: ViewPreset::Side,
            ..View::default()
        };
        let cam = Camera::new(&v, DVec3::ZERO, 10.0);
        assert!((cam.right - DVec3::X).length() < 1e-12);
        assert!((cam.up - DVec3::Z).length() < 1e-12);
        // Nearer the viewer (−y) means larger depth.
        assert!(cam.depth(DVec3::new(0.0, -1.0, 0.0)) > cam.depth(DVec3::new(0.0, 1.0, 0.0)));
        let v = View {
            preset: ViewPreset::Top,
            ..View::default()
        };
        let cam = Camera::new(&v, DVec3::ZERO, 10.0);
        assert!((cam.up - DVec3::Y).length() < 1e-12);
        assert!((cam.toward - DVec3::Z).length() < 1e-12);
        let v = View::default();
        let cam = Camera::new(&v, DVec3::ZERO, 10.0);
        assert!((cam.toward - DVec3::new(1.0, -1.0, 1.0).normalize()).length() < 1e-9);
    }

    #[test]
    fn fit_puts_points_inside_the_image() {
        let v = View {
            width: 200,
            height: 150,
            ..View::default()
        };
        let pts = [
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(4.0, -1.0, 0.0),
            DVec3::new(2.0, 2.0, 8.0),
        ];
        let cam = Camera::fit(pts, 0.1, &v);
        for p in pts {
            let (x, y) = cam.project(p);
            assert!(x > 0.0 && x < 200.0 && y > 0.0 && y < 150.0, "{x} {y}");
        }
        assert_eq!("TOP".parse::<ViewPreset>(), Ok(ViewPreset::Top));
        assert!("front".parse::<ViewPreset>().is_err());
    }
}

//! The helix of every recorded state against time (`ibrod plot --runs
//! --field helix/...`): the least-squares fit of docs/method.md §7 to each
//! geometry frame, its radius and pitch as fractions of eq. 23's for the
//! recorded rod (`r = κ/(κ²+τ²)`, `p = τ/(κ²+τ²)`), and the fit's misfit.

use super::recording::Recording;
use crate::diagnostics::fit_helix;
use crate::scene::Scene;

/// A quantity of the fitted helix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HelixField {
    /// The fitted radius over eq. 23's.
    Radius,
    /// The fitted rise per radian over eq. 23's pitch.
    Pitch,
    /// The root-mean-square radial misfit over the radius.
    Misfit,
}

impl HelixField {
    /// Every field with its path.
    pub const ALL: [(HelixField, &'static str); 3] = [
        (HelixField::Radius, "helix/radius"),
        (HelixField::Pitch, "helix/pitch"),
        (HelixField::Misfit, "helix/misfit"),
    ];

    /// The field of a path (`helix/radius`, `helix/pitch`, `helix/misfit`).
    pub fn parse(path: &str) -> Option<HelixField> {
        Self::ALL.iter().find(|(_, p)| *p == path).map(|(f, _)| *f)
    }

    /// The axis label of the field.
    pub fn label(self) -> &'static str {
        match self {
            HelixField::Radius => "fitted radius / eq. 23's κ/(κ²+τ²)",
            HelixField::Pitch => "fitted pitch / eq. 23's τ/(κ²+τ²)",
            HelixField::Misfit => "rms radial misfit / radius",
        }
    }
}

/// `(t, value)` of `field` for every geometry frame of `rec` that a helix
/// fits (frames of a straight rod have none), or why there is no series:
/// the recording's scene does not read, or its rod has no intrinsic
/// curvature (no eq. 23 helix to compare with).
pub fn helix_series(rec: &Recording, field: HelixField) -> Result<Vec<(f64, f64)>, String> {
    let scene = Scene::from_toml(&rec.facts.scene_toml, &rec.path.display().to_string())
        .and_then(|s| s.validate())
        .map_err(|e| format!("its scene does not read: {e}"))?;
    let w = scene.model.material.intrinsic;
    let (kappa, tau) = (w.x.hypot(w.y), w.z);
    let k2 = kappa * kappa + tau * tau;
    if kappa == 0.0 {
        return Err("its rod has no intrinsic curvature, so no eq. 23 helix".into());
    }
    let (radius, pitch) = (kappa / k2, tau / k2);
    Ok(rec
        .geometry
        .iter()
        .filter_map(|f| {
            let h = fit_helix(&f.positions)?;
            let v = match field {
                HelixField::Radius => h.radius / radius,
                HelixField::Pitch => h.rise_per_radian / pitch,
                HelixField::Misfit => h.misfit,
            };
            v.is_finite().then_some((f.time, v))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::schema::GeometryFrame;
    use crate::record::Format;
    use glam::{DMat3, DVec3};
    use std::path::Path;

    /// A recording of the rod (κ = 1.5, τ = π) whose frames are eq. 23's
    /// helix, its radius grown by `1 + g(t)`.
    fn recording(g: impl Fn(f64) -> f64) -> Recording {
        let (kappa, tau) = (1.5, std::f64::consts::PI);
        let k2 = kappa * kappa + tau * tau;
        let (r, p) = (kappa / k2, tau / k2);
        let mut rec = Recording::empty(Path::new("h.mcap"), Format::Mcap);
        rec.facts.scene_toml =
            "name = \"h\"\n[rod]\ncurvature = [1.5, 0.0]\ntwist = \"1pi\"\n".into();
        rec.geometry = (0..4)
            .map(|n| {
                let t = n as f64;
                let positions: Vec<DVec3> = (0..120)
                    .map(|k| {
                        let a = k as f64 * 0.05 * k2.sqrt();
                        let rr = r * (1.0 + g(t));
                        DVec3::new(rr * a.cos(), rr * a.sin(), p * a)
                    })
                    .collect();
                GeometryFrame {
                    step: n,
                    time: t,
                    triads: vec![DMat3::IDENTITY; positions.len()],
                    strains: Vec::new(),
                    positions,
                }
            })
            .collect();
        rec
    }

    #[test]
    fn eq_23_s_helix_is_one_and_a_wider_one_its_ratio() {
        let rec = recording(|t| 0.1 * t);
        let radius = helix_series(&rec, HelixField::Radius).unwrap();
        let pitch = helix_series(&rec, HelixField::Pitch).unwrap();
        let misfit = helix_series(&rec, HelixField::Misfit).unwrap();
        assert_eq!(radius.len(), 4);
        for ((t, r), (_, p)) in radius.iter().zip(&pitch) {
            assert!((r - (1.0 + 0.1 * t)).abs() < 1e-6, "{t}: {r}");
            assert!((p - 1.0).abs() < 1e-6, "{t}: {p}");
        }
        assert!(misfit.iter().all(|(_, m)| *m < 1e-6), "{misfit:?}");
        assert_eq!(HelixField::parse("helix/pitch"), Some(HelixField::Pitch));
        assert_eq!(HelixField::parse("helix/nope"), None);
    }

    #[test]
    fn a_rod_without_intrinsic_curvature_has_no_eq_23_helix() {
        let mut rec = recording(|_| 0.0);
        rec.facts.scene_toml = "name = \"h\"\n[rod]\ntwist = \"1pi\"\n".into();
        let e = helix_series(&rec, HelixField::Radius).unwrap_err();
        assert!(e.contains("no intrinsic curvature"), "{e}");
    }
}

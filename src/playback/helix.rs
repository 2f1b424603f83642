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

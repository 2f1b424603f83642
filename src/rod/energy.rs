//! Discrete elastic energy of the rod (docs/method.md §2, paper eq. 17).

use super::{RodLoads, RodMaterial};
use glam::DVec3;

/// The elastic energy split by mode, g cm²/s².
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ElasticEnergy {
    /// `½ Σ ds [a1(Ω1-κ1)² + a2(Ω2-κ2)²]`.
    pub bend: f64,
    /// `½ Σ ds a3(Ω3-τ)²`.
    pub twist: f64,
    /// `½ Σ ds [b1(D1·X')² + b2(D2·X')²]`.
    pub shear: f64,
    /// `½ Σ ds b3(D3·X'-1)²`.
    pub stretch: f64,
}

impl ElasticEnergy {
    /// Sum of the four parts.
    pub fn total(&self) -> f64 {
        self.bend + self.twist + self.shear + self.stretch
    }
}

/// Energy of the state whose segment quantities `loads` holds (computed by
/// [`RodLoads::compute`] with the same `material`).
pub fn elastic_energy(loads: &RodLoads, material: &RodMaterial, spacing: f64) -> ElasticEnergy {
    let a = material.moment_moduli();
    let b = material.force_moduli();
    let mut e = ElasticEnergy::default();
    for ((omega, mid), xp) in loads
        .strains
        .iter()
        .zip(&loads.mid_triads)
        .zip(&loads.tangents)
    {
        let d = *omega - material.intrinsic;
        e.bend += a.x * d.x * d.x + a.y * d.y * d.y;
        e.twist += a.z * d.z * d.z;
        let p = DVec3::new(
            mid.x_axis.dot(*xp),
            mid.y_axis.dot(*xp),
            mid.z_axis.dot(*xp) - 1.0,
        );
        e.shear += b.x * p.x * p.x + b.y * p.y * p.y;
        e.stretch += b.z * p.z * p.z;
    }
    let half_ds = 0.5 * spacing;
    ElasticEnergy {
        bend: e.bend * half_ds,
        twist: e.twist * half_ds,
        shear: e.shear * half_ds,
        stretch: e.stretch * half_ds,
    }
}

//! Elastic constants and intrinsic strains of the rod (docs/method.md §2, §6).

use glam::DVec3;

/// Moduli and intrinsic strains of a uniform Kirchhoff rod (paper eqs. 11-12).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RodMaterial {
    /// Bending moduli `a1, a2`, g cm³/s².
    pub bending_modulus: [f64; 2],
    /// Twist modulus `a3`, g cm³/s².
    pub twist_modulus: f64,
    /// Shear moduli `b1, b2`, g cm/s².
    pub shear_modulus: [f64; 2],
    /// Stretch modulus `b3`, g cm/s².
    pub stretch_modulus: f64,
    /// Intrinsic strains `Ω⁰ = (κ1, κ2, τ)`, 1/cm.
    pub intrinsic: DVec3,
}

impl Default for RodMaterial {
    /// Table I of the paper with a straight, untwisted rest state.
    fn default() -> Self {
        RodMaterial {
            bending_modulus: [0.3, 0.3],
            twist_modulus: 0.2,
            shear_modulus: [54.0, 54.0],
            stretch_modulus: 54.0,
            intrinsic: DVec3::ZERO,
        }
    }
}

impl RodMaterial {
    /// `(a1, a2, a3)`.
    pub fn moment_moduli(&self) -> DVec3 {
        DVec3::new(
            self.bending_modulus[0],
            self.bending_modulus[1],
            self.twist_modulus,
        )
    }

    /// `(b1, b2, b3)`.
    pub fn force_moduli(&self) -> DVec3 {
        DVec3::new(
            self.shear_modulus[0],
            self.shear_modulus[1],
            self.stretch_modulus,
        )
    }
}

//! Materials: the 3D constitutive law of the filaments, as a linear map from Green–Lagrange
//! strain to second Piola–Kirchhoff stress (St Venant–Kirchhoff type), in the filament's local
//! orthonormal frame (1, 2 in the section, 3 along the axis), Voigt order
//! `[11, 22, 33, 23, 13, 12]` with engineering shear strains.

use crate::registry::PluginObject;
use nalgebra::{Matrix3, Matrix6};

pub trait Material: PluginObject {
    /// The elasticity tensor C (S = C : E) in Voigt notation, engineering shear strains.
    fn elasticity(&self) -> Matrix6<f64>;

    /// The 3×3 "rod" law of the axial and transverse-shear components `[33, 23, 13]` when the
    /// in-section stresses vanish (S₁₁ = S₂₂ = S₁₂ = 0): the static condensation
    /// C_aa − C_ab C_bb⁻¹ C_ba. For an isotropic material it is diag(E, G, G). Beam models use
    /// it for the part of the strain that varies over the section (bending, torsion), which
    /// removes the Poisson locking of director kinematics (docs/beam-theory.md).
    fn rod_law(&self) -> Matrix3<f64> {
        let c = self.elasticity();
        let a = [2usize, 3, 4];
        let b = [0usize, 1, 5];
        let caa = Matrix3::from_fn(|i, j| c[(a[i], a[j])]);
        let cab = Matrix3::from_fn(|i, j| c[(a[i], b[j])]);
        let cbb = Matrix3::from_fn(|i, j| c[(b[i], b[j])]);
        let cba = Matrix3::from_fn(|i, j| c[(b[i], a[j])]);
        let inv = cbb.try_inverse().unwrap_or_else(Matrix3::zeros);
        caa - cab * inv * cba
    }

    /// Axial (fibre-direction) Young's modulus, used to scale penalties and report stiffness.
    fn axial_modulus(&self) -> f64 {
        self.rod_law()[(0, 0)]
    }
}

crate::plugin_kind!(Material, "material", "material");

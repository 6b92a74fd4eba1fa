//! Isotropic St Venant–Kirchhoff law: S = λ tr(E) I + 2μ E (second Piola–Kirchhoff stress from
//! Green–Lagrange strain), with λ = Eν/((1+ν)(1−2ν)), μ = E/(2(1+ν)).

use tela_core::material::Material;
use tela_core::prelude::*;

/// Isotropic St Venant–Kirchhoff material (3D, finite strain, linear in Green–Lagrange strain).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct StVenantKirchhoff {
    /// Young's modulus E [force/length²] (276000 MPa for the paper's carbon fibres).
    pub young: f64,
    /// Poisson's ratio ν, −1 < ν < 0.5.
    pub poisson: f64,
}

impl Validate for StVenantKirchhoff {
    fn validate(&self) -> Result<(), ParamError> {
        positive("young", self.young)?;
        if !(self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(ParamError::new(
                "poisson",
                format!("must satisfy -1 < ν < 0.5 (incompressible and beyond are impossible here), got {}", self.poisson),
            ));
        }
        Ok(())
    }
}
register_plugin!(tela_core::material::Material, StVenantKirchhoff);

impl StVenantKirchhoff {
    pub fn lame(&self) -> (f64, f64) {
        let (e, nu) = (self.young, self.poisson);
        (
            e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)),
            e / (2.0 * (1.0 + nu)),
        )
    }
}

impl Material for StVenantKirchhoff {
    fn elasticity(&self) -> Matrix6<f64> {
        let (l, m) = self.lame();
        let mut c = Matrix6::zeros();
        for i in 0..3 {
            for j in 0..3 {
                c[(i, j)] = l;
            }
            c[(i, i)] = l + 2.0 * m;
            c[(i + 3, i + 3)] = m;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rod_law_of_isotropic_material_is_young_and_shear_modulus() {
        let m = StVenantKirchhoff {
            young: 276000.0,
            poisson: 0.3,
        };
        let r = m.rod_law();
        let g = 276000.0 / 2.6;
        let expect = Matrix3::from_diagonal(&Vector3::new(276000.0, g, g));
        assert!((r - expect).abs().max() < 1e-9 * 276000.0, "{r}");
    }

    #[test]
    fn impossible_poisson_ratio_is_rejected() {
        assert!(StVenantKirchhoff {
            young: 1.0,
            poisson: 0.5
        }
        .validate()
        .is_err());
        assert!(StVenantKirchhoff {
            young: -1.0,
            poisson: 0.3
        }
        .validate()
        .is_err());
    }
}

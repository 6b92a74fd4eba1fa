//! Frictionless linear penalty: f_N = −ε g for g < 0 (a kink at g = 0).

use super::penalty_coulomb::Penalty;
use tela_core::contact::{ContactLaw, Friction, FrictionState, LawScale};
use tela_core::prelude::*;

fn auto() -> Penalty {
    Penalty::Auto
}

/// Frictionless linear penalty, f_N = −ε g for g < 0 (no regularisation).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct LinearPenalty {
    /// Penalty: `Auto` (the filaments' modulus E), `Relative(factor)` × E, or
    /// `Absolute(value)` [force/length²].
    #[serde(default = "auto")]
    pub penalty: Penalty,
}

impl Validate for LinearPenalty {
    fn validate(&self) -> Result<(), ParamError> {
        match self.penalty {
            Penalty::Relative(v) | Penalty::Absolute(v) => positive("penalty", v),
            Penalty::Auto => Ok(()),
        }
    }
}
register_plugin!(tela_core::contact::ContactLaw, LinearPenalty);

impl ContactLaw for LinearPenalty {
    fn normal_force(&self, g: f64, scale: &LawScale) -> (f64, f64) {
        let eps = self.penalty.value(scale);
        if g < 0.0 {
            (-eps * g, -eps)
        } else {
            (0.0, 0.0)
        }
    }
    fn friction(&self, _: Vector3<f64>, _: f64, _: &FrictionState, _: &LawScale) -> Friction {
        Friction::none()
    }
    /// Linear up to contact, zero beyond.
    fn pieces(&self, _: &LawScale) -> Option<Vec<f64>> {
        Some(vec![0.0])
    }
}

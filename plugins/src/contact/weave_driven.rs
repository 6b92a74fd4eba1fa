//! Weave-driven normal (paper eq. 10): between filaments of two yarns with a prescribed
//! stacking order the normal is vertical, pointing so that the yarns separate in the order of the
//! weave; otherwise the standard normal.
//!
//! Convention (eq. 9): S(Tⁱ, Tʲ) = +1 when yarn i stays above yarn j. The normal N points from
//! filament I to filament J and the gap g = (xᴶ − xᴵ)·N must become ≥ 0, so J below I needs
//! N = −e_z: N* = −e_z for S = +1, +e_z for S = −1, the standard N for S = 0. S is evaluated at
//! the reference location of the contact (the mean of the two sections' reference centres), so
//! that yarns crossing several times get the order of each crossing.

use tela_core::contact::{standard_normal, ContactElementGeometry, NormalDirectionPolicy};
use tela_core::prelude::*;

/// Normal from the weave pattern: ∓e_z between yarns with a stacking order, standard otherwise.
#[derive(Debug, Clone, Default, Serialize, Deserialize, Params)]
pub struct WeaveDriven;
impl Validate for WeaveDriven {}
register_plugin!(tela_core::contact::NormalDirectionPolicy, WeaveDriven, unit);

impl NormalDirectionPolicy for WeaveDriven {
    fn normal(&self, g: &ContactElementGeometry, model: &Model) -> Vector3<f64> {
        let (fi, fj) = (
            &model.filaments[g.filament_i],
            &model.filaments[g.filament_j],
        );
        let (Some(yi), Some(yj), Some(s)) = (fi.yarn, fj.yarn, model.stacking.as_ref()) else {
            return standard_normal(g);
        };
        if yi == yj {
            return standard_normal(g);
        }
        let at = (model.point_at(&model.reference, g.filament_i, g.abscissa_i)
            + model.point_at(&model.reference, g.filament_j, g.abscissa_j))
            * 0.5;
        match s.order(yi, yj, &at) {
            1 => -Vector3::z(),
            -1 => Vector3::z(),
            _ => standard_normal(g),
        }
    }
}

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

/// Eq. (10) for interpenetrating pairs only: ∓e_z between macro-filaments of two ordered yarns
/// whose sections overlap (centrelines closer than the sum of the radii), the standard normal
/// for the others. `WeaveDriven` applies ∓e_z to every pair of two ordered yarns: two
/// macro-filaments side by side at the same height — a binder's edge macro-filament beside a
/// weft's, where the binder wraps round the weft bundle — then count as 2r deep and are pushed
/// apart vertically although they do not touch. A pair cannot change its order without
/// interpenetrating first, and there the vertical normal applies.
#[derive(Debug, Clone, Default, Serialize, Deserialize, Params)]
pub struct WeaveDrivenOverlap;
impl Validate for WeaveDrivenOverlap {}
register_plugin!(
    tela_core::contact::NormalDirectionPolicy,
    WeaveDrivenOverlap,
    unit
);

impl NormalDirectionPolicy for WeaveDrivenOverlap {
    fn normal(&self, g: &ContactElementGeometry, model: &Model) -> Vector3<f64> {
        let (ri, rj) = (
            model.filaments[g.filament_i].section.radius,
            model.filaments[g.filament_j].section.radius,
        );
        let d = g.centre_j - g.centre_i;
        if (d - g.tangent * g.tangent.dot(&d)).norm() >= ri + rj {
            return standard_normal(g);
        }
        WeaveDriven.normal(g, model)
    }
}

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
        // Where the crossing is in the reference cell: J's image is translated with it.
        let at = (model.point_at(&model.reference, g.filament_i, g.abscissa_i)
            + model.point_at(&model.reference, g.filament_j, g.abscissa_j)
            + g.shift_j)
            * 0.5;
        match s.order(yi, yj, &at) {
            1 => -Vector3::z(),
            -1 => Vector3::z(),
            _ => standard_normal(g),
        }
    }
}

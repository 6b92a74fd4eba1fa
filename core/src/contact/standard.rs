//! The standard choices: the normal from the relative position of the two sections, and no gap
//! reduction (the full penalty response of standard contact).

use super::{ContactElementGeometry, GapReduction, NormalDirectionPolicy};
use crate::registry::Validate;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Repel according to the relative position of the sections: N = the direction from the centre
/// of section I to that of section J, with its component along the intermediate geometry
/// removed (eq. 6). Falls back to the common normal of the two tangents when the centres
/// coincide.
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
pub struct Standard;
impl Validate for Standard {}
crate::register_plugin!(crate::contact::NormalDirectionPolicy, Standard, unit);

impl NormalDirectionPolicy for Standard {
    fn normal(&self, g: &ContactElementGeometry, _model: &crate::model::Model) -> Vector3<f64> {
        standard_normal(g)
    }
    fn follows_geometry(&self) -> bool {
        true
    }
}

/// The standard normal, for reuse by other policies (eq. 10's "S = 0" case).
pub fn standard_normal(g: &ContactElementGeometry) -> Vector3<f64> {
    let d = g.centre_j - g.centre_i;
    let t = g.tangent;
    let n = d - t * t.dot(&d);
    if n.norm() > 1e-12 * (d.norm() + 1e-300) && n.norm() > 0.0 {
        return n.normalize();
    }
    let c = g.tangent_i.cross(&g.tangent_j);
    if c.norm() > 1e-9 {
        return c.normalize();
    }
    let (e1, _) = crate::model::frame_normal_to(t, None);
    e1
}

/// No gap reduction: g* = g, the full penalty response (standard contact).
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
pub struct NoReduction;
impl Validate for NoReduction {}
crate::register_plugin!(crate::contact::GapReduction, NoReduction, unit);

impl GapReduction for NoReduction {
    fn adjusted_gap(&self, g: f64, _g_initial: f64, _share: f64) -> f64 {
        g
    }
    fn identity(&self) -> bool {
        true
    }
}

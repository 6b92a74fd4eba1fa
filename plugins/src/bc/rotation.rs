//! Prescribed rotation of an end section by R(a·θ n), the rotation of angle a·θ about the unit
//! axis n (Rodrigues), a the ramp amplitude, applied to its frame (`Model::turned_section`):
//! its directors d_α = R D_α, or, for a beam model with rotational DOFs, its stored
//! orientation R_c = R R_c⁰ (θ held at 0).
//! The centroid is held at its reference position unless `free_position` is set.

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Rotates a node's section (its directors) by `angle` about `axis`, ramped; holds its
/// centroid in place unless `free_position: true`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Rotation {
    /// Name for reaction probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Rotation axis (normalised here), global frame.
    pub axis: [f64; 3],
    /// Rotation angle [rad] at the end of the stage.
    pub angle: f64,
    /// Leave the centroid free (only the directors are prescribed).
    #[serde(default)]
    pub free_position: bool,
    /// Rotate the centroid too, about the axis through this point (a rigid rotation of the end
    /// about an axis off the filament: twisting a pair or a yarn); otherwise the centroid is held.
    #[serde(default)]
    pub centre: Option<[f64; 3]>,
    /// A translation of the centroid added to the rotation [length] …
    #[serde(default)]
    pub translation: [f64; 3],
    /// … ramped during this stage (the first stage by default).
    #[serde(default)]
    pub translation_stage: Option<String>,
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Rotation {
    fn validate(&self) -> Result<(), ParamError> {
        let n = Vector3::from(self.axis).norm();
        if !(n > 0.0 && n.is_finite()) {
            return Err(ParamError::new("axis", "must be a non-zero vector"));
        }
        if !self.angle.is_finite() {
            return Err(ParamError::new("angle", "must be finite"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Rotation);

impl BoundaryCondition for Rotation {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &self.stage)?;
        resolve(cx, &self.node, &self.translation_stage)?;
        if self.free_position && (self.centre.is_some() || self.translation != [0.0; 3]) {
            return Err(Error::model(
                "Rotation: `free_position` excludes `centre` and `translation`",
            ));
        }
        cx.model.require_section_frames("Rotation")
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let m = cx.model;
        let n = node(cx, &self.node);
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        let axis = Vector3::from(self.axis).normalize();
        let r = nalgebra::Rotation3::from_scaled_axis(axis * (a * self.angle));
        if !self.free_position {
            let x0 = m.position(&m.reference, n);
            let x = match self.centre {
                Some(c) => Vector3::from(c) + r * (x0 - Vector3::from(c)),
                None => x0,
            } + Vector3::from(self.translation)
                * ls.ramp(self.translation_stage.as_deref(), cx.stages);
            for c in 0..3 {
                out.push((m.dof(n, m.layout.position + c), x[c]));
            }
        }
        m.turned_section(n, &(axis * (a * self.angle)), out);
    }
}

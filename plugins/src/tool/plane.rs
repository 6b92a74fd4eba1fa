//! A rigid plane: contact on the side its normal points to.

use super::{check_stage, translation, unit};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// An infinite rigid plane through `point` with outward `normal` (filaments stay on that side),
/// translated by `translation` over `stage`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct RigidPlane {
    /// Name for probes (`ToolReaction(tool: "...")`).
    #[serde(default)]
    pub name: Option<String>,
    /// A point of the plane [length].
    pub point: [f64; 3],
    /// Outward normal (normalised here): the side the filaments are on.
    pub normal: [f64; 3],
    /// Rigid translation at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for RigidPlane {
    fn validate(&self) -> Result<(), ParamError> {
        unit("normal", &self.normal)
    }
}
register_plugin!(tela_core::contact::RigidTool, RigidPlane);

impl RigidTool for RigidPlane {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, stages: &[String]) -> Result<()> {
        check_stage(&self.stage, stages)
    }
    fn translation(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        translation(&self.translation, &self.stage, ls, stages)
    }
    fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let n = Vector3::from(self.normal).normalize();
        let p = Vector3::from(self.point) + self.translation(ls, stages);
        let d = n.dot(&(x - p));
        (d < reach).then(|| (x - n * d, n))
    }
}

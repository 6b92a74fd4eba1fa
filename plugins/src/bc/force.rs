//! A dead force on a node's centroid, ramped with the stage.

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// A force of fixed direction on a node's centroid: f = amplitude · `force`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Force {
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Force vector at the end of the stage [force], global frame.
    pub force: [f64; 3],
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Force {
    fn validate(&self) -> Result<(), ParamError> {
        if self.force.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new("force", "must be finite"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Force);

impl BoundaryCondition for Force {
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &self.stage).map(|_| ())
    }
    fn loads(
        &self,
        cx: &BcContext,
        ls: &LoadState,
        _q: &[f64],
        f: &mut [f64],
        _t: Option<&mut dyn TangentSink>,
    ) {
        let n = node(cx, &self.node);
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        for c in 0..3 {
            f[cx.model.dof(n, cx.model.layout.position + c)] += a * self.force[c];
        }
    }
}

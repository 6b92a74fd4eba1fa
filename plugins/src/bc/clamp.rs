//! Clamp: every DOF of a node held at its reference value (position and directors: the section
//! can neither move, rotate nor deform).

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Holds every DOF of a node at its reference value (a built-in end).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Clamp {
    /// Name for reaction probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The clamped node.
    pub node: NodeRef,
}
impl Validate for Clamp {}
register_plugin!(tela_core::bc::BoundaryCondition, Clamp);

impl BoundaryCondition for Clamp {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &None).map(|_| ())
    }
    fn prescribed(&self, cx: &BcContext, _ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let n = node(cx, &self.node);
        let p = cx.model.layout.per_node;
        for k in 0..p {
            let d = cx.model.dof(n, k);
            out.push((d, cx.model.reference[d]));
        }
    }
}

//! Prescribed displacement of a node's position or of one of its directors, component by
//! component (a component left out is free), ramped with the stage.

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Which vector of the node a [`Displacement`] acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Of {
    #[default]
    Position,
    Director1,
    Director2,
}

/// Prescribes components of the displacement of a node's centroid (or of a director):
/// value = reference + amplitude · given. `x: 0.0` fixes a component, a missing one is free.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Displacement {
    /// Name for reaction probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// `Position` (default), `Director1` or `Director2`.
    #[serde(default)]
    pub of: Of,
    /// Displacement component along x [length] (free if absent).
    #[serde(default)]
    pub x: Option<f64>,
    /// Along y [length].
    #[serde(default)]
    pub y: Option<f64>,
    /// Along z [length].
    #[serde(default)]
    pub z: Option<f64>,
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Displacement {
    fn validate(&self) -> Result<(), ParamError> {
        if self.x.is_none() && self.y.is_none() && self.z.is_none() {
            return Err(ParamError::new("x", "give at least one of x, y, z"));
        }
        for (f, v) in [("x", self.x), ("y", self.y), ("z", self.z)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(ParamError::new(f, "must be a finite number"));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Displacement);

impl Displacement {
    fn offset(&self, cx: &BcContext) -> Option<usize> {
        let l = &cx.model.layout;
        match self.of {
            Of::Position => Some(l.position),
            Of::Director1 => l.directors.first().copied(),
            Of::Director2 => l.directors.get(1).copied(),
        }
    }
}

impl BoundaryCondition for Displacement {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &self.stage)?;
        if self.offset(cx).is_none() {
            cx.model.require_directors("Displacement of a director")?;
        }
        Ok(())
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let n = node(cx, &self.node);
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        let off = self.offset(cx).expect("checked");
        for (c, v) in [self.x, self.y, self.z].into_iter().enumerate() {
            if let Some(v) = v {
                let d = cx.model.dof(n, off + c);
                out.push((d, cx.model.reference[d] + a * v));
            }
        }
    }
}

//! Boundary conditions: clamps, prescribed displacements and rotations, end forces and moments.
//! Each acts on one node named `(filament: "...", at: Start | End | Node(i))` and ramps with the
//! load factor of the stage named in `stage` (the first stage by default).

pub mod clamp;
pub mod displacement;
pub mod distributed;
pub mod force;
pub mod moment;
pub mod rotation;

pub use clamp::Clamp;
pub use displacement::Displacement;
pub use distributed::DistributedLoad;
pub use force::Force;
pub use moment::Moment;
pub use rotation::Rotation;

use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Resolves the node and checks the stage name: what every condition checks first.
pub(crate) fn resolve(cx: &BcContext, node: &NodeRef, stage: &Option<String>) -> Result<usize> {
    let n = cx.model.node(node)?;
    if let Some(s) = stage {
        if !cx.stages.iter().any(|x| x == s) {
            return Err(Error::model(format!(
                "no stage named '{s}' (the load case has: {})",
                cx.stages.join(", ")
            )));
        }
    }
    Ok(n)
}

/// Checks a filament name and a stage name.
pub(crate) fn resolve_filament(
    cx: &BcContext,
    filament: &str,
    stage: &Option<String>,
) -> Result<usize> {
    let (i, _) = cx.model.filament(filament)?;
    if let Some(s) = stage {
        if !cx.stages.iter().any(|x| x == s) {
            return Err(Error::model(format!(
                "no stage named '{s}' (the load case has: {})",
                cx.stages.join(", ")
            )));
        }
    }
    Ok(i)
}

/// Node index without error (after `check` has passed).
pub(crate) fn node(cx: &BcContext, node: &NodeRef) -> usize {
    cx.model.node(node).expect("checked before solving")
}

//! Boundary conditions: clamps, prescribed displacements and rotations, end forces and moments.
//! Each acts on one node named `(filament: "...", at: Start | End | Node(i))` and ramps with the
//! load factor of the stage named in `stage` (the first stage by default).

pub mod averaged;
pub mod body;
pub mod clamp;
pub mod crossing_shrinkage;
pub mod displacement;
pub mod distributed;
pub mod force;
pub mod hierarchy;
pub mod holding;
pub mod moment;
pub mod periodic;
pub mod rotation;
pub mod yarn_twist;

pub use averaged::Averaged;
pub use body::BodyConditions;
pub use clamp::Clamp;
pub use crossing_shrinkage::CrossingShrinkage;
pub use displacement::Displacement;
pub use distributed::DistributedLoad;
pub use force::Force;
pub use hierarchy::RigidBodies;
pub use holding::HierarchicalHolding;
pub use moment::Moment;
pub use periodic::Periodic;
pub use rotation::Rotation;
pub use yarn_twist::YarnTwist;

use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Resolves the node and checks the stage name: what every condition checks first.
pub(crate) fn resolve(cx: &BcContext, node: &NodeRef, stage: &Option<String>) -> Result<usize> {
    let n = cx.model.node(node)?;
    resolve_stage(cx, stage)?;
    Ok(n)
}

/// Checks a filament name and a stage name.
pub(crate) fn resolve_filament(
    cx: &BcContext,
    filament: &str,
    stage: &Option<String>,
) -> Result<usize> {
    let (i, _) = cx.model.filament(filament)?;
    resolve_stage(cx, stage)?;
    Ok(i)
}

/// Checks a stage name.
pub(crate) fn resolve_stage(cx: &BcContext, stage: &Option<String>) -> Result<()> {
    check_stage(stage, cx.stages)
}

/// A stage name given in a plugin's `stage` field must be one of the load case's.
pub(crate) fn check_stage(stage: &Option<String>, stages: &[String]) -> Result<()> {
    match stage {
        Some(s) if !stages.iter().any(|x| x == s) => Err(Error::model(format!(
            "no stage named '{s}' (the load case has: {})",
            stages.join(", ")
        ))),
        _ => Ok(()),
    }
}

/// Node index without error (after `check` has passed).
pub(crate) fn node(cx: &BcContext, node: &NodeRef) -> usize {
    cx.model.node(node).expect("checked before solving")
}

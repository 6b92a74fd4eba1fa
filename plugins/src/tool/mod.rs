//! Rigid tools: analytical surfaces with a prescribed translation ramped with a stage —
//! infinite planes and cylinders, finite planes (`RigidRectangle`) and parts of cylinders
//! (`RigidCylinderSector`) bounded by edges, and `Composite`s of them (a punch, a die).

pub mod composite;
pub mod cylinder;
pub mod path;
pub mod plane;
pub mod rectangle;
pub mod sector;

pub use composite::Composite;
pub use cylinder::RigidCylinder;
pub use path::PathTool;
pub use plane::RigidPlane;
pub use rectangle::RigidRectangle;
pub use sector::RigidCylinderSector;

use tela_core::bc::LoadState;
use tela_core::prelude::*;

/// The common motion of a tool: `translation` reached at the end of `stage` (first by default).
pub(crate) fn translation(
    t: &[f64; 3],
    stage: &Option<String>,
    ls: &LoadState,
    stages: &[String],
) -> Vector3<f64> {
    Vector3::from(*t) * ls.ramp(stage.as_deref(), stages)
}

pub(crate) use crate::bc::check_stage;

pub(crate) fn unit(field: &str, v: &[f64; 3]) -> Result<(), ParamError> {
    let n = Vector3::from(*v).norm();
    if n > 0.0 && n.is_finite() {
        Ok(())
    } else {
        Err(ParamError::new(field, "must be a non-zero vector"))
    }
}

//! # tela-plugins
//!
//! Tela's built-in plugins, one file each, grouped by the pipeline stage they belong to:
//! topologies → materials and beam models → boundary conditions and load cases → probes →
//! post-processing outputs.
//! Every plugin registers itself with `tela_core::register_plugin!`; the core never names them.
//! A binary must reference this crate (`tela_plugins::link()`) or the linker may drop the
//! registrations.

pub mod bc;
pub mod beam;
pub mod contact;
pub mod load;
pub mod material;
pub mod post;
pub mod probe;
pub mod tool;
pub mod topology;

/// Names the crate so that its registrations are linked in. Returns the plugin names it
/// provides, which `tests/registry.rs` checks.
pub fn link() -> &'static [&'static str] {
    &[
        "EnhancedDirectorBeam",
        "SimoReissnerRod",
        "StVenantKirchhoff",
        "Explicit",
        "Clamp",
        "Displacement",
        "Rotation",
        "Force",
        "Moment",
        "Ramp",
        "Sequence",
        "NodePosition",
        "NodeDisplacement",
        "NodeRotation",
        "Reaction",
        "Energy",
        "DistributedLoad",
        "PenaltyCoulomb",
        "LinearPenalty",
        "RigidPlane",
        "RigidCylinder",
        "RigidCylinderSector",
        "RigidRectangle",
        "Composite",
        "PathTool",
        "ToolReaction",
        "ContactForces",
        "Gradual",
        "WeaveDriven",
        "WeaveDrivenOverlap",
        "PlainWeave",
        "Weave2D",
        "BiaxialBraid",
        "AngleInterlock",
        "YarnTwist",
        "RigidBodies",
        "Averaged",
        "Periodic",
        "BodyConditions",
        "InitialConfiguration",
        "YarnEnvelopes",
        "FabricReport",
        "CrossSections",
        "TransverseCompression",
        "Forming",
    ]
}

//! Probes: node position, displacement and rotation, reaction on a condition, strain energy.

pub mod contact;
pub mod energy;
pub mod node;
pub mod reaction;

pub use contact::{ContactForces, ToolReaction};
pub use energy::Energy;
pub use node::{NodeDisplacement, NodePosition, NodeRotation};
pub use reaction::Reaction;

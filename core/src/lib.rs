//! # tela-core
//!
//! The data model, the plugin traits and their registry, the scenario schema, the implicit
//! solver and the outputs of Tela. Concrete physics (beam models, materials, conditions, load
//! cases, topologies, probes) lives in plugin crates; the core never names them.
//!
//! The pipeline a scenario flows through (see `docs/architecture.md`):
//! `scenario` (RON → validated plugins) → `topology` (filament specs) → `beam`/`material`
//! (element sets) → `model` (DOFs) → `bc`/`load` (conditions, stages) → `solver` (Newton,
//! `linear` solvers) → `output` (summary, history, ParaView) and `probe`s.

pub mod bc;
pub mod beam;
pub mod constraint;
pub mod contact;
pub mod error;
pub mod fdcheck;
pub mod finite;
pub mod frames;
pub mod library;
pub mod limits;
pub mod linear;
pub mod load;
pub mod material;
pub mod memory;
pub mod model;
pub mod output;
pub mod probe;
pub mod registry;
pub mod rotation;
pub mod run;
pub mod scenario;
pub mod solver;
pub mod start;
pub mod topology;

extern crate self as tela_core;

pub use error::{Error, Result};
pub use tela_derive::Params;

// Re-exports used by the registration macros, so that plugin crates need not depend on them.
pub use erased_serde;
pub use inventory;
pub use serde;

/// The version of tela-core, written into every summary.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Everything a plugin file usually needs.
pub mod prelude {
    pub use crate::bc::{BoundaryCondition, LoadState, TangentSink};
    pub use crate::beam::{BeamModel, ElementOutput, ElementSet};
    pub use crate::error::{Error, Result};
    pub use crate::limits::TopologySize;
    pub use crate::load::{LoadCase, Stage};
    pub use crate::material::Material;
    pub use crate::model::{DofLayout, FilamentSpec, Model, NodeAt, NodeRef, Section};
    pub use crate::probe::{Probe, ProbeContext};
    pub use crate::registry::{non_negative, positive, ParamError, Params, Validate};
    pub use crate::topology::Topology;
    pub use crate::{register_plugin, Params};
    pub use nalgebra::{Matrix3, Matrix6, Vector3};
    pub use serde::{Deserialize, Serialize};
}

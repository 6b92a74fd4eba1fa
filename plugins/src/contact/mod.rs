//! Contact laws (penalty with quadratic regularisation and Coulomb friction; frictionless linear
//! penalty), the weave-driven normal and the gradual gap reduction of the initial configuration.
pub mod gradual;
pub mod linear_penalty;
pub mod penalty_coulomb;
pub mod weave_driven;

pub use gradual::Gradual;
pub use linear_penalty::LinearPenalty;
pub use penalty_coulomb::{Penalty, PenaltyCoulomb};
pub use weave_driven::{WeaveDriven, WeaveDrivenOverlap};

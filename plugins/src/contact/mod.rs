//! Contact laws: penalty with quadratic regularisation and Coulomb friction, and a frictionless
//! linear penalty.
pub mod linear_penalty;
pub mod penalty_coulomb;

pub use linear_penalty::LinearPenalty;
pub use penalty_coulomb::{Penalty, PenaltyCoulomb};

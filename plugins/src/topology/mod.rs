//! Topologies.
pub mod explicit;
pub use explicit::Explicit;

//! Topologies.
pub mod explicit;
pub mod hex;
pub mod plain_weave;

pub use explicit::Explicit;
pub use plain_weave::PlainWeave;

//! Topologies.
pub mod angle_interlock;
pub mod explicit;
pub mod hex;
pub mod plain_weave;

pub use angle_interlock::AngleInterlock;
pub use explicit::Explicit;
pub use plain_weave::PlainWeave;

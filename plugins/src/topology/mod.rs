//! Topologies.
pub mod angle_interlock;
pub mod biaxial;
pub mod biaxial_braid;
pub mod explicit;
pub mod hex;
pub mod plain_weave;
pub mod weave_2d;

pub use angle_interlock::{AngleInterlock, Binder};
pub use biaxial_braid::{BiaxialBraid, BraidPattern};
pub use explicit::Explicit;
pub use plain_weave::PlainWeave;
pub use weave_2d::Weave2D;

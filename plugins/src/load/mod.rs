//! Load cases.
pub mod forming;
pub mod initial_configuration;
pub mod ramp;
pub mod transverse_compression;
pub use forming::Forming;
pub use initial_configuration::InitialConfiguration;
pub use ramp::{Ramp, Sequence};
pub use transverse_compression::TransverseCompression;

//! Load cases.
pub mod initial_configuration;
pub mod ramp;
pub use initial_configuration::InitialConfiguration;
pub use ramp::{Ramp, Sequence};

//! Load cases.
pub mod ramp;
pub use ramp::{Ramp, Sequence};

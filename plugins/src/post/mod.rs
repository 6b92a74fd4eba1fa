//! Post-processing outputs: yarn envelope surfaces for ParaView, and plots of curves.

pub mod envelopes;
pub mod plot;

pub use envelopes::YarnEnvelopes;

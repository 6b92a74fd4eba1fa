//! Post-processing outputs: yarn envelope surfaces for ParaView.

pub mod envelopes;

pub use envelopes::YarnEnvelopes;

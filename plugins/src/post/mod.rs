//! Post-processing outputs: the fabric report, cross-section pictures, yarn envelope surfaces
//! for ParaView (the roughness roller's geometry: `envelope/`) and plots of curves; and `tela post`, which draws them again from a finished
//! run's directory (`redraw.rs`).

pub mod envelope;
pub mod envelopes;
pub mod picture;
pub mod plot;
pub mod redraw;
pub mod report;
pub mod sections;

pub use envelopes::YarnEnvelopes;
pub use report::FabricReport;
pub use sections::{CrossSections, CutAxis};

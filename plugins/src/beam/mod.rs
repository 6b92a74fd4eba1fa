//! Beam models.
pub mod enhanced_director;
mod hyperdual;
pub mod simo_reissner;
pub use enhanced_director::EnhancedDirectorBeam;
pub use simo_reissner::SimoReissnerRod;

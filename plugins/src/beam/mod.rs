//! Beam models.
pub mod enhanced_director;
pub use enhanced_director::EnhancedDirectorBeam;

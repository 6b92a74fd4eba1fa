//! Materials.
pub mod st_venant_kirchhoff;
pub use st_venant_kirchhoff::StVenantKirchhoff;

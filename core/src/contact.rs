//! Contact between filaments and with rigid tools (paper §2.3): the contracts only. The
//! detection engine (proximity zones → intermediate geometries → contact elements at abscissae
//! ζ_k) and the implementations arrive with the contact issue; these traits fix what each
//! swappable piece receives and returns, so that contact laws, normal policies and gap
//! reductions are plugins like the rest.
//!
//! Per contact element E_c(ζ_k) = (ξᴵ, ξᴶ) the engine computes, at the start of each increment,
//! the particles xᴵ, xᴶ on the two deformed section contours and the normal N; during the
//! increment's Newton iterations the gap is g_N = (xᴶ − xᴵ)·N (eq. 6), g_N < 0 a penetration.

use crate::registry::PluginObject;
use nalgebra::Vector3;

/// The geometry of one contact element, as the engine hands it to the policies and the law.
#[derive(Debug, Clone)]
pub struct ContactElementGeometry {
    /// Particle on filament I and on filament J (or on the tool).
    pub x_i: Vector3<f64>,
    pub x_j: Vector3<f64>,
    /// Centres of the two candidate sections.
    pub centre_i: Vector3<f64>,
    pub centre_j: Vector3<f64>,
    /// Unit tangent of the intermediate geometry at ζ_k.
    pub tangent: Vector3<f64>,
    /// Yarn (component) indices of the two filaments, for weave-driven policies.
    pub yarn_i: usize,
    pub yarn_j: usize,
    /// Abscissa ζ_k along the intermediate geometry, in the reference length of filament I.
    pub abscissa: f64,
}

/// Chooses the normal N(ζ_k) of a contact element (eq. 6; eq. 10 for the weave-driven policy).
pub trait NormalDirectionPolicy: PluginObject {
    /// Unit normal pointing from filament I towards filament J.
    fn normal(&self, g: &ContactElementGeometry) -> Vector3<f64>;
}

/// Adjusts the gap used by the law (eq. 11: g*_N = g_N − (g_ini + Δg_red) for the gradual
/// reduction; the identity for standard contact).
pub trait GapReduction: PluginObject {
    /// `g` the current gap, `g_initial` the gap at the start of the increment.
    fn adjusted_gap(&self, g: f64, g_initial: f64) -> f64;
}

/// State carried by a contact element across iterations of one increment.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrictionState {
    /// Tangential traction at the start of the increment (in the tangent plane).
    pub traction: Vector3<f64>,
    pub sticking: bool,
}

/// The contact–friction law of a contact element.
pub trait ContactLaw: PluginObject {
    /// Normal force f_N ≥ 0 and its derivative df_N/dg at gap `g` (g < 0: penetration);
    /// `scale` is the local stiffness scale (penalty laws may use it when given in units of it).
    fn normal_force(&self, g: f64, scale: f64) -> (f64, f64);
    /// Tangential traction from the incremental tangential slip `slip` (in the tangent plane),
    /// the normal force and the state at the start of the increment; returns the traction and
    /// its 3×3 derivative with respect to the slip (the non-symmetric part of the tangent).
    fn friction(
        &self,
        slip: Vector3<f64>,
        normal_force: f64,
        state: &FrictionState,
    ) -> (Vector3<f64>, nalgebra::Matrix3<f64>, FrictionState);
}

crate::plugin_kind!(NormalDirectionPolicy, "contact normal policy", "normal");
crate::plugin_kind!(GapReduction, "gap reduction", "gap");
crate::plugin_kind!(ContactLaw, "contact law", "law");

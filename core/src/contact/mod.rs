//! Contact between filaments and with rigid tools (paper §2.3).
//!
//! At the start of every increment the [`engine`] detects contact: a broad phase over all
//! segments ([`broad`]), proximity zones between pairs of filaments, intermediate geometries
//! x_int(ζ) = ½[xᴵ(sᴵ(ζ)) + xᴶ(sᴶ(ζ))] and contact elements at regularly spaced ζ_k
//! ([`beams`]); filament–tool elements at regularly spaced points of each element. Each
//! [`element::ContactElement`] pairs two material particles on the deformed section contours
//! and keeps its normal N for the increment, so the gap g_N = (xᴶ − xᴵ)·N (eq. 6) is linear in
//! the DOFs during Newton iterations. The swappable pieces are plugins:
//!
//! * [`NormalDirectionPolicy`] — N from the geometry (eq. 6; eq. 10 for the weave-driven one);
//! * [`GapReduction`] — g* from (g, g_ini) (identity; eq. 11 for the gradual reduction);
//! * [`ContactLaw`] — f_N(g*) and the friction traction with their derivatives;
//! * [`RigidTool`] — analytical surfaces with a prescribed motion.

pub mod beams;
pub mod broad;
pub mod element;
pub mod engine;
pub mod operator;
pub mod periodic;
pub mod sliding;
mod standard;

pub use engine::{Augmentation, ContactEngine, ContactReport, ContactSettings, ContactState};
pub use standard::{standard_normal, NoReduction, Standard};

use crate::bc::LoadState;
use crate::registry::PluginObject;
use nalgebra::{Matrix3, Vector3};

/// The geometry of one beam–beam contact element, as the engine hands it to the normal policy.
#[derive(Debug, Clone)]
pub struct ContactElementGeometry {
    /// Centres of the two candidate sections (filament I, filament J).
    pub centre_i: Vector3<f64>,
    pub centre_j: Vector3<f64>,
    /// Unit tangent of the intermediate geometry at ζ_k.
    pub tangent: Vector3<f64>,
    /// Unit tangents of the two centrelines there.
    pub tangent_i: Vector3<f64>,
    pub tangent_j: Vector3<f64>,
    /// Filament indices and their hierarchy paths (layer, column, yarn …), for weave-driven
    /// policies.
    pub filament_i: usize,
    pub filament_j: usize,
    /// Abscissae of the two sections along their filaments [reference length].
    pub abscissa_i: f64,
    pub abscissa_j: f64,
    /// The lattice translation of J when the element is with J's periodic image across the
    /// cell's border (zero otherwise): `centre_j` includes it, J's reference positions do not.
    pub shift_j: Vector3<f64>,
}

/// Chooses the normal N(ζ_k) of a beam–beam contact element.
pub trait NormalDirectionPolicy: PluginObject {
    /// Unit normal pointing from filament I towards filament J.
    fn normal(&self, g: &ContactElementGeometry, model: &crate::model::Model) -> Vector3<f64>;
    /// Whether the normal is the one the current geometry gives (the standard normal): then
    /// a stage with the full law may let it follow the geometry within the increment
    /// (`ContactPoint::Closest`). A policy that imposes a direction (the weave's ±e_z) says
    /// false, the default.
    fn follows_geometry(&self) -> bool {
        false
    }
}

/// Adjusts the gap used by the law.
pub trait GapReduction: PluginObject {
    /// `g` the current gap, `g_initial` the gap at the start of the increment, `share` the
    /// increment's size relative to its stage's nominal increment (1 for a nominal increment,
    /// ½ after a cut-back), so that a reduction per increment scales with it.
    fn adjusted_gap(&self, g: f64, g_initial: f64, share: f64) -> f64;
    /// Whether a pair of filaments may not start an increment with a reference gap deeper than
    /// the zero-force gap its last converged increment aimed at (`ContactEngine` keeps that
    /// per pair). Without it a penetration that other forces deepen between increments is
    /// forgiven at each new start, and a pair can creep through itself under any persistent
    /// force above the reduction's ε·Δg_red per unit length.
    fn ratchet(&self) -> bool {
        false
    }
    /// Whether the reduction is the identity (g* = g): a stage with it gives the full law's
    /// response, which augmented-Lagrangian passes may then enforce (`ContactSettings::
    /// augmentation`). A reduction that forgives part of the gap must say false (the default).
    fn identity(&self) -> bool {
        false
    }
}

/// Scale of a contact: the axial modulus of the filaments and the smaller radius, so that laws
/// can take their parameters relative to them, and the stage's factor on the width of a law's
/// regularisation (1 but in a stage that narrows it: `Stage::regularisation`).
#[derive(Debug, Clone, Copy)]
pub struct LawScale {
    pub modulus: f64,
    pub radius: f64,
    /// Factor on the law's regularisation width (laws without one ignore it).
    pub regularisation: f64,
    /// Factor on the law's friction (1, or 0 in a stage without friction:
    /// `Stage::friction`); laws without friction ignore it.
    pub friction: f64,
}

impl LawScale {
    /// The scale of a filament pair or filament–tool contact at full regularisation.
    pub fn new(modulus: f64, radius: f64) -> Self {
        Self {
            modulus,
            radius,
            regularisation: 1.0,
            friction: 1.0,
        }
    }
}

/// Friction state carried by a contact element from one increment to the next.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrictionState {
    /// Tangential force at the end of the increment (on particle b).
    pub traction: Vector3<f64>,
    pub sticking: bool,
    /// Stick (`Some(true)`) or slip (`Some(false)`) imposed by the solver for the rest of the
    /// increment, when the status keeps switching between iterations (laws must honour it).
    pub frozen: Option<bool>,
}

/// The tangential response of a contact element.
#[derive(Debug, Clone, Copy)]
pub struct Friction {
    /// Tangential force on particle b.
    pub traction: Vector3<f64>,
    /// ∂traction/∂slip (3×3, acting on the tangential slip).
    pub d_slip: Matrix3<f64>,
    /// ∂traction/∂f_N.
    pub d_normal: Vector3<f64>,
    pub state: FrictionState,
    /// How far a frozen status is from the one the law would choose, relative to μ f_N
    /// (0 when not frozen or consistent).
    pub violation: f64,
}

impl Friction {
    pub fn none() -> Self {
        Self {
            traction: Vector3::zeros(),
            d_slip: Matrix3::zeros(),
            d_normal: Vector3::zeros(),
            state: FrictionState::default(),
            violation: 0.0,
        }
    }
}

/// The contact–friction law of a contact element.
pub trait ContactLaw: PluginObject {
    /// Normal force per unit length f_N ≥ 0 and df_N/dg at gap `g` (g < 0: penetration).
    fn normal_force(&self, g: f64, scale: &LawScale) -> (f64, f64);
    /// Tangential force from the tangential slip of the increment `slip` (b relative to a),
    /// the element's normal force `f_n`, the state at the start of the increment and the scale.
    fn friction(
        &self,
        slip: Vector3<f64>,
        f_n: f64,
        start: &FrictionState,
        scale: &LawScale,
    ) -> Friction;
    /// Whether the tangent is symmetric (frictionless laws).
    fn symmetric(&self) -> bool {
        true
    }
    /// Whether force and tangent are continuous in the gap and the slip: a law without a status
    /// (open/closed at a kink, stick/slip) that the solver would have to freeze within an
    /// increment. Default false (the solver freezes statuses after
    /// `Newton(freeze_friction_after)` iterations).
    fn smooth(&self) -> bool {
        false
    }
    /// Whether the normal force is continuous with its derivative in the gap (a regularised
    /// penalty): then only a stick/slip status, if any, is frozen within an increment, never
    /// the open/closed one — a contact frozen open while the sections close in on each other
    /// would carry nothing however deep they go. Default false.
    fn normal_smooth(&self) -> bool {
        false
    }
    /// The gaps, ascending, where f_N changes its expression, the last the gap beyond which
    /// f_N is zero: what the force of a crossing element — the line load integrated over the
    /// crossing's gap profile, exactly by quadrature on each piece
    /// ([`sliding::crossing_force`]) — needs. `None` (the default): the law does not say, and
    /// sliding elements sample crossings as they do other zones.
    fn pieces(&self, _scale: &LawScale) -> Option<Vec<f64>> {
        None
    }
}

/// A rigid tool: an analytical surface with a prescribed rigid motion.
pub trait RigidTool: PluginObject {
    /// Name for probes.
    fn label(&self) -> Option<&str> {
        None
    }
    /// The point of the tool's surface nearest to `x` and the unit outward normal there, at load
    /// state `ls`, when `x` lies outside the surface at less than `reach` from it or inside it.
    fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(Vector3<f64>, Vector3<f64>)>;
    /// The tool's rigid translation at `ls` (from its reference position).
    fn translation(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64>;
    /// The displacement from load state `from` to `to` of the tool's material point that is
    /// at `p` (a point of its surface) at `to`: what the tool moves under a filament in an
    /// increment, which enters the friction slip. Default: the change of
    /// [`Self::translation`]; a tool whose parts move on their own (`Composite`) adds the
    /// motion of the part at `p`.
    fn motion(
        &self,
        p: &Vector3<f64>,
        from: &LoadState,
        to: &LoadState,
        stages: &[String],
    ) -> Vector3<f64> {
        let _ = p;
        self.translation(to, stages) - self.translation(from, stages)
    }
    /// Checks stage names and parameters against the run.
    fn check(&self, _stages: &[String]) -> crate::Result<()> {
        Ok(())
    }
}

crate::plugin_kind!(NormalDirectionPolicy, "contact normal policy", "normal");
crate::plugin_kind!(GapReduction, "gap reduction", "gap");
crate::plugin_kind!(ContactLaw, "contact law", "law");
crate::plugin_kind!(RigidTool, "rigid tool", "tools");

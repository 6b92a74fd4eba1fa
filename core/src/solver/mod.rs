//! The implicit static solver: load stages → increments (with cut-back) → Newton–Raphson on
//! the sparse assembled system.

pub mod assembly;
pub mod forcing;
mod newton;
pub mod preflight;

pub use newton::{
    solve, IterationInfo as IterationInfoRef, Monitor, SilentMonitor, SolveOutcome, SolverState,
    StepRecord, Timings,
};

use crate::linear::LinearSolver;
use crate::registry::{positive, ParamError, Validate};
use serde::{Deserialize, Serialize};

fn default_linear() -> Box<dyn LinearSolver> {
    Box::new(crate::linear::Auto)
}
fn d_force() -> f64 {
    1e-8
}
fn d_energy() -> f64 {
    1e-14
}
fn d_abs() -> f64 {
    1e-12
}
fn d_iter() -> usize {
    25
}
fn d_cut() -> usize {
    12
}
fn d_growth() -> f64 {
    1.5
}
fn d_freeze() -> usize {
    8
}
fn d_status_tol() -> f64 {
    1e-3
}
fn d_refine() -> usize {
    2
}
fn yes() -> bool {
    true
}
fn d_easy() -> usize {
    5
}

/// Newton–Raphson settings (`solver: Newton(...)` in a scenario).
///
/// A step has converged when ‖r‖ ≤ `force_tolerance` · max(‖f_ext‖, ‖reactions‖) +
/// `absolute_force_tolerance` **and** the energy norm of the last correction
/// |Δqᵀ r| ≤ `energy_tolerance` · |Δq₀ᵀ r₀| (first iteration of the step).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Newton {
    /// Relative tolerance on the residual force norm.
    #[serde(default = "d_force")]
    pub force_tolerance: f64,
    /// Relative tolerance on the energy norm of the Newton correction.
    #[serde(default = "d_energy")]
    pub energy_tolerance: f64,
    /// Absolute floor of the force criterion [force units].
    #[serde(default = "d_abs")]
    pub absolute_force_tolerance: f64,
    /// Newton iterations per increment before it is cut back.
    #[serde(default = "d_iter")]
    pub max_iterations: usize,
    /// Successive halvings of an increment before the run fails.
    #[serde(default = "d_cut")]
    pub max_cutbacks: usize,
    /// Factor by which the increment grows after an easy step (≥ 1).
    #[serde(default = "d_growth")]
    pub growth: f64,
    /// A step is easy when it converges in at most this many iterations.
    #[serde(default = "d_easy")]
    pub easy_iterations: usize,
    /// Start each increment from the secant extrapolation of the previous one (same stage;
    /// not used with contact).
    #[serde(default = "yes")]
    pub predictor: bool,
    /// Line search on the energy slope along each Newton correction: a step that overshoots
    /// the minimum of the energy along it by more than half its initial slope is cut (regula
    /// falsi, at most four extra residual evaluations). For very flexible macro-filaments,
    /// whose full Newton steps stretch the element chords they turn.
    #[serde(default)]
    pub line_search: bool,
    /// With the line search: when a Newton correction is not a descent direction of the energy
    /// (the tangent is indefinite: compressed or buckling macro-filaments, the curvature of the
    /// sections' contours in contact) or the line search keeps less than 5 % of it, the next
    /// iterations solve with K + μ·diag|K| (Marquardt's scaling: each DOF damped relative to its
    /// own stiffness), μ raised tenfold from 10⁻⁴ at each such iteration and lowered tenfold
    /// after each full step, back to plain Newton below 10⁻⁸. Only the tangent changes, not the
    /// residual: the converged state is the same equilibrium. Off by default.
    #[serde(default)]
    pub adaptive_damping: bool,
    /// With the line search: a correction whose full step takes the residual norm above this
    /// factor times the increment's first residual (or above the current one, if that is
    /// higher) is halved until it does not (at most 8 times), before the regula falsi. Against
    /// the first residual, not the last: a cap per iteration lets the residual compound.
    /// The energy slope alone accepts steps that keep descending along the correction while the
    /// force across it explodes — a transverse move of a bending-soft macro-filament's node by
    /// δ stretches its element chords by δ²/2L, axial forces of EA·δ²/2L² that Newton then
    /// cannot undo. None (default): no such test.
    #[serde(default)]
    pub max_residual_growth: Option<f64>,
    /// Iteration after which the contact status (open/closed) and the stick/slip status are
    /// frozen for the rest of the increment (they must then agree with the law at convergence).
    #[serde(default = "d_freeze")]
    pub freeze_friction_after: usize,
    /// Largest admissible disagreement of a frozen status with the law: × μ f_N for friction,
    /// × the radius for the gap of a frozen contact status.
    #[serde(default = "d_status_tol")]
    pub friction_status_tolerance: f64,
    /// Largest centroid displacement of one Newton correction, × the smallest filament radius
    /// (the correction is scaled down as a whole beyond it). Default: 0.5 with contact (no
    /// iteration throws a filament deeper than half a radius into another), unbounded without.
    #[serde(default)]
    pub max_correction: Option<f64>,
    /// Apply Newton corrections through the beam model's node update (for the director beam:
    /// the rotational part of the director increments applied as a finite rotation), instead
    /// of adding them. Off (`false`) where stiff linear conditions tie directors — periodic
    /// directors of the macro-filaments (`Periodic(directors: true)`): the finite rotation of
    /// two tied directors differs at second order from the linear correction that satisfies
    /// their constraint, and the condition's penalty (100 E r) turns that into forces of
    /// 10²–10³ N (the 7-macro-filament cell's relaxation failed on them at every increment
    /// size; with additive corrections it converges without a cut-back).
    #[serde(default = "yes")]
    pub geometric_update: bool,
    /// Iterative-refinement steps after each linear solve (0 to disable).
    #[serde(default = "d_refine")]
    pub refinement_steps: usize,
    /// Numerical stabilisation: a force −c (x − xₙ) on every free centroid DOF and −c r² (d − dₙ)
    /// on every free director DOF (a section's spin is as free as a floating centroid), xₙ, dₙ
    /// their values at the start of the increment, c = `stabilisation` × E × r_min
    /// [force/length]. It holds
    /// the modes nothing else holds within an increment (yarns free to rearrange, held only by
    /// contacts that open and close) and vanishes at equilibrium (xₙ₊₁ = xₙ): the relaxation
    /// increments drive it out; the largest stabilisation force of the last step is reported
    /// (summary.json, `final_stabilisation_force`). 0: off.
    #[serde(default)]
    pub stabilisation: f64,
    /// The linear solver.
    #[serde(default = "default_linear")]
    pub linear: Box<dyn LinearSolver>,
}

impl Default for Newton {
    fn default() -> Self {
        Self {
            force_tolerance: d_force(),
            energy_tolerance: d_energy(),
            absolute_force_tolerance: d_abs(),
            max_iterations: d_iter(),
            max_cutbacks: d_cut(),
            growth: d_growth(),
            easy_iterations: d_easy(),
            predictor: true,
            refinement_steps: d_refine(),
            stabilisation: 0.0,
            line_search: false,
            adaptive_damping: false,
            max_residual_growth: None,
            geometric_update: true,
            max_correction: None,
            freeze_friction_after: d_freeze(),
            friction_status_tolerance: d_status_tol(),
            linear: default_linear(),
        }
    }
}

impl Validate for Newton {
    fn validate(&self) -> Result<(), ParamError> {
        positive("force_tolerance", self.force_tolerance)?;
        positive("energy_tolerance", self.energy_tolerance)?;
        crate::registry::non_negative("stabilisation", self.stabilisation)?;
        if let Some(g) = self.max_residual_growth {
            if !(g > 1.0) {
                return Err(ParamError::new(
                    "max_residual_growth",
                    format!("must be > 1, got {g}"),
                ));
            }
        }
        crate::registry::non_negative("absolute_force_tolerance", self.absolute_force_tolerance)?;
        if self.max_iterations == 0 {
            return Err(ParamError::new("max_iterations", "must be at least 1"));
        }
        if !(self.growth >= 1.0) {
            return Err(ParamError::new(
                "growth",
                format!("must be ≥ 1, got {}", self.growth),
            ));
        }
        Ok(())
    }
}

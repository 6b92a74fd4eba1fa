//! The implicit static solver: load stages → increments (with cut-back) → Newton–Raphson on
//! the sparse assembled system.

pub mod assembly;
mod contribution;
mod diagnostics;
pub mod forcing;
mod globalisation;
mod increment;
mod iteration;
pub mod preflight;

pub use increment::{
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
    60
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

/// Newton–Raphson settings (`solver: Newton(...)` in a scenario). Every default is the
/// recommended value: a scenario names none of them unless it studies the solver itself.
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
    /// Newton iterations per increment before it is cut back. Generous: with contact an
    /// increment that needs 30 iterations is cheaper than two halves that need 15 each (each
    /// half re-detects the contacts and restarts its forcing sequence).
    #[serde(default = "d_iter")]
    pub max_iterations: usize,
    /// Successive halvings of an increment before the run fails.
    #[serde(default = "d_cut")]
    pub max_cutbacks: usize,
    /// Factor by which the increment grows after an easy step (≥ 1), up to the stage's
    /// largest increment (a load case's fixed stages never grow beyond their nominal one).
    #[serde(default = "d_growth")]
    pub growth: f64,
    /// A step is easy when it converges in at most this many iterations.
    #[serde(default = "d_easy")]
    pub easy_iterations: usize,
    /// Start each increment from the secant extrapolation of the previous one (same stage;
    /// not used with contact).
    #[serde(default = "yes")]
    pub predictor: bool,
    /// How each Newton correction is made safe: bounded, searched along, damped
    /// ([`Globalisation`]).
    #[serde(default)]
    pub globalisation: Globalisation,
    /// How a correction is applied to the nodes ([`Update`]).
    #[serde(default)]
    pub update: Update,
    /// With a frictional or non-smooth contact law (one whose force or tangent jumps at a
    /// status change: open/closed without regularisation, stick/slip), the iteration after
    /// which the contact and stick/slip statuses are frozen for the rest of the increment
    /// (they must then agree with the law at convergence). A smooth frictionless law has no
    /// status to freeze.
    #[serde(default = "d_freeze")]
    pub freeze_friction_after: usize,
    /// Largest admissible disagreement of a frozen status with the law: × μ f_N for friction,
    /// × the radius for the gap of a frozen contact status.
    #[serde(default = "d_status_tol")]
    pub friction_status_tolerance: f64,
    /// Iterative-refinement steps after each direct linear solve (0 to disable).
    #[serde(default = "d_refine")]
    pub refinement_steps: usize,
    /// Numerical stabilisation: a force −c (x − xₙ) on every free centroid DOF and −c r² (d − dₙ)
    /// on every free director DOF (a section's spin is as free as a floating centroid), xₙ, dₙ
    /// their values at the start of the increment, c = `stabilisation` × E × r_min
    /// [force/length]. It holds the modes nothing else holds within an increment and vanishes
    /// at equilibrium (xₙ₊₁ = xₙ). A load case whose physics needs it (the initial
    /// configuration, where yarns are held only by contacts that open and close) sets it for
    /// its stages; this value applies to the stages that do not. 0 (default): off.
    #[serde(default)]
    pub stabilisation: f64,
    /// The linear solver.
    #[serde(default = "default_linear")]
    pub linear: Box<dyn LinearSolver>,
}

/// How a Newton correction Δq is made safe before it is applied (`globalisation: (...)`).
/// The defaults are the recommended strategy; each part can be switched off to study it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Globalisation {
    /// Cap on the largest move of a section point in one correction ([`Bound`]).
    #[serde(default)]
    pub bound: Bound,
    /// Search along the correction ([`LineSearch`]).
    #[serde(default)]
    pub line_search: LineSearch,
    /// Damping of the tangent when a correction fails ([`Damping`]).
    #[serde(default)]
    pub damping: Damping,
}

impl Default for Globalisation {
    fn default() -> Self {
        Self {
            bound: Bound::default(),
            line_search: LineSearch::default(),
            damping: Damping::default(),
        }
    }
}

/// The bounded correction: no point of a section moves by more than `limit` × the smallest
/// filament radius in one iteration (|Δx| of a centroid, r |Δdᵢ| of a director); a larger
/// correction is scaled down as a whole (its direction is kept), so that a soft mode cannot
/// throw filaments deep into one another.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Bound {
    /// While the increment has contact elements (default, limit 0.5: no iteration throws a
    /// filament deeper than half a radius into another); unbounded without contact.
    WithContact(f64),
    /// In every increment.
    Always(f64),
    /// Never.
    Off,
}

impl Default for Bound {
    fn default() -> Self {
        Bound::WithContact(0.5)
    }
}

/// The line search along a Newton correction, on the energy slope s(α) = Δqᵀ g(q + αΔq).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LineSearch {
    /// In the increments that have contact elements (default,
    /// `WithContact(residual_growth: Some(10.0))`), where a full step can throw filaments into
    /// one another. Without contact full Newton steps are better: on the macro-filament bent
    /// by a tip force (`scenarios/verification/macro_filament_tip_force.ron`) the search cuts
    /// the steps that the next iteration would correct quadratically, and the first
    /// increment is cut back eleven times (61 increments, 496 iterations, against 10 and
    /// 114 with full steps).
    WithContact { residual_growth: Option<f64> },
    /// In every increment. A full step that overshoots the minimum of
    /// the energy along Δq by more than half its initial slope is cut (regula falsi, at most
    /// four extra residual evaluations) — for flexible macro-filaments, whose full Newton steps
    /// stretch the element chords they turn. `residual_growth`: a full step that takes the
    /// residual norm above this factor × the increment's first residual (or the current one,
    /// if higher) is first halved until it does not (at most 8 times): the energy slope alone
    /// accepts steps that keep descending along the correction while the force across it
    /// explodes (a transverse move δ of a bending-soft macro-filament's node stretches its
    /// chords by δ²/2L). Against the first residual, not the last: a cap per iteration would
    /// let the residual compound.
    Always { residual_growth: Option<f64> },
    /// Full Newton steps.
    Off,
}

impl Default for LineSearch {
    fn default() -> Self {
        LineSearch::WithContact {
            residual_growth: Some(10.0),
        }
    }
}

/// Damping of the tangent after a failed correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Damping {
    /// Marquardt (default): when a correction is not a descent direction of the energy (the
    /// tangent is indefinite: compressed or buckling macro-filaments, the curvature of the
    /// sections' contours in contact) or the line search keeps less than 5 % of it, the next
    /// iterations solve with K + μ·diag|K| (each DOF damped relative to its own stiffness), μ
    /// raised tenfold from 10⁻⁴ at each such iteration and lowered tenfold after each full
    /// step, back to plain Newton below 10⁻⁸. Only the tangent changes, not the residual: the
    /// converged state is the same equilibrium.
    #[default]
    Marquardt,
    /// Plain Newton tangents.
    Off,
}

/// How a Newton correction is applied to the nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Update {
    /// Through the beam model's node update (for the director beam: the rotational part of
    /// the director increments applied as a finite rotation), unless a condition ties
    /// section frames (`Periodic(directors: true)`,
    /// [`crate::bc::BoundaryCondition::ties_directors`]) on director DOFs
    /// ([`crate::model::DofLayout::linear_frames`]): the finite rotation of two tied
    /// directors differs at second order from the linear correction that satisfies their tie,
    /// and the condition's penalty (100 E r) turns that into forces of 10²–10³ N (the
    /// 7-macro-filament cell's relaxation failed on them at every increment size); then
    /// additively. A tie of rotational DOFs is written in the update's own parametrisation
    /// (`crate::frames`) and keeps the node update. Default.
    #[default]
    Auto,
    /// Always through the beam model's node update.
    Rotational,
    /// Always added to the DOFs.
    Additive,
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
            globalisation: Globalisation::default(),
            update: Update::Auto,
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
        if let LineSearch::WithContact {
            residual_growth: Some(g),
        }
        | LineSearch::Always {
            residual_growth: Some(g),
        } = self.globalisation.line_search
        {
            if !(g > 1.0) {
                return Err(ParamError::new(
                    "globalisation",
                    format!("line_search: residual_growth must be > 1, got {g}"),
                ));
            }
        }
        if let Bound::WithContact(l) | Bound::Always(l) = self.globalisation.bound {
            if !(l > 0.0 && l.is_finite()) {
                return Err(ParamError::new(
                    "globalisation",
                    format!("bound: the limit must be > 0 (× the smallest radius), got {l}"),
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

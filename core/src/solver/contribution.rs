//! What the Newton iteration sees: contributions. The beam elements, the boundary conditions,
//! the numerical stabilisation and the contact engine each add their part of the residual and
//! of the tangent (or keep it as an operator applied in the linear solve), and each gives its
//! own verdicts: a contribution may stop an increment (a cut-back, with its reason), refuse a
//! converged iterate and change its own state before Newton goes on (contact's active-set
//! update of frozen statuses), and act between iterations (contact freezes its statuses). The
//! iteration ([`super::iteration`]) knows none of them by name.

use super::assembly::{DofMap, System};
use crate::bc::{BcContext, BoundaryCondition, LoadState, TangentSink};
use crate::contact::ContactEngine;
use crate::linear::Operator;
use crate::model::{DofKind, Model};

/// The out-of-balance pieces a contribution adds to (all DOFs): r = r_int − f_ext.
pub(crate) struct Forces<'a> {
    pub r_int: &'a mut [f64],
    pub f_ext: &'a mut [f64],
}

/// A contribution's verdict after an evaluation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Verdict {
    Continue,
    /// Give the increment up (the increment control cuts it back), for this reason.
    CutBack(String),
}

/// A contribution's answer to an iterate that satisfies the convergence criteria.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AtConvergence {
    Accept,
    /// Not yet: the contribution has changed its own state (e.g. the frozen statuses the
    /// solution contradicts) and Newton goes on.
    Retry,
}

/// A part of the discrete problem, as the Newton iteration sees it.
pub(crate) trait Contribution {
    /// What it is, for diagnostics ("elements", "contact", …).
    fn name(&self) -> &'static str;
    /// Adds its forces at `q` to `forces` and, with `tangent`, its assembled stiffness to
    /// `system` (the beam elements start both from zero). Returns its stored energy (the
    /// strain energy of the elements; 0 for the others).
    fn add(&mut self, q: &[f64], forces: &mut Forces, system: &mut System, tangent: bool) -> f64;
    /// After the evaluation of iteration `it` (not the line search's), whose residual norm
    /// over the free DOFs is `residual`.
    fn verdict(&mut self, _it: usize, _residual: f64) -> Verdict {
        Verdict::Continue
    }
    /// Asked when an iterate satisfies the convergence criteria.
    fn at_convergence(&mut self) -> AtConvergence {
        AtConvergence::Accept
    }
    /// After the convergence test of iteration `it`, before its correction is computed.
    fn iterated(&mut self, _it: usize) {}
    /// The tangent terms it applies as an operator rather than assembles (none by default).
    fn operator<'s>(&'s self, _system: &'s System) -> Option<Box<dyn Operator + 's>> {
        None
    }
    /// Whether the increment has contact elements: the globalisation's `WithContact` parts
    /// apply ([`super::Bound::WithContact`], [`super::LineSearch::WithContact`]).
    fn in_contact(&self) -> bool {
        false
    }
    /// The drag it adds at the last evaluation (the stabilisation's; None for the others):
    /// how far a converged state is from the unstabilised equilibrium.
    fn drag(&self) -> Option<Drag> {
        None
    }
}

/// The beam elements, assembled filament by filament. First in every list: it clears the
/// internal forces and the tangent.
pub(crate) struct Elements<'a> {
    pub model: &'a Model,
}

impl Contribution for Elements<'_> {
    fn name(&self) -> &'static str {
        "elements"
    }
    fn add(&mut self, q: &[f64], f: &mut Forces, system: &mut System, tangent: bool) -> f64 {
        f.f_ext.iter_mut().for_each(|v| *v = 0.0);
        system.assemble(self.model, q, f.r_int, tangent)
    }
}

/// The boundary conditions' loads and load stiffness.
pub(crate) struct Conditions<'a> {
    pub conditions: &'a [Box<dyn BoundaryCondition>],
    pub cx: BcContext<'a>,
    pub ls: &'a LoadState<'a>,
}

impl Contribution for Conditions<'_> {
    fn name(&self) -> &'static str {
        "conditions"
    }
    fn add(&mut self, q: &[f64], f: &mut Forces, system: &mut System, tangent: bool) -> f64 {
        if tangent {
            let mut sink = system.sink();
            for c in self.conditions {
                c.loads(&self.cx, self.ls, q, f.f_ext, Some(&mut sink));
            }
        } else {
            for c in self.conditions {
                c.loads(&self.cx, self.ls, q, f.f_ext, None);
            }
        }
        0.0
    }
}

/// The stabilisation's forces at an evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Drag {
    /// Largest on a DOF (a director's term as the force at the section's contour).
    pub largest: f64,
    /// ‖c (q − qₙ)‖ over the free DOFs, in the residual's own measure: what the residual of
    /// the unstabilised problem is at a converged state.
    pub norm: f64,
}

/// Numerical stabilisation (`Newton(stabilisation)`, a stage's own): −c (x − xₙ) on every free
/// centroid DOF and −c r² (d − dₙ) on every free director DOF, xₙ, dₙ at the start of the
/// increment.
pub(crate) struct Stabilisation<'a> {
    /// (DOF, stiffness, 1 or 1/r: the force at the contour a director's term stands for).
    dofs: Vec<(usize, f64, f64)>,
    /// The free incremental rotations of rigid sections (`DofKind::Rotation`) as (DOF,
    /// component, c r², 1/r): their value is folded into the stored orientation after each
    /// correction, so the anchor is the section's turn since the start, ω = log(R Rₙᵀ).
    rotations: Vec<(usize, usize, f64, f64)>,
    per_node: usize,
    layout: &'a crate::model::DofLayout,
    q_start: &'a [f64],
    drag: Drag,
}

impl<'a> Stabilisation<'a> {
    /// `factor` × E × r_min on the centroids (× r² on the directors); None for 0.
    pub fn new(model: &'a Model, dofs: &DofMap, factor: f64, q_start: &'a [f64]) -> Option<Self> {
        (factor > 0.0).then(|| {
            let c = factor * model.modulus * model.smallest_radius();
            let p = model.layout.per_node;
            let (mut plain, mut rotations) = (Vec::new(), Vec::new());
            for (d, _, w) in contour_dofs(model, dofs) {
                match model.layout.kind(d % p) {
                    DofKind::Rotation(k) => rotations.push((d, k, c * w * w, 1.0 / w)),
                    _ => plain.push((d, c * w * w, 1.0 / w)),
                }
            }
            Stabilisation {
                dofs: plain,
                rotations,
                per_node: p,
                layout: &model.layout,
                q_start,
                drag: Drag::default(),
            }
        })
    }

    /// The turn ω = log(R Rₙᵀ) of the section of the node owning DOF `d` since the start.
    fn turn(&self, q: &[f64], d: usize) -> nalgebra::Vector3<f64> {
        let base = d / self.per_node * self.per_node;
        let (Some(t), Some(o)) = (self.layout.rotation, self.layout.orientation) else {
            return nalgebra::Vector3::zeros();
        };
        let theta =
            |q: &[f64]| nalgebra::Vector3::new(q[base + t], q[base + t + 1], q[base + t + 2]);
        crate::rotation::turn(
            &theta(q),
            &q[base + o..base + o + 4],
            &theta(self.q_start),
            &self.q_start[base + o..base + o + 4],
        )
    }
}

/// Anchored at the increment's start, not at the last iterate: a pseudo-transient
/// continuation (−c (x − x_k), c falling with the residual) leaves the residual untouched and
/// only damps each correction; the 8 × 8 cell with 7 macro-filaments per yarn then stalls in
/// its first separation increment as without stabilisation (26 iterations at ‖r‖ ≈ 3 N), where
/// the anchored form converges it in 5.
impl Contribution for Stabilisation<'_> {
    fn name(&self) -> &'static str {
        "stabilisation"
    }
    fn add(&mut self, q: &[f64], f: &mut Forces, system: &mut System, tangent: bool) -> f64 {
        let (mut largest, mut squares) = (0.0f64, 0.0);
        let mut sink = tangent.then(|| system.sink());
        for &(d, c, to_force) in &self.dofs {
            let v = c * (q[d] - self.q_start[d]);
            f.r_int[d] += v;
            largest = largest.max(v.abs() * to_force);
            squares += v * v;
            if let Some(s) = sink.as_mut() {
                s.add(d, d, c);
            }
        }
        // −c r² ω on a rigid section's rotation (its tangent c r² to first order in ω).
        for &(d, k, c, to_force) in &self.rotations {
            let v = c * self.turn(q, d)[k];
            f.r_int[d] += v;
            largest = largest.max(v.abs() * to_force);
            squares += v * v;
            if let Some(s) = sink.as_mut() {
                s.add(d, d, c);
            }
        }
        self.drag = Drag {
            largest,
            norm: squares.sqrt(),
        };
        0.0
    }
    fn drag(&self) -> Option<Drag> {
        Some(self.drag)
    }
}

/// The contact engine: its forces and tangent (assembled whole, or — `split` — its
/// within-particle blocks assembled filament by filament and the couplings between filaments
/// applied as an operator), and its strategies for statuses: freezing after a number of
/// iterations (laws with statuses only), the active-set update of frozen statuses that the
/// solution contradicts, and chatter detection.
pub(crate) struct Contact<'a, 'e> {
    pub engine: &'a mut ContactEngine<'e>,
    pub model: &'a Model,
    /// Each filament's free and global DOF ranges, when the couplings between filaments are
    /// applied as an operator.
    pub split: Option<&'a super::increment::Split>,
    /// Iteration after which statuses freeze (None: never).
    pub freeze_after: Option<usize>,
    /// Largest admissible disagreement of a frozen status with the law.
    pub status_tolerance: f64,
    frozen: bool,
    /// Active and sticking elements after each evaluation.
    history: Vec<(usize, usize)>,
}

impl<'a, 'e> Contact<'a, 'e> {
    pub fn new(
        engine: &'a mut ContactEngine<'e>,
        model: &'a Model,
        split: Option<&'a super::increment::Split>,
        freeze_after: Option<usize>,
        status_tolerance: f64,
    ) -> Self {
        Contact {
            engine,
            model,
            split,
            freeze_after,
            status_tolerance,
            frozen: false,
            history: Vec::new(),
        }
    }
}

impl Contribution for Contact<'_, '_> {
    fn name(&self) -> &'static str {
        "contact"
    }
    fn add(&mut self, q: &[f64], f: &mut Forces, system: &mut System, tangent: bool) -> f64 {
        if self.split.is_some() {
            system.add_contact_within(self.model, self.engine, q, f.r_int, tangent);
        } else if tangent {
            self.engine.assemble(q, f.r_int, Some(&mut system.sink()));
        } else {
            self.engine.assemble(q, f.r_int, None);
        }
        0.0
    }
    /// Chatter: with statuses frozen later in the increment, an active set that keeps changing
    /// in each of the last six iterations (after the twelfth) ends the increment.
    fn verdict(&mut self, _it: usize, _residual: f64) -> Verdict {
        let els = &self.engine.elements;
        let active = els.iter().filter(|e| e.normal_force > 0.0).count();
        let sticking = els
            .iter()
            .filter(|e| e.normal_force > 0.0 && e.sticking)
            .count();
        self.history.push((active, sticking));
        let (h, n) = (&self.history, self.history.len());
        if self.freeze_after.is_some()
            && !self.frozen
            && n > 12
            && (n - 6..n).all(|i| h[i] != h[i - 1])
        {
            return Verdict::CutBack(format!(
                "contact status chatters (active/sticking elements changed in each of the last 6 iterations, now {active}/{sticking})"
            ));
        }
        Verdict::Continue
    }
    /// A frozen stick/slip or contact status must agree with the law at the solution; the
    /// elements whose frozen status the solution contradicts take the status the law gives
    /// them now (active-set update), and Newton goes on with the new set.
    fn at_convergence(&mut self) -> AtConvergence {
        let (vf, vs) = self.engine.frozen_violation();
        if vf <= self.status_tolerance && vs <= self.status_tolerance {
            return AtConvergence::Accept;
        }
        self.engine.refreeze();
        AtConvergence::Retry
    }
    fn iterated(&mut self, it: usize) {
        if !self.frozen && self.freeze_after == Some(it + 1) {
            self.engine.freeze();
            self.frozen = true;
        }
    }
    fn operator<'s>(&'s self, system: &'s System) -> Option<Box<dyn Operator + 's>> {
        let sp = self.split?;
        Some(Box::new(self.engine.cross_coupling(
            &system.dofs.free_of,
            &system.dofs.free,
            &sp.free,
            &sp.dofs,
        )))
    }
    fn in_contact(&self) -> bool {
        !self.engine.elements.is_empty()
    }
}

/// The free DOFs of the filaments that move a point of a section's contour, as (DOF, free
/// index, w): w = 1 for a centroid, r for a director or a rotation (the point moves by Δx + r Δd,
/// or Δx + Δθ × r n).
pub(crate) fn contour_dofs<'a>(
    model: &'a Model,
    dofs: &'a DofMap,
) -> impl Iterator<Item = (usize, usize, f64)> + 'a {
    let p = model.layout.per_node;
    model.filaments.iter().flat_map(move |fil| {
        let r = fil.section.radius;
        (fil.first_node * p..(fil.first_node + fil.n_nodes) * p).filter_map(move |d| {
            let fi = dofs.free_of[d];
            if fi == usize::MAX {
                return None;
            }
            match model.layout.kind(d % p) {
                DofKind::Position(_) => Some((d, fi, 1.0)),
                DofKind::Director(..) | DofKind::Rotation(_) => Some((d, fi, r)),
                DofKind::Orientation(_) | DofKind::Other => None,
            }
        })
    })
}

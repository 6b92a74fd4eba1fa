//! The Newton iteration of one increment: evaluate every contribution, test convergence, solve
//! for the correction (direct, or Krylov to a forcing term when a contribution applies part of
//! the tangent as an operator), make it safe ([`super::globalisation`]) and apply it.

use super::assembly::DofMap;
use super::assembly::System;
use super::contribution::{contour_dofs, AtConvergence, Contribution, Drag, Forces, Verdict};
use super::globalisation::{Globaliser, Step};
use super::increment::{Ctx, IterationInfo, Monitor, Timings};
use crate::bc::LoadState;
use crate::linear::{Operator, SystemSolver};
use crate::model::Model;
use std::time::Instant;

/// Why an increment did not converge.
pub(crate) enum StepError {
    Failed(String),
    /// A failure no smaller increment can cure (a non-finite residual or tangent at the start
    /// of the run): the run stops at once with the reason.
    Fatal(String),
    Interrupted,
}

/// A converged increment's figures.
pub(crate) struct Converged {
    pub iterations: usize,
    pub residual: f64,
    pub energy: f64,
    /// The stabilisation's forces at convergence (zero without).
    pub drag: Drag,
    /// max(‖f_ext‖, ‖reactions‖) at convergence.
    pub reference: f64,
    /// Contact pairs joined at the increment's end (set by the increment).
    pub new_pairs: usize,
    /// Contact pairs whose zones were replaced at the increment's end (set by the increment).
    pub moved_pairs: usize,
    /// Newton iterations of the passes that brought the increment to rest at its load (set
    /// by the increment; not counted in `iterations`, which say how hard the increment was).
    pub rest_iterations: usize,
}

/// The residual of an evaluation over the free DOFs.
struct Balance {
    /// ‖r‖ over the free DOFs.
    residual: f64,
    /// max(‖f_ext‖, ‖reactions‖): what the force tolerance is relative to.
    reference: f64,
    energy: f64,
}

/// The working vectors of an increment.
pub(crate) struct Work<'a> {
    pub r_int: &'a mut [f64],
    pub f_ext: &'a mut [f64],
}

/// Newton–Raphson on one increment, `q` prescribed for its load and holding the start state.
#[allow(clippy::too_many_arguments)]
pub(crate) fn newton(
    cx: &Ctx,
    ls: &LoadState,
    step: usize,
    q: &mut [f64],
    parts: &mut [Box<dyn Contribution + '_>],
    system: &mut System,
    linear: &mut dyn SystemSolver,
    work: Work,
    monitor: &mut dyn Monitor,
    timings: &mut Timings,
) -> Result<Converged, StepError> {
    let s = cx.settings;
    let nf = system.dofs.n_free();
    let (mut rhs, mut e0, mut energy_ok) = (vec![0.0; nf], 0.0, false);
    let (mut first_residual, mut round_off) = (f64::NAN, 0.0);
    let (mut applied, mut last_solve) = ((1.0, 1.0), None);
    let mut forcing = super::forcing::Forcing::new();
    let in_contact = parts.iter().any(|p| p.in_contact());
    let mut glob = Globaliser::new(s.globalisation, in_contact);
    let max_move = glob.move_limit(cx.model.smallest_radius());
    let mut node_scratch = Vec::new();
    let mut forces = Forces {
        r_int: work.r_int,
        f_ext: work.f_ext,
    };
    // The iteration cap, raised once by the grace of an increment still converging at it.
    let (mut cap, mut history) = (s.max_iterations, Vec::new());
    for it in 0.. {
        if monitor.interrupted() {
            return Err(StepError::Interrupted);
        }
        let bal = assess(
            cx,
            parts,
            q,
            &mut forces,
            system,
            &mut rhs,
            (step, it),
            timings,
        )?;
        if it == 0 {
            first_residual = bal.residual;
            round_off = round_off_floor(system, q);
        }
        history.push(bal.residual);
        // The round-off floor only applies once Newton has iterated (never to accept an
        // unloaded start); below it neither criterion can improve.
        let floor = if it > 0 { round_off } else { 0.0 };
        let target = s.force_tolerance * bal.reference + s.absolute_force_tolerance;
        monitor.iteration(&IterationInfo {
            stage_name: ls.stage_name,
            step,
            lambda: ls.lambda,
            iteration: it,
            residual: bal.residual,
            reference: bal.reference,
            energy_norm: e0,
            largest: largest(system, &rhs),
            applied,
            linear: last_solve,
        });
        let force_ok = bal.residual <= target + floor;
        if force_ok && (it == 0 || energy_ok) || bal.residual <= floor {
            if let Some(done) = accept(parts, it, &bal) {
                return Ok(done);
            }
        }
        parts.iter_mut().for_each(|p| p.iterated(it));
        if it == s.max_iterations && cap == s.max_iterations {
            cap += grace(&history, target + floor, s.max_iterations / 2);
        }
        if it == cap {
            break;
        }
        if it > 2 && bal.residual > 1e6 * first_residual.max(bal.reference) {
            return Err(StepError::Failed(format!(
                "Newton diverged (residual {:.3e} at iteration {it}, started at {first_residual:.3e})",
                bal.residual
            )));
        }
        let r_copy = rhs.clone();
        let tolerance = forcing.next(bal.residual, target);
        last_solve = correction(
            cx, parts, system, linear, &glob, &mut rhs, tolerance, timings,
        )?;
        timings.newton_iterations += 1;
        if super::diagnostics::enabled() {
            let check = super::diagnostics::Check { cx, ls, step, it };
            check.report(parts, system, q, &rhs, &r_copy);
        }
        // The correction's work against the residual: the energy criterion's measure.
        let e = dot(&rhs, &r_copy).abs();
        if it == 0 {
            e0 = e;
        }
        energy_ok = e <= s.energy_tolerance * e0 || e == 0.0;
        let (bound, step) = safe_step(
            cx,
            parts,
            system,
            &mut glob,
            q,
            &mut rhs,
            &r_copy,
            (bal.residual, first_residual, floor),
            max_move,
        );
        applied = (bound, 0.0);
        match step {
            Step::Skip => continue,
            Step::Scaled(alpha) => applied.1 = alpha,
        }
        apply(cx, system, q, &rhs, &mut node_scratch);
    }
    Err(StepError::Failed(format!(
        "no convergence in {cap} Newton iterations"
    )))
}

/// Iterations granted beyond the cap to an increment whose residuals `history` (one per
/// iteration, the last the current) are still falling fast enough to reach `target` within
/// `budget` more: the geometric mean rate ρ over the last ten iterations, below 0.9, and the
/// iterations −ln(r/target)/ln ρ it predicts, with two to spare. Zero otherwise — with fewer
/// than ten iterations behind it no rate is trusted. A cut-back throws away the increment's
/// iterations and halves its load step; an increment converging linearly at the cap (the
/// paper's twist: 60 iterations down to 0.15 N at a steady rate) was cut back for nothing.
fn grace(history: &[f64], target: f64, budget: usize) -> usize {
    const SPAN: usize = 10;
    let n = history.len();
    if n <= SPAN || budget == 0 {
        return 0;
    }
    let (now, then) = (history[n - 1], history[n - 1 - SPAN]);
    let half = history[n - 1 - SPAN / 2];
    if !(now > target && now < half && half < then) {
        return 0;
    }
    let rate = (now / then).powf(1.0 / SPAN as f64);
    if rate >= 0.9 {
        return 0;
    }
    let needed = ((target / now).ln() / rate.ln()).ceil() as usize + 2;
    if needed <= budget {
        needed
    } else {
        0
    }
}

/// The evaluation of iteration `it` of increment `step`: every contribution's forces and
/// tangent at `q`, the balance over the free DOFs (`rhs` its right-hand side), the start's
/// finiteness checked on the run's first increment, each contribution's verdict.
#[allow(clippy::too_many_arguments)]
fn assess(
    cx: &Ctx,
    parts: &mut [Box<dyn Contribution + '_>],
    q: &[f64],
    forces: &mut Forces,
    system: &mut System,
    rhs: &mut [f64],
    (step, it): (usize, usize),
    timings: &mut Timings,
) -> Result<Balance, StepError> {
    let t = Instant::now();
    let energy = evaluate(parts, q, forces, system, true);
    let bal = balance(system, forces, energy, rhs);
    if it == 0 && step == 1 {
        super::preflight::finite_start(cx.model, q, forces.r_int, forces.f_ext, &system.k.values)
            .map_err(StepError::Fatal)?;
    }
    for p in parts.iter_mut() {
        if let Verdict::CutBack(reason) = p.verdict(it, bal.residual) {
            return Err(StepError::Failed(reason));
        }
    }
    timings.assembly += t.elapsed().as_secs_f64();
    crate::memory::mark("assembly");
    if !bal.residual.is_finite() || !bal.energy.is_finite() {
        return Err(StepError::Failed(format!(
            "non-finite residual at iteration {it}"
        )));
    }
    Ok(bal)
}

/// An iterate that meets the convergence criteria: every contribution is asked (each updates
/// its own state when it refuses); the increment's figures when all accept.
fn accept(parts: &mut [Box<dyn Contribution + '_>], it: usize, bal: &Balance) -> Option<Converged> {
    let all = parts
        .iter_mut()
        .map(|p| p.at_convergence())
        .fold(true, |a, v| a & (v == AtConvergence::Accept));
    all.then(|| Converged {
        iterations: it,
        residual: bal.residual,
        energy: bal.energy,
        drag: parts.iter().find_map(|p| p.drag()).unwrap_or_default(),
        reference: bal.reference,
        new_pairs: 0,
        moved_pairs: 0,
        rest_iterations: 0,
    })
}

/// The globalisation of a correction `rhs` (solved against the right-hand side `r_copy`):
/// bounded, then searched along with residual-only evaluations of every contribution, and
/// scaled in place. `(residual, first, floor)`: the current and the increment's first
/// residual norms and the round-off floor. Returns the bound's factor and the step.
#[allow(clippy::too_many_arguments)]
fn safe_step(
    cx: &Ctx,
    parts: &mut [Box<dyn Contribution + '_>],
    system: &mut System,
    glob: &mut Globaliser,
    q: &[f64],
    rhs: &mut [f64],
    r_copy: &[f64],
    (residual, first, floor): (f64, f64, f64),
    max_move: Option<f64>,
) -> (f64, Step) {
    let bound = Globaliser::bound(
        max_move,
        largest_section_move(cx.model, &system.dofs, rhs),
        rhs,
    );
    let s0 = dot(rhs, r_copy);
    let mut trial = Trial::new(q.len());
    let step = glob.search(s0, residual, first, floor, |alpha| {
        trial.evaluate(cx, parts, system, q, rhs, alpha);
        let (slope, sq) = rhs
            .iter()
            .zip(trial.free(system))
            .fold((0.0, 0.0), |(s, n), (a, b)| (s + a * b, n + b * b));
        (slope, sq.sqrt())
    });
    if let Step::Scaled(alpha) = step {
        if alpha != 1.0 {
            rhs.iter_mut().for_each(|v| *v *= alpha);
        }
    }
    (bound, step)
}

/// Residual-only evaluations of every contribution at q + α dq, with their working vectors:
/// the line search's trials and the tangent check's differences
/// ([`super::diagnostics`]).
pub(super) struct Trial {
    q: Vec<f64>,
    dq: Vec<f64>,
    r_int: Vec<f64>,
    f_ext: Vec<f64>,
}

impl Trial {
    pub(super) fn new(n: usize) -> Self {
        Self {
            q: Vec::with_capacity(n),
            dq: Vec::new(),
            r_int: vec![0.0; n],
            f_ext: vec![0.0; n],
        }
    }

    /// Evaluates the contributions at q + α dq (dq over the free DOFs).
    pub(super) fn evaluate(
        &mut self,
        cx: &Ctx,
        parts: &mut [Box<dyn Contribution + '_>],
        system: &mut System,
        q: &[f64],
        dq: &[f64],
        alpha: f64,
    ) {
        self.q.clear();
        self.q.extend_from_slice(q);
        self.dq.clear();
        self.dq.extend(dq.iter().map(|v| v * alpha));
        apply(cx, system, &mut self.q, &self.dq, &mut Vec::new());
        let mut f = Forces {
            r_int: &mut self.r_int,
            f_ext: &mut self.f_ext,
        };
        evaluate(parts, &self.q, &mut f, system, false);
    }

    /// The last evaluation's out-of-balance forces f_ext − r_int on the free DOFs.
    pub(super) fn free<'s>(&'s self, system: &'s System) -> impl Iterator<Item = f64> + 's {
        system
            .dofs
            .free
            .iter()
            .map(|&d| self.f_ext[d] - self.r_int[d])
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Every contribution's forces (and, with `tangent`, stiffness) at `q`; the energy.
fn evaluate(
    parts: &mut [Box<dyn Contribution + '_>],
    q: &[f64],
    forces: &mut Forces,
    system: &mut System,
    tangent: bool,
) -> f64 {
    parts
        .iter_mut()
        .map(|p| p.add(q, forces, system, tangent))
        .sum()
}

/// The right-hand side −(r_int − f_ext) over the free DOFs, its norm and the reference.
fn balance(system: &System, f: &Forces, energy: f64, rhs: &mut [f64]) -> Balance {
    let mut reaction_sq = 0.0;
    for (d, &fi) in system.dofs.free_of.iter().enumerate() {
        if fi == usize::MAX {
            reaction_sq += (f.r_int[d] - f.f_ext[d]).powi(2);
        } else {
            rhs[fi] = -(f.r_int[d] - f.f_ext[d]);
        }
    }
    Balance {
        residual: norm(rhs.iter().copied()),
        reference: norm(f.f_ext.iter().copied()).max(reaction_sq.sqrt()),
        energy,
    }
}

/// Round-off floor of the residual: differences of positions of size |q| carry errors ε|q|,
/// which the stiffness turns into forces of ε·|K_ii|·|q| per DOF. Measured once, at the start
/// of the increment, so that a diverging iterate cannot raise it.
fn round_off_floor(system: &System, q: &[f64]) -> f64 {
    let nf = system.dofs.n_free();
    let kmax = (0..nf)
        .filter_map(|j| system.k.slot(j, j))
        .fold(0.0f64, |m, s| m.max(system.k.values[s].abs()));
    let qmax = system
        .dofs
        .free
        .iter()
        .fold(0.0f64, |m, &d| m.max(q[d].abs()));
    f64::EPSILON * (nf as f64).sqrt() * kmax * qmax
}

/// The free DOF with the largest out-of-balance force (global index) and that force.
pub(super) fn largest(system: &System, rhs: &[f64]) -> (usize, f64) {
    let (i, v) =
        rhs.iter().enumerate().fold(
            (0, 0.0f64),
            |m, (i, v)| if v.abs() > m.1.abs() { (i, *v) } else { m },
        );
    (system.dofs.free.get(i).copied().unwrap_or(0), v)
}

/// Solves for the Newton correction in place of `rhs`: the assembled tangent (damped by the
/// globalisation) factorised, plus what the contributions apply as an operator — then a Krylov
/// solve to the forcing term's `tolerance` — or, all assembled, a direct solve with iterative
/// refinement. Returns the Krylov iterations and the relative residual reached.
#[allow(clippy::too_many_arguments)]
fn correction(
    cx: &Ctx,
    parts: &[Box<dyn Contribution + '_>],
    system: &mut System,
    linear: &mut dyn SystemSolver,
    glob: &Globaliser,
    rhs: &mut [f64],
    tolerance: f64,
    timings: &mut Timings,
) -> Result<Option<(usize, f64)>, StepError> {
    let failed = |e: crate::linear::LinearError| StepError::Failed(format!("linear solver: {e}"));
    glob.damp(&mut system.k);
    let t = Instant::now();
    linear.factorize(&system.k).map_err(failed)?;
    timings.factorization += t.elapsed().as_secs_f64();
    crate::memory::mark("preconditioner");
    let t = Instant::now();
    let system = &*system;
    let ops: Vec<Box<dyn Operator + '_>> =
        parts.iter().filter_map(|p| p.operator(system)).collect();
    let out = if !ops.is_empty() {
        // Inexact Newton: the Krylov solve to the forcing term.
        let sum = Operators(ops);
        let op: &dyn Operator = if sum.0.len() == 1 { &*sum.0[0] } else { &sum };
        let rep = linear
            .solve_with(Some(op), rhs, tolerance)
            .map_err(failed)?;
        timings.krylov_iterations += rep.iterations;
        Some((rep.iterations, rep.relative_residual))
    } else {
        let b = rhs.to_vec();
        linear.solve(rhs).map_err(failed)?;
        refine(system, linear, &b, rhs, cx.settings.refinement_steps).map_err(failed)?;
        None
    };
    timings.solve += t.elapsed().as_secs_f64();
    crate::memory::mark(if out.is_some() { "krylov" } else { "solve" });
    Ok(out)
}

/// Iterative refinement of a direct solve: the tangent of flexible filaments (bending
/// stiffness orders of magnitude below the axial one) is ill-conditioned, and one refinement
/// step restores the accuracy that the stiff directions need.
fn refine(
    system: &System,
    linear: &mut dyn SystemSolver,
    b: &[f64],
    x: &mut [f64],
    steps: usize,
) -> std::result::Result<(), crate::linear::LinearError> {
    let bnorm = norm(b.iter().copied());
    let mut work = vec![0.0; b.len()];
    for _ in 0..steps {
        system.k.mul_vec(x, &mut work);
        for (w, b) in work.iter_mut().zip(b) {
            *w = b - *w;
        }
        if norm(work.iter().copied()) <= 1e-14 * bnorm {
            break;
        }
        linear.solve(&mut work)?;
        for (x, w) in x.iter_mut().zip(&work) {
            *x += w;
        }
    }
    Ok(())
}

/// The sum of several contributions' operators.
struct Operators<'a>(Vec<Box<dyn Operator + 'a>>);

impl Operator for Operators<'_> {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let mut w = vec![0.0; y.len()];
        y.iter_mut().for_each(|v| *v = 0.0);
        for op in &self.0 {
            op.apply(x, &mut w);
            y.iter_mut().zip(&w).for_each(|(y, w)| *y += w);
        }
    }
    fn galerkin(
        &self,
        space: &crate::linear::CoarseSpace,
        rows: &mut [crate::linear::BlockRow],
    ) -> bool {
        self.0.iter().all(|op| op.galerkin(space, rows))
    }
}

/// Applies a correction: through the beam model's node update, or added.
fn apply(cx: &Ctx, system: &System, q: &mut [f64], dq: &[f64], scratch: &mut Vec<f64>) {
    if cx.rotational {
        apply_correction(cx.model, &system.dofs, q, dq, scratch);
    } else {
        for (fi, &d) in system.dofs.free.iter().enumerate() {
            q[d] += dq[fi];
        }
    }
}

pub(crate) fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

/// Largest |Δx| of a filament centroid or r |Δdᵢ| of a director in a correction.
fn largest_section_move(model: &Model, dofs: &DofMap, dq_free: &[f64]) -> f64 {
    contour_dofs(model, dofs).fold(0.0, |m, (_, fi, w)| m.max(w * dq_free[fi].abs()))
}

/// Applies a Newton correction through the beam model's node update (e.g. the rotational update
/// of directors), node by node; prescribed DOFs receive no correction. `scratch` is reused.
fn apply_correction(
    model: &Model,
    dofs: &DofMap,
    q: &mut [f64],
    dq_free: &[f64],
    scratch: &mut Vec<f64>,
) {
    let p = model.layout.per_node;
    scratch.clear();
    scratch.resize(p, 0.0);
    for (f, fil) in model.filaments.iter().enumerate() {
        let set = &model.elements[f];
        for n in fil.first_node..fil.first_node + fil.n_nodes {
            let mut free = [true; 32];
            for k in 0..p {
                let fi = dofs.free_of[n * p + k];
                free[k] = fi != usize::MAX;
                scratch[k] = if free[k] { dq_free[fi] } else { 0.0 };
            }
            set.update_node(&mut q[n * p..(n + 1) * p], &scratch[..p], &free[..p]);
        }
    }
    // Rigid bodies: additive update (their directions are prescribed or constrained).
    for d in model.n_filament_nodes() * p..model.n_dofs() {
        let fi = dofs.free_of[d];
        if fi != usize::MAX {
            q[d] += dq_free[fi];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::grace;

    /// A residual falling by 0.7 per iteration at the cap, 10⁻¹ away from the target: the
    /// rate predicts ln(10⁻¹)/ln(0.7) = 6.5 iterations; seven and two to spare are granted.
    /// Too slow a rate, a stalled or rising residual, a short history or a budget too small
    /// for the prediction grant nothing.
    #[test]
    fn an_increment_converging_at_the_cap_is_given_the_iterations_its_rate_predicts() {
        let falling: Vec<f64> = (0..20).map(|k| 0.7f64.powi(k)).collect();
        let now = *falling.last().unwrap();
        assert_eq!(grace(&falling, now * 0.1, 30), 9);
        assert_eq!(grace(&falling, now * 0.1, 8), 0, "beyond the budget");
        assert_eq!(
            grace(&falling, now * 2.0, 30),
            0,
            "already below the target"
        );
        assert_eq!(
            grace(&falling[..10], now * 0.1, 30),
            0,
            "no rate trusted yet"
        );
        let slow: Vec<f64> = (0..20).map(|k| 0.95f64.powi(k)).collect();
        assert_eq!(grace(&slow, 1e-3, 1000), 0, "rate above 0.9");
        let mut bumped = falling.clone();
        bumped[14] = 1.0;
        assert_eq!(
            grace(&bumped, now * 0.1, 30),
            0,
            "not falling over the last five"
        );
    }
}

//! Load stepping with automatic cut-back, and Newton–Raphson within each increment.

use super::assembly::{DofMap, System};
use super::Newton;
use crate::bc::{BcContext, BoundaryCondition, LoadState, TangentSink};
use crate::contact::element::ContactElement;
use crate::contact::{ContactEngine, ContactReport};
use crate::error::{Error, Result};
use crate::linear::LinearStats;
use crate::load::Stage;
use crate::model::{DofKind, Model};
use std::time::Instant;

/// A converged increment.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct StepRecord {
    /// Converged increments so far, counting this one (1-based, across stages).
    pub step: usize,
    pub stage: usize,
    pub stage_name: String,
    pub lambda: f64,
    pub iterations: usize,
    /// Final residual norm ‖r‖ over the free DOFs.
    pub residual: f64,
    /// Strain energy.
    pub energy: f64,
    /// Cut-backs spent before this increment converged.
    pub cutbacks: usize,
    /// Largest stabilisation force on a DOF at convergence (0 without stabilisation).
    pub stabilisation_force: f64,
    /// Augmented-Lagrangian pass this equilibrium is (0: an ordinary increment).
    #[serde(default)]
    pub augmentation: usize,
}

/// One Newton iteration, for progress displays.
#[derive(Debug, Clone)]
pub struct IterationInfo<'a> {
    pub stage_name: &'a str,
    pub step: usize,
    pub lambda: f64,
    pub iteration: usize,
    pub residual: f64,
    pub reference: f64,
    pub energy_norm: f64,
    /// The free DOF with the largest out-of-balance force (global index) and that force.
    pub largest: (usize, f64),
    /// How much of the previous Newton correction was applied: (the bounded correction's
    /// factor, the line search's α); (1, 1) at the first iteration.
    pub applied: (f64, f64),
    /// The previous correction's Krylov solve: iterations and relative residual reached
    /// (none for a direct solve or at the first iteration).
    pub linear: Option<(usize, f64)>,
}

/// Everything the load stepping carries from one converged increment to the next: a run
/// restarted from it continues as if it had not stopped (the same increments, iterations and
/// digits). Given to [`Monitor::checkpoint`] after every converged increment.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct SolverState {
    /// Converged increments so far.
    pub step: usize,
    /// Stage of the last converged increment and its λ.
    pub stage: usize,
    pub lambda: f64,
    /// The next increment's size, Δλ (after its growth).
    pub increment: f64,
    /// Augmented-Lagrangian passes done at the end of the stage, and whether another one has
    /// been prepared (the shifts updated) and is to be solved.
    #[serde(default)]
    pub augmentation: (usize, bool),
    /// The converged DOF vector.
    pub q: Vec<f64>,
    /// The secant predictor's last increment and its Δλ (stages without contact).
    pub predictor: Option<(Vec<f64>, f64)>,
    /// Every condition's [`BoundaryCondition::state`], in scenario order.
    pub conditions: Vec<Vec<f64>>,
    /// The contact engine's history.
    pub contact: Option<crate::contact::ContactState>,
    /// The contact couplings in the tangent's pattern (the factorisation's ordering, hence
    /// its round-off, depends on them).
    pub contact_pairs: Vec<[usize; 2]>,
    pub iterations: usize,
    pub cutbacks: usize,
    pub analyses: usize,
    pub timings: Timings,
    pub contact_reports: Vec<ContactReport>,
    pub records: Vec<StepRecord>,
}

/// Observers of a solve: progress, outputs, interruption. Every method has a default.
pub trait Monitor {
    /// Called once before the first increment with the prescribed DOFs of every condition.
    fn prepared(&mut self, _condition_dofs: &[(Option<String>, Vec<usize>)]) {}
    fn stage_started(&mut self, _index: usize, _stage: &Stage) {}
    fn iteration(&mut self, _info: &IterationInfo) {}
    fn cutback(&mut self, _stage: &str, _from: f64, _to: f64, _reason: &str) {}
    /// An augmented-Lagrangian pass: its number, the deepest penetration (× r) it starts from,
    /// the elements with a shift; `failed`: the pass did not converge (its shifts are undone and
    /// the stage ends with the last converged state).
    fn augmentation(
        &mut self,
        _stage: &str,
        _pass: usize,
        _penetration: f64,
        _shifted: usize,
        _failed: Option<&str>,
    ) {
    }
    /// Called at each converged increment with the state, reactions and DOF map.
    fn converged(
        &mut self,
        _rec: &StepRecord,
        _q: &[f64],
        _reactions: &[f64],
        _contact: &[ContactElement],
    ) -> Result<()> {
        Ok(())
    }
    /// Polled between iterations; `true` stops the solve keeping the last converged state.
    fn interrupted(&self) -> bool {
        false
    }
    /// Whether [`Monitor::checkpoint`] should be called (building the state copies q).
    fn wants_checkpoints(&self) -> bool {
        false
    }
    /// Called after [`Monitor::converged`] with the state a restart needs.
    fn checkpoint(&mut self, _state: &SolverState) -> Result<()> {
        Ok(())
    }
}

pub struct SilentMonitor;
impl Monitor for SilentMonitor {}

/// What a solve produced. `status` is `Ok` when every stage completed.
pub struct SolveOutcome {
    pub status: Result<()>,
    /// The last converged state.
    pub q: Vec<f64>,
    pub records: Vec<StepRecord>,
    pub iterations: usize,
    pub cutbacks: usize,
    pub linear: LinearStats,
    pub n_free: usize,
    pub nnz: usize,
    pub timings: Timings,
    /// Prescribed DOFs of each condition, with its label.
    pub condition_dofs: Vec<(Option<String>, Vec<usize>)>,
    /// Contact figures of every converged step (empty without contact).
    pub contact: Vec<ContactReport>,
    /// Symbolic analyses (new sparsity patterns) during the run.
    pub analyses: usize,
}

/// Wall time spent per stage of the Newton loop [s].
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    pub assembly: f64,
    pub factorization: f64,
    pub solve: f64,
    pub analysis: f64,
    /// Krylov iterations (iterative linear solvers; the solve time above is theirs).
    #[serde(default)]
    pub krylov_iterations: usize,
}

struct Ctx<'a> {
    model: &'a Model,
    conditions: &'a [Box<dyn BoundaryCondition>],
    stage_names: Vec<String>,
    settings: &'a Newton,
}

impl Ctx<'_> {
    fn bcx(&self) -> BcContext<'_> {
        BcContext {
            model: self.model,
            stages: &self.stage_names,
        }
    }
    fn prescribe(&self, ls: &LoadState, q: &mut [f64]) {
        let mut out = Vec::new();
        for c in self.conditions {
            c.prescribed(&self.bcx(), ls, &mut out);
        }
        for (d, v) in out {
            q[d] = v;
        }
    }
}

/// Solves the stages in order from the reference configuration.
pub fn solve(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    stages: &[Stage],
    settings: &Newton,
    mut contact: Option<&mut ContactEngine>,
    monitor: &mut dyn Monitor,
    resume: Option<&SolverState>,
) -> Result<SolveOutcome> {
    let cx = Ctx {
        model,
        conditions,
        stage_names: stages.iter().map(|s| s.name.clone()).collect(),
        settings,
    };
    let bcx = cx.bcx();
    for c in conditions {
        c.check(&bcx)?;
    }
    // The prescribed DOF set, fixed for the whole run.
    let ls0 = LoadState {
        stage: 0,
        stage_name: &cx.stage_names[0],
        lambda: 0.0,
    };
    let mut condition_dofs = Vec::new();
    let mut owner = vec![usize::MAX; model.n_dofs()];
    let mut all = Vec::new();
    for (ci, c) in conditions.iter().enumerate() {
        let mut out = Vec::new();
        c.prescribed(&bcx, &ls0, &mut out);
        let dofs: Vec<usize> = out.iter().map(|x| x.0).collect();
        for &d in &dofs {
            if owner[d] != usize::MAX && owner[d] != ci {
                return Err(Error::model(format!(
                    "{} and {} both prescribe DOF {d} ({})",
                    super::preflight::condition_name(owner[d], &*conditions[owner[d]]),
                    super::preflight::condition_name(ci, &**c),
                    model.describe_dof(d)
                )));
            }
            owner[d] = ci;
        }
        all.extend_from_slice(&dofs);
        condition_dofs.push((c.label().map(str::to_string), dofs));
    }
    let dofmap = DofMap::new(model.n_dofs(), &all);
    let base_extra: Vec<[usize; 2]> = conditions.iter().flat_map(|c| c.couplings(&bcx)).collect();
    let mut contact_pairs: Vec<[usize; 2]> =
        resume.map(|r| r.contact_pairs.clone()).unwrap_or_default();
    let mut system = {
        let all: Vec<[usize; 2]> = base_extra.iter().chain(&contact_pairs).copied().collect();
        System::new(model, dofmap.clone(), &all)
    };
    let symmetric =
        conditions.iter().all(|c| c.symmetric()) && contact.as_ref().is_none_or(|c| c.symmetric());
    let mut timings = Timings::default();
    let mut linear = settings.linear.instantiate_for(&crate::linear::SystemKind {
        n_free: dofmap.n_free(),
        filament_contact: contact
            .as_ref()
            .is_some_and(|c| c.settings.between_filaments),
    });
    // A solver that takes the contact couplings between filaments as an operator: the pattern
    // holds beams, conditions and each contact element's within-particle blocks, fixed for the
    // run (never re-analysed), and the free DOFs of each filament are one block.
    let split: Option<Split> = (linear.matrix_free() && contact.is_some()).then(|| Split {
        free: dofmap.filament_ranges(model),
        dofs: (0..model.filaments.len())
            .map(|f| model.dof_range(f))
            .collect(),
    });
    let t = Instant::now();
    let n_free = system.dofs.n_free();
    let nnz = system.k.nnz();
    let mut outcome = SolveOutcome {
        status: Ok(()),
        q: model.reference.clone(),
        records: Vec::new(),
        iterations: 0,
        cutbacks: 0,
        linear: Default::default(),
        n_free,
        nnz,
        timings: Default::default(),
        condition_dofs,
        contact: Vec::new(),
        analyses: 1,
    };
    if n_free > 0 {
        linear
            .analyse(&system.k, symmetric)
            .map_err(|e| Error::Solver {
                stage: cx.stage_names[0].clone(),
                step: 0,
                lambda: 0.0,
                message: format!("linear solver analysis: {e}"),
            })?;
    }
    timings.analysis += t.elapsed().as_secs_f64();

    // The start state, told to the conditions (incremental conditions keep it).
    {
        let mut q0 = model.reference.clone();
        cx.prescribe(&ls0, &mut q0);
        for c in conditions {
            c.commit(&bcx, &ls0, &q0);
        }
        check_bodies(model, conditions, &bcx, &ls0, &q0, &mut system)?;
    }
    let mut step = 0;
    if let Some(r) = resume {
        if r.q.len() != model.n_dofs() || r.conditions.len() != conditions.len() {
            return Err(Error::model(format!(
                "the checkpoint does not fit this scenario's model: {} DOFs and {} conditions, the model has {} and {}",
                r.q.len(),
                r.conditions.len(),
                model.n_dofs(),
                conditions.len()
            )));
        }
        if r.stage >= stages.len() {
            return Err(Error::model(format!(
                "the checkpoint is in stage {} of a load case with {} stages",
                r.stage + 1,
                stages.len()
            )));
        }
        for (c, st) in conditions.iter().zip(&r.conditions) {
            c.restore(st, &r.q)?;
        }
        if let (Some(c), Some(st)) = (contact.as_deref_mut(), &r.contact) {
            c.restore(st);
        }
        step = r.step;
        outcome.q = r.q.clone();
        outcome.records = r.records.clone();
        outcome.iterations = r.iterations;
        outcome.cutbacks = r.cutbacks;
        // The restarted process has analysed the pattern once more.
        outcome.analyses = r.analyses + 1;
        outcome.contact = r.contact_reports.clone();
        timings.assembly += r.timings.assembly;
        timings.factorization += r.timings.factorization;
        timings.solve += r.timings.solve;
        timings.analysis += r.timings.analysis;
        timings.krylov_iterations += r.timings.krylov_iterations;
    }
    monitor.prepared(&outcome.condition_dofs);
    let n = model.n_dofs();
    let mut r_int = vec![0.0; n];
    let mut f_ext = vec![0.0; n];
    'stages: for (si, stage) in stages.iter().enumerate() {
        let mut lambda = 0.0;
        let mut dl = (1.0 / stage.increments.max(1) as f64).min(stage.max_increment);
        // Last converged increment of this stage, for the secant predictor.
        let mut last_step: Option<(Vec<f64>, f64)> = None;
        // Augmented-Lagrangian passes done at the end of the stage, and whether one is due.
        let (mut passes, mut augmenting) = (0, false);
        if let Some(r) = resume {
            if si < r.stage {
                continue;
            }
            if si == r.stage {
                lambda = r.lambda;
                dl = r.increment;
                last_step = r.predictor.clone();
                (passes, augmenting) = r.augmentation;
            }
        }
        monitor.stage_started(si, stage);
        let mut cut_here = 0;
        while lambda < 1.0 - 1e-12 || augmenting {
            let mut target = (lambda + dl).min(1.0);
            if 1.0 - target < 1e-9 {
                target = 1.0;
            }
            let ls = LoadState {
                stage: si,
                stage_name: &stage.name,
                lambda: target,
            };
            if let Some(c) = contact.as_deref_mut() {
                c.set_stage_contact(stage.contact);
                c.increment_share = (target - lambda) * stage.increments.max(1) as f64;
                c.penalty_factor = stage.penalty_at(target);
                c.regularisation_factor = stage.regularisation_at(target);
                let start = LoadState {
                    stage: si,
                    stage_name: &stage.name,
                    lambda,
                };
                c.detect(model, &outcome.q, &start, &ls, &cx.stage_names);
                let new = if split.is_none() {
                    c.couplings(model.layout.per_node)
                } else {
                    Vec::new()
                };
                // The pattern holds the contact couplings of the increment it was built for,
                // and is kept while it contains the current ones. It is rebuilt from the
                // current couplings alone — not their union with the stale ones — when
                // contacts appear where none were, or when more than a fifth of it has gone
                // stale: the fill-in of couplings no longer there costs every factorisation
                // (the separation starts with every yarn of a column touching every other),
                // and a symbolic analysis costs less than one numeric factorisation.
                let stale = contact_pairs.len() > new.len() + new.len() / 5 + 64;
                if split.is_none() && (!system.contains(&new) || stale) {
                    contact_pairs = new;
                    let all: Vec<[usize; 2]> =
                        base_extra.iter().chain(&contact_pairs).copied().collect();
                    let t = Instant::now();
                    system = System::new(model, dofmap.clone(), &all);
                    outcome.nnz = system.k.nnz();
                    if let Err(e) = linear.analyse(&system.k, symmetric) {
                        // The run ends here with what has converged (summary, state, outputs).
                        outcome.status = Err(Error::Solver {
                            stage: stage.name.clone(),
                            step: step + 1,
                            lambda: target,
                            message: format!(
                                "linear solver analysis of the tangent with the new contact couplings ({} free DOFs, {} stored entries, {} contact elements): {e}",
                                system.dofs.n_free(),
                                system.k.nnz(),
                                c.elements.len()
                            ),
                        });
                        break 'stages;
                    }
                    timings.analysis += t.elapsed().as_secs_f64();
                    outcome.analyses += 1;
                }
            }
            let mut q = outcome.q.clone();
            // The secant predictor would move contacts away from the state they were detected
            // in (possibly out of contact, leaving the first iteration unsupported): not with
            // contact.
            let predictor = settings.predictor && contact.is_none();
            if predictor {
                if let Some((dq, dl_prev)) = &last_step {
                    let f = (target - lambda) / dl_prev;
                    for &d in &system.dofs.free {
                        q[d] += f * dq[d];
                    }
                }
            }
            cx.prescribe(&ls, &mut q);
            let res = newton(
                &cx,
                &ls,
                step + 1,
                &outcome.q,
                &mut q,
                &mut system,
                &mut *linear,
                &mut r_int,
                &mut f_ext,
                contact.as_deref_mut(),
                monitor,
                &mut timings,
                stage.stabilisation.unwrap_or(settings.stabilisation),
                split.as_ref(),
            );
            match res {
                Ok((iterations, residual, energy, stabilisation_force)) => {
                    step += 1;
                    outcome.iterations += iterations;
                    let lambda_before = lambda;
                    lambda = target;
                    let rec = StepRecord {
                        step,
                        stage: si,
                        stage_name: stage.name.clone(),
                        lambda,
                        iterations,
                        residual,
                        energy,
                        cutbacks: cut_here,
                        stabilisation_force,
                        augmentation: if augmenting { passes } else { 0 },
                    };
                    augmenting = false;
                    // Reactions at the converged state: r = f_int − f_ext on prescribed DOFs.
                    let mut reactions = vec![0.0; n];
                    for d in 0..n {
                        if system.dofs.free_of[d] == usize::MAX {
                            reactions[d] = r_int[d] - f_ext[d];
                        }
                    }
                    if predictor {
                        let dq: Vec<f64> = q.iter().zip(&outcome.q).map(|(a, b)| a - b).collect();
                        last_step = Some((dq, target - (lambda_before)));
                    }
                    for c in conditions {
                        c.commit(&bcx, &ls, &q);
                    }
                    outcome.q = q;
                    let elements: &[ContactElement] = match contact.as_deref_mut() {
                        Some(c) => {
                            c.commit();
                            outcome.contact.push(c.report(step));
                            &c.elements
                        }
                        None => &[],
                    };
                    monitor.converged(&rec, &outcome.q, &reactions, elements)?;
                    outcome.records.push(rec);
                    cut_here = 0;
                    if iterations <= settings.easy_iterations {
                        dl = (dl * settings.growth).min(stage.max_increment);
                    }
                    // The stage's end: augmented passes while the penetration is too deep.
                    if let Some(c) = contact.as_deref_mut() {
                        let due = c.settings.augmentation.filter(|aug| {
                            lambda >= 1.0 - 1e-12 && c.full_law() && passes < aug.passes
                        });
                        if let Some(aug) = due {
                            let deepest = c.max_penetration();
                            if deepest > aug.tolerance {
                                passes += 1;
                                augmenting = true;
                                let shifted = c.augment();
                                monitor.augmentation(&stage.name, passes, deepest, shifted, None);
                            }
                        }
                    }
                    if monitor.wants_checkpoints() {
                        let state = SolverState {
                            step,
                            stage: si,
                            lambda,
                            increment: dl,
                            augmentation: (passes, augmenting),
                            q: outcome.q.clone(),
                            predictor: last_step.clone(),
                            conditions: conditions.iter().map(|c| c.state()).collect(),
                            contact: contact.as_deref().map(|c| c.state()),
                            contact_pairs: contact_pairs.clone(),
                            iterations: outcome.iterations,
                            cutbacks: outcome.cutbacks,
                            analyses: outcome.analyses,
                            timings: timings.clone(),
                            contact_reports: outcome.contact.clone(),
                            records: outcome.records.clone(),
                        };
                        monitor.checkpoint(&state)?;
                    }
                }
                Err(StepError::Fatal(reason)) => {
                    outcome.status = Err(Error::Solver {
                        stage: stage.name.clone(),
                        step: step + 1,
                        lambda: target,
                        message: reason,
                    });
                    break 'stages;
                }
                Err(StepError::Interrupted) => {
                    outcome.status = Err(Error::Interrupted {
                        stage: stage.name.clone(),
                        step,
                    });
                    break 'stages;
                }
                Err(StepError::Failed(reason)) if augmenting => {
                    // No smaller step to cut back to: the pass's shifts are undone and the
                    // stage ends at its last equilibrium (the report says how deep it is).
                    augmenting = false;
                    if let Some(c) = contact.as_deref_mut() {
                        c.revert_augmentation();
                        let deepest = outcome
                            .contact
                            .last()
                            .map_or(0.0, |r| r.max_penetration_ratio);
                        monitor.augmentation(&stage.name, passes, deepest, 0, Some(&reason));
                    }
                }
                Err(StepError::Failed(reason)) => {
                    cut_here += 1;
                    outcome.cutbacks += 1;
                    let next = dl / 2.0;
                    if cut_here > settings.max_cutbacks || next < stage.min_increment {
                        outcome.status = Err(Error::Solver {
                            stage: stage.name.clone(),
                            step: step + 1,
                            lambda: target,
                            message: format!(
                                "{reason}; gave up after {} cut-backs (increment {:.3e}, minimum {:.3e})",
                                cut_here - 1,
                                dl,
                                stage.min_increment
                            ),
                        });
                        break 'stages;
                    }
                    monitor.cutback(&stage.name, lambda + dl, lambda + next, &reason);
                    dl = next;
                }
            }
        }
    }
    outcome.linear = linear.stats();
    outcome.timings = timings;
    Ok(outcome)
}

/// Each filament's free and global DOF ranges, when the contact couplings between filaments
/// are applied as an operator rather than assembled.
struct Split {
    free: Vec<std::ops::Range<usize>>,
    dofs: Vec<std::ops::Range<usize>>,
}

enum StepError {
    Failed(String),
    /// A failure no smaller increment can cure (a non-finite residual or tangent at the start
    /// of the run): the run stops at once with the reason.
    Fatal(String),
    Interrupted,
}

fn norm(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

/// Newton–Raphson on one increment from `q_start`. Returns (iterations, residual, energy,
/// largest stabilisation force).
#[allow(clippy::too_many_arguments)]
fn newton(
    cx: &Ctx,
    ls: &LoadState,
    step: usize,
    q_start: &[f64],
    q: &mut [f64],
    system: &mut System,
    linear: &mut dyn crate::linear::SystemSolver,
    r_int: &mut [f64],
    f_ext: &mut [f64],
    mut contact: Option<&mut ContactEngine>,
    monitor: &mut dyn Monitor,
    timings: &mut Timings,
    stabilisation: f64,
    split: Option<&Split>,
) -> std::result::Result<(usize, f64, f64, f64), StepError> {
    let s = cx.settings;
    // Stabilisation of the free DOFs of the filaments: c on centroids, c r² on directors (the
    // same stiffness against a contour point's move r Δd — a section's spin is as soft as a
    // floating centroid: the macro-filament's torsional stiffness is divided by N_f), as
    // (DOF, stiffness, 1 or 1/r: the force at the contour that a director's term stands for).
    let stab: Option<Vec<(usize, f64, f64)>> = (stabilisation > 0.0).then(|| {
        let c = stabilisation
            * cx.model.modulus
            * cx.model
                .filaments
                .iter()
                .map(|f| f.section.radius)
                .fold(f64::INFINITY, f64::min);
        contour_dofs(cx.model, &system.dofs)
            .map(|(d, _, w)| (d, c * w * w, 1.0 / w))
            .collect()
    });
    let mut stab_force = 0.0f64;
    let bcx = cx.bcx();
    let mut e0 = 0.0;
    let mut energy_ok = false;
    let mut first_residual = f64::NAN;
    let nf = system.dofs.n_free();
    let mut rhs = vec![0.0; nf];
    let mut work = vec![0.0; nf];
    let mut node_scratch = Vec::new();
    let mut history: Vec<(usize, usize)> = Vec::new();
    let mut round_off = 0.0;
    let mut frozen = false;
    let mut applied = (1.0, 1.0);
    let mut forcing = super::forcing::Forcing::new();
    let mut last_solve = None;
    // Marquardt damping μ of the tangent (`adaptive_damping`), 0: plain Newton.
    let mut damping = 0.0f64;
    let rmin = cx
        .model
        .filaments
        .iter()
        .map(|f| f.section.radius)
        .fold(f64::INFINITY, f64::min);
    let in_contact = contact.as_ref().is_some_and(|c| !c.elements.is_empty());
    let max_move = s
        .max_correction
        .or(in_contact.then_some(0.5))
        .map(|m| m * rmin);
    for it in 0..=s.max_iterations {
        if monitor.interrupted() {
            return Err(StepError::Interrupted);
        }
        let t = Instant::now();
        let energy = system.assemble(cx.model, q, r_int, true);
        f_ext.iter_mut().for_each(|v| *v = 0.0);
        if split.is_some() {
            if let Some(c) = contact.as_deref_mut() {
                contact_within(cx.model, c, q, system, r_int, true);
            }
        }
        {
            let mut sink = system.sink();
            for c in cx.conditions {
                c.loads(&bcx, ls, q, f_ext, Some(&mut sink));
            }
            if let Some(c) = contact.as_deref_mut().filter(|_| split.is_none()) {
                c.assemble(q, r_int, Some(&mut sink));
            }
            if let Some(dofs) = &stab {
                stab_force = 0.0;
                for &(d, c, to_force) in dofs {
                    let f = c * (q[d] - q_start[d]);
                    r_int[d] += f;
                    stab_force = stab_force.max(f.abs() * to_force);
                    sink.add(d, d, c);
                }
            }
        }
        if let Some(c) = contact.as_deref() {
            // Chatter: the active set keeps changing late in the iterations.
            let active = c.elements.iter().filter(|e| e.normal_force > 0.0).count();
            let sticking = c
                .elements
                .iter()
                .filter(|e| e.normal_force > 0.0 && e.sticking)
                .count();
            history.push((active, sticking));
            let n = history.len();
            let freezing = s.freeze_friction_after <= s.max_iterations;
            if freezing && !frozen && n > 12 && (n - 6..n).all(|i| history[i] != history[i - 1]) {
                return Err(StepError::Failed(format!(
                    "contact status chatters (active/sticking elements changed in each of the last 6 iterations, now {active}/{sticking})"
                )));
            }
        }
        timings.assembly += t.elapsed().as_secs_f64();
        let mut reaction_sq = 0.0;
        for (d, &fi) in system.dofs.free_of.iter().enumerate() {
            if fi == usize::MAX {
                reaction_sq += (r_int[d] - f_ext[d]).powi(2);
            } else {
                rhs[fi] = -(r_int[d] - f_ext[d]);
            }
        }
        let residual = norm(rhs.iter().copied());
        let reference = norm(f_ext.iter().copied()).max(reaction_sq.sqrt());
        if it == 0 && step == 1 {
            super::preflight::finite_start(cx.model, q, r_int, f_ext, &system.k.values)
                .map_err(StepError::Fatal)?;
        }
        if !residual.is_finite() || !energy.is_finite() {
            return Err(StepError::Failed(format!(
                "non-finite residual at iteration {it}"
            )));
        }
        if it == 0 {
            first_residual = residual;
        }
        // Round-off floor of the residual: differences of positions of size |q| carry errors
        // ε|q|, which the stiffness turns into forces of ε·|K_ii|·|q| per DOF. Measured once,
        // at the start of the increment, so that a diverging iterate cannot raise it. It only
        // applies once Newton has iterated (never to accept an unloaded start); below it
        // neither criterion can improve, so the step has converged.
        if it == 0 {
            let kmax = (0..nf)
                .filter_map(|j| system.k.slot(j, j))
                .fold(0.0f64, |m, s| m.max(system.k.values[s].abs()));
            let qmax = system
                .dofs
                .free
                .iter()
                .fold(0.0f64, |m, &d| m.max(q[d].abs()));
            round_off = f64::EPSILON * (nf as f64).sqrt() * kmax * qmax;
        }
        let floor = if it > 0 { round_off } else { 0.0 };
        let force_ok =
            residual <= s.force_tolerance * reference + s.absolute_force_tolerance + floor;
        let largest =
            rhs.iter().enumerate().fold(
                (0, 0.0f64),
                |m, (i, v)| if v.abs() > m.1.abs() { (i, *v) } else { m },
            );
        let largest = (
            system.dofs.free.get(largest.0).copied().unwrap_or(0),
            largest.1,
        );
        monitor.iteration(&IterationInfo {
            stage_name: ls.stage_name,
            step,
            lambda: ls.lambda,
            iteration: it,
            residual,
            reference,
            energy_norm: e0,
            largest,
            applied,
            linear: last_solve,
        });
        if force_ok && (it == 0 || energy_ok) || residual <= floor {
            // A frozen stick/slip status must agree with Coulomb's law at the solution.
            let (vf, vs) = contact
                .as_deref()
                .map_or((0.0, 0.0), |c| c.frozen_violation());
            if vf <= s.friction_status_tolerance && vs <= s.friction_status_tolerance {
                return Ok((it, residual, energy, stab_force));
            }
            // Active-set update: the elements whose frozen status the solution contradicts take
            // the status the law gives them now, and Newton goes on with the new set.
            if let Some(c) = contact.as_deref_mut() {
                c.refreeze();
            }
        }
        if !frozen && it + 1 == s.freeze_friction_after {
            if let Some(c) = contact.as_deref_mut() {
                c.freeze();
                frozen = true;
            }
        }
        if it == s.max_iterations {
            break;
        }
        if it > 2 && residual > 1e6 * first_residual.max(reference) {
            return Err(StepError::Failed(format!(
                "Newton diverged (residual {residual:.3e} at iteration {it}, started at {first_residual:.3e})"
            )));
        }
        if damping > 0.0 {
            for j in 0..nf {
                if let Some(sl) = system.k.slot(j, j) {
                    let v = system.k.values[sl];
                    system.k.values[sl] = v + damping * v.abs();
                }
            }
        }
        let t = Instant::now();
        linear
            .factorize(&system.k)
            .map_err(|e| StepError::Failed(format!("linear solver: {e}")))?;
        timings.factorization += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let r_copy = rhs.clone();
        let cross = match (split, contact.as_deref()) {
            (Some(sp), Some(c)) => {
                Some(c.cross_coupling(&system.dofs.free_of, &system.dofs.free, &sp.free, &sp.dofs))
            }
            _ => None,
        };
        if let Some(op) = &cross {
            // Inexact Newton: the Krylov solve to the forcing term.
            let target = s.force_tolerance * reference + s.absolute_force_tolerance;
            let tolerance = forcing.next(residual, target);
            let rep = linear
                .solve_with(Some(op), &mut rhs, tolerance)
                .map_err(|e| StepError::Failed(format!("linear solver: {e}")))?;
            timings.krylov_iterations += rep.iterations;
            last_solve = Some((rep.iterations, rep.relative_residual));
        } else {
            linear
                .solve(&mut rhs)
                .map_err(|e| StepError::Failed(format!("linear solver: {e}")))?;
        }
        drop(cross);
        // Iterative refinement: the tangent of flexible filaments (bending stiffness orders of
        // magnitude below the axial one) is ill-conditioned, and one refinement step restores
        // the accuracy that the stiff directions need.
        let bnorm = norm(r_copy.iter().copied());
        let refinement = if split.is_some() {
            0
        } else {
            s.refinement_steps
        };
        for _ in 0..refinement {
            system.k.mul_vec(&rhs, &mut work);
            for (w, b) in work.iter_mut().zip(&r_copy) {
                *w = b - *w;
            }
            if norm(work.iter().copied()) <= 1e-14 * bnorm {
                break;
            }
            linear
                .solve(&mut work)
                .map_err(|e| StepError::Failed(format!("linear solver: {e}")))?;
            for (x, w) in rhs.iter_mut().zip(&work) {
                *x += w;
            }
        }
        timings.solve += t.elapsed().as_secs_f64();
        let e = rhs
            .iter()
            .zip(&r_copy)
            .map(|(a, b)| a * b)
            .sum::<f64>()
            .abs();
        if it == 0 {
            e0 = e;
        }
        energy_ok = e <= s.energy_tolerance * e0 || e == 0.0;
        // Bounded corrections: no centroid moves by more than `max_correction` (× the smallest
        // radius) in one iteration, so that a soft mode cannot throw filaments deep into
        // contact. The correction is scaled as a whole (its direction is kept).
        if let Some(limit) = max_move {
            // The largest move of a point of a section: |Δx| of a centroid, r |Δdᵢ| of a
            // director (a contour point moves by Δx + r Δd).
            let largest = largest_section_move(cx.model, &system.dofs, &rhs);
            applied.0 = 1.0;
            if largest > limit {
                let f = limit / largest;
                rhs.iter_mut().for_each(|v| *v *= f);
                applied.0 = f;
            }
        }
        // Line search on the energy slope s(α) = Δqᵀ g(q + αΔq) (g the out-of-balance force):
        // a full step that overshoots the minimum of the energy along Δq (s(1) < −½ s(0), as
        // when a transverse move of a flexible filament stretches its element chords) is cut
        // to the root of s by regula falsi, in at most four evaluations of the residual.
        applied.1 = 1.0;
        if s.line_search {
            let s0: f64 = rhs.iter().zip(&r_copy).map(|(a, b)| a * b).sum();
            if s0 <= 0.0 && s.adaptive_damping && residual > floor {
                // Not a descent direction: no step; the next iteration solves damped (for μ
                // large enough K + μ·diag|K| is positive definite and its correction descends).
                damping = raised(damping);
                applied.1 = 0.0;
                continue;
            }
            if s0 > 0.0 {
                let mut slope =
                    |alpha: f64, trial: &mut Vec<f64>, contact: Option<&mut ContactEngine>| {
                        trial.clear();
                        trial.extend_from_slice(q);
                        let step: Vec<f64> = rhs.iter().map(|v| v * alpha).collect();
                        if s.geometric_update {
                            apply_correction(cx.model, &system.dofs, trial, &step, &mut Vec::new());
                        } else {
                            for (fi, &d) in system.dofs.free.iter().enumerate() {
                                trial[d] += step[fi];
                            }
                        }
                        let g = out_of_balance(
                            cx,
                            ls,
                            q_start,
                            trial,
                            system,
                            contact,
                            stab.as_ref(),
                            split.is_some(),
                        );
                        (
                            rhs.iter().zip(&g).map(|(a, b)| a * b).sum::<f64>(),
                            norm(g.iter().copied()),
                        )
                    };
                let mut trial = Vec::with_capacity(q.len());
                let (s1, g1) = slope(1.0, &mut trial, contact.as_deref_mut());
                // A full step that blows up the residual counts as an overshoot.
                let s1 = if s1.is_finite() { s1 } else { -s0 };
                // Against the increment's first residual: a cap per iteration would let the
                // residual compound (×3 in each of five iterations is ×240).
                let exploded = |g: f64| {
                    s.max_residual_growth
                        .is_some_and(|k| !g.is_finite() || g > (k * first_residual).max(residual))
                };
                if exploded(g1) {
                    // Backtrack by halving until the residual no longer explodes.
                    let mut alpha = 1.0;
                    for _ in 0..8 {
                        alpha *= 0.5;
                        let (_, ga) = slope(alpha, &mut trial, contact.as_deref_mut());
                        if !exploded(ga) {
                            break;
                        }
                    }
                    rhs.iter_mut().for_each(|v| *v *= alpha);
                    applied.1 = alpha;
                } else if s1 < -0.5 * s0 {
                    let (mut lo, mut slo, mut hi, mut shi) = (0.0, s0, 1.0, s1);
                    let mut alpha = 1.0;
                    for _ in 0..4 {
                        alpha = lo + (hi - lo) * slo / (slo - shi);
                        let (sa, _) = slope(alpha, &mut trial, contact.as_deref_mut());
                        if !sa.is_finite() {
                            hi = alpha;
                            shi = -s0;
                            continue;
                        }
                        if sa.abs() <= 0.5 * s0 {
                            break;
                        }
                        if sa > 0.0 {
                            (lo, slo) = (alpha, sa);
                        } else {
                            (hi, shi) = (alpha, sa);
                        }
                    }
                    rhs.iter_mut().for_each(|v| *v *= alpha);
                    applied.1 = alpha;
                }
            }
            if s.adaptive_damping {
                if applied.1 < 0.05 {
                    damping = raised(damping);
                } else if applied.1 == 1.0 && damping > 0.0 {
                    damping /= 10.0;
                    if damping < 1e-8 {
                        damping = 0.0;
                    }
                }
            }
        }
        if s.geometric_update {
            apply_correction(cx.model, &system.dofs, q, &rhs, &mut node_scratch);
        } else {
            for (fi, &d) in system.dofs.free.iter().enumerate() {
                q[d] += rhs[fi];
            }
        }
    }
    Err(StepError::Failed(format!(
        "no convergence in {} Newton iterations",
        s.max_iterations
    )))
}

/// The next Marquardt damping μ after a failed correction: 10⁻⁴ from plain Newton, ×10 after.
fn raised(damping: f64) -> f64 {
    if damping > 0.0 {
        damping * 10.0
    } else {
        1e-4
    }
}

/// Contact evaluated in parallel, its forces and (`tangent`) its within-particle blocks added
/// filament by filament; the blocks between filaments stay with the engine's operator.
fn contact_within(
    model: &Model,
    c: &mut ContactEngine,
    q: &[f64],
    system: &mut System,
    r: &mut [f64],
    tangent: bool,
) {
    c.evaluate_all(q);
    let c = &*c;
    system.add_per_filament(model, r, |f, slice| {
        for (el, side) in c.on_filament(f) {
            el.add_force(Some(side), |d, v| slice.add_force(d, &v));
            if tangent {
                el.add_side_tangent(slice, side);
            }
        }
    });
}

/// The out-of-balance force f_ext − f_int over the free DOFs at `q` (no tangent), for the
/// line search.
#[allow(clippy::too_many_arguments)]
fn out_of_balance(
    cx: &Ctx,
    ls: &LoadState,
    q_start: &[f64],
    q: &[f64],
    system: &mut System,
    contact: Option<&mut ContactEngine>,
    stab: Option<&Vec<(usize, f64, f64)>>,
    split: bool,
) -> Vec<f64> {
    let n = cx.model.n_dofs();
    let mut r_int = vec![0.0; n];
    let mut f_ext = vec![0.0; n];
    system.assemble(cx.model, q, &mut r_int, false);
    let bcx = cx.bcx();
    for c in cx.conditions {
        c.loads(&bcx, ls, q, &mut f_ext, None);
    }
    if let Some(c) = contact {
        if split {
            contact_within(cx.model, c, q, system, &mut r_int, false);
        } else {
            c.assemble(q, &mut r_int, None);
        }
    }
    if let Some(dofs) = stab {
        for &(d, c, _) in dofs {
            r_int[d] += c * (q[d] - q_start[d]);
        }
    }
    system
        .dofs
        .free
        .iter()
        .map(|&d| f_ext[d] - r_int[d])
        .collect()
}

/// The free DOFs of the filaments that move a point of a section's contour, as (DOF, free
/// index, w): w = 1 for a centroid, r for a director (the point moves by Δx + r Δd).
fn contour_dofs<'a>(
    model: &'a Model,
    dofs: &'a super::assembly::DofMap,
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
                DofKind::Director(..) => Some((d, fi, r)),
                DofKind::Other => None,
            }
        })
    })
}

/// Largest |Δx| of a filament centroid or r |Δdᵢ| of a director in a correction.
fn largest_section_move(model: &Model, dofs: &super::assembly::DofMap, dq_free: &[f64]) -> f64 {
    contour_dofs(model, dofs).fold(0.0, |m, (_, fi, w)| m.max(w * dq_free[fi].abs()))
}

/// Every free DOF of a rigid body must be held by some condition: a body nobody constrains
/// would make the tangent singular, so the run stops before its first increment and names it.
pub(super) fn check_bodies(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    bcx: &BcContext,
    ls: &LoadState,
    q: &[f64],
    system: &mut System,
) -> Result<()> {
    if model.bodies.is_empty() {
        return Ok(());
    }
    system.k.values.iter_mut().for_each(|v| *v = 0.0);
    let mut f = vec![0.0; model.n_dofs()];
    {
        let mut sink = system.sink();
        for c in conditions {
            c.loads(bcx, ls, q, &mut f, Some(&mut sink));
        }
    }
    let p = model.layout.per_node;
    for b in &model.bodies {
        for k in 0..p {
            let fi = system.dofs.free_of[b.node * p + k];
            if fi == usize::MAX {
                continue;
            }
            let held = system
                .k
                .slot(fi, fi)
                .is_some_and(|s| system.k.values[s] != 0.0);
            if !held {
                let pos = model.layout.position;
                let what = if (pos..pos + 3).contains(&k) {
                    format!("position component {}", ["x", "y", "z"][k - pos])
                } else {
                    format!("DOF {k}")
                };
                return Err(Error::model(format!(
                    "rigid body '{}': its {what} is free but no condition acts on it (fix it, e.g. with BodyConditions, or link it to its sub-components)",
                    b.name
                )));
            }
        }
    }
    Ok(())
}

/// Applies a Newton correction through the beam model's node update (e.g. the rotational update
/// of directors), node by node; prescribed DOFs receive no correction. `scratch` is reused.
fn apply_correction(
    model: &Model,
    dofs: &super::assembly::DofMap,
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

//! Increment control: the load stages in order, each in increments that grow after easy
//! convergence and are cut back on failure, the secant predictor, the augmented passes at a
//! stage's end, and the state a checkpoint keeps. Each increment's equilibrium is found by
//! the Newton iteration ([`super::iteration`]) over the contributions
//! ([`super::contribution`]) of the problem.

use super::assembly::{DofMap, System};
use super::contribution::{self as part, Contribution};
use super::iteration::{newton, Converged, StepError, Work};
use super::{Newton, Update};
use crate::bc::{BcContext, BoundaryCondition, LoadState};
use crate::contact::element::ContactElement;
use crate::contact::{ContactEngine, ContactReport};
use crate::error::{Error, Result};
use crate::linear::{LinearStats, SystemSolver};
use crate::load::Stage;
use crate::model::Model;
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
    /// The stabilisation's drag ‖c (q − qₙ)‖ at convergence, the residual the unstabilised
    /// problem has there, and max(‖f_ext‖, ‖reactions‖) it is measured against.
    #[serde(default)]
    pub drag: f64,
    #[serde(default)]
    pub reference: f64,
    /// Augmented-Lagrangian pass this equilibrium is (0: an ordinary increment).
    #[serde(default)]
    pub augmentation: usize,
    /// Pairs of filaments (or filament–tool contacts) the increment brought into contact
    /// where its elements did not look, joined at its end
    /// (`ContactSettings::new_pair_detections`).
    #[serde(default)]
    pub new_pairs: usize,
    /// Pairs whose contact zones slid away from the increment's elements, their elements
    /// replaced at its end (`ContactEngine::add_new_pairs`).
    #[serde(default)]
    pub moved_pairs: usize,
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
    /// Consecutive converged increments without difficulty since the last cut-back or growth
    /// (`IncrementControl::converged`).
    #[serde(default)]
    pub streak: usize,
    /// Augmented-Lagrangian passes done at the end of the stage, and whether another one has
    /// been prepared (the shifts updated) and is to be solved.
    #[serde(default)]
    pub augmentation: (usize, bool),
    /// The raise on the stage's scheduled stabilisation for the next increment and the
    /// settling increments done at λ = 1, if any.
    #[serde(default)]
    pub stabilisation: Option<(f64, Option<usize>)>,
    /// The factor (≥ 1) on the settling's drag that its failed increments have set
    /// (`IncrementControl::settle_raise`).
    #[serde(default = "one")]
    pub settle_raise: f64,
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
    /// A stage's last increment left a drag of `ratio` × max(‖f_ext‖, ‖reactions‖): it settles
    /// at λ = 1.
    fn settling(&mut self, _stage: &str, _ratio: f64) {}
    /// Increment `step` of `stage` brought pairs into contact where its elements did not look,
    /// or slid zones away from their elements (`ContactSettings::new_pair_detections`): they
    /// join or are replaced, Newton goes on.
    fn new_pairs(
        &mut self,
        _stage: &str,
        _step: usize,
        _found: crate::contact::engine::NewContacts,
    ) {
    }
    /// Settling ended: at rest, or not (`failed`: a settling increment did not converge, the
    /// stage ends with the last equilibrium; neither: the increments allowed are spent).
    fn settled(&mut self, _stage: &str, _at_rest: bool, _failed: Option<&str>) {}
    /// Step `step` of a loading curve took `passes` passes at its load to come to rest, and
    /// ends with a drag of `ratio` × the reactions.
    fn rested(&mut self, _stage: &str, _step: usize, _passes: usize, _ratio: f64) {}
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
    /// The deepest penetration [× r] a contact detection at the last converged state finds
    /// (`ContactEngine::detected_penetration`; None without contact).
    pub detected_penetration: Option<f64>,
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
    /// Newton corrections solved, those of increments that were cut back and of rest passes
    /// that failed included (the summary's `newton_iterations` counts the converged
    /// increments' only): what the run cost.
    #[serde(default)]
    pub newton_iterations: usize,
}

/// What every part of a solve reads: the model, the conditions, the stages' names, the
/// settings, and how corrections are applied.
pub(crate) struct Ctx<'a> {
    pub model: &'a Model,
    pub conditions: &'a [Box<dyn BoundaryCondition>],
    pub stage_names: Vec<String>,
    pub settings: &'a Newton,
    /// Corrections through the beam model's node update (else added).
    pub rotational: bool,
}

impl<'a> Ctx<'a> {
    fn new(
        model: &'a Model,
        conditions: &'a [Box<dyn BoundaryCondition>],
        stages: &[Stage],
        settings: &'a Newton,
    ) -> Self {
        Ctx {
            model,
            conditions,
            stage_names: stages.iter().map(|s| s.name.clone()).collect(),
            settings,
            rotational: match settings.update {
                Update::Auto => {
                    !(model.layout.linear_frames() && conditions.iter().any(|c| c.ties_directors()))
                }
                Update::Rotational => true,
                Update::Additive => false,
            },
        }
    }
    pub fn bcx(&self) -> BcContext<'_> {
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
    fn load_state<'s>(&'s self, stage: usize, lambda: f64) -> LoadState<'s> {
        LoadState {
            stage,
            stage_name: &self.stage_names[stage],
            lambda,
        }
    }
}

/// Each filament's free and global DOF ranges, when the contact couplings between filaments
/// are applied as an operator rather than assembled.
pub(crate) struct Split {
    pub free: Vec<std::ops::Range<usize>>,
    pub dofs: Vec<std::ops::Range<usize>>,
}

/// Solves the stages in order from the reference configuration (or from a checkpoint).
pub fn solve(
    model: &Model,
    conditions: &[Box<dyn BoundaryCondition>],
    stages: &[Stage],
    settings: &Newton,
    mut contact: Option<&mut ContactEngine>,
    monitor: &mut dyn Monitor,
    resume: Option<&SolverState>,
) -> Result<SolveOutcome> {
    let cx = Ctx::new(model, conditions, stages, settings);
    let mut run = Run::prepare(&cx, contact.as_deref(), resume)?;
    if let Some(r) = resume {
        run.restore(&cx, stages, contact.as_deref_mut(), r)?;
    }
    monitor.prepared(&run.outcome.condition_dofs);
    'stages: for (si, stage) in stages.iter().enumerate() {
        if resume.is_some_and(|r| si < r.stage) {
            continue;
        }
        let mut inc = IncrementControl::start(stage, resume.filter(|r| r.stage == si));
        monitor.stage_started(si, stage);
        while inc.running() {
            let next = run.increment(&cx, si, stage, &mut inc, contact.as_deref_mut(), monitor);
            match next? {
                Ok(()) => {}
                Err(stop) => {
                    run.outcome.status = Err(stop);
                    break 'stages;
                }
            }
        }
    }
    // The contact the last frame shows, and the report's check of it: a detection at the last
    // converged state (which also replaces the elements of a run stopped inside an increment:
    // the converged increment's own are not kept; `ContactEngine::show_converged`).
    if let Some(c) = contact {
        let (si, lambda) = run
            .outcome
            .records
            .last()
            .map_or((0, 0.0), |r| (r.stage, r.lambda));
        let ls = cx.load_state(si, lambda);
        run.outcome.detected_penetration =
            Some(c.show_converged(model, &run.outcome.q, &ls, &cx.stage_names));
    }
    run.outcome.linear = run.linear.stats();
    run.outcome.timings = run.timings;
    Ok(run.outcome)
}

/// The increments of one stage: λ, the next Δλ, the secant predictor's last increment, the
/// cut-backs of the current increment and the augmented passes at the stage's end.
struct IncrementControl {
    lambda: f64,
    dl: f64,
    /// Last converged increment of this stage and its Δλ, for the secant predictor.
    last_step: Option<(Vec<f64>, f64)>,
    /// Augmented-Lagrangian passes done at the end of the stage, and whether one is due.
    passes: usize,
    augmenting: bool,
    /// Cut-backs spent on the current increment.
    cut_here: usize,
    /// Consecutive converged increments that were not hard (at most half of `max_iterations`)
    /// since the last cut-back or growth.
    streak: usize,
    /// Factor (≥ 1) on the stage's scheduled stabilisation, following the increments'
    /// difficulty.
    raise: f64,
    /// Increments at λ = 1 after the stage's last, each anchored at the one before, while the
    /// stabilisation's drag exceeds the force tolerance (stages that end in equilibrium).
    settling: Option<usize>,
    /// Factor (≥ 1, a power of ten) on the settling's drag: a settling increment that fails is
    /// tried again from the same state with ten times the drag — a pseudo-time step cut back
    /// — and the settling goes on from there one decade at a time.
    settle_raise: f64,
}

impl IncrementControl {
    fn start(stage: &Stage, resume: Option<&SolverState>) -> Self {
        let mut c = IncrementControl {
            lambda: 0.0,
            dl: (1.0 / stage.increments.max(1) as f64).min(stage.max_increment),
            last_step: None,
            passes: 0,
            augmenting: false,
            cut_here: 0,
            streak: 0,
            raise: 1.0,
            settling: None,
            settle_raise: 1.0,
        };
        if let Some(r) = resume {
            c.lambda = r.lambda;
            c.dl = r.increment;
            c.streak = r.streak;
            c.last_step = r.predictor.clone();
            (c.passes, c.augmenting) = r.augmentation;
            if let Some((raise, settling)) = r.stabilisation {
                (c.raise, c.settling) = (raise, settling);
            }
            c.settle_raise = r.settle_raise;
        }
        c
    }
    fn running(&self) -> bool {
        self.lambda < 1.0 - 1e-12 || self.augmenting || self.settling.is_some()
    }
    /// The λ the next increment aims at.
    fn target(&self) -> f64 {
        let target = (self.lambda + self.dl).min(1.0);
        if 1.0 - target < 1e-9 {
            1.0
        } else {
            target
        }
    }
    /// After a converged increment: the increment grows when it was easy (up to the stage's
    /// largest), or back towards the stage's nominal size after a cut-back once two increments
    /// in a row have converged without difficulty — the cost of a contact increment (6–20
    /// iterations for a woven cell, whatever its size: the detection renews the statuses) is
    /// never "easy", and a stage would otherwise finish at the size of its first cut-back (the
    /// two-increment rule of Abaqus's automatic incrementation); the stabilisation's
    /// raise follows the increment's difficulty (doubled after a hard one, halved after any
    /// other down to none); at λ = 1 a stage that ends in equilibrium settles while the drag
    /// is above its rest tolerance.
    fn converged(&mut self, conv: &Converged, s: &Newton, stage: &Stage) {
        self.cut_here = 0;
        let hard = conv.iterations > s.max_iterations / 2;
        self.streak = if hard { 0 } else { self.streak + 1 };
        let nominal = (1.0 / stage.increments.max(1) as f64).min(stage.max_increment);
        if conv.iterations <= s.easy_iterations {
            self.dl = (self.dl * s.growth).min(stage.max_increment);
            self.streak = 0;
        } else if self.streak >= RECOVER_AFTER && self.dl < nominal {
            self.dl = (self.dl * s.growth).min(nominal);
            self.streak = 0;
        }
        if stage.stabilisation.is_none() {
            return;
        }
        self.raise = if self.settling.is_some() {
            // At rest: every settling increment starts closer to equilibrium.
            1.0
        } else if conv.iterations > s.max_iterations / 2 {
            (self.raise * 2.0).min(MAX_RAISE)
        } else {
            (self.raise / 2.0).max(1.0)
        };
        if self.lambda < 1.0 - 1e-12 || !stage.ends_in_equilibrium || self.augmenting {
            return;
        }
        let rest = REST * conv.reference;
        self.settling = match self.settling {
            _ if conv.drag.norm <= rest => None,
            Some(n) if n + 1 >= MAX_SETTLING => None,
            Some(n) => Some(n + 1),
            None => Some(0),
        };
        if self.settling.is_none() {
            self.settle_raise = 1.0;
        }
    }
    /// A settling increment that did not converge: tried again from the same state with ten
    /// times its drag (true) when `retry`, unless it was itself such a try (false: the
    /// settling ends).
    fn settling_failed(&mut self, retry: bool) -> bool {
        if !retry || self.cut_here > 0 || self.settle_raise >= MAX_RAISE {
            self.settling = None;
            self.settle_raise = 1.0;
            return false;
        }
        self.cut_here += 1;
        self.settle_raise *= 10.0;
        true
    }
    /// The stabilisation factor of an increment aiming at `target` (None: the solver's).
    fn stabilisation(&self, stage: &Stage, target: f64) -> Option<f64> {
        let (start, end) = stage.stabilisation?;
        let scheduled = stage.stabilisation_at(target)?;
        // Settling: a tenth of the schedule's end for each settling increment, towards the
        // unstabilised equilibrium; a cut-back raises it back.
        let scheduled = match self.settling {
            Some(n) => scheduled * 10f64.powi(-(n as i32 + 1)) * self.settle_raise,
            None => scheduled,
        };
        Some((scheduled * self.raise).min(start.max(end)).max(scheduled))
    }
    /// After a failed increment: halves it, or says why the stage cannot go on.
    fn cut_back(
        &mut self,
        reason: &str,
        s: &Newton,
        stage: &Stage,
    ) -> std::result::Result<f64, String> {
        self.cut_here += 1;
        self.streak = 0;
        if stage.stabilisation.is_some() {
            self.raise = (self.raise * 10.0).min(MAX_RAISE);
        }
        let next = self.dl / 2.0;
        if self.cut_here > s.max_cutbacks || next < stage.min_increment {
            return Err(format!(
                "{reason}; gave up after {} cut-backs (increment {:.3e}, minimum {:.3e})",
                self.cut_here - 1,
                self.dl,
                stage.min_increment
            ));
        }
        self.dl = next;
        Ok(next)
    }
}

fn one() -> f64 {
    1.0
}

/// Converged increments in a row, none hard, after which a cut-back increment grows back.
const RECOVER_AFTER: usize = 2;
/// Settling increments at λ = 1 a stage may take (its end is then reported as it is).
const MAX_SETTLING: usize = 8;
/// Largest raise of a stage's scheduled stabilisation (never above the stage's start value).
const MAX_RAISE: f64 = 1e3;
/// The drag at rest, relative to the reactions.
const REST: f64 = 1e-3;
/// Passes at one load a loading curve's increment may take to come to rest.
const MAX_REST_PASSES: usize = 8;

/// A solve in progress: the system and its solver, the contact pattern of a direct solve, the
/// outcome so far.
struct Run {
    system: System,
    dofmap: DofMap,
    /// Node pairs the conditions couple (beyond the elements').
    base_extra: Vec<[usize; 2]>,
    /// The contact couplings in the tangent's pattern (direct solves).
    contact_pairs: Vec<[usize; 2]>,
    symmetric: bool,
    linear: Box<dyn SystemSolver>,
    split: Option<Split>,
    timings: Timings,
    outcome: SolveOutcome,
    step: usize,
    r_int: Vec<f64>,
    f_ext: Vec<f64>,
}

/// The outcome of an increment for the stage loop: go on (`Ok(())`) or stop the run with this
/// status (`Err`), keeping what has converged; an `Err` of the outer result is a failure to
/// write (a monitor's).
type Flow = Result<std::result::Result<(), Error>>;

impl Run {
    /// The prescribed DOF set (fixed for the whole run), the system's pattern and its analysis,
    /// and the start state told to the conditions.
    fn prepare(
        cx: &Ctx,
        contact: Option<&ContactEngine>,
        resume: Option<&SolverState>,
    ) -> Result<Self> {
        let (model, conditions, bcx) = (cx.model, cx.conditions, cx.bcx());
        for c in conditions {
            c.check(&bcx)?;
        }
        let ls0 = cx.load_state(0, 0.0);
        let (condition_dofs, all) = prescribed_set(cx, &ls0)?;
        let dofmap = DofMap::new(model.n_dofs(), &all);
        let mut base_extra: Vec<[usize; 2]> =
            conditions.iter().flat_map(|c| c.couplings(&bcx)).collect();
        // Sliding elements interpolate the other filament over four consecutive nodes
        // (`contact::sliding::Window`): each filament's band holds nodes up to three apart, so
        // that their within-particle blocks are assembled (and precondition a matrix-free
        // solve) like a beam's.
        if contact.is_some_and(|c| {
            c.settings.between_filaments
                && c.settings.point == crate::contact::element::ContactPoint::Closest
        }) {
            for fil in &model.filaments {
                let nodes = fil.first_node..fil.first_node + fil.n_nodes;
                for n in nodes.clone() {
                    for d in 2..=3 {
                        if nodes.contains(&(n + d)) {
                            base_extra.push([n, n + d]);
                        }
                    }
                }
            }
        }
        let contact_pairs: Vec<[usize; 2]> =
            resume.map(|r| r.contact_pairs.clone()).unwrap_or_default();
        let all: Vec<[usize; 2]> = base_extra.iter().chain(&contact_pairs).copied().collect();
        let mut system = System::new(model, dofmap.clone(), &all);
        let symmetric =
            conditions.iter().all(|c| c.symmetric()) && contact.is_none_or(|c| c.symmetric());
        let mut linear = cx
            .settings
            .linear
            .instantiate_for(&crate::linear::SystemKind {
                n_free: dofmap.n_free(),
                filament_contact: contact.is_some_and(|c| c.settings.between_filaments),
            });
        // A solver that takes the contact couplings between filaments as an operator: the
        // pattern holds beams, conditions and each contact element's within-particle blocks,
        // fixed for the run (never re-analysed), and the free DOFs of each filament are one
        // block.
        let split = (linear.matrix_free() && contact.is_some()).then(|| Split {
            free: dofmap.filament_ranges(model),
            dofs: (0..model.filaments.len())
                .map(|f| model.dof_range(f))
                .collect(),
        });
        if let Some(sp) = &split {
            linear.set_blocks(&sp.free);
            linear.set_coarse(dofmap.coarse_space(model));
        }
        let t = Instant::now();
        let (n_free, nnz) = (system.dofs.n_free(), system.k.nnz());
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
        let mut timings = Timings::default();
        timings.analysis += t.elapsed().as_secs_f64();
        // The start state, told to the conditions (incremental conditions keep it).
        let mut q0 = model.reference.clone();
        cx.prescribe(&ls0, &mut q0);
        for c in conditions {
            c.commit(&bcx, &ls0, &q0);
        }
        check_bodies(model, conditions, &bcx, &ls0, &q0, &mut system)?;
        let n = model.n_dofs();
        Ok(Run {
            system,
            dofmap,
            base_extra,
            contact_pairs,
            symmetric,
            linear,
            split,
            timings,
            outcome: SolveOutcome {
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
                detected_penetration: None,
            },
            step: 0,
            r_int: vec![0.0; n],
            f_ext: vec![0.0; n],
        })
    }

    /// Continues from a checkpoint: its state, the conditions' and the contact's histories.
    fn restore(
        &mut self,
        cx: &Ctx,
        stages: &[Stage],
        contact: Option<&mut ContactEngine>,
        r: &SolverState,
    ) -> Result<()> {
        let (model, conditions) = (cx.model, cx.conditions);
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
        if let (Some(c), Some(st)) = (contact, &r.contact) {
            c.restore(st);
        }
        let o = &mut self.outcome;
        self.step = r.step;
        o.q = r.q.clone();
        o.records = r.records.clone();
        o.iterations = r.iterations;
        o.cutbacks = r.cutbacks;
        // The restarted process has analysed the pattern once more.
        o.analyses = r.analyses + 1;
        o.contact = r.contact_reports.clone();
        let t = &mut self.timings;
        t.assembly += r.timings.assembly;
        t.factorization += r.timings.factorization;
        t.solve += r.timings.solve;
        t.analysis += r.timings.analysis;
        t.krylov_iterations += r.timings.krylov_iterations;
        t.newton_iterations += r.timings.newton_iterations;
        Ok(())
    }

    /// One increment of stage `si` towards `inc.target()`: contact detection, Newton, and the
    /// increment control's answer to its outcome.
    fn increment(
        &mut self,
        cx: &Ctx,
        si: usize,
        stage: &Stage,
        inc: &mut IncrementControl,
        mut contact: Option<&mut ContactEngine>,
        monitor: &mut dyn Monitor,
    ) -> Flow {
        // Stopped between increments (`--max-steps`, or a signal): before the next detection,
        // so that the contact elements are still the converged increment's.
        if monitor.interrupted() {
            return Ok(Err(Error::Interrupted {
                stage: stage.name.clone(),
                step: self.step,
            }));
        }
        let target = inc.target();
        let ls = cx.load_state(si, target);
        // The secant predictor would move contacts away from the state they were detected in
        // (possibly out of contact, leaving the first iteration unsupported): not with contact.
        let predictor = cx.settings.predictor && contact.is_none();
        let (mut q, anchor) = self.first_guess(cx, inc, &ls, predictor);
        if let Some(c) = contact.as_deref_mut() {
            // Detected at the last converged state, or, when the conditions predicted the
            // increment's motion (the twist's helices), at that prediction: an element's normal
            // is fixed for the increment, and a pair turned with its section by a quarter turn
            // (the paper's twist increment at the 20 mm yarns' ends) would measure its gap along
            // a normal 45° off; pairs of macro-filaments drawn in along a helix by different
            // amounts would pair material points that have moved apart.
            let detected = if anchor.is_some() {
                self.detect(cx, si, stage, inc, &ls, c, &q)
            } else {
                let last = std::mem::take(&mut self.outcome.q);
                let d = self.detect(cx, si, stage, inc, &ls, c, &last);
                self.outcome.q = last;
                d
            };
            if let Err(stop) = detected {
                return Ok(Err(stop));
            }
        }
        let stabilisation = inc
            .stabilisation(stage, target)
            .unwrap_or(cx.settings.stabilisation);
        let (mut res, zones_moving) = match self.solve_and_place(
            cx,
            si,
            stage,
            inc,
            &ls,
            &mut q,
            anchor.as_deref(),
            contact.as_deref_mut(),
            stabilisation,
            monitor,
        ) {
            Ok(r) => r,
            Err(stop) => return Ok(Err(stop)),
        };
        if let (Ok(conv), true) = (&mut res, stage.increments_at_rest && !inc.augmenting) {
            if let Err(stop) = self.come_to_rest(
                cx,
                stage,
                &ls,
                &mut q,
                conv,
                stabilisation,
                contact.as_deref_mut(),
                monitor,
            ) {
                return Ok(Err(stop));
            }
        }
        match res {
            Ok(conv) => self.accept(
                cx, si, stage, inc, &ls, q, conv, predictor, contact, monitor,
            ),
            Err(StepError::Fatal(message)) => Ok(Err(Error::Solver {
                stage: stage.name.clone(),
                step: self.step + 1,
                lambda: target,
                message,
            })),
            Err(StepError::Interrupted) => Ok(Err(Error::Interrupted {
                stage: stage.name.clone(),
                step: self.step,
            })),
            Err(StepError::Failed(reason)) => {
                let retry = !zones_moving;
                self.failed(cx, stage, inc, target, (reason, retry), contact, monitor)
            }
        }
    }

    /// The increment's first iterate: the last converged state, moved along the last
    /// increment (the secant predictor) when `predictor`, else by the conditions' kinematic
    /// predictions ([`crate::bc::BoundaryCondition::predict`]), with the load's prescribed
    /// values; and, when the conditions predicted a motion, that predicted state as the
    /// stabilisation's anchor. A twist turns the yarns' ends by a quarter of a turn per
    /// increment: anchored at the last state the stabilisation holds the yarns' interiors
    /// where they were, and the twist ends wound up within a millimetre of the ends (the
    /// 2 × 2 × 7 cell: its sections' turn at mid-length 0°, a drag of 56 % of the reactions),
    /// where anchored at the prediction it holds only the departure from the uniform twist.
    fn first_guess(
        &self,
        cx: &Ctx,
        inc: &IncrementControl,
        ls: &LoadState,
        predictor: bool,
    ) -> (Vec<f64>, Option<Vec<f64>>) {
        let mut q = self.outcome.q.clone();
        let mut anchor = None;
        if let (true, Some((dq, dl_prev))) = (predictor, &inc.last_step) {
            let f = (ls.lambda - inc.lambda) / dl_prev;
            // The free DOFs, and the stored orientations of rotational DOFs (which are
            // not unknowns but move with the rotations; prescribed ones are reset below).
            for &d in self.system.dofs.free.iter().chain(&cx.model.state_dofs()) {
                q[d] += f * dq[d];
            }
        } else {
            // The conditions' own kinematics of the increment (a twist turns the yarns'
            // sections with their ends): a first guess that a contact detected at the start
            // follows, since it moves the sections it carries rigidly.
            let from = cx.load_state(ls.stage, inc.lambda);
            for c in cx.conditions {
                c.predict(&cx.bcx(), &from, ls, &mut q);
            }
            if q != self.outcome.q {
                anchor = Some(q.clone());
            }
        }
        cx.prescribe(ls, &mut q);
        (q, anchor)
    }

    /// The increment's Newton solve and the passes after it, and whether zones were still
    /// moving: contacts the increment made where its elements did not look, and zones that
    /// slid away from their elements, detected at its end, joined or replaced, and Newton on
    /// (`ContactSettings::new_pair_detections`). An increment whose last detection still
    /// finds zones moving is not an equilibrium of its elements: it fails (cut back, or the
    /// settling ends at the last equilibrium). One whose passes are spent on new zones only
    /// is accepted with its last solve's elements (the next detection starts from there).
    #[allow(clippy::too_many_arguments)]
    fn solve_and_place(
        &mut self,
        cx: &Ctx,
        si: usize,
        stage: &Stage,
        inc: &IncrementControl,
        ls: &LoadState,
        q: &mut [f64],
        anchor: Option<&[f64]>,
        mut contact: Option<&mut ContactEngine>,
        stabilisation: f64,
        monitor: &mut dyn Monitor,
    ) -> std::result::Result<(std::result::Result<Converged, StepError>, bool), Error> {
        let (mut passes, mut most_moved) = (0, Vec::new());
        // What the passes before added: Newton iterations, pairs joined and replaced.
        let mut before: Option<(usize, usize, usize)> = None;
        loop {
            let res = self
                .solve(
                    cx,
                    ls,
                    q,
                    anchor,
                    contact.as_deref_mut(),
                    stabilisation,
                    monitor,
                )
                .map(|mut conv| {
                    if let Some((done, joined, moved)) = before {
                        conv.iterations += done;
                        conv.new_pairs = joined;
                        conv.moved_pairs = moved;
                    }
                    conv
                });
            let (Ok(conv), Some(c)) = (&res, contact.as_deref_mut()) else {
                return Ok((res, false));
            };
            if passes >= c.settings.new_pair_detections
                || !c.detects_new_pairs()
                || !c.may_have_new_pairs(cx.model, &self.outcome.q, q)
            {
                return Ok((res, false));
            }
            passes += 1;
            let start = cx.load_state(si, inc.lambda);
            let added = c.add_new_pairs(cx.model, q, &self.outcome.q, &start, ls, &cx.stage_names);
            if !added.any() {
                return Ok((res, false));
            }
            monitor.new_pairs(&stage.name, self.step + 1, added);
            if passes == c.settings.new_pair_detections && added.replaced > 0 {
                let reason = format!(
                    "contact zones of {} pairs still sliding away from their elements after {passes} detections",
                    added.replaced
                );
                return Ok((Err(StepError::Failed(reason)), true));
            }
            // Two placements of a pair's elements answering each other: the same zone found
            // stale by the same gaps two passes apart. The passes left would repeat them.
            most_moved.push(added.most_moved);
            if let [.., Some(then), _, Some(now)] = most_moved[..] {
                if repeats(&then, &now) {
                    let reason = format!(
                        "the elements of a contact pair alternate between two placements (detections {} and {passes} found it stale alike)",
                        passes - 2
                    );
                    return Ok((Err(StepError::Failed(reason)), true));
                }
            }
            self.fit_pattern(cx, stage, ls, c)?;
            before = Some((
                conv.iterations,
                conv.new_pairs + added.joined,
                conv.moved_pairs + added.replaced,
            ));
        }
    }

    /// Newton on the increment's contributions — elements, contact, conditions and the
    /// stabilisation `stabilisation` anchored at `anchor` (the last converged state by
    /// default) — from `q`.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &mut self,
        cx: &Ctx,
        ls: &LoadState,
        q: &mut [f64],
        anchor: Option<&[f64]>,
        contact: Option<&mut ContactEngine>,
        stabilisation: f64,
        monitor: &mut dyn Monitor,
    ) -> std::result::Result<Converged, StepError> {
        let mut parts = contributions(
            cx,
            ls,
            &self.system.dofs,
            contact,
            self.split.as_ref(),
            stabilisation,
            anchor.unwrap_or(&self.outcome.q),
        );
        newton(
            cx,
            ls,
            self.step + 1,
            q,
            &mut parts,
            &mut self.system,
            &mut *self.linear,
            Work {
                r_int: &mut self.r_int,
                f_ext: &mut self.f_ext,
            },
            monitor,
            &mut self.timings,
        )
    }

    /// A loading curve's increment brought to rest (`Stage::increments_at_rest`): after the
    /// Newton solve whose drag is anchored at the increment's start, passes at the same load,
    /// each anchored at the one before and with its contact detected where the one before
    /// ended, while the drag — the unstabilised residual at the converged state — is above
    /// [`REST`] of the reactions. A proximal-point iteration: at its fixed point the drag
    /// vanishes, and along a mode with no stiffness (a macro-filament floating at zero gap in
    /// its bundle) a pass moves by the force over c, as far as the force drives it, so the
    /// state reached is an equilibrium of the loads and of the contact found, not of the drag.
    /// Each pass tries a tenth of the last factor that converged (a stiff mode then comes to
    /// rest in one pass); a pass that fails is dropped and the next one keeps that factor (a
    /// proximal step of the size that worked); two failures in a row, or [`MAX_REST_PASSES`],
    /// end the passes, and the increment keeps the last converged state with its drag in the
    /// record.
    #[allow(clippy::too_many_arguments)]
    fn come_to_rest(
        &mut self,
        cx: &Ctx,
        stage: &Stage,
        ls: &LoadState,
        q: &mut Vec<f64>,
        conv: &mut Converged,
        stabilisation: f64,
        mut contact: Option<&mut ContactEngine>,
        monitor: &mut dyn Monitor,
    ) -> std::result::Result<(), Error> {
        let (mut c, mut passes, mut failed) = (stabilisation, 0, 0);
        while c > 0.0 && conv.drag.norm > REST * conv.reference && passes < MAX_REST_PASSES {
            passes += 1;
            let trying = if failed > 0 { c } else { c / 10.0 };
            let anchor = q.clone();
            let mut trial = q.clone();
            let kept = contact.as_deref_mut().map(|ce| ce.set_aside());
            // The residual's parts at the last converged state, which `accept` takes the
            // reactions from: a failed pass leaves its last iterate's.
            let parts = (self.r_int.clone(), self.f_ext.clone());
            if let Some(ce) = contact.as_deref_mut() {
                ce.increment_share = 0.0;
                ce.detect(cx.model, q, ls, ls, &cx.stage_names);
                self.fit_pattern(cx, stage, ls, ce)?;
            }
            match self.solve(
                cx,
                ls,
                &mut trial,
                Some(&anchor),
                contact.as_deref_mut(),
                trying,
                monitor,
            ) {
                Ok(next) => {
                    let (first, joined) = (conv.iterations, conv.new_pairs);
                    let rest = conv.rest_iterations + next.iterations;
                    *conv = next;
                    (conv.iterations, conv.new_pairs, conv.rest_iterations) = (first, joined, rest);
                    *q = trial;
                    (c, failed) = (trying, 0);
                }
                Err(StepError::Failed(_)) => {
                    // The elements of the last converged state, as they were evaluated there.
                    if let (Some(ce), Some(kept)) = (contact.as_deref_mut(), kept) {
                        ce.put_back(kept);
                    }
                    (self.r_int, self.f_ext) = parts;
                    failed += 1;
                    if failed == 2 {
                        break;
                    }
                }
                Err(StepError::Fatal(message)) => {
                    return Err(Error::Solver {
                        stage: stage.name.clone(),
                        step: self.step + 1,
                        lambda: ls.lambda,
                        message,
                    })
                }
                Err(StepError::Interrupted) => {
                    return Err(Error::Interrupted {
                        stage: stage.name.clone(),
                        step: self.step,
                    })
                }
            }
        }
        if passes > 0 {
            monitor.rested(
                &stage.name,
                self.step + 1,
                passes,
                conv.drag.norm / conv.reference.max(f64::MIN_POSITIVE),
            );
        }
        Ok(())
    }

    /// An increment that did not converge: an augmented pass ends the stage with its shifts
    /// undone, a settling increment is tried again with more drag (`retry`: Newton did not
    /// converge; zones that slide away from their fixed elements are not helped by it) or ends
    /// the stage at its last equilibrium, any other is cut back.
    #[allow(clippy::too_many_arguments)]
    fn failed(
        &mut self,
        cx: &Ctx,
        stage: &Stage,
        inc: &mut IncrementControl,
        target: f64,
        (reason, retry): (String, bool),
        contact: Option<&mut ContactEngine>,
        monitor: &mut dyn Monitor,
    ) -> Flow {
        if inc.augmenting {
            // No smaller step to cut back to: the pass's shifts are undone and the stage
            // ends at its last equilibrium (the report says how deep it is).
            inc.augmenting = false;
            if let Some(c) = contact {
                c.revert_augmentation();
                let deepest = self
                    .outcome
                    .contact
                    .last()
                    .map_or(0.0, |r| r.max_penetration_ratio);
                monitor.augmentation(&stage.name, inc.passes, deepest, 0, Some(&reason));
            }
            return Ok(Ok(()));
        }
        if inc.settling.is_some() {
            // The load does not change while settling: its pseudo-time step is cut back once
            // (ten times the drag, from the same state); a second failure ends the stage with
            // its last equilibrium, whose drag summary.json reports.
            if inc.settling_failed(retry) {
                self.outcome.cutbacks += 1;
                monitor.cutback(&stage.name, inc.lambda, inc.lambda, &reason);
            } else {
                monitor.settled(&stage.name, false, Some(&reason));
            }
            return Ok(Ok(()));
        }
        self.outcome.cutbacks += 1;
        let from = inc.lambda + inc.dl;
        match inc.cut_back(&reason, cx.settings, stage) {
            Ok(next) => {
                monitor.cutback(&stage.name, from, inc.lambda + next, &reason);
                Ok(Ok(()))
            }
            Err(message) => Ok(Err(Error::Solver {
                stage: stage.name.clone(),
                step: self.step + 1,
                lambda: target,
                message,
            })),
        }
    }

    /// The increment's contact elements, detected at `state` (the last converged state, or the
    /// conditions' prediction of the increment); with a direct
    /// solver, the tangent's pattern rebuilt when it no longer holds their couplings.
    fn detect(
        &mut self,
        cx: &Ctx,
        si: usize,
        stage: &Stage,
        inc: &IncrementControl,
        ls: &LoadState,
        c: &mut ContactEngine,
        state: &[f64],
    ) -> std::result::Result<(), Error> {
        c.set_stage_contact(stage.contact);
        c.increment_share = (ls.lambda - inc.lambda) * stage.increments.max(1) as f64;
        c.penalty_factor = stage.penalty_at(ls.lambda);
        c.regularisation_factor = stage.regularisation_at(ls.lambda);
        c.friction_factor = if stage.friction { 1.0 } else { 0.0 };
        c.crossing_sampling = stage.crossing_sampling;
        c.replace_moved_zones = stage.replace_moved_zones;
        let start = cx.load_state(si, inc.lambda);
        c.detect(cx.model, state, &start, ls, &cx.stage_names);
        if crate::memory::enabled() {
            let n = c.elements.len();
            let size = std::mem::size_of::<crate::contact::element::ContactElement>();
            eprintln!(
                "      memory {n} contact elements × {size} B = {:.1} MB",
                (n * size) as f64 / (1 << 20) as f64
            );
        }
        crate::memory::mark("detection");
        self.fit_pattern(cx, stage, ls, c)
    }

    /// With a direct solver, the tangent's pattern rebuilt (and analysed) when it no longer
    /// holds the contact elements' couplings.
    fn fit_pattern(
        &mut self,
        cx: &Ctx,
        stage: &Stage,
        ls: &LoadState,
        c: &ContactEngine,
    ) -> std::result::Result<(), Error> {
        if self.split.is_some() {
            return Ok(());
        }
        let new = c.couplings(cx.model.layout.per_node);
        // The pattern holds the contact couplings of the increment it was built for, and is
        // kept while it contains the current ones. It is rebuilt from the current couplings
        // alone — not their union with the stale ones — when contacts appear where none were,
        // or when more than a fifth of it has gone stale: the fill-in of couplings no longer
        // there costs every factorisation (the separation starts with every yarn of a column
        // touching every other), and a symbolic analysis costs less than one numeric
        // factorisation.
        let stale = self.contact_pairs.len() > new.len() + new.len() / 5 + 64;
        if self.system.contains(&new) && !stale {
            return Ok(());
        }
        self.contact_pairs = new;
        let all: Vec<[usize; 2]> = self
            .base_extra
            .iter()
            .chain(&self.contact_pairs)
            .copied()
            .collect();
        let t = Instant::now();
        self.system = System::new(cx.model, self.dofmap.clone(), &all);
        self.outcome.nnz = self.system.k.nnz();
        if let Err(e) = self.linear.analyse(&self.system.k, self.symmetric) {
            // The run ends here with what has converged (summary, state, outputs).
            return Err(Error::Solver {
                stage: stage.name.clone(),
                step: self.step + 1,
                lambda: ls.lambda,
                message: format!(
                    "linear solver analysis of the tangent with the new contact couplings ({} free DOFs, {} stored entries, {} contact elements): {e}",
                    self.system.dofs.n_free(),
                    self.system.k.nnz(),
                    c.elements.len()
                ),
            });
        }
        self.timings.analysis += t.elapsed().as_secs_f64();
        self.outcome.analyses += 1;
        Ok(())
    }

    /// A converged increment: its record and reactions, the conditions' and the contact's
    /// histories committed, the monitor told, the next increment's size, an augmented pass
    /// prepared when the stage's end asks for one, and the checkpoint.
    #[allow(clippy::too_many_arguments)]
    fn accept(
        &mut self,
        cx: &Ctx,
        si: usize,
        stage: &Stage,
        inc: &mut IncrementControl,
        ls: &LoadState,
        q: Vec<f64>,
        conv: Converged,
        predictor: bool,
        mut contact: Option<&mut ContactEngine>,
        monitor: &mut dyn Monitor,
    ) -> Flow {
        self.step += 1;
        self.outcome.iterations += conv.iterations + conv.rest_iterations;
        let lambda_before = inc.lambda;
        inc.lambda = ls.lambda;
        let rec = StepRecord {
            step: self.step,
            stage: si,
            stage_name: stage.name.clone(),
            lambda: inc.lambda,
            iterations: conv.iterations + conv.rest_iterations,
            residual: conv.residual,
            energy: conv.energy,
            cutbacks: inc.cut_here,
            stabilisation_force: conv.drag.largest,
            drag: conv.drag.norm,
            reference: conv.reference,
            augmentation: if inc.augmenting { inc.passes } else { 0 },
            new_pairs: conv.new_pairs,
            moved_pairs: conv.moved_pairs,
        };
        inc.augmenting = false;
        // Reactions at the converged state: r = f_int − f_ext on prescribed DOFs.
        let free_of = &self.system.dofs.free_of;
        let reactions: Vec<f64> = (0..q.len())
            .map(|d| {
                if free_of[d] == usize::MAX {
                    self.r_int[d] - self.f_ext[d]
                } else {
                    0.0
                }
            })
            .collect();
        if predictor {
            let dq: Vec<f64> = q.iter().zip(&self.outcome.q).map(|(a, b)| a - b).collect();
            inc.last_step = Some((dq, ls.lambda - lambda_before));
        }
        let bcx = cx.bcx();
        for c in cx.conditions {
            c.commit(&bcx, ls, &q);
        }
        self.outcome.q = q;
        let elements: &[ContactElement] = match contact.as_deref_mut() {
            Some(c) => {
                c.commit();
                self.outcome.contact.push(c.report(self.step));
                &c.elements
            }
            None => &[],
        };
        monitor.converged(&rec, &self.outcome.q, &reactions, elements)?;
        self.outcome.records.push(rec);
        let settling = inc.settling;
        inc.converged(&conv, cx.settings, stage);
        match (settling, inc.settling) {
            (Some(_), None) => {
                let at_rest = conv.drag.norm <= REST * conv.reference;
                monitor.settled(&stage.name, at_rest, None)
            }
            (None, Some(_)) => monitor.settling(&stage.name, conv.drag.norm / conv.reference),
            _ => {}
        }
        if let Some(c) = contact.as_deref_mut() {
            augmentation_due(c, inc, &stage.name, monitor);
        }
        if monitor.wants_checkpoints() {
            let state = self.checkpoint(cx, si, inc, contact.as_deref());
            monitor.checkpoint(&state)?;
        }
        Ok(Ok(()))
    }

    /// Everything a restart needs after the increment just converged.
    fn checkpoint(
        &self,
        cx: &Ctx,
        si: usize,
        inc: &IncrementControl,
        contact: Option<&ContactEngine>,
    ) -> SolverState {
        let o = &self.outcome;
        SolverState {
            step: self.step,
            stage: si,
            lambda: inc.lambda,
            increment: inc.dl,
            streak: inc.streak,
            augmentation: (inc.passes, inc.augmenting),
            stabilisation: Some((inc.raise, inc.settling)),
            settle_raise: inc.settle_raise,
            q: o.q.clone(),
            predictor: inc.last_step.clone(),
            conditions: cx.conditions.iter().map(|c| c.state()).collect(),
            contact: contact.map(|c| c.state()),
            contact_pairs: self.contact_pairs.clone(),
            iterations: o.iterations,
            cutbacks: o.cutbacks,
            analyses: o.analyses,
            timings: self.timings.clone(),
            contact_reports: o.contact.clone(),
            records: o.records.clone(),
        }
    }
}

/// The contributions of an increment, in the order their terms are summed (the order fixes the
/// round-off, hence the digits of a run): the beam elements, the contact's within-filament part
/// when its couplings are applied as an operator, the conditions, the assembled contact
/// otherwise, the stabilisation.
fn contributions<'a, 'e: 'a>(
    cx: &'a Ctx,
    ls: &'a LoadState,
    dofs: &DofMap,
    contact: Option<&'a mut ContactEngine<'e>>,
    split: Option<&'a Split>,
    stabilisation: f64,
    q_start: &'a [f64],
) -> Vec<Box<dyn Contribution + 'a>> {
    let s = cx.settings;
    let mut parts: Vec<Box<dyn Contribution + 'a>> =
        vec![Box::new(part::Elements { model: cx.model })];
    let contact = contact.map(|engine| {
        // Statuses are frozen only for a law that has them (friction, a kink at contact).
        let freezing = s.freeze_friction_after <= s.max_iterations && engine.has_statuses();
        Box::new(part::Contact::new(
            engine,
            cx.model,
            split,
            freezing.then_some(s.freeze_friction_after),
            s.friction_status_tolerance,
        )) as Box<dyn Contribution + 'a>
    });
    let mut later = None;
    if let Some(c) = contact {
        if split.is_some() {
            parts.push(c);
        } else {
            later = Some(c);
        }
    }
    parts.push(Box::new(part::Conditions {
        conditions: cx.conditions,
        cx: cx.bcx(),
        ls,
    }));
    parts.extend(later);
    if let Some(st) = part::Stabilisation::new(cx.model, dofs, stabilisation, q_start) {
        parts.push(Box::new(st));
    }
    parts
}

/// At the stage's end with the full contact law: an augmented (Uzawa) pass prepared while the
/// deepest penetration exceeds the tolerance, up to the allowed number of passes.
fn augmentation_due(
    c: &mut ContactEngine,
    inc: &mut IncrementControl,
    stage: &str,
    monitor: &mut dyn Monitor,
) {
    let due = c
        .settings
        .augmentation
        .filter(|aug| inc.lambda >= 1.0 - 1e-12 && c.full_law() && inc.passes < aug.passes);
    if let Some(aug) = due {
        let deepest = c.max_penetration();
        if deepest > aug.tolerance {
            inc.passes += 1;
            inc.augmenting = true;
            let shifted = c.augment();
            monitor.augmentation(stage, inc.passes, deepest, shifted, None);
        }
    }
}

/// Every condition's prescribed DOFs at the start (labelled), and all of them; a DOF two
/// conditions prescribe is refused ([`super::preflight::prescribed_dofs`], the check
/// `tela check` makes too).
fn prescribed_set(
    cx: &Ctx,
    ls0: &LoadState,
) -> Result<(Vec<(Option<String>, Vec<usize>)>, Vec<usize>)> {
    let bcx = cx.bcx();
    let all = super::preflight::prescribed_dofs(cx.model, cx.conditions, &bcx, ls0)?;
    let condition_dofs = cx
        .conditions
        .iter()
        .map(|c| {
            let mut out = Vec::new();
            c.prescribed(&bcx, ls0, &mut out);
            (
                c.label().map(str::to_string),
                out.iter().map(|x| x.0).collect(),
            )
        })
        .collect();
    Ok((condition_dofs, all))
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

/// Whether two passes found the same zone stale by the same gaps (within 10⁻⁴ r) at the same
/// place (within 10⁻³ r): the replacements cycle. A zone still converging towards its place
/// moves by more between passes two apart.
fn repeats(
    then: &crate::contact::engine::MovedZone,
    now: &crate::contact::engine::MovedZone,
) -> bool {
    then.pair == now.pair
        && (then.fresh_gap - now.fresh_gap).abs() <= 1e-4
        && (then.kept_gap - now.kept_gap).abs() <= 1e-4
        && (then.at - now.at).norm() <= 1e-3 * now.radius
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::StageContact;

    /// A cycle of replacements is the same pair found stale at the same place by the same
    /// gaps two passes apart; a zone that still moves, deepens or is another pair's is not.
    #[test]
    fn replacements_cycle_only_when_a_zone_repeats() {
        use crate::contact::element::Pair;
        use crate::contact::engine::MovedZone;
        let zone = MovedZone {
            pair: Pair::Filaments {
                a: 3,
                b: 4,
                image: 0,
            },
            at: nalgebra::Vector3::new(0.76, 2.37, 1.26),
            fresh_gap: -0.0165,
            kept_gap: -0.0011,
            radius: 0.11,
        };
        assert!(repeats(&zone, &zone));
        let mut moved = zone;
        moved.at.x += 0.01 * zone.radius;
        assert!(!repeats(&zone, &moved), "moved along by 10⁻² r");
        let mut deeper = zone;
        deeper.fresh_gap -= 1e-3;
        assert!(!repeats(&zone, &deeper), "10⁻³ r deeper");
        let mut other = zone;
        other.pair = Pair::Filaments {
            a: 3,
            b: 5,
            image: 0,
        };
        assert!(!repeats(&zone, &other), "another pair");
        let mut same = zone;
        same.at.y += 1e-4 * zone.radius;
        same.kept_gap += 1e-5;
        assert!(
            repeats(&zone, &same),
            "within round-off of a converged solve"
        );
    }

    /// The increment control on its own: a stage of 4 increments that may grow to half the
    /// stage; growth after easy increments, halving on failure, the give-up after
    /// `max_cutbacks` or below the smallest increment, and the last target snapped to 1.
    #[test]
    fn increments_grow_when_easy_and_halve_on_failure() {
        let mut stage = Stage::fixed("s", 4, StageContact::AsConfigured);
        stage.max_increment = 0.5;
        stage.min_increment = 0.01;
        let s = Newton {
            max_cutbacks: 3,
            growth: 2.0,
            ..Newton::default()
        };
        let mut c = IncrementControl::start(&stage, None);
        assert_eq!(c.target(), 0.25);
        c.lambda = c.target();
        c.converged(&converged(s.easy_iterations, 0.0), &s, &stage);
        assert_eq!(c.dl, 0.5, "grown ×2, capped at the stage's largest");
        c.lambda = c.target();
        c.converged(&converged(s.easy_iterations + 1, 0.0), &s, &stage);
        assert_eq!(c.dl, 0.5, "a hard increment does not grow");
        assert_eq!(c.target(), 1.0);
        for expect in [0.25, 0.125, 0.0625] {
            assert_eq!(c.cut_back("r", &s, &stage), Ok(expect));
        }
        let e = c.cut_back("no convergence", &s, &stage).unwrap_err();
        assert!(
            e.starts_with("no convergence; gave up after 3 cut-backs"),
            "{e}"
        );
        // After a cut-back, two ordinary increments (neither easy nor hard) in a row grow it
        // back, up to the stage's nominal size; a hard one restarts the count.
        let mut c = IncrementControl::start(&stage, None);
        assert_eq!(c.cut_back("r", &s, &stage), Ok(0.125));
        let ordinary = converged(s.easy_iterations + 1, 0.0);
        let hard = converged(s.max_iterations / 2 + 1, 0.0);
        c.converged(&ordinary, &s, &stage);
        assert_eq!(c.dl, 0.125, "one ordinary increment");
        c.converged(&hard, &s, &stage);
        c.converged(&ordinary, &s, &stage);
        assert_eq!(c.dl, 0.125, "the hard one restarted the count");
        c.converged(&ordinary, &s, &stage);
        assert_eq!(c.dl, 0.25, "two in a row: back to the nominal size");
        c.converged(&ordinary, &s, &stage);
        c.converged(&ordinary, &s, &stage);
        assert_eq!(
            c.dl, 0.25,
            "ordinary increments never grow beyond the nominal size"
        );
        // The smallest increment stops it first.
        let mut c = IncrementControl::start(&stage, None);
        c.dl = 0.015;
        assert!(c.cut_back("r", &s, &stage).is_err());
        // A target within 1e-9 of the stage's end is its end.
        c.lambda = 1.0 - 0.5 - 1e-10;
        c.dl = 0.5;
        assert_eq!(c.target(), 1.0);
        c.lambda = 1.0;
        assert!(!c.running());
    }

    /// A converged increment of `iterations` with the stabilisation's drag `drag` against
    /// reactions of 1.
    fn converged(iterations: usize, drag: f64) -> Converged {
        Converged {
            iterations,
            residual: 0.0,
            energy: 0.0,
            drag: part::Drag {
                largest: drag,
                norm: drag,
            },
            reference: 1.0,
            new_pairs: 0,
            moved_pairs: 0,
            rest_iterations: 0,
        }
    }

    /// The stabilisation's schedule is a floor the increments' difficulty raises: doubled
    /// after a hard increment, tenfold at a cut-back, never above the stage's largest, halved
    /// back after any other; at λ = 1 a stage that ends in equilibrium settles — a tenth of the
    /// schedule's end per settling increment — while the drag is above 10⁻³ of the reactions,
    /// at most `MAX_SETTLING` times, a failed settling increment retried once with ten times
    /// its drag; a procedure's stage (the separation) does not.
    #[test]
    fn stabilisation_follows_difficulty_and_settles_at_rest() {
        let mut stage = Stage::fixed("s", 2, StageContact::AsConfigured);
        stage.stabilisation = Some((1e-4, 1e-6));
        let s = Newton::default();
        let hard = s.max_iterations / 2 + 1;
        let mut c = IncrementControl::start(&stage, None);
        // The factor on the schedule at the next target.
        let at = |c: &IncrementControl| {
            let target = c.target();
            c.stabilisation(&stage, target).unwrap() / stage.stabilisation_at(target).unwrap()
        };
        let close = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-12;
        assert!(
            close(stage.stabilisation_at(0.5).unwrap(), 1e-5),
            "geometric"
        );
        assert!(close(at(&c), 1.0), "the schedule");
        c.lambda = 0.5;
        c.converged(&converged(hard, 0.0), &s, &stage);
        assert!(close(at(&c), 2.0), "doubled after a hard increment");
        c.cut_back("r", &s, &stage).unwrap();
        assert!(close(at(&c), 20.0), "tenfold at a cut-back");
        c.cut_back("r", &s, &stage).unwrap();
        c.cut_back("r", &s, &stage).unwrap();
        assert_eq!(
            c.stabilisation(&stage, c.target()),
            Some(1e-4),
            "never above the stage's largest"
        );
        c.dl = 0.5;
        c.raise = 4.0;
        c.converged(&converged(hard - 1, 0.0), &s, &stage);
        assert!(close(at(&c), 2.0), "halved after an ordinary increment");
        // λ = 1 with a drag above rest: settling, a tenth of the end value each time.
        c.raise = 1.0;
        c.lambda = 1.0;
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert_eq!(c.settling, Some(0));
        assert!(c.running());
        assert!(close(at(&c), 0.1), "a tenth of the end value");
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert!(close(at(&c), 0.01));
        c.converged(&converged(3, 5e-4), &s, &stage);
        assert_eq!(c.settling, None, "at rest");
        assert!(!c.running());
        // Not at rest: ends after MAX_SETTLING increments all the same.
        let mut c = IncrementControl::start(&stage, None);
        c.lambda = 1.0;
        let mut n = 0;
        loop {
            c.converged(&converged(3, 1.0), &s, &stage);
            if !c.running() {
                break;
            }
            n += 1;
        }
        assert_eq!(n, MAX_SETTLING);
        // A settling increment whose Newton iteration fails is tried again from the same state
        // with ten times the drag, once; the settling then goes on a decade at a time from the
        // drag that worked; a failed retry, or a failure of sliding zones, ends it.
        let mut c = IncrementControl::start(&stage, None);
        c.lambda = 1.0;
        c.converged(&converged(3, 2e-3), &s, &stage);
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert!(close(at(&c), 0.01));
        assert!(c.settling_failed(true), "retried");
        assert!(c.running());
        assert!(close(at(&c), 0.1), "ten times the failed drag");
        assert!(!c.settling_failed(true), "a failed retry ends the settling");
        assert!(!c.running());
        let mut c = IncrementControl::start(&stage, None);
        c.lambda = 1.0;
        c.converged(&converged(3, 2e-3), &s, &stage);
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert!(c.settling_failed(true));
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert!(close(at(&c), 0.01), "a decade below the drag that worked");
        assert!(c.settling_failed(true), "a later failure is retried again");
        c.converged(&converged(3, 5e-4), &s, &stage);
        assert!(!c.running(), "at rest");
        assert!(
            close(c.settle_raise, 1.0),
            "the factor ends with the settling"
        );
        let mut c = IncrementControl::start(&stage, None);
        c.lambda = 1.0;
        c.converged(&converged(3, 2e-3), &s, &stage);
        assert!(!c.settling_failed(false), "sliding zones end it at once");
        assert!(!c.running());
        // A stage that is a step of a procedure does not settle.
        stage.ends_in_equilibrium = false;
        let mut c = IncrementControl::start(&stage, None);
        c.lambda = 1.0;
        c.converged(&converged(3, 1.0), &s, &stage);
        assert!(!c.running());
    }
}

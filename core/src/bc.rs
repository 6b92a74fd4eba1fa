//! Boundary conditions: the W_bc term of eq. (1).
//!
//! A condition does any of:
//! * **prescribe** DOFs (fixed or ramped values, e.g. a clamp, an imposed displacement, an end
//!   rotation applied by rotating the directors). The *set* of prescribed DOFs must not depend
//!   on the load state — the solver eliminates them from the system once — only their values;
//! * apply **loads** f_ext(q, λ), possibly configuration-dependent (an end moment acts through
//!   director forces that follow the section). It then also adds −∂f_ext/∂q to the tangent and
//!   says whether that load stiffness is symmetric (the solver picks LU when it is not).
//!
//! Hierarchical conditions (paper §2.4) use three more hooks: `bodies` declares rigid bodies
//! (auxiliary nodes appended to the model before anything else is checked), `commit` is told
//! every converged state (and the start), so that incremental conditions (eq. 8) and
//! multiplier updates can keep their history, and `violation` reports how far the condition's
//! constraints are from being satisfied (written in summary.json). Constraints themselves are
//! enforced through `loads` with [`crate::constraint::Constraints`]; see docs/architecture.md.

use crate::error::Result;
use crate::model::{BodySpec, Model};
use crate::registry::PluginObject;

/// Where the run is: stage index and name, and the load factor λ ∈ [0, 1] within the stage.
#[derive(Debug, Clone, Copy)]
pub struct LoadState<'a> {
    pub stage: usize,
    pub stage_name: &'a str,
    pub lambda: f64,
}

impl LoadState<'_> {
    /// Amplitude of a condition that ramps during stage `during` (the first stage when `None`):
    /// 0 before it, λ during it, 1 after it.
    pub fn ramp(&self, during: Option<&str>, stages: &[String]) -> f64 {
        let idx = match during {
            None => 0,
            Some(name) => stages.iter().position(|s| s == name).unwrap_or(0),
        };
        use std::cmp::Ordering::*;
        match self.stage.cmp(&idx) {
            Less => 0.0,
            Equal => self.lambda,
            Greater => 1.0,
        }
    }
}

/// Receives tangent contributions K_ij += v in global DOF numbering (prescribed DOFs ignored).
pub trait TangentSink {
    fn add(&mut self, i: usize, j: usize, v: f64);
    /// K[i..i+3, j..j+3] += m (a block between two nodal 3-vectors); zeros are skipped.
    fn add_block(&mut self, i: usize, j: usize, m: &nalgebra::Matrix3<f64>) {
        for cj in 0..3 {
            for ci in 0..3 {
                let v = m[(ci, cj)];
                if v != 0.0 {
                    self.add(i + ci, j + cj, v);
                }
            }
        }
    }
}

/// What a condition sees: the model and the names of the load case's stages.
pub struct BcContext<'a> {
    pub model: &'a Model,
    pub stages: &'a [String],
}

pub trait BoundaryCondition: PluginObject {
    /// Name used by probes (`Reaction(condition: "clamp")`).
    fn label(&self) -> Option<&str> {
        None
    }
    /// Checks names, indices and compatibility with the model; called once before solving.
    fn check(&self, _cx: &BcContext) -> Result<()> {
        Ok(())
    }
    /// Appends `(dof, value)` for every DOF this condition prescribes, valued at `ls`.
    fn prescribed(&self, _cx: &BcContext, _ls: &LoadState, _out: &mut Vec<(usize, f64)>) {}
    /// A kinematic first guess for the increment from `from` to `to`: moves the free DOFs of
    /// `q` (the last converged state) the way the condition's change of prescribed motion
    /// carries the sections it drives — e.g. a twist turns every section of a yarn by its
    /// share of the ends' turn, so that Newton does not start from ends turned by a quarter of
    /// a turn against an untouched interior. Nothing by default; the prescribed values are
    /// set after it.
    fn predict(&self, _cx: &BcContext, _from: &LoadState, _to: &LoadState, _q: &mut [f64]) {}
    /// Adds the external forces at configuration `q` to `f_ext`, and, if `tangent` is given,
    /// −∂f_ext/∂q to the tangent.
    fn loads(
        &self,
        _cx: &BcContext,
        _ls: &LoadState,
        _q: &[f64],
        _f_ext: &mut [f64],
        _tangent: Option<&mut dyn TangentSink>,
    ) {
    }
    /// Whether the load stiffness added by [`BoundaryCondition::loads`] is symmetric.
    fn symmetric(&self) -> bool {
        true
    }
    /// Pairs of nodes whose DOFs the load stiffness couples (beyond those of one node).
    fn couplings(&self, _cx: &BcContext) -> Vec<[usize; 2]> {
        Vec::new()
    }
    /// Rigid bodies this condition creates (before any condition is checked).
    fn bodies(&self, _model: &Model) -> Result<Vec<BodySpec>> {
        Ok(Vec::new())
    }
    /// Told the state at the start of the run and every converged state, in order.
    fn commit(&self, _cx: &BcContext, _ls: &LoadState, _q: &[f64]) {}
    /// What [`BoundaryCondition::commit`] has accumulated beyond the converged state itself
    /// (e.g. the multipliers of an augmented Lagrangian), for a checkpoint; empty for a
    /// condition without history.
    fn state(&self) -> Vec<f64> {
        Vec::new()
    }
    /// A condition made of parts (`HierarchicalHolding`): each part as RON, in the order of
    /// its [`state`](BoundaryCondition::state), which is then each part's state preceded by its
    /// length. A run started from another (`start_from`) whose condition changed in some parts
    /// only keeps the history of the parts written alike there: the multipliers of the ties
    /// carry the filaments' internal forces across the cell's faces, and started afresh they
    /// leave the start out of balance by far more than its reactions (the 2 × 2 × 7 cell's by
    /// 2.3·10³ N against 0.5 N). None (the default): one whole.
    fn part_fragments(&self) -> Option<Vec<String>> {
        None
    }
    /// Restores a checkpoint's [`BoundaryCondition::state`], `q` the converged state it was
    /// taken at (what `commit` was last told).
    fn restore(&self, state: &[f64], _q: &[f64]) -> Result<()> {
        if state.is_empty() {
            Ok(())
        } else {
            Err(crate::error::Error::model(format!(
                "the checkpoint holds {} state values for a condition that keeps none",
                state.len()
            )))
        }
    }
    /// Largest violation of this condition's constraints at `q` [length], if it has any.
    fn violation(&self, _cx: &BcContext, _ls: &LoadState, _q: &[f64]) -> Option<f64> {
        None
    }
    /// Whether this condition ties the frames of different sections through a stiff penalty
    /// (periodic directors, `crate::frames::Model::frame_tie`). On director DOFs the tie is
    /// linear and the beam model's finite-rotation update of two tied directors differs at
    /// second order from the linear correction that satisfies it; the penalty turns that
    /// difference into large forces, so with such a condition and such a layout the solver
    /// applies its corrections additively ([`crate::solver::Update::Auto`]).
    fn ties_directors(&self) -> bool {
        false
    }
}

crate::plugin_kind!(BoundaryCondition, "boundary condition", "conditions");

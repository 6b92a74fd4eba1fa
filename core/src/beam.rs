//! Beam models: the internal virtual work W_beam of eq. (2) of the paper, discretised.
//!
//! A [`BeamModel`] (the plugin) declares the meaning of a node's DOFs and turns a
//! [`FilamentSpec`] and a [`Material`] into an [`ElementSet`]: precomputed reference data per
//! element, and the evaluation of an element's energy Π_e(q), internal force ∂Π_e/∂q and
//! tangent ∂²Π_e/∂q² from the element's gathered DOFs q. The model is hyperelastic, so the
//! tangent is symmetric; `tela_core::fdcheck` tests force against energy and tangent against
//! force for every model.

use crate::error::Result;
use crate::material::Material;
use crate::model::{DofLayout, FilamentSpec};
use crate::registry::PluginObject;

/// What an element evaluation returns. Buffers are sized by the caller: `force` has
/// `n = nodes·per_node` entries, `tangent` n×n column-major (left untouched when
/// `want_tangent` is false).
#[derive(Debug, Clone, Default)]
pub struct ElementOutput {
    pub want_tangent: bool,
    pub energy: f64,
    pub force: Vec<f64>,
    pub tangent: Vec<f64>,
}

impl ElementOutput {
    pub fn new(n: usize, want_tangent: bool) -> Self {
        Self {
            want_tangent,
            energy: 0.0,
            force: vec![0.0; n],
            tangent: if want_tangent {
                vec![0.0; n * n]
            } else {
                Vec::new()
            },
        }
    }
    pub fn clear(&mut self) {
        self.energy = 0.0;
        self.force.iter_mut().for_each(|v| *v = 0.0);
        self.tangent.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// The discretised filament: elements over the filament's local nodes.
pub trait ElementSet: Send + Sync {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Nodes per element (the same for every element of the set).
    fn nodes_per_element(&self) -> usize;
    /// Local node indices (0-based along the filament) of element `e`.
    fn nodes(&self, e: usize) -> &[usize];
    /// Energy, internal force and (optionally) tangent of element `e` at DOFs `q`
    /// (the element's nodes' DOFs, concatenated in the order of [`ElementSet::nodes`]).
    fn evaluate(&self, e: usize, q: &[f64], out: &mut ElementOutput);
    /// Applies a Newton correction `dq` to the DOFs `q` of one node; `free[k]` says which DOFs
    /// the correction may change (prescribed ones get a zero correction and must keep their
    /// value). The default adds it; a model may map it onto its configuration space instead
    /// (a finite rotation of directors), as long as the first-order change is `dq`.
    fn update_node(&self, q: &mut [f64], dq: &[f64], _free: &[bool]) {
        for (a, b) in q.iter_mut().zip(dq) {
            *a += b;
        }
    }
    /// Names of the per-element fields written to the outputs.
    fn field_names(&self) -> Vec<&'static str> {
        Vec::new()
    }
    /// Values of those fields for element `e` at `q`.
    fn fields(&self, _e: usize, _q: &[f64], _out: &mut Vec<f64>) {}
}

pub trait BeamModel: PluginObject {
    /// What the DOFs of a node are (9 for the director beam).
    fn layout(&self) -> DofLayout;
    /// The reference DOF values of the filament's nodes (`nodes * per_node`).
    fn reference_dofs(&self, spec: &FilamentSpec) -> Vec<f64>;
    /// Builds the element set of a filament, or says why it cannot (too short, …).
    fn discretise(
        &self,
        spec: &FilamentSpec,
        material: &dyn Material,
    ) -> Result<Box<dyn ElementSet>>;
}

crate::plugin_kind!(BeamModel, "beam model", "beam");

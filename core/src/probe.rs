//! Probes: named quantities sampled at every converged step into `history.csv` (one column
//! each) and the last values into `summary.json`.

use crate::error::Result;
use crate::model::Model;
use crate::registry::PluginObject;

/// What a probe can read at a converged step.
pub struct ProbeContext<'a> {
    pub model: &'a Model,
    /// Current DOF values.
    pub q: &'a [f64],
    /// Reaction forces: internal minus external force at every prescribed DOF (zero elsewhere).
    pub reactions: &'a [f64],
    /// Prescribed DOFs of each condition, with the condition's label.
    pub condition_dofs: &'a [(Option<String>, Vec<usize>)],
    /// Total strain energy.
    pub energy: f64,
    /// The contact elements of the converged increment.
    pub contact: &'a [crate::contact::element::ContactElement],
    /// Labels of the rigid tools, in the order of the scenario.
    pub tool_labels: &'a [Option<String>],
}

/// Names a probe may refer to, for checking its columns.
pub struct Names<'a> {
    pub conditions: &'a [Option<String>],
    pub tools: &'a [Option<String>],
}

pub trait Probe: PluginObject {
    /// Column headers (checked against the model: unknown filaments fail here, before solving).
    fn columns(&self, model: &Model, names: &Names) -> Result<Vec<String>>;
    /// Appends one value per column.
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>);
}

crate::plugin_kind!(Probe, "probe", "probes");

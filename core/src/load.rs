//! Load cases: the sequence of stages a run goes through. In each stage the load factor λ runs
//! from 0 to 1 in increments that the solver cuts back on failure and grows again on easy
//! convergence. Conditions read λ through [`LoadState`](crate::bc::LoadState).
//! (The initial-configuration load case of the weave issue adds its separation stages here.)

use crate::registry::PluginObject;

#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub name: String,
    /// Nominal number of increments (Δλ = 1/increments).
    pub increments: usize,
    /// Smallest increment before the stage is declared failed, as a fraction of the stage.
    pub min_increment: f64,
    /// Largest increment after growth, as a fraction of the stage.
    pub max_increment: f64,
}

pub trait LoadCase: PluginObject {
    fn stages(&self) -> Vec<Stage>;
}

crate::plugin_kind!(LoadCase, "load case", "load");

//! One stage ramping every condition from 0 to its full value.

use tela_core::prelude::*;

fn ten() -> usize {
    10
}
fn min_inc() -> f64 {
    1e-6
}
fn max_inc() -> f64 {
    1.0
}
fn name() -> String {
    "load".into()
}

/// A single stage: the load factor λ goes from 0 to 1 in `increments` steps, cut back on
/// failure down to `min_increment`, grown after easy steps up to `max_increment`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Ramp {
    /// Nominal number of increments.
    #[serde(default = "ten")]
    pub increments: usize,
    /// Smallest increment (fraction of the stage) before the run fails.
    #[serde(default = "min_inc")]
    pub min_increment: f64,
    /// Largest increment (fraction of the stage).
    #[serde(default = "max_inc")]
    pub max_increment: f64,
    /// Name of the stage (as conditions' `stage` fields refer to it).
    #[serde(default = "name")]
    pub name: String,
}

impl Validate for Ramp {
    fn validate(&self) -> Result<(), ParamError> {
        if self.increments == 0 {
            return Err(ParamError::new("increments", "must be at least 1"));
        }
        positive("min_increment", self.min_increment)?;
        positive("max_increment", self.max_increment)?;
        if self.min_increment > self.max_increment || self.max_increment > 1.0 {
            return Err(ParamError::new(
                "max_increment",
                "needs min_increment ≤ max_increment ≤ 1",
            ));
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, Ramp);

impl LoadCase for Ramp {
    fn stages(&self) -> Vec<Stage> {
        vec![Stage {
            name: self.name.clone(),
            increments: self.increments,
            min_increment: self.min_increment,
            max_increment: self.max_increment,
        }]
    }
}

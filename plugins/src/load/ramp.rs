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
            contact: Default::default(),
            penalty: (1.0, 1.0),
            regularisation: (1.0, 1.0),
            friction: true,
            stabilisation: None,
            ends_in_equilibrium: true,
            increments_at_rest: false,
            crossing_sampling: None,
            replace_moved_zones: false,
        }]
    }
}

/// One stage of a [`Sequence`].
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageDef {
    /// Name (conditions and tools refer to it with `stage: "…"`).
    pub name: String,
    /// Nominal number of increments.
    #[serde(default = "ten")]
    pub increments: usize,
    /// Smallest increment (fraction of the stage).
    #[serde(default = "min_inc")]
    pub min_increment: f64,
    /// Largest increment (fraction of the stage).
    #[serde(default = "max_inc")]
    pub max_increment: f64,
}

/// Several stages in order, each ramping the conditions that name it (a condition without a
/// `stage` ramps in the first one and then holds).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Sequence {
    /// The stages: `[(name: "tension", increments: 5), (name: "slide", increments: 20)]`.
    pub stages: Vec<StageDef>,
}

impl Validate for Sequence {
    fn validate(&self) -> Result<(), ParamError> {
        if self.stages.is_empty() {
            return Err(ParamError::new("stages", "needs at least one stage"));
        }
        for (i, s) in self.stages.iter().enumerate() {
            let r = Ramp {
                increments: s.increments,
                min_increment: s.min_increment,
                max_increment: s.max_increment,
                name: s.name.clone(),
            };
            r.validate()
                .map_err(|e| ParamError::new(format!("stages[{i}].{}", e.field), e.message))?;
            if self.stages[..i].iter().any(|o| o.name == s.name) {
                return Err(ParamError::new(
                    format!("stages[{i}].name"),
                    format!("'{}' is used twice", s.name),
                ));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, Sequence);

impl LoadCase for Sequence {
    fn stages(&self) -> Vec<Stage> {
        self.stages
            .iter()
            .map(|s| Stage {
                name: s.name.clone(),
                increments: s.increments,
                min_increment: s.min_increment,
                max_increment: s.max_increment,
                contact: Default::default(),
                penalty: (1.0, 1.0),
                regularisation: (1.0, 1.0),
                friction: true,
                stabilisation: None,
                ends_in_equilibrium: true,
                increments_at_rest: false,
                crossing_sampling: None,
                replace_moved_zones: false,
            })
            .collect()
    }
}

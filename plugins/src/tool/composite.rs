//! A tool made of several rigid surfaces moving together (a punch of planes and cylinders).

use super::{check_stage, translation};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// Several rigid surfaces (planes, cylinders, …) moving together by `translation` over `stage`;
/// a point is in contact with the nearest part.
#[derive(Debug, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Composite {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The parts, in their own reference positions.
    pub parts: Vec<Box<dyn RigidTool>>,
    /// Rigid translation of the whole at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Composite {
    fn validate(&self) -> Result<(), ParamError> {
        if self.parts.is_empty() {
            return Err(ParamError::new("parts", "needs at least one part"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::contact::RigidTool, Composite);

impl RigidTool for Composite {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, stages: &[String]) -> Result<()> {
        check_stage(&self.stage, stages)?;
        self.parts.iter().try_for_each(|p| p.check(stages))
    }
    fn translation(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        translation(&self.translation, &self.stage, ls, stages)
    }
    fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let shift = self.translation(ls, stages);
        let local = x - shift;
        self.parts
            .iter()
            .filter_map(|p| p.nearest(&local, reach, ls, stages))
            .min_by(|a, b| (a.0 - local).norm().total_cmp(&(b.0 - local).norm()))
            .map(|(p, n)| (p + shift, n))
    }
}

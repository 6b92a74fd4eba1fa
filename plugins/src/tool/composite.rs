//! A tool made of several rigid surfaces moving together (a punch of planes and cylinders).

use super::{check_stage, translation};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// Several rigid surfaces (planes, cylinders, …) moving together by `translation` over `stage`,
/// each part also with its own motion; a point is in contact with the nearest part, and the
/// friction slip sees that part's motion and the whole's.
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
        self.nearest_part(&(x - shift), reach, ls, stages)
            .map(|(_, p, n)| (p + shift, n))
    }
    /// The whole's translation and the own motion of the part whose surface is at `p`.
    fn motion(
        &self,
        p: &Vector3<f64>,
        from: &LoadState,
        to: &LoadState,
        stages: &[String],
    ) -> Vector3<f64> {
        let own = self.translation(to, stages) - self.translation(from, stages);
        let local = p - self.translation(to, stages);
        // `p` is on a part's surface: the part nearest to it (within a tiny reach).
        let scale = local.norm().max(1.0);
        match self.nearest_part(&local, 1e-9 * scale, to, stages) {
            Some((i, _, _)) => own + self.parts[i].motion(&local, from, to, stages),
            None => own,
        }
    }
}

impl Composite {
    /// The part nearest to `local` (in the whole's frame): its index, point and normal.
    fn nearest_part(
        &self,
        local: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(usize, Vector3<f64>, Vector3<f64>)> {
        self.parts
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.nearest(local, reach, ls, stages).map(|(x, n)| (i, x, n)))
            .min_by(|a, b| (a.1 - local).norm().total_cmp(&(b.1 - local).norm()))
    }
}

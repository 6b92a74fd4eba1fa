//! A rigid tool moved along a path of displacements, one reached at the end of each named
//! stage (the tools of `Forming`).

use super::check_stage;
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// A rigid tool (`tool`, in coordinates whose origin is `origin`) moved along `path`: the
/// displacement of each entry is reached at the end of its stage, linearly from the previous
/// one (zero before the first), and held after the last. The tool's own motions are added;
/// the friction slip sees them and the path's.
#[derive(Debug, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct PathTool {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The tool (a `RigidPlane`, `RigidCylinder`, `Composite`, …), in its own coordinates.
    pub tool: Box<dyn RigidTool>,
    /// Where the origin of the tool's coordinates is [length].
    #[serde(default)]
    pub origin: [f64; 3],
    /// `[("press", (0, 0, -0.3)), ("slide", (0.5, 0, -0.3))]`: the displacement at the end of
    /// each stage [length], in the order of the stages.
    #[serde(default)]
    pub path: Vec<(String, [f64; 3])>,
}

impl Validate for PathTool {}
register_plugin!(tela_core::contact::RigidTool, PathTool);

impl PathTool {
    /// Displacement along the path at `ls`.
    pub fn along(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        let mut d = Vector3::zeros();
        let mut before = Vector3::zeros();
        for (stage, p) in &self.path {
            let p = Vector3::from(*p);
            d += (p - before) * ls.ramp(Some(stage), stages);
            before = p;
        }
        d
    }
    fn shift(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        Vector3::from(self.origin) + self.along(ls, stages)
    }
}

impl RigidTool for PathTool {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, stages: &[String]) -> Result<()> {
        for (stage, _) in &self.path {
            check_stage(&Some(stage.clone()), stages)?;
        }
        self.tool.check(stages)
    }
    fn translation(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        self.shift(ls, stages) + self.tool.translation(ls, stages)
    }
    fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let shift = self.shift(ls, stages);
        self.tool
            .nearest(&(x - shift), reach, ls, stages)
            .map(|(p, n)| (p + shift, n))
    }
    fn motion(
        &self,
        p: &Vector3<f64>,
        from: &LoadState,
        to: &LoadState,
        stages: &[String],
    ) -> Vector3<f64> {
        let local = p - self.shift(to, stages);
        self.along(to, stages) - self.along(from, stages)
            + self.tool.motion(&local, from, to, stages)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_runs_through_its_points_stage_by_stage() {
        let t: PathTool = tela_core::scenario::parse_fragment(
            r#"(tool: RigidPlane(point: (0, 0, 0), normal: (0, 0, -1)), origin: (0, 0, 1), path: [("press", (0, 0, -0.2)), ("slide", (0.5, 0, -0.2))])"#,
        )
        .unwrap();
        let stages = vec!["press".to_string(), "slide".to_string()];
        let at = |stage: usize, lambda: f64| LoadState {
            stage,
            stage_name: &stages[stage],
            lambda,
        };
        assert!((t.along(&at(0, 0.5), &stages) - Vector3::new(0.0, 0.0, -0.1)).norm() < 1e-15);
        assert!((t.along(&at(1, 0.5), &stages) - Vector3::new(0.25, 0.0, -0.2)).norm() < 1e-15);
        let (p, _) = t
            .nearest(&Vector3::new(0.3, 0.0, 0.85), 1.0, &at(0, 0.5), &stages)
            .unwrap();
        assert!((p - Vector3::new(0.3, 0.0, 0.9)).norm() < 1e-15);
        // The motion of an increment is the path's (the plane has none of its own).
        let m = t.motion(&p, &at(1, 0.0), &at(1, 1.0), &stages);
        assert!((m - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-15);
        assert!(t.check(&stages).is_ok());
        assert!(
            t.check(&stages[..1]).is_err(),
            "a stage of the path missing"
        );
    }
}

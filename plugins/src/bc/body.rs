//! Conditions on rigid bodies themselves: a master held in some directions of its frame, and a
//! force on it (the small tension that pulls each yarn at one end while the other is held, so
//! that the weft and warp yarns can shrink — paper §4.2).

use super::hierarchy::{
    body_name, constraint_condition, frame, pos_dof, ConstraintRows, Direction, Ends, Level, Tree,
};
use super::resolve_stage;
use tela_core::bc::BcContext;
use tela_core::constraint::{Constraints, Row, RowBuilder};
use tela_core::prelude::*;

/// Holds the masters of the end bodies of every component of `level` in the directions `fixed`
/// of their frames, and pushes them with `force` (components along D₁, D₂, D₃, ramped in
/// `stage`; a tension along the yarn is (0, 0, T) at the End).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct BodyConditions {
    /// Name for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Yarn, Column or Layer.
    pub level: Level,
    /// Which ends.
    #[serde(default)]
    pub ends: Ends,
    /// Directions of the body frame in which the master stays at its reference place.
    #[serde(default)]
    pub fixed: Vec<Direction>,
    /// Force on each master, in its frame (D₁, D₂, D₃) [force].
    #[serde(default)]
    pub force: [f64; 3],
    /// Stage during which the force ramps (the first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
    /// Penalty factor of the augmented Lagrangian (× E r_min): large enough that the lag of the
    /// multipliers (updated once per increment) leaves violations of 10⁻⁴ r or less.
    #[serde(default = "super::hierarchy::d_penalty")]
    pub penalty: f64,
    #[serde(skip)]
    constraints: Constraints,
    #[serde(skip)]
    nodes: std::sync::OnceLock<Vec<usize>>,
}

impl Validate for BodyConditions {
    fn validate(&self) -> Result<(), ParamError> {
        if self.level == Level::Filament {
            return Err(ParamError::new("level", "filaments have no bodies"));
        }
        if self.force.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new("force", "must be finite"));
        }
        if self.fixed.is_empty() && self.force == [0.0; 3] {
            return Err(ParamError::new(
                "fixed",
                "fix some direction or give a force",
            ));
        }
        positive("penalty", self.penalty)
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, BodyConditions);

impl BodyConditions {
    /// The body nodes it acts on (checked first; cached for the evaluations).
    fn nodes(&self, m: &Model) -> &[usize] {
        self.nodes
            .get_or_init(|| Self::find_nodes(self.level, self.ends, m).expect("checked"))
    }
    fn find_nodes(level: Level, ends: Ends, m: &Model) -> Result<Vec<usize>> {
        let tree = Tree::of(m)?;
        let mut out = Vec::new();
        for c in tree.level(level) {
            for &e in ends.list() {
                out.push(m.body(&body_name(&c.key, e))?);
            }
        }
        Ok(out)
    }
    fn check_rows(&self, cx: &BcContext) -> Result<()> {
        resolve_stage(cx, &self.stage)?;
        Self::find_nodes(self.level, self.ends, cx.model).map(|_| ())
    }
}

impl ConstraintRows for BodyConditions {
    fn rows(&self, cx: &BcContext, _ls: &LoadState, q: &[f64]) -> Vec<Row> {
        let m = cx.model;
        let mut rows = Vec::new();
        for &b in self.nodes(m) {
            let (_, d) = frame(m, q, b);
            let x0 = m.position(&m.reference, b);
            for dir in &self.fixed {
                let k = dir.index();
                let mut rb = RowBuilder::new(q);
                rb.add_vec(pos_dof(m, b), &d[k]).constant(-x0.dot(&d[k]));
                rows.push(rb.finish());
            }
        }
        rows
    }
    fn other_loads(&self, cx: &BcContext, ls: &LoadState, q: &[f64], f: &mut [f64]) {
        if self.force == [0.0; 3] {
            return;
        }
        let m = cx.model;
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        for &b in self.nodes(m) {
            let (_, d) = frame(m, q, b);
            let v: Vector3<f64> = (0..3).map(|k| d[k] * self.force[k]).sum();
            for c in 0..3 {
                f[pos_dof(m, b) + c] += a * v[c];
            }
        }
    }
}

constraint_condition!(BodyConditions);

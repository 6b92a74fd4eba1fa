//! Reaction of a named condition: the sum of the reaction forces on the centroids it holds, and
//! the moment of all its reactions (centroid forces, and director forces or the moments on the
//! rotational DOFs) about the centroid of its first node.

use tela_core::prelude::*;

/// Reaction force and moment of a named condition: columns `<condition>.Fx … .Mz`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Reaction {
    /// The `name` of the condition.
    pub condition: String,
}
impl Validate for Reaction {}
register_plugin!(tela_core::probe::Probe, Reaction);

impl Probe for Reaction {
    fn columns(&self, _model: &Model, names: &tela_core::probe::Names) -> Result<Vec<String>> {
        let labels = names.conditions;
        if !labels
            .iter()
            .any(|l| l.as_deref() == Some(self.condition.as_str()))
        {
            let known: Vec<&str> = labels.iter().flatten().map(String::as_str).collect();
            return Err(Error::model(format!(
                "no condition named '{}' (named conditions: {})",
                self.condition,
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )));
        }
        Ok(["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
            .iter()
            .map(|c| format!("{}.{c}", self.condition))
            .collect())
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let m = cx.model;
        let p = m.layout.per_node;
        let dofs = cx
            .condition_dofs
            .iter()
            .find(|(l, _)| l.as_deref() == Some(self.condition.as_str()))
            .map(|(_, d)| d.as_slice())
            .unwrap_or(&[]);
        let mut nodes: Vec<usize> = dofs.iter().map(|d| d / p).collect();
        nodes.dedup();
        let origin = nodes
            .first()
            .map(|&n| m.position(cx.q, n))
            .unwrap_or_else(Vector3::zeros);
        let (mut force, mut moment) = (Vector3::zeros(), Vector3::zeros());
        for &n in &nodes {
            let f = m.position(cx.reactions, n);
            force += f;
            moment += (m.position(cx.q, n) - origin).cross(&f);
            if let Some(o) = m.layout.rotation {
                let v = |x: &[f64]| {
                    Vector3::new(x[m.dof(n, o)], x[m.dof(n, o) + 1], x[m.dof(n, o) + 2])
                };
                moment += tela_core::rotation::moment_of(&v(cx.q), &v(cx.reactions));
            }
            for i in 0..m.layout.directors.len() {
                let d = m.director(cx.q, n, i).expect("layout");
                let fd = m.director(cx.reactions, n, i).expect("layout");
                moment += d.cross(&fd);
            }
        }
        out.extend_from_slice(force.as_slice());
        out.extend_from_slice(moment.as_slice());
    }
}

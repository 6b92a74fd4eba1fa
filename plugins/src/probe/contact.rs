//! Contact probes: the reaction on a rigid tool, and the totals of filament–filament contact.

use tela_core::contact::element::Pair;
use tela_core::prelude::*;

/// Force exerted by the filaments on a named rigid tool: columns `<tool>.Fx`, `.Fy`, `.Fz`, and
/// `<tool>.pressure` = |F| / `area` when an area is given.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct ToolReaction {
    /// The `name` of the tool.
    pub tool: String,
    /// Reference area for the pressure column [length²].
    #[serde(default)]
    pub area: Option<f64>,
}
impl Validate for ToolReaction {
    fn validate(&self) -> Result<(), ParamError> {
        if let Some(a) = self.area {
            positive("area", a)?;
        }
        Ok(())
    }
}
register_plugin!(tela_core::probe::Probe, ToolReaction);

impl ToolReaction {
    fn index(&self, tools: &[Option<String>]) -> Option<usize> {
        tools
            .iter()
            .position(|t| t.as_deref() == Some(self.tool.as_str()))
    }
}

impl Probe for ToolReaction {
    fn columns(&self, _: &Model, names: &tela_core::probe::Names) -> Result<Vec<String>> {
        if self.index(names.tools).is_none() {
            let known: Vec<&str> = names.tools.iter().flatten().map(String::as_str).collect();
            return Err(Error::model(format!(
                "no tool named '{}' (named tools: {})",
                self.tool,
                if known.is_empty() {
                    "none".into()
                } else {
                    known.join(", ")
                }
            )));
        }
        let mut c: Vec<String> = ["Fx", "Fy", "Fz"]
            .iter()
            .map(|s| format!("{}.{s}", self.tool))
            .collect();
        if self.area.is_some() {
            c.push(format!("{}.pressure", self.tool));
        }
        Ok(c)
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let ti = self.index(cx.tool_labels).expect("checked");
        let mut f = Vector3::zeros();
        for el in cx.contact {
            if matches!(el.pair, Pair::Tool { tool, .. } if tool == ti) {
                f += el.normal * el.normal_force + el.friction_force;
            }
        }
        out.extend_from_slice(f.as_slice());
        if let Some(a) = self.area {
            out.push(f.norm() / a);
        }
    }
}

/// Totals of filament–filament contact: columns `contact.normal_force` (sum), `contact.active`
/// (elements carrying force), `contact.max_penetration` (largest −g / r).
#[derive(Debug, Clone, Default, Serialize, Deserialize, Params)]
pub struct ContactForces;
impl Validate for ContactForces {}
register_plugin!(tela_core::probe::Probe, ContactForces, unit);

impl Probe for ContactForces {
    fn columns(&self, _: &Model, _: &tela_core::probe::Names) -> Result<Vec<String>> {
        Ok(vec![
            "contact.normal_force".into(),
            "contact.active".into(),
            "contact.max_penetration".into(),
        ])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let (mut f, mut n, mut p) = (0.0, 0.0, 0.0f64);
        for el in cx
            .contact
            .iter()
            .filter(|e| matches!(e.pair, Pair::Filaments { .. }))
        {
            if el.normal_force > 0.0 {
                f += el.normal_force;
                n += 1.0;
            }
            p = p.max(-el.gap / el.scale.radius);
        }
        out.extend_from_slice(&[f, n, p]);
    }
}

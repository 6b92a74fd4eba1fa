//! Node probes: position, displacement and rotation of a section.

use tela_core::prelude::*;

fn label(l: &Option<String>, n: &NodeRef) -> String {
    l.clone().unwrap_or_else(|| match n.at {
        NodeAt::Start => format!("{}@start", n.filament),
        NodeAt::End => format!("{}@end", n.filament),
        NodeAt::Node(i) => format!("{}@{i}", n.filament),
    })
}

fn columns(
    prefix: &str,
    l: &Option<String>,
    n: &NodeRef,
    model: &Model,
    names: [&str; 3],
) -> Result<Vec<String>> {
    model.node(n)?;
    let base = label(l, n);
    Ok(names
        .iter()
        .map(|c| format!("{base}.{prefix}{c}"))
        .collect())
}

/// Current position of a node's centroid: columns `<label>.x`, `.y`, `.z`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct NodePosition {
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Column prefix (default `filament@end` style).
    #[serde(default)]
    pub label: Option<String>,
}
impl Validate for NodePosition {}
register_plugin!(tela_core::probe::Probe, NodePosition);

impl Probe for NodePosition {
    fn columns(&self, model: &Model, _: &[Option<String>]) -> Result<Vec<String>> {
        columns("", &self.label, &self.node, model, ["x", "y", "z"])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let n = cx.model.node(&self.node).expect("checked");
        out.extend_from_slice(cx.model.position(cx.q, n).as_slice());
    }
}

/// Displacement of a node's centroid from the reference: columns `<label>.ux`, `.uy`, `.uz`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct NodeDisplacement {
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Column prefix.
    #[serde(default)]
    pub label: Option<String>,
}
impl Validate for NodeDisplacement {}
register_plugin!(tela_core::probe::Probe, NodeDisplacement);

impl Probe for NodeDisplacement {
    fn columns(&self, model: &Model, _: &[Option<String>]) -> Result<Vec<String>> {
        columns("u", &self.label, &self.node, model, ["x", "y", "z"])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let m = cx.model;
        let n = m.node(&self.node).expect("checked");
        out.extend_from_slice((m.position(cx.q, n) - m.position(&m.reference, n)).as_slice());
    }
}

/// Rotation of a section from its reference orientation, as a rotation vector (axis × angle,
/// angle in [0, π]): the rotation closest to the map of reference to current directors
/// (polar decomposition, so section stretch and flattening are filtered out).
/// Columns `<label>.rx`, `.ry`, `.rz`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct NodeRotation {
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Column prefix.
    #[serde(default)]
    pub label: Option<String>,
}
impl Validate for NodeRotation {}
register_plugin!(tela_core::probe::Probe, NodeRotation);

/// The rotation carrying the reference directors to the current ones, in the least-squares
/// (polar) sense, with the third direction completed by the cross product.
pub fn section_rotation(model: &Model, q: &[f64], n: usize) -> nalgebra::Rotation3<f64> {
    let d = |q: &[f64], i| model.director(q, n, i).expect("directors");
    let (a1, a2) = (d(&model.reference, 0), d(&model.reference, 1));
    let (b1, b2) = (d(q, 0), d(q, 1));
    let a = Matrix3::from_columns(&[a1, a2, a1.cross(&a2).normalize()]);
    let b = Matrix3::from_columns(&[b1, b2, b1.cross(&b2).normalize()]);
    nalgebra::Rotation3::from_matrix_eps(
        &(b * a.transpose()),
        1e-14,
        200,
        nalgebra::Rotation3::identity(),
    )
}

impl Probe for NodeRotation {
    fn columns(&self, model: &Model, _: &[Option<String>]) -> Result<Vec<String>> {
        model.require_directors("NodeRotation")?;
        columns("r", &self.label, &self.node, model, ["x", "y", "z"])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let n = cx.model.node(&self.node).expect("checked");
        out.extend_from_slice(section_rotation(cx.model, cx.q, n).scaled_axis().as_slice());
    }
}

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
    fn columns(&self, model: &Model, _: &tela_core::probe::Names) -> Result<Vec<String>> {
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
    fn columns(&self, model: &Model, _: &tela_core::probe::Names) -> Result<Vec<String>> {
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
    // Polar decomposition by SVD: the orthogonal factor U Vᵀ, a proper rotation since
    // det(b aᵀ) > 0 for right-handed director frames.
    let svd = (b * a.transpose()).svd(true, true);
    let r = svd.u.expect("u") * svd.v_t.expect("v_t");
    nalgebra::Rotation3::from_matrix_unchecked(r)
}

/// The rotation vector (axis × angle, angle ∈ [0, π]) of a rotation matrix, robust at π where
/// the skew part vanishes (the axis is then read from R + I).
pub fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    let cos = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let angle = cos.acos();
    let skew = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) / 2.0;
    if angle < 1e-12 {
        return skew;
    }
    if angle < std::f64::consts::PI - 1e-6 {
        return skew * (angle / angle.sin());
    }
    // Near π: R + I = 2 n nᵀ (up to O(π − angle)); take its largest column, sign from the skew part.
    let p = r + Matrix3::identity();
    let j = (0..3)
        .max_by(|&a, &b| p.column(a).norm().total_cmp(&p.column(b).norm()))
        .unwrap();
    let mut axis = p.column(j).normalize();
    if axis.dot(&skew) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

impl Probe for NodeRotation {
    fn columns(&self, model: &Model, _: &tela_core::probe::Names) -> Result<Vec<String>> {
        model.require_section_frames("NodeRotation")?;
        columns("r", &self.label, &self.node, model, ["x", "y", "z"])
    }
    fn sample(&self, cx: &ProbeContext, out: &mut Vec<f64>) {
        let n = cx.model.node(&self.node).expect("checked");
        out.extend_from_slice(
            rotation_vector(section_rotation(cx.model, cx.q, n).matrix()).as_slice(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_inverts_rodrigues_up_to_pi() {
        for (axis, angle) in [
            (Vector3::new(0.0, 1.0, 0.0), 0.3),
            (Vector3::new(1.0, 2.0, -0.5).normalize(), 2.9),
            (Vector3::new(0.0, 1.0, 0.0), std::f64::consts::PI),
            (Vector3::new(0.6, 0.0, 0.8), std::f64::consts::PI - 1e-9),
            (Vector3::new(1.0, 0.0, 0.0), 0.0),
        ] {
            let r = nalgebra::Rotation3::from_scaled_axis(axis * angle);
            let v = rotation_vector(r.matrix());
            assert!((v - axis * angle).norm() < 1e-7, "{axis} {angle}: {v}");
        }
    }
}

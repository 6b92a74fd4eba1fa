//! A section's frame as the conditions use it, for either kind of layout ([`DofLayout`]): two
//! directors d₁, d₂ that are DOFs, or a rigid section R = exp(θ̂) R_c whose incremental rotation
//! θ is the unknown (`crate::rotation`). A condition asks the model for what it needs — a
//! section turned rigidly from its reference ([`Model::turned_section`]), a component of a
//! director as a constraint row ([`Model::director_row`]), the rows that tie the frames of two
//! sections ([`Model::frame_tie`]) — and never reads the layout's slots itself, so one condition
//! serves every beam model whose sections have a frame.
//!
//! On director DOFs these rows are linear. On rotational DOFs they are written in the rotation
//! update's own parametrisation: exact values, exact gradients, and the curvature ∂²c/∂θ²
//! exact at θ = 0, where the beam model's multiplicative update leaves every node between two
//! corrections — so a tie is satisfied exactly at convergence, not to first order.

use crate::constraint::{Row, RowBuilder};
use crate::model::{DofLayout, Model};
use crate::rotation::{skew, tangent_map};
use nalgebra::{Matrix3, Vector3};

/// A section measured in a frame: its node and the frame P = [D₁ D₂ D₃] (a rigid body's, or
/// the fixed global axes) at the state and at the reference.
#[derive(Debug, Clone, Copy)]
pub struct FramedSection {
    pub node: usize,
    pub frame: Matrix3<f64>,
    pub frame0: Matrix3<f64>,
}

impl DofLayout {
    /// Whether a section's frame is made of director DOFs, in which a tie of two frames is
    /// linear ([`Model::frame_tie`]) — and so differs at second order from the beam model's
    /// finite-rotation update (`crate::solver::Update::Auto` then adds the corrections). False
    /// for rotational DOFs, whose ties are written in the update's own parametrisation.
    pub fn linear_frames(&self) -> bool {
        self.directors.len() >= 2
    }
}

/// axial(M) = ½ (M₃₂ − M₂₃, M₁₃ − M₃₁, M₂₁ − M₁₂): sin φ n for a rotation by φ about n.
fn axial(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5
}

impl Model {
    fn rotation_slots(&self) -> Option<(usize, usize)> {
        Some((self.layout.rotation?, self.layout.orientation?))
            .filter(|_| !self.layout.linear_frames())
    }
    fn theta(&self, q: &[f64], n: usize) -> Vector3<f64> {
        let t = self.dof(n, self.layout.rotation.expect("rotational DOFs"));
        Vector3::new(q[t], q[t + 1], q[t + 2])
    }
    fn section(&self, q: &[f64], n: usize) -> Matrix3<f64> {
        let p = self.layout.per_node;
        self.layout
            .orientation_of(&q[n * p..(n + 1) * p])
            .expect("rotational DOFs")
    }

    /// The prescribed values that turn the section of node `n` rigidly by the rotation vector
    /// `turn` from its reference: d_α = R D_α on director DOFs; θ = 0 and R_c = R R_c⁰ on
    /// rotational DOFs. Nothing for a layout without section frames
    /// ([`Model::require_section_frames`]).
    pub fn turned_section(&self, n: usize, turn: &Vector3<f64>, out: &mut Vec<(usize, f64)>) {
        if let Some((t, o)) = self.rotation_slots() {
            let c0 = &self.reference[self.dof(n, o)..self.dof(n, o) + 4];
            let c = crate::rotation::compose(turn, c0);
            for k in 0..3 {
                out.push((self.dof(n, t + k), 0.0));
            }
            for (k, v) in c.into_iter().enumerate() {
                out.push((self.dof(n, o + k), v));
            }
            return;
        }
        let r = nalgebra::Rotation3::from_scaled_axis(*turn);
        for (i, &off) in self.layout.directors.iter().enumerate().take(2) {
            let d = r * self.director(&self.reference, n, i).expect("directors");
            for k in 0..3 {
                out.push((self.dof(n, off + k), d[k]));
            }
        }
    }

    /// Turns node `n` of state `q` rigidly by the rotation vector `turn` about the point
    /// `centre`: its centroid x → c + R (x − c), and its section — d_α → R d_α on director
    /// DOFs; on rotational DOFs θ → R θ and R_c → R R_c, so that exp((Rθ)^) R R_c =
    /// R exp(θ̂) R_c. Other DOFs of the node (frame-invariant by the layout's contract) are
    /// left. What a kinematic first guess uses to carry sections along a prescribed turn
    /// ([`crate::bc::BoundaryCondition::predict`]).
    pub fn turn_node(&self, q: &mut [f64], n: usize, centre: &Vector3<f64>, turn: &Vector3<f64>) {
        let r = nalgebra::Rotation3::from_scaled_axis(*turn);
        let x = centre + r * (self.position(q, n) - centre);
        let p = self.dof(n, self.layout.position);
        q[p..p + 3].copy_from_slice(x.as_slice());
        if let Some((t, o)) = self.rotation_slots() {
            let th = r * self.theta(q, n);
            let (t, o) = (self.dof(n, t), self.dof(n, o));
            q[t..t + 3].copy_from_slice(th.as_slice());
            let c = crate::rotation::compose(turn, &q[o..o + 4]);
            q[o..o + 4].copy_from_slice(&c);
            return;
        }
        for &off in &self.layout.directors {
            let at = self.dof(n, off);
            let d = r * Vector3::new(q[at], q[at + 1], q[at + 2]);
            q[at..at + 3].copy_from_slice(d.as_slice());
        }
    }

    /// The row c = scale · dᵢ·g (director `i` of node `n` along the fixed vector `g`): linear
    /// on director DOFs; on rotational DOFs ∂c/∂θ = scale T(θ)ᵀ (dᵢ × g) and, at θ = 0,
    /// ∂²c/∂θ∂θ = scale (sym(g dᵢᵀ) − (g·dᵢ) I).
    pub fn director_row(&self, q: &[f64], n: usize, i: usize, g: &Vector3<f64>, scale: f64) -> Row {
        let Some((t, _)) = self.rotation_slots() else {
            let off = self.layout.directors[i];
            return RowBuilder::new(q)
                .add_vec(self.dof(n, off), &(g * scale))
                .finish();
        };
        let d = self.section(q, n).column(i).into_owned();
        let grad = tangent_map(&self.theta(q, n)).transpose() * d.cross(g) * scale;
        let gd = g * d.transpose();
        let h = ((gd + gd.transpose()) * 0.5 - Matrix3::identity() * g.dot(&d)) * scale;
        let dofs: [usize; 3] = std::array::from_fn(|k| self.dof(n, t + k));
        Row {
            terms: (0..3).map(|k| (dofs[k], grad[k])).collect(),
            value: scale * d.dot(g),
            curvature: (0..9)
                .map(|a| (dofs[a / 3], dofs[a % 3], h[(a / 3, a % 3)]))
                .collect(),
        }
    }

    /// The rows that tie the frame of section `end`, seen in its frame, to that of section
    /// `start` in its own, relative to the reference (scaled by `scale`, a length: the rows
    /// are then lengths at the section's contour).
    ///
    /// * Director DOFs, six linear rows: scale [(dⱼᵉ·Dᵢᵉ − dⱼˢ·Dᵢˢ) − (reference)], j = 1, 2,
    ///   i = 1, 2, 3 (the directors may stretch and shear; their components are tied).
    /// * Rotational DOFs, three rows: with Q = Pᵀ R (P₀ᵀ R₀)ᵀ a section's turn from its
    ///   reference written in its frame, c = scale · axial(Qₑ Qₛᵀ) = scale · sin φ n for the
    ///   relative turn φ n of the two sections — zero exactly when they have turned alike.
    ///   With Z = Qₑ Qₛᵀ and G = ½ (tr Z I − Z): ∂c/∂θₑ = scale G Pₑᵀ T(θₑ),
    ///   ∂c/∂θₛ = −scale G Z Pₛᵀ T(θₛ); the curvature is that of Z = exp(û) Z₀ exp(−v̂),
    ///   u = Pₑᵀθₑ, v = Pₛᵀθₛ, at u = v = 0.
    pub fn frame_tie(
        &self,
        q: &[f64],
        start: &FramedSection,
        end: &FramedSection,
        scale: f64,
    ) -> Vec<Row> {
        let Some((t, _)) = self.rotation_slots() else {
            let r0 = &self.reference;
            let mut rows = Vec::with_capacity(6);
            for j in 0..2 {
                let off = self.layout.directors[j];
                for i in 0..3 {
                    let d0 = |s: &FramedSection| {
                        self.director(r0, s.node, j)
                            .expect("directors")
                            .dot(&s.frame0.column(i))
                    };
                    let mut rb = RowBuilder::new(q);
                    rb.add_vec(self.dof(end.node, off), &(end.frame.column(i) * scale));
                    rb.add_vec(self.dof(start.node, off), &(-start.frame.column(i) * scale));
                    rb.constant(-scale * (d0(end) - d0(start)));
                    rows.push(rb.finish());
                }
            }
            return rows;
        };
        let turn = |s: &FramedSection| {
            s.frame.transpose()
                * self.section(q, s.node)
                * self.section(&self.reference, s.node).transpose()
                * s.frame0
        };
        let z = turn(end) * turn(start).transpose();
        let c = axial(&z) * scale;
        let g = (Matrix3::identity() * z.trace() - z) * 0.5;
        let je = g * end.frame.transpose() * tangent_map(&self.theta(q, end.node)) * scale;
        let js = -g * z * start.frame.transpose() * tangent_map(&self.theta(q, start.node)) * scale;
        let de: [usize; 3] = std::array::from_fn(|k| self.dof(end.node, t + k));
        let ds: [usize; 3] = std::array::from_fn(|k| self.dof(start.node, t + k));
        // ∂u/∂θₑ,m = Pₑᵀ e_m, ∂v/∂θₛ,m = Pₛᵀ e_m.
        let f: [Matrix3<f64>; 3] = std::array::from_fn(|m| skew(&end.frame.row(m).transpose()));
        let h: [Matrix3<f64>; 3] = std::array::from_fn(|m| skew(&start.frame.row(m).transpose()));
        let mut second: Vec<(usize, usize, Vector3<f64>)> = Vec::with_capacity(36);
        for m in 0..3 {
            for n in 0..3 {
                let ee = (f[m] * f[n] + f[n] * f[m]) * z * 0.5;
                let ss = z * (h[m] * h[n] + h[n] * h[m]) * 0.5;
                let es = -f[m] * z * h[n];
                second.push((de[m], de[n], axial(&ee) * scale));
                second.push((ds[m], ds[n], axial(&ss) * scale));
                second.push((de[m], ds[n], axial(&es) * scale));
                second.push((ds[n], de[m], axial(&es) * scale));
            }
        }
        (0..3)
            .map(|k| Row {
                terms: (0..3)
                    .map(|m| (de[m], je[(k, m)]))
                    .chain((0..3).map(|m| (ds[m], js[(k, m)])))
                    .collect(),
                value: c[k],
                curvature: second.iter().map(|&(a, b, v)| (a, b, v[k])).collect(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::quaternion_of;

    /// A model of four nodes on the rod's layout (centroid, θ, quaternion), no elements.
    fn rod_nodes(n: usize) -> Model {
        let layout = DofLayout {
            per_node: 10,
            position: 0,
            directors: Vec::new(),
            rotation: Some(3),
            orientation: Some(6),
        };
        let mut reference = vec![0.0; 10 * n];
        for i in 0..n {
            let r = crate::rotation::orientation(
                &Vector3::new(0.3 * i as f64, -0.2, 0.1 + 0.4 * i as f64),
                &[1.0, 0.0, 0.0, 0.0],
            );
            reference[10 * i + 6..10 * i + 10].copy_from_slice(&quaternion_of(&r));
        }
        Model {
            beam: "test".into(),
            layout,
            filaments: Vec::new(),
            reference,
            elements: Vec::new(),
            stacking: None,
            periods: Vec::new(),
            bodies: Vec::new(),
            modulus: 1.0,
        }
    }

    fn frame(v: Vector3<f64>) -> Matrix3<f64> {
        crate::rotation::orientation(&v, &[1.0, 0.0, 0.0, 0.0])
    }

    /// Turns node `n`'s stored orientation by `w` (θ stays 0).
    fn turn_node(q: &mut [f64], n: usize, w: Vector3<f64>) {
        let c = crate::rotation::compose(&w, &q[10 * n + 6..10 * n + 10]);
        q[10 * n + 6..10 * n + 10].copy_from_slice(&c);
    }

    /// Rows and their derivatives at q: the gradient against central differences of the value
    /// in θ, the curvature against central differences of the gradient, at θ = 0.
    fn check_rows(q: &[f64], rows: impl Fn(&[f64]) -> Vec<Row>) {
        let h = 1e-6;
        let base = rows(q);
        for (k, row) in base.iter().enumerate() {
            for &(d, a) in &row.terms {
                let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
                qp[d] += h;
                qm[d] -= h;
                let fd = (rows(&qp)[k].value - rows(&qm)[k].value) / (2.0 * h);
                assert!((fd - a).abs() < 1e-8, "row {k} dof {d}: ∂c {a} vs {fd}");
                let grad = |q: &[f64], j: usize| {
                    rows(q)[k]
                        .terms
                        .iter()
                        .filter(|t| t.0 == j)
                        .map(|t| t.1)
                        .sum::<f64>()
                };
                for &(j, _) in &row.terms {
                    let fd2 = (grad(&qp, j) - grad(&qm, j)) / (2.0 * h);
                    let an: f64 = row
                        .curvature
                        .iter()
                        .filter(|c| c.0 == d && c.1 == j)
                        .map(|c| c.2)
                        .sum();
                    assert!(
                        (fd2 - an).abs() < 1e-7,
                        "row {k} ({d}, {j}): ∂²c {an} vs {fd2}"
                    );
                }
            }
        }
    }

    #[test]
    fn rotational_frame_tie_has_exact_derivatives_and_vanishes_for_alike_turns() {
        let m = rod_nodes(2);
        let (s, e) = (
            FramedSection {
                node: 0,
                frame: frame(Vector3::new(0.1, 0.5, -0.3)),
                frame0: frame(Vector3::new(0.0, 0.2, 0.0)),
            },
            FramedSection {
                node: 1,
                frame: frame(Vector3::new(-0.4, 0.2, 0.7)),
                frame0: frame(Vector3::new(0.3, 0.0, 0.1)),
            },
        );
        let mut q = m.reference.clone();
        turn_node(&mut q, 0, Vector3::new(0.2, -0.1, 0.3));
        turn_node(&mut q, 1, Vector3::new(-0.3, 0.25, 0.1));
        check_rows(&q, |q| m.frame_tie(q, &s, &e, 0.7));
        // At θ ≠ 0 the gradient stays exact (T(θ)).
        let mut qt = q.clone();
        qt[3..6].copy_from_slice(&[0.1, -0.2, 0.05]);
        qt[13..16].copy_from_slice(&[-0.07, 0.02, 0.3]);
        let h = 1e-6;
        for (k, row) in m.frame_tie(&qt, &s, &e, 0.7).iter().enumerate() {
            for &(d, a) in &row.terms {
                let (mut qp, mut qm) = (qt.clone(), qt.clone());
                qp[d] += h;
                qm[d] -= h;
                let fd = (m.frame_tie(&qp, &s, &e, 0.7)[k].value
                    - m.frame_tie(&qm, &s, &e, 0.7)[k].value)
                    / (2.0 * h);
                assert!((fd - a).abs() < 1e-8, "θ ≠ 0, row {k} dof {d}: {a} vs {fd}");
            }
        }
        // Both sections turned by the same turn written in their frames: no violation.
        let w = Vector3::new(0.4, -0.9, 1.3);
        // Qₛ = Pₛᵀ Rₛ R₀ᵀ P₀ₛ = exp(ŵ) needs Rₛ R₀ᵀ = Pₛ exp(ŵ) P₀ₛᵀ.
        let mut q = m.reference.clone();
        for sec in [&s, &e] {
            let want = sec.frame * frame(w) * sec.frame0.transpose();
            let ang = nalgebra::Rotation3::from_matrix(&want).scaled_axis();
            turn_node(&mut q, sec.node, ang);
        }
        for row in m.frame_tie(&q, &s, &e, 1.0) {
            assert!(row.value.abs() < 1e-14, "{}", row.value);
        }
        // One of them turned further by φ about n: the rows are sin φ n in the end's frame.
        let phi = Vector3::new(0.0, 0.6, 0.8) * 0.3;
        turn_node(&mut q, 1, e.frame * phi);
        let c: Vector3<f64> =
            Vector3::from_iterator(m.frame_tie(&q, &s, &e, 1.0).iter().map(|r| r.value));
        let want = phi.normalize() * phi.norm().sin();
        assert!((c - want).norm() < 1e-14, "{c} vs {want}");
    }

    #[test]
    fn rotational_director_row_has_exact_derivatives() {
        let m = rod_nodes(1);
        let mut q = m.reference.clone();
        turn_node(&mut q, 0, Vector3::new(0.5, 0.1, -0.8));
        let g = Vector3::new(0.3, -1.2, 0.4);
        for i in 0..3 {
            check_rows(&q, |q| vec![m.director_row(q, 0, i, &g, 0.3)]);
            let d = m.director(&q, 0, i).unwrap();
            assert!((m.director_row(&q, 0, i, &g, 0.3).value - 0.3 * d.dot(&g)).abs() < 1e-15);
        }
    }

    #[test]
    fn a_turned_section_is_the_reference_turned() {
        let m = rod_nodes(2);
        let w = Vector3::new(0.2, 1.1, -0.4);
        let mut out = Vec::new();
        m.turned_section(1, &w, &mut out);
        let mut q = m.reference.clone();
        for (d, v) in out {
            q[d] = v;
        }
        let r = frame(w);
        for i in 0..3 {
            let want = r * m.director(&m.reference, 1, i).unwrap();
            assert!((m.director(&q, 1, i).unwrap() - want).norm() < 1e-14);
        }
    }
}

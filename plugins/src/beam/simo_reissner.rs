//! The geometrically exact rod of Simo and Reissner (a Cosserat rod with rigid sections):
//! Simo, CMAME 49 (1985) 55–70; Simo & Vu-Quoc, CMAME 58 (1986) 79–116; the interpolation of
//! relative rotations of Crisfield & Jelenić, Proc R Soc A 455 (1999) 1125–1147.
//!
//! **Kinematics.** A section is rigid: x(ξ₁, ξ₂, s) = x₀(s) + ξ_α d_α(s), d_i = R E_i with R a
//! rotation. A node carries its centroid x₀, an incremental rotation vector θ (3 unknowns) and
//! the stored orientation R_c (a unit quaternion, configuration only, not an unknown), with
//! R = exp(θ̂) R_c ([`tela_core::rotation`]). After each Newton correction `update_node` folds
//! θ into R_c (R_c ← exp(θ̂ + Δθ̂) R_c, θ ← 0), so θ stays near zero and no parametrisation
//! singularity is ever met, however far the sections turn: 10 values per node, 6 unknowns.
//!
//! **Strains** (material, in the section frame): Γ = Rᵀ x₀′ − Γ⁰, K = axial(Rᵀ R′) − K⁰, the
//! reference values (a curved or twisted reference is stress-free).
//!
//! **Element.** Two nodes a, b. The relative rotation R_aᵀ R_b = exp(φ̂) is interpolated,
//! R(s) = R_a exp(s φ̂ / L) (Crisfield–Jelenić with two nodes): the curvature K = φ / L is
//! constant, objective (it depends on relative rotations only) and path-independent (on total
//! rotations only). One integration point at the midpoint, R_m = R_a exp(φ̂/2),
//! Γ = R_mᵀ (x_b − x_a)/L: reduced integration, free of shear locking.
//!
//! **Section law** (linear elastic): W = ½ L [Γᵀ C_Γ Γ + Kᵀ C_K K], C_Γ = diag(k G A, k G A,
//! E A), C_K = diag(E I, E I, G J) / N_f, with E, G from the material's rod law and the
//! macro-filament reduction I* = N_f I_f = I_M / N_f of eq. (4) on bending and torsion only,
//! exactly as the director beam's section data.
//!
//! **Derivatives.** Energy, force and tangent come from one evaluation of the energy in
//! second-order forward automatic differentiation over the element's 12 unknowns
//! ([`super::hyperdual`]): exact to round-off and symmetric.

use super::hyperdual::{Dual2, Scalar};
use tela_core::beam::{BeamModel, ElementOutput, ElementSet};
use tela_core::material::Material;
use tela_core::prelude::*;
use tela_core::rotation;

/// Values per node: centroid (0..3), rotation θ (3..6), orientation quaternion (6..10).
const P: usize = 10;
/// Unknowns per element.
const U: usize = 12;
type D = Dual2<U>;

fn one() -> f64 {
    1.0
}

/// Geometrically exact (Simo–Reissner) rod: rigid circular sections, centroid and rotation per
/// node (6 unknowns), linear elastic section law, macro-filament bending reduction.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct SimoReissnerRod {
    /// Shear correction factor k of the transverse shear stiffness k G A (default 1, the value
    /// the director beam's kinematics give; 6(1+ν)/(7+6ν) ≈ 0.886 is Timoshenko's for a disc).
    #[serde(default = "one")]
    pub shear_factor: f64,
}

impl Default for SimoReissnerRod {
    fn default() -> Self {
        Self { shear_factor: 1.0 }
    }
}
impl Validate for SimoReissnerRod {
    fn validate(&self) -> Result<(), ParamError> {
        positive("shear_factor", self.shear_factor)
    }
}
register_plugin!(tela_core::beam::BeamModel, SimoReissnerRod);

/// Quaternion (w, x, y, z) product a ⊗ b.
fn qmul<S: Scalar>(a: &[S; 4], b: &[S; 4]) -> [S; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// a ⊗ b with a constant b (scalar products only: cheap for dual numbers).
fn qmul_const<S: Scalar>(a: &[S; 4], b: &[f64; 4]) -> [S; 4] {
    [
        a[0] * b[0] + a[1] * -b[1] + a[2] * -b[2] + a[3] * -b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] + a[3] * -b[2],
        a[0] * b[2] + a[1] * -b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] + a[2] * -b[1] + a[3] * b[0],
    ]
}

fn conj<S: Scalar>(a: &[S; 4]) -> [S; 4] {
    [a[0], -a[1], -a[2], -a[3]]
}

/// Rᵀ v for the rotation of the unit quaternion `a`.
fn rotate_back<S: Scalar>(a: &[S; 4], v: &[S; 3]) -> [S; 3] {
    let p = [S::cst(0.0), v[0], v[1], v[2]];
    let r = qmul(&qmul(&conj(a), &p), a);
    [r[1], r[2], r[3]]
}

/// The quaternion of exp(θ̂): (cos(φ/2), sin(φ/2)/φ θ), by its series near φ = 0 (where √φ² has
/// no derivative).
fn exp_quat<S: Scalar>(t: &[S; 3]) -> [S; 4] {
    let p2 = t[0] * t[0] + t[1] * t[1] + t[2] * t[2];
    let (c, s) = if p2.val() < 1e-2 {
        // cos(φ/2) = Σ (−x)^k/(2k)!, sin(φ/2)/φ = ½ Σ (−x)^k/(2k+1)!, x = φ²/4.
        let x = p2 * 0.25;
        let (mut c, mut s, mut term) = (S::cst(0.0), S::cst(0.0), S::cst(1.0));
        // Five terms: the first left out is below 10⁻¹⁹.
        for k in 0..5 {
            let k2 = 2.0 * k as f64;
            c = c + term * (1.0 / factorial(k2));
            s = s + term * (0.5 / factorial(k2 + 1.0));
            term = -(term * x);
        }
        (c, s)
    } else {
        let p = p2.sqrt();
        ((p * 0.5).cos(), (p * 0.5).sin() / p)
    };
    [c, t[0] * s, t[1] * s, t[2] * s]
}

fn factorial(n: f64) -> f64 {
    (1..=n as u32).map(f64::from).product()
}

/// The rotation vector φ of the unit quaternion `a` with a₀ ≥ 0 (|φ| ≤ π):
/// φ = 2 atan(|v|/w)/|v| v, by the series of atan(x)/x near |v| = 0.
fn log_quat<S: Scalar>(a: &[S; 4]) -> [S; 3] {
    let s2 = a[1] * a[1] + a[2] * a[2] + a[3] * a[3];
    let w = a[0];
    let x2 = s2 / (w * w);
    let f = if x2.val() < 1e-3 {
        // atan(x)/x = Σ (−x²)^k/(2k+1).
        let (mut f, mut term) = (S::cst(0.0), S::cst(1.0));
        // Six terms: the first left out is below 10⁻¹⁹.
        for k in 0..6 {
            f = f + term * (1.0 / (2 * k + 1) as f64);
            term = -(term * x2);
        }
        f / w
    } else {
        let s = s2.sqrt();
        (s / w).atan() / s
    };
    [a[1] * f * 2.0, a[2] * f * 2.0, a[3] * f * 2.0]
}

/// Strains (Γ, K) of an element of reference length `l` from the centroids, the incremental
/// rotations and the stored quaternions of its nodes.
fn strains<S: Scalar>(x: [[S; 3]; 2], theta: [[S; 3]; 2], rc: [[f64; 4]; 2], l: f64) -> [S; 6] {
    let node = |i: usize| qmul_const(&exp_quat(&theta[i]), &rc[i]);
    let (qa, qb) = (node(0), node(1));
    let mut rel = qmul(&conj(&qa), &qb);
    if rel[0].val() < 0.0 {
        rel = rel.map(|v| -v);
    }
    // Half of the relative rotation: (1 + rel)/|1 + rel|, |1 + rel|² = 2(1 + w).
    let norm = ((rel[0] + 1.0) * 2.0).sqrt();
    let half = [
        (rel[0] + 1.0) / norm,
        rel[1] / norm,
        rel[2] / norm,
        rel[3] / norm,
    ];
    let qm = qmul(&qa, &half);
    let chord = [0, 1, 2].map(|k| (x[1][k] - x[0][k]) * (1.0 / l));
    let gamma = rotate_back(&qm, &chord);
    let phi = log_quat(&rel);
    [
        gamma[0],
        gamma[1],
        gamma[2],
        phi[0] * (1.0 / l),
        phi[1] * (1.0 / l),
        phi[2] * (1.0 / l),
    ]
}

#[derive(Debug, Clone)]
struct Element {
    nodes: [usize; 2],
    length: f64,
    /// Strains of the reference configuration (Γ⁰, K⁰).
    reference: [f64; 6],
}

pub struct RodElements {
    elements: Vec<Element>,
    /// Diagonal section stiffness: k G A, k G A, E A, E I/N_f, E I/N_f, G J/N_f.
    stiffness: [f64; 6],
}

/// Unknowns of the element (x_a, θ_a, x_b, θ_b) and their places in its 20 values.
fn unknown_index(k: usize) -> usize {
    if k < 6 {
        k
    } else {
        P + k - 6
    }
}

fn quats(q: &[f64]) -> [[f64; 4]; 2] {
    let n = |o: usize| {
        let v = [q[o], q[o + 1], q[o + 2], q[o + 3]];
        let s = v.iter().map(|c| c * c).sum::<f64>().sqrt();
        v.map(|c| c / s)
    };
    [n(6), n(P + 6)]
}

impl RodElements {
    fn build(spec: &FilamentSpec, material: &dyn Material, shear: f64) -> Result<Self> {
        let n = spec.nodes.len();
        if n < 2 {
            return Err(Error::model(format!(
                "filament '{}': needs at least 2 nodes",
                spec.name
            )));
        }
        let reference = reference_dofs(spec)?;
        let mut elements = Vec::with_capacity(n - 1);
        for e in 0..n - 1 {
            let length = (spec.nodes[e + 1] - spec.nodes[e]).norm();
            if !(length > 0.0) {
                return Err(Error::model(format!(
                    "filament '{}': element {e} has zero length",
                    spec.name
                )));
            }
            let q = &reference[e * P..(e + 2) * P];
            let v = |o: usize| [q[o], q[o + 1], q[o + 2]];
            let s = strains([v(0), v(P)], [[0.0; 3]; 2], quats(q), length);
            elements.push(Element {
                nodes: [e, e + 1],
                length,
                reference: s,
            });
        }
        let r = spec.section.radius;
        let (area, inertia) = (
            std::f64::consts::PI * r * r,
            std::f64::consts::PI * r.powi(4) / 4.0,
        );
        let rod = material.rod_law();
        let (e_mod, g_mod) = (rod[(0, 0)], 0.5 * (rod[(1, 1)] + rod[(2, 2)]));
        let nf = spec.section.bundle;
        let stiffness = [
            shear * g_mod * area,
            shear * g_mod * area,
            e_mod * area,
            e_mod * inertia / nf,
            e_mod * inertia / nf,
            g_mod * 2.0 * inertia / nf,
        ];
        if stiffness.iter().any(|k| !(k.is_finite() && *k > 0.0)) {
            return Err(Error::model(format!(
                "filament '{}': the section stiffnesses {stiffness:?} (k G A, k G A, E A, E I*, E I*, G J*) must be positive and finite: check the material's rod law and the section's radius and bundle",
                spec.name
            )));
        }
        Ok(Self {
            elements,
            stiffness,
        })
    }

    fn energy<S: Scalar>(&self, el: &Element, u: [S; U], rc: [[f64; 4]; 2]) -> S {
        let x = [[u[0], u[1], u[2]], [u[6], u[7], u[8]]];
        let t = [[u[3], u[4], u[5]], [u[9], u[10], u[11]]];
        let s = strains(x, t, rc, el.length);
        let mut w = S::cst(0.0);
        for ((sk, rk), kk) in s.iter().zip(&el.reference).zip(&self.stiffness) {
            let d = *sk + (-rk);
            w = w + d * d * (0.5 * el.length * kk);
        }
        w
    }
}

/// The reference values of a filament's nodes: centroid, θ = 0, the quaternion of
/// [D₁ D₂ D₁×D₂] (orthonormalised).
fn reference_dofs(spec: &FilamentSpec) -> Result<Vec<f64>> {
    let mut v = Vec::with_capacity(P * spec.nodes.len());
    for (i, (x, [d1, d2])) in spec.nodes.iter().zip(&spec.directors).enumerate() {
        let e1 = d1.normalize();
        let p = d2 - e1 * e1.dot(d2);
        if !(p.norm() > 1e-8 * d2.norm()) || !e1.iter().all(|c| c.is_finite()) {
            return Err(Error::model(format!(
                "filament '{}': the directors of node {i} do not span a section",
                spec.name
            )));
        }
        let e2 = p.normalize();
        let r = Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]);
        v.extend_from_slice(x.as_slice());
        v.extend_from_slice(&[0.0; 3]);
        v.extend_from_slice(&rotation::quaternion_of(&r));
    }
    Ok(v)
}

impl ElementSet for RodElements {
    fn len(&self) -> usize {
        self.elements.len()
    }
    fn nodes_per_element(&self) -> usize {
        2
    }
    fn nodes(&self, e: usize) -> &[usize] {
        &self.elements[e].nodes
    }

    fn evaluate(&self, e: usize, q: &[f64], out: &mut ElementOutput) {
        let el = &self.elements[e];
        let rc = quats(q);
        let u: [D; U] = std::array::from_fn(|k| D::var(k, q[unknown_index(k)]));
        let w = self.energy(el, u, rc);
        out.energy = w.v;
        out.force.iter_mut().for_each(|f| *f = 0.0);
        for k in 0..U {
            out.force[unknown_index(k)] = w.g[k];
        }
        if !out.want_tangent {
            return;
        }
        let n = 2 * P;
        out.tangent.iter_mut().for_each(|t| *t = 0.0);
        for j in 0..U {
            for i in 0..U {
                out.tangent[unknown_index(j) * n + unknown_index(i)] = w.h[i][j];
            }
        }
    }

    /// Centroid: additive. Rotation: the correction is folded into the stored orientation,
    /// R_c ← exp(θ̂ + Δθ̂) R_c and θ ← 0 — the same configuration to first order as θ + Δθ, and θ
    /// stays small. Nodes whose rotation is prescribed (a clamp, a prescribed rotation: θ and
    /// R_c both held) are left alone; a node with some θ components held at a non-zero value is
    /// updated additively.
    fn update_node(&self, q: &mut [f64], dq: &[f64], free: &[bool]) {
        for k in 0..3 {
            q[k] += dq[k];
        }
        if !free[3..6].iter().any(|&f| f) {
            return;
        }
        if (3..6).any(|k| !free[k] && q[k] != 0.0) {
            for k in 3..6 {
                q[k] += dq[k];
            }
            return;
        }
        let theta = Vector3::new(q[3] + dq[3], q[4] + dq[4], q[5] + dq[5]);
        let c = rotation::compose(&theta, &q[6..10]);
        q[6..10].copy_from_slice(&c);
        q[3..6].iter_mut().for_each(|v| *v = 0.0);
    }

    fn field_names(&self) -> Vec<&'static str> {
        vec!["axial_strain", "curvature", "energy_per_length"]
    }

    fn fields(&self, e: usize, q: &[f64], out: &mut Vec<f64>) {
        let el = &self.elements[e];
        let u: [f64; U] = std::array::from_fn(|k| q[unknown_index(k)]);
        let x = [[u[0], u[1], u[2]], [u[6], u[7], u[8]]];
        let t = [[u[3], u[4], u[5]], [u[9], u[10], u[11]]];
        let s = strains(x, t, quats(q), el.length);
        let k = (3..6)
            .map(|i| (s[i] - el.reference[i]).powi(2))
            .sum::<f64>();
        let w = self.energy(el, u, quats(q));
        out.extend_from_slice(&[s[2] - el.reference[2], k.sqrt(), w / el.length]);
    }
}

impl BeamModel for SimoReissnerRod {
    fn layout(&self) -> DofLayout {
        DofLayout {
            per_node: P,
            position: 0,
            directors: Vec::new(),
            rotation: Some(3),
            orientation: Some(6),
        }
    }

    fn reference_dofs(&self, spec: &FilamentSpec) -> Vec<f64> {
        // A degenerate frame is reported by `discretise`; here it gets a placeholder.
        reference_dofs(spec).unwrap_or_else(|_| {
            let mut v = vec![0.0; P * spec.nodes.len()];
            for (i, x) in spec.nodes.iter().enumerate() {
                v[P * i..P * i + 3].copy_from_slice(x.as_slice());
                v[P * i + 6] = 1.0;
            }
            v
        })
    }

    fn discretise(
        &self,
        spec: &FilamentSpec,
        material: &dyn Material,
    ) -> Result<Box<dyn ElementSet>> {
        Ok(Box::new(RodElements::build(
            spec,
            material,
            self.shear_factor,
        )?))
    }
}

#[cfg(test)]
#[path = "simo_reissner_tests.rs"]
mod tests;

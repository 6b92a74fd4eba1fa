//! The enhanced (director) beam of Durville (Comput Mech 49, 2012), the paper's §2.2.
//!
//! **Kinematics.** x(ξ₁, ξ₂, s) = x₀(s) + ξ₁ d₁(s) + ξ₂ d₂(s), (ξ₁, ξ₂) on the reference disc
//! of radius r; d₁, d₂ unconstrained (9 DOF per node: x₀, d₁, d₂), so sections may stretch,
//! shear and flatten. Convected base g₁ = d₁, g₂ = d₂, g₃ = x₀′ + ξ_β d_β′; with the reference
//! base G_i, F = g_i ⊗ Gⁱ and the Green–Lagrange strain E = ½(FᵀF − I) is taken in the
//! reference orthonormal frame (e₁, e₂ in the section, e₃ along the axis).
//!
//! **Element.** 2 nodes, linear interpolation of x₀, d₁, d₂, one integration section at the
//! element midpoint (reduced integration along the axis: no shear or membrane locking; the
//! element still has exactly the 6 rigid-body zero-energy modes, checked in a test).
//! Each section is integrated with Radon's 7-point rule, exact to degree 5 on the disc: E is
//! quadratic in ξ, so energy, force and tangent are integrated exactly over the section.
//!
//! **Law and Poisson locking.** Because d₁, d₂ are constant over a section, E₁₁, E₂₂ cannot
//! vary linearly in ξ under bending, and the plain 3D law gives a bending modulus of λ + 2μ
//! instead of E (+35 % at ν = 0.3). We split the strain of each section into its section mean
//! Ē and the fluctuation E′ = E − Ē, and use
//!
//!   W = ∫ ½ Ē : C : Ē + ½ E′ : C_f : E′ dA,
//!
//! with C the 3D St Venant–Kirchhoff tensor for the mean (axial, shear and in-section
//! response, Poisson contraction included) and C_f the material's rod law (S₁₁ = S₂₂ = S₁₂ = 0
//! condensed out: E for E₃₃, G for the shears) for the fluctuation (bending, torsion). This is
//! a hyperelastic law, so force and tangent are exact derivatives of W; with
//! `poisson_correction: false`, C_f = C (the locking law, kept to show the effect).
//!
//! **Macro-filaments** (eqs. 3–4): C_f is divided by N_f, so bending and torsion stiffness are
//! E I_M / N_f = E N_f I_f while the axial stiffness E A_M is that of the whole bundle.

use nalgebra::{SMatrix, SVector};
use tela_core::beam::{BeamModel, ElementOutput, ElementSet};
use tela_core::material::Material;
use tela_core::prelude::*;

type Mat6 = Matrix6<f64>;
type B = SMatrix<f64, 6, 18>;
type V6 = SVector<f64, 6>;

fn yes() -> bool {
    true
}

/// Finite-strain beam with centroid and two unconstrained directors per node (9 DOF), 3D
/// St Venant–Kirchhoff law, Poisson-locking-free section law, macro-filament bending reduction.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct EnhancedDirectorBeam {
    /// Use the locking-free section law (mean strain with the 3D law, fluctuation with the rod
    /// law). `false` uses the plain 3D law everywhere: bending then comes out (1−ν)/((1+ν)(1−2ν))
    /// times too stiff; kept for demonstrations.
    #[serde(default = "yes")]
    pub poisson_correction: bool,
}

impl Default for EnhancedDirectorBeam {
    fn default() -> Self {
        Self {
            poisson_correction: true,
        }
    }
}
impl Validate for EnhancedDirectorBeam {}
register_plugin!(tela_core::beam::BeamModel, EnhancedDirectorBeam);

/// Radon's 7-point degree-5 rule on the unit disc: (ρ, θ, weight/π).
fn radon7() -> [(f64, f64, f64); 7] {
    let rho = (2.0f64 / 3.0).sqrt();
    let mut pts = [(0.0, 0.0, 0.25); 7];
    for (k, p) in pts.iter_mut().enumerate().skip(1) {
        *p = (rho, (k as f64 - 1.0) * std::f64::consts::PI / 3.0, 0.125);
    }
    pts
}

/// Coefficients of F's columns f_a = Σ_k m[a][k] u_k over the element's six nodal vectors
/// u = (x_A, d1_A, d2_A, x_B, d1_B, d2_B), and the point's weight (reference volume).
#[derive(Debug, Clone, Copy)]
struct SectionPoint {
    m: [[f64; 6]; 3],
    weight: f64,
}

#[derive(Debug, Clone)]
struct Element {
    points: [SectionPoint; 7],
    /// Σ weights: reference volume of the element.
    volume: f64,
    /// Reference length.
    length: f64,
    /// Local node indices.
    nodes: [usize; 2],
}

pub struct DirectorElements {
    elements: Vec<Element>,
    c_mean: Mat6,
    c_fluct: Mat6,
    /// The non-zero 3×3 block of `c_fluct` (rows/columns 33, 23, 13) when it has that shape.
    rod_block: Option<Matrix3<f64>>,
}

/// Coefficients of g_i (i = 1, 2, 3) at section point ξ over the six nodal vectors.
fn g_coefficients(xi: (f64, f64), length: f64) -> [[f64; 6]; 3] {
    let il = 1.0 / length;
    [
        [0.0, 0.5, 0.0, 0.0, 0.5, 0.0],
        [0.0, 0.0, 0.5, 0.0, 0.0, 0.5],
        [-il, -xi.0 * il, -xi.1 * il, il, xi.0 * il, xi.1 * il],
    ]
}

impl DirectorElements {
    fn build(spec: &FilamentSpec, material: &dyn Material, correct: bool) -> Result<Self> {
        let n = spec.nodes.len();
        if n < 2 {
            return Err(Error::model(format!(
                "filament '{}': needs at least 2 nodes",
                spec.name
            )));
        }
        let r = spec.section.radius;
        let area = std::f64::consts::PI * r * r;
        let rule = radon7();
        let mut elements = Vec::with_capacity(n - 1);
        for e in 0..n - 1 {
            let (xa, xb) = (spec.nodes[e], spec.nodes[e + 1]);
            let length = (xb - xa).norm();
            if !(length > 0.0) {
                return Err(Error::model(format!(
                    "filament '{}': element {e} has zero length",
                    spec.name
                )));
            }
            let [d1a, d2a] = spec.directors[e];
            let [d1b, d2b] = spec.directors[e + 1];
            let u = [xa, d1a, d2a, xb, d1b, d2b];
            // Local orthonormal reference frame at the midpoint.
            let t = (xb - xa) / length;
            let (e1, e2) = tela_core::model::frame_normal_to(t, Some((d1a + d1b) * 0.5));
            let frame = Matrix3::from_columns(&[e1, e2, t]);
            let mut points = [SectionPoint {
                m: [[0.0; 6]; 3],
                weight: 0.0,
            }; 7];
            let mut volume = 0.0;
            for (p, &(rho, th, w)) in rule.iter().enumerate() {
                let xi = (r * rho * th.cos(), r * rho * th.sin());
                let c = g_coefficients(xi, length);
                // Reference base G_i in the local frame: J[:, i] = frameᵀ G_i.
                let mut j = Matrix3::zeros();
                for i in 0..3 {
                    let g: Vector3<f64> = (0..6).map(|k| u[k] * c[i][k]).sum();
                    j.set_column(i, &(frame.transpose() * g));
                }
                let det = j.determinant();
                let jinv = j.try_inverse().filter(|_| det > 0.0).ok_or_else(|| {
                    Error::model(format!(
                        "filament '{}', element {e}: degenerate reference section (directors not spanning the section, or radius too large for the curvature)",
                        spec.name
                    ))
                })?;
                let mut m = [[0.0; 6]; 3];
                for (a, row) in m.iter_mut().enumerate() {
                    for (k, v) in row.iter_mut().enumerate() {
                        *v = (0..3).map(|i| c[i][k] * jinv[(i, a)]).sum();
                    }
                }
                let weight = w * area * length * det;
                volume += weight;
                points[p] = SectionPoint { m, weight };
            }
            elements.push(Element {
                points,
                volume,
                length,
                nodes: [e, e + 1],
            });
        }
        let c_mean = material.elasticity();
        let nf = spec.section.bundle;
        let c_fluct = if correct {
            let rod = material.rod_law();
            let mut c = Mat6::zeros();
            for i in 0..3 {
                for j in 0..3 {
                    c[(i + 2, j + 2)] = rod[(i, j)];
                }
            }
            c / nf
        } else {
            c_mean / nf
        };
        let rod_block = correct.then(|| c_fluct.fixed_view::<3, 3>(2, 2).into_owned());
        Ok(Self {
            elements,
            c_mean,
            c_fluct,
            rod_block,
        })
    }

    /// F's columns, strain (Voigt, engineering shear) and its derivative at each point.
    fn kinematics(&self, el: &Element, q: &[f64]) -> ([[Vector3<f64>; 3]; 7], [V6; 7], [B; 7]) {
        let u: [Vector3<f64>; 6] =
            std::array::from_fn(|k| Vector3::new(q[3 * k], q[3 * k + 1], q[3 * k + 2]));
        let mut fs = [[Vector3::zeros(); 3]; 7];
        let mut es = [V6::zeros(); 7];
        let mut bs = [B::zeros(); 7];
        for (p, sp) in el.points.iter().enumerate() {
            let f: [Vector3<f64>; 3] =
                std::array::from_fn(|a| (0..6).map(|k| u[k] * sp.m[a][k]).sum());
            es[p] = V6::new(
                0.5 * (f[0].dot(&f[0]) - 1.0),
                0.5 * (f[1].dot(&f[1]) - 1.0),
                0.5 * (f[2].dot(&f[2]) - 1.0),
                f[1].dot(&f[2]),
                f[0].dot(&f[2]),
                f[0].dot(&f[1]),
            );
            let b = &mut bs[p];
            for k in 0..6 {
                let m = &sp.m;
                for c in 0..3 {
                    let col = 3 * k + c;
                    b[(0, col)] = m[0][k] * f[0][c];
                    b[(1, col)] = m[1][k] * f[1][c];
                    b[(2, col)] = m[2][k] * f[2][c];
                    b[(3, col)] = m[1][k] * f[2][c] + m[2][k] * f[1][c];
                    b[(4, col)] = m[0][k] * f[2][c] + m[2][k] * f[0][c];
                    b[(5, col)] = m[0][k] * f[1][c] + m[1][k] * f[0][c];
                }
            }
            fs[p] = f;
        }
        (fs, es, bs)
    }

    fn mean_strain(el: &Element, es: &[V6; 7]) -> V6 {
        el.points
            .iter()
            .zip(es)
            .map(|(p, e)| e * p.weight)
            .sum::<V6>()
            / el.volume
    }
}

impl ElementSet for DirectorElements {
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
        let (_, es, bs) = self.kinematics(el, q);
        let e_mean = Self::mean_strain(el, &es);
        let s_mean = self.c_mean * e_mean;
        let mut energy = 0.5 * el.volume * e_mean.dot(&s_mean);
        let mut force = SVector::<f64, 18>::zeros();
        let mut stress = [V6::zeros(); 7];
        for p in 0..7 {
            let w = el.points[p].weight;
            let fl = es[p] - e_mean;
            let s_fl = self.c_fluct * fl;
            energy += 0.5 * w * fl.dot(&s_fl);
            stress[p] = s_mean + s_fl;
            force += bs[p].transpose() * (stress[p] * w);
        }
        out.energy = energy;
        out.force[..18].copy_from_slice(force.as_slice());
        if !out.want_tangent {
            return;
        }
        // Material part: V Bᵀ̄ C B̄ + Σ w (B − B̄)ᵀ C_f (B − B̄).
        let b_mean: B = el
            .points
            .iter()
            .zip(&bs)
            .map(|(p, b)| b * p.weight)
            .sum::<B>()
            / el.volume;
        let mut k: SMatrix<f64, 18, 18> = b_mean.transpose() * (self.c_mean * b_mean) * el.volume;
        for p in 0..7 {
            let db = bs[p] - b_mean;
            if let Some(rod) = &self.rod_block {
                // Only the rows 33, 23, 13 of C_f are non-zero: a 3×18 product is enough.
                let db3: SMatrix<f64, 3, 18> = db.fixed_rows::<3>(2).into_owned();
                k += db3.transpose() * (rod * db3) * el.points[p].weight;
            } else {
                k += db.transpose() * (self.c_fluct * db) * el.points[p].weight;
            }
        }
        // Geometric part: Σ_p w (mᵀ S m) ⊗ I₃, S the stress tensor at the point.
        let mut g = [[0.0; 6]; 6];
        for (p, sp) in el.points.iter().enumerate() {
            let s = &stress[p];
            let st = Matrix3::new(s[0], s[5], s[4], s[5], s[1], s[3], s[4], s[3], s[2]) * sp.weight;
            for kk in 0..6 {
                let sm: Vector3<f64> = st * Vector3::new(sp.m[0][kk], sp.m[1][kk], sp.m[2][kk]);
                for (l, gl) in g.iter_mut().enumerate() {
                    gl[kk] += sm[0] * sp.m[0][l] + sm[1] * sp.m[1][l] + sm[2] * sp.m[2][l];
                }
            }
        }
        for (l, gl) in g.iter().enumerate() {
            for (kk, v) in gl.iter().enumerate() {
                for c in 0..3 {
                    k[(3 * kk + c, 3 * l + c)] += v;
                }
            }
        }
        out.tangent[..324].copy_from_slice(k.as_slice());
    }

    /// Directors: the increments (Δd₁, Δd₂) are split into the rotation ω that best explains
    /// them, Δd_α ≈ ω × d_α in the least-squares sense (Σ_α (|d_α|² I − d_α d_αᵀ)) ω =
    /// Σ_α d_α × Δd_α, and a remainder; the rotation is applied exactly, d_α ← R(ω) d_α +
    /// (Δd_α − ω × d_α). To first order this is the additive update, but a rotating section
    /// no longer picks up the spurious stretch |d|² = 1 + |ω|² that makes Newton overshoot on
    /// flexible (macro-)filaments. Nodes with a prescribed director component are updated
    /// additively.
    fn update_node(&self, q: &mut [f64], dq: &[f64], free: &[bool]) {
        for k in 0..3 {
            q[k] += dq[k];
        }
        if !free[3..9].iter().all(|&f| f) {
            for k in 3..9 {
                q[k] += dq[k];
            }
            return;
        }
        let d = [
            Vector3::new(q[3], q[4], q[5]),
            Vector3::new(q[6], q[7], q[8]),
        ];
        let dd = [
            Vector3::new(dq[3], dq[4], dq[5]),
            Vector3::new(dq[6], dq[7], dq[8]),
        ];
        let a: Matrix3<f64> = d
            .iter()
            .map(|v| Matrix3::identity() * v.norm_squared() - v * v.transpose())
            .sum();
        let b: Vector3<f64> = d.iter().zip(&dd).map(|(v, w)| v.cross(w)).sum();
        let Some(omega) = a.try_inverse().map(|inv| inv * b) else {
            for k in 3..9 {
                q[k] += dq[k];
            }
            return;
        };
        let r = nalgebra::Rotation3::from_scaled_axis(omega);
        for i in 0..2 {
            let new = r * d[i] + (dd[i] - omega.cross(&d[i]));
            q[3 + 3 * i..6 + 3 * i].copy_from_slice(new.as_slice());
        }
    }

    fn field_names(&self) -> Vec<&'static str> {
        vec!["axial_strain", "section_area_strain", "energy_per_length"]
    }

    fn fields(&self, e: usize, q: &[f64], out: &mut Vec<f64>) {
        let el = &self.elements[e];
        let (_, es, _) = self.kinematics(el, q);
        let m = Self::mean_strain(el, &es);
        let mut o = ElementOutput::new(18, false);
        self.evaluate(e, q, &mut o);
        out.extend_from_slice(&[m[2], m[0] + m[1], o.energy / el.length]);
    }
}

impl BeamModel for EnhancedDirectorBeam {
    fn layout(&self) -> DofLayout {
        DofLayout {
            per_node: 9,
            position: 0,
            directors: vec![3, 6],
            ..Default::default()
        }
    }

    fn reference_dofs(&self, spec: &FilamentSpec) -> Vec<f64> {
        let mut v = Vec::with_capacity(9 * spec.nodes.len());
        for (x, [d1, d2]) in spec.nodes.iter().zip(&spec.directors) {
            v.extend_from_slice(x.as_slice());
            v.extend_from_slice(d1.as_slice());
            v.extend_from_slice(d2.as_slice());
        }
        v
    }

    fn discretise(
        &self,
        spec: &FilamentSpec,
        material: &dyn Material,
    ) -> Result<Box<dyn ElementSet>> {
        Ok(Box::new(DirectorElements::build(
            spec,
            material,
            self.poisson_correction,
        )?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::StVenantKirchhoff;
    use tela_core::fdcheck;

    fn element(nf: f64, correct: bool) -> (DirectorElements, Vec<f64>) {
        let spec = FilamentSpec::straight(
            "f",
            Vector3::zeros(),
            Vector3::new(0.4, 0.1, -0.2),
            1,
            Section {
                radius: 0.05,
                bundle: nf,
            },
            None,
        )
        .unwrap();
        let mat = StVenantKirchhoff {
            young: 1000.0,
            poisson: 0.3,
        };
        let set = DirectorElements::build(&spec, &mat, correct).unwrap();
        let q = EnhancedDirectorBeam::default().reference_dofs(&spec);
        (set, q)
    }

    /// A finite, non-rigid perturbation of the reference (stretch, bend, twist, flatten).
    fn deformed(q: &[f64]) -> Vec<f64> {
        q.iter()
            .enumerate()
            .map(|(i, v)| v + 0.03 * ((i * 7 % 11) as f64 - 5.0) / 5.0)
            .collect()
    }

    #[test]
    fn force_and_tangent_match_finite_differences() {
        for (nf, correct) in [(1.0, true), (1920.0, true), (1.0, false)] {
            let (set, q) = element(nf, correct);
            let qd = deformed(&q);
            let rep = fdcheck::check(&qd, 1e-6, |x, o| set.evaluate(0, x, o));
            assert!(
                rep.force_error < 1e-6,
                "N_f={nf}: force {:e}",
                rep.force_error
            );
            assert!(
                rep.tangent_error < 1e-6,
                "N_f={nf}: tangent {:e}",
                rep.tangent_error
            );
        }
    }

    #[test]
    fn reference_is_stress_free_and_rigid_motions_cost_nothing() {
        let (set, q) = element(1.0, true);
        let mut o = ElementOutput::new(18, true);
        set.evaluate(0, &q, &mut o);
        assert!(o.energy.abs() < 1e-20 && o.force.iter().all(|f| f.abs() < 1e-12));
        // A finite rigid rotation and translation of every nodal vector.
        let r = nalgebra::Rotation3::from_scaled_axis(Vector3::new(0.4, -1.1, 0.7));
        let mut qr = q.clone();
        for k in 0..6 {
            let v = r * Vector3::new(q[3 * k], q[3 * k + 1], q[3 * k + 2]);
            let shift = if k % 3 == 0 {
                Vector3::new(1.0, 2.0, 3.0)
            } else {
                Vector3::zeros()
            };
            qr[3 * k..3 * k + 3].copy_from_slice((v + shift).as_slice());
        }
        o.clear();
        set.evaluate(0, &qr, &mut o);
        assert!(o.energy.abs() < 1e-14, "rigid motion energy {}", o.energy);
    }

    /// The tangent at the reference has exactly six zero eigenvalues (rigid modes): reduced
    /// integration leaves no spurious mechanism.
    #[test]
    fn one_point_element_has_only_rigid_body_zero_modes() {
        let (set, q) = element(1.0, true);
        let mut o = ElementOutput::new(18, true);
        set.evaluate(0, &q, &mut o);
        let k = nalgebra::DMatrix::from_column_slice(18, 18, &o.tangent);
        let ev = k.symmetric_eigen().eigenvalues;
        let max = ev.amax();
        let zeros = ev.iter().filter(|v| v.abs() < 1e-9 * max).count();
        assert_eq!(zeros, 6, "eigenvalues {ev}");
    }

    #[test]
    fn radon_rule_integrates_the_disc_moments_exactly() {
        // ∫ ξ₁^a ξ₂^b over the unit disc / π for a + b ≤ 5, against the closed form.
        let exact = |a: u32, b: u32| -> f64 {
            if a % 2 == 1 || b % 2 == 1 {
                return 0.0;
            }
            // ∫ r^{a+b+1} dr ∫ cos^a sin^b dθ / π with the Beta function for the angle.
            let dfact = |n: i64| -> f64 {
                (1..=n)
                    .rev()
                    .step_by(2)
                    .map(|v| v as f64)
                    .product::<f64>()
                    .max(1.0)
            };
            let ang = 2.0 * dfact(a as i64 - 1) * dfact(b as i64 - 1) / dfact((a + b) as i64)
                * std::f64::consts::PI;
            ang / ((a + b + 2) as f64) / std::f64::consts::PI
        };
        for a in 0..=5u32 {
            for b in 0..=(5 - a) {
                let q: f64 = radon7()
                    .iter()
                    .map(|&(r, t, w)| {
                        w * (r * t.cos()).powi(a as i32) * (r * t.sin()).powi(b as i32)
                    })
                    .sum();
                assert!(
                    (q - exact(a, b)).abs() < 1e-14,
                    "a={a} b={b}: {q} vs {}",
                    exact(a, b)
                );
            }
        }
    }
}

//! A moment on a section, applied as director forces.
//!
//! For a rigid rotation δd_α = δθ × d_α, director forces f_α do the work δθ · Σ_α d_α × f_α,
//! so they apply the moment M when Σ_α d_α × f_α = M. We take the least-norm such forces:
//! with A = [ [d₁]ₓ [d₂]ₓ ] (3×6), f = Aᵀ (A Aᵀ)⁻¹ M. For orthonormal directors this is
//! f₁ = ½ m₃ d₂ − m₂ d₃, f₂ = −½ m₃ d₁ + m₁ d₃ (m_i the components of M in the section frame).
//! The forces follow the section, so the load has a stiffness −∂f/∂d, in general
//! non-symmetric: it is computed by central differences (6 evaluations of a closed form) and
//! the solver switches to LU.
//!
//! A beam model with rotational DOFs (`DofLayout::rotation`) takes the moment on its rotation
//! θ directly: the force T(θ)ᵀ M conjugate to θ (`tela_core::rotation`).

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// A moment vector (global frame) on a node's section, applied through director forces.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Moment {
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// Moment vector at the end of the stage [force·length], global frame.
    pub moment: [f64; 3],
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Moment {
    fn validate(&self) -> Result<(), ParamError> {
        if self.moment.iter().any(|v| !v.is_finite()) {
            return Err(ParamError::new("moment", "must be finite"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Moment);

/// The director forces applying moment `m` to a section with directors `d1`, `d2`.
pub fn director_forces(d1: Vector3<f64>, d2: Vector3<f64>, m: Vector3<f64>) -> [Vector3<f64>; 2] {
    let aat = Matrix3::identity() * (d1.norm_squared() + d2.norm_squared())
        - d1 * d1.transpose()
        - d2 * d2.transpose();
    let y = aat
        .try_inverse()
        .map(|inv| inv * m)
        .unwrap_or_else(Vector3::zeros);
    // Aᵀ y = ([d₁]ₓᵀ y, [d₂]ₓᵀ y) = (y × d₁, y × d₂).
    [y.cross(&d1), y.cross(&d2)]
}

/// A moment on a node with rotational DOFs (`DofLayout::rotation` at DOF `o`): the θ-force
/// T(θ)ᵀ M ([`tela_core::rotation`]; M itself at θ = 0), its load stiffness by central
/// differences (non-symmetric: a fixed spatial moment is not conservative in 3D).
fn rotation_moment(
    o: usize,
    m: Vector3<f64>,
    q: &[f64],
    f: &mut [f64],
    tangent: Option<&mut dyn TangentSink>,
) {
    let theta = Vector3::new(q[o], q[o + 1], q[o + 2]);
    let force = |t: &Vector3<f64>| tela_core::rotation::tangent_map(t).transpose() * m;
    let f0 = force(&theta);
    for c in 0..3 {
        f[o + c] += f0[c];
    }
    let Some(t) = tangent else { return };
    for j in 0..3 {
        let h = 1e-7;
        let (mut tp, mut tm) = (theta, theta);
        tp[j] += h;
        tm[j] -= h;
        let df = (force(&tp) - force(&tm)) / (2.0 * h);
        for i in 0..3 {
            // K += −∂f_ext/∂q
            t.add(o + i, o + j, -df[i]);
        }
    }
}

impl BoundaryCondition for Moment {
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &self.stage)?;
        if cx.model.layout.rotation.is_some() {
            return Ok(());
        }
        cx.model.require_directors("Moment")
    }
    fn symmetric(&self) -> bool {
        false
    }
    fn loads(
        &self,
        cx: &BcContext,
        ls: &LoadState,
        q: &[f64],
        f: &mut [f64],
        tangent: Option<&mut dyn TangentSink>,
    ) {
        let model = cx.model;
        let n = node(cx, &self.node);
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        if a == 0.0 {
            return;
        }
        let m = Vector3::from(self.moment) * a;
        if let Some(o) = model.layout.rotation {
            return rotation_moment(model.dof(n, o), m, q, f, tangent);
        }
        let dof = |i: usize, c: usize| model.dof(n, model.layout.directors[i] + c);
        let d = |q: &[f64], i: usize| model.director(q, n, i).expect("checked");
        let fd = director_forces(d(q, 0), d(q, 1), m);
        for i in 0..2 {
            for c in 0..3 {
                f[dof(i, c)] += fd[i][c];
            }
        }
        let Some(t) = tangent else { return };
        let mut dirs = [d(q, 0), d(q, 1)];
        for j in 0..2 {
            for cj in 0..3 {
                let h = 1e-7 * dirs[j].norm().max(1e-12);
                dirs[j][cj] += h;
                let p = director_forces(dirs[0], dirs[1], m);
                dirs[j][cj] -= 2.0 * h;
                let mm = director_forces(dirs[0], dirs[1], m);
                dirs[j][cj] += h;
                for i in 0..2 {
                    for ci in 0..3 {
                        // K += −∂f_ext/∂q
                        t.add(dof(i, ci), dof(j, cj), -(p[i][ci] - mm[i][ci]) / (2.0 * h));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn director_forces_apply_the_moment_for_any_directors() {
        let m = Vector3::new(0.3, -1.2, 2.0);
        for (d1, d2) in [
            (Vector3::x(), Vector3::y()),
            (Vector3::new(1.1, 0.2, -0.1), Vector3::new(0.1, 0.8, 0.3)),
        ] {
            let [f1, f2] = director_forces(d1, d2, m);
            assert!((d1.cross(&f1) + d2.cross(&f2) - m).norm() < 1e-12);
        }
        let [f1, f2] = director_forces(Vector3::x(), Vector3::y(), m);
        assert!((f1 - (0.5 * m.z * Vector3::y() - m.y * Vector3::z())).norm() < 1e-12);
        assert!((f2 - (-0.5 * m.z * Vector3::x() + m.x * Vector3::z())).norm() < 1e-12);
    }
}

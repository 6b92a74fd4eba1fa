//! Finite rotations of rigid cross-sections, for beam models whose nodes carry rotational DOFs
//! ([`crate::model::DofLayout::rotation`]).
//!
//! Such a node describes the orientation of its section as R = exp(θ̂) R_c: R_c, a unit
//! quaternion stored in the configuration (the layout's `orientation` slot, four values that
//! are not unknowns of the solver), and θ, an incremental rotation vector (the `rotation` slot:
//! three unknowns, spatial, usually zero between Newton corrections because the beam model
//! folds them into R_c). The section's directors are the columns of R: d_α = R E_α.
//!
//! With R(θ) = exp(θ̂) R_c, a variation δθ turns the section by the spatial spin
//! δω = T(θ) δθ, T(θ) = I + (1 − cos φ)/φ² θ̂ + (φ − sin φ)/φ³ θ̂², φ = |θ| (the left Jacobian of
//! the exponential map): the force conjugate to θ of a moment M is T(θ)ᵀ M, and a reaction f_θ
//! at θ is the moment T(θ)⁻ᵀ f_θ. At θ = 0, T = I: θ-forces are moments.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The skew matrix v̂ with v̂ w = v × w.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// R = exp(θ̂) R_c from the incremental rotation vector `theta` and the stored quaternion
/// `quat` = (w, x, y, z), normalised here.
pub fn orientation(theta: &Vector3<f64>, quat: &[f64]) -> Matrix3<f64> {
    let c = UnitQuaternion::from_quaternion(Quaternion::new(quat[0], quat[1], quat[2], quat[3]));
    (UnitQuaternion::from_scaled_axis(*theta) * c)
        .to_rotation_matrix()
        .into_inner()
}

/// The turn ω = log(R R₀ᵀ) from the orientation (θ₀, quat₀) to (θ, quat), |ω| ≤ π, by
/// atan2 on the quaternion (robust at ω = 0, where the matrix formulas lose their digits).
pub fn turn(
    theta: &Vector3<f64>,
    quat: &[f64],
    theta0: &Vector3<f64>,
    quat0: &[f64],
) -> Vector3<f64> {
    let unit = |t: &Vector3<f64>, q: &[f64]| {
        let c = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        UnitQuaternion::from_scaled_axis(*t) * c
    };
    let d = unit(theta, quat) * unit(theta0, quat0).inverse();
    let (w, v) = (d.w, Vector3::new(d.i, d.j, d.k));
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let s = v.norm();
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * s.atan2(w) / s)
}

/// The stored quaternion (w, x, y, z) of the rotation matrix `r`.
pub fn quaternion_of(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(r);
    [q.w, q.i, q.j, q.k]
}

/// exp(θ̂) ⊗ quat, normalised: the stored orientation after folding θ into it.
pub fn compose(theta: &Vector3<f64>, quat: &[f64]) -> [f64; 4] {
    let c = UnitQuaternion::from_quaternion(Quaternion::new(quat[0], quat[1], quat[2], quat[3]));
    let q = UnitQuaternion::from_scaled_axis(*theta) * c;
    [q.w, q.i, q.j, q.k]
}

/// T(θ): δω = T(θ) δθ (module docs).
pub fn tangent_map(theta: &Vector3<f64>) -> Matrix3<f64> {
    let p2 = theta.norm_squared();
    let (a, b) = if p2 < 1e-8 {
        (0.5 - p2 / 24.0, 1.0 / 6.0 - p2 / 120.0)
    } else {
        let p = p2.sqrt();
        ((1.0 - p.cos()) / p2, (p - p.sin()) / (p2 * p))
    };
    let s = skew(theta);
    Matrix3::identity() + s * a + s * s * b
}

/// The moment whose θ-force is `f`: T(θ)⁻ᵀ f (`f` itself at θ = 0).
pub fn moment_of(theta: &Vector3<f64>, f: &Vector3<f64>) -> Vector3<f64> {
    tangent_map(theta)
        .transpose()
        .try_inverse()
        .map(|m| m * f)
        .unwrap_or(*f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turn_inverts_the_exponential() {
        let q0 = quaternion_of(&orientation(
            &Vector3::new(0.3, -0.2, 0.9),
            &[1.0, 0.0, 0.0, 0.0],
        ));
        for w in [
            Vector3::new(0.4, 1.3, -0.7),
            Vector3::new(1e-9, 0.0, -2e-9),
            Vector3::zeros(),
        ] {
            let q = compose(&w, &q0);
            let t = turn(&Vector3::zeros(), &q, &Vector3::zeros(), &q0);
            assert!((t - w).norm() < 1e-14 * (1.0 + w.norm()), "{t} vs {w}");
        }
    }

    #[test]
    fn tangent_map_gives_the_spin_of_a_variation() {
        let quat = quaternion_of(&orientation(
            &Vector3::new(0.3, -0.2, 0.9),
            &[1.0, 0.0, 0.0, 0.0],
        ));
        for theta in [Vector3::new(0.4, 1.3, -0.7), Vector3::new(1e-5, 0.0, 2e-5)] {
            let t = tangent_map(&theta);
            let r = orientation(&theta, &quat);
            for j in 0..3 {
                let h = 1e-6;
                let mut tp = theta;
                tp[j] += h;
                let mut tm = theta;
                tm[j] -= h;
                let dr = (orientation(&tp, &quat) - orientation(&tm, &quat)) / (2.0 * h);
                let w = dr * r.transpose();
                let spin = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
                assert!(
                    (spin - t.column(j)).norm() < 1e-8,
                    "{spin} vs {}",
                    t.column(j)
                );
            }
        }
    }
}

//! Krylov methods on an [`Operator`] with a right preconditioner: restarted GMRES (Saad,
//! *Iterative Methods for Sparse Linear Systems*, 2nd ed. 2003, Alg. 9.5) for any
//! tangent, and preconditioned conjugate gradients (Alg. 9.1) for symmetric ones, which
//! reports negative curvature instead of pushing on through it (the caller then switches to
//! GMRES: a tangent with compressed beams or contact curvature need not be definite).
//!
//! Reductions are summed over fixed chunks in a fixed order, so that a solve gives the same
//! digits on any number of threads.

use super::{LinearError, Operator};
use rayon::prelude::*;

const CHUNK: usize = 8192;

/// x·y, deterministic for any number of threads.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    let parts: Vec<f64> = x
        .par_chunks(CHUNK)
        .zip(y.par_chunks(CHUNK))
        .map(|(a, b)| a.iter().zip(b).map(|(u, v)| u * v).sum::<f64>())
        .collect();
    parts.iter().sum()
}

pub fn norm(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// y += a x.
fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .for_each(|(y, x)| y.iter_mut().zip(x).for_each(|(u, v)| *u += a * v));
}

/// What a Krylov solve did.
#[derive(Debug, Clone, Copy, Default)]
pub struct KrylovReport {
    pub iterations: usize,
    /// ‖b − A x‖ / ‖b‖ at the end (the recurrence's estimate for GMRES, checked at each
    /// restart).
    pub relative_residual: f64,
    pub converged: bool,
    /// CG met pᵀAp ≤ 0: the operator is not positive definite.
    pub indefinite: bool,
}

/// Stopping rule shared by the methods.
#[derive(Debug, Clone, Copy)]
pub struct Stop {
    /// ‖b − A x‖ ≤ `relative` ‖b‖.
    pub relative: f64,
    pub max_iterations: usize,
}

/// Restarted right-preconditioned GMRES(m) from x = 0: solves A M⁻¹ u = b, x = M⁻¹ u, with
/// `precondition(v)` replacing v by M⁻¹v in place (a fixed M). Only the Arnoldi basis is
/// stored — m + 1 vectors; x is formed once per cycle with one more preconditioner solve.
pub fn gmres(
    a: &dyn Operator,
    precondition: &mut dyn FnMut(&mut [f64]) -> Result<(), LinearError>,
    b: &[f64],
    x: &mut [f64],
    restart: usize,
    stop: Stop,
) -> Result<KrylovReport, LinearError> {
    let n = b.len();
    let m = restart.max(1);
    x.iter_mut().for_each(|v| *v = 0.0);
    let bnorm = norm(b);
    let mut rep = KrylovReport::default();
    if bnorm == 0.0 {
        rep.converged = true;
        return Ok(rep);
    }
    let target = stop.relative * bnorm;
    let mut r = b.to_vec();
    let mut w = vec![0.0; n];
    let mut beta = bnorm;
    while rep.iterations < stop.max_iterations {
        // Arnoldi basis V, Hessenberg H (column-major, m+1 rows), Givens rotations (c, s) and
        // the rotated right-hand side g.
        let mut v: Vec<Vec<f64>> = Vec::with_capacity(m + 1);
        let mut h = vec![vec![0.0; m + 1]; m];
        let (mut cs, mut sn) = (vec![0.0; m], vec![0.0; m]);
        let mut g = vec![0.0; m + 1];
        g[0] = beta;
        v.push(r.iter().map(|x| x / beta).collect());
        let mut k = 0;
        while k < m && rep.iterations < stop.max_iterations {
            let mut zk = v[k].clone();
            precondition(&mut zk)?;
            a.apply(&zk, &mut w);
            // Modified Gram–Schmidt, one re-orthogonalisation pass when it lost much.
            let w0 = norm(&w);
            for (i, vi) in v.iter().enumerate() {
                let hij = dot(&w, vi);
                h[k][i] = hij;
                axpy(-hij, vi, &mut w);
            }
            let mut wn = norm(&w);
            if wn < 0.5 * w0 {
                for (i, vi) in v.iter().enumerate() {
                    let c = dot(&w, vi);
                    h[k][i] += c;
                    axpy(-c, vi, &mut w);
                }
                wn = norm(&w);
            }
            h[k][k + 1] = wn;
            drop(zk);
            for i in 0..k {
                let t = cs[i] * h[k][i] + sn[i] * h[k][i + 1];
                h[k][i + 1] = -sn[i] * h[k][i] + cs[i] * h[k][i + 1];
                h[k][i] = t;
            }
            let d = h[k][k].hypot(h[k][k + 1]);
            if d == 0.0 || !d.is_finite() {
                return Err(LinearError::Singular {
                    index: rep.iterations,
                    what: "GMRES breakdown (the preconditioned operator is singular)".into(),
                });
            }
            cs[k] = h[k][k] / d;
            sn[k] = h[k][k + 1] / d;
            h[k][k] = d;
            h[k][k + 1] = 0.0;
            g[k + 1] = -sn[k] * g[k];
            g[k] *= cs[k];
            rep.iterations += 1;
            k += 1;
            if g[k].abs() <= target || wn == 0.0 {
                break;
            }
            v.push(w.iter().map(|x| x / wn).collect());
        }
        // x += M⁻¹ V y, H y = g (upper triangular after the rotations).
        let mut y = vec![0.0; k];
        for i in (0..k).rev() {
            let s: f64 = (i + 1..k).map(|j| h[j][i] * y[j]).sum();
            y[i] = (g[i] - s) / h[i][i];
        }
        let mut t = vec![0.0; n];
        for (yi, vi) in y.iter().zip(&v) {
            axpy(*yi, vi, &mut t);
        }
        drop(v);
        precondition(&mut t)?;
        axpy(1.0, &t, x);
        // The true residual at each restart.
        a.apply(x, &mut w);
        r.iter_mut()
            .zip(b.iter().zip(&w))
            .for_each(|(r, (b, w))| *r = b - w);
        beta = norm(&r);
        rep.relative_residual = beta / bnorm;
        if !beta.is_finite() {
            return Err(LinearError::Singular {
                index: rep.iterations,
                what: "non-finite GMRES residual".into(),
            });
        }
        if beta <= target {
            rep.converged = true;
            return Ok(rep);
        }
    }
    Ok(rep)
}

/// Preconditioned conjugate gradients from x = 0 for a symmetric operator and a symmetric
/// positive definite M. Stops with `indefinite` (x the last iterate) at pᵀAp ≤ 0.
pub fn pcg(
    a: &dyn Operator,
    precondition: &mut dyn FnMut(&mut [f64]) -> Result<(), LinearError>,
    b: &[f64],
    x: &mut [f64],
    stop: Stop,
) -> Result<KrylovReport, LinearError> {
    let n = b.len();
    x.iter_mut().for_each(|v| *v = 0.0);
    let bnorm = norm(b);
    let mut rep = KrylovReport::default();
    if bnorm == 0.0 {
        rep.converged = true;
        return Ok(rep);
    }
    let target = stop.relative * bnorm;
    let mut r = b.to_vec();
    let mut z = r.clone();
    precondition(&mut z)?;
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut ap = vec![0.0; n];
    static RITZ: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ritz = *RITZ.get_or_init(|| std::env::var_os("TELA_RITZ").is_some());
    let (mut alphas, mut betas) = (Vec::new(), Vec::new());
    // `TELA_RITZ`: the extreme eigenvalues of the preconditioned operator, estimated from the
    // Lanczos tridiagonal of the CG coefficients (Saad 2003, §6.7.3), printed per solve.
    let report_ritz = |alphas: &[f64], betas: &[f64]| {
        let k = alphas.len();
        if k < 15 {
            return;
        }
        let mut t = nalgebra::DMatrix::<f64>::zeros(k, k);
        for j in 0..k {
            t[(j, j)] = 1.0 / alphas[j]
                + if j > 0 {
                    betas[j - 1] / alphas[j - 1]
                } else {
                    0.0
                };
            if j + 1 < k {
                let o = betas[j].sqrt() / alphas[j];
                t[(j, j + 1)] = o;
                t[(j + 1, j)] = o;
            }
        }
        let mut ev: Vec<f64> = t.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        eprintln!(
            "CG Ritz values after {k} iterations: smallest {:?} largest {:?}",
            &ev[..5.min(k)]
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect::<Vec<_>>(),
            &ev[k.saturating_sub(3)..]
                .iter()
                .map(|v| format!("{v:.3e}"))
                .collect::<Vec<_>>()
        );
    };
    while rep.iterations < stop.max_iterations {
        a.apply(&p, &mut ap);
        let pap = dot(&p, &ap);
        if !(pap > 0.0) || !(rz > 0.0) {
            rep.indefinite = true;
            rep.relative_residual = norm(&r) / bnorm;
            return Ok(rep);
        }
        let alpha = rz / pap;
        if ritz {
            alphas.push(alpha);
        }
        axpy(alpha, &p, x);
        axpy(-alpha, &ap, &mut r);
        rep.iterations += 1;
        let rn = norm(&r);
        rep.relative_residual = rn / bnorm;
        if !rn.is_finite() {
            return Err(LinearError::Singular {
                index: rep.iterations,
                what: "non-finite CG residual".into(),
            });
        }
        if rn <= target {
            rep.converged = true;
            if ritz {
                report_ritz(&alphas, &betas);
            }
            return Ok(rep);
        }
        z.copy_from_slice(&r);
        precondition(&mut z)?;
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        if ritz {
            betas.push(beta);
        }
        rz = rz_new;
        p.par_chunks_mut(CHUNK)
            .zip(z.par_chunks(CHUNK))
            .for_each(|(p, z)| p.iter_mut().zip(z).for_each(|(p, z)| *p = z + beta * *p));
    }
    Ok(rep)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::CscMatrix;

    /// A dense operator, with a random-looking but fixed matrix.
    struct Dense(Vec<Vec<f64>>);
    impl Operator for Dense {
        fn apply(&self, x: &[f64], y: &mut [f64]) {
            for (yi, row) in y.iter_mut().zip(&self.0) {
                *yi = row.iter().zip(x).map(|(a, b)| a * b).sum();
            }
        }
    }

    fn matrix(n: usize, skew: f64, shift: f64) -> Dense {
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in 0..n {
                let s = ((i * 7 + j * 3) as f64 * 0.37).sin() / n as f64;
                a[i][j] = s + if j > i { skew * s } else { 0.0 };
            }
        }
        // Symmetrise the base, then shift: SPD for a large shift.
        for i in 0..n {
            for j in 0..i {
                let m = 0.5 * (a[i][j] + a[j][i]);
                let d = a[j][i] - a[i][j];
                a[i][j] = m;
                a[j][i] = m + d;
            }
            a[i][i] += shift + (i as f64 * 0.1);
        }
        Dense(a)
    }

    fn residual(a: &Dense, x: &[f64], b: &[f64]) -> f64 {
        let mut ax = vec![0.0; b.len()];
        a.apply(x, &mut ax);
        norm(&ax.iter().zip(b).map(|(u, v)| u - v).collect::<Vec<_>>()) / norm(b)
    }

    #[test]
    fn gmres_solves_nonsymmetric_system_with_restarts() {
        let n = 60;
        let a = matrix(n, 3.0, 1.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let mut x = vec![0.0; n];
        let stop = Stop {
            relative: 1e-10,
            max_iterations: 500,
        };
        let rep = gmres(&a, &mut |_| Ok(()), &b, &mut x, 7, stop).unwrap();
        assert!(rep.converged, "{rep:?}");
        assert!(rep.iterations > 7, "the restart was exercised");
        assert!(residual(&a, &x, &b) <= 1e-10, "{}", residual(&a, &x, &b));
    }

    #[test]
    fn jacobi_preconditioning_cuts_gmres_iterations() {
        let n = 80;
        let mut a = matrix(n, 0.5, 1.0);
        for (i, row) in a.0.iter_mut().enumerate() {
            row[i] *= 1.0 + 100.0 * (i % 5) as f64;
        }
        let diag: Vec<f64> = (0..n).map(|i| a.0[i][i]).collect();
        let b: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64).sin()).collect();
        let stop = Stop {
            relative: 1e-10,
            max_iterations: 2000,
        };
        let mut x = vec![0.0; n];
        let plain = gmres(&a, &mut |_| Ok(()), &b, &mut x, 30, stop).unwrap();
        let mut jac = |v: &mut [f64]| {
            v.iter_mut().zip(&diag).for_each(|(v, d)| *v /= d);
            Ok(())
        };
        let pre = gmres(&a, &mut jac, &b, &mut x, 30, stop).unwrap();
        assert!(pre.converged && plain.converged);
        assert!(pre.iterations * 2 < plain.iterations, "{pre:?} {plain:?}");
        assert!(residual(&a, &x, &b) <= 1e-10);
    }

    #[test]
    fn cg_solves_spd_system_and_flags_indefinite_one() {
        let n = 50;
        let a = matrix(n, 0.0, 2.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin() + 0.5).collect();
        let mut x = vec![0.0; n];
        let stop = Stop {
            relative: 1e-11,
            max_iterations: 400,
        };
        let rep = pcg(&a, &mut |_| Ok(()), &b, &mut x, stop).unwrap();
        assert!(rep.converged && !rep.indefinite, "{rep:?}");
        assert!(residual(&a, &x, &b) <= 1e-11);
        // −A: the first curvature is negative.
        let neg = Dense(a.0.iter().map(|r| r.iter().map(|v| -v).collect()).collect());
        let rep = pcg(&neg, &mut |_| Ok(()), &b, &mut x, stop).unwrap();
        assert!(rep.indefinite && !rep.converged);
    }

    #[test]
    fn sparse_matrix_is_an_operator() {
        // 1D Laplacian: y = A x against the hand-written stencil.
        let n = 5;
        let mut m = CscMatrix {
            n,
            col_ptr: vec![0],
            ..Default::default()
        };
        for j in 0..n {
            for i in j.saturating_sub(1)..(j + 2).min(n) {
                m.row_idx.push(i);
                m.values.push(if i == j { 2.0 } else { -1.0 });
            }
            m.col_ptr.push(m.row_idx.len());
        }
        let x = [1.0, 2.0, 4.0, 8.0, 16.0];
        let mut y = vec![0.0; n];
        Operator::apply(&m, &x, &mut y);
        assert_eq!(y, vec![0.0, -1.0, -2.0, -4.0, 24.0]);
    }
}

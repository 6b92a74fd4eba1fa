//! The shared finite-difference consistency check of every model and law: the force against
//! central differences of the energy, and the tangent against central differences of the force.

use crate::beam::ElementOutput;

#[derive(Debug, Clone, Copy)]
pub struct FdReport {
    /// max |f − ∂Π/∂q|_fd / max |f|.
    pub force_error: f64,
    /// max |K − ∂f/∂q|_fd / max |K|.
    pub tangent_error: f64,
}

/// Checks `eval` (energy, force, tangent at q) at `q` with steps `h` (scaled per component by
/// max(1, |q_i|)).
pub fn check(q: &[f64], h: f64, eval: impl Fn(&[f64], &mut ElementOutput)) -> FdReport {
    let n = q.len();
    let mut out = ElementOutput::new(n, true);
    eval(q, &mut out);
    let f0 = out.force.clone();
    let k0 = out.tangent.clone();
    let mut qq = q.to_vec();
    let mut fd_force = vec![0.0; n];
    let mut fd_tangent = vec![0.0; n * n];
    let mut plus = ElementOutput::new(n, false);
    let mut minus = ElementOutput::new(n, false);
    for j in 0..n {
        let hj = h * q[j].abs().max(1.0);
        qq[j] = q[j] + hj;
        plus.clear();
        eval(&qq, &mut plus);
        qq[j] = q[j] - hj;
        minus.clear();
        eval(&qq, &mut minus);
        qq[j] = q[j];
        fd_force[j] = (plus.energy - minus.energy) / (2.0 * hj);
        for i in 0..n {
            fd_tangent[j * n + i] = (plus.force[i] - minus.force[i]) / (2.0 * hj);
        }
    }
    let rel = |a: &[f64], b: &[f64]| {
        let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    };
    FdReport {
        force_error: rel(&f0, &fd_force),
        tangent_error: rel(&k0, &fd_tangent),
    }
}

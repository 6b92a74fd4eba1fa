//! `TELA_CHECK_TANGENT`: a diagnostic of the Newton iteration, off unless that environment
//! variable is set. At every correction it prints where the residual is (the filaments' end
//! and interior nodes, centroids and directors, the rigid bodies), each contribution's share of
//! it on the end sections' directors (and each condition's), and whether the tangent is the
//! residual's derivative along the correction: the correction dq solves K dq = R (R = −r over
//! the free DOFs, to the Krylov tolerance), so the central difference
//! D_h = (R(q + h dq) − R(q − h dq)) / 2h should be −R. The discrepancy ‖D_h + R‖/‖R‖ is
//! printed for two steps h (an inconsistent tangent shows as a discrepancy that does not
//! depend on h; the Krylov tolerance and Marquardt's damping bound it from below).
//!
//! What it found is in docs/solver.md ("Checking the tangent"). The evaluations are
//! residual-only, as the line search's; the next iteration's evaluation resets the
//! contributions' state.

use super::assembly::System;
use super::contribution::{Contribution, Forces};
use super::increment::Ctx;
use super::iteration::{largest, norm, Trial};
use crate::bc::LoadState;
use crate::model::{DofKind, Model};

/// Whether `TELA_CHECK_TANGENT` is set (read once).
pub(super) fn enabled() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var_os("TELA_CHECK_TANGENT").is_some())
}

/// One Newton iteration to report on.
pub(super) struct Check<'a, 'c> {
    pub cx: &'a Ctx<'c>,
    pub ls: &'a LoadState<'a>,
    pub step: usize,
    pub it: usize,
}

/// Where a free DOF is: (end node, centroid), or None for a rigid body's.
fn place(m: &Model, d: usize) -> Option<(bool, bool)> {
    let node = d / m.layout.per_node;
    let f = m
        .filaments
        .iter()
        .find(|f| (f.first_node..f.first_node + f.n_nodes).contains(&node))?;
    let end = node == f.first_node || node == f.first_node + f.n_nodes - 1;
    let centroid = matches!(m.layout.kind(d % m.layout.per_node), DofKind::Position(_));
    Some((end, centroid))
}

impl Check<'_, '_> {
    /// Prints the iteration's line on standard error.
    pub(super) fn report(
        &self,
        parts: &mut [Box<dyn Contribution + '_>],
        system: &mut System,
        q: &[f64],
        dq: &[f64],
        r: &[f64],
    ) {
        let (big_at, big) = largest(system, dq);
        if big == 0.0 {
            return;
        }
        let m = self.cx.model;
        let mut line = format!(
            "    tangent check step {} iteration {}: {}; on the end directors:{}; max|dq|={:.3e} at {}",
            self.step,
            self.it,
            self.where_residual_is(system, r),
            self.shares(parts, system, q),
            big.abs(),
            m.describe_dof(big_at)
        );
        line += &self.largest_section(system, q, dq);
        let rn = norm(r.iter().copied());
        for size in [1e-5, 1e-7] {
            let e = self.discrepancy(parts, system, q, dq, r, size / big.abs());
            let (i, v) = largest(system, &e);
            line += &format!(
                "; h·|dq|={size:.0e}: {:.3e} (largest {v:.2e} at {})",
                norm(e.iter().copied()) / rn,
                m.describe_dof(i)
            );
        }
        eprintln!("{line}");
    }

    /// The section that moves most in the correction (|Δx| or r|Δdᵢ|) and what its directors
    /// do: the spin about the section's normal t = d₁ × d₂/|…|, their tilt out of the section
    /// (t·Δdᵢ) and the in-section strain (dᵢ·Δdᵢ, d₁·Δd₂ + d₂·Δd₁) — which mode a large
    /// correction is.
    fn largest_section(&self, system: &System, q: &[f64], dq: &[f64]) -> String {
        use nalgebra::Vector3;
        let m = self.cx.model;
        let dofs = &system.dofs;
        let Some((d, _, _)) = super::contribution::contour_dofs(m, dofs)
            .max_by(|a, b| (a.2 * dq[a.1].abs()).total_cmp(&(b.2 * dq[b.1].abs())))
        else {
            return String::new();
        };
        let p = m.layout.per_node;
        let node = d / p;
        let mut dir = [Vector3::zeros(); 2];
        let (mut dx, mut ddir) = (Vector3::zeros(), [Vector3::zeros(); 2]);
        for k in 0..p {
            let g = node * p + k;
            let v = dofs.free_of[g];
            let dv = if v == usize::MAX { 0.0 } else { dq[v] };
            match m.layout.kind(k) {
                DofKind::Position(c) => dx[c] = dv,
                DofKind::Director(i, c) if i < 2 => (dir[i][c], ddir[i][c]) = (q[g], dv),
                _ => {}
            }
        }
        let t = dir[0].cross(&dir[1]).normalize();
        let spin = 0.5 * t.dot(&(dir[0].cross(&ddir[0]) + dir[1].cross(&ddir[1])));
        format!(
            "; largest section move at {}: |dx|={:.2e}, spin {:.2e}, tilt ({:.2e}, {:.2e}), strain ({:.2e}, {:.2e}, {:.2e}), |d|=({:.3}, {:.3})",
            m.describe_dof(d),
            dx.norm(),
            spin,
            t.dot(&ddir[0]),
            t.dot(&ddir[1]),
            dir[0].dot(&ddir[0]),
            dir[1].dot(&ddir[1]),
            dir[0].dot(&ddir[1]) + dir[1].dot(&ddir[0]),
            dir[0].norm(),
            dir[1].norm()
        )
    }

    /// ‖R‖ and its parts on the filaments' end and interior nodes and the bodies.
    fn where_residual_is(&self, system: &System, r: &[f64]) -> String {
        let mut sq = [0.0f64; 5];
        for (fi, &d) in system.dofs.free.iter().enumerate() {
            let slot = match place(self.cx.model, d) {
                None => 4,
                Some((end, centroid)) => usize::from(!centroid) * 2 + usize::from(!end),
            };
            sq[slot] += r[fi] * r[fi];
        }
        let [ce, ci, de, di, b] = sq.map(f64::sqrt);
        format!(
            "|R|={:.3e} (centroids: end nodes {ce:.2e}, interior {ci:.2e}; directors: end nodes {de:.2e}, interior {di:.2e}; bodies {b:.2e})",
            norm(r.iter().copied())
        )
    }

    /// Each contribution's and each condition's force on the end sections' directors.
    fn shares(
        &self,
        parts: &mut [Box<dyn Contribution + '_>],
        system: &mut System,
        q: &[f64],
    ) -> String {
        let m = self.cx.model;
        let ends: Vec<usize> = system
            .dofs
            .free
            .iter()
            .copied()
            .filter(|&d| place(m, d) == Some((true, false)))
            .collect();
        let (mut tr, mut tf) = (vec![0.0; q.len()], vec![0.0; q.len()]);
        let mut before = vec![0.0; ends.len()];
        let mut out = String::new();
        for p in parts.iter_mut() {
            let mut f = Forces {
                r_int: &mut tr,
                f_ext: &mut tf,
            };
            p.add(q, &mut f, system, false);
            let now: Vec<f64> = ends.iter().map(|&d| tf[d] - tr[d]).collect();
            let share = norm(now.iter().zip(&before).map(|(a, b)| a - b));
            out += &format!(" {} {share:.2e}", p.name());
            before = now;
        }
        let bc = self.cx.bcx();
        for c in self.cx.conditions {
            let mut f = vec![0.0; q.len()];
            c.loads(&bc, self.ls, q, &mut f, None);
            let share = norm(ends.iter().map(|&d| f[d]));
            if share > 0.0 {
                out += &format!(" ({} {share:.2e})", c.plugin_name());
            }
        }
        out
    }

    /// D_h + R over the free DOFs, D_h the central difference of R along dq.
    fn discrepancy(
        &self,
        parts: &mut [Box<dyn Contribution + '_>],
        system: &mut System,
        q: &[f64],
        dq: &[f64],
        r: &[f64],
        h: f64,
    ) -> Vec<f64> {
        let mut trial = Trial::new(q.len());
        let mut at = |h: f64| -> Vec<f64> {
            trial.evaluate(self.cx, parts, system, q, dq, h);
            trial.free(system).collect()
        };
        let (p, n) = (at(h), at(-h));
        p.iter()
            .zip(&n)
            .zip(r)
            .map(|((a, b), r)| (a - b) / (2.0 * h) + r)
            .collect()
    }
}

//! Constraints c(q) = 0 between DOFs — the hierarchical, averaged and periodic conditions of the
//! paper (§2.4, eqs. 7–8) — enforced by an augmented Lagrangian.
//!
//! Every constraint is a [`Row`]: its value c(q) and its gradient ∂c/∂q as a sparse list of
//! (DOF, coefficient). A condition rebuilds its rows at each evaluation (a row may use DOFs the
//! run prescribes, such as the directions of a rotating rigid body: they are constants for the
//! solver, so every row is linear in the free DOFs). The condition adds the energy
//! ½ k c² + μ c per row through its `loads` hook, and at each converged increment the
//! multipliers take the constraint force, μ ← μ + k c (Uzawa): the violation then decays
//! increment after increment to round-off, without a penalty large enough to spoil the
//! conditioning. The largest |c| is written in summary.json.
//!
//! Why not master–slave elimination: it would alias the columns of constrained DOFs across
//! filaments, and with them the per-filament contiguous column ranges on which the parallel,
//! deterministic assembly rests (`solver::assembly`). Lagrange multipliers as unknowns would
//! make the system indefinite (no LDLᵀ without pivoting) and mix forces and lengths in the
//! residual norm. The augmented Lagrangian keeps K symmetric positive (semi-)definite, the
//! residual in forces, and the solver unchanged.

use crate::bc::TangentSink;
use crate::model::Model;
use nalgebra::Vector3;
use std::sync::Mutex;

/// One constraint: c(q), ∂c/∂q and, for a row that is not linear in the free DOFs (a tie of
/// two rotating sections, `crate::frames`), its curvature ∂²c/∂qᵢ∂qⱼ.
#[derive(Debug, Clone, Default)]
pub struct Row {
    pub terms: Vec<(usize, f64)>,
    pub value: f64,
    /// (i, j, ∂²c/∂qᵢ∂qⱼ), both (i, j) and (j, i) listed, between DOFs of `terms` only (so
    /// that the couplings the terms declare cover them); empty for a linear row.
    pub curvature: Vec<(usize, usize, f64)>,
}

/// Builds a row linear in q: c = Σ aᵢ qᵢ + constant.
pub struct RowBuilder<'q> {
    q: &'q [f64],
    row: Row,
}

impl<'q> RowBuilder<'q> {
    pub fn new(q: &'q [f64]) -> Self {
        Self {
            q,
            row: Row::default(),
        }
    }
    /// Adds a·q[dof].
    pub fn add(&mut self, dof: usize, a: f64) -> &mut Self {
        if a != 0.0 {
            self.row.terms.push((dof, a));
            self.row.value += a * self.q[dof];
        }
        self
    }
    /// Adds a·v where v is the 3-vector at DOFs `first..first + 3` (a position, a director).
    pub fn add_vec(&mut self, first: usize, a: &Vector3<f64>) -> &mut Self {
        for k in 0..3 {
            self.add(first + k, a[k]);
        }
        self
    }
    /// Adds a constant.
    pub fn constant(&mut self, c: f64) -> &mut Self {
        self.row.value += c;
        self
    }
    pub fn finish(&mut self) -> Row {
        std::mem::take(&mut self.row)
    }
}

/// Augmented-Lagrangian enforcement of a condition's rows with penalty k: one multiplier per
/// row (rows must come in the same order at every evaluation).
#[derive(Debug, Default)]
pub struct Constraints {
    multipliers: Mutex<Vec<f64>>,
}

impl Clone for Constraints {
    fn clone(&self) -> Self {
        Self {
            multipliers: Mutex::new(self.multipliers()),
        }
    }
}

impl Constraints {
    pub fn new() -> Self {
        Self::default()
    }

    /// The penalty for constraints measured in lengths: `factor` × E × r_min [force/length],
    /// the stiffness of an element of axial length ≈ π r in the model's material.
    pub fn auto_penalty(model: &Model, factor: f64) -> f64 {
        let r = model.smallest_radius();
        factor * model.modulus * r
    }

    /// Adds the forces −∂(½kc² + μc)/∂q to `f_ext` and its Hessian k ∇c ∇cᵀ + (kc + μ) ∇²c to
    /// the tangent (the second term for rows with a curvature only).
    pub fn loads(
        &self,
        k: f64,
        rows: &[Row],
        f_ext: &mut [f64],
        tangent: Option<&mut dyn TangentSink>,
    ) {
        let mu = self.multipliers.lock().expect("multipliers");
        for (i, r) in rows.iter().enumerate() {
            let s = k * r.value + mu.get(i).copied().unwrap_or(0.0);
            for &(d, a) in &r.terms {
                f_ext[d] -= s * a;
            }
        }
        if let Some(t) = tangent {
            for (n, r) in rows.iter().enumerate() {
                for &(i, a) in &r.terms {
                    for &(j, b) in &r.terms {
                        t.add(i, j, k * a * b);
                    }
                }
                let s = k * r.value + mu.get(n).copied().unwrap_or(0.0);
                for &(i, j, h) in &r.curvature {
                    t.add(i, j, s * h);
                }
            }
        }
    }

    /// Multiplier update at a converged state: μ ← μ + k c.
    pub fn update(&self, k: f64, rows: &[Row]) {
        let mut mu = self.multipliers.lock().expect("multipliers");
        mu.resize(rows.len(), 0.0);
        for (m, r) in mu.iter_mut().zip(rows) {
            *m += k * r.value;
        }
    }

    /// Sets the multipliers (a checkpoint's).
    pub fn set_multipliers(&self, v: &[f64]) {
        let mut mu = self.multipliers.lock().expect("multipliers");
        mu.clear();
        mu.extend_from_slice(v);
    }

    /// The constraint forces μ (one per row), for reports.
    pub fn multipliers(&self) -> Vec<f64> {
        self.multipliers.lock().expect("multipliers").clone()
    }

    /// Node pairs the rows couple.
    pub fn couplings(rows: &[Row], per_node: usize) -> Vec<[usize; 2]> {
        let mut out = Vec::new();
        for r in rows {
            let mut nodes: Vec<usize> = r.terms.iter().map(|t| t.0 / per_node).collect();
            nodes.sort_unstable();
            nodes.dedup();
            for (ia, &a) in nodes.iter().enumerate() {
                for &b in &nodes[ia + 1..] {
                    out.push([a, b]);
                }
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Largest |c|.
    pub fn violation(rows: &[Row]) -> f64 {
        rows.iter().fold(0.0, |m, r| m.max(r.value.abs()))
    }
}

/// A state a condition remembers from one converged increment to the next (e.g. q at the
/// start of the increment, for the incremental rotation condition of eq. 8).
#[derive(Debug, Default)]
pub struct Memory(Mutex<Vec<f64>>);

impl Clone for Memory {
    fn clone(&self) -> Self {
        Self(Mutex::new(self.get()))
    }
}

impl Memory {
    pub fn get(&self) -> Vec<f64> {
        self.0.lock().expect("memory").clone()
    }
    pub fn set(&self, v: &[f64]) {
        let mut m = self.0.lock().expect("memory");
        m.clear();
        m.extend_from_slice(v);
    }
    pub fn is_empty(&self) -> bool {
        self.0.lock().expect("memory").is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Dense(Vec<Vec<f64>>);
    impl TangentSink for Dense {
        fn add(&mut self, i: usize, j: usize, v: f64) {
            self.0[i][j] += v;
        }
    }

    /// Two springs (stiffness s) pulled apart by a force F and tied by q₀ = q₁: the exact
    /// solution of the constrained problem is q₀ = q₁ = F/(2s); the penalty alone leaves a
    /// violation, and each multiplier update divides it by exactly 1 + 2k/s, towards 0.
    #[test]
    fn multiplier_updates_drive_the_violation_to_zero() {
        let (s, f, k) = (10.0, 1.0, 5.0);
        let c = Constraints::new();
        let mut last = f64::INFINITY;
        let mut q = [0.0; 2];
        // Each update divides the violation by 1 + k·(2/s) (2/s: the compliance of the tied
        // relative mode q₀ − q₁).
        let rate = s / (s + 2.0 * k);
        for n in 0..60 {
            // Solve (diag(s) + k a aᵀ) q = F e₀ − μ a with a = (1, −1): a 2×2 system.
            let mut sink = Dense(vec![vec![0.0; 2]; 2]);
            let zero = [0.0; 2];
            let row = RowBuilder::new(&zero).add(0, 1.0).add(1, -1.0).finish();
            let mut fe = [f, 0.0];
            c.loads(k, std::slice::from_ref(&row), &mut fe, Some(&mut sink));
            let kk = [
                [s + sink.0[0][0], sink.0[0][1]],
                [sink.0[1][0], s + sink.0[1][1]],
            ];
            let det = kk[0][0] * kk[1][1] - kk[0][1] * kk[1][0];
            q = [
                (fe[0] * kk[1][1] - kk[0][1] * fe[1]) / det,
                (kk[0][0] * fe[1] - kk[1][0] * fe[0]) / det,
            ];
            let row = RowBuilder::new(&q).add(0, 1.0).add(1, -1.0).finish();
            let v = Constraints::violation(std::slice::from_ref(&row));
            if n > 0 && v > 1e-9 {
                assert!((v / last - rate).abs() < 1e-4, "rate {} ≠ {rate}", v / last);
            }
            last = v;
            c.update(k, std::slice::from_ref(&row));
        }
        assert!(last < 1e-14, "violation {last}");
        assert!((q[0] - f / (2.0 * s)).abs() < 1e-10 && (q[1] - f / (2.0 * s)).abs() < 1e-10);
        // The multiplier is the force carried by the tie: F/2.
        assert!((c.multipliers()[0] - f / 2.0).abs() < 1e-9);
    }
}

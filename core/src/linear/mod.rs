//! Linear solvers for the Newton system K Δq = −r, swappable by name in the scenario
//! (`solver: Newton(linear: Auto)`).
//!
//! The assembler keeps one sparsity pattern ([`CscMatrix`], both triangles stored) for as long
//! as the couplings hold; a solver is told when the pattern is new ([`SystemSolver::analyse`]:
//! ordering and symbolic factorisation, done once) and then only refactorises numerically each
//! iteration ([`SystemSolver::factorize`]).
//!
//! Two families sit behind the trait. The direct solvers ([`SparseLdlt`], [`SparseLu`]) need the
//! whole tangent assembled, contact couplings included: the factor's fill grows with them, which
//! is what stops a direct solve at about a hundred contact-coupled filaments. The Krylov solver
//! ([`Krylov`]) is given the tangent in two parts (`docs/solver.md`): an assembled matrix —
//! beams, conditions, stabilisation, and the part of every contact element that couples a
//! particle's DOFs with its own (inside one filament's band) — whose exact factorisation is the
//! preconditioner, and an [`Operator`] that applies the contact couplings between filaments
//! element by element ([`SystemSolver::solve_with`]). Its pattern is fixed for the run, so the
//! symbolic analysis is done once. [`Auto`] takes it when contact couples the filaments.
//!
//! The interface is shaped for backends that own their data elsewhere (a PETSc shell matrix over
//! MPI): an operator is only "y = A x over the free DOFs", a preconditioner is set up from the
//! assembled part once per Newton iteration and applied in place.

mod auto;
mod coarse;
mod iterative;
pub mod krylov;
mod ldlt;
mod lu;
mod schur;

pub use auto::Auto;
pub use coarse::{add_block, block_mut, BlockRow, CoarseCorrection, CoarseSpace};
pub use iterative::{Krylov, KrylovMethod};
pub use ldlt::SparseLdlt;
pub use lu::SparseLu;

/// A linear operator over the free DOFs.
pub trait Operator: Sync {
    /// y = A x.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// Adds the Galerkin product Pᵀ A P on a coarse space to its rows (`rows[g]`: group g's
    /// 3 × 3 blocks, [`add_block`]); false when the operator cannot, and the solve then goes
    /// without a coarse level.
    fn galerkin(&self, _space: &CoarseSpace, _rows: &mut [BlockRow]) -> bool {
        false
    }
}

impl Operator for CscMatrix {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.mul_vec(x, y)
    }
}

/// What a run's Newton system is, for a solver that chooses its method by it.
#[derive(Debug, Clone, Copy)]
pub struct SystemKind {
    pub n_free: usize,
    /// Contact between filaments couples the filaments' blocks (the direct factor's fill).
    pub filament_contact: bool,
}

/// What one linear solve did (Krylov iterations; zero for a direct solve).
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveReport {
    pub iterations: usize,
    /// Relative residual reached (0 for a direct solve).
    pub relative_residual: f64,
}

use crate::registry::PluginObject;

/// A square sparse matrix in compressed sparse columns, rows sorted within each column.
#[derive(Debug, Clone, Default)]
pub struct CscMatrix {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    pub values: Vec<f64>,
}

/// Index k in `a..b` with `row_idx[k] == i`, for the sorted, distinct rows `row_idx[a..b]` of
/// one column; `None` if `i` is not among them. The rows of a filament's band are runs of
/// consecutive indices, so the position counted from the column's first (or last) row is
/// tried first and checked — one comparison instead of a binary search's mispredicted
/// branches, for every entry the assembly adds — and the binary search is what remains when
/// the column has gaps both before and after `i`.
#[inline]
pub fn find_row(row_idx: &[usize], a: usize, b: usize, i: usize) -> Option<usize> {
    if a == b {
        return None;
    }
    let first = row_idx[a];
    if i >= first {
        let k = a + (i - first);
        if k < b && row_idx[k] == i {
            return Some(k);
        }
    }
    let last = row_idx[b - 1];
    if i <= last && last - i < b - a {
        let k = b - 1 - (last - i);
        if row_idx[k] == i {
            return Some(k);
        }
    }
    row_idx[a..b].binary_search(&i).ok().map(|k| a + k)
}

impl CscMatrix {
    /// The nonzeros of a dense square matrix given by rows, column by column (for tests).
    #[cfg(test)]
    pub(crate) fn from_dense(dense: &[Vec<f64>]) -> Self {
        let n = dense.len();
        let mut a = CscMatrix {
            n,
            col_ptr: vec![0],
            row_idx: Vec::new(),
            values: Vec::new(),
        };
        for j in 0..n {
            for (i, row) in dense.iter().enumerate() {
                if row[j] != 0.0 {
                    a.row_idx.push(i);
                    a.values.push(row[j]);
                }
            }
            a.col_ptr.push(a.row_idx.len());
        }
        a
    }
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }
    /// Index into `values` of entry (i, j), if it is in the pattern.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        find_row(&self.row_idx, self.col_ptr[j], self.col_ptr[j + 1], i)
    }
    /// y = A x.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                y[self.row_idx[k]] += self.values[k] * x[j];
            }
        }
    }
    /// Largest |A_ij − A_ji| relative to the largest |A_ij|.
    pub fn asymmetry(&self) -> f64 {
        let mut max = 0.0f64;
        let mut diff = 0.0f64;
        for j in 0..self.n {
            for k in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[k];
                max = max.max(self.values[k].abs());
                let t = self.slot(j, i).map(|s| self.values[s]).unwrap_or(0.0);
                diff = diff.max((self.values[k] - t).abs());
            }
        }
        if max > 0.0 {
            diff / max
        } else {
            0.0
        }
    }
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum LinearError {
    #[error("matrix is singular or not factorisable (pivot {index}): {what}")]
    Singular { index: usize, what: String },
    #[error("symbolic analysis failed: {0}")]
    Analysis(String),
    #[error("not enough memory for the factorisation: {0}")]
    OutOfMemory(String),
}

/// Figures of the last factorisation, for the summary and the benchmarks.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct LinearStats {
    pub method: String,
    pub analyses: usize,
    pub factorizations: usize,
    pub factor_nnz: usize,
    /// Krylov iterations over the run (0 for direct solvers).
    pub krylov_iterations: usize,
    /// Krylov solves that fell back from CG to GMRES (negative curvature met).
    pub cg_fallbacks: usize,
}

/// A solver instance bound to one run (holds the symbolic analysis and the factors).
pub trait SystemSolver: Send {
    /// New sparsity pattern: symbolic analysis. `symmetric` says whether the values will be
    /// symmetric (solvers for symmetric systems read one triangle).
    fn analyse(&mut self, a: &CscMatrix, symmetric: bool) -> Result<(), LinearError>;
    /// Numeric factorisation with the analysed pattern.
    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError>;
    /// Solves in place with the last factorisation.
    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError>;
    fn stats(&self) -> LinearStats;
    /// The blocks of DOFs (the filaments' free DOFs, ranges of the free numbering) the
    /// solver may treat apart — none of them coupled to another but through DOFs that
    /// conditions tie across them. Told before [`SystemSolver::analyse`]; ignored by default.
    fn set_blocks(&mut self, _blocks: &[std::ops::Range<usize>]) {}
    /// The coarse space that couples the blocks (yarns × stations, docs/solver.md), for a
    /// solver with a coarse level. Told before [`SystemSolver::analyse`]; ignored by default.
    fn set_coarse(&mut self, _space: CoarseSpace) {}
    /// Whether this solver takes the contact couplings between filaments as an operator
    /// ([`SystemSolver::solve_with`]) rather than assembled into the pattern.
    fn matrix_free(&self) -> bool {
        false
    }
    /// Solves (A + E) x = b in place, A the last factorised matrix and E the terms applied by
    /// `extra`, to the relative residual `tolerance` (an iterative solver's forcing term; a
    /// direct one solves exactly and has no use for `extra`).
    fn solve_with(
        &mut self,
        extra: Option<&dyn Operator>,
        b: &mut [f64],
        _tolerance: f64,
    ) -> Result<SolveReport, LinearError> {
        if extra.is_some() {
            return Err(LinearError::Analysis(
                "a direct solver was given an unassembled operator".into(),
            ));
        }
        self.solve(b)?;
        Ok(SolveReport::default())
    }
}

/// The plugin: parameters of a linear solver, which instantiates [`SystemSolver`]s.
pub trait LinearSolver: PluginObject {
    fn instantiate(&self) -> Box<dyn SystemSolver>;
    /// The solver for a given system (`Auto` chooses by what couples it).
    fn instantiate_for(&self, _system: &SystemKind) -> Box<dyn SystemSolver> {
        self.instantiate()
    }
}

crate::plugin_kind!(LinearSolver, "linear solver", "linear");

/// Fill-reducing ordering for the direct solvers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Ordering {
    /// Approximate minimum degree.
    #[default]
    Amd,
    /// The model's own numbering (filament by filament, node by node): banded per filament.
    Natural,
}

fn faer_par() -> faer::Par {
    let n = rayon::current_num_threads();
    if n > 1 {
        faer::Par::rayon(n)
    } else {
        faer::Par::Seq
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A 1D Laplacian with one non-symmetric coupling, dense reference by hand-rolled Gauss.
    fn system(n: usize, skew: f64) -> CscMatrix {
        let mut col_ptr = vec![0];
        let mut row_idx = Vec::new();
        let mut values = Vec::new();
        for j in 0..n {
            for i in j.saturating_sub(1)..(j + 2).min(n) {
                row_idx.push(i);
                values.push(if i == j {
                    2.5
                } else if i < j {
                    -1.0 + skew
                } else {
                    -1.0
                });
            }
            col_ptr.push(row_idx.len());
        }
        CscMatrix {
            n,
            col_ptr,
            row_idx,
            values,
        }
    }

    pub(crate) fn dense_solve(a: &CscMatrix, b: &[f64]) -> Vec<f64> {
        let n = a.n;
        let mut m = vec![vec![0.0; n + 1]; n];
        for j in 0..n {
            for k in a.col_ptr[j]..a.col_ptr[j + 1] {
                m[a.row_idx[k]][j] = a.values[k];
            }
        }
        for (i, row) in m.iter_mut().enumerate() {
            row[n] = b[i];
        }
        for c in 0..n {
            let p = (c..n)
                .max_by(|&x, &y| m[x][c].abs().total_cmp(&m[y][c].abs()))
                .unwrap();
            m.swap(c, p);
            for r in c + 1..n {
                let f = m[r][c] / m[c][c];
                for k in c..=n {
                    m[r][k] -= f * m[c][k];
                }
            }
        }
        let mut x = vec![0.0; n];
        for r in (0..n).rev() {
            let s: f64 = (r + 1..n).map(|k| m[r][k] * x[k]).sum();
            x[r] = (m[r][n] - s) / m[r][r];
        }
        x
    }

    fn check(solver: &mut dyn SystemSolver, a: &CscMatrix, symmetric: bool) {
        let b: Vec<f64> = (0..a.n).map(|i| (i as f64 * 0.7).sin() + 1.0).collect();
        let reference = dense_solve(a, &b);
        solver.analyse(a, symmetric).unwrap();
        for _ in 0..2 {
            solver.factorize(a).unwrap();
            let mut x = b.clone();
            solver.solve(&mut x).unwrap();
            for (u, v) in x.iter().zip(&reference) {
                assert!((u - v).abs() < 1e-12 * (1.0 + v.abs()), "{u} vs {v}");
            }
        }
    }

    #[test]
    fn ldlt_matches_dense_gauss_on_symmetric_system() {
        let a = system(40, 0.0);
        check(&mut *SparseLdlt::default().instantiate(), &a, true);
    }

    #[test]
    fn lu_matches_dense_gauss_on_nonsymmetric_system() {
        let a = system(40, 0.3);
        assert!(a.asymmetry() > 0.1);
        check(&mut *SparseLu::default().instantiate(), &a, false);
    }

    #[test]
    fn auto_switches_to_lu_for_nonsymmetric_systems() {
        let a = system(30, 0.3);
        let mut s = Auto.instantiate();
        check(&mut *s, &a, false);
        assert!(s.stats().method.contains("LU"));
        let a = system(30, 0.0);
        let mut s = Auto.instantiate();
        check(&mut *s, &a, true);
        assert!(s.stats().method.contains("LDL"));
    }

    #[test]
    fn singular_matrix_is_reported() {
        let mut a = system(10, 0.0);
        a.values.iter_mut().for_each(|v| *v = 0.0);
        let mut s = SparseLdlt::default().instantiate();
        s.analyse(&a, true).unwrap();
        assert!(s.factorize(&a).is_err());
    }
}

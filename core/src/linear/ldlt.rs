//! Supernodal sparse LDLᵀ (faer) for symmetric tangents, definite or not (no pivoting: a zero
//! pivot is reported as singular, and the step is cut back).

use super::{faer_par, CscMatrix, LinearError, LinearSolver, LinearStats, Ordering, SystemSolver};
use crate::registry::Validate;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Side};
use serde::{Deserialize, Serialize};

/// Supernodal sparse LDLᵀ factorisation (faer) with symbolic analysis reused while the
/// sparsity pattern holds. For symmetric tangents only.
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
#[serde(deny_unknown_fields, default)]
pub struct SparseLdlt {
    /// Fill-reducing ordering: `Amd` or `Natural`.
    pub ordering: Ordering,
}
impl Validate for SparseLdlt {}
crate::register_plugin!(crate::linear::LinearSolver, SparseLdlt);

impl LinearSolver for SparseLdlt {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(LdltSolver {
            ordering: self.ordering,
            ..Default::default()
        })
    }
}

#[derive(Default)]
pub(crate) struct LdltSolver {
    ordering: Ordering,
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    pattern: (Vec<usize>, Vec<usize>),
    n: usize,
    stats: LinearStats,
    /// On the calling thread only (a block solved beside others).
    sequential: bool,
    /// The solve's scratch, kept from one solve to the next.
    solve_mem: Option<MemBuffer>,
}

impl LdltSolver {
    /// A solver for one block among many solved in parallel: no threads of its own; AMD
    /// ordering.
    pub(crate) fn sequential() -> Self {
        Self {
            ordering: Ordering::Amd,
            sequential: true,
            ..Default::default()
        }
    }
    fn par(&self) -> faer::Par {
        if self.sequential {
            faer::Par::Seq
        } else {
            faer_par()
        }
    }
}

impl SystemSolver for LdltSolver {
    fn analyse(&mut self, a: &CscMatrix, _symmetric: bool) -> Result<(), LinearError> {
        let sym = SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx);
        // The natural order as an explicit identity permutation: with
        // `SymmetricOrdering::Identity` faer 0.24 hands the matrix to its numeric
        // factorisation as given, and ours stores both triangles, which that factorisation
        // reads as one (wrong solutions); a permutation goes through its copy of the `side`
        // triangle.
        let identity: Vec<usize> = (0..a.n).collect();
        let ord = match self.ordering {
            Ordering::Amd => SymmetricOrdering::Amd,
            Ordering::Natural => SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(
                &identity, &identity, a.n,
            )),
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, ord, CholeskySymbolicParams::default())
                .map_err(|e| LinearError::Analysis(format!("{e:?}")))?;
        self.l_values = vec![0.0; symbolic.len_val()];
        self.stats.factor_nnz = symbolic.len_val();
        self.stats.analyses += 1;
        self.stats.method = "sparse LDLT (faer, supernodal)".into();
        self.symbolic = Some(symbolic);
        self.solve_mem = None;
        self.pattern = (a.col_ptr.clone(), a.row_idx.clone());
        self.n = a.n;
        Ok(())
    }

    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError> {
        let symbolic = self
            .symbolic
            .as_ref()
            .ok_or(LinearError::Analysis("not analysed".into()))?;
        debug_assert!(self.pattern.0 == a.col_ptr && self.pattern.1 == a.row_idx);
        let sym = SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx);
        let mat = SparseColMatRef::new(sym, &a.values);
        let par = self.par();
        let req = symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default());
        let mut mem =
            MemBuffer::try_new(req).map_err(|e| LinearError::OutOfMemory(format!("{e:?}")))?;
        symbolic
            .factorize_numeric_ldlt(
                &mut self.l_values,
                mat,
                Side::Lower,
                LdltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| match e {
                faer::linalg::cholesky::ldlt::factor::LdltError::ZeroPivot { index } => {
                    LinearError::Singular {
                        index,
                        what: "zero pivot in LDLT".into(),
                    }
                }
            })?;
        self.stats.factorizations += 1;
        Ok(())
    }

    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        let symbolic = self
            .symbolic
            .as_ref()
            .ok_or(LinearError::Analysis("not analysed".into()))?;
        let par = self.par();
        let mem = self
            .solve_mem
            .get_or_insert_with(|| MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(1, par)));
        let ldlt = LdltRef::<usize, f64>::new(symbolic, &self.l_values);
        let n = b.len();
        ldlt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, 1),
            par,
            MemStack::new(mem),
        );
        if b.iter().any(|v| !v.is_finite()) {
            return Err(LinearError::Singular {
                index: 0,
                what: "non-finite solution".into(),
            });
        }
        Ok(())
    }

    fn stats(&self) -> LinearStats {
        self.stats.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symmetric indefinite band with a few long-range couplings, both triangles stored (as
    /// the assembler stores them): either ordering solves it to round-off.
    #[test]
    fn both_orderings_solve_a_matrix_stored_with_both_triangles() {
        let n = 40;
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            dense[i][i] = if i % 7 == 3 {
                -3.0
            } else {
                4.0 + 0.1 * (i % 5) as f64
            };
            for (j, v) in [(i + 1, -1.0), (i + 3, 0.4), (i + 17, -0.25)] {
                if j < n {
                    dense[i][j] = v;
                    dense[j][i] = v;
                }
            }
        }
        let a = CscMatrix::from_dense(&dense);
        let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
        for ordering in [Ordering::Amd, Ordering::Natural] {
            let mut s = SparseLdlt { ordering }.instantiate();
            s.analyse(&a, true).unwrap();
            s.factorize(&a).unwrap();
            let mut x = b.clone();
            s.solve(&mut x).unwrap();
            let mut ax = vec![0.0; n];
            a.mul_vec(&x, &mut ax);
            let err = ax
                .iter()
                .zip(&b)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "{ordering:?}: |Ax − b| = {err:e}");
        }
    }
}

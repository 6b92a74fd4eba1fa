//! Sparse LU (faer, COLAMD ordering) for non-symmetric tangents (follower loads, friction).

use super::{CscMatrix, LinearError, LinearSolver, LinearStats, SystemSolver};
use crate::registry::Validate;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut};
use serde::{Deserialize, Serialize};

/// Sparse LU factorisation (faer) with the symbolic analysis reused while the pattern holds.
/// Works for any tangent; 4–7× slower than LDLT on symmetric ones.
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
#[serde(deny_unknown_fields)]
pub struct SparseLu {}
impl Validate for SparseLu {}
crate::register_plugin!(crate::linear::LinearSolver, SparseLu);

impl LinearSolver for SparseLu {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(LuSolver::default())
    }
}

#[derive(Default)]
pub(crate) struct LuSolver {
    symbolic: Option<SymbolicLu<usize>>,
    numeric: Option<Lu<usize, f64>>,
    stats: LinearStats,
}

impl SystemSolver for LuSolver {
    fn analyse(&mut self, a: &CscMatrix, _symmetric: bool) -> Result<(), LinearError> {
        let sym = SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx);
        self.symbolic =
            Some(SymbolicLu::try_new(sym).map_err(|e| LinearError::Analysis(format!("{e:?}")))?);
        self.stats.analyses += 1;
        self.stats.method = "sparse LU (faer)".into();
        Ok(())
    }

    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError> {
        let symbolic = self
            .symbolic
            .clone()
            .ok_or(LinearError::Analysis("not analysed".into()))?;
        let sym = SymbolicSparseColMatRef::new_checked(a.n, a.n, &a.col_ptr, None, &a.row_idx);
        let mat = SparseColMatRef::new(sym, &a.values);
        let lu = Lu::try_new_with_symbolic(symbolic, mat).map_err(|e| LinearError::Singular {
            index: 0,
            what: format!("{e:?}"),
        })?;
        self.numeric = Some(lu);
        self.stats.factorizations += 1;
        Ok(())
    }

    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        let lu = self
            .numeric
            .as_ref()
            .ok_or(LinearError::Analysis("not factorised".into()))?;
        let n = b.len();
        lu.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(b, n, 1));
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

//! `Auto`: below [`ITERATIVE_FROM`] free DOFs a direct solve — LDLT while the tangent is
//! symmetric, LU as soon as it is not; from it on the [`super::Krylov`] solver.

use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::{CscMatrix, LinearError, LinearSolver, LinearStats, SystemSolver};
use crate::registry::Validate;
use serde::{Deserialize, Serialize};

/// The default. Below 20 000 free DOFs a direct solver picked by the tangent's symmetry
/// (supernodal LDLT with AMD for symmetric systems, sparse LU for non-symmetric ones); from
/// 20 000 on `Krylov` with its defaults (contact between filaments applied element by element).
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
pub struct Auto;
impl Validate for Auto {}
crate::register_plugin!(crate::linear::LinearSolver, Auto, unit);

/// Free DOFs from which `Auto` solves iteratively ([`super::Krylov`]).
pub const ITERATIVE_FROM: usize = 20_000;

impl LinearSolver for Auto {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(AutoSolver { inner: None })
    }
    fn instantiate_for(&self, n_free: usize) -> Box<dyn SystemSolver> {
        if n_free >= ITERATIVE_FROM {
            Box::new(super::iterative::KrylovSolver::new(Default::default()))
        } else {
            self.instantiate()
        }
    }
}

struct AutoSolver {
    inner: Option<Box<dyn SystemSolver>>,
}

impl SystemSolver for AutoSolver {
    fn analyse(&mut self, a: &CscMatrix, symmetric: bool) -> Result<(), LinearError> {
        let mut s: Box<dyn SystemSolver> = if symmetric {
            Box::<LdltSolver>::default()
        } else {
            Box::<LuSolver>::default()
        };
        s.analyse(a, symmetric)?;
        self.inner = Some(s);
        Ok(())
    }
    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError> {
        self.inner
            .as_mut()
            .ok_or(LinearError::Analysis("not analysed".into()))?
            .factorize(a)
    }
    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        self.inner
            .as_mut()
            .ok_or(LinearError::Analysis("not analysed".into()))?
            .solve(b)
    }
    fn stats(&self) -> LinearStats {
        self.inner.as_ref().map(|s| s.stats()).unwrap_or_default()
    }
}

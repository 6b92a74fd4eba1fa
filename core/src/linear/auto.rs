//! `Auto`: LDLT while the tangent is symmetric, LU as soon as it is not.

use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::{CscMatrix, LinearError, LinearSolver, LinearStats, SystemSolver};
use crate::registry::Validate;
use serde::{Deserialize, Serialize};

/// Picks the direct solver from the tangent's symmetry: supernodal LDLT (AMD) for symmetric
/// systems, sparse LU for non-symmetric ones. The default.
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
pub struct Auto;
impl Validate for Auto {}
crate::register_plugin!(crate::linear::LinearSolver, Auto, unit);

impl LinearSolver for Auto {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(AutoSolver { inner: None })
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

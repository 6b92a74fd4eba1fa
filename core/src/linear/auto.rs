//! `Auto`: [`super::Krylov`] when contact couples the filaments, a direct solve otherwise —
//! LDLT while the tangent is symmetric, LU as soon as it is not.

use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::{CscMatrix, LinearError, LinearSolver, LinearStats, SystemSolver};
use crate::registry::Validate;
use serde::{Deserialize, Serialize};

/// The default. With contact between filaments, `Krylov` with its defaults (the couplings
/// between filaments applied element by element, everything else factorised as its
/// preconditioner): the contact couplings are what fills a direct factor. Without, a direct
/// solver picked by the tangent's symmetry (supernodal LDLT with AMD for symmetric systems,
/// sparse LU for non-symmetric ones), which for uncoupled banded filaments has no fill.
#[derive(Debug, Clone, Default, Serialize, Deserialize, crate::Params)]
pub struct Auto;
impl Validate for Auto {}
crate::register_plugin!(crate::linear::LinearSolver, Auto, unit);

impl LinearSolver for Auto {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(AutoSolver { inner: None })
    }
    fn instantiate_for(&self, system: &super::SystemKind) -> Box<dyn SystemSolver> {
        if system.filament_contact {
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

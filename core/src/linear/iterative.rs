//! `Krylov`: the Newton system solved by a Krylov method on the assembled part plus the
//! contact couplings between filaments applied element by element, preconditioned by the exact
//! factorisation of the assembled part (docs/solver.md).
//!
//! The assembled part holds each filament's beam band, the hierarchical conditions (whose
//! stiff rows tie filament ends to rigid bodies — a preconditioner that left them out would
//! leave the Krylov method to resolve a penalty of 100 E r), the stabilisation, and every
//! contact element's blocks within one particle's own DOFs. Without the cross-filament
//! couplings it has no fill beyond the bands and the condition hubs: for the paper's 1600
//! macro-filaments its factor is 16 M entries (0.7 s, docs/PERFORMANCE.md), against the
//! 10⁹-entry pattern of the contact-coupled tangent at the superimposed start. What the
//! preconditioner misses — filaments pushing on one another — is what the Krylov iterations
//! resolve.

use super::coarse::{CoarseCorrection, CoarseLevel, CoarseSpace};
use super::krylov::{gmres, norm, pcg, KrylovReport, Stop};
use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::schur::BlockSchur;
use super::{
    CscMatrix, LinearError, LinearSolver, LinearStats, Operator, SolveReport, SystemSolver,
};
use crate::registry::{ParamError, Validate};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which Krylov method.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum KrylovMethod {
    /// Conjugate gradients while the tangent is symmetric, restarted from zero with GMRES at
    /// the first negative curvature (compressed beams, the contours' curvature in contact);
    /// GMRES for non-symmetric (frictional) tangents.
    #[default]
    Auto,
    /// Restarted GMRES.
    Gmres,
    /// Conjugate gradients (symmetric tangents; falls back to GMRES at negative curvature).
    Cg,
}

fn d_restart() -> usize {
    30
}
fn d_max() -> usize {
    2000
}

/// Krylov solver with the contact couplings between filaments applied element by element and
/// the exact factorisation of everything else as preconditioner. Its tolerance is Newton's
/// forcing term (inexact Newton, Eisenstat–Walker).
#[derive(Debug, Clone, Serialize, Deserialize, crate::Params)]
#[serde(deny_unknown_fields, default)]
pub struct Krylov {
    /// `Auto` (CG while symmetric, GMRES otherwise or at negative curvature), `Gmres`, `Cg`.
    pub method: KrylovMethod,
    /// GMRES restart length (default 30: the basis holds 31 vectors of the free DOFs, 0.3 GB
    /// for the paper's 1600 macro-filaments).
    #[serde(default = "d_restart")]
    pub restart: usize,
    /// Most Krylov iterations of one solve (default 2000); a solve that stops there returns
    /// its best iterate, which Newton uses if it reduces the residual.
    #[serde(default = "d_max")]
    pub max_iterations: usize,
    /// A coarse level that couples the filaments — each yarn's translation at each station
    /// and the rigid bodies (docs/solver.md, "The coarse level"): `Off` (default: on the
    /// fabrics measured it does not pay), `Deflated` or `Additive`.
    pub coarse: CoarseCorrection,
}

impl Default for Krylov {
    fn default() -> Self {
        Self {
            method: KrylovMethod::Auto,
            restart: d_restart(),
            max_iterations: d_max(),
            coarse: CoarseCorrection::default(),
        }
    }
}

impl Validate for Krylov {
    fn validate(&self) -> Result<(), ParamError> {
        if self.restart == 0 {
            return Err(ParamError::new("restart", "must be at least 1"));
        }
        if self.max_iterations == 0 {
            return Err(ParamError::new("max_iterations", "must be at least 1"));
        }
        Ok(())
    }
}
crate::register_plugin!(crate::linear::LinearSolver, Krylov);

impl LinearSolver for Krylov {
    fn instantiate(&self) -> Box<dyn SystemSolver> {
        Box::new(KrylovSolver::new(self.clone()))
    }
}

/// The assembled part in compressed rows, for a matrix–vector product parallel over rows
/// (deterministic: each row is summed in column order by one thread).
#[derive(Default)]
struct Rows {
    row_ptr: Vec<usize>,
    col_idx: Vec<u32>,
    /// Index into the CSC values of each CSR entry.
    from_csc: Vec<u32>,
    values: Vec<f64>,
}

impl Rows {
    fn analyse(a: &CscMatrix) -> Result<Self, LinearError> {
        if a.nnz() > u32::MAX as usize || a.n > u32::MAX as usize {
            return Err(LinearError::Analysis(format!(
                "{} stored entries: beyond the 32-bit row index of the Krylov solver",
                a.nnz()
            )));
        }
        let n = a.n;
        let mut count = vec![0usize; n + 1];
        for &i in &a.row_idx {
            count[i + 1] += 1;
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let row_ptr = count.clone();
        let mut next = count;
        let mut col_idx = vec![0u32; a.nnz()];
        let mut from_csc = vec![0u32; a.nnz()];
        for j in 0..n {
            for k in a.col_ptr[j]..a.col_ptr[j + 1] {
                let i = a.row_idx[k];
                let s = next[i];
                next[i] += 1;
                col_idx[s] = j as u32;
                from_csc[s] = k as u32;
            }
        }
        Ok(Self {
            row_ptr,
            col_idx,
            from_csc,
            values: vec![0.0; a.nnz()],
        })
    }

    fn fill(&mut self, a: &CscMatrix) {
        let v = &a.values;
        self.values
            .par_chunks_mut(1 << 16)
            .zip(self.from_csc.par_chunks(1 << 16))
            .for_each(|(dst, src)| {
                dst.iter_mut()
                    .zip(src)
                    .for_each(|(d, &s)| *d = v[s as usize])
            });
    }
}

impl Operator for Rows {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.par_chunks_mut(1024).enumerate().for_each(|(c, ys)| {
            for (k, yi) in ys.iter_mut().enumerate() {
                let i = c * 1024 + k;
                let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
                *yi = self.col_idx[a..b]
                    .iter()
                    .zip(&self.values[a..b])
                    .map(|(&j, v)| v * x[j as usize])
                    .sum();
            }
        });
    }
}

/// The deflation's start x₀ = Q b and what is left to solve, b − K x₀.
fn deflated_start(
    coarse: &mut CoarseLevel,
    op: &dyn Operator,
    b: &[f64],
) -> Result<(Vec<f64>, Vec<f64>), LinearError> {
    let mut x0 = vec![0.0; b.len()];
    coarse.correct(b, &mut x0)?;
    let mut kx = vec![0.0; b.len()];
    op.apply(&x0, &mut kx);
    let rhs = b.iter().zip(&kx).map(|(b, k)| b - k).collect();
    Ok((x0, rhs))
}

/// CG (when `use_cg`), the solve restarted from zero with GMRES at the first negative
/// curvature, or GMRES alone: the report, the iterations of both and whether CG fell back.
#[allow(clippy::too_many_arguments)]
fn cg_or_gmres(
    use_cg: bool,
    restart: usize,
    op: &dyn Operator,
    precondition: &mut dyn FnMut(&mut [f64]) -> Result<(), LinearError>,
    rhs: &[f64],
    x: &mut [f64],
    stop: Stop,
) -> Result<(KrylovReport, usize, bool), LinearError> {
    let mut rep = KrylovReport::default();
    let mut iterations = 0;
    if use_cg {
        rep = pcg(op, precondition, rhs, x, stop)?;
        iterations += rep.iterations;
    }
    let fell_back = use_cg && rep.indefinite;
    if !use_cg || rep.indefinite {
        let stop = Stop {
            max_iterations: stop.max_iterations.saturating_sub(iterations).max(1),
            ..stop
        };
        rep = gmres(op, precondition, rhs, x, restart, stop)?;
        iterations += rep.iterations;
    }
    Ok((rep, iterations, fell_back))
}

/// A + E: the assembled rows plus the operator's terms.
struct Sum<'a> {
    rows: &'a Rows,
    extra: Option<&'a dyn Operator>,
    scratch: std::sync::Mutex<Vec<f64>>,
}

impl Operator for Sum<'_> {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.rows.apply(x, y);
        if let Some(e) = self.extra {
            let mut w = self.scratch.lock().unwrap();
            w.resize(y.len(), 0.0);
            e.apply(x, &mut w);
            y.iter_mut().zip(w.iter()).for_each(|(y, w)| *y += w);
        }
    }
}

pub(crate) struct KrylovSolver {
    params: Krylov,
    /// The filaments' blocks, when told: the preconditioner is then their parallel block
    /// elimination ([`BlockSchur`]) instead of one factorisation.
    blocks: Vec<std::ops::Range<usize>>,
    symmetric: bool,
    inner: Option<Box<dyn SystemSolver>>,
    rows: Rows,
    stats: LinearStats,
    /// The coarse space, when told, and the coarse level built on it at the analysis.
    coarse_space: Option<CoarseSpace>,
    coarse: Option<CoarseLevel>,
}

impl KrylovSolver {
    pub(crate) fn new(params: Krylov) -> Self {
        Self {
            params,
            blocks: Vec::new(),
            symmetric: true,
            inner: None,
            rows: Rows::default(),
            stats: LinearStats::default(),
            coarse_space: None,
            coarse: None,
        }
    }

    fn inner(&mut self) -> Result<&mut Box<dyn SystemSolver>, LinearError> {
        self.inner
            .as_mut()
            .ok_or(LinearError::Analysis("not analysed".into()))
    }
}

impl SystemSolver for KrylovSolver {
    fn set_blocks(&mut self, blocks: &[std::ops::Range<usize>]) {
        self.blocks = blocks.to_vec();
    }

    fn set_coarse(&mut self, space: CoarseSpace) {
        self.coarse_space = Some(space);
    }

    fn analyse(&mut self, a: &CscMatrix, symmetric: bool) -> Result<(), LinearError> {
        let mut inner: Box<dyn SystemSolver> = if self.blocks.len() > 1 {
            Box::new(BlockSchur::new(self.blocks.clone()))
        } else if symmetric {
            Box::<LdltSolver>::default()
        } else {
            Box::<LuSolver>::default()
        };
        inner.analyse(a, symmetric)?;
        self.rows = Rows::analyse(a)?;
        self.coarse = match (&self.coarse_space, self.params.coarse) {
            (Some(space), c) if c != CoarseCorrection::Off && space.groups > 0 => {
                Some(CoarseLevel::new(space.clone(), a, symmetric))
            }
            _ => None,
        };
        self.symmetric = symmetric;
        self.inner = Some(inner);
        self.stats.analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError> {
        self.inner()?.factorize(a)?;
        self.rows.fill(a);
        if let Some(c) = &mut self.coarse {
            c.fill(a);
        }
        self.stats.factorizations += 1;
        Ok(())
    }

    /// With everything assembled the preconditioner is the exact inverse.
    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        self.inner()?.solve(b)
    }

    fn matrix_free(&self) -> bool {
        true
    }

    fn solve_with(
        &mut self,
        extra: Option<&dyn Operator>,
        b: &mut [f64],
        tolerance: f64,
    ) -> Result<SolveReport, LinearError> {
        let Some(extra) = extra else {
            self.solve(b)?;
            return Ok(SolveReport::default());
        };
        let mode = self.params.coarse;
        let bnorm = norm(b);
        if bnorm == 0.0 {
            return Ok(SolveReport::default());
        }
        let inner = self
            .inner
            .as_mut()
            .ok_or(LinearError::Analysis("not analysed".into()))?;
        let op = Sum {
            rows: &self.rows,
            extra: Some(extra),
            scratch: Default::default(),
        };
        let mut coarse = match self.coarse.as_mut() {
            Some(c) => c.build(Some(extra))?.then_some(c),
            None => None,
        };
        let n = b.len();
        // Deflation starts from x₀ = Q b and solves K y = b − K x₀ for the rest.
        let deflated = coarse.is_some() && mode == CoarseCorrection::Deflated;
        let (x0, rhs): (_, std::borrow::Cow<[f64]>) = match coarse.as_mut() {
            Some(c) if deflated => {
                let (x0, rhs) = deflated_start(c, &op, b)?;
                (Some(x0), rhs.into())
            }
            _ => (None, b[..].into()),
        };
        let rnorm = if x0.is_some() { norm(&rhs) } else { bnorm };
        let mut x = vec![0.0; n];
        let mut rep = KrylovReport::default();
        let mut iterations = 0;
        if rnorm > tolerance * bnorm {
            let stop = Stop {
                relative: if x0.is_some() {
                    tolerance * bnorm / rnorm
                } else {
                    tolerance
                },
                max_iterations: self.params.max_iterations,
            };
            let mut scratch = if coarse.is_some() {
                (vec![0.0; n], vec![0.0; n])
            } else {
                Default::default()
            };
            let op_ref = &op;
            let mut precondition = |v: &mut [f64]| -> Result<(), LinearError> {
                let Some(c) = coarse.as_mut() else {
                    return inner.solve(v);
                };
                let (r, kz) = (&mut scratch.0, &mut scratch.1);
                r.copy_from_slice(v);
                inner.solve(v)?;
                if deflated {
                    // v = M⁻¹r + Q (r − K M⁻¹r).
                    op_ref.apply(v, kz);
                    r.iter_mut().zip(kz.iter()).for_each(|(r, k)| *r -= k);
                }
                c.correct(r, v)
            };
            let use_cg = self.symmetric && self.params.method != KrylovMethod::Gmres;
            let fell_back;
            (rep, iterations, fell_back) = cg_or_gmres(
                use_cg,
                self.params.restart,
                &op,
                &mut precondition,
                &rhs,
                &mut x,
                stop,
            )?;
            self.stats.cg_fallbacks += fell_back as usize;
            if x0.is_some() {
                rep.relative_residual *= rnorm / bnorm;
            }
        } else {
            rep.relative_residual = rnorm / bnorm;
        }
        if let Some(x0) = &x0 {
            x.iter_mut().zip(x0).for_each(|(x, x0)| *x += x0);
        }
        self.stats.krylov_iterations += iterations;
        if !(rep.relative_residual < 1.0) {
            return Err(LinearError::Singular {
                index: iterations,
                what: format!(
                    "Krylov solve did not reduce the residual ({iterations} iterations, relative residual {:.3e})",
                    rep.relative_residual
                ),
            });
        }
        b.copy_from_slice(&x);
        Ok(SolveReport {
            iterations,
            relative_residual: rep.relative_residual,
        })
    }

    fn stats(&self) -> LinearStats {
        let inner = self.inner.as_ref().map(|s| s.stats()).unwrap_or_default();
        LinearStats {
            method: format!(
                "Krylov ({}) on the contact couplings, preconditioned by {}",
                match (self.params.method, self.symmetric) {
                    (KrylovMethod::Gmres, _) | (_, false) => "GMRES",
                    _ => "CG/GMRES",
                },
                inner.method
            ) + &match &self.coarse {
                Some(c) => format!(
                    ", with a coarse level of {} DOFs ({:?})",
                    c.size().0,
                    self.params.coarse
                ),
                None => String::new(),
            },
            factor_nnz: inner.factor_nnz,
            ..self.stats.clone()
        }
    }
}

//! The coarse level of the Krylov solver: a correction on a space of aggregates that couples
//! the filaments (docs/solver.md, "The coarse level").
//!
//! The preconditioner (the exact factorisation of the assembled part, filament by filament)
//! holds every contact element's within-particle blocks K_aa, K_bb but not its couplings
//! K_ab: to it, two filaments pressed together move apart as freely as together, each against
//! its own contact springs. The modes in which a bundle of touching filaments moves as one —
//! soft (bending) in truth, stiff (a penalty) to the preconditioner — are the ones the Krylov
//! iterations resolve slowly, and more slowly the stiffer the contact. A coarse space that
//! holds them removes them in one solve: here the translation of every macro-filament of a
//! yarn at one station (the same node index along the yarn), three DOFs per yarn and station,
//! and each rigid body's position and directions as they are. P is piecewise constant (each
//! free DOF belongs to one coarse DOF with weight 1, or to none), the coarse matrix is the
//! Galerkin product E = Pᵀ K P: its assembled part from the assembled matrix through a map
//! fixed at the analysis, its contact part element by element ([`Operator::galerkin`]).
//! On the fabrics measured the soft modes are not these: they are clusters of macro-filaments
//! smaller than a yarn, their sections rotating (the CG Ritz vectors, docs/solver.md), and
//! the level is off by default.
//!
//! The correction is the deflation of Tang et al. (*Comparison of two-level preconditioners
//! derived from deflation, domain decomposition and multigrid methods*, J. Sci. Comput. 39,
//! 2009), "A-DEF2": z = M⁻¹r + Q(r − K M⁻¹r), Q = P E⁻¹ Pᵀ, from the start x₀ = Q b — with
//! conjugate gradients the same iterates as the symmetric balancing preconditioner for one
//! coarse solve per iteration — or additive, z = M⁻¹r + Q r.

use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::{CscMatrix, LinearError, Operator, SystemSolver};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// How the coarse level enters the preconditioner.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum CoarseCorrection {
    /// No coarse level: the filaments' factorisation alone.
    #[default]
    Off,
    /// z = M⁻¹r + Q r.
    Additive,
    /// z = M⁻¹r + Q (r − K M⁻¹r) from the start x₀ = Q b (deflation, "A-DEF2"): one more
    /// product with the tangent per iteration, the coarse modes removed exactly.
    Deflated,
}

/// One row of the coarse matrix in 3 × 3 blocks: (column group, block by rows), sorted by
/// column group once complete.
pub type BlockRow = Vec<(u32, [f64; 9])>;

/// The block of a row for column group `gj`, made (zero) if absent.
#[inline]
pub fn block_mut(row: &mut BlockRow, gj: u32) -> &mut [f64; 9] {
    let k = match row.iter().position(|e| e.0 == gj) {
        Some(k) => k,
        None => {
            row.push((gj, [0.0; 9]));
            row.len() - 1
        }
    };
    &mut row[k].1
}

/// Adds v at (r, c) of block (·, gj) of a row.
#[inline]
pub fn add_block(row: &mut BlockRow, gj: u32, r: usize, c: usize, v: f64) {
    block_mut(row, gj)[3 * r + c] += v;
}

/// A piecewise-constant aggregation of the free DOFs into coarse DOFs, in groups of three (a
/// yarn's translation at one station; a rigid body's position or one of its directions).
#[derive(Debug, Clone, Default)]
pub struct CoarseSpace {
    /// Per free index: its coarse DOF 3 g + component, or `u32::MAX`.
    pub of: Vec<u32>,
    /// Number of groups (coarse DOFs / 3).
    pub groups: usize,
    /// The filaments whose DOFs make up disjoint runs of groups (a yarn's macro-filaments),
    /// with their groups, in increasing order of groups: the contact's part is built set by
    /// set in parallel, each set writing its own rows.
    pub sets: Vec<(Vec<usize>, Range<u32>)>,
}

impl CoarseSpace {
    /// The coarse DOF of each global DOF, through the free numbering.
    #[inline]
    pub fn of_global(&self, free_of: &[usize], d: usize) -> u32 {
        match free_of[d] {
            usize::MAX => u32::MAX,
            f => self.of[f],
        }
    }

    /// Pᵀ r.
    pub fn restrict(&self, r: &[f64], rc: &mut [f64]) {
        rc.iter_mut().for_each(|v| *v = 0.0);
        for (&c, v) in self.of.iter().zip(r) {
            if c != u32::MAX {
                rc[c as usize] += v;
            }
        }
    }

    /// y += P yc.
    pub fn prolong_add(&self, yc: &[f64], y: &mut [f64]) {
        for (&c, v) in self.of.iter().zip(y.iter_mut()) {
            if c != u32::MAX {
                *v += yc[c as usize];
            }
        }
    }
}

/// The coarse level bound to one run: the map of the assembled pattern onto coarse blocks
/// (fixed with the pattern), the coarse matrix of the last tangent and its factorisation.
pub(crate) struct CoarseLevel {
    pub space: CoarseSpace,
    symmetric: bool,
    /// The assembled part's coarse rows: per group its column groups, and per entry of the
    /// assembled matrix the index into `a_values` (block × 9 + r × 3 + c) it adds to.
    a_cols: Vec<Vec<u32>>,
    a_start: Vec<usize>,
    a_target: Vec<u32>,
    a_values: Vec<f64>,
    matrix: CscMatrix,
    /// Column groups of each row group the coarse matrix has held so far: the pattern only
    /// grows (a contact that opens leaves its blocks, zero), so that it is analysed again only
    /// when contact couples groups it has never coupled.
    pattern: Vec<Vec<u32>>,
    solver: Option<Box<dyn SystemSolver>>,
    /// Whether a free DOF belongs to each coarse DOF.
    used: Vec<bool>,
}

impl CoarseLevel {
    /// Maps the assembled pattern `a` (free numbering) onto the coarse blocks.
    pub fn new(space: CoarseSpace, a: &CscMatrix, symmetric: bool) -> Self {
        let g = space.groups;
        let mut cols: Vec<Vec<u32>> = vec![Vec::new(); g];
        for j in 0..a.n {
            let cj = space.of[j];
            if cj == u32::MAX {
                continue;
            }
            for &i in &a.row_idx[a.col_ptr[j]..a.col_ptr[j + 1]] {
                let ci = space.of[i];
                if ci != u32::MAX {
                    cols[ci as usize / 3].push(cj / 3);
                }
            }
        }
        let mut start = Vec::with_capacity(g + 1);
        start.push(0);
        for c in &mut cols {
            c.sort_unstable();
            c.dedup();
            start.push(start.last().unwrap() + c.len());
        }
        let mut target = vec![u32::MAX; a.nnz()];
        for j in 0..a.n {
            let cj = space.of[j];
            if cj == u32::MAX {
                continue;
            }
            let (k0, k1) = (a.col_ptr[j], a.col_ptr[j + 1]);
            for (t, &i) in target[k0..k1].iter_mut().zip(&a.row_idx[k0..k1]) {
                let ci = space.of[i];
                if ci == u32::MAX {
                    continue;
                }
                let gi = ci as usize / 3;
                let b = start[gi] + cols[gi].binary_search(&(cj / 3)).unwrap();
                *t = (9 * b + 3 * (ci as usize % 3) + cj as usize % 3) as u32;
            }
        }
        let n_blocks = *start.last().unwrap();
        let mut used = vec![false; 3 * g];
        for &c in &space.of {
            if c != u32::MAX {
                used[c as usize] = true;
            }
        }
        Self {
            space,
            symmetric,
            a_cols: cols,
            a_start: start,
            a_target: target,
            a_values: vec![0.0; 9 * n_blocks],
            matrix: CscMatrix::default(),
            pattern: Vec::new(),
            solver: None,
            used,
        }
    }

    /// Pᵀ A P of the assembled part's new values.
    pub fn fill(&mut self, a: &CscMatrix) {
        self.a_values.iter_mut().for_each(|v| *v = 0.0);
        for (&t, v) in self.a_target.iter().zip(&a.values) {
            if t != u32::MAX {
                self.a_values[t as usize] += v;
            }
        }
    }

    /// E = Pᵀ A P + Pᵀ X P with X the operator's terms (its [`Operator::galerkin`]), and its
    /// factorisation. False when the operator cannot give its part or E is singular: the
    /// solve then goes without the coarse level.
    pub fn build(&mut self, extra: Option<&dyn Operator>) -> Result<bool, LinearError> {
        let mut rows = self.assembled_rows();
        if let Some(x) = extra {
            if !x.galerkin(&self.space, &mut rows) {
                return Ok(false);
            }
        }
        let grown = self.onto_pattern(&mut rows) || self.solver.is_none();
        self.matrix = block_csc(&rows, &self.used);
        if grown {
            // Small enough for one core: the coarse solve runs once per Krylov iteration.
            let mut s: Box<dyn SystemSolver> = if self.symmetric {
                Box::new(LdltSolver::sequential())
            } else {
                Box::<LuSolver>::default()
            };
            s.analyse(&self.matrix, self.symmetric)?;
            self.solver = Some(s);
        }
        let s = self.solver.as_mut().unwrap();
        match s.factorize(&self.matrix) {
            Ok(()) => Ok(true),
            Err(LinearError::Singular { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// The assembled part's coarse rows, Pᵀ A P, as 3 × 3 blocks.
    fn assembled_rows(&self) -> Vec<BlockRow> {
        (0..self.space.groups)
            .map(|gi| {
                self.a_cols[gi]
                    .iter()
                    .enumerate()
                    .map(|(k, &gj)| {
                        let b = 9 * (self.a_start[gi] + k);
                        (gj, self.a_values[b..b + 9].try_into().unwrap())
                    })
                    .collect()
            })
            .collect()
    }

    /// Puts each row on the pattern held so far (sorted, zero blocks where it has none) and
    /// grows the pattern where a row reaches beyond it; true when it grew.
    fn onto_pattern(&mut self, rows: &mut [BlockRow]) -> bool {
        if self.pattern.len() != rows.len() {
            self.pattern = vec![Vec::new(); rows.len()];
        }
        let mut grown = false;
        for (row, pat) in rows.iter_mut().zip(self.pattern.iter_mut()) {
            row.sort_unstable_by_key(|e| e.0);
            let mut merged: BlockRow = Vec::with_capacity(pat.len().max(row.len()));
            let (mut i, mut j) = (0, 0);
            while i < row.len() || j < pat.len() {
                match (row.get(i), pat.get(j)) {
                    (Some(r), Some(&p)) if r.0 == p => {
                        merged.push(*r);
                        i += 1;
                        j += 1;
                    }
                    (Some(r), Some(&p)) if r.0 > p => {
                        merged.push((p, [0.0; 9]));
                        j += 1;
                    }
                    (None, Some(&p)) => {
                        merged.push((p, [0.0; 9]));
                        j += 1;
                    }
                    (Some(r), _) => {
                        merged.push(*r);
                        grown = true;
                        i += 1;
                    }
                    (None, None) => unreachable!(),
                }
            }
            if merged.len() != pat.len() {
                *pat = merged.iter().map(|e| e.0).collect();
            }
            *row = merged;
        }
        grown
    }

    /// y += Q r = P E⁻¹ Pᵀ r.
    pub fn correct(&mut self, r: &[f64], y: &mut [f64]) -> Result<(), LinearError> {
        let mut rc = vec![0.0; 3 * self.space.groups];
        self.space.restrict(r, &mut rc);
        self.solver
            .as_mut()
            .ok_or(LinearError::Analysis("coarse level not built".into()))?
            .solve(&mut rc)?;
        self.space.prolong_add(&rc, y);
        Ok(())
    }

    /// Coarse DOFs and stored entries of the last coarse matrix.
    pub fn size(&self) -> (usize, usize) {
        (self.matrix.n, self.matrix.nnz())
    }
}

/// The coarse matrix of block rows (each sorted by column group, the pattern structurally
/// symmetric) in compressed columns, rows sorted; a coarse DOF no free DOF belongs to (`used`
/// false: a body's prescribed component) gets a unit diagonal and nothing else — decoupled,
/// its restriction is zero.
fn block_csc(rows: &[BlockRow], used: &[bool]) -> CscMatrix {
    let n = used.len();
    let mut count = vec![0usize; n + 1];
    for (gi, row) in rows.iter().enumerate() {
        for &(gj, _) in row.iter() {
            for c in 0..3 {
                let col = 3 * gj as usize + c;
                for r in 0..3 {
                    if used[3 * gi + r] && used[col] {
                        count[col + 1] += 1;
                    }
                }
            }
        }
    }
    for (k, &u) in used.iter().enumerate() {
        if !u {
            count[k + 1] += 1;
        }
    }
    for k in 0..n {
        count[k + 1] += count[k];
    }
    let nnz = count[n];
    let mut next = count.clone();
    let mut row_idx = vec![0usize; nnz];
    let mut values = vec![0.0; nnz];
    // Rows come in ascending order when groups are visited in order and, within a group, its
    // three rows in order; a unit diagonal is placed in that order too.
    for (gi, row) in rows.iter().enumerate() {
        for r in 0..3 {
            let i = 3 * gi + r;
            if !used[i] {
                let s = next[i];
                next[i] += 1;
                row_idx[s] = i;
                values[s] = 1.0;
                continue;
            }
            for &(gj, ref b) in row.iter() {
                for c in 0..3 {
                    let col = 3 * gj as usize + c;
                    if !used[col] {
                        continue;
                    }
                    let s = next[col];
                    next[col] += 1;
                    row_idx[s] = i;
                    values[s] = b[3 * r + c];
                }
            }
        }
    }
    CscMatrix {
        n,
        col_ptr: count,
        row_idx,
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 12-DOF band with longer couplings: free DOF i belongs to coarse DOF i mod 6 (two
    /// groups), the last to none; the coarse matrix of the assembled part is Pᵀ A P computed
    /// densely, and Q r solves it.
    #[test]
    fn assembled_part_is_the_galerkin_product() {
        let n = 12;
        let mut dense = vec![vec![0.0; n]; n];
        for i in 0..n {
            dense[i][i] = 4.0 + i as f64 * 0.1;
            if i + 1 < n {
                dense[i][i + 1] = -1.0;
                dense[i + 1][i] = -1.0;
            }
            if i + 5 < n {
                dense[i][i + 5] = 0.3;
                dense[i + 5][i] = 0.3;
            }
        }
        let a = CscMatrix::from_dense(&dense);
        // Two groups of three coarse DOFs: free DOF i → coarse i % 6, the last DOF none.
        let of: Vec<u32> = (0..n)
            .map(|i| if i == n - 1 { u32::MAX } else { (i % 6) as u32 })
            .collect();
        let space = CoarseSpace {
            of: of.clone(),
            groups: 2,
            sets: vec![],
        };
        let mut level = CoarseLevel::new(space, &a, true);
        level.fill(&a);
        assert!(level.build(None).unwrap());
        let mut e = vec![vec![0.0; 6]; 6];
        for i in 0..n {
            for j in 0..n {
                if of[i] != u32::MAX && of[j] != u32::MAX {
                    e[of[i] as usize][of[j] as usize] += dense[i][j];
                }
            }
        }
        for j in 0..6 {
            for i in 0..6 {
                let got = level.matrix.slot(i, j).map(|s| level.matrix.values[s]);
                assert_eq!(got.unwrap_or(0.0), e[i][j], "E[{i}][{j}]");
            }
        }
        // Q r solves E yc = Pᵀ r and spreads it.
        let r: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut y = vec![0.0; n];
        level.correct(&r, &mut y).unwrap();
        let mut rc = vec![0.0; 6];
        level.space.restrict(&r, &mut rc);
        let yc: Vec<f64> = (0..6).map(|c| y[c]).collect();
        for i in 0..6 {
            let ey: f64 = (0..6).map(|j| e[i][j] * yc[j]).sum();
            assert!((ey - rc[i]).abs() < 1e-12, "{ey} vs {}", rc[i]);
        }
        assert_eq!(y[n - 1], 0.0);
    }

    /// Contact-like springs between "filaments" as an operator: the couplings C (the springs'
    /// diagonal halves are in the assembled part), with its Galerkin product formed densely.
    struct Springs(Vec<Vec<f64>>);
    impl Operator for Springs {
        fn apply(&self, x: &[f64], y: &mut [f64]) {
            for (yi, row) in y.iter_mut().zip(&self.0) {
                *yi = row.iter().zip(x).map(|(c, x)| c * x).sum();
            }
        }
        fn galerkin(&self, space: &CoarseSpace, rows: &mut [BlockRow]) -> bool {
            for (i, row) in self.0.iter().enumerate() {
                for (j, &c) in row.iter().enumerate() {
                    let (ci, cj) = (space.of[i], space.of[j]);
                    if c != 0.0 && ci != u32::MAX && cj != u32::MAX {
                        let r = &mut rows[ci as usize / 3];
                        add_block(r, cj / 3, ci as usize % 3, cj as usize % 3, c);
                    }
                }
            }
            true
        }
    }

    /// Four soft "filaments" of two 3-DOF nodes each, in two "yarns", pressed together by
    /// stiff springs — the modes in which touching filaments move together are soft in K and
    /// stiff to the filament-wise preconditioner. Every correction solves (A + C) x = b; the
    /// deflated one with fewer iterations than none, and with the complete coarse space it
    /// starts at the solution.
    #[test]
    fn the_coarse_level_solves_the_system_and_deflates_the_group_modes() {
        use crate::linear::{Krylov, LinearSolver};
        let (nf, n) = (4, 24);
        let mut a = vec![vec![0.0; n]; n];
        let mut c = vec![vec![0.0; n]; n];
        for f in 0..nf {
            for i in 0..6 {
                let d = 6 * f + i;
                a[d][d] += 0.02 + 0.001 * d as f64;
                if i + 3 < 6 {
                    // The two nodes' like components, tied softly.
                    a[d][d] += 0.01;
                    a[d + 3][d + 3] += 0.01;
                    a[d][d + 3] -= 0.01;
                    a[d + 3][d] -= 0.01;
                }
            }
        }
        let mut spring = |i: usize, j: usize, k: f64| {
            a[i][i] += k;
            a[j][j] += k;
            c[i][j] -= k;
            c[j][i] -= k;
        };
        for d in 0..6 {
            spring(d, 6 + d, 50.0); // filaments 0 and 1: one yarn
            spring(12 + d, 18 + d, 40.0); // filaments 2 and 3: another
        }
        spring(2, 14, 30.0); // the yarns pressed together at one node
        spring(5, 17, 20.0);
        let am = CscMatrix::from_dense(&a);
        let op = Springs(c.clone());
        let b: Vec<f64> = (0..n).map(|i| ((i * 7) % 5) as f64 - 2.0).collect();
        let mut k = a.clone();
        for i in 0..n {
            for j in 0..n {
                k[i][j] += c[i][j];
            }
        }
        let reference = crate::linear::tests::dense_solve(&CscMatrix::from_dense(&k), &b);
        // Yarn × station: node m of both filaments of a yarn, translations.
        let yarns: Vec<u32> = (0..n)
            .map(|d| {
                let (f, i) = (d / 6, d % 6);
                (3 * (2 * (f as u32 / 2) + i as u32 / 3)) + i as u32 % 3
            })
            .collect();
        let complete: Vec<u32> = (0..n as u32).collect();
        let mut solve = |coarse: CoarseCorrection, of: &[u32]| -> (Vec<f64>, usize) {
            let mut s = Krylov {
                coarse,
                ..Krylov::default()
            }
            .instantiate();
            s.set_coarse(CoarseSpace {
                of: of.to_vec(),
                groups: of.len().div_ceil(3),
                sets: vec![],
            });
            s.analyse(&am, true).unwrap();
            s.factorize(&am).unwrap();
            let mut x = b.clone();
            let rep = s.solve_with(Some(&op), &mut x, 1e-10).unwrap();
            (x, rep.iterations)
        };
        let mut its = Vec::new();
        for mode in [
            CoarseCorrection::Off,
            CoarseCorrection::Additive,
            CoarseCorrection::Deflated,
        ] {
            let (x, it) = solve(mode, &yarns);
            for (u, v) in x.iter().zip(&reference) {
                assert!(
                    (u - v).abs() < 1e-7 * (1.0 + v.abs()),
                    "{mode:?}: {u} vs {v}"
                );
            }
            its.push(it);
        }
        assert!(
            its[2] < its[0],
            "deflated {} against {} iterations",
            its[2],
            its[0]
        );
        let (x, it) = solve(CoarseCorrection::Deflated, &complete);
        assert_eq!(it, 0);
        for (u, v) in x.iter().zip(&reference) {
            assert!((u - v).abs() < 1e-9 * (1.0 + v.abs()), "{u} vs {v}");
        }
    }
}

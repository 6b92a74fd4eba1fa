//! The Krylov solver's preconditioner by blocks: the assembled part's DOFs split into the
//! filaments' interiors — independent of one another — and the interface, the DOFs the
//! conditions couple across filaments (a filament's ends tied to rigid bodies, to other
//! filaments' ends) and the rigid bodies' own. With A_kk a filament's interior block, A_kI,
//! A_Ik its couplings to the interface and A_II the interface's own,
//!
//!   S = A_II − Σ_k A_Ik A_kk⁻¹ A_kI,
//!
//! and A x = b is solved exactly: y_k = A_kk⁻¹ b_k (every filament at once), S x_I = b_I −
//! Σ_k A_Ik y_k, x_k = y_k − W_k x_I (every filament at once), W_k = A_kk⁻¹ A_kI kept dense
//! from the factorisation (a filament touches a few interface DOFs: its ends'). The same solution as
//! one factorisation of A (to round-off), but the filaments' factorisations and solves run in
//! parallel, where one sparse factorisation of the bands solves sequentially
//! (docs/PERFORMANCE.md, "Tiers"). Each filament adds to S a dense block on the few interface
//! DOFs it touches (its ends'), so S stays sparse however many filaments there are.

use super::ldlt::LdltSolver;
use super::lu::LuSolver;
use super::{CscMatrix, LinearError, LinearStats, SystemSolver};
use rayon::prelude::*;
use std::ops::Range;

/// One filament's interior: its DOFs, its block of A, its couplings to the interface and
/// the factorisation of its block.
struct Part {
    /// Global indices of the interior DOFs (ascending).
    interior: Vec<usize>,
    /// A_kk (local indices), and for each of its entries the index in A's values.
    block: CscMatrix,
    from: Vec<usize>,
    /// A_kI: (local row, position in `touched`, index in A's values).
    right: Vec<(usize, usize, usize)>,
    /// A_Ik: (position in `touched`, local column, index in A's values).
    left: Vec<(usize, usize, usize)>,
    /// The values of `right` and `left` at the last factorisation.
    right_v: Vec<f64>,
    left_v: Vec<f64>,
    /// The interface indices the block couples to (ascending).
    touched: Vec<usize>,
    /// Where its dense |touched|² contribution goes in S's values (row-major over `touched`
    /// × `touched`: entry (r, c) at r·|touched| + c).
    slots: Vec<usize>,
    solver: Box<dyn SystemSolver>,
    /// W = A_kk⁻¹ A_kI, dense, column-major (|interior| × |touched|): the interior's answer
    /// to each interface DOF it touches, kept from the factorisation.
    w: Vec<f64>,
    /// A solve's working vectors: the interior's values, A_Ik y.
    y: Vec<f64>,
    t: Vec<f64>,
}

/// Not a DOF's position (in the interface, or in a block's interior).
const NONE: usize = usize::MAX;

impl Part {
    /// The interior of block `r` (its DOFs off the interface), its pattern, its couplings to
    /// the interface and the symbolic analysis of its block; None if it has no interior.
    fn analyse(
        a: &CscMatrix,
        r: &Range<usize>,
        interface: &[usize],
        iface_of: &[usize],
        symmetric: bool,
    ) -> Result<Option<Part>, LinearError> {
        let interior: Vec<usize> = r.clone().filter(|&i| iface_of[i] == NONE).collect();
        if interior.is_empty() {
            return Ok(None);
        }
        let mut local = vec![NONE; r.len()];
        for (l, &i) in interior.iter().enumerate() {
            local[i - r.start] = l;
        }
        let loc = |i: usize| {
            if r.contains(&i) {
                local[i - r.start]
            } else {
                NONE
            }
        };
        let (mut col_ptr, mut row_idx, mut from) = (vec![0], Vec::new(), Vec::new());
        let (mut right, mut left, mut touched) = (Vec::new(), Vec::new(), Vec::new());
        // Columns of the interior: A_kk and A_Ik.
        for (lj, &j) in interior.iter().enumerate() {
            for k in a.col_ptr[j]..a.col_ptr[j + 1] {
                let i = a.row_idx[k];
                match (loc(i), iface_of[i]) {
                    (li, _) if li != NONE => {
                        row_idx.push(li);
                        from.push(k);
                    }
                    (_, p) if p != NONE => {
                        left.push((p, lj, k));
                        touched.push(p);
                    }
                    _ => unreachable!("an interior DOF coupled outside its block"),
                }
            }
            col_ptr.push(row_idx.len());
        }
        // Columns of the interface: A_kI.
        for (p, &j) in interface.iter().enumerate() {
            for k in a.col_ptr[j]..a.col_ptr[j + 1] {
                let li = loc(a.row_idx[k]);
                if li != NONE {
                    right.push((li, p, k));
                    touched.push(p);
                }
            }
        }
        touched.sort_unstable();
        touched.dedup();
        let at = |p: usize| touched.binary_search(&p).unwrap();
        let right: Vec<_> = right.into_iter().map(|(l, p, k)| (l, at(p), k)).collect();
        let left: Vec<_> = left.into_iter().map(|(p, l, k)| (at(p), l, k)).collect();
        let values = vec![0.0; row_idx.len()];
        let block = CscMatrix {
            n: interior.len(),
            col_ptr,
            row_idx,
            values,
        };
        let mut s = solver(symmetric, true);
        s.analyse(&block, symmetric)?;
        Ok(Some(Part {
            interior,
            block,
            from,
            right_v: vec![0.0; right.len()],
            left_v: vec![0.0; left.len()],
            right,
            left,
            touched,
            slots: Vec::new(),
            solver: s,
            w: Vec::new(),
            y: Vec::new(),
            t: Vec::new(),
        }))
    }
}

/// The interface — the DOFs in no block, or coupled to a DOF of another block or of none — and
/// each DOF's position in it ([`NONE`] for the blocks' interiors).
fn interface(a: &CscMatrix, blocks: &[Range<usize>]) -> (Vec<usize>, Vec<usize>) {
    let n = a.n;
    let mut block_of = vec![NONE; n];
    for (k, r) in blocks.iter().enumerate() {
        block_of[r.clone()].fill(k);
    }
    let mut is_iface: Vec<bool> = block_of.iter().map(|&b| b == NONE).collect();
    for j in 0..n {
        for &i in &a.row_idx[a.col_ptr[j]..a.col_ptr[j + 1]] {
            if block_of[i] != block_of[j] {
                is_iface[i] = true;
                is_iface[j] = true;
            }
        }
    }
    let interface: Vec<usize> = (0..n).filter(|&i| is_iface[i]).collect();
    let mut iface_of = vec![NONE; n];
    for (p, &i) in interface.iter().enumerate() {
        iface_of[i] = p;
    }
    (interface, iface_of)
}

/// S's pattern — A_II and every part's touched × touched — with A_II's entries' slots in it
/// (index in A's values, in S's), and each part's slots.
fn schur_pattern(
    a: &CscMatrix,
    interface: &[usize],
    iface_of: &[usize],
    parts: &mut [Part],
) -> (CscMatrix, Vec<(usize, usize)>) {
    let ni = interface.len();
    let mut cols: Vec<Vec<usize>> = vec![Vec::new(); ni];
    for (pj, &j) in interface.iter().enumerate() {
        for &i in &a.row_idx[a.col_ptr[j]..a.col_ptr[j + 1]] {
            if iface_of[i] != NONE {
                cols[pj].push(iface_of[i]);
            }
        }
    }
    for part in parts.iter() {
        for &c in &part.touched {
            cols[c].extend_from_slice(&part.touched);
        }
    }
    let mut s = CscMatrix {
        n: ni,
        col_ptr: vec![0],
        row_idx: Vec::new(),
        values: Vec::new(),
    };
    for c in &mut cols {
        c.sort_unstable();
        c.dedup();
        s.row_idx.extend_from_slice(c);
        s.col_ptr.push(s.row_idx.len());
    }
    s.values = vec![0.0; s.row_idx.len()];
    let mut a_ii = Vec::new();
    for (pj, &j) in interface.iter().enumerate() {
        for k in a.col_ptr[j]..a.col_ptr[j + 1] {
            let pi = iface_of[a.row_idx[k]];
            if pi != NONE {
                a_ii.push((k, s.slot(pi, pj).expect("in S's pattern")));
            }
        }
    }
    for part in parts.iter_mut() {
        let t = &part.touched;
        part.slots = t
            .iter()
            .flat_map(|&r| t.iter().map(move |&c| (r, c)))
            .map(|(r, c)| s.slot(r, c).expect("in S's pattern"))
            .collect();
    }
    (s, a_ii)
}

/// Exact block elimination of the filaments' interiors (module docs).
pub(crate) struct BlockSchur {
    blocks: Vec<Range<usize>>,
    symmetric: bool,
    /// Global indices of the interface DOFs (ascending).
    interface: Vec<usize>,
    parts: Vec<Part>,
    /// S's pattern and values; A_II's entries as (index in A's values, index in S's values).
    s: CscMatrix,
    a_ii: Vec<(usize, usize)>,
    s_solver: Box<dyn SystemSolver>,
    stats: LinearStats,
}

/// A filament block's solver (`block`: sequential, natural order) or the Schur complement's.
fn solver(symmetric: bool, block: bool) -> Box<dyn SystemSolver> {
    match (symmetric, block) {
        (true, true) => Box::new(LdltSolver::sequential()),
        (true, false) => Box::<LdltSolver>::default(),
        (false, _) => Box::<LuSolver>::default(),
    }
}

impl BlockSchur {
    /// For the blocks `blocks` (ranges of DOFs, disjoint); DOFs in none are interface.
    pub(crate) fn new(blocks: Vec<Range<usize>>) -> Self {
        Self {
            blocks,
            symmetric: true,
            interface: Vec::new(),
            parts: Vec::new(),
            s: CscMatrix {
                n: 0,
                col_ptr: vec![0],
                row_idx: Vec::new(),
                values: Vec::new(),
            },
            a_ii: Vec::new(),
            s_solver: solver(true, false),
            stats: LinearStats::default(),
        }
    }
}

impl SystemSolver for BlockSchur {
    fn analyse(&mut self, a: &CscMatrix, symmetric: bool) -> Result<(), LinearError> {
        let (interface, iface_of) = interface(a, &self.blocks);
        let mut parts = Vec::with_capacity(self.blocks.len());
        for r in &self.blocks {
            if let Some(part) = Part::analyse(a, r, &interface, &iface_of, symmetric)? {
                parts.push(part);
            }
        }
        let (s, a_ii) = schur_pattern(a, &interface, &iface_of, &mut parts);
        let ni = interface.len();
        let mut s_solver = solver(symmetric, false);
        if ni > 0 {
            s_solver.analyse(&s, symmetric)?;
        }
        self.symmetric = symmetric;
        self.interface = interface;
        self.parts = parts;
        self.s = s;
        self.a_ii = a_ii;
        self.s_solver = s_solver;
        self.stats.analyses += 1;
        self.stats.method = format!(
            "{} filament blocks in parallel and their Schur complement on {} interface DOFs ({})",
            self.parts.len(),
            ni,
            if symmetric {
                "sparse LDLT, faer"
            } else {
                "sparse LU, faer"
            }
        );
        Ok(())
    }

    fn factorize(&mut self, a: &CscMatrix) -> Result<(), LinearError> {
        // Each filament: its block factorised, and −A_Ik A_kk⁻¹ A_kI, dense on its touched
        // interface DOFs.
        let contributions: Vec<Vec<f64>> = self
            .parts
            .par_iter_mut()
            .map(|p| {
                for (v, &k) in p.block.values.iter_mut().zip(&p.from) {
                    *v = a.values[k];
                }
                p.solver.factorize(&p.block)?;
                for (v, &(_, _, k)) in p.right_v.iter_mut().zip(&p.right) {
                    *v = a.values[k];
                }
                for (v, &(_, _, k)) in p.left_v.iter_mut().zip(&p.left) {
                    *v = a.values[k];
                }
                let (m, ni) = (p.touched.len(), p.interior.len());
                let mut out = vec![0.0; m * m];
                // One solve per touched interface column (the entries of A_kI by column).
                p.w.clear();
                p.w.resize(ni * m, 0.0);
                for (&(l, c, _), &v) in p.right.iter().zip(&p.right_v) {
                    p.w[c * ni + l] = v;
                }
                for c in 0..m {
                    let w = &mut p.w[c * ni..(c + 1) * ni];
                    if w.iter().all(|v| *v == 0.0) {
                        continue;
                    }
                    p.solver.solve(w)?;
                    for (&(r, l, _), &v) in p.left.iter().zip(&p.left_v) {
                        out[r * m + c] -= v * w[l];
                    }
                }
                Ok(out)
            })
            .collect::<Result<_, LinearError>>()?;
        self.s.values.iter_mut().for_each(|v| *v = 0.0);
        for &(k, slot) in &self.a_ii {
            self.s.values[slot] += a.values[k];
        }
        for (p, c) in self.parts.iter().zip(&contributions) {
            for (&slot, v) in p.slots.iter().zip(c) {
                self.s.values[slot] += v;
            }
        }
        if self.s.n > 0 {
            self.s_solver.factorize(&self.s)?;
        }
        self.stats.factorizations += 1;
        Ok(())
    }

    fn solve(&mut self, b: &mut [f64]) -> Result<(), LinearError> {
        // y_k = A_kk⁻¹ b_k and A_Ik y_k, every filament at once.
        let bb = &*b;
        self.parts
            .par_iter_mut()
            .try_for_each(|p| -> Result<(), LinearError> {
                p.y.clear();
                p.y.extend(p.interior.iter().map(|&i| bb[i]));
                p.solver.solve(&mut p.y)?;
                p.t.clear();
                p.t.resize(p.touched.len(), 0.0);
                for (&(r, l, _), &v) in p.left.iter().zip(&p.left_v) {
                    p.t[r] += v * p.y[l];
                }
                Ok(())
            })?;
        // S x_I = b_I − Σ_k A_Ik y_k, summed in the parts' order.
        let mut x_i: Vec<f64> = self.interface.iter().map(|&i| b[i]).collect();
        for p in &self.parts {
            for (&c, v) in p.touched.iter().zip(&p.t) {
                x_i[c] -= v;
            }
        }
        if !x_i.is_empty() {
            self.s_solver.solve(&mut x_i)?;
        }
        // x_k = A_kk⁻¹ (b_k − A_kI x_I) = y_k − W x_I, every filament at once.
        let xi = &x_i;
        self.parts.par_iter_mut().for_each(|p| {
            let ni = p.interior.len();
            for (c, &g) in p.touched.iter().enumerate() {
                let v = xi[g];
                if v != 0.0 {
                    p.y.iter_mut()
                        .zip(&p.w[c * ni..(c + 1) * ni])
                        .for_each(|(y, w)| *y -= w * v);
                }
            }
        });
        for p in &self.parts {
            for (&i, &v) in p.interior.iter().zip(&p.y) {
                b[i] = v;
            }
        }
        for (&i, &v) in self.interface.iter().zip(&x_i) {
            b[i] = v;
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

    /// A symmetric positive definite matrix of `blocks` tridiagonal blocks of `size`, the
    /// first and last DOF of each block tied to `hubs` extra DOFs (conditions' rigid bodies)
    /// and the last of each block to the first of the next (a periodic tie).
    fn fabric(blocks: usize, size: usize, hubs: usize) -> (CscMatrix, Vec<Range<usize>>) {
        let n = blocks * size + hubs;
        let mut dense = vec![vec![0.0; n]; n];
        let mut add = |i: usize, j: usize, v: f64| {
            dense[i][j] += v;
            if i != j {
                dense[j][i] += v;
            }
        };
        for b in 0..blocks {
            for k in 0..size {
                let i = b * size + k;
                add(i, i, 4.0 + 0.1 * ((i * 7) % 5) as f64);
                if k + 1 < size {
                    add(i, i + 1, -1.0 - 0.01 * (i % 3) as f64);
                }
            }
            let (first, last) = (b * size, b * size + size - 1);
            let h = blocks * size + b % hubs;
            add(first, h, -0.5);
            add(last, h, -0.3);
            add(h, h, 2.0);
            if b + 1 < blocks {
                add(last, last + 1, -0.2);
            }
        }
        let a = CscMatrix::from_dense(&dense);
        let ranges = (0..blocks).map(|b| b * size..(b + 1) * size).collect();
        (a, ranges)
    }

    /// The block elimination solves A x = b exactly: A x reproduces b to round-off, for the
    /// symmetric (LDLᵀ) and the general (LU) path, and the same digits on 1 and 2 threads.
    #[test]
    fn block_elimination_solves_the_whole_system() {
        let (a, ranges) = fabric(6, 9, 2);
        let b: Vec<f64> = (0..a.n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        for symmetric in [true, false] {
            let mut s = BlockSchur::new(ranges.clone());
            s.analyse(&a, symmetric).unwrap();
            s.factorize(&a).unwrap();
            let mut x = b.clone();
            s.solve(&mut x).unwrap();
            let mut ax = vec![0.0; a.n];
            a.mul_vec(&x, &mut ax);
            let err = ax
                .iter()
                .zip(&b)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-12, "symmetric {symmetric}: |Ax − b| = {err:e}");
            assert_eq!(s.parts.len(), 6);
            // The interface: the blocks' ends and the hubs.
            assert_eq!(s.interface.len(), 6 * 2 + 2, "{:?}", s.interface);
            let mut again = b.clone();
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            pool.install(|| {
                let mut s1 = BlockSchur::new(ranges.clone());
                s1.analyse(&a, symmetric).unwrap();
                s1.factorize(&a).unwrap();
                s1.solve(&mut again).unwrap();
            });
            assert_eq!(again, x, "one thread against the pool's");
        }
    }
}

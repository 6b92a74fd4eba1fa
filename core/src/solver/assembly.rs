//! Assembly of the global residual and tangent, in parallel and deterministic.
//!
//! Free DOFs are numbered in the model's order (filament by filament), so the columns of one
//! filament's free DOFs are one contiguous range of the CSC matrix and one contiguous range of
//! its values: filaments are assembled in parallel on disjoint slices, each sequentially in
//! element order. The result is bit-identical for any number of threads.

use crate::bc::TangentSink;
use crate::beam::ElementOutput;
use crate::contact::element::{SideNormalTangent, SIDE_VECTORS};
use crate::contact::ContactEngine;
use crate::linear::{find_row, CscMatrix};
use crate::model::Model;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Splits `data` into the disjoint slices of increasing `ranges` (an empty range gives an empty
/// slice wherever it points), each with its start: what lets filaments be assembled in
/// parallel.
pub fn split_ranges<'a>(
    data: &'a mut [f64],
    ranges: impl IntoIterator<Item = std::ops::Range<usize>>,
) -> Vec<(usize, &'a mut [f64])> {
    let mut out = Vec::new();
    let mut rest: &mut [f64] = data;
    let mut offset = 0;
    for range in ranges {
        if range.is_empty() {
            out.push((range.start, &mut [][..]));
            continue;
        }
        let (_, tail) = std::mem::take(&mut rest).split_at_mut(range.start - offset);
        let (mine, tail) = tail.split_at_mut(range.len());
        out.push((range.start, mine));
        rest = tail;
        offset = range.end;
    }
    out
}

/// Which DOFs are prescribed, and the numbering of the free ones.
#[derive(Debug, Clone)]
pub struct DofMap {
    /// Free index of each global DOF, `usize::MAX` when prescribed.
    pub free_of: Vec<usize>,
    /// Global DOF of each free index.
    pub free: Vec<usize>,
}

impl DofMap {
    pub fn new(n_dofs: usize, prescribed: &[usize]) -> Self {
        let mut is_fixed = vec![false; n_dofs];
        for &d in prescribed {
            is_fixed[d] = true;
        }
        let mut free_of = vec![usize::MAX; n_dofs];
        let mut free = Vec::with_capacity(n_dofs);
        for d in 0..n_dofs {
            if !is_fixed[d] {
                free_of[d] = free.len();
                free.push(d);
            }
        }
        Self { free_of, free }
    }
    pub fn n_free(&self) -> usize {
        self.free.len()
    }

    /// The free indices of each filament: one contiguous range each, in order (empty, at the
    /// running position, for a filament without free DOFs).
    pub fn filament_ranges(&self, model: &Model) -> Vec<std::ops::Range<usize>> {
        let p = model.layout.per_node;
        let mut at = 0;
        model
            .filaments
            .iter()
            .map(|fil| {
                let dofs = fil.first_node * p..(fil.first_node + fil.n_nodes) * p;
                let mut free = self.free_of[dofs]
                    .iter()
                    .copied()
                    .filter(|&i| i != usize::MAX);
                let r = match (free.next(), free.last()) {
                    (Some(a), Some(b)) => a..b + 1,
                    (Some(a), None) => a..a + 1,
                    _ => at..at,
                };
                at = r.end;
                r
            })
            .collect()
    }
}

impl DofMap {
    /// The coarse space of the Krylov solver's coarse level (docs/solver.md, "The coarse
    /// level"): the centroids of every macro-filament of a yarn at one station (node i of a
    /// filament of n nodes at station round(i (m − 1)/(n − 1)), m the yarn's most nodes) move
    /// together, three coarse DOFs per yarn and station; a filament outside any yarn is its own
    /// set; each rigid body's position and directions are coarse DOFs of their own. Directors
    /// and other DOFs have none.
    pub fn coarse_space(&self, model: &Model) -> crate::linear::CoarseSpace {
        use crate::model::DofKind;
        let p = model.layout.per_node;
        let mut of = vec![u32::MAX; self.n_free()];
        let mut sets: Vec<(Vec<usize>, std::ops::Range<u32>)> = Vec::new();
        let mut groups = 0u32;
        // Yarns and lone filaments, in the order of their first filament.
        let mut yarns: Vec<(Option<usize>, Vec<usize>)> = Vec::new();
        for (f, fil) in model.filaments.iter().enumerate() {
            match fil
                .yarn
                .and_then(|y| yarns.iter().position(|e| e.0 == Some(y)))
            {
                Some(k) => yarns[k].1.push(f),
                None => yarns.push((fil.yarn, vec![f])),
            }
        }
        for (_, fils) in yarns {
            let m = fils
                .iter()
                .map(|&f| model.filaments[f].n_nodes)
                .max()
                .unwrap_or(0);
            if m == 0 {
                continue;
            }
            let first = groups;
            for &f in &fils {
                let fil = &model.filaments[f];
                for i in 0..fil.n_nodes {
                    let station = if fil.n_nodes == m || fil.n_nodes < 2 {
                        i
                    } else {
                        ((i * (m - 1)) as f64 / (fil.n_nodes - 1) as f64).round() as usize
                    };
                    let node = fil.first_node + i;
                    for k in 0..p {
                        if let DofKind::Position(c) = model.layout.kind(k) {
                            let fi = self.free_of[node * p + k];
                            if fi != usize::MAX {
                                of[fi] = 3 * (first + station as u32) + c as u32;
                            }
                        }
                    }
                }
            }
            groups += m as u32;
            sets.push((fils, first..groups));
        }
        for body in &model.bodies {
            let mut used = false;
            for k in 0..p {
                let g = match model.layout.kind(k) {
                    DofKind::Position(c) => Some((0, c)),
                    DofKind::Director(i, c) if i < 2 => Some((1 + i as u32, c)),
                    _ => None,
                };
                if let Some((o, c)) = g {
                    let fi = self.free_of[body.node * p + k];
                    if fi != usize::MAX {
                        of[fi] = 3 * (groups + o) + c as u32;
                        used = true;
                    }
                }
            }
            if used {
                groups += 3;
            }
        }
        crate::linear::CoarseSpace {
            of,
            groups: groups as usize,
            sets,
        }
    }
}

/// The tangent's pattern and values over the free DOFs, with what assembly needs to scatter.
pub struct System {
    pub dofs: DofMap,
    pub k: CscMatrix,
    per_node: usize,
    /// Values range of each filament's columns.
    value_ranges: Vec<std::ops::Range<usize>>,
    /// First free index of each node (or `usize::MAX` if the node has none).
    node_first_free: Vec<usize>,
}

impl System {
    /// Builds the pattern from the elements' node couplings plus `extra` node pairs.
    pub fn new(model: &Model, dofs: DofMap, extra: &[[usize; 2]]) -> Self {
        let p = model.layout.per_node;
        let n_nodes = model.n_nodes();
        let mut adj: Vec<Vec<usize>> = (0..n_nodes).map(|n| vec![n]).collect();
        for (f, fil) in model.filaments.iter().enumerate() {
            let set = &model.elements[f];
            for e in 0..set.len() {
                let nodes = set.nodes(e);
                for &a in nodes {
                    for &b in nodes {
                        adj[fil.first_node + a].push(fil.first_node + b);
                    }
                }
            }
        }
        for &[a, b] in extra {
            adj[a].push(b);
            adj[b].push(a);
        }
        adj.par_iter_mut().for_each(|v| {
            v.sort_unstable();
            v.dedup();
        });
        let node_first_free: Vec<usize> = (0..n_nodes)
            .map(|n| {
                (0..p)
                    .map(|k| dofs.free_of[n * p + k])
                    .find(|&i| i != usize::MAX)
                    .unwrap_or(usize::MAX)
            })
            .collect();
        let nf = dofs.n_free();
        let mut col_ptr = Vec::with_capacity(nf + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::new();
        for &g in &dofs.free {
            let node = g / p;
            for &a in &adj[node] {
                for k in 0..p {
                    let i = dofs.free_of[a * p + k];
                    if i != usize::MAX {
                        row_idx.push(i);
                    }
                }
            }
            col_ptr.push(row_idx.len());
        }
        let value_ranges = model
            .filaments
            .iter()
            .map(|fil| {
                let first = fil.first_node * p;
                let last = (fil.first_node + fil.n_nodes) * p;
                let c0 = dofs.free_of[first..last]
                    .iter()
                    .copied()
                    .find(|&i| i != usize::MAX);
                let c1 = dofs.free_of[first..last]
                    .iter()
                    .rev()
                    .copied()
                    .find(|&i| i != usize::MAX);
                match (c0, c1) {
                    (Some(a), Some(b)) => col_ptr[a]..col_ptr[b + 1],
                    _ => 0..0,
                }
            })
            .collect();
        let nnz = row_idx.len();
        let k = CscMatrix {
            n: nf,
            col_ptr,
            row_idx,
            values: vec![0.0; nnz],
        };
        Self {
            dofs,
            k,
            per_node: p,
            value_ranges,
            node_first_free,
        }
    }

    /// Internal forces (all DOFs) and strain energy at `q`; fills the tangent when asked.
    /// Returns the energy.
    pub fn assemble(
        &mut self,
        model: &Model,
        q: &[f64],
        r_int: &mut [f64],
        want_tangent: bool,
    ) -> f64 {
        let p = self.per_node;
        r_int.iter_mut().for_each(|v| *v = 0.0);
        if want_tangent {
            self.k.values.iter_mut().for_each(|v| *v = 0.0);
        }
        // Split the residual and the tangent values into per-filament disjoint slices.
        let r_chunks: Vec<&mut [f64]> = split_ranges(
            r_int,
            (0..model.filaments.len()).map(|f| model.dof_range(f)),
        )
        .into_iter()
        .map(|c| c.1)
        .collect();
        let crate::linear::CscMatrix {
            col_ptr,
            row_idx,
            values,
            ..
        } = &mut self.k;
        let (col_ptr, row_idx) = (&*col_ptr, &*row_idx);
        let v_chunks = split_ranges(values, self.value_ranges.iter().cloned());
        let slot = |i: usize, j: usize| find_row(row_idx, col_ptr[j], col_ptr[j + 1], i);
        let dofs = &self.dofs;
        let nff = &self.node_first_free;
        let energies: Vec<f64> = r_chunks
            .into_par_iter()
            .zip(v_chunks.into_par_iter())
            .enumerate()
            .map(|(f, (r, (vbase, vals)))| {
                let fil = &model.filaments[f];
                let set = &model.elements[f];
                let npe = set.nodes_per_element();
                let ne = npe * p;
                let mut out = ElementOutput::new(ne, want_tangent);
                let mut qe = vec![0.0; ne];
                let mut energy = 0.0;
                let dof0 = fil.first_node * p;
                for e in 0..set.len() {
                    let nodes = set.nodes(e);
                    for (a, &n) in nodes.iter().enumerate() {
                        let g = dof0 + n * p;
                        qe[a * p..(a + 1) * p].copy_from_slice(&q[g..g + p]);
                    }
                    out.clear();
                    set.evaluate(e, &qe, &mut out);
                    energy += out.energy;
                    for (a, &n) in nodes.iter().enumerate() {
                        for kk in 0..p {
                            r[n * p + kk] += out.force[a * p + kk];
                        }
                    }
                    if !want_tangent {
                        continue;
                    }
                    for (b, &nb) in nodes.iter().enumerate() {
                        for kb in 0..p {
                            let col = dofs.free_of[dof0 + nb * p + kb];
                            if col == usize::MAX {
                                continue;
                            }
                            for (a, &na) in nodes.iter().enumerate() {
                                let ga = fil.first_node + na;
                                let first = nff[ga];
                                if first == usize::MAX {
                                    continue;
                                }
                                let start = slot(first, col).expect("node block in pattern");
                                for ka in 0..p {
                                    let row = dofs.free_of[ga * p + ka];
                                    if row == usize::MAX {
                                        continue;
                                    }
                                    let s = start + (row - first) - vbase;
                                    vals[s] += out.tangent[(b * p + kb) * ne + a * p + ka];
                                }
                            }
                        }
                    }
                }
                energy
            })
            .collect();
        energies.iter().sum()
    }

    /// Adds contributions that lie within single filaments — forces on a filament's DOFs, and
    /// tangent entries between its own DOFs — in parallel over filaments: `each(f, slice)` is
    /// called once per filament with a [`FilamentSlice`] that writes only that filament's part
    /// of `r` (global DOFs) and of the tangent's columns. Each filament adds in its own order,
    /// so the result is the same on any number of threads.
    pub fn add_per_filament(
        &mut self,
        model: &Model,
        r: &mut [f64],
        each: impl Fn(usize, &mut FilamentSlice) + Sync,
    ) {
        let r_chunks = split_ranges(r, (0..model.filaments.len()).map(|f| model.dof_range(f)));
        let crate::linear::CscMatrix {
            col_ptr,
            row_idx,
            values,
            ..
        } = &mut self.k;
        let (col_ptr, row_idx) = (&*col_ptr, &*row_idx);
        let v_chunks = split_ranges(values, self.value_ranges.iter().cloned());
        let free_of = &self.dofs.free_of[..];
        let (per_node, node_first_free) = (self.per_node, &self.node_first_free[..]);
        r_chunks
            .into_par_iter()
            .zip(v_chunks.into_par_iter())
            .enumerate()
            .for_each(|(f, ((r0, r), (v0, values)))| {
                let mut slice = FilamentSlice {
                    r,
                    r0,
                    values,
                    v0,
                    col_ptr,
                    row_idx,
                    free_of,
                    per_node,
                    node_first_free,
                };
                each(f, &mut slice);
            });
    }

    /// Contact evaluated at `q` in parallel, its forces added to `r` and (`tangent`) its
    /// within-particle blocks to the tangent, filament by filament; the blocks between
    /// filaments stay with the engine's operator.
    pub fn add_contact_within(
        &mut self,
        model: &Model,
        contact: &mut ContactEngine,
        q: &[f64],
        r: &mut [f64],
        tangent: bool,
    ) {
        contact.evaluate_all(q);
        let contact = &*contact;
        self.add_per_filament(model, r, |f, slice| {
            let fil = &model.filaments[f];
            PAIR_SUMS.with_borrow_mut(|sums| {
                sums.start(fil.first_node, fil.n_nodes, slice.per_node);
                for (el, side) in contact.on_filament(f) {
                    el.add_force(Some(side), |d, v| slice.add_force(d, &v));
                    if !tangent {
                        continue;
                    }
                    let lo = el.side_first_dof(side).map(|d| d / slice.per_node);
                    let added = el
                        .side_normal_tangent(side)
                        .is_some_and(|t| sums.add_normal(lo, &t, &el.normal));
                    if !added {
                        el.for_side_tangent(side, &mut |di, dj, m| sums.add(lo, di, dj, m, slice));
                    }
                }
                sums.flush(slice);
            });
        });
    }

    /// Whether every node pair is already coupled in the pattern.
    pub fn contains(&self, pairs: &[[usize; 2]]) -> bool {
        pairs.iter().all(|&[a, b]| {
            let (fa, fb) = (self.node_first_free[a], self.node_first_free[b]);
            fa == usize::MAX || fb == usize::MAX || self.k.slot(fa, fb).is_some()
        })
    }

    /// A sink adding entries by global DOF (for load stiffness).
    pub fn sink(&mut self) -> impl TangentSink + '_ {
        GlobalSink {
            k: &mut self.k,
            dofs: &self.dofs,
        }
    }
}

thread_local! {
    static PAIR_SUMS: std::cell::RefCell<PairSums> = Default::default();
}

/// A filament's contact blocks summed by beam element before they are added to the tangent
/// (`System::add_contact_within`). A section's particle moves the nodes n and n + 1 of its
/// beam element, and at the superimposed start of the paper's cell some 60 particles share a
/// beam element (5 after the separation): their 3 × 3 blocks — 52 per particle, each a search
/// of three columns and a read-modify-write of its entries — are summed into one dense
/// (2p × 2p) block per beam element, which is added like a beam element's, one search per
/// column and node. A block outside its particle's node pair (a sliding element's, a node at
/// the filament's end) is added as it comes. One per thread, reused from filament to filament.
#[derive(Default)]
struct PairSums {
    per_node: usize,
    first_node: usize,
    n_nodes: usize,
    /// (2p)² values per beam element (by its first node within the filament), column-major.
    sums: Vec<f64>,
    /// Per beam element, bit 2·(column node) + (row node) of the node pairs added to.
    pairs: Vec<u8>,
    /// The beam elements added to, in the order first touched.
    touched: Vec<u32>,
}

impl PairSums {
    fn start(&mut self, first_node: usize, n_nodes: usize, per_node: usize) {
        if !self.touched.is_empty() {
            // A use that did not reach its flush (a panic on this thread): start from zero.
            self.sums.fill(0.0);
            self.pairs.fill(0);
        }
        let w = 2 * per_node;
        let n = n_nodes.saturating_sub(1);
        if self.sums.len() < n * w * w {
            self.sums.resize(n * w * w, 0.0);
        }
        if self.pairs.len() < n {
            self.pairs.resize(n, 0);
        }
        (self.first_node, self.n_nodes, self.per_node) = (first_node, n_nodes, per_node);
        self.touched.clear();
    }

    /// The beam element (within the filament) whose first node is `lo`, if the filament has it.
    fn element(&self, lo: Option<usize>) -> Option<usize> {
        lo?.checked_sub(self.first_node)
            .filter(|&e| e + 1 < self.n_nodes)
    }

    /// Whether the 3-vector at local DOF `l` of a beam element's pair lies within one of its
    /// two nodes.
    fn holds(&self, l: usize) -> bool {
        let p = self.per_node;
        if l < p {
            l + 3 <= p
        } else {
            l + 3 <= 2 * p
        }
    }

    /// The beam element (within the filament) of node `lo` and the local rows and columns of
    /// the 3-vectors at DOFs i and j in its sum, if it has both; marks it added to.
    fn local(&mut self, lo: Option<usize>, i: usize, j: usize) -> Option<(usize, usize, usize)> {
        let p = self.per_node;
        let e = self.element(lo)?;
        // The pair's DOFs are (first_node + e) p .. + 2p, and the sum's rows and columns follow
        // them: no division by p per entry.
        let base = (self.first_node + e) * p;
        let (li, lj) = (i.checked_sub(base)?, j.checked_sub(base)?);
        if !self.holds(li) || !self.holds(lj) {
            return None;
        }
        self.touch(e, 1 << (2 * usize::from(lj >= p) + usize::from(li >= p)));
        Some((e, li, lj))
    }

    /// Marks beam element `e`'s node pairs `bits` (bit 2·(column node) + (row node)) added to.
    fn touch(&mut self, e: usize, bits: u8) {
        if self.pairs[e] == 0 {
            self.touched.push(e as u32);
        }
        self.pairs[e] |= bits;
    }

    /// K[i..i+3, j..j+3] += m, summed in the beam element of node `lo` if it holds both.
    fn add(
        &mut self,
        lo: Option<usize>,
        i: usize,
        j: usize,
        m: &Matrix3<f64>,
        t: &mut FilamentSlice,
    ) {
        let Some((e, li, lj)) = self.local(lo, i, j) else {
            t.add_block(i, j, m);
            return;
        };
        let w = 2 * self.per_node;
        let sums = &mut self.sums[e * w * w..(e + 1) * w * w];
        for c in 0..3 {
            let col = &mut sums[(lj + c) * w + li..(lj + c) * w + li + 3];
            for (k, v) in col.iter_mut().enumerate() {
                *v += m[(k, c)];
            }
        }
    }

    /// Sums a particle's S ⊗ n nᵀ in the beam element of node `lo` — only n's nonzero
    /// components visited — and returns true, or false (nothing added) if that element does not
    /// hold all its 3-vectors.
    fn add_normal(&mut self, lo: Option<usize>, t: &SideNormalTangent, n: &Vector3<f64>) -> bool {
        if t.count == 0 {
            return true;
        }
        let p = self.per_node;
        let Some(e) = self.element(lo) else {
            return false;
        };
        // The pair's DOFs are (first_node + e) p .. + 2p, and the sum's rows and columns follow
        // them.
        let base = (self.first_node + e) * p;
        let mut at = [0; SIDE_VECTORS];
        let mut nodes = 0u8;
        for (a, &d) in at.iter_mut().zip(&t.dofs[..t.count]) {
            match d.checked_sub(base).filter(|&l| self.holds(l)) {
                Some(l) => {
                    *a = l;
                    nodes |= 1 << usize::from(l >= p);
                }
                None => return false,
            }
        }
        // Every node pair among the particle's nodes.
        let mut bits = 0;
        for rj in 0..2 {
            for ri in 0..2 {
                if nodes >> rj & nodes >> ri & 1 == 1 {
                    bits |= 1 << (2 * rj + ri);
                }
            }
        }
        self.touch(e, bits);
        let mut nonzero = [(0, 0.0); 3];
        let mut m = 0;
        for (c, &v) in n.iter().enumerate() {
            if v != 0.0 {
                nonzero[m] = (c, v);
                m += 1;
            }
        }
        let nonzero = &nonzero[..m];
        let w = 2 * p;
        let sums = &mut self.sums[e * w * w..(e + 1) * w * w];
        for (j, &lj) in at[..t.count].iter().enumerate() {
            for (i, &li) in at[..t.count].iter().enumerate() {
                let v = t.s[j][i];
                if v == 0.0 {
                    continue;
                }
                for &(c, nc) in nonzero {
                    let col = (lj + c) * w + li;
                    for &(r, nr) in nonzero {
                        sums[col + r] += v * nr * nc;
                    }
                }
            }
        }
        true
    }

    /// Adds every beam element's sum to the tangent and clears it (prescribed rows and
    /// columns included: the sums must be zero for the next filament).
    fn flush(&mut self, t: &mut FilamentSlice) {
        let p = self.per_node;
        let w = 2 * p;
        for &e in &self.touched {
            let e = e as usize;
            let node0 = self.first_node + e;
            let sums = &mut self.sums[e * w * w..(e + 1) * w * w];
            for lj in 0..w {
                let col = t.free_of[(node0 + lj / p) * p + lj % p];
                let (a, b) = match col {
                    usize::MAX => (0, 0),
                    c => (t.col_ptr[c], t.col_ptr[c + 1]),
                };
                for ri in 0..2 {
                    if self.pairs[e] >> (2 * (lj / p) + ri) & 1 == 0 {
                        continue;
                    }
                    let node = node0 + ri;
                    let sum = &mut sums[lj * w + ri * p..lj * w + (ri + 1) * p];
                    let first = t.node_first_free[node];
                    if col == usize::MAX || first == usize::MAX {
                        sum.fill(0.0);
                        continue;
                    }
                    let at = find_row(t.row_idx, a, b, first)
                        .expect("node block within a filament's band")
                        - t.v0;
                    for (ka, v) in sum.iter_mut().enumerate() {
                        let row = t.free_of[node * p + ka];
                        let v = std::mem::take(v);
                        if row != usize::MAX {
                            t.values[at + row - first] += v;
                        }
                    }
                }
            }
            // The node pairs not added to were zero and are.
            self.pairs[e] = 0;
        }
        self.touched.clear();
    }
}

/// One filament's part of the residual and of the tangent's columns (`System::add_per_filament`).
pub struct FilamentSlice<'a> {
    r: &'a mut [f64],
    r0: usize,
    values: &'a mut [f64],
    v0: usize,
    col_ptr: &'a [usize],
    row_idx: &'a [usize],
    free_of: &'a [usize],
    per_node: usize,
    node_first_free: &'a [usize],
}

impl FilamentSlice<'_> {
    /// r[d..d + 3] += v (global DOF d of this filament).
    pub fn add_force(&mut self, d: usize, v: &nalgebra::Vector3<f64>) {
        let i = d - self.r0;
        self.r[i] += v.x;
        self.r[i + 1] += v.y;
        self.r[i + 2] += v.z;
    }
}

impl TangentSink for FilamentSlice<'_> {
    /// K_ij += v for global DOFs i, j of this filament, coupled in the pattern.
    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (fi, fj) = (self.free_of[i], self.free_of[j]);
        if fi == usize::MAX || fj == usize::MAX {
            return;
        }
        let k = find_row(self.row_idx, self.col_ptr[fj], self.col_ptr[fj + 1], fi)
            .expect("entry within a filament's band");
        self.values[k - self.v0] += v;
    }

    /// One search per column for a block whose three rows are consecutive free DOFs (the
    /// pattern holds whole node blocks), instead of one per entry.
    fn add_block(&mut self, i: usize, j: usize, m: &nalgebra::Matrix3<f64>) {
        let fi = self.free_of[i];
        let rows_free =
            fi != usize::MAX && self.free_of[i + 1] == fi + 1 && self.free_of[i + 2] == fi + 2;
        if !rows_free {
            for cj in 0..3 {
                for ci in 0..3 {
                    if m[(ci, cj)] != 0.0 {
                        self.add(i + ci, j + cj, m[(ci, cj)]);
                    }
                }
            }
            return;
        }
        for cj in 0..3 {
            let fj = self.free_of[j + cj];
            if fj == usize::MAX || m.column(cj).iter().all(|v| *v == 0.0) {
                continue;
            }
            let k = find_row(self.row_idx, self.col_ptr[fj], self.col_ptr[fj + 1], fi)
                .expect("entry within a filament's band");
            debug_assert!(self.row_idx[k + 2] == fi + 2);
            for ci in 0..3 {
                self.values[k + ci - self.v0] += m[(ci, cj)];
            }
        }
    }
}

struct GlobalSink<'a> {
    k: &'a mut CscMatrix,
    dofs: &'a DofMap,
}

impl TangentSink for GlobalSink<'_> {
    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (fi, fj) = (self.dofs.free_of[i], self.dofs.free_of[j]);
        if fi == usize::MAX || fj == usize::MAX {
            return;
        }
        let s = self
            .k
            .slot(fi, fj)
            .expect("load stiffness outside the declared couplings");
        self.k.values[s] += v;
    }
}

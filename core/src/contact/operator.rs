//! The contact couplings between filaments as an operator: y = K_cross x applied element by
//! element from each element's [`Linearisation`](super::element::Linearisation), never
//! assembled.
//!
//! A contact element between particles a and b has the tangent blocks K_aa, K_ab, K_ba, K_bb.
//! The within-particle blocks K_aa, K_bb lie inside one filament's band (a particle's nodes are
//! the two nodes of one beam element) and are assembled with the beams
//! ([`ContactEngine::evaluate_all`](super::ContactEngine::evaluate_all)); the cross blocks
//! K_ab, K_ba are what couples filaments and what fills a direct factor. They are applied here:
//! for the normal part K_ab x = −f_N′ (∇_a g)(∇_b g · x), rank one (the weave-driven normals of
//! the separation are ±e_z, so the product is a handful of multiply-adds per node), with
//! friction at most rank three more.
//!
//! The product takes two passes: every element's gap rates ∇_a g · x and ∇_b g · x, in
//! parallel over elements; then, filament by filament, the cross blocks of the elements whose
//! particles lie on it, in element order — filaments run in parallel on disjoint slices of y
//! and the result is the same on any number of threads.

use super::element::ContactElement;
use crate::linear::{block_mut, BlockRow, CoarseSpace, Operator};
use rayon::prelude::*;
use std::ops::Range;

/// For each filament, the (element, particle side) pairs whose particle lies on it (side 0: b,
/// 1: a); a tool's point lies on no filament.
pub fn touching(elements: &[ContactElement], model: &crate::model::Model) -> Vec<Vec<(u32, u8)>> {
    let per_node = model.layout.per_node;
    let mut node_filament = vec![u32::MAX; model.n_nodes()];
    for (f, fil) in model.filaments.iter().enumerate() {
        node_filament[fil.first_node..fil.first_node + fil.n_nodes].fill(f as u32);
    }
    let n_fil = model.filaments.len();
    let mut lists: Vec<Vec<(u32, u8)>> = vec![Vec::new(); n_fil];
    for (e, el) in elements.iter().enumerate() {
        for (side, p) in [&el.b, &el.a].into_iter().enumerate() {
            let Some(d) = p.first_dof() else {
                continue;
            };
            let f = node_filament[d / per_node] as usize;
            lists[f].push((e as u32, side as u8));
        }
    }
    lists
}

/// What the product needs of an element whose particles both lie on sections and that has no
/// friction: its normal, f_N′ and the gradient's coefficients on each particle's two nodes —
/// about a third of the element, read contiguously (the product is bound by memory traffic).
#[derive(Debug, Clone, Copy, Default)]
pub struct Compact {
    normal: [f64; 3],
    df_n: f64,
    /// Per particle (b, a): the centroid DOF of each node.
    nodes: [[u32; 2]; 2],
    /// Offsets of d₁, d₂ from the centroid DOF.
    directors: [u8; 2],
    /// Per particle, per node: the coefficients on (x₀, d₁, d₂).
    coef: [[[f64; 3]; 2]; 2],
    /// The element's own product instead (friction, tool points, general particles).
    general: bool,
}

impl Compact {
    fn of(el: &ContactElement) -> Self {
        let lin = &el.linearisation;
        let n = el.normal;
        let mut c = Compact {
            normal: [n.x, n.y, n.z],
            df_n: lin.df_n,
            ..Default::default()
        };
        if el.slide.is_some() {
            // Its cross blocks carry f_N's geometric terms too, and b's stencil spans more than
            // two nodes: the element's own product.
            c.general = true;
            return c;
        }
        if lin.df_n == 0.0 && lin.friction.is_none() {
            return c;
        }
        match (el.structured_gradient(0), el.structured_gradient(1)) {
            (Some(b), Some(a)) if lin.friction.is_none() && b.1 == a.1 => {
                c.nodes = [b.0, a.0];
                c.directors = b.1;
                c.coef = [b.2, a.2];
            }
            _ => c.general = true,
        }
        c
    }

    /// ∇_side g · x.
    #[inline]
    fn rate(&self, side: usize, x: &[f64]) -> f64 {
        let [nx, ny, nz] = self.normal;
        let offs = [0, self.directors[0] as usize, self.directors[1] as usize];
        let mut s = 0.0;
        for (node, c) in self.nodes[side].iter().zip(&self.coef[side]) {
            for (o, ck) in offs.iter().zip(c) {
                let d = *node as usize + o;
                s += ck * (nx * x[d] + ny * x[d + 1] + nz * x[d + 2]);
            }
        }
        s
    }
}

/// y = K_cross x over the free DOFs.
pub struct CrossCoupling<'a> {
    pub elements: &'a [ContactElement],
    pub touching: &'a [Vec<(u32, u8)>],
    /// Free index of each global DOF (`usize::MAX` when prescribed) and global DOF of each
    /// free index.
    pub free_of: &'a [usize],
    pub free: &'a [usize],
    /// Free index range of each filament (contiguous, increasing).
    pub ranges: &'a [Range<usize>],
    /// Global DOF range of each filament.
    pub dofs: &'a [Range<usize>],
    /// Each element's [`Compact`] form, built once per tangent.
    pub compact: Vec<Compact>,
}

impl CrossCoupling<'_> {
    /// The compact forms of the elements' last linearisations.
    pub fn compact(elements: &[ContactElement]) -> Vec<Compact> {
        elements
            .par_iter()
            .with_min_len(1024)
            .map(Compact::of)
            .collect()
    }
}

impl CrossCoupling<'_> {
    /// y = K_cross x.
    fn apply_cross(&self, x: &[f64], y: &mut [f64]) {
        let mut xg = vec![0.0; self.free_of.len()];
        for (&d, v) in self.free.iter().zip(x) {
            xg[d] = *v;
        }
        let xg = &xg;
        // Each element's gap rates ∇_b g · x, ∇_a g · x, once.
        let rates: Vec<[f64; 2]> = self
            .compact
            .par_iter()
            .zip(self.elements.par_iter())
            .with_min_len(1024)
            .map(|(c, el)| {
                if c.general && el.slide.is_some() {
                    // A sliding element's product needs no rates (`Slide::apply_cross`).
                    [0.0; 2]
                } else if c.general {
                    el.gap_rates(xg)
                } else if c.df_n == 0.0 {
                    [0.0; 2]
                } else {
                    [c.rate(0, xg), c.rate(1, xg)]
                }
            })
            .collect();
        y.iter_mut().for_each(|v| *v = 0.0);
        let chunks: Vec<&mut [f64]> =
            crate::solver::assembly::split_ranges(y, self.ranges.iter().cloned())
                .into_iter()
                .map(|c| c.1)
                .collect();
        let rates = &rates;
        chunks
            .into_par_iter()
            .zip(self.touching.par_iter())
            .zip(self.dofs.par_iter())
            .for_each(|((ys, list), dofs)| {
                // Accumulated over the filament's global DOFs, then gathered to its free ones.
                let mut local = vec![0.0; dofs.len()];
                for &(e, side) in list {
                    let (e, side) = (e as usize, side as usize);
                    let c = &self.compact[e];
                    let s = rates[e][1 - side];
                    if c.general {
                        self.elements[e].apply_cross_with(side, s, xg, |d, v| {
                            let i = d - dofs.start;
                            local[i] += v.x;
                            local[i + 1] += v.y;
                            local[i + 2] += v.z;
                        });
                        continue;
                    }
                    if c.df_n == 0.0 || s == 0.0 {
                        continue;
                    }
                    // y_side += −f_N′ (∇_other g · x) c_k N.
                    let f = -c.df_n * s;
                    let offs = [0, c.directors[0] as usize, c.directors[1] as usize];
                    for (node, ck) in c.nodes[side].iter().zip(&c.coef[side]) {
                        for (o, w) in offs.iter().zip(ck) {
                            let i = *node as usize + o - dofs.start;
                            let a = f * w;
                            local[i] += a * c.normal[0];
                            local[i + 1] += a * c.normal[1];
                            local[i + 2] += a * c.normal[2];
                        }
                    }
                }
                let mut k = 0;
                for (d, v) in dofs.clone().zip(&local) {
                    if self.free_of[d] != usize::MAX {
                        ys[k] += v;
                        k += 1;
                    }
                }
            });
    }
}

impl CrossCoupling<'_> {
    /// Adds the cross block of `el` from particle `out`'s DOFs to the other's, projected on
    /// the coarse space, column by column: x = P e_c on the other particle's DOFs (`x` a zero
    /// scratch over the global DOFs, zero again on return), the element's own product, kept
    /// where it falls in `rows` (groups from `first`). For the elements without [`Compact`]
    /// form (friction, sliding, tool points).
    #[allow(clippy::too_many_arguments)]
    fn galerkin_general(
        &self,
        el: &ContactElement,
        out: usize,
        space: &CoarseSpace,
        x: &mut [f64],
        rows: &mut [BlockRow],
        first: u32,
    ) {
        let other = 1 - out;
        let p = if other == 0 { &el.b } else { &el.a };
        let mut cand: Vec<usize> = Vec::with_capacity(12);
        p.for_terms(|d, _| cand.extend(d..d + 3));
        if let (0, Some(sl)) = (other, &el.slide) {
            sl.window_nodes().for_each(|d| cand.extend(d..d + 3));
        }
        cand.sort_unstable();
        cand.dedup();
        let of = |d: usize| space.of_global(self.free_of, d);
        cand.retain(|&d| of(d) != u32::MAX);
        let mut done: Vec<u32> = Vec::with_capacity(cand.len());
        for &d0 in &cand {
            let cj = of(d0);
            if done.contains(&cj) {
                continue;
            }
            done.push(cj);
            for &d in &cand {
                if of(d) == cj {
                    x[d] = 1.0;
                }
            }
            let s = el.gap_rates(x)[other];
            el.apply_cross_with(out, s, x, |d, v| {
                for k in 0..3 {
                    let ci = of(d + k);
                    if ci == u32::MAX || v[k] == 0.0 {
                        continue;
                    }
                    let Some(row) = (ci / 3)
                        .checked_sub(first)
                        .and_then(|g| rows.get_mut(g as usize))
                    else {
                        continue;
                    };
                    crate::linear::add_block(
                        row,
                        cj / 3,
                        (ci % 3) as usize,
                        (cj % 3) as usize,
                        v[k],
                    );
                }
            });
            for &d in &cand {
                x[d] = 0.0;
            }
        }
    }
}

impl Operator for CrossCoupling<'_> {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.apply_cross(x, y)
    }

    /// Pᵀ K_cross P, element by element and set by set (a yarn's filaments write the rows of
    /// that yarn's groups): for an element in [`Compact`] form the normal part's rank one,
    /// −f_N′ (Pᵀ∇_out g)(Pᵀ∇_other g)ᵀ, whose coarse gradients are the centroid coefficients
    /// times N; otherwise the element's own product column by column.
    fn galerkin(&self, space: &CoarseSpace, rows: &mut [BlockRow]) -> bool {
        let mut slices: Vec<&mut [BlockRow]> = Vec::with_capacity(space.sets.len());
        let mut rest = rows;
        let mut at = 0u32;
        for (_, r) in &space.sets {
            let (_, tail) = std::mem::take(&mut rest).split_at_mut((r.start - at) as usize);
            let (mine, tail) = tail.split_at_mut((r.end - r.start) as usize);
            slices.push(mine);
            rest = tail;
            at = r.end;
        }
        let of = |d: usize| space.of_global(self.free_of, d);
        slices
            .into_par_iter()
            .zip(space.sets.par_iter())
            .for_each(|(rows, (filaments, range))| {
                let first = range.start;
                let mut x: Vec<f64> = Vec::new();
                for &f in filaments {
                    for &(e, side) in &self.touching[f] {
                        let (e, out) = (e as usize, side as usize);
                        let c = &self.compact[e];
                        if c.general {
                            if x.is_empty() {
                                x = vec![0.0; self.free_of.len()];
                            }
                            self.galerkin_general(
                                &self.elements[e],
                                out,
                                space,
                                &mut x,
                                rows,
                                first,
                            );
                            continue;
                        }
                        if c.df_n == 0.0 {
                            continue;
                        }
                        let n = c.normal;
                        let other = 1 - out;
                        let offs = [0, c.directors[0] as usize, c.directors[1] as usize];
                        for (&no, co) in c.nodes[out].iter().zip(&c.coef[out]) {
                            for (&oo, &wo) in offs.iter().zip(co) {
                                let ci: [u32; 3] =
                                    std::array::from_fn(|k| of(no as usize + oo + k));
                                let Some(gi) = ci.iter().find(|&&c| c != u32::MAX).map(|c| c / 3)
                                else {
                                    continue;
                                };
                                let Some(row) =
                                    gi.checked_sub(first).and_then(|g| rows.get_mut(g as usize))
                                else {
                                    continue;
                                };
                                for (&nt, ct) in c.nodes[other].iter().zip(&c.coef[other]) {
                                    for (&ot, &wt) in offs.iter().zip(ct) {
                                        let w = -c.df_n * wo * wt;
                                        if w == 0.0 {
                                            continue;
                                        }
                                        let cj: [u32; 3] =
                                            std::array::from_fn(|k| of(nt as usize + ot + k));
                                        let Some(gj) =
                                            cj.iter().find(|&&c| c != u32::MAX).map(|c| c / 3)
                                        else {
                                            continue;
                                        };
                                        let b = block_mut(row, gj);
                                        for r in 0..3 {
                                            if ci[r] == u32::MAX {
                                                continue;
                                            }
                                            for k in 0..3 {
                                                if cj[k] != u32::MAX {
                                                    b[3 * r + k] += w * n[r] * n[k];
                                                }
                                            }
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            });
        true
    }
}

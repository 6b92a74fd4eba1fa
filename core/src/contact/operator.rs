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
use crate::linear::Operator;
use rayon::prelude::*;
use std::ops::Range;

/// For each filament, the (element, particle side) pairs whose particle lies on it (side 0: b,
/// 1: a); a tool's point lies on no filament.
pub fn touching(
    elements: &[ContactElement],
    model: &crate::model::Model,
) -> Vec<Vec<(u32, u8)>> {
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
}

impl Operator for CrossCoupling<'_> {
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let mut xg = vec![0.0; self.free_of.len()];
        for (&d, v) in self.free.iter().zip(x) {
            xg[d] = *v;
        }
        let xg = &xg;
        // Each element's gap rates ∇_b g · x, ∇_a g · x, once.
        let rates: Vec<[f64; 2]> = self
            .elements
            .par_iter()
            .with_min_len(1024)
            .map(|el| el.gap_rates(xg))
            .collect();
        y.iter_mut().for_each(|v| *v = 0.0);
        let mut chunks = Vec::with_capacity(self.ranges.len());
        let mut rest: &mut [f64] = y;
        let mut offset = 0;
        for r in self.ranges {
            let (_, tail) = rest.split_at_mut(r.start - offset);
            let (mine, tail) = tail.split_at_mut(r.len());
            chunks.push(mine);
            rest = tail;
            offset = r.end;
        }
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
                    self.elements[e].apply_cross_with(side, rates[e][1 - side], xg, |d, v| {
                        let i = d - dofs.start;
                        local[i] += v.x;
                        local[i + 1] += v.y;
                        local[i + 2] += v.z;
                    });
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

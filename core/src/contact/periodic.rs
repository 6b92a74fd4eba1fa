//! Contact across the borders of a periodic cell.
//!
//! A unit cell of a fabric stands for the infinite fabric that repeats it with its lattice
//! vectors T₁, T₂ (`Topology::periods`). A yarn near one border of the cell touches, beyond
//! that border, the yarns of the neighbouring cell, which are the images b + T of the cell's
//! own filaments: the warps of the last column lie beside the images of the first column's, the
//! part of a binder's section that reaches past the end of the wefts it crosses lies on those
//! wefts' continuation. Without the images, the yarns at the borders have neighbours on one
//! side only, spread and slide into the empty space beyond, and the crossings there lose their
//! order.
//!
//! A contact element between filament a and the image b + T is an ordinary element whose
//! second particle carries the constant translation T: its gap, its slip and their derivatives
//! in the DOFs are those of two real particles (T is a constant), so the element, the tangent
//! and the matrix-free operator need nothing else. The images are those of the reference cell's
//! lattice, fixed: the cell's yarns are held periodic at their ends in the directions across
//! them (`Periodic`) and at one end along them, so that the cell neither moves nor changes its
//! size across the yarns (along the yarns, their free ends shrink by the crimp: the images of
//! their starts then lie a crimp's length beyond their ends, a gap the contact does not close).
//!
//! Each physical contact is seen once: (a, b + T) and (b, a − T) are the same pair, kept as the
//! one whose real filament has the lower index (for a = b, whose first nonzero lattice offset
//! is positive). A filament that runs across the cell in a lattice direction continues, past
//! its end, into its own image one period further: the pair of two such filaments shifted along
//! that direction would only meet end to end at the border, where they are joined, not in
//! contact, and is left out.

use crate::model::Model;
use crate::topology::lattice_offsets;
use nalgebra::{DMatrix, DVector, Vector3};

/// The lattice images that contact sees, and what each filament runs across.
#[derive(Debug, Clone)]
pub struct Images {
    /// Lattice offsets n (entry 0 is the cell itself, n = 0) and translations T = Σ nₖ Tₖ.
    shifts: Vec<(Vec<i8>, Vector3<f64>)>,
    /// Per filament, the lattice directions it runs across: its reference end − start in
    /// lattice coordinates, rounded (a warp of a rectangular cell: (1, 0)).
    windings: Vec<Vec<i8>>,
}

impl Images {
    /// The images of `model`'s cell, or None when the topology is not periodic.
    pub fn of(model: &Model) -> Option<Self> {
        let periods = &model.periods;
        if periods.is_empty() {
            return None;
        }
        let k = periods.len();
        let mut shifts = vec![(vec![0; k], Vector3::zeros())];
        for n in lattice_offsets(k) {
            let t = n
                .iter()
                .zip(periods)
                .map(|(&c, p)| p * c as f64)
                .sum::<Vector3<f64>>();
            shifts.push((n, t));
        }
        // Lattice coordinates by least squares: (PᵀP) c = Pᵀ v.
        let p = DMatrix::from_fn(3, k, |i, j| periods[j][i]);
        let ptp = (p.transpose() * &p).lu();
        let windings = (0..model.filaments.len())
            .map(|f| {
                let fl = &model.filaments[f];
                let r = &model.reference;
                let v = model.position(r, fl.first_node + fl.n_nodes - 1)
                    - model.position(r, fl.first_node);
                let c = ptp
                    .solve(&(p.transpose() * DVector::from_column_slice(v.as_slice())))
                    .unwrap_or_else(|| DVector::zeros(k));
                // Only a filament that runs a whole period across (a yarn of the cell from
                // side to side) continues into its image.
                c.iter()
                    .map(|x| {
                        let w = x.round();
                        if (x - w).abs() < 0.25 {
                            w as i8
                        } else {
                            0
                        }
                    })
                    .collect()
            })
            .collect();
        Some(Self { shifts, windings })
    }

    /// Number of shifts, the cell itself (index 0) included.
    pub fn len(&self) -> usize {
        self.shifts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.shifts.is_empty()
    }

    /// The translation of image `i` (zero for i = 0).
    pub fn translation(&self, i: u8) -> Vector3<f64> {
        self.shifts[i as usize].1
    }

    /// Whether the pair (real `a`, image `b` + T_i) is the representative of its physical pair
    /// and a contact at all: not a filament joined to a continuation (see the module doc).
    pub fn keeps(&self, a: usize, b: usize, i: u8) -> bool {
        if i == 0 {
            return true;
        }
        let n = &self.shifts[i as usize].0;
        let positive = n.iter().find(|&&v| v != 0).is_some_and(|&v| v > 0);
        if a > b || (a == b && !positive) {
            return false;
        }
        let (wa, wb) = (&self.windings[a], &self.windings[b]);
        !(0..n.len()).any(|k| n[k] != 0 && wa[k] != 0 && wb[k] != 0)
    }
}

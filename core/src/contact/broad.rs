//! Broad phase: candidate pairs of segments whose bounding boxes, inflated by the radii and a
//! margin, overlap. A uniform grid (cell = the largest inflated box extent) makes the cost grow
//! as n (n log n with the final sort), not n², with the number of segments; queries run in
//! parallel and the result is sorted, hence deterministic.

use nalgebra::Vector3;
use rayon::prelude::*;
use std::collections::HashMap;

/// An axis-aligned box.
#[derive(Debug, Clone, Copy)]
pub struct Aabb {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Aabb {
    /// Box of the segment a–b inflated by `pad`.
    pub fn segment(a: &Vector3<f64>, b: &Vector3<f64>, pad: f64) -> Self {
        let p = Vector3::repeat(pad);
        Self {
            min: a.inf(b) - p,
            max: a.sup(b) + p,
        }
    }
    pub fn overlaps(&self, o: &Aabb) -> bool {
        (0..3).all(|i| self.min[i] <= o.max[i] && o.min[i] <= self.max[i])
    }
}

fn cell_of(x: &Vector3<f64>, h: f64) -> [i64; 3] {
    [
        (x.x / h).floor() as i64,
        (x.y / h).floor() as i64,
        (x.z / h).floor() as i64,
    ]
}

/// All pairs (i, j), i < j, of overlapping boxes for which `accept(i, j)` holds, sorted.
pub fn candidate_pairs(
    boxes: &[Aabb],
    accept: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<(usize, usize)> {
    if boxes.len() < 2 {
        return Vec::new();
    }
    let h = boxes
        .iter()
        .map(|b| (b.max - b.min).max())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, b) in boxes.iter().enumerate() {
        let (lo, hi) = (cell_of(&b.min, h), cell_of(&b.max, h));
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    grid.entry([x, y, z]).or_default().push(i);
                }
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = (0..boxes.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let b = &boxes[i];
            let (lo, hi) = (cell_of(&b.min, h), cell_of(&b.max, h));
            let mut out = Vec::new();
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        let Some(list) = grid.get(&[x, y, z]) else {
                            continue;
                        };
                        for &j in list {
                            if j <= i || !b.overlaps(&boxes[j]) {
                                continue;
                            }
                            // Report the pair once: in the cell holding the lower corner of the
                            // boxes' intersection.
                            let corner = b.min.sup(&boxes[j].min);
                            if cell_of(&corner, h) != [x, y, z] {
                                continue;
                            }
                            if accept(i, j) {
                                out.push((i, j));
                            }
                        }
                    }
                }
            }
            out
        })
        .collect();
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_finds_exactly_the_brute_force_pairs() {
        // Pseudo-random segments in a box.
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let boxes: Vec<Aabb> = (0..400)
            .map(|_| {
                let a = Vector3::new(rnd(), rnd(), rnd()) * 10.0;
                let b = a + Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                Aabb::segment(&a, &b, 0.1)
            })
            .collect();
        let fast = candidate_pairs(&boxes, |_, _| true);
        let mut brute = Vec::new();
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                if boxes[i].overlaps(&boxes[j]) {
                    brute.push((i, j));
                }
            }
        }
        assert_eq!(fast, brute);
        assert!(!fast.is_empty());
    }
}

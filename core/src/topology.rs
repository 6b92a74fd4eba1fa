//! Topologies: generators of the filaments of a sample (explicit lists, weaves, braids), with
//! their hierarchy (layer, column, yarn, macro-filament) in `FilamentSpec::path`, the yarn each
//! filament belongs to, and — for woven samples — the weave pattern as a [`StackingOrder`].

use crate::error::Result;
use crate::model::FilamentSpec;
use crate::registry::PluginObject;
use nalgebra::Vector3;
use std::sync::Arc;

/// The weave pattern: the stacking order S(Tⁱ, Tʲ) ∈ {−1, 0, 1} of eq. (9), as a function of the
/// pair of yarns **and of the location** (reference coordinates), so that yarns crossing more
/// than once (several unit cells, braids) are expressible: +1 if yarn i stays above yarn j there,
/// −1 if below, 0 if no order is prescribed.
pub trait StackingOrder: Send + Sync + std::fmt::Debug {
    fn order(&self, yarn_i: usize, yarn_j: usize, at: &Vector3<f64>) -> i8;
}

/// A stacking order listed crossing by crossing: for each pair of yarns, the crossings'
/// reference locations with the order of the first yarn over the second there; at a point,
/// the nearest crossing of the pair within `reach` decides. Pairs stacked along their whole
/// length (the superimposed yarns of a column) have an order everywhere. 0 otherwise.
#[derive(Debug, Clone, Default)]
pub struct CrossingTable {
    crossings: std::collections::HashMap<(usize, usize), Vec<(Vector3<f64>, i8)>>,
    everywhere: std::collections::HashMap<(usize, usize), i8>,
    /// Distance from a listed crossing beyond which no order applies.
    pub reach: f64,
    /// The lattice vectors of a periodic cell ([`Topology::periods`]): a crossing repeats at
    /// its periodic images, so that distances to it are measured to the nearest image.
    pub periods: Vec<Vector3<f64>>,
}

impl CrossingTable {
    pub fn new(reach: f64) -> Self {
        Self {
            crossings: Default::default(),
            everywhere: Default::default(),
            reach,
            periods: Vec::new(),
        }
    }
    /// The table of a periodic cell: crossings repeat with the lattice vectors `periods`.
    pub fn periodic(mut self, periods: Vec<Vector3<f64>>) -> Self {
        self.periods = periods;
        self
    }
    /// Distance from `a` to the nearest periodic image of `b` (images one period away in each
    /// lattice direction: the points compared are both in or next to the cell).
    fn distance(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        lattice_shifts(&self.periods)
            .map(|t| (a - b - t).norm())
            .fold((a - b).norm(), f64::min)
    }
    /// Yarn `i` is `order` yarn `j` along their whole length (yarns stacked in a column).
    pub fn insert_everywhere(&mut self, i: usize, j: usize, order: i8) {
        let (key, o) = if i <= j {
            ((i, j), order)
        } else {
            ((j, i), -order)
        };
        self.everywhere.insert(key, o);
    }
    /// Yarn `i` is `order` (+1 above, −1 below) yarn `j` at `at`; the reverse pair is implied.
    pub fn insert(&mut self, i: usize, j: usize, at: Vector3<f64>, order: i8) {
        let (key, o) = if i <= j {
            ((i, j), order)
        } else {
            ((j, i), -order)
        };
        self.crossings.entry(key).or_default().push((at, o));
    }
    /// Listed crossings plus stacked pairs.
    pub fn len(&self) -> usize {
        self.crossings.values().map(Vec::len).sum::<usize>() + self.everywhere.len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl StackingOrder for CrossingTable {
    fn order(&self, yarn_i: usize, yarn_j: usize, at: &Vector3<f64>) -> i8 {
        let (key, sign) = if yarn_i <= yarn_j {
            ((yarn_i, yarn_j), 1)
        } else {
            ((yarn_j, yarn_i), -1)
        };
        if let Some(o) = self.everywhere.get(&key) {
            return o * sign;
        }
        let Some(list) = self.crossings.get(&key) else {
            return 0;
        };
        list.iter()
            .map(|(x, o)| (self.distance(at, x), *o))
            .filter(|(d, _)| *d <= self.reach)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(0, |(_, o)| o * sign)
    }
}

/// The nonzero lattice translations n₁T₁ + n₂T₂ (+ n₃T₃), nᵢ ∈ {−1, 0, 1}, of a periodic cell
/// with lattice vectors `periods`: the images next to the cell (3ᵏ − 1 of them).
pub fn lattice_shifts(periods: &[Vector3<f64>]) -> impl Iterator<Item = Vector3<f64>> + '_ {
    lattice_offsets(periods.len()).map(move |n| {
        n.iter()
            .zip(periods)
            .map(|(&k, t)| t * k as f64)
            .sum::<Vector3<f64>>()
    })
}

/// The nonzero integer combinations (n₁ … n_k), nᵢ ∈ {−1, 0, 1}, in a fixed order.
pub fn lattice_offsets(k: usize) -> impl Iterator<Item = Vec<i8>> {
    (0..3usize.pow(k as u32))
        .map(move |c| {
            (0..k)
                .map(|i| (c / 3usize.pow(i as u32) % 3) as i8 - 1)
                .collect::<Vec<i8>>()
        })
        .filter(|n| n.iter().any(|&v| v != 0))
}

pub trait Topology: PluginObject {
    /// The filaments of the sample in their reference (initial) configuration.
    fn filaments(&self) -> Result<Vec<FilamentSpec>>;
    /// What [`Topology::filaments`] will generate, from the parameters alone, so that a model
    /// too large for the machine is refused before it is allocated (see `limits`). `None`
    /// (the default): the size is known once the filaments are generated.
    fn size(&self) -> Option<crate::limits::TopologySize> {
        None
    }
    /// The weave pattern, for topologies that have one.
    fn stacking(&self) -> Option<Arc<dyn StackingOrder>> {
        None
    }
    /// The lattice vectors of a periodic unit cell (one per periodic direction, in reference
    /// coordinates): a filament that runs from one side of the cell to the opposite one is
    /// continued by its image one period further, and contact sees the images of the filaments
    /// across the cell's borders (`ContactSettings::periodic`). None (the default): a sample
    /// with free borders.
    fn periods(&self) -> Vec<Vector3<f64>> {
        Vec::new()
    }
}

crate::plugin_kind!(Topology, "topology", "topology");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_table_is_antisymmetric_and_local() {
        let mut t = CrossingTable::new(1.0);
        t.insert(3, 1, Vector3::new(0.0, 0.0, 0.0), 1);
        t.insert(3, 1, Vector3::new(5.0, 0.0, 0.0), -1);
        assert_eq!(t.order(3, 1, &Vector3::new(0.2, 0.0, 0.0)), 1);
        assert_eq!(t.order(1, 3, &Vector3::new(0.2, 0.0, 0.0)), -1);
        assert_eq!(t.order(3, 1, &Vector3::new(4.9, 0.0, 0.0)), -1);
        assert_eq!(
            t.order(3, 1, &Vector3::new(2.5, 0.0, 0.0)),
            0,
            "between crossings"
        );
        assert_eq!(t.order(2, 1, &Vector3::zeros()), 0, "unlisted pair");
        // A periodic table sees the crossing at (0, 0) from one period away.
        let p = t.clone().periodic(vec![Vector3::new(10.0, 0.0, 0.0)]);
        assert_eq!(p.order(3, 1, &Vector3::new(9.8, 0.0, 0.0)), 1);
        assert_eq!(t.order(3, 1, &Vector3::new(9.8, 0.0, 0.0)), 0);
        assert_eq!(lattice_offsets(2).count(), 8);
        assert_eq!(lattice_shifts(&[Vector3::x(), Vector3::y()]).count(), 8);
        t.insert_everywhere(4, 2, -1);
        assert_eq!(t.order(4, 2, &Vector3::new(9.0, 9.0, 0.0)), -1);
        assert_eq!(t.order(2, 4, &Vector3::zeros()), 1);
    }
}

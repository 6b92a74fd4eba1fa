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
}

impl CrossingTable {
    pub fn new(reach: f64) -> Self {
        Self {
            crossings: Default::default(),
            everywhere: Default::default(),
            reach,
        }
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
            .map(|(x, o)| ((x - at).norm(), *o))
            .filter(|(d, _)| *d <= self.reach)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or(0, |(_, o)| o * sign)
    }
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
        t.insert_everywhere(4, 2, -1);
        assert_eq!(t.order(4, 2, &Vector3::new(9.0, 9.0, 0.0)), -1);
        assert_eq!(t.order(2, 4, &Vector3::zeros()), 1);
    }
}

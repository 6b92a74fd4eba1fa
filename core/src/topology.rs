//! Topologies: generators of the filaments of a sample (explicit lists now; weaves and braids
//! later), with their hierarchy (layer, column, yarn, macro-filament) in `FilamentSpec::path`.

use crate::error::Result;
use crate::model::FilamentSpec;
use crate::registry::PluginObject;

pub trait Topology: PluginObject {
    /// The filaments of the sample in their reference (initial) configuration.
    fn filaments(&self) -> Result<Vec<FilamentSpec>>;
}

crate::plugin_kind!(Topology, "topology", "topology");

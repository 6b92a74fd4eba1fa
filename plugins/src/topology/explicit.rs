//! Filaments listed one by one in the scenario (straight lines for now).

use tela_core::prelude::*;

fn one() -> f64 {
    1.0
}

/// One straight filament: `(name: "beam", from: (0, 0, 0), to: (100, 0, 0), elements: 40,
/// radius: 1.0)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    pub name: String,
    /// First node [length].
    pub from: [f64; 3],
    /// Last node [length].
    pub to: [f64; 3],
    /// Number of elements (≥ 1).
    pub elements: usize,
    /// (Macro-)filament radius r [length].
    pub radius: f64,
    /// Filaments per macro-filament N_f (1: a solid filament).
    #[serde(default = "one")]
    pub bundle: f64,
    /// Direction for the first reference director D₁ (projected normal to the axis); by default
    /// the coordinate axis least aligned with the filament.
    #[serde(default)]
    pub d1: Option<[f64; 3]>,
}

/// Filaments given explicitly in the scenario, each a straight line.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Explicit {
    /// The filaments, each `(name: "a", from: (x, y, z), to: (x, y, z), elements: n, radius: r)`
    /// [lengths in the scenario units], optionally with `bundle: N_f` (filaments per
    /// macro-filament, default 1) and `d1: (x, y, z)` (direction of the first director).
    pub filaments: Vec<Line>,
}

impl Validate for Explicit {
    fn validate(&self) -> Result<(), ParamError> {
        if self.filaments.is_empty() {
            return Err(ParamError::new("filaments", "needs at least one filament"));
        }
        for (i, f) in self.filaments.iter().enumerate() {
            let field = |n: &str| format!("filaments[{i}] ('{}').{n}", f.name);
            if f.elements == 0 {
                return Err(ParamError::new(field("elements"), "must be at least 1"));
            }
            if !(f.radius > 0.0 && f.radius.is_finite()) {
                return Err(ParamError::new(
                    field("radius"),
                    format!("must be positive, got {}", f.radius),
                ));
            }
            if !(f.bundle >= 1.0) {
                return Err(ParamError::new(
                    field("bundle"),
                    format!("must be ≥ 1, got {}", f.bundle),
                ));
            }
            let len = (Vector3::from(f.to) - Vector3::from(f.from)).norm();
            if !(len > 0.0) {
                return Err(ParamError::new(field("to"), "must differ from `from`"));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::topology::Topology, Explicit);

impl Topology for Explicit {
    fn filaments(&self) -> Result<Vec<FilamentSpec>> {
        self.filaments
            .iter()
            .map(|f| {
                FilamentSpec::straight(
                    f.name.clone(),
                    Vector3::from(f.from),
                    Vector3::from(f.to),
                    f.elements,
                    Section {
                        radius: f.radius,
                        bundle: f.bundle,
                    },
                    f.d1.map(Vector3::from),
                )
            })
            .collect()
    }
}

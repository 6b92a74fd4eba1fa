//! `HierarchicalHolding`: the hierarchical conditions of the paper's §4.2 in one line — the
//! rigid bodies, the macro-filaments held about their yarn, the yarns about their column, the
//! columns about their layer, and the yarns held at one end and pulled at the other — that the
//! weave scenarios otherwise repeat as sixteen condition lines. Each group is overridable; the
//! default of each is the set the reduced cells reach equilibrium with.

use tela_core::bc::{BcContext, BoundaryCondition, LoadState, TangentSink};
use tela_core::model::BodySpec;
use tela_core::prelude::*;

/// Macro-filaments → yarn: the section free to rearrange in height about the yarn body (eq. 7)
/// with its mean rotation following the body's (eq. 8); each end held across (the hexagonal
/// bundle touches at zero gap, where the contact law has no stiffness yet); periodic with
/// periodic directors; along the yarn, each macro-filament's end drawn in on its own, in
/// average at the yarn's end body (the macro-filaments of a crimped yarn have paths of
/// different lengths). For one macro-filament per yarn these are rigid links to the yarn's
/// bodies.
pub const YARN: &str = "[
    Averaged(level: Yarn, directions: [Normal], rotation: true),
    Averaged(level: Yarn, directions: [Transverse], each: true),
    Periodic(level: Filament, directions: [Transverse, Normal], directors: true),
    Averaged(level: Yarn, ends: End, directions: [Longitudinal]),
]";

/// Yarns → column: stacked yarns rearrange in height (average), each held across; periodic.
pub const COLUMN: &str = "[
    Averaged(level: Column, directions: [Normal]),
    Averaged(level: Column, directions: [Transverse], each: true),
    Periodic(level: Yarn, directions: [Transverse, Normal]),
]";

/// Columns → layer, the same one level up; the layers' bodies stay in place, the columns' are
/// held along their yarns.
pub const LAYER: &str = "[
    Averaged(level: Layer, directions: [Normal]),
    Averaged(level: Layer, directions: [Transverse], each: true),
    Periodic(level: Column, directions: [Transverse, Normal]),
    BodyConditions(level: Layer, fixed: [Transverse, Normal, Longitudinal]),
    BodyConditions(level: Column, fixed: [Longitudinal]),
]";

/// Along the yarns: held at the start, pulled by the tension `T` at the end (free shrinkage).
fn along(tension: f64) -> String {
    format!(
        "[
    BodyConditions(level: Yarn, ends: Start, fixed: [Longitudinal]),
    Averaged(level: Yarn, ends: Start, directions: [Longitudinal], each: true),
    BodyConditions(name: \"tension\", level: Yarn, ends: End, force: (0, 0, {tension:?})),
]"
    )
}

fn d_tension() -> f64 {
    0.01
}

fn d_bodies() -> Box<dyn BoundaryCondition> {
    tela_core::scenario::parse_fragment("RigidBodies()").expect("the default bodies parse")
}

type Group = Vec<Box<dyn BoundaryCondition>>;

/// The hierarchical holding of a woven unit cell (paper §2.4, §4.2): rigid bodies at both ends
/// of every yarn, column and layer; the groups of averaged, periodic and body conditions that
/// hold each level about the next (defaults in `plugins/src/bc/holding.rs`, one line each in
/// docs/scenarios.md); the yarns held at their start and pulled by `tension` at their end.
/// A group given replaces the default one.
#[derive(Debug, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct HierarchicalHolding {
    /// The rigid bodies (default `RigidBodies()`; `RigidBodies(twist: (…))` twists the yarns).
    #[serde(default = "d_bodies")]
    pub bodies: Box<dyn BoundaryCondition>,
    /// Tension pulling each yarn at its end [force] (default 0.01), when `along` is not given.
    #[serde(default = "d_tension")]
    pub tension: f64,
    /// Macro-filaments → yarn (default: mean height and rotation, each end held across,
    /// periodic with directors, ends drawn in on average along the yarn).
    #[serde(default)]
    pub yarn: Option<Group>,
    /// Yarns → column (default: mean height, each held across, periodic).
    #[serde(default)]
    pub column: Option<Group>,
    /// Columns → layer (default: the same, layers' bodies fixed, columns' held along).
    #[serde(default)]
    pub layer: Option<Group>,
    /// Along the yarns (default: held at the start, `tension` at the end).
    #[serde(default)]
    pub along: Option<Group>,
    /// The default groups, read once.
    #[serde(skip)]
    defaults: std::sync::OnceLock<[Group; 4]>,
}

impl Validate for HierarchicalHolding {
    fn validate(&self) -> Result<(), ParamError> {
        if !(self.tension.is_finite() && self.tension >= 0.0) {
            return Err(ParamError::new(
                "tension",
                format!("must be finite and ≥ 0, got {}", self.tension),
            ));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, HierarchicalHolding);

impl HierarchicalHolding {
    /// Every part, in order: bodies, yarn, column, layer, along.
    fn parts(&self) -> Vec<&dyn BoundaryCondition> {
        self.part_boxes().into_iter().map(|c| &**c).collect()
    }
    /// The parts as they are held.
    fn part_boxes(&self) -> Vec<&Box<dyn BoundaryCondition>> {
        let defaults = self.defaults.get_or_init(|| {
            let read = |text: &str| -> Group {
                tela_core::scenario::parse_fragment(text).expect("the default groups parse")
            };
            [
                read(YARN),
                read(COLUMN),
                read(LAYER),
                read(&along(self.tension)),
            ]
        });
        let mut out: Vec<&Box<dyn BoundaryCondition>> = vec![&self.bodies];
        for (given, default) in [&self.yarn, &self.column, &self.layer, &self.along]
            .into_iter()
            .zip(defaults)
        {
            out.extend(given.as_ref().unwrap_or(default).iter());
        }
        out
    }
}

impl BoundaryCondition for HierarchicalHolding {
    fn check(&self, cx: &BcContext) -> Result<()> {
        self.parts().iter().try_for_each(|c| c.check(cx))
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        for c in self.parts() {
            c.prescribed(cx, ls, out);
        }
    }
    fn predict(&self, cx: &BcContext, from: &LoadState, to: &LoadState, q: &mut [f64]) {
        for c in self.parts() {
            c.predict(cx, from, to, q);
        }
    }
    fn loads(
        &self,
        cx: &BcContext,
        ls: &LoadState,
        q: &[f64],
        f_ext: &mut [f64],
        tangent: Option<&mut dyn TangentSink>,
    ) {
        match tangent {
            Some(t) => {
                for c in self.parts() {
                    c.loads(cx, ls, q, f_ext, Some(&mut *t));
                }
            }
            None => {
                for c in self.parts() {
                    c.loads(cx, ls, q, f_ext, None);
                }
            }
        }
    }
    fn symmetric(&self) -> bool {
        self.parts().iter().all(|c| c.symmetric())
    }
    fn ties_directors(&self) -> bool {
        self.parts().iter().any(|c| c.ties_directors())
    }
    fn couplings(&self, cx: &BcContext) -> Vec<[usize; 2]> {
        self.parts().iter().flat_map(|c| c.couplings(cx)).collect()
    }
    fn bodies(&self, model: &Model) -> Result<Vec<BodySpec>> {
        let mut v = Vec::new();
        for c in self.parts() {
            v.extend(c.bodies(model)?);
        }
        Ok(v)
    }
    fn commit(&self, cx: &BcContext, ls: &LoadState, q: &[f64]) {
        for c in self.parts() {
            c.commit(cx, ls, q);
        }
    }
    /// The parts' states, each preceded by its length.
    fn state(&self) -> Vec<f64> {
        let mut v = Vec::new();
        for c in self.parts() {
            let s = c.state();
            v.push(s.len() as f64);
            v.extend(s);
        }
        v
    }
    fn part_fragments(&self) -> Option<Vec<String>> {
        Some(
            self.part_boxes()
                .into_iter()
                .map(tela_core::scenario::fragment_to_ron)
                .collect(),
        )
    }
    fn restore(&self, state: &[f64], q: &[f64]) -> Result<()> {
        let mut rest = state;
        for c in self.parts() {
            let Some((&n, tail)) = rest.split_first() else {
                return Err(Error::model(
                    "the checkpoint's HierarchicalHolding state is shorter than its parts",
                ));
            };
            let n = n as usize;
            if n > tail.len() {
                return Err(Error::model(
                    "the checkpoint's HierarchicalHolding state is truncated",
                ));
            }
            c.restore(&tail[..n], q)?;
            rest = &tail[n..];
        }
        if !rest.is_empty() {
            return Err(Error::model(
                "the checkpoint's HierarchicalHolding state has more parts than the scenario's",
            ));
        }
        Ok(())
    }
    fn violation(&self, cx: &BcContext, ls: &LoadState, q: &[f64]) -> Option<f64> {
        self.parts()
            .iter()
            .filter_map(|c| c.violation(cx, ls, q))
            .reduce(f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_groups_are_the_sixteen_lines() {
        crate::link();
        let h: HierarchicalHolding =
            tela_core::scenario::parse_fragment("HierarchicalHolding()").expect("reads");
        let names: Vec<&str> = h.parts().iter().map(|c| c.plugin_name()).collect();
        assert_eq!(names.len(), 16, "{names:?}");
        assert_eq!(names[0], "RigidBodies");
        assert_eq!(names.iter().filter(|n| **n == "Averaged").count(), 8);
        assert_eq!(names.iter().filter(|n| **n == "Periodic").count(), 3);
        assert_eq!(names.iter().filter(|n| **n == "BodyConditions").count(), 4);
        let g: HierarchicalHolding = tela_core::scenario::parse_fragment(
            "HierarchicalHolding(tension: 0.02, column: [Periodic(level: Yarn, directions: [Normal])])",
        )
        .expect("reads");
        assert_eq!(g.parts().len(), 14);
        assert!(format!("{:?}", g.parts().last().unwrap()).contains("0.02"));
    }
}

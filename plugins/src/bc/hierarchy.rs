//! Hierarchical boundary conditions (paper §2.4): rigid bodies at both ends of every yarn, column
//! and layer, and what the other hierarchical conditions share — the component tree read from
//! the filaments' `path` (layer, column, yarn), the body names, the bodies' moving frames.
//!
//! **Rigid body**: the paper's master node with three directional nodes is stored as one
//! auxiliary node of the beam layout: master position M and directions D₁ (transverse, in the
//! fabric plane), D₂ (normal to the fabric), D₃ = D₁ × D₂ (along the component). Its
//! directions are prescribed — fixed, or turned about D₃ by the initial twist of the yarns —
//! so that every condition written in a body's frame is linear in the free DOFs (a constraint
//! (x − M)·Dᵢ is bilinear in general); its master position is free and moves as the conditions
//! linking it to its sub-components and to its parent say (`Averaged`, `Periodic`,
//! `BodyConditions`). A 6-DOF body (translation + rotation vector) would carry the same
//! information but make every frame-relative condition nonlinear; the directional-node form
//! keeps them linear and reuses the node layout, outputs and restart of the filaments.

use super::resolve_stage;
use tela_core::bc::BcContext;
use tela_core::constraint::Row;
use tela_core::model::BodySpec;
use tela_core::prelude::*;

/// A level of the hierarchy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Level {
    Filament,
    Yarn,
    Column,
    Layer,
}

/// Which ends of the components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Ends {
    Start,
    End,
    #[default]
    Both,
}

impl Ends {
    pub fn list(self) -> &'static [usize] {
        match self {
            Ends::Start => &[0],
            Ends::End => &[1],
            Ends::Both => &[0, 1],
        }
    }
}

/// A direction of a body's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Direction {
    /// D₁: in the fabric plane, across the component.
    Transverse,
    /// D₂: normal to the fabric (e_z for a flat sample).
    Normal,
    /// D₃ = D₁ × D₂: along the component.
    Longitudinal,
}

impl Direction {
    pub fn index(self) -> usize {
        match self {
            Direction::Transverse => 0,
            Direction::Normal => 1,
            Direction::Longitudinal => 2,
        }
    }
}

/// A component (yarn, column, layer) and its filaments.
#[derive(Debug, Clone)]
pub struct Component {
    /// Its path joined with '/', e.g. "weft/column 3/height 2".
    pub key: String,
    pub filaments: Vec<usize>,
    /// Index of its parent in the next level's list (None for layers).
    pub parent: Option<usize>,
    /// Indices of its sub-components (filaments for a yarn).
    pub children: Vec<usize>,
}

/// The components of every level, in order of first appearance among the filaments.
#[derive(Debug, Clone)]
pub struct Tree {
    pub yarns: Vec<Component>,
    pub columns: Vec<Component>,
    pub layers: Vec<Component>,
    /// Yarn of each filament.
    pub yarn_of: Vec<usize>,
}

impl Tree {
    pub fn of(model: &Model) -> Result<Tree> {
        let mut levels: [Vec<Component>; 3] = Default::default();
        let mut yarn_of = Vec::with_capacity(model.filaments.len());
        for (fi, f) in model.filaments.iter().enumerate() {
            if f.path.len() < 3 {
                return Err(Error::model(format!(
                    "hierarchical conditions need filaments with a (layer, column, yarn) path; '{}' has {:?}",
                    f.name, f.path
                )));
            }
            // Level 0 = yarn (path[..3]), 1 = column (path[..2]), 2 = layer (path[..1]).
            let mut child: Option<usize> = None;
            for lv in 0..3 {
                let key = f.path[..3 - lv].join("/");
                let list = &mut levels[lv];
                let idx = match list.iter().position(|c| c.key == key) {
                    Some(i) => i,
                    None => {
                        list.push(Component {
                            key,
                            filaments: Vec::new(),
                            parent: None,
                            children: Vec::new(),
                        });
                        list.len() - 1
                    }
                };
                list[idx].filaments.push(fi);
                match child {
                    None => list[idx].children.push(fi),
                    Some(c) => {
                        if !list[idx].children.contains(&c) {
                            list[idx].children.push(c);
                        }
                    }
                }
                if lv == 0 {
                    yarn_of.push(idx);
                }
                if let Some(c) = child {
                    levels[lv - 1][c].parent = Some(idx);
                }
                child = Some(idx);
            }
        }
        let [yarns, columns, layers] = levels;
        Ok(Tree {
            yarns,
            columns,
            layers,
            yarn_of,
        })
    }
    pub fn level(&self, l: Level) -> &[Component] {
        match l {
            Level::Filament => &[],
            Level::Yarn => &self.yarns,
            Level::Column => &self.columns,
            Level::Layer => &self.layers,
        }
    }
}

/// The level above.
pub fn parent_level(l: Level) -> Option<Level> {
    match l {
        Level::Filament => Some(Level::Yarn),
        Level::Yarn => Some(Level::Column),
        Level::Column => Some(Level::Layer),
        Level::Layer => None,
    }
}

/// The level below.
pub fn child_level(l: Level) -> Option<Level> {
    match l {
        Level::Filament => None,
        Level::Yarn => Some(Level::Filament),
        Level::Column => Some(Level::Yarn),
        Level::Layer => Some(Level::Column),
    }
}

/// Name of the body at end `end` (0 start, 1 end) of the component `key`.
pub fn body_name(key: &str, end: usize) -> String {
    format!("{key}@{}", if end == 0 { "start" } else { "end" })
}

/// A body's master and frame (D₁, D₂, D₃) in `q`.
pub fn frame(m: &Model, q: &[f64], node: usize) -> (Vector3<f64>, [Vector3<f64>; 3]) {
    let d1 = m.director(q, node, 0).expect("bodies have directions");
    let d2 = m.director(q, node, 1).expect("bodies have directions");
    (m.position(q, node), [d1, d2, d1.cross(&d2)])
}

/// First DOF of the centroid of node `n`.
pub fn pos_dof(m: &Model, n: usize) -> usize {
    m.dof(n, m.layout.position)
}

/// The node standing for end `end` of component `index` of level `l`: the filament's end node,
/// or the component's body (which must exist).
pub fn end_node(m: &Model, tree: &Tree, l: Level, index: usize, end: usize) -> Result<usize> {
    match l {
        Level::Filament => {
            let f = &m.filaments[index];
            Ok(if end == 0 {
                f.first_node
            } else {
                f.first_node + f.n_nodes - 1
            })
        }
        _ => m.body(&body_name(&tree.level(l)[index].key, end)),
    }
}

/// Number of components at level `l`.
pub fn count(m: &Model, tree: &Tree, l: Level) -> usize {
    match l {
        Level::Filament => m.filaments.len(),
        _ => tree.level(l).len(),
    }
}

/// Parent of component `index` of level `l`.
pub fn parent_of(tree: &Tree, l: Level, index: usize) -> Option<usize> {
    match l {
        Level::Filament => Some(tree.yarn_of[index]),
        Level::Layer => None,
        _ => tree.level(l)[index].parent,
    }
}

/// Default penalty factor of the constraint conditions (× E r_min).
pub(crate) fn d_penalty() -> f64 {
    100.0
}

fn d_levels() -> Vec<Level> {
    vec![Level::Yarn, Level::Column, Level::Layer]
}

/// The initial twist of the yarns, applied by turning their end bodies.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Twist {
    /// Turns per unit length (0.2 turns/mm = the paper's 200 turns/m).
    pub turns_per_length: f64,
    /// Stage during which it ramps (the first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
    /// How each increment's first guess lets the macro-filaments take the twist: `true`
    /// (default) draws each of them in along the yarn towards its start so that it keeps its
    /// length, and the yarn's end body with their mean — the default holding's kinematics,
    /// each macro-filament's start held along the yarn and its end free in their mean; a
    /// helix of radius ρ at the rate φ' is √(1 + (ρφ')²) longer than its axis, and the turned
    /// guess alone leaves the outer macro-filaments stretched by up to 2 % per increment at
    /// the paper's quarter turn, which Newton then relieves at 0.5 r per iteration. `false`
    /// keeps them at their axial places, for holdings that tie each macro-filament along the
    /// yarn (`Periodic(level: Filament, directions: [..., Longitudinal])`), where the helices
    /// must stretch.
    #[serde(default = "d_draw_in")]
    pub draw_in: bool,
}

fn d_draw_in() -> bool {
    true
}

/// Rigid bodies at both ends of every component of the chosen levels (paper §2.4.2), each
/// placed at the barycentre of its component's filament ends, with D₃ along the component and
/// D₂ normal to the fabric. Their directions are prescribed: fixed, or — for yarns, with
/// `twist` — turned about D₃ by ∓φ/2 at the start and end (φ = 2π · turns_per_length · L).
/// Their positions are free: link them with `Averaged`, `Periodic` and `BodyConditions`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct RigidBodies {
    /// Levels that get bodies.
    #[serde(default = "d_levels")]
    pub levels: Vec<Level>,
    /// Initial twist of the yarns, through their bodies.
    #[serde(default)]
    pub twist: Option<Twist>,
}

impl Validate for RigidBodies {
    fn validate(&self) -> Result<(), ParamError> {
        if self.levels.contains(&Level::Filament) {
            return Err(ParamError::new(
                "levels",
                "filaments have no bodies (their end nodes are the sub-components of a yarn's)",
            ));
        }
        if let Some(t) = &self.twist {
            if !t.turns_per_length.is_finite() {
                return Err(ParamError::new("twist.turns_per_length", "must be finite"));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, RigidBodies);

/// Reference frame of a component: barycentres of its filaments' ends, D₁, D₂, D₃.
fn reference_frame(m: &Model, c: &Component) -> ([Vector3<f64>; 2], [Vector3<f64>; 3]) {
    let mut ends = [Vector3::zeros(); 2];
    for &f in &c.filaments {
        let fil = &m.filaments[f];
        ends[0] += m.position(&m.reference, fil.first_node);
        ends[1] += m.position(&m.reference, fil.first_node + fil.n_nodes - 1);
    }
    for e in &mut ends {
        *e /= c.filaments.len() as f64;
    }
    let t = (ends[1] - ends[0]).normalize();
    let up = if t.cross(&Vector3::z()).norm() > 1e-6 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let d2 = (up - t * t.dot(&up)).normalize();
    let d1 = d2.cross(&t);
    (ends, [d1, d2, t])
}

/// Spins every section of filament `f` about its own normal by one angle ψ, so that its start
/// section's spin follows the yarn's start body (turned by `start_turn` from the reference,
/// about the yarn's axis `axis`): d₁ˢ·g = 0 with g = D₃ × (start_turn d₁⁰), the spin the
/// periodic section frames hold (`Periodic(directors)`, periodic.rs). The twist's guess tilts
/// each section with its helix by the minimal rotation about its radius, which keeps that
/// spin to first order only: at a tilt α a section's d₁ leaves the plane of D₃ and the carried
/// d₁⁰ by (1 − cos α) cos θ sin θ (θ its azimuth in the yarn), so the guess violated the hold by
/// an amount growing with λ·Δλ — on the 2 × 2 cell with 25 macro-filaments per yarn, all of
/// the conditions' 1.9·10² … 1.3·10³ N on the end sections' directors at the first iterates of
/// the first four twist increments. One ψ for the whole filament changes neither its torsion
/// nor the tie of its end frames.
fn spin_with_body(
    m: &Model,
    q: &mut [f64],
    f: usize,
    axis: &Vector3<f64>,
    start_turn: &nalgebra::Rotation3<f64>,
) {
    let fil = &m.filaments[f];
    let normal = |q: &[f64], n: usize| -> Option<(Vector3<f64>, Vector3<f64>)> {
        let d1 = m.director(q, n, 0)?;
        let t = d1.cross(&m.director(q, n, 1)?).try_normalize(1e-300)?;
        Some((d1, t))
    };
    let s = fil.first_node;
    let (Some(d10), Some((d1, t))) = (m.director(&m.reference, s, 0), normal(q, s)) else {
        return;
    };
    let g = axis.cross(&(start_turn * d10));
    let (a, b) = (d1.dot(&g), t.cross(&d1).dot(&g));
    if b.abs() < 1e-12 {
        return;
    }
    let psi = (-a / b).atan();
    if psi == 0.0 {
        return;
    }
    for n in s..s + fil.n_nodes {
        if let Some((_, t)) = normal(q, n) {
            let x = m.position(q, n);
            m.turn_node(q, n, &x, &(t * psi));
        }
    }
}

impl RigidBodies {
    fn levels(&self) -> impl Iterator<Item = Level> + '_ {
        [Level::Yarn, Level::Column, Level::Layer]
            .into_iter()
            .filter(|l| self.levels.contains(l))
    }
}

impl BoundaryCondition for RigidBodies {
    fn check(&self, cx: &BcContext) -> Result<()> {
        if let Some(t) = &self.twist {
            resolve_stage(cx, &t.stage)?;
            if !self.levels.contains(&Level::Yarn) {
                return Err(Error::model(
                    "RigidBodies: a twist needs yarn bodies (levels must include Yarn)",
                ));
            }
        }
        Ok(())
    }
    fn bodies(&self, m: &Model) -> Result<Vec<BodySpec>> {
        m.require_section_frames("RigidBodies")?;
        let tree = Tree::of(m)?;
        let mut out = Vec::new();
        for l in self.levels() {
            for c in tree.level(l) {
                let (ends, d) = reference_frame(m, c);
                for (e, x) in ends.iter().enumerate() {
                    out.push(BodySpec {
                        name: body_name(&c.key, e),
                        position: *x,
                        directions: [d[0], d[1]],
                    });
                }
            }
        }
        Ok(out)
    }
    fn predict(&self, cx: &BcContext, from: &LoadState, to: &LoadState, q: &mut [f64]) {
        let Some(t) = self
            .twist
            .as_ref()
            .filter(|_| self.levels.contains(&Level::Yarn))
        else {
            return;
        };
        let da = to.ramp(t.stage.as_deref(), cx.stages) - from.ramp(t.stage.as_deref(), cx.stages);
        if da == 0.0 {
            return;
        }
        let m = cx.model;
        let tree = Tree::of(m).expect("checked");
        for c in tree.level(Level::Yarn) {
            // The bodies turn about D₃ and the conditions hold the sections' ends about the
            // bodies' positions: the turn's axis is D₃ through them.
            let (ends, d) = reference_frame(m, c);
            let len = (ends[1] - ends[0]).norm();
            let dphi = da * std::f64::consts::TAU * t.turns_per_length * len;
            let at = |e: usize| m.position(q, m.body(&body_name(&c.key, e)).expect("created"));
            let bodies = [at(0), at(1)];
            let drawn =
                super::yarn_twist::turn_yarn(m, q, &c.filaments, &d[2], bodies, dphi, t.draw_in);
            let p = m.dof(
                m.body(&body_name(&c.key, 1)).expect("created"),
                m.layout.position,
            );
            for k in 0..3 {
                q[p + k] += d[2][k] * drawn;
            }
            // The start body's frame after the increment: the reference frame turned by −φ/2.
            let phi = to.ramp(t.stage.as_deref(), cx.stages)
                * std::f64::consts::TAU
                * t.turns_per_length
                * len;
            let start_turn = nalgebra::Rotation3::from_scaled_axis(d[2] * (-0.5 * phi));
            for &f in &c.filaments {
                spin_with_body(m, q, f, &d[2], &start_turn);
            }
        }
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let m = cx.model;
        let tree = Tree::of(m).expect("checked");
        let a = self
            .twist
            .as_ref()
            .map_or(0.0, |t| ls.ramp(t.stage.as_deref(), cx.stages));
        for l in self.levels() {
            for c in tree.level(l) {
                let (ends, _) = reference_frame(m, c);
                let len = (ends[1] - ends[0]).norm();
                for e in 0..2 {
                    let node = m.body(&body_name(&c.key, e)).expect("created");
                    let (_, d) = frame(m, &m.reference, node);
                    let phi = match (&self.twist, l) {
                        (Some(t), Level::Yarn) => {
                            a * std::f64::consts::TAU * t.turns_per_length * len
                        }
                        _ => 0.0,
                    };
                    let half = if e == 0 { -0.5 } else { 0.5 };
                    m.turned_section(node, &(d[2] * (half * phi)), out);
                }
            }
        }
    }
}

/// A condition made of constraint rows (`Averaged`, `Periodic`, `BodyConditions`), enforced by
/// an augmented Lagrangian (`tela_core::constraint`).
pub trait ConstraintRows {
    /// The rows at state `q` — same number, same order at every call.
    fn rows(&self, cx: &BcContext, ls: &LoadState, q: &[f64]) -> Vec<Row>;
    /// Told each converged state (after the multiplier update), for incremental rows.
    fn remember(&self, _q: &[f64]) {}
    /// State of the rows themselves beyond the multipliers (e.g. offsets captured at a stage's
    /// start), for the checkpoint; `None` for rows that have none.
    fn extra_state(&self) -> Option<Vec<f64>> {
        None
    }
    /// Restores [`ConstraintRows::extra_state`] from a checkpoint.
    fn restore_extra(&self, _extra: &[f64]) {}
    /// [`tela_core::bc::BoundaryCondition::predict`]: a first guess that satisfies the rows
    /// (nothing by default).
    fn predict(&self, _cx: &BcContext, _from: &LoadState, _to: &LoadState, _q: &mut [f64]) {}
    /// Loads other than the constraints' (e.g. a force on a body).
    fn other_loads(&self, _cx: &BcContext, _ls: &LoadState, _q: &[f64], _f: &mut [f64]) {}
    /// [`tela_core::bc::BoundaryCondition::ties_directors`].
    fn ties_directors(&self) -> bool {
        false
    }
}

/// Implements `BoundaryCondition` for a [`ConstraintRows`] type with fields `name`,
/// `penalty` (factor × E r_min) and `constraints`; its `check` is `check_rows`.
macro_rules! constraint_condition {
    ($t:ty) => {
        impl tela_core::bc::BoundaryCondition for $t {
            fn label(&self) -> Option<&str> {
                self.name.as_deref()
            }
            fn check(&self, cx: &tela_core::bc::BcContext) -> Result<()> {
                self.check_rows(cx)
            }
            fn predict(
                &self,
                cx: &tela_core::bc::BcContext,
                from: &LoadState,
                to: &LoadState,
                q: &mut [f64],
            ) {
                $crate::bc::hierarchy::ConstraintRows::predict(self, cx, from, to, q);
            }
            fn loads(
                &self,
                cx: &tela_core::bc::BcContext,
                ls: &LoadState,
                q: &[f64],
                f: &mut [f64],
                t: Option<&mut dyn TangentSink>,
            ) {
                use $crate::bc::hierarchy::ConstraintRows;
                let k = tela_core::constraint::Constraints::auto_penalty(cx.model, self.penalty);
                let rows = self.rows(cx, ls, q);
                self.constraints.loads(k, &rows, f, t);
                self.other_loads(cx, ls, q, f);
            }
            fn commit(&self, cx: &tela_core::bc::BcContext, ls: &LoadState, q: &[f64]) {
                use $crate::bc::hierarchy::ConstraintRows;
                let k = tela_core::constraint::Constraints::auto_penalty(cx.model, self.penalty);
                let rows = self.rows(cx, ls, q);
                self.constraints.update(k, &rows);
                self.remember(q);
            }
            /// The multipliers, then any extra state of the rows and its length.
            fn state(&self) -> Vec<f64> {
                use $crate::bc::hierarchy::ConstraintRows;
                let mut s = self.constraints.multipliers();
                if let Some(extra) = self.extra_state() {
                    s.extend_from_slice(&extra);
                    s.push(extra.len() as f64);
                }
                s
            }
            fn ties_directors(&self) -> bool {
                use $crate::bc::hierarchy::ConstraintRows;
                ConstraintRows::ties_directors(self)
            }
            fn restore(&self, state: &[f64], q: &[f64]) -> Result<()> {
                use $crate::bc::hierarchy::ConstraintRows;
                let mut state = state;
                if self.extra_state().is_some() {
                    let n = match state.last() {
                        Some(&n) if n >= 0.0 && n.fract() == 0.0 => n as usize,
                        _ => usize::MAX,
                    };
                    if n >= state.len() {
                        return Err(tela_core::Error::model(
                            "checkpoint: a condition's state lacks the extra state its rows keep",
                        ));
                    }
                    let (rest, extra) = state[..state.len() - 1].split_at(state.len() - 1 - n);
                    self.restore_extra(extra);
                    state = rest;
                }
                self.constraints.set_multipliers(state);
                self.remember(q);
                Ok(())
            }
            fn violation(
                &self,
                cx: &tela_core::bc::BcContext,
                ls: &LoadState,
                q: &[f64],
            ) -> Option<f64> {
                use $crate::bc::hierarchy::ConstraintRows;
                Some(tela_core::constraint::Constraints::violation(
                    &self.rows(cx, ls, q),
                ))
            }
            fn couplings(&self, cx: &tela_core::bc::BcContext) -> Vec<[usize; 2]> {
                use $crate::bc::hierarchy::ConstraintRows;
                let ls = LoadState {
                    stage: 0,
                    stage_name: "",
                    lambda: 0.0,
                };
                tela_core::constraint::Constraints::couplings(
                    &self.rows(cx, &ls, &cx.model.reference),
                    cx.model.layout.per_node,
                )
            }
        }
    };
}
pub(crate) use constraint_condition;

#[cfg(test)]
mod tests {
    use super::*;

    fn model(text: &str) -> Model {
        crate::link();
        tela_core::scenario::parse(text, std::path::Path::new("t"))
            .unwrap()
            .build()
            .unwrap()
    }

    #[test]
    fn the_tree_and_the_bodies_of_an_interlock() {
        let m = model(
            "Scenario(title: \"t\", topology: AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 3, element_length: 1.0),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(), load: Ramp(),
            conditions: [RigidBodies()])",
        );
        let t = Tree::of(&m).unwrap();
        // 2 weft columns (5 + 4 yarns) and 2 warp columns (4 + 3 yarns), two layers.
        assert_eq!(t.yarns.len(), 16);
        assert_eq!(t.columns.len(), 4);
        assert_eq!(t.layers.len(), 2);
        assert!(t.yarns.iter().all(|y| y.filaments.len() == 3));
        assert_eq!(t.columns[0].children.len(), 5);
        // Two bodies per component, after the filaments' nodes.
        assert_eq!(m.bodies.len(), 2 * (16 + 4 + 2));
        assert_eq!(m.bodies[0].node, m.n_filament_nodes());
        // A weft yarn's body: at the barycentre of its filament ends, D₃ along the yarn (y).
        let y0 = &t.yarns[0];
        let b = m.body(&body_name(&y0.key, 1)).unwrap();
        let (x, d) = frame(&m, &m.reference, b);
        let mut c = Vector3::zeros();
        for &f in &y0.filaments {
            let fil = &m.filaments[f];
            c += m.position(&m.reference, fil.first_node + fil.n_nodes - 1) / 3.0;
        }
        assert!((x - c).norm() < 1e-12);
        assert!((d[2] - Vector3::y()).norm() < 1e-12 && (d[1] - Vector3::z()).norm() < 1e-12);
        assert!((d[0].cross(&d[1]) - d[2]).norm() < 1e-12);
    }
    /// The twist's first guess, applied increment after increment from the straight cell with
    /// no equilibrium between them, keeps every part of the hierarchical holding that ties the
    /// sections satisfied: the sections turned about the yarn's axis, tilted with their helices
    /// (one tilt for both end sections of a macro-filament), and spun so that the start
    /// section's spin follows its body. The violation of each part, relative to r, is a computed
    /// oracle: the rows themselves at the guess. Without the shared end tilt the periodic
    /// section frames are violated by 2.7·10⁻³ r at the first increment here, without the spin
    /// by 2.6·10⁻⁴ r, both growing with λ·Δλ (measured by disabling each).
    #[test]
    fn the_twist_guess_keeps_the_holding_satisfied() {
        let text = "Scenario(title: \"t\", topology: AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 7, element_length: 0.5),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(), load: Ramp(),
            conditions: [RigidBodies(twist: (turns_per_length: 0.2)),
                Averaged(level: Yarn, directions: [Normal], rotation: true),
                Averaged(level: Yarn, directions: [Transverse], each: true),
                Periodic(level: Filament, directions: [Transverse, Normal], directors: true),
                Averaged(level: Yarn, ends: Start, directions: [Longitudinal], each: true)])";
        let sc = tela_core::scenario::parse(text, std::path::Path::new("t")).unwrap();
        let m = sc.build().unwrap();
        let stages = vec!["load".to_string()];
        let cx = BcContext {
            model: &m,
            stages: &stages,
        };
        let at = |lambda: f64| LoadState {
            stage: 0,
            stage_name: "load",
            lambda,
        };
        let r = m.filaments[0].section.radius;
        let mut q = m.reference.clone();
        let steps = 8;
        for k in 0..steps {
            let (from, to) = (
                at(k as f64 / steps as f64),
                at((k + 1) as f64 / steps as f64),
            );
            for c in &sc.conditions {
                c.check(&cx).unwrap();
                c.commit(&cx, &from, &q);
            }
            for c in &sc.conditions {
                c.predict(&cx, &from, &to, &mut q);
            }
            let mut pres = Vec::new();
            for c in &sc.conditions {
                c.prescribed(&cx, &to, &mut pres);
            }
            for (d, v) in pres {
                q[d] = v;
            }
            for c in &sc.conditions[1..] {
                let v = c.violation(&cx, &to, &q).unwrap() / r;
                assert!(
                    v < 1e-9,
                    "increment {}: {} violated by {v:.2e} r",
                    k + 1,
                    c.plugin_name()
                );
            }
        }
        // The guess did twist the yarns: an outer macro-filament's end section turned by
        // φ/2 = π about the yarn axis (yarns 5 mm long, 0.2 turns/mm: one turn end to end),
        // tilted with its helix.
        let f = &m.filaments[1];
        let n = f.first_node + f.n_nodes - 1;
        let d0 = m.director(&m.reference, n, 1).unwrap();
        let d = m.director(&q, n, 1).unwrap();
        assert!(
            d0.dot(&d) < -0.9,
            "end director not turned by π: {}",
            d0.dot(&d)
        );
    }
}

#[cfg(test)]
mod consistency {
    use super::*;
    use tela_core::model::DofKind;

    struct Dense(usize, Vec<f64>);
    impl TangentSink for Dense {
        fn add(&mut self, i: usize, j: usize, v: f64) {
            self.1[i * self.0 + j] += v;
        }
    }

    /// The stiffness each constraint condition adds is −∂f/∂q (central differences on the free
    /// DOFs: the bodies' directions are prescribed), at a perturbed state — for the director
    /// beam, and for the rod, whose periodic section frames are rows with a curvature (exact at
    /// θ = 0, where the rod's update keeps its nodes: the state is perturbed through the stored
    /// orientations, which are not unknowns).
    #[test]
    fn constraint_tangents_match_finite_differences() {
        for beam in ["EnhancedDirectorBeam()", "SimoReissnerRod()"] {
            constraint_tangents_match(beam);
        }
    }

    fn constraint_tangents_match(beam: &str) {
        crate::link();
        let text = format!("Scenario(title: \"t\", topology: AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 3, element_length: 2.5),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: {beam}, load: Ramp(),
            conditions: [RigidBodies(twist: (turns_per_length: 0.05)),
                Averaged(level: Yarn, directions: [Transverse, Normal], rotation: true),
                Averaged(level: Column, directions: [Normal, Transverse], each: true),
                Periodic(level: Filament, directions: [Transverse, Normal, Longitudinal], directors: true),
                Periodic(level: Yarn), Periodic(level: Layer),
                BodyConditions(level: Yarn, ends: End, fixed: [Longitudinal], force: (0.1, 0.2, 0.3))])");
        let sc = tela_core::scenario::parse(&text, std::path::Path::new("t")).unwrap();
        let m = sc.build().unwrap();
        let stages = vec!["load".to_string()];
        let cx = BcContext {
            model: &m,
            stages: &stages,
        };
        let ls = LoadState {
            stage: 0,
            stage_name: "load",
            lambda: 0.7,
        };
        let mut q = m.reference.clone();
        let mut pres = Vec::new();
        for c in &sc.conditions {
            c.check(&cx).unwrap();
            c.prescribed(&cx, &ls, &mut pres);
        }
        let mut fixed: std::collections::HashSet<usize> = pres.iter().map(|p| p.0).collect();
        fixed.extend(m.state_dofs());
        for (d, v) in &pres {
            q[*d] = *v;
        }
        if let (Some(t), Some(o)) = (m.layout.rotation, m.layout.orientation) {
            for n in 0..m.n_filament_nodes() {
                let w = Vector3::from_fn(|k, _| {
                    0.05 * (((n * 3 + k) * 7919 % 101) as f64 / 101.0 - 0.5)
                });
                let (b, p) = (m.dof(n, o), m.layout.per_node);
                let c = tela_core::rotation::compose(&w, &q[b..b + 4]);
                q[b..b + 4].copy_from_slice(&c);
                assert_eq!(q[n * p + t], 0.0);
            }
        }
        let theta = |i: usize| matches!(m.layout.kind(i % m.layout.per_node), DofKind::Rotation(_));
        for (i, v) in q.iter_mut().enumerate() {
            if !fixed.contains(&i) && !theta(i) {
                *v += 0.01 * ((i * 7919 % 101) as f64 / 101.0 - 0.5);
            }
        }
        let n = q.len();
        for c in &sc.conditions {
            c.commit(&cx, &ls, &m.reference);
            let mut k = Dense(n, vec![0.0; n * n]);
            let mut f = vec![0.0; n];
            c.loads(&cx, &ls, &q, &mut f, Some(&mut k));
            let h = 1e-6;
            let mut worst: f64 = 0.0;
            let scale = k.1.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1e-30);
            for j in (0..n).filter(|j| !fixed.contains(j)) {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
                c.loads(&cx, &ls, &qp, &mut fp, None);
                c.loads(&cx, &ls, &qm, &mut fm, None);
                for i in (0..n).filter(|i| !fixed.contains(i)) {
                    let fd = -(fp[i] - fm[i]) / (2.0 * h);
                    worst = worst.max((fd - k.1[i * n + j]).abs() / scale);
                }
            }
            assert!(
                worst < 1e-6,
                "{beam} {}: tangent error {worst:.2e}",
                c.plugin_name()
            );
        }
    }
}

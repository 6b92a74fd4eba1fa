//! The columns of a layer close up as the yarns that cross them shrink.
//!
//! In the paper's holding (§4.2) every yarn is held at its start and pulled by a small tension
//! at its end, so that it shrinks by its crimp. The columns it crosses must then close up with
//! it: in a periodic fabric the columns of a layer are a fixed fraction of the crossing yarns'
//! period apart. Held rigidly in place across (`Averaged(level: Layer, directions:
//! [Transverse], each: true)`), they do not, and the whole shrinkage of a crossing yarn is taken
//! at the cell's border next to its free end: the binders of a thick interlock, 4–6 % shorter
//! once crimped, end right over the last column of wefts instead of half a spacing beyond it,
//! where their periodic end (the height and slope of their start) is imposed — and push through
//! those wefts.
//!
//! Here every end of every sub-component (column) of a component (layer) keeps, in the
//! direction D₁ across it, its reference place between the mean start S̄ and the mean end Ē
//! of the yarns that run along D₁ (their end bodies):
//!
//! (x_a − S̄)·D₁ = c_a (Ē − S̄)·D₁ / L⁰,  c_a = (x_a⁰ − S̄⁰)·D₁,  L⁰ = (Ē⁰ − S̄⁰)·D₁,
//!
//! linear in the DOFs; at the reference it holds exactly. The crossing yarns' starts are held,
//! so the columns close up towards them in proportion to their place, as a homogeneous
//! contraction of the cell along D₁ by the crossing yarns' mean shrinkage.

use super::hierarchy::{
    body_name, child_level, constraint_condition, end_node, frame, pos_dof, ConstraintRows, Level,
    Tree,
};
use std::sync::OnceLock;
use tela_core::bc::BcContext;
use tela_core::constraint::{Constraints, Row, RowBuilder};
use tela_core::prelude::*;

fn d_level() -> Level {
    Level::Layer
}

/// Every column's ends keep their place across the layer between the mean start and the mean
/// end of the yarns that cross them, so that the columns close up as those yarns shrink.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct CrossingShrinkage {
    /// Name for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// The parent level whose sub-components follow: Layer (its columns, default) or Column
    /// (its yarns).
    #[serde(default = "d_level")]
    pub level: Level,
    /// Penalty factor of the augmented Lagrangian (× E r_min).
    #[serde(default = "super::hierarchy::d_penalty")]
    pub penalty: f64,
    #[serde(skip)]
    constraints: Constraints,
    #[serde(skip)]
    tree: OnceLock<Tree>,
}

impl Validate for CrossingShrinkage {
    fn validate(&self) -> Result<(), ParamError> {
        if !matches!(self.level, Level::Layer | Level::Column) {
            return Err(ParamError::new("level", "is Layer or Column"));
        }
        positive("penalty", self.penalty)
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, CrossingShrinkage);

/// The start and end bodies of the yarns that run along `d` (within 8°).
fn crossing_yarns(m: &Model, tree: &Tree, d: &Vector3<f64>) -> Result<Vec<[usize; 2]>> {
    let mut out = Vec::new();
    for y in &tree.yarns {
        let ends = [0, 1].map(|e| m.body(&body_name(&y.key, e)));
        let [Ok(s), Ok(e)] = ends else {
            continue;
        };
        let along = frame(m, &m.reference, s).1[2];
        if along.dot(d).abs() > 0.99 {
            out.push([s, e]);
        }
    }
    Ok(out)
}

impl CrossingShrinkage {
    fn tree(&self, m: &Model) -> &Tree {
        self.tree.get_or_init(|| Tree::of(m).expect("checked"))
    }
    fn check_rows(&self, cx: &BcContext) -> Result<()> {
        let m = cx.model;
        let tree = Tree::of(m)?;
        let sub = child_level(self.level).expect("Layer or Column");
        for c in tree.level(self.level) {
            for e in 0..2 {
                let b = m.body(&body_name(&c.key, e))?;
                for &s in &c.children {
                    end_node(m, &tree, sub, s, e)?;
                }
                let d = frame(m, &m.reference, b).1[0];
                let yarns = crossing_yarns(m, &tree, &d)?;
                if yarns.is_empty() {
                    return Err(Error::model(format!(
                        "CrossingShrinkage: no yarn runs across '{}' (along its D₁ = {:.3?}) for its columns to follow",
                        c.key,
                        d.as_slice()
                    )));
                }
            }
        }
        Ok(())
    }
}

/// The nodes that move with sub-component `index` of level `l`: its filaments' nodes and the
/// bodies of it and of every component below it.
fn nodes_of(m: &Model, tree: &Tree, l: Level, index: usize) -> Vec<usize> {
    let c = &tree.level(l)[index];
    let mut nodes: Vec<usize> = c
        .filaments
        .iter()
        .flat_map(|&f| {
            let fil = &m.filaments[f];
            fil.first_node..fil.first_node + fil.n_nodes
        })
        .collect();
    let mut stack = vec![(l, index)];
    while let Some((l, i)) = stack.pop() {
        let c = &tree.level(l)[i];
        nodes.extend((0..2).filter_map(|e| m.body(&body_name(&c.key, e)).ok()));
        if let Some(below) = child_level(l).filter(|&b| b != Level::Filament) {
            stack.extend(c.children.iter().map(|&k| (below, k)));
        }
    }
    nodes
}

impl ConstraintRows for CrossingShrinkage {
    /// Each sub-component translated rigidly along D₁ by the mean of its two ends' violations,
    /// after the conditions before it have made their guesses: when a twist's first guess
    /// draws the crossing yarns in, the columns close up with them in the guess instead of in
    /// Newton's corrections (which the globalisation bounds: the paper's cell's second twist
    /// increment spent 14 damped iterations removing 0.03 mm of these rows).
    fn predict(&self, cx: &BcContext, _from: &LoadState, to: &LoadState, q: &mut [f64]) {
        let m = cx.model;
        let tree = self.tree(m);
        let sub = child_level(self.level).expect("Layer or Column");
        let rows = self.rows(cx, to, q);
        let mut row = 0;
        for c in tree.level(self.level) {
            let n = c.children.len();
            let d = frame(m, q, m.body(&body_name(&c.key, 0)).expect("checked")).1[0];
            for (k, &s) in c.children.iter().enumerate() {
                // Rows: the component's starts, then its ends.
                let v = 0.5 * (rows[row + k].value + rows[row + n + k].value);
                let shift = -d * v;
                for node in nodes_of(m, tree, sub, s) {
                    let p = pos_dof(m, node);
                    for i in 0..3 {
                        q[p + i] += shift[i];
                    }
                }
            }
            row += 2 * n;
        }
    }
    fn rows(&self, cx: &BcContext, _ls: &LoadState, q: &[f64]) -> Vec<Row> {
        let m = cx.model;
        let r0 = &m.reference;
        let tree = self.tree(m);
        let sub = child_level(self.level).expect("Layer or Column");
        let mut rows = Vec::new();
        for c in tree.level(self.level) {
            for e in 0..2 {
                let b = m.body(&body_name(&c.key, e)).expect("checked");
                let d = frame(m, q, b).1[0];
                let d0 = frame(m, r0, b).1[0];
                let yarns = crossing_yarns(m, tree, &d0).expect("checked");
                let w = 1.0 / yarns.len() as f64;
                let mean = |k: usize| -> Vector3<f64> {
                    yarns.iter().map(|y| m.position(r0, y[k]) * w).sum()
                };
                let (s0, e0) = (mean(0), mean(1));
                let l0 = (e0 - s0).dot(&d0);
                for &s in &c.children {
                    let a = end_node(m, tree, sub, s, e).expect("checked");
                    let t = (m.position(r0, a) - s0).dot(&d0) / l0;
                    // (x_a − S̄)·D₁ − t (Ē − S̄)·D₁ = 0.
                    let mut rb = RowBuilder::new(q);
                    rb.add_vec(pos_dof(m, a), &d);
                    for y in &yarns {
                        rb.add_vec(pos_dof(m, y[0]), &(-d * (w * (1.0 - t))));
                        rb.add_vec(pos_dof(m, y[1]), &(-d * (w * t)));
                    }
                    rows.push(rb.finish());
                }
            }
        }
        rows
    }
}

constraint_condition!(CrossingShrinkage);

#[cfg(test)]
mod tests {
    use super::*;

    /// On a 2 × 2 interlock cell: at the reference every row vanishes; when the warps shrink
    /// (their end bodies drawn in by δ along x), a weft column's end that stays in place
    /// violates its row by exactly t δ (t its reference place between the warps' ends), and
    /// one moved by −t δ satisfies it again — the homogeneous contraction.
    #[test]
    fn columns_keep_their_place_between_the_crossing_yarns_ends() {
        crate::link();
        let m = tela_core::scenario::parse(
            "Scenario(title: \"t\", topology: AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 1, element_length: 1.0),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(), load: Ramp(),
            conditions: [RigidBodies()])",
            std::path::Path::new("t"),
        )
        .unwrap()
        .build()
        .unwrap();
        let c = CrossingShrinkage {
            name: None,
            level: Level::Layer,
            penalty: 100.0,
            constraints: Default::default(),
            tree: OnceLock::new(),
        };
        let stages = ["s".to_string()];
        let cx = BcContext {
            model: &m,
            stages: &stages,
        };
        c.check_rows(&cx).unwrap();
        let ls = LoadState {
            stage: 0,
            stage_name: "s",
            lambda: 0.0,
        };
        let tree = Tree::of(&m).unwrap();
        let rows = c.rows(&cx, &ls, &m.reference);
        // Two layers × two columns × two ends.
        assert_eq!(rows.len(), 8);
        assert!(rows.iter().all(|r| r.value.abs() < 1e-12));
        // The warps (along x) shrink by δ at their ends.
        let delta = 0.3;
        let mut q = m.reference.clone();
        for y in tree.yarns.iter().filter(|y| y.key.starts_with("warp")) {
            let e = m.body(&body_name(&y.key, 1)).unwrap();
            q[pos_dof(&m, e)] -= delta;
        }
        let lx = 2.0 * 2.5;
        let rows = c.rows(&cx, &ls, &q);
        let wefts: Vec<&super::super::hierarchy::Component> = tree
            .columns
            .iter()
            .filter(|c| c.key.starts_with("weft"))
            .collect();
        assert_eq!(wefts.len(), 2);
        for (k, col) in wefts.iter().enumerate() {
            let b = m.body(&body_name(&col.key, 0)).unwrap();
            let t = m.position(&m.reference, b).x / lx;
            assert!((t - (k as f64 + 0.5) / 2.0).abs() < 1e-12);
            // The weft layer's rows come first (its columns are the first components), its
            // starts then its ends: row 2e + k is column k's end e.
            // D₁ of the weft layer is ±e_x (D₁ = D₂ × D₃, D₃ = e_y): the row is t δ along it.
            let d1x = frame(&m, &m.reference, b).1[0].x;
            for e in 0..2 {
                let v = rows[2 * e + k].value;
                let expected = t * delta * d1x;
                assert!((v - expected).abs() < 1e-12, "row {v}, expected {expected}");
            }
            for e in 0..2 {
                let b = m.body(&body_name(&col.key, e)).unwrap();
                q[pos_dof(&m, b)] -= t * delta;
            }
        }
        let rows = c.rows(&cx, &ls, &q);
        assert!(rows[..4].iter().all(|r| r.value.abs() < 1e-12));
        // The first guess does the same: from the warps shrunk alone, every row vanishes and
        // each weft column moves rigidly, its filaments and its yarns' bodies with it.
        let mut shrunk = m.reference.clone();
        for y in tree.yarns.iter().filter(|y| y.key.starts_with("warp")) {
            let e = m.body(&body_name(&y.key, 1)).unwrap();
            shrunk[pos_dof(&m, e)] -= delta;
        }
        let before = shrunk.clone();
        ConstraintRows::predict(&c, &cx, &ls, &ls, &mut shrunk);
        let rows = c.rows(&cx, &ls, &shrunk);
        assert!(rows.iter().all(|r| r.value.abs() < 1e-12));
        for (k, col) in wefts.iter().enumerate() {
            let t = (k as f64 + 0.5) / 2.0;
            let yarn = &tree.yarns[col.children[0]];
            let f = &m.filaments[yarn.filaments[0]];
            for n in [f.first_node, f.first_node + f.n_nodes / 2] {
                let moved = m.position(&shrunk, n) - m.position(&before, n);
                assert!(
                    (moved - Vector3::new(-t * delta, 0.0, 0.0)).norm() < 1e-12,
                    "{moved:?}"
                );
            }
            let body = m.body(&body_name(&yarn.key, 1)).unwrap();
            assert!(
                (m.position(&shrunk, body).x - m.position(&before, body).x + t * delta).abs()
                    < 1e-12
            );
        }
        // The warps (and their columns) stay where they were.
        for y in tree.yarns.iter().filter(|y| y.key.starts_with("warp")) {
            let f = &m.filaments[y.filaments[0]];
            let moved = m.position(&shrunk, f.first_node) - m.position(&before, f.first_node);
            assert!(moved.norm() < 1e-12, "{moved:?}");
        }
    }
}

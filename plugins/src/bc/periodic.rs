//! Periodic conditions (paper §2.4.4): the displacements at one end of a component equal those
//! at the opposite end — measured in the frames of the parent's end bodies, so that the
//! condition holds in the moving frames (a twisted yarn's filaments are periodic in the turned
//! frames) — and, for macro-filaments, so do the section frames: the end sections turn alike.
//!
//! Per component and chosen direction Dᵢ (of the parent's bodies):
//! (x_e − M_e)·Dᵢᵉ − (x_s − M_s)·Dᵢˢ = its reference value. For macro-filaments with
//! `directors`, the end sections' frames, each seen in its body's frame, are tied
//! (`Model::frame_tie`, `tela_core::frames`): on director DOFs the six components of the two
//! directors are equal at both ends, r·[(dⱼᵉ·Dᵢᵉ) − (dⱼˢ·Dᵢˢ)] = reference; on rotational DOFs
//! the sections' turns from the reference are equal, r·axial(Qₑ Qₛᵀ) = 0 (three rows, exact at
//! convergence). Since a filament free to turn at both ends alike could spin rigidly about its
//! axis (a zero-energy mode), the spin of its start section is held to the body's:
//! r·(d₁ˢ·g) = 0 with g = D₃ × d₁⁰ carried in the body frame (`Model::director_row`).
//! Layers (no parent) are periodic in their own fixed reference frame.

use super::hierarchy::{
    body_name, constraint_condition, count, end_node, frame, parent_level, parent_of, pos_dof,
    ConstraintRows, Direction, Level, Tree,
};
use std::sync::OnceLock;
use tela_core::bc::BcContext;
use tela_core::constraint::{Constraints, Row, RowBuilder};
use tela_core::frames::FramedSection;
use tela_core::prelude::*;

fn d_dirs() -> Vec<Direction> {
    vec![Direction::Transverse, Direction::Normal]
}

/// Opposite ends of every component of `level` move alike in the chosen directions of the
/// parent's body frames; macro-filaments can also have periodic section frames.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Periodic {
    /// Name for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Filament (macro-filament ends, relative to the yarn's bodies), Yarn, Column or Layer.
    pub level: Level,
    /// Directions of the parent's frames.
    #[serde(default = "d_dirs")]
    pub directions: Vec<Direction>,
    /// Macro-filaments only: periodic section frames — the directors, or the rotations of a
    /// model with rotational DOFs — and the spin of the start section held to the body's.
    #[serde(default)]
    pub directors: bool,
    /// Penalty factor of the augmented Lagrangian (× E r_min): large enough that the lag of the
    /// multipliers (updated once per increment) leaves violations of 10⁻⁴ r or less.
    #[serde(default = "super::hierarchy::d_penalty")]
    pub penalty: f64,
    #[serde(skip)]
    constraints: Constraints,
    #[serde(skip)]
    tree: OnceLock<Tree>,
}

impl Validate for Periodic {
    fn validate(&self) -> Result<(), ParamError> {
        if self.directors && self.level != Level::Filament {
            return Err(ParamError::new(
                "directors",
                "only macro-filaments have directors (level: Filament)",
            ));
        }
        if self.directions.is_empty() && !self.directors {
            return Err(ParamError::new("directions", "give at least one direction"));
        }
        positive("penalty", self.penalty)
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Periodic);

/// Master node (if any) and the frame at each end of component `i` of level `l`.
type EndFrame = (Option<usize>, [Vector3<f64>; 3]);

impl Periodic {
    fn tree(&self, m: &Model) -> &Tree {
        self.tree.get_or_init(|| Tree::of(m).expect("checked"))
    }
    fn check_rows(&self, cx: &BcContext) -> Result<()> {
        let m = cx.model;
        if self.directors {
            m.require_section_frames("Periodic(directors: true)")?;
        }
        let tree = Tree::of(m)?;
        for i in 0..count(m, &tree, self.level) {
            for e in 0..2 {
                end_node(m, &tree, self.level, i, e)?;
                if let (Some(pl), Some(p)) =
                    (parent_level(self.level), parent_of(&tree, self.level, i))
                {
                    m.body(&body_name(&tree.level(pl)[p].key, e))?;
                }
            }
        }
        Ok(())
    }
    /// The parent's body (or none) and frame at end `e`, in `q`.
    fn parent_frame(&self, m: &Model, tree: &Tree, i: usize, e: usize, q: &[f64]) -> EndFrame {
        match (parent_level(self.level), parent_of(tree, self.level, i)) {
            (Some(pl), Some(p)) => {
                let b = m
                    .body(&body_name(&tree.level(pl)[p].key, e))
                    .expect("checked");
                (Some(b), frame(m, q, b).1)
            }
            // A layer: its own end body's reference frame, fixed.
            _ => {
                let b = end_node(m, tree, self.level, i, e).expect("checked");
                (None, frame(m, &m.reference, b).1)
            }
        }
    }
}

impl ConstraintRows for Periodic {
    fn ties_directors(&self) -> bool {
        self.directors
    }
    fn rows(&self, cx: &BcContext, _ls: &LoadState, q: &[f64]) -> Vec<Row> {
        let m = cx.model;
        let tree = self.tree(m);
        let r0 = &m.reference;
        let mut rows = Vec::new();
        for i in 0..count(m, tree, self.level) {
            let x = [0, 1].map(|e| end_node(m, tree, self.level, i, e).expect("checked"));
            let pf = [0, 1].map(|e| self.parent_frame(m, tree, i, e, q));
            let pf0 = [0, 1].map(|e| self.parent_frame(m, tree, i, e, r0));
            // (x − M)·D at the reference, for each end.
            let rel0 = |e: usize, v: Vector3<f64>| {
                let mm = pf0[e].0.map_or(Vector3::zeros(), |b| m.position(r0, b));
                (m.position(r0, x[e]) - mm).dot(&v)
            };
            for dir in &self.directions {
                let k = dir.index();
                let mut rb = RowBuilder::new(q);
                for (e, sign) in [(1, 1.0), (0, -1.0)] {
                    let d = pf[e].1[k] * sign;
                    rb.add_vec(pos_dof(m, x[e]), &d);
                    if let Some(b) = pf[e].0 {
                        rb.add_vec(pos_dof(m, b), &(-d));
                    }
                }
                rb.constant(-(rel0(1, pf0[1].1[k]) - rel0(0, pf0[0].1[k])));
                rows.push(rb.finish());
            }
            if self.directors {
                // The end sections' frames, each in its parent's body frame (the model writes
                // the tie for its DOFs: director components, or rotations).
                let r = m.filaments[i].section.radius;
                let at = |e: usize| FramedSection {
                    node: x[e],
                    frame: Matrix3::from_columns(&pf[e].1),
                    frame0: Matrix3::from_columns(&pf0[e].1),
                };
                rows.extend(m.frame_tie(q, &at(0), &at(1), r));
                // The spin of the start section follows the body frame.
                let d10 = m.director(r0, x[0], 0).expect("section frames");
                let carried: Vector3<f64> =
                    (0..3).map(|k| pf[0].1[k] * d10.dot(&pf0[0].1[k])).sum();
                let g = pf[0].1[2].cross(&carried);
                rows.push(m.director_row(q, x[0], 0, &g, r));
            }
        }
        rows
    }
}

constraint_condition!(Periodic);

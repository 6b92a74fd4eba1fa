//! Averaged conditions (paper eqs. 7–8): the ends of the sub-components of a component follow
//! the rigid body at the component's end *in average*, so that they can rearrange — yarn
//! sections deform, the yarns of a column misalign, the columns of a layer shift.
//!
//! * eq. 7, per chosen direction Dᵢ of the parent's body frame:
//!   (1/N) Σₐ (xₐ − M)·Dᵢ = its reference value;
//! * eq. 8 (`rotation: true`), about the parent's axis D₃: the mean increment of rotation of
//!   the sub-component ends equals the body's (its twist increment, zero otherwise). Written
//!   per increment from the converged state n: each end a contributes ((xₐ − M) − vₐ)·ôₐ/ρₐ with
//!   vₐ = ΔR (xₐⁿ − Mⁿ) its rigidly turned radius, ρₐ its length across D₃ and ôₐ = D₃ × vₐ/ρₐ
//!   the orthoradial direction (the paper's d_a^ortho); ends on the axis are left out;
//! * `each: true` ties every end to the body in those directions instead of their barycentre
//!   (a rigid link, for directions in which nothing else would hold the sub-components).

use super::hierarchy::{
    body_name, child_level, constraint_condition, end_node, frame, pos_dof, ConstraintRows,
    Direction, Ends, Level, Tree,
};
use std::sync::OnceLock;
use tela_core::bc::BcContext;
use tela_core::constraint::{Constraints, Memory, Row, RowBuilder};
use tela_core::prelude::*;

fn d_dirs() -> Vec<Direction> {
    vec![Direction::Transverse, Direction::Normal]
}

/// The ends of the sub-components of every component of `level` follow, in average (eq. 7),
/// its end bodies in the chosen directions; with `rotation`, their mean rotation increment
/// about the component's axis follows the body's (eq. 8).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Averaged {
    /// Name for reports.
    #[serde(default)]
    pub name: Option<String>,
    /// The parent level: Yarn (its macro-filaments' ends), Column (its yarns' bodies) or Layer
    /// (its columns' bodies). Its bodies and the sub-components' must exist (`RigidBodies`).
    pub level: Level,
    /// Which ends.
    #[serde(default)]
    pub ends: Ends,
    /// Directions of the body frame in which the barycentre follows the master.
    #[serde(default = "d_dirs")]
    pub directions: Vec<Direction>,
    /// Also the mean rotation increment about the axis D₃ (eq. 8).
    #[serde(default)]
    pub rotation: bool,
    /// Every end follows the master (a rigid link) instead of their barycentre.
    #[serde(default)]
    pub each: bool,
    /// Penalty factor of the augmented Lagrangian (× E r_min): large enough that the lag of the
    /// multipliers (updated once per increment) leaves violations of 10⁻⁴ r or less.
    #[serde(default = "super::hierarchy::d_penalty")]
    pub penalty: f64,
    #[serde(skip)]
    constraints: Constraints,
    #[serde(skip)]
    committed: Memory,
    #[serde(skip)]
    tree: OnceLock<Tree>,
}

impl Validate for Averaged {
    fn validate(&self) -> Result<(), ParamError> {
        if self.level == Level::Filament {
            return Err(ParamError::new(
                "level",
                "is the parent level: Yarn, Column or Layer",
            ));
        }
        if self.directions.is_empty() && !self.rotation {
            return Err(ParamError::new(
                "directions",
                "give at least one direction (or rotation: true)",
            ));
        }
        positive("penalty", self.penalty)
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Averaged);

impl Averaged {
    fn tree(&self, m: &Model) -> &Tree {
        self.tree.get_or_init(|| Tree::of(m).expect("checked"))
    }
    fn check_rows(&self, cx: &BcContext) -> Result<()> {
        let m = cx.model;
        let tree = Tree::of(m)?;
        let sub = child_level(self.level).expect("not Filament");
        for c in tree.level(self.level) {
            for &e in self.ends.list() {
                m.body(&body_name(&c.key, e))?;
                for &s in &c.children {
                    end_node(m, &tree, sub, s, e)?;
                }
            }
        }
        Ok(())
    }
}

impl ConstraintRows for Averaged {
    fn remember(&self, q: &[f64]) {
        if self.rotation {
            self.committed.set(q);
        }
    }
    fn rows(&self, cx: &BcContext, _ls: &LoadState, q: &[f64]) -> Vec<Row> {
        let m = cx.model;
        let tree = self.tree(m);
        let sub = child_level(self.level).expect("not Filament");
        let committed: std::borrow::Cow<[f64]> = if self.rotation && !self.committed.is_empty() {
            std::borrow::Cow::Owned(self.committed.get())
        } else {
            std::borrow::Cow::Borrowed(&m.reference)
        };
        let rmin = m
            .filaments
            .iter()
            .map(|f| f.section.radius)
            .fold(f64::INFINITY, f64::min);
        let mut rows = Vec::new();
        for c in tree.level(self.level) {
            for &e in self.ends.list() {
                let b = m.body(&body_name(&c.key, e)).expect("checked");
                let (_, d) = frame(m, q, b);
                let (mr, dr) = frame(m, &m.reference, b);
                let subs: Vec<usize> = c
                    .children
                    .iter()
                    .map(|&s| end_node(m, tree, sub, s, e).expect("checked"))
                    .collect();
                let groups: Vec<&[usize]> = if self.each {
                    subs.chunks(1).collect()
                } else {
                    vec![&subs[..]]
                };
                for g in groups {
                    for dir in &self.directions {
                        let i = dir.index();
                        let w = 1.0 / g.len() as f64;
                        let mut rb = RowBuilder::new(q);
                        let mut reference = 0.0;
                        for &a in g {
                            rb.add_vec(pos_dof(m, a), &(d[i] * w));
                            reference += w * (m.position(&m.reference, a) - mr).dot(&dr[i]);
                        }
                        rb.add_vec(pos_dof(m, b), &(-d[i]));
                        rb.constant(-reference);
                        rows.push(rb.finish());
                    }
                }
                if self.rotation {
                    // eq. 8 about D₃, from the converged state.
                    let (mn, dn) = frame(m, &committed, b);
                    let rot = nalgebra::Matrix3::from_columns(&d)
                        * nalgebra::Matrix3::from_columns(&dn).transpose();
                    let axis = d[2];
                    let on_axis = |a: usize| {
                        let v = m.position(&m.reference, a) - mr;
                        (v - dr[2] * dr[2].dot(&v)).norm() < 0.05 * rmin
                    };
                    let off: Vec<usize> = subs.iter().copied().filter(|&a| !on_axis(a)).collect();
                    if off.is_empty() {
                        continue;
                    }
                    let mean_rho = off
                        .iter()
                        .map(|&a| {
                            let v = m.position(&m.reference, a) - mr;
                            (v - dr[2] * dr[2].dot(&v)).norm()
                        })
                        .sum::<f64>()
                        / off.len() as f64;
                    let w = mean_rho / off.len() as f64;
                    let mut rb = RowBuilder::new(q);
                    for &a in &off {
                        let v = rot * (m.position(&committed, a) - mn);
                        let vp = v - axis * axis.dot(&v);
                        let rho = vp.norm().max(1e-3 * rmin);
                        let o = axis.cross(&vp) / rho;
                        // ((xₐ − M) − vₐ)·ô/ρ with vₐ·ô = 0.
                        rb.add_vec(pos_dof(m, a), &(o * (w / rho)));
                        rb.add_vec(pos_dof(m, b), &(-o * (w / rho)));
                    }
                    rows.push(rb.finish());
                }
            }
        }
        rows
    }
}

constraint_condition!(Averaged);

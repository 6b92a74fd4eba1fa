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
//!   (a rigid link, for directions in which nothing else would hold the sub-components);
//! * `each_from: "stage"` holds their barycentre before that stage and, from its start on,
//!   every end at the offset (xₐ − M)·Dᵢ it has then — the converged state the stage starts
//!   from. The paper's twist draws each macro-filament in along its yarn by its own helix's
//!   length, so a rigid link at the reference offsets would stretch the outer helices by
//!   several per cent; anchored after the twist, the link keeps the twisted yarn's ends as the
//!   twist left them and stops an outer macro-filament from being drawn in beyond its
//!   yarn-mates afterwards (at the corners of a cell, where the other family's free ends push
//!   it sideways). The anchors are part of the condition's checkpoint state.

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
    /// From the start of this stage on, every end follows the master at the offset it has at
    /// that stage's start (before it, their barycentre follows at its reference offset).
    #[serde(default)]
    pub each_from: Option<String>,
    /// Penalty factor of the augmented Lagrangian (× E r_min): large enough that the lag of the
    /// multipliers (updated once per increment) leaves violations of 10⁻⁴ r or less.
    #[serde(default = "super::hierarchy::d_penalty")]
    pub penalty: f64,
    #[serde(skip)]
    constraints: Constraints,
    #[serde(skip)]
    committed: Memory,
    /// `each_from`'s offsets, one per (component, end, direction, sub-component) in the rows'
    /// order; empty until the stage starts.
    #[serde(skip)]
    anchors: Memory,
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
        if self.each_from.is_some() && (self.each || self.rotation) {
            return Err(ParamError::new(
                "each_from",
                "ties every end from a stage on: leave `each` false (it ties them from the start) and give the rotation (eq. 8) its own condition",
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
        if let Some(stage) = &self.each_from {
            if !cx.stages.iter().any(|s| s == stage) {
                return Err(Error::model(format!(
                    "Averaged: each_from: the load case has no stage named {stage:?} (its stages: {})",
                    cx.stages.join(", ")
                )));
            }
        }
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

impl Averaged {
    /// Per (component, end), in the rows' order: the end body and the sub-components' end
    /// nodes.
    fn groups(&self, m: &Model) -> Vec<(usize, Vec<usize>)> {
        let tree = self.tree(m);
        let sub = child_level(self.level).expect("not Filament");
        let mut out = Vec::new();
        for c in tree.level(self.level) {
            for &e in self.ends.list() {
                let b = m.body(&body_name(&c.key, e)).expect("checked");
                let subs = c
                    .children
                    .iter()
                    .map(|&s| end_node(m, tree, sub, s, e).expect("checked"))
                    .collect();
                out.push((b, subs));
            }
        }
        out
    }

    /// Whether `each_from`'s stage has started.
    fn anchored(&self, cx: &BcContext, ls: &LoadState) -> bool {
        self.each_from.as_ref().is_some_and(|name| {
            cx.stages
                .iter()
                .position(|s| s == name)
                .is_some_and(|i| ls.stage >= i)
        })
    }

    /// `each_from`'s offsets (xₐ − M)·Dᵢ at the last converged state (the reference before any
    /// step), in the rows' order.
    fn offsets(&self, m: &Model, groups: &[(usize, Vec<usize>)]) -> Vec<f64> {
        let committed = self.committed.get();
        let q: &[f64] = if committed.is_empty() {
            &m.reference
        } else {
            &committed
        };
        let mut anchors = Vec::new();
        for (b, subs) in groups {
            let (x, d) = frame(m, q, *b);
            for dir in &self.directions {
                let i = dir.index();
                anchors.extend(subs.iter().map(|&a| (m.position(q, a) - x).dot(&d[i])));
            }
        }
        anchors
    }

    /// Fixes the anchors at the stage's start and carries the constraint forces over: each
    /// end's row takes its share w μ of its group's mean row, whose multiplier is cleared.
    fn anchor(&self, m: &Model, groups: &[(usize, Vec<usize>)]) {
        self.anchors.set(&self.offsets(m, groups));
        let mut mu = self.constraints.multipliers();
        let mut row = 0;
        for (_, subs) in groups {
            for _ in &self.directions {
                let mean = mu.get(row).copied().unwrap_or(0.0);
                let w = 1.0 / subs.len() as f64;
                mu.resize(mu.len().max(row + 1 + subs.len()), 0.0);
                mu[row] = 0.0;
                for k in 0..subs.len() {
                    mu[row + 1 + k] = w * mean;
                }
                row += 1 + subs.len();
            }
        }
        self.constraints.set_multipliers(&mu);
    }
}

impl ConstraintRows for Averaged {
    fn remember(&self, q: &[f64]) {
        if self.rotation || self.each_from.is_some() {
            self.committed.set(q);
        }
    }
    fn extra_state(&self) -> Option<Vec<f64>> {
        self.each_from.as_ref().map(|_| self.anchors.get())
    }
    fn restore_extra(&self, extra: &[f64]) {
        self.anchors.set(extra);
    }
    fn rows(&self, cx: &BcContext, ls: &LoadState, q: &[f64]) -> Vec<Row> {
        let m = cx.model;
        let groups = self.groups(m);
        let anchored = self.anchored(cx, ls);
        // Fixed at the stage's first evaluation inside an increment (λ > 0); an evaluation at
        // λ = 0 (the pattern's couplings, a report before any step) sees the offsets it would
        // fix without fixing them, since a run's starting state may not be restored yet.
        if anchored && self.anchors.is_empty() && ls.lambda > 0.0 {
            self.anchor(m, &groups);
        }
        let anchors = match (anchored, self.anchors.is_empty()) {
            (false, _) => Vec::new(),
            (true, false) => self.anchors.get(),
            (true, true) => self.offsets(m, &groups),
        };
        let mut next_anchor = anchors.iter();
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
        let empty = || RowBuilder::new(q).finish();
        let mut rows = Vec::new();
        for (b, subs) in &groups {
            let b = *b;
            let (_, d) = frame(m, q, b);
            let (mr, dr) = frame(m, &m.reference, b);
            let sets: Vec<&[usize]> = if self.each {
                subs.chunks(1).collect()
            } else {
                vec![&subs[..]]
            };
            for dir in &self.directions {
                let i = dir.index();
                // Before `each_from`'s stage (or without it): the barycentre of each group at
                // its reference offset.
                for g in &sets {
                    if anchored {
                        rows.push(empty());
                        continue;
                    }
                    let w = 1.0 / g.len() as f64;
                    let mut rb = RowBuilder::new(q);
                    let mut reference = 0.0;
                    for &a in g.iter() {
                        rb.add_vec(pos_dof(m, a), &(d[i] * w));
                        reference += w * (m.position(&m.reference, a) - mr).dot(&dr[i]);
                    }
                    rb.add_vec(pos_dof(m, b), &(-d[i]));
                    rb.constant(-reference);
                    rows.push(rb.finish());
                }
                // From it: every end at its anchored offset (empty rows before, so that the
                // rows keep their number and order).
                if self.each_from.is_some() {
                    for &a in subs {
                        if !anchored {
                            rows.push(empty());
                            continue;
                        }
                        let mut rb = RowBuilder::new(q);
                        rb.add_vec(pos_dof(m, a), &d[i]);
                        rb.add_vec(pos_dof(m, b), &(-d[i]));
                        rb.constant(-next_anchor.next().copied().unwrap_or(0.0));
                        rows.push(rb.finish());
                    }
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
        rows
    }
}

constraint_condition!(Averaged);

#[cfg(test)]
mod tests {
    use super::*;
    use tela_core::bc::BoundaryCondition;

    fn model() -> Model {
        crate::link();
        tela_core::scenario::parse(
            "Scenario(title: \"t\", topology: AngleInterlock(weft_columns: 2, warp_columns: 2, filaments_per_yarn: 3, element_length: 1.0),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(), load: Ramp(),
            conditions: [RigidBodies()])",
            std::path::Path::new("t"),
        )
        .unwrap()
        .build()
        .unwrap()
    }

    fn anchored_tie() -> Averaged {
        ron::from_str(
            "(level: Yarn, ends: End, directions: [Longitudinal], each_from: Some(\"b\"))",
        )
        .unwrap()
    }

    /// Moves the end node of the first filament of the first yarn by `s` along the yarn's axis.
    fn draw(m: &Model, q: &mut [f64], node: usize, axis: &Vector3<f64>, s: f64) {
        let p = pos_dof(m, node);
        for k in 0..3 {
            q[p + k] += s * axis[k];
        }
    }

    /// Before its stage the tie holds the ends' barycentre at its reference offset; from the
    /// stage's first increment every end is held at the offset the last converged state gave
    /// it, the mean row's force shared among the ends' rows; the anchors survive a checkpoint.
    #[test]
    fn each_from_anchors_every_end_at_the_stage_start() {
        let m = model();
        let stages = ["a".to_string(), "b".to_string()];
        let cx = BcContext {
            model: &m,
            stages: &stages,
        };
        let tie = anchored_tie();
        tie.check_rows(&cx).unwrap();
        let groups = tie.groups(&m);
        let (body, subs) = &groups[0];
        let n = subs.len();
        assert_eq!(n, 3);
        let axis = frame(&m, &m.reference, *body).1[2];
        let a = |lambda| LoadState {
            stage: 0,
            stage_name: "a",
            lambda,
        };
        let b = |lambda| LoadState {
            stage: 1,
            stage_name: "b",
            lambda,
        };
        // Stage a: one end drawn in by 0.3, another out by 0.3 — the mean is unchanged; a
        // third drawn in by 0.6 more moves it by −0.2.
        let mut q1 = m.reference.clone();
        draw(&m, &mut q1, subs[0], &axis, -0.3);
        draw(&m, &mut q1, subs[1], &axis, 0.3);
        let rows = tie.rows(&cx, &a(1.0), &q1);
        assert_eq!(rows.len(), groups.len() * (1 + n));
        assert!(rows[0].value.abs() < 1e-12 && !rows[0].terms.is_empty());
        assert!(rows[1..=n]
            .iter()
            .all(|r| r.terms.is_empty() && r.value == 0.0));
        draw(&m, &mut q1, subs[2], &axis, -0.6);
        let rows = tie.rows(&cx, &a(1.0), &q1);
        assert!((rows[0].value + 0.2).abs() < 1e-12, "{}", rows[0].value);
        // The last converged state of stage a, with a multiplier on the mean row.
        let k = Constraints::auto_penalty(&m, tie.penalty);
        tie.commit(&cx, &a(1.0), &q1);
        let mu_mean = tie.constraints.multipliers()[0];
        assert!((mu_mean - k * -0.2).abs() < 1e-9 * k);
        // A report at λ = 0 of stage b sees the anchored rows without fixing them.
        let rows = tie.rows(&cx, &b(0.0), &q1);
        assert!(tie.anchors.is_empty());
        assert!(rows[1..=n].iter().all(|r| r.value.abs() < 1e-12));
        // Stage b's first increment: every end at the offset it had; the mean row is empty.
        let mut q2 = q1.clone();
        draw(&m, &mut q2, subs[1], &axis, 0.05);
        let rows = tie.rows(&cx, &b(0.1), &q2);
        assert!(rows[0].terms.is_empty());
        let values: Vec<f64> = rows[1..=n].iter().map(|r| r.value).collect();
        assert!(values[0].abs() < 1e-12 && values[2].abs() < 1e-12);
        assert!((values[1] - 0.05).abs() < 1e-12, "{values:?}");
        let mu = tie.constraints.multipliers();
        assert_eq!(mu[0], 0.0);
        for &v in &mu[1..=n] {
            assert!((v - mu_mean / n as f64).abs() < 1e-12 * k);
        }
        // A checkpoint: multipliers, anchors and their count; restored into a fresh tie.
        let state = tie.state();
        assert_eq!(*state.last().unwrap() as usize, tie.anchors.get().len());
        let other = anchored_tie();
        other.check_rows(&cx).unwrap();
        other.restore(&state, &q1).unwrap();
        assert_eq!(other.constraints.multipliers(), mu);
        assert_eq!(other.anchors.get(), tie.anchors.get());
        let again = other.rows(&cx, &b(0.1), &q2);
        for (r, s) in rows.iter().zip(&again) {
            assert_eq!(r.value, s.value);
        }
        // A count that is not a whole number within the state is an error.
        let mut bad = state.clone();
        bad.push(0.5);
        assert!(other.restore(&bad, &q1).is_err());
        *bad.last_mut().unwrap() = bad.len() as f64;
        assert!(other.restore(&bad, &q1).is_err());
    }

    #[test]
    fn each_from_is_checked() {
        let m = model();
        let stages = ["a".to_string()];
        let cx = BcContext {
            model: &m,
            stages: &stages,
        };
        let err = anchored_tie().check_rows(&cx).unwrap_err().to_string();
        assert!(err.contains("each_from") && err.contains("\"b\""), "{err}");
        let both: std::result::Result<Averaged, _> = ron::from_str(
            "(level: Yarn, directions: [Longitudinal], each: true, each_from: Some(\"a\"))",
        );
        assert!(both.unwrap().validate().is_err());
    }
}

//! Prescribed displacement of a node's position or of one of its directors, component by
//! component (a component left out is free), ramped with the stage. On a beam model with
//! rotational DOFs a director can be held (zero displacement): the rotation components that
//! would move it are held instead (`Displacement::held_rotations`).

use super::{node, resolve};
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Which vector of the node a [`Displacement`] acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Of {
    #[default]
    Position,
    Director1,
    Director2,
}

/// Prescribes components of the displacement of a node's centroid (or of a director):
/// value = reference + amplitude · given. `x: 0.0` fixes a component, a missing one is free.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Displacement {
    /// Name for reaction probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The node: `(filament: "name", at: Start | End | Node(i))`.
    pub node: NodeRef,
    /// `Position` (default), `Director1` or `Director2`.
    #[serde(default)]
    pub of: Of,
    /// Displacement component along x [length] (free if absent).
    #[serde(default)]
    pub x: Option<f64>,
    /// Along y [length].
    #[serde(default)]
    pub y: Option<f64>,
    /// Along z [length].
    #[serde(default)]
    pub z: Option<f64>,
    /// Stage during which it ramps (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Displacement {
    fn validate(&self) -> Result<(), ParamError> {
        if self.x.is_none() && self.y.is_none() && self.z.is_none() {
            return Err(ParamError::new("x", "give at least one of x, y, z"));
        }
        for (f, v) in [("x", self.x), ("y", self.y), ("z", self.z)] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(ParamError::new(f, "must be a finite number"));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, Displacement);

impl Displacement {
    fn offset(&self, cx: &BcContext) -> Option<usize> {
        let l = &cx.model.layout;
        match self.of {
            Of::Position => Some(l.position),
            Of::Director1 => l.directors.first().copied(),
            Of::Director2 => l.directors.get(1).copied(),
        }
    }
}

impl Displacement {
    /// A director held on a node with rotational DOFs: the components θ_k (global axes e_k)
    /// whose rotation moves a held component of the reference director D, (e_k × D)·e_c ≠ 0,
    /// are held at zero — to first order the same condition; `d₁ z: 0` on a filament along x
    /// with D₁ = e_y holds the spin θ_x. A held component that no rotation moves to first order
    /// (`z: 0` on D₁ = e_z) holds nothing, as on director DOFs it holds no rotation either.
    /// (Holding two directors of one node completely this way would hold a component twice:
    /// use `Rotation(angle: 0, …)` or `Clamp` for that.)
    fn held_rotations(&self, cx: &BcContext, n: usize, out: &mut Vec<(usize, f64)>) {
        let m = cx.model;
        let i = if self.of == Of::Director1 { 0 } else { 1 };
        let d = m
            .director(&m.reference, n, i)
            .expect("checked: rotational DOFs");
        let o = m.layout.rotation.expect("checked");
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            let moved = e.cross(&d);
            let held = [self.x, self.y, self.z]
                .iter()
                .enumerate()
                .any(|(c, v)| v.is_some() && moved[c].abs() > 1e-9);
            if held {
                out.push((m.dof(n, o + k), 0.0));
            }
        }
    }
}

impl BoundaryCondition for Displacement {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve(cx, &self.node, &self.stage)?;
        if self.offset(cx).is_some() {
            return Ok(());
        }
        if cx.model.layout.rotation.is_none() {
            return cx.model.require_directors("Displacement of a director");
        }
        if [self.x, self.y, self.z]
            .iter()
            .any(|v| v.is_some_and(|v| v != 0.0))
        {
            return Err(Error::model(format!(
                "Displacement of a director: beam model '{}' has rotational DOFs, on which a director can only be held (x, y, z: 0); prescribe a turn with Rotation",
                cx.model.beam
            )));
        }
        Ok(())
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let n = node(cx, &self.node);
        if self.offset(cx).is_none() {
            return self.held_rotations(cx, n, out);
        }
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        let off = self.offset(cx).expect("checked");
        for (c, v) in [self.x, self.y, self.z].into_iter().enumerate() {
            if let Some(v) = v {
                let d = cx.model.dof(n, off + c);
                out.push((d, cx.model.reference[d] + a * v));
            }
        }
    }
}

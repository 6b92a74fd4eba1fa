//! Contact elements: a pair of material particles, a normal fixed for the increment, and the
//! contribution of their contact–friction force to the residual and the tangent.
//!
//! A particle's position is linear in the DOFs: x(q) = c + Σ_k w_k u_k, with u_k nodal 3-vectors
//! (a centroid or a director of a node) — for a particle on the contour of a section at
//! abscissa ξ of an element, w = N_node(ξ)·(1, r a₁, r a₂) on (x₀, d₁, d₂) of each node; for a
//! point of a rigid tool, no terms and c the tool point. With N fixed in the increment, the gap
//! g = N·(x_b − x_a) (eq. 6) and the relative displacement Δu = (x_b − x_a) − (x_b − x_a)ₙ are
//! linear in q, and the force on b, F = f_N(g*) N + t(P_T Δu, f_N), gives
//!
//!   r += −Dᵀ F,   K += −Dᵀ (∂F/∂(x_b − x_a)) D,   D = ∂(x_b − x_a)/∂q.

use super::{ContactLaw, FrictionState, GapReduction, LawScale};
use crate::bc::TangentSink;
use nalgebra::{Matrix3, Vector3};

/// A material particle: constant part and weights on nodal 3-vectors (global DOF index of the
/// vector's first component).
#[derive(Debug, Clone, Default)]
pub struct Particle {
    pub constant: Vector3<f64>,
    pub terms: Vec<(usize, f64)>,
}

impl Particle {
    pub fn position(&self, q: &[f64]) -> Vector3<f64> {
        let mut x = self.constant;
        for &(d, w) in &self.terms {
            x += Vector3::new(q[d], q[d + 1], q[d + 2]) * w;
        }
        x
    }
}

/// What a contact element is between (for outputs, history and weave-driven policies).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Pair {
    /// Filament `a` against filament `b` (a ≤ b; equal for self-contact).
    Filaments { a: usize, b: usize },
    /// Filament against rigid tool.
    Tool { filament: usize, tool: usize },
}

#[derive(Debug, Clone)]
pub struct ContactElement {
    pub pair: Pair,
    /// History key: the pair and a quantised abscissa.
    pub key: (Pair, i64),
    pub a: Particle,
    pub b: Particle,
    /// Unit normal from a to b, fixed during the increment.
    pub normal: Vector3<f64>,
    /// Length of intermediate geometry (or of filament) the element stands for.
    pub weight: f64,
    /// Scale of the law (modulus and the smaller radius).
    pub scale: LawScale,
    /// Relative position x_b − x_a at the start of the increment, and its gap.
    pub start: Vector3<f64>,
    pub g_initial: f64,
    /// Friction state at the start of the increment.
    pub friction: FrictionState,
    /// Results of the last evaluation.
    pub gap: f64,
    pub normal_force: f64,
    pub friction_force: Vector3<f64>,
    pub sticking: bool,
    /// Violation of a frozen stick/slip status at the last evaluation (relative to μ f_N).
    pub violation: f64,
    /// Contact status (closed / open) imposed for the rest of the increment, if frozen.
    pub frozen_active: Option<bool>,
    /// Violation of a frozen contact status (gap of a closed element, penetration of an open
    /// one), relative to the radius.
    pub status_violation: f64,
}

impl ContactElement {
    /// A new element at the start of an increment: particles, normal (fixed for the
    /// increment), weight, law scale, and the relative position x_b − x_a now (`start`);
    /// the gap at the start follows.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        pair: Pair,
        key: i64,
        a: Particle,
        b: Particle,
        normal: Vector3<f64>,
        weight: f64,
        scale: LawScale,
        start: Vector3<f64>,
    ) -> Self {
        let gap = normal.dot(&start);
        Self {
            pair,
            key: (pair, key),
            a,
            b,
            normal,
            weight,
            scale,
            start,
            g_initial: gap,
            friction: FrictionState::default(),
            gap,
            normal_force: 0.0,
            friction_force: Vector3::zeros(),
            sticking: false,
            violation: 0.0,
            frozen_active: None,
            status_violation: 0.0,
        }
    }

    /// Evaluates the element at q: adds −DᵀF to `r` and −Dᵀ M D to the tangent. Returns the
    /// new friction state (committed by the engine when the increment converges).
    pub fn evaluate<'t>(
        &mut self,
        q: &[f64],
        law: &dyn ContactLaw,
        gap: &dyn GapReduction,
        share: f64,
        r: &mut [f64],
        tangent: Option<&mut (dyn TangentSink + 't)>,
    ) -> FrictionState {
        let n = self.normal;
        let rel = self.b.position(q) - self.a.position(q);
        let g = n.dot(&rel);
        let g_star = gap.adjusted_gap(g, self.g_initial, share);
        let (fn_unit, dfn_unit) = match self.frozen_active {
            // Frozen open: no force whatever the gap.
            Some(false) => (0.0, 0.0),
            // Frozen closed beyond zero gap: the law's branch at 0⁻ extended linearly.
            Some(true) if g_star >= 0.0 => {
                let g_e = -1e-9 * self.scale.radius;
                let (f_e, d_e) = law.normal_force(g_e, &self.scale);
                (f_e + d_e * (g_star - g_e), d_e)
            }
            _ => law.normal_force(g_star, &self.scale),
        };
        self.status_violation = match self.frozen_active {
            Some(true) => g_star.max(0.0) / self.scale.radius,
            Some(false) => (-g_star).max(0.0) / self.scale.radius,
            None => 0.0,
        };
        let (f_n, df_n) = (fn_unit * self.weight, dfn_unit * self.weight);
        let pt = Matrix3::identity() - n * n.transpose();
        let slip = pt * (rel - self.start);
        let fr = law.friction(slip, f_n, &self.friction, &self.scale);
        let force = n * f_n + fr.traction;
        // ∂F/∂(x_b − x_a)
        let m = n * n.transpose() * df_n + fr.d_slip * pt + fr.d_normal * n.transpose() * df_n;
        self.gap = g;
        self.normal_force = f_n;
        self.friction_force = fr.traction;
        self.sticking = fr.state.sticking;
        self.violation = fr.violation;
        // D: +w on b's terms, −w on a's.
        let terms: Vec<(usize, f64)> = self
            .b
            .terms
            .iter()
            .copied()
            .chain(self.a.terms.iter().map(|&(d, w)| (d, -w)))
            .collect();
        for &(d, w) in &terms {
            for c in 0..3 {
                r[d + c] -= w * force[c];
            }
        }
        if let Some(t) = tangent {
            if m.iter().any(|v| *v != 0.0) {
                for &(di, wi) in &terms {
                    for &(dj, wj) in &terms {
                        for ci in 0..3 {
                            for cj in 0..3 {
                                let v = -wi * wj * m[(ci, cj)];
                                if v != 0.0 {
                                    t.add(di + ci, dj + cj, v);
                                }
                            }
                        }
                    }
                }
            }
        }
        fr.state
    }

    /// Nodes (DOF bases divided by `per_node`) the element couples.
    pub fn nodes(&self, per_node: usize) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .a
            .terms
            .iter()
            .chain(&self.b.terms)
            .map(|&(d, _)| d / per_node)
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

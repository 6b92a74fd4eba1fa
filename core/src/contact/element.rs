//! Contact elements: a pair of material particles, a normal fixed for the increment, and the
//! contribution of their contact–friction force to the residual and the tangent.
//!
//! A particle's position is linear in the DOFs: x(q) = c + Σ_k w_k u_k, with u_k nodal 3-vectors
//! (a centroid or a director of a node) — for a particle on the contour of a section at
//! abscissa ξ of an element, w = N_node(ξ)·(1, r a₁, r a₂) on (x₀, d₁, d₂) of each node; for a
//! point of a rigid tool, no terms and c the tool point. With N fixed in the increment, the
//! relative displacement Δu = (x_b − x_a) − (x_b − x_a)ₙ of the particles is linear in q. The
//! normal gap is that of the particles, g = N·(x_b − x_a) (eq. 6, [`ContactPoint::Material`]), or
//! that of the sections' extreme points along N ([`ContactPoint::Extreme`], the support
//! functions: nonlinear in the directors). With F = f_N(g*) N + t(P_T Δu, f_N),
//!
//!   r += −f_N ∇g − Dᵀ t,   K += −f_N′ ∇g ∇gᵀ − f_N ∇²g − Dᵀ (∂t/∂Δu P_T D + ∂t/∂f_N f_N′ ∇gᵀ),
//!
//! D = ∂(x_b − x_a)/∂q (docs/contact.md).

use super::sliding::{crossing_force, Part, Slide};
use super::{ContactLaw, FrictionState, GapReduction, LawScale};
use crate::bc::TangentSink;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A material particle: x(q) = c + Σ_k w_k u_k, a constant part and weights on nodal
/// 3-vectors (global DOF index of the vector's first component), and the section it lies on,
/// if any. Kept compact — no heap for the common kinds — because the separation of the paper's
/// case starts with five million contact elements.
#[derive(Debug, Clone, Default)]
pub struct Particle {
    pub constant: Vector3<f64>,
    pub support: Support,
}

/// What a particle moves with.
#[derive(Debug, Clone, Default)]
pub enum Support {
    /// Nothing: a point of a rigid tool, x = c.
    #[default]
    Fixed,
    /// A point of the contour of a filament's section, interpolated between two nodes.
    Section(Section),
    /// Any combination of nodal 3-vectors, on a contour or not.
    Terms(Box<(Vec<(usize, f64)>, Option<Contour>)>),
}

/// The contour point x₀ + r G a (G = [d₁ d₂], |a| = 1) of the section at ξ between two nodes
/// (linear interpolation, weights 1 − ξ and ξ): the particles of the beams' contact elements.
#[derive(Debug, Clone, Copy)]
pub struct Section {
    /// DOF of each node's centroid.
    pub nodes: [u32; 2],
    pub xi: f64,
    /// The contour point's coordinates a = (a₁, a₂) in the directors.
    pub facing: [f64; 2],
    pub radius: f64,
    /// Offsets of the directors d₁, d₂ from the centroid DOF.
    pub directors: [u8; 2],
}

/// A deformed section x₀ + r G a, |a| = 1, G = [d₁ d₂], interpolated between nodes: what a
/// gap to the section's extreme point along the normal needs.
#[derive(Debug, Clone)]
pub struct Contour {
    pub radius: f64,
    /// (DOF of a node's centroid, interpolation weight).
    pub nodes: Vec<(usize, f64)>,
    /// Offsets of the directors d₁, d₂ from the centroid DOF.
    pub directors: [usize; 2],
}

/// A particle's contour, whichever way it is stored.
#[derive(Debug, Clone, Copy)]
pub struct ContourView<'a> {
    pub radius: f64,
    pub directors: [usize; 2],
    two: [(usize, f64); 2],
    listed: Option<&'a [(usize, f64)]>,
}

impl ContourView<'_> {
    /// (DOF of a node's centroid, interpolation weight).
    pub fn nodes(&self) -> &[(usize, f64)] {
        self.listed.unwrap_or(&self.two)
    }

    fn vector(&self, q: &[f64], offset: usize) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for &(d, w) in self.nodes() {
            let d = d + offset;
            v += Vector3::new(q[d], q[d + 1], q[d + 2]) * w;
        }
        v
    }
}

impl Section {
    fn weights(&self) -> [(usize, f64); 2] {
        [
            (self.nodes[0] as usize, 1.0 - self.xi),
            (self.nodes[1] as usize, self.xi),
        ]
    }
}

impl Particle {
    /// A particle with the given terms (and contour).
    pub fn with_terms(
        constant: Vector3<f64>,
        terms: Vec<(usize, f64)>,
        contour: Option<Contour>,
    ) -> Self {
        Self {
            constant,
            support: Support::Terms(Box::new((terms, contour))),
        }
    }

    /// Calls `f(DOF, w)` for every term w u of x(q).
    pub fn for_terms(&self, mut f: impl FnMut(usize, f64)) {
        match &self.support {
            Support::Fixed => {}
            Support::Section(sec) => {
                let [o1, o2] = sec.directors.map(usize::from);
                let (r, [a1, a2]) = (sec.radius, sec.facing);
                for (d, w) in sec.weights() {
                    f(d, w);
                    f(d + o1, w * r * a1);
                    f(d + o2, w * r * a2);
                }
            }
            Support::Terms(t) => t.0.iter().for_each(|&(d, w)| f(d, w)),
        }
    }

    /// Whether the particle moves with any DOF.
    pub fn has_dofs(&self) -> bool {
        let mut any = false;
        self.for_terms(|_, _| any = true);
        any
    }

    /// The DOF of its first term (the node it belongs to), if any.
    pub fn first_dof(&self) -> Option<usize> {
        let mut first = None;
        self.for_terms(|d, _| {
            first.get_or_insert(d);
        });
        first
    }

    /// The section the particle lies on, if any.
    pub fn contour(&self) -> Option<ContourView<'_>> {
        match &self.support {
            Support::Fixed => None,
            Support::Section(sec) => Some(ContourView {
                radius: sec.radius,
                directors: sec.directors.map(usize::from),
                two: sec.weights(),
                listed: None,
            }),
            Support::Terms(t) => t.1.as_ref().map(|c| ContourView {
                radius: c.radius,
                directors: c.directors,
                two: [(0, 0.0); 2],
                listed: Some(&c.nodes),
            }),
        }
    }

    pub fn position(&self, q: &[f64]) -> Vector3<f64> {
        let mut x = self.constant;
        self.for_terms(|d, w| x += Vector3::new(q[d], q[d + 1], q[d + 2]) * w);
        x
    }
}

/// Where the gap of an element is measured on the sections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ContactPoint {
    /// Between filaments in stages whose normals follow the geometry (standard normals, the
    /// full law, no friction): a section of filament I fixed in the material and the section of
    /// filament J closest to it, found again at every evaluation on a C¹ curve through J's
    /// nodes around the segment the detection paired, the normal along their centroids, the gap
    /// that of the sections' extreme points along it ([`super::sliding`]); where the two
    /// filaments cross, one crossing element whose sections on both filaments slide to the
    /// crossing's closest pair and whose force is the law's line load integrated over the
    /// crossing's gap profile ([`super::sliding::crossing_force`]). Crossings slide within the
    /// increment without leaving their elements, and no normal is tilted by the sliding.
    /// Elsewhere (weave-driven normals, reduced gaps, friction, tools) as `Extreme`.
    /// Not yet the default: the settlings of the quick start and of the 8 × 8 × 1 cell do not
    /// converge under the geometric stiffness it carries (docs/contact.md, Detection, `point`).
    Closest,
    /// The point of each deformed section contour furthest along the normal, found again at
    /// every evaluation: the gap is g = N·(x₀ᴶ − x₀ᴵ) − rᴵ|Gᴵᵀ N| − rᴶ|Gᴶᵀ N| (the support
    /// functions of the two sections). A spin of a section about its axis moves no contact point,
    /// so contact exerts no torque on it; a flattened section is honoured.
    #[default]
    Extreme,
    /// The material particles chosen at the detection, fixed for the increment (the paper's
    /// construction). A normal force f on a particle of a section that spins by θ has the lever
    /// arm r sin θ: a spin stiffness −r f per unit length, which the macro-filaments' reduced
    /// torsional stiffness (I* = N_f I_f) may not carry, and Newton then spins sections.
    Material,
}

/// What a contact element is between (for outputs, history and weave-driven policies).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Pair {
    /// Filament `a` against filament `b` (a ≤ b; equal for self-contact), or against b's
    /// periodic image `image` (`contact::periodic::Images`; 0: b itself).
    Filaments {
        a: usize,
        b: usize,
        #[serde(default)]
        image: u8,
    },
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
    /// Augmented-Lagrangian shift (≥ 0, a length): the law sees g* − shift, so that the
    /// element carries at zero gap the force the penalty gave it at the penetration `shift`
    /// (Uzawa's multiplier λ_N = f_N(−shift); `ContactEngine::augment`).
    pub shift: f64,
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
    /// Where the gap is measured (set by the engine from the contact settings).
    pub point: ContactPoint,
    /// What the tangent needs from the last evaluation.
    pub linearisation: Linearisation,
    /// The sliding geometry of a [`ContactPoint::Closest`] element between filaments (set by
    /// the detection where it applies): then the normal follows the geometry at every
    /// evaluation and `b` is only the section the detection paired.
    pub slide: Option<Box<Slide>>,
}

/// What the tangent of a contact element needs from its last evaluation, kept by
/// [`ContactElement::evaluate`]: with it the tangent is assembled
/// ([`ContactElement::add_tangent`]) or applied to a vector ([`ContactElement::apply_cross`])
/// without being stored — about a hundred bytes per element instead of a dense 36 × 36 block.
#[derive(Debug, Clone, Default)]
pub struct Linearisation {
    /// df_N/dg and f_N of the element (× its weight).
    pub df_n: f64,
    pub f_n: f64,
    /// Per particle (b, a): (u₁, u₂, |s|) of the extreme point's support s = (d₁·N, d₂·N);
    /// zero for a particle whose gap is the material one.
    pub support: [[f64; 3]; 2],
    /// With friction: ∂t/∂slip·P_T and ∂t/∂f_N·df_N.
    pub friction: Option<Box<(Matrix3<f64>, Vector3<f64>)>>,
}

/// How many 3-vectors a particle's [`SideNormalTangent`] may have: a section's particle
/// has six (the centroid and two directors of two nodes).
pub const SIDE_VECTORS: usize = 8;

/// A particle's within-particle tangent S ⊗ n nᵀ ([`ContactElement::side_normal_tangent`]):
/// S's entries over the 3-vectors at `dofs[..count]`.
#[derive(Debug, Clone, Default)]
pub struct SideNormalTangent {
    pub dofs: [usize; SIDE_VECTORS],
    pub count: usize,
    /// `s[j][i]`: the entry of rows `dofs[i]`, columns `dofs[j]`.
    pub s: [[f64; SIDE_VECTORS]; SIDE_VECTORS],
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
            shift: 0.0,
            friction: FrictionState::default(),
            gap,
            normal_force: 0.0,
            friction_force: Vector3::zeros(),
            sticking: false,
            violation: 0.0,
            frozen_active: None,
            status_violation: 0.0,
            point: ContactPoint::Material,
            linearisation: Linearisation::default(),
            slide: None,
        }
    }

    /// The normal gap at q, and the supports of the two sections along N (`support`: per
    /// particle (b, a) the unit (u₁, u₂) of s = (d₁·N, d₂·N) and |s|; zero for a particle whose
    /// gap is the material one). The gap's derivatives follow from them ([`Self::for_gradient`],
    /// [`Self::for_hessian`]).
    fn normal_gap(&self, q: &[f64], support: &mut [[f64; 3]; 2]) -> f64 {
        let n = self.normal;
        let mut g = n.dot(&(self.b.constant - self.a.constant));
        *support = [[0.0; 3]; 2];
        for (side, (p, sign)) in [(&self.b, 1.0), (&self.a, -1.0)].into_iter().enumerate() {
            let Some(c) = self.extreme(p) else {
                p.for_terms(|d, w| {
                    g += sign * w * n.dot(&Vector3::new(q[d], q[d + 1], q[d + 2]));
                });
                continue;
            };
            let x0 = c.vector(q, 0);
            let s1 = c.vector(q, c.directors[0]).dot(&n);
            let s2 = c.vector(q, c.directors[1]).dot(&n);
            let norm = s1.hypot(s2);
            g += sign * n.dot(&x0) - c.radius * norm;
            support[side] = if norm > 1e-300 {
                [s1 / norm, s2 / norm, norm]
            } else {
                [0.0; 3]
            };
        }
        g
    }

    /// The contour whose extreme point carries the gap of particle `p`, if it does.
    fn extreme<'p>(&self, p: &'p Particle) -> Option<ContourView<'p>> {
        p.contour().filter(|_| self.point != ContactPoint::Material)
    }

    /// ∂g/∂u_k = c_k N for the nodal 3-vectors u_k: calls `f(side, DOF of u_k, c_k)`, side 0
    /// for particle b, 1 for particle a.
    pub fn for_gradient(&self, lin: &Linearisation, mut f: impl FnMut(usize, usize, f64)) {
        for side in 0..2 {
            self.for_side_gradient(lin, side, |d, c| f(side, d, c));
        }
    }

    /// Particle `side` (0: b, 1: a) and the sign of its motion in the gap g = (x_b − x_a)·N.
    fn side(&self, side: usize) -> (&Particle, f64) {
        if side == 0 {
            (&self.b, 1.0)
        } else {
            (&self.a, -1.0)
        }
    }

    /// The gradient's entries on particle `side` alone (0: b, 1: a).
    fn for_side_gradient(&self, lin: &Linearisation, side: usize, mut f: impl FnMut(usize, f64)) {
        let (p, sign) = self.side(side);
        let Some(c) = self.extreme(p) else {
            p.for_terms(|d, w| f(d, sign * w));
            return;
        };
        let [u1, u2, _] = lin.support[side];
        for &(d, w) in c.nodes() {
            f(d, sign * w);
            f(d + c.directors[0], -c.radius * u1 * w);
            f(d + c.directors[1], -c.radius * u2 * w);
        }
    }

    /// ∂²g/∂u_k∂u_l = h_kl N Nᵀ, which only the extreme points have (within one section):
    /// calls `f(side, DOF k, DOF l, h_kl)`.
    pub fn for_hessian(&self, lin: &Linearisation, mut f: impl FnMut(usize, usize, usize, f64)) {
        for side in 0..2 {
            self.for_side_hessian(lin, side, |di, dj, h| f(side, di, dj, h));
        }
    }

    /// The Hessian's entries on particle `side` alone (0: b, 1: a).
    fn for_side_hessian(
        &self,
        lin: &Linearisation,
        side: usize,
        mut f: impl FnMut(usize, usize, f64),
    ) {
        let (p, _) = self.side(side);
        let Some(c) = self.extreme(p) else {
            return;
        };
        let [u1, u2, norm] = lin.support[side];
        if norm <= 1e-300 {
            return;
        }
        // ∂²(−r|s|)/∂s² = −(r/|s|)(I − ŝŝᵀ), s = (d₁·N, d₂·N).
        let k = -c.radius / norm;
        let h = [
            [k * (1.0 - u1 * u1), -k * u1 * u2],
            [-k * u1 * u2, k * (1.0 - u2 * u2)],
        ];
        for &(di, wi) in c.nodes() {
            for &(dj, wj) in c.nodes() {
                for (a, row) in h.iter().enumerate() {
                    for (b, hab) in row.iter().enumerate() {
                        f(di + c.directors[a], dj + c.directors[b], hab * wi * wj);
                    }
                }
            }
        }
    }

    /// D = ∂(x_b − x_a)/∂q on the nodal 3-vectors: calls `f(side, DOF, ±w)`.
    fn for_terms(&self, mut f: impl FnMut(usize, usize, f64)) {
        self.b.for_terms(|d, w| f(0, d, w));
        self.a.for_terms(|d, w| f(1, d, -w));
    }

    /// Evaluates the element at q: adds the contact force (−f_N ∇g − Dᵀt) to `r` and keeps
    /// what its tangent needs ([`Self::linearisation`]). Returns the new friction state
    /// (committed by the engine when the increment converges).
    pub fn evaluate(
        &mut self,
        q: &[f64],
        law: &dyn ContactLaw,
        gap: &dyn GapReduction,
        share: f64,
        r: &mut [f64],
    ) -> FrictionState {
        let state = self.update(q, law, gap, share);
        self.add_force(None, |d, v| {
            for k in 0..3 {
                r[d + k] += v[k];
            }
        });
        state
    }

    /// Evaluates the element at q — gap, forces, [`Self::linearisation`] — without adding
    /// anything anywhere ([`Self::add_force`], [`Self::add_tangent`] do). Returns the new
    /// friction state.
    pub fn update(
        &mut self,
        q: &[f64],
        law: &dyn ContactLaw,
        gap: &dyn GapReduction,
        share: f64,
    ) -> FrictionState {
        let rel = self.b.position(q) - self.a.position(q);
        let mut support = [[0.0; 3]; 2];
        let g = match self.slide.as_deref_mut() {
            Some(s) => {
                let (g, n) = s.evaluate(q);
                self.normal = n;
                g
            }
            None => self.normal_gap(q, &mut support),
        };
        let n = self.normal;
        let g_star = gap.adjusted_gap(g, self.g_initial, share) - self.shift;
        // A crossing element's force is the law integrated over the crossing (weight 1).
        let scale = self.scale;
        let crossing = self
            .slide
            .as_deref_mut()
            .and_then(|s| s.crossing_law(law, &scale));
        let force = |g: f64| match crossing {
            Some((kappa, pieces)) => crossing_force(law, g, kappa, &scale, pieces),
            None => law.normal_force(g, &self.scale),
        };
        let (fn_unit, dfn_unit) = match self.frozen_active {
            // Frozen open: no force whatever the gap.
            Some(false) => (0.0, 0.0),
            // Frozen closed beyond zero gap: the law's branch at 0⁻ extended linearly.
            Some(true) if g_star >= 0.0 => {
                let g_e = -1e-9 * self.scale.radius;
                let (f_e, d_e) = force(g_e);
                (f_e + d_e * (g_star - g_e), d_e)
            }
            _ => force(g_star),
        };
        self.status_violation = match self.frozen_active {
            Some(true) => g_star.max(0.0) / self.scale.radius,
            Some(false) => (-g_star).max(0.0) / self.scale.radius,
            None => 0.0,
        };
        let (f_n, df_n) = (fn_unit * self.weight, dfn_unit * self.weight);
        let pt = Matrix3::identity() - n * n.transpose();
        // The slip of the material particles (friction acts on the material points).
        let slip = pt * (rel - self.start);
        let fr = law.friction(slip, f_n, &self.friction, &self.scale);
        self.gap = g;
        self.normal_force = f_n;
        self.friction_force = fr.traction;
        self.sticking = fr.state.sticking;
        self.violation = fr.violation;
        let friction = fr.traction.iter().any(|v| *v != 0.0)
            || fr.d_slip.iter().any(|v| *v != 0.0)
            || fr.d_normal.iter().any(|v| *v != 0.0);
        self.linearisation = Linearisation {
            df_n,
            f_n,
            support,
            // Frictionless elements, the common case, keep no friction derivatives.
            friction: friction.then(|| Box::new((fr.d_slip * pt, fr.d_normal * df_n))),
        };
        fr.state
    }

    /// The contact force of the last evaluation in the internal-force convention, −f_N ∇g −
    /// Dᵀt (friction +w on b's terms, −w on a's), on particle `side`'s DOFs (0: b, 1: a) or
    /// on both: `r(DOF, v)` receives the 3-vector to add at DOF..DOF+3.
    pub fn add_force(&self, side: Option<usize>, mut r: impl FnMut(usize, Vector3<f64>)) {
        let lin = &self.linearisation;
        let n = self.normal;
        let f_n = lin.f_n;
        let on = |s: usize| side.is_none_or(|t| t == s);
        if let Some(sl) = &self.slide {
            sl.for_gradient(|s, d, g| {
                if on(s) && f_n != 0.0 {
                    r(d, g * (-f_n));
                }
            });
            return;
        }
        // One side's gradient alone where one is asked for (the assembly by filament).
        let sides = side.map_or(0..2, |s| s..s + 1);
        for s in sides.clone() {
            self.for_side_gradient(lin, s, |d, c| {
                if c != 0.0 {
                    r(d, n * (-c * f_n));
                }
            });
        }
        if lin.friction.is_some() {
            let t = self.friction_force;
            for s in sides {
                let (p, sign) = self.side(s);
                p.for_terms(|d, w| r(d, t * (-(sign * w))));
            }
        }
    }

    /// Adds the tangent of the last evaluation to `t`,
    ///
    ///   K = −df_N ∇g ∇gᵀ − f_N ∇²g − Dᵀ (∂t/∂slip P_T D + ∂t/∂f_N df_N ∇gᵀ),
    ///
    /// all of it, or (`within`) only the blocks that couple a particle's DOFs with its own —
    /// the part inside one filament's band; the rest is [`Self::apply_cross`].
    pub fn add_tangent(&self, t: &mut dyn TangentSink, within: bool) {
        if let Some(sl) = &self.slide {
            let part = if within { Part::Banded } else { Part::Whole };
            let lin = &self.linearisation;
            sl.for_tangent(lin.f_n, lin.df_n, part, |di, dj, m| t.add_block(di, dj, m));
            return;
        }
        let mut block = |di: usize, dj: usize, m: &Matrix3<f64>| t.add_block(di, dj, m);
        if within {
            self.tangent_part(&|si, sj| si == sj, &mut block);
        } else {
            self.tangent_part(&|_, _| true, &mut block);
        }
    }

    /// The within-particle blocks of particle `side` (0: b, 1: a) alone, each given to
    /// `block(row DOF, column DOF, 3 × 3 block)`.
    pub fn for_side_tangent(
        &self,
        side: usize,
        block: &mut dyn FnMut(usize, usize, &Matrix3<f64>),
    ) {
        if let Some(sl) = &self.slide {
            let lin = &self.linearisation;
            sl.for_tangent(lin.f_n, lin.df_n, Part::BandedSide(side), block);
            return;
        }
        self.tangent_part(&|si, sj| si == side && sj == side, block);
    }

    /// The within-particle blocks of particle `side` (0: b, 1: a) alone, added to `t`.
    pub fn add_side_tangent(&self, t: &mut dyn TangentSink, side: usize) {
        self.for_side_tangent(side, &mut |di, dj, m| t.add_block(di, dj, m));
    }

    /// The first DOF particle `side` (0: b, 1: a) moves, if any: the node of its section.
    pub fn side_first_dof(&self, side: usize) -> Option<usize> {
        self.side(side).0.first_dof()
    }

    /// The within-particle tangent of particle `side` (0: b, 1: a) when it has the form
    /// S ⊗ n nᵀ — no friction, not sliding —, S = −df_N ∇g ∇gᵀ − f_N ∇²g over the particle's
    /// 3-vectors, n the element's `normal`; `None` for any other element
    /// ([`Self::for_side_tangent`] then). With the weave's normals ±e_z, S ⊗ n nᵀ has one
    /// nonzero entry per block of nine.
    pub fn side_normal_tangent(&self, side: usize) -> Option<SideNormalTangent> {
        let lin = &self.linearisation;
        if self.slide.is_some() || lin.friction.is_some() {
            return None;
        }
        let mut t = SideNormalTangent::default();
        if lin.df_n == 0.0 && lin.f_n == 0.0 {
            return Some(t);
        }
        let mut fits = true;
        let mut c = [0.0; SIDE_VECTORS];
        self.for_side_gradient(lin, side, |d, ci| {
            if t.count < SIDE_VECTORS {
                (t.dofs[t.count], c[t.count]) = (d, ci);
                t.count += 1;
            } else {
                fits = false;
            }
        });
        if !fits {
            return None;
        }
        let k = t.count;
        for j in 0..k {
            for i in 0..k {
                t.s[j][i] = -lin.df_n * c[i] * c[j];
            }
        }
        if lin.f_n != 0.0 {
            let dofs = t.dofs;
            let at = |d: usize| dofs[..k].iter().position(|&e| e == d);
            self.for_side_hessian(lin, side, |di, dj, v| match (at(di), at(dj)) {
                (Some(i), Some(j)) => t.s[j][i] -= lin.f_n * v,
                _ => fits = false,
            });
        }
        fits.then_some(t)
    }

    /// The blocks (particle i, particle j) that `keep` selects, given to `block`.
    fn tangent_part(
        &self,
        keep: &dyn Fn(usize, usize) -> bool,
        block: &mut dyn FnMut(usize, usize, &Matrix3<f64>),
    ) {
        let lin = &self.linearisation;
        let n = self.normal;
        let nn = n * n.transpose();
        let mut grad = Vec::with_capacity(12);
        self.for_gradient(lin, |s, d, c| grad.push((s, d, c)));
        // −df_N ∇g ∇gᵀ − f_N ∇²g.
        if lin.df_n != 0.0 {
            for &(si, di, ci) in &grad {
                for &(sj, dj, cj) in &grad {
                    if keep(si, sj) {
                        block(di, dj, &(nn * (-lin.df_n * ci * cj)));
                    }
                }
            }
        }
        if lin.f_n != 0.0 {
            self.for_hessian(lin, |s, di, dj, h| {
                if keep(s, s) {
                    block(di, dj, &(nn * (-lin.f_n * h)))
                }
            });
        }
        // −Dᵀ (∂t/∂slip P_T D + ∂t/∂f_N df_N ∇g).
        if let Some(fr) = &lin.friction {
            let (ms, dn) = (&fr.0, &fr.1);
            let mn = dn * n.transpose();
            let mut terms = Vec::with_capacity(8);
            self.for_terms(|s, d, w| terms.push((s, d, w)));
            for &(si, di, wi) in &terms {
                for &(sj, dj, wj) in &terms {
                    if keep(si, sj) {
                        block(di, dj, &(ms * (-wi * wj)));
                    }
                }
                for &(sj, dj, cj) in &grad {
                    if keep(si, sj) {
                        block(di, dj, &(mn * (-wi * cj)));
                    }
                }
            }
        }
    }

    /// y_out += K_(out, other) x: the blocks of the last evaluation's tangent that couple
    /// particle `out`'s DOFs (0: b, 1: a) to the other particle's, applied to the global vector
    /// `x` without forming them (rank one in the normal part, at most rank three with
    /// friction). `y(DOF, v)` receives the 3-vector to add at DOF..DOF+3.
    pub fn apply_cross(&self, out: usize, x: &[f64], y: impl FnMut(usize, Vector3<f64>)) {
        let rates = self.gap_rates(x);
        self.apply_cross_with(out, rates[1 - out], x, y);
    }

    /// The gradient on particle `side` as coefficients c[node][k] of ∂g/∂u = c N on the
    /// centroid (k = 0) and the directors (k = 1, 2) of its two nodes, with the nodes'
    /// centroid DOFs and the directors' offsets — for a section's particle; `None` for a tool
    /// point or general terms.
    pub fn structured_gradient(&self, side: usize) -> Option<([u32; 2], [u8; 2], [[f64; 3]; 2])> {
        let (p, _) = self.side(side);
        let Support::Section(sec) = &p.support else {
            return None;
        };
        if self.slide.is_some() {
            return None;
        }
        let mut c = [[0.0; 3]; 2];
        let mut i = 0;
        self.for_side_gradient(&self.linearisation, side, |_, v| {
            c[i / 3][i % 3] = v;
            i += 1;
        });
        (i == 6).then_some((sec.nodes, sec.directors, c))
    }

    /// ∇g · x over each particle's DOFs, [b, a]: the gap rates that [`Self::apply_cross_with`]
    /// needs, computed once per element and product.
    pub fn gap_rates(&self, x: &[f64]) -> [f64; 2] {
        if let Some(sl) = &self.slide {
            return sl.gap_rates(x);
        }
        let lin = &self.linearisation;
        let n = self.normal;
        let mut s = [0.0; 2];
        for (side, rate) in s.iter_mut().enumerate() {
            self.for_side_gradient(lin, side, |d, c| {
                *rate += c * (n.x * x[d] + n.y * x[d + 1] + n.z * x[d + 2]);
            });
        }
        s
    }

    /// [`Self::apply_cross`] with the other particle's gap rate ∇_other g · x given.
    pub fn apply_cross_with(
        &self,
        out: usize,
        s: f64,
        x: &[f64],
        mut y: impl FnMut(usize, Vector3<f64>),
    ) {
        let lin = &self.linearisation;
        if let Some(sl) = &self.slide {
            sl.apply_cross(out, lin.f_n, lin.df_n, x, y);
            return;
        }
        let n = self.normal;
        let other = 1 - out;
        if lin.df_n != 0.0 && s != 0.0 {
            let f = -lin.df_n * s;
            self.for_side_gradient(lin, out, |d, c| y(d, n * (f * c)));
        }
        if let Some(fr) = &lin.friction {
            let mut du = Vector3::zeros();
            self.for_terms(|side, d, w| {
                if side == other {
                    du += Vector3::new(x[d], x[d + 1], x[d + 2]) * w;
                }
            });
            let v = fr.0 * du + fr.1 * s;
            self.for_terms(|side, d, w| {
                if side == out {
                    y(d, v * (-w));
                }
            });
        }
    }

    /// Where the element's particle a is at q: its material point, or, for a crossing element
    /// (whose a slides), the centroid of a's closest section at the last evaluation.
    pub fn a_location(&self, q: &[f64]) -> Vector3<f64> {
        match &self.slide {
            Some(sl) if sl.crossing.is_some() => sl.a_position(q),
            _ => self.a.position(q),
        }
    }

    /// Nodes (DOF bases divided by `per_node`) the element couples.
    pub fn nodes(&self, per_node: usize) -> Vec<usize> {
        let mut v = Vec::with_capacity(12);
        self.a.for_terms(|d, _| v.push(d / per_node));
        self.b.for_terms(|d, _| v.push(d / per_node));
        if let Some(sl) = &self.slide {
            v.extend(sl.window_nodes().map(|d| d / per_node));
        }
        v.sort_unstable();
        v.dedup();
        v
    }
}

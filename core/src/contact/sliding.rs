//! Sliding contact elements ([`ContactPoint::Closest`](super::element::ContactPoint)): a
//! section of filament I fixed in the material (the element's particle a), and the section of
//! filament J closest to it, found again at every evaluation over a window of J's segments
//! around the one the detection paired, the normal along the two centroids.
//!
//! With z = (Δ, d₁ᵃ, d₂ᵃ, d₁ᵇ, d₂ᵇ), Δ = x₀ᵇ − x₀ᵃ the centroids' difference and d the
//! interpolated directors, n = Δ/ρ, ρ = |Δ|, the gap is that of the two deformed sections'
//! extreme points along n,
//!
//!   g(z) = ρ − rᵃ|Gᵃᵀn| − rᵇ|Gᵇᵀn|,   G = [d₁ d₂],
//!
//! (a rigid circular section without director DOFs: ρ − rᵃ − rᵇ). J's centroids and directors
//! are interpolated by Catmull–Rom cubics over four consecutive nodes ([`Window`]): a C¹ curve,
//! so that the closest point moves smoothly where a crossing faces the concave side of J's
//! bend. J's abscissa ξ minimises G(ξ) = g(z(q, ξ)), G′(ξ*) = 0, z linear in q. By the
//! envelope theorem
//!
//!   dg/dq = ∂g/∂q,   d²g/dq² = Lᵀ H L − c cᵀ / G″,   c = ∂G′/∂q = Lᵀ H z_ξ + (∂z_ξ/∂q)ᵀ ∂g/∂z,
//!
//! L = ∂z/∂q, H = ∂²g/∂z², z_ξ = ∂z/∂ξ, G″ = z_ξᵀ H z_ξ + ∂g/∂z · z_ξξ; at a bound (a node
//! where the minimum stops, the end of the window or of the filament) the correction is
//! absent. In the elements along a zone only particle a is material: two sliding points would
//! all run to the one closest point of a crossing. A crossing gets one element instead
//! ([`Crossing`]) whose a slides over I too: (ξᵇ, ξᵃ) minimise G, and with C = [c_b c_a] and
//! G″ the 2 × 2 Hessian in the two abscissae, d²g/dq² = LᵀHL − C G″⁻¹ Cᵀ; its force is the
//! line load integrated over the crossing ([`crossing_force`]; docs/contact.md, `point`).

use super::{ContactLaw, LawScale};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Number of 3-vector blocks of z: Δ, d₁ᵃ, d₂ᵃ, d₁ᵇ, d₂ᵇ.
const BLOCKS: usize = 5;

/// The most nodal 3-vectors an element depends on: b's four stencil nodes and a's four (a
/// crossing's) or two, each with a centroid and two directors.
const MAX_ENTRIES: usize = 24;

/// One side of a sliding element: a section between two nodes of a filament.
#[derive(Debug, Clone, Copy)]
pub struct SlideSide {
    /// Centroid DOF of the segment's two nodes.
    pub nodes: [usize; 2],
    /// Local coordinate on the segment (weights 1 − ξ, ξ).
    pub xi: f64,
    pub radius: f64,
}

/// The segments of filament J that b's closest section may slide over: the segment the
/// detection paired and its neighbours, each with the nodes before and after it, over which
/// J's centreline and directors are interpolated by Catmull–Rom cubics — C¹ across the nodes,
/// so that the closest point moves smoothly where a crossing faces the concave side of J's
/// bend (a piecewise-linear centreline's kink there has two closest points, one on each
/// segment, and the closest point jumps between them).
#[derive(Debug, Clone, Copy)]
pub struct Window {
    /// Centroid DOFs of each segment's stencil P₀, P₁, P₂, P₃ (the segment runs from P₁ to P₂;
    /// `usize::MAX` where the filament ends: P₀ = 2P₁ − P₂, P₃ = 2P₂ − P₁).
    pub segments: [[usize; 4]; 3],
    pub count: u8,
    /// The segment the detection paired, where every search starts.
    pub home: u8,
    /// The segment b is on now.
    pub current: u8,
}

/// No node.
pub const NONE: usize = usize::MAX;

impl Window {
    /// A window of a single segment from node P₁ to P₂, closed at both ends.
    pub fn single(nodes: [usize; 2]) -> Self {
        Self {
            segments: [[NONE, nodes[0], nodes[1], NONE]; 3],
            count: 1,
            home: 0,
            current: 0,
        }
    }

    /// Per stencil node of segment `seg` at t: (DOF, weight, ∂/∂t, ∂²/∂t²); a missing end
    /// node's weights are folded onto the two segment nodes.
    fn stencil(&self, seg: usize, t: f64) -> [(usize, f64, f64, f64); 4] {
        let (t2, t3) = (t * t, t * t * t);
        let mut w = [
            (-t3 + 2.0 * t2 - t) * 0.5,
            (3.0 * t3 - 5.0 * t2 + 2.0) * 0.5,
            (-3.0 * t3 + 4.0 * t2 + t) * 0.5,
            (t3 - t2) * 0.5,
        ];
        let mut dw = [
            (-3.0 * t2 + 4.0 * t - 1.0) * 0.5,
            (9.0 * t2 - 10.0 * t) * 0.5,
            (-9.0 * t2 + 8.0 * t + 1.0) * 0.5,
            (3.0 * t2 - 2.0 * t) * 0.5,
        ];
        let mut ddw = [
            (-6.0 * t + 4.0) * 0.5,
            (18.0 * t - 10.0) * 0.5,
            (-18.0 * t + 8.0) * 0.5,
            (6.0 * t - 2.0) * 0.5,
        ];
        let nodes = self.segments[seg];
        for v in [&mut w, &mut dw, &mut ddw] {
            if nodes[0] == NONE {
                v[1] += 2.0 * v[0];
                v[2] -= v[0];
                v[0] = 0.0;
            }
            if nodes[3] == NONE {
                v[2] += 2.0 * v[3];
                v[1] -= v[3];
                v[3] = 0.0;
            }
        }
        std::array::from_fn(|k| (nodes[k], w[k], dw[k], ddw[k]))
    }
}

/// The geometry and last linearisation of a sliding element.
#[derive(Debug, Clone)]
pub struct Slide {
    /// Side 0: b (filament J, its ξ the closest point's on the window's current segment; its
    /// `nodes` are the detection's segment), side 1: a (filament I: material, or in a
    /// [`Crossing`] sliding too, its ξ then on the crossing window's current segment).
    pub sides: [SlideSide; 2],
    /// Where b may slide.
    pub window: Window,
    /// A crossing element's second sliding side and its gap profile.
    pub crossing: Option<Crossing>,
    /// Offsets of d₁, d₂ from the centroid DOF; `None` for rigid sections (rotational DOFs):
    /// circles of the radius about the centroids.
    pub directors: Option<[usize; 2]>,
    /// Constant added to b's centroid (the translation of a periodic image).
    pub shift: Vector3<f64>,
    /// ∂g/∂z and ∂²g/∂z² at the last evaluation; per abscissa [ξᵇ, ξᵃ] ∂z/∂ξ and H z_ξ (a's
    /// zero where a is material); G″⁻¹ over the interior abscissae (zero at a bound).
    g_z: [Vector3<f64>; BLOCKS],
    h: [[Matrix3<f64>; BLOCKS]; BLOCKS],
    t_z: [[Vector3<f64>; BLOCKS]; 2],
    ht: [[Vector3<f64>; BLOCKS]; 2],
    inv_curvature: Matrix2<f64>,
    /// A crossing element's law pieces ([`ContactLaw::pieces`] at the element's scale), asked
    /// of the law at the first evaluation and kept: the scale is fixed once detected.
    pieces: Option<Vec<f64>>,
}

/// What makes a sliding element a crossing element: a slides over I as b over J, both to the
/// crossing's closest sections, and the element carries the crossing's whole force, the law's
/// line load integrated over the crossing's gap profile ([`crossing_force`]).
#[derive(Debug, Clone, Copy)]
pub struct Crossing {
    /// The segments of filament I that a may slide over.
    pub window: Window,
    /// a's abscissa on the window's home segment at the detection, where every search starts.
    pub home_xi: f64,
    /// Curvature κ of the gap profile g(u) = g₀ + κu² along the crossing's bisector at the
    /// detection [1/length], kept for the increment.
    pub kappa: f64,
}

/// A side's position: (window segment, local abscissa).
type At = (usize, f64);

/// Block-coordinate sweeps of a crossing's closest-point search at most, and the change of
/// abscissa below which a sweep has converged.
const MAX_SWEEPS: usize = 200;
const SWEEP_TOLERANCE: f64 = 1e-14;

/// One nodal 3-vector the element's z depends on: its side (0: b, 1: a), block of z, DOF,
/// ∂z_block/∂u and ∂²z_block/∂u∂ξ (ξ that side's abscissa).
#[derive(Debug, Clone, Copy)]
struct Entry {
    side: usize,
    block: usize,
    dof: usize,
    w: f64,
    dw: f64,
}

impl Entry {
    /// Whether the block (self, other) lies within one filament's band: the same particle, its
    /// nodes at most three apart (a run with sliding elements puts those in every filament's
    /// band: `Run::prepare`) — what is assembled with the beams in a matrix-free solve; the
    /// rest is applied ([`Slide::apply_cross`]).
    fn banded(&self, other: &Entry) -> bool {
        self.side == other.side
    }
}

/// A gradient entry: the nodal 3-vector, ∂g/∂u and the closest point's correction vectors
/// ∂G′/∂u for both abscissae [ξᵇ, ξᵃ].
type Gradient = (Entry, Vector3<f64>, [Vector3<f64>; 2]);

fn v3(q: &[f64], d: usize) -> Vector3<f64> {
    Vector3::new(q[d], q[d + 1], q[d + 2])
}

/// A window's curve at (segment, t) for the 3-vectors at offset `o` of its nodes: value, first
/// and second derivative in t.
fn curve(w: &Window, q: &[f64], (seg, t): At, o: usize) -> [Vector3<f64>; 3] {
    let mut v = [Vector3::zeros(); 3];
    for &(d, w, dw, ddw) in w.stencil(seg, t).iter().filter(|s| s.0 != NONE) {
        let x = v3(q, d + o);
        v[0] += x * w;
        v[1] += x * dw;
        v[2] += x * ddw;
    }
    v
}

impl Slide {
    pub fn new(
        b: SlideSide,
        a: SlideSide,
        window: Window,
        directors: Option<[usize; 2]>,
        shift: Vector3<f64>,
    ) -> Self {
        Self {
            sides: [b, a],
            window,
            crossing: None,
            directors,
            shift,
            g_z: [Vector3::zeros(); BLOCKS],
            h: [[Matrix3::zeros(); BLOCKS]; BLOCKS],
            t_z: [[Vector3::zeros(); BLOCKS]; 2],
            ht: [[Vector3::zeros(); BLOCKS]; 2],
            inv_curvature: Matrix2::zeros(),
            pieces: None,
        }
    }

    /// A crossing element: b slides over `window` (on J), a over `a_window` (on I) from its
    /// section `a`; `kappa` the gap profile's curvature along the bisector.
    pub fn crossing(
        b: SlideSide,
        a: SlideSide,
        (window, a_window): (Window, Window),
        kappa: f64,
        directors: Option<[usize; 2]>,
        shift: Vector3<f64>,
    ) -> Self {
        let mut s = Self::new(b, a, window, directors, shift);
        s.crossing = Some(Crossing {
            window: a_window,
            home_xi: a.xi,
            kappa,
        });
        s
    }

    /// The crossing's gap-profile curvature, for a crossing element.
    pub fn kappa(&self) -> Option<f64> {
        self.crossing.map(|c| c.kappa)
    }

    /// A crossing element's κ and its law's pieces at `scale` (asked of the law once), or
    /// `None` if it is not a crossing element or the law has no pieces.
    pub fn crossing_law(
        &mut self,
        law: &dyn ContactLaw,
        scale: &LawScale,
    ) -> Option<(f64, &[f64])> {
        let kappa = self.kappa()?;
        if self.pieces.is_none() {
            self.pieces = Some(law.pieces(scale).unwrap_or_default());
        }
        let pieces = self.pieces.as_deref().filter(|p| !p.is_empty())?;
        Some((kappa, pieces))
    }

    /// The nodal 3-vectors z depends on (at most 24): b's stencil on its current segment, a's
    /// (its two nodes where it is material).
    fn entries(&self) -> impl Iterator<Item = Entry> + '_ {
        let b = self
            .window
            .stencil(self.window.current as usize, self.sides[0].xi)
            .map(|(d, w, dw, _)| (0usize, d, w, dw));
        let a = match &self.crossing {
            Some(c) => c
                .window
                .stencil(c.window.current as usize, self.sides[1].xi)
                .map(|(d, w, dw, _)| (1usize, d, w, dw)),
            None => {
                let a = self.sides[1];
                [
                    (1, a.nodes[0], 1.0 - a.xi, 0.0),
                    (1, a.nodes[1], a.xi, 0.0),
                    (1, NONE, 0.0, 0.0),
                    (1, NONE, 0.0, 0.0),
                ]
            }
        };
        b.into_iter()
            .chain(a)
            .filter(|e| e.1 != NONE && (e.2 != 0.0 || e.3 != 0.0))
            .flat_map(move |(side, d, w, dw)| {
                let sign = if side == 0 { 1.0 } else { -1.0 };
                let first = if side == 0 { 3 } else { 1 };
                let dirs = self.directors.map(|[o1, o2]| {
                    [first, first + 1].map(|block| Entry {
                        side,
                        block,
                        dof: d + if block == first { o1 } else { o2 },
                        w,
                        dw,
                    })
                });
                std::iter::once(Entry {
                    side,
                    block: 0,
                    dof: d,
                    w: sign * w,
                    dw: sign * dw,
                })
                .chain(dirs.into_iter().flatten())
            })
    }

    /// a's curve at `at` for the 3-vectors at offset `o`: the crossing window's, or the
    /// material section's interpolation (no derivatives).
    fn a_curve(&self, q: &[f64], at: At, o: usize) -> [Vector3<f64>; 3] {
        match &self.crossing {
            Some(c) => curve(&c.window, q, at, o),
            None => {
                let a = self.sides[1];
                let x = v3(q, a.nodes[0] + o) * (1.0 - a.xi) + v3(q, a.nodes[1] + o) * a.xi;
                [x, Vector3::zeros(), Vector3::zeros()]
            }
        }
    }

    /// z and, per abscissa [ξᵇ, ξᵃ], z_ξ and z_ξξ at q for b and a at `at`.
    #[allow(clippy::type_complexity)]
    fn z_at(
        &self,
        q: &[f64],
        at: [At; 2],
    ) -> (
        [Vector3<f64>; BLOCKS],
        [[Vector3<f64>; BLOCKS]; 2],
        [[Vector3<f64>; BLOCKS]; 2],
    ) {
        let mut z = [Vector3::zeros(); BLOCKS];
        let mut t = [[Vector3::zeros(); BLOCKS]; 2];
        let mut tt = [[Vector3::zeros(); BLOCKS]; 2];
        let cb = curve(&self.window, q, at[0], 0);
        let ca = self.a_curve(q, at[1], 0);
        z[0] = cb[0] + self.shift - ca[0];
        (t[0][0], tt[0][0]) = (cb[1], cb[2]);
        (t[1][0], tt[1][0]) = (-ca[1], -ca[2]);
        if let Some([o1, o2]) = self.directors {
            for (k, o) in [(1, o1), (2, o2)] {
                let c = self.a_curve(q, at[1], o);
                (z[k], t[1][k], tt[1][k]) = (c[0], c[1], c[2]);
            }
            for (k, o) in [(3, o1), (4, o2)] {
                let c = curve(&self.window, q, at[0], o);
                (z[k], t[0][k], tt[0][k]) = (c[0], c[1], c[2]);
            }
        }
        (z, t, tt)
    }

    /// ∂G/∂ξ and ∂²G/∂ξ² of abscissa `side` (0: ξᵇ, 1: ξᵃ) at `at`.
    fn slope(&self, q: &[f64], side: usize, at: [At; 2]) -> (f64, f64) {
        let (z, t, tt) = self.z_at(q, at);
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let d = gap_derivatives(&z, radii, self.directors.is_some());
        let ht = mul(&d.2, &t[side]);
        let g1: f64 = (0..BLOCKS).map(|j| d.1[j].dot(&t[side][j])).sum();
        let g2: f64 = (0..BLOCKS)
            .map(|j| t[side][j].dot(&ht[j]) + d.1[j].dot(&tt[side][j]))
            .sum();
        (g1, g2)
    }

    /// The minimum of G over segment `seg` of side `side`'s window (ξ ∈ [0, 1]), the other
    /// side at `at`: a bound where G′ points out of the segment there, else the root of G′
    /// between them (Newton safeguarded by bisection). Returns the abscissa and whether it is
    /// interior.
    fn segment_min(&self, q: &[f64], side: usize, seg: usize, mut at: [At; 2]) -> (f64, bool) {
        let mut slope = |x: f64| {
            at[side] = (seg, x);
            self.slope(q, side, at)
        };
        let (lo, hi) = (0.0, 1.0);
        let (f_lo, _) = slope(lo);
        if f_lo >= 0.0 {
            return (lo, false);
        }
        let (f_hi, _) = slope(hi);
        if f_hi <= 0.0 {
            return (hi, false);
        }
        let (mut a, mut b) = (lo, hi);
        let mut x = lo - f_lo * (hi - lo) / (f_hi - f_lo);
        for _ in 0..60 {
            let (f, c) = slope(x);
            if f == 0.0 {
                break;
            }
            if f < 0.0 {
                a = x;
            } else {
                b = x;
            }
            let newton = if c > 0.0 { x - f / c } else { f64::NAN };
            let next = if newton > a && newton < b {
                newton
            } else {
                0.5 * (a + b)
            };
            let done = (next - x).abs() <= 1e-14 || b - a <= 1e-14;
            x = next;
            if done {
                break;
            }
        }
        (x, true)
    }

    /// The closest section of side `side` to the other at `at`: the minimum over the window's
    /// home segment and, where it lies at a node shared with the next segment of the window,
    /// that segment's, and so on while the minimum runs on. Where it stops at a node (the
    /// convex side of a kink) the closest point is the node, a bound of both segments.
    fn walk(&self, q: &[f64], side: usize, at: [At; 2]) -> (At, bool) {
        let window = match side {
            0 => &self.window,
            _ => &self.crossing.as_ref().expect("a crossing element").window,
        };
        let last = window.count as usize - 1;
        let mut seg = window.home as usize;
        let (mut xi, mut interior) = self.segment_min(q, side, seg, at);
        for dir in [1i8, -1] {
            loop {
                let next = match dir {
                    1 if !interior && xi == 1.0 && seg < last => seg + 1,
                    -1 if !interior && xi == 0.0 && seg > 0 => seg - 1,
                    _ => break,
                };
                let (x, inside) = self.segment_min(q, side, next, at);
                // Back at the shared node: the minimum is there.
                let at_node = !inside && x == if dir == 1 { 0.0 } else { 1.0 };
                if at_node {
                    break;
                }
                (seg, xi, interior) = (next, x, inside);
            }
        }
        ((seg, xi), interior)
    }

    /// The crossing's closest sections on both filaments: each abscissa minimised in turn with
    /// the other held (block coordinate descent, each step exact), finished by Newton on both
    /// where both are interior.
    fn closest_pair(&self, q: &[f64], at: &mut [At; 2], interior: &mut [bool; 2]) {
        for sweep in 0..MAX_SWEEPS {
            let mut moved = false;
            for side in [1, 0] {
                let (next, inside) = self.walk(q, side, *at);
                moved |= next.0 != at[side].0 || (next.1 - at[side].1).abs() > SWEEP_TOLERANCE;
                (at[side], interior[side]) = (next, inside);
            }
            if !moved {
                return;
            }
            if sweep >= 2 && *interior == [true, true] && self.polish(q, at) {
                return;
            }
        }
    }

    /// Newton on both abscissae within their current segments; whether it converged there
    /// (`at` is left unchanged otherwise).
    fn polish(&self, q: &[f64], at: &mut [At; 2]) -> bool {
        let mut x = *at;
        for _ in 0..20 {
            let (grad, hess) = self.abscissa_derivatives(q, x);
            let Some(inv) = hess.try_inverse().filter(|_| hess.determinant() > 0.0) else {
                return false;
            };
            let step = -(inv * grad);
            for s in 0..2 {
                x[s].1 += step[s];
                if !(0.0..=1.0).contains(&x[s].1) {
                    return false;
                }
            }
            if step.amax() <= SWEEP_TOLERANCE {
                *at = x;
                return true;
            }
        }
        false
    }

    /// G′ and G″ in both abscissae [ξᵇ, ξᵃ] at `at`.
    fn abscissa_derivatives(&self, q: &[f64], at: [At; 2]) -> (Vector2<f64>, Matrix2<f64>) {
        let (z, t, tt) = self.z_at(q, at);
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let (_, g_z, h, _) = gap_derivatives(&z, radii, self.directors.is_some());
        let ht = [mul(&h, &t[0]), mul(&h, &t[1])];
        second_derivatives(&g_z, &t, &tt, &ht)
    }

    /// Finds the closest sections at q — b's to a (material), or both for a crossing element —
    /// and keeps the linearisation there; returns the gap and the normal n (from a to b).
    ///
    /// Every search starts from the detection's segments (and a crossing's a from its
    /// detected abscissa): the result does not depend on the states Newton and its line
    /// search evaluated before.
    pub fn evaluate(&mut self, q: &[f64]) -> (f64, Vector3<f64>) {
        let a_start = match &self.crossing {
            Some(c) => (c.window.home as usize, c.home_xi),
            None => (0, self.sides[1].xi),
        };
        let mut at = [(self.window.home as usize, 0.0), a_start];
        let mut interior = [false; 2];
        (at[0], interior[0]) = self.walk(q, 0, at);
        if self.crossing.is_some() {
            self.closest_pair(q, &mut at, &mut interior);
        }
        // The linearisation at the abscissae found.
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let (z, t, tt) = self.z_at(q, at);
        let (g, g_z, h, n) = gap_derivatives(&z, radii, self.directors.is_some());
        let ht = [mul(&h, &t[0]), mul(&h, &t[1])];
        let (_, g2) = second_derivatives(&g_z, &t, &tt, &ht);
        self.inv_curvature = match interior {
            [true, true] => g2
                .try_inverse()
                .filter(|_| g2.determinant() > 0.0 && g2[(0, 0)] > 0.0)
                .unwrap_or_else(Matrix2::zeros),
            [b, a] => {
                let inv = |on: bool, v: f64| if on && v > 0.0 { 1.0 / v } else { 0.0 };
                Matrix2::new(inv(b, g2[(0, 0)]), 0.0, 0.0, inv(a, g2[(1, 1)]))
            }
        };
        (self.sides[0].xi, self.window.current) = (at[0].1, at[0].0 as u8);
        if let Some(c) = &mut self.crossing {
            (self.sides[1].xi, c.window.current) = (at[1].1, at[1].0 as u8);
        }
        self.g_z = g_z;
        self.h = h;
        self.t_z = t;
        self.ht = ht;
        (g, n)
    }

    /// The curvature κ of a crossing's gap profile along its bisector at the last evaluation:
    /// both closest sections moved by ±δ of arclength along their filaments (J's in the sense
    /// of I's: the acute angle's bisector, as the intermediate geometry pairs them), the gap
    /// there g₀ + κu², u = δ|tᴵ + σtᴶ|/2 the move of their midpoint, σ = sign(tᴵ·tᴶ); for two
    /// straight axes crossing at θ, κ = 2 tan²(θ/2)/(rᴵ + rᴶ), and the filaments' own
    /// curvature round each other flattens it. None for an element that is not a crossing, or
    /// where a moved section leaves its window.
    pub fn profile_curvature(&self, q: &[f64], delta: f64) -> Option<f64> {
        let c = self.crossing.as_ref()?;
        let windows = [&self.window, &c.window];
        let at = [
            (self.window.current as usize, self.sides[0].xi),
            (c.window.current as usize, self.sides[1].xi),
        ];
        let tangent = |s: usize| curve(windows[s], q, at[s], 0)[1];
        let (tb, ta) = (tangent(0), tangent(1));
        let sigma = if ta.dot(&tb) >= 0.0 { 1.0 } else { -1.0 };
        let steps = [sigma * delta / tb.norm(), delta / ta.norm()];
        let moved = |sign: f64| -> Option<[At; 2]> {
            let mut out = at;
            for s in 0..2 {
                let (seg, xi) = (at[s].0, at[s].1 + sign * steps[s]);
                out[s] = if (0.0..=1.0).contains(&xi) {
                    (seg, xi)
                } else if xi > 1.0 && seg + 1 < windows[s].count as usize {
                    (seg + 1, xi - 1.0)
                } else if xi < 0.0 && seg > 0 {
                    (seg - 1, xi + 1.0)
                } else {
                    return None;
                };
            }
            Some(out)
        };
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let gap =
            |at: [At; 2]| gap_derivatives(&self.z_at(q, at).0, radii, self.directors.is_some()).0;
        let u = 0.5 * delta * (ta.normalize() + tb.normalize() * sigma).norm();
        let (plus, minus) = (gap(moved(1.0)?), gap(moved(-1.0)?));
        Some((plus + minus - 2.0 * gap(at)) / (2.0 * u * u))
    }

    /// Where a's centroid is at the last evaluation (a crossing's a slides).
    pub fn a_position(&self, q: &[f64]) -> Vector3<f64> {
        let at = match &self.crossing {
            Some(c) => (c.window.current as usize, self.sides[1].xi),
            None => (0, self.sides[1].xi),
        };
        self.a_curve(q, at, 0)[0]
    }

    /// The centroid DOFs of every node b (and a crossing's a) may slide over (for the
    /// tangent's pattern).
    pub fn window_nodes(&self) -> impl Iterator<Item = usize> + '_ {
        let a = self.crossing.iter().flat_map(|c| {
            c.window.segments[..c.window.count as usize]
                .iter()
                .flatten()
        });
        self.window.segments[..self.window.count as usize]
            .iter()
            .flatten()
            .chain(a)
            .copied()
            .filter(|&d| d != NONE)
    }

    /// Per nodal 3-vector of the last evaluation: ∂g/∂u and the closest point's correction
    /// vectors ∂G′/∂u for both abscissae.
    fn gradient_entries(&self) -> impl Iterator<Item = Gradient> + '_ {
        self.entries().map(|e| {
            let g = self.g_z[e.block] * e.w;
            let c = [0, 1].map(|s| {
                let own = if e.side == s { e.dw } else { 0.0 };
                self.ht[s][e.block] * e.w + self.g_z[e.block] * own
            });
            (e, g, c)
        })
    }

    /// [`Self::gradient_entries`] in a fixed array (no allocation per product), and their count.
    fn gathered(&self) -> ([Gradient; MAX_ENTRIES], usize) {
        let none = Entry {
            side: 0,
            block: 0,
            dof: 0,
            w: 0.0,
            dw: 0.0,
        };
        let mut out = [(none, Vector3::zeros(), [Vector3::zeros(); 2]); MAX_ENTRIES];
        let mut n = 0;
        for e in self.gradient_entries() {
            out[n] = e;
            n += 1;
        }
        (out, n)
    }

    /// Calls `f(side, DOF, ∂g/∂u)` for the nodal 3-vectors.
    pub fn for_gradient(&self, mut f: impl FnMut(usize, usize, Vector3<f64>)) {
        for (e, g, _) in self.gradient_entries() {
            f(e.side, e.dof, g);
        }
    }

    /// The tangent block K_ij (3 × 3) of two entries.
    fn block(
        &self,
        (ei, gi, ci): &Gradient,
        (ej, gj, cj): &Gradient,
        f_n: f64,
        df_n: f64,
    ) -> Matrix3<f64> {
        let mut k = self.h[ei.block][ej.block] * (-f_n * ei.w * ej.w) - gi * gj.transpose() * df_n;
        for (s, c_s) in ci.iter().enumerate() {
            for (u, c_u) in cj.iter().enumerate() {
                let m = self.inv_curvature[(s, u)];
                if m != 0.0 {
                    k += c_s * c_u.transpose() * (f_n * m);
                }
            }
        }
        k
    }

    /// −df_N ∇g ∇gᵀ − f_N ∇²g on the blocks that `part` selects: `block(DOF i, DOF j, 3 × 3)`.
    pub fn for_tangent(
        &self,
        f_n: f64,
        df_n: f64,
        part: Part,
        mut block: impl FnMut(usize, usize, &Matrix3<f64>),
    ) {
        let (entries, count) = self.gathered();
        let entries = &entries[..count];
        for i in entries {
            for j in entries {
                let keep = match part {
                    Part::Whole => true,
                    Part::Banded => i.0.banded(&j.0),
                    Part::BandedSide(side) => i.0.side == side && i.0.banded(&j.0),
                };
                if keep {
                    block(i.0.dof, j.0.dof, &self.block(i, j, f_n, df_n));
                }
            }
        }
    }

    /// ∇_side g · x for both sides, [b, a].
    pub fn gap_rates(&self, x: &[f64]) -> [f64; 2] {
        let mut s = [0.0; 2];
        for (e, g, _) in self.gradient_entries() {
            s[e.side] += g.dot(&v3(x, e.dof));
        }
        s
    }

    /// y_out += K_(out, other) x: the blocks that couple side `out`'s DOFs to the other side's
    /// (the rest, [`Part::Banded`], is assembled with the beams), without forming them.
    pub fn apply_cross(
        &self,
        out: usize,
        f_n: f64,
        df_n: f64,
        x: &[f64],
        mut y: impl FnMut(usize, Vector3<f64>),
    ) {
        let (entries, count) = self.gathered();
        let entries = &entries[..count];
        let mut v = [Vector3::zeros(); BLOCKS];
        let (mut sc, mut sg) = (Vector2::zeros(), 0.0);
        for (e, g, c) in entries.iter().filter(|e| e.0.side != out) {
            let xe = v3(x, e.dof);
            v[e.block] += xe * e.w;
            sc += Vector2::new(c[0].dot(&xe), c[1].dot(&xe));
            sg += g.dot(&xe);
        }
        let hv = mul(&self.h, &v);
        let m = self.inv_curvature * sc * f_n;
        for (e, g, c) in entries.iter().filter(|e| e.0.side == out) {
            let val = hv[e.block] * (-f_n * e.w) + c[0] * m[0] + c[1] * m[1] - g * (df_n * sg);
            y(e.dof, val);
        }
    }
}

/// G′ = (∂g/∂z · z_ξ) and G″ = (z_ξᵀ H z_ξ + δ ∂g/∂z · z_ξξ) for the abscissae [ξᵇ, ξᵃ] (z
/// has no mixed second derivative: each side's part of z depends on its own abscissa).
fn second_derivatives(
    g_z: &[Vector3<f64>; BLOCKS],
    t: &[[Vector3<f64>; BLOCKS]; 2],
    tt: &[[Vector3<f64>; BLOCKS]; 2],
    ht: &[[Vector3<f64>; BLOCKS]; 2],
) -> (Vector2<f64>, Matrix2<f64>) {
    let dot = |a: &[Vector3<f64>; BLOCKS], b: &[Vector3<f64>; BLOCKS]| -> f64 {
        (0..BLOCKS).map(|j| a[j].dot(&b[j])).sum()
    };
    let g1 = Vector2::new(dot(g_z, &t[0]), dot(g_z, &t[1]));
    let mut g2 = Matrix2::zeros();
    for s in 0..2 {
        for u in 0..2 {
            g2[(s, u)] = dot(&t[s], &ht[u]) + if s == u { dot(g_z, &tt[s]) } else { 0.0 };
        }
    }
    (g1, g2)
}

/// The force of a crossing element and its derivative in the gap: the law's line load
/// integrated along the crossing's bisector over the gap profile g(u) = g + κu²,
///
///   F(g) = ∫ f_N(g + κu²) du = (2/√κ) ∫₀^S f_N(g + s²) ds,   F′(g) = (2/√κ) ∫₀^S f_N′(g + s²) ds,
///
/// S = √(g_max − g), f_N zero beyond g_max (the boundary term vanishes: f_N is continuous), by
/// five-point Gauss–Legendre on each interval between the law's `pieces` (ascending gaps where
/// its expression changes, the last g_max; [`ContactLaw::pieces`]): exact for laws polynomial
/// of degree ≤ 4 in g on each piece.
pub fn crossing_force(
    law: &dyn ContactLaw,
    g: f64,
    kappa: f64,
    scale: &LawScale,
    pieces: &[f64],
) -> (f64, f64) {
    const X: [f64; 5] = [
        -0.906_179_845_938_664,
        -0.538_469_310_105_683_1,
        0.0,
        0.538_469_310_105_683_1,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.236_926_885_056_189_1,
        0.478_628_670_499_366_5,
        0.568_888_888_888_888_9,
        0.478_628_670_499_366_5,
        0.236_926_885_056_189_1,
    ];
    let (mut f, mut df) = (0.0, 0.0);
    let mut lo = 0.0;
    for &b in pieces.iter().filter(|&&b| b > g) {
        let hi = (b - g).sqrt();
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        for (x, w) in X.iter().zip(W) {
            let s = mid + half * x;
            let (fs, dfs) = law.normal_force(g + s * s, scale);
            f += w * half * fs;
            df += w * half * dfs;
        }
        lo = hi;
    }
    let c = 2.0 / kappa.sqrt();
    (c * f, c * df)
}

/// Which blocks of a sliding element's tangent to visit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    Whole,
    /// The blocks within one filament's band ([`Entry::banded`]).
    Banded,
    /// Those of one side (0: b, 1: a).
    BandedSide(usize),
}

/// H v for the block matrix H and the block vector v.
fn mul(h: &[[Matrix3<f64>; BLOCKS]; BLOCKS], v: &[Vector3<f64>; BLOCKS]) -> [Vector3<f64>; BLOCKS] {
    let mut out = [Vector3::zeros(); BLOCKS];
    for (o, row) in out.iter_mut().zip(h) {
        for (m, x) in row.iter().zip(v) {
            *o += m * x;
        }
    }
    out
}

/// The gap g(z) = ρ − rᵃ|Gᵃᵀn| − rᵇ|Gᵇᵀn|, its gradient and Hessian in z = (Δ, d₁ᵃ, d₂ᵃ, d₁ᵇ,
/// d₂ᵇ), and n; `radii` = [rᵃ, rᵇ]; without directors, ρ − rᵃ − rᵇ.
///
/// With p = Gᵀn = (d₁·n, d₂·n), σ = |p|, ŝ = p/σ, M = (I − ŝŝᵀ)/σ, m = Gŝ, P = I − nnᵀ:
/// ∂σ/∂Δ = P m/ρ, ∂σ/∂d_k = ŝ_k n, ∂²σ/∂Δ² = ∇²(n·m) + Σ M_kl (P d_k)(P d_l)ᵀ/ρ² with
/// ∇²(n·m) = −(m nᵀ + n mᵀ + (m·n)(I − 3nnᵀ))/ρ², ∂²σ/∂Δ∂d_k = ŝ_k P/ρ + Σ_l M_kl (P d_l) nᵀ/ρ,
/// ∂²σ/∂d_k∂d_l = M_kl n nᵀ; ∂²ρ/∂Δ² = P/ρ.
#[allow(clippy::type_complexity)]
pub fn gap_derivatives(
    z: &[Vector3<f64>; BLOCKS],
    radii: [f64; 2],
    directors: bool,
) -> (
    f64,
    [Vector3<f64>; BLOCKS],
    [[Matrix3<f64>; BLOCKS]; BLOCKS],
    Vector3<f64>,
) {
    let rho = z[0].norm().max(1e-300);
    let n = z[0] / rho;
    let nn = n * n.transpose();
    let p = Matrix3::identity() - nn;
    let mut g = rho;
    let mut g_z = [Vector3::zeros(); BLOCKS];
    let mut h = [[Matrix3::zeros(); BLOCKS]; BLOCKS];
    g_z[0] = n;
    h[0][0] = p / rho;
    if !directors {
        return (g - radii[0] - radii[1], g_z, h, n);
    }
    for (side, first) in [(0usize, 1usize), (1, 3)] {
        let r = radii[side];
        let d = [z[first], z[first + 1]];
        let pv = nalgebra::Vector2::new(d[0].dot(&n), d[1].dot(&n));
        let sigma = pv.norm();
        if sigma <= 1e-300 {
            continue;
        }
        let s = pv / sigma;
        let m_mat = (Matrix2::identity() - s * s.transpose()) / sigma;
        let m = d[0] * s[0] + d[1] * s[1];
        let pd = [p * d[0], p * d[1]];
        g -= r * sigma;
        g_z[0] -= p * m * (r / rho);
        for k in 0..2 {
            g_z[first + k] -= n * (r * s[k]);
        }
        let mn = m.dot(&n);
        let hf = -(m * n.transpose() + n * m.transpose() + (Matrix3::identity() - nn * 3.0) * mn)
            / (rho * rho);
        let mut hdd = hf;
        for k in 0..2 {
            for l in 0..2 {
                hdd += pd[k] * pd[l].transpose() * (m_mat[(k, l)] / (rho * rho));
            }
        }
        h[0][0] -= hdd * r;
        for k in 0..2 {
            let mut blk = p * (s[k] / rho);
            for l in 0..2 {
                blk += pd[l] * n.transpose() * (m_mat[(l, k)] / rho);
            }
            h[0][first + k] -= blk * r;
            h[first + k][0] -= blk.transpose() * r;
            for l in 0..2 {
                h[first + k][first + l] -= nn * (r * m_mat[(k, l)]);
            }
        }
    }
    (g, g_z, h, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> [Vector3<f64>; BLOCKS] {
        [
            Vector3::new(0.03, -0.02, 0.19),
            Vector3::new(0.0, 1.05, 0.02),
            Vector3::new(0.01, -0.03, 0.97),
            Vector3::new(1.0, 0.02, 0.03),
            Vector3::new(0.02, 0.05, 0.95),
        ]
    }

    /// Gradient and Hessian of the gap against central differences.
    #[test]
    fn gap_derivatives_match_finite_differences() {
        for dirs in [true, false] {
            let z = state();
            let radii = [0.1, 0.08];
            let (_, g_z, h, _) = gap_derivatives(&z, radii, dirs);
            let eps = 1e-6;
            for j in 0..BLOCKS {
                for c in 0..3 {
                    let mut zp = z;
                    zp[j][c] += eps;
                    let mut zm = z;
                    zm[j][c] -= eps;
                    let (gp, gzp, _, _) = gap_derivatives(&zp, radii, dirs);
                    let (gm, gzm, _, _) = gap_derivatives(&zm, radii, dirs);
                    let fd = (gp - gm) / (2.0 * eps);
                    assert!(
                        (fd - g_z[j][c]).abs() < 1e-8,
                        "∂g/∂z[{j}][{c}]: {fd} vs {}",
                        g_z[j][c]
                    );
                    for i in 0..BLOCKS {
                        let fd = (gzp[i] - gzm[i]) / (2.0 * eps);
                        let an = h[i][j].column(c);
                        assert!(
                            (fd - an).norm() < 1e-6,
                            "H[{i}][{j}] col {c}: {fd:?} vs {an:?} (directors {dirs})"
                        );
                    }
                }
            }
        }
    }
}

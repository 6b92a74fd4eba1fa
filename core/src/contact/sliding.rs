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
//! absent. Only particle a is material: two sliding points would both run to the one closest
//! point of a crossing, which the elements along I sample (docs/contact.md, `point`).

use nalgebra::{Matrix2, Matrix3, Vector3};

/// Number of 3-vector blocks of z: Δ, d₁ᵃ, d₂ᵃ, d₁ᵇ, d₂ᵇ.
const BLOCKS: usize = 5;

/// The most nodal 3-vectors an element depends on: b's four stencil nodes and a's two, each
/// with a centroid and two directors.
const MAX_ENTRIES: usize = 18;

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
    /// `nodes` are the detection's segment), side 1: a (filament I, material).
    pub sides: [SlideSide; 2],
    /// Where b may slide.
    pub window: Window,
    /// Offsets of d₁, d₂ from the centroid DOF; `None` for rigid sections (rotational DOFs):
    /// circles of the radius about the centroids.
    pub directors: Option<[usize; 2]>,
    /// Constant added to b's centroid (the translation of a periodic image).
    pub shift: Vector3<f64>,
    /// ∂g/∂z, ∂²g/∂z², ∂z/∂ξ and H z_ξ at the last evaluation, and 1/G″ (0 at a bound).
    g_z: [Vector3<f64>; BLOCKS],
    h: [[Matrix3<f64>; BLOCKS]; BLOCKS],
    t_z: [Vector3<f64>; BLOCKS],
    ht: [Vector3<f64>; BLOCKS],
    inv_curvature: f64,
}

/// One nodal 3-vector the element's z depends on: its side (0: b, 1: a), block of z, DOF,
/// ∂z_block/∂u and ∂²z_block/∂u∂ξ.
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

fn v3(q: &[f64], d: usize) -> Vector3<f64> {
    Vector3::new(q[d], q[d + 1], q[d + 2])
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
            directors,
            shift,
            g_z: [Vector3::zeros(); BLOCKS],
            h: [[Matrix3::zeros(); BLOCKS]; BLOCKS],
            t_z: [Vector3::zeros(); BLOCKS],
            ht: [Vector3::zeros(); BLOCKS],
            inv_curvature: 0.0,
        }
    }

    /// The nodal 3-vectors z depends on (at most 18): b's stencil on its current segment, a's
    /// two nodes.
    fn entries(&self) -> impl Iterator<Item = Entry> + '_ {
        let seg = self.window.current as usize;
        let b = self
            .window
            .stencil(seg, self.sides[0].xi)
            .map(|(d, w, dw, _)| (0usize, d, w, dw));
        let a = self.sides[1];
        let a = [
            (1usize, a.nodes[0], 1.0 - a.xi, 0.0),
            (1, a.nodes[1], a.xi, 0.0),
        ];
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

    /// z, z_ξ and z_ξξ at q for b at abscissa `xi` of window segment `seg`.
    #[allow(clippy::type_complexity)]
    fn z_at(
        &self,
        q: &[f64],
        seg: usize,
        xi: f64,
    ) -> (
        [Vector3<f64>; BLOCKS],
        [Vector3<f64>; BLOCKS],
        [Vector3<f64>; BLOCKS],
    ) {
        let a = self.sides[1];
        let lerp = |o: usize| v3(q, a.nodes[0] + o) * (1.0 - a.xi) + v3(q, a.nodes[1] + o) * a.xi;
        let st = self.window.stencil(seg, xi);
        let curve = |o: usize| {
            let mut v = [Vector3::zeros(); 3];
            for &(d, w, dw, ddw) in st.iter().filter(|s| s.0 != NONE) {
                let x = v3(q, d + o);
                v[0] += x * w;
                v[1] += x * dw;
                v[2] += x * ddw;
            }
            v
        };
        let mut z = [Vector3::zeros(); BLOCKS];
        let mut t = [Vector3::zeros(); BLOCKS];
        let mut tt = [Vector3::zeros(); BLOCKS];
        let c = curve(0);
        z[0] = c[0] + self.shift - lerp(0);
        t[0] = c[1];
        tt[0] = c[2];
        if let Some([o1, o2]) = self.directors {
            z[1] = lerp(o1);
            z[2] = lerp(o2);
            for (k, o) in [(3, o1), (4, o2)] {
                let c = curve(o);
                (z[k], t[k], tt[k]) = (c[0], c[1], c[2]);
            }
        }
        (z, t, tt)
    }

    /// G′ and G″ of b's section at abscissa `xi` of window segment `seg`.
    fn slope(&self, q: &[f64], seg: usize, xi: f64) -> (f64, f64) {
        let (z, t, tt) = self.z_at(q, seg, xi);
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let d = gap_derivatives(&z, radii, self.directors.is_some());
        let ht = mul(&d.2, &t);
        let g1: f64 = (0..BLOCKS).map(|j| d.1[j].dot(&t[j])).sum();
        let g2: f64 = (0..BLOCKS)
            .map(|j| t[j].dot(&ht[j]) + d.1[j].dot(&tt[j]))
            .sum();
        (g1, g2)
    }

    /// The minimum of G over segment `seg` (ξ ∈ [0, 1]): a bound where G′ points out of the
    /// segment there, else the root of G′ between them (Newton safeguarded by bisection).
    /// Returns the abscissa and whether it is interior.
    fn segment_min(&self, q: &[f64], seg: usize) -> (f64, bool) {
        let (lo, hi) = (0.0, 1.0);
        let (f_lo, _) = self.slope(q, seg, lo);
        if f_lo >= 0.0 {
            return (lo, false);
        }
        let (f_hi, _) = self.slope(q, seg, hi);
        if f_hi <= 0.0 {
            return (hi, false);
        }
        let (mut a, mut b) = (lo, hi);
        let mut x = lo - f_lo * (hi - lo) / (f_hi - f_lo);
        for _ in 0..60 {
            let (f, c) = self.slope(q, seg, x);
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

    /// Finds b's closest section at q and keeps the linearisation there; returns the gap and
    /// the normal n (from a to b).
    ///
    /// The minimum over the segment the detection paired; where it lies at a node shared with
    /// the next segment of the window, that segment's, and so on while the minimum runs on.
    /// Where it stops at a node (the convex side of a kink) the closest point is the node, a
    /// bound of both segments, and the tangent has no correction there. The search starts
    /// from the detection's segment at every evaluation: the result does not depend on the
    /// states Newton and its line search evaluated before.
    pub fn evaluate(&mut self, q: &[f64]) -> (f64, Vector3<f64>) {
        let last = self.window.count as usize - 1;
        let mut seg = self.window.home as usize;
        let (mut xi, mut interior) = self.segment_min(q, seg);
        for dir in [1i8, -1] {
            loop {
                let next = match dir {
                    1 if !interior && xi == 1.0 && seg < last => seg + 1,
                    -1 if !interior && xi == 0.0 && seg > 0 => seg - 1,
                    _ => break,
                };
                let (x, inside) = self.segment_min(q, next);
                // Back at the shared node: the minimum is there.
                let at_node = !inside && x == if dir == 1 { 0.0 } else { 1.0 };
                if at_node {
                    break;
                }
                (seg, xi, interior) = (next, x, inside);
            }
        }
        // The linearisation at the abscissa found.
        let radii = [self.sides[1].radius, self.sides[0].radius];
        let (z, t, tt) = self.z_at(q, seg, xi);
        let (g, g_z, h, n) = gap_derivatives(&z, radii, self.directors.is_some());
        let ht = mul(&h, &t);
        let g2: f64 = (0..BLOCKS)
            .map(|j| t[j].dot(&ht[j]) + g_z[j].dot(&tt[j]))
            .sum();
        self.sides[0].xi = xi;
        self.window.current = seg as u8;
        self.g_z = g_z;
        self.h = h;
        self.t_z = t;
        self.ht = ht;
        self.inv_curvature = if interior && g2 > 0.0 { 1.0 / g2 } else { 0.0 };
        (g, n)
    }

    /// The centroid DOFs of every node b may slide over (for the tangent's pattern).
    pub fn window_nodes(&self) -> impl Iterator<Item = usize> + '_ {
        self.window.segments[..self.window.count as usize]
            .iter()
            .flatten()
            .copied()
            .filter(|&d| d != NONE)
    }

    /// Per nodal 3-vector of the last evaluation: (side, DOF, ∂g/∂u, c) with c the closest
    /// point's correction vector ∂G′/∂u.
    fn gradient_entries(&self) -> impl Iterator<Item = (Entry, Vector3<f64>, Vector3<f64>)> + '_ {
        self.entries().map(|e| {
            let g = self.g_z[e.block] * e.w;
            let c = self.ht[e.block] * e.w + self.g_z[e.block] * e.dw;
            (e, g, c)
        })
    }

    /// [`Self::gradient_entries`] in a fixed array (no allocation per product), and their count.
    #[allow(clippy::type_complexity)]
    fn gathered(&self) -> ([(Entry, Vector3<f64>, Vector3<f64>); MAX_ENTRIES], usize) {
        let none = Entry {
            side: 0,
            block: 0,
            dof: 0,
            w: 0.0,
            dw: 0.0,
        };
        let mut out = [(none, Vector3::zeros(), Vector3::zeros()); MAX_ENTRIES];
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
        (ei, gi, ci): &(Entry, Vector3<f64>, Vector3<f64>),
        (ej, gj, cj): &(Entry, Vector3<f64>, Vector3<f64>),
        f_n: f64,
        df_n: f64,
    ) -> Matrix3<f64> {
        self.h[ei.block][ej.block] * (-f_n * ei.w * ej.w)
            + ci * cj.transpose() * (f_n * self.inv_curvature)
            - gi * gj.transpose() * df_n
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
        let (mut sc, mut sg) = (0.0, 0.0);
        for (e, g, c) in entries.iter().filter(|e| e.0.side != out) {
            let xe = v3(x, e.dof);
            v[e.block] += xe * e.w;
            sc += c.dot(&xe);
            sg += g.dot(&xe);
        }
        let hv = mul(&self.h, &v);
        for (e, g, c) in entries.iter().filter(|e| e.0.side == out) {
            let val =
                hv[e.block] * (-f_n * e.w) + c * (f_n * self.inv_curvature * sc) - g * (df_n * sg);
            y(e.dof, val);
        }
    }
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

//! Yarn envelopes by the "roughness roller" (§4.3 of the paper, its ref. [16]): the contour of
//! a yarn's cross-section traced by a virtual disc of radius R rolled around the outside of the
//! circles of its macro-filaments in a cut (`docs/envelopes.md`).
//!
//! With A the union of the filament discs and B_R a disc of radius R, the enclosed region is
//! the morphological closing (A ⊕ B_R) ⊖ B_R with its holes filled: the roller never enters the
//! bundle. It contains A and lies in A's convex hull, which it becomes as R → ∞
//! (`roller = f64::INFINITY`). Its boundary is made of arcs of the outer filaments (convex,
//! swept counter-clockwise) and, between two of them that the roller touches at once, arcs of
//! the roller (concave seen from outside, swept clockwise) — straight segments for R = ∞.
//!
//! The construction is exact (`closing.rs`): the outer boundary of the union of the discs
//! inflated by R, then each of its pieces offset inward by R — an arc of an inflated disc
//! becomes the same arc of the filament, a vertex between two inflated discs becomes a roller
//! arc centred at the vertex — and the offset trimmed where it comes closer than R to that
//! boundary (where two roller arcs cross, the closing splits into components). R = ∞ is the
//! convex hull of the discs (`hull.rs`). A bundle whose filaments lie more than 2R apart has
//! several components: all are returned, largest first.
//!
//! Its users are post-processing plugins: the fabric report (`post/report.rs`), the envelope
//! surfaces written for ParaView (`post/envelopes.rs`) and the cross-section pictures
//! (`post/picture.rs`). `cut.rs` takes the discs of a yarn out of a model at a plane normal to
//! its axis.

mod closing;
pub mod cut;
mod hull;

use nalgebra::Vector2;
use std::f64::consts::TAU;
use std::fmt;

/// A point or vector of the cut plane.
pub type P2 = Vector2<f64>;

/// The default roller radius, in macro-filament radii (the paper's 15 r_M).
pub const DEFAULT_ROLLER: f64 = 15.0;

/// A filament's section in the cut: a circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disc {
    pub centre: P2,
    pub radius: f64,
}

impl Disc {
    pub fn new(x: f64, y: f64, radius: f64) -> Self {
        Self {
            centre: P2::new(x, y),
            radius,
        }
    }
}

/// One piece of a contour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Piece {
    /// The arc c + ρ (cos t, sin t), t from `start` to `start + sweep`: `sweep > 0`
    /// (counter-clockwise) on a filament, `sweep < 0` on the roller.
    Arc {
        centre: P2,
        radius: f64,
        start: f64,
        sweep: f64,
    },
    /// A straight bridge (the roller of infinite radius).
    Segment { from: P2, to: P2 },
}

pub(crate) fn dir(t: f64) -> P2 {
    P2::new(t.cos(), t.sin())
}

impl Piece {
    /// The point at parameter `s` ∈ [0, 1].
    pub fn point(&self, s: f64) -> P2 {
        match *self {
            Piece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => centre + dir(start + s * sweep) * radius,
            Piece::Segment { from, to } => from + (to - from) * s,
        }
    }
    pub fn first(&self) -> P2 {
        self.point(0.0)
    }
    pub fn last(&self) -> P2 {
        self.point(1.0)
    }
    pub fn length(&self) -> f64 {
        match *self {
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
            Piece::Segment { from, to } => (to - from).norm(),
        }
    }
    /// Whether this is an arc of the roller (concave from outside).
    pub fn is_roller(&self) -> bool {
        matches!(*self, Piece::Arc { sweep, .. } if sweep < 0.0)
    }
    /// ½ ∫ (x dy − y dx) along the piece: the contour's area is the sum (Green).
    fn green(&self) -> f64 {
        match *self {
            Piece::Arc {
                centre: c,
                radius: r,
                start: a,
                sweep: s,
            } => {
                0.5 * (r * r * s + r * c.x * ((a + s).sin() - a.sin())
                    - r * c.y * ((a + s).cos() - a.cos()))
            }
            Piece::Segment { from, to } => 0.5 * (from.x * to.y - to.x * from.y),
        }
    }
    /// The smallest and largest coordinate `k` (0: x, 1: y) on the piece, exactly: its ends
    /// and, for an arc, the axis directions its angle range passes.
    fn extent(&self, k: usize) -> (f64, f64) {
        let (a, b) = (self.first()[k], self.last()[k]);
        let (mut lo, mut hi) = (a.min(b), a.max(b));
        if let Piece::Arc {
            centre,
            radius,
            start,
            sweep,
        } = *self
        {
            let (from, span) = if sweep >= 0.0 {
                (start, sweep)
            } else {
                (start + sweep, -sweep)
            };
            for q in 0..4 {
                let t = q as f64 * TAU / 4.0;
                if (t - from).rem_euclid(TAU) <= span {
                    let p = centre[k] + radius * dir(t)[k];
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        (lo, hi)
    }
}

/// A closed contour, counter-clockwise, and the input discs it encloses.
#[derive(Debug, Clone)]
pub struct Contour {
    pub pieces: Vec<Piece>,
    /// Indices (into the input) of the discs whose centre it encloses.
    pub discs: Vec<usize>,
}

impl Contour {
    /// The enclosed area (exact, from the arcs).
    pub fn area(&self) -> f64 {
        self.pieces.iter().map(Piece::green).sum()
    }
    pub fn perimeter(&self) -> f64 {
        self.pieces.iter().map(Piece::length).sum()
    }
    /// The bounding box (lower, upper corner), exact.
    pub fn bounds(&self) -> (P2, P2) {
        let mut lo = P2::repeat(f64::MAX);
        let mut hi = P2::repeat(f64::MIN);
        for p in &self.pieces {
            for k in 0..2 {
                let (a, b) = p.extent(k);
                lo[k] = lo[k].min(a);
                hi[k] = hi[k].max(b);
            }
        }
        (lo, hi)
    }
    /// The contour as a polygon: each arc cut into chords of at most `max_angle` radians
    /// (each piece's first point, the next piece's first point closing it).
    pub fn polygon(&self, max_angle: f64) -> Vec<P2> {
        let mut out = Vec::new();
        for p in &self.pieces {
            let n = match *p {
                Piece::Arc { sweep, .. } => (sweep.abs() / max_angle).ceil().max(1.0) as usize,
                Piece::Segment { .. } => 1,
            };
            out.extend((0..n).map(|i| p.point(i as f64 / n as f64)));
        }
        out
    }
    /// `n` points equally spaced along the contour, counter-clockwise, the first where the ray
    /// from the centroid of the polygon's vertices towards +x leaves the contour.
    pub fn resample(&self, n: usize) -> Vec<P2> {
        let total = self.perimeter();
        // Arc-length of the start point: the outermost crossing of the ray y = y_c, x > x_c.
        let poly = self.polygon(TAU / 720.0);
        let c = poly.iter().sum::<P2>() / poly.len() as f64;
        let mut s0 = 0.0;
        let (mut best, mut walked) = (f64::MIN, 0.0);
        for p in &self.pieces {
            let m = 64;
            for i in 0..m {
                let (a, b) = (
                    p.point(i as f64 / m as f64),
                    p.point((i + 1) as f64 / m as f64),
                );
                if (a.y - c.y) * (b.y - c.y) <= 0.0 && a.y != b.y {
                    let t = (c.y - a.y) / (b.y - a.y);
                    let x = a.x + t * (b.x - a.x);
                    if x > c.x && x > best {
                        best = x;
                        s0 = walked + p.length() * (i as f64 + t) / m as f64;
                    }
                }
            }
            walked += p.length();
        }
        (0..n)
            .map(|i| self.at_length((s0 + total * i as f64 / n as f64) % total))
            .collect()
    }
    /// The point at arc length `s` from the first piece's first point.
    pub fn at_length(&self, mut s: f64) -> P2 {
        for p in &self.pieces {
            let l = p.length();
            if s <= l && l > 0.0 {
                return p.point(s / l);
            }
            s -= l;
        }
        self.pieces[0].first()
    }
    /// Whether `p` lies inside (the polygon of chords of at most 1°; points within a
    /// thousandth of a radius of the contour may go either way).
    pub fn contains(&self, p: P2) -> bool {
        inside(&self.polygon(TAU / 360.0), p)
    }
}

/// Point in polygon (crossings of a ray towards +x).
pub(crate) fn inside(poly: &[P2], p: P2) -> bool {
    let mut c = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            c = !c;
        }
    }
    c
}

/// What the construction refuses.
#[derive(Debug, Clone, PartialEq)]
pub enum EnvelopeError {
    NoDiscs,
    /// A disc whose centre is not finite or whose radius is not positive and finite.
    BadDisc {
        index: usize,
    },
    /// A roller radius that is not positive (f64::INFINITY is the convex hull).
    BadRoller(f64),
    /// The pieces did not close into contours (a degenerate arrangement; a bug to report).
    Open {
        gap: f64,
    },
}

impl fmt::Display for EnvelopeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvelopeError::NoDiscs => write!(f, "no filament in the cut"),
            EnvelopeError::BadDisc { index } => write!(
                f,
                "filament {index} of the cut has a non-finite centre or a radius that is not positive"
            ),
            EnvelopeError::BadRoller(r) => {
                write!(f, "the roller radius must be positive (inf: convex hull), got {r}")
            }
            EnvelopeError::Open { gap } => write!(
                f,
                "the envelope's pieces do not close (gap {gap:e}): a degenerate arrangement of filaments"
            ),
        }
    }
}
impl std::error::Error for EnvelopeError {}

/// The envelope of `discs` traced by a roller of radius `roller` (`f64::INFINITY`: the convex
/// hull): its contours, largest area first — one for a bundle, more where the bundle is split
/// by gaps the roller passes through. Every disc is in exactly one contour's `discs`.
pub fn envelope(discs: &[Disc], roller: f64) -> Result<Vec<Contour>, EnvelopeError> {
    if discs.is_empty() {
        return Err(EnvelopeError::NoDiscs);
    }
    if let Some(index) = discs.iter().position(|d| {
        !(d.centre.x.is_finite() && d.centre.y.is_finite())
            || !(d.radius > 0.0 && d.radius.is_finite())
    }) {
        return Err(EnvelopeError::BadDisc { index });
    }
    if !(roller > 0.0) {
        return Err(EnvelopeError::BadRoller(roller));
    }
    let loops = if roller.is_infinite() {
        vec![hull::hull(discs)]
    } else {
        closing::closing(discs, roller)?
    };
    let mut contours: Vec<Contour> = loops
        .into_iter()
        .map(|pieces| Contour {
            pieces,
            discs: Vec::new(),
        })
        .collect();
    contours.sort_by(|a, b| b.area().total_cmp(&a.area()));
    let polys: Vec<Vec<P2>> = contours.iter().map(|c| c.polygon(TAU / 360.0)).collect();
    for (i, d) in discs.iter().enumerate() {
        // The closing contains every disc, so its centre is at least a radius inside one
        // contour; the nearest contour takes it should round-off put it on none.
        let k = polys
            .iter()
            .position(|p| inside(p, d.centre))
            .unwrap_or_else(|| nearest(&polys, d.centre));
        contours[k].discs.push(i);
    }
    Ok(contours)
}

fn nearest(polys: &[Vec<P2>], p: P2) -> usize {
    let dist = |poly: &Vec<P2>| poly.iter().map(|q| (q - p).norm()).fold(f64::MAX, f64::min);
    (0..polys.len())
        .min_by(|&a, &b| dist(&polys[a]).total_cmp(&dist(&polys[b])))
        .unwrap_or(0)
}

/// The length scale of an arrangement (spread of the centres plus the largest radius), for
/// relative tolerances.
pub(crate) fn scale(discs: &[Disc]) -> f64 {
    let mut lo = P2::repeat(f64::MAX);
    let mut hi = P2::repeat(f64::MIN);
    let mut r: f64 = 0.0;
    for d in discs {
        lo = lo.inf(&d.centre);
        hi = hi.sup(&d.centre);
        r = r.max(d.radius);
    }
    (hi - lo).norm() + r
}

/// Chains pieces into closed loops: each loop continues with the piece whose first point is
/// nearest the last point of the current one (`tol`: the largest gap accepted).
pub(crate) fn chain(mut pieces: Vec<Piece>, tol: f64) -> Result<Vec<Vec<Piece>>, EnvelopeError> {
    let mut loops = Vec::new();
    while let Some(first) = pieces.pop() {
        let start = first.first();
        let mut lp = vec![first];
        loop {
            let end = lp.last().unwrap().last();
            let close = (end - start).norm();
            let next = (0..pieces.len())
                .min_by(|&a, &b| {
                    (pieces[a].first() - end)
                        .norm()
                        .total_cmp(&(pieces[b].first() - end).norm())
                })
                .map(|k| (k, (pieces[k].first() - end).norm()));
            match next {
                Some((k, d)) if d < close => {
                    if d > tol {
                        return Err(EnvelopeError::Open { gap: d });
                    }
                    lp.push(pieces.swap_remove(k));
                }
                _ => {
                    if close > tol {
                        return Err(EnvelopeError::Open { gap: close });
                    }
                    break;
                }
            }
        }
        loops.push(lp);
    }
    Ok(loops)
}

pub(crate) fn loop_area(lp: &[Piece]) -> f64 {
    lp.iter().map(Piece::green).sum()
}

//! Beam–beam contact: proximity zones, intermediate geometries and contact elements
//! (paper §2.3.1–2.3.2).
//!
//! 1. Candidate segment pairs come from the broad phase; each pair's closest points
//!    (sᴵ, sᴶ) are kept when the axes are closer than rᴵ + rᴶ + margin.
//! 2. The kept pairs of one pair of filaments, sorted along I, form **proximity zones** where they
//!    are contiguous. A zone is a range of abscissae on each filament, extended by the
//!    proximity distance, with the orientation (parallel or anti-parallel) of the pairing.
//! 3. Its **intermediate geometry** pairs the two ranges linearly,
//!    x_int(ζ) = ½[xᴵ(sᴵ(ζ)) + xᴶ(sᴶ(ζ))], ζ ∈ [0, 1]: along quasi-parallel filaments it is the
//!    mid-line, at a crossing the bisector of the two axes.
//! 4. **Contact elements** sit at regularly spaced ζ_k. At each, the plane orthogonal to
//!    x_int′(ζ_k) through x_int(ζ_k) cuts both centrelines: those are the candidate sections;
//!    the normal policy gives N; the particles are the points of the deformed section contours
//!    facing each other, x = x₀ + r G a, a = GᵀN/|GᵀN|, G = [d₁ d₂] (exact for the affinely
//!    deformed disc, so flattened sections are honoured).

use super::broad::{candidate_pairs, Aabb};
use super::element::{ContactElement, Pair, Particle, Section, Support};
use super::periodic::Images;
use super::sliding::{Slide, SlideSide, Window, NONE};
use super::{ContactElementGeometry, LawScale, NormalDirectionPolicy};
use crate::model::Model;
use nalgebra::Vector3;
use rayon::prelude::*;

/// A proximity zone's intermediate geometry (`ContactDetection::span`): the ranges of
/// abscissae `a` on filament I and `b` on J (or J's periodic image, translated by `shift`)
/// that it pairs, ζ ∈ [0, 1] running along both (backwards on J unless `forward`).
struct Span<'a> {
    ca: Centreline<'a>,
    cb: Centreline<'a>,
    a: (f64, f64),
    b: (f64, f64),
    forward: bool,
    shift: Vector3<f64>,
    image: u8,
    radii: (f64, f64),
}

impl Span<'_> {
    /// The abscissa on I at ζ.
    fn sa(&self, z: f64) -> f64 {
        self.a.0 + z * (self.a.1 - self.a.0)
    }
    /// The abscissa on J at ζ.
    fn sb(&self, z: f64) -> f64 {
        if self.forward {
            self.b.0 + z * (self.b.1 - self.b.0)
        } else {
            self.b.1 - z * (self.b.1 - self.b.0)
        }
    }
    /// The intermediate geometry's point at ζ: midway between the paired sections' centres.
    fn x(&self, z: f64) -> Vector3<f64> {
        (self.ca.position(self.sa(z)) + self.cb.position(self.sb(z)) + self.shift) * 0.5
    }
}

/// Geometry of one filament's centreline at the start of the increment.
pub(crate) struct Centreline<'a> {
    pub model: &'a Model,
    pub f: usize,
    pub q: &'a [f64],
}

impl Centreline<'_> {
    pub fn n_elements(&self) -> usize {
        self.model.elements[self.f].len()
    }
    /// Nodes and local coordinate at global abscissa s ∈ [0, n_elements].
    fn locate(&self, s: f64) -> (usize, usize, f64) {
        let ne = self.n_elements();
        let e = (s.floor().max(0.0) as usize).min(ne - 1);
        let nodes = self.model.elements[self.f].nodes(e);
        let first = self.model.filaments[self.f].first_node;
        (
            first + nodes[0],
            first + nodes[1],
            (s - e as f64).clamp(0.0, 1.0),
        )
    }
    pub fn position(&self, s: f64) -> Vector3<f64> {
        self.model.point_at(self.q, self.f, s)
    }
    pub fn director(&self, s: f64, i: usize) -> Vector3<f64> {
        let (a, b, xi) = self.locate(s);
        let d = |n| self.model.director(self.q, n, i).expect("directors");
        d(a) * (1.0 - xi) + d(b) * xi
    }
    pub fn tangent(&self, s: f64) -> Vector3<f64> {
        let (a, b, _) = self.locate(s);
        (self.model.position(self.q, b) - self.model.position(self.q, a)).normalize()
    }
    /// Reference length of the element containing s.
    pub fn element_length(&self, s: f64) -> f64 {
        let (a, b, _) = self.locate(s);
        (self.model.position(&self.model.reference, b)
            - self.model.position(&self.model.reference, a))
        .norm()
    }
    /// The section at s for a sliding element.
    pub fn slide_side(&self, s: f64) -> SlideSide {
        let (na, nb, xi) = self.locate(s);
        let (p, o) = (self.model.layout.per_node, self.model.layout.position);
        SlideSide {
            nodes: [na * p + o, nb * p + o],
            xi,
            radius: self.model.filaments[self.f].section.radius,
        }
    }
    /// The segments around s that a sliding element's closest section may move over.
    pub fn window(&self, s: f64) -> Window {
        let ne = self.n_elements();
        let e = (s.floor().max(0.0) as usize).min(ne - 1);
        let (first, last) = (e.saturating_sub(1), (e + 1).min(ne - 1));
        let (p, o) = (self.model.layout.per_node, self.model.layout.position);
        let base = self.model.filaments[self.f].first_node;
        let mut w = Window::single([0, 0]);
        for (k, seg) in (first..=last).enumerate() {
            let el = &self.model.elements[self.f];
            let dof = |n: usize| (base + n) * p + o;
            let nodes = el.nodes(seg);
            let before = if seg > 0 {
                dof(el.nodes(seg - 1)[0])
            } else {
                NONE
            };
            let after = if seg + 1 < ne {
                dof(el.nodes(seg + 1)[1])
            } else {
                NONE
            };
            w.segments[k] = [before, dof(nodes[0]), dof(nodes[1]), after];
        }
        w.count = (last - first + 1) as u8;
        w.current = (e - first) as u8;
        w.home = w.current;
        w
    }
    /// The particle on the section contour at s facing direction `n`.
    pub fn particle(&self, s: f64, n: &Vector3<f64>) -> Particle {
        let m = self.model;
        let r = m.filaments[self.f].section.radius;
        let (d1, d2) = (self.director(s, 0), self.director(s, 1));
        // a = Gᵀn / |Gᵀn|, G = [d₁ d₂].
        let (g1, g2) = (d1.dot(n), d2.dot(n));
        let norm = g1.hypot(g2);
        let (a1, a2) = if norm > 1e-300 {
            (g1 / norm, g2 / norm)
        } else {
            (1.0, 0.0)
        };
        let (na, nb, xi) = self.locate(s);
        let p = m.layout.per_node;
        if m.layout.directors.len() < 2 {
            // A rigid section (rotational DOFs, no director DOFs): the contour point facing n,
            // x₀ + r (a₁d₁ + a₂d₂), with its offset frozen like n for the increment — linear in
            // the centroids: the line-to-line contact of rigid circular sections.
            let o = m.layout.position;
            let terms = vec![(na * p + o, 1.0 - xi), (nb * p + o, xi)];
            return Particle::with_terms((d1 * a1 + d2 * a2) * r, terms, None);
        }
        let (o, o1, o2) = (
            m.layout.position,
            m.layout.directors[0],
            m.layout.directors[1],
        );
        Particle {
            constant: Vector3::zeros(),
            support: Support::Section(Section {
                nodes: [(na * p + o) as u32, (nb * p + o) as u32],
                xi,
                facing: [a1, a2],
                radius: r,
                directors: [(o1 - o) as u8, (o2 - o) as u8],
            }),
        }
    }
    /// The abscissa in [lo, hi] where the centreline crosses the plane through `x` normal to
    /// `t`, the crossing nearest to `guess`; `guess` itself when there is none.
    fn plane_crossing(
        &self,
        x: &Vector3<f64>,
        t: &Vector3<f64>,
        lo: f64,
        hi: f64,
        guess: f64,
    ) -> f64 {
        let f = |s: f64| (self.position(s) - x).dot(t);
        // Search a few elements around the guess only: the cost per contact element stays
        // constant however long the zone is.
        let (lo, hi) = (lo.max(guess - 3.0), hi.min(guess + 3.0));
        let (e0, e1) = (lo.floor() as i64, hi.ceil() as i64);
        let mut best: Option<(f64, f64)> = None;
        for e in e0..e1 {
            let (a, b) = ((e as f64).max(lo), ((e + 1) as f64).min(hi));
            if b <= a {
                continue;
            }
            let (fa, fb) = (f(a), f(b));
            if fa == 0.0 || fa * fb < 0.0 || fb == 0.0 {
                let s = if fa == fb {
                    a
                } else {
                    a + (b - a) * fa / (fa - fb)
                };
                let dist = (s - guess).abs();
                if best.is_none_or(|(_, d)| dist < d) {
                    best = Some((s, dist));
                }
            }
        }
        best.map(|b| b.0).unwrap_or(guess)
    }
}

/// Closest points of segments p0–p1 and q0–q1: parameters (s, t) in [0, 1]² (Ericson §5.1.9).
pub fn closest_points(
    p0: &Vector3<f64>,
    p1: &Vector3<f64>,
    q0: &Vector3<f64>,
    q1: &Vector3<f64>,
) -> (f64, f64) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let (a, e, f) = (d1.dot(&d1), d2.dot(&d2), d2.dot(&r));
    if a <= 1e-300 && e <= 1e-300 {
        return (0.0, 0.0);
    }
    if a <= 1e-300 {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= 1e-300 {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > 1e-14 * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// Parameters of beam–beam detection.
pub(crate) struct BeamDetection<'a> {
    pub model: &'a Model,
    pub q: &'a [f64],
    pub policy: &'a dyn NormalDirectionPolicy,
    pub modulus: f64,
    /// Detection distance beyond touching, as a multiple of the smaller radius.
    pub margin: f64,
    /// Spacing of contact elements along intermediate geometries, × the smaller radius.
    pub spacing: f64,
    pub self_contact: bool,
    /// The periodic images across the cell's borders, if contact sees them.
    pub images: Option<&'a Images>,
    /// Only pairs of filaments of one yarn (`StageContact::WithinYarns`): neither another
    /// yarn's filaments nor images.
    pub within_yarns: bool,
    /// Largest error of a crossing's sampled gap, × the smaller radius (`Stage::
    /// crossing_sampling`; None: `spacing` everywhere).
    pub crossing_sampling: Option<f64>,
    /// Whether the elements slide (`ContactPoint::Closest` where it applies: the engine decides).
    pub sliding: bool,
    /// Whether sliding zones whose filaments cross get one crossing element (the law says how
    /// to integrate itself over a crossing: `ContactLaw::pieces`).
    pub crossings: bool,
}

/// Filaments cross, for a crossing element, where their tangents are at least 30° apart.
const CROSSING_COSINE: f64 = 0.866;

/// Proximity zones whose elements are built together (in parallel) before they are appended.
const ZONES_PER_CHUNK: usize = 4096;

/// A segment of a filament's centreline, or of its periodic image `image` (0: itself).
#[derive(Clone, Copy)]
struct Seg {
    f: usize,
    e: usize,
    a: Vector3<f64>,
    b: Vector3<f64>,
    r: f64,
    image: u8,
}

struct Hit {
    fa: usize,
    fb: usize,
    /// The periodic image of `fb` the hit is with (0: fb itself).
    image: u8,
    sa: f64,
    sb: f64,
    /// Element lengths on both sides and the proximity distance.
    la: f64,
    lb: f64,
    reach: f64,
}

impl BeamDetection<'_> {
    pub fn detect(&self) -> Vec<ContactElement> {
        let segs = self.segments();
        let boxes: Vec<Aabb> = segs
            .iter()
            .map(|s| Aabb::segment(&s.a, &s.b, s.r * (1.0 + 0.5 * self.margin)))
            .collect();
        let pairs = candidate_pairs(&boxes, |i, j| self.candidate(&segs[i], &segs[j]));
        let mut hits: Vec<Hit> = pairs
            .par_iter()
            .filter_map(|&(i, j)| {
                // The real segment first: the image, if any, is on the second filament.
                let (a, b) = if segs[i].image == 0 {
                    (&segs[i], &segs[j])
                } else {
                    (&segs[j], &segs[i])
                };
                let (s, t) = closest_points(&a.a, &a.b, &b.a, &b.b);
                let d = ((a.a + (a.b - a.a) * s) - (b.a + (b.b - b.a) * t)).norm();
                let reach = a.r + b.r + self.margin * a.r.min(b.r);
                (d < reach).then(|| Hit {
                    fa: a.f,
                    fb: b.f,
                    image: b.image,
                    sa: a.e as f64 + s,
                    sb: b.e as f64 + t,
                    la: (a.b - a.a).norm(),
                    lb: (b.b - b.a).norm(),
                    reach,
                })
            })
            .collect();
        // The superimposed start of a large cell has tens of millions of candidate pairs: freed
        // before the elements are built (the detection's peak memory).
        drop((pairs, boxes, segs));
        // Group by filament pair, ordered along the first filament (image pairs are already
        // in the order `Images::keeps` chose).
        for h in &mut hits {
            if h.image == 0 && (h.fa > h.fb || (h.fa == h.fb && h.sa > h.sb)) {
                std::mem::swap(&mut h.fa, &mut h.fb);
                std::mem::swap(&mut h.sa, &mut h.sb);
                std::mem::swap(&mut h.la, &mut h.lb);
            }
        }
        hits.sort_by(|x, y| {
            (x.fa, x.fb, x.image)
                .cmp(&(y.fa, y.fb, y.image))
                .then(x.sa.total_cmp(&y.sa))
        });
        let mut zones: Vec<&[Hit]> = Vec::new();
        let mut start = 0;
        for i in 1..=hits.len() {
            // A zone ends where the hits stop being contiguous along I, or jump far along J
            // (closest points of near-parallel segments are degenerate and wander by an element
            // or so along J). Distances in length, so that short elements behave as long ones.
            let split = i == hits.len() || {
                let (h, p, z) = (&hits[i], &hits[i - 1], &hits[start]);
                (h.fa, h.fb, h.image) != (z.fa, z.fb, z.image)
                    || (h.sa - p.sa) * h.la > 1.5 * h.la + h.reach
                    || (h.sb - p.sb).abs() * h.lb > 4.0 * h.lb + 2.0 * h.reach
            };
            if split {
                if i > start {
                    zones.push(&hits[start..i]);
                }
                start = i;
            }
        }
        // Built a few thousand zones at a time and appended: the elements are never held twice
        // (all zones' vectors and their concatenation would be: the zones' small vectors stay
        // in the allocator's arenas once freed), and the growing vector is moved, not copied,
        // by the allocator's remapping.
        let mut out = Vec::new();
        for chunk in zones.chunks(ZONES_PER_CHUNK) {
            let built: Vec<Vec<ContactElement>> =
                chunk.par_iter().map(|z| self.zone_elements(z)).collect();
            for z in built {
                out.extend(z);
            }
        }
        out.shrink_to_fit();
        out
    }

    /// Every filament's segments, then the images of those that lie within a box's reach of
    /// the cell (the box of all the segments), by lattice translation.
    fn segments(&self) -> Vec<Seg> {
        let m = self.model;
        let mut segs = Vec::new();
        for f in 0..m.filaments.len() {
            let r = m.filaments[f].section.radius;
            let cl = Centreline {
                model: m,
                f,
                q: self.q,
            };
            for e in 0..cl.n_elements() {
                let (a, b) = (cl.position(e as f64), cl.position(e as f64 + 1.0));
                segs.push(Seg {
                    f,
                    e,
                    a,
                    b,
                    r,
                    image: 0,
                });
            }
        }
        let Some(images) = self.images else {
            return segs;
        };
        let pad = |s: &Seg| s.r * (1.0 + 0.5 * self.margin);
        let cell = segs.iter().fold(
            Aabb {
                min: Vector3::repeat(f64::MAX),
                max: Vector3::repeat(f64::MIN),
            },
            |c, s| {
                let b = Aabb::segment(&s.a, &s.b, pad(s));
                Aabb {
                    min: c.min.inf(&b.min),
                    max: c.max.sup(&b.max),
                }
            },
        );
        let n = segs.len();
        for i in 1..images.len() as u8 {
            let t = images.translation(i);
            for k in 0..n {
                let s = &segs[k];
                let (a, b) = (s.a + t, s.b + t);
                if Aabb::segment(&a, &b, pad(s)).overlaps(&cell) {
                    segs.push(Seg {
                        a,
                        b,
                        image: i,
                        ..*s
                    });
                }
            }
        }
        segs
    }

    /// Whether two segments' boxes that overlap are a candidate pair: of two filaments, of
    /// far-apart parts of one filament (self-contact), or of a filament and another's image
    /// as `Images::keeps` chooses.
    fn candidate(&self, a: &Seg, b: &Seg) -> bool {
        if self.within_yarns {
            let yarn = |f: usize| self.model.filaments[f].yarn;
            if a.image != 0 || b.image != 0 || yarn(a.f).is_none() || yarn(a.f) != yarn(b.f) {
                return false;
            }
        }
        match (a.image, b.image, self.images) {
            (0, 0, _) => {}
            (0, i, Some(im)) => return im.keeps(a.f, b.f, i),
            (i, 0, Some(im)) => return im.keeps(b.f, a.f, i),
            _ => return false,
        }
        if a.f != b.f {
            return true;
        }
        if !self.self_contact {
            return false;
        }
        // Self-contact only between parts of a filament further apart than its section.
        let l = (a.b - a.a).norm().max(1e-300);
        let k = (2.0 * (2.0 + self.margin) * a.r / l).ceil() as usize + 1;
        a.e.abs_diff(b.e) > k
    }

    /// The intermediate geometry of a zone: its hits' ranges on both filaments extended by the
    /// proximity distance, paired along the hits (or the tangents, for a single hit).
    fn span<'s>(&'s self, zone: &[Hit]) -> Span<'s> {
        let m = self.model;
        let (fa, fb, image) = (zone[0].fa, zone[0].fb, zone[0].image);
        // Filament b, or its periodic image: b translated by `shift`.
        let shift = self
            .images
            .map_or(Vector3::zeros(), |im| im.translation(image));
        let ca = Centreline {
            model: m,
            f: fa,
            q: self.q,
        };
        let cb = Centreline {
            model: m,
            f: fb,
            q: self.q,
        };
        let (ra, rb) = (
            m.filaments[fa].section.radius,
            m.filaments[fb].section.radius,
        );
        let reach = ra + rb + self.margin * ra.min(rb);
        let (mut a0, mut a1) = (f64::MAX, f64::MIN);
        let (mut b0, mut b1) = (f64::MAX, f64::MIN);
        for h in zone {
            a0 = a0.min(h.sa);
            a1 = a1.max(h.sa);
            b0 = b0.min(h.sb);
            b1 = b1.max(h.sb);
        }
        // Orientation of the pairing: along the hits, or from the tangents for a single hit.
        let forward = if zone.len() > 1 {
            (zone.last().unwrap().sb - zone[0].sb) >= 0.0
        } else {
            ca.tangent(zone[0].sa).dot(&cb.tangent(zone[0].sb)) >= 0.0
        };
        // Extend by the proximity distance (in element units) and clamp to the filaments.
        let ext_a = reach / ca.element_length(zone[0].sa).max(1e-300);
        let ext_b = reach / cb.element_length(zone[0].sb).max(1e-300);
        Span {
            a: (
                (a0 - ext_a).max(0.0),
                (a1 + ext_a).min(ca.n_elements() as f64),
            ),
            b: (
                (b0 - ext_b).max(0.0),
                (b1 + ext_b).min(cb.n_elements() as f64),
            ),
            ca,
            cb,
            forward,
            shift,
            image,
            radii: (ra, rb),
        }
    }

    fn zone_elements(&self, zone: &[Hit]) -> Vec<ContactElement> {
        let sp = self.span(zone);
        let (ca, cb) = (&sp.ca, &sp.cb);
        let (ra, rb) = sp.radii;
        let rmin = ra.min(rb);
        // Length of the intermediate geometry, and the elements along it.
        let samples = 16;
        let len: f64 = (0..samples)
            .map(|i| {
                (sp.x((i + 1) as f64 / samples as f64) - sp.x(i as f64 / samples as f64)).norm()
            })
            .sum();
        let spacing = match self.crossing_sampling {
            Some(eps) => (self.spacing * rmin).min(crossing_spacing(
                &ca.tangent(sp.sa(0.5)),
                &cb.tangent(sp.sb(0.5)),
                ra + rb,
                eps * rmin,
            )),
            None => self.spacing * rmin,
        };
        // An odd count puts an element at ζ = ½, where the two ranges (extended symmetrically
        // about the closest points) pair the closest sections: the crossing point.
        let n = ((len / spacing).ceil() as usize).max(1) | 1;
        let weight = len.max(spacing) / n as f64;
        let directors = self.model.layout.directors.get(..2).map(|d| {
            [
                d[0] - self.model.layout.position,
                d[1] - self.model.layout.position,
            ]
        });
        let out: Vec<_> = (0..n)
            .filter_map(|k| {
                let z = (k as f64 + 0.5) / n as f64;
                self.element_at(&sp, z, 0.5 / n as f64, (spacing, weight), directors)
            })
            .collect();
        let crosses = ca.tangent(sp.sa(0.5)).dot(&cb.tangent(sp.sb(0.5))).abs() < CROSSING_COSINE;
        if self.crossings && crosses {
            if let Some(el) = self.crossing_element(&out, (ca, cb), directors, sp.shift) {
                return vec![el];
            }
        }
        out.into_iter().map(|(el, ..)| el).collect()
    }

    /// The element at ζ = `z` of the span (its neighbours `h` away): its sections where the
    /// plane normal to the intermediate geometry cuts both centrelines, and their abscissae;
    /// none where their gap exceeds the margin. `spacing` and `weight`: the zone's.
    fn element_at(
        &self,
        sp: &Span,
        z: f64,
        h: f64,
        (spacing, weight): (f64, f64),
        directors: Option<[usize; 2]>,
    ) -> Option<(ContactElement, f64, f64)> {
        let (ca, cb, shift) = (&sp.ca, &sp.cb, sp.shift);
        let rmin = sp.radii.0.min(sp.radii.1);
        let x = sp.x(z);
        let dt = sp.x((z + h).min(1.0)) - sp.x((z - h).max(0.0));
        let t = if dt.norm() > 1e-300 {
            dt.normalize()
        } else {
            ca.tangent(sp.sa(z))
        };
        let s_a = ca.plane_crossing(&x, &t, sp.a.0, sp.a.1, sp.sa(z));
        let s_b = cb.plane_crossing(&(x - shift), &t, sp.b.0, sp.b.1, sp.sb(z));
        let geom = ContactElementGeometry {
            centre_i: ca.position(s_a),
            centre_j: cb.position(s_b) + shift,
            tangent: t,
            tangent_i: ca.tangent(s_a),
            tangent_j: cb.tangent(s_b),
            filament_i: ca.f,
            filament_j: cb.f,
            abscissa_i: s_a,
            abscissa_j: s_b,
            shift_j: shift,
        };
        let normal = self.policy.normal(&geom, self.model);
        let pa = ca.particle(s_a, &normal);
        let mut pb = cb.particle(s_b, &(-normal));
        pb.constant += shift;
        let rel = pb.position(self.q) - pa.position(self.q);
        if normal.dot(&rel) > self.margin * rmin {
            return None;
        }
        let pair = Pair::Filaments {
            a: ca.f,
            b: cb.f,
            image: sp.image,
        };
        let key = (s_a * ca.element_length(s_a) / spacing).round() as i64;
        let scale = LawScale::new(self.modulus, rmin);
        let mut el = ContactElement::new(pair, key, pa, pb, normal, weight, scale, rel);
        if self.sliding {
            // A sliding element stands for the sections of I between its neighbours', which
            // the planes normal to the intermediate geometry cut h / cos apart.
            el.weight = weight / t.dot(&ca.tangent(s_a)).abs().max(0.1);
            el.slide = Some(Box::new(Slide::new(
                cb.slide_side(s_b),
                ca.slide_side(s_a),
                cb.window(s_b),
                directors,
                shift,
            )));
        }
        Some((el, s_a, s_b))
    }

    /// The crossing element of a zone whose filaments cross, from its sampled elements
    /// `sampled` (with their abscissae on I and J): the deepest one's sections,
    /// both sliding to the crossing's closest sections, and the curvature κ of the gap profile
    /// along the crossing's bisector there, g(u) = g₀ + κu² (`Slide::profile_curvature`, from
    /// gaps 0.1 r of arclength apart). None where the profile is not convex enough to be a
    /// point contact (κ r < 0.05: filaments that wrap round each other) or leaves the
    /// windows.
    fn crossing_element(
        &self,
        sampled: &[(ContactElement, f64, f64)],
        (ca, cb): (&Centreline, &Centreline),
        directors: Option<[usize; 2]>,
        shift: Vector3<f64>,
    ) -> Option<ContactElement> {
        let (deepest, s_a, s_b) = sampled
            .iter()
            .min_by(|x, y| x.0.gap.total_cmp(&y.0.gap))?
            .clone();
        let rmin = deepest.scale.radius;
        let mut slide = Slide::crossing(
            cb.slide_side(s_b),
            ca.slide_side(s_a),
            (cb.window(s_b), ca.window(s_a)),
            1.0,
            directors,
            shift,
        );
        slide.evaluate(self.q);
        let kappa = slide.profile_curvature(self.q, 0.1 * rmin)?;
        if !(kappa * rmin >= 0.05) {
            return None;
        }
        if let Some(c) = &mut slide.crossing {
            c.kappa = kappa;
        }
        let mut el = deepest;
        el.weight = 1.0;
        el.slide = Some(Box::new(slide));
        Some(el)
    }
}

/// The largest error of a crossing's sampled gap, × the smaller radius, of the stages that load
/// a relaxed fabric (`Stage::crossing_sampling`: transverse compression, forming).
pub const LOADING_CROSSING_SAMPLING: f64 = 0.005;

/// The element spacing along the intermediate geometry of two filaments crossing with tangents
/// `ta`, `tb` (radii summing to `r_sum`) for which the gap an element measures at a crossing
/// point midway between two elements exceeds the crossing's own by at most `error`.
///
/// Two straight axes crossing at the angle θ, paired along their bisector: the sections an
/// element at a distance u from the crossing point pairs are w = 2u tan(θ/2) apart across the
/// normal, and their gap exceeds the crossing's by √(d² + w²) − d ≈ w²/(2 r_sum) (d ≈ r_sum the
/// distance of the axes). A spacing h leaves the crossing point at most h/2 from an element:
/// h ≤ √(2 r_sum error) / tan(θ/2). Along parallel filaments (θ → 0) the bound is void; at a
/// right angle with an error of 0.005 r it is 0.14 r for equal radii. A crossing is a point contact, the
/// gap sharply least at it: at the default spacing of one radius its elements would miss a
/// penetration by up to r/8, and more once the filaments slide along each other within the
/// increment (the elements keep their material sections) — yarns pressed against crossing yarns
/// slide sideways, which under transverse compression hid penetrations of 0.2–0.4 r from the
/// increment's elements.
pub fn crossing_spacing(ta: &Vector3<f64>, tb: &Vector3<f64>, r_sum: f64, error: f64) -> f64 {
    let c = ta.dot(tb).abs().min(1.0);
    let half_tan = ((1.0 - c) / (1.0 + c)).sqrt();
    if half_tan < 1e-12 {
        return f64::INFINITY;
    }
    (2.0 * r_sum * error).sqrt() / half_tan
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two touching axes crossing at θ, paired along their bisector: an element h/2 from the
    /// crossing point (the furthest a spacing h leaves it) pairs sections w = h tan(θ/2) apart
    /// across the normal, whose gap exceeds the crossing's by √(d² + w²) − d, d = r_sum: at
    /// the spacing `crossing_spacing` gives, that excess is the error asked for (to second
    /// order in w/d); along parallel axes there is no bound.
    #[test]
    fn crossing_spacing_bounds_the_sampled_gap() {
        let (r, error) = (0.1, 0.005 * 0.1);
        for theta in [20f64, 45.0, 90.0] {
            let t = theta.to_radians();
            let ta = Vector3::new((t / 2.0).cos(), -(t / 2.0).sin(), 0.0);
            let tb = Vector3::new((t / 2.0).cos(), (t / 2.0).sin(), 0.0);
            let h = crossing_spacing(&ta, &tb, 2.0 * r, error);
            let w = h * (t / 2.0).tan();
            let excess = ((2.0 * r).powi(2) + w * w).sqrt() - 2.0 * r;
            assert!(
                excess <= error && excess > 0.99 * error,
                "θ = {theta}°: h = {h}, excess {excess} for {error}"
            );
        }
        // At a right angle, 0.14 r for equal radii; anti-parallel tangents are parallel axes.
        let h = crossing_spacing(&Vector3::x(), &Vector3::y(), 2.0 * r, error);
        assert!((h / r - 0.1414).abs() < 1e-3, "{}", h / r);
        assert!(crossing_spacing(&Vector3::x(), &-Vector3::x(), 2.0 * r, error).is_infinite());
    }

    #[test]
    fn closest_points_of_crossing_and_parallel_segments() {
        let (s, t) = closest_points(
            &Vector3::new(-1.0, 0.0, 0.0),
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(0.2, -1.0, 1.0),
            &Vector3::new(0.2, 1.0, 1.0),
        );
        assert!((s - 0.6).abs() < 1e-12 && (t - 0.5).abs() < 1e-12);
        let (s, t) = closest_points(
            &Vector3::zeros(),
            &Vector3::x(),
            &Vector3::new(2.0, 1.0, 0.0),
            &Vector3::new(3.0, 1.0, 0.0),
        );
        assert!((s - 1.0).abs() < 1e-12 && t.abs() < 1e-12);
    }
}

//! The roughness-roller envelope (`tela_plugins::post::envelope`) on constructed bundles whose answers
//! are known: analytic areas (one disc, two discs bridged or pinched by the roller, a row, the
//! hexagonal bundle of 7, its convex hull), an independent convex hull of sampled circle
//! points, a C-shaped bundle whose notch a large roller bridges and a small one follows, and
//! the containment every envelope must satisfy.

use std::f64::consts::{PI, TAU};
use tela_plugins::post::envelope::{envelope, Contour, Disc, Piece, P2};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn one(discs: &[Disc], roller: f64) -> Contour {
    let c = envelope(discs, roller).unwrap();
    assert_eq!(c.len(), 1, "one contour expected, got {}", c.len());
    c.into_iter().next().unwrap()
}

/// Two discs of radius r at distance d, the roller R touching both on each side, not pinched
/// (the roller's lowest point above the line of centres, h ≥ R). With cos γ = d / 2(r + R),
/// the vertex of the inflated discs at height h = (r + R) sin γ and α = π/2 − γ the half-angle
/// at it: two filament sectors of angle 2(π − γ), plus the two triangles (c₁, c₂, v) less the
/// roller sectors of angle 2α:  A = 2 r² (π − γ) + d h − 2 R² α.
fn two_bridged(r: f64, d: f64, big_r: f64) -> f64 {
    let g = (d / (2.0 * (r + big_r))).acos();
    let h = (r + big_r) * g.sin();
    assert!(h >= big_r, "pinched: use two_pinched");
    2.0 * r * r * (PI - g) + d * h - 2.0 * big_r * big_r * (PI / 2.0 - g)
}

/// The same when the rollers from both sides overlap (h < R): the closing splits on the line
/// of centres at x = ±√(R² − h²) from the middle, and each part is the filament's sector plus
/// twice the triangle (c, X, v) less the roller's sector between v→c and v→X (half-angles α
/// and δ = asin(√(R² − h²)/R) from the vertical):  A = r² (π − γ) + (d/2 − x) h − R² (α − δ).
fn two_pinched(r: f64, d: f64, big_r: f64) -> f64 {
    let g = (d / (2.0 * (r + big_r))).acos();
    let h = (r + big_r) * g.sin();
    assert!(h < big_r);
    let x = (big_r * big_r - h * h).sqrt();
    let (alpha, delta) = (PI / 2.0 - g, (x / big_r).asin());
    r * r * (PI - g) + (d / 2.0 - x) * h - big_r * big_r * (alpha - delta)
}

fn hexagonal(r: f64) -> Vec<Disc> {
    let mut d = vec![Disc::new(0.0, 0.0, r)];
    d.extend((0..6).map(|k| {
        let t = k as f64 * TAU / 6.0;
        Disc::new(2.0 * r * t.cos(), 2.0 * r * t.sin(), r)
    }));
    d
}

#[test]
fn a_single_filament_is_its_own_circle() {
    for roller in [0.1, 15.0, f64::INFINITY] {
        let c = one(&[Disc::new(1.0, -2.0, 0.5)], roller);
        assert!(rel(c.area(), PI * 0.25) < 1e-14, "{}", c.area());
        let (lo, hi) = c.bounds();
        assert!((lo - P2::new(0.5, -2.5)).norm() < 1e-14, "{lo}");
        assert!((hi - P2::new(1.5, -1.5)).norm() < 1e-14, "{hi}");
        assert_eq!(c.discs, vec![0]);
    }
}

#[test]
fn two_filaments_bridged_by_the_roller_match_the_analytic_area() {
    let r = 1.0;
    for (d, big_r) in [
        (2.0, 15.0),
        (1.5, 15.0),
        (6.0, 15.0),
        (2.0, 0.5),
        (3.0, 4.0),
    ] {
        let discs = [Disc::new(-d / 2.0, 0.0, r), Disc::new(d / 2.0, 0.0, r)];
        let c = one(&discs, big_r);
        let want = two_bridged(r, d, big_r);
        assert!(
            rel(c.area(), want) < 1e-12,
            "d {d} R {big_r}: {} vs {want}",
            c.area()
        );
        assert_eq!(c.pieces.iter().filter(|p| p.is_roller()).count(), 2);
        // Width and height are the discs' extents (the closing lies in the hull).
        let (lo, hi) = c.bounds();
        assert!(rel(hi.x - lo.x, d + 2.0 * r) < 1e-12 && rel(hi.y - lo.y, 2.0 * r) < 1e-12);
    }
    // The infinite roller: the stadium π r² + 2 r d.
    let c = one(
        &[Disc::new(-3.0, 0.0, r), Disc::new(3.0, 0.0, r)],
        f64::INFINITY,
    );
    assert!(rel(c.area(), PI + 12.0) < 1e-13, "{}", c.area());
    assert!(c.pieces.iter().all(|p| !p.is_roller()));
}

#[test]
fn a_waist_narrower_than_the_roller_splits_the_closing_and_a_wide_gap_separates_the_filaments() {
    let (r, big_r) = (1.0, 15.0);
    // Pinched: the inflated discs overlap (d < 2(r + R) = 32) but h < R (d > 2√(r² + 2rR)).
    let d = 20.0;
    let discs = [Disc::new(-d / 2.0, 0.0, r), Disc::new(d / 2.0, 0.0, r)];
    let c = envelope(&discs, big_r).unwrap();
    assert_eq!(c.len(), 2);
    let want = two_pinched(r, d, big_r);
    for (k, part) in c.iter().enumerate() {
        assert!(rel(part.area(), want) < 1e-12, "{} vs {want}", part.area());
        assert_eq!(part.discs.len(), 1, "part {k}");
    }
    assert_ne!(c[0].discs, c[1].discs);
    // At the pinch's onset (h = R) both formulas agree.
    let d0 = 2.0 * (r * r + 2.0 * r * big_r).sqrt();
    assert!(
        rel(
            2.0 * two_pinched(r, d0 * (1.0 + 1e-12), big_r),
            two_bridged(r, d0, big_r)
        ) < 1e-9
    );
    // Farther than 2R apart: two bare circles.
    let discs = [Disc::new(-20.0, 0.0, r), Disc::new(20.0, 0.0, r)];
    let c = envelope(&discs, big_r).unwrap();
    assert_eq!(c.len(), 2);
    for part in &c {
        assert!(rel(part.area(), PI) < 1e-14);
    }
}

#[test]
fn the_hexagonal_bundle_of_seven_between_the_discs_and_the_hull() {
    let r = 0.1095;
    let discs = hexagonal(r);
    // R → ∞: the hexagon of side 2r, a band of width r along its perimeter 12r, and the six
    // corners' sectors making up one disc.
    let hull = 6.0 * 3f64.sqrt() * r * r + 12.0 * r * r + PI * r * r;
    let c = one(&discs, f64::INFINITY);
    assert!(rel(c.area(), hull) < 1e-13, "{} vs {hull}", c.area());
    assert_eq!(c.discs.len(), 7);
    // Finite R: the roller touches two neighbouring outer discs only (never the centre one),
    // so each of the 6 notches loses, against the straight bridge, half of what the pair's
    // shape lacks against the stadium: A = hull − 3 (π r² + 4 r² − A₂(2r)).
    let union = 7.0 * PI * r * r;
    let mut last = hull;
    for k in [1e4, 100.0, 15.0, 5.0, 2.0, 1.0, 0.5, 0.1] {
        let a = one(&discs, k * r).area();
        let want = hull - 3.0 * (PI * r * r + 4.0 * r * r - two_bridged(r, 2.0 * r, k * r));
        // Both sides subtract terms of order R² to get one of order r²: round-off grows as
        // (R/r)².
        assert!(
            rel(a, want) < 1e-12 + 1e-15 * k * k,
            "R = {k} r: {a} vs {want}"
        );
        assert!(
            a > union && a < last,
            "R = {k} r: {a} not in ({union}, {last})"
        );
        last = a;
    }
}

#[test]
fn a_row_of_filaments() {
    let r = 1.0;
    let row: Vec<Disc> = (0..5).map(|i| Disc::new(2.0 * i as f64, 0.0, r)).collect();
    let c = one(&row, f64::INFINITY);
    assert!(rel(c.area(), PI + 16.0) < 1e-13, "{}", c.area());
    // Finite R: the shapes of the four neighbouring pairs, overlapping in the three inner discs.
    for big_r in [15.0, 1.0] {
        let c = one(&row, big_r);
        let want = 4.0 * two_bridged(r, 2.0, big_r) - 3.0 * PI;
        assert!(rel(c.area(), want) < 1e-12, "{} vs {want}", c.area());
        let (lo, hi) = c.bounds();
        assert!(rel(hi.x - lo.x, 10.0) < 1e-12 && rel(hi.y - lo.y, 2.0) < 1e-12);
    }
}

#[test]
fn coincident_filaments_count_once_in_the_contour() {
    let r = 1.0;
    let base = [Disc::new(0.0, 0.0, r), Disc::new(3.0, 0.0, r)];
    let doubled = [base[0], base[1], base[0]];
    for roller in [15.0, f64::INFINITY] {
        let (a, b) = (one(&base, roller), one(&doubled, roller));
        assert!(rel(a.area(), b.area()) < 1e-14);
        assert_eq!(b.discs.len(), 3);
    }
}

/// Circles of radius r on three quarters of a ring of radius 6r (tangent neighbours), opening
/// towards +x: the ring's inside is a cavity of radius 5r reached through a mouth wider than a
/// roller of 2r, narrower than one of 100r.
fn c_shape(r: f64) -> Vec<Disc> {
    let step = 2.0 * (1.0 / 6.0f64).asin();
    let n = (1.5 * PI / step) as usize + 1;
    (0..n)
        .map(|k| {
            let t = PI / 4.0 + k as f64 * step;
            Disc::new(6.0 * r * t.cos(), 6.0 * r * t.sin(), r)
        })
        .collect()
}

#[test]
fn a_notch_is_bridged_by_a_large_roller_and_followed_by_a_small_one() {
    let r = 1.0;
    let discs = c_shape(r);
    let hull = one(&discs, f64::INFINITY);
    let large = one(&discs, 100.0 * r);
    let small = one(&discs, 2.0 * r);
    let (h, l, s) = (hull.area(), large.area(), small.area());
    println!("hull {h}, R = 100 r: {l}, R = 2 r: {s}");
    assert!(l < h && rel(l, h) < 0.05, "large roller {l} vs hull {h}");
    assert!(
        large.contains(P2::zeros()),
        "the large roller bridges the mouth"
    );
    assert!(
        !small.contains(P2::zeros()),
        "the small roller enters the cavity"
    );
    assert!(s < 0.5 * h, "small roller {s} vs hull {h}");
    assert!(s > discs.len() as f64 * PI * r * r);
    // The small roller's contour is concave where it rolls in the cavity: roller arcs face the
    // centre there.
    assert!(small.pieces.iter().any(|p| match *p {
        Piece::Arc {
            centre,
            radius,
            sweep,
            ..
        } => sweep < 0.0 && centre.norm() + radius < 6.0 * r,
        _ => false,
    }));
    let mut last = h;
    for k in [1e3, 100.0, 30.0, 15.0, 6.0, 4.0, 2.0, 1.0] {
        let a = one(&discs, k * r).area();
        assert!(a <= last * (1.0 + 1e-12), "R = {k} r: {a} after {last}");
        last = a;
    }
}

/// A deterministic scatter of discs of different radii.
fn scatter(n: usize, seed: u64) -> Vec<Disc> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| Disc::new(10.0 * next(), 4.0 * next(), 0.5 + next()))
        .collect()
}

/// Andrew's monotone chain on sampled circle points: the hull's area, independently.
fn sampled_hull_area(discs: &[Disc], m: usize) -> f64 {
    let mut pts: Vec<(f64, f64)> = discs
        .iter()
        .flat_map(|d| {
            (0..m).map(move |i| {
                let t = i as f64 * TAU / m as f64;
                (
                    d.centre.x + d.radius * t.cos(),
                    d.centre.y + d.radius * t.sin(),
                )
            })
        })
        .collect();
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let it: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in it {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], p) <= 0.0 {
                h.pop();
            }
            h.push(p);
        }
        h.pop();
    }
    (0..h.len())
        .map(|i| {
            let (a, b) = (h[i], h[(i + 1) % h.len()]);
            0.5 * (a.0 * b.1 - b.0 * a.1)
        })
        .sum()
}

#[test]
fn the_infinite_roller_is_the_convex_hull_of_the_circles() {
    for seed in 1..6 {
        let discs = scatter(12, seed);
        let c = one(&discs, f64::INFINITY);
        // The sampled hull is inscribed: it misses at most the sagitta r(1 − cos(π/m)) along
        // the perimeter.
        let m = 20_000;
        let sampled = sampled_hull_area(&discs, m);
        let sag = 1.5 * (1.0 - (PI / m as f64).cos()) * c.perimeter();
        assert!(
            c.area() >= sampled && c.area() - sampled <= sag,
            "seed {seed}: {} vs sampled {sampled}",
            c.area()
        );
        // A very large finite roller tends to it from below.
        let big = envelope(&discs, 1e4).unwrap();
        assert_eq!(big.len(), 1);
        let a = big[0].area();
        assert!(a <= c.area() && rel(a, c.area()) < 1e-3, "seed {seed}: {a}");
    }
}

#[test]
fn the_contour_never_enters_a_filament_and_no_filament_leaves_it() {
    let mut cases = vec![hexagonal(1.0), c_shape(1.0)];
    cases.extend((1..5).map(|s| scatter(15, 100 + s)));
    for (n, discs) in cases.iter().enumerate() {
        for roller in [0.3, 1.0, 3.0, 15.0, f64::INFINITY] {
            let contours = envelope(discs, roller).unwrap();
            let mut owned = vec![0; discs.len()];
            for c in &contours {
                for p in &c.pieces {
                    for i in 0..=16 {
                        let x = p.point(i as f64 / 16.0);
                        for (k, d) in discs.iter().enumerate() {
                            let gap = (x - d.centre).norm() - d.radius;
                            assert!(
                                gap > -1e-9,
                                "case {n}, R {roller}: contour in disc {k} by {gap}"
                            );
                        }
                    }
                }
                for &k in &c.discs {
                    owned[k] += 1;
                    let d = discs[k];
                    for i in 0..90 {
                        let t = i as f64 * TAU / 90.0;
                        let x = d.centre + P2::new(t.cos(), t.sin()) * d.radius * (1.0 - 1e-4);
                        assert!(
                            c.contains(x),
                            "case {n}, R {roller}: disc {k} leaves its contour"
                        );
                    }
                }
            }
            assert!(
                owned.iter().all(|&o| o == 1),
                "case {n}, R {roller}: {owned:?}"
            );
        }
    }
}

#[test]
fn bad_input_is_refused() {
    use tela_plugins::post::envelope::EnvelopeError;
    assert_eq!(envelope(&[], 1.0).unwrap_err(), EnvelopeError::NoDiscs);
    let d = [Disc::new(0.0, 0.0, 1.0), Disc::new(1.0, f64::NAN, 1.0)];
    assert_eq!(
        envelope(&d, 1.0).unwrap_err(),
        EnvelopeError::BadDisc { index: 1 }
    );
    assert_eq!(
        envelope(&d[..1], 0.0).unwrap_err(),
        EnvelopeError::BadRoller(0.0)
    );
    let e = envelope(&d[..1], -1.0).unwrap_err().to_string();
    assert!(e.contains("roller radius must be positive"), "{e}");
}

/// A closed ring of filaments around a cavity a small roller would fit in: the roller rolls
/// outside only, so the cavity is inside the envelope (the holes of the closing are filled).
#[test]
fn a_closed_ring_keeps_its_cavity_inside() {
    let r = 1.0;
    let n = (PI / (1.0 / 6.0f64).asin()) as usize; // tangent or nearly on a ring of 6r
    let ring: Vec<Disc> = (0..n)
        .map(|k| {
            let t = k as f64 * TAU / n as f64;
            Disc::new(6.0 * r * t.cos(), 6.0 * r * t.sin(), r)
        })
        .collect();
    let c = one(&ring, 2.0 * r);
    assert!(c.contains(P2::zeros()));
    assert!(c.area() > PI * 36.0 && c.area() < PI * 49.0, "{}", c.area());
}

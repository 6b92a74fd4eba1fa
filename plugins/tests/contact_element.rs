//! The contact element's tangent is the derivative of its residual, in contact without
//! friction, in stick and in slip (the non-symmetric part included).

use tela_core::bc::TangentSink;
use tela_core::contact::element::{ContactElement, ContactPoint, Pair, Particle, Section, Support};
use tela_core::contact::{FrictionState, LawScale, NoReduction};
use tela_core::prelude::*;
use tela_plugins::contact::{Penalty, PenaltyCoulomb};

struct Dense(usize, Vec<f64>);
impl TangentSink for Dense {
    fn add(&mut self, i: usize, j: usize, v: f64) {
        self.1[j * self.0 + i] += v;
    }
}

fn element(start_traction: Vector3<f64>) -> ContactElement {
    // Particle a on "nodal vectors" at DOFs 0, 3, 6; particle b on DOFs 9, 12 (two bodies).
    let a = Particle::with_terms(
        Vector3::zeros(),
        vec![(0, 0.7), (3, 0.3 * 0.1), (6, 0.2)],
        None,
    );
    let b = Particle::with_terms(
        Vector3::new(0.0, 0.0, -0.05),
        vec![(9, 0.6), (12, 0.4)],
        None,
    );
    let pair = Pair::Filaments {
        a: 0,
        b: 1,
        image: 0,
    };
    let scale = LawScale::new(1000.0, 0.1);
    let normal = Vector3::new(0.1, -0.2, 1.0).normalize();
    let mut el = ContactElement::new(
        pair,
        0,
        a,
        b,
        normal,
        0.3,
        scale,
        Vector3::new(0.01, -0.02, 0.0),
    );
    el.g_initial = -0.001;
    el.friction = FrictionState {
        traction: start_traction,
        sticking: true,
        frozen: None,
    };
    el
}

fn check(law: &PenaltyCoulomb, q: &[f64], start: Vector3<f64>) -> (f64, bool) {
    let n = q.len();
    let mut el = element(start);
    let mut r = vec![0.0; n];
    let mut k = Dense(n, vec![0.0; n * n]);
    el.evaluate(q, law, &NoReduction, 1.0, &mut r);
    el.add_tangent(&mut k, false);
    let sticking = el.sticking;
    assert!(el.normal_force > 0.0, "the test point must be in contact");
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    let scale = k.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for j in 0..n {
        let mut qp = q.to_vec();
        qp[j] += h;
        let mut rp = vec![0.0; n];
        element(start).evaluate(&qp, law, &NoReduction, 1.0, &mut rp);
        qp[j] -= 2.0 * h;
        let mut rm = vec![0.0; n];
        element(start).evaluate(&qp, law, &NoReduction, 1.0, &mut rm);
        for i in 0..n {
            worst = worst.max(((rp[i] - rm[i]) / (2.0 * h) - k.1[j * n + i]).abs());
        }
    }
    (worst / scale, sticking)
}

#[test]
fn contact_tangent_matches_finite_differences_without_friction_in_stick_and_in_slip() {
    let q: Vec<f64> = (0..15).map(|i| 0.01 * ((i * 7 % 5) as f64 - 2.0)).collect();
    let frictionless = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    let (e, _) = check(&frictionless, &q, Vector3::zeros());
    assert!(e < 1e-6, "frictionless: {e:e}");
    let sticky = PenaltyCoulomb {
        friction: 0.5,
        slip_length: 10.0,
        transition: Default::default(),
        ..frictionless.clone()
    };
    let (e, st) = check(&sticky, &q, Vector3::zeros());
    assert!(st, "large elastic slip: sticking");
    assert!(e < 1e-6, "stick: {e:e}");
    let slippery = PenaltyCoulomb {
        friction: 0.5,
        slip_length: 0.001,
        transition: Default::default(),
        ..frictionless.clone()
    };
    let (e, st) = check(&slippery, &q, Vector3::new(0.001, 0.0, 0.0));
    assert!(!st, "small elastic slip: sliding");
    assert!(e < 1e-6, "slip: {e:e}");
}

/// Two crossing filament segments, 9 DOFs per node (x₀, d₁, d₂): a along x (nodes 0, 1), b
/// along y (nodes 2, 3), b above a and penetrating it; the particles face each other along N.
fn crossing(point: ContactPoint, q: &[f64]) -> ContactElement {
    let r = 0.1;
    let normal = Vector3::new(0.05, -0.03, 1.0).normalize();
    let particle = |n0: usize, xi: f64, facing: Vector3<f64>| {
        let node =
            |n: usize, o: usize| Vector3::new(q[9 * n + o], q[9 * n + o + 1], q[9 * n + o + 2]);
        let d1 = node(n0, 3) * (1.0 - xi) + node(n0 + 1, 3) * xi;
        let d2 = node(n0, 6) * (1.0 - xi) + node(n0 + 1, 6) * xi;
        let (g1, g2) = (d1.dot(&facing), d2.dot(&facing));
        let (a1, a2) = (g1 / g1.hypot(g2), g2 / g1.hypot(g2));
        Particle {
            constant: Vector3::zeros(),
            support: Support::Section(Section {
                nodes: [9 * n0 as u32, 9 * (n0 as u32 + 1)],
                xi,
                facing: [a1, a2],
                radius: r,
                directors: [3, 6],
            }),
        }
    };
    let a = particle(0, 0.4, normal);
    let b = particle(2, 0.55, -normal);
    let start = b.position(q) - a.position(q) + Vector3::new(0.002, -0.001, 0.0);
    let scale = LawScale::new(1000.0, r);
    let mut el = ContactElement::new(
        Pair::Filaments {
            a: 0,
            b: 1,
            image: 0,
        },
        0,
        a,
        b,
        normal,
        0.3,
        scale,
        start,
    );
    el.point = point;
    el
}

/// Residual and tangent at q, and the largest difference between the tangent and central
/// differences of the residual (relative to the largest tangent entry).
fn crossing_check(law: &PenaltyCoulomb, point: ContactPoint, q: &[f64]) -> f64 {
    let n = q.len();
    let mut r = vec![0.0; n];
    let mut k = Dense(n, vec![0.0; n * n]);
    let mut el = crossing(point, q);
    el.evaluate(q, law, &NoReduction, 1.0, &mut r);
    el.add_tangent(&mut k, false);
    assert!(el.normal_force > 0.0, "the test point must be in contact");
    let h = 1e-7;
    let scale = k.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let mut qp = q.to_vec();
        let mut rp = vec![0.0; n];
        let mut rm = vec![0.0; n];
        qp[j] += h;
        // The element keeps the particles and the normal of its detection at q.
        let mut e = crossing(point, q);
        e.evaluate(&qp, law, &NoReduction, 1.0, &mut rp);
        qp[j] -= 2.0 * h;
        let mut e = crossing(point, q);
        e.evaluate(&qp, law, &NoReduction, 1.0, &mut rm);
        for i in 0..n {
            worst = worst.max(((rp[i] - rm[i]) / (2.0 * h) - k.1[j * n + i]).abs());
        }
    }
    worst / scale
}

fn crossing_state() -> Vec<f64> {
    // Centroids, slightly stretched and sheared directors (flattened sections).
    let nodes = [
        ([-0.5, 0.0, 0.0], [0.0, 1.05, 0.02], [0.01, -0.03, 0.97]),
        ([0.5, 0.01, 0.0], [0.0, 0.98, -0.05], [-0.02, 0.04, 1.02]),
        ([0.0, -0.5, 0.185], [1.0, 0.0, 0.03], [0.02, 0.05, 0.95]),
        ([0.02, 0.5, 0.19], [1.03, 0.01, -0.02], [0.0, -0.04, 1.01]),
    ];
    nodes
        .iter()
        .flat_map(|(x, d1, d2)| x.iter().chain(d1).chain(d2).copied())
        .collect()
}

#[test]
fn extreme_point_gap_is_the_support_function_and_its_tangent_is_exact() {
    let q = crossing_state();
    let law = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    // The gap: the two sections' support functions along N, computed directly.
    let mut el = crossing(ContactPoint::Extreme, &q);
    el.evaluate(&q, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
    let n = el.normal;
    let node = |k: usize, o: usize| Vector3::new(q[9 * k + o], q[9 * k + o + 1], q[9 * k + o + 2]);
    let support = |k: usize, xi: f64| {
        let lerp = |o| node(k, o) * (1.0 - xi) + node(k + 1, o) * xi;
        (lerp(0), 0.1 * lerp(3).dot(&n).hypot(lerp(6).dot(&n)))
    };
    let ((xa, ha), (xb, hb)) = (support(0, 0.4), support(2, 0.55));
    let expected = n.dot(&(xb - xa)) - ha - hb;
    assert!(
        (el.gap - expected).abs() < 1e-14,
        "gap {} vs {expected}",
        el.gap
    );
    // At the detection state the extreme points are the material particles.
    let mut m = crossing(ContactPoint::Material, &q);
    m.evaluate(&q, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
    assert!((m.gap - el.gap).abs() < 1e-14);
    // A spin of section a about its axis (e_x) moves the material particle, not the extreme point.
    let mut spun = q.clone();
    let (c, s) = (0.3f64.cos(), 0.3f64.sin());
    for k in [0usize, 1] {
        for o in [3, 6] {
            let (y, z) = (q[9 * k + o + 1], q[9 * k + o + 2]);
            spun[9 * k + o + 1] = c * y - s * z;
            spun[9 * k + o + 2] = s * y + c * z;
        }
    }
    let gap_at = |point, q: &[f64]| {
        let mut e = crossing(point, &crossing_state());
        e.evaluate(q, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
        e.gap
    };
    let (ge, gm) = (
        gap_at(ContactPoint::Extreme, &spun),
        gap_at(ContactPoint::Material, &spun),
    );
    let g0 = gap_at(ContactPoint::Extreme, &q);
    assert!(
        (ge - g0).abs() < 2e-3 * 0.1,
        "extreme point barely moves: {ge} vs {g0}"
    );
    assert!(
        (gm - g0).abs() > 5e-3 * 0.1,
        "the material particle moves with the spin: {gm} vs {g0}"
    );
    // Tangents: exact for both points, without and with friction (stick and slip).
    for point in [ContactPoint::Extreme, ContactPoint::Material] {
        let e = crossing_check(&law, point, &q);
        assert!(e < 1e-6, "{point:?} frictionless: {e:e}");
        for slip_length in [10.0, 1e-3] {
            let fr = PenaltyCoulomb {
                friction: 0.3,
                slip_length,
                transition: Default::default(),
                ..law.clone()
            };
            let e = crossing_check(&fr, point, &q);
            assert!(e < 1e-6, "{point:?} friction (δ {slip_length}): {e:e}");
        }
    }
}

/// The largest difference between the whole tangent's product K x and the split a
/// matrix-free solve uses — the within-particle blocks assembled (`add_tangent(within)`) plus
/// the cross blocks applied (`apply_cross` for both particles) — relative to the largest entry
/// of K x; and the within part's product.
fn split_error(el: &ContactElement, x: &[f64]) -> (f64, Vec<f64>) {
    let n = x.len();
    let mul = |k: &Dense| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| k.1[j * n + i] * x[j]).sum())
            .collect()
    };
    let mut full = Dense(n, vec![0.0; n * n]);
    el.add_tangent(&mut full, false);
    let mut within = Dense(n, vec![0.0; n * n]);
    el.add_tangent(&mut within, true);
    let expected = mul(&full);
    let w = mul(&within);
    let mut y = w.clone();
    for side in 0..2 {
        el.apply_cross(side, x, |d, v| {
            for k in 0..3 {
                y[d + k] += v[k];
            }
        });
    }
    let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let err = y
        .iter()
        .zip(&expected)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    (err / scale, w)
}

/// The crossing tests' law without friction.
fn frictionless() -> PenaltyCoulomb {
    PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    }
}

/// The split a matrix-free solve uses: the within-particle blocks assembled
/// (`add_tangent(within)`) plus the cross blocks applied (`apply_cross` for both particles)
/// give the product of the whole assembled tangent, with the extreme-point Hessian and with
/// friction in stick and in slip.
#[test]
fn within_blocks_plus_applied_cross_blocks_are_the_whole_tangent() {
    let q = crossing_state();
    let n = q.len();
    let x: Vec<f64> = (0..n).map(|i| ((i * 13 % 7) as f64 - 3.0) * 0.1).collect();
    let mul = |k: &Dense| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| k.1[j * n + i] * x[j]).sum())
            .collect()
    };
    let base = frictionless();
    for (law, what) in [
        (base.clone(), "frictionless"),
        (
            PenaltyCoulomb {
                friction: 0.5,
                slip_length: 10.0,
                transition: Default::default(),
                ..base.clone()
            },
            "stick",
        ),
        (
            PenaltyCoulomb {
                friction: 0.5,
                slip_length: 1e-4,
                transition: Default::default(),
                ..base.clone()
            },
            "slip",
        ),
    ] {
        for point in [ContactPoint::Extreme, ContactPoint::Material] {
            let mut el = crossing(point, &q);
            el.evaluate(&q, &law, &NoReduction, 1.0, &mut vec![0.0; n]);
            assert!(el.normal_force > 0.0);
            let (err, w) = split_error(&el, &x);
            assert!(err <= 1e-13, "{what} {point:?}: {err:e}");
            // The cross blocks are not empty: the split has something to apply.
            let mut full = Dense(n, vec![0.0; n * n]);
            el.add_tangent(&mut full, false);
            let expected = mul(&full);
            let scale = expected.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let differ = w
                .iter()
                .zip(&expected)
                .any(|(a, b)| (a - b).abs() > 1e-6 * scale);
            assert!(differ, "{what} {point:?}: no cross coupling");
        }
    }
}

/// The crossing of [`crossing`] as a sliding element (`ContactPoint::Closest`): a's section
/// material, b's the closest one on its segment, with directors or as rigid circles.
fn sliding(q: &[f64], directors: bool) -> ContactElement {
    use tela_core::contact::sliding::{Slide, SlideSide, Window};
    let mut el = crossing(ContactPoint::Closest, q);
    let side = |n0: usize, xi: f64| SlideSide {
        nodes: [9 * n0, 9 * (n0 + 1)],
        xi,
        radius: 0.1,
    };
    el.slide = Some(Box::new(Slide::new(
        side(2, 0.55),
        side(0, 0.49),
        Window::single([18, 27]),
        directors.then_some([3, 6]),
        Vector3::new(0.0, 0.0, -0.002),
    )));
    el
}

/// The sliding element: its gap is the distance to the closest section of b's segment less
/// the sections' supports along it, its tangent the exact derivative of its residual (the
/// closest point's motion included), and its within-particle blocks plus applied cross blocks
/// the whole tangent.
#[test]
fn sliding_element_finds_the_closest_section_and_its_tangent_is_exact() {
    let law = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    let q = crossing_state();
    let n = q.len();
    for directors in [true, false] {
        let mut el = sliding(&q, directors);
        let mut r = vec![0.0; n];
        el.evaluate(&q, &law, &NoReduction, 1.0, &mut r);
        assert!(el.normal_force > 0.0, "in contact: gap {}", el.gap);
        // The gap, by brute force over b's segment.
        let best = (0..=20000)
            .map(|i| brute_gap(&q, directors, 0.49, i as f64 / 20000.0))
            .fold(f64::MAX, f64::min);
        // At most the sampled minimum, and within its sampling error (curvature × h²/8).
        assert!(
            el.gap <= best + 1e-14 && best - el.gap < 1e-8,
            "gap {} vs closest {best}",
            el.gap
        );
        let xi = el.slide.as_ref().unwrap().sides[0].xi;
        assert!(
            (xi - 0.55).abs() > 1e-3 && xi > 0.0 && xi < 1.0,
            "b slid to {xi}"
        );
        let (tangent, split) = sliding_errors(&law, &q, &|| sliding(&q, directors));
        assert!(tangent < 1e-6, "directors {directors}: tangent {tangent:e}");
        assert!(split <= 1e-12, "directors {directors}: split {split:e}");
    }
}

/// The gap of the crossing state's two segments by brute force: between a's section at `xa`
/// (nodes 0–1) and b's at `xb` (nodes 2–3, shifted by the element's −0.002 e_z), less both
/// sections' supports along the centroids' line (elliptical with directors, else circles of
/// radius 0.1).
fn brute_gap(q: &[f64], directors: bool, xa: f64, xb: f64) -> f64 {
    let node = |k: usize, o: usize| Vector3::new(q[9 * k + o], q[9 * k + o + 1], q[9 * k + o + 2]);
    let lerp = |k: usize, o: usize, xi: f64| node(k, o) * (1.0 - xi) + node(k + 1, o) * xi;
    let d = lerp(2, 0, xb) + Vector3::new(0.0, 0.0, -0.002) - lerp(0, 0, xa);
    let nn = d.normalize();
    let support = |k, x| {
        if directors {
            0.1 * lerp(k, 3, x).dot(&nn).hypot(lerp(k, 6, x).dot(&nn))
        } else {
            0.1
        }
    };
    d.norm() - support(0, xa) - support(2, xb)
}

/// A sliding element's tangent against central differences of its residual, and its banded
/// blocks plus applied blocks against the whole product (relative errors).
fn sliding_errors(
    law: &PenaltyCoulomb,
    q: &[f64],
    make: &dyn Fn() -> ContactElement,
) -> (f64, f64) {
    let n = q.len();
    let mut el = make();
    el.evaluate(q, law, &NoReduction, 1.0, &mut vec![0.0; n]);
    assert!(el.normal_force > 0.0, "in contact: gap {}", el.gap);
    let mut k = Dense(n, vec![0.0; n * n]);
    el.add_tangent(&mut k, false);
    let h = 1e-7;
    let scale = k.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst: f64 = 0.0;
    for j in 0..n {
        let mut qp = q.to_vec();
        let (mut rp, mut rm) = (vec![0.0; n], vec![0.0; n]);
        qp[j] += h;
        make().evaluate(&qp, law, &NoReduction, 1.0, &mut rp);
        qp[j] -= 2.0 * h;
        make().evaluate(&qp, law, &NoReduction, 1.0, &mut rm);
        for i in 0..n {
            worst = worst.max(((rp[i] - rm[i]) / (2.0 * h) - k.1[j * n + i]).abs());
        }
    }
    let x: Vec<f64> = (0..n).map(|i| ((i * 13 % 7) as f64 - 3.0) * 0.1).collect();
    let mut within = Dense(n, vec![0.0; n * n]);
    el.add_tangent(&mut within, true);
    let mut sides = Dense(n, vec![0.0; n * n]);
    for side in 0..2 {
        el.add_side_tangent(&mut sides, side);
    }
    assert_eq!(within.1, sides.1, "the banded blocks are the two sides'");
    (worst / scale, split_error(&el, &x).0)
}

/// Filament b bent over a (its centreline z = 0.19 − 0.1 y², the crossing facing the concave
/// side of b's bend) on four nodes, three segments: the closest section lies on the Catmull–Rom
/// curve through b's nodes (computed here from its matrix form), in the detection's segment or,
/// past its node, in the next one; the tangent is exact and the split whole in both cases.
#[test]
fn sliding_element_follows_a_c1_curve_over_its_window() {
    use tela_core::contact::sliding::{Slide, SlideSide, Window, NONE};
    let law = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    let ys = [-0.9, -0.3, 0.3, 0.9];
    for y_a in [0.05, 0.4] {
        // Nodes 0, 1: a along x at y = y_a; nodes 2–5: b along y.
        let mut q = Vec::new();
        for (x, d1, d2) in [
            ([-0.5, y_a, 0.0], [0.0, 1.03, 0.02], [0.01, -0.02, 0.98]),
            (
                [0.5, y_a + 0.01, 0.0],
                [0.0, 0.99, -0.03],
                [-0.02, 0.03, 1.01],
            ),
        ] {
            q.extend(x.iter().chain(&d1).chain(&d2));
        }
        for (k, y) in ys.iter().enumerate() {
            let x = [0.01 * k as f64, *y, 0.19 - 0.1 * y * y];
            let d1 = [1.0 + 0.01 * k as f64, 0.02, 0.01];
            let d2 = [0.0, 0.2 * y, 0.97 + 0.01 * k as f64];
            q.extend(x.iter().chain(&d1).chain(&d2));
        }
        let dof = |node: usize| 9 * node;
        let mut window = Window::single([dof(3), dof(4)]);
        window.segments = [
            [NONE, dof(2), dof(3), dof(4)],
            [dof(2), dof(3), dof(4), dof(5)],
            [dof(3), dof(4), dof(5), NONE],
        ];
        window.count = 3;
        (window.home, window.current) = (1, 1);
        let q0 = q.clone();
        let make = || {
            let mut el = crossing(ContactPoint::Closest, &crossing_state());
            el.slide = Some(Box::new(Slide::new(
                SlideSide {
                    nodes: [dof(3), dof(4)],
                    xi: 0.5,
                    radius: 0.1,
                },
                SlideSide {
                    nodes: [dof(0), dof(1)],
                    xi: 0.5,
                    radius: 0.1,
                },
                window,
                Some([3, 6]),
                Vector3::zeros(),
            )));
            el
        };
        let mut el = make();
        el.evaluate(&q0, &law, &NoReduction, 1.0, &mut vec![0.0; q0.len()]);
        // The closest section by brute force over the three Catmull–Rom segments.
        let node =
            |k: usize, o: usize| Vector3::new(q0[9 * k + o], q0[9 * k + o + 1], q0[9 * k + o + 2]);
        let point = |k: Option<usize>, o: usize, lo: usize, hi: usize| {
            k.map(|k| node(k, o))
                .unwrap_or_else(|| node(lo, o) * 2.0 - node(hi, o))
        };
        let curve = |seg: usize, o: usize, t: f64| {
            let (p1, p2) = (seg + 2, seg + 3);
            let p0 = point((seg > 0).then_some(seg + 1), o, p1, p2);
            let p3 = point((seg < 2).then_some(seg + 4), o, p2, p1);
            let (p1, p2) = (node(p1, o), node(p2, o));
            (p1 * 2.0
                + (p2 - p0) * t
                + (p0 * 2.0 - p1 * 5.0 + p2 * 4.0 - p3) * (t * t)
                + (p1 * 3.0 - p0 - p2 * 3.0 + p3) * (t * t * t))
                * 0.5
        };
        let xa = (node(0, 0) + node(1, 0)) * 0.5;
        let (da1, da2) = (
            (node(0, 3) + node(1, 3)) * 0.5,
            (node(0, 6) + node(1, 6)) * 0.5,
        );
        let gap = |seg: usize, t: f64| {
            let d = curve(seg, 0, t) - xa;
            let nn = d.normalize();
            let sup = |d1: Vector3<f64>, d2: Vector3<f64>| 0.1 * d1.dot(&nn).hypot(d2.dot(&nn));
            d.norm() - sup(da1, da2) - sup(curve(seg, 3, t), curve(seg, 6, t))
        };
        let (best, best_seg) = (0..3)
            .flat_map(|seg| (0..=20000).map(move |i| (seg, i as f64 / 20000.0)))
            .map(|(seg, t)| (gap(seg, t), seg))
            .fold((f64::MAX, 0), |m, v| if v.0 < m.0 { v } else { m });
        assert!(
            el.gap <= best + 1e-14 && best - el.gap < 1e-8,
            "y_a {y_a}: gap {} vs closest {best}",
            el.gap
        );
        let slid = el.slide.as_ref().unwrap();
        assert_eq!(slid.window.current as usize, best_seg, "y_a {y_a}: segment");
        assert_eq!(best_seg, if y_a < 0.3 { 1 } else { 2 });
        let (tangent, split) = sliding_errors(&law, &q0, &make);
        assert!(tangent < 1e-6, "y_a {y_a}: tangent {tangent:e}");
        assert!(split < 1e-12, "y_a {y_a}: split {split:e}");
    }
}

/// A crossing element's force against the law integrated over the crossing's gap profile by
/// an independent midpoint sum, ∫ f_N(g + κu²) du (2·10⁵ points), for both zones of the
/// regularised penalty and the linear penalty (whose closed form is ε (4/3)(−g)^{3/2}/√κ);
/// its derivative against central differences of the force.
#[test]
fn crossing_force_is_the_line_load_integrated_over_the_crossing() {
    use tela_core::contact::sliding::crossing_force;
    use tela_core::contact::ContactLaw;
    use tela_plugins::contact::penalty_coulomb::Zone;
    use tela_plugins::contact::LinearPenalty;
    let scale = LawScale::new(1000.0, 0.1);
    let laws: Vec<Box<dyn ContactLaw>> = vec![
        Box::new(PenaltyCoulomb {
            penalty: Penalty::Auto,
            regularisation: 0.5,
            zone: Zone::Penetration,
            friction: 0.0,
            slip_length: 0.01,
            transition: Default::default(),
        }),
        Box::new(PenaltyCoulomb {
            penalty: Penalty::Relative(0.02),
            regularisation: 0.2,
            zone: Zone::Centred,
            friction: 0.0,
            slip_length: 0.01,
            transition: Default::default(),
        }),
        Box::new(LinearPenalty {
            penalty: Penalty::Auto,
        }),
    ];
    let kappa = 7.0;
    for law in &laws {
        let pieces = law.pieces(&scale).expect("pieces");
        for g in [-0.02, -0.004, -1e-4, 0.003, 0.02] {
            let (f, df) = crossing_force(&**law, g, kappa, &scale, &pieces);
            let reach = *pieces.last().unwrap();
            let u_max = ((reach - g).max(0.0) / kappa).sqrt();
            let m = 200_000;
            let du = 2.0 * u_max / m as f64;
            let sum: f64 = (0..m)
                .map(|i| {
                    let u = -u_max + (i as f64 + 0.5) * du;
                    law.normal_force(g + kappa * u * u, &scale).0 * du
                })
                .sum();
            let tol = 1e-7 * f.abs().max(1e-12);
            assert!((f - sum).abs() <= tol.max(1e-14), "g {g}: {f} vs {sum}");
            let h = 1e-8;
            let fd = (crossing_force(&**law, g + h, kappa, &scale, &pieces).0
                - crossing_force(&**law, g - h, kappa, &scale, &pieces).0)
                / (2.0 * h);
            assert!(
                (fd - df).abs() <= 1e-6 * df.abs().max(1e-9),
                "g {g}: F′ {df} vs {fd}"
            );
            if pieces.len() == 1 && g < 0.0 {
                let closed = 1000.0 * 4.0 / 3.0 * (-g).powf(1.5) / kappa.sqrt();
                assert!((f - closed).abs() < 1e-12 * closed, "{f} vs {closed}");
            }
        }
    }
}

/// The crossing of [`crossing`] as a crossing element: a and b both slide to the crossing's
/// closest sections, with directors or as rigid circles.
fn crossing_element(q: &[f64], directors: bool) -> ContactElement {
    use tela_core::contact::sliding::{Slide, SlideSide, Window};
    let mut el = crossing(ContactPoint::Closest, q);
    el.weight = 1.0;
    let side = |n0: usize, xi: f64| SlideSide {
        nodes: [9 * n0, 9 * (n0 + 1)],
        xi,
        radius: 0.1,
    };
    el.slide = Some(Box::new(Slide::crossing(
        side(2, 0.55),
        side(0, 0.4),
        (Window::single([18, 27]), Window::single([0, 9])),
        10.0,
        directors.then_some([3, 6]),
        Vector3::new(0.0, 0.0, -0.002),
    )));
    el
}

/// The crossing element: its gap is the least gap over both filaments' sections (a brute-force
/// minimum over a grid of both abscissae, refined), both sections having slid from the
/// detection's; its tangent is the exact derivative of its residual (both closest points'
/// motion included) and its within-particle blocks plus applied cross blocks the whole tangent.
#[test]
fn crossing_element_finds_the_closest_sections_and_its_tangent_is_exact() {
    let law = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    let q = crossing_state();
    for directors in [true, false] {
        let mut el = crossing_element(&q, directors);
        el.evaluate(&q, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
        assert!(el.normal_force > 0.0, "in contact: gap {}", el.gap);
        let gap_at = |xa: f64, xb: f64| brute_gap(&q, directors, xa, xb);
        let grid = |(a0, a1): (f64, f64), (b0, b1): (f64, f64), m: usize| {
            let mut best = (f64::MAX, 0.0, 0.0);
            for i in 0..=m {
                for j in 0..=m {
                    let xa = a0 + (a1 - a0) * i as f64 / m as f64;
                    let xb = b0 + (b1 - b0) * j as f64 / m as f64;
                    let g = gap_at(xa, xb);
                    if g < best.0 {
                        best = (g, xa, xb);
                    }
                }
            }
            best
        };
        let (_, xa, xb) = grid((0.0, 1.0), (0.0, 1.0), 400);
        let (best, ..) = grid((xa - 0.005, xa + 0.005), (xb - 0.005, xb + 0.005), 400);
        assert!(
            el.gap <= best + 1e-14 && best - el.gap < 1e-9,
            "gap {} vs closest {best}",
            el.gap
        );
        let sl = el.slide.as_ref().unwrap();
        let (sa, sb) = (sl.sides[1].xi, sl.sides[0].xi);
        assert!(
            (sa - 0.4).abs() > 1e-2 && (sb - 0.55).abs() > 1e-3,
            "a at {sa}, b at {sb}"
        );
        let (tangent, split) = sliding_errors(&law, &q, &|| crossing_element(&q, directors));
        assert!(tangent < 1e-6, "directors {directors}: tangent {tangent:e}");
        assert!(split <= 1e-12, "directors {directors}: split {split:e}");
    }
}

/// Straight filaments crossing: moving either along its own axis leaves the crossing element's
/// gap and force unchanged (the element follows the crossing on both filaments; elements on a
/// material section of I lose the crossing as I slides).
#[test]
fn crossing_element_is_invariant_to_sliding_along_either_filament() {
    let law = PenaltyCoulomb {
        penalty: Penalty::Auto,
        regularisation: 0.5,
        zone: Default::default(),
        friction: 0.0,
        slip_length: 0.01,
        transition: Default::default(),
    };
    // Rigid circles on straight axes: a along x, b along y above it.
    let mut q = crossing_state();
    let base = q.clone();
    let mut el = crossing_element(&base, false);
    el.evaluate(&base, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
    let (g0, f0) = (el.gap, el.normal_force);
    let a_axis = (Vector3::new(q[9], q[10], q[11]) - Vector3::new(q[0], q[1], q[2])).normalize();
    let b_axis =
        (Vector3::new(q[27], q[28], q[29]) - Vector3::new(q[18], q[19], q[20])).normalize();
    for (nodes, axis) in [([0usize, 1], a_axis), ([2, 3], b_axis)] {
        for u in [-0.08, 0.05] {
            q.copy_from_slice(&base);
            for n in nodes {
                for k in 0..3 {
                    q[9 * n + k] += u * axis[k];
                }
            }
            let mut el = crossing_element(&base, false);
            el.evaluate(&q, &law, &NoReduction, 1.0, &mut vec![0.0; q.len()]);
            assert!(
                (el.gap - g0).abs() < 1e-12,
                "moved {u}: gap {} vs {g0}",
                el.gap
            );
            assert!(
                (el.normal_force - f0).abs() < 1e-9 * f0,
                "moved {u}: force {} vs {f0}",
                el.normal_force
            );
        }
    }
}

/// The coarse level's Galerkin product of the contact couplings between filaments, built
/// element by element (`CrossCoupling::galerkin`: the rank-one normal part for elements in
/// compact form, the element's own product column by column with friction), is Pᵀ C P with
/// C the whole tangent less its within-particle blocks, formed densely — for a coarse space
/// that sums two nodes' centroids into one coarse DOF and holds a director.
#[test]
fn coarse_galerkin_is_the_projected_cross_coupling() {
    use tela_core::contact::operator::CrossCoupling;
    use tela_core::linear::{BlockRow, CoarseSpace};
    let q = crossing_state();
    let n = q.len();
    let base = frictionless();
    let stick = PenaltyCoulomb {
        friction: 0.5,
        slip_length: 10.0,
        transition: Default::default(),
        ..base.clone()
    };
    let mut elements = Vec::new();
    for (law, point) in [
        (&base, ContactPoint::Material),
        (&base, ContactPoint::Extreme),
        (&stick, ContactPoint::Extreme),
    ] {
        let mut el = crossing(point, &q);
        el.evaluate(&q, law, &NoReduction, 1.0, &mut vec![0.0; n]);
        assert!(el.normal_force > 0.0);
        elements.push(el);
    }
    // C densely: the whole tangent less the within-particle blocks.
    let mut c = vec![0.0; n * n];
    for el in &elements {
        let mut full = Dense(n, vec![0.0; n * n]);
        el.add_tangent(&mut full, false);
        let mut within = Dense(n, vec![0.0; n * n]);
        el.add_tangent(&mut within, true);
        for k in 0..n * n {
            c[k] += full.1[k] - within.1[k];
        }
    }
    // a is filament 0 (nodes 0, 1), b filament 1 (nodes 2, 3).
    let mut of = vec![u32::MAX; n];
    for k in 0..3 {
        of[k] = k as u32; // node 0's centroid and node 1's: group 0
        of[9 + k] = k as u32;
        of[18 + k] = 3 + k as u32; // node 2: group 1
        of[27 + k] = 6 + k as u32; // node 3: group 2
        of[27 + 3 + k] = 9 + k as u32; // node 3's d₁: group 3
    }
    let space = CoarseSpace {
        of: of.clone(),
        groups: 4,
        sets: vec![(vec![0], 0..1), (vec![1], 1..4)],
    };
    let identity: Vec<usize> = (0..n).collect();
    let op = CrossCoupling {
        elements: &elements,
        touching: &[
            (0..elements.len() as u32).map(|e| (e, 1)).collect(),
            (0..elements.len() as u32).map(|e| (e, 0)).collect(),
        ],
        free_of: &identity,
        free: &identity,
        ranges: &[0..18, 18..36],
        dofs: &[0..18, 18..36],
        compact: CrossCoupling::compact(&elements),
    };
    let mut rows: Vec<BlockRow> = vec![Vec::new(); 4];
    assert!(tela_core::linear::Operator::galerkin(
        &op, &space, &mut rows
    ));
    let mut expected = vec![vec![0.0; 12]; 12];
    for i in 0..n {
        for j in 0..n {
            if of[i] != u32::MAX && of[j] != u32::MAX {
                expected[of[i] as usize][of[j] as usize] += c[j * n + i];
            }
        }
    }
    let scale = expected
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0);
    let mut got = vec![vec![0.0; 12]; 12];
    for (gi, row) in rows.iter().enumerate() {
        for (gj, b) in row {
            for r in 0..3 {
                for k in 0..3 {
                    got[3 * gi + r][3 * *gj as usize + k] += b[3 * r + k];
                }
            }
        }
    }
    for i in 0..12 {
        for j in 0..12 {
            let e = (got[i][j] - expected[i][j]).abs();
            assert!(
                e <= 1e-12 * scale,
                "E[{i}][{j}] = {} against {}",
                got[i][j],
                expected[i][j]
            );
        }
    }
    // The director's coarse DOF is coupled (the extreme point's support): not a trivial check.
    assert!((0..12).any(|i| expected[i][9].abs() > 1e-6 * scale));
}

//! The contact element's tangent is the derivative of its residual, in contact without
//! friction, in stick and in slip (the non-symmetric part included).

use tela_core::bc::TangentSink;
use tela_core::contact::element::{ContactElement, Pair, Particle};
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
    let a = Particle {
        constant: Vector3::zeros(),
        terms: vec![(0, 0.7), (3, 0.3 * 0.1), (6, 0.2)],
    };
    let b = Particle {
        constant: Vector3::new(0.0, 0.0, -0.05),
        terms: vec![(9, 0.6), (12, 0.4)],
    };
    let pair = Pair::Filaments { a: 0, b: 1 };
    let scale = LawScale {
        modulus: 1000.0,
        radius: 0.1,
    };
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
    el.evaluate(q, law, &NoReduction, 1.0, &mut r, Some(&mut k));
    let sticking = el.sticking;
    assert!(el.normal_force > 0.0, "the test point must be in contact");
    let h = 1e-7;
    let mut worst: f64 = 0.0;
    let scale = k.1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for j in 0..n {
        let mut qp = q.to_vec();
        qp[j] += h;
        let mut rp = vec![0.0; n];
        element(start).evaluate(&qp, law, &NoReduction, 1.0, &mut rp, None);
        qp[j] -= 2.0 * h;
        let mut rm = vec![0.0; n];
        element(start).evaluate(&qp, law, &NoReduction, 1.0, &mut rm, None);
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
        friction: 0.0,
        slip_length: 0.01,
    };
    let (e, _) = check(&frictionless, &q, Vector3::zeros());
    assert!(e < 1e-6, "frictionless: {e:e}");
    let sticky = PenaltyCoulomb {
        friction: 0.5,
        slip_length: 10.0,
        ..frictionless.clone()
    };
    let (e, st) = check(&sticky, &q, Vector3::zeros());
    assert!(st, "large elastic slip: sticking");
    assert!(e < 1e-6, "stick: {e:e}");
    let slippery = PenaltyCoulomb {
        friction: 0.5,
        slip_length: 0.001,
        ..frictionless.clone()
    };
    let (e, st) = check(&slippery, &q, Vector3::new(0.001, 0.0, 0.0));
    assert!(!st, "small elastic slip: sliding");
    assert!(e < 1e-6, "slip: {e:e}");
}

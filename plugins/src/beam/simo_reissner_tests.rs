//! Unit tests of the Simo–Reissner rod: consistency (finite differences), invariance under
//! rigid motions, the count of zero-energy modes, the section stiffnesses and the node update.

use super::*;
use crate::material::StVenantKirchhoff;
use tela_core::fdcheck;

const E: f64 = 1000.0;
const NU: f64 = 0.3;
const R: f64 = 0.05;

fn element(nf: f64, to: Vector3<f64>) -> (RodElements, Vec<f64>) {
    let spec = FilamentSpec::straight(
        "f",
        Vector3::zeros(),
        to,
        1,
        Section {
            radius: R,
            bundle: nf,
        },
        None,
    )
    .unwrap();
    let mat = StVenantKirchhoff {
        young: E,
        poisson: NU,
    };
    let set = RodElements::build(&spec, &mat, 1.0).unwrap();
    (set, SimoReissnerRod::default().reference_dofs(&spec))
}

/// A finite, non-rigid state: the stored orientations turned by different finite rotations,
/// the centroids moved, θ non-zero.
fn deformed(q: &[f64]) -> Vec<f64> {
    let mut q = q.to_vec();
    for (n, turn) in [Vector3::new(0.3, -0.5, 0.2), Vector3::new(-0.4, 0.9, 0.6)]
        .iter()
        .enumerate()
    {
        let o = n * P;
        let c = rotation::compose(turn, &q[o + 6..o + 10]);
        q[o + 6..o + 10].copy_from_slice(&c);
        for k in 0..6 {
            q[o + k] += 0.02 * ((k * 7 + n * 3) % 5) as f64 - 0.04;
        }
    }
    q
}

/// Evaluates on the 12 unknowns alone (the stored quaternions are not unknowns).
fn on_unknowns(set: &RodElements, q: &[f64], u: &[f64], o: &mut ElementOutput) {
    let mut full = q.to_vec();
    for k in 0..U {
        full[unknown_index(k)] = u[k];
    }
    let mut out = ElementOutput::new(2 * P, o.want_tangent);
    set.evaluate(0, &full, &mut out);
    o.energy = out.energy;
    for i in 0..U {
        o.force[i] = out.force[unknown_index(i)];
        if o.want_tangent {
            for j in 0..U {
                o.tangent[j * U + i] = out.tangent[unknown_index(j) * 2 * P + unknown_index(i)];
            }
        }
    }
}

fn unknowns(q: &[f64]) -> Vec<f64> {
    (0..U).map(|k| q[unknown_index(k)]).collect()
}

#[test]
fn force_and_tangent_match_finite_differences() {
    for nf in [1.0, 1920.0] {
        let (set, q) = element(nf, Vector3::new(0.4, 0.1, -0.2));
        let qd = deformed(&q);
        let rep = fdcheck::check(&unknowns(&qd), 1e-6, |u, o| on_unknowns(&set, &qd, u, o));
        assert!(
            rep.force_error < 1e-6,
            "N_f={nf}: force {:e}",
            rep.force_error
        );
        assert!(
            rep.tangent_error < 1e-6,
            "N_f={nf}: tangent {:e}",
            rep.tangent_error
        );
    }
}

#[test]
fn reference_is_stress_free_and_rigid_motions_cost_nothing() {
    let (set, q) = element(1.0, Vector3::new(0.4, 0.1, -0.2));
    let mut o = ElementOutput::new(2 * P, true);
    set.evaluate(0, &q, &mut o);
    assert!(o.energy.abs() < 1e-20 && o.force.iter().all(|f| f.abs() < 1e-12));
    // A finite rigid rotation (in the stored orientation of one node, in θ for the other) and
    // a translation.
    let turn = Vector3::new(0.4, -1.1, 0.7);
    let rot = nalgebra::Rotation3::from_scaled_axis(turn);
    let mut qr = q.clone();
    for n in 0..2 {
        let x =
            rot * Vector3::new(q[n * P], q[n * P + 1], q[n * P + 2]) + Vector3::new(1.0, 2.0, 3.0);
        qr[n * P..n * P + 3].copy_from_slice(x.as_slice());
    }
    let c = rotation::compose(&turn, &q[6..10]);
    qr[6..10].copy_from_slice(&c);
    qr[P + 3..P + 6].copy_from_slice(turn.as_slice());
    o.clear();
    set.evaluate(0, &qr, &mut o);
    assert!(o.energy.abs() < 1e-14, "rigid motion energy {}", o.energy);
}

/// The 12×12 tangent at the reference has exactly six zero eigenvalues (rigid modes): the
/// one-point element has no spurious mechanism.
#[test]
fn one_point_element_has_only_rigid_body_zero_modes() {
    let (set, q) = element(1.0, Vector3::new(0.4, 0.1, -0.2));
    let mut o = ElementOutput::new(U, true);
    on_unknowns(&set, &q, &unknowns(&q), &mut o);
    let k = nalgebra::DMatrix::from_column_slice(U, U, &o.tangent);
    assert!(
        (&k - k.transpose()).amax() < 1e-12 * k.amax(),
        "tangent not symmetric"
    );
    let ev = k.symmetric_eigen().eigenvalues;
    let zeros = ev.iter().filter(|v| v.abs() < 1e-9 * ev.amax()).count();
    assert_eq!(zeros, 6, "eigenvalues {ev}");
}

/// Energies of a stretch, a bend and a twist of one element against ½ k ε² L with the section
/// stiffnesses E A, E I/N_f, G J/N_f.
#[test]
fn section_stiffnesses_are_those_of_the_disc_with_the_macro_filament_reduction() {
    let l = 0.5;
    let (area, inertia) = (
        std::f64::consts::PI * R * R,
        std::f64::consts::PI * R.powi(4) / 4.0,
    );
    let g = E / (2.0 * (1.0 + NU));
    for nf in [1.0, 100.0] {
        let (set, q) = element(nf, Vector3::new(l, 0.0, 0.0));
        let energy = |q: &[f64]| {
            let mut o = ElementOutput::new(2 * P, false);
            set.evaluate(0, q, &mut o);
            o.energy
        };
        let mut qs = q.clone();
        qs[P] += 1e-3 * l;
        let want = 0.5 * E * area * 1e-6 * l;
        assert!((energy(&qs) / want - 1.0).abs() < 1e-9, "stretch");
        // A relative rotation κ L about the section axis 1 (d₁) at the end node, the chord along
        // the midpoint section's axis with its reference length: pure bending at the midpoint.
        let kappa = 0.2;
        for (axis, stiff) in [(0usize, E * inertia / nf), (2usize, g * 2.0 * inertia / nf)] {
            let d = set_frame_axis(&q, axis);
            let mut qb = q.clone();
            qb[P + 3..P + 6].copy_from_slice((d * (kappa * l)).as_slice());
            if axis == 0 {
                let rot = nalgebra::Rotation3::from_scaled_axis(d * (kappa * l / 2.0));
                let chord = rot * Vector3::new(l, 0.0, 0.0);
                qb[P..P + 3].copy_from_slice(chord.as_slice());
            }
            let want = 0.5 * stiff * kappa * kappa * l;
            let got = energy(&qb);
            assert!(
                (got / want - 1.0).abs() < 1e-9,
                "N_f={nf} axis {axis}: {got} vs {want}"
            );
        }
    }
}

/// d_axis of the first node at the reference.
fn set_frame_axis(q: &[f64], axis: usize) -> Vector3<f64> {
    rotation::orientation(&Vector3::zeros(), &q[6..10])
        .column(axis)
        .into_owned()
}

/// Folding a correction into the stored orientation gives the configuration of θ + Δθ and
/// leaves θ = 0; a held rotation is left alone.
#[test]
fn node_update_folds_the_rotation_into_the_orientation() {
    let (set, q) = element(1.0, Vector3::new(0.4, 0.1, -0.2));
    let mut node = q[..P].to_vec();
    node[3..6].copy_from_slice(&[0.1, -0.2, 0.05]);
    let dq = [0.01, 0.02, 0.03, 0.3, 0.1, -0.4, 0.0, 0.0, 0.0, 0.0];
    let want = rotation::orientation(&Vector3::new(0.4, -0.1, -0.35), &node[6..10]);
    let mut free = [true; P];
    free[6..].iter_mut().for_each(|f| *f = false);
    set.update_node(&mut node, &dq, &free);
    assert_eq!(&node[3..6], &[0.0; 3]);
    let got = rotation::orientation(&Vector3::zeros(), &node[6..10]);
    assert!((got - want).amax() < 1e-14);
    assert!((node[0] - q[0] - 0.01).abs() < 1e-15);
    let held = node.clone();
    set.update_node(&mut node, &[0.0; P], &[false; P]);
    assert_eq!(node, held);
}

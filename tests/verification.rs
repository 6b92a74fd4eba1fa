//! Verification of the director beam and the solver against analytic oracles computed here:
//! the scenarios are those of `scenarios/verification/`, the oracles are the elastica
//! (shooting), the circle of pure bending and linear beam theory.

mod common;
use common::*;
use std::f64::consts::PI;

const E: f64 = 276000.0;
const NU: f64 = 0.3;
const L: f64 = 100.0;

// Gold values of the verification cases (see `common::gold`; read with `TELA_GOLD=print`).
const GOLD_TIP_U: f64 = -0.5545012289073903;
const GOLD_TIP_W: f64 = 0.810312542663721;
const GOLD_TIP_TH: f64 = 1.4301969762001963;
const GOLD_TENSION: f64 = 0.0009226245826710056;
const GOLD_TORSION: f64 = 0.0479770353626322;
const GOLD_BENDING_W: f64 = 0.024601016278513136;
const GOLD_BENDING_TH: f64 = 0.00036905492212150893;

fn inertia(r: f64) -> f64 {
    PI * r.powi(4) / 4.0
}
fn shear_modulus() -> f64 {
    E / (2.0 * (1.0 + NU))
}

/// Mattiasson's cantilever: tip displacements and rotation at PL²/EI = 1 … 10 within 0.5 % of L
/// (rotation within 0.005 rad) of the elastica.
#[test]
fn cantilever_tip_force_follows_the_elastica() {
    let r = run("scenarios/verification/cantilever_tip_force.ron");
    let ei = E * inertia(0.5);
    let p_full = 10.0 * ei / (L * L);
    let (ux, uz, ry) = (
        r.probe("tip.ux").unwrap(),
        r.probe("tip.uz").unwrap(),
        r.probe("tip.ry").unwrap(),
    );
    let fz = r.probe("clamp.Fz").unwrap();
    let mut seen = Vec::new();
    for (i, rec) in r.records.iter().enumerate() {
        let alpha = 10.0 * rec.lambda;
        let (u, w, th) = elastica_tip_force(alpha);
        let (du, dw, dt) = (
            (ux[i] / L - u).abs(),
            (-uz[i] / L - w).abs(),
            (ry[i] - th).abs(),
        );
        println!(
            "PL²/EI = {alpha:5.2}: u/L {:.5} ({u:.5}), w/L {:.5} ({w:.5}), θ {:.5} ({th:.5})",
            ux[i] / L,
            -uz[i] / L,
            ry[i]
        );
        assert!(
            du < 0.005 && dw < 0.005 && dt < 0.005,
            "PL²/EI = {alpha}: errors u {du:e}, w {dw:e}, θ {dt:e}"
        );
        // The clamp's reaction balances the tip force.
        assert!(
            (fz[i] - rec.lambda * p_full).abs() < 1e-6 * p_full,
            "reaction {} vs {}",
            fz[i],
            rec.lambda * p_full
        );
        seen.push((alpha * 1e6).round() as i64);
    }
    // Gold values: Newton converges to 10⁻⁹ of the force, so the figures are reproducible to
    // about 10⁻⁸; 10⁻⁶ leaves room for another machine's round-off.
    gold(
        "cantilever_tip_force: u/L at PL²/EI = 10",
        ux.last().unwrap() / L,
        GOLD_TIP_U,
        1e-6,
    );
    gold(
        "cantilever_tip_force: w/L at PL²/EI = 10",
        -uz.last().unwrap() / L,
        GOLD_TIP_W,
        1e-6,
    );
    gold(
        "cantilever_tip_force: θ at PL²/EI = 10",
        *ry.last().unwrap(),
        GOLD_TIP_TH,
        1e-6,
    );
    for k in 1..=10 {
        assert!(
            seen.contains(&(k * 1_000_000)),
            "PL²/EI = {k} was not a converged step: {seen:?}"
        );
    }
}

/// An end moment M = λ·2πEI/L rolls the cantilever into arcs of curvature M/EI: the half circle
/// at λ = 1/2 and the full circle (tip back at the clamp) at λ = 1, within 0.5 % of L.
#[test]
fn cantilever_end_moment_rolls_up_into_a_circle() {
    let r = run("scenarios/verification/cantilever_end_moment.ron");
    let ei = E * inertia(0.25);
    let m_full = 2.0 * PI * ei / L;
    let (x, z, my) = (
        r.probe("tip.x").unwrap(),
        r.probe("tip.z").unwrap(),
        r.probe("clamp.My").unwrap(),
    );
    let mut checked = 0;
    for (i, rec) in r.records.iter().enumerate() {
        let (xe, ze) = arc_tip(L, rec.lambda * m_full / ei);
        let err = ((x[i] - xe).powi(2) + (z[i] - ze).powi(2)).sqrt() / L;
        println!(
            "λ = {:.3}: tip ({:.4}, {:.4}) vs ({xe:.4}, {ze:.4}): {:.3e} L",
            rec.lambda, x[i], z[i], err
        );
        assert!(
            err < 0.005,
            "λ = {}: tip off the circle by {err:e} L",
            rec.lambda
        );
        assert!(
            (my[i] + rec.lambda * m_full).abs() < 1e-5 * m_full,
            "clamp moment {} vs {}",
            my[i],
            -rec.lambda * m_full
        );
        if (rec.lambda - 0.5).abs() < 1e-12 || (rec.lambda - 1.0).abs() < 1e-12 {
            checked += 1;
        }
    }
    assert_eq!(checked, 2, "λ = 0.5 and 1 must both be converged steps");
    let tip_at_clamp = (x.last().unwrap().powi(2) + z.last().unwrap().powi(2)).sqrt() / L;
    assert!(
        tip_at_clamp < 0.005,
        "full circle: tip {tip_at_clamp:e} L from the clamp"
    );
}

/// Axial tension: u = PL/(EA) within 0.5 % (the section contracts freely: uniaxial stress).
#[test]
fn axial_tension_matches_linear_theory() {
    let r = run("scenarios/verification/linear_tension.ron");
    let expect = 2.0 * L / (E * PI * 0.25);
    let got = last(&r, "end.ux");
    assert!((got / expect - 1.0).abs() < 0.005, "{got} vs {expect}");
    gold("linear_tension: end.ux", got, GOLD_TENSION, 1e-6);
    assert!((last(&r, "hold.Fx") + 2.0).abs() < 1e-9);
}

/// Torsion: φ = TL/(GJ), J = πr⁴/2, within 0.5 %.
#[test]
fn torsion_matches_linear_theory() {
    let r = run("scenarios/verification/linear_torsion.ron");
    let expect = 5.0 * L / (shear_modulus() * 2.0 * inertia(0.5));
    let got = last(&r, "end.rx");
    assert!((got / expect - 1.0).abs() < 0.005, "{got} vs {expect}");
    gold("linear_torsion: end.rx", got, GOLD_TORSION, 1e-6);
    assert!((last(&r, "clamp.Mx") + 5.0).abs() < 1e-9);
}

fn bending_oracle(p: f64, ei: f64, ga: f64) -> (f64, f64) {
    (
        p * L.powi(3) / (3.0 * ei) + p * L / ga,
        p * L * L / (2.0 * ei),
    )
}

/// Small-deflection bending: w = PL³/(3EI) + PL/(GA), θ = PL²/(2EI), within 0.5 %.
#[test]
fn small_deflection_bending_matches_linear_theory() {
    let r = run("scenarios/verification/linear_bending.ron");
    let (w, th) = bending_oracle(0.001, E * inertia(0.5), shear_modulus() * PI * 0.25);
    let (gw, gt) = (-last(&r, "tip.uz"), last(&r, "tip.ry"));
    assert!((gw / w - 1.0).abs() < 0.005, "deflection {gw} vs {w}");
    assert!((gt / th - 1.0).abs() < 0.005, "rotation {gt} vs {th}");
    gold("linear_bending: tip deflection", gw, GOLD_BENDING_W, 1e-6);
    gold("linear_bending: tip rotation", gt, GOLD_BENDING_TH, 1e-6);
}

/// The Poisson locking the correction removes: with the plain 3D law in the section, bending
/// comes out with the modulus λ + 2μ = E (1−ν)/((1+ν)(1−2ν)), 35 % too stiff at ν = 0.3.
#[test]
fn uncorrected_section_law_shows_poisson_locking() {
    let r = run_modified(
        "scenarios/verification/linear_bending.ron",
        &[("poisson_correction: true", "poisson_correction: false")],
        "locked",
    );
    let locked_modulus = E * (1.0 - NU) / ((1.0 + NU) * (1.0 - 2.0 * NU));
    let (w, _) = bending_oracle(
        0.001,
        locked_modulus * inertia(0.5),
        shear_modulus() * PI * 0.25,
    );
    let gw = -last(&r, "tip.uz");
    assert!(
        (gw / w - 1.0).abs() < 0.005,
        "locked deflection {gw} vs {w}"
    );
    let (w_true, _) = bending_oracle(0.001, E * inertia(0.5), shear_modulus() * PI * 0.25);
    assert!(
        w_true / gw > 1.3,
        "the locking must be visible: {}",
        w_true / gw
    );
}

/// Macro-filament (eqs. 3–4): bending stiffness 1/N_f of the solid section's, torsion too,
/// axial stiffness unchanged.
#[test]
fn macro_filament_reduces_bending_and_torsion_but_not_axial_stiffness() {
    let nf = 1920.0;
    let p = 0.001 / nf;
    let r = run_modified(
        "scenarios/verification/linear_bending.ron",
        &[
            ("bundle: 1)", "bundle: 1920)"),
            ("force: (0, 0, -0.001)", &format!("force: (0, 0, -{p:e})")),
        ],
        "macro",
    );
    let (w, th) = bending_oracle(p, E * inertia(0.5) / nf, shear_modulus() * PI * 0.25);
    let (gw, gt) = (-last(&r, "tip.uz"), last(&r, "tip.ry"));
    assert!(
        (gw / w - 1.0).abs() < 0.005,
        "macro-filament deflection {gw} vs {w}"
    );
    assert!(
        (gt / th - 1.0).abs() < 0.005,
        "macro-filament rotation {gt} vs {th}"
    );

    let solid = run("scenarios/verification/linear_tension.ron");
    let macro_ = run_modified(
        "scenarios/verification/linear_tension.ron",
        &[("radius: 0.5)", "radius: 0.5, bundle: 1920)")],
        "macro",
    );
    let (a, b) = (last(&solid, "end.ux"), last(&macro_, "end.ux"));
    assert!(
        (a / b - 1.0).abs() < 1e-6,
        "axial: solid {a} vs macro-filament {b}"
    );

    let t = 5.0 / nf;
    let tor = run_modified(
        "scenarios/verification/linear_torsion.ron",
        &[
            ("radius: 0.5)", "radius: 0.5, bundle: 1920)"),
            ("moment: (5.0, 0, 0)", &format!("moment: ({t:e}, 0, 0)")),
        ],
        "macro",
    );
    let expect = t * L * nf / (shear_modulus() * 2.0 * inertia(0.5));
    let got = last(&tor, "end.rx");
    assert!(
        (got / expect - 1.0).abs() < 0.005,
        "macro-filament torsion {got} vs {expect}"
    );
}

/// Mesh convergence of the large-deflection cantilever (PL²/EI = 3): the tip error against the
/// elastica falls as h² (linear elements, midpoint integration).
#[test]
fn mesh_convergence_is_second_order() {
    let (_, w_exact, _) = elastica_tip_force(0.0065031 * L * L / (E * inertia(0.1)));
    let mut errors = Vec::new();
    for n in [4, 8, 16, 32] {
        let r = run_modified(
            "scenarios/verification/cantilever_tip_force.ron",
            &[
                ("elements: 40", &format!("elements: {n}")),
                // r = 0.1: shear and axial flexibility (∝ (r/L)²) stay far below the mesh error.
                ("radius: 0.5", "radius: 0.1"),
                ("force: (0, 0, -13.548118)", "force: (0, 0, -0.0065031)"),
                ("outputs: [ParaView(every: 1)]", "outputs: []"),
            ],
            &format!("n{n}"),
        );
        let w = -last(&r, "tip.uz") / L;
        errors.push((n, (w - w_exact).abs()));
    }
    println!("mesh convergence (n, |w/L error|): {errors:?}");
    for pair in errors.windows(2) {
        let order = (pair[0].1 / pair[1].1).log2();
        assert!(
            (1.7..2.3).contains(&order),
            "observed order {order} between n = {} and {}",
            pair[0].0,
            pair[1].0
        );
    }
}

/// The whole run is bit-identical on 1 and 2 threads.
#[test]
fn runs_are_deterministic_across_thread_counts() {
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let r = tela::run_file(
                &path("scenarios/verification/cantilever_tip_force.ron"),
                &out_dir(&format!("determinism_{threads}")),
                &Default::default(),
            )
            .unwrap();
            r.q.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
        })
    };
    assert_eq!(go(1), go(2));
}

/// A prescribed end rotation θ = λπ (through the directors, centroid free) bends the cantilever
/// into an arc of curvature θ/L carried by a uniform moment EIθ/L: tip within 0.5 % of L,
/// clamp moment within 0.5 %.
#[test]
fn prescribed_end_rotation_bends_into_an_arc() {
    let r = run("scenarios/verification/end_rotation.ron");
    let ei = E * inertia(0.25);
    let (x, z, ry, my) = (
        r.probe("tip.x").unwrap(),
        r.probe("tip.z").unwrap(),
        r.probe("tip.ry").unwrap(),
        r.probe("clamp.My").unwrap(),
    );
    for (i, rec) in r.records.iter().enumerate() {
        let theta = rec.lambda * PI;
        let (xe, ze) = arc_tip(L, theta / L);
        let err = ((x[i] - xe).powi(2) + (z[i] - ze).powi(2)).sqrt() / L;
        assert!(
            err < 0.005,
            "λ = {}: tip off the arc by {err:e} L",
            rec.lambda
        );
        assert!(
            (ry[i] - theta).abs() < 1e-9,
            "prescribed rotation {} vs {theta}",
            ry[i]
        );
        assert!(
            (my[i] + ei * theta / L).abs() < 0.005 * ei * theta / L,
            "clamp moment {} vs {}",
            my[i],
            -ei * theta / L
        );
    }
    assert!((r.records.last().unwrap().lambda - 1.0).abs() < 1e-12);
}

/// Numerical stabilisation holds the motion back within each increment and vanishes at rest:
/// with a stiffness c of the order of the cantilever's own (3EI*/L³ ≈ 5·10⁻⁵ N/mm; c = 3·10⁻¹⁰
/// E r ≈ 9·10⁻⁶ N/mm), the tip lags behind the unstabilised solution at the end of the loading
/// stage (by 2.6 %), then a hold stage of 100 increments brings it to the same equilibrium
/// (within 10⁻⁶ of the deflection; 3.5·10⁻⁷ here) with a last stabilisation force below 10⁻⁶ of
/// the tip force.
#[test]
fn stabilisation_vanishes_at_rest() {
    let plain = run("scenarios/verification/macro_filament_tip_force.ron");
    let held = run_modified(
        "scenarios/verification/macro_filament_tip_force.ron",
        &[
            (
                "load: Ramp(increments: 10),",
                "load: Sequence(stages: [(name: \"load\", increments: 10), (name: \"hold\", increments: 100)]),",
            ),
            (
                "solver: Newton(force_tolerance: 1e-9, linear: Auto),",
                "solver: Newton(force_tolerance: 1e-9, linear: Auto, stabilisation: 3e-10),",
            ),
        ],
        "stabilised",
    );
    let uz = |r: &tela::core::run::RunResult| r.probe("tip.uz").unwrap();
    let (wp, wh) = (uz(&plain), uz(&held));
    let w_end = *wp.last().unwrap();
    // The last converged step of the loading stage.
    let loaded = held
        .records
        .iter()
        .rposition(|rec| rec.stage_name == "load")
        .unwrap();
    assert_eq!(held.records[loaded].lambda, 1.0);
    println!("end of loading {} vs {w_end}", wh[loaded]);
    assert!(
        wh[loaded].abs() < 0.99 * w_end.abs(),
        "lag: {} vs {w_end}",
        wh[loaded]
    );
    let w_rest = *wh.last().unwrap();
    println!("at rest {w_rest} vs {w_end}");
    assert!(
        (w_rest - w_end).abs() < 1e-6 * w_end.abs(),
        "at rest {w_rest} vs {w_end}"
    );
    let f = held
        .summary
        .final_stabilisation_force
        .expect("stabilised run");
    assert!(f < 1e-6 * 0.0008115, "last stabilisation force {f}");
}

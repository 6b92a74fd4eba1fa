//! The shared verification scenarios run with either beam model — the director beam
//! (`EnhancedDirectorBeam`) and the geometrically exact rod (`SimoReissnerRod`) — by swapping the
//! scenario's `beam:` line alone, against the analytic oracles of tests/verification.rs and
//! tests/verification_contact.rs with the same tolerances: the elastica, the roll-up into a
//! circle, an end rotation, linear tension, torsion and bending, the capstan, the crossed beams,
//! the weave-driven separation of a plain weave, the self-contact of a coil, the twisted pair.
//!
//! `verification_table_of_both_models` runs every case with both models and writes their
//! errors as the Markdown table of docs/beam-theory.md (`target/test-out/beam_verification.md`;
//! with `TELA_WRITE_DOCS=1` it replaces the table in the document itself).

mod common;
use common::*;
use std::f64::consts::PI;
use tela::core::run::{RunOptions, RunResult};

const E: f64 = 276000.0;
const NU: f64 = 0.3;
const L: f64 = 100.0;
const DIRECTOR: &str = "EnhancedDirectorBeam()";
const ROD: &str = "SimoReissnerRod()";

/// One checked quantity: the error measure against its oracle and the tolerance it must meet.
struct Check {
    case: &'static str,
    what: String,
    got: f64,
    oracle: f64,
    error: f64,
    tolerance: f64,
}

fn check(
    case: &'static str,
    what: impl Into<String>,
    got: f64,
    oracle: f64,
    error: f64,
    tolerance: f64,
) -> Check {
    Check {
        case,
        what: what.into(),
        got,
        oracle,
        error,
        tolerance,
    }
}

fn assert_all(checks: &[Check], beam: &str) {
    for c in checks {
        println!(
            "{beam} {}: {} = {:.6e} (oracle {:.6e}): error {:.2e} (tolerance {:.0e})",
            c.case, c.what, c.got, c.oracle, c.error, c.tolerance
        );
    }
    for c in checks {
        assert!(
            c.error <= c.tolerance,
            "{beam} {}: {} = {} vs oracle {}: error {:e} above {:e}",
            c.case,
            c.what,
            c.got,
            c.oracle,
            c.error,
            c.tolerance
        );
    }
}

/// Runs a repository scenario with its `beam:` line replaced by `beam: <beam>,` (and the
/// further substitutions `subs`, each of which must match).
fn with_beam(rel: &str, beam: &str, subs: &[(&str, &str)], tag: &str) -> RunResult {
    let text = std::fs::read_to_string(root().join(rel)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let at: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].trim_start().starts_with("beam:"))
        .collect();
    assert_eq!(at.len(), 1, "{rel}: one `beam:` line expected");
    let indent = &lines[at[0]][..lines[at[0]].len() - lines[at[0]].trim_start().len()];
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    out[at[0]] = format!("{indent}beam: {beam},");
    let mut text = out.join("\n");
    for (a, b) in subs {
        assert!(text.contains(a), "{rel} does not contain {a:?}");
        text = text.replace(a, b);
    }
    let model = beam.split('(').next().unwrap();
    let dir = out_dir(&format!(
        "beam_{}_{model}_{tag}",
        rel.replace(['/', '.'], "_")
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scenario.ron");
    std::fs::write(&path, text).unwrap();
    let r = tela::run_file(&path, &dir, &RunOptions::default())
        .unwrap_or_else(|e| panic!("{rel} with {beam}: {e}"));
    assert!(r.converged(), "{rel} with {beam}: {:?}", r.summary.message);
    r
}

fn inertia(r: f64) -> f64 {
    PI * r.powi(4) / 4.0
}
fn shear_modulus() -> f64 {
    E / (2.0 * (1.0 + NU))
}
fn probe(r: &RunResult, col: &str) -> Vec<f64> {
    r.probe(col)
        .unwrap_or_else(|| panic!("no column {col}; have {:?}", r.probe_columns))
}

/// Mattiasson's cantilever at PL²/EI = 1 … 10: the largest deviation from the elastica of u/L,
/// w/L (tolerance 0.005) and θ (0.005 rad) over the ten loads, and the clamp's reaction.
fn elastica(beam: &str) -> Vec<Check> {
    let r = with_beam(
        "scenarios/verification/cantilever_tip_force.ron",
        beam,
        &[],
        "elastica",
    );
    let (ux, uz, ry, fz) = (
        probe(&r, "tip.ux"),
        probe(&r, "tip.uz"),
        probe(&r, "tip.ry"),
        probe(&r, "clamp.Fz"),
    );
    let p_full = 10.0 * E * inertia(0.5) / (L * L);
    let (mut du, mut dw, mut dt, mut df) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut loads = 0;
    for (i, rec) in r.records.iter().enumerate() {
        let alpha = 10.0 * rec.lambda;
        let (u, w, th) = elastica_tip_force(alpha);
        du = du.max((ux[i] / L - u).abs());
        dw = dw.max((-uz[i] / L - w).abs());
        dt = dt.max((ry[i] - th).abs());
        df = df.max((fz[i] - rec.lambda * p_full).abs() / p_full);
        loads += usize::from((alpha - alpha.round()).abs() < 1e-9);
    }
    assert!(
        loads >= 10,
        "{beam}: PL²/EI = 1 … 10 must all be converged steps"
    );
    let (u, w, th) = elastica_tip_force(10.0);
    let n = ux.len() - 1;
    let c = "elastica (tip force)";
    vec![
        check(
            c,
            "largest error of u/L, PL²/EI = 1…10",
            ux[n] / L,
            u,
            du,
            0.005,
        ),
        check(
            c,
            "largest error of w/L, PL²/EI = 1…10",
            -uz[n] / L,
            w,
            dw,
            0.005,
        ),
        check(
            c,
            "largest error of θ [rad], PL²/EI = 1…10",
            ry[n],
            th,
            dt,
            0.005,
        ),
        check(c, "clamp reaction / P", fz[n] / p_full, 1.0, df, 1e-6),
    ]
}

/// The roll-up: an end moment λ 2πEI/L, the tip on the circle of radius EI/M within 0.5 % of L
/// at every step, the full circle closed, the clamp moment within 10⁻⁵.
fn roll_up(beam: &str) -> Vec<Check> {
    let r = with_beam(
        "scenarios/verification/cantilever_end_moment.ron",
        beam,
        &[],
        "rollup",
    );
    let ei = E * inertia(0.25);
    let m_full = 2.0 * PI * ei / L;
    let (x, z, my) = (
        probe(&r, "tip.x"),
        probe(&r, "tip.z"),
        probe(&r, "clamp.My"),
    );
    let (mut dx, mut dm) = (0.0f64, 0.0f64);
    for (i, rec) in r.records.iter().enumerate() {
        let (xe, ze) = arc_tip(L, rec.lambda * m_full / ei);
        dx = dx.max(((x[i] - xe).powi(2) + (z[i] - ze).powi(2)).sqrt() / L);
        dm = dm.max((my[i] + rec.lambda * m_full).abs() / m_full);
    }
    let n = x.len() - 1;
    assert!((r.records[n].lambda - 1.0).abs() < 1e-12);
    let closed = (x[n].powi(2) + z[n].powi(2)).sqrt() / L;
    let c = "roll-up (end moment)";
    vec![
        check(
            c,
            "largest tip distance to the circle / L",
            dx,
            0.0,
            dx,
            0.005,
        ),
        check(
            c,
            "full circle: tip to clamp / L",
            closed,
            0.0,
            closed,
            0.005,
        ),
        check(
            c,
            "largest relative error of the clamp moment",
            -my[n] / m_full,
            1.0,
            dm,
            1e-5,
        ),
    ]
}

/// A prescribed end rotation λπ: the tip on the arc of curvature λπ/L within 0.5 % of L, the
/// clamp moment EIλπ/L within 0.5 %.
fn end_rotation(beam: &str) -> Vec<Check> {
    let r = with_beam("scenarios/verification/end_rotation.ron", beam, &[], "turn");
    let ei = E * inertia(0.25);
    let (x, z, my) = (
        probe(&r, "tip.x"),
        probe(&r, "tip.z"),
        probe(&r, "clamp.My"),
    );
    let (mut dx, mut dm) = (0.0f64, 0.0f64);
    for (i, rec) in r.records.iter().enumerate() {
        let theta = rec.lambda * PI;
        let (xe, ze) = arc_tip(L, theta / L);
        dx = dx.max(((x[i] - xe).powi(2) + (z[i] - ze).powi(2)).sqrt() / L);
        dm = dm.max((my[i] + ei * theta / L).abs() / (ei * theta / L));
    }
    let n = x.len() - 1;
    let c = "end rotation π";
    vec![
        check(c, "largest tip distance to the arc / L", dx, 0.0, dx, 0.005),
        check(
            c,
            "largest relative error of the clamp moment EIθ/L",
            -my[n] * L / (ei * PI),
            1.0,
            dm,
            0.005,
        ),
    ]
}

/// Linear theory: u = PL/(EA), φ = TL/(GJ), w = PL³/(3EI) + PL/(GA), θ = PL²/(2EI), 0.5 %.
fn linear(beam: &str) -> Vec<Check> {
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let t = with_beam(
        "scenarios/verification/linear_tension.ron",
        beam,
        &[],
        "lin",
    );
    let u = 2.0 * L / (E * PI * 0.25);
    let tu = last(&t, "end.ux");
    let s = with_beam(
        "scenarios/verification/linear_torsion.ron",
        beam,
        &[],
        "lin",
    );
    let phi = 5.0 * L / (shear_modulus() * 2.0 * inertia(0.5));
    let sp = last(&s, "end.rx");
    let b = with_beam(
        "scenarios/verification/linear_bending.ron",
        beam,
        &[],
        "lin",
    );
    let ei = E * inertia(0.5);
    let w = 0.001 * L.powi(3) / (3.0 * ei) + 0.001 * L / (shear_modulus() * PI * 0.25);
    let th = 0.001 * L * L / (2.0 * ei);
    let (bw, bt) = (-last(&b, "tip.uz"), last(&b, "tip.ry"));
    vec![
        check("tension", "end displacement", tu, u, rel(tu, u), 0.005),
        check("torsion", "end rotation", sp, phi, rel(sp, phi), 0.005),
        check(
            "bending (linear)",
            "tip deflection",
            bw,
            w,
            rel(bw, w),
            0.005,
        ),
        check(
            "bending (linear)",
            "tip rotation",
            bt,
            th,
            rel(bt, th),
            0.005,
        ),
    ]
}

/// The capstan over θ = π: T_out/T_in = e^{μθ} within 3 %, the whole wrap sliding, the
/// penetration below 1 % r.
fn capstan(beam: &str) -> Vec<Check> {
    let r = with_beam("scenarios/verification/capstan.ron", beam, &[], "capstan");
    // The pulled end leaves along (−sin θ, 0, −cos θ) = (0, 0, 1).
    let ratio = last(&r, "pull.Fz") / last(&r, "hold.Fz");
    let expect = (0.3 * PI).exp();
    let c = r.summary.contact.last().expect("contact figures");
    assert_eq!(c.sticking, 0, "{beam}: the whole wrap must slide");
    let k = "capstan θ = π";
    vec![
        check(
            k,
            "T_out / T_in",
            ratio,
            expect,
            (ratio / expect - 1.0).abs(),
            0.03,
        ),
        check(
            k,
            "penetration / r",
            c.max_penetration_ratio,
            0.0,
            c.max_penetration_ratio,
            0.01,
        ),
    ]
}

/// Crossed simply supported beams pushed together by δ: F_c = 24 EI δ / L³ within 1 %, the four
/// supports sharing it equally (10⁻³), the penetration below 1 % r.
fn crossed_beams(beam: &str) -> Vec<Check> {
    let r = with_beam(
        "scenarios/verification/crossing_filaments.ron",
        beam,
        &[],
        "crossed",
    );
    let fc = 24.0 * E * inertia(0.1) * 0.1 / 1000.0;
    let total = last(&r, "contact.normal_force");
    let supports = [
        last(&r, "lower_a.Fz"),
        last(&r, "lower_b.Fz"),
        -last(&r, "upper_a.Fz"),
        -last(&r, "upper_b.Fz"),
    ];
    let share = supports
        .iter()
        .map(|v| (v / (total / 2.0) - 1.0).abs())
        .fold(0.0, f64::max);
    let pen = last(&r, "contact.max_penetration");
    let k = "crossed beams";
    vec![
        check(
            k,
            "contact force",
            total,
            fc,
            (total / fc - 1.0).abs(),
            0.01,
        ),
        check(
            k,
            "largest relative deviation of a support from F_c/2",
            share,
            0.0,
            share,
            1e-3,
        ),
        check(k, "penetration / r", pen, 0.0, pen, 0.01),
    ]
}

/// The weave-driven separation of a 2 × 2 plain weave (tests/verification_weave.rs): every
/// crossing in its stacking order, the yarns' axes at least 2r apart there (2 % r), the
/// deepest penetration below 2 % r.
fn weave_separation(beam: &str) -> Vec<Check> {
    // Two tests of this binary run the case at once: each its own output directory.
    static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let tag = format!(
        "weave{}",
        RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    );
    let r = with_beam(
        "scenarios/verification/weave_separation.ron",
        beam,
        &[],
        &tag,
    );
    let m = &r.model;
    let stacking = m.stacking.as_ref().expect("a weave has a stacking order");
    let (spacing, radius, n) = (2.0, 0.1, 2usize);
    let find = |name: &str| m.filaments.iter().position(|f| f.name == name).unwrap();
    let (mut wrong, mut closest) = (0usize, f64::INFINITY);
    for i in 0..n {
        for j in 0..n {
            let (x, y) = ((j as f64 + 0.5) * spacing, (i as f64 + 0.5) * spacing);
            let (wa, we) = (find(&format!("warp{i}.f0")), find(&format!("weft{j}.f0")));
            let len = n as f64 * spacing;
            let s_wa = x / len * m.elements[wa].len() as f64;
            let s_we = y / len * m.elements[we].len() as f64;
            let dz = m.point_at(&r.q, wa, s_wa).z - m.point_at(&r.q, we, s_we).z;
            let order = stacking.order(i, n + j, &tela::core::prelude::Vector3::new(x, y, 0.0));
            wrong += usize::from(dz.signum() as i8 != order);
            closest = closest.min(dz.abs());
        }
    }
    let pen = r.summary.contact.last().unwrap().max_penetration_ratio;
    // The geometry's own check: a detection at the final state, its particles placed where
    // the filaments face now.
    let model = beam.split('(').next().unwrap();
    let report = root()
        .join("target/test-out")
        .join(format!(
            "beam_scenarios_verification_weave_separation_ron_{model}_{tag}"
        ))
        .join("report.json");
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).unwrap()).unwrap();
    let detected = rep["max_penetration_detected"].as_f64().unwrap();
    let short = (1.0 - closest / (2.0 * radius)).max(0.0);
    let k = "weave separation 2 × 2";
    vec![
        check(
            k,
            "crossings out of their stacking order",
            wrong as f64,
            0.0,
            wrong as f64,
            0.0,
        ),
        check(
            k,
            "axes at a crossing closer than 2r, / 2r",
            closest / (2.0 * radius),
            1.0,
            short,
            0.02,
        ),
        check(k, "penetration / r", pen, 0.0, pen, 0.02),
        check(
            k,
            "penetration detected at the end / r",
            detected,
            0.0,
            detected,
            0.02,
        ),
    ]
}

#[test]
fn rod_separates_a_plain_weave_in_its_stacking_order() {
    assert_all(&weave_separation(ROD), ROD);
}

#[test]
fn rod_follows_the_elastica() {
    assert_all(&elastica(ROD), ROD);
}

#[test]
fn rod_rolls_up_into_a_circle() {
    assert_all(&roll_up(ROD), ROD);
}

#[test]
fn rod_bends_into_an_arc_under_an_end_rotation() {
    assert_all(&end_rotation(ROD), ROD);
}

#[test]
fn rod_matches_linear_tension_torsion_and_bending() {
    assert_all(&linear(ROD), ROD);
}

#[test]
fn rod_slides_over_the_capstan() {
    assert_all(&capstan(ROD), ROD);
}

#[test]
fn rod_crossed_beams_share_the_load() {
    assert_all(&crossed_beams(ROD), ROD);
}

/// What only director DOFs can do is refused for the rod with a message that names the
/// condition and the beam model: a non-zero displacement of a director (a rigid section's
/// directors only turn; `Rotation` prescribes a turn).
#[test]
fn a_director_displacement_names_itself_and_the_rod() {
    let text = r#"Scenario(title: "t",
        topology: Explicit(filaments: [(name: "a", from: (0, 0, 0), to: (1, 0, 0), elements: 2, radius: 0.1)]),
        material: StVenantKirchhoff(young: 1000, poisson: 0.3),
        beam: SimoReissnerRod(),
        conditions: [Clamp(node: (filament: "a", at: Start)),
            Displacement(node: (filament: "a", at: End), of: Director1, z: 0.1)],
        load: Ramp())"#;
    let dir = out_dir("rod_refused_director_displacement");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scenario.ron");
    std::fs::write(&p, text).unwrap();
    let err = match tela::run_file(&p, &dir, &RunOptions::default()) {
        Ok(_) => panic!("a director displacement ran with the rod"),
        Err(e) => e.to_string(),
    };
    println!("{err}");
    assert!(
        err.contains("Displacement of a director") && err.contains("SimoReissnerRod"),
        "{err}"
    );
}

/// Time of one element evaluation with its tangent [µs]: the median of 5 batches of 2000, on a
/// bent, twisted state.
fn element_cost(beam: &dyn tela::core::beam::BeamModel) -> f64 {
    use tela::core::beam::ElementOutput;
    use tela::core::model::{FilamentSpec, Section};
    use tela::core::prelude::Vector3;
    let spec = FilamentSpec::straight(
        "f",
        Vector3::zeros(),
        Vector3::new(1.0, 0.0, 0.0),
        1,
        Section {
            radius: 0.1,
            bundle: 1.0,
        },
        None,
    )
    .unwrap();
    let mat = tela::plugins::material::StVenantKirchhoff {
        young: E,
        poisson: NU,
    };
    let set = beam.discretise(&spec, &mat).unwrap();
    let mut q = beam.reference_dofs(&spec);
    let p = q.len() / 2;
    q[p + 1] += 0.05;
    q[p + 2] -= 0.03;
    let mut out = ElementOutput::new(q.len(), true);
    let mut batches: Vec<f64> = (0..5)
        .map(|_| {
            let t = std::time::Instant::now();
            for _ in 0..2000 {
                set.evaluate(0, std::hint::black_box(&q), &mut out);
            }
            t.elapsed().as_secs_f64() / 2000.0 * 1e6
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    batches[2]
}

/// Every case with both models, against the same oracles and tolerances; their errors as the
/// Markdown table of docs/beam-theory.md (written with `TELA_WRITE_DOCS=1`).
#[test]
fn verification_table_of_both_models() {
    let cases: [fn(&str) -> Vec<Check>; 7] = [
        elastica,
        roll_up,
        end_rotation,
        linear,
        capstan,
        crossed_beams,
        weave_separation,
    ];
    let mut rows = Vec::new();
    for case in cases {
        let (d, r) = (case(DIRECTOR), case(ROD));
        assert_all(&d, DIRECTOR);
        assert_all(&r, ROD);
        for (a, b) in d.iter().zip(&r) {
            assert_eq!(a.what, b.what);
            rows.push(format!(
                "| {} | {} | {:.1e} | {:.1e} | {:.0e} |",
                a.case, a.what, a.error, b.error, a.tolerance
            ));
        }
    }
    let cost = |b: &dyn tela::core::beam::BeamModel| element_cost(b);
    let (cd, cr) = (
        cost(&tela::plugins::beam::EnhancedDirectorBeam::default()),
        cost(&tela::plugins::beam::SimoReissnerRod::default()),
    );
    let table = format!(
        "| case | quantity | error, `EnhancedDirectorBeam` | error, `SimoReissnerRod` | tolerance |\n|---|---|---|---|---|\n{}\n\nOne element's energy, force and tangent: {cd:.1} µs (director beam, 18 DOFs) and {cr:.1} µs (rod, 12 unknowns) on the machine that generated this table.\n",
        rows.join("\n")
    );
    println!("{table}");
    std::fs::write(root().join("target/test-out/beam_verification.md"), &table).unwrap();
    if std::env::var("TELA_WRITE_DOCS").as_deref() == Ok("1") {
        let doc_path = root().join("docs/beam-theory.md");
        let doc = std::fs::read_to_string(&doc_path).unwrap();
        let (begin, end) = (
            "<!-- verification table: begin -->",
            "<!-- verification table: end -->",
        );
        let (a, b) = (
            doc.find(begin).expect("begin marker"),
            doc.find(end).expect("end marker"),
        );
        let new = format!("{}{begin}\n{table}{}", &doc[..a], &doc[b..]);
        std::fs::write(&doc_path, new).unwrap();
    }
}

/// Smallest distance between the coil's axis at each node and the axis one turn further, and
/// how many nodes are within 1 % of touching (as tests/verification_contact.rs measures it).
fn coil_clearance(r: &RunResult, turn: usize) -> (f64, usize) {
    let m = &r.model;
    let f = &m.filaments[0];
    let x: Vec<_> = (0..f.n_nodes)
        .map(|i| m.position(&r.q, f.first_node + i))
        .collect();
    let (mut closest, mut touching) = (f64::INFINITY, 0);
    for i in 0..x.len() {
        let (lo, hi) = (i + turn - turn / 4, (i + turn + turn / 4).min(x.len() - 1));
        if lo >= hi {
            continue;
        }
        let d = (lo..hi)
            .map(|j| {
                let e = x[j + 1] - x[j];
                let t = ((x[i] - x[j]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                (x[i] - (x[j] + e * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        closest = closest.min(d);
        touching += usize::from(d < 2.0 * f.section.radius * 1.01);
    }
    (closest, touching)
}

/// Self-contact of the rod: the three-turn spring compressed beyond its clearance keeps its
/// turns touching (axes within 1 % of 2r) without interpenetrating (axes ≥ 2r − 1 % r).
#[test]
fn rod_coil_turns_are_held_apart_by_self_contact() {
    let r = with_beam(
        "scenarios/verification/coil_self_contact.ron",
        ROD,
        &[],
        "coil",
    );
    let (closest, touching) = coil_clearance(&r, 80);
    println!("rod coil: closest axes {closest:.5}, {touching} nodes touching");
    assert!(
        closest > 0.2 * 0.99,
        "turns interpenetrate: axes {closest} apart"
    );
    assert!(touching > 0, "the turns must touch");
}

/// The twisted pair with rods (one full turn of the ends, then a pull): the axes never closer
/// than 2r − 1 % r and touching (within 1 % of 2r) along at least 80 % of the length, read off
/// the centrelines; both strands in tension at the end.
#[test]
fn rod_twisted_pair_stays_in_contact_without_interpenetration() {
    let r = with_beam("scenarios/verification/twisted_pair.ron", ROD, &[], "pair");
    let m = &r.model;
    let (a, b) = (&m.filaments[0], &m.filaments[1]);
    let radius = a.section.radius;
    let nb: Vec<_> = (0..b.n_nodes)
        .map(|i| m.position(&r.q, b.first_node + i))
        .collect();
    let (mut touching, mut closest) = (0, f64::INFINITY);
    for i in 0..a.n_nodes {
        let x = m.position(&r.q, a.first_node + i);
        let d = nb
            .windows(2)
            .map(|s| {
                let e = s[1] - s[0];
                let t = ((x - s[0]).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
                (x - (s[0] + e * t)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        closest = closest.min(d);
        touching += usize::from((d / (2.0 * radius) - 1.0).abs() < 0.01);
    }
    println!(
        "rod twisted pair: closest axes {closest:.6}, touching at {touching} of {}",
        a.n_nodes
    );
    assert!(closest > 2.0 * radius * 0.99, "axes {closest} apart");
    assert!(
        touching as f64 >= 0.8 * a.n_nodes as f64,
        "touching at {touching}"
    );
    assert!(last(&r, "end_a.Fx") > 0.0 && last(&r, "end_b.Fx") > 0.0);
}

/// A rod run stopped after 7 increments and resumed ends in the state of the run that never
/// stopped, digit for digit: the stored orientations and the predictor's last increment travel
/// through the checkpoint like any DOF.
#[test]
fn rod_run_resumes_digit_for_digit() {
    let rel = "scenarios/verification/cantilever_end_moment.ron";
    let full = with_beam(rel, ROD, &[], "resume_full");
    let text = std::fs::read_to_string(root().join(rel)).unwrap();
    let beam = text
        .lines()
        .find(|l| l.trim_start().starts_with("beam:"))
        .unwrap();
    let dir = out_dir("rod_resume_part");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scenario.ron");
    std::fs::write(&p, text.replacen(beam, &format!("    beam: {ROD},"), 1)).unwrap();
    let part = RunOptions {
        max_steps: Some(7),
        ..Default::default()
    };
    tela::run_file(&p, &dir, &part).unwrap();
    let resume = RunOptions {
        resume: true,
        ..Default::default()
    };
    let resumed = tela::run_file(&p, &dir, &resume).unwrap();
    assert!(resumed.converged() && resumed.summary.steps == full.summary.steps);
    assert!(resumed.q == full.q, "the resumed state differs");
}

/// The largest turn [rad] between the two end sections of a macro-filament, each seen from its
/// reference in the frame of its yarn's end body: the angle of Qₑ Qₛᵀ, Q = Pᵀ R (P₀ᵀ R₀)ᵀ, read
/// off the sections' and bodies' directors (`Model::director`) — independently of the rows
/// that tie them — as atan2(|axial Z|, (tr Z − 1)/2), which keeps its digits near zero.
fn periodic_frame_violation(r: &RunResult) -> f64 {
    use tela::core::prelude::Matrix3;
    let m = &r.model;
    let frame = |q: &[f64], n: usize| {
        let (d1, d2) = (m.director(q, n, 0).unwrap(), m.director(q, n, 1).unwrap());
        Matrix3::from_columns(&[d1, d2, d1.cross(&d2)])
    };
    let mut worst = 0.0f64;
    for f in &m.filaments {
        let key = f.path[..3].join("/");
        let ends = [f.first_node, f.first_node + f.n_nodes - 1];
        let turn = |e: usize| {
            let b = m.body(&format!("{key}@{}", ["start", "end"][e])).unwrap();
            frame(&r.q, b).transpose()
                * frame(&r.q, ends[e])
                * frame(&m.reference, ends[e]).transpose()
                * frame(&m.reference, b)
        };
        let z = turn(1) * turn(0).transpose();
        let axial = tela::core::prelude::Vector3::new(
            z[(2, 1)] - z[(1, 2)],
            z[(0, 2)] - z[(2, 0)],
            z[(1, 0)] - z[(0, 1)],
        ) * 0.5;
        worst = worst.max(axial.norm().atan2((z.trace() - 1.0) / 2.0));
    }
    worst
}

/// Issue 13: the weave scenarios' default `HierarchicalHolding()` — periodic section frames
/// included — runs with the rod by swapping the `beam:` line alone. The plain weave with repeats
/// (4 × 4 yarns), oracles as tests/verification_weave.rs: all 16 crossings in order,
/// penetration below 2 % r, the constraints satisfied (10⁻³ r), at rest (drag ≤ 10⁻³ of the
/// reactions), no thinner than two yarn diameters (2 % r) and no thicker than 10 % above (the
/// director beams' 0.404); the end sections' frames periodic within 5·10⁻⁴ rad (they end at
/// 9·10⁻⁵: the multipliers' lag over the relaxation's last increment, of the size that leaves
/// the director beams' constraints at 1.3·10⁻⁴ r in this scenario).
#[test]
fn rod_plain_weave_reaches_its_stacking_order_under_hierarchical_conditions() {
    let r = with_beam(
        "scenarios/paper/plain_weave_initial.ron",
        ROD,
        &[],
        "holding",
    );
    let dir = root()
        .join("target/test-out")
        .join("beam_scenarios_paper_plain_weave_initial_ron_SimoReissnerRod_holding");
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    println!("{rep}");
    assert_eq!(rep["crossings_checked"], 16);
    assert_eq!(rep["crossings_in_order"], 16);
    let pen = rep["max_penetration_ratio"].as_f64().unwrap();
    assert!(pen < 0.02, "penetration {pen} r");
    common::interlock::check_detected("rod plain weave", &rep);
    assert!(!r.summary.constraints.is_empty());
    for c in &r.summary.constraints {
        assert!(c.relative_to_radius < 1e-3, "{c:?}");
    }
    let drag = r.summary.final_drag_ratio.unwrap();
    assert!(drag <= 1e-3, "drag {drag:e} of the reactions");
    let t = rep["thickness"].as_f64().unwrap();
    assert!(
        t >= 0.4 * (1.0 - 0.02) && t <= 0.44,
        "thickness {t} (4r = 0.4)"
    );
    let v = periodic_frame_violation(&r);
    println!("thickness {t}, drag {drag:.2e}, periodic frames within {v:.2e} rad");
    assert!(v < 5e-4, "periodic frames violated by {v:e} rad");
    gold("rod plain weave: thickness", t, 0.4036573398562155, 0.01);
}

/// Issue 13: the quick start's angle-interlock cell with rods, its scenario's `beam:` line alone
/// changed: the interlock cells' oracles (every crossing and stacked pair in order, penetration,
/// constraints, thickness bounds, at rest) with the rod's kept values, and the end sections'
/// frames periodic within 10⁻⁶ rad.
#[test]
fn rod_quickstart_cell_reaches_equilibrium_with_periodic_frames() {
    let text = std::fs::read_to_string(root().join("scenarios/quickstart.ron")).unwrap();
    assert!(text.contains("beam: EnhancedDirectorBeam(),"));
    let dir = out_dir("rod_quickstart_scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("quickstart.ron");
    std::fs::write(
        &p,
        text.replacen("beam: EnhancedDirectorBeam(),", &format!("beam: {ROD},"), 1),
    )
    .unwrap();
    let r = common::interlock::interlock_cell_reaches_equilibrium(
        p.to_str().unwrap(),
        2,
        1,
        "rod_quickstart",
        common::interlock::Gold {
            thickness: 2.049690229323608,
            crimp_warp: 0.010570198315401529,
            crimp_weft: 0.007235589119443454,
            contact_force: 0.2389696360513042,
            penetration: 0.006831980306395181,
            drag_ratio: 2.1042288039209366e-5,
        },
    );
    let v = periodic_frame_violation(&r);
    println!("periodic frames within {v:.2e} rad");
    assert!(v < 1e-6, "periodic frames violated by {v:e} rad");
}

/// The periodic-frame rows alone, with either model: a straight filament whose start section is
/// turned by 1.2 rad about an oblique axis (`Rotation`, centroid held) and whose end section is
/// tied to it (`Periodic(level: Filament, directions: [], directors: true)`, the yarn's bodies
/// fixed) can only turn rigidly about its start — its only zero-energy state under the tie. The
/// end section must be R R₀ and the end centroid x₀ˢ + R (x₀ᵉ − x₀ˢ), exactly (10⁻⁹), after two
/// increments at the full turn that let the multipliers settle.
#[test]
fn periodic_frames_make_the_end_section_follow_a_turned_start() {
    for beam in [ROD, DIRECTOR] {
        let text = format!(
            r#"Scenario(title: "periodic frames",
            topology: PlainWeave(warp: 1, weft: 1, spacing: 2.0, filaments_per_yarn: 1, filament_radius: 0.1, element_length: 0.25),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3),
            beam: {beam},
            conditions: [
                RigidBodies(levels: [Yarn]),
                BodyConditions(level: Yarn, fixed: [Transverse, Normal, Longitudinal]),
                Periodic(level: Filament, directions: [], directors: true),
                Rotation(node: (filament: "warp0.f0", at: Start), axis: (0.3, 0.5, 0.8), angle: 1.2, stage: "turn"),
                Clamp(node: (filament: "weft0.f0", at: Start)),
            ],
            load: Sequence(stages: [(name: "turn", increments: 10), (name: "hold", increments: 2)]),
        )"#
        );
        let model = beam.split('(').next().unwrap();
        let dir = out_dir(&format!("periodic_frames_{model}"));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("scenario.ron");
        std::fs::write(&p, text).unwrap();
        let r = tela::run_file(&p, &dir, &RunOptions::default()).unwrap();
        assert!(r.converged(), "{beam}: {:?}", r.summary.message);
        let m = &r.model;
        let (_, f) = m.filament("warp0.f0").unwrap();
        let (s, e) = (f.first_node, f.first_node + f.n_nodes - 1);
        let axis = tela::core::prelude::Vector3::new(0.3, 0.5, 0.8).normalize();
        let rot = nalgebra::Rotation3::from_scaled_axis(axis * 1.2);
        let x = |q: &[f64], n: usize| m.position(q, n);
        let want = x(&m.reference, s) + rot * (x(&m.reference, e) - x(&m.reference, s));
        let dx = (x(&r.q, e) - want).norm();
        let dd = (0..2)
            .map(|i| {
                (m.director(&r.q, e, i).unwrap() - rot * m.director(&m.reference, e, i).unwrap())
                    .norm()
            })
            .fold(0.0f64, f64::max);
        println!("{beam}: end centroid off by {dx:.2e}, end directors by {dd:.2e}");
        assert!(dx < 1e-9 && dd < 1e-9, "{beam}: {dx:e}, {dd:e}");
        // The weft, clamped at its start, keeps its end section in place.
        let (_, w) = m.filament("weft0.f0").unwrap();
        let we = w.first_node + w.n_nodes - 1;
        for i in 0..2 {
            let d = m.director(&r.q, we, i).unwrap() - m.director(&m.reference, we, i).unwrap();
            assert!(
                d.norm() < 1e-9,
                "{beam}: weft end director {i} moved by {}",
                d.norm()
            );
        }
    }
}

/// An impossible rod parameter is refused where it is written, naming the field.
#[test]
fn a_non_positive_shear_factor_is_refused_by_name() {
    tela::init();
    for bad in ["0", "-1"] {
        let text = format!(
            r#"Scenario(title: "t",
            topology: Explicit(filaments: [(name: "a", from: (0, 0, 0), to: (1, 0, 0), elements: 2, radius: 0.1)]),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3),
            beam: SimoReissnerRod(shear_factor: {bad}),
            load: Ramp())"#
        );
        let err = match tela::core::scenario::parse(&text, std::path::Path::new("t.ron")) {
            Ok(_) => panic!("shear_factor {bad} accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.contains("shear_factor") && err.contains("t.ron:4:"),
            "{err}"
        );
    }
}

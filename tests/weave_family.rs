//! The weave family (issue 13, item 3): twills 2/2 and 2/1 and the 5-harness satin from a weave
//! matrix (`Weave2D`), the flat 2/2 biaxial braid (`BiaxialBraid`), the layer-to-layer and the
//! orthogonal interlocks (`AngleInterlock(binder: …)`), each found from its pattern alone
//! (`scenarios/weaves/`, the defaults of the procedure, no solver options). For each:
//! converged to the end of the relaxation; every crossing of two yarns' reference axes and every
//! pair of yarns stacked in a column in the order the weave prescribes — the order computed here
//! from the weave's own rule (the twill's and the satin's shift, the braid's n/n, the binders'
//! heights), compared with the model's stacking order and with the final geometry; every
//! contact penetration below 2 % of r; every hierarchical constraint satisfied to 10⁻³ r; no
//! thinner than the tallest stack of yarns at a crossing (the bound of any configuration
//! without interpenetration). Each runs in a few seconds.

mod common;
use common::*;
use nalgebra::Vector3;
use tela::core::model::Model;
use tela::core::run::RunResult;

/// A yarn's reference axis (the scenarios have one macro-filament per yarn).
struct Axis {
    filament: usize,
    yarn: usize,
    a: Vector3<f64>,
    b: Vector3<f64>,
    path: Vec<String>,
}

fn axes(m: &Model) -> Vec<Axis> {
    m.filaments
        .iter()
        .enumerate()
        .map(|(f, fil)| Axis {
            filament: f,
            yarn: fil.yarn.expect("a weave's filaments belong to yarns"),
            a: m.position(&m.reference, fil.first_node),
            b: m.position(&m.reference, fil.first_node + fil.n_nodes - 1),
            path: fil.path.clone(),
        })
        .collect()
}

/// Where the plane projections of two reference axes cross, as the fractions (s, t) along
/// them, if they cross inside both.
fn crossing(p: &Axis, q: &Axis) -> Option<(f64, f64)> {
    let (d, e, w) = (p.b - p.a, q.b - q.a, q.a - p.a);
    let det = d.x * (-e.y) - d.y * (-e.x);
    if det.abs() < 1e-12 * d.norm() * e.norm() {
        return None;
    }
    let s = (w.x * (-e.y) - w.y * (-e.x)) / det;
    let t = (d.x * w.y - d.y * w.x) / det;
    ((0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t)).then_some((s, t))
}

/// Two parallel axes on one line (yarns superimposed in a column).
fn superimposed(p: &Axis, q: &Axis) -> bool {
    let d = (p.b - p.a).normalize();
    let off = |x: Vector3<f64>| (x - p.a) - d * d.dot(&(x - p.a));
    off(q.a).norm() < 1e-9 && off(q.b).norm() < 1e-9
}

/// Height of a yarn's axis at the fraction s of its length, in the state q.
fn z_at(m: &Model, q: &[f64], x: &Axis, s: f64) -> f64 {
    m.point_at(q, x.filament, s * m.elements[x.filament].len() as f64)
        .z
}

/// The expected order of yarn p over yarn q (+1 above, −1 below) where they meet; `None`
/// (at a crossing: a failure — every crossing of a weave is ordered) when the weave prescribes
/// none.
type Rule = dyn Fn(&Axis, &Axis) -> Option<i8>;

struct Case {
    scenario: &'static str,
    /// Yarns in the cell.
    yarns: usize,
    /// Pairs of yarns stacked in a column (3D weaves).
    stacked: usize,
    /// Yarns meeting at the tallest crossing.
    tallest: usize,
    radius: f64,
    rule: Box<Rule>,
    gold: [(&'static str, f64); 3],
}

/// Runs a case and checks it (see the module doc); returns the run.
fn check(case: &Case) -> RunResult {
    let tag = case.scenario.replace(['/', '.'], "_");
    let dir = out_dir(&tag);
    let r = tela::run_file(&path(case.scenario), &dir, &Default::default())
        .unwrap_or_else(|e| panic!("{}: {e}", case.scenario));
    assert!(r.converged(), "{}: {:?}", case.scenario, r.summary.message);
    assert_eq!(r.summary.final_stage.as_deref(), Some("relaxation"));
    let m = &r.model;
    let stacking = m.stacking.as_ref().expect("a weave has a stacking order");
    let ax = axes(m);
    assert_eq!(ax.len(), case.yarns, "one macro-filament per yarn");
    let (mut crossings, mut stacked, mut closest) = (0, 0, f64::MAX);
    for (i, p) in ax.iter().enumerate() {
        for q in &ax[i + 1..] {
            let names = format!("{} / {}", p.path.join("/"), q.path.join("/"));
            // The points where the two yarns meet: their crossing, or — stacked in a column —
            // every crossing of the column with the yarns of the other family.
            let meets: Vec<(f64, f64)> = if let Some(st) = crossing(p, q) {
                crossings += 1;
                vec![st]
            } else if superimposed(p, q) {
                stacked += 1;
                let along: Vec<(f64, f64)> = ax
                    .iter()
                    .filter_map(|o| crossing(p, o).map(|(s, _)| s))
                    .map(|s| {
                        let x = p.a + (p.b - p.a) * s;
                        let d = q.b - q.a;
                        (s, d.dot(&(x - q.a)) / d.norm_squared())
                    })
                    .collect();
                assert!(!along.is_empty(), "{names}: a column that nothing crosses");
                along
            } else {
                // Parallel yarns side by side: no order between them.
                let mid = (p.a + q.a) * 0.5;
                assert_eq!(stacking.order(p.yarn, q.yarn, &mid), 0, "{names}");
                continue;
            };
            let expected = (case.rule)(p, q).unwrap_or_else(|| panic!("{names}: no order"));
            for (s, t) in meets {
                let at = (p.a + (p.b - p.a) * s + q.a + (q.b - q.a) * t) * 0.5;
                assert_eq!(
                    stacking.order(p.yarn, q.yarn, &at),
                    expected,
                    "{names}: the model's stacking order at {at:?}"
                );
                let dz = z_at(m, &r.q, p, s) - z_at(m, &r.q, q, t);
                assert_eq!(
                    (dz.signum() as i8),
                    expected,
                    "{names}: out of order at {at:?} (dz = {dz})"
                );
                closest = closest.min(dz.abs());
            }
        }
    }
    println!(
        "{}: {crossings} crossings, {stacked} stacked pairs in order; closest axes at a crossing {closest:.5} (2r = {})",
        case.scenario,
        2.0 * case.radius
    );
    assert_eq!(stacked, case.stacked, "stacked pairs");
    // The fabric report agrees (every crossing and stacked pair counted, all in order).
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        rep["crossings_checked"].as_u64().unwrap() as usize,
        crossings + stacked
    );
    assert_eq!(rep["crossings_in_order"], rep["crossings_checked"]);
    let pen = r.summary.contact.last().unwrap().max_penetration_ratio;
    assert!(pen < 0.02, "{}: penetration {pen} r", case.scenario);
    common::interlock::check_detected(case.scenario, &rep);
    assert!(!r.summary.constraints.is_empty());
    for c in &r.summary.constraints {
        assert!(c.relative_to_radius < 1e-3, "{}: {c:?}", case.scenario);
    }
    let t = rep["thickness"].as_f64().unwrap();
    let lower = case.tallest as f64 * 2.0 * case.radius;
    println!("thickness {t} (tallest stack {lower}), deepest penetration {pen} r");
    assert!(t >= lower * (1.0 - 0.02), "thickness {t} below {lower}");
    // Gold values: thickness 1 %, total contact force 5 %, deepest penetration 10 % (as the
    // interlock cells', `common::interlock::Gold`).
    let got = [t, r.summary.contact.last().unwrap().normal_force, pen];
    for ((what, kept), (g, tol)) in case.gold.iter().zip(got.iter().zip([0.01, 0.05, 0.10])) {
        gold(&format!("{}: {what}", case.scenario), *g, *kept, tol);
    }
    r
}

/// Index in a path element "column 3" / "yarn 3".
fn index(label: &str) -> usize {
    label.rsplit(' ').next().unwrap().parse().unwrap()
}

/// The order of a 2D weave's yarns from `over(i, j)` (yarn i of the first family over yarn j
/// of the second).
fn biaxial_rule(first: &'static str, over: impl Fn(usize, usize) -> bool + 'static) -> Box<Rule> {
    Box::new(move |p: &Axis, q: &Axis| {
        let (i, j) = (index(&p.path[2]), index(&q.path[2]));
        match (p.path[0] == first, q.path[0] == first) {
            (true, false) => Some(if over(i, j) { 1 } else { -1 }),
            (false, true) => Some(if over(j, i) { -1 } else { 1 }),
            _ => None,
        }
    })
}

fn weave_2d(
    scenario: &'static str,
    n: usize,
    over: impl Fn(usize, usize) -> bool + 'static,
    gold: [(&'static str, f64); 3],
) -> Case {
    Case {
        scenario,
        yarns: 2 * n,
        stacked: 0,
        tallest: 2,
        radius: 0.1,
        rule: biaxial_rule("warp", over),
        gold,
    }
}

#[test]
fn twill_2_2_from_its_weave_matrix() {
    // Warp i over wefts i and i + 1, under i + 2 and i + 3 (mod 4).
    check(&weave_2d(
        "scenarios/weaves/twill_2_2.ron",
        4,
        |i, j| (j + 4 - i) % 4 < 2,
        [
            ("thickness", 0.4761089499086776),
            ("total contact force", 26.522790258115872),
            ("deepest penetration", 0.004377039704737129),
        ],
    ));
}

#[test]
fn twill_2_1_from_its_weave_matrix() {
    // Warp i over wefts i and i + 1, under i + 2 (mod 3).
    check(&weave_2d(
        "scenarios/weaves/twill_2_1.ron",
        3,
        |i, j| (j + 3 - i) % 3 < 2,
        [
            ("thickness", 0.5582163558375624),
            ("total contact force", 41.78393122874146),
            ("deepest penetration", 0.013993557552147776),
        ],
    ));
}

#[test]
fn satin_5_from_its_weave_matrix() {
    // Warp i under weft 2i (mod 5) only: a move of 2.
    check(&weave_2d(
        "scenarios/weaves/satin_5.ron",
        5,
        |i, j| j != (2 * i) % 5,
        [
            ("thickness", 0.7805150868399438),
            ("total contact force", 23.222192166012352),
            ("deepest penetration", 0.004994565639687282),
        ],
    ));
}

#[test]
fn braid_2_2_flat_cell_from_its_pattern() {
    let r = check(&Case {
        scenario: "scenarios/weaves/braid_2_2.ron",
        yarns: 8,
        stacked: 0,
        tallest: 2,
        radius: 0.1,
        // Plus yarn i over minus yarns i and i + 1, under i + 2 and i + 3 (mod 4).
        rule: biaxial_rule("plus", |i, j| (j + 4 - i) % 4 < 2),
        gold: [
            ("thickness", 0.4763070229170404),
            ("total contact force", 17.04368812071324),
            ("deepest penetration", 0.0017252996470951132),
        ],
    });
    // The yarns lie at ±30° to the braid axis, and stay so on average: each yarn's end-to-end
    // chord keeps its angle (the periodic conditions hold the cell).
    for x in axes(&r.model) {
        let sign = if x.path[0] == "plus" { 1.0 } else { -1.0 };
        let fil = &r.model.filaments[x.filament];
        for q in [&r.model.reference, &r.q] {
            let c = r.model.position(q, fil.first_node + fil.n_nodes - 1)
                - r.model.position(q, fil.first_node);
            let angle = c.y.atan2(c.x).to_degrees();
            assert!((angle - sign * 30.0).abs() < 0.1, "{}: {angle}°", fil.name);
        }
    }
}

/// The order of an interlock's yarns from their heights (half-layers) in the path: a weft at
/// "height z" in its weft column i, a warp at "heights h₀/h₁" over the even / odd weft columns.
fn interlock_rule() -> Box<Rule> {
    fn heights(p: &Axis) -> (i32, i32) {
        let h = p.path[2].rsplit(' ').next().unwrap();
        match h.split_once('/') {
            Some((a, b)) => (a.parse().unwrap(), b.parse().unwrap()),
            None => (h.parse().unwrap(), h.parse().unwrap()),
        }
    }
    Box::new(|p: &Axis, q: &Axis| {
        let sign = |d: i32| Some(d.signum() as i8);
        let (hp, hq) = (heights(p), heights(q));
        match (p.path[0].as_str(), q.path[0].as_str()) {
            // Stacked in a column: by height (a warp's is the same over both kinds of column).
            (a, b) if a == b && p.path[1] == q.path[1] => sign(hp.0 - hq.0),
            ("warp", "weft") => {
                let even = index(&q.path[1]) % 2 == 0;
                sign(if even { hp.0 } else { hp.1 } - hq.0)
            }
            ("weft", "warp") => {
                let even = index(&p.path[1]) % 2 == 0;
                sign(hp.0 - if even { hq.0 } else { hq.1 })
            }
            _ => None,
        }
    })
}

/// Layer-to-layer angle interlock, 3 weft layers, 2 × 2 columns: 6 wefts, 4 binders (24
/// crossings), C(3,2) stacked pairs per weft column and 1 per warp column; the tallest crossing
/// holds 3 wefts and 2 binders.
#[test]
fn layer_to_layer_interlock_from_its_pattern() {
    check(&Case {
        scenario: "scenarios/weaves/layer_to_layer.ron",
        yarns: 10,
        stacked: 2 * 3 + 2 * 1,
        tallest: 5,
        radius: 0.1095,
        rule: interlock_rule(),
        gold: [
            ("thickness", 1.1009903999898678),
            ("total contact force", 0.24686073139393436),
            ("deepest penetration", 0.007513889542067947),
        ],
    });
}

/// Orthogonal interlock, 3 weft layers, 2 × 4 columns: 6 wefts, 4 stuffers and 2 binders (36
/// crossings), C(3,2) stacked pairs per weft column, 1 per stuffer column; the tallest crossing
/// holds 3 wefts and 2 stuffers.
#[test]
fn orthogonal_interlock_from_its_pattern() {
    check(&Case {
        scenario: "scenarios/weaves/orthogonal.ron",
        yarns: 12,
        stacked: 2 * 3 + 2 * 1,
        tallest: 5,
        radius: 0.1095,
        rule: interlock_rule(),
        // At rest since the settling's retry (its first settling increment did not converge
        // from a drag of 5.3 % of the reactions, which held it 16 % thinner: 1.282 mm).
        gold: [
            ("thickness", 1.531938622735364),
            ("total contact force", 0.15798818357081906),
            ("deepest penetration", 0.005888202171305888),
        ],
    });
}

/// The plain weave typed as a weave matrix runs exactly as `PlainWeave`: the 4 × 4 plain weave
/// scenario with its topology line replaced by `Weave2D(pattern: ["10", "01"], repeats: (2, 2),
/// …)` ends in the same state, digit for digit.
#[test]
fn plain_weave_as_a_matrix_runs_as_plain_weave() {
    let rel = "scenarios/paper/plain_weave_initial.ron";
    let plain = run(rel);
    let matrix = run_modified(
        rel,
        &[(
            "PlainWeave(warp: 4, weft: 4, spacing: 2.0,",
            r#"Weave2D(pattern: ["10", "01"], repeats: (2, 2), spacing: 2.0,"#,
        )],
        "as_matrix",
    );
    assert_eq!(plain.q.len(), matrix.q.len());
    assert!(plain.q == matrix.q, "the two runs differ");
    assert_eq!(plain.records.len(), matrix.records.len());
}

/// A yarn that never interlaces is refused where it is written: the file, the line of the
/// topology, the row (`pattern[1]`) or the column named.
#[test]
fn a_floating_yarn_is_refused_naming_its_row_or_column() {
    let base = std::fs::read_to_string(path("scenarios/weaves/twill_2_1.ron")).unwrap();
    let line = base
        .lines()
        .position(|l| l.contains("topology: Weave2D"))
        .unwrap()
        + 1;
    let dir = out_dir("weave_family_floating_yarn");
    std::fs::create_dir_all(&dir).unwrap();
    for (bad, needles) in [
        (
            r#"["110", "111", "101"]"#,
            &["`pattern[1]`", "warp 1 passes over every weft"][..],
        ),
        (
            r#"["110", "010", "100"]"#,
            &["weft 2 (character 2 of every row) passes over every warp"][..],
        ),
        (
            r#"["110", "01", "101"]"#,
            &["`pattern[1]`", "rectangular"][..],
        ),
        (
            r#"["110", "0-1", "101"]"#,
            &["`pattern[1]`", "character 1 is '-'"][..],
        ),
    ] {
        let f = dir.join("bad.ron");
        std::fs::write(&f, base.replacen(r#"["110", "011", "101"]"#, bad, 1)).unwrap();
        let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(&format!("bad.ron:{line}:")), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n:?} not in {err}");
        }
    }
}

/// A weave too large for the machine is refused from its parameters alone, at once: the size
/// estimate of each topology allocates nothing (no matrix of every crossing, no list of yarns).
#[test]
fn huge_weaves_are_refused_before_anything_is_allocated() {
    let dir = out_dir("weave_family_huge");
    std::fs::create_dir_all(&dir).unwrap();
    for (base, from, to) in [
        (
            "scenarios/weaves/twill_2_2.ron",
            "spacing: 2.0,",
            "repeats: (1000000000, 1000000000), spacing: 2.0,",
        ),
        (
            "scenarios/weaves/braid_2_2.ron",
            "spacing: 2.0,",
            "repeats: 1000000000000, spacing: 2.0,",
        ),
        (
            "scenarios/weaves/orthogonal.ron",
            "Orthogonal(layers: 3)",
            "Orthogonal(layers: 1000000000000)",
        ),
    ] {
        let text = std::fs::read_to_string(path(base)).unwrap();
        assert!(text.contains(from), "{base}");
        let f = dir.join("huge.ron");
        std::fs::write(&f, text.replacen(from, to, 1)).unwrap();
        let t0 = std::time::Instant::now();
        let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
        assert_eq!(code, 1, "{base}: {err}");
        assert!(err.contains("too large for this machine"), "{base}: {err}");
        assert!(t0.elapsed().as_secs() < 10, "{base}: {:?}", t0.elapsed());
    }
}

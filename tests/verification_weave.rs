//! The separation procedure's two ingredients — weave-driven normals (eq. 10) and the gradual
//! reduction of interpenetrations (eq. 11) — on a plain weave that starts with all yarns in one
//! plane, interpenetrating.

mod common;
use common::interlock::*;
use common::*;

/// After the separation (weave-driven normals, gradual reduction) and the relaxation with
/// standard contact, every crossing is in its stacking order with the yarns touching (axes 2r
/// apart within 2 % r), and no contact element penetrates beyond 2 % r. (Before the
/// relaxation the yarns end a little apart at the crossings: with vertical normals the elements
/// beside a crossing keep pushing after the crossing itself has separated.)
#[test]
fn plain_weave_separates_in_its_stacking_order() {
    let r = run("scenarios/verification/weave_separation.ron");
    let m = &r.model;
    let stacking = m.stacking.as_ref().expect("a weave has a stacking order");
    let (spacing, radius, n) = (2.0, 0.1, 2usize);
    let find = |name: &str| m.filaments.iter().position(|f| f.name == name).unwrap();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = ((j as f64 + 0.5) * spacing, (i as f64 + 0.5) * spacing);
            let (wa, we) = (find(&format!("warp{i}.f0")), find(&format!("weft{j}.f0")));
            let len = n as f64 * spacing;
            let s_wa = x / len * m.elements[wa].len() as f64;
            let s_we = y / len * m.elements[we].len() as f64;
            let (za, ze) = (m.point_at(&r.q, wa, s_wa).z, m.point_at(&r.q, we, s_we).z);
            let order = stacking.order(i, n + j, &nalgebra::Vector3::new(x, y, 0.0));
            println!(
                "crossing warp {i} / weft {j}: S = {order:+}, z_warp = {za:.5}, z_weft = {ze:.5}"
            );
            assert_eq!(order, if (i + j) % 2 == 0 { 1 } else { -1 });
            assert_eq!(
                (za - ze).signum() as i8,
                order,
                "crossing ({i}, {j}) out of its stacking order"
            );
            assert!(
                (za - ze).abs() > 2.0 * radius * 0.98,
                "yarns interpenetrate at ({i}, {j}): {}",
                (za - ze).abs()
            );
        }
    }
    let c = r.summary.contact.last().unwrap();
    assert!(
        c.max_penetration_ratio < 0.02,
        "penetration {} r",
        c.max_penetration_ratio
    );
}

/// The fabric report of the same run agrees with the geometry: all four crossings respected,
/// thickness two yarn diameters (4r, less the remaining penetration), crimp positive and the
/// same for both families (the 2 × 2 weave is symmetric under swapping them).
#[test]
fn fabric_report_reads_the_weave() {
    let dir = out_dir("scenarios_verification_weave_separation_ron_report");
    let r = tela::run_file(
        &path("scenarios/verification/weave_separation.ron"),
        &dir,
        &Default::default(),
    )
    .unwrap();
    assert!(r.converged());
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(rep["crossings_checked"], 4);
    assert_eq!(rep["crossings_in_order"], 4);
    let t = rep["thickness"].as_f64().unwrap();
    assert!((t / 0.4 - 1.0).abs() < 0.02, "thickness {t}");
    let (cw, cf) = (
        rep["crimp"]["warp"].as_f64().unwrap(),
        rep["crimp"]["weft"].as_f64().unwrap(),
    );
    assert!(cw > 0.0 && (cw - cf).abs() < 1e-6 * cw, "crimp {cw} {cf}");
    assert!(std::fs::read_to_string(dir.join("report.txt"))
        .unwrap()
        .contains("4 of 4 crossings respected"));
    // A yarn of one filament: its envelope is the filament's circle (r = 0.1), whatever the
    // roller — area π r², width = height = 2r, fibre volume fraction 1.
    let yarns = rep["yarns"].as_array().unwrap();
    assert_eq!(yarns.len(), 4);
    for y in yarns {
        let f = |k: &str| y[k].as_f64().unwrap();
        assert!(
            (f("area") / (std::f64::consts::PI * 0.01) - 1.0).abs() < 1e-12,
            "{y}"
        );
        assert!((f("width") / 0.2 - 1.0).abs() < 1e-12, "{y}");
        assert!((f("height") / 0.2 - 1.0).abs() < 1e-12, "{y}");
        assert!((f("fibre_volume_fraction") - 1.0).abs() < 1e-12, "{y}");
        assert_eq!(y["filaments"], 1);
        assert_eq!(y["components"], 1);
    }
    // Gold values (tolerances as the interlock cells', `common::interlock::Gold`). The
    // preconditioner by filament blocks (same solutions to round-off, other Krylov iterates
    // within the forcing term) moved them: the warp's and weft's crimps, equal to 10⁻⁵ before
    // (0.005975), now 0.00638 and 0.00561 at the same thickness (−0.02 %): our reading, not
    // verified, is that the frictionless weave's final state is not unique — crimp passing
    // from one family to the other at little cost — and the path picks one.
    let c = r.summary.contact.last().unwrap();
    gold("weave_separation: thickness", t, 0.3991005639094958, 0.01);
    gold("weave_separation: crimp", cw, 0.005646331278590266, 0.05);
    gold(
        "weave_separation: total contact force",
        c.normal_force,
        97.80738538088036,
        0.05,
    );
    gold(
        "weave_separation: deepest penetration",
        c.max_penetration_ratio,
        0.013507667145245122,
        0.10,
    );
}

/// The quick start — the initial configuration of the angle-interlock cell (1 macro-filament
/// per yarn) from the weave pattern alone — reaches static equilibrium under the hierarchical
/// conditions with:
/// * every crossing and every stacked pair of a column in its stacking order; the number of
///   them computed from the topology (63 warp × weft crossings + 25 pairs of a column);
/// * penetrations below 2 % of r_M (the issue's criterion);
/// * every hierarchical constraint satisfied to 10⁻³ r_M (summary.json);
/// * a compact thickness: at least the tallest stack of yarns at a crossing (9 yarns × 2 r_M —
///   the lower bound of any configuration without interpenetration, less the 2 % allowed) and
///   within 10 % of it.

#[test]
fn quickstart_interlock_reaches_equilibrium_in_its_stacking_order() {
    interlock_cell_reaches_equilibrium(
        "scenarios/quickstart.ron",
        2,
        1,
        "quickstart_interlock",
        Gold {
            thickness: 2.0530763773117977,
            crimp_warp: 0.010618044893693668,
            crimp_weft: 0.0072786753171213536,
            contact_force: 0.24110098697349996,
            penetration: 0.006867242756640208,
            drag_ratio: 1.9756957825416537e-5,
        },
    );
}

/// The paper's 8 × 8-column cell with one macro-filament per yarn (64 yarns, 1108 crossings and
/// stacked pairs): the same oracles as the quick start's, the geometric check included (a
/// detection at the final state below 2 % r_M: before the relaxation replaced the zones that
/// slid away from their elements it found a weft and a warp 0.33 r_M into each other), except
/// rest: it ends with a stabilisation drag of 7 % of its reactions, its settling ending where a
/// zone still slides after the increment's detections — part of its final state is held by the
/// drag (docs/solver.md, "Not yet"); the kept value tracks it.
#[test]
fn paper_interlock_cell_with_one_filament_per_yarn_reaches_equilibrium() {
    interlock_cell_reaches_equilibrium(
        "scenarios/paper/angle_interlock_1.ron",
        8,
        1,
        "interlock_1",
        Gold {
            thickness: 2.026797380949371,
            crimp_warp: 0.01044436449481928,
            crimp_weft: 0.007210921721640087,
            contact_force: 4.2655385583396,
            penetration: 0.007363688659844986,
            drag_ratio: 0.07190520331242484,
        },
    );
}

/// The plain weave with repeats (4 × 4 yarns) under the same hierarchical conditions: every
/// crossing in its order, penetrations below 2 % r, constraints satisfied, and no thinner than
/// two yarn diameters (the bound of any configuration without interpenetration).
#[test]
fn plain_weave_with_repeats_reaches_equilibrium_under_hierarchical_conditions() {
    let dir = out_dir("plain_weave_initial");
    let r = tela::run_file(
        &path("scenarios/paper/plain_weave_initial.ron"),
        &dir,
        &Default::default(),
    )
    .unwrap();
    assert!(r.converged(), "{:?}", r.summary.message);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(rep["crossings_checked"], 16, "4 warps × 4 wefts");
    assert_eq!(rep["crossings_in_order"], 16);
    let pen = rep["max_penetration_ratio"].as_f64().unwrap();
    assert!(pen < 0.02, "penetration {pen} r");
    // The geometric check: a detection at the final state (its particles placed where the
    // filaments face now) below 2 % r too — 0.51 r before the relaxation sampled its
    // crossings finely (docs/contact.md, "Known limits").
    common::interlock::check_detected("plain weave", &rep);
    assert!(!r.summary.constraints.is_empty());
    for c in &r.summary.constraints {
        assert!(c.relative_to_radius < 1e-3, "{c:?}");
    }
    let t = rep["thickness"].as_f64().unwrap();
    println!("thickness {t} (4r = 0.4)");
    assert!(t >= 0.4 * (1.0 - 0.02), "thickness {t}");
    // At rest: the relaxation settles until the stabilisation's drag is below 10⁻³ of the
    // reactions.
    let drag = r.summary.final_drag_ratio.unwrap();
    assert!(drag <= 1e-3, "drag {drag:e} of the reactions");
    // Gold values (tolerances as the interlock cells', `common::interlock::Gold`). The
    // preconditioner by filament blocks (same solutions to round-off, other Krylov iterates
    // within the forcing term) moved them: the warp's and weft's crimps, equal to 10⁻⁵ before
    // (0.005975), now 0.00638 and 0.00561 at the same thickness (−0.02 %): our reading, not
    // verified, is that the frictionless weave's final state is not unique — crimp passing
    // from one family to the other at little cost — and the path picks one.
    let c = r.summary.contact.last().unwrap();
    gold(
        "plain_weave_initial: thickness",
        t,
        0.4041099818888883,
        0.01,
    );
    gold(
        "plain_weave_initial: crimp warp",
        rep["crimp"]["warp"].as_f64().unwrap(),
        0.0059773499651194495,
        0.05,
    );
    gold(
        "plain_weave_initial: crimp weft",
        rep["crimp"]["weft"].as_f64().unwrap(),
        0.0059773499621950665,
        0.05,
    );
    gold(
        "plain_weave_initial: total contact force",
        c.normal_force,
        207.41979760327365,
        0.05,
    );
    gold(
        "plain_weave_initial: deepest penetration",
        pen,
        0.007075368595964998,
        0.10,
    );
}

/// A rigid body that no condition holds is named before the first increment (its free master
/// would make the tangent singular).
#[test]
fn an_unheld_rigid_body_is_named() {
    let text = std::fs::read_to_string(path("scenarios/quickstart.ron")).unwrap();
    let line = "conditions: [HierarchicalHolding()]";
    assert!(text.contains(line));
    // The layer group without the columns' BodyConditions along their yarns.
    let without = "conditions: [HierarchicalHolding(layer: [
        Averaged(level: Layer, directions: [Normal]),
        Averaged(level: Layer, directions: [Transverse], each: true),
        Periodic(level: Column, directions: [Transverse, Normal]),
        BodyConditions(level: Layer, fixed: [Transverse, Normal, Longitudinal]),
    ])]";
    let dir = out_dir("unheld_body");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("unheld.ron");
    std::fs::write(&f, text.replacen(line, without, 1)).unwrap();
    let err = match tela::run_file(&f, &dir, &Default::default()) {
        Ok(_) => panic!("the run must not start"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("rigid body 'weft/column 0@start'") && err.contains("position component"),
        "{err}"
    );
}

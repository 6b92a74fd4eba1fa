//! The interlock cells' oracles, shared by the weave tests and the 7-macro-filament cell's own
//! test binary (which runs alone: it takes minutes on the two cores).

use super::*;

/// What a crossing of the interlock cell holds: the yarns of weft column i and of warp column j
/// that meet above the point (x_i, y_j), counted from the topology's yarn list.
pub fn tallest_stack(a: &tela_plugins::topology::AngleInterlock) -> usize {
    use tela_plugins::topology::angle_interlock::Yarn;
    let yarns = a.yarns();
    let mut best = 0;
    for i in 0..a.weft_columns {
        for j in 0..a.warp_columns {
            let n = yarns
                .iter()
                .filter(|y| match y {
                    Yarn::Weft { column, .. } => *column == i,
                    Yarn::Warp { column, .. } => *column == j,
                })
                .count();
            best = best.max(n);
        }
    }
    best
}

/// The key figures of an interlock cell's final state, kept as gold values.
///
/// Tolerances, relative: thickness 1 %, crimp per family 5 %, total contact force 5 %, deepest
/// penetration 10 %. The runs are bit-identical for any number of threads on one machine; on
/// another (other CPU, compiler, SIMD path of the factorisation) round-off differs, and a
/// path through hundreds of contact-status changes amplifies it — more in the small differences
/// (crimp ~1 %, a penetration that is the penalty's residual) than in the thickness. The
/// windows are a tenth of the acceptance windows above or less: a change of the method shows.
pub struct Gold {
    pub thickness: f64,
    pub crimp_warp: f64,
    pub crimp_weft: f64,
    pub contact_force: f64,
    pub penetration: f64,
    /// The final state's stabilisation drag relative to the reactions (summary.json's
    /// `final_drag_ratio`), kept like the others: below 10⁻³ the relaxation ended at rest.
    pub drag_ratio: f64,
}

/// The deepest penetration a contact detection at the final state finds (report.json's
/// `max_penetration_detected`: the geometry's own check of the elements' figure, its particles
/// placed afresh where the filaments face now) below 2 % r.
pub fn check_detected(tag: &str, report: &serde_json::Value) {
    let detected = report["max_penetration_detected"].as_f64().unwrap();
    println!("{tag}: deepest penetration detected at the final state {detected} r");
    assert!(detected < 0.02, "{tag}: penetration detected {detected} r");
}

/// A 2 × 2-column angle-interlock cell run to the end of its relaxation: the counts of yarns and
/// of stacked pairs from the topology, every crossing and stacked pair in its order,
/// penetrations below 2 % r_M, every hierarchical constraint satisfied, and the thickness
/// between the bounds of a stack without interpenetration: at least the tallest stack of yarns
/// each one macro-filament thick (2 r_M), at most each its hexagonal bundle unflattened; and the
/// cross-section pictures of the last step. Returns the run. (`scenario` is a path in the
/// repository, or an absolute path.)
pub fn interlock_cell_reaches_equilibrium(
    scenario: &str,
    columns: usize,
    filaments_per_yarn: usize,
    dir: &str,
    kept: Gold,
) -> tela::core::run::RunResult {
    let dir = out_dir(dir);
    let r = tela::run_file(&path(scenario), &dir, &Default::default()).unwrap();
    assert!(r.converged(), "{:?}", r.summary.message);
    assert_eq!(r.summary.final_stage.as_deref(), Some("relaxation"));
    let a = tela_plugins::topology::AngleInterlock {
        weft_columns: columns,
        warp_columns: columns,
        filaments_per_yarn,
        element_length: 0.5,
        ..Default::default()
    };
    // Per pair of columns: 5 + 4 wefts, 4 + 3 warps (the paper's 8 × 8 cell: 36 + 28 = 64).
    let half = columns / 2;
    assert_eq!(r.summary.filaments, 16 * half * filaments_per_yarn);
    use tela_plugins::topology::angle_interlock::Yarn;
    let yarns = a.yarns();
    let wefts = yarns
        .iter()
        .filter(|y| matches!(y, Yarn::Weft { .. }))
        .count();
    let warps = yarns.len() - wefts;
    assert_eq!(
        (wefts, warps),
        (9 * half, 7 * half),
        "5 + 4 wefts, 4 + 3 warps per pair of columns"
    );
    // Every warp crosses every weft once; every pair of yarns of a column is stacked.
    let column = |y: &Yarn| match *y {
        Yarn::Weft { column, .. } => (0, column),
        Yarn::Warp { column, .. } => (1, column),
    };
    let pairs_in_columns = (0..yarns.len())
        .flat_map(|i| (i + 1..yarns.len()).map(move |j| (i, j)))
        .filter(|&(i, j)| column(&yarns[i]) == column(&yarns[j]))
        .count();
    // C(5,2) + C(4,2) stacked pairs per pair of weft columns, C(4,2) + C(3,2) per pair of warp
    // columns.
    assert_eq!(pairs_in_columns, half * (10 + 6 + 6 + 3));
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        rep["crossings_checked"].as_u64().unwrap() as usize,
        wefts * warps + pairs_in_columns
    );
    assert_eq!(rep["crossings_in_order"], rep["crossings_checked"]);
    let pen = rep["max_penetration_ratio"].as_f64().unwrap();
    assert!(pen < 0.02, "penetration {pen} r");
    for c in &r.summary.constraints {
        assert!(c.relative_to_radius < 1e-3, "{c:?}");
    }
    assert!(!r.summary.constraints.is_empty());
    let drag = r.summary.final_drag_ratio.unwrap();
    println!("final drag {drag:.3e} of the reactions");
    if kept.drag_ratio <= 1e-3 {
        assert!(drag <= 1e-3, "the relaxation ended at rest: drag {drag:e}");
    }
    let rm = 0.1095;
    assert_eq!(tallest_stack(&a), 9);
    let lower = tallest_stack(&a) as f64 * 2.0 * rm;
    // The unflattened hexagonal bundle of 7 is 2r + 2√3 r tall (1: 2r).
    let bundle = if filaments_per_yarn == 1 {
        2.0 * rm
    } else {
        (2.0 + 2.0 * 3f64.sqrt()) * rm
    };
    let upper = tallest_stack(&a) as f64 * bundle;
    let t = rep["thickness"].as_f64().unwrap();
    println!("thickness {t}: bounds [{lower}, {upper}]");
    // Every yarn's mid-length envelope (roller 15 r_M) holds all its filaments in one contour
    // whose area is at least theirs (less their overlaps: penetrations below 2 % r_M), and
    // its fibre volume fraction is their area over the contour's.
    let fibre = filaments_per_yarn as f64 * std::f64::consts::PI * rm * rm;
    for y in rep["yarns"].as_array().unwrap() {
        assert_eq!(
            y["filaments"].as_u64().unwrap() as usize,
            filaments_per_yarn,
            "{y}"
        );
        assert_eq!(y["components"], 1, "{y}");
        let (area, vf) = (
            y["area"].as_f64().unwrap(),
            y["fibre_volume_fraction"].as_f64().unwrap(),
        );
        assert!((vf * area / fibre - 1.0).abs() < 1e-12, "{y}");
        assert!(vf <= 1.02 && area >= 0.98 * fibre, "{y}");
        for k in ["width", "height"] {
            assert!(y[k].as_f64().unwrap() >= 2.0 * rm * (1.0 - 1e-9), "{y}");
        }
    }
    assert!(
        t >= lower * (1.0 - 0.02) && t <= 1.10 * upper,
        "thickness {t}, bounds [{lower}, {upper}]"
    );
    let tag = |q: &str| format!("{scenario}: {q}");
    gold(&tag("thickness"), t, kept.thickness, 0.01);
    gold(
        &tag("crimp warp"),
        rep["crimp"]["warp"].as_f64().unwrap(),
        kept.crimp_warp,
        0.05,
    );
    gold(
        &tag("crimp weft"),
        rep["crimp"]["weft"].as_f64().unwrap(),
        kept.crimp_weft,
        0.05,
    );
    gold(
        &tag("total contact force"),
        r.summary.contact.last().unwrap().normal_force,
        kept.contact_force,
        0.05,
    );
    gold(&tag("deepest penetration"), pen, kept.penetration, 0.10);
    check_detected(scenario, &rep);
    gold(&tag("final drag ratio"), drag, kept.drag_ratio, 0.5);
    // Cross-section pictures of the last step, both directions.
    let svgs: Vec<_> = std::fs::read_dir(dir.join("sections"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(svgs.iter().any(|f| f.starts_with('x')) && svgs.iter().any(|f| f.starts_with('y')));
    r
}

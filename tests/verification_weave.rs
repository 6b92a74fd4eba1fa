//! The separation procedure's two ingredients — weave-driven normals (eq. 10) and the gradual
//! reduction of interpenetrations (eq. 11) — on a plain weave that starts with all yarns in one
//! plane, interpenetrating.

mod common;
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
}

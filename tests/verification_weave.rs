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

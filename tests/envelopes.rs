//! The `YarnEnvelopes` output on a model whose envelopes are known: a 1 × 1 plain weave of
//! straight yarns of 7 macro-filaments in hexagonal bundles (its reference state). Every cut
//! of every yarn is the bundle of `topology::hex`, so every station's figures are those of the
//! envelope of those 7 circles, computed here from the offsets the topology uses; the surface
//! file holds one ring of points per station on that contour, joined by quadrilaterals.

mod common;
use common::*;
use std::f64::consts::PI;
use tela::core::output::Frame;
use tela::core::solver::StepRecord;
use tela::plugins::post::envelope::{envelope, Disc};

const SCENARIO: &str = r#"Scenario(
    title: "Envelope surfaces of straight hexagonal yarns",
    topology: PlainWeave(warp: 1, weft: 1, spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, element_length: 0.1),
    material: StVenantKirchhoff(young: 276000.0, poisson: 0.3),
    beam: EnhancedDirectorBeam(),
    load: Ramp(increments: 1),
    outputs: [YarnEnvelopes(stations: 6, points: 32)],
)"#;

#[test]
fn envelope_surfaces_of_straight_hexagonal_yarns() {
    tela_plugins::link();
    let sc = tela::core::scenario::parse(SCENARIO, std::path::Path::new("envelopes.ron")).unwrap();
    let m = sc.build().unwrap();
    let dir = out_dir("yarn_envelopes");
    std::fs::create_dir_all(&dir).unwrap();
    let record = StepRecord {
        step: 1,
        stage: 0,
        stage_name: "reference".into(),
        lambda: 1.0,
        iterations: 0,
        residual: 0.0,
        energy: 0.0,
        cutbacks: 0,
        stabilisation_force: 0.0,
        drag: 0.0,
        reference: 0.0,
        augmentation: 0,
        new_pairs: 0,
        moved_pairs: 0,
    };
    let reactions = vec![0.0; m.reference.len()];
    let frame = Frame {
        model: &m,
        record: &record,
        q: &m.reference,
        reactions: &reactions,
        contact: &[],
        penetration: None,
        last: true,
        units: &sc.units,
        tools: &[],
        stages: &[],
    };
    let mut w = sc.outputs[0].open(&dir, &m).unwrap();
    w.write(&frame).unwrap();

    // The expected section: the topology's hexagonal offsets, roller 15 r.
    let r = 0.1;
    let hex = tela_plugins::topology::hex::hexagonal(7, r);
    let discs: Vec<Disc> = hex.iter().map(|&(u, w)| Disc::new(u, w, r)).collect();
    let c = envelope(&discs, 15.0 * r).unwrap();
    assert_eq!(c.len(), 1);
    let area = c[0].area();
    let extent = |k: usize| {
        let v = hex.iter().map(|p| if k == 0 { p.0 } else { p.1 });
        v.clone().fold(f64::MIN, f64::max) - v.fold(f64::MAX, f64::min) + 2.0 * r
    };
    let (width, height) = (extent(0), extent(1));

    let csv = std::fs::read_to_string(dir.join("envelopes.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2 * 6, "{csv}");
    for row in &rows {
        let f = |i: usize| row[i].parse::<f64>().unwrap();
        assert!((f(3) / area - 1.0).abs() < 1e-9, "{row:?}: area {area}");
        assert!((f(4) / width - 1.0).abs() < 1e-9, "{row:?}: width {width}");
        assert!(
            (f(5) / height - 1.0).abs() < 1e-9,
            "{row:?}: height {height}"
        );
        assert!((f(6) - 7.0 * PI * r * r / area).abs() < 1e-9, "{row:?}");
        assert_eq!((row[7], row[8], row[9]), ("7", "1", "0"), "{row:?}");
    }

    // The surface: 2 yarns × 6 rings × 32 points; 5 × 32 quadrilaterals and 2 caps per yarn;
    // every point on its yarn's contour, so at least r from every filament axis of the yarn and
    // at most the bundle's half-extent plus r from the yarn's axis.
    let text = std::fs::read_to_string(dir.join("envelopes/envelopes_000001.vtp")).unwrap();
    assert!(std::fs::read_to_string(dir.join("envelopes.pvd"))
        .unwrap()
        .contains("envelopes/envelopes_000001.vtp"));
    let vtk = vtkio::Vtk::parse_xml(text.as_bytes()).unwrap();
    let vtkio::model::DataSet::PolyData { pieces, .. } = vtk.data else {
        panic!("poly data expected")
    };
    let vtkio::model::Piece::Inline(p) = &pieces[0] else {
        panic!("an inline piece")
    };
    assert_eq!(p.num_points(), 2 * 6 * 32);
    let polys = p.polys.as_ref().unwrap();
    assert_eq!(polys.num_cells(), 2 * (5 * 32 + 2));
    let pts: Vec<f64> = p.points.clone().cast_into().unwrap();
    let axes: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|y| {
            m.filaments
                .iter()
                .filter(|f| f.yarn == Some(y))
                .map(|f| {
                    // Straight filaments: the axis' two coordinates across the yarn.
                    let x = m.position(&m.reference, f.first_node);
                    let along_x = (m.position(&m.reference, f.first_node + 1) - x).x.abs() > 0.0;
                    if along_x {
                        (x.y, x.z)
                    } else {
                        (x.x, x.z)
                    }
                })
                .collect()
        })
        .collect();
    let centre = |y: usize| {
        let a = &axes[y];
        let n = a.len() as f64;
        (
            a.iter().map(|p| p.0).sum::<f64>() / n,
            a.iter().map(|p| p.1).sum::<f64>() / n,
        )
    };
    let reach = 0.5 * width.max(height).hypot(width.min(height));
    for (k, x) in pts.chunks(3).enumerate() {
        let y = k / (6 * 32);
        let along_x = m
            .filaments
            .iter()
            .find(|f| f.yarn == Some(y))
            .map(|f| {
                (m.position(&m.reference, f.first_node + 1)
                    - m.position(&m.reference, f.first_node))
                .x
                .abs()
                    > 0.0
            })
            .unwrap();
        let q = if along_x { (x[1], x[2]) } else { (x[0], x[2]) };
        let nearest = axes[y]
            .iter()
            .map(|a| (a.0 - q.0).hypot(a.1 - q.1))
            .fold(f64::MAX, f64::min);
        assert!(
            nearest >= r * (1.0 - 1e-9),
            "point {k} inside a filament: {nearest}"
        );
        let c = centre(y);
        assert!(
            (c.0 - q.0).hypot(c.1 - q.1) <= reach * (1.0 + 1e-9),
            "point {k} too far out"
        );
    }
}

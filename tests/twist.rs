//! The twist of the initial configuration (paper §4.2: "a torsion is first applied at both ends
//! of each yarn"), run with contact between the macro-filaments of each yarn only
//! (`StageContact::WithinYarns`): at the superimposed start every yarn of a column lies inside
//! the others, so contact between yarns cannot be on yet, but a yarn's own macro-filaments
//! touch in their bundle and must stay apart as the turned ends wind them round each other.

mod common;

use common::*;
use tela::core::run::RunOptions;

/// The 2 × 2 cell with 7 macro-filaments per yarn (r = 0.1095 mm, yarns 5 mm long) twisted by
/// half a turn (0.1 turn/mm) in 8 increments, stopped at the twist's end.
#[test]
fn twist_keeps_each_yarns_macro_filaments_apart_and_ignores_the_other_yarns() {
    let text = std::fs::read_to_string(path("scenarios/paper/angle_interlock_cell_7.ron"))
        .unwrap()
        .replace(
            "conditions: [HierarchicalHolding()]",
            "conditions: [HierarchicalHolding(bodies: RigidBodies(twist: (turns_per_length: 0.1, stage: \"twist\")))]",
        )
        .replace(
            "load: InitialConfiguration(",
            "load: InitialConfiguration(twist_steps: 8, ",
        );
    assert!(text.contains("twist_steps: 8") && text.contains("turns_per_length: 0.1"));
    let dir = out_dir("twist_within_yarns");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("twist.ron");
    std::fs::write(&file, text).unwrap();
    let opts = RunOptions {
        max_steps: Some(8),
        ..RunOptions::default()
    };
    let r = tela::run_file(&file, &dir.join("out"), &opts).unwrap();
    assert_eq!(r.records.len(), 8);
    assert!(r.records.iter().all(|s| s.stage_name == "twist"));
    let m = &r.model;
    let rad = m.filaments[0].section.radius;
    // Only a yarn's own macro-filaments meet: the yarns of a column, superimposed, lie inside
    // one another (their macro-filaments up to 2 r deep), so any pair between yarns would show
    // as a penetration of the order of r; the yarns' own pairs reach 0.33 r under the
    // separation's soft penalty (5·10⁻⁴ E, measured).
    let deepest = r
        .summary
        .contact
        .iter()
        .map(|c| c.max_penetration_ratio)
        .fold(0.0, f64::max);
    let touching = r.summary.contact.iter().map(|c| c.active).max().unwrap();
    assert!(touching > 0, "no contact inside the yarns");
    assert!(
        deepest < 0.5,
        "deepest penetration {deepest} r: pairs between yarns?"
    );
    // Closest approach of the macro-filaments of each yarn, node by node (the twisted bundle's
    // filaments cross a station together): without contact the turned ends draw them 0.62 r
    // into one another (measured with contact off); here they stay apart up to the soft
    // penalty's penetration.
    let x = |f: usize, k: usize| {
        let i = (m.filaments[f].first_node + k) * m.layout.per_node;
        nalgebra::Vector3::new(r.q[i], r.q[i + 1], r.q[i + 2])
    };
    let mut yarns: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (f, fil) in m.filaments.iter().enumerate() {
        yarns.entry(fil.yarn.unwrap()).or_default().push(f);
    }
    let mut overlap: f64 = 0.0;
    let mut turned: f64 = 0.0;
    for fs in yarns.values() {
        assert_eq!(fs.len(), 7);
        let n = m.filaments[fs[0]].n_nodes;
        for k in 0..n {
            for (i, &a) in fs.iter().enumerate() {
                for &b in &fs[i + 1..] {
                    overlap = overlap.max(2.0 * rad - (x(a, k) - x(b, k)).norm());
                }
            }
        }
        // The twist is there: the outer macro-filaments' offsets from the bundle's centre
        // turn between the yarn's ends.
        let centre = |k: usize| fs.iter().map(|&f| x(f, k)).sum::<nalgebra::Vector3<f64>>() / 7.0;
        for &f in fs {
            let (u, v) = (x(f, 0) - centre(0), x(f, n - 1) - centre(n - 1));
            if u.norm() > rad && v.norm() > rad {
                turned = turned.max(u.angle(&v));
            }
        }
    }
    assert!(
        overlap < 0.2 * rad,
        "macro-filaments of one yarn {:.3} r into each other",
        overlap / rad
    );
    let half_turn = std::f64::consts::PI;
    assert!(
        (turned - half_turn).abs() < 0.05 * half_turn,
        "ends turned {turned} rad apart, half a turn expected"
    );
}

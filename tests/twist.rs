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
    // as a penetration of the order of r; the yarns' own pairs reach 0.075 r under the
    // separation's soft penalty (5·10⁻⁴ E, measured; 0.33 r when the twist wound up at the
    // ends, below).
    let deepest = deepest_penetration(&r);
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
    let half_turn = std::f64::consts::PI;
    let mut yarns: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (f, fil) in m.filaments.iter().enumerate() {
        yarns.entry(fil.yarn.unwrap()).or_default().push(f);
    }
    let mut overlap: f64 = 0.0;
    let mut turned: f64 = 0.0;
    // The turn of the outer macro-filaments about the yarn's axis, accumulated node by node
    // from the start, over the turn end to end: for a uniform twist the node's share of the
    // yarn's length. Before the twist's first guess turned the sections with their ends and
    // the stabilisation was anchored at it, the stabilisation held each yarn's interior in
    // place and the turn was taken within 1.25 mm of the ends (0.38 of it by a fifth of the
    // length).
    let mut nonuniform: f64 = 0.0;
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
        let axis = (centre(n - 1) - centre(0)).normalize();
        let about = |k: usize, f: usize| {
            let u = x(f, k) - centre(k);
            u - axis * axis.dot(&u)
        };
        let signed = |a: &nalgebra::Vector3<f64>, b: &nalgebra::Vector3<f64>| {
            a.cross(b).dot(&axis).atan2(a.dot(b))
        };
        for &f in fs {
            let (u, v) = (about(0, f), about(n - 1, f));
            if u.norm() > rad && v.norm() > rad {
                turned = turned.max(u.angle(&v));
                let mut acc = vec![0.0];
                for k in 1..n {
                    acc.push(acc[k - 1] + signed(&about(k - 1, f), &about(k, f)));
                }
                for (k, a) in acc.iter().enumerate() {
                    let share = a / acc[n - 1];
                    nonuniform = nonuniform.max((share - k as f64 / (n - 1) as f64).abs());
                }
            }
        }
    }
    assert!(
        overlap < 0.2 * rad,
        "macro-filaments of one yarn {:.3} r into each other",
        overlap / rad
    );
    assert!(
        (turned - half_turn).abs() < 0.05 * half_turn,
        "ends turned {turned} rad apart, half a turn expected"
    );
    assert!(
        nonuniform < 0.03,
        "the sections' turn departs by {nonuniform:.3} of the end-to-end turn from a uniform twist"
    );
}

//! Contact across the borders of a periodic cell (`tela_core::contact::periodic`), checked by
//! translation invariance: a verified contact problem (tests/verification_contact.rs) run again
//! with one filament moved by a lattice vector of a declared periodic cell must give the same
//! contact forces, reactions, penetrations and displacements, the contact now being with the
//! moved filament's image. The filaments of the parallel case run a whole period along x, so
//! the run also checks that a filament is not put in contact with its own continuation.
mod common;
use common::*;
use tela::core::run::RunResult;

fn contact(r: &RunResult) -> &tela::core::contact::ContactReport {
    r.summary.contact.last().expect("contact figures")
}

/// Same figures within `tol` (relative to the larger).
fn same(what: &str, a: f64, b: f64, tol: f64) {
    let scale = a.abs().max(b.abs()).max(1e-300);
    assert!((a - b).abs() <= tol * scale, "{what}: {a} vs {b}");
}

/// The displacements of both runs agree (the moved filament's by its translation).
fn same_displacements(a: &RunResult, b: &RunResult) {
    let (ma, mb) = (&a.model, &b.model);
    let mut largest = 0.0f64;
    let mut diff = 0.0f64;
    for f in 0..ma.filaments.len() {
        let fl = &ma.filaments[f];
        for n in fl.first_node..fl.first_node + fl.n_nodes {
            let ua = ma.position(&a.q, n) - ma.position(&ma.reference, n);
            let ub = mb.position(&b.q, n) - mb.position(&mb.reference, n);
            largest = largest.max(ua.norm());
            diff = diff.max((ua - ub).norm());
        }
    }
    assert!(largest > 0.0);
    assert!(
        diff <= 1e-6 * largest,
        "displacements differ by {diff} (largest {largest})"
    );
}

fn compare(plain: &RunResult, periodic: &RunResult, probes: &[&str]) {
    let (c0, c1) = (contact(plain), contact(periodic));
    assert_eq!(c0.periodic, 0);
    assert!(c0.active > 0);
    assert_eq!(
        c1.periodic, c1.active,
        "every active element is with the image"
    );
    assert_eq!(c0.elements, c1.elements, "the same elements");
    assert_eq!(c0.active, c1.active);
    same("normal force", c0.normal_force, c1.normal_force, 1e-6);
    same(
        "penetration",
        c0.max_penetration_ratio,
        c1.max_penetration_ratio,
        1e-5,
    );
    for p in probes {
        same(p, last(plain, p), last(periodic, p), 1e-6);
    }
    same_displacements(plain, periodic);
}

/// The upper filament lies on the image, one period below, of the lower one.
#[test]
fn parallel_filaments_touch_across_the_border_as_inside_the_cell() {
    let s = "scenarios/verification/parallel_filaments.ron";
    let plain = run(s);
    let moved = run_modified(
        s,
        &[
            (
                "Explicit(filaments: [",
                "Explicit(periods: [(10, 0, 0), (0, 0, 5)], filaments: [",
            ),
            (
                "from: (0, 0, -0.1), to: (10, 0, -0.1)",
                "from: (0, 0, 4.9), to: (10, 0, 4.9)",
            ),
        ],
        "periodic",
    );
    compare(
        &plain,
        &moved,
        &["contact.normal_force", "lower_a.Fz", "lower_b.Fz"],
    );
}

/// The crossing of two filaments, one of them one period away: the contact force at the
/// crossing and the reactions are those inside the cell.
#[test]
fn crossing_filaments_cross_across_the_border_as_inside_the_cell() {
    let s = "scenarios/verification/crossing_filaments.ron";
    let plain = run(s);
    let moved = run_modified(
        s,
        &[
            (
                "Explicit(filaments: [",
                "Explicit(periods: [(20, 0, 0)], filaments: [",
            ),
            (
                "from: (-5, 0, 0.09999), to: (5, 0, 0.09999)",
                "from: (15, 0, 0.09999), to: (25, 0, 0.09999)",
            ),
        ],
        "periodic",
    );
    compare(
        &plain,
        &moved,
        &[
            "contact.normal_force",
            "lower_a.Fz",
            "lower_b.Fz",
            "upper_a.Fz",
            "upper_b.Fz",
        ],
    );
    // Without the images the upper filament, pushed down at its ends, meets nothing: no
    // contact, no reaction.
    let free = run_modified(
        s,
        &[
            (
                "Explicit(filaments: [",
                "Explicit(periods: [(20, 0, 0)], filaments: [",
            ),
            (
                "from: (-5, 0, 0.09999), to: (5, 0, 0.09999)",
                "from: (15, 0, 0.09999), to: (25, 0, 0.09999)",
            ),
            ("contact: (law:", "contact: (periodic: false, law:"),
        ],
        "free",
    );
    assert_eq!(contact(&free).active, 0);
    let (f0, f1) = (last(&free, "upper_a.Fz"), last(&plain, "upper_a.Fz"));
    assert!(
        f0.abs() < 1e-6 * f1.abs(),
        "reaction {f0} without contact, {f1} with"
    );
}

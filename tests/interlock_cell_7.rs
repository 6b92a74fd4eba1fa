//! The 2 × 2-column angle-interlock cell with 7 macro-filaments per yarn in hexagonal bundles
//! (16 yarns, 112 macro-filaments, 11 220 free DOFs): the reduced variant. Its own test
//! binary, so that it has the two cores to itself (it takes minutes; docs/PERFORMANCE.md).

mod common;
use common::interlock::*;
use common::*;

/// The same oracles as the one-filament cells' (88 crossings and stacked pairs in order,
/// penetrations below 2 % r_M, constraints satisfied, the thickness between the tallest stack
/// of single filaments and of unflattened bundles), and its gold values; its yarn envelopes
/// (roller 15 r_M) at every station hold the yarn's 7 filaments in one contour, with a fibre
/// volume fraction of their area over the contour's.
#[test]
fn interlock_cell_with_seven_filaments_per_yarn_reaches_equilibrium() {
    interlock_cell_reaches_equilibrium(
        "scenarios/paper/angle_interlock_cell_7.ron",
        2,
        7,
        "interlock_cell_7",
        Gold {
            thickness: 4.072672296615103,
            crimp_warp: 0.05138690059252565,
            crimp_weft: 0.040324551925894736,
            contact_force: 12.4534139963201,
            penetration: 0.0065616165142795635,
            drag_ratio: 8.829763377308435e-05,
        },
    );
    let csv =
        std::fs::read_to_string(root().join("target/test-out/interlock_cell_7/envelopes.csv"))
            .unwrap();
    let rm = 0.1095;
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 16 * 24, "16 yarns, 24 stations each");
    for row in rows {
        let f = |i: usize| row[i].parse::<f64>().unwrap();
        // Near the yarns' ends (stations 1/48 of the axis in) a filament may end short of
        // the plane; inside, every cut meets all 7.
        let (held, missing) = (f(7), f(9));
        assert_eq!(held + missing, 7.0, "{row:?}");
        assert!(missing == 0.0 || !(0.1..0.9).contains(&f(2)), "{row:?}");
        assert_eq!(row[8], "1", "{row:?}");
        let fibre = held * std::f64::consts::PI * rm * rm;
        assert!((f(6) * f(3) / fibre - 1.0).abs() < 1e-12, "{row:?}");
        assert!(
            f(6) <= 1.02 && f(4) >= 2.0 * rm && f(5) >= 2.0 * rm,
            "{row:?}"
        );
    }
}

//! The 2 × 2-column angle-interlock cell with 7 macro-filaments per yarn in hexagonal bundles
//! (16 yarns, 112 macro-filaments, 11 220 free DOFs): the issue's reduced variant. Its own test
//! binary, so that it has the two cores to itself (it takes minutes; docs/PERFORMANCE.md).
//! Its transverse compression to half its thickness runs from the finished initial
//! configuration in the same test.

mod common;
use common::interlock::*;
use common::*;

/// The same oracles as the one-filament cells' (88 crossings and stacked pairs in order,
/// penetrations below 2 % r_M, constraints satisfied, the thickness between the tallest stack
/// of single filaments and of unflattened bundles), and its gold values; its yarn envelopes
/// (roller 15 r_M) at every station hold the yarn's 7 filaments in one contour, with a fibre
/// volume fraction of their area over the contour's. Then
/// `scenarios/paper/angle_interlock_cell_7_compression.ron` from that run (below).
#[test]
fn interlock_cell_with_seven_filaments_per_yarn_reaches_equilibrium() {
    interlock_cell_reaches_equilibrium(
        "scenarios/paper/angle_interlock_cell_7.ron",
        2,
        7,
        "interlock_cell_7",
        Gold {
            thickness: 4.117386612073037,
            crimp_warp: 0.05530775369836646,
            crimp_weft: 0.040313758963532786,
            contact_force: 12.951503374659048,
            penetration: 0.017056168830694298,
            drag_ratio: 8.297601123196088e-5,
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
    compression_to_half_thickness();
    forming_by_a_punch_over_a_die();
}

/// `scenarios/paper/angle_interlock_cell_7_compression.ron` (issue 12) from the run above: the
/// planes close to half the initial thickness and the stage settles at rest (drag below 10⁻³ of
/// the reactions), where the two planes balance to 10⁻³ of their force (what the drag left at
/// rest can carry in z: 1.4·10⁻⁴ N of 0.163 N, 3.7 times the drag's 3.75·10⁻⁵ N, after the
/// initial configuration that ends at rest); at every step the thickness falls, the
/// fibre volume fraction rises, the planes' forces differ by no more than the residual and the
/// drag leave, and the penetrations stay below 2 % r_M; the pressure at rest at half thickness
/// is many times the first step's. What it does not show yet: a monotonic, stiffening
/// equilibrium curve — the steps before the settling carry the stabilisation's drag (up to 6 %
/// of the reactions), which is what holds the macro-filaments freed across at the yarns' ends
/// (docs/PERFORMANCE.md, "The 2 × 2 × 7 cell's compression").
fn compression_to_half_thickness() {
    use tela::plugins::load::transverse_compression::read_curve;
    let (_, out, r) = from_the_initial_configuration(
        "scenarios/paper/angle_interlock_cell_7_compression.ron",
        "interlock_cell_7_compression",
    );
    let curve = read_curve(&out.join("compression.csv")).unwrap();
    common::compression::check_curve(&r, &curve, 0.02, true);
    common::compression::check_half_thickness_at_rest(&r, &curve, 1e-3);
    let (first, last) = (&curve[0], curve.last().unwrap());
    assert!(
        last.pressure > 5.0 * first.pressure,
        "{} against {}",
        last.pressure,
        first.pressure
    );
    assert!(last.fibre_volume_fraction > 1.8 * first.fibre_volume_fraction);
}

/// Runs `rel`, a scenario that starts from the finished cell (`start_from:
/// ../../out/angle_interlock_cell_7`), from the test's run instead: its scenario file, its
/// output directory and its result, converged.
fn from_the_initial_configuration(
    rel: &str,
    tag: &str,
) -> (
    std::path::PathBuf,
    std::path::PathBuf,
    tela::core::run::RunResult,
) {
    run_started_from(
        rel,
        "start_from: (run: \"../../out/angle_interlock_cell_7\", scenario: \"angle_interlock_cell_7.ron\")",
        &root().join("target/test-out/interlock_cell_7"),
        &path("scenarios/paper/angle_interlock_cell_7.ron"),
        tag,
    )
}

/// `scenarios/paper/angle_interlock_cell_7_forming.ron` from the run above: the punch's two
/// noses pressed 0.25 mm into the cell over the die, under the initial configuration's own
/// holding (its multipliers restored: `conditions_restored`). The run ends in equilibrium with
/// the tools' z-forces balanced by the conditions' reactions (within 0.1 % of the punch force
/// and within √n ‖r‖), the filaments pushing the punch up, the penetrations below 2 % r_M; its
/// history and pictures are written.
fn forming_by_a_punch_over_a_die() {
    let (scenario, out, r) = from_the_initial_configuration(
        "scenarios/paper/angle_interlock_cell_7_forming.ron",
        "interlock_cell_7_forming",
    );
    assert_eq!(
        r.summary.started_from.as_ref().unwrap().conditions_restored,
        vec![0]
    );
    let (names, rows) =
        tela::plugins::load::forming::read_history_named(&out.join("forming.csv")).unwrap();
    assert_eq!(names, ["punch", "die"]);
    assert!(
        (rows.last().unwrap().tools[0].0[2] + 0.25).abs() < 1e-12,
        "punch travel"
    );
    let (punch, die) = (last(&r, "punch.Fz"), last(&r, "die.Fz"));
    // The conditions hold the layers' bodies: the die stays clear (it can only push).
    assert!(punch > 0.0 && die <= 0.0, "punch {punch}, die {die}");
    for f in ["forming.svg", "forming.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let deepest = deepest_penetration(&r);
    assert!(deepest < 0.02, "penetration {deepest} r");
    common::forming::assert_balanced(
        &r,
        punch,
        die,
        common::forming::conditions_z(&scenario, &out),
    );
}

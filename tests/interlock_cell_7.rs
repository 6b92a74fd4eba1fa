//! The 2 × 2-column angle-interlock cell with 7 macro-filaments per yarn in hexagonal bundles
//! (16 yarns, 112 macro-filaments, 11 220 free DOFs): the reduced variant. Its own test
//! binary, so that it has the two cores to itself (it takes minutes; docs/PERFORMANCE.md).

mod common;
use common::interlock::*;

/// The same oracles as the one-filament cells' (88 crossings and stacked pairs in order,
/// penetrations below 2 % r_M, constraints satisfied, the thickness between the tallest stack
/// of single filaments and of unflattened bundles), and its gold values.
#[test]
fn interlock_cell_with_seven_filaments_per_yarn_reaches_equilibrium() {
    interlock_cell_reaches_equilibrium(
        "scenarios/paper/angle_interlock_cell_7.ron",
        2,
        7,
        "interlock_cell_7",
        Gold {
            thickness: 3.670194078515741,
            crimp_warp: 0.05285587964859555,
            crimp_weft: 0.040955786539257966,
            contact_force: 17.657150570839185,
            penetration: 0.007481779382179747,
        },
    );
}

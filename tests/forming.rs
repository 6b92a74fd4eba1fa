//! Forming (issue 12, item 3): rigid tools moving along prescribed paths, and the friction
//! with tools whose parts move on their own.

mod common;
use common::*;

const FRICTION: &str = "scenarios/verification/composite_tool_friction.ron";

/// Regression (issue 12): the friction slip of a contact with a `Composite` tool saw only the
/// whole's translation, not the motion of the part in contact. The part moves along y, the
/// whole along x: a held filament is slid over, and the friction force on the tool is
/// μ f_N = 0.3 against the total motion (0.06, 0.08)/0.1 — it was (−0.3, 0), along x only.
#[test]
fn composite_tool_parts_motion_enters_the_friction_slip_when_sliding() {
    let r = run(FRICTION);
    let (fx, fy, fz) = (
        last(&r, "slider.Fx"),
        last(&r, "slider.Fy"),
        last(&r, "slider.Fz"),
    );
    println!("tool force ({fx:.6e}, {fy:.6e}, {fz:.6e})");
    // The line load q L = 1 is carried by the tool alone.
    assert!((fz - 1.0).abs() < 1e-9, "f_N = {fz}");
    let mu_fn = 0.3 * fz;
    assert!(
        (fx + 0.6 * mu_fn).abs() < 1e-4 * mu_fn && (fy + 0.8 * mu_fn).abs() < 1e-4 * mu_fn,
        "friction ({fx}, {fy}) is not μ f_N = {mu_fn} against the motion (0.6, 0.8)"
    );
    // What the holds take: the friction force, along x at the start.
    assert!((last(&r, "hold.Fx") - fx).abs() < 1e-6 * mu_fn);
}

/// The same tool carrying a free filament (no holds in x and y; a motion of 10 elastic slips):
/// the filament follows the whole's and the part's motions exactly — no slip beyond the
/// elastic one, no friction force. It was carried along x only.
#[test]
fn composite_tool_carries_a_free_filament_without_slip_when_sticking() {
    let r = run_modified(
        FRICTION,
        &[
            (
                "        Displacement(name: \"hold\", node: (filament: \"fibre\", at: Start), x: 0, y: 0),\n",
                "",
            ),
            (
                "        Displacement(node: (filament: \"fibre\", at: End), y: 0),\n",
                "",
            ),
            ("        Reaction(condition: \"hold\"),\n", ""),
            ("(0, 0.08, 0)", "(0, 0.0008, 0)"),
            ("(0.06, 0, 0)", "(0.0006, 0, 0)"),
            ("name: \"drag\", increments: 4", "name: \"drag\", increments: 20"),
        ],
        "stick",
    );
    let (ux, uy) = (last(&r, "mid.ux"), last(&r, "mid.uy"));
    let slip_length = 1e-3 * 0.1;
    println!("filament moved ({ux:.9e}, {uy:.9e})");
    assert!(
        (ux - 0.0006).abs() < 1e-3 * slip_length && (uy - 0.0008).abs() < 1e-3 * slip_length,
        "the filament slipped: ({ux}, {uy}) for the tool's (0.0006, 0.0008)"
    );
    let ft = last(&r, "slider.Fx").hypot(last(&r, "slider.Fy"));
    assert!(
        ft < 1e-6 * 0.3 * last(&r, "slider.Fz"),
        "friction force {ft}"
    );
}

//! Forming (issue 12, item 3): rigid tools moving along prescribed paths, and the friction
//! with tools whose parts move on their own.

mod common;
use common::forming::{assert_balanced, conditions_z};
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

/// The finished quick start the formings start from: one run for the whole binary.
fn shared_quickstart() -> &'static std::path::Path {
    use tela::core::run::RunOptions;
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = out_dir("forming_shared_quickstart");
        let qs = root().join("scenarios/quickstart.ron");
        let first = tela::run_file(&qs, &dir, &RunOptions::default()).unwrap();
        assert!(first.converged());
        dir
    })
}

/// Runs a forming scenario of the repository from the shared quick start: its scenario file
/// (rewritten to start there), its output directory and its result.
fn formed(
    rel: &str,
    tag: &str,
) -> (
    std::path::PathBuf,
    std::path::PathBuf,
    tela::core::run::RunResult,
) {
    run_started_from(
        rel,
        "start_from: (run: \"../out/quickstart\", scenario: \"quickstart.ron\")",
        shared_quickstart(),
        &root().join("scenarios/quickstart.ron"),
        tag,
    )
}

/// The forming of the quick start's cell (`scenarios/quickstart_forming.ron`, from a fresh
/// quick-start run) ends in equilibrium, the tools' forces balanced by the conditions'
/// ([`conditions_z`]): |Σ_tools F_z − Σ f_ext,z| within 0.1 % of the punch force (10⁻⁶ of it
/// today) and within √n ‖r‖.
#[test]
fn forming_of_the_quick_start_ends_with_the_tools_balanced_by_the_conditions() {
    let (path, out, r) = formed("scenarios/quickstart_forming.ron", "forming_quickstart");
    // The tools: the probes' forces are the history's.
    let (names, rows) =
        tela::plugins::load::forming::read_history_named(&out.join("forming.csv")).unwrap();
    assert_eq!(names, ["punch", "die"]);
    let row = rows.last().unwrap();
    assert!((row.tools[0].0[2] + 0.35).abs() < 1e-12, "punch travel");
    let (punch, die) = (last(&r, "punch.Fz"), last(&r, "die.Fz"));
    assert!((row.tools[0].1[2] - punch).abs() <= 1e-9 * punch.abs());
    assert!((row.tools[1].1[2] - die).abs() <= 1e-9 * punch.abs());
    assert!(punch > 0.0, "the filaments push the punch up: {punch}");
    for f in ["forming.svg", "forming.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // Its cross-sections at the end, with the tools' traces (`picture::TOOL`, #707070), and
    // `tela post` draws the curves again.
    let last_step = r.records.len();
    let svg =
        std::fs::read_to_string(out.join(format!("sections/y0.250_{last_step:06}.svg"))).unwrap();
    let traces = svg.matches("stroke=\"#707070\"").count();
    assert!(traces > 10, "the tools are drawn: {traces} segments");
    for c in ["y0.250", "x0.500"] {
        assert!(out
            .join(format!("sections/{c}_{last_step:06}.png"))
            .is_file());
    }
    let (code, stdout, err) = tela(&["post", out.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("forming.svg") && out.join("post/forming.png").is_file());
    let svg = std::fs::read_to_string(out.join("post/forming.svg")).unwrap();
    assert!(svg.contains("punch: z-force") && svg.contains("die: z-force"));
    assert_balanced(&r, punch, die, conditions_z(&path, &out));
}

/// Issue 12, item 3: tools of finite faces and parts of cylinders
/// (`scenarios/quickstart_forming_profile.ron`: a punch of a flat face between two
/// quarter-cylinder fillets, over a strip die whose edges lie inside the cell). The forming
/// ends in equilibrium with the tools' forces balanced by the conditions', and the tools are
/// drawn in the cross-sections (only their surfaces: `post::picture`'s tests).
#[test]
fn forming_by_a_filleted_punch_over_a_strip_die_ends_balanced() {
    let (path, out, r) = formed(
        "scenarios/quickstart_forming_profile.ron",
        "forming_profile",
    );
    let (punch, die) = (last(&r, "punch.Fz"), last(&r, "die.Fz"));
    assert!(punch > 0.0 && die < 0.0, "punch {punch}, die {die}");
    assert_balanced(&r, punch, die, conditions_z(&path, &out));
    let last_step = r.records.len();
    let svg =
        std::fs::read_to_string(out.join(format!("sections/y0.250_{last_step:06}.svg"))).unwrap();
    assert!(svg.matches("stroke=\"#707070\"").count() > 10);
}

//! Bad input (issue 14): each case must end in a clear error naming the file, the line and the
//! field (or the condition), with the documented exit code, from `tela check` and `tela run`
//! alike, and leave every file of an earlier run in the output directory as it was. The whole
//! corpus runs in seconds: nothing here allocates the model it refuses.

mod common;
use common::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Exit codes (README, "Exit codes").
const INPUT: i32 = 1;
const SOLVER: i32 = 3;

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let t = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &t);
        } else {
            std::fs::copy(&p, &t).unwrap();
        }
    }
}

/// A finished run of the tip-force cantilever (made once per test binary), the earlier run that
/// every refused input must leave untouched.
fn earlier_run() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = out_dir("bad_input_earlier_run");
        let (code, _, err) = tela(&[
            "run",
            "scenarios/verification/macro_filament_tip_force.ron",
            "-o",
            d.to_str().unwrap(),
            "-q",
        ]);
        assert_eq!(code, 0, "{err}");
        d
    })
}

/// Writes `base` with the substitutions into a case directory; returns the scenario's path and
/// an output directory holding a copy of the earlier run.
fn case(tag: &str, base: &str, subs: &[(&str, &str)]) -> (PathBuf, PathBuf) {
    let mut text = std::fs::read_to_string(path(base)).unwrap();
    for (a, b) in subs {
        assert!(text.contains(a), "{base} no longer contains {a:?}");
        text = text.replacen(a, b, 1);
    }
    let dir = out_dir(&format!("bad_input_{tag}"));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.ron");
    std::fs::write(&f, text).unwrap();
    let out = dir.join("out");
    copy_dir(earlier_run(), &out);
    (f, out)
}

/// `tela check` and `tela run` on the case both fail with `code` and every needle, without a
/// panic, and the earlier run's files are unchanged.
fn refused(tag: &str, base: &str, subs: &[(&str, &str)], code: i32, needles: &[&str]) {
    let (f, out) = case(tag, base, subs);
    let before = snapshot(&out);
    for cmd in ["check", "run"] {
        let mut args = vec![cmd, f.to_str().unwrap()];
        if cmd == "run" {
            args.extend(["-o", out.to_str().unwrap(), "-q"]);
        }
        let (c, _, err) = tela(&args);
        assert!(
            !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
            "{tag} ({cmd}): {err}"
        );
        assert_eq!(c, code, "{tag} ({cmd}): exit code {c}: {err}");
        for n in needles {
            assert!(err.contains(n), "{tag} ({cmd}): {n:?} not in {err:?}");
        }
    }
    assert!(
        snapshot(&out) == before,
        "{tag}: the earlier run's files changed"
    );
}

/// `bad.ron:N:` for the line of `base` holding `needle` (where the plugin an error names is
/// written; substitutions in the tests keep line numbers).
fn at_line(base: &str, needle: &str) -> String {
    let text = std::fs::read_to_string(path(base)).unwrap();
    let n = text
        .lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("{base} has no line with {needle:?}"));
    format!("bad.ron:{}:", n + 1)
}

const TIP: &str = "scenarios/verification/macro_filament_tip_force.ron";
const QUICK: &str = "scenarios/quickstart.ron";
const PLANE: &str = "scenarios/verification/contact_plane.ron";

// ---- 1. sizes ----------------------------------------------------------------------------

#[test]
fn sizes_beyond_the_machine_are_refused_with_the_estimate() {
    let cols = (
        "weft_columns: 2, warp_columns: 2",
        "weft_columns: 1000, warp_columns: 1000",
    );
    let cases: &[(&str, &str, (&str, &str))] = &[
        ("columns", QUICK, cols),
        ("elements", TIP, ("elements: 40", "elements: 1000000000")),
        (
            "filaments_per_yarn",
            QUICK,
            ("filaments_per_yarn: 1", "filaments_per_yarn: 1000000"),
        ),
        (
            "element_length",
            QUICK,
            ("element_length: 0.5", "element_length: 1e-7"),
        ),
        (
            "contact_spacing",
            QUICK,
            (
                "gap: Gradual(max_reduction: 0.05),",
                "gap: Gradual(max_reduction: 0.05), spacing: 1e-9,",
            ),
        ),
    ];
    for (tag, base, sub) in cases {
        let t0 = std::time::Instant::now();
        let line = at_line(base, "topology:");
        refused(
            &format!("size_{tag}"),
            base,
            &[*sub],
            INPUT,
            &[
                &line,
                "topology (",
                "too large for this machine",
                "DOFs",
                "installed",
            ],
        );
        assert!(t0.elapsed().as_secs() < 10, "{tag}: {:?}", t0.elapsed());
    }
}

#[test]
fn check_prints_the_size_estimate() {
    let (code, out, err) = tela(&["check", QUICK]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("size: 16 filaments, 220 nodes, 1 980 DOFs") && out.contains("at least"),
        "{out}"
    );
}

#[test]
fn reading_a_scenario_is_bounded() {
    let (code, _, err) = tela(&["check", "/dev/zero"]);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("/dev/zero") && err.contains("larger than"),
        "{err}"
    );
}

// ---- 2. non-finite parameters --------------------------------------------------------------

#[test]
fn non_finite_numbers_are_named_where_they_are_written() {
    let helix = |h: &str| {
        format!("(name: \"macro_filament\", helix: (centre: (0, 0, 0), axis: {h}), elements: 40")
    };
    let straight = "(name: \"macro_filament\", from: (0, 0, 0), to: (10, 0, 0), elements: 40";
    let cases: Vec<(&str, String, String, Vec<&str>)> = vec![
        (
            "to_inf",
            "to: (10, 0, 0)".into(),
            "to: (inf, 0, 0)".into(),
            vec!["bad.ron:12:", "filaments[0].to[0]", "finite", "inf"],
        ),
        (
            "to_nan",
            "to: (10, 0, 0)".into(),
            "to: (NaN, 0, 0)".into(),
            vec!["bad.ron:12:", "filaments[0].to[0]", "finite", "NaN"],
        ),
        (
            "to_overflow",
            "to: (10, 0, 0)".into(),
            "to: (1e999, 0, 0)".into(),
            vec!["bad.ron:12:", "filaments[0].to[0]", "finite"],
        ),
        (
            "helix_angle_inf",
            straight.into(),
            helix("(0, 0, 1), radius: 1, start: (1, 0, 0), angle: inf"),
            vec!["bad.ron:12:", "filaments[0].helix.angle", "finite"],
        ),
        (
            "helix_pitch_nan",
            straight.into(),
            helix("(0, 0, 1), radius: 1, start: (1, 0, 0), angle: 3, pitch: NaN"),
            vec!["bad.ron:12:", "filaments[0].helix.pitch", "finite"],
        ),
        (
            "helix_axis_zero",
            straight.into(),
            helix("(0, 0, 0), radius: 1, start: (1, 0, 0), angle: 3"),
            vec!["bad.ron:12:", "helix.axis", "non-zero"],
        ),
        (
            "d1_zero",
            "bundle: 1920)".into(),
            "bundle: 1920, d1: (0, 0, 0))".into(),
            vec!["bad.ron:12:", "d1", "non-zero"],
        ),
        (
            "d1_nan",
            "bundle: 1920)".into(),
            "bundle: 1920, d1: (0, NaN, 1))".into(),
            vec!["bad.ron:12:", "filaments[0].d1[1]", "finite"],
        ),
        (
            "d1_parallel",
            "bundle: 1920)".into(),
            "bundle: 1920, d1: (2, 0, 0))".into(),
            vec!["bad.ron:12:", "d1", "parallel to the filament"],
        ),
        (
            "young_inf",
            "young: 276000.0".into(),
            "young: inf".into(),
            vec!["bad.ron:13:", "young", "finite"],
        ),
        (
            "solver_growth_inf",
            "force_tolerance: 1e-9,".into(),
            "force_tolerance: 1e-9, growth: inf,".into(),
            vec!["bad.ron", "solver", "growth", "finite"],
        ),
        (
            "force_nan",
            "force: (0, 0, -0.0008115)".into(),
            "force: (0, NaN, -0.0008115)".into(),
            vec!["bad.ron:17:", "force[1]", "finite"],
        ),
    ];
    for (tag, from, to, needles) in &cases {
        refused(&format!("finite_{tag}"), TIP, &[(from, to)], INPUT, needles);
    }
}

/// A Young's modulus of 10³⁰⁸ is finite, but the stiffness overflows: `check` reports it, and
/// `run` stops at its first iteration with the reason instead of cutting back twelve times.
#[test]
fn an_overflowing_stiffness_stops_at_the_first_iteration() {
    let sub = [("young: 276000.0", "young: 1e308")];
    let (f, _) = case("overflow", TIP, &sub);
    let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("non-finite residual") && err.contains("overflows"),
        "{err}"
    );
    let out = f.parent().unwrap().join("fresh");
    let (code, _, err) = tela(&[
        "run",
        f.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, SOLVER, "{err}");
    assert!(
        err.contains("at step 1") && err.contains("non-finite residual at the first iteration"),
        "{err}"
    );
    assert!(
        err.contains(
            &format!("(the load case: {}:", f.display())
                .replace("bad.ron:", &at_line(TIP, "load: Ramp"))
        ),
        "{err}"
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "failed");
    assert_eq!(s["cutbacks"], 0, "no cut-back on a non-finite start");
}

// ---- 5. check catches what run catches -----------------------------------------------------

#[test]
fn a_dof_prescribed_twice_is_named_by_check_and_run_alike() {
    refused(
        "prescribed_twice",
        TIP,
        &[(
            "Force(node:",
            "Clamp(name: \"again\", node: (filament: \"macro_filament\", at: Start)),\n        Force(node:",
        )],
        INPUT,
        &[
            &at_line(TIP, "Clamp(name: \"clamp\""),
            "conditions[0] (Clamp 'clamp') and conditions[1] (Clamp 'again') both prescribe DOF 0",
            "filament 'macro_filament' node 0 centroid x",
        ],
    );
}

#[test]
fn check_names_an_unheld_rigid_body() {
    let without = "conditions: [HierarchicalHolding(layer: [
        Averaged(level: Layer, directions: [Normal]),
        Averaged(level: Layer, directions: [Transverse], each: true),
        Periodic(level: Column, directions: [Transverse, Normal]),
        BodyConditions(level: Layer, fixed: [Transverse, Normal, Longitudinal]),
    ])]";
    refused(
        "unheld_body",
        QUICK,
        &[("conditions: [HierarchicalHolding()]", without)],
        INPUT,
        &["rigid body 'weft/column 0@start'", "position component"],
    );
}

#[test]
fn check_names_a_structure_without_support() {
    let (f, _) = case(
        "no_support",
        TIP,
        &[
            (
                "Clamp(name: \"clamp\", node: (filament: \"macro_filament\", at: Start)),",
                "",
            ),
            ("Reaction(condition: \"clamp\"),", ""),
        ],
    );
    let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
    assert_eq!(code, INPUT, "{err}");
    assert!(
        err.contains("bad.ron") && err.contains("not supported") && err.contains("singular"),
        "{err}"
    );
}

// ---- 6. names are identities -----------------------------------------------------------------

#[test]
fn repeated_names_are_refused() {
    refused(
        "two_floors",
        PLANE,
        &[(
            "tools: [RigidPlane(name: \"floor\", point: (0, 0, 0), normal: (0, 0, 1))],",
            "tools: [RigidPlane(name: \"floor\", point: (0, 0, 0), normal: (0, 0, 1)), RigidPlane(name: \"floor\", point: (0, 0, 0), normal: (0, 0, 1))],",
        )],
        INPUT,
        &[
            &at_line(PLANE, "tools: [RigidPlane"),
            "contact.tools[0] (RigidPlane) and contact.tools[1] (RigidPlane) are both named 'floor'",
        ],
    );
    refused(
        "two_clamps",
        TIP,
        &[(
            "Force(node: (filament: \"macro_filament\", at: End), force: (0, 0, -0.0008115)),",
            "Clamp(name: \"clamp\", node: (filament: \"macro_filament\", at: End)),",
        )],
        INPUT,
        &[
            &at_line(TIP, "Clamp(name: \"clamp\""),
            "conditions[0] (Clamp) and conditions[1] (Clamp) are both named 'clamp'",
        ],
    );
    refused(
        "two_probes",
        TIP,
        &[(
            "NodeRotation(node: (filament: \"macro_filament\", at: End), label: \"tip\"),",
            "NodeDisplacement(node: (filament: \"macro_filament\", at: Start), label: \"tip\"),",
        )],
        INPUT,
        &[
            &at_line(TIP, "NodeDisplacement("),
            "probes[0] (NodeDisplacement) and probes[1] (NodeDisplacement) both write the column 'tip.ux'",
        ],
    );
    // A forming stage under the name of the release the load case puts before it.
    refused(
        "forming_release_stage",
        "scenarios/quickstart_forming.ron",
        &[("(name: \"press\", increments: 14", "(name: \"release\", increments: 14")],
        INPUT,
        &[
            "bad.ron:",
            "in load case 'Forming': field `stages[0].name`: 'release' is the release's (set `release: 0` to name a stage so)",
        ],
    );
    refused(
        "two_series",
        TIP,
        &[(
            "outputs: [ParaView(every: 1)]",
            "outputs: [ParaView(every: 1), ParaView(every: 2)]",
        )],
        INPUT,
        &[
            &at_line(TIP, "outputs: [ParaView"),
            "outputs[0] (ParaView) and outputs[1] (ParaView) both write filaments.pvd",
        ],
    );
}

// ---- 9. messages ------------------------------------------------------------------------------

#[test]
fn a_truncated_file_is_reported_as_incomplete() {
    let text = std::fs::read_to_string(path(TIP)).unwrap();
    let dir = out_dir("bad_input_truncated");
    std::fs::create_dir_all(&dir).unwrap();
    // Cut inside a plugin name, inside a string, after a comma.
    for (i, at) in [
        "EnhancedDirectorBeam",
        "\"macro_filament\", at: End",
        "conditions: [",
    ]
    .iter()
    .enumerate()
    {
        let cut = text.find(at).unwrap() + at.len() / 2;
        let f = dir.join(format!("cut{i}.ron"));
        std::fs::write(&f, &text[..cut]).unwrap();
        let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
        assert_eq!(code, INPUT, "{err}");
        assert!(
            err.contains(&format!("cut{i}.ron:")) && err.contains("unexpected end of file"),
            "cut {i}: {err}"
        );
        assert!(!err.contains("unknown beam model"), "{err}");
    }
}

#[test]
fn a_byte_order_mark_is_accepted() {
    let dir = out_dir("bad_input_bom");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bom.ron");
    let mut bytes = b"\xef\xbb\xbf".to_vec();
    bytes.extend(std::fs::read(path(TIP)).unwrap());
    std::fs::write(&f, bytes).unwrap();
    let (code, out, err) = tela(&["check", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("ok"), "{out}");
}

#[test]
fn a_decimal_where_an_integer_is_expected_says_so() {
    refused(
        "decimal_elements",
        TIP,
        &[("elements: 40", "elements: 2.5")],
        INPUT,
        &["bad.ron:11:", "an integer is expected here, found `2.5`"],
    );
}

/// `--threads` beyond the machine's cores is capped with a warning, not an error.
#[test]
fn too_many_threads_are_capped_with_a_warning() {
    let (code, _, err) = tela(&["--threads", "100000", "check", TIP]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: --threads 100000 is more than"),
        "{err}"
    );
    let (code, _, err) = tela(&["--threads", "0", "check", TIP]);
    assert_eq!(code, 2, "{err}");
}

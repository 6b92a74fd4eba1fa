//! The `tela` command on good and bad input: exit codes, and error messages that name the
//! file, line and column or the field — never a panic or a backtrace.

mod common;
use common::*;
use std::process::Command;

/// Writes the quick-start scenario with one substitution and runs `tela check` on it.
fn check_modified(tag: &str, from: &str, to: &str) -> (i32, String) {
    let text = std::fs::read_to_string(path("scenarios/verification/macro_filament_tip_force.ron"))
        .unwrap();
    assert!(
        text.contains(from),
        "macro_filament_tip_force.ron no longer contains {from:?}"
    );
    let dir = out_dir(&format!("cli_{tag}"));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.ron");
    std::fs::write(&f, text.replacen(from, to, 1)).unwrap();
    let (code, _, err) = tela(&["check", f.to_str().unwrap()]);
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{tag}: {err}"
    );
    (code, err)
}

#[test]
fn check_accepts_every_bundled_scenario() {
    let mut files = vec![path("scenarios/quickstart.ron")];
    for dir in ["scenarios/verification", "scenarios/paper"] {
        for e in std::fs::read_dir(path(dir)).unwrap() {
            files.push(e.unwrap().path());
        }
    }
    for f in files {
        let (code, out, err) = tela(&["check", f.to_str().unwrap()]);
        assert_eq!(code, 0, "{}: {err}", f.display());
        assert!(out.contains("ok"), "{out}");
    }
}

#[test]
fn bad_input_is_reported_with_its_place() {
    let cases: &[(&str, &str, &str, &[&str])] = &[
        (
            "unknown_plugin",
            "EnhancedDirectorBeam()",
            "EnhancedDirektorBeam()",
            &[
                "bad.ron:",
                "unknown beam model 'EnhancedDirektorBeam'",
                "known: EnhancedDirectorBeam",
            ],
        ),
        (
            "malformed",
            "load: Ramp(increments: 10),",
            "load: Ramp(increments: 10",
            &["bad.ron:", "Expected"],
        ),
        (
            "missing_field",
            "    material: StVenantKirchhoff(young: 276000.0, poisson: 0.3),\n",
            "",
            &["missing field", "material"],
        ),
        (
            "mistyped",
            "young: 276000.0",
            "young: \"stiff\"",
            &["bad.ron:13:", "Expected float"],
        ),
        (
            "unknown_field",
            "young: 276000.0",
            "yung: 276000.0",
            &["bad.ron:13:", "yung", "young"],
        ),
        (
            "negative_radius",
            "radius: 0.1095",
            "radius: -0.1",
            &["radius", "must be positive"],
        ),
        (
            "zero_elements",
            "elements: 40",
            "elements: 0",
            &["elements", "at least 1"],
        ),
        (
            "poisson",
            "poisson: 0.3",
            "poisson: 0.5",
            &["poisson", "0.5"],
        ),
        (
            "unknown_filament",
            "(filament: \"macro_filament\", at: Start)",
            "(filament: \"wire\", at: Start)",
            &["conditions[0] (Clamp)", "no filament named 'wire'"],
        ),
        (
            "unknown_condition",
            "condition: \"clamp\"",
            "condition: \"clomp\"",
            &["probes[2] (Reaction)", "clomp"],
        ),
        (
            "bad_tolerance",
            "force_tolerance: 1e-9",
            "force_tolerance: -1",
            &["force_tolerance", "positive"],
        ),
    ];
    for (tag, from, to, needles) in cases {
        let (code, err) = check_modified(tag, from, to);
        assert_eq!(code, 1, "{tag}: exit code {code}, {err}");
        for n in *needles {
            assert!(err.contains(n), "{tag}: {n:?} not in {err:?}");
        }
    }
}

#[test]
fn missing_file_is_an_error_not_a_panic() {
    let (code, _, err) = tela(&["check", "/nonexistent/scenario.ron"]);
    assert_eq!(code, 1);
    assert!(err.contains("/nonexistent/scenario.ron"), "{err}");
}

#[test]
fn run_writes_summary_history_and_paraview_series() {
    let dir = out_dir("cli_macro_filament");
    let (code, _, err) = tela(&[
        "run",
        "scenarios/verification/macro_filament_tip_force.ron",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "converged");
    for key in [
        "steps",
        "newton_iterations",
        "wall_time_s",
        "tela_version",
        "scenario_sha256",
    ] {
        assert!(!summary[key].is_null(), "summary lacks {key}");
    }
    let history = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let header = history.lines().next().unwrap();
    assert!(
        header.starts_with("step,stage,load_factor,iterations,residual,energy,tip.ux"),
        "{header}"
    );
    assert_eq!(
        history.lines().count() as u64,
        summary["steps"].as_u64().unwrap() + 1
    );
    let pvd = std::fs::read_to_string(dir.join("filaments.pvd")).unwrap();
    let vtus: Vec<&str> = pvd.lines().filter(|l| l.contains("file=")).collect();
    assert_eq!(vtus.len() as u64, summary["steps"].as_u64().unwrap());
    let first = vtus[0]
        .split("file=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap();
    let vtu = std::fs::read_to_string(dir.join(first)).unwrap();
    for field in [
        "radius",
        "displacement",
        "d1",
        "d2",
        "axial_strain",
        "UnstructuredGrid",
    ] {
        assert!(vtu.contains(field), "{first} lacks {field}");
    }
    // No temporary files are left behind (writes are atomic).
    let leftovers: Vec<_> = walk(&dir)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

fn walk(d: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(d).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(walk(&p));
        } else {
            v.push(p);
        }
    }
    v
}

/// A solve that cannot converge stops with a clear message naming the stage and step, exit
/// code 3, and keeps the last converged state on disk.
#[test]
fn diverging_solve_fails_cleanly_and_keeps_the_last_converged_step() {
    let text = std::fs::read_to_string(path("scenarios/verification/macro_filament_tip_force.ron"))
        .unwrap();
    // A first stage with a small load converges; the second applies the full load in one
    // increment, which four Newton iterations and one cut-back cannot follow.
    let text = text
        .replace(
            "Force(node: (filament: \"macro_filament\", at: End), force: (0, 0, -0.0008115)),",
            "Force(node: (filament: \"macro_filament\", at: End), force: (0, 0, -0.00001), stage: \"small\"),\n        Force(node: (filament: \"macro_filament\", at: End), force: (0, 0, -0.0008), stage: \"big\"),",
        )
        .replace(
            "load: Ramp(increments: 10)",
            "load: Sequence(stages: [(name: \"small\", increments: 2), (name: \"big\", increments: 1, min_increment: 0.4)])",
        )
        .replace("solver: Newton(force_tolerance: 1e-9, linear: Auto)", "solver: Newton(force_tolerance: 1e-9, max_iterations: 4)");
    assert!(text.contains("max_iterations: 4") && text.contains("\"big\""));
    let dir = out_dir("cli_diverging");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("hard.ron");
    std::fs::write(&f, text).unwrap();
    let (code, _, err) = tela(&[
        "run",
        f.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 3, "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(summary["message"].as_str().unwrap().contains("cut-backs"));
    // The first stage converges (in as many increments as its cut-backs take) before the
    // failure, which is the next step's.
    let steps = summary["steps"].as_u64().unwrap();
    assert!(steps >= 2, "{steps}");
    // Every cut-back attempt solved four corrections that the converged increments' count
    // leaves out; the timings count them.
    let (converged, solved) = (
        summary["newton_iterations"].as_u64().unwrap(),
        summary["timings_s"]["newton_iterations"].as_u64().unwrap(),
    );
    let cutbacks = summary["cutbacks"].as_u64().unwrap();
    assert!(cutbacks >= 1);
    assert!(
        solved >= converged + 4 * cutbacks,
        "{solved} {converged} {cutbacks}"
    );
    assert!(
        err.contains(&format!(
            "solve failed in stage 'big' at step {}",
            steps + 1
        )),
        "{err}"
    );
    let state = std::fs::read(dir.join("state.bin")).unwrap();
    assert_eq!(&state[..8], b"TELASTAT");
    assert_eq!(u64::from_le_bytes(state[8..16].try_into().unwrap()), steps);
}

/// Ctrl-C (SIGINT) stops the run after the current iteration with status "interrupted", the
/// last converged step on disk.
#[test]
fn interrupt_keeps_the_last_converged_step() {
    let text = std::fs::read_to_string(path("scenarios/verification/macro_filament_tip_force.ron"))
        .unwrap()
        .replace(
            "load: Ramp(increments: 10)",
            "load: Ramp(increments: 100000, max_increment: 0.00001)",
        )
        .replace(
            "outputs: [ParaView(every: 1)]",
            "outputs: [ParaView(every: 1000000)]",
        );
    let dir = out_dir("cli_interrupt");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("long.ron");
    std::fs::write(&f, text).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_tela"))
        .args([
            "run",
            f.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until a few steps have converged, then interrupt.
    let t0 = std::time::Instant::now();
    while !dir.join("state.bin").exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let ok = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(4),
        "exit code 4: stopped by a signal; {err}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "interrupted", "{summary}");
    let steps = summary["steps"].as_u64().unwrap();
    assert!(steps > 0 && steps < 100000);
    // The last converged step is in the ParaView series although `every` skipped it.
    let pvd = std::fs::read_to_string(dir.join("filaments.pvd")).unwrap();
    assert!(pvd.contains(&format!("filaments_{steps:06}.vtu")), "{pvd}");
}

/// `-v` logs every Newton iteration with the place of its largest out-of-balance force: at the
/// first iteration of the tip-force cantilever, the loaded tip (the last node) in z.
#[test]
fn verbose_log_names_the_largest_residual() {
    let dir = out_dir("cli_verbose");
    let (code, out, err) = tela(&[
        "run",
        "scenarios/verification/macro_filament_tip_force.ron",
        "--out",
        dir.to_str().unwrap(),
        "-v",
    ]);
    assert_eq!(code, 0, "{err}");
    let log = format!("{out}{err}");
    let first = log
        .lines()
        .find(|l| l.contains("step 1 ") && l.contains("iteration  0"))
        .unwrap_or_else(|| panic!("no first iteration in the log:\n{log}"));
    assert!(
        first.contains("largest") && first.contains("at filament '"),
        "{first}"
    );
    assert!(
        first.ends_with("at filament 'macro_filament' node 40 centroid z"),
        "{first}"
    );
}

/// The globalisation's safeguards (Marquardt damping, the residual-growth cap) change the path, not
/// the equilibrium: the elastica cantilever loaded in one increment (cut back as needed) ends
/// at the same tip deflection with and without them (the plain run is the one
/// `verification.rs` checks against the elastica), and the halving of exploding steps did
/// run (dyadic line-search factors in the `-v` log, which the regula falsi does not produce).
#[test]
fn line_search_safeguards_keep_the_equilibrium() {
    let text =
        std::fs::read_to_string(path("scenarios/verification/cantilever_tip_force.ron")).unwrap();
    let run = |tag: &str, extra: &str| {
        let dir = out_dir(&format!("cli_safeguards_{tag}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut t = text.clone();
        for (a, b) in [
            (
                "Ramp(increments: 10, max_increment: 0.1)",
                "Ramp(increments: 1, max_increment: 1.0)",
            ),
            (
                "Newton(force_tolerance: 1e-9)",
                &format!(
                    "Newton(force_tolerance: 1e-9, max_iterations: 200, globalisation: ({extra}))"
                ),
            ),
        ] {
            assert!(
                t.contains(a),
                "cantilever_tip_force.ron no longer contains {a:?}"
            );
            t = t.replace(a, b);
        }
        let f = dir.join("scenario.ron");
        std::fs::write(&f, t).unwrap();
        let (code, out, err) = tela(&[
            "run",
            f.to_str().unwrap(),
            "-o",
            dir.to_str().unwrap(),
            "-v",
        ]);
        assert_eq!(code, 0, "{tag}: {err}");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        (
            s["probes"]["tip.uz"].as_f64().unwrap(),
            format!("{out}{err}"),
        )
    };
    let (plain, _) = run(
        "plain",
        "line_search: Always(residual_growth: None), damping: Off",
    );
    let (guarded, log) = run(
        "guarded",
        "line_search: Always(residual_growth: Some(2.0)), damping: Marquardt",
    );
    assert!(
        (guarded / plain - 1.0).abs() < 1e-8,
        "tip deflection {guarded} with the safeguards, {plain} without"
    );
    assert!(
        log.contains("·5.00e-1") || log.contains("·2.50e-1"),
        "no halved step in the log"
    );
}

//! `HierarchicalHolding()` is the sixteen condition lines the weave scenarios used to carry: the
//! 2 × 2 cell with 7 macro-filaments per yarn, run for two increments with the explicit
//! conditions and with the one line, ends in the same state digit for digit.

mod common;
use common::*;
use tela::core::run::RunOptions;

fn first_steps(text: &str, tag: &str) -> tela::core::run::RunResult {
    let dir = out_dir(&format!("holding_{tag}"));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scenario.ron");
    std::fs::write(&path, text).unwrap();
    let opts = RunOptions {
        max_steps: Some(2),
        ..Default::default()
    };
    tela::run_file(&path, &dir, &opts).unwrap_or_else(|e| panic!("{tag}: {e}"))
}

#[test]
fn one_line_holding_is_the_explicit_conditions() {
    let one_line =
        std::fs::read_to_string(path("scenarios/paper/angle_interlock_cell_7.ron")).unwrap();
    let line = "conditions: [HierarchicalHolding()]";
    assert!(one_line.contains(line));
    // The sixteen lines the weave scenarios used to carry.
    let explicit_list = r#"conditions: [
        RigidBodies(),
        Averaged(level: Yarn, directions: [Normal], rotation: true),
        Averaged(level: Yarn, directions: [Transverse], each: true),
        Periodic(level: Filament, directions: [Transverse, Normal], directors: true),
        Averaged(level: Yarn, ends: End, directions: [Longitudinal]),
        Averaged(level: Column, directions: [Normal]),
        Averaged(level: Column, directions: [Transverse], each: true),
        Periodic(level: Yarn, directions: [Transverse, Normal]),
        Averaged(level: Layer, directions: [Normal]),
        Averaged(level: Layer, directions: [Transverse], each: true),
        Periodic(level: Column, directions: [Transverse, Normal]),
        BodyConditions(level: Layer, fixed: [Transverse, Normal, Longitudinal]),
        BodyConditions(level: Column, fixed: [Longitudinal]),
        BodyConditions(level: Yarn, ends: Start, fixed: [Longitudinal]),
        Averaged(level: Yarn, ends: Start, directions: [Longitudinal], each: true),
        BodyConditions(name: "tension", level: Yarn, ends: End, force: (0, 0, 0.01)),
    ]"#;
    let text = one_line.replacen(line, explicit_list, 1);
    let explicit = first_steps(&text, "explicit");
    let holding = first_steps(&one_line, "one_line");
    assert_eq!(explicit.summary.steps, 2);
    assert_eq!(holding.summary.steps, 2);
    assert_eq!(
        explicit.summary.newton_iterations,
        holding.summary.newton_iterations
    );
    assert!(
        explicit.q == holding.q,
        "the states differ (largest difference {:e})",
        explicit
            .q
            .iter()
            .zip(&holding.q)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
    );
}

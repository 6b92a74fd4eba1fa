//! Restart: a run stopped after k converged increments and resumed from its `checkpoint.json`
//! ends in exactly the state of the run that never stopped — the same increments, the same
//! Newton iterations, the same digits — for a load case with contact, constraint conditions
//! (augmented-Lagrangian multipliers) and stages (the plain weave's initial configuration), one
//! with friction history (the capstan), and one without contact (the secant predictor's state).

mod common;
use common::*;
use tela::core::run::{RunOptions, RunResult};

fn run_in(rel: &str, dir: &std::path::Path, opts: &RunOptions) -> RunResult {
    tela::run_file(&root().join(rel), dir, opts).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn resumes_exactly(rel: &str) {
    resumes_exactly_after(rel, 0);
}

/// Stops after `k` converged increments (0: half of them) and resumes.
fn resumes_exactly_after(rel: &str, k: usize) {
    let tag = rel.replace(['/', '.'], "_");
    let full_dir = out_dir(&format!("restart_full_{tag}"));
    let full = run_in(rel, &full_dir, &Default::default());
    assert!(full.converged(), "{rel}: {:?}", full.summary.message);
    let n = full.records.len();
    assert!(n >= 4, "{rel}: only {n} increments");
    let k = if k == 0 { n / 2 } else { k };
    assert!(k < n, "{rel}: {n} increments");

    let dir = out_dir(&format!("restart_part_{tag}"));
    let part = run_in(
        rel,
        &dir,
        &RunOptions {
            max_steps: Some(k),
            ..Default::default()
        },
    );
    assert_eq!(part.summary.status, "interrupted", "{rel}");
    assert_eq!(part.records.len(), k, "{rel}");
    // The stopped run kept its k-th converged state.
    let (step, q) = saved_state(&dir);
    assert_eq!(step, k, "{rel}");
    assert_eq!(bits(&q), bits(&part.q), "{rel}");
    // Its last frame shows the k-th increment's own contact elements — the engine's, stopped
    // before the next detection, not a copy the monitor kept: the report's deepest penetration
    // is that increment's, as the run that never stopped had it.
    if let Ok(text) = std::fs::read_to_string(dir.join("report.json")) {
        let report: serde_json::Value = serde_json::from_str(&text).unwrap();
        let shown = report["max_penetration_ratio"].as_f64().unwrap();
        let at_k = |r: &RunResult| r.summary.contact[k - 1].max_penetration_ratio;
        assert_eq!(part.summary.contact[k - 1].step, k);
        assert!(at_k(&part) > 0.0, "{rel}: no penetration to compare");
        assert_eq!(shown.to_bits(), at_k(&part).to_bits(), "{rel}");
        assert_eq!(shown.to_bits(), at_k(&full).to_bits(), "{rel}");
    }

    let resumed = run_in(
        rel,
        &dir,
        &RunOptions {
            resume: true,
            ..Default::default()
        },
    );
    assert!(resumed.converged(), "{rel}: {:?}", resumed.summary.message);
    let from = resumed.summary.resumed_from.as_ref().expect("resumed_from");
    assert_eq!(from.step, k);
    assert_eq!(from.scenario_sha256, full.summary.scenario_sha256);
    // Digit for digit: the final state, every increment's λ, iterations, residual and energy,
    // every probe value.
    assert_eq!(
        bits(&resumed.q),
        bits(&full.q),
        "{rel}: final state differs"
    );
    assert_eq!(resumed.records.len(), n, "{rel}");
    for (a, b) in resumed.records.iter().zip(&full.records) {
        assert_eq!(
            (a.step, a.stage, a.iterations, a.cutbacks, a.augmentation),
            (b.step, b.stage, b.iterations, b.cutbacks, b.augmentation),
            "{rel}"
        );
        assert_eq!(
            bits(&[a.lambda, a.residual, a.energy]),
            bits(&[b.lambda, b.residual, b.energy]),
            "{rel}: step {}",
            a.step
        );
    }
    assert_eq!(resumed.probe_rows.len(), full.probe_rows.len());
    for (a, b) in resumed.probe_rows.iter().zip(&full.probe_rows) {
        assert_eq!(bits(a), bits(b), "{rel}: probes differ");
    }
    assert_eq!(
        resumed.summary.newton_iterations,
        full.summary.newton_iterations
    );
    // history.csv of the resumed run is the full run's, byte for byte.
    let h = |d: &std::path::Path| std::fs::read_to_string(d.join("history.csv")).unwrap();
    assert_eq!(h(&dir), h(&full_dir), "{rel}");
}

/// `state.bin` of a run directory: (step, DOFs). Layout: 8-byte magic, step, stage, λ,
/// length, then the DOFs (little-endian).
fn saved_state(dir: &std::path::Path) -> (usize, Vec<f64>) {
    let b = std::fs::read(dir.join("state.bin")).unwrap();
    assert_eq!(&b[..8], b"TELASTAT");
    let word = |i: usize| u64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
    let len = word(4) as usize;
    assert_eq!(b.len(), 8 * (5 + len));
    let q = (0..len).map(|i| f64::from_bits(word(5 + i))).collect();
    (word(1) as usize, q)
}

#[test]
fn weave_initial_configuration_resumes_digit_for_digit() {
    resumes_exactly("scenarios/paper/plain_weave_initial.ron");
}

#[test]
fn frictional_contact_resumes_digit_for_digit() {
    resumes_exactly("scenarios/verification/capstan.ron");
}

#[test]
fn predictor_state_resumes_digit_for_digit() {
    resumes_exactly("scenarios/verification/cantilever_tip_force.ron");
}

#[test]
fn resume_without_a_checkpoint_names_the_file() {
    let dir = out_dir("restart_missing");
    std::fs::create_dir_all(&dir).unwrap();
    let e = tela::run_file(
        &root().join("scenarios/verification/cantilever_tip_force.ron"),
        &dir,
        &RunOptions {
            resume: true,
            ..Default::default()
        },
    )
    .err()
    .expect("resuming from nothing must fail");
    assert!(e.to_string().contains("checkpoint.json"), "{e}");
}

#[test]
fn a_checkpoint_of_another_model_is_refused() {
    let dir = out_dir("restart_other_model");
    let r = run_in(
        "scenarios/verification/cantilever_tip_force.ron",
        &dir,
        &RunOptions {
            max_steps: Some(2),
            ..Default::default()
        },
    );
    assert_eq!(r.summary.status, "interrupted");
    let e = tela::run_file(
        &root().join("scenarios/verification/capstan.ron"),
        &dir,
        &RunOptions {
            resume: true,
            ..Default::default()
        },
    )
    .err()
    .expect("a checkpoint of another model must be refused");
    assert!(e.to_string().contains("does not fit"), "{e}");
}

/// Stopped in the middle of the augmented-Lagrangian passes at the end of the load (one pass
/// prepared, its shifts in the checkpoint), resumed: the same passes, the same digits.
#[test]
fn augmented_passes_resume_digit_for_digit() {
    resumes_exactly_after("scenarios/verification/crossing_filaments_augmented.ron", 5);
}

//! Helpers shared by the integration tests: running scenarios and the analytic oracles.
#![allow(dead_code)]

pub mod compression;
pub mod forming;
pub mod interlock;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use tela::core::run::{RunOptions, RunResult};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh output directory under the target directory.
pub fn out_dir(name: &str) -> PathBuf {
    let d = root().join("target").join("test-out").join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs a scenario file of the repository.
pub fn run(rel: &str) -> RunResult {
    let name = rel.replace(['/', '.'], "_");
    let r = tela::run_file(&root().join(rel), &out_dir(&name), &RunOptions::default())
        .unwrap_or_else(|e| panic!("{rel}: {e}"));
    assert!(r.converged(), "{rel}: {:?}", r.summary.message);
    r
}

/// Runs a repository scenario after textual substitutions (each must match).
pub fn run_modified(rel: &str, subs: &[(&str, &str)], tag: &str) -> RunResult {
    let mut text = std::fs::read_to_string(root().join(rel)).unwrap();
    for (a, b) in subs {
        assert!(text.contains(a), "{rel} does not contain {a:?}");
        text = text.replace(a, b);
    }
    let name = format!("{}_{tag}", rel.replace(['/', '.'], "_"));
    let dir = out_dir(&name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scenario.ron");
    std::fs::write(&path, text).unwrap();
    let r = tela::run_file(&path, &dir, &RunOptions::default())
        .unwrap_or_else(|e| panic!("{rel}: {e}"));
    assert!(r.converged(), "{rel} ({tag}): {:?}", r.summary.message);
    r
}

pub fn last(r: &RunResult, col: &str) -> f64 {
    *r.probe(col)
        .unwrap_or_else(|| panic!("no column {col}; have {:?}", r.probe_columns))
        .last()
        .unwrap()
}

/// Inextensible, unshearable elastica of a cantilever under a dead tip force normal to its
/// axis: θ'' = −α cos θ on s ∈ [0, 1], θ(0) = 0, θ'(1) = 0, α = P L²/EI, solved by shooting
/// on θ'(0) (bisection, RK4 with `n` steps). Returns (u/L, w/L, θ_tip): horizontal
/// displacement (negative: towards the clamp), deflection along the force, tip rotation.
pub fn elastica_tip_force(alpha: f64) -> (f64, f64, f64) {
    let n = 4000;
    let h = 1.0 / n as f64;
    // State (θ, θ', x, z); x' = cos θ, z' = sin θ.
    let integrate = |k0: f64| {
        let f = |s: [f64; 4]| [s[1], -alpha * s[0].cos(), s[0].cos(), s[0].sin()];
        let mut y = [0.0, k0, 0.0, 0.0];
        for _ in 0..n {
            let add = |a: [f64; 4], b: [f64; 4], c: f64| {
                std::array::from_fn::<f64, 4, _>(|i| a[i] + c * b[i])
            };
            let k1 = f(y);
            let k2 = f(add(y, k1, h / 2.0));
            let k3 = f(add(y, k2, h / 2.0));
            let k4 = f(add(y, k3, h));
            y = std::array::from_fn(|i| {
                y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        y
    };
    let (mut lo, mut hi) = (0.0, alpha);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if integrate(mid)[1] < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let y = integrate(0.5 * (lo + hi));
    (y[2] - 1.0, y[3], y[0])
}

/// Tip of a cantilever of length `l` bent into a circular arc of curvature `kappa` about y
/// (curling towards −z): (x, z).
pub fn arc_tip(l: f64, kappa: f64) -> (f64, f64) {
    if kappa.abs() < 1e-14 {
        return (l, 0.0);
    }
    let rho = 1.0 / kappa;
    (rho * (l / rho).sin(), -rho * (1.0 - (l / rho).cos()))
}

pub fn path(rel: &str) -> PathBuf {
    root().join(rel)
}

pub fn exists(p: &Path) -> bool {
    p.exists()
}

/// A gold value: a key figure of a regression or verification case kept with its tolerance,
/// so that a drift is seen (the analytic acceptance windows are necessary conditions only). A
/// change that must move one updates it in the same commit and says why. `TELA_GOLD=print`
/// prints the figures instead of comparing them (to read the new values after such a change).
pub fn gold(what: &str, got: f64, expected: f64, relative_tolerance: f64) {
    if std::env::var("TELA_GOLD").as_deref() == Ok("print") {
        println!("gold {what}: {got:?} (kept: {expected:?})");
        return;
    }
    let rel = (got - expected).abs() / expected.abs().max(f64::MIN_POSITIVE);
    assert!(
        rel <= relative_tolerance,
        "gold value '{what}' drifted: {got:?}, kept {expected:?} (relative change {rel:.2e}, tolerance {relative_tolerance:.0e}); if the change is intended, update the gold value in the same commit and say why"
    );
}

/// Runs the `tela` binary: (exit code, stdout, stderr).
pub fn tela(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tela"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Every file under `d` with its bytes (the lock file aside: it holds the last run's pid), to
/// check that a refused or failed run changed nothing of an earlier one.
pub fn snapshot(d: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut stack = vec![d.to_path_buf()];
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if !p.ends_with(".tela.lock") {
                m.insert(
                    p.strip_prefix(d).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    m
}

/// Runs the repository's scenario `rel`, whose `start_from` is `from`, from the finished run in
/// `start_dir` (made by the scenario `start_scenario`) instead: its scenario file (written in
/// the test's directory `tag`), its output directory and its result, converged.
pub fn run_started_from(
    rel: &str,
    from: &str,
    start_dir: &std::path::Path,
    start_scenario: &std::path::Path,
    tag: &str,
) -> (
    std::path::PathBuf,
    std::path::PathBuf,
    tela::core::run::RunResult,
) {
    let dir = out_dir(tag);
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join(rel)).unwrap();
    assert!(text.contains(from), "{rel} does not start from {from}");
    let text = text.replace(
        from,
        &format!(
            "start_from: (run: \"{}\", scenario: \"{}\")",
            start_dir.display(),
            start_scenario.display()
        ),
    );
    let scenario = dir.join("scenario.ron");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("out");
    let r = tela::run_file(&scenario, &out, &Default::default()).unwrap();
    assert!(r.converged(), "{rel}: {:?}", r.summary.message);
    (scenario, out, r)
}

/// The deepest penetration −g/r of any contact element over a run's steps.
pub fn deepest_penetration(r: &tela::core::run::RunResult) -> f64 {
    r.summary
        .contact
        .iter()
        .map(|c| c.max_penetration_ratio)
        .fold(0.0, f64::max)
}

//! The balance of a forming run's tools against the conditions' reactions, shared by the
//! forming tests (the quick start's cell in tests/forming.rs, the 2 × 2 × 7 cell in
//! tests/interlock_cell_7.rs).

/// A condition's checkpoint state with its multipliers zeroed: `HierarchicalHolding`'s is its
/// parts' states, each preceded by its length (`plugins/src/bc/holding.rs`); the others' are
/// their multipliers.
fn zero_multipliers(plugin: &str, state: &[f64]) -> Vec<f64> {
    if plugin != "HierarchicalHolding" {
        return vec![0.0; state.len()];
    }
    let mut out = Vec::with_capacity(state.len());
    let mut rest = state;
    while let Some((&n, tail)) = rest.split_first() {
        out.push(n);
        out.extend(std::iter::repeat_n(0.0, n as usize));
        rest = &tail[n as usize..];
    }
    out
}

/// The z-force of the conditions on the model at the final state of a forming run (stage
/// "press").
///
/// The conditions' force on the model is Σ f_ext over the position DOFs of every node (the
/// filaments' and the rigid bodies'; the beams and the contact between filaments are
/// self-equilibrated, and the conditions prescribe no position DOF, so there is no reaction
/// besides). Each condition is evaluated at the final state with its multipliers restored from
/// the checkpoint — those *after* the last commit, μₙ₊₁ = μₙ + k c: its load, affine in μ, at
/// the μₙ the converged residual used is f(μₙ₊₁) − f(0) + F, F the applied force, whose
/// z-component is zero (the yarns' tension is along them).
pub fn conditions_z(path: &std::path::Path, out: &std::path::Path) -> f64 {
    use tela::core::bc::{BcContext, LoadState};
    let loaded = tela::core::scenario::load(path).unwrap();
    let prepared = loaded.scenario.prepare().unwrap();
    let m = &prepared.model;
    let checkpoint: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("checkpoint.json")).unwrap())
            .unwrap();
    let q: Vec<f64> = serde_json::from_value(checkpoint["state"]["q"].clone()).unwrap();
    let states: Vec<Vec<f64>> =
        serde_json::from_value(checkpoint["state"]["conditions"].clone()).unwrap();
    let names: Vec<String> = prepared.stages.iter().map(|s| s.name.clone()).collect();
    let bcx = BcContext {
        model: m,
        stages: &names,
    };
    let ls = LoadState {
        stage: names.len() - 1,
        stage_name: "press",
        lambda: 1.0,
    };
    let p = m.layout.per_node;
    let z_sum = |f: &[f64]| {
        (0..m.n_nodes())
            .map(|n| f[n * p + m.layout.position + 2])
            .sum::<f64>()
    };
    let mut conditions_z = 0.0;
    for (c, state) in loaded.scenario.conditions.iter().zip(&states) {
        let mut prescribed = Vec::new();
        c.prescribed(&bcx, &ls, &mut prescribed);
        assert!(
            prescribed
                .iter()
                .all(|(d, _)| !(m.layout.position..m.layout.position + 3).contains(&(d % p))),
            "a condition prescribes a position DOF: its reaction would be missed"
        );
        let load_at = |s: &[f64]| {
            c.restore(s, &q).unwrap();
            let mut f = vec![0.0; q.len()];
            c.loads(&bcx, &ls, &q, &mut f, None);
            z_sum(&f)
        };
        conditions_z += load_at(state) - load_at(&zero_multipliers(c.plugin_name(), state));
    }
    conditions_z
}

/// The tools' z-forces balanced by the conditions': within 0.1 % of the punch force and within
/// √n ‖r‖.
pub fn assert_balanced(r: &tela::core::run::RunResult, punch: f64, die: f64, conditions_z: f64) {
    let tools_z = punch + die;
    let residual = r.records.last().unwrap().residual;
    println!(
        "punch {punch:.6e}, die {die:.6e}, conditions {conditions_z:.6e} (z); residual {residual:.3e}"
    );
    let imbalance = (tools_z - conditions_z).abs();
    assert!(
        imbalance <= 1e-3 * punch.abs(),
        "tools {tools_z:.6e} against conditions {conditions_z:.6e}: out of balance by {imbalance:.3e} (punch {punch:.3e})"
    );
    assert!(imbalance <= (r.model.n_dofs() as f64).sqrt() * residual + 1e-12 * punch.abs());
}

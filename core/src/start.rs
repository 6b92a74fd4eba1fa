//! Starting from a finished run (`start_from: (run: "…", scenario: "…")`): a loading test of
//! a fabric whose initial configuration another run found.
//!
//! The start state is a *deformed state of the same reference configuration*, not a new
//! reference: the beams' reference stays the straight yarns the topology generates, and the
//! run goes on from the positions, directors, rigid bodies, condition multipliers and friction
//! history the finished run ended with. Taking the relaxed cell as a new reference would throw
//! away its strains — the crimped yarns would be stress-free in their crimped shape, which
//! they are not (their bending holds them against one another) — and the beam model has no
//! curved reference anyway. So the topology, the beam model and the material must be those of
//! the run started from (the same fabric), and the model the same DOFs; conditions, contact
//! settings, tools and the load case may change.
//!
//! The load of the finished run is kept: its stages come first in the new run's stage list,
//! as done (a condition or tool ramping in one of them — or in none, i.e. in the first — is at
//! its full value from the start), then the new load case's stages. A condition written as in
//! the run started from (the same RON) gets its history back (the augmented-Lagrangian
//! multipliers); another starts its history at the start state. Friction history between
//! filaments is kept; history with tools is not (the tools may change).

use crate::error::{Error, Result};
use crate::load::{Stage, StageContact};
use crate::model::Model;
use crate::scenario::{fragment_to_ron, Scenario};
use serde::{Deserialize, Serialize};
use std::path::{Component, Path, PathBuf};

/// `start_from: (run: "../../out/quickstart", scenario: "../quickstart.ron")` in a scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartFrom {
    /// The run directory to start from (as written by `tela run … --out DIR`: its
    /// `checkpoint.json`, `summary.json`), relative to this scenario file.
    pub run: PathBuf,
    /// The scenario that run was made with, relative to this scenario file: its topology,
    /// beam and material must be this one's; its stages come first, as done.
    pub scenario: PathBuf,
    /// Directory of the scenario file that names it (set when the file is read).
    #[serde(skip)]
    pub base: PathBuf,
}

/// `a/b/../c` → `a/c`, lexically (the path as the user would type it from the same place).
pub fn normalise(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                let last = out.components().next_back();
                match last {
                    Some(Component::Normal(_)) => {
                        out.pop();
                    }
                    Some(Component::RootDir) => {}
                    _ => out.push(".."),
                }
            }
            c => out.push(c),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

impl StartFrom {
    /// The run directory, resolved against the scenario file.
    pub fn run_dir(&self) -> PathBuf {
        normalise(&self.base.join(&self.run))
    }
    /// The start run's scenario file, resolved against the scenario file.
    pub fn scenario_path(&self) -> PathBuf {
        normalise(&self.base.join(&self.scenario))
    }
    /// The command that makes the run this one starts from.
    pub fn command(&self) -> String {
        format!(
            "tela run {} --out {}",
            self.scenario_path().display(),
            self.run_dir().display()
        )
    }
}

/// The run started from, as far as the scenario alone tells: its scenario (parsed), the stages
/// it went through (its own start's first), and its conditions as RON.
pub struct StartScenario {
    pub scenario: Scenario,
    pub hash: String,
    pub stages: Vec<Stage>,
}

/// The first path at which two JSON values differ, with both values (`None`: equal).
fn first_difference(
    path: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value::*;
    match (a, b) {
        (Object(x), Object(y)) => {
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(&p, va, vb) {
                            return Some(d);
                        }
                    }
                    None => return Some((p, va.to_string(), "absent".into())),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| (format!("{path}.{k}"), "absent".into(), y[k].to_string()))
        }
        (Array(x), Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| first_difference(&format!("{path}[{i}]"), va, vb)),
        _ if a == b => None,
        _ => Some((path.to_string(), a.to_string(), b.to_string())),
    }
}

fn json<T: Serialize + ?Sized>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// Reads the start run's scenario and checks that it describes the same fabric.
pub fn start_scenario(scenario: &Scenario, depth: usize) -> Result<Option<StartScenario>> {
    let Some(sf) = &scenario.start_from else {
        return Ok(None);
    };
    if depth > 8 {
        return Err(Error::model(
            "start_from: more than 8 runs started from one another (a cycle?)",
        ));
    }
    let path = sf.scenario_path();
    let loaded = crate::scenario::load(&path).map_err(|e| {
        Error::model(format!(
            "start_from.scenario: the scenario of the run started from: {e}"
        ))
    })?;
    let other = &loaded.scenario;
    for (what, here, there) in [
        ("topology", json(&scenario.topology), json(&other.topology)),
        ("beam", json(&scenario.beam), json(&other.beam)),
        ("material", json(&scenario.material), json(&other.material)),
    ] {
        if let Some((at, a, b)) = first_difference(what, &here, &there) {
            return Err(Error::model(format!(
                "start_from: the {what} differs from that of the run started from ({}): {at} is {a} here, {b} there; a run starts only from a state of the same fabric (topology, beam and material)",
                path.display()
            )));
        }
    }
    let (stages, _) = stage_list(other, depth + 1)?;
    Ok(Some(StartScenario {
        hash: loaded.hash.clone(),
        stages,
        scenario: loaded.scenario,
    }))
}

/// The stages of a run: those of the run it starts from, done (each a placeholder the solver
/// skips), then its load case's; and the index of its first own stage.
pub fn stage_list(scenario: &Scenario, depth: usize) -> Result<(Vec<Stage>, usize)> {
    stages_after(
        start_scenario(scenario, depth)?.as_ref(),
        scenario.load.stages(),
    )
}

/// The stages `own` after those of the run `start` (done).
pub fn stages_after(start: Option<&StartScenario>, own: Vec<Stage>) -> Result<(Vec<Stage>, usize)> {
    let done: Vec<Stage> = start.map_or_else(Vec::new, |s| {
        s.stages
            .iter()
            .map(|st| Stage::fixed(&st.name, 1, StageContact::Standard))
            .collect()
    });
    for (i, s) in own.iter().enumerate() {
        if done.iter().any(|d| d.name == s.name) {
            return Err(Error::model(format!(
                "load: stage {i} is named '{}', a stage of the run started from (its stages come first, done); name it otherwise",
                s.name
            )));
        }
    }
    let first = done.len();
    Ok((done.into_iter().chain(own).collect(), first))
}

/// The figures of the start state, for the summary.
#[derive(Debug, Clone, Serialize)]
pub struct StartedFrom {
    /// The run directory.
    pub run: PathBuf,
    /// Its last converged increment, stage and λ.
    pub step: usize,
    pub stage: String,
    pub lambda: f64,
    /// The scenario hash of that run.
    pub scenario_sha256: String,
    /// Conditions whose history (multipliers) came from the run started from, by index; the
    /// others started theirs at the start state.
    pub conditions_restored: Vec<usize>,
    /// Conditions of parts (`BoundaryCondition::part_fragments`) changed in some parts: by
    /// index, the parts whose history came from the run started from.
    pub condition_parts_restored: Vec<(usize, Vec<usize>)>,
}

/// The state of a condition of parts started from another's: each part's state preceded by its
/// length (`BoundaryCondition::part_fragments`), `fresh` (committed at the start state) for the
/// parts that changed, and theirs for each part written alike there (each of theirs used once,
/// in order). Returns the state and the parts kept. A state that does not split into its
/// parts is left fresh.
fn merge_parts(
    mine: &[String],
    fresh: &[f64],
    theirs: &[String],
    their_state: &[f64],
) -> (Vec<f64>, Vec<usize>) {
    let split = |state: &[f64], n: usize| -> Option<Vec<Vec<f64>>> {
        let (mut out, mut rest) = (Vec::with_capacity(n), state);
        for _ in 0..n {
            let (&len, tail) = rest.split_first()?;
            let len = len as usize;
            if len > tail.len() {
                return None;
            }
            out.push(tail[..len].to_vec());
            rest = &tail[len..];
        }
        rest.is_empty().then_some(out)
    };
    let (Some(mut parts), Some(others)) =
        (split(fresh, mine.len()), split(their_state, theirs.len()))
    else {
        return (fresh.to_vec(), Vec::new());
    };
    let mut used = vec![false; theirs.len()];
    let mut kept = Vec::new();
    for (k, part) in mine.iter().enumerate() {
        if let Some(j) = (0..theirs.len()).find(|&j| !used[j] && theirs[j] == *part) {
            used[j] = true;
            parts[k] = others[j].clone();
            kept.push(k);
        }
    }
    let mut state = Vec::with_capacity(fresh.len());
    for p in parts {
        state.push(p.len() as f64);
        state.extend(p);
    }
    (state, kept)
}

/// What the solver starts from: the finished run's state as a checkpoint at λ = 0 of the
/// first new stage, with the start's figures.
pub struct StartState {
    pub state: crate::solver::SolverState,
    pub info: StartedFrom,
}

/// Reads the finished run and makes the solver's start state for `scenario`'s model.
pub fn read_start(
    scenario: &Scenario,
    start: &StartScenario,
    model: &Model,
    stages: &[Stage],
    first: usize,
) -> Result<StartState> {
    let sf = scenario
        .start_from
        .as_ref()
        .expect("a scenario with start_from");
    let dir = sf.run_dir();
    let here = format!("start from {}", dir.display());
    let c = read_finished(sf, start, &here)?;
    check_fits(model, &c, &here)?;
    let s = &c.state;
    let (conditions, restored, parts_restored) =
        start_conditions(scenario, start, model, stages, first, s);
    let contact = match (&s.contact, &scenario.contact) {
        (Some(st), Some(_)) => Some(filament_history(st)),
        _ => None,
    };
    let stage = &stages[first];
    let last = s.records.last();
    let info = StartedFrom {
        run: dir.clone(),
        step: s.step,
        stage: last.map_or(String::new(), |r| r.stage_name.clone()),
        lambda: s.lambda,
        scenario_sha256: c.scenario_sha256.clone(),
        conditions_restored: restored,
        condition_parts_restored: parts_restored,
    };
    let state = crate::solver::SolverState {
        step: 0,
        stage: first,
        lambda: 0.0,
        increment: (1.0 / stage.increments.max(1) as f64).min(stage.max_increment),
        streak: 0,
        augmentation: (0, false),
        stabilisation: None,
        settle_raise: 1.0,
        q: s.q.clone(),
        predictor: None,
        conditions,
        contact,
        contact_pairs: Vec::new(),
        iterations: 0,
        cutbacks: 0,
        analyses: 0,
        timings: Default::default(),
        contact_reports: Vec::new(),
        records: Vec::new(),
    };
    Ok(StartState { state, info })
}

/// The checkpoint of the finished run `sf` names, with what is wrong with it said as the
/// command to type (no run there, a run that did not finish); a warning if its scenario has
/// changed since.
fn read_finished(
    sf: &StartFrom,
    start: &StartScenario,
    here: &str,
) -> Result<crate::run::Checkpoint> {
    let dir = sf.run_dir();
    let summary_path = dir.join("summary.json");
    let checkpoint_path = dir.join("checkpoint.json");
    if !summary_path.is_file() || !checkpoint_path.is_file() {
        return Err(Error::Other(format!(
            "{here}: no finished run there; run it first: {}",
            sf.command()
        )));
    }
    let summary: serde_json::Value = std::fs::read_to_string(&summary_path)
        .map_err(|e| Error::io(&summary_path, e))
        .and_then(|t| {
            serde_json::from_str(&t).map_err(|e| {
                Error::Other(format!(
                    "{}: not a readable summary: {e}",
                    summary_path.display()
                ))
            })
        })?;
    let status = summary["status"].as_str().unwrap_or("unknown");
    if status != "converged" {
        let why = summary["message"].as_str().unwrap_or("");
        return Err(Error::Other(format!(
            "{here}: the run there did not finish (status '{status}'{}); continue it ({} --resume) or run it again",
            if why.is_empty() { String::new() } else { format!(": {why}") },
            sf.command()
        )));
    }
    let c = crate::run::read_checkpoint(&checkpoint_path)?;
    if c.scenario_sha256 != start.hash {
        eprintln!(
            "warning: the run in {} was made with another version of {} (sha256 {} then, {} now); starting from it as it is",
            dir.display(),
            sf.scenario_path().display(),
            &c.scenario_sha256[..12.min(c.scenario_sha256.len())],
            &start.hash[..12.min(start.hash.len())]
        );
    }
    Ok(c)
}

/// Whether the start state `s` fits `model`: the filaments' nodes, the DOFs (the rigid bodies
/// the conditions declare), finite values.
fn check_fits(model: &Model, c: &crate::run::Checkpoint, here: &str) -> Result<()> {
    let fits = format!("{here}: its state does not fit this scenario's model");
    if let Some(nodes) = &c.filament_nodes {
        let now: Vec<usize> = model.filaments.iter().map(|f| f.n_nodes).collect();
        if *nodes != now {
            return Err(Error::Other(format!(
                "{fits}: {} filaments of {} nodes there, {} of {} here",
                nodes.len(),
                nodes.iter().sum::<usize>(),
                now.len(),
                now.iter().sum::<usize>()
            )));
        }
    }
    let s = &c.state;
    let filament_dofs: usize = model
        .filaments
        .iter()
        .map(|f| f.n_nodes * model.layout.per_node)
        .sum();
    if s.q.len() != model.n_dofs() {
        return Err(Error::Other(format!(
            "{fits}: {} DOFs there, {} here ({} of them the filaments', the rest the {} rigid bodies the conditions declare); the conditions must declare the same rigid bodies",
            s.q.len(),
            model.n_dofs(),
            filament_dofs,
            model.bodies.len()
        )));
    }
    if let Some(d) = s.q.iter().position(|v| !v.is_finite()) {
        return Err(Error::Other(format!(
            "{here}: DOF {d} ({}) is not finite",
            model.describe_dof(d)
        )));
    }
    Ok(())
}

/// Each condition's state at the start: the history of one written as there, else started at
/// the start state (a condition of parts keeps the parts written alike); with the indices of
/// the conditions and parts restored.
#[allow(clippy::type_complexity)]
fn start_conditions(
    scenario: &Scenario,
    start: &StartScenario,
    model: &Model,
    stages: &[Stage],
    first: usize,
    s: &crate::solver::SolverState,
) -> (Vec<Vec<f64>>, Vec<usize>, Vec<(usize, Vec<usize>)>) {
    let names: Vec<String> = stages.iter().map(|s| s.name.clone()).collect();
    let bcx = crate::bc::BcContext {
        model,
        stages: &names,
    };
    let ls = crate::bc::LoadState {
        stage: first,
        stage_name: &names[first],
        lambda: 0.0,
    };
    let theirs: Vec<String> = if s.conditions.len() == start.scenario.conditions.len() {
        start
            .scenario
            .conditions
            .iter()
            .map(|c| fragment_to_ron(c))
            .collect()
    } else {
        Vec::new()
    };
    let mut used = vec![false; theirs.len()];
    let mut conditions = Vec::with_capacity(scenario.conditions.len());
    let mut restored = Vec::new();
    let mut parts_restored = Vec::new();
    for (i, cond) in scenario.conditions.iter().enumerate() {
        let ron = fragment_to_ron(cond);
        match (0..theirs.len()).find(|&j| !used[j] && theirs[j] == ron) {
            Some(j) => {
                used[j] = true;
                restored.push(i);
                conditions.push(s.conditions[j].clone());
            }
            None => {
                cond.commit(&bcx, &ls, &s.q);
                let fresh = cond.state();
                // A condition of parts keeps the history of the parts written alike in a
                // condition of parts there (the first one not used).
                let mine = cond.part_fragments();
                let other = mine.as_ref().and_then(|_| {
                    (0..theirs.len()).find(|&j| {
                        !used[j]
                            && start.scenario.conditions.get(j).is_some_and(|c| {
                                c.plugin_name() == cond.plugin_name()
                                    && c.part_fragments().is_some()
                            })
                    })
                });
                match (mine, other) {
                    (Some(mine), Some(j)) => {
                        used[j] = true;
                        let their_parts = start.scenario.conditions[j]
                            .part_fragments()
                            .expect("a condition of parts");
                        let (state, kept) =
                            merge_parts(&mine, &fresh, &their_parts, &s.conditions[j]);
                        if !kept.is_empty() {
                            parts_restored.push((i, kept));
                        }
                        conditions.push(state);
                    }
                    _ => conditions.push(fresh),
                }
            }
        }
    }
    (conditions, restored, parts_restored)
}

/// The friction, ratchet and shift history between filaments (none with tools: they may have
/// changed).
fn filament_history(st: &crate::contact::ContactState) -> crate::contact::ContactState {
    use crate::contact::element::Pair;
    fn between<T: Clone>(v: &[T], pair: impl Fn(&T) -> &Pair) -> Vec<T> {
        v.iter()
            .filter(|e| matches!(pair(e), Pair::Filaments { .. }))
            .cloned()
            .collect()
    }
    crate::contact::ContactState {
        friction: between(&st.friction, |e| &e.0 .0),
        closing: None,
        ratchet: between(&st.ratchet, |e| &e.0 .0),
        shifts: between(&st.shifts, |e| &e.0 .0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parts written alike take their state from there, each of theirs once and in order; the
    /// others keep the fresh one; a state that does not split into its parts stays fresh.
    #[test]
    fn parts_written_alike_keep_their_state() {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        let mine = s(&["A", "B", "A", "C"]);
        let fresh = [1.0, 0.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let theirs = s(&["B", "A", "D"]);
        let their_state = [2.0, 5.0, 6.0, 1.0, 7.0, 1.0, 9.0];
        let (state, kept) = merge_parts(&mine, &fresh, &theirs, &their_state);
        assert_eq!(kept, vec![0, 1]);
        assert_eq!(state, vec![1.0, 7.0, 2.0, 5.0, 6.0, 0.0, 1.0, 0.0]);
        let (state, kept) = merge_parts(&mine, &fresh, &theirs, &[2.0, 5.0]);
        assert!(kept.is_empty() && state == fresh);
    }

    #[test]
    fn paths_normalise_as_typed() {
        let p = |s: &str| normalise(Path::new(s));
        assert_eq!(
            p("scenarios/compression/../../out/q"),
            PathBuf::from("out/q")
        );
        assert_eq!(p("./a/./b"), PathBuf::from("a/b"));
        assert_eq!(p("../x/../y"), PathBuf::from("../y"));
        assert_eq!(p("/a/../../b"), PathBuf::from("/b"));
        assert_eq!(p("a/.."), PathBuf::from("."));
    }

    #[test]
    fn first_difference_names_the_field() {
        let a = serde_json::json!({"T": {"n": 1, "r": [1.0, 2.0]}});
        let b = serde_json::json!({"T": {"n": 1, "r": [1.0, 3.0]}});
        let d = first_difference("topology", &a, &b).unwrap();
        assert_eq!(d.0, "topology.T.r[1]");
        assert_eq!((d.1.as_str(), d.2.as_str()), ("2.0", "3.0"));
        assert!(first_difference("t", &a, &a).is_none());
        let c = serde_json::json!({"U": {"n": 1}});
        assert_eq!(first_difference("t", &a, &c).unwrap().0, "t.T");
    }
}

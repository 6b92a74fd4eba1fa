//! A run: scenario → model → solve → outputs (`summary.json`, `history.csv`, the scenario's
//! writers, and `state.bin`, the last converged DOF vector), with progress and interruption.

use crate::contact::element::ContactElement;
use crate::contact::ContactEngine;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::output::{write_atomic, write_atomic_with, Frame, OutputWriter, Penetration};
use crate::probe::ProbeContext;
use crate::scenario::{load_allowing, Loaded};
use crate::solver::{self, IterationInfoRef, Monitor, StepRecord};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

#[derive(Clone, Default)]
pub struct RunOptions {
    /// Progress bar and Newton log on stderr.
    pub progress: bool,
    /// Set to `true` (e.g. by a Ctrl-C handler) to stop after the current iteration.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// Log every Newton iteration, not only converged steps.
    pub verbose: bool,
    /// Continue from the output directory's `checkpoint.json` (the last converged step of an
    /// earlier run of the scenario) instead of starting from the reference state.
    pub resume: bool,
    /// Stop (as if interrupted) once this many increments have converged, counting those of
    /// the run resumed from.
    pub max_steps: Option<usize>,
    /// Replace the run the output directory holds (its files are removed first); without it,
    /// a directory holding another run is refused (see `output::guard`).
    pub overwrite: bool,
    /// Load the plugin libraries the scenario's `plugins` list names (a library runs its code;
    /// without it such a scenario is refused, unless its libraries are loaded already).
    pub allow_scenario_plugins: bool,
}

/// `checkpoint.json`: the solver's state at the last converged step and the run's own
/// history, written atomically after every converged step. Floats are written in their
/// shortest round-trip form and read back exactly, so a resumed run continues digit for digit.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub(crate) struct Checkpoint {
    format: u32,
    tela_version: String,
    pub(crate) scenario_sha256: String,
    pub(crate) state: solver::SolverState,
    probe_rows: Vec<Vec<f64>>,
    /// Nodes of each filament of the model it was written for (checked on resume; absent in
    /// checkpoints of earlier versions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) filament_nodes: Option<Vec<usize>>,
}

/// What [`Checkpoint`] reads, borrowed from the run as it is written (the solver's state of the
/// paper's cell is hundreds of MB: neither it nor its JSON is copied whole).
#[derive(Serialize)]
struct CheckpointRef<'a> {
    format: u32,
    tela_version: &'a str,
    scenario_sha256: &'a str,
    state: &'a solver::SolverState,
    probe_rows: &'a [Vec<f64>],
    #[serde(skip_serializing_if = "Option::is_none")]
    filament_nodes: Option<Vec<usize>>,
}

const CHECKPOINT_FORMAT: u32 = 1;

/// Where a resumed run started.
#[derive(Debug, Clone, Serialize)]
pub struct Resumed {
    /// Converged increments of the run it continues.
    pub step: usize,
    pub stage: String,
    pub lambda: f64,
    /// The scenario hash of the run it continues (differs from `scenario_sha256` when the
    /// scenario was edited in between).
    pub scenario_sha256: String,
}

pub(crate) fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let text =
        crate::limits::read_bounded(path, crate::limits::MAX_CHECKPOINT_BYTES, "checkpoint")?;
    let c: Checkpoint = serde_json::from_str(&text).map_err(|e| {
        Error::Other(format!(
            "{}: not a readable checkpoint (line {}, column {}): {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })?;
    if c.format != CHECKPOINT_FORMAT {
        return Err(Error::Other(format!(
            "{}: checkpoint format {} (this tela reads format {CHECKPOINT_FORMAT})",
            path.display(),
            c.format
        )));
    }
    Ok(c)
}

/// The start of the message of a checkpoint that does not fit the scenario.
const DOES_NOT_FIT: &str = "the checkpoint does not fit this scenario's model";

/// Checks a checkpoint against the scenario's model before anything uses it: the same DOFs
/// and conditions, a stage and an increment of the load case, a λ in [0, 1], finite DOFs, and
/// contact couplings and pairs within the model (`--resume` after an edit that changed the
/// mesh, a checkpoint of another scenario, a hand-edited one). The message says what differs.
fn check_checkpoint(
    c: &Checkpoint,
    model: &Model,
    scenario: &crate::scenario::Scenario,
    stages: &[crate::load::Stage],
    n_tools: usize,
) -> std::result::Result<(), String> {
    let s = &c.state;
    let fits = DOES_NOT_FIT;
    if s.q.len() != model.n_dofs() {
        return Err(format!(
            "{fits}: it holds {} DOFs, the model has {} ({} filaments, {} nodes); was the mesh edited? Run without --resume (with --overwrite) to start again",
            s.q.len(),
            model.n_dofs(),
            model.filaments.len(),
            model.n_nodes()
        ));
    }
    if let Some(nodes) = &c.filament_nodes {
        let here: Vec<usize> = model.filaments.iter().map(|f| f.n_nodes).collect();
        if *nodes != here {
            let first = nodes
                .iter()
                .zip(&here)
                .position(|(a, b)| a != b)
                .unwrap_or(nodes.len().min(here.len()));
            return Err(format!(
                "{fits}: it was written for {} filaments, the model has {}; they differ from filament {first} on ({} nodes then, {} now)",
                nodes.len(),
                here.len(),
                nodes.get(first).map_or("no".into(), |n| n.to_string()),
                here.get(first).map_or("no".into(), |n| n.to_string()),
            ));
        }
    }
    if s.conditions.len() != scenario.conditions.len() {
        return Err(format!(
            "{fits}: it holds the state of {} conditions, the scenario has {}",
            s.conditions.len(),
            scenario.conditions.len()
        ));
    }
    check_progress(s, model, stages)?;
    check_contact(s, model, scenario, n_tools)
}

/// The checkpoint's place in the load case (a step, a stage, λ, an increment) and its DOFs and
/// predictor finite and of the model's size.
fn check_progress(
    s: &solver::SolverState,
    model: &Model,
    stages: &[crate::load::Stage],
) -> std::result::Result<(), String> {
    let fits = DOES_NOT_FIT;
    if s.step == 0 || s.records.is_empty() || s.records.len() != s.step {
        return Err(format!(
            "not a valid checkpoint: increment {} with {} recorded steps (a checkpoint is written after a converged increment, numbered from 1)",
            s.step,
            s.records.len()
        ));
    }
    if s.stage >= stages.len() {
        return Err(format!(
            "{fits}: it is in stage {} (numbered from 0) of a load case with {} stages",
            s.stage,
            stages.len()
        ));
    }
    if !(0.0..=1.0).contains(&s.lambda) {
        return Err(format!(
            "not a valid checkpoint: load factor λ = {} outside [0, 1]",
            s.lambda
        ));
    }
    if !(s.increment.is_finite() && s.increment > 0.0) {
        return Err(format!(
            "not a valid checkpoint: increment size {} (must be positive)",
            s.increment
        ));
    }
    if let Some(d) = s.q.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "not a valid checkpoint: DOF {d} ({}) is not finite",
            model.describe_dof(d)
        ));
    }
    if let Some((dq, _)) = &s.predictor {
        if dq.len() != model.n_dofs() || dq.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "{fits}: its predictor holds {} values, the model has {} DOFs",
                dq.len(),
                model.n_dofs()
            ));
        }
    }
    Ok(())
}

/// The checkpoint's contact pattern and history within the model: DOFs, filaments, lattice
/// images and tools (`n_tools`: the scenario's and the load case's, `LoadCase::tools`).
fn check_contact(
    s: &solver::SolverState,
    model: &Model,
    scenario: &crate::scenario::Scenario,
    n_tools: usize,
) -> std::result::Result<(), String> {
    use crate::contact::element::Pair;
    let fits = DOES_NOT_FIT;
    if let Some(p) = s
        .contact_pairs
        .iter()
        .find(|p| p[0] >= model.n_dofs() || p[1] >= model.n_dofs())
    {
        return Err(format!(
            "{fits}: its contact pattern couples DOFs {} and {}, the model has {} DOFs",
            p[0],
            p[1],
            model.n_dofs()
        ));
    }
    let n_f = model.filaments.len();
    let n_images = 3usize.pow(model.periods.len() as u32);
    let bad_pair = |p: &Pair| {
        match *p {
        Pair::Filaments { a, b, image } => (a >= n_f || b >= n_f || image as usize >= n_images).then(|| {
            let images = if n_images > 1 { format!(" and {n_images} lattice images") } else { String::new() };
            let what = if image == 0 { format!("filaments {a} and {b}") } else { format!("filament {a} and image {image} of filament {b}") };
            format!("{what} (the model has {n_f} filaments{images})")
        }),
        Pair::Tool { filament, tool } => (filament >= n_f || tool >= n_tools).then(|| {
            format!("filament {filament} and tool {tool} (the model has {n_f} filaments and {n_tools} tools)")
        }),
    }
    };
    if let Some(st) = &s.contact {
        if scenario.contact.is_none() {
            return Err(format!(
                "{fits}: it holds a contact history, the scenario has no contact"
            ));
        }
        let pairs = st
            .friction
            .iter()
            .map(|x| &x.0 .0)
            .chain(st.closing.iter().flatten().map(|x| &x.0))
            .chain(st.ratchet.iter().map(|x| &x.0 .0))
            .chain(st.shifts.iter().map(|x| &x.0 .0));
        for p in pairs {
            if let Some(m) = bad_pair(p) {
                return Err(format!("{fits}: its contact history names {m}"));
            }
        }
    }
    Ok(())
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `converged`, `failed` or `interrupted`.
    pub status: String,
    /// Why the run stopped, when it did not converge.
    pub message: Option<String>,
    /// What stopped an interrupted run: `signal` (Ctrl-C, SIGTERM, SIGHUP) or `max_steps`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_by: Option<String>,
    pub title: String,
    pub scenario: String,
    pub scenario_sha256: String,
    pub tela_version: String,
    /// Every plugin library loaded by the run (path, SHA-256, what it registered): with the
    /// scenario's hash, what it takes to reproduce the run.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plugin_libraries: Vec<crate::library::LibraryRecord>,
    pub units: crate::scenario::Units,
    pub filaments: usize,
    pub nodes: usize,
    pub dofs: usize,
    pub free_dofs: usize,
    pub matrix_nnz: usize,
    pub steps: usize,
    pub newton_iterations: usize,
    pub cutbacks: usize,
    /// Set when the run continued an earlier one from its checkpoint (`tela run --resume`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_from: Option<Resumed>,
    /// The finished run this one started from (`start_from`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub started_from: Option<crate::start::StartedFrom>,
    pub final_stage: Option<String>,
    pub final_load_factor: Option<f64>,
    pub final_residual: Option<f64>,
    pub strain_energy: Option<f64>,
    /// Largest stabilisation force on a DOF at the last converged step (`Newton(stabilisation)`;
    /// 0 without): how far the final state is from an unstabilised equilibrium.
    pub final_stabilisation_force: Option<f64>,
    /// The stabilisation's drag ‖c (q − qₙ)‖ at the last converged step relative to
    /// max(‖f_ext‖, ‖reactions‖): the unstabilised residual of the final state (0 without
    /// stabilisation; a stage that ends in equilibrium settles until it is below 10⁻³).
    pub final_drag_ratio: Option<f64>,
    pub wall_time_s: f64,
    /// The process's peak resident memory so far [MB] (Linux's VmHWM; absent elsewhere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_memory_mb: Option<f64>,
    pub threads: usize,
    pub linear_solver: crate::linear::LinearStats,
    pub timings_s: solver::Timings,
    /// Contact figures per converged step (absent without contact).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub contact: Vec<crate::contact::ContactReport>,
    /// Symbolic analyses of the tangent (1 + one per new contact pattern).
    pub pattern_analyses: usize,
    /// Constraint conditions (hierarchical, averaged, periodic): their largest violation at the
    /// last converged state (absent when no condition has constraints).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub constraints: Vec<ConstraintReport>,
    /// Last value of every probe column.
    pub probes: serde_json::Map<String, serde_json::Value>,
    pub files: Vec<PathBuf>,
}

/// The process's peak resident set size [MB] (Linux's VmHWM, kept across
/// [`crate::memory::mark`]'s resets).
pub fn peak_memory_mb() -> Option<f64> {
    crate::memory::peak_mb()
}

/// How well a condition's constraints hold at the end of the run.
#[derive(Debug, Clone, Serialize)]
pub struct ConstraintReport {
    /// `conditions[i] (Plugin)`, with its name if it has one.
    pub condition: String,
    /// Largest |c| [length].
    pub largest_violation: f64,
    /// The same relative to the smallest filament radius.
    pub relative_to_radius: f64,
}

/// Everything a caller (the CLI, a test) may want back.
pub struct RunResult {
    pub summary: Summary,
    pub model: Model,
    /// Last converged DOF vector.
    pub q: Vec<f64>,
    pub records: Vec<StepRecord>,
    /// Probe columns and one row per converged step.
    pub probe_columns: Vec<String>,
    pub probe_rows: Vec<Vec<f64>>,
}

impl RunResult {
    /// The history of one probe column.
    pub fn probe(&self, column: &str) -> Option<Vec<f64>> {
        let i = self.probe_columns.iter().position(|c| c == column)?;
        Some(self.probe_rows.iter().map(|r| r[i]).collect())
    }
    pub fn converged(&self) -> bool {
        self.summary.status == "converged"
    }
}

/// Loads and runs a scenario file, writing into `out`.
pub fn run_file(path: &Path, out: &Path, opts: &RunOptions) -> Result<RunResult> {
    let loaded = load_allowing(path, opts.allow_scenario_plugins)?;
    run(loaded, out, opts)
}

struct RunMonitor<'a> {
    model: &'a Model,
    out: &'a Path,
    writers: Vec<Box<dyn OutputWriter>>,
    probes: &'a [Box<dyn crate::probe::Probe>],
    columns: Vec<String>,
    rows: Vec<Vec<f64>>,
    records: Vec<StepRecord>,
    condition_dofs: Vec<(Option<String>, Vec<usize>)>,
    last_reactions: Vec<f64>,
    bar: Option<ProgressBar>,
    log_plain: bool,
    interrupt: Option<Arc<AtomicBool>>,
    verbose: bool,
    tool_labels: Vec<Option<String>>,
    hash: String,
    max_steps: Option<usize>,
    /// `history.csv`, open for appending.
    history: Option<std::fs::File>,
    units: crate::scenario::Units,
    tools: &'a [Box<dyn crate::contact::RigidTool>],
    stage_names: Vec<String>,
}

impl RunMonitor<'_> {
    fn log(&self, line: String) {
        if self.bar.is_none() && !self.verbose {
            return;
        }
        match &self.bar {
            Some(b) if !self.log_plain => b.println(line),
            _ => eprintln!("{line}"),
        }
    }

    /// Writes `history.csv` with its header and the rows so far (those of the run resumed
    /// from), atomically, then keeps it open to append one row per converged step.
    fn start_history(&mut self) -> Result<()> {
        let mut s = String::new();
        let header = [
            "step",
            "stage",
            "load_factor",
            "iterations",
            "residual",
            "energy",
        ];
        let fields: Vec<&str> = header
            .iter()
            .copied()
            .chain(self.columns.iter().map(String::as_str))
            .collect();
        s.push_str(&csv_line(&fields));
        for (r, row) in self.records.iter().zip(&self.rows) {
            s.push_str(&history_row(r, row));
        }
        let path = self.out.join("history.csv");
        write_atomic(&path, s.as_bytes())?;
        self.history = Some(
            std::fs::OpenOptions::new()
                .append(true)
                .open(&path)
                .map_err(|e| Error::io(&path, e))?,
        );
        Ok(())
    }

    /// Appends the last converged step's row to `history.csv`.
    fn append_history(&mut self) -> Result<()> {
        use std::io::Write;
        let (Some(r), Some(row)) = (self.records.last(), self.rows.last()) else {
            return Ok(());
        };
        let line = history_row(r, row);
        let path = self.out.join("history.csv");
        if let Some(f) = &mut self.history {
            f.write_all(line.as_bytes())
                .and_then(|()| f.flush())
                .map_err(|e| Error::io(&path, e))?;
        }
        Ok(())
    }
}

impl Monitor for RunMonitor<'_> {
    fn prepared(&mut self, condition_dofs: &[(Option<String>, Vec<usize>)]) {
        self.condition_dofs = condition_dofs.to_vec();
    }
    fn stage_started(&mut self, index: usize, stage: &crate::load::Stage) {
        if let Some(b) = &self.bar {
            b.set_position(0);
            b.set_prefix(format!("stage {} '{}'", index + 1, stage.name));
        }
    }
    fn iteration(&mut self, info: &IterationInfoRef) {
        if self.verbose {
            self.log(format!(
                "    step {} λ={:.5} iteration {:>2}  |r|={:.3e}  ref={:.3e}  energy norm₀={:.3e}  applied {:.2e}·{:.2e}{}  largest {:.2e} at {}",
                info.step,
                info.lambda,
                info.iteration,
                info.residual,
                info.reference,
                info.energy_norm,
                info.applied.0,
                info.applied.1,
                match info.linear {
                    Some((n, res)) => format!("  Krylov {n} to {res:.1e}"),
                    None => String::new(),
                },
                info.largest.1,
                self.model.describe_dof(info.largest.0)
            ));
        }
        if let Some(b) = &self.bar {
            b.set_position((info.lambda * 1000.0) as u64);
            b.set_message(format!(
                "step {} λ={:.4} it {} |r|={:.2e} (ref {:.2e})",
                info.step, info.lambda, info.iteration, info.residual, info.reference
            ));
        }
    }
    fn cutback(&mut self, stage: &str, from: f64, to: f64, reason: &str) {
        if from == to {
            // A settling increment's pseudo-time step cut back.
            self.log(format!(
                "  a settling increment of '{stage}' tried again with ten times its drag ({reason})"
            ));
            return;
        }
        self.log(format!(
            "  cut-back in '{stage}': λ {from:.5} → {to:.5} ({reason})"
        ));
    }
    fn settling(&mut self, stage: &str, ratio: f64) {
        self.log(format!(
            "  '{stage}' ends with a stabilisation drag of {ratio:.2e} of the reactions: settling at λ = 1"
        ));
    }
    fn rested(&mut self, stage: &str, step: usize, passes: usize, ratio: f64) {
        if self.verbose {
            self.log(format!(
                "  step {step} of '{stage}': {passes} passes at its load, drag {ratio:.2e} of the reactions{}",
                if ratio > 1e-3 { " (not at rest)" } else { "" }
            ));
        }
    }
    fn new_pairs(&mut self, stage: &str, step: usize, found: crate::contact::engine::NewContacts) {
        self.log(format!(
            "  step {step} of '{stage}': {} pairs in contact where its elements did not look (joined), {} whose zones slid away from their elements (replaced); Newton goes on",
            found.joined, found.replaced
        ));
        if let (true, Some(m)) = (self.verbose, found.most_moved) {
            let between = pair_names(self.model, &m.pair, &self.tool_labels);
            self.log(format!(
                "           most moved: {between} at ({:.4}, {:.4}, {:.4}), a fresh element at gap {:.4} r where the increment's were at {:.4} r",
                m.at.x, m.at.y, m.at.z, m.fresh_gap, m.kept_gap
            ));
        }
    }
    fn settled(&mut self, stage: &str, at_rest: bool, failed: Option<&str>) {
        self.log(match (at_rest, failed) {
            (true, _) => format!("  '{stage}' at rest"),
            (false, None) => format!(
                "  '{stage}' not at rest after the settling increments allowed: kept as it is (summary.json: final_drag_ratio)"
            ),
            (false, Some(reason)) => format!(
                "  a settling increment of '{stage}' did not converge ({reason}): kept the last equilibrium (summary.json: final_drag_ratio)"
            ),
        });
    }
    fn augmentation(
        &mut self,
        stage: &str,
        pass: usize,
        penetration: f64,
        shifted: usize,
        failed: Option<&str>,
    ) {
        self.log(match failed {
            None => format!(
                "  augmentation {pass} at the end of '{stage}': deepest penetration {:.3} % r, {shifted} elements shifted",
                100.0 * penetration
            ),
            Some(reason) => format!(
                "  augmentation {pass} at the end of '{stage}' did not converge ({reason}): kept the last equilibrium, deepest penetration {:.3} % r",
                100.0 * penetration
            ),
        });
    }
    fn converged(
        &mut self,
        rec: &StepRecord,
        q: &[f64],
        reactions: &[f64],
        contact: &[ContactElement],
    ) -> Result<()> {
        let cx = ProbeContext {
            model: self.model,
            q,
            reactions,
            condition_dofs: &self.condition_dofs,
            energy: rec.energy,
            contact,
            tool_labels: &self.tool_labels,
        };
        let mut row = Vec::with_capacity(self.columns.len());
        for p in self.probes {
            p.sample(&cx, &mut row);
        }
        self.rows.push(row);
        self.records.push(rec.clone());
        self.last_reactions = reactions.to_vec();
        let frame = Frame {
            model: self.model,
            record: rec,
            q,
            reactions,
            contact,
            penetration: None,
            last: false,
            units: &self.units,
            tools: self.tools,
            stages: &self.stage_names,
        };
        for w in &mut self.writers {
            w.write(&frame)?;
        }
        self.append_history()?;
        write_state(&self.out.join("state.bin"), rec, q)?;
        self.log(format!(
            "step {:>4}  {:<12} λ={:.5}  {:>2} iterations  |r|={:.3e}  energy={:.6e}",
            rec.step, rec.stage_name, rec.lambda, rec.iterations, rec.residual, rec.energy
        ));
        if self.verbose {
            if let Some(line) = deepest_contact(self.model, q, contact, &self.tool_labels) {
                self.log(line);
            }
        }
        Ok(())
    }
    fn interrupted(&self) -> bool {
        self.interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
            || self
                .max_steps
                .is_some_and(|m| self.records.last().map_or(0, |r| r.step) >= m)
    }
    fn wants_checkpoints(&self) -> bool {
        true
    }
    fn checkpoint(&mut self, state: &solver::SolverState) -> Result<()> {
        let c = CheckpointRef {
            format: CHECKPOINT_FORMAT,
            tela_version: crate::VERSION,
            scenario_sha256: &self.hash,
            state,
            probe_rows: &self.rows,
            filament_nodes: Some(self.model.filaments.iter().map(|f| f.n_nodes).collect()),
        };
        write_atomic_with(&self.out.join("checkpoint.json"), |w| {
            serde_json::to_writer(w, &c).map_err(std::io::Error::from)
        })
    }
}

/// One RFC 4180 record: fields joined by commas, a field holding a comma, a quote or a line
/// break enclosed in quotes with its quotes doubled; CRLF-free (`\n` ends the record, which
/// RFC 4180 readers accept).
pub fn csv_line<S: AsRef<str>>(fields: &[S]) -> String {
    let mut s = String::new();
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let f = f.as_ref();
        if f.contains([',', '"', '\n', '\r']) {
            s.push('"');
            s.push_str(&f.replace('"', "\"\""));
            s.push('"');
        } else {
            s.push_str(f);
        }
    }
    s.push('\n');
    s
}

/// A row of `history.csv`.
fn history_row(r: &StepRecord, row: &[f64]) -> String {
    let mut fields = vec![
        r.step.to_string(),
        r.stage_name.clone(),
        format!("{:.12e}", r.lambda),
        r.iterations.to_string(),
        format!("{:.6e}", r.residual),
        format!("{:.12e}", r.energy),
    ];
    fields.extend(row.iter().map(|v| format!("{v:.12e}")));
    csv_line(&fields)
}

/// "'weft0.1.f0' and 'warp1.13.f4'", "'warp0.10.f2' and tool punch": what a contact is between.
fn pair_names(
    model: &Model,
    pair: &crate::contact::element::Pair,
    tool_labels: &[Option<String>],
) -> String {
    use crate::contact::element::Pair;
    let name = |f: usize| model.filaments[f].name.as_str();
    match *pair {
        Pair::Filaments { a, b, .. } => format!("'{}' and '{}'", name(a), name(b)),
        Pair::Tool { filament, tool } => format!(
            "'{}' and tool {}",
            name(filament),
            tool_labels
                .get(tool)
                .and_then(|l| l.clone())
                .unwrap_or_else(|| tool.to_string())
        ),
    }
}

/// "deepest penetration …" of a converged step: where the largest −g/r is, between what, along
/// which normal (the verbose log's pointer to the pair a separation has not yet resolved).
fn deepest_contact(
    model: &Model,
    q: &[f64],
    contact: &[ContactElement],
    tool_labels: &[Option<String>],
) -> Option<String> {
    let el = contact
        .iter()
        .filter(|e| e.gap < 0.0)
        .max_by(|a, b| (-a.gap / a.scale.radius).total_cmp(&(-b.gap / b.scale.radius)))?;
    let between = pair_names(model, &el.pair, tool_labels);
    let x = el.a.position(q);
    let shift = if el.shift > 0.0 {
        format!(", augmented shift {:.3} r", el.shift / el.scale.radius)
    } else {
        String::new()
    };
    Some(format!(
        "           deepest penetration {:.3} r between {between} at ({:.4}, {:.4}, {:.4}), normal ({:.3}, {:.3}, {:.3}), force {:.3e}{shift}",
        -el.gap / el.scale.radius,
        x.x,
        x.y,
        x.z,
        el.normal.x,
        el.normal.y,
        el.normal.z,
        el.normal_force
    ))
}

/// The last converged state: a small header (magic, step, stage, λ, length) then the DOF
/// values, little-endian f64. Written atomically at every converged step.
fn write_state(path: &Path, rec: &StepRecord, q: &[f64]) -> Result<()> {
    let mut b = Vec::with_capacity(8 * (q.len() + 5));
    b.extend_from_slice(b"TELASTAT");
    b.extend_from_slice(&(rec.step as u64).to_le_bytes());
    b.extend_from_slice(&(rec.stage as u64).to_le_bytes());
    b.extend_from_slice(&rec.lambda.to_le_bytes());
    b.extend_from_slice(&(q.len() as u64).to_le_bytes());
    for v in q {
        b.extend_from_slice(&v.to_le_bytes());
    }
    write_atomic(path, &b)
}

/// A run's inputs once checked, before its solve: the scenario with its load case's tools
/// placed, its model and stages, the checkpoint it resumes and the finished run it starts from.
/// It holds the output directory's lock for the whole run.
struct Setup {
    scenario: crate::scenario::Scenario,
    path: PathBuf,
    hash: String,
    text: String,
    model: Model,
    stages: Vec<crate::load::Stage>,
    names: Vec<String>,
    columns: Vec<String>,
    tool_labels: Vec<Option<String>>,
    checkpoint: Option<Checkpoint>,
    started: Option<crate::start::StartState>,
    /// Index of the first tool the load case placed (after the scenario's own).
    first_tool: usize,
    _guard: crate::output::guard::DirGuard,
}

impl Setup {
    /// Prepares the scenario, refuses what the solver would refuse before the output directory
    /// is touched, takes the directory, reads the checkpoint and the start run, places the load
    /// case's tools, and writes the scenario and the tools as run (for `tela post`, which
    /// rebuilds the model and the tools from them).
    fn new(loaded: Loaded, out: &Path, opts: &RunOptions) -> Result<Self> {
        let Loaded {
            mut scenario,
            path,
            hash,
            text,
        } = loaded;
        let at = |e: Error| e.in_scenario(&path, &text);
        let crate::scenario::Prepared {
            model,
            stages,
            columns,
            tool_labels,
            start: start_run,
            first_stage,
            ..
        } = scenario.prepare().map_err(at)?;
        let names: Vec<String> = stages.iter().map(|s| s.name.clone()).collect();
        if !model.bodies.is_empty() {
            crate::solver::preflight::held(&model, &scenario.conditions, &names).map_err(at)?;
        }
        let guard = crate::output::guard::DirGuard::acquire(out, opts.resume, opts.overwrite)?;
        let checkpoint = match opts.resume {
            true => Some(resume_checkpoint(
                out,
                (&model, &scenario, &stages),
                tool_labels.len(),
                &path,
                &hash,
            )?),
            false => None,
        };
        // The finished run this one starts from (also when resuming: the load case places its
        // tools from the start state).
        let started = match &start_run {
            Some(st) => Some(
                crate::start::read_start(&scenario, st, &model, &stages, first_stage)
                    .map_err(at)?,
            ),
            None => None,
        };
        let first_tool = scenario.contact.as_ref().map_or(0, |c| c.tools.len());
        let load_tools = scenario
            .load
            .tools(&crate::load::LoadContext {
                model: &model,
                q: started.as_ref().map_or(&model.reference, |s| &s.state.q),
                stages: &names,
                first_tool,
                units: &scenario.units,
            })
            .map_err(|e| Error::model(format!("load ({}): {e}", scenario.load.plugin_name())))
            .map_err(at)?;
        if let Some(c) = &mut scenario.contact {
            c.tools.extend(load_tools);
        }
        write_atomic(
            &out.join(crate::output::guard::SCENARIO_COPY),
            text.as_bytes(),
        )?;
        let tools = scenario.contact.as_ref().map_or(&[][..], |c| &c.tools[..]);
        write_atomic(
            &out.join(crate::output::guard::TOOLS),
            crate::scenario::fragment_to_ron(tools).as_bytes(),
        )?;
        Ok(Self {
            scenario,
            path,
            hash,
            text,
            model,
            stages,
            names,
            columns,
            tool_labels,
            checkpoint,
            started,
            first_tool,
            _guard: guard,
        })
    }

    /// What the load case's writers see.
    fn load_context(&self) -> crate::load::LoadContext<'_> {
        crate::load::LoadContext {
            model: &self.model,
            q: self
                .started
                .as_ref()
                .map_or(&self.model.reference, |s| &s.state.q),
            stages: &self.names,
            first_tool: self.first_tool,
            units: &self.scenario.units,
        }
    }

    fn tools(&self) -> &[Box<dyn crate::contact::RigidTool>] {
        self.scenario
            .contact
            .as_ref()
            .map_or(&[][..], |c| &c.tools[..])
    }

    /// The run's monitor, its history and probe rows resumed from the checkpoint.
    fn monitor<'a>(&'a self, out: &'a Path, opts: &RunOptions) -> Result<RunMonitor<'a>> {
        let writers = open_writers(
            &self.scenario,
            &self.load_context(),
            out,
            self.checkpoint.as_ref(),
        )?;
        let mut monitor = RunMonitor {
            model: &self.model,
            out,
            writers,
            probes: &self.scenario.probes,
            columns: self.columns.clone(),
            rows: Vec::new(),
            records: Vec::new(),
            condition_dofs: Vec::new(),
            last_reactions: vec![0.0; self.model.n_dofs()],
            bar: opts.progress.then(progress_bar),
            log_plain: !std::io::stderr().is_terminal(),
            interrupt: opts.interrupt.clone(),
            verbose: opts.verbose,
            tool_labels: self.tool_labels.clone(),
            hash: self.hash.clone(),
            max_steps: opts.max_steps,
            history: None,
            units: self.scenario.units.clone(),
            tools: self.tools(),
            stage_names: self.names.clone(),
        };
        if let Some(c) = &self.checkpoint {
            monitor.records = c.state.records.clone();
            monitor.rows = c.probe_rows.clone();
        }
        monitor.start_history()?;
        Ok(monitor)
    }

    /// `summary.json`'s content for a solve that ended with `outcome`.
    fn summary(
        &self,
        monitor: &RunMonitor,
        outcome: &solver::SolveOutcome,
        files: Vec<PathBuf>,
        opts: &RunOptions,
        start: Instant,
    ) -> Summary {
        let (status, message, stopped_by) =
            run_status(&outcome.status, opts, &self.text, &self.path);
        let last = monitor.records.last();
        let mut probes = serde_json::Map::new();
        if let Some(row) = monitor.rows.last() {
            for (c, v) in self.columns.iter().zip(row) {
                probes.insert(c.clone(), serde_json::json!(v));
            }
        }
        let model = &self.model;
        let scenario = &self.scenario;
        Summary {
            status,
            message,
            stopped_by,
            title: scenario.title.clone(),
            scenario: self.path.display().to_string(),
            scenario_sha256: self.hash.clone(),
            tela_version: crate::VERSION.to_string(),
            plugin_libraries: crate::library::loaded(),
            units: scenario.units.clone(),
            filaments: model.filaments.len(),
            nodes: model.n_nodes(),
            dofs: model.n_dofs(),
            free_dofs: outcome.n_free,
            matrix_nnz: outcome.nnz,
            steps: monitor.records.len(),
            newton_iterations: outcome.iterations,
            cutbacks: outcome.cutbacks,
            resumed_from: self.checkpoint.as_ref().map(|c| Resumed {
                step: c.state.step,
                stage: self
                    .stages
                    .get(c.state.stage)
                    .map_or(String::new(), |s| s.name.clone()),
                lambda: c.state.lambda,
                scenario_sha256: c.scenario_sha256.clone(),
            }),
            started_from: self.started.as_ref().map(|s| s.info.clone()),
            final_stage: last.map(|r| r.stage_name.clone()),
            final_load_factor: last.map(|r| r.lambda),
            final_residual: last.map(|r| r.residual),
            strain_energy: last.map(|r| r.energy),
            final_stabilisation_force: last.map(|r| r.stabilisation_force),
            final_drag_ratio: last.map(|r| {
                if r.drag > 0.0 {
                    r.drag / r.reference
                } else {
                    0.0
                }
            }),
            wall_time_s: start.elapsed().as_secs_f64(),
            peak_memory_mb: peak_memory_mb(),
            threads: rayon::current_num_threads(),
            linear_solver: outcome.linear.clone(),
            timings_s: outcome.timings.clone(),
            contact: outcome.contact.clone(),
            pattern_analyses: outcome.analyses,
            constraints: constraint_reports(model, scenario, &self.names, last, &outcome.q),
            probes,
            files,
        }
    }
}

/// Runs a loaded scenario.
pub fn run(loaded: Loaded, out: &Path, opts: &RunOptions) -> Result<RunResult> {
    let start = Instant::now();
    let setup = Setup::new(loaded, out, opts)?;
    let at = |e: Error| e.in_scenario(&setup.path, &setup.text);
    let mut monitor = setup.monitor(out, opts)?;
    let scenario = &setup.scenario;
    let mut engine = match &scenario.contact {
        Some(c) => Some(
            ContactEngine::new(
                c,
                scenario.material.axial_modulus(),
                &setup.model,
                &setup.names,
            )
            .map_err(at)?,
        ),
        None => None,
    };
    let outcome = solver::solve(
        &setup.model,
        &scenario.conditions,
        &setup.stages,
        &scenario.solver,
        engine.as_mut(),
        &mut monitor,
        setup
            .checkpoint
            .as_ref()
            .map(|c| &c.state)
            .or(setup.started.as_ref().map(|s| &s.state)),
    )
    .map_err(at)?;
    if let Some(b) = &monitor.bar {
        b.finish_and_clear();
    }
    write_last_frame(
        &mut monitor,
        engine.as_ref(),
        &outcome,
        &scenario.units,
        &setup.names,
    )?;
    let mut files = vec![
        PathBuf::from("summary.json"),
        PathBuf::from("history.csv"),
        PathBuf::from("state.bin"),
        PathBuf::from("checkpoint.json"),
        PathBuf::from(crate::output::guard::SCENARIO_COPY),
        PathBuf::from(crate::output::guard::TOOLS),
    ];
    for w in &mut monitor.writers {
        w.finish()?;
        files.extend(w.files());
    }
    let summary = setup.summary(&monitor, &outcome, files, opts, start);
    let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::Other(e.to_string()))?;
    write_atomic(&out.join("summary.json"), json.as_bytes())?;
    let records = std::mem::take(&mut monitor.records);
    let rows = std::mem::take(&mut monitor.rows);
    drop(monitor);
    drop(engine);
    let Setup { model, columns, .. } = setup;
    Ok(RunResult {
        summary,
        model,
        q: outcome.q,
        records,
        probe_columns: columns,
        probe_rows: rows,
    })
}

/// The run's progress bar (`--progress`): elapsed time, a bar of the run's steps, the last
/// step's message.
fn progress_bar() -> ProgressBar {
    let b = ProgressBar::new(1000);
    b.set_style(
        ProgressStyle::with_template("{prefix} [{elapsed_precise}] {bar:30} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    b
}

/// The checkpoint of the run in `out`, to resume: checked against the model, the scenario and
/// its stages; a scenario changed since it was written is said and used as it is.
fn resume_checkpoint(
    out: &Path,
    (model, scenario, stages): (&Model, &crate::scenario::Scenario, &[crate::load::Stage]),
    n_tools: usize,
    path: &Path,
    hash: &str,
) -> Result<Checkpoint> {
    let c = read_checkpoint(&out.join("checkpoint.json"))?;
    check_checkpoint(&c, model, scenario, stages, n_tools)
        .map_err(|m| Error::Other(format!("{}: {m}", out.join("checkpoint.json").display())))?;
    if c.scenario_sha256 != hash {
        eprintln!(
            "warning: {} is not the scenario the checkpoint was written with (sha256 {} then, {} now); resuming with it as it is",
            path.display(),
            &c.scenario_sha256[..12.min(c.scenario_sha256.len())],
            &hash[..12.min(hash.len())]
        );
    }
    Ok(c)
}

/// The load case's writers, then the outputs', each resumed from the checkpoint's records.
fn open_writers(
    scenario: &crate::scenario::Scenario,
    load_cx: &crate::load::LoadContext,
    out: &Path,
    checkpoint: Option<&Checkpoint>,
) -> Result<Vec<Box<dyn OutputWriter>>> {
    let mut writers = Vec::new();
    for w in scenario.load.writers(load_cx, out)? {
        writers.push(w);
    }
    for o in &scenario.outputs {
        writers.push(o.open(out, load_cx.model)?);
    }
    if let Some(c) = checkpoint {
        for w in &mut writers {
            w.resume(&c.state.records)?;
        }
    }
    Ok(writers)
}

/// The last converged frame, always in the series whatever `every` says. Its contact is the
/// engine's: the converged increment's elements, or, for a run stopped inside an increment,
/// the contact detected again at the last converged state (`ContactEngine::show_converged`).
fn write_last_frame(
    monitor: &mut RunMonitor,
    engine: Option<&ContactEngine>,
    outcome: &solver::SolveOutcome,
    units: &crate::scenario::Units,
    stages: &[String],
) -> Result<()> {
    let Some(rec) = monitor.records.last().cloned() else {
        return Ok(());
    };
    let reactions = std::mem::take(&mut monitor.last_reactions);
    let frame = Frame {
        model: monitor.model,
        record: &rec,
        q: &outcome.q,
        reactions: &reactions,
        contact: engine.map_or(&[][..], |e| &e.elements[..]),
        penetration: outcome.detected_penetration.map(|detected| Penetration {
            elements: outcome
                .contact
                .last()
                .map_or(0.0, |r| r.max_penetration_ratio),
            detected,
        }),
        last: true,
        units,
        tools: monitor.tools,
        stages,
    };
    for w in &mut monitor.writers {
        w.write(&frame)?;
    }
    Ok(())
}

/// `summary.json`'s status, message and what stopped an interrupted run (`signal` or
/// `max_steps`). A solver's failure names the load case's place in the scenario.
fn run_status(
    status: &Result<()>,
    opts: &RunOptions,
    text: &str,
    path: &Path,
) -> (String, Option<String>, Option<String>) {
    match status {
        Ok(()) => ("converged".to_string(), None, None),
        Err(e @ Error::Interrupted { .. }) => {
            let by_signal = opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::SeqCst));
            let why = if by_signal {
                e.to_string()
            } else {
                format!(
                    "{e} (--max-steps {}: continue with --resume)",
                    opts.max_steps.unwrap_or(0)
                )
            };
            let by = if by_signal { "signal" } else { "max_steps" };
            ("interrupted".to_string(), Some(why), Some(by.to_string()))
        }
        Err(e @ Error::Solver { .. }) => {
            // The stage it names is the load case's: where the scenario writes it.
            let at = crate::scenario::locate(text, "load").map_or(String::new(), |(l, c)| {
                format!(" (the load case: {}:{l}:{c})", path.display())
            });
            ("failed".to_string(), Some(format!("{e}{at}")), None)
        }
        Err(e) => ("failed".to_string(), Some(e.to_string()), None),
    }
}

/// Each condition's largest violation at the last converged state (at the start if none).
fn constraint_reports(
    model: &Model,
    scenario: &crate::scenario::Scenario,
    stages: &[String],
    last: Option<&StepRecord>,
    q: &[f64],
) -> Vec<ConstraintReport> {
    let rmin = model.smallest_radius();
    let ls = match last {
        Some(r) => crate::bc::LoadState {
            stage: r.stage,
            stage_name: &r.stage_name,
            lambda: r.lambda,
        },
        None => crate::bc::LoadState {
            stage: 0,
            stage_name: &stages[0],
            lambda: 0.0,
        },
    };
    let cx = crate::bc::BcContext { model, stages };
    scenario
        .conditions
        .iter()
        .enumerate()
        .filter_map(|(i, c)| {
            let v = c.violation(&cx, &ls, q)?;
            let label = c.label().map_or(String::new(), |l| format!(" '{l}'"));
            Some(ConstraintReport {
                condition: format!("conditions[{i}] ({}){label}", c.plugin_name()),
                largest_violation: v,
                relative_to_radius: v / rmin,
            })
        })
        .collect()
}

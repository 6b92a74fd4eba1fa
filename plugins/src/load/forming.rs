//! Forming by rigid tools (paper §5, Figures 12–13): a punch and a die — any rigid tools, built
//! from planes and (parts of) cylinders with `Composite` — placed against the cell the run
//! starts from and moved along prescribed paths, so that the cell is bent and compressed.
//!
//! Each tool is written in coordinates whose origin is the start state's `Top` (the middle of
//! the filaments' extent in x and y, at the highest point of any section, as
//! `TransverseCompression` places its top plane), its `Bottom` (the lowest point) or the model's
//! `Origin`. Its `path` lists its displacement at the end of each of the load case's stages:
//! within a stage it moves linearly from the previous point (the origin before the first) to
//! the stage's; a path shorter than the stages holds its last point. A tool's own motions
//! (a `Composite`'s and its parts' `translation`) are added to the path. Contact with the tools
//! is the scenario's law, friction included: the slip sees the tool's whole motion
//! (`RigidTool::motion`).
//!
//! History (`forming.csv`, a row per converged step, rewritten atomically; at the end
//! `forming.svg` / `.png`): per tool its displacement along the path (`<tool>.dx`, `.dy`,
//! `.dz`) and the force of the filaments on it (`<tool>.Fx`, `.Fy`, `.Fz`: normal and friction
//! forces of its contact elements), and `max_penetration` (largest −g/r of every contact
//! element). The plot draws each tool's z-force against the travel of the first moving tool.

use std::path::{Path, PathBuf};
use tela_core::contact::element::Pair;
use tela_core::contact::RigidTool;
use tela_core::load::LoadContext;
use tela_core::output::{write_atomic, Frame, OutputWriter};
use tela_core::prelude::*;

use super::ramp::{Sequence, StageDef};
use super::transverse_compression::extreme_heights;
use crate::post::plot::{write_panels, Panel};
use crate::tool::PathTool;

/// Where a tool's coordinates have their origin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Place {
    /// The middle of the cell's extent in x and y, at its highest section point (default).
    #[default]
    Top,
    /// The middle of the cell's extent in x and y, at its lowest section point.
    Bottom,
    /// The model's origin.
    Origin,
}

/// One tool of the forming.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormingTool {
    /// Name (for probes: `ToolReaction(tool: "punch")`, and the history's columns).
    pub name: String,
    /// The tool's surfaces, in coordinates whose origin is `place`: `RigidPlane`,
    /// `RigidCylinder`, `RigidRectangle`, `RigidCylinderSector`, or a `Composite` of them.
    pub tool: Box<dyn RigidTool>,
    /// Origin of the tool's coordinates: `Top` (default), `Bottom` or `Origin`.
    #[serde(default)]
    pub place: Place,
    /// Displacement at the end of each of the load case's stages [length] (empty: fixed).
    #[serde(default)]
    pub path: Vec<[f64; 3]>,
}

/// Forming between rigid tools (a punch and a die) moved along prescribed paths over the
/// load case's stages; writes `forming.csv` (each tool's displacement and force per step) and
/// `forming.svg`/`.png`. Needs `contact: (law: …)`; the tools are named for probes.
#[derive(Debug, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Forming {
    /// The tools: `[(name: "punch", tool: RigidCylinder(…), place: Top, path: [(0, 0, -0.2)])]`.
    pub tools: Vec<FormingTool>,
    /// The stages, as `Sequence`'s: `[(name: "press", increments: 10)]`.
    pub stages: Vec<StageDef>,
    /// Increments of a release before the tools move (default 2; 0: none), as the
    /// compression's: the start state is another run's end, an equilibrium of that run's
    /// conditions and contact elements, not of these — the contact detected again at the same
    /// state is out of balance by up to a few times the reactions (the 2 × 2 × 7 cell's relaxed
    /// state: 3.5 N against 0.6 N), which no cut-back of the tools' first step removes. With the
    /// tools in place and the stage's drag (`release_stabilisation`), the cell comes to rest
    /// under this scenario's conditions and contact first. Its steps are rows of
    /// `forming.csv` with the tools at the start of their paths.
    #[serde(default = "d_release")]
    pub release: usize,
    /// The release's stabilisation (× E r_min, as `Newton(stabilisation)`; default 10⁻⁶, the
    /// compression's), held over the release; its increments come to rest at the end.
    #[serde(default = "d_release_stabilisation")]
    pub release_stabilisation: f64,
}

fn d_release() -> usize {
    2
}
fn d_release_stabilisation() -> f64 {
    1e-6
}

/// The release stage's name.
pub const RELEASE: &str = "release";

impl Validate for Forming {
    fn validate(&self) -> Result<(), ParamError> {
        Sequence {
            stages: self.stages.clone(),
        }
        .validate()?;
        if self.tools.is_empty() {
            return Err(ParamError::new("tools", "needs at least one tool"));
        }
        if !(self.release_stabilisation > 0.0 && self.release_stabilisation.is_finite()) {
            return Err(ParamError::new(
                "release_stabilisation",
                format!(
                    "must be a positive finite factor, got {}",
                    self.release_stabilisation
                ),
            ));
        }
        if self.release > 0 {
            if let Some(i) = self.stages.iter().position(|s| s.name == RELEASE) {
                return Err(ParamError::new(
                    format!("stages[{i}].name"),
                    format!("'{RELEASE}' is the release's (set `release: 0` to name a stage so)"),
                ));
            }
        }
        for (i, t) in self.tools.iter().enumerate() {
            if self.tools[..i].iter().any(|o| o.name == t.name) {
                return Err(ParamError::new(
                    format!("tools[{i}].name"),
                    format!("'{}' is used twice", t.name),
                ));
            }
            if t.path.len() > self.stages.len() {
                return Err(ParamError::new(
                    format!("tools[{i}].path"),
                    format!(
                        "{} points for {} stages (one point per stage)",
                        t.path.len(),
                        self.stages.len()
                    ),
                ));
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, Forming);

/// The start state's `Top` and `Bottom` points.
fn anchors(model: &Model, q: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
    let (mut lo, mut hi) = (
        Vector3::repeat(f64::INFINITY),
        Vector3::repeat(f64::NEG_INFINITY),
    );
    for n in 0..model.n_filament_nodes() {
        let x = model.position(q, n);
        lo = lo.inf(&x);
        hi = hi.sup(&x);
    }
    let (zlo, zhi) = extreme_heights(model, q);
    let mid = (lo + hi) * 0.5;
    (
        Vector3::new(mid.x, mid.y, zhi),
        Vector3::new(mid.x, mid.y, zlo),
    )
}

impl LoadCase for Forming {
    /// The release (tools in place, held drag, at rest), then `Sequence`'s stages; their
    /// crossings sampled for loading (`Stage::crossing_sampling`): yarns pressed round the
    /// tools slide along those they cross.
    fn stages(&self) -> Vec<Stage> {
        let mut stages = Vec::new();
        if self.release > 0 {
            let c = self.release_stabilisation;
            let mut release = Stage::fixed(RELEASE, self.release, Default::default());
            release.stabilisation = Some((c, c));
            stages.push(release);
        }
        stages.extend(
            Sequence {
                stages: self.stages.clone(),
            }
            .stages(),
        );
        for s in &mut stages {
            s.crossing_sampling = Some(tela_core::contact::beams::LOADING_CROSSING_SAMPLING);
            // The tools' forces are a curve of equilibria: a stage's drag, if it has one,
            // holds only what floats while Newton looks for the step's equilibrium.
            s.increments_at_rest = true;
        }
        stages
    }
    fn tools(&self, cx: &LoadContext) -> Result<Vec<Box<dyn RigidTool>>> {
        let (top, bottom) = anchors(cx.model, cx.q);
        self.tools
            .iter()
            .map(|t| {
                // The tool, read again from its RON: a load case's tools are moved into the
                // run's contact settings, and the parameters stay as written.
                let ron = tela_core::scenario::fragment_to_ron(&t.tool);
                let inner: Box<dyn RigidTool> = tela_core::scenario::parse_fragment(&ron)
                    .map_err(|e| Error::model(format!("tools '{}': {e}", t.name)))?;
                let origin = match t.place {
                    Place::Top => top,
                    Place::Bottom => bottom,
                    Place::Origin => Vector3::zeros(),
                };
                let path = self
                    .stages
                    .iter()
                    .zip(
                        t.path
                            .iter()
                            .chain(std::iter::repeat(t.path.last().unwrap_or(&[0.0; 3]))),
                    )
                    .map(|(s, p)| (s.name.clone(), *p))
                    .collect();
                Ok(Box::new(PathTool {
                    name: Some(t.name.clone()),
                    tool: inner,
                    origin: origin.into(),
                    path,
                }) as Box<dyn RigidTool>)
            })
            .collect()
    }
    fn writers(&self, cx: &LoadContext, dir: &Path) -> Result<Vec<Box<dyn OutputWriter>>> {
        let tools = self.tools(cx)?;
        Ok(vec![Box::new(HistoryWriter {
            dir: dir.to_path_buf(),
            names: self.tools.iter().map(|t| t.name.clone()).collect(),
            first_tool: cx.first_tool,
            tools,
            stages: cx.stages.to_vec(),
            units: (cx.units.length.clone(), cx.units.force.clone()),
            rows: Vec::new(),
            written: false,
        })])
    }
    fn series(&self) -> Vec<String> {
        ["forming.csv", "forming.svg", "forming.png"]
            .map(String::from)
            .to_vec()
    }
}

/// One row of the history: step, λ, then per tool (dx, dy, dz, Fx, Fy, Fz), then the deepest
/// penetration.
#[derive(Debug, Clone, PartialEq)]
pub struct FormingRow {
    pub step: usize,
    pub stage: String,
    pub lambda: f64,
    /// Per tool: displacement along its path and force of the filaments on it.
    pub tools: Vec<([f64; 3], [f64; 3])>,
    pub max_penetration: f64,
}

struct HistoryWriter {
    dir: PathBuf,
    names: Vec<String>,
    /// Index of the first of the load case's tools among the run's.
    first_tool: usize,
    tools: Vec<Box<dyn RigidTool>>,
    stages: Vec<String>,
    units: (String, String),
    rows: Vec<FormingRow>,
    written: bool,
}

impl HistoryWriter {
    fn row(&self, frame: &Frame) -> FormingRow {
        let rec = frame.record;
        let ls = LoadState {
            stage: rec.stage,
            stage_name: &rec.stage_name,
            lambda: rec.lambda,
        };
        let mut forces = vec![Vector3::zeros(); self.tools.len()];
        let mut pen = 0.0f64;
        for el in frame.contact {
            pen = pen.max(-el.gap / el.scale.radius);
            if let Pair::Tool { tool, .. } = el.pair {
                if let Some(f) = tool
                    .checked_sub(self.first_tool)
                    .and_then(|i| forces.get_mut(i))
                {
                    *f += el.normal * el.normal_force + el.friction_force;
                }
            }
        }
        let tools = self
            .tools
            .iter()
            .zip(&forces)
            .map(|(t, f)| {
                let at_start = LoadState {
                    stage: 0,
                    stage_name: &self.stages[0],
                    lambda: 0.0,
                };
                let d = t.translation(&ls, &self.stages) - t.translation(&at_start, &self.stages);
                ([d.x, d.y, d.z], [f.x, f.y, f.z])
            })
            .collect();
        FormingRow {
            step: rec.step,
            stage: rec.stage_name.clone(),
            lambda: rec.lambda,
            tools,
            max_penetration: pen,
        }
    }
    fn write_csv(&self) -> Result<()> {
        let mut fields = vec!["step".to_string(), "stage".into(), "load_factor".into()];
        for n in &self.names {
            for c in ["dx", "dy", "dz", "Fx", "Fy", "Fz"] {
                fields.push(format!("{n}.{c}"));
            }
        }
        fields.push("max_penetration".into());
        let mut s = tela_core::run::csv_line(&fields);
        for r in &self.rows {
            let mut f = vec![
                r.step.to_string(),
                r.stage.clone(),
                format!("{:.12e}", r.lambda),
            ];
            for (d, force) in &r.tools {
                f.extend(d.iter().chain(force).map(|v| format!("{v:.12e}")));
            }
            f.push(format!("{:.12e}", r.max_penetration));
            s.push_str(&tela_core::run::csv_line(&f));
        }
        write_atomic(&self.dir.join("forming.csv"), s.as_bytes())
    }
}

/// Draws each tool's z-force against the travel of the first moving tool (`stem.svg`, `.png`).
pub fn plot_history(
    stem: &Path,
    names: &[String],
    rows: &[FormingRow],
    (l, f): &(String, String),
) -> Result<()> {
    let travel = |r: &FormingRow, i: usize| Vector3::from(r.tools[i].0).norm();
    let moving = (0..names.len())
        .find(|&i| rows.iter().any(|r| travel(r, i) > 0.0))
        .unwrap_or(0);
    let panels: Vec<Panel> = names
        .iter()
        .enumerate()
        .map(|(i, n)| Panel {
            title: format!("{n}: z-force of the filaments"),
            x_label: format!("travel of {} [{l}]", names[moving]),
            y_label: format!("{n} Fz [{f}]"),
            points: rows
                .iter()
                .map(|r| (travel(r, moving), r.tools[i].1[2]))
                .collect(),
        })
        .collect();
    write_panels(stem, &panels)
}

impl OutputWriter for HistoryWriter {
    fn write(&mut self, frame: &Frame) -> Result<()> {
        let row = self.row(frame);
        match self.rows.last_mut() {
            Some(last) if last.step == row.step => *last = row,
            _ => self.rows.push(row),
        }
        self.write_csv()
    }
    fn resume(&mut self, records: &[tela_core::solver::StepRecord]) -> Result<()> {
        let path = self.dir.join("forming.csv");
        if path.is_file() {
            let last = records.last().map_or(0, |r| r.step);
            self.rows = read_history(&path, self.names.len())?
                .into_iter()
                .filter(|r| r.step <= last)
                .collect();
        }
        Ok(())
    }
    fn finish(&mut self) -> Result<()> {
        if self.rows.is_empty() {
            return Ok(());
        }
        plot_history(
            &self.dir.join("forming"),
            &self.names,
            &self.rows,
            &self.units,
        )?;
        self.written = true;
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        let mut v = vec![PathBuf::from("forming.csv")];
        if self.written {
            v.extend(["forming.svg", "forming.png"].map(PathBuf::from));
        }
        v
    }
}

/// Reads `forming.csv`: the tools' names (from its header) and the rows.
pub fn read_history_named(path: &Path) -> Result<(Vec<String>, Vec<FormingRow>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let names: Vec<String> = text
        .lines()
        .next()
        .unwrap_or("")
        .split(',')
        .filter_map(|h| h.strip_suffix(".dx"))
        .map(String::from)
        .collect();
    let rows = read_history(path, names.len())?;
    Ok((names, rows))
}

/// Reads `forming.csv` (as written for `n` tools).
pub fn read_history(path: &Path, n: usize) -> Result<Vec<FormingRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |i: usize| {
        Error::Other(format!(
            "{}:{}: not a row of forming.csv for {n} tools",
            path.display(),
            i + 1
        ))
    };
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let v: Vec<&str> = l.split(',').collect();
            if v.len() != 4 + 6 * n {
                return Err(bad(i));
            }
            let num = |k: usize| v[k].parse::<f64>().map_err(|_| bad(i));
            let three = |k: usize| -> Result<[f64; 3]> { Ok([num(k)?, num(k + 1)?, num(k + 2)?]) };
            let tools = (0..n)
                .map(|t| Ok((three(3 + 6 * t)?, three(6 + 6 * t)?)))
                .collect::<Result<Vec<_>>>()?;
            Ok(FormingRow {
                step: v[0].parse().map_err(|_| bad(i))?,
                stage: v[1].to_string(),
                lambda: num(2)?,
                tools,
                max_penetration: num(3 + 6 * n)?,
            })
        })
        .collect()
}

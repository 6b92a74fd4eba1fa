//! `tela post DIR [--at STEP] [--cut x=0.5] …`: the pictures of a run drawn again from its
//! directory, at any step it kept and any cut.
//!
//! What a run directory holds (`tela run … --out DIR`): `scenario_copy.ron` (the scenario as
//! run; the model is rebuilt from it — topology, beam, material, the conditions' rigid
//! bodies), `state.bin` (the DOFs of the last converged step, exact), `history.csv` (stage and
//! λ of every step), the ParaView frames of the steps it wrote (`<name>/<name>_<step>.vtu`:
//! every filament node's position and directors d₁, d₂, in f64), and the load case's curves
//! (`compression.csv`, `forming.csv`), and `tools.ron` (the rigid tools as placed, drawn where
//! they are at the step). A step can be redrawn when it is the last one or has a
//! ParaView frame; the rigid bodies' nodes of a frame's state are the last step's (no picture
//! draws them).
//!
//! Cuts: `x=0.5` (a fraction 0–1 of the filaments' reference extent along x, as
//! `CrossSections(at)`) or `y=1.2mm` (a position, in the scenario's length unit); by default
//! the cuts of the scenario's `CrossSections` outputs, or x = ½ and y = ½. The pictures go to
//! `DIR/post/` (or `--out`): `<axis><fraction>_<step>.svg|png`, or `<axis>@<position>_<step>`
//! for a cut given by position, and the loading curves drawn again.

use super::picture::{self, CutAxis, Labels, Plane};
use super::sections::{stem, title, CrossSections};
use std::path::{Path, PathBuf};
use tela_core::contact::RigidTool;
use tela_core::prelude::*;
use tela_core::scenario::Scenario;

/// What `tela post` is asked to draw.
#[derive(Debug, Clone, Default)]
pub struct PostOptions {
    /// The step to draw (default: the last converged one).
    pub at: Option<usize>,
    /// Cuts, `x=0.5` (fraction) or `y=1.2mm` (position in the scenario's length unit).
    pub cuts: Vec<String>,
    /// Where to write (default `DIR/post`).
    pub out: Option<PathBuf>,
}

/// What `tela post` drew.
#[derive(Debug, Clone)]
pub struct Posted {
    pub step: usize,
    /// Files written (paths as given by the output directory).
    pub files: Vec<PathBuf>,
}

/// A finished run, read back from its directory.
struct Run {
    dir: PathBuf,
    scenario: Scenario,
    model: Model,
    /// Last converged step and its DOFs.
    last: (usize, Vec<f64>),
    /// Steps with a ParaView frame, and the frame file.
    frames: Vec<(usize, PathBuf)>,
    /// (step, stage, λ) of every converged step.
    history: Vec<(usize, String, f64)>,
    /// The run's rigid tools as placed (`tools.ron`; none for a run without).
    tools: Vec<Box<dyn RigidTool>>,
    /// Stage names by index, and the stage index of each step (`checkpoint.json`'s records).
    stages: (Vec<String>, std::collections::BTreeMap<usize, usize>),
}

fn other(m: String) -> Error {
    Error::Other(m)
}

/// `state.bin`: (step, DOFs).
fn read_state(path: &Path) -> Result<(usize, Vec<f64>)> {
    let b = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let word = |i: usize| -> Option<[u8; 8]> { b.get(8 * i..8 * i + 8)?.try_into().ok() };
    let bad = || other(format!("{}: not a tela state file", path.display()));
    if b.get(..8) != Some(b"TELASTAT".as_slice()) {
        return Err(bad());
    }
    let step = u64::from_le_bytes(word(1).ok_or_else(bad)?) as usize;
    let n = u64::from_le_bytes(word(4).ok_or_else(bad)?) as usize;
    let q = (0..n)
        .map(|i| word(5 + i).map(f64::from_le_bytes).ok_or_else(bad))
        .collect::<Result<Vec<f64>>>()?;
    Ok((step, q))
}

/// One CSV record's fields (RFC 4180 quotes, as `tela_core::run::csv_line` writes them).
fn csv_fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut chars) =
        (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn read_history(path: &Path) -> Result<Vec<(usize, String, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let f = csv_fields(l);
            match (
                f.first().map(|s| s.parse()),
                f.get(1),
                f.get(2).map(|s| s.parse()),
            ) {
                (Some(Ok(step)), Some(stage), Some(Ok(lambda))) => {
                    Ok((step, stage.clone(), lambda))
                }
                _ => Err(other(format!(
                    "{}:{}: not a row of a run's history",
                    path.display(),
                    i + 1
                ))),
            }
        })
        .collect()
}

/// The plugins of the scenario's outputs named `name`, as JSON parameters.
fn outputs_named(scenario: &Scenario, name: &str) -> Vec<serde_json::Value> {
    scenario
        .outputs
        .iter()
        .filter(|o| o.plugin_name() == name)
        .filter_map(|o| serde_json::to_value(o).ok()?.get(name).cloned())
        .collect()
}

/// The ParaView frames in the run directory, by step.
fn frames(dir: &Path, scenario: &Scenario) -> Vec<(usize, PathBuf)> {
    let mut out = Vec::new();
    for p in outputs_named(scenario, "ParaView") {
        let name = p["name"].as_str().unwrap_or("filaments").to_string();
        let Ok(entries) = std::fs::read_dir(dir.join(&name)) else {
            continue;
        };
        for e in entries.flatten() {
            let file = e.file_name().to_string_lossy().into_owned();
            let step = file
                .strip_prefix(&format!("{name}_"))
                .and_then(|s| s.strip_suffix(".vtu"))
                .and_then(|s| s.parse::<usize>().ok());
            if let Some(step) = step {
                out.push((step, e.path()));
            }
        }
    }
    out.sort();
    out.dedup_by_key(|f| f.0);
    out
}

fn load_run(dir: &Path) -> Result<Run> {
    if !dir.is_dir() {
        return Err(other(format!(
            "{}: no such directory (give the --out directory of a `tela run`)",
            dir.display()
        )));
    }
    let copy = dir.join(tela_core::output::guard::SCENARIO_COPY);
    let state = dir.join("state.bin");
    if !copy.is_file() || !state.is_file() {
        return Err(other(format!(
            "{}: not the directory of a run (it has no {}{}); run a scenario into it first (`tela run FILE --out {}`)",
            dir.display(),
            if copy.is_file() { "" } else { "scenario_copy.ron" },
            match (copy.is_file(), state.is_file()) {
                (false, false) => " nor state.bin",
                (true, false) => "state.bin",
                _ => "",
            },
            dir.display()
        )));
    }
    let text = std::fs::read_to_string(&copy).map_err(|e| Error::io(&copy, e))?;
    let scenario = tela_core::scenario::parse(&text, &copy)?;
    let model = scenario
        .build()
        .map_err(|e| other(format!("{}: {e}", copy.display())))?;
    let last = read_state(&state)?;
    if last.1.len() != model.n_dofs() {
        return Err(other(format!(
            "{}: {} DOFs, the model of {} has {}",
            state.display(),
            last.1.len(),
            copy.display(),
            model.n_dofs()
        )));
    }
    let history = read_history(&dir.join("history.csv"))?;
    let frames = frames(dir, &scenario);
    let tools_file = dir.join(tela_core::output::guard::TOOLS);
    let tools = if tools_file.is_file() {
        let text = std::fs::read_to_string(&tools_file).map_err(|e| Error::io(&tools_file, e))?;
        tela_core::scenario::parse_fragment(&text)
            .map_err(|e| other(format!("{}: {e}", tools_file.display())))?
    } else {
        Vec::new()
    };
    Ok(Run {
        stages: stage_indices(&dir.join("checkpoint.json"))?,
        dir: dir.to_path_buf(),
        scenario,
        model,
        last,
        frames,
        history,
        tools,
    })
}

/// Stage names by index and each step's stage index, from the records of `checkpoint.json`
/// (the stages of a run started from, which have no steps of their own, are left unnamed).
fn stage_indices(path: &Path) -> Result<(Vec<String>, std::collections::BTreeMap<usize, usize>)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        other(format!(
            "{}: not a readable checkpoint: {e}",
            path.display()
        ))
    })?;
    let (mut names, mut of_step) = (Vec::new(), std::collections::BTreeMap::new());
    for r in v["state"]["records"].as_array().into_iter().flatten() {
        let (Some(step), Some(stage), Some(name)) = (
            r["step"].as_u64(),
            r["stage"].as_u64(),
            r["stage_name"].as_str(),
        ) else {
            continue;
        };
        let stage = stage as usize;
        if names.len() <= stage {
            names.resize(stage + 1, String::new());
        }
        names[stage] = name.to_string();
        of_step.insert(step as usize, stage);
    }
    Ok((names, of_step))
}

/// The DOFs of a ParaView frame: the filament nodes' positions and directors from the file,
/// the rest from `base`.
pub fn frame_state(model: &Model, file: &Path, base: &[f64]) -> Result<Vec<f64>> {
    use vtkio::model::{Attribute, DataSet, Piece};
    let bad = |what: &str| other(format!("{}: {what}", file.display()));
    let vtk = vtkio::Vtk::import(file).map_err(|e| bad(&format!("not readable ({e:?})")))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        return Err(bad("not an unstructured grid"));
    };
    let Some(Piece::Inline(p)) = pieces.into_iter().next() else {
        return Err(bad("no inline piece"));
    };
    let nn = model.n_filament_nodes();
    let x: Vec<f64> = p.points.cast_into().unwrap_or_default();
    if x.len() != 3 * nn {
        return Err(bad(&format!(
            "{} points, the model has {nn} filament nodes",
            x.len() / 3
        )));
    }
    let array = |name: &str| -> Result<Vec<f64>> {
        p.data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => d.data.clone().cast_into(),
                _ => None,
            })
            .filter(|v: &Vec<f64>| v.len() == 3 * nn)
            .ok_or_else(|| bad(&format!("no point array '{name}' of {nn} vectors")))
    };
    let mut q = base.to_vec();
    let l = &model.layout;
    let mut put = |offset: usize, v: &[f64]| {
        for n in 0..nn {
            let d = n * l.per_node + offset;
            q[d..d + 3].copy_from_slice(&v[3 * n..3 * n + 3]);
        }
    };
    put(l.position, &x);
    for (i, &o) in l.directors.iter().enumerate() {
        put(o, &array(&format!("d{}", i + 1))?);
    }
    Ok(q)
}

impl Run {
    /// The DOFs at `step`.
    fn state_at(&self, step: usize) -> Result<Vec<f64>> {
        if step == self.last.0 {
            return Ok(self.last.1.clone());
        }
        if let Some((_, f)) = self.frames.iter().find(|f| f.0 == step) {
            return frame_state(&self.model, f, &self.last.1);
        }
        let mut kept: Vec<usize> = self.frames.iter().map(|f| f.0).collect();
        kept.push(self.last.0);
        kept.sort();
        kept.dedup();
        let list: Vec<String> = kept.iter().map(|s| s.to_string()).collect();
        Err(other(format!(
            "--at {step}: the run in {} did not keep step {step}{}; the steps it can redraw are {} (its ParaView frames — ParaView(every: …) in the scenario — and its last step)",
            self.dir.display(),
            if step > self.last.0 {
                format!(" (it ended at step {})", self.last.0)
            } else {
                String::new()
            },
            list.join(", ")
        )))
    }

    /// "step 12 (compression λ = 0.600)".
    fn describe(&self, step: usize) -> String {
        match self.history.iter().find(|h| h.0 == step) {
            Some((_, stage, lambda)) => format!("step {step} ({stage} λ = {lambda:.3})"),
            None => format!("step {step}"),
        }
    }
}

/// A cut: its plane, and its fraction when given as one.
fn parse_cut(spec: &str, model: &Model, unit: &str) -> Result<(Plane, Option<f64>)> {
    let usage = || {
        other(format!(
            "--cut '{spec}': give AXIS=FRACTION (axis x or y, a fraction 0–1 of the sample's extent, e.g. x=0.5) or AXIS=POSITION{unit} (e.g. y=1.2{unit})"
        ))
    };
    let (axis, value) = spec.split_once('=').ok_or_else(usage)?;
    let axis = match axis.trim() {
        "x" | "X" => CutAxis::X,
        "y" | "Y" => CutAxis::Y,
        _ => return Err(usage()),
    };
    let value = value.trim();
    if let Some(v) = value.strip_suffix(unit).filter(|_| !unit.is_empty()) {
        let position: f64 = v.trim().parse().map_err(|_| usage())?;
        if !position.is_finite() {
            return Err(usage());
        }
        return Ok((Plane { axis, position }, None));
    }
    let f: f64 = value.parse().map_err(|_| usage())?;
    if !(0.0..=1.0).contains(&f) {
        return Err(usage());
    }
    Ok((Plane::at_fraction(model, axis, f), Some(f)))
}

/// The scenario's `CrossSections` cuts, or x = ½ and y = ½.
fn default_cuts(run: &Run) -> Vec<(Plane, Option<f64>)> {
    let mut cuts = Vec::new();
    for p in outputs_named(&run.scenario, "CrossSections") {
        if let Ok(c) = serde_json::from_value::<CrossSections>(p) {
            for &a in &c.at {
                cuts.push((Plane::at_fraction(&run.model, c.axis, a), Some(a)));
            }
        }
    }
    if cuts.is_empty() {
        for axis in [CutAxis::X, CutAxis::Y] {
            cuts.push((Plane::at_fraction(&run.model, axis, 0.5), Some(0.5)));
        }
    }
    cuts
}

/// Draws the run in `dir` again: the cuts at the step asked for, and the loading curves.
pub fn post(dir: &Path, opts: &PostOptions) -> Result<Posted> {
    let run = load_run(dir)?;
    let step = opts.at.unwrap_or(run.last.0);
    let q = run.state_at(step)?;
    let unit = run.scenario.units.length.clone();
    let cuts = if opts.cuts.is_empty() {
        default_cuts(&run)
    } else {
        opts.cuts
            .iter()
            .map(|c| parse_cut(c, &run.model, &unit))
            .collect::<Result<Vec<_>>>()?
    };
    let out = opts.out.clone().unwrap_or_else(|| dir.join("post"));
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut files = Vec::new();
    let roller = Some(crate::post::envelope::DEFAULT_ROLLER);
    let (names, of_step) = &run.stages;
    let lambda = run
        .history
        .iter()
        .find(|h| h.0 == step)
        .map_or(1.0, |h| h.2);
    let stage = of_step.get(&step).copied().unwrap_or(0);
    let tools = picture::Tools {
        tools: &run.tools,
        state: LoadState {
            stage,
            stage_name: names.get(stage).map_or("", String::as_str),
            lambda,
        },
        stages: names,
    };
    for (plane, fraction) in cuts {
        let pic = picture::cut(&run.model, &q, plane, roller, Some(&tools))?;
        if let Some(note) = pic.nothing_cut(&unit) {
            eprintln!(
                "warning: step {step}, the cut {} = {:.4} {unit}: {note}",
                plane.axis.letter(),
                plane.position
            );
        }
        let labels = Labels {
            title: title(&plane, fraction, &unit, &run.describe(step)),
            unit: &unit,
            width: 800,
            roller,
        };
        let name = match fraction {
            Some(f) => stem(plane.axis, f, step),
            None => format!("{}@{:.4}_{step:06}", plane.axis.letter(), plane.position),
        };
        picture::write(&out.join(&name), &pic, &labels)?;
        files.extend(["svg", "png"].map(|x| out.join(format!("{name}.{x}"))));
    }
    files.extend(curves(&run, &out)?);
    Ok(Posted { step, files })
}

/// The load case's curves drawn again from their CSV files.
fn curves(run: &Run, out: &Path) -> Result<Vec<PathBuf>> {
    let units = (
        run.scenario.units.length.clone(),
        run.scenario.units.force.clone(),
    );
    let mut files = Vec::new();
    let compression = run.dir.join("compression.csv");
    if compression.is_file() {
        let rows = crate::load::transverse_compression::read_curve(&compression)?;
        crate::load::transverse_compression::plot_curve(&out.join("compression"), &rows, &units)?;
        files.extend(["svg", "png"].map(|x| out.join(format!("compression.{x}"))));
    }
    let forming = run.dir.join("forming.csv");
    if forming.is_file() {
        let (names, rows) = crate::load::forming::read_history_named(&forming)?;
        crate::load::forming::plot_history(&out.join("forming"), &names, &rows, &units)?;
        files.extend(["svg", "png"].map(|x| out.join(format!("forming.{x}"))));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_follow_rfc_4180() {
        assert_eq!(csv_fields("1,a,2"), ["1", "a", "2"]);
        assert_eq!(csv_fields("1,\"a, \"\"b\"\"\",2"), ["1", "a, \"b\"", "2"]);
    }
}

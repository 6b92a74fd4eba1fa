//! Outputs: the trait of the writers attached to a run, the ParaView series (the
//! post-processing outputs — fabric report, cross-sections, envelopes, plots — are plugins,
//! `plugins/src/post/`), the guard of the output directory (one run at a time, no silent
//! merge with another run's files), and the atomic file writing every output uses (write to a
//! temporary file, then rename), so that an interrupted run never leaves a half-written file.

pub mod guard;
mod vtk;

pub use vtk::{write_collection, ParaView};

use crate::error::{Error, Result};
use crate::model::Model;
use crate::registry::PluginObject;
use crate::solver::StepRecord;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A converged state handed to the writers.
pub struct Frame<'a> {
    pub model: &'a Model,
    pub record: &'a StepRecord,
    pub q: &'a [f64],
    pub reactions: &'a [f64],
    /// Contact elements of the increment.
    pub contact: &'a [crate::contact::element::ContactElement],
    /// The last frame's contact check (None for the others, and without contact).
    pub penetration: Option<Penetration>,
    /// Whether this is the last frame of the run (writers flush everything).
    pub last: bool,
    /// The scenario's units (for the labels of pictures and plots).
    pub units: &'a crate::scenario::Units,
    /// The run's rigid tools (the scenario's and the load case's) and stage names, to draw the
    /// tools where they are at `record`'s load state.
    pub tools: &'a [Box<dyn crate::contact::RigidTool>],
    pub stages: &'a [String],
}

/// The deepest penetration of a run's last converged state [× the smaller radius], two ways.
#[derive(Debug, Clone, Copy)]
pub struct Penetration {
    /// By the last converged increment's contact elements: what the solve enforced.
    pub elements: f64,
    /// By a contact detection at that state (`ContactEngine::detected_penetration`): what the
    /// geometry shows, the elements' particles placed afresh.
    pub detected: f64,
}

/// A writer bound to an output directory.
pub trait OutputWriter {
    fn write(&mut self, frame: &Frame) -> Result<()>;
    /// A resumed run: the converged steps of the run it continues (whose frames this writer
    /// wrote then), so that its series goes on from them.
    fn resume(&mut self, _records: &[crate::solver::StepRecord]) -> Result<()> {
        Ok(())
    }
    /// Called once at the end (also after a failure or an interruption).
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
    /// Files written so far, relative to the output directory.
    fn files(&self) -> Vec<PathBuf> {
        Vec::new()
    }
}

/// The plugin: an output's parameters.
pub trait Output: PluginObject {
    fn open(&self, dir: &Path, model: &Model) -> Result<Box<dyn OutputWriter>>;
    /// The files or series this output writes (relative to the output directory, e.g.
    /// `filaments.pvd`): two outputs writing the same one are refused before the run.
    fn series(&self) -> Vec<String> {
        Vec::new()
    }
}

crate::plugin_kind!(Output, "output", "outputs");

/// Writes `bytes` to `path` atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes what `fill` streams to `path` atomically, through a buffer, with no copy of the
/// whole file in memory (the paper's cell's checkpoint is 241 MB, its contact frames more):
/// a temporary file in the same directory, synced, then renamed; on any error (a full disk,
/// a failing encoder) the previous version of `path` stays and the partial copy goes.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let written = (|| {
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        fill(&mut w).map_err(|e| Error::io(&tmp, e))?;
        let f = w
            .into_inner()
            .map_err(|e| Error::io(&tmp, e.into_error()))?;
        f.sync_all().map_err(|e| Error::io(&tmp, e))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

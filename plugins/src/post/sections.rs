//! Cross-section pictures of cuts through the sample, like the paper's Figures 5, 6 and 8: at
//! each written step and each cut plane, `sections/<axis><fraction>_<step>.svg` and `.png` —
//! the filaments crossing the plane as their deformed sections coloured by yarn and family,
//! the yarn envelopes, the filaments running in the plane along their paths, axes and a scale
//! bar in the scenario's units (`picture.rs` says how each is drawn). `tela post` draws the
//! same pictures at any kept step and any cut (`redraw.rs`).

use super::picture::{self, Labels, Plane};
use std::path::{Path, PathBuf};
use tela_core::output::{Frame, Output, OutputWriter};
use tela_core::prelude::*;

pub use super::picture::CutAxis;

fn d_every() -> usize {
    1
}
fn d_width() -> f64 {
    800.0
}
fn d_roller() -> Option<f64> {
    Some(crate::post::envelope::DEFAULT_ROLLER)
}

/// Pictures (SVG and PNG) of cuts through the sample normal to x or y, at fractions of its
/// reference extent, every n-th step (the last one always): sections coloured by yarn and
/// family, yarn envelopes, the yarns running in the plane, axes and a scale bar.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct CrossSections {
    /// Positions of the cut planes as fractions (0–1) of the extent of the filaments'
    /// reference centrelines along the axis.
    pub at: Vec<f64>,
    /// Axis normal to the cut planes: `X` or `Y`.
    #[serde(default)]
    pub axis: CutAxis,
    /// Draw every n-th converged step (the last step is always drawn).
    #[serde(default = "d_every")]
    pub every: usize,
    /// Width of the pictures [pixels].
    #[serde(default = "d_width")]
    pub width: f64,
    /// Radius of the roughness roller of the yarn envelopes, in macro-filament radii r_M
    /// (15, the paper's); `None`: no envelopes drawn.
    #[serde(default = "d_roller")]
    pub roller: Option<f64>,
}

impl Validate for CrossSections {
    fn validate(&self) -> Result<(), ParamError> {
        if self.at.is_empty() || self.at.iter().any(|a| !(0.0..=1.0).contains(a)) {
            return Err(ParamError::new(
                "at",
                "give one or more fractions between 0 and 1",
            ));
        }
        if self.every == 0 {
            return Err(ParamError::new("every", "must be at least 1"));
        }
        if let Some(r) = self.roller {
            positive("roller", r)?;
        }
        positive("width", self.width)?;
        if self.width < 200.0 {
            return Err(ParamError::new("width", "must be at least 200 pixels"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::output::Output, CrossSections);

/// `x0.125_000010`: the picture's file stem (without extension) for a cut and a step.
pub fn stem(axis: CutAxis, fraction: f64, step: usize) -> String {
    format!("{}{fraction:.3}_{step:06}", axis.letter())
}

/// The caption of a cut's picture.
pub fn title(plane: &Plane, fraction: Option<f64>, unit: &str, step: &str) -> String {
    let at = fraction.map_or(String::new(), |f| format!(" ({f:.3} of the extent)"));
    format!(
        "{} = {:.4} {unit}{at}, {step}",
        plane.axis.letter(),
        plane.position
    )
}

impl Output for CrossSections {
    fn series(&self) -> Vec<String> {
        let axis = self.axis.letter();
        self.at
            .iter()
            .flat_map(|a| ["svg", "png"].map(|x| format!("sections/{axis}{a:.3}_*.{x}")))
            .collect()
    }
    fn open(&self, dir: &Path, model: &Model) -> Result<Box<dyn OutputWriter>> {
        let sub = dir.join("sections");
        std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
        let planes = self
            .at
            .iter()
            .map(|&a| Plane::at_fraction(model, self.axis, a))
            .collect();
        Ok(Box::new(SectionWriter {
            params: self.clone(),
            dir: sub,
            planes,
            files: Vec::new(),
            last: 0,
        }))
    }
}

struct SectionWriter {
    params: CrossSections,
    dir: PathBuf,
    planes: Vec<Plane>,
    files: Vec<PathBuf>,
    last: usize,
}

impl OutputWriter for SectionWriter {
    fn resume(&mut self, records: &[tela_core::solver::StepRecord]) -> Result<()> {
        for r in records {
            for &a in &self.params.at {
                let s = stem(self.params.axis, a, r.step);
                for x in ["svg", "png"] {
                    let name = format!("{s}.{x}");
                    if self.dir.join(&name).is_file() {
                        self.files.push(PathBuf::from("sections").join(name));
                        self.last = r.step;
                    }
                }
            }
        }
        Ok(())
    }
    fn write(&mut self, frame: &Frame) -> Result<()> {
        let step = frame.record.step;
        if (step % self.params.every != 0 && !frame.last) || (step == self.last && step != 0) {
            return Ok(());
        }
        self.last = step;
        let rec = frame.record;
        let at = format!(
            "step {} ({} λ = {:.3})",
            rec.step, rec.stage_name, rec.lambda
        );
        for (plane, &a) in self.planes.iter().zip(&self.params.at) {
            let tools = picture::Tools {
                tools: frame.tools,
                state: LoadState {
                    stage: rec.stage,
                    stage_name: &rec.stage_name,
                    lambda: rec.lambda,
                },
                stages: frame.stages,
            };
            let pic = picture::cut(
                frame.model,
                frame.q,
                *plane,
                self.params.roller,
                Some(&tools),
            )
            .map_err(|e| Error::Other(format!("CrossSections: {e}")))?;
            let labels = Labels {
                title: title(plane, Some(a), &frame.units.length, &at),
                unit: &frame.units.length,
                width: self.params.width.round() as u32,
                roller: self.params.roller,
            };
            let s = stem(self.params.axis, a, step);
            picture::write(&self.dir.join(&s), &pic, &labels)?;
            for x in ["svg", "png"] {
                self.files
                    .push(PathBuf::from("sections").join(format!("{s}.{x}")));
            }
        }
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        self.files.clone()
    }
}

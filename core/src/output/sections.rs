//! Cross-section pictures (SVG) of cuts through the sample, like the paper's Figures 5 and 6:
//! at each written step and each cut plane, every filament crossing the plane is drawn as its
//! deformed section — the ellipse x₀ + r (cos t d₁ + sin t d₂) of the director kinematics,
//! so flattening shows — and filaments lying along the plane (within one radius) as their
//! centrelines, stroke 2r. Colours by yarn (or filament when there is no yarn).

use super::{write_atomic, Frame, Output, OutputWriter};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::registry::{ParamError, Validate};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The axis normal to the cut planes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CutAxis {
    #[default]
    X,
    Y,
}

fn d_every() -> usize {
    1
}
fn d_width() -> f64 {
    800.0
}

/// SVG pictures of cuts through the sample normal to x or y, at fractions of its reference
/// extent, every n-th step (the last one always).
#[derive(Debug, Clone, Serialize, Deserialize, crate::Params)]
#[serde(deny_unknown_fields)]
pub struct CrossSections {
    /// Positions of the cut planes as fractions (0–1) of the sample's reference extent along
    /// the axis.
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
        crate::registry::positive("width", self.width)
    }
}
crate::register_plugin!(crate::output::Output, CrossSections);

impl Output for CrossSections {
    fn series(&self) -> Vec<String> {
        let axis = if self.axis == CutAxis::X { "x" } else { "y" };
        self.at
            .iter()
            .map(|a| format!("sections/{axis}{a:.3}_*.svg"))
            .collect()
    }
    fn open(&self, dir: &Path, model: &Model) -> Result<Box<dyn OutputWriter>> {
        let sub = dir.join("sections");
        std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
        let k = match self.axis {
            CutAxis::X => 0,
            CutAxis::Y => 1,
        };
        let n = model.n_nodes();
        let coords: Vec<f64> = (0..n)
            .map(|i| model.position(&model.reference, i)[k])
            .collect();
        let (lo, hi) = coords
            .iter()
            .fold((f64::MAX, f64::MIN), |a, &v| (a.0.min(v), a.1.max(v)));
        let planes = self.at.iter().map(|a| lo + a * (hi - lo)).collect();
        Ok(Box::new(SectionWriter {
            params: self.clone(),
            dir: sub,
            planes,
            axis: k,
            files: Vec::new(),
            last: 0,
        }))
    }
}

struct SectionWriter {
    params: CrossSections,
    dir: PathBuf,
    planes: Vec<f64>,
    axis: usize,
    files: Vec<PathBuf>,
    last: usize,
}

fn colour(i: usize) -> String {
    // Well-separated hues (golden-angle walk).
    let h = (i as f64 * 137.508) % 360.0;
    format!("hsl({h:.0},65%,50%)")
}

impl SectionWriter {
    fn file_name(&self, plane: usize, step: usize) -> String {
        format!(
            "{}{:.3}_{:06}.svg",
            if self.axis == 0 { "x" } else { "y" },
            self.params.at[plane],
            step
        )
    }
}

impl OutputWriter for SectionWriter {
    fn resume(&mut self, records: &[crate::solver::StepRecord]) -> Result<()> {
        for r in records {
            for pi in 0..self.planes.len() {
                let name = self.file_name(pi, r.step);
                if self.dir.join(&name).is_file() {
                    self.files.push(PathBuf::from("sections").join(name));
                    self.last = r.step;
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
        let m = frame.model;
        let q = frame.q;
        let (k, u, v) = if self.axis == 0 { (0, 1, 2) } else { (1, 0, 2) };
        for (pi, &plane) in self.planes.iter().enumerate() {
            let mut shapes: Vec<(usize, Vec<(f64, f64)>, Option<f64>)> = Vec::new();
            for (f, fil) in m.filaments.iter().enumerate() {
                let tag = fil.yarn.unwrap_or(f);
                let r = fil.section.radius;
                let set = &m.elements[f];
                let mut along = Vec::new();
                for e in 0..set.len() {
                    let nodes = set.nodes(e);
                    let (a, b) = (
                        fil.first_node + nodes[0],
                        fil.first_node + nodes[nodes.len() - 1],
                    );
                    let (xa, xb) = (m.position(q, a), m.position(q, b));
                    let (da, db) = (xa[k] - plane, xb[k] - plane);
                    if da == db {
                        if da.abs() < r {
                            along.push((xa[u], xa[v]));
                            along.push((xb[u], xb[v]));
                        }
                        continue;
                    }
                    let t = da / (da - db);
                    if (0.0..=1.0).contains(&t) && (da * db <= 0.0) {
                        let lerp = |p: Vector3<f64>, s: Vector3<f64>| p * (1.0 - t) + s * t;
                        let c = lerp(xa, xb);
                        let d1 = lerp(
                            m.director(q, a, 0).unwrap_or(Vector3::y()),
                            m.director(q, b, 0).unwrap_or(Vector3::y()),
                        );
                        let d2 = lerp(
                            m.director(q, a, 1).unwrap_or(Vector3::z()),
                            m.director(q, b, 1).unwrap_or(Vector3::z()),
                        );
                        let ring = (0..32)
                            .map(|i| {
                                let a = i as f64 / 32.0 * std::f64::consts::TAU;
                                let p = c + (d1 * a.cos() + d2 * a.sin()) * r;
                                (p[u], p[v])
                            })
                            .collect();
                        shapes.push((tag, ring, None));
                    } else if da.abs() < r && db.abs() < r {
                        along.push((xa[u], xa[v]));
                        along.push((xb[u], xb[v]));
                    }
                }
                if !along.is_empty() {
                    shapes.push((tag, along, Some(2.0 * r)));
                }
            }
            let svg = self.svg(&shapes, frame, plane);
            let name = self.file_name(pi, step);
            write_atomic(&self.dir.join(&name), svg.as_bytes())?;
            self.files.push(PathBuf::from("sections").join(name));
        }
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        self.files.clone()
    }
}

impl SectionWriter {
    fn svg(
        &self,
        shapes: &[(usize, Vec<(f64, f64)>, Option<f64>)],
        frame: &Frame,
        plane: f64,
    ) -> String {
        let pts = shapes.iter().flat_map(|s| s.1.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1e-9);
        let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
        let s = self.params.width / (x1 - x0);
        let h = (y1 - y0) * s + 30.0;
        let map = |x: f64, y: f64| ((x - x0) * s, h - 30.0 - (y - y0) * s);
        let mut out = String::new();
        let _ = writeln!(
            out,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {:.1} {h:.1}\">",
            self.params.width, self.params.width
        );
        let _ = writeln!(out, "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>");
        let _ = writeln!(
            out,
            "<text x=\"8\" y=\"{:.0}\" font-family=\"sans-serif\" font-size=\"13\">{} = {plane:.4}, step {} ({} λ = {:.3})</text>",
            h - 10.0,
            if self.axis == 0 { "x" } else { "y" },
            frame.record.step,
            frame.record.stage_name,
            frame.record.lambda
        );
        // Filaments along the plane first (behind), then the sections.
        let mut ordered: Vec<&(usize, Vec<(f64, f64)>, Option<f64>)> = shapes.iter().collect();
        ordered.sort_by_key(|s| s.2.is_none());
        for (tag, pts, stroke) in ordered {
            let c = colour(*tag);
            match stroke {
                None => {
                    let p: Vec<String> = pts
                        .iter()
                        .map(|&(x, y)| {
                            let (a, b) = map(x, y);
                            format!("{a:.2},{b:.2}")
                        })
                        .collect();
                    let _ = writeln!(out, "<polygon points=\"{}\" fill=\"{c}\" fill-opacity=\"0.8\" stroke=\"black\" stroke-width=\"0.3\"/>", p.join(" "));
                }
                Some(w) => {
                    for seg in pts.chunks(2) {
                        let (a, b) = map(seg[0].0, seg[0].1);
                        let (cc, d) = map(seg[1].0, seg[1].1);
                        let _ = writeln!(
                            out,
                            "<line x1=\"{a:.2}\" y1=\"{b:.2}\" x2=\"{cc:.2}\" y2=\"{d:.2}\" stroke=\"{c}\" stroke-width=\"{:.2}\" stroke-linecap=\"round\"/>",
                            w * s
                        );
                    }
                }
            }
        }
        out.push_str("</svg>\n");
        out
    }
}

//! Transverse compression between two rigid planes (paper §5.1, Figures 9–11): the cell is
//! squeezed until its thickness is a given fraction of the initial one, and the loading curve
//! — pressure against thickness and against the fibre volume fraction — is written.
//!
//! The planes are placed from the state the run starts from (a finished run's, with
//! `start_from`, or the reference): the top one tangent to the highest point of any filament's
//! section, the bottom one to the lowest. For the director beam a section is the ellipse
//! x + r (a₁ d₁ + a₂ d₂), |a| = 1, whose extreme height is z + r √((d₁·e_z)² + (d₂·e_z)²) —
//! the same extreme point the contact measures its gaps at. h₀ is their distance; over the
//! stage they close by (1 − `final_thickness`) h₀, both by half (`moving: Both`) or one of
//! them. Contact with the planes is the scenario's law (friction included) with every
//! filament; the scenario's conditions hold the cell in its plane.
//!
//! History (`compression.csv`, a row per converged step, rewritten atomically; the pictures
//! `compression.svg`, `compression.png` at the end):
//! * `gap` — distance between the planes; `thickness` — extent in z of the filaments'
//!   sections (as above); `compaction` = 1 − gap / h₀;
//! * `top_force`, `bottom_force` — z-force of the filaments on each plane (normal and friction
//!   forces of its contact elements; > 0 pushes the top plane up);
//! * `pressure` = ½ (top_force − bottom_force) / A, A the cell's in-plane area;
//! * `fibre_volume_fraction` = Σ π r² L / (A × thickness), L each filament's reference length:
//!   the fibres' volume over the cell's. Every macro-filament lies in exactly one yarn
//!   envelope (docs/envelopes.md), so this is also the filament area inside the envelopes
//!   over the cell's; a macro-filament's area π r_M² is its fibres' N_f π r_f² (eq. 3);
//! * `max_penetration` — largest −g / r of any contact element (filaments and planes);
//! * `drag` — the stabilisation's force at convergence, ‖c (x − xₙ)‖ over the free DOFs
//!   (0 without): how far the step is from the unstabilised equilibrium, and what the two
//!   planes' forces may differ by beyond the residual.

use std::path::{Path, PathBuf};
use tela_core::contact::element::Pair;
use tela_core::contact::RigidTool;
use tela_core::load::{LoadContext, StageContact};
use tela_core::output::{write_atomic, Frame, OutputWriter};
use tela_core::prelude::*;

use crate::post::plot::{write_panels, Panel};
use crate::tool::RigidPlane;

fn half() -> f64 {
    0.5
}
fn twenty() -> usize {
    20
}
fn stage_name() -> String {
    "compression".into()
}
fn d_stabilisation() -> (f64, f64) {
    (1e-6, 1e-7)
}
fn d_release() -> usize {
    2
}
fn d_rest() -> bool {
    true
}

/// Which plane moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Moving {
    /// Both, each by half the closure: the cell's mid-plane stays (default).
    #[default]
    Both,
    /// The top plane; the bottom one stays.
    Top,
    /// The bottom plane; the top one stays.
    Bottom,
}

/// Transverse compression between two rigid planes `top` and `bottom` placed at the start
/// state's extreme filament surfaces, closing until the thickness is `final_thickness` × the
/// initial one; writes `compression.csv` (gap, thickness, compaction, each plane's force,
/// pressure, fibre volume fraction per step) and the loading curve `compression.svg`/`.png`.
/// Needs `contact: (law: …)`; the planes are the tools `top` and `bottom` for probes.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct TransverseCompression {
    /// Final distance between the planes over the initial thickness h₀ (0.5 in the paper).
    #[serde(default = "half")]
    pub final_thickness: f64,
    /// Increments of the stage (equal; halved on failure, never grown).
    #[serde(default = "twenty")]
    pub increments: usize,
    /// Which plane moves: `Both` (default), `Top`, `Bottom`.
    #[serde(default)]
    pub moving: Moving,
    /// In-plane area of the cell [length²] for the pressure and the volume fraction; default:
    /// the extent in x times the extent in y of the filaments' reference centrelines (a
    /// periodic cell's yarns run from one face of the cell to the other).
    #[serde(default)]
    pub area: Option<f64>,
    /// Numerical stabilisation of the stage at its start and its end (× E r_min, as
    /// `Newton(stabilisation)`; geometric in between; default (10⁻⁶, 10⁻⁷); (0, 0): none): a
    /// drag −c (x − xₙ) for what only contact holds — macro-filaments floating at zero gap in
    /// their bundle, yarns free to slide across their column — while Newton looks for each
    /// step's equilibrium. Every step then comes to rest at its load (passes anchored each at
    /// the one before, `Stage::increments_at_rest`), so that the curve's forces are those of
    /// equilibrium: `compression.csv`'s `drag` is what is left of it, below 10⁻³ of the
    /// reactions at rest. The schedule is a floor that hard increments raise up to the first
    /// value.
    #[serde(default = "d_stabilisation")]
    pub stabilisation: (f64, f64),
    /// Increments of a release before the planes move (default 2; 0: none): the start
    /// state is another run's end, an equilibrium of that run's conditions and contact
    /// elements, not of these (a compression frees the layers' bodies along their normal, and
    /// the contact detected again at the same state is out of balance by a few percent of the
    /// reactions or more); the planes in place, it comes to rest under this scenario's
    /// conditions, and the loading curve starts from there (compaction 0).
    #[serde(default = "d_release")]
    pub release: usize,
    /// Whether every step comes to rest at its load (default true): the loading curve is a
    /// curve of equilibria, each step's drag below 10⁻³ of the reactions. `false` keeps each
    /// step as its one Newton solve with the drag anchored at the step's start left it (the
    /// curve then carries the drag, `compression.csv`: `drag`), for a cell whose parts float
    /// at zero gap and never come to rest at a step: the 2 × 2 × 7 cell's macro-filaments in
    /// their bundles (docs/PERFORMANCE.md, "The 2 × 2 × 7 cell's compression").
    #[serde(default = "d_rest")]
    pub rest: bool,
    /// Name of the stage.
    #[serde(default = "stage_name")]
    pub name: String,
}

impl Validate for TransverseCompression {
    fn validate(&self) -> Result<(), ParamError> {
        if !(self.final_thickness > 0.0 && self.final_thickness < 1.0) {
            return Err(ParamError::new(
                "final_thickness",
                format!("must be in (0, 1), got {}", self.final_thickness),
            ));
        }
        if self.increments == 0 {
            return Err(ParamError::new("increments", "must be at least 1"));
        }
        if let Some(a) = self.area {
            positive("area", a)?;
        }
        let (a, b) = self.stabilisation;
        if !(a >= 0.0 && b >= 0.0 && a.is_finite() && b.is_finite()) || (a > 0.0) != (b > 0.0) {
            return Err(ParamError::new(
                "stabilisation",
                format!("must be two finite factors, both positive or both 0, got ({a}, {b})"),
            ));
        }
        Ok(())
    }
}
register_plugin!(tela_core::load::LoadCase, TransverseCompression);

/// The planes' start heights (bottom, top) and the cell's thickness at `q`: the extreme
/// heights of the filaments' sections.
pub fn extreme_heights(model: &Model, q: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for f in &model.filaments {
        let r = f.section.radius;
        for n in f.first_node..f.first_node + f.n_nodes {
            let x = model.position(q, n);
            let reach = match (model.director(q, n, 0), model.director(q, n, 1)) {
                (Some(d1), Some(d2)) => r * (d1.z * d1.z + d2.z * d2.z).sqrt(),
                _ => r,
            };
            lo = lo.min(x.z - reach);
            hi = hi.max(x.z + reach);
        }
    }
    (lo, hi)
}

impl TransverseCompression {
    fn area(&self, model: &Model) -> Result<f64> {
        if let Some(a) = self.area {
            return Ok(a);
        }
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for f in &model.filaments {
            for n in f.first_node..f.first_node + f.n_nodes {
                let x = model.position(&model.reference, n);
                lo = lo.inf(&x);
                hi = hi.sup(&x);
            }
        }
        let a = (hi.x - lo.x) * (hi.y - lo.y);
        if a > 0.0 && a.is_finite() {
            Ok(a)
        } else {
            Err(Error::model(format!(
                "the filaments' reference centrelines span {:.4} × {:.4} in x and y, no area: give `area`",
                hi.x - lo.x,
                hi.y - lo.y
            )))
        }
    }
    /// Closure of each plane at the end of the stage (bottom up, top down), for h₀.
    fn closure(&self, h0: f64) -> (f64, f64) {
        let d = (1.0 - self.final_thickness) * h0;
        match self.moving {
            Moving::Both => (d / 2.0, d / 2.0),
            Moving::Top => (0.0, d),
            Moving::Bottom => (d, 0.0),
        }
    }
}

impl LoadCase for TransverseCompression {
    fn stages(&self) -> Vec<Stage> {
        let stage = |name: &str, increments: usize, stabilisation: (f64, f64)| {
            let mut stage = Stage::fixed(name, increments, StageContact::Standard);
            stage.crossing_sampling = Some(tela_core::contact::beams::LOADING_CROSSING_SAMPLING);
            stage.increments_at_rest = self.rest;
            if stabilisation.0 > 0.0 {
                stage.stabilisation = Some(stabilisation);
            }
            stage
        };
        let mut stages = Vec::new();
        if self.release > 0 {
            // The planes are the compression stage's tools: they stay where they were
            // placed while the cell comes to rest against them.
            let c = self.stabilisation.0;
            stages.push(stage(
                &format!("{} release", self.name),
                self.release,
                (c, c),
            ));
        }
        stages.push(stage(&self.name, self.increments, self.stabilisation));
        stages
    }
    fn tools(&self, cx: &LoadContext) -> Result<Vec<Box<dyn RigidTool>>> {
        let (lo, hi) = extreme_heights(cx.model, cx.q);
        let (up, down) = self.closure(hi - lo);
        let plane = |name: &str, z: f64, n: f64, t: f64| -> Box<dyn RigidTool> {
            Box::new(RigidPlane {
                name: Some(name.into()),
                point: [0.0, 0.0, z],
                normal: [0.0, 0.0, n],
                translation: [0.0, 0.0, t],
                stage: Some(self.name.clone()),
            })
        };
        Ok(vec![
            plane("top", hi, -1.0, -down),
            plane("bottom", lo, 1.0, up),
        ])
    }
    fn writers(&self, cx: &LoadContext, dir: &Path) -> Result<Vec<Box<dyn OutputWriter>>> {
        let (lo, hi) = extreme_heights(cx.model, cx.q);
        let area = self.area(cx.model)?;
        let volume: f64 = cx
            .model
            .filaments
            .iter()
            .map(|f| {
                let r = f.section.radius;
                let length: f64 = (f.first_node + 1..f.first_node + f.n_nodes)
                    .map(|n| {
                        (cx.model.position(&cx.model.reference, n)
                            - cx.model.position(&cx.model.reference, n - 1))
                        .norm()
                    })
                    .sum();
                std::f64::consts::PI * r * r * length
            })
            .sum();
        Ok(vec![Box::new(CurveWriter {
            dir: dir.to_path_buf(),
            h0: hi - lo,
            closure: self.closure(hi - lo),
            stage: cx.stages.iter().position(|s| *s == self.name).unwrap_or(0),
            tools: (cx.first_tool, cx.first_tool + 1),
            area,
            volume,
            units: (cx.units.length.clone(), cx.units.force.clone()),
            rows: Vec::new(),
            written: false,
        })])
    }
    fn series(&self) -> Vec<String> {
        vec![
            "compression.csv".into(),
            "compression.svg".into(),
            "compression.png".into(),
        ]
    }
}

/// One row of the loading curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveRow {
    pub step: usize,
    pub lambda: f64,
    pub gap: f64,
    pub thickness: f64,
    pub compaction: f64,
    pub top_force: f64,
    pub bottom_force: f64,
    pub pressure: f64,
    pub fibre_volume_fraction: f64,
    pub max_penetration: f64,
    pub drag: f64,
}

const HEADER: &str = "step,load_factor,gap,thickness,compaction,top_force,bottom_force,pressure,fibre_volume_fraction,max_penetration,drag\n";

impl CurveRow {
    fn csv(&self) -> String {
        format!(
            "{},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e}\n",
            self.step,
            self.lambda,
            self.gap,
            self.thickness,
            self.compaction,
            self.top_force,
            self.bottom_force,
            self.pressure,
            self.fibre_volume_fraction,
            self.max_penetration,
            self.drag
        )
    }
    fn parse(line: &str) -> Option<Self> {
        let v: Vec<&str> = line.trim().split(',').collect();
        if v.len() != 11 {
            return None;
        }
        let f = |i: usize| v[i].parse::<f64>().ok();
        Some(CurveRow {
            step: v[0].parse().ok()?,
            lambda: f(1)?,
            gap: f(2)?,
            thickness: f(3)?,
            compaction: f(4)?,
            top_force: f(5)?,
            bottom_force: f(6)?,
            pressure: f(7)?,
            fibre_volume_fraction: f(8)?,
            max_penetration: f(9)?,
            drag: f(10)?,
        })
    }
}

/// Reads `compression.csv` (as written by a `TransverseCompression` run).
pub fn read_curve(path: &Path) -> Result<Vec<CurveRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            CurveRow::parse(l).ok_or_else(|| {
                Error::Other(format!(
                    "{}:{}: not a row of the loading curve",
                    path.display(),
                    i + 1
                ))
            })
        })
        .collect()
}

/// Draws the loading curve (`stem.svg`, `stem.png`): pressure against thickness and against
/// fibre volume fraction, in the scenario's units (length, force).
pub fn plot_curve(stem: &Path, rows: &[CurveRow], (l, f): &(String, String)) -> Result<()> {
    let curve = |x: fn(&CurveRow) -> f64| rows.iter().map(|r| (x(r), r.pressure)).collect();
    write_panels(
        stem,
        &[
            Panel {
                title: "pressure against thickness".into(),
                x_label: format!("thickness [{l}]"),
                y_label: format!("pressure [{f}/{l}²]"),
                points: curve(|r| r.thickness),
            },
            Panel {
                title: "pressure against fibre volume fraction".into(),
                x_label: "fibre volume fraction of the cell".into(),
                y_label: format!("pressure [{f}/{l}²]"),
                points: curve(|r| r.fibre_volume_fraction),
            },
        ],
    )
}

struct CurveWriter {
    dir: PathBuf,
    h0: f64,
    /// (bottom up, top down) at the end of the stage.
    closure: (f64, f64),
    /// Index of the compression stage among the run's.
    stage: usize,
    /// Indices of the top and bottom planes among the run's tools.
    tools: (usize, usize),
    area: f64,
    volume: f64,
    units: (String, String),
    rows: Vec<CurveRow>,
    written: bool,
}

impl CurveWriter {
    fn row(&self, frame: &Frame) -> CurveRow {
        let rec = frame.record;
        let ramp = match rec.stage.cmp(&self.stage) {
            std::cmp::Ordering::Less => 0.0,
            std::cmp::Ordering::Equal => rec.lambda,
            std::cmp::Ordering::Greater => 1.0,
        };
        let gap = self.h0 - ramp * (self.closure.0 + self.closure.1);
        let (lo, hi) = extreme_heights(frame.model, frame.q);
        let thickness = hi - lo;
        let (mut top, mut bottom, mut pen) = (0.0, 0.0, 0.0f64);
        for el in frame.contact {
            pen = pen.max(-el.gap / el.scale.radius);
            if let Pair::Tool { tool, .. } = el.pair {
                let fz = el.normal.z * el.normal_force + el.friction_force.z;
                if tool == self.tools.0 {
                    top += fz;
                } else if tool == self.tools.1 {
                    bottom += fz;
                }
            }
        }
        CurveRow {
            step: rec.step,
            lambda: rec.lambda,
            gap,
            thickness,
            compaction: 1.0 - gap / self.h0,
            top_force: top,
            bottom_force: bottom,
            pressure: 0.5 * (top - bottom) / self.area,
            fibre_volume_fraction: self.volume / (self.area * thickness),
            max_penetration: pen,
            drag: rec.drag,
        }
    }
    fn write_csv(&self) -> Result<()> {
        let mut s = String::from(HEADER);
        for r in &self.rows {
            s.push_str(&r.csv());
        }
        write_atomic(&self.dir.join("compression.csv"), s.as_bytes())
    }
}

impl OutputWriter for CurveWriter {
    fn write(&mut self, frame: &Frame) -> Result<()> {
        let row = self.row(frame);
        match self.rows.last_mut() {
            Some(last) if last.step == row.step => *last = row,
            _ => self.rows.push(row),
        }
        self.write_csv()
    }
    fn resume(&mut self, records: &[tela_core::solver::StepRecord]) -> Result<()> {
        let path = self.dir.join("compression.csv");
        let last = records.last().map_or(0, |r| r.step);
        if path.is_file() {
            self.rows = read_curve(&path)?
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
        plot_curve(&self.dir.join("compression"), &self.rows, &self.units)?;
        self.written = true;
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        let mut v = vec![PathBuf::from("compression.csv")];
        if self.written {
            v.push("compression.svg".into());
            v.push("compression.png".into());
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_splits_as_asked() {
        let mut c: TransverseCompression =
            tela_core::scenario::parse_fragment("(final_thickness: 0.6)").unwrap();
        assert!((c.closure(2.0).0 - 0.4).abs() < 1e-15 && (c.closure(2.0).1 - 0.4).abs() < 1e-15);
        c.moving = Moving::Top;
        assert_eq!(c.closure(2.0).0, 0.0);
        assert!((c.closure(2.0).1 - 0.8).abs() < 1e-15);
        assert!(c.validate().is_ok());
        c.final_thickness = 1.0;
        assert_eq!(c.validate().unwrap_err().field, "final_thickness");
    }

    #[test]
    fn a_row_reads_back() {
        let r = CurveRow {
            step: 3,
            lambda: 0.25,
            gap: 1.5,
            thickness: 1.49,
            compaction: 0.1,
            top_force: 2.0,
            bottom_force: -2.0,
            pressure: 0.5,
            fibre_volume_fraction: 0.4,
            max_penetration: 0.003,
            drag: 1e-6,
        };
        assert_eq!(CurveRow::parse(&r.csv()), Some(r));
    }
}

//! A cut through the sample as a researcher puts it in a paper (Figures 5–6 and 8): the plane
//! x = c or y = c seen from its positive side, with
//!
//! * every filament crossing the plane as its deformed section, the ellipse
//!   x₀ + r (cos t d₁ + sin t d₂) of the director kinematics interpolated where the centreline
//!   crosses (so flattening shows), filled in its yarn's colour;
//! * the yarn envelopes of the crossing yarns: the contours the roughness roller
//!   (`crate::post::envelope`, `roller` × r_M) traces round their filaments' circles;
//! * the filaments that run in the plane — a centreline segment within one radius of it at
//!   less than 30° to it — drawn along their paths with their diameter as stroke width (a cut
//!   along a binder shows it wrapping round the weft columns), behind the sections;
//! * the rigid tools' traces in the plane (grey), where they reach the region of the filaments;
//! * axes in the scenario's length unit, a scale bar, and a legend of the yarn families.
//!
//! Colours: one hue per family (the first element of the filaments' `path`: weft, warp,
//! binder, …), a shade per yarn within it. Equal scales on both axes. Written as SVG and PNG
//! (`plotters`, each atomically) by [`write`]; [`cut`] gives the shapes, which tests count.

use crate::post::envelope::{envelope, Disc};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// The axis normal to a cut plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CutAxis {
    #[default]
    X,
    Y,
}

impl CutAxis {
    /// Index of the axis, and of the picture's horizontal and vertical coordinates.
    pub fn indices(self) -> (usize, usize, usize) {
        match self {
            CutAxis::X => (0, 1, 2),
            CutAxis::Y => (1, 0, 2),
        }
    }
    pub fn letter(self) -> &'static str {
        match self {
            CutAxis::X => "x",
            CutAxis::Y => "y",
        }
    }
}

/// A cut plane: `axis` = `position` [length].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    pub axis: CutAxis,
    pub position: f64,
}

impl Plane {
    /// The plane at fraction `at` (0–1) of the extent of the filaments' reference centrelines
    /// along `axis`.
    pub fn at_fraction(model: &Model, axis: CutAxis, at: f64) -> Self {
        let (k, _, _) = axis.indices();
        let (lo, hi) = (0..model.n_filament_nodes())
            .map(|n| model.position(&model.reference, n)[k])
            .fold((f64::MAX, f64::MIN), |a, v| (a.0.min(v), a.1.max(v)));
        Plane {
            axis,
            position: lo + at * (hi - lo),
        }
    }
}

/// A filament's section in the plane.
#[derive(Debug, Clone)]
pub struct SectionShape {
    pub filament: usize,
    pub ring: Vec<(f64, f64)>,
}

/// A filament running in the plane: a run of consecutive segments, stroke 2r.
#[derive(Debug, Clone)]
pub struct PathShape {
    pub filament: usize,
    pub points: Vec<(f64, f64)>,
    pub width: f64,
}

/// One contour of a yarn's envelope.
#[derive(Debug, Clone)]
pub struct EnvelopeShape {
    pub yarn: usize,
    pub contour: Vec<(f64, f64)>,
}

/// A rigid tool's trace in the plane: segments of the intersection of its surface with it.
#[derive(Debug, Clone)]
pub struct ToolShape {
    /// Index of the tool among the run's.
    pub tool: usize,
    pub segments: Vec<[(f64, f64); 2]>,
}

/// The run's rigid tools, where they are: at load state `state` of the run's `stages`.
pub struct Tools<'a> {
    pub tools: &'a [Box<dyn RigidTool>],
    pub state: LoadState<'a>,
    pub stages: &'a [String],
}

/// The shapes of one cut.
#[derive(Debug, Clone)]
pub struct CutPicture {
    pub plane: Plane,
    pub sections: Vec<SectionShape>,
    pub paths: Vec<PathShape>,
    pub envelopes: Vec<EnvelopeShape>,
    pub tools: Vec<ToolShape>,
    /// Family names, and each filament's colour (family, shade).
    pub families: Vec<String>,
    colours: Vec<(usize, usize)>,
    /// The nodes' extent along the cut's normal at this state (lowest, highest).
    pub span: (f64, f64),
}

impl CutPicture {
    /// Where no filament crosses the cut nor runs in it, what to say instead of an empty
    /// picture: where the filaments are (a cut placed by a fraction of the reference extent
    /// can miss yarns that have shrunk, near the free ends of a cell).
    pub fn nothing_cut(&self, unit: &str) -> Option<String> {
        (self.sections.is_empty() && self.paths.is_empty()).then(|| {
            format!(
                "nothing crosses it: the filaments span {} = {:.3}–{:.3} {unit}",
                self.plane.axis.letter(),
                self.span.0,
                self.span.1
            )
        })
    }
}

/// The family index and shade (rank of its yarn in the family) of every filament.
fn colours(m: &Model) -> (Vec<String>, Vec<(usize, usize)>) {
    let mut families: Vec<String> = Vec::new();
    let mut yarns: Vec<Vec<usize>> = Vec::new();
    let colours = m
        .filaments
        .iter()
        .enumerate()
        .map(|(f, fil)| {
            let name = fil
                .path
                .first()
                .cloned()
                .unwrap_or_else(|| "filaments".into());
            let i = families.iter().position(|x| *x == name).unwrap_or_else(|| {
                families.push(name);
                yarns.push(Vec::new());
                families.len() - 1
            });
            let tag = fil.yarn.unwrap_or(usize::MAX - f);
            let shade = yarns[i].iter().position(|&y| y == tag).unwrap_or_else(|| {
                yarns[i].push(tag);
                yarns[i].len() - 1
            });
            (i, shade)
        })
        .collect();
    (families, colours)
}

/// The shapes of the cut of the model at `q` by `plane`; envelopes by a roller of `roller`
/// times each yarn's largest radius (None: no envelopes); the tools' traces near the
/// filaments, if given.
pub fn cut(
    m: &Model,
    q: &[f64],
    plane: Plane,
    roller: Option<f64>,
    tools: Option<&Tools>,
) -> Result<CutPicture> {
    let (k, u, v) = plane.axis.indices();
    let c = plane.position;
    let mut sections = Vec::new();
    let mut paths = Vec::new();
    let mut discs: std::collections::BTreeMap<usize, Vec<Disc>> = Default::default();
    let mut span = (f64::INFINITY, f64::NEG_INFINITY);
    for fil in &m.filaments {
        for n in fil.first_node..fil.first_node + fil.n_nodes {
            let x = m.position(q, n)[k];
            span = (span.0.min(x), span.1.max(x));
        }
    }
    for (f, fil) in m.filaments.iter().enumerate() {
        let r = fil.section.radius;
        let mut run: Vec<(f64, f64)> = Vec::new();
        let mut close = |run: &mut Vec<(f64, f64)>| {
            if run.len() >= 2 {
                paths.push(PathShape {
                    filament: f,
                    points: std::mem::take(run),
                    width: 2.0 * r,
                });
            }
            run.clear();
        };
        for i in 0..fil.n_nodes.saturating_sub(1) {
            let (a, b) = (fil.first_node + i, fil.first_node + i + 1);
            let (xa, xb) = (m.position(q, a), m.position(q, b));
            let (da, db) = (xa[k] - c, xb[k] - c);
            let dir = (xb - xa).try_normalize(1e-300).unwrap_or(Vector3::x());
            if da.abs() < r && db.abs() < r && dir[k].abs() < 0.5 {
                if run.is_empty() {
                    run.push((xa[u], xa[v]));
                }
                run.push((xb[u], xb[v]));
                continue;
            }
            close(&mut run);
            if da == db || da * db > 0.0 {
                continue;
            }
            let t = da / (da - db);
            let lerp = |p: Vector3<f64>, s: Vector3<f64>| p * (1.0 - t) + s * t;
            let centre = lerp(xa, xb);
            let d = |n: usize, j: usize, e: Vector3<f64>| m.director(q, n, j).unwrap_or(e);
            let d1 = lerp(d(a, 0, Vector3::y()), d(b, 0, Vector3::y()));
            let d2 = lerp(d(a, 1, Vector3::z()), d(b, 1, Vector3::z()));
            let ring = (0..32)
                .map(|i| {
                    let s = i as f64 / 32.0 * std::f64::consts::TAU;
                    let p = centre + (d1 * s.cos() + d2 * s.sin()) * r;
                    (p[u], p[v])
                })
                .collect();
            sections.push(SectionShape { filament: f, ring });
            if let Some(y) = fil.yarn {
                discs
                    .entry(y)
                    .or_default()
                    .push(Disc::new(centre[u], centre[v], r));
            }
        }
        close(&mut run);
    }
    let mut envelopes = Vec::new();
    if let Some(roller) = roller {
        for (y, d) in &discs {
            let rm = d.iter().map(|d| d.radius).fold(0.0, f64::max);
            let contours = envelope(d, roller * rm).map_err(|e| {
                Error::Other(format!(
                    "the envelope of yarn {y} in the cut {} = {c}: {e}",
                    plane.axis.letter()
                ))
            })?;
            for ct in contours {
                envelopes.push(EnvelopeShape {
                    yarn: *y,
                    contour: ct
                        .polygon(std::f64::consts::TAU / 90.0)
                        .iter()
                        .map(|p| (p.x, p.y))
                        .collect(),
                });
            }
        }
    }
    let (families, colours) = colours(m);
    let mut pic = CutPicture {
        plane,
        sections,
        paths,
        envelopes,
        tools: Vec::new(),
        families,
        colours,
        span,
    };
    if let Some(t) = tools {
        pic.tools = traces(t, plane, extent(&pic));
    }
    Ok(pic)
}

/// The tools' traces in the plane, over the region (u0, u1, v0, v1) widened by a fifth: the
/// zero level of each tool's signed distance n·(x − p) (p its nearest surface point, n the
/// outward normal there) on a grid of about 160 cells across, by marching squares. Only
/// between grid points that both have a nearest point: a finite face or a sector exists only
/// where a point projects onto it, and the edge of the region behind it is no surface.
fn traces(t: &Tools, plane: Plane, (u0, u1, v0, v1): (f64, f64, f64, f64)) -> Vec<ToolShape> {
    let (k, u, v) = plane.axis.indices();
    let pad = 0.2 * (u1 - u0).max(v1 - v0);
    let (u0, u1, v0, v1) = (u0 - pad, u1 + pad, v0 - pad, v1 + pad);
    let nu = 160usize;
    let h = (u1 - u0) / nu as f64;
    let nv = (((v1 - v0) / h).ceil() as usize).clamp(8, 400);
    let reach = 2.0 * (u1 - u0).max(v1 - v0);
    let point = |i: usize, j: usize| {
        let mut x = Vector3::zeros();
        x[k] = plane.position;
        x[u] = u0 + i as f64 * h;
        x[v] = v0 + j as f64 * h;
        x
    };
    let mut out = Vec::new();
    for (ti, tool) in t.tools.iter().enumerate() {
        let sd: Vec<Vec<Option<f64>>> = (0..=nu)
            .map(|i| {
                (0..=nv)
                    .map(|j| {
                        let x = point(i, j);
                        tool.nearest(&x, reach, &t.state, t.stages)
                            .map(|(p, n)| n.dot(&(x - p)))
                    })
                    .collect()
            })
            .collect();
        let mut segments = Vec::new();
        for i in 0..nu {
            for j in 0..nv {
                // Corners counter-clockwise; where the sign changes along each edge.
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                let mut at = Vec::with_capacity(4);
                for e in 0..4 {
                    let ((ia, ja), (ib, jb)) = (c[e], c[(e + 1) % 4]);
                    let (Some(a), Some(b)) = (sd[ia][ja], sd[ib][jb]) else {
                        continue;
                    };
                    if (a < 0.0) != (b < 0.0) {
                        let s = a / (a - b);
                        let (pa, pb) = (point(ia, ja), point(ib, jb));
                        let x = pa + (pb - pa) * s;
                        at.push((x[u], x[v]));
                    }
                }
                for pair in at.chunks_exact(2) {
                    segments.push([pair[0], pair[1]]);
                }
            }
        }
        if !segments.is_empty() {
            out.push(ToolShape { tool: ti, segments });
        }
    }
    out
}

/// The envelopes' colour (`#141414` in the SVG: near-black, told apart from the axes').
pub const ENVELOPE: RGBColor = RGBColor(20, 20, 20);

/// The tools' colour (`#707070` in the SVG).
pub const TOOL: RGBColor = RGBColor(112, 112, 112);

/// Base hues of the families, in order of appearance (blue, red, green, orange, purple, …).
const HUES: [f64; 6] = [0.58, 0.99, 0.36, 0.09, 0.77, 0.5];

fn colour(family: usize, shade: usize) -> HSLColor {
    let l = [0.42, 0.58, 0.34, 0.66, 0.50][shade % 5];
    HSLColor(HUES[family % HUES.len()], 0.65, l)
}

/// A round length near `x`: 1, 2 or 5 × 10ᵏ.
pub fn round_length(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .min_by(|a, b| (a - x).abs().total_cmp(&(b - x).abs()))
        .unwrap_or(p)
}

/// The scale bar's label, `0.5 mm`.
pub fn scale_label(length: f64, unit: &str) -> String {
    let s = format!("{length:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("{s} {unit}")
}

/// What the picture says around the shapes.
pub struct Labels<'a> {
    /// The caption (cut, step, stage, λ).
    pub title: String,
    /// The scenario's length unit.
    pub unit: &'a str,
    /// Width of the picture [pixels].
    pub width: u32,
    /// Roller radius of the envelopes, in r_M (for the legend).
    pub roller: Option<f64>,
}

/// The extent (u0, u1, v0, v1) of the shapes, padded.
fn extent(p: &CutPicture) -> (f64, f64, f64, f64) {
    let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let mut add = |(x, y): (f64, f64), w: f64| {
        u0 = u0.min(x - w);
        u1 = u1.max(x + w);
        v0 = v0.min(y - w);
        v1 = v1.max(y + w);
    };
    p.sections
        .iter()
        .flat_map(|s| &s.ring)
        .for_each(|&x| add(x, 0.0));
    p.envelopes
        .iter()
        .flat_map(|s| &s.contour)
        .for_each(|&x| add(x, 0.0));
    for s in &p.paths {
        s.points.iter().for_each(|&x| add(x, s.width / 2.0));
    }
    p.tools
        .iter()
        .flat_map(|t| t.segments.iter().flatten())
        .for_each(|&x| add(x, 0.0));
    if u0 > u1 {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let pad = 0.04 * (u1 - u0).max(v1 - v0).max(1e-12);
    (u0 - pad, u1 + pad, v0 - pad, v1 + pad)
}

const LEFT: u32 = 80;
const BOTTOM: u32 = 50;
const TOP: u32 = 34;
const MARGIN: u32 = 14;

/// Picture size and plotting ranges (equal scales: `s` pixels per length), with room above
/// the shapes for the legend and below them for the scale bar.
fn layout(p: &CutPicture, width: u32) -> ((u32, u32), (f64, f64, f64, f64), f64) {
    let (u0, u1, mut v0, mut v1) = extent(p);
    let pw = width.saturating_sub(LEFT + 2 * MARGIN).max(100) as f64;
    let s = pw / (u1 - u0);
    let entries =
        p.families.len() + usize::from(!p.envelopes.is_empty()) + usize::from(!p.tools.is_empty());
    v1 += (16.0 * entries as f64 + 16.0) / s;
    v0 -= 40.0 / s;
    // At least 160 pixels high: a flat cut is widened about its middle.
    let min_h = 160.0 / s;
    if v1 - v0 < min_h {
        let mid = 0.5 * (v0 + v1);
        (v0, v1) = (mid - min_h / 2.0, mid + min_h / 2.0);
    }
    let h = ((v1 - v0) * s).round() as u32 + BOTTOM + TOP + 2 * MARGIN;
    ((width, h), (u0, u1, v0, v1), s)
}

fn draw<DB: DrawingBackend>(
    area: DrawingArea<DB, plotters::coord::Shift>,
    p: &CutPicture,
    labels: &Labels,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| Error::Other(format!("cross-section picture: {e}"));
    let (_, (u0, u1, v0, v1), s) = layout(p, labels.width);
    area.fill(&WHITE).map_err(|e| err(&e))?;
    let font = super::plot::FAMILY;
    let mut chart = ChartBuilder::on(&area)
        .caption(&labels.title, (font, 16))
        .margin(MARGIN)
        .x_label_area_size(BOTTOM)
        .y_label_area_size(LEFT)
        .build_cartesian_2d(u0..u1, v0..v1)
        .map_err(|e| err(&e))?;
    let (_, hu, hv) = p.plane.axis.indices();
    let names = ["x", "y", "z"];
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(format!("{} [{}]", names[hu], labels.unit))
        .y_desc(format!("{} [{}]", names[hv], labels.unit))
        .label_style((font, 13))
        .axis_desc_style((font, 14))
        .x_label_formatter(&|v| format!("{v:.3}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()
        .map_err(|e| err(&e))?;
    let style = |f: usize| {
        let (fam, shade) = p.colours[f];
        colour(fam, shade)
    };
    // Paths behind, sections, envelopes on top.
    for path in &p.paths {
        let w = ((path.width * s).round() as u32).max(1);
        chart
            .draw_series(std::iter::once(PathElement::new(
                path.points.clone(),
                style(path.filament).stroke_width(w),
            )))
            .map_err(|e| err(&e))?;
    }
    chart
        .draw_series(
            p.sections
                .iter()
                .map(|sec| Polygon::new(sec.ring.clone(), style(sec.filament).filled())),
        )
        .map_err(|e| err(&e))?;
    for env in &p.envelopes {
        let mut pts = env.contour.clone();
        pts.extend(pts.first().copied());
        chart
            .draw_series(std::iter::once(PathElement::new(
                pts,
                ENVELOPE.stroke_width(1),
            )))
            .map_err(|e| err(&e))?;
    }
    chart
        .draw_series(
            p.tools
                .iter()
                .flat_map(|t| &t.segments)
                .map(|s| PathElement::new(vec![s[0], s[1]], TOOL.stroke_width(2))),
        )
        .map_err(|e| err(&e))?;
    legend(&mut chart, p, labels, &err)?;
    if let Some(note) = p.nothing_cut(labels.unit) {
        chart
            .draw_series(std::iter::once(Text::new(
                note,
                (u0 + 0.05 * (u1 - u0), 0.5 * (v0 + v1)),
                (font, 14).into_font(),
            )))
            .map_err(|e| err(&e))?;
    }
    // The scale bar, bottom left, 4 pixels thick, its length above it.
    let len = round_length((u1 - u0) / 5.0);
    let (x, y) = (u0 + 0.04 * (u1 - u0), v0 + 10.0 / s);
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(x, y), (x + len, y + 4.0 / s)],
            BLACK.filled(),
        )))
        .map_err(|e| err(&e))?;
    chart
        .draw_series(std::iter::once(Text::new(
            scale_label(len, labels.unit),
            (x, y + 24.0 / s),
            (font, 13).into_font(),
        )))
        .map_err(|e| err(&e))?;
    area.present().map_err(|e| err(&e))
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The families' colours, and the envelope's line.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    p: &CutPicture,
    labels: &Labels,
    err: &dyn Fn(&dyn std::fmt::Display) -> Error,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (i, name) in p.families.iter().enumerate() {
        let c = colour(i, 0);
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())
            .map_err(|e| err(&e))?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
    }
    if let (Some(roller), false) = (labels.roller, p.envelopes.is_empty()) {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())
            .map_err(|e| err(&e))?
            .label(format!("yarn envelope ({roller} r_M roller)"))
            .legend(|(x, y)| Rectangle::new([(x, y - 1), (x + 14, y + 1)], ENVELOPE.filled()));
    }
    if !p.tools.is_empty() {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())
            .map_err(|e| err(&e))?
            .label("rigid tools")
            .legend(|(x, y)| Rectangle::new([(x, y - 1), (x + 14, y + 1)], TOOL.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((super::plot::FAMILY, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))
}

struct Cut<'a>(&'a CutPicture, &'a Labels<'a>);

impl super::plot::Drawable for Cut<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        area: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(area, self.0, self.1)
    }
}

/// Writes `stem.svg` and `stem.png` (each atomically; `stem` may hold dots, `x0.125_000010`).
pub fn write(stem: &Path, p: &CutPicture, labels: &Labels) -> Result<()> {
    let with = |x: &str| PathBuf::from(format!("{}.{x}", stem.display()));
    let (size, _, _) = layout(p, labels.width);
    super::plot::write_svg_png(&with("svg"), &with("png"), size, &Cut(p, labels))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A finite face is drawn where it exists, and nothing else: the face z = 1 for
    /// 1 ≤ x ≤ 3 (normal −z), cut by y = 0 — every segment on z = 1 between x = 1 and 3, none
    /// along the edges of the region behind it (the signed distance changes sign there too, from
    /// behind the face to beyond its edge, where the face has no nearest point).
    #[test]
    fn the_trace_of_a_finite_face_is_the_face_alone() {
        let face: Box<dyn RigidTool> = Box::new(crate::tool::RigidRectangle {
            name: None,
            point: [2.0, 0.0, 1.0],
            normal: [0.0, 0.0, -1.0],
            u: [1.0, 0.0, 0.0],
            u_min: Some(-1.0),
            u_max: Some(1.0),
            v_min: None,
            v_max: None,
            translation: [0.0; 3],
            stage: None,
        });
        let stages = vec!["s".to_string()];
        let tools = Tools {
            tools: std::slice::from_ref(&face),
            state: LoadState {
                stage: 0,
                stage_name: "s",
                lambda: 0.0,
            },
            stages: &stages,
        };
        let plane = Plane {
            axis: CutAxis::Y,
            position: 0.0,
        };
        let shapes = traces(&tools, plane, (0.0, 4.0, -1.0, 2.0));
        let segments = &shapes[0].segments;
        assert!(segments.len() > 20);
        for seg in segments {
            for &(x, z) in seg {
                assert!(
                    (z - 1.0).abs() < 1e-9 && (1.0 - 1e-9..=3.0 + 1e-9).contains(&x),
                    "({x}, {z})"
                );
            }
        }
    }

    #[test]
    fn scale_bars_are_round() {
        assert_eq!(round_length(0.37), 0.5);
        assert_eq!(round_length(1.4), 1.0);
        assert_eq!(round_length(0.019), 0.02);
        assert_eq!(scale_label(0.5, "mm"), "0.5 mm");
        assert_eq!(scale_label(2.0, "mm"), "2 mm");
    }
}

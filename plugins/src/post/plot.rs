//! Curves as a researcher puts them in a paper: one or more panels side by side, each a line
//! with its points, axes with their quantities and units, written as SVG and PNG (each
//! atomically: a temporary file, then renamed). Labels are drawn with DejaVu Sans Mono
//! (`plugins/assets/`, Bitstream Vera licence, shipped unmodified), so that the PNG is the
//! same on every machine, whatever fonts it has.

use plotters::prelude::*;
use std::path::Path;
use tela_core::output::write_atomic;
use tela_core::prelude::*;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSansMono.ttf");
pub(crate) const FAMILY: &str = "sans-serif";

/// One panel: a curve y(x).
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub points: Vec<(f64, f64)>,
}

pub(crate) fn font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::Other("plot: the bundled font cannot be read".into()))
    }
}

/// A range holding `v` with a margin of 5 % (a degenerate one widened about its value).
fn range(v: impl Iterator<Item = f64> + Clone) -> std::ops::Range<f64> {
    let lo = v.clone().fold(f64::INFINITY, f64::min);
    let hi = v.fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return 0.0..1.0;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1e-12)
    };
    (lo - pad)..(hi + pad)
}

fn draw<DB: DrawingBackend>(
    area: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[Panel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| Error::Other(format!("plot: {e}"));
    area.fill(&WHITE).map_err(|e| err(&e))?;
    let parts = area.split_evenly((1, panels.len().max(1)));
    for (a, p) in parts.iter().zip(panels) {
        let xr = range(p.points.iter().map(|q| q.0));
        let yr = range(p.points.iter().map(|q| q.1));
        let mut chart = ChartBuilder::on(a)
            .caption(&p.title, (FAMILY, 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(80)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(&p.x_label)
            .y_desc(&p.y_label)
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16))
            .x_label_formatter(&|v| format!("{v:.4}"))
            .y_label_formatter(&|v| format!("{v:.3e}"))
            .draw()
            .map_err(|e| err(&e))?;
        let colour = RGBColor(31, 88, 160);
        chart
            .draw_series(LineSeries::new(
                p.points.iter().copied(),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(p.points.iter().map(|&q| Circle::new(q, 3, colour.filled())))
            .map_err(|e| err(&e))?;
    }
    area.present().map_err(|e| err(&e))?;
    Ok(())
}

/// A picture plotters can draw on any backend (the SVG and the PNG of one figure).
pub(crate) trait Drawable {
    fn draw_on<DB: DrawingBackend>(
        &self,
        area: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes the figure `d` of `size` pixels as `svg` and `png`, each atomically (the bitmap
/// backend writes its file itself: into a temporary name, then renamed).
pub(crate) fn write_svg_png(
    svg_path: &Path,
    png: &Path,
    size: (u32, u32),
    d: &impl Drawable,
) -> Result<()> {
    font()?;
    let mut svg = String::new();
    d.draw_on(SVGBackend::with_string(&mut svg, size).into_drawing_area())?;
    write_atomic(svg_path, svg.as_bytes())?;
    let tmp = std::path::PathBuf::from(format!("{}.tmp.png", png.display()));
    if let Err(e) = d.draw_on(BitMapBackend::new(&tmp, size).into_drawing_area()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, png).map_err(|e| Error::io(png, e))
}

struct Panels<'a>(&'a [Panel]);

impl Drawable for Panels<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        area: DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw(area, self.0)
    }
}

/// Writes `stem.svg` and `stem.png` (each atomically) with the panels side by side.
pub fn write_panels(stem: &Path, panels: &[Panel]) -> Result<()> {
    let size = (560 * panels.len().max(1) as u32, 460);
    write_svg_png(
        &stem.with_extension("svg"),
        &stem.with_extension("png"),
        size,
        &Panels(panels),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_both_pictures() {
        let dir = std::env::temp_dir().join(format!("tela-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stem = dir.join("curve");
        let points: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, (i * i) as f64)).collect();
        write_panels(
            &stem,
            &[Panel {
                title: "a curve".into(),
                x_label: "x [mm]".into(),
                y_label: "y [N]".into(),
                points,
            }],
        )
        .unwrap();
        let svg = std::fs::read_to_string(stem.with_extension("svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("a curve") && svg.contains("x [mm]"));
        let png = std::fs::read(stem.with_extension("png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(!stem.with_extension("png.tmp.png").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}

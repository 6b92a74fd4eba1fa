//! The results a textile researcher reads off a fabric (issue 4, "results a user reads"):
//! thickness, crimp of each yarn family, yarn section sizes, fibre volume fractions, the largest
//! remaining penetration, and whether every crossing respects its stacking order — written at
//! the end of the run to `report.json` and `report.txt`.
//!
//! Definitions (z is the thickness direction):
//! * thickness: extent in z of the filament surfaces (z ± r over all nodes);
//! * crimp of a filament: its centreline length over its end-to-end distance, minus 1; per
//!   family (first element of the filaments' `path`), the mean over its filaments;
//! * yarn section at mid-length: the cut normal to the yarn's mean axis at its middle
//!   (`envelope::cut`), enveloped by a roughness roller of 15 r_M (`envelope::DEFAULT_ROLLER`,
//!   the paper's §4.3): the area of the envelope's largest contour, its width (extent across
//!   the yarn, in the plane) and height (extent along the thickness direction), how many
//!   filaments it holds and how many contours the roller left (1 unless the yarn is split);
//! * fibre volume fraction in a yarn: area of the macro-filaments in that contour over its
//!   area (a macro-filament's area π r_M² is its fibres' N_f π r_f², eq. 3); in the cell:
//!   filament volume / (cell area × thickness);
//! * stacking check: for each pair of yarns with a prescribed order at the crossing of their
//!   reference axes, the sign of the difference of their current mean heights there.

use crate::post::envelope;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tela_core::output::{write_atomic, Frame, Output, OutputWriter};
use tela_core::prelude::*;

/// Fabric report at the end of the run (`report.json`, `report.txt`): thickness, crimp per
/// family, yarn sections, volume fractions, largest penetration, stacking-order check.
#[derive(Debug, Clone, Default, Serialize, Deserialize, Params)]
pub struct FabricReport;
impl Validate for FabricReport {}
register_plugin!(tela_core::output::Output, FabricReport, unit);

impl Output for FabricReport {
    fn series(&self) -> Vec<String> {
        vec!["report.json".into(), "report.txt".into()]
    }
    fn open(&self, dir: &Path, _model: &Model) -> Result<Box<dyn OutputWriter>> {
        Ok(Box::new(ReportWriter {
            dir: dir.to_path_buf(),
            written: false,
        }))
    }
}

struct ReportWriter {
    dir: PathBuf,
    written: bool,
}

#[derive(Debug, Serialize)]
struct YarnSection {
    yarn: usize,
    family: String,
    area: f64,
    width: f64,
    height: f64,
    fibre_volume_fraction: f64,
    /// Filaments in the envelope's largest contour, of those the cut meets.
    filaments: usize,
    /// Contours of the envelope (more than 1: the roller splits the yarn; the figures are the
    /// largest's).
    components: usize,
}

#[derive(Debug, Serialize)]
struct Report {
    step: usize,
    thickness: f64,
    crimp: BTreeMap<String, f64>,
    yarns: Vec<YarnSection>,
    fibre_volume_fraction_cell: f64,
    /// The deepest penetration by the last converged increment's contact elements [× r].
    max_penetration_ratio: f64,
    /// The deepest penetration a contact detection at the final state finds [× r] (absent
    /// without contact): where filaments slid along each other within an increment it can
    /// exceed the elements' (docs/contact.md, "Known limits").
    #[serde(skip_serializing_if = "Option::is_none")]
    max_penetration_detected: Option<f64>,
    crossings_checked: usize,
    crossings_in_order: usize,
    crossings_out_of_order: Vec<(usize, usize)>,
}

/// The reference axis of each yarn: its first filament's ends, and its filaments.
type Axes = BTreeMap<usize, (Vector3<f64>, Vector3<f64>, Vec<usize>)>;

/// Stacking order at the crossings of the yarns' reference axes: crossings checked, in order,
/// and the pairs out of order.
fn stacking_check(m: &Model, q: &[f64], axes: &Axes) -> (usize, usize, Vec<(usize, usize)>) {
    let (mut checked, mut good, mut bad) = (0, 0, Vec::new());
    if let Some(st) = &m.stacking {
        let list: Vec<_> = axes.iter().collect();
        for (i, (&ya, (a0, a1, fa))) in list.iter().enumerate() {
            for (&yb, (b0, b1, fb)) in list.iter().skip(i + 1) {
                let (s, t) = tela_core::contact::beams::closest_points(a0, a1, b0, b1);
                let (pa, pb) = (a0 + (a1 - a0) * s, b0 + (b1 - b0) * t);
                if (pa - pb).norm() > 1e-6 * (a1 - a0).norm() {
                    continue;
                }
                let order = st.order(ya, yb, &((pa + pb) * 0.5));
                if order == 0 {
                    continue;
                }
                let mean_z = |fils: &Vec<usize>, s: f64| {
                    fils.iter()
                        .map(|&f| m.point_at(q, f, s * m.elements[f].len() as f64).z)
                        .sum::<f64>()
                        / fils.len() as f64
                };
                let dz = mean_z(fa, s) - mean_z(fb, t);
                checked += 1;
                if (dz > 0.0) == (order > 0) {
                    good += 1;
                } else {
                    bad.push((ya, yb));
                }
            }
        }
    }
    (checked, good, bad)
}

fn build(frame: &Frame) -> Result<Report> {
    let m = frame.model;
    let q = frame.q;
    let (mut zmin, mut zmax) = (f64::MAX, f64::MIN);
    let (mut xy_min, mut xy_max) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    let mut volume = 0.0;
    let mut crimp: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut yarns: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (f, fil) in m.filaments.iter().enumerate() {
        let r = fil.section.radius;
        let pts: Vec<Vector3<f64>> = (0..fil.n_nodes)
            .map(|i| m.position(q, fil.first_node + i))
            .collect();
        for p in &pts {
            zmin = zmin.min(p.z - r);
            zmax = zmax.max(p.z + r);
            xy_min = xy_min.inf(p);
            xy_max = xy_max.sup(p);
        }
        let length: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        let chord = (pts[pts.len() - 1] - pts[0]).norm();
        let reference: f64 = (0..fil.n_nodes - 1)
            .map(|i| {
                (m.position(&m.reference, fil.first_node + i + 1)
                    - m.position(&m.reference, fil.first_node + i))
                .norm()
            })
            .sum();
        volume += std::f64::consts::PI * r * r * reference;
        if chord > 0.0 {
            let family = fil
                .path
                .first()
                .cloned()
                .unwrap_or_else(|| "filaments".into());
            let e = crimp.entry(family).or_insert((0.0, 0));
            e.0 += length / chord - 1.0;
            e.1 += 1;
        }
        if let Some(y) = fil.yarn {
            yarns.entry(y).or_default().push(f);
        }
    }
    let thickness = zmax - zmin;
    let area = (xy_max.x - xy_min.x) * (xy_max.y - xy_min.y);
    // Yarn sections at mid-length (their envelopes), and the reference axis of each yarn for
    // the stacking check.
    let mut sections = Vec::new();
    let mut axes = BTreeMap::new();
    for (&y, fils) in &yarns {
        let f0 = &m.filaments[fils[0]];
        let a = m.position(&m.reference, f0.first_node);
        let b = m.position(&m.reference, f0.first_node + f0.n_nodes - 1);
        let cut = envelope::cut::cut_yarn(m, q, fils, 0.5);
        let sec = envelope::cut::section(&cut, envelope::DEFAULT_ROLLER).map_err(|e| {
            Error::Other(format!(
                "FabricReport: the envelope of yarn {y} at mid-length: {e}"
            ))
        })?;
        sections.push(YarnSection {
            yarn: y,
            family: f0.path.first().cloned().unwrap_or_default(),
            area: sec.area,
            width: sec.width,
            height: sec.height,
            fibre_volume_fraction: sec.fibre_volume_fraction,
            filaments: sec.contour.discs.len(),
            components: sec.components,
        });
        axes.insert(y, (a, b, fils.clone()));
    }
    let (checked, good, bad) = stacking_check(m, q, &axes);
    let max_penetration_ratio = frame.penetration.map_or_else(
        || {
            frame
                .contact
                .iter()
                .map(|e| -e.gap / e.scale.radius)
                .fold(0.0, f64::max)
        },
        |p| p.elements,
    );
    Ok(Report {
        step: frame.record.step,
        thickness,
        crimp: crimp
            .into_iter()
            .map(|(k, (s, n))| (k, s / n as f64))
            .collect(),
        yarns: sections,
        fibre_volume_fraction_cell: if area > 0.0 && thickness > 0.0 {
            volume / (area * thickness)
        } else {
            0.0
        },
        max_penetration_ratio,
        max_penetration_detected: frame.penetration.map(|p| p.detected),
        crossings_checked: checked,
        crossings_in_order: good,
        crossings_out_of_order: bad,
    })
}

impl OutputWriter for ReportWriter {
    fn write(&mut self, frame: &Frame) -> Result<()> {
        if !frame.last || self.written {
            return Ok(());
        }
        let r = build(frame)?;
        let json = serde_json::to_string_pretty(&r).map_err(|e| Error::Other(e.to_string()))?;
        write_atomic(&self.dir.join("report.json"), json.as_bytes())?;
        let mut t = format!(
            "Fabric report, step {}\n\nthickness            {:.5}\n",
            r.step, r.thickness
        );
        for (k, v) in &r.crimp {
            t.push_str(&format!("crimp ({k:<10})   {:.3} %\n", 100.0 * v));
        }
        t.push_str(&format!(
            "fibre volume fraction (cell)   {:.3}\n",
            r.fibre_volume_fraction_cell
        ));
        t.push_str(&format!(
            "max penetration      {:.3} % of r by the contact elements{}\n",
            100.0 * r.max_penetration_ratio,
            r.max_penetration_detected
                .map(|d| format!(", {:.3} % by a detection at this state", 100.0 * d))
                .unwrap_or_default()
        ));
        t.push_str(&format!("stacking order       {} of {} crossings respected\n\nyarn sections at mid-length (envelope by a roller of {} r_M)\nyarn  family   area        width     height    Vf     filaments\n", r.crossings_in_order, r.crossings_checked, envelope::DEFAULT_ROLLER));
        for y in &r.yarns {
            t.push_str(&format!(
                "{:<5} {:<8} {:<11.5e} {:<9.5} {:<9.5} {:.3}  {}{}\n",
                y.yarn,
                y.family,
                y.area,
                y.width,
                y.height,
                y.fibre_volume_fraction,
                y.filaments,
                if y.components > 1 {
                    format!(" (largest of {} parts)", y.components)
                } else {
                    String::new()
                }
            ));
        }
        write_atomic(&self.dir.join("report.txt"), t.as_bytes())?;
        self.written = true;
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        if self.written {
            vec!["report.json".into(), "report.txt".into()]
        } else {
            Vec::new()
        }
    }
}

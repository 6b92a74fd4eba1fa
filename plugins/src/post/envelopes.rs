//! Yarn envelopes for ParaView (§4.3 of the paper, Figures 7–8): each yarn cut at stations
//! along its mean axis, each cut enveloped by the roughness roller (`crate::post::envelope`),
//! the contours joined from cut to cut into one surface per yarn.
//!
//! Per written step, `envelopes/envelopes_<step>.vtp` (listed in `envelopes.pvd`): polygons —
//! quadrilaterals between successive contours, each resampled to `points` points equally
//! spaced along it, and a cap at both ends — with point fields `yarn`, `station` (fraction of
//! the mean axis), `area`, `width`, `height` and `fibre_volume_fraction` of the cut the point
//! belongs to, and cell field `yarn`. At the last step, `envelopes.csv`: the section figures
//! of every yarn at every station. A yarn's surface is broken where a cut meets none of its
//! filaments; the figures and the surface are those of the envelope's largest contour, and the
//! CSV counts the contours (`components`).

use crate::post::envelope::cut::{cut_yarn, section};
use std::path::{Path, PathBuf};
use tela_core::output::{write_atomic, write_collection, Frame, Output, OutputWriter};
use tela_core::prelude::*;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataArray, DataSet, ElementType, IOBuffer, PolyDataPiece,
    Version, VertexNumbers, Vtk,
};

fn d_roller() -> f64 {
    crate::post::envelope::DEFAULT_ROLLER
}
fn d_stations() -> usize {
    24
}
fn d_points() -> usize {
    48
}
fn d_every() -> usize {
    1
}

/// Yarn envelope surfaces by the roughness roller: `envelopes.pvd` (one `.vtp` per written
/// step) and, at the last step, `envelopes.csv` (area, width, height and fibre volume fraction
/// of every yarn at every station).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct YarnEnvelopes {
    /// Radius of the roller, in macro-filament radii r_M (the yarn's largest) (15 in the paper).
    #[serde(default = "d_roller")]
    pub roller: f64,
    /// Cuts per yarn, normal to its mean axis at fractions (k + ½)/n of it, k = 0 … n − 1.
    #[serde(default = "d_stations")]
    pub stations: usize,
    /// Points of each contour on the surface.
    #[serde(default = "d_points")]
    pub points: usize,
    /// Write every n-th converged step (the last step is always written).
    #[serde(default = "d_every")]
    pub every: usize,
}

impl Default for YarnEnvelopes {
    fn default() -> Self {
        Self {
            roller: d_roller(),
            stations: d_stations(),
            points: d_points(),
            every: d_every(),
        }
    }
}

impl Validate for YarnEnvelopes {
    fn validate(&self) -> Result<(), ParamError> {
        positive("roller", self.roller)?;
        if self.stations < 2 {
            return Err(ParamError::new("stations", "must be at least 2"));
        }
        if self.points < 8 {
            return Err(ParamError::new("points", "must be at least 8"));
        }
        if self.every == 0 {
            return Err(ParamError::new("every", "must be at least 1"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::output::Output, YarnEnvelopes);

/// The filaments of each yarn, in yarn order.
fn yarns(m: &Model) -> Vec<(usize, Vec<usize>)> {
    let mut y: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (f, fil) in m.filaments.iter().enumerate() {
        if let Some(k) = fil.yarn {
            y.entry(k).or_default().push(f);
        }
    }
    y.into_iter().collect()
}

impl Output for YarnEnvelopes {
    fn series(&self) -> Vec<String> {
        vec!["envelopes.pvd".into(), "envelopes.csv".into()]
    }
    fn open(&self, dir: &Path, model: &Model) -> Result<Box<dyn OutputWriter>> {
        if yarns(model).is_empty() {
            return Err(Error::Other(
                "YarnEnvelopes: the topology groups no filaments into yarns".into(),
            ));
        }
        let sub = dir.join("envelopes");
        std::fs::create_dir_all(&sub).map_err(|e| Error::io(&sub, e))?;
        Ok(Box::new(EnvelopeWriter {
            params: self.clone(),
            dir: dir.to_path_buf(),
            written: Vec::new(),
            last: 0,
            csv: false,
        }))
    }
}

struct EnvelopeWriter {
    params: YarnEnvelopes,
    dir: PathBuf,
    written: Vec<(f64, PathBuf)>,
    last: usize,
    csv: bool,
}

/// One cut's figures and contour points.
struct Ring {
    station: f64,
    area: f64,
    width: f64,
    height: f64,
    vf: f64,
    filaments: usize,
    components: usize,
    missing: usize,
    points: Vec<Vector3<f64>>,
}

impl EnvelopeWriter {
    fn file(step: usize) -> PathBuf {
        PathBuf::from("envelopes").join(format!("envelopes_{step:06}.vtp"))
    }

    /// The rings of every yarn (None where a cut meets none of its filaments).
    fn rings(&self, frame: &Frame) -> Result<Vec<(usize, String, Vec<Option<Ring>>)>> {
        let m = frame.model;
        let n = self.params.stations;
        yarns(m)
            .into_iter()
            .map(|(y, fils)| {
                let family = m.filaments[fils[0]]
                    .path
                    .first()
                    .cloned()
                    .unwrap_or_default();
                let rings = (0..n)
                    .map(|k| {
                        let at = (k as f64 + 0.5) / n as f64;
                        let cut = cut_yarn(m, frame.q, &fils, at);
                        if cut.discs.is_empty() {
                            return Ok(None);
                        }
                        let s = section(&cut, self.params.roller).map_err(|e| {
                            Error::Other(format!(
                                "YarnEnvelopes: yarn {y} at station {at:.4} of its axis: {e}"
                            ))
                        })?;
                        Ok(Some(Ring {
                            station: at,
                            area: s.area,
                            width: s.width,
                            height: s.height,
                            vf: s.fibre_volume_fraction,
                            filaments: s.contour.discs.len(),
                            components: s.components,
                            missing: cut.missing,
                            points: s
                                .contour
                                .resample(self.params.points)
                                .into_iter()
                                .map(|p| cut.to_3d(p))
                                .collect(),
                        }))
                    })
                    .collect::<Result<Vec<_>>>()?;
                Ok((y, family, rings))
            })
            .collect()
    }
}

fn scalars(name: &str, data: Vec<f64>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.into(),
        elem: ElementType::Scalars {
            num_comp: 1,
            lookup_table: None,
        },
        data: IOBuffer::F64(data),
    })
}

/// The surfaces as one poly-data piece.
fn surfaces(rings: &[(usize, String, Vec<Option<Ring>>)], np: usize, step: usize) -> Vtk {
    let mut pts = Vec::new();
    let mut fields: [Vec<f64>; 6] = Default::default();
    let (mut conn, mut offsets, mut cell_yarn) = (Vec::new(), Vec::new(), Vec::new());
    let mut push_poly = |ids: Vec<u64>, y: usize, conn: &mut Vec<u64>| {
        conn.extend(ids);
        offsets.push(conn.len() as u64);
        cell_yarn.push(y as f64);
    };
    for (y, _, list) in rings {
        // Runs of consecutive cuts that have a contour: one surface each.
        let mut run: Vec<u64> = Vec::new(); // first point index of each ring of the run
        let mut close = |run: &mut Vec<u64>, conn: &mut Vec<u64>| {
            if run.len() >= 2 {
                for w in run.windows(2) {
                    for i in 0..np as u64 {
                        let j = (i + 1) % np as u64;
                        push_poly(vec![w[0] + i, w[0] + j, w[1] + j, w[1] + i], *y, conn);
                    }
                }
                let (a, b) = (run[0], *run.last().unwrap());
                push_poly((0..np as u64).rev().map(|i| a + i).collect(), *y, conn);
                push_poly((0..np as u64).map(|i| b + i).collect(), *y, conn);
            }
            run.clear();
        };
        for ring in list {
            match ring {
                Some(r) => {
                    run.push((pts.len() / 3) as u64);
                    for p in &r.points {
                        pts.extend_from_slice(p.as_slice());
                        for (f, v) in fields
                            .iter_mut()
                            .zip([*y as f64, r.station, r.area, r.width, r.height, r.vf])
                        {
                            f.push(v);
                        }
                    }
                }
                None => close(&mut run, &mut conn),
            }
        }
        close(&mut run, &mut conn);
    }
    let names = [
        "yarn",
        "station",
        "area",
        "width",
        "height",
        "fibre_volume_fraction",
    ];
    Vtk {
        version: Version::new((1, 0)),
        title: format!("tela yarn envelopes, step {step}"),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(PolyDataPiece {
            points: IOBuffer::F64(pts),
            verts: None,
            lines: None,
            polys: Some(VertexNumbers::XML {
                connectivity: conn,
                offsets,
            }),
            strips: None,
            data: Attributes {
                point: names
                    .iter()
                    .zip(fields)
                    .map(|(n, f)| scalars(n, f))
                    .collect(),
                cell: vec![scalars("yarn", cell_yarn)],
            },
        }),
    }
}

impl OutputWriter for EnvelopeWriter {
    fn resume(&mut self, records: &[tela_core::solver::StepRecord]) -> Result<()> {
        for r in records {
            let rel = Self::file(r.step);
            if self.dir.join(&rel).is_file() {
                self.written.push((r.stage as f64 + r.lambda, rel));
                self.last = r.step;
            }
        }
        Ok(())
    }
    fn write(&mut self, frame: &Frame) -> Result<()> {
        let step = frame.record.step;
        // The last frame repeats the last converged step, which may already be in the series
        // (a multiple of `every`): then only the table is written.
        let in_series = step == self.last && step != 0;
        if (step % self.params.every != 0 && !frame.last) || (in_series && !frame.last) {
            return Ok(());
        }
        self.last = step;
        let rings = self.rings(frame)?;
        if !in_series {
            let mut bytes = Vec::new();
            surfaces(&rings, self.params.points, step)
                .write_xml(&mut bytes)
                .map_err(|e| Error::Other(format!("VTK: {e:?}")))?;
            let rel = Self::file(step);
            write_atomic(&self.dir.join(&rel), &bytes)?;
            self.written
                .push((frame.record.stage as f64 + frame.record.lambda, rel));
            write_collection(&self.dir.join("envelopes.pvd"), &self.written)?;
        }
        if frame.last {
            let mut t = String::from(
                "yarn,family,station,area,width,height,fibre_volume_fraction,filaments,components,missing\n",
            );
            for (y, family, list) in &rings {
                for r in list.iter().flatten() {
                    t.push_str(&format!(
                        "{y},{family},{},{},{},{},{},{},{},{}\n",
                        r.station,
                        r.area,
                        r.width,
                        r.height,
                        r.vf,
                        r.filaments,
                        r.components,
                        r.missing
                    ));
                }
            }
            write_atomic(&self.dir.join("envelopes.csv"), t.as_bytes())?;
            self.csv = true;
        }
        Ok(())
    }
    fn files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.written.iter().map(|w| w.1.clone()).collect();
        if !self.written.is_empty() {
            v.push("envelopes.pvd".into());
        }
        if self.csv {
            v.push("envelopes.csv".into());
        }
        v
    }
}

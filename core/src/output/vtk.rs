//! ParaView time series: one `.vtu` per output step — each filament one poly-line, with point
//! fields radius, displacement, reaction, directors d₁ d₂ and the beam model's per-element
//! fields averaged to the nodes, cell fields filament index and bundle size — tied together by
//! a `.pvd` collection rewritten after each step.
//! In ParaView: open the `.pvd`, then *Tube* (vary radius by the `radius` array, "absolute")
//! shows the filaments at their real size.

use super::{write_atomic, write_atomic_with, Frame, Output, OutputWriter};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::registry::{ParamError, Validate};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vtkio::model::*;

fn one() -> usize {
    1
}
fn default_name() -> String {
    "filaments".into()
}

/// ParaView series (`.pvd` + one `.vtu` per written step) of the filaments.
#[derive(Debug, Clone, Serialize, Deserialize, crate::Params)]
#[serde(deny_unknown_fields)]
pub struct ParaView {
    /// Write every n-th converged step (the last step is always written).
    #[serde(default = "one")]
    pub every: usize,
    /// Base name of the files.
    #[serde(default = "default_name")]
    pub name: String,
}

impl Default for ParaView {
    fn default() -> Self {
        Self {
            every: 1,
            name: default_name(),
        }
    }
}

impl Validate for ParaView {
    fn validate(&self) -> Result<(), ParamError> {
        if self.every == 0 {
            return Err(ParamError::new("every", "must be at least 1"));
        }
        if self.name.is_empty() || self.name.contains('/') {
            return Err(ParamError::new(
                "name",
                "must be a plain, non-empty file name",
            ));
        }
        Ok(())
    }
}
crate::register_plugin!(crate::output::Output, ParaView);

impl Output for ParaView {
    fn series(&self) -> Vec<String> {
        vec![
            format!("{}.pvd", self.name),
            format!("{}_contacts.pvd", self.name),
        ]
    }
    fn open(&self, dir: &Path, _model: &Model) -> Result<Box<dyn OutputWriter>> {
        std::fs::create_dir_all(dir.join(&self.name))
            .map_err(|e| Error::io(dir.join(&self.name), e))?;
        Ok(Box::new(PvdWriter {
            params: self.clone(),
            dir: dir.to_path_buf(),
            written: Vec::new(),
            contacts: Vec::new(),
            last_step: 0,
        }))
    }
}

struct PvdWriter {
    params: ParaView,
    dir: PathBuf,
    written: Vec<(f64, PathBuf)>,
    /// Contact-element files, one series of their own (`<name>_contacts.pvd`).
    contacts: Vec<(f64, PathBuf)>,
    last_step: usize,
}

impl PvdWriter {
    fn frame_file(&self, step: usize) -> PathBuf {
        PathBuf::from(&self.params.name).join(format!("{}_{:06}.vtu", self.params.name, step))
    }
    fn contacts_file(&self, step: usize) -> PathBuf {
        PathBuf::from(&self.params.name).join(format!("contacts_{:06}.vtu", step))
    }
}

impl OutputWriter for PvdWriter {
    fn resume(&mut self, records: &[crate::solver::StepRecord]) -> Result<()> {
        for r in records {
            let time = r.stage as f64 + r.lambda;
            let (rel, crel) = (self.frame_file(r.step), self.contacts_file(r.step));
            if self.dir.join(&rel).is_file() {
                self.written.push((time, rel));
                self.last_step = r.step;
            }
            if self.dir.join(&crel).is_file() {
                self.contacts.push((time, crel));
            }
        }
        Ok(())
    }
    fn write(&mut self, frame: &Frame) -> Result<()> {
        let step = frame.record.step;
        if step % self.params.every != 0 && !frame.last || step == self.last_step && step != 0 {
            return Ok(());
        }
        self.last_step = step;
        let rel = self.frame_file(step);
        write_vtk(&self.dir.join(&rel), to_vtk(frame))?;
        // "time" of the series: cumulative load (stage index + λ), monotone across stages.
        let time = frame.record.stage as f64 + frame.record.lambda;
        self.written.push((time, rel));
        if !frame.contact.is_empty() {
            let crel = self.contacts_file(step);
            write_vtk(&self.dir.join(&crel), contacts_vtk(frame))?;
            self.contacts.push((time, crel));
        }
        self.write_pvd()
    }
    fn files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self
            .written
            .iter()
            .chain(&self.contacts)
            .map(|w| w.1.clone())
            .collect();
        v.push(PathBuf::from(format!("{}.pvd", self.params.name)));
        if !self.contacts.is_empty() {
            v.push(PathBuf::from(format!("{}_contacts.pvd", self.params.name)));
        }
        v
    }
}

impl PvdWriter {
    fn write_pvd(&self) -> Result<()> {
        write_collection(
            &self.dir.join(format!("{}.pvd", self.params.name)),
            &self.written,
        )?;
        if !self.contacts.is_empty() {
            write_collection(
                &self.dir.join(format!("{}_contacts.pvd", self.params.name)),
                &self.contacts,
            )?;
        }
        Ok(())
    }
}

/// Writes a ParaView collection (`.pvd`) of `(time, file)` entries, files relative to it.
pub fn write_collection(path: &Path, files: &[(f64, PathBuf)]) -> Result<()> {
    {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in files {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
                f.display()
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(path, s.as_bytes())
    }
}

/// Streams a VTK XML file to `path` atomically (no copy of the encoded file in memory).
fn write_vtk(path: &Path, vtk: Vtk) -> Result<()> {
    write_atomic_with(path, |w| {
        vtk.write_xml(w)
            .map_err(|e| std::io::Error::other(format!("VTK: {e:?}")))
    })
}

/// Contact elements as vertices at the midpoint of their two particles, with the gap, the
/// normal and friction forces, the normal, and stick (1) / slip (0).
fn contacts_vtk(frame: &Frame) -> Vtk {
    let n = frame.contact.len();
    let mut pts = Vec::with_capacity(3 * n);
    let (mut gap, mut fnorm, mut ffric, mut normal, mut stick, mut tool) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    for el in frame.contact {
        let x = (el.a.position(frame.q) + el.b.position(frame.q)) * 0.5;
        pts.extend_from_slice(x.as_slice());
        gap.push(el.gap);
        fnorm.push(el.normal_force);
        ffric.extend_from_slice(el.friction_force.as_slice());
        normal.extend_from_slice(el.normal.as_slice());
        stick.push(if el.normal_force > 0.0 && el.sticking {
            1.0
        } else {
            0.0
        });
        tool.push(match el.pair {
            crate::contact::element::Pair::Filaments { .. } => 0.0,
            crate::contact::element::Pair::Tool { .. } => 1.0,
        });
    }
    Vtk {
        version: Version::new((1, 0)),
        title: format!("tela contacts, step {}", frame.record.step),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: IOBuffer::F64(pts),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: vec![
                    scalars("gap", gap),
                    scalars("normal_force", fnorm),
                    vectors("friction_force", ffric),
                    vectors("normal", normal),
                    scalars("sticking", stick),
                    scalars("with_tool", tool),
                ],
                cell: vec![],
            },
        }),
    }
}

fn vectors(name: &str, data: Vec<f64>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.into(),
        elem: ElementType::Vectors,
        data: IOBuffer::F64(data),
    })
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

fn to_vtk(frame: &Frame) -> Vtk {
    let m = frame.model;
    let q = frame.q;
    // The points are the filaments' nodes; the rigid bodies' auxiliary nodes (numbered after
    // them) are not drawn, so no point array may count them.
    let nn = m.n_filament_nodes();
    let mut points = Vec::with_capacity(3 * nn);
    let mut disp = Vec::with_capacity(3 * nn);
    let mut reaction = Vec::with_capacity(3 * nn);
    let mut radius = Vec::with_capacity(nn);
    let mut filament_id = Vec::with_capacity(nn);
    let n_dirs = if m.has_section_frames() { 2 } else { 0 };
    let mut dirs: Vec<Vec<f64>> = vec![Vec::with_capacity(3 * nn); n_dirs];
    for (fi, f) in m.filaments.iter().enumerate() {
        for n in f.first_node..f.first_node + f.n_nodes {
            let x = m.position(q, n);
            let x0 = m.position(&m.reference, n);
            let rf = m.position(frame.reactions, n);
            points.extend_from_slice(x.as_slice());
            disp.extend_from_slice((x - x0).as_slice());
            reaction.extend_from_slice(rf.as_slice());
            radius.push(f.section.radius);
            filament_id.push(fi as f64);
            for (i, d) in dirs.iter_mut().enumerate() {
                d.extend_from_slice(m.director(q, n, i).unwrap().as_slice());
            }
        }
    }
    // One poly-line cell per filament (smooth tubes in ParaView); the per-element fields of the
    // beam model are averaged to the nodes (the mean of the elements sharing a node).
    let mut connectivity = Vec::with_capacity(nn);
    let mut offsets = Vec::with_capacity(m.filaments.len());
    let mut types = Vec::with_capacity(m.filaments.len());
    let names = m
        .elements
        .first()
        .map(|s| s.field_names())
        .unwrap_or_default();
    let mut node_fields: Vec<Vec<f64>> = vec![vec![0.0; nn]; names.len()];
    let mut counts = vec![0u32; nn];
    let mut cell_filament = Vec::with_capacity(m.filaments.len());
    let mut cell_bundle = Vec::with_capacity(m.filaments.len());
    let p = m.layout.per_node;
    let mut vals = Vec::new();
    for (fi, f) in m.filaments.iter().enumerate() {
        connectivity.extend((f.first_node..f.first_node + f.n_nodes).map(|n| n as u64));
        offsets.push(connectivity.len() as u64);
        types.push(CellType::PolyLine);
        cell_filament.push(fi as f64);
        cell_bundle.push(f.section.bundle);
        let set = &m.elements[fi];
        let mut qe = vec![0.0; set.nodes_per_element() * p];
        for e in 0..set.len() {
            let nodes = set.nodes(e);
            for (a, &n) in nodes.iter().enumerate() {
                let g = (f.first_node + n) * p;
                qe[a * p..(a + 1) * p].copy_from_slice(&q[g..g + p]);
            }
            vals.clear();
            set.fields(e, &qe, &mut vals);
            for &n in nodes {
                let g = f.first_node + n;
                counts[g] += 1;
                for (k, v) in vals.iter().enumerate().take(names.len()) {
                    node_fields[k][g] += v;
                }
            }
        }
    }
    for field in &mut node_fields {
        for (v, &c) in field.iter_mut().zip(&counts) {
            if c > 0 {
                *v /= c as f64;
            }
        }
    }
    let mut point = vec![
        scalars("radius", radius),
        vectors("displacement", disp),
        vectors("reaction", reaction),
        scalars("filament", filament_id),
    ];
    for (i, d) in dirs.into_iter().enumerate() {
        point.push(vectors(&format!("d{}", i + 1), d));
    }
    for (name, v) in names.iter().zip(node_fields) {
        point.push(scalars(name, v));
    }
    let cell = vec![
        scalars("filament", cell_filament),
        scalars("bundle", cell_bundle),
    ];
    Vtk {
        version: Version::new((1, 0)),
        title: format!(
            "tela step {} ({} λ={})",
            frame.record.step, frame.record.stage_name, frame.record.lambda
        ),
        byte_order: ByteOrder::LittleEndian,
        file_path: None,
        data: DataSet::inline(UnstructuredGridPiece {
            points: IOBuffer::F64(points),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity,
                    offsets,
                },
                types,
            },
            data: Attributes { point, cell },
        }),
    }
}

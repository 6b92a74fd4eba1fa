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
use std::io::Write;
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
            write_atomic_with(&self.dir.join(&crel), |w| write_contacts_vtu(w, frame))?;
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
/// normal and friction forces, the normal, stick (1) / slip (0) and whether the other side is
/// a tool — streamed array by array, each value computed as it is encoded: the paper's cell
/// has 5.1 M elements at its superimposed start, whose arrays and their encoding through
/// vtkio took 4.4 GB (docs/PERFORMANCE.md). The same file as vtkio writes: inline binary
/// arrays, base64 of a UInt64 byte count followed by the values.
fn write_contacts_vtu(w: &mut dyn Write, frame: &Frame) -> std::io::Result<()> {
    use crate::contact::element::Pair;
    let els = frame.contact;
    let n = els.len();
    write!(
        w,
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
         byte_order=\"LittleEndian\" header_type=\"UInt64\"><UnstructuredGrid>\
         <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\
         <PointData Scalars=\"gap\" Vectors=\"friction_force\">"
    )?;
    let f64s = |w: &mut dyn Write, name: &str, c: usize, v: &dyn Fn(usize, &mut [f64])| {
        let mut x = [0.0; 3];
        binary_array(w, "Float64", name, c, 8 * c * n, &mut |out| {
            for i in 0..n {
                v(i, &mut x[..c]);
                for y in &x[..c] {
                    out.extend_from_slice(&y.to_le_bytes());
                }
            }
        })
    };
    f64s(w, "gap", 1, &|i, x| x[0] = els[i].gap)?;
    f64s(w, "normal_force", 1, &|i, x| x[0] = els[i].normal_force)?;
    f64s(w, "friction_force", 3, &|i, x| {
        x.copy_from_slice(els[i].friction_force.as_slice())
    })?;
    f64s(w, "normal", 3, &|i, x| {
        x.copy_from_slice(els[i].normal.as_slice())
    })?;
    f64s(w, "sticking", 1, &|i, x| {
        let e = &els[i];
        x[0] = if e.normal_force > 0.0 && e.sticking {
            1.0
        } else {
            0.0
        }
    })?;
    f64s(w, "with_tool", 1, &|i, x| {
        x[0] = match els[i].pair {
            Pair::Filaments { .. } => 0.0,
            Pair::Tool { .. } => 1.0,
        }
    })?;
    write!(w, "</PointData><Points>")?;
    f64s(w, "", 3, &|i, x| {
        let e = &els[i];
        let p = (e.a.position(frame.q) + e.b.position(frame.q)) * 0.5;
        x.copy_from_slice(p.as_slice())
    })?;
    write!(w, "</Points><Cells>")?;
    let ints = |w: &mut dyn Write, name: &str, first: u64| {
        binary_array(w, "UInt64", name, 1, 8 * n, &mut |out| {
            for i in 0..n as u64 {
                out.extend_from_slice(&(first + i).to_le_bytes());
            }
        })
    };
    ints(w, "connectivity", 0)?;
    ints(w, "offsets", 1)?;
    binary_array(w, "UInt8", "types", 1, n, &mut |out| {
        for _ in 0..n {
            out.extend_from_slice(&[1u8]); // VTK_VERTEX
        }
    })?;
    write!(w, "</Cells></Piece></UnstructuredGrid></VTKFile>")
}

/// One inline binary `DataArray` of `bytes` bytes, whose values `fill` appends to a buffer
/// that is encoded every `CHUNK` (64 kB) bytes.
fn binary_array(
    w: &mut dyn Write,
    ty: &str,
    name: &str,
    components: usize,
    bytes: usize,
    fill: &mut dyn FnMut(&mut dyn Sink),
) -> std::io::Result<()> {
    let name = if name.is_empty() {
        String::new()
    } else {
        format!(" Name=\"{name}\"")
    };
    write!(
        w,
        "<DataArray type=\"{ty}\"{name} format=\"binary\" NumberOfComponents=\"{components}\">"
    )?;
    let mut enc = base64::write::EncoderWriter::new(&mut *w, base64::STANDARD);
    let mut out = Chunked {
        buf: Vec::with_capacity(CHUNK + 64),
        enc: &mut enc,
        err: None,
    };
    out.extend_from_slice(&(bytes as u64).to_le_bytes());
    fill(&mut out);
    out.flush();
    if let Some(e) = out.err {
        return Err(e);
    }
    enc.finish()?;
    drop(enc);
    write!(w, "</DataArray>")
}

const CHUNK: usize = 1 << 16;

/// A byte buffer that hands itself to the encoder every `CHUNK` bytes (the first write error
/// is kept and ends the writing).
struct Chunked<'a, W: Write> {
    buf: Vec<u8>,
    enc: &'a mut base64::write::EncoderWriter<W>,
    err: Option<std::io::Error>,
}

/// Where an array's values go.
trait Sink {
    fn extend_from_slice(&mut self, b: &[u8]);
}

impl<W: Write> Sink for Chunked<'_, W> {
    fn extend_from_slice(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= CHUNK {
            self.flush();
        }
    }
}

impl<W: Write> Chunked<'_, W> {
    fn flush(&mut self) {
        if self.err.is_none() {
            if let Err(e) = self.enc.write_all(&self.buf) {
                self.err = Some(e);
            }
        }
        self.buf.clear();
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

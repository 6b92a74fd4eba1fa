//! The ParaView files are valid VTK (issue 14, item 12): every array of every written file
//! holds as many tuples as its piece has points (point data, coordinates) or cells (cell
//! data, offsets, types), the connectivity ends where the last offset says, and every file a
//! collection names exists. Read back two ways: by our own reader of the raw XML (independent
//! of the writer: it decodes each binary array's byte count from its header) and by vtkio's
//! parser; and by meshio when Python has it (an optional independent reader; skipped, and said
//! so, when it is not installed).
//!
//! Regression: the quick start's point arrays `axial_strain`, `section_area_strain` and
//! `energy_per_length` held 220 values for 176 points (the rigid bodies' nodes were counted),
//! which VTK 9.7 read silently truncated and meshio 5.3 refused.

mod common;
use common::*;
use std::path::{Path, PathBuf};

/// The value of attribute `name` in an XML tag.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    tag[i..].split('"').next()
}

/// Bytes of a base64 prefix (standard alphabet), enough for the 8-byte header.
fn base64_prefix(s: &str, n: usize) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => 0,
    };
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4).take(n.div_ceil(3)) {
        let v = chunk
            .iter()
            .enumerate()
            .fold(0u32, |a, (i, &c)| a | (val(c) as u32) << (18 - 6 * i));
        out.extend_from_slice(&[(v >> 16) as u8, (v >> 8) as u8, v as u8]);
    }
    out.truncate(n);
    out
}

/// One data array of a `.vtu`: where it sits, its name, components and number of values.
#[derive(Debug)]
struct Array {
    section: String,
    name: String,
    components: usize,
    values: usize,
}

/// Our reader: the piece's point and cell counts and every array's value count, from the
/// headers of the binary (base64, UInt64 header) arrays.
fn read_vtu(text: &str) -> (usize, usize, Vec<Array>) {
    let piece = text.split("<Piece").nth(1).expect("a Piece");
    let piece_tag = piece.split('>').next().unwrap();
    let points: usize = attr(piece_tag, "NumberOfPoints").unwrap().parse().unwrap();
    let cells: usize = attr(piece_tag, "NumberOfCells").unwrap().parse().unwrap();
    assert_eq!(attr(text, "header_type"), Some("UInt64"));
    let mut arrays = Vec::new();
    let mut section = String::new();
    let mut rest = piece;
    while let Some(i) = rest.find('<') {
        rest = &rest[i + 1..];
        let tag = rest.split('>').next().unwrap();
        let name = tag.split_whitespace().next().unwrap_or("");
        if ["PointData", "CellData", "Points", "Cells"].contains(&name) {
            section = name.to_string();
        }
        if name == "DataArray" {
            assert_eq!(attr(tag, "format"), Some("binary"), "{tag}");
            let size = match attr(tag, "type").unwrap() {
                "Float64" | "UInt64" | "Int64" => 8,
                "Float32" | "UInt32" | "Int32" => 4,
                "UInt8" | "Int8" => 1,
                t => panic!("type {t}"),
            };
            let body = &rest[tag.len() + 1..];
            let body = body[..body.find('<').unwrap()].trim();
            let header = base64_prefix(body, 8);
            let bytes = u64::from_le_bytes(header.try_into().unwrap()) as usize;
            assert_eq!(bytes % size, 0, "{tag}");
            arrays.push(Array {
                section: section.clone(),
                name: attr(tag, "Name").unwrap_or("").to_string(),
                components: attr(tag, "NumberOfComponents").map_or(1, |c| c.parse().unwrap()),
                values: bytes / size,
            });
        }
    }
    (points, cells, arrays)
}

/// Checks one `.vtu` both ways; returns its point count.
fn check_vtu(file: &Path) -> usize {
    let text = std::fs::read_to_string(file).unwrap();
    let (points, cells, arrays) = read_vtu(&text);
    let who = file.display();
    for a in &arrays {
        let tuples = match (a.section.as_str(), a.name.as_str()) {
            ("PointData", _) | ("Points", _) => points,
            ("CellData", _) | ("Cells", "offsets") | ("Cells", "types") => cells,
            ("Cells", "connectivity") => continue,
            s => panic!("{who}: array {s:?}"),
        };
        assert_eq!(
            a.values,
            tuples * a.components,
            "{who}: {} '{}' holds {} values for {tuples} × {}",
            a.section,
            a.name,
            a.values,
            a.components
        );
    }
    // vtkio's parser: the same counts, and the connectivity within the points.
    let vtk = vtkio::Vtk::import(file).unwrap_or_else(|e| panic!("{who}: {e:?}"));
    let vtkio::model::DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("{who}: not an unstructured grid");
    };
    assert_eq!(pieces.len(), 1);
    let vtkio::model::Piece::Inline(p) = &pieces[0] else {
        panic!("{who}: piece not inline");
    };
    assert_eq!(p.points.len(), 3 * points, "{who}: points");
    let vtkio::model::VertexNumbers::XML {
        connectivity,
        offsets,
    } = &p.cells.cell_verts
    else {
        panic!("{who}: cells not in XML form");
    };
    assert_eq!(offsets.len(), cells);
    assert_eq!(p.cells.types.len(), cells);
    assert_eq!(
        offsets.last().copied().unwrap_or(0) as usize,
        connectivity.len()
    );
    assert!(connectivity.iter().all(|&c| (c as usize) < points.max(1)));
    for (data, n) in [(&p.data.point, points), (&p.data.cell, cells)] {
        for a in data {
            if let vtkio::model::Attribute::DataArray(d) = a {
                let comps = match d.elem {
                    vtkio::model::ElementType::Vectors => 3,
                    vtkio::model::ElementType::Scalars { num_comp, .. } => num_comp as usize,
                    _ => d.data.len() / n.max(1),
                };
                assert_eq!(d.data.len(), n * comps, "{who}: '{}' (vtkio)", d.name);
            }
        }
    }
    points
}

/// Files a `.pvd` collection names (relative to its directory).
fn collection(pvd: &Path) -> Vec<PathBuf> {
    let text = std::fs::read_to_string(pvd).unwrap();
    assert!(text.contains("type=\"Collection\""), "{}", pvd.display());
    text.split("file=\"")
        .skip(1)
        .map(|s| PathBuf::from(s.split('"').next().unwrap()))
        .collect()
}

#[test]
fn every_written_vtk_file_matches_its_point_and_cell_counts() {
    // The quick start (rigid bodies of the hierarchical holding, contacts), every frame.
    let dir = out_dir("paraview_quickstart");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(path("scenarios/quickstart.ron"))
        .unwrap()
        .replace("ParaView(every: 5)", "ParaView(every: 1)");
    let f = dir.join("quickstart.ron");
    std::fs::write(&f, text).unwrap();
    let out = dir.join("out");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_tela"))
        .args([
            "run",
            f.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ])
        .args(["--max-steps", "3"])
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(5), "stopped by --max-steps");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let filament_nodes = 176;
    assert!(
        s["nodes"].as_u64().unwrap() > filament_nodes,
        "the quick start has rigid-body nodes"
    );
    let mut written = Vec::new();
    for (pvd, kind) in [
        ("filaments.pvd", "filaments"),
        ("filaments_contacts.pvd", "contacts"),
    ] {
        let files = collection(&out.join(pvd));
        assert_eq!(files.len(), 3, "{pvd}: one file per step");
        for rel in files {
            let file = out.join(&rel);
            assert!(
                file.is_file(),
                "{pvd} names {} which is missing",
                rel.display()
            );
            let n = check_vtu(&file);
            if kind == "filaments" {
                assert_eq!(n as u64, filament_nodes, "{}", rel.display());
            }
            written.push(file);
        }
    }
    // An independent reader, when installed.
    let meshio = std::process::Command::new("python3")
        .args(["-c", "import meshio"])
        .status()
        .is_ok_and(|s| s.success());
    if meshio {
        for file in &written {
            let ok = std::process::Command::new("python3")
                .args(["-c", "import sys, meshio; meshio.read(sys.argv[1])"])
                .arg(file)
                .status()
                .unwrap();
            assert!(ok.success(), "meshio refuses {}", file.display());
        }
    } else {
        println!("meshio is not installed: the optional independent reader was skipped");
    }
}

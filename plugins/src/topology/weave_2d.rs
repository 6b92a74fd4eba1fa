//! Any 2D weave from its weave matrix: a scenario types the pattern — which yarn is above at
//! each crossing — and the topology generates the yarns straight in z = 0 (`biaxial::Biaxial`)
//! and the stacking order of eq. (9) from it, so that a new weave needs no code.
//!
//! Row i of `pattern` is warp i (along x, at y = (i + ½) s), character j of it the crossing with
//! weft j (along y, at x = (j + ½) s): '1' where the warp passes over the weft, '0' where it
//! passes under. One repeat of the pattern is the periodic cell; `repeats` tiles it. The plain
//! weave is `["10", "01"]`, the 2/2 twill `["1100", "0110", "0011", "1001"]`, the 5-harness
//! satin a warp over four wefts and under one, moved by 2 from each warp to the next
//! (`scenarios/weaves/`, `docs/weaves.md`).
//!
//! A yarn that never changes sides — a row all '1' or all '0' (the warp passes over, or under,
//! every weft), or such a column — does not interlace: nothing holds it in the fabric (it floats
//! on one face, and the separation pushes it off the others as a whole), and it is refused.

use super::biaxial::Biaxial;
use std::sync::Arc;
use tela_core::prelude::*;
use tela_core::topology::StackingOrder;

fn one() -> f64 {
    1.0
}
fn no_repeat() -> (usize, usize) {
    (1, 1)
}

/// A 2D weave from its weave matrix: `pattern[i]` is warp i, its character j '1' where warp i
/// passes over weft j, '0' where under; yarns straight in z = 0, hexagonal bundles.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Weave2D {
    /// The weave matrix, one string per warp yarn (along x), one character per weft yarn
    /// (along y): '1' warp over weft, '0' warp under weft. Rectangular; every row and every
    /// column holds both characters (each yarn interlaces at least once).
    pub pattern: Vec<String>,
    /// Repeats of the pattern (along y: more warps, along x: more wefts).
    #[serde(default = "no_repeat")]
    pub repeats: (usize, usize),
    /// Distance between neighbouring parallel yarns [length].
    pub spacing: f64,
    /// Macro-filaments per yarn (hexagonal arrangement).
    pub filaments_per_yarn: usize,
    /// Radius r_M of the macro-filaments [length].
    pub filament_radius: f64,
    /// Filaments per macro-filament N_f.
    #[serde(default = "one")]
    pub bundle: f64,
    /// Target element length [length].
    pub element_length: f64,
}

impl Validate for Weave2D {
    fn validate(&self) -> Result<(), ParamError> {
        let rows = self.matrix()?;
        let (n, m) = (rows.len(), rows[0].len());
        for (i, row) in rows.iter().enumerate() {
            if row.iter().all(|&o| o == row[0]) {
                let (side, other) = if row[0] {
                    ("over", '0')
                } else {
                    ("under", '1')
                };
                return Err(ParamError::new(
                    format!("pattern[{i}]"),
                    format!(
                        "warp {i} passes {side} every weft and never interlaces: a yarn that never changes sides floats and nothing holds it in the fabric; give row {i} at least one '{other}'"
                    ),
                ));
            }
        }
        for j in 0..m {
            let first = rows[0][j];
            if (0..n).all(|i| rows[i][j] == first) {
                let (side, other) = if first { ("under", '0') } else { ("over", '1') };
                return Err(ParamError::new(
                    "pattern",
                    format!(
                        "weft {j} (character {j} of every row) passes {side} every warp and never interlaces: a yarn that never changes sides floats and nothing holds it in the fabric; give column {j} at least one '{other}'"
                    ),
                ));
            }
        }
        for (f, v) in [
            ("repeats.0", self.repeats.0),
            ("repeats.1", self.repeats.1),
            ("filaments_per_yarn", self.filaments_per_yarn),
        ] {
            if v == 0 {
                return Err(ParamError::new(f, "must be at least 1"));
            }
        }
        positive("spacing", self.spacing)?;
        positive("filament_radius", self.filament_radius)?;
        positive("element_length", self.element_length)?;
        if !(self.bundle >= 1.0) {
            return Err(ParamError::new("bundle", "must be ≥ 1"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::topology::Topology, Weave2D);

impl Weave2D {
    /// The pattern read as a matrix (`true`: warp over weft), checked rectangular and of '0's
    /// and '1's only.
    pub fn matrix(&self) -> Result<Vec<Vec<bool>>, ParamError> {
        if self.pattern.is_empty() {
            return Err(ParamError::new(
                "pattern",
                "is empty: give one string of '0' and '1' per warp yarn",
            ));
        }
        let width = self.pattern[0].chars().count();
        let mut rows = Vec::with_capacity(self.pattern.len());
        for (i, row) in self.pattern.iter().enumerate() {
            let field = format!("pattern[{i}]");
            if width == 0 {
                return Err(ParamError::new(
                    field,
                    "is empty: give one character per weft yarn",
                ));
            }
            if row.chars().count() != width {
                return Err(ParamError::new(
                    field,
                    format!(
                        "has {} characters, row 0 has {width}: the matrix must be rectangular (one character per weft yarn in every row)",
                        row.chars().count()
                    ),
                ));
            }
            let parsed: Result<Vec<bool>, ParamError> = row
                .chars()
                .enumerate()
                .map(|(j, c)| match c {
                    '1' => Ok(true),
                    '0' => Ok(false),
                    c => Err(ParamError::new(
                        field.clone(),
                        format!(
                            "character {j} is {c:?}: write '1' where warp {i} passes over weft {j}, '0' where it passes under"
                        ),
                    )),
                })
                .collect();
            rows.push(parsed?);
        }
        Ok(rows)
    }

    /// The two families and the interlacing of the repeated pattern.
    pub fn biaxial(&self) -> Biaxial<'static> {
        let m = self
            .matrix()
            .expect("a Weave2D is validated when it is read");
        let (n, w) = (m.len(), m[0].len());
        let (warps, wefts) = (
            n.saturating_mul(self.repeats.0),
            w.saturating_mul(self.repeats.1),
        );
        Biaxial {
            families: ["warp", "weft"],
            directions: [Vector3::x(), Vector3::y()],
            counts: [warps, wefts],
            step: self.spacing,
            over: Box::new(move |i, j| m[i % n][j % w]),
            filaments_per_yarn: self.filaments_per_yarn,
            filament_radius: self.filament_radius,
            bundle: self.bundle,
            element_length: self.element_length,
        }
    }
}

impl Topology for Weave2D {
    fn size(&self) -> Option<TopologySize> {
        Some(self.biaxial().size())
    }
    fn filaments(&self) -> Result<Vec<FilamentSpec>> {
        self.biaxial().filaments()
    }
    fn stacking(&self) -> Option<Arc<dyn StackingOrder>> {
        Some(Arc::new(self.biaxial().stacking()))
    }
    fn periods(&self) -> Vec<Vector3<f64>> {
        self.biaxial().periods()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::topology::PlainWeave;

    fn weave(pattern: &[&str]) -> Weave2D {
        Weave2D {
            pattern: pattern.iter().map(|s| s.to_string()).collect(),
            repeats: (1, 1),
            spacing: 2.0,
            filaments_per_yarn: 7,
            filament_radius: 0.1,
            bundle: 1.0,
            element_length: 0.25,
        }
    }

    /// The plain weave typed as a matrix (2 × 2 repeats of ["10", "01"], and the same matrix
    /// written out) is `PlainWeave`: the same filaments node for node and the same stacking
    /// order at every crossing.
    #[test]
    fn the_plain_weave_as_a_matrix_is_plain_weave() {
        let p = PlainWeave {
            warp: 4,
            weft: 4,
            spacing: 2.0,
            filaments_per_yarn: 7,
            filament_radius: 0.1,
            bundle: 1.0,
            element_length: 0.25,
        };
        let tiled = Weave2D {
            repeats: (2, 2),
            ..weave(&["10", "01"])
        };
        let written = weave(&["1010", "0101", "1010", "0101"]);
        let (fp, sp) = (p.filaments().unwrap(), p.stacking().unwrap());
        for w in [tiled, written] {
            w.validate().unwrap();
            let fw = w.filaments().unwrap();
            assert_eq!(fw.len(), fp.len());
            for (a, b) in fw.iter().zip(&fp) {
                assert_eq!(
                    (&a.name, &a.path, a.yarn, &a.nodes, &a.directors),
                    (&b.name, &b.path, b.yarn, &b.nodes, &b.directors)
                );
            }
            let sw = w.stacking().unwrap();
            for i in 0..4 {
                for j in 0..4 {
                    let at = Vector3::new((j as f64 + 0.5) * 2.0, (i as f64 + 0.5) * 2.0, 0.0);
                    for (a, b) in [(i, 4 + j), (4 + j, i)] {
                        assert_eq!(sw.order(a, b, &at), sp.order(a, b, &at));
                        assert_ne!(sw.order(a, b, &at), 0);
                    }
                }
            }
        }
    }

    #[test]
    fn rows_are_warps_and_characters_wefts() {
        let w = Weave2D {
            filaments_per_yarn: 1,
            ..weave(&["110", "011", "101"])
        };
        w.validate().unwrap();
        let s = w.stacking().unwrap();
        for (i, row) in w.pattern.iter().enumerate() {
            for (j, c) in row.chars().enumerate() {
                let at = Vector3::new((j as f64 + 0.5) * 2.0, (i as f64 + 0.5) * 2.0, 0.0);
                assert_eq!(s.order(i, 3 + j, &at), if c == '1' { 1 } else { -1 });
            }
        }
        let f = w.filaments().unwrap();
        let warp1 = f.iter().find(|f| f.name == "warp1.f0").unwrap();
        assert!((warp1.nodes[0] - Vector3::new(0.0, 3.0, 0.0)).norm() < 1e-12);
        assert!((warp1.nodes.last().unwrap() - Vector3::new(6.0, 3.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_matrices_are_refused_naming_the_row_or_column() {
        let err = |p: &[&str]| weave(p).validate().unwrap_err().to_string();
        assert!(err(&[]).contains("`pattern`: is empty"));
        let e = err(&["10", "011"]);
        assert!(
            e.contains("`pattern[1]`") && e.contains("rectangular"),
            "{e}"
        );
        let e = err(&["10", "0x"]);
        assert!(
            e.contains("`pattern[1]`") && e.contains("character 1 is 'x'"),
            "{e}"
        );
        let e = err(&["10", "11"]);
        assert!(
            e.contains("`pattern[1]`") && e.contains("warp 1 passes over every weft"),
            "{e}"
        );
        let e = err(&["10", "00"]);
        assert!(
            e.contains("`pattern[1]`") && e.contains("warp 1 passes under every weft"),
            "{e}"
        );
        let e = err(&["100", "010"]);
        assert!(
            e.contains("weft 2 (character 2 of every row) passes over every warp"),
            "{e}"
        );
        weave(&["100", "010", "001"]).validate().unwrap();
    }
}

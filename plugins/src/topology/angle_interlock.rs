//! The 5-layer angle-interlock unit cell of the paper (§4.1, Table 1), as its separation starts:
//! every yarn straight in the plane z = 0, the yarns of a column superimposed, each yarn a
//! hexagonal bundle of macro-filaments; the weave is the stacking order.
//!
//! **Pattern** (one layout consistent with the paper's counts; `../shared/THEORY.md` §5).
//! Heights in half-layers. Weft yarns run along y in 8 columns i along x: columns with even i
//! hold wefts at heights {0, 2, 4, 6, 8} (5 yarns), odd i at {1, 3, 5, 7} (4 yarns): 36 wefts.
//! Warp yarns run along x in 8 columns j along y; each warp alternates between two heights with
//! period 2 along x, (height over even i, height over odd i): even j carries (−1, 2), (1, 4),
//! (3, 6), (5, 8) (4 yarns), odd j carries (3, 0), (7, 4), (9, 6) (3 yarns): 28 warps, 64 yarns.
//! At the crossing of warp w (height h over column i) with weft (i, z): the warp stays above
//! when h > z, below when h < z (heights never tie: wefts of even columns sit at even heights,
//! warps over them at odd ones, and the other way round). Every crossing gets an order, not only
//! those of neighbours (h = z ± 1): all yarns start superimposed in z = 0, so a pair without an
//! order would separate along the standard normal, which is undefined where their axes cross.
//! The yarns of a column are stacked by height along their whole length (eq. 9 for pairs of the
//! same column), the warps of a column by their height over the even weft columns (their order
//! is the same over the odd ones).
//!
//! **Binder paths** (`binder`). The pattern above is `ThroughThickness` (the paper's fabric).
//! The two other families of 3D interlocks share everything but the yarns' heights: `layers`
//! weft layers at heights 0, 2, …, 2(layers − 1) in every weft column (no stagger), and
//! * `LayerToLayer(layers)`: every warp is a binder that links two adjacent weft layers only —
//!   binder k (k = 0 … layers − 2) passes over the weft of layer k + 1 in one weft column and
//!   under the weft of layer k in the next (heights 2k + 3 and 2k − 1), the binders of a warp
//!   column in phase and stacked (binder k below binder k + 1 everywhere), neighbouring warp
//!   columns in opposite phase;
//! * `Orthogonal(layers)`: straight stuffer warps between the weft layers (heights 1, 3, …,
//!   2 layers − 3) in the warp columns j ≡ 0, 2 (mod 4), and in the columns j ≡ 1, 3 one binder
//!   each that goes straight through the thickness, over the top weft layer in one weft column
//!   and under the bottom one in the next (heights 2 layers − 1 and −1), the two binders in
//!   opposite phase, so that every weft column is bound on both faces. A binder has a column of
//!   its own: where it passes from one face to the other it crosses the stuffers' heights, and
//!   in the stuffers' column it would have to pass through them.

use super::hex::hexagonal;
use std::sync::Arc;
use tela_core::prelude::*;
use tela_core::topology::{CrossingTable, StackingOrder};

fn d8() -> usize {
    8
}
fn d25() -> usize {
    25
}
fn d_r() -> f64 {
    0.1095
}
fn d_nf() -> f64 {
    1920.0
}
fn d_spacing() -> f64 {
    2.5
}
fn d_el() -> f64 {
    0.25
}

/// How the binder warps bind the weft layers (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Binder {
    /// The paper's angle interlock: 5 and 4 staggered weft layers, each warp moving by one and a
    /// half layers between neighbouring weft columns.
    #[default]
    ThroughThickness,
    /// Layer-to-layer angle interlock: `layers` weft layers (≥ 2), each binder linking two
    /// adjacent ones.
    LayerToLayer { layers: usize },
    /// Orthogonal interlock: `layers` weft layers (≥ 2), straight stuffers between them, binders
    /// straight through the thickness from the top layer to the bottom one (warp columns a
    /// multiple of 4).
    Orthogonal { layers: usize },
}

/// A 3D interlock unit cell — by default the paper's 5-layer angle interlock (36 weft + 28 warp
/// yarns, 1600 macro-filaments) — all yarns straight in z = 0, with its stacking order.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct AngleInterlock {
    /// Weft columns along x (even; 8 in the paper).
    #[serde(default = "d8")]
    pub weft_columns: usize,
    /// Warp columns along y (even; 8 in the paper).
    #[serde(default = "d8")]
    pub warp_columns: usize,
    /// Macro-filaments per yarn (25 in the paper), in a hexagonal arrangement.
    #[serde(default = "d25")]
    pub filaments_per_yarn: usize,
    /// Radius r_M of the macro-filaments [length] (0.1095 mm = √1920 · 2.5 µm).
    #[serde(default = "d_r")]
    pub filament_radius: f64,
    /// Filaments per macro-filament N_f (48 000 / 25 = 1920).
    #[serde(default = "d_nf")]
    pub bundle: f64,
    /// Distance between weft columns (along x) [length].
    #[serde(default = "d_spacing")]
    pub weft_spacing: f64,
    /// Distance between warp columns (along y) [length].
    #[serde(default = "d_spacing")]
    pub warp_spacing: f64,
    /// Target element length [length].
    #[serde(default = "d_el")]
    pub element_length: f64,
    /// The binder path: `ThroughThickness` (the paper's pattern), `LayerToLayer(layers: n)` or
    /// `Orthogonal(layers: n)`.
    #[serde(default)]
    pub binder: Binder,
}

impl Default for AngleInterlock {
    fn default() -> Self {
        Self {
            weft_columns: d8(),
            warp_columns: d8(),
            filaments_per_yarn: d25(),
            filament_radius: d_r(),
            bundle: d_nf(),
            weft_spacing: d_spacing(),
            warp_spacing: d_spacing(),
            element_length: d_el(),
            binder: Binder::default(),
        }
    }
}

impl Validate for AngleInterlock {
    fn validate(&self) -> Result<(), ParamError> {
        for (f, v) in [
            ("weft_columns", self.weft_columns),
            ("warp_columns", self.warp_columns),
        ] {
            if v == 0 || v % 2 != 0 {
                return Err(ParamError::new(
                    f,
                    "must be even and positive (the pattern has period 2)",
                ));
            }
        }
        match self.binder {
            Binder::ThroughThickness => {}
            Binder::LayerToLayer { layers } | Binder::Orthogonal { layers } if layers < 2 => {
                return Err(ParamError::new(
                    "binder.layers",
                    format!(
                        "must be at least 2 (a binder binds two weft layers or more), got {layers}"
                    ),
                ));
            }
            Binder::Orthogonal { .. } if self.warp_columns % 4 != 0 => {
                return Err(ParamError::new(
                    "warp_columns",
                    format!(
                        "must be a multiple of 4 with an orthogonal binder (stuffer, binder, stuffer, binder in opposite phase), got {}",
                        self.warp_columns
                    ),
                ));
            }
            _ => {}
        }
        if self.filaments_per_yarn == 0 {
            return Err(ParamError::new("filaments_per_yarn", "must be at least 1"));
        }
        positive("filament_radius", self.filament_radius)?;
        positive("weft_spacing", self.weft_spacing)?;
        positive("warp_spacing", self.warp_spacing)?;
        positive("element_length", self.element_length)?;
        if !(self.bundle >= 1.0) {
            return Err(ParamError::new("bundle", "must be ≥ 1"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::topology::Topology, AngleInterlock);

/// A yarn of the pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Yarn {
    /// Weft in column `i` (along x) at height `z`.
    Weft { column: usize, height: i32 },
    /// Warp in column `j` (along y) alternating between `heights` (over even, odd weft columns).
    Warp { column: usize, heights: (i32, i32) },
}

impl AngleInterlock {
    /// The yarns, wefts first, in the order of their indices.
    pub fn yarns(&self) -> Vec<Yarn> {
        let mut v = Vec::new();
        for i in 0..self.weft_columns {
            v.extend(self.weft_heights(i).into_iter().map(|z| Yarn::Weft {
                column: i,
                height: z,
            }));
        }
        for j in 0..self.warp_columns {
            v.extend(self.warp_heights(j).into_iter().map(|h| Yarn::Warp {
                column: j,
                heights: h,
            }));
        }
        v
    }
    /// Weft layers of the regular arrangements (`LayerToLayer`, `Orthogonal`); 0 for the paper's.
    fn layers(&self) -> usize {
        match self.binder {
            Binder::ThroughThickness => 0,
            Binder::LayerToLayer { layers } | Binder::Orthogonal { layers } => layers,
        }
    }
    /// Heights of the wefts of column `i`, bottom to top.
    fn weft_heights(&self, i: usize) -> Vec<i32> {
        match self.binder {
            Binder::ThroughThickness if i % 2 == 0 => vec![0, 2, 4, 6, 8],
            Binder::ThroughThickness => vec![1, 3, 5, 7],
            Binder::LayerToLayer { layers } | Binder::Orthogonal { layers } => {
                (0..layers as i32).map(|k| 2 * k).collect()
            }
        }
    }
    /// Heights (over even, over odd weft columns) of the warps of column `j`, bottom to top.
    fn warp_heights(&self, j: usize) -> Vec<(i32, i32)> {
        let swap = |(a, b): (i32, i32)| if j % 2 == 0 { (a, b) } else { (b, a) };
        match self.binder {
            Binder::ThroughThickness if j % 2 == 0 => vec![(-1, 2), (1, 4), (3, 6), (5, 8)],
            Binder::ThroughThickness => vec![(3, 0), (7, 4), (9, 6)],
            Binder::LayerToLayer { layers } => (0..layers as i32 - 1)
                .map(|k| swap((2 * k + 3, 2 * k - 1)))
                .collect(),
            Binder::Orthogonal { layers } => match j % 4 {
                0 | 2 => (0..layers as i32 - 1)
                    .map(|k| (2 * k + 1, 2 * k + 1))
                    .collect(),
                1 => vec![(2 * layers as i32 - 1, -1)],
                _ => vec![(-1, 2 * layers as i32 - 1)],
            },
        }
    }
    fn x(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.weft_spacing
    }
    fn y(&self, j: usize) -> f64 {
        (j as f64 + 0.5) * self.warp_spacing
    }
}

impl Topology for AngleInterlock {
    fn size(&self) -> Option<TopologySize> {
        let (lx, ly) = (
            self.weft_columns as f64 * self.weft_spacing,
            self.warp_columns as f64 * self.warp_spacing,
        );
        // Yarns per column from the parameters alone (no list of yarns: the size is checked
        // before anything is allocated), over the patterns' periods along x (2) and y (2, 4).
        let l = self.layers() as f64;
        let wefts = self.weft_columns as f64
            * match self.binder {
                Binder::ThroughThickness => 4.5,
                _ => l,
            };
        let warps = self.warp_columns as f64
            * match self.binder {
                Binder::ThroughThickness => 3.5,
                Binder::LayerToLayer { .. } => l - 1.0,
                Binder::Orthogonal { .. } => 0.5 * (l - 1.0) + 0.5,
            };
        let n = self.filaments_per_yarn as f64;
        let nodes = |len: f64| (len / self.element_length).ceil().max(1.0) + 1.0;
        Some(TopologySize {
            filaments: (wefts + warps) * n,
            nodes: n * (wefts * nodes(ly) + warps * nodes(lx)),
            length: n * (wefts * ly + warps * lx),
            min_radius: self.filament_radius,
        })
    }

    fn filaments(&self) -> Result<Vec<FilamentSpec>> {
        let r = self.filament_radius;
        let section = Section {
            radius: r,
            bundle: self.bundle,
        };
        let offsets = hexagonal(self.filaments_per_yarn, r);
        let (lx, ly) = (
            self.weft_columns as f64 * self.weft_spacing,
            self.warp_columns as f64 * self.warp_spacing,
        );
        let mut out = Vec::new();
        for (yi, yarn) in self.yarns().into_iter().enumerate() {
            let (family, column, level, len) = match yarn {
                Yarn::Weft { column, height } => ("weft", column, format!("height {height}"), ly),
                Yarn::Warp { column, heights } => (
                    "warp",
                    column,
                    format!("heights {}/{}", heights.0, heights.1),
                    lx,
                ),
            };
            let elements = ((len / self.element_length).ceil() as usize).max(1);
            for (k, &(u, w)) in offsets.iter().enumerate() {
                let (a, b) = match yarn {
                    Yarn::Weft { column, .. } => (
                        Vector3::new(self.x(column) + u, 0.0, w),
                        Vector3::new(self.x(column) + u, ly, w),
                    ),
                    Yarn::Warp { column, .. } => (
                        Vector3::new(0.0, self.y(column) + u, w),
                        Vector3::new(lx, self.y(column) + u, w),
                    ),
                };
                let name = format!("{family}{column}.{yi}.f{k}");
                let mut s =
                    FilamentSpec::straight(name, a, b, elements, section, Some(Vector3::z()))?;
                s.path = vec![family.into(), format!("column {column}"), level.clone()];
                s.yarn = Some(yi);
                out.push(s);
            }
        }
        Ok(out)
    }

    /// The cell repeats along x (the wefts' columns) and y (the warps' columns).
    fn periods(&self) -> Vec<Vector3<f64>> {
        vec![
            Vector3::x() * (self.weft_columns as f64 * self.weft_spacing),
            Vector3::y() * (self.warp_columns as f64 * self.warp_spacing),
        ]
    }

    fn stacking(&self) -> Option<Arc<dyn StackingOrder>> {
        let yarns = self.yarns();
        // A warp and a weft cross once per period: the order of their crossing reaches one
        // spacing from it, to the edges of yarns spread as wide as the spacing (the paper's
        // yarns end the separation 2.6–2.8 mm wide at a spacing of 2.5 mm; with half a spacing
        // their outer macro-filaments would lose the order and separate along the standard
        // normal of pairs still inside each other).
        let mut t =
            CrossingTable::new(self.weft_spacing.min(self.warp_spacing)).periodic(self.periods());
        // Height of a yarn over weft column i (wefts are flat).
        let height = |y: &Yarn, i: usize| match *y {
            Yarn::Weft { height, .. } => height,
            Yarn::Warp { heights, .. } => {
                if i % 2 == 0 {
                    heights.0
                } else {
                    heights.1
                }
            }
        };
        for (a, ya) in yarns.iter().enumerate() {
            for (b, yb) in yarns.iter().enumerate().skip(a + 1) {
                match (*ya, *yb) {
                    // Warp over weft at their crossing, by height there.
                    (Yarn::Warp { column: j, .. }, Yarn::Weft { column: i, .. })
                    | (Yarn::Weft { column: i, .. }, Yarn::Warp { column: j, .. }) => {
                        let o = (height(ya, i) - height(yb, i)).signum() as i8;
                        t.insert(a, b, Vector3::new(self.x(i), self.y(j), 0.0), o);
                    }
                    // The superimposed yarns of a column, by height along their whole length.
                    (
                        Yarn::Weft {
                            column: i,
                            height: za,
                        },
                        Yarn::Weft {
                            column: k,
                            height: zb,
                        },
                    ) if i == k => {
                        t.insert_everywhere(a, b, (za - zb).signum() as i8);
                    }
                    (
                        Yarn::Warp {
                            column: j,
                            heights: ha,
                        },
                        Yarn::Warp {
                            column: k,
                            heights: hb,
                        },
                    ) if j == k => {
                        t.insert_everywhere(a, b, (ha.0 - hb.0).signum() as i8);
                    }
                    _ => {}
                }
            }
        }
        Some(Arc::new(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_unit_cell_counts() {
        let a = AngleInterlock::default();
        let yarns = a.yarns();
        let wefts = yarns
            .iter()
            .filter(|y| matches!(y, Yarn::Weft { .. }))
            .count();
        assert_eq!(
            (wefts, yarns.len() - wefts, yarns.len()),
            (36, 28, 64),
            "Table 1: 36 weft, 28 warp, 64 yarns"
        );
        let f = a.filaments().unwrap();
        assert_eq!(f.len(), 1600, "Table 1: 1600 macro-filaments");
        assert!(f
            .iter()
            .all(|s| (s.section.radius - 0.1095).abs() < 1e-12 && s.section.bundle == 1920.0));
        // Columns: 8 weft columns of 5 and 4 yarns, 8 warp columns of 4 and 3.
        for i in 0..8 {
            let n = yarns
                .iter()
                .filter(|y| matches!(y, Yarn::Weft { column, .. } if *column == i))
                .count();
            assert_eq!(n, if i % 2 == 0 { 5 } else { 4 });
            let m = yarns
                .iter()
                .filter(|y| matches!(y, Yarn::Warp { column, .. } if *column == i))
                .count();
            assert_eq!(m, if i % 2 == 0 { 4 } else { 3 });
        }
        // All yarns start straight in the plane z = 0 (within a yarn's half-thickness).
        let h = f
            .iter()
            .flat_map(|s| s.nodes.iter())
            .fold(0.0f64, |m, x| m.max(x.z.abs()));
        assert!(h < 5.0 * 0.1095);
    }

    #[test]
    fn every_crossing_has_a_consistent_stacking_order() {
        let paper = AngleInterlock {
            filaments_per_yarn: 1,
            ..Default::default()
        };
        consistent_stacking(&paper);
        // Away from a crossing (beyond one spacing), a weft and a warp have no order; within a
        // spacing of it they have its order, also from across the cell's border (its periodic
        // image); the stacked yarns of a column keep theirs along the whole length.
        let s = paper.stacking().unwrap();
        let off = Vector3::new(paper.x(0), paper.y(0) + 1.25 * paper.warp_spacing, 0.0);
        assert_eq!(s.order(0, 36, &off), 0);
        let at = Vector3::new(paper.x(0), paper.y(0), 0.0);
        let edge = at + Vector3::y() * (0.9 * paper.warp_spacing);
        let image = at - Vector3::y() * (0.9 * paper.warp_spacing) + paper.periods()[1];
        assert_ne!(s.order(0, 36, &at), 0);
        assert_eq!(s.order(0, 36, &edge), s.order(0, 36, &at));
        assert_eq!(s.order(0, 36, &image), s.order(0, 36, &at));
        assert_eq!(
            s.order(1, 0, &off),
            1,
            "weft at height 2 above weft at height 0"
        );
        for binder in [
            Binder::LayerToLayer { layers: 2 },
            Binder::LayerToLayer { layers: 4 },
            Binder::Orthogonal { layers: 2 },
            Binder::Orthogonal { layers: 3 },
        ] {
            consistent_stacking(&AngleInterlock {
                binder,
                warp_columns: 4,
                ..paper.clone()
            });
        }
    }

    /// At every point (x_i, y_j), the yarns meeting there are totally ordered, without a cycle,
    /// and each warp sits at one place in the stack of the wefts; the warps of a column keep
    /// their order from one weft column to the next.
    fn consistent_stacking(a: &AngleInterlock) {
        let s = a.stacking().unwrap();
        let yarns = a.yarns();
        for i in 0..a.weft_columns {
            for j in 0..a.warp_columns {
                let at = Vector3::new(a.x(i), a.y(j), 0.0);
                // The yarns that meet above the point (i, j): the wefts of column i, the warps of
                // column j.
                let here: Vec<usize> = yarns
                    .iter()
                    .enumerate()
                    .filter(|(_, y)| match y {
                        Yarn::Weft { column, .. } => *column == i,
                        Yarn::Warp { column, .. } => *column == j,
                    })
                    .map(|(k, _)| k)
                    .collect();
                // Every pair ordered, antisymmetric; the relation is a strict total order
                // (no cycle): sorting by "number of yarns below" gives distinct ranks.
                let mut below = Vec::new();
                for &p in &here {
                    let mut n = 0;
                    for &q in &here {
                        if p == q {
                            continue;
                        }
                        let o = s.order(p, q, &at);
                        assert!(o != 0, "yarns {p} and {q} unordered at ({i}, {j})");
                        assert_eq!(o, -s.order(q, p, &at));
                        n += (o == 1) as usize;
                    }
                    below.push(n);
                }
                let mut sorted = below.clone();
                sorted.sort_unstable();
                assert_eq!(
                    sorted,
                    (0..here.len()).collect::<Vec<_>>(),
                    "a cycle at ({i}, {j})"
                );
                // Each warp is directly between two wefts or at the bottom/top of the stack:
                // its wefts below are exactly those lower in the column (one switch of sign).
                for (&w, _) in here
                    .iter()
                    .zip(&below)
                    .filter(|(&k, _)| matches!(yarns[k], Yarn::Warp { .. }))
                {
                    let mut wefts: Vec<(i32, i8)> = here
                        .iter()
                        .filter_map(|&f| match yarns[f] {
                            Yarn::Weft { height, .. } => Some((height, s.order(w, f, &at))),
                            _ => None,
                        })
                        .collect();
                    wefts.sort_unstable();
                    let switches = wefts.windows(2).filter(|p| p[0].1 != p[1].1).count();
                    assert!(
                        switches <= 1 && wefts.iter().all(|x| x.1 != 0),
                        "warp {w}: {wefts:?}"
                    );
                }
            }
        }
        for j in 0..a.warp_columns {
            let h = a.warp_heights(j);
            for p in h.windows(2) {
                assert!(p[0].0 < p[1].0 && p[0].1 < p[1].1, "column {j}: {h:?}");
            }
        }
    }

    /// The size estimate (from the parameters alone) counts the yarns and nodes generated.
    #[test]
    fn the_size_estimate_counts_what_is_generated() {
        for (binder, warp_columns) in [
            (Binder::ThroughThickness, 4),
            (Binder::LayerToLayer { layers: 3 }, 2),
            (Binder::Orthogonal { layers: 4 }, 8),
        ] {
            let a = AngleInterlock {
                binder,
                warp_columns,
                weft_columns: 4,
                filaments_per_yarn: 7,
                ..Default::default()
            };
            let (size, f) = (a.size().unwrap(), a.filaments().unwrap());
            assert_eq!(size.filaments, f.len() as f64, "{binder:?}");
            let nodes: usize = f.iter().map(|s| s.nodes.len()).sum();
            assert_eq!(size.nodes, nodes as f64, "{binder:?}");
        }
    }

    /// What each binder path binds: a layer-to-layer binder has exactly two weft layers between
    /// its two heights (adjacent layers), an orthogonal binder all of them (top to bottom), and
    /// an orthogonal stuffer none (it is straight); every warp stays within a yarn of the
    /// wefts' stack.
    #[test]
    fn binder_paths_bind_what_they_say() {
        let layers = 4;
        let enclosed = |a: &AngleInterlock, (h0, h1): (i32, i32)| {
            let w = a.weft_heights(0);
            w.iter()
                .filter(|&&z| z > h0.min(h1) && z < h0.max(h1))
                .count()
        };
        let l2l = AngleInterlock {
            binder: Binder::LayerToLayer { layers },
            ..Default::default()
        };
        for j in 0..l2l.warp_columns {
            let h = l2l.warp_heights(j);
            assert_eq!(h.len(), layers - 1);
            for &p in &h {
                assert_eq!(enclosed(&l2l, p), 2, "column {j}: {p:?}");
            }
        }
        // Neighbouring warp columns in opposite phase.
        assert_eq!(l2l.warp_heights(0)[0], (3, -1));
        assert_eq!(l2l.warp_heights(1)[0], (-1, 3));
        let orth = AngleInterlock {
            binder: Binder::Orthogonal { layers },
            ..Default::default()
        };
        let top = 2 * (layers as i32 - 1);
        for j in 0..orth.warp_columns {
            for (h0, h1) in orth.warp_heights(j) {
                if j % 2 == 0 {
                    assert_eq!(h0, h1, "a stuffer is straight");
                    assert!(h0 > 0 && h0 < top);
                } else {
                    assert_eq!(enclosed(&orth, (h0, h1)), layers);
                }
            }
        }
        assert_eq!(orth.warp_heights(1), vec![(top + 1, -1)]);
        assert_eq!(orth.warp_heights(3), vec![(-1, top + 1)]);
        let e = AngleInterlock {
            warp_columns: 6,
            ..orth.clone()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`warp_columns`") && e.contains("multiple of 4"),
            "{e}"
        );
        let e = AngleInterlock {
            binder: Binder::LayerToLayer { layers: 1 },
            ..Default::default()
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(e.contains("`binder.layers`"), "{e}");
    }
}

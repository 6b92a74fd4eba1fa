//! What the 2D weaves and the flat braid share: two families of straight yarns in the plane
//! z = 0, crossing through each other, and an interlacing matrix that says which yarn is above
//! at each crossing. Not a plugin: `PlainWeave`, `Weave2D` and `BiaxialBraid` describe their
//! pattern and geometry with it, and it generates their filaments and stacking order.
//!
//! **Geometry.** Family 0 runs along the unit vector d₀, family 1 along d₁ (d₀ ≠ ±d₁, both in
//! the plane). Yarn a of family 0 lies on the line (a + ½) p d₁ + t d₀, t ∈ [0, n₁ p]; yarn b
//! of family 1 on (b + ½) p d₀ + t d₁, t ∈ [0, n₀ p], where p is the `step` between
//! neighbouring yarns of a family measured along the other family's direction (the spacing
//! normal to the yarns over the sine of the angle between the families). The sample is the
//! parallelogram spanned by n₁ p d₀ and n₀ p d₁: every yarn runs from one of its sides to the
//! opposite one, so that a yarn's end is the periodic image of its own start, and yarns a and b
//! cross once, at (b + ½) p d₀ + (a + ½) p d₁. A yarn's macro-filaments are arranged in a
//! hexagonal bundle in the plane normal to it (`hex::hexagonal`; u across the yarn, in the
//! plane, towards the other family's direction, w along e_z).

use super::hex::hexagonal;
use tela_core::prelude::*;
use tela_core::topology::CrossingTable;

/// Two families of straight yarns and their interlacing (see the module doc). Building one
/// allocates nothing, so that the size estimate of a huge sample costs nothing either.
pub struct Biaxial<'a> {
    /// Name of each family: the first element of its filaments' `path` and of their names.
    pub families: [&'static str; 2],
    /// Unit direction of each family's yarns, in the plane z = 0.
    pub directions: [Vector3<f64>; 2],
    /// Yarns of each family.
    pub counts: [usize; 2],
    /// Distance between neighbouring yarns of a family along the other family's direction
    /// [length].
    pub step: f64,
    /// `over(a, b)`: yarn a of family 0 passes over yarn b of family 1 at their crossing.
    pub over: Box<dyn Fn(usize, usize) -> bool + 'a>,
    pub filaments_per_yarn: usize,
    pub filament_radius: f64,
    pub bundle: f64,
    pub element_length: f64,
}

impl Biaxial<'_> {
    /// Length of the yarns of family `f` [length].
    pub fn length(&self, f: usize) -> f64 {
        self.counts[1 - f] as f64 * self.step
    }

    /// Start of the axis of yarn `i` of family `f`.
    pub fn start(&self, f: usize, i: usize) -> Vector3<f64> {
        self.directions[1 - f] * ((i as f64 + 0.5) * self.step)
    }

    /// The crossing of yarn `a` of family 0 with yarn `b` of family 1 (reference axes).
    pub fn crossing(&self, a: usize, b: usize) -> Vector3<f64> {
        self.directions[0] * ((b as f64 + 0.5) * self.step)
            + self.directions[1] * ((a as f64 + 0.5) * self.step)
    }

    /// Index of yarn `i` of family `f` among all yarns (family 0 first).
    pub fn yarn(&self, f: usize, i: usize) -> usize {
        if f == 0 {
            i
        } else {
            self.counts[0] + i
        }
    }

    fn elements(&self, f: usize) -> usize {
        ((self.length(f) / self.element_length).ceil() as usize).max(1)
    }

    pub fn size(&self) -> TopologySize {
        let n = self.filaments_per_yarn as f64;
        let (c0, c1) = (self.counts[0] as f64, self.counts[1] as f64);
        let nodes = |f: usize| (self.length(f) / self.element_length).ceil().max(1.0) + 1.0;
        TopologySize {
            filaments: (c0 + c1) * n,
            nodes: n * (c0 * nodes(0) + c1 * nodes(1)),
            length: n * (c0 * self.length(0) + c1 * self.length(1)),
            min_radius: self.filament_radius,
        }
    }

    /// The filaments, family 0 first, yarn by yarn; path (family, "column i", "yarn i"): a 2D
    /// weave has one yarn per column.
    pub fn filaments(&self) -> Result<Vec<FilamentSpec>> {
        let r = self.filament_radius;
        let section = Section {
            radius: r,
            bundle: self.bundle,
        };
        let offsets = hexagonal(self.filaments_per_yarn, r);
        let mut out = Vec::new();
        for f in 0..2 {
            let (d, other) = (self.directions[f], self.directions[1 - f]);
            let across = (other - d * d.dot(&other)).normalize();
            let (len, elements, family) = (self.length(f), self.elements(f), self.families[f]);
            for i in 0..self.counts[f] {
                let c = self.start(f, i);
                for (k, &(u, w)) in offsets.iter().enumerate() {
                    let a = c + across * u + Vector3::z() * w;
                    let mut s = FilamentSpec::straight(
                        format!("{family}{i}.f{k}"),
                        a,
                        a + d * len,
                        elements,
                        section,
                        Some(Vector3::z()),
                    )?;
                    s.path = vec![
                        family.to_string(),
                        format!("column {i}"),
                        format!("yarn {i}"),
                    ];
                    s.yarn = Some(self.yarn(f, i));
                    out.push(s);
                }
            }
        }
        Ok(out)
    }

    /// The stacking order: at each crossing, +1 for the yarn of family 0 over the one of
    /// family 1 where `over` says so, −1 otherwise; no order beyond half a step from a crossing
    /// (between yarns of one family: none, they never meet).
    /// The parallelogram's sides: each family's yarns run along one, from side to side.
    pub fn periods(&self) -> Vec<Vector3<f64>> {
        (0..2)
            .map(|f| self.directions[f] * self.length(f))
            .collect()
    }

    pub fn stacking(&self) -> CrossingTable {
        // Two yarns cross once per period: the order reaches one step from the crossing, to the
        // edges of yarns spread as wide as the spacing.
        let mut t = CrossingTable::new(self.step).periodic(self.periods());
        for a in 0..self.counts[0] {
            for b in 0..self.counts[1] {
                let o = if (self.over)(a, b) { 1 } else { -1 };
                t.insert(a, self.yarn(1, b), self.crossing(a, b), o);
            }
        }
        t
    }
}

//! A biaxial braid, flat: the periodic unit cell of a braid's wall unrolled into the plane
//! (the mandrel's axis along x, its circumference along y), its two families of yarns at ±θ
//! to the axis, straight in z = 0 and crossing through each other as the separation starts.
//!
//! Yarn i of the family "plus" runs along d₊ = (cos θ, sin θ, 0), yarn j of "minus" along
//! d₋ = (cos θ, −sin θ, 0); neighbouring yarns of a family are `spacing` apart (normal to
//! them), so `spacing / sin 2θ` apart along the other family. The cell is the rhombus spanned by
//! the two families' yarns (`biaxial::Biaxial`): each yarn runs from one side of it to the
//! opposite one, its end the periodic image of its start, and crosses every yarn of the other
//! family once — in the tube, a yarn meets each other yarn once per period, which the cell's
//! periodic conditions stand for. The interlacing is the braid's n/n pattern: plus yarn i passes
//! over minus yarn j where (j − i) mod 2n < n, under otherwise — over n, under n, the pattern
//! moved by one yarn from each yarn to the next, so that the stacking order varies along every
//! yarn (n = 1 diamond, 2 regular, 3 Hercules braid). One repeat is 2n yarns per family.
//!
//! What it leaves out: the mandrel's curvature (the cell is flat: a braid on a mandrel much
//! larger than the yarns' spacing), the take-up and the yarns' paths off the cell.

use super::biaxial::Biaxial;
use std::sync::Arc;
use tela_core::prelude::*;
use tela_core::topology::StackingOrder;

fn one() -> f64 {
    1.0
}
fn one_repeat() -> usize {
    1
}

/// The interlacing of a biaxial braid: each yarn over n yarns of the other family, then under n.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BraidPattern {
    /// 1/1 (diamond braid): over one, under one.
    Diamond,
    /// 2/2 (regular braid): over two, under two.
    #[default]
    Regular,
    /// 3/3 (Hercules braid): over three, under three.
    Hercules,
}

impl BraidPattern {
    /// n of the n/n pattern.
    pub fn float(self) -> usize {
        match self {
            BraidPattern::Diamond => 1,
            BraidPattern::Regular => 2,
            BraidPattern::Hercules => 3,
        }
    }
}

/// A flat biaxial braid: yarns at ± `braid_angle` to the braid axis (x) in one rhombic periodic
/// cell, straight in z = 0, interlaced over n / under n (`pattern`); hexagonal bundles.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct BiaxialBraid {
    /// Braid angle θ between the yarns and the braid axis (x) [degrees], in (0, 90).
    pub braid_angle: f64,
    /// The interlacing: `Diamond` (1/1), `Regular` (2/2) or `Hercules` (3/3).
    #[serde(default)]
    pub pattern: BraidPattern,
    /// Repeats of the pattern: each family holds 2n × `repeats` yarns.
    #[serde(default = "one_repeat")]
    pub repeats: usize,
    /// Distance between neighbouring yarns of a family, normal to them [length].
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

impl Validate for BiaxialBraid {
    fn validate(&self) -> Result<(), ParamError> {
        if !(self.braid_angle > 0.0 && self.braid_angle < 90.0) {
            return Err(ParamError::new(
                "braid_angle",
                format!(
                    "must lie strictly between 0 and 90 degrees (the yarns' angle to the braid axis), got {}",
                    self.braid_angle
                ),
            ));
        }
        for (f, v) in [
            ("repeats", self.repeats),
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
register_plugin!(tela_core::topology::Topology, BiaxialBraid);

impl BiaxialBraid {
    /// Yarns per family.
    pub fn yarns_per_family(&self) -> usize {
        (2 * self.pattern.float()).saturating_mul(self.repeats)
    }

    /// Plus yarn i passes over minus yarn j at their crossing.
    pub fn over(&self, i: usize, j: usize) -> bool {
        let n = self.pattern.float();
        (j % (2 * n) + 2 * n - i % (2 * n)) % (2 * n) < n
    }

    /// The two families and their interlacing.
    pub fn biaxial(&self) -> Biaxial<'_> {
        let theta = self.braid_angle.to_radians();
        let (c, s) = (theta.cos(), theta.sin());
        let n = self.yarns_per_family();
        Biaxial {
            families: ["plus", "minus"],
            directions: [Vector3::new(c, s, 0.0), Vector3::new(c, -s, 0.0)],
            counts: [n, n],
            step: self.spacing / (2.0 * theta).sin(),
            over: Box::new(move |i, j| self.over(i, j)),
            filaments_per_yarn: self.filaments_per_yarn,
            filament_radius: self.filament_radius,
            bundle: self.bundle,
            element_length: self.element_length,
        }
    }
}

impl Topology for BiaxialBraid {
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

    fn braid(angle: f64) -> BiaxialBraid {
        BiaxialBraid {
            braid_angle: angle,
            pattern: BraidPattern::Regular,
            repeats: 1,
            spacing: 2.0,
            filaments_per_yarn: 1,
            filament_radius: 0.1,
            bundle: 1.0,
            element_length: 0.2,
        }
    }

    /// The yarns lie at ±θ, `spacing` apart normal to them, each crossing every yarn of the
    /// other family once inside the cell; along each yarn the order is over 2, under 2, and
    /// moves by one from a yarn to the next.
    #[test]
    fn yarns_at_plus_minus_the_braid_angle_over_two_under_two() {
        let b = braid(30.0);
        let (bx, f) = (b.biaxial(), b.filaments().unwrap());
        assert_eq!(f.len(), 2 * 4);
        let axis = |name: &str| {
            let s = f.iter().find(|s| s.name == name).unwrap();
            (s.nodes[0], *s.nodes.last().unwrap())
        };
        for (name, sign) in [("plus1.f0", 1.0), ("minus2.f0", -1.0)] {
            let (a, e) = axis(name);
            let t = (e - a).normalize();
            assert!((t.y.atan2(t.x).to_degrees() - sign * 30.0).abs() < 1e-9);
        }
        // Spacing normal to the yarns: distance between the lines of plus0 and plus1.
        let ((a0, e0), (a1, _)) = (axis("plus0.f0"), axis("plus1.f0"));
        let t = (e0 - a0).normalize();
        let d = a1 - a0;
        assert!(((d - t * t.dot(&d)).norm() - 2.0).abs() < 1e-9);
        let s = b.stacking().unwrap();
        for i in 0..4 {
            let row: Vec<i8> = (0..4)
                .map(|j| s.order(i, 4 + j, &bx.crossing(i, j)))
                .collect();
            // Over two consecutive minus yarns (cyclically), under the other two: two of each
            // and two changes of side round the cell.
            assert!(row.iter().all(|&o| o == 1 || o == -1), "{row:?}");
            assert_eq!(row.iter().filter(|&&o| o == 1).count(), 2, "{row:?}");
            let changes = (0..4).filter(|&j| row[j] != row[(j + 1) % 4]).count();
            assert_eq!(changes, 2, "{row:?}");
            if i > 0 {
                let prev: Vec<i8> = (0..4)
                    .map(|j| {
                        let k = (j + 3) % 4;
                        s.order(i - 1, 4 + k, &bx.crossing(i - 1, k))
                    })
                    .collect();
                assert_eq!(row, prev, "moved by one yarn");
            }
            // The crossings lie on the reference axis of the plus yarn, inside the cell.
            let (a, e) = axis(&format!("plus{i}.f0"));
            let t = (e - a).normalize();
            for j in 0..4 {
                let x = bx.crossing(i, j) - a;
                assert!((x - t * t.dot(&x)).norm() < 1e-9);
                assert!(t.dot(&x) > 0.0 && t.dot(&x) < (e - a).norm());
            }
        }
        let e = braid(90.0).validate().unwrap_err().to_string();
        assert!(e.contains("`braid_angle`"), "{e}");
    }
}

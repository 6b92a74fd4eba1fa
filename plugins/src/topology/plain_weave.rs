//! A plain (2D) weave: warp yarns along x and weft yarns along y, all straight in the plane
//! z = 0 and interpenetrating at the crossings, as the separation procedure of the paper (§3)
//! starts; the weave pattern is the stacking order: warp i passes over weft j where i + j is
//! even and under it where it is odd. Several repeats are simply more yarns. The geometry is
//! `biaxial::Biaxial`'s, as for every 2D weave (`Weave2D` types any other pattern).

use super::biaxial::Biaxial;
use std::sync::Arc;
use tela_core::prelude::*;
use tela_core::topology::StackingOrder;

fn one() -> f64 {
    1.0
}

/// Plain weave: `warp` yarns along x, `weft` yarns along y, straight in z = 0, each of
/// `filaments_per_yarn` macro-filaments in a hexagonal arrangement; over/under alternating.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct PlainWeave {
    /// Number of warp yarns (along x).
    pub warp: usize,
    /// Number of weft yarns (along y).
    pub weft: usize,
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

impl Validate for PlainWeave {
    fn validate(&self) -> Result<(), ParamError> {
        for (f, v) in [
            ("warp", self.warp),
            ("weft", self.weft),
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
register_plugin!(tela_core::topology::Topology, PlainWeave);

impl PlainWeave {
    /// The two families and the over/under matrix of the alternating pattern.
    pub fn biaxial(&self) -> Biaxial<'static> {
        Biaxial {
            families: ["warp", "weft"],
            directions: [Vector3::x(), Vector3::y()],
            counts: [self.warp, self.weft],
            step: self.spacing,
            over: Box::new(|i, j| (i + j) % 2 == 0),
            filaments_per_yarn: self.filaments_per_yarn,
            filament_radius: self.filament_radius,
            bundle: self.bundle,
            element_length: self.element_length,
        }
    }
    #[cfg(test)]
    fn yarn_centre(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.spacing
    }
}

impl Topology for PlainWeave {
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

    fn weave() -> PlainWeave {
        PlainWeave {
            warp: 4,
            weft: 3,
            spacing: 2.0,
            filaments_per_yarn: 7,
            filament_radius: 0.1,
            bundle: 1.0,
            element_length: 0.25,
        }
    }

    #[test]
    fn counts_hierarchy_and_straight_start_in_the_plane() {
        let w = weave();
        let f = w.filaments().unwrap();
        assert_eq!(f.len(), (4 + 3) * 7);
        assert_eq!(f.iter().filter(|s| s.path[0] == "warp").count(), 28);
        assert!(
            f.iter()
                .all(|s| s.nodes.iter().all(|x| x.z.abs() <= 0.2 + 1e-12)),
            "all yarns in the plane z = 0"
        );
        let yarns: std::collections::BTreeSet<usize> = f.iter().map(|s| s.yarn.unwrap()).collect();
        assert_eq!(yarns.len(), 7);
    }

    #[test]
    fn stacking_alternates_over_and_under() {
        let w = weave();
        let s = w.stacking().unwrap();
        for i in 0..4 {
            for j in 0..3 {
                let at = Vector3::new(w.yarn_centre(j), w.yarn_centre(i), 0.0);
                let o = s.order(i, 4 + j, &at);
                assert_eq!(o, if (i + j) % 2 == 0 { 1 } else { -1 });
                assert_eq!(s.order(4 + j, i, &at), -o, "antisymmetric");
                // Along warp i, consecutive crossings alternate.
                if j > 0 {
                    let prev = Vector3::new(w.yarn_centre(j - 1), w.yarn_centre(i), 0.0);
                    assert_eq!(s.order(i, 4 + j - 1, &prev), -o);
                }
            }
        }
        assert_eq!(
            s.order(0, 1, &Vector3::zeros()),
            0,
            "parallel yarns have no order"
        );
    }
}

//! The initial twist of the yarns (paper §4.2: about 200 turns per metre "applied at both ends
//! of each yarn"): the end sections of every filament of a yarn are rotated rigidly about the
//! yarn's axis — the start by −φ/2, the other end by +φ/2, φ = 2π · turns_per_length · L with L
//! the yarn's length — positions and section frames alike (`Model::turned_section`: the
//! directors, or the stored orientations of rotational DOFs), and otherwise held. Filaments without a
//! yarn are left alone. This holds the yarn ends where they are (as a pinned weave wants);
//! under hierarchical conditions the twist is `RigidBodies(twist: …)`, which turns the yarns'
//! end bodies and leaves the sections free to rearrange about them.

use super::resolve_stage;
use std::collections::BTreeMap;
use tela_core::bc::BcContext;
use tela_core::prelude::*;

/// Twists every yarn by `turns_per_length` turns per unit length, rotating the end sections of
/// its filaments about the yarn axis (−φ/2 at the start, +φ/2 at the end), ramped in `stage`;
/// the ends are otherwise held.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct YarnTwist {
    /// Name for reaction probes.
    #[serde(default)]
    pub name: Option<String>,
    /// Twist [turns per unit length]; 0.2 turns/mm = 200 turns/m in the paper.
    pub turns_per_length: f64,
    /// Stage during which the twist is applied (the first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for YarnTwist {
    fn validate(&self) -> Result<(), ParamError> {
        if !self.turns_per_length.is_finite() {
            return Err(ParamError::new("turns_per_length", "must be finite"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::bc::BoundaryCondition, YarnTwist);

/// Per yarn: the filaments' (start, end) nodes.
fn yarn_ends(m: &Model) -> BTreeMap<usize, Vec<(usize, usize)>> {
    let mut y: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for f in &m.filaments {
        if let Some(k) = f.yarn {
            y.entry(k)
                .or_default()
                .push((f.first_node, f.first_node + f.n_nodes - 1));
        }
    }
    y
}

impl BoundaryCondition for YarnTwist {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, cx: &BcContext) -> Result<()> {
        resolve_stage(cx, &self.stage)?;
        cx.model.require_section_frames("YarnTwist")?;
        if yarn_ends(cx.model).is_empty() {
            return Err(Error::model("YarnTwist: the topology defines no yarns"));
        }
        Ok(())
    }
    fn prescribed(&self, cx: &BcContext, ls: &LoadState, out: &mut Vec<(usize, f64)>) {
        let m = cx.model;
        let a = ls.ramp(self.stage.as_deref(), cx.stages);
        for ends in yarn_ends(m).values() {
            let centre = |pick: fn(&(usize, usize)) -> usize| {
                ends.iter()
                    .map(|e| m.position(&m.reference, pick(e)))
                    .sum::<Vector3<f64>>()
                    / ends.len() as f64
            };
            let (cs, ce) = (centre(|e| e.0), centre(|e| e.1));
            let axis = ce - cs;
            let len = axis.norm();
            if len == 0.0 {
                continue;
            }
            let phi = a * std::f64::consts::TAU * self.turns_per_length * len;
            for (c, half, pick) in [(cs, -0.5, 0usize), (ce, 0.5, 1)] {
                let turn = axis / len * (half * phi);
                let r = nalgebra::Rotation3::from_scaled_axis(turn);
                for e in ends {
                    let n = if pick == 0 { e.0 } else { e.1 };
                    let x = c + r * (m.position(&m.reference, n) - c);
                    for k in 0..3 {
                        out.push((m.dof(n, m.layout.position + k), x[k]));
                    }
                    m.turned_section(n, &turn, out);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Either beam model: the end sections' positions and frames (directors, or the stored
    /// orientations of rotational DOFs) turn by ∓φ/2 about the yarn's axis.
    #[test]
    fn ends_turn_rigidly_about_the_yarn_axis() {
        crate::link();
        for beam in ["EnhancedDirectorBeam()", "SimoReissnerRod()"] {
            ends_turn_rigidly(beam);
        }
    }

    fn ends_turn_rigidly(beam: &str) {
        let text = format!("Scenario(title: \"t\", topology: PlainWeave(warp: 1, weft: 1, spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, element_length: 0.5),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: {beam}, load: Ramp())");
        let model = tela_core::scenario::parse(&text, std::path::Path::new("t"))
            .unwrap()
            .build()
            .unwrap();
        let stages = vec!["load".to_string()];
        let cx = BcContext {
            model: &model,
            stages: &stages,
        };
        let twist = YarnTwist {
            name: None,
            turns_per_length: 0.125,
            stage: None,
        };
        twist.check(&cx).unwrap();
        let mut out = Vec::new();
        twist.prescribed(
            &cx,
            &LoadState {
                stage: 0,
                stage_name: "load",
                lambda: 1.0,
            },
            &mut out,
        );
        let mut q = model.reference.clone();
        for (d, v) in &out {
            q[*d] = *v;
        }
        // Yarn 0 (warp, along x, length 2 at y = 1): φ = 2π · 0.125 · 2 = π/2, ±π/4 at the ends.
        let f = &model.filaments[1]; // an outer filament of the warp yarn
        for (n, sign) in [(f.first_node, -1.0), (f.first_node + f.n_nodes - 1, 1.0)] {
            let (x0, x) = (model.position(&model.reference, n), model.position(&q, n));
            let (r0, r) = (
                Vector3::new(0.0, x0.y - 1.0, x0.z),
                Vector3::new(0.0, x.y - 1.0, x.z),
            );
            assert!((r.norm() - r0.norm()).abs() < 1e-12 && (x.x - x0.x).abs() < 1e-12);
            let angle = r0.cross(&r).x.atan2(r0.dot(&r));
            assert!(
                (angle - sign * std::f64::consts::FRAC_PI_4).abs() < 1e-12,
                "{beam}: {angle}"
            );
            for i in 0..2 {
                let (d0, d) = (
                    model.director(&model.reference, n, i).unwrap(),
                    model.director(&q, n, i).unwrap(),
                );
                let da = d0.cross(&d).x.atan2(d0.dot(&d));
                assert!(
                    (da - sign * std::f64::consts::FRAC_PI_4).abs() < 1e-12 && d.x.abs() < 1e-12,
                    "{beam}: director {i} turned by {da}"
                );
            }
        }
    }
}

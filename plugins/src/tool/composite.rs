//! A tool made of several rigid surfaces moving together (a punch of planes and cylinders).

use super::{check_stage, translation};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// Several rigid surfaces (planes, cylinders, …) moving together by `translation` over `stage`,
/// each part also with its own motion; a point is in contact with the nearest part, and the
/// friction slip sees that part's motion and the whole's.
#[derive(Debug, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Composite {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The parts, in their own reference positions.
    pub parts: Vec<Box<dyn RigidTool>>,
    /// Rigid translation of the whole at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for Composite {
    fn validate(&self) -> Result<(), ParamError> {
        if self.parts.is_empty() {
            return Err(ParamError::new("parts", "needs at least one part"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::contact::RigidTool, Composite);

impl RigidTool for Composite {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, stages: &[String]) -> Result<()> {
        check_stage(&self.stage, stages)?;
        self.parts.iter().try_for_each(|p| p.check(stages))
    }
    fn translation(&self, ls: &LoadState, stages: &[String]) -> Vector3<f64> {
        translation(&self.translation, &self.stage, ls, stages)
    }
    fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let shift = self.translation(ls, stages);
        self.nearest_part(&(x - shift), reach, ls, stages)
            .map(|(_, p, n)| (p + shift, n))
    }
    /// The whole's translation and the own motion of the part whose surface is at `p`.
    fn motion(
        &self,
        p: &Vector3<f64>,
        from: &LoadState,
        to: &LoadState,
        stages: &[String],
    ) -> Vector3<f64> {
        let own = self.translation(to, stages) - self.translation(from, stages);
        let local = p - self.translation(to, stages);
        // `p` is on a part's surface: the part nearest to it (within a tiny reach).
        let scale = local.norm().max(1.0);
        match self.nearest_part(&local, 1e-9 * scale, to, stages) {
            Some((i, _, _)) => own + self.parts[i].motion(&local, from, to, stages),
            None => own,
        }
    }
}

impl Composite {
    /// The part nearest to `local` (in the whole's frame): its index, point and normal.
    fn nearest_part(
        &self,
        local: &Vector3<f64>,
        reach: f64,
        ls: &LoadState,
        stages: &[String],
    ) -> Option<(usize, Vector3<f64>, Vector3<f64>)> {
        self.parts
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.nearest(local, reach, ls, stages).map(|(x, n)| (i, x, n)))
            .min_by(|a, b| (a.1 - local).norm().total_cmp(&(b.1 - local).norm()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tool::{RigidCylinderSector, RigidRectangle};

    /// A punch profile along y: a flat face z = 0 (normal −z) for |x| ≤ a and quarter-cylinder
    /// fillets of radius R with axes at (±a, ·, R), tangent to the face at its edges.
    fn punch(a: f64, r: f64) -> Composite {
        let fillet = |x: f64, from: [f64; 3]| -> Box<dyn RigidTool> {
            Box::new(RigidCylinderSector {
                name: None,
                point: [x, 0.0, r],
                axis: [0.0, 1.0, 0.0],
                radius: r,
                from,
                degrees: 90.0,
                length: None,
                inside: false,
                translation: [0.0; 3],
                stage: None,
            })
        };
        Composite {
            name: None,
            parts: vec![
                Box::new(RigidRectangle {
                    name: None,
                    point: [0.0, 0.0, 0.0],
                    normal: [0.0, 0.0, -1.0],
                    u: [1.0, 0.0, 0.0],
                    u_min: Some(-a),
                    u_max: Some(a),
                    v_min: None,
                    v_max: None,
                    translation: [0.0; 3],
                    stage: None,
                }),
                // +x → −z and −z → −x, right-handed about +y.
                fillet(a, [1.0, 0.0, 0.0]),
                fillet(-a, [0.0, 0.0, -1.0]),
            ],
            translation: [0.0; 3],
            stage: None,
        }
    }

    /// Under the profile, at a depth g below the face's plane, the gap and the normal are
    /// continuous across the edges where the face meets the fillets: the gap is g over the
    /// face and √(δ² + (R + g)²) − R at δ beyond an edge; beyond the fillets' ends (above
    /// their axes, beside the punch) nothing is in contact.
    #[test]
    fn a_punch_of_a_face_and_fillets_is_tangent_continuous() {
        let (a, r, g) = (1.0, 0.5, 0.1);
        let t = punch(a, r);
        let ls = LoadState {
            stage: 0,
            stage_name: "s",
            lambda: 0.0,
        };
        let st = vec!["s".to_string()];
        let mut previous: Option<(f64, Vector3<f64>)> = None;
        let n = 600;
        for i in 0..=n {
            let x = -(a + r) + 2.0 * (a + r) * i as f64 / n as f64;
            let pt = Vector3::new(x, 0.3, -g);
            let (p, normal) = t.nearest(&pt, 1.0, &ls, &st).expect("under the profile");
            let gap = normal.dot(&(pt - p));
            let d = (x.abs() - a).max(0.0);
            let exact = (d * d + (r + g) * (r + g)).sqrt() - r;
            assert!(
                (gap - exact).abs() < 1e-12,
                "x = {x}: gap {gap}, exact {exact}"
            );
            if let Some((g0, n0)) = previous {
                let h = 2.0 * (a + r) / n as f64;
                assert!((gap - g0).abs() < 2.0 * h && (normal - n0).norm() < 2.0 * h / r);
            }
            previous = Some((gap, normal));
        }
        // At the edge x = a the two parts agree: the face's normal is the fillet's start.
        let edge = Vector3::new(a, 0.0, -g);
        let (p, n) = t.nearest(&edge, 1.0, &ls, &st).unwrap();
        assert!(
            (p - Vector3::new(a, 0.0, 0.0)).norm() < 1e-12 && (n + Vector3::z()).norm() < 1e-12
        );
        // Beside the punch, above the fillets' axes: no part exists there.
        assert!(t
            .nearest(&Vector3::new(a + r + 0.05, 0.0, r + 0.2), 1.0, &ls, &st)
            .is_none());
        // Level with a fillet's axis, beside it: its end generator, normal +x.
        let (_, n) = t
            .nearest(&Vector3::new(a + r + 0.05, 0.0, r), 1.0, &ls, &st)
            .unwrap();
        assert!((n - Vector3::x()).norm() < 1e-12);
    }
}

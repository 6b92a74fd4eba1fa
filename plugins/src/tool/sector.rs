//! A part of a rigid cylinder: an angular sector of its surface about the axis, with its two
//! straight edges (the nose of a punch, the fillet between two faces of a die).

use super::{check_stage, translation, unit};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

fn outside() -> bool {
    false
}

/// The sector of a rigid circular cylinder (axis through `point` along `axis`, `radius`,
/// optional `length` from `point`) swept about the axis from the direction `from` by
/// `degrees` (right-handed about `axis`); contact outside (default) or `inside`.
///
/// A point x is in contact with the sector when its radial direction from the axis,
/// n = (x − c)⊥ / |(x − c)⊥|, lies within the sector's angle (and its axial coordinate within
/// the length): its nearest surface point is then c + e h + R n, the outward normal n (−n
/// inside) and the gap |(x − c)⊥| − R (R − |(x − c)⊥| inside). Beyond the sector's edges — the
/// two generators at the angles 0 and `degrees` — the surface does not exist and a point there
/// is not in contact with it, whatever its distance: the sector is meant to adjoin, tangent-
/// continuously, flat faces (`RigidRectangle`) or other sectors in a `Composite`, whose region
/// begins where its ends (a punch profile: a flat face and two quarter-cylinder fillets). A
/// generator on its own is a sharp edge that nothing touches; round it with a small sector.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct RigidCylinderSector {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// A point of the axis [length] (one end of a finite sector).
    pub point: [f64; 3],
    /// Axis direction (normalised here).
    pub axis: [f64; 3],
    /// Radius [length].
    pub radius: f64,
    /// Direction from the axis where the sector starts (its component across the axis is
    /// taken; it must not be parallel to the axis).
    pub from: [f64; 3],
    /// Opening of the sector from `from`, right-handed about `axis` [degrees], in (0, 360]
    /// (180: a half cylinder, 90: a quarter-cylinder fillet).
    pub degrees: f64,
    /// Length along the axis from `point` [length]; infinite if absent.
    #[serde(default)]
    pub length: Option<f64>,
    /// Contact on the inner (concave) surface (a die's fillet).
    #[serde(default = "outside")]
    pub inside: bool,
    /// Rigid translation at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for RigidCylinderSector {
    fn validate(&self) -> Result<(), ParamError> {
        unit("axis", &self.axis)?;
        unit("from", &self.from)?;
        positive("radius", self.radius)?;
        if let Some(l) = self.length {
            positive("length", l)?;
        }
        if !(self.degrees > 0.0 && self.degrees <= 360.0) {
            return Err(ParamError::new(
                "degrees",
                format!("must be in (0, 360], got {}", self.degrees),
            ));
        }
        if self.frame().is_none() {
            return Err(ParamError::new("from", "must not be parallel to the axis"));
        }
        Ok(())
    }
}
register_plugin!(tela_core::contact::RigidTool, RigidCylinderSector);

impl RigidCylinderSector {
    /// The unit axis e, the sector's start direction a (across the axis) and b = e × a.
    fn frame(&self) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        let e = Vector3::from(self.axis).normalize();
        let f = Vector3::from(self.from);
        let across = f - e * e.dot(&f);
        if across.norm() <= 1e-9 * f.norm() {
            return None;
        }
        let a = across.normalize();
        Some((e, a, e.cross(&a)))
    }

    /// Whether the unit radial direction `n` lies within the sector: its angle from `a`,
    /// right-handed about `e`, in [0, degrees].
    fn covers(&self, a: &Vector3<f64>, b: &Vector3<f64>, n: &Vector3<f64>) -> bool {
        let mut phi = n.dot(b).atan2(n.dot(a));
        if phi < 0.0 {
            phi += std::f64::consts::TAU;
        }
        // A direction a round-off below 0 (just before `a`) belongs to the start edge.
        let tol = 1e-12;
        phi <= self.degrees.to_radians() + tol || std::f64::consts::TAU - phi <= tol
    }
}

impl RigidTool for RigidCylinderSector {
    fn label(&self) -> Option<&str> {
        self.name.as_deref()
    }
    fn check(&self, stages: &[String]) -> Result<()> {
        check_stage(&self.stage, stages)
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
        let (e, a, b) = self.frame()?;
        let surface = super::cylinder::Surface {
            centre: Vector3::from(self.point) + self.translation(ls, stages),
            axis: e,
            radius: self.radius,
            length: self.length,
            inside: self.inside,
        };
        surface.nearest(x, reach, |radial| self.covers(&a, &b, radial))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> (LoadState<'static>, Vec<String>) {
        (
            LoadState {
                stage: 0,
                stage_name: "s",
                lambda: 0.0,
            },
            vec!["s".to_string()],
        )
    }

    /// The lower half of a cylinder of radius 2 along y through the origin (a punch nose):
    /// from +x, 180° about +y, through −z to −x.
    fn nose() -> RigidCylinderSector {
        RigidCylinderSector {
            name: None,
            point: [0.0, 0.0, 0.0],
            axis: [0.0, 1.0, 0.0],
            radius: 2.0,
            from: [1.0, 0.0, 0.0],
            degrees: 180.0,
            length: None,
            inside: false,
            translation: [0.0; 3],
            stage: None,
        }
    }

    #[test]
    fn gap_normal_and_point_within_the_sector() {
        let (ls, st) = state();
        let t = nose();
        assert!(t.validate().is_ok());
        // Below the axis at 45° towards +x: radial (1, 0, −1)/√2, 0.5 outside.
        let n = Vector3::new(1.0, 0.0, -1.0).normalize();
        let x = Vector3::new(0.0, 3.0, 0.0) + n * 2.5;
        let (p, normal) = t.nearest(&x, 1.0, &ls, &st).unwrap();
        assert!((p - (Vector3::new(0.0, 3.0, 0.0) + n * 2.0)).norm() < 1e-12);
        assert!((normal - n).norm() < 1e-12);
        assert!((normal.dot(&(x - p)) - 0.5).abs() < 1e-12, "gap 0.5");
        // Straight below: radial −z; penetrated by 0.3 — still in contact, negative gap.
        let x = Vector3::new(0.0, 0.0, -1.7);
        let (p, normal) = t.nearest(&x, 1.0, &ls, &st).unwrap();
        assert!((p - Vector3::new(0.0, 0.0, -2.0)).norm() < 1e-12);
        assert!((normal + Vector3::z()).norm() < 1e-12);
        assert!((normal.dot(&(x - p)) + 0.3).abs() < 1e-12);
        // Out of reach.
        assert!(t
            .nearest(&Vector3::new(0.0, 0.0, -3.5), 1.0, &ls, &st)
            .is_none());
    }

    #[test]
    fn nothing_beyond_the_edges() {
        let (ls, st) = state();
        let t = nose();
        // Above the axis (the upper half does not exist), even touching its radius.
        for x in [
            Vector3::new(0.0, 0.0, 2.1),
            Vector3::new(1.5, 0.0, 1.5),
            Vector3::new(-1.0, 0.0, 1.0),
        ] {
            assert!(t.nearest(&x, 1.0, &ls, &st).is_none(), "{x:?}");
        }
        // On the edges' generators themselves (angles 0 and 180°): in contact, normal ±x.
        let (_, n) = t
            .nearest(&Vector3::new(2.2, 0.0, 0.0), 1.0, &ls, &st)
            .unwrap();
        assert!((n - Vector3::x()).norm() < 1e-12);
        let (_, n) = t
            .nearest(&Vector3::new(-2.2, 0.0, 0.0), 1.0, &ls, &st)
            .unwrap();
        assert!((n + Vector3::x()).norm() < 1e-12);
        // Inside contact reverses the normal, keeps the sector.
        let mut concave = nose();
        concave.inside = true;
        let (p, n) = concave
            .nearest(&Vector3::new(0.0, 0.0, -1.5), 1.0, &ls, &st)
            .unwrap();
        assert!((p - Vector3::new(0.0, 0.0, -2.0)).norm() < 1e-12);
        assert!((n - Vector3::z()).norm() < 1e-12);
        assert!(concave
            .nearest(&Vector3::new(0.0, 0.0, 1.5), 1.0, &ls, &st)
            .is_none());
    }

    #[test]
    fn a_start_direction_along_the_axis_is_refused() {
        let mut t = nose();
        t.from = [0.0, 2.0, 0.0];
        assert_eq!(t.validate().unwrap_err().field, "from");
        let mut t = nose();
        t.degrees = 0.0;
        assert_eq!(t.validate().unwrap_err().field, "degrees");
    }
}

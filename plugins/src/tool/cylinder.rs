//! A rigid cylinder of finite or infinite length, in any orientation, with contact on its outer
//! surface (a drum, a forming tool) or its inner one (a tube).

use super::{check_stage, translation, unit};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// A rigid circular cylinder: axis through `point` along `axis`, `radius`, optional `length`
/// (from `point` along `axis`; infinite if absent), contact outside (default) or `inside`.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct RigidCylinder {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// A point of the axis [length] (one end of a finite cylinder).
    pub point: [f64; 3],
    /// Axis direction (normalised here).
    pub axis: [f64; 3],
    /// Radius [length].
    pub radius: f64,
    /// Length along the axis from `point` [length]; infinite if absent.
    #[serde(default)]
    pub length: Option<f64>,
    /// Contact on the inner surface (filaments inside a tube).
    #[serde(default)]
    pub inside: bool,
    /// Rigid translation at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for RigidCylinder {
    fn validate(&self) -> Result<(), ParamError> {
        unit("axis", &self.axis)?;
        positive("radius", self.radius)?;
        if let Some(l) = self.length {
            positive("length", l)?;
        }
        Ok(())
    }
}
register_plugin!(tela_core::contact::RigidTool, RigidCylinder);

impl RigidTool for RigidCylinder {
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
        let e = Vector3::from(self.axis).normalize();
        let c = Vector3::from(self.point) + self.translation(ls, stages);
        let surface = Surface {
            centre: c,
            axis: e,
            radius: self.radius,
            length: self.length,
            inside: self.inside,
        };
        surface.nearest(x, reach, |_| true)
    }
}

/// A cylindrical surface in place: its axis through `centre` (unit `axis`), over `[0, length]`
/// along it when bounded; the side facing the outside, or the inside.
pub(super) struct Surface {
    pub centre: Vector3<f64>,
    pub axis: Vector3<f64>,
    pub radius: f64,
    pub length: Option<f64>,
    pub inside: bool,
}

impl Surface {
    /// The surface's point nearest `x` and its normal (towards `x`'s side), when `x` is within
    /// `reach` of it, within its length, off its axis, and its radial direction is one `keeps`
    /// accepts (all of them for a whole cylinder, a sector's range for a part).
    pub fn nearest(
        &self,
        x: &Vector3<f64>,
        reach: f64,
        keeps: impl Fn(&Vector3<f64>) -> bool,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (c, e) = (self.centre, self.axis);
        let v = x - c;
        let h = e.dot(&v);
        if self.length.is_some_and(|l| h < 0.0 || h > l) {
            return None;
        }
        let rho = v - e * h;
        let d = rho.norm();
        if d < 1e-12 * self.radius {
            return None;
        }
        let radial = rho / d;
        if !keeps(&radial) {
            return None;
        }
        let (n, dist) = if self.inside {
            (-radial, self.radius - d)
        } else {
            (radial, d - self.radius)
        };
        (dist < reach).then(|| (c + e * h + radial * self.radius, n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_point_and_normal_outside_and_inside() {
        let mut c = RigidCylinder {
            name: None,
            point: [0.0, 0.0, 0.0],
            axis: [0.0, 1.0, 0.0],
            radius: 2.0,
            length: Some(5.0),
            inside: false,
            translation: [0.0; 3],
            stage: None,
        };
        let ls = LoadState {
            stage: 0,
            stage_name: "s",
            lambda: 0.0,
        };
        let st = vec!["s".to_string()];
        let (p, n) = c
            .nearest(&Vector3::new(0.0, 1.0, 2.5), 1.0, &ls, &st)
            .unwrap();
        assert!(
            (p - Vector3::new(0.0, 1.0, 2.0)).norm() < 1e-12 && (n - Vector3::z()).norm() < 1e-12
        );
        assert!(
            c.nearest(&Vector3::new(0.0, 6.0, 2.5), 1.0, &ls, &st)
                .is_none(),
            "beyond the end"
        );
        assert!(
            c.nearest(&Vector3::new(0.0, 1.0, 4.0), 1.0, &ls, &st)
                .is_none(),
            "out of reach"
        );
        c.inside = true;
        let (_, n) = c
            .nearest(&Vector3::new(0.0, 1.0, 1.5), 1.0, &ls, &st)
            .unwrap();
        assert!((n + Vector3::z()).norm() < 1e-12);
    }
}

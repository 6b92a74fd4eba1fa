//! A finite rigid plane: a rectangle, a strip or a half-plane, bounded by straight edges (the
//! flat face of a punch, the blank-holder of a die).

use super::{check_stage, translation, unit};
use tela_core::bc::LoadState;
use tela_core::contact::RigidTool;
use tela_core::prelude::*;

/// The part of the plane through `point` with outward `normal` whose in-plane coordinates
/// (a, b) = ((x − p)·u, (x − p)·v), u the component of `u` in the plane and v = n × u, lie in
/// [`u_min`, `u_max`] × [`v_min`, `v_max`] (a bound left out is no edge: a strip, a
/// half-plane), filaments on the side of `normal`.
///
/// A point x whose projection on the plane falls within the bounds is in contact with it:
/// nearest point x − n d, normal n, gap d = n·(x − p) (negative behind it). A point whose
/// projection falls beyond an edge is not in contact with it, whatever its distance: there is
/// no surface there. The edges are meant to adjoin other parts of a `Composite` tangent-
/// continuously — a flat face ending where a quarter-cylinder fillet (`RigidCylinderSector`)
/// begins, whose region starts at that edge — so that every point in front of the tool's
/// profile belongs to exactly one part; a free edge is sharp, and nothing touches it.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct RigidRectangle {
    /// Name for probes.
    #[serde(default)]
    pub name: Option<String>,
    /// The origin of the in-plane coordinates, a point of the plane [length].
    pub point: [f64; 3],
    /// Outward normal (normalised here): the side the filaments are on.
    pub normal: [f64; 3],
    /// The first in-plane direction (its component in the plane is taken; not parallel to
    /// `normal`); the second is normal × u.
    pub u: [f64; 3],
    /// The edge at the low end along u [length]: the face spans a ≥ u_min; none if absent.
    #[serde(default)]
    pub u_min: Option<f64>,
    /// The edge at the high end along u [length]: a ≤ u_max; none if absent.
    #[serde(default)]
    pub u_max: Option<f64>,
    /// The edge at the low end along v = normal × u [length]: b ≥ v_min; none if absent.
    #[serde(default)]
    pub v_min: Option<f64>,
    /// The edge at the high end along v [length]: b ≤ v_max; none if absent.
    #[serde(default)]
    pub v_max: Option<f64>,
    /// Rigid translation at the end of the stage [length].
    #[serde(default)]
    pub translation: [f64; 3],
    /// Stage during which it moves (first stage by default).
    #[serde(default)]
    pub stage: Option<String>,
}

impl Validate for RigidRectangle {
    fn validate(&self) -> Result<(), ParamError> {
        unit("normal", &self.normal)?;
        unit("u", &self.u)?;
        if self.frame().is_none() {
            return Err(ParamError::new("u", "must not be parallel to the normal"));
        }
        for (field, lo, hi) in [
            ("u_max", self.u_min, self.u_max),
            ("v_max", self.v_min, self.v_max),
        ] {
            if let (Some(lo), Some(hi)) = (lo, hi) {
                if !(hi > lo) {
                    return Err(ParamError::new(
                        field,
                        format!("must exceed its minimum {lo}, got {hi}"),
                    ));
                }
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::contact::RigidTool, RigidRectangle);

impl RigidRectangle {
    /// The unit normal n and the in-plane unit directions u, v = n × u.
    fn frame(&self) -> Option<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        let n = Vector3::from(self.normal).normalize();
        let u = Vector3::from(self.u);
        let inplane = u - n * n.dot(&u);
        if inplane.norm() <= 1e-9 * u.norm() {
            return None;
        }
        let u = inplane.normalize();
        Some((n, u, n.cross(&u)))
    }
}

/// Whether `c` lies within the optional bounds.
fn within(c: f64, lo: Option<f64>, hi: Option<f64>) -> bool {
    lo.is_none_or(|lo| c >= lo) && hi.is_none_or(|hi| c <= hi)
}

impl RigidTool for RigidRectangle {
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
        let (n, u, v) = self.frame()?;
        let p = Vector3::from(self.point) + self.translation(ls, stages);
        let w = x - p;
        let d = n.dot(&w);
        let inside =
            within(u.dot(&w), self.u_min, self.u_max) && within(v.dot(&w), self.v_min, self.v_max);
        (inside && d < reach).then(|| (x - n * d, n))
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

    /// A punch's flat face: normal −z at z = 1, from x = −1 to 1, unbounded along y.
    fn face() -> RigidRectangle {
        RigidRectangle {
            name: None,
            point: [0.0, 0.0, 1.0],
            normal: [0.0, 0.0, -1.0],
            u: [1.0, 0.0, 0.0],
            u_min: Some(-1.0),
            u_max: Some(1.0),
            v_min: None,
            v_max: None,
            translation: [0.0; 3],
            stage: None,
        }
    }

    #[test]
    fn gap_normal_and_point_over_the_face() {
        let (ls, st) = state();
        let t = face();
        assert!(t.validate().is_ok());
        let x = Vector3::new(0.5, 40.0, 0.7);
        let (p, n) = t.nearest(&x, 0.5, &ls, &st).unwrap();
        assert!((p - Vector3::new(0.5, 40.0, 1.0)).norm() < 1e-12);
        assert!((n + Vector3::z()).norm() < 1e-12);
        assert!((n.dot(&(x - p)) - 0.3).abs() < 1e-12, "gap 0.3");
        // Behind the face (penetrated): a negative gap.
        let x = Vector3::new(-0.9, 0.0, 1.1);
        let (p, n) = t.nearest(&x, 0.5, &ls, &st).unwrap();
        assert!((n.dot(&(x - p)) + 0.1).abs() < 1e-12);
        // Out of reach.
        assert!(t
            .nearest(&Vector3::new(0.0, 0.0, 0.2), 0.5, &ls, &st)
            .is_none());
    }

    #[test]
    fn nothing_beyond_the_edges() {
        let (ls, st) = state();
        let t = face();
        // Just beyond x = ±1, at any height: no contact (an infinite plane would have it).
        for x in [
            Vector3::new(1.0001, 0.0, 0.9),
            Vector3::new(-1.5, 3.0, 1.05),
        ] {
            assert!(t.nearest(&x, 0.5, &ls, &st).is_none(), "{x:?}");
        }
        // On the edge itself: in contact.
        assert!(t
            .nearest(&Vector3::new(1.0, 0.0, 0.9), 0.5, &ls, &st)
            .is_some());
        // A rectangle bounded along v too (v = n × u = −y here: b = −y).
        let mut r = face();
        r.v_min = Some(-2.0);
        r.v_max = Some(0.0);
        assert!(r
            .nearest(&Vector3::new(0.0, 1.0, 0.9), 0.5, &ls, &st)
            .is_some());
        assert!(r
            .nearest(&Vector3::new(0.0, -0.5, 0.9), 0.5, &ls, &st)
            .is_none());
        assert!(r
            .nearest(&Vector3::new(0.0, 2.5, 0.9), 0.5, &ls, &st)
            .is_none());
    }

    #[test]
    fn edges_must_bound_something() {
        let mut t = face();
        t.u_max = Some(-1.0);
        assert_eq!(t.validate().unwrap_err().field, "u_max");
        let mut t = face();
        t.u = [0.0, 0.0, 2.0];
        assert_eq!(t.validate().unwrap_err().field, "u");
    }
}

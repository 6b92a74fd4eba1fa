//! Filaments listed one by one in the scenario (straight lines for now).

use tela_core::prelude::*;

fn one() -> f64 {
    1.0
}

/// A helical filament (a wrap on a drum, a strand of a twisted pair), with optional straight
/// tangent leads at both ends.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Helix {
    /// A point of the helix axis [length].
    pub centre: [f64; 3],
    /// Axis direction.
    pub axis: [f64; 3],
    /// Radius of the helix (of the filament's centreline) [length].
    pub radius: f64,
    /// Axial advance per turn [length] (0: a plane circular arc).
    #[serde(default)]
    pub pitch: f64,
    /// Direction from the axis to the first point of the helix (projected normal to the axis).
    pub start: [f64; 3],
    /// Angle swept [rad] (right-handed about the axis).
    pub angle: f64,
    /// Length of the straight tangent lead before and after the helix [length].
    #[serde(default)]
    pub lead: f64,
}

impl Helix {
    /// Length of the centreline: the helix and its two leads [length].
    fn length(&self) -> f64 {
        let k = self.pitch / (2.0 * std::f64::consts::PI);
        self.angle * (self.radius * self.radius + k * k).sqrt() + 2.0 * self.lead
    }
    /// Points and tangents along the whole filament at `n + 1` nodes equally spaced in length.
    fn sample(&self, n: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let e = Vector3::from(self.axis).normalize();
        let s0 = Vector3::from(self.start);
        let u = (s0 - e * e.dot(&s0)).normalize();
        let v = e.cross(&u);
        let c = Vector3::from(self.centre);
        let k = self.pitch / (2.0 * std::f64::consts::PI);
        let point = |phi: f64| c + (u * phi.cos() + v * phi.sin()) * self.radius + e * (k * phi);
        let tangent =
            |phi: f64| ((v * phi.cos() - u * phi.sin()) * self.radius + e * k).normalize();
        let radial = |phi: f64| -(u * phi.cos() + v * phi.sin());
        let arc = self.angle * (self.radius * self.radius + k * k).sqrt();
        let total = arc + 2.0 * self.lead;
        let (mut x, mut t, mut d) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..=n {
            let s = total * i as f64 / n as f64;
            let (p, tt, dd) = if s < self.lead {
                (
                    point(0.0) - tangent(0.0) * (self.lead - s),
                    tangent(0.0),
                    radial(0.0),
                )
            } else if s > self.lead + arc {
                let a = self.angle;
                (
                    point(a) + tangent(a) * (s - self.lead - arc),
                    tangent(a),
                    radial(a),
                )
            } else {
                let phi = (s - self.lead) / arc * self.angle;
                (point(phi), tangent(phi), radial(phi))
            };
            x.push(p);
            t.push(tt);
            d.push(dd);
        }
        (x, t, d)
    }
}

/// One filament: straight, `(name: "beam", from: (0, 0, 0), to: (100, 0, 0), elements: 40,
/// radius: 1.0)`, or helical, `(name: "wrap", helix: (…), elements: 100, radius: 0.1)`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Line {
    pub name: String,
    /// First node of a straight filament [length].
    #[serde(default)]
    pub from: Option<[f64; 3]>,
    /// Last node of a straight filament [length].
    #[serde(default)]
    pub to: Option<[f64; 3]>,
    /// A helical filament instead of a straight one.
    #[serde(default)]
    pub helix: Option<Helix>,
    /// Number of elements (≥ 1).
    pub elements: usize,
    /// (Macro-)filament radius r [length].
    pub radius: f64,
    /// Filaments per macro-filament N_f (1: a solid filament).
    #[serde(default = "one")]
    pub bundle: f64,
    /// Direction for the first reference director D₁ (projected normal to the axis); by default
    /// the coordinate axis least aligned with the filament.
    #[serde(default)]
    pub d1: Option<[f64; 3]>,
}

/// Filaments given explicitly in the scenario, each a straight line or a helix.
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Explicit {
    /// The filaments, each `(name: "a", from: (x, y, z), to: (x, y, z), elements: n, radius: r)`
    /// [lengths in the scenario units] or `(name: "b", helix: (centre:, axis:, radius:, pitch:,
    /// start:, angle:, lead:), elements: n, radius: r)`, optionally with `bundle: N_f`
    /// (filaments per macro-filament, default 1) and `d1: (x, y, z)` (direction of the first
    /// director; for a helix, the inward radial direction by default).
    pub filaments: Vec<Line>,
    /// Lattice vectors of a periodic cell, `[(Lx, 0, 0), (0, Ly, 0)]` [lengths]: contact then
    /// sees the filaments' images across the cell's borders (`Topology::periods`). Default
    /// none: free borders.
    #[serde(default)]
    pub periods: Vec<[f64; 3]>,
}

impl Validate for Explicit {
    fn validate(&self) -> Result<(), ParamError> {
        if self.filaments.is_empty() {
            return Err(ParamError::new("filaments", "needs at least one filament"));
        }
        let periods: Vec<Vector3<f64>> = self.periods.iter().map(|&p| p.into()).collect();
        if periods.len() > 3
            || periods
                .iter()
                .any(|p| !(p.norm() > 0.0 && p.norm().is_finite()))
        {
            return Err(ParamError::new(
                "periods",
                "at most three nonzero, finite lattice vectors",
            ));
        }
        if periods.len() > 1 {
            let m = nalgebra::Matrix3xX::from_columns(&periods);
            if (m.transpose() * &m).determinant().abs()
                < 1e-12 * periods.iter().map(|p| p.norm_squared()).product::<f64>()
            {
                return Err(ParamError::new(
                    "periods",
                    "the lattice vectors must be independent",
                ));
            }
        }
        for (i, f) in self.filaments.iter().enumerate() {
            let field = |n: &str| format!("filaments[{i}] ('{}').{n}", f.name);
            if f.elements == 0 {
                return Err(ParamError::new(field("elements"), "must be at least 1"));
            }
            if !(f.radius > 0.0 && f.radius.is_finite()) {
                return Err(ParamError::new(
                    field("radius"),
                    format!("must be positive, got {}", f.radius),
                ));
            }
            if !(f.bundle >= 1.0) {
                return Err(ParamError::new(
                    field("bundle"),
                    format!("must be ≥ 1, got {}", f.bundle),
                ));
            }
            match (&f.from, &f.to, &f.helix) {
                (Some(a), Some(b), None) => {
                    if !((Vector3::from(*b) - Vector3::from(*a)).norm() > 0.0) {
                        return Err(ParamError::new(field("to"), "must differ from `from`"));
                    }
                }
                (None, None, Some(h)) => {
                    if !(h.radius > 0.0) || !(h.angle > 0.0) || h.lead < 0.0 {
                        return Err(ParamError::new(
                            field("helix"),
                            "needs radius > 0, angle > 0 and lead ≥ 0",
                        ));
                    }
                    let e = Vector3::from(h.axis);
                    let s = Vector3::from(h.start);
                    if !(e.norm() > 0.0) {
                        return Err(ParamError::new(
                            field("helix.axis"),
                            "must be a non-zero direction",
                        ));
                    }
                    if !(s.norm() > 0.0) {
                        return Err(ParamError::new(
                            field("helix.start"),
                            "must be a non-zero direction",
                        ));
                    }
                    if (s - e * (e.dot(&s) / e.norm_squared())).norm() < 1e-12 * s.norm() {
                        return Err(ParamError::new(
                            field("helix"),
                            "`start` must not be parallel to `axis`",
                        ));
                    }
                }
                _ => {
                    return Err(ParamError::new(
                        field("from"),
                        "give either `from` and `to`, or `helix`",
                    ))
                }
            }
            if let Some(d1) = f.d1.map(Vector3::from) {
                if !(d1.norm() > 0.0) {
                    return Err(ParamError::new(field("d1"), "must be a non-zero direction"));
                }
                if let (Some(a), Some(b)) = (f.from, f.to) {
                    let t = (Vector3::from(b) - Vector3::from(a)).normalize();
                    if (d1 - t * t.dot(&d1)).norm() <= 1e-8 * d1.norm() {
                        return Err(ParamError::new(
                            field("d1"),
                            "must not be parallel to the filament (it gives the direction of the first director, normal to the axis)",
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}
register_plugin!(tela_core::topology::Topology, Explicit);

impl Topology for Explicit {
    fn size(&self) -> Option<TopologySize> {
        let mut size = TopologySize {
            filaments: self.filaments.len() as f64,
            min_radius: f64::INFINITY,
            ..Default::default()
        };
        for f in &self.filaments {
            size.nodes += f.elements as f64 + 1.0;
            size.min_radius = size.min_radius.min(f.radius);
            size.length += match (&f.from, &f.to, &f.helix) {
                (Some(a), Some(b), _) => (Vector3::from(*b) - Vector3::from(*a)).norm(),
                (_, _, Some(h)) => h.length(),
                _ => 0.0,
            };
        }
        Some(size)
    }

    fn periods(&self) -> Vec<Vector3<f64>> {
        self.periods.iter().map(|&p| p.into()).collect()
    }

    fn filaments(&self) -> Result<Vec<FilamentSpec>> {
        self.filaments
            .iter()
            .map(|f| {
                let section = Section {
                    radius: f.radius,
                    bundle: f.bundle,
                };
                match (&f.from, &f.to, &f.helix) {
                    (Some(a), Some(b), _) => FilamentSpec::straight(
                        f.name.clone(),
                        Vector3::from(*a),
                        Vector3::from(*b),
                        f.elements,
                        section,
                        f.d1.map(Vector3::from),
                    ),
                    (_, _, Some(h)) => {
                        let (nodes, tangents, inward) = h.sample(f.elements);
                        let directors = tangents
                            .iter()
                            .zip(&inward)
                            .map(|(t, d)| {
                                let hint = f.d1.map(Vector3::from).unwrap_or(*d);
                                let (d1, d2) = tela_core::model::frame_normal_to(*t, Some(hint));
                                [d1, d2]
                            })
                            .collect();
                        Ok(FilamentSpec {
                            name: f.name.clone(),
                            nodes,
                            directors,
                            section,
                            path: Vec::new(),
                            yarn: None,
                        })
                    }
                    _ => Err(Error::model(format!(
                        "filament '{}': give `from` and `to`, or `helix`",
                        f.name
                    ))),
                }
            })
            .collect()
    }
}

//! Yarn sections of a model: the circles of a yarn's macro-filaments in a plane normal to the
//! yarn's mean axis, and the section figures read off their envelope.
//!
//! * Mean axis of a yarn: from the mean of its filaments' first nodes, a, to the mean of their
//!   last nodes, b (current configuration). A *station* at fraction f is a + f (b − a).
//! * Cut frame: t = (b − a)/|b − a| normal to the plane, `across` = e_z × t (normalised; e_x
//!   for a yarn along e_z) the in-plane direction transverse to the yarn, `up` = t × `across`
//!   the thickness direction (e_z for a yarn in the plane z = const).
//! * A filament's circle: where its centreline (straight between nodes) crosses the plane —
//!   the crossing nearest the station when it crosses more than once — with the section's
//!   radius r; its obliquity to the plane (the crimp angle) and the flattening of the deformed
//!   section are not drawn. A filament that does not reach the plane has no circle.
//! * Section figures of the envelope's largest contour (the yarn's body): area, width (extent
//!   along `across`), height (extent along `up`) and fibre volume fraction — the area of the
//!   macro-filaments it encloses over its own. A macro-filament of radius r_M stands for N_f
//!   fibres of radius r_f = r_M/√N_f (eq. 3), so its area π r_M² *is* the fibre area N_f π r_f².

use super::{envelope, Contour, Disc, EnvelopeError, P2};
use nalgebra::Vector3;
use tela_core::model::Model;

/// The circles of one yarn in one cut.
#[derive(Debug, Clone)]
pub struct YarnCut {
    /// The station: a point of the yarn's mean axis, in the plane.
    pub origin: Vector3<f64>,
    /// Unit normal of the plane (the yarn's mean axis).
    pub axis: Vector3<f64>,
    /// Unit in-plane direction across the yarn (the width's).
    pub across: Vector3<f64>,
    /// Unit in-plane thickness direction (the height's).
    pub up: Vector3<f64>,
    /// Circles in (across, up) coordinates about `origin`.
    pub discs: Vec<Disc>,
    /// The filament (model index) of each circle.
    pub filaments: Vec<usize>,
    /// Filaments of the yarn that do not reach the plane.
    pub missing: usize,
}

impl YarnCut {
    /// A point of the plane in model coordinates.
    pub fn to_3d(&self, p: P2) -> Vector3<f64> {
        self.origin + self.across * p.x + self.up * p.y
    }
}

/// The mean axis (a, b) of the yarn made of `filaments`.
pub fn mean_axis(m: &Model, q: &[f64], filaments: &[usize]) -> (Vector3<f64>, Vector3<f64>) {
    let n = filaments.len().max(1) as f64;
    let mut a = Vector3::zeros();
    let mut b = Vector3::zeros();
    for &f in filaments {
        let fil = &m.filaments[f];
        a += m.position(q, fil.first_node);
        b += m.position(q, fil.first_node + fil.n_nodes - 1);
    }
    (a / n, b / n)
}

/// The cut of the yarn made of `filaments` at fraction `at` (0–1) of its mean axis.
pub fn cut_yarn(m: &Model, q: &[f64], filaments: &[usize], at: f64) -> YarnCut {
    let (a, b) = mean_axis(m, q, filaments);
    let axis = (b - a).try_normalize(1e-300).unwrap_or(Vector3::x());
    let across = Vector3::z()
        .cross(&axis)
        .try_normalize(1e-12)
        .unwrap_or(Vector3::x());
    let up = axis.cross(&across);
    let origin = a + (b - a) * at;
    let mut cut = YarnCut {
        origin,
        axis,
        across,
        up,
        discs: Vec::new(),
        filaments: Vec::new(),
        missing: 0,
    };
    for &f in filaments {
        let fil = &m.filaments[f];
        let h = |i: usize| (m.position(q, fil.first_node + i) - origin).dot(&axis);
        let mut best: Option<Vector3<f64>> = None;
        for i in 0..fil.n_nodes.saturating_sub(1) {
            let (ha, hb) = (h(i), h(i + 1));
            if ha == hb || ha * hb > 0.0 {
                continue;
            }
            let s = ha / (ha - hb);
            let x = m.position(q, fil.first_node + i) * (1.0 - s)
                + m.position(q, fil.first_node + i + 1) * s
                - origin;
            if best.is_none_or(|y| x.norm() < y.norm()) {
                best = Some(x);
            }
        }
        match best {
            Some(x) => {
                cut.discs
                    .push(Disc::new(x.dot(&across), x.dot(&up), fil.section.radius));
                cut.filaments.push(f);
            }
            None => cut.missing += 1,
        }
    }
    cut
}

/// What a yarn's section is, read off its envelope.
#[derive(Debug, Clone)]
pub struct Section {
    /// The largest contour (the yarn's body).
    pub contour: Contour,
    /// How many contours the envelope has (1 for a yarn the roller does not split).
    pub components: usize,
    pub area: f64,
    pub width: f64,
    pub height: f64,
    /// Area of the enclosed macro-filaments over the contour's area.
    pub fibre_volume_fraction: f64,
}

/// The section of `cut` for a roller of `roller` times the largest filament radius of the cut
/// (`f64::INFINITY`: the convex hull).
pub fn section(cut: &YarnCut, roller: f64) -> Result<Section, EnvelopeError> {
    let r = cut.discs.iter().map(|d| d.radius).fold(0.0, f64::max);
    let mut contours = envelope(&cut.discs, roller * r)?;
    let components = contours.len();
    let contour = contours.swap_remove(0);
    let area = contour.area();
    let (lo, hi) = contour.bounds();
    let fibre: f64 = contour
        .discs
        .iter()
        .map(|&i| std::f64::consts::PI * cut.discs[i].radius.powi(2))
        .sum();
    Ok(Section {
        components,
        area,
        width: hi.x - lo.x,
        height: hi.y - lo.y,
        fibre_volume_fraction: fibre / area,
        contour,
    })
}

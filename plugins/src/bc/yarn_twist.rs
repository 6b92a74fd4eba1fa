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

/// The twist's kinematic first guess ([`BoundaryCondition::predict`]): every node of the
/// filaments `fils` (one yarn's) turned by (s − ½) Δφ about the axis `t` through the point
/// c(s) = c₀ + s (c₁ − c₀), with s ∈ [0, 1] the node's share of its filament's reference
/// length and `ends` = (c₀, c₁) the points about which the condition turns the yarn's ends —
/// the end sections by exactly ∓Δφ/2, as the condition turns them, wherever the increments
/// before have drawn them along the yarn. For a straight bundle of filaments twisted at its
/// ends this is the twist's kinematics (each filament a helix); Newton is left the filaments'
/// axial accommodation and their contacts, instead of ends turned by Δφ against an untouched
/// interior (which diverges at a quarter of a turn per increment on the paper's 20 mm yarns).
pub(crate) fn turn_yarn(
    m: &Model,
    q: &mut [f64],
    fils: &[usize],
    t: &Vector3<f64>,
    ends: [Vector3<f64>; 2],
    dphi: f64,
    keep_length: bool,
) -> f64 {
    if dphi == 0.0 {
        return 0.0;
    }
    let mut drawn = 0.0;
    for &f in fils {
        let fil = &m.filaments[f];
        let nodes = fil.first_node..fil.first_node + fil.n_nodes;
        let mut along = vec![0.0];
        for n in nodes.clone().skip(1) {
            let step = (m.position(&m.reference, n) - m.position(&m.reference, n - 1)).norm();
            along.push(along.last().unwrap() + step);
        }
        let len = along.last().copied().unwrap_or(0.0);
        if len == 0.0 {
            continue;
        }
        // The old tangents (central differences, one-sided at the ends).
        let ids: Vec<usize> = nodes.collect();
        let tangents = |q: &[f64]| -> Vec<Vector3<f64>> {
            let k = ids.len();
            (0..k)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(k - 1));
                    (m.position(q, ids[b]) - m.position(q, ids[a])).normalize()
                })
                .collect()
        };
        let before = tangents(q);
        // The chord length the draw-in keeps, measured before the turn.
        let length_before = keep_length.then(|| {
            ids.windows(2)
                .map(|w| (m.position(q, w[1]) - m.position(q, w[0])).norm())
                .sum::<f64>()
        });
        let mut carried = Vec::with_capacity(ids.len());
        for ((&n, a), t0) in ids.iter().zip(along).zip(&before) {
            let s = a / len;
            let centre = ends[0] + (ends[1] - ends[0]) * s;
            let turn = t * ((s - 0.5) * dphi);
            m.turn_node(q, n, &centre, &turn);
            carried.push(nalgebra::Rotation3::from_scaled_axis(turn) * t0);
        }
        if let Some(length) = length_before {
            drawn += draw_in(m, q, &ids, t, length);
        }
        // Each section then tilted with its centreline (the minimal rotation from its turned
        // tangent to the helix's), so that the shear of the sections is not changed: the
        // sections turned about the yarn's axis alone would stand oblique on the helix, at a
        // shear of sin α across the full section's shear stiffness (190 N per macro-filament
        // on the paper's yarns in the twist's first increment).
        let mut tilts: Vec<Vector3<f64>> = carried
            .iter()
            .zip(&tangents(q))
            .map(|(u, v)| {
                let axis = u.cross(v);
                let sin = axis.norm();
                if sin > 1e-12 {
                    axis / sin * sin.atan2(u.dot(v))
                } else {
                    Vector3::zeros()
                }
            })
            .collect();
        if let [first, .., last] = ids[..] {
            periodic_end_tilts(m, q, [first, last], &mut tilts);
        }
        for (&n, w) in ids.iter().zip(&tilts) {
            if *w != Vector3::zeros() {
                let x = m.position(q, n);
                m.turn_node(q, n, &x, w);
            }
        }
    }
    drawn / fils.len().max(1) as f64
}

/// Draws the nodes `ids` of one filament in along `t` towards the first: the axial offsets
/// aᵢ = (xᵢ − x₀)·t scaled by the k for which the chord length Σ √(k² Δaᵢ² + Δbᵢ²) (Δb the
/// chords' parts across `t`) is `length` (Newton on k from 1; the length is increasing in k).
/// Returns the last node's displacement along `t`; nothing is moved when no k in (0, 1]
/// gives the length (the filament is not longer than `length`, or its chords across `t`
/// alone are).
fn draw_in(m: &Model, q: &mut [f64], ids: &[usize], t: &Vector3<f64>, length: f64) -> f64 {
    let chords: Vec<(f64, f64)> = ids
        .windows(2)
        .map(|w| {
            let d = m.position(q, w[1]) - m.position(q, w[0]);
            let a = d.dot(t);
            (a, (d - t * a).norm())
        })
        .collect();
    let at = |k: f64| -> (f64, f64) {
        chords.iter().fold((-length, 0.0), |(f, df), &(a, b)| {
            let c = (k * k * a * a + b * b).sqrt();
            (f + c, df + if c > 0.0 { k * a * a / c } else { 0.0 })
        })
    };
    if at(1.0).0 <= 0.0 || at(0.0).0 >= 0.0 {
        return 0.0;
    }
    let mut k: f64 = 1.0;
    for _ in 0..30 {
        let (f, df) = at(k);
        if df <= 0.0 {
            return 0.0;
        }
        let next = (k - f / df).clamp(0.5 * k, 1.0);
        let done = (next - k).abs() < 1e-14;
        k = next;
        if done {
            break;
        }
    }
    let x0 = m.position(q, ids[0]);
    let mut last = 0.0;
    for &n in &ids[1..] {
        let x = m.position(q, n);
        let a = (x - x0).dot(t);
        let dx = t * ((k - 1.0) * a);
        let p = m.dof(n, m.layout.position);
        for i in 0..3 {
            q[p + i] += dx[i];
        }
        last = (k - 1.0) * a;
    }
    last
}

/// The end sections' tilts made one tilt: its mean in each end section's own frame, applied
/// to both. The end nodes' tangents are chords (one-sided), and on a helix the first chord
/// leans ahead of its node's azimuth by half an element's turn where the last leans behind, so
/// the two chords' tilts differ, by an amount that grows with the accumulated turn. A holding
/// whose section frames are periodic along the filament (the hierarchical holding's
/// `Periodic(Filament, …, directors)`: the end sections' frames equal in their bodies' frames)
/// saw that difference as a violation at the guess (2.7·10⁻³ r at the first of eight increments
/// of 0.2 turns/mm on the 2 × 2 cell with 7 macro-filaments per yarn; its penalty forces on the
/// end sections' directors grew with λ·Δλ). Sections held otherwise are set by their
/// condition, whatever the guess.
fn periodic_end_tilts(m: &Model, q: &[f64], [first, last]: [usize; 2], tilts: &mut [Vector3<f64>]) {
    let frame = |n: usize| -> Option<Matrix3<f64>> {
        let d1 = m.director(q, n, 0)?;
        let d2 = m.director(q, n, 1)?;
        Some(Matrix3::from_columns(&[d1, d2, d1.cross(&d2)]))
    };
    let (Some(fs), Some(fe)) = (frame(first), frame(last)) else {
        return;
    };
    let (Some(is), Some(ie)) = (fs.try_inverse(), fe.try_inverse()) else {
        return;
    };
    let k = tilts.len() - 1;
    let mean = (is * tilts[0] + ie * tilts[k]) * 0.5;
    tilts[0] = fs * mean;
    tilts[k] = fe * mean;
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
    fn predict(&self, cx: &BcContext, from: &LoadState, to: &LoadState, q: &mut [f64]) {
        let m = cx.model;
        let da =
            to.ramp(self.stage.as_deref(), cx.stages) - from.ramp(self.stage.as_deref(), cx.stages);
        if da == 0.0 {
            return;
        }
        let mut yarns: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, f) in m.filaments.iter().enumerate() {
            if let Some(k) = f.yarn {
                yarns.entry(k).or_default().push(i);
            }
        }
        for fils in yarns.values() {
            let ends = |pick: fn(&tela_core::model::Filament) -> usize| {
                fils.iter()
                    .map(|&f| m.position(&m.reference, pick(&m.filaments[f])))
                    .sum::<Vector3<f64>>()
                    / fils.len() as f64
            };
            // The ends turn about the reference barycentres of their sections (`prescribed`).
            let (cs, ce) = (
                ends(|f| f.first_node),
                ends(|f| f.first_node + f.n_nodes - 1),
            );
            let len = (ce - cs).norm();
            if len > 0.0 {
                let dphi = da * std::f64::consts::TAU * self.turns_per_length * len;
                turn_yarn(m, q, fils, &((ce - cs) / len), [cs, ce], dphi, false);
            }
        }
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

    /// The twist's first guess with `keep_length`: every macro-filament of a straight 7-filament
    /// yarn turned by (s − ½) Δφ keeps its chord length (to round-off) by drawing in along the
    /// axis, the outer ones more (a helix of radius ρ is √(1 + (ρφ')²) longer than its axis;
    /// the centre filament, on the axis, not at all); the turn about the axis is untouched (the
    /// draw-in is along it); the returned draw-in is the mean of the last nodes'. Without
    /// `keep_length` the outer filaments come out longer by about that factor.
    #[test]
    fn the_first_guess_draws_the_helices_in_so_that_they_keep_their_length() {
        crate::link();
        let text = "Scenario(title: \"t\", topology: PlainWeave(warp: 1, weft: 1, spacing: 2.0, filaments_per_yarn: 7, filament_radius: 0.1, element_length: 0.05),
            material: StVenantKirchhoff(young: 1000, poisson: 0.3), beam: EnhancedDirectorBeam(), load: Ramp())";
        let m = tela_core::scenario::parse(text, std::path::Path::new("t"))
            .unwrap()
            .build()
            .unwrap();
        let fils: Vec<usize> = (0..m.filaments.len())
            .filter(|&f| m.filaments[f].yarn == Some(0))
            .collect();
        assert_eq!(fils.len(), 7);
        let nodes = |f: usize| {
            let fil = &m.filaments[f];
            fil.first_node..fil.first_node + fil.n_nodes
        };
        let length = |q: &[f64], f: usize| -> f64 {
            let ns: Vec<usize> = nodes(f).collect();
            ns.windows(2)
                .map(|w| (m.position(q, w[1]) - m.position(q, w[0])).norm())
                .sum()
        };
        let mean = |pick: fn(&tela_core::model::Filament) -> usize| {
            fils.iter()
                .map(|&f| m.position(&m.reference, pick(&m.filaments[f])))
                .sum::<Vector3<f64>>()
                / 7.0
        };
        let ends = [
            mean(|f| f.first_node),
            mean(|f| f.first_node + f.n_nodes - 1),
        ];
        let t = (ends[1] - ends[0]).normalize();
        assert!((t - Vector3::x()).norm() < 1e-12, "the warp runs along x");
        let dphi = std::f64::consts::FRAC_PI_2;
        let (mut kept, mut free) = (m.reference.clone(), m.reference.clone());
        let drawn = turn_yarn(&m, &mut kept, &fils, &t, ends, dphi, true);
        assert_eq!(turn_yarn(&m, &mut free, &fils, &t, ends, dphi, false), 0.0);
        let mut last_moves = 0.0;
        for &f in &fils {
            let (l0, l) = (length(&m.reference, f), length(&kept, f));
            assert!(
                (l / l0 - 1.0).abs() < 1e-12,
                "filament {f}: {l} against {l0}"
            );
            let n1 = nodes(f).last().unwrap();
            let (x0, x) = (m.position(&m.reference, n1), m.position(&kept, n1));
            let rho = ((x0 - ends[0]) - t * (x0 - ends[0]).dot(&t)).norm();
            let moved = (x - x0).dot(&t);
            last_moves += moved;
            // The helix's stretch over its axis, √(1 + (ρφ')²), with φ' = Δφ / L.
            let stretch = (1.0 + (rho * dphi / l0).powi(2)).sqrt();
            if rho < 1e-9 {
                assert!(moved.abs() < 1e-12, "the centre filament moved {moved}");
                continue;
            }
            assert!(moved < 0.0, "filament {f} not drawn in");
            assert!(
                (length(&free, f) / l0 / stretch - 1.0).abs() < 1e-3,
                "without the draw-in, filament {f} is {} × longer, the helix {stretch}",
                length(&free, f) / l0
            );
            // The turn about the axis is the same with and without the draw-in.
            for n in nodes(f) {
                let (a, b) = (m.position(&kept, n), m.position(&free, n));
                let across = |v: Vector3<f64>| (v - ends[0]) - t * (v - ends[0]).dot(&t);
                assert!((across(a) - across(b)).norm() < 1e-12);
            }
        }
        assert!((drawn - last_moves / 7.0).abs() < 1e-15, "{drawn}");
    }
}

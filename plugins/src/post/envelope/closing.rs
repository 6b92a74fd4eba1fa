//! The closing of a union of discs by a roller of finite radius R, exactly.
//!
//! 1. The boundary of the union of the discs inflated by R (radius rᵢ + R): on each inflated
//!    circle, the arcs no other inflated disc covers (`union_boundary`), chained into loops;
//!    the counter-clockwise loops (positive area) not inside another are the outer boundaries
//!    ∂F of its components (holes are filled: the roller stays outside).
//! 2. Offset inward by R: the arc of circle i from t₀ to t₁ becomes the arc of filament i over
//!    the same angles; at a vertex v between the arcs of i and j the roller, centred at v,
//!    touches both filaments, and its arc from the direction of cᵢ to that of cⱼ, clockwise, is
//!    the bridge.
//! 3. The offset is the closing's boundary where it keeps a distance R from ∂F: filament arcs
//!    always do (every point of ∂F is at least rᵢ + R from cᵢ), roller arcs may not — where two
//!    rollers overlap (a waist narrower than the roller, yet closed to it) they cross, and the
//!    closing splits there. So the offset is cut at its self-intersections, the pieces whose
//!    midpoint comes closer than R to ∂F dropped, and the rest chained into contours.

use super::{chain, dir, loop_area, scale, Disc, EnvelopeError, Piece, P2};
use std::f64::consts::TAU;

/// An arc of an inflated circle on the union's boundary (counter-clockwise).
#[derive(Debug, Clone, Copy)]
struct Arc {
    disc: usize,
    start: f64,
    sweep: f64,
}

pub(super) fn closing(discs: &[Disc], roller: f64) -> Result<Vec<Vec<Piece>>, EnvelopeError> {
    let big: Vec<Disc> = discs
        .iter()
        .map(|d| Disc {
            centre: d.centre,
            radius: d.radius + roller,
        })
        .collect();
    let s = scale(&big);
    let tol = 1e-9 * s;
    let arcs: Vec<Piece> = union_boundary(&big, tol)
        .into_iter()
        .map(|a| Piece::Arc {
            centre: big[a.disc].centre,
            radius: big[a.disc].radius,
            start: a.start,
            sweep: a.sweep,
        })
        .collect();
    let loops = chain(arcs, 1e-7 * s)?;
    let polys: Vec<Vec<P2>> = loops.iter().map(|lp| polygon(lp)).collect();
    let areas: Vec<f64> = loops.iter().map(|lp| loop_area(lp)).collect();
    let outer: Vec<&Vec<Piece>> = (0..loops.len())
        .filter(|&i| {
            areas[i] > 0.0
                && !(0..loops.len())
                    .any(|j| j != i && areas[j] > 0.0 && super::inside(&polys[j], polys[i][0]))
        })
        .map(|i| &loops[i])
        .collect();
    // ∂F, for the distance test, and the raw offset.
    let boundary: Vec<Piece> = outer.iter().flat_map(|lp| lp.iter().copied()).collect();
    let mut raw = Vec::new();
    for lp in &outer {
        for (k, a) in lp.iter().enumerate() {
            let Piece::Arc {
                centre,
                radius,
                start,
                sweep,
            } = *a
            else {
                unreachable!("the union's boundary is made of arcs")
            };
            raw.push(Piece::Arc {
                centre,
                radius: radius - roller,
                start,
                sweep,
            });
            let Piece::Arc { start: next, .. } = lp[(k + 1) % lp.len()] else {
                unreachable!()
            };
            let (ua, ub) = (dir(start + sweep), dir(next));
            let turn = ua.perp(&ub).atan2(ua.dot(&ub));
            if turn < -1e-12 {
                raw.push(Piece::Arc {
                    centre: a.last(),
                    radius: roller,
                    start: (-ua.y).atan2(-ua.x),
                    sweep: turn,
                });
            }
        }
    }
    let kept = trim(&raw, &boundary, roller, tol);
    let loops = chain(kept, 1e-7 * s)?;
    Ok(loops.into_iter().filter(|lp| loop_area(lp) > 0.0).collect())
}

fn polygon(lp: &[Piece]) -> Vec<P2> {
    let c = super::Contour {
        pieces: lp.to_vec(),
        discs: vec![],
    };
    c.polygon(TAU / 360.0)
}

/// The arcs of the circles of `d` that no other disc covers. A disc inside another (or equal
/// to one listed before it) contributes nothing.
fn union_boundary(d: &[Disc], eps: f64) -> Vec<Arc> {
    let mut out = Vec::new();
    for i in 0..d.len() {
        let ri = d[i].radius;
        let mut covered: Vec<(f64, f64)> = Vec::new();
        let mut whole = false;
        for j in (0..d.len()).filter(|&j| j != i) {
            let rj = d[j].radius;
            let v = d[j].centre - d[i].centre;
            let dist = v.norm();
            let (i_in_j, j_in_i) = (dist + ri <= rj + eps, dist + rj <= ri + eps);
            if i_in_j && (!j_in_i || j < i) {
                whole = true;
                break;
            }
            if i_in_j || j_in_i || dist >= ri + rj - eps {
                continue;
            }
            let phi = v.y.atan2(v.x);
            let alpha = ((ri * ri + dist * dist - rj * rj) / (2.0 * ri * dist))
                .clamp(-1.0, 1.0)
                .acos();
            let lo = (phi - alpha).rem_euclid(TAU);
            covered.push((lo, lo + 2.0 * alpha));
        }
        if whole {
            continue;
        }
        if covered.is_empty() {
            out.push(Arc {
                disc: i,
                start: 0.0,
                sweep: TAU,
            });
            continue;
        }
        covered.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::new();
        for c in covered {
            match merged.last_mut() {
                Some(m) if c.0 <= m.1 => m.1 = m.1.max(c.1),
                _ => merged.push(c),
            }
        }
        // What the intervals reaching past 2π cover again from 0.
        let reach = merged.iter().map(|m| m.1).fold(f64::MIN, f64::max);
        let wrap = reach - TAU;
        let mut gaps: Vec<(f64, f64)> = merged
            .windows(2)
            .map(|w| (w[0].1.max(wrap), w[1].0))
            .collect();
        gaps.push((reach, merged[0].0 + TAU));
        let min_sweep = eps / ri;
        for (a, b) in gaps {
            if b - a > min_sweep {
                out.push(Arc {
                    disc: i,
                    start: a,
                    sweep: b - a,
                });
            }
        }
    }
    out
}

/// The distance from `p` to an arc.
fn distance(p: P2, arc: &Piece) -> f64 {
    let Piece::Arc {
        centre,
        radius,
        start,
        sweep,
    } = *arc
    else {
        unreachable!("the union's boundary is made of arcs")
    };
    let v = p - centre;
    if (v.y.atan2(v.x) - start).rem_euclid(TAU) <= sweep {
        (v.norm() - radius).abs()
    } else {
        (p - arc.first()).norm().min((p - arc.last()).norm())
    }
}

/// The parameter (0–1) of a point of the circle of `arc` along it, if within the arc (with a
/// margin `m` in parameter).
fn param(arc: &Piece, p: P2, m: f64) -> Option<f64> {
    let Piece::Arc {
        centre,
        start,
        sweep,
        ..
    } = *arc
    else {
        return None;
    };
    let v = p - centre;
    let t = v.y.atan2(v.x);
    let mut off = if sweep > 0.0 {
        (t - start).rem_euclid(TAU)
    } else {
        (start - t).rem_euclid(TAU)
    };
    if off > TAU - m * sweep.abs() {
        off -= TAU;
    }
    let s = off / sweep.abs();
    (s >= -m && s <= 1.0 + m).then_some(s)
}

/// The points where the circles of two arcs cross.
fn crossings(a: &Piece, b: &Piece) -> Vec<P2> {
    let (
        Piece::Arc {
            centre: c1,
            radius: r1,
            ..
        },
        Piece::Arc {
            centre: c2,
            radius: r2,
            ..
        },
    ) = (*a, *b)
    else {
        return vec![];
    };
    let v = c2 - c1;
    let d = v.norm();
    if d < 1e-14 * (r1 + r2) || d > r1 + r2 || d < (r1 - r2).abs() {
        return vec![];
    }
    let e = v / d;
    let x = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d);
    let h = (r1 * r1 - x * x).max(0.0).sqrt();
    let n = P2::new(-e.y, e.x);
    vec![c1 + e * x + n * h, c1 + e * x - n * h]
}

/// The raw offset cut at its self-intersections, without the parts closer than `roller` to
/// ∂F.
fn trim(raw: &[Piece], boundary: &[Piece], roller: f64, tol: f64) -> Vec<Piece> {
    let mut kept = Vec::new();
    for (i, a) in raw.iter().enumerate() {
        let mut cuts = vec![0.0, 1.0];
        for (j, b) in raw.iter().enumerate() {
            if i == j {
                continue;
            }
            for p in crossings(a, b) {
                if let (Some(s), Some(_)) = (param(a, p, 1e-9), param(b, p, 1e-9)) {
                    if s > 1e-9 && s < 1.0 - 1e-9 {
                        cuts.push(s);
                    }
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        let Piece::Arc {
            centre,
            radius,
            start,
            sweep,
        } = *a
        else {
            unreachable!()
        };
        for w in cuts.windows(2) {
            if (w[1] - w[0]) * sweep.abs() * radius <= tol {
                continue;
            }
            let piece = Piece::Arc {
                centre,
                radius,
                start: start + w[0] * sweep,
                sweep: (w[1] - w[0]) * sweep,
            };
            let mid = piece.point(0.5);
            let clear = boundary
                .iter()
                .map(|b| distance(mid, b))
                .fold(f64::MAX, f64::min);
            if clear >= roller - tol {
                kept.push(piece);
            }
        }
    }
    kept
}

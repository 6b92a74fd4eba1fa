//! The convex hull of discs (the roller of infinite radius), by its support function.
//!
//! With n(θ) = (cos θ, sin θ), the hull's support in direction n(θ) is
//! h(θ) = maxₖ (cₖ·n(θ) + rₖ): over each interval of θ where disc k gives the maximum, the
//! boundary is the arc of disc k over those normal angles; where the maximum passes from k to
//! j at θ*, it is the common tangent segment from cₖ + rₖ n(θ*) to cⱼ + rⱼ n(θ*). Disc j
//! overtakes k where (cⱼ − cₖ)·n(θ) + rⱼ − rₖ = 0 with a positive derivative:
//! θ* = φ − acos((rₖ − rⱼ)/|cⱼ − cₖ|), φ the direction of cⱼ − cₖ. Sweeping θ from 0 to 2π
//! through the earliest of these gives the hull; a disc may give several arcs when the radii
//! differ.

use super::{dir, Disc, Piece};
use std::f64::consts::TAU;

pub(super) fn hull(all: &[Disc]) -> Vec<Piece> {
    // Discs inside another (or equal to one listed before) never give the maximum.
    let eps = 1e-12 * super::scale(all);
    let d: Vec<Disc> = (0..all.len())
        .filter(|&i| {
            !(0..all.len()).any(|j| {
                let dist = (all[j].centre - all[i].centre).norm();
                let i_in_j = dist + all[i].radius <= all[j].radius + eps;
                let j_in_i = dist + all[j].radius <= all[i].radius + eps;
                j != i && i_in_j && (!j_in_i || j < i)
            })
        })
        .map(|i| all[i])
        .collect();
    let arc = |k: usize, from: f64, to: f64| Piece::Arc {
        centre: d[k].centre,
        radius: d[k].radius,
        start: from,
        sweep: to - from,
    };
    if d.len() == 1 {
        return vec![arc(0, 0.0, TAU)];
    }
    let support = |k: usize, t: f64| d[k].centre.dot(&dir(t)) + d[k].radius;
    let slope = |k: usize, t: f64| d[k].centre.dot(&P::new(-t.sin(), t.cos()));
    // The disc giving the maximum just after θ: largest support, then largest slope.
    let leader = |t: f64, among: &mut dyn Iterator<Item = usize>| {
        among
            .max_by(|&a, &b| {
                let (sa, sb) = (support(a, t), support(b, t));
                if (sa - sb).abs() > eps {
                    sa.total_cmp(&sb)
                } else {
                    slope(a, t).total_cmp(&slope(b, t))
                }
            })
            .unwrap()
    };
    let first = leader(0.0, &mut (0..d.len()));
    let (mut k, mut t) = (first, 0.0);
    let mut out = Vec::new();
    for _ in 0..4 * d.len() + 8 {
        // The earliest angle after t where another disc overtakes k.
        let mut next: Option<f64> = None;
        let mut cands = Vec::new();
        for j in (0..d.len()).filter(|&j| j != k) {
            let v = d[j].centre - d[k].centre;
            let rho = v.norm();
            let c = (d[k].radius - d[j].radius) / rho;
            if !(c.abs() < 1.0) {
                continue;
            }
            let phi = v.y.atan2(v.x);
            let mut ts = phi - c.acos();
            while ts <= t + 1e-12 {
                ts += TAU;
            }
            while ts > t + TAU {
                ts -= TAU;
            }
            cands.push((j, ts));
            next = Some(next.map_or(ts, |n: f64| n.min(ts)));
        }
        let ts = match next {
            Some(ts) if ts < TAU => ts,
            _ => {
                out.push(arc(k, t, TAU));
                break;
            }
        };
        let j = leader(
            ts,
            &mut cands
                .iter()
                .filter(|c| c.1 <= ts + 1e-12)
                .map(|c| c.0)
                .chain([k]),
        );
        if j == k {
            // Only touches (a tie that k keeps): go on past it.
            out.push(arc(k, t, ts));
            t = ts;
            continue;
        }
        out.push(arc(k, t, ts));
        let n = dir(ts);
        out.push(Piece::Segment {
            from: d[k].centre + n * d[k].radius,
            to: d[j].centre + n * d[j].radius,
        });
        (k, t) = (j, ts);
    }
    if k != first {
        out.push(Piece::Segment {
            from: d[k].centre + dir(TAU) * d[k].radius,
            to: d[first].centre + dir(0.0) * d[first].radius,
        });
    }
    // Drop the zero-length arcs of discs that only pass the maximum on.
    out.retain(|p| p.length() > eps);
    out
}

type P = super::P2;

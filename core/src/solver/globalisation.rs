//! Globalisation of Newton's method: how a correction Δq is made safe before it is applied —
//! bounded (no section point moves by more than a given length), searched along (on the
//! energy slope, with a cap on the residual's growth) and, when a correction fails, the
//! tangent damped (Marquardt). One strategy ([`super::Globalisation`]) with its state (the
//! damping μ), independent of what the iteration solves.

use super::{Bound, Damping, Globalisation, LineSearch};
use crate::linear::CscMatrix;

/// What the line search makes of a correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Step {
    /// Apply α Δq.
    Scaled(f64),
    /// Not a descent direction: no step; the next iteration solves with a damped tangent.
    Skip,
}

/// The strategy and its state over one increment.
#[derive(Debug, Clone)]
pub(crate) struct Globaliser {
    strategy: Globalisation,
    /// Whether the increment has contact elements (the strategy's `WithContact` parts apply).
    in_contact: bool,
    /// Marquardt damping μ of the tangent; 0: plain Newton.
    damping: f64,
}

impl Globaliser {
    pub fn new(strategy: Globalisation, in_contact: bool) -> Self {
        Globaliser {
            strategy,
            in_contact,
            damping: 0.0,
        }
    }

    /// The current damping μ.
    #[cfg(test)]
    pub fn damping(&self) -> f64 {
        self.damping
    }

    /// The largest admissible move of a section point in one correction [length]: the
    /// bound's limit × `r_min`, when it applies.
    pub fn move_limit(&self, r_min: f64) -> Option<f64> {
        match self.strategy.bound {
            Bound::WithContact(m) if self.in_contact => Some(m * r_min),
            Bound::Always(m) => Some(m * r_min),
            _ => None,
        }
    }

    /// K ← K + μ·diag|K| (each DOF damped relative to its own stiffness), when μ > 0.
    pub fn damp(&self, k: &mut CscMatrix) {
        if self.damping == 0.0 {
            return;
        }
        for j in 0..k.n {
            if let Some(sl) = k.slot(j, j) {
                let v = k.values[sl];
                k.values[sl] = v + self.damping * v.abs();
            }
        }
    }

    /// Scales `dq` so that its largest section move `largest` stays within `limit`; returns
    /// the factor applied (1 when within).
    pub fn bound(limit: Option<f64>, largest: f64, dq: &mut [f64]) -> f64 {
        match limit {
            Some(l) if largest > l => {
                let f = l / largest;
                dq.iter_mut().for_each(|v| *v *= f);
                f
            }
            _ => 1.0,
        }
    }

    /// The step along a correction whose energy slope at α = 0 is `s0` (Δqᵀ g, g the
    /// out-of-balance force; > 0 for a descent direction). `residual`: the current residual
    /// norm, `first`: the increment's first, `floor`: the round-off floor below which the
    /// iterate has converged anyway. `eval(α)` gives (slope, residual norm) at q + αΔq.
    /// Updates the damping for the next iteration.
    pub fn search(
        &mut self,
        s0: f64,
        residual: f64,
        first: f64,
        floor: f64,
        eval: impl FnMut(f64) -> (f64, f64),
    ) -> Step {
        let marquardt = self.strategy.damping == Damping::Marquardt;
        if s0 <= 0.0 && marquardt && residual > floor {
            // For μ large enough K + μ·diag|K| is positive definite and its correction descends.
            self.raise();
            return Step::Skip;
        }
        let alpha = match self.strategy.line_search {
            LineSearch::WithContact { residual_growth } if s0 > 0.0 && self.in_contact => {
                energy_slope(s0, residual, first, residual_growth, eval)
            }
            LineSearch::Always { residual_growth } if s0 > 0.0 => {
                energy_slope(s0, residual, first, residual_growth, eval)
            }
            _ => 1.0,
        };
        if marquardt {
            if alpha < 0.05 {
                self.raise();
            } else if alpha == 1.0 && self.damping > 0.0 {
                self.damping /= 10.0;
                if self.damping < 1e-8 {
                    self.damping = 0.0;
                }
            }
        }
        Step::Scaled(alpha)
    }

    /// μ after a failed correction: 10⁻⁴ from plain Newton, ×10 after.
    fn raise(&mut self) {
        self.damping = if self.damping > 0.0 {
            self.damping * 10.0
        } else {
            1e-4
        };
    }
}

/// The line search on the energy slope s(α): a full step whose residual explodes (above
/// `growth` × max(first, current)) is halved until it does not (at most 8 times); a full step
/// that overshoots the minimum of the energy along Δq (s(1) < −½ s(0)) is cut to the root of s
/// by regula falsi, in at most four evaluations.
fn energy_slope(
    s0: f64,
    residual: f64,
    first: f64,
    growth: Option<f64>,
    mut eval: impl FnMut(f64) -> (f64, f64),
) -> f64 {
    let (s1, g1) = eval(1.0);
    // A full step that blows up the residual counts as an overshoot.
    let s1 = if s1.is_finite() { s1 } else { -s0 };
    // Against the increment's first residual: a cap per iteration would let the residual
    // compound (×3 in each of five iterations is ×240).
    let exploded = |g: f64| growth.is_some_and(|k| !g.is_finite() || g > (k * first).max(residual));
    if exploded(g1) {
        let mut alpha = 1.0;
        for _ in 0..8 {
            alpha *= 0.5;
            if !exploded(eval(alpha).1) {
                break;
            }
        }
        return alpha;
    }
    if s1 >= -0.5 * s0 {
        return 1.0;
    }
    let (mut lo, mut slo, mut hi, mut shi) = (0.0, s0, 1.0, s1);
    let mut alpha = 1.0;
    for _ in 0..4 {
        alpha = lo + (hi - lo) * slo / (slo - shi);
        let (sa, _) = eval(alpha);
        if !sa.is_finite() {
            hi = alpha;
            shi = -s0;
            continue;
        }
        if sa.abs() <= 0.5 * s0 {
            break;
        }
        if sa > 0.0 {
            (lo, slo) = (alpha, sa);
        } else {
            (hi, shi) = (alpha, sa);
        }
    }
    alpha
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strategy(line_search: LineSearch, damping: Damping) -> Globaliser {
        Globaliser::new(
            Globalisation {
                bound: Bound::default(),
                line_search,
                damping,
            },
            true,
        )
    }

    /// A correction three times too long on a quadratic energy: s(α) = s0 (1 − 3α). The
    /// regula falsi lands on the minimum α = 1/3 in one evaluation.
    #[test]
    fn the_line_search_finds_the_minimum_of_a_quadratic_energy() {
        let mut g = strategy(LineSearch::default(), Damping::Off);
        let s0 = 2.0;
        let mut calls = 0;
        let step = g.search(s0, 1.0, 1.0, 0.0, |a| {
            calls += 1;
            (s0 * (1.0 - 3.0 * a), 1.0)
        });
        let Step::Scaled(a) = step else {
            panic!("{step:?}")
        };
        assert!((a - 1.0 / 3.0).abs() < 1e-14, "{a}");
        assert_eq!(calls, 2, "the full step, then the root");
        // A correction that undershoots (s(1) > −½ s0) is taken whole.
        let step = g.search(s0, 1.0, 1.0, 0.0, |a| (s0 * (1.0 - 1.2 * a), 1.0));
        assert_eq!(step, Step::Scaled(1.0));
        // Without a line search the step is whole whatever the slope.
        let mut off = strategy(LineSearch::Off, Damping::Off);
        assert_eq!(
            off.search(s0, 1.0, 1.0, 0.0, |_| unreachable!()),
            Step::Scaled(1.0)
        );
    }

    /// A residual that explodes beyond α = 0.3 (×100 the first): halved until it does not.
    #[test]
    fn an_exploding_residual_is_halved_before_the_slope_is_looked_at() {
        let mut g = strategy(
            LineSearch::Always {
                residual_growth: Some(10.0),
            },
            Damping::Off,
        );
        let r = |a: f64| if a > 0.3 { 100.0 } else { 1.0 };
        let step = g.search(1.0, 1.0, 1.0, 0.0, |a| (1.0 - a, r(a)));
        assert_eq!(step, Step::Scaled(0.25));
        // A non-finite residual counts as exploded.
        let step = g.search(1.0, 1.0, 1.0, 0.0, |a| {
            (1.0, if a > 0.1 { f64::NAN } else { 1.0 })
        });
        assert_eq!(step, Step::Scaled(0.0625));
        // Without the cap the energy slope alone decides (here: the full step descends).
        let mut nocap = strategy(
            LineSearch::Always {
                residual_growth: None,
            },
            Damping::Off,
        );
        assert_eq!(
            nocap.search(1.0, 1.0, 1.0, 0.0, |a| (1.0 - a, r(a))),
            Step::Scaled(1.0)
        );
    }

    /// Marquardt: a non-descent direction skips the step and damps (10⁻⁴, ×10 at each failure,
    /// ÷10 at each full step, back to 0 below 10⁻⁸); the damping adds μ|K_jj| to the diagonal.
    #[test]
    fn marquardt_damping_rises_on_failure_and_falls_on_full_steps() {
        let mut g = strategy(LineSearch::default(), Damping::Marquardt);
        assert_eq!(
            g.search(-1.0, 1.0, 1.0, 0.0, |_| unreachable!()),
            Step::Skip
        );
        assert_eq!(g.damping(), 1e-4);
        assert_eq!(
            g.search(-1.0, 1.0, 1.0, 0.0, |_| unreachable!()),
            Step::Skip
        );
        assert!((g.damping() - 1e-3).abs() < 1e-18);
        // Below the round-off floor a non-descent direction is not damped.
        let before = g.damping();
        assert_eq!(
            g.search(-1.0, 1e-20, 1.0, 1e-10, |_| unreachable!()),
            Step::Scaled(1.0)
        );
        assert!(g.damping() < before);
        // A line search keeping less than 5 % raises it.
        let mut h = strategy(LineSearch::default(), Damping::Marquardt);
        let step = h.search(1.0, 1.0, 1.0, 0.0, |a| (1.0 - 40.0 * a, 1.0));
        assert!(matches!(step, Step::Scaled(a) if a < 0.05), "{step:?}");
        assert_eq!(h.damping(), 1e-4);
        for _ in 0..4 {
            assert_eq!(
                h.search(1.0, 1.0, 1.0, 0.0, |a| (1.0 - a, 1.0)),
                Step::Scaled(1.0)
            );
        }
        assert!((h.damping() - 1e-8).abs() < 1e-20, "{}", h.damping());
        h.search(1.0, 1.0, 1.0, 0.0, |a| (1.0 - a, 1.0));
        assert_eq!(h.damping(), 0.0, "back to plain Newton");
        // The damped diagonal.
        let mut k = CscMatrix {
            n: 2,
            col_ptr: vec![0, 2, 4],
            row_idx: vec![0, 1, 0, 1],
            values: vec![4.0, 1.0, 1.0, -2.0],
        };
        g.damping = 0.5;
        g.damp(&mut k);
        assert_eq!(k.values, vec![6.0, 1.0, 1.0, -1.0]);
    }

    #[test]
    fn the_bound_scales_the_whole_correction() {
        let g = strategy(LineSearch::default(), Damping::Off);
        assert_eq!(g.move_limit(0.1), Some(0.05));
        let mut free = g.clone();
        free.in_contact = false;
        assert_eq!(free.move_limit(0.1), None);
        // Without contact the default line search takes full steps.
        assert_eq!(
            free.search(1.0, 1.0, 1.0, 0.0, |_| unreachable!()),
            Step::Scaled(1.0)
        );
        let mut dq = vec![1.0, -2.0];
        assert_eq!(Globaliser::bound(Some(0.5), 2.0, &mut dq), 0.25);
        assert_eq!(dq, vec![0.25, -0.5]);
        assert_eq!(Globaliser::bound(Some(5.0), 2.0, &mut dq), 1.0);
        assert_eq!(Globaliser::bound(None, 2.0, &mut dq), 1.0);
    }
}

//! Inexact Newton: how accurately each linear solve is asked to solve (the forcing term).
//!
//! Eisenstat & Walker, "Choosing the forcing terms in an inexact Newton method", SIAM J. Sci.
//! Comput. 17 (1996) 16–32, choice 2: η_k = γ (‖r_k‖/‖r_{k−1}‖)^α with γ = 0.9, α = 2, kept
//! from falling faster than γ η_{k−1}^α while that is above 0.1 (a lucky small ratio must not
//! ask for a needlessly accurate solve), bounded by η_max, and never below what the Newton
//! tolerance needs: the linear residual is asked for no more than half the force tolerance.
//! Early iterations, far from the solution, are solved loosely; near it the terms fall with
//! the residual, which keeps Newton's fast local convergence.
//!
//! η_max is 10⁻³, not the customary 0.1–0.9: with contact the energy line search judges each
//! correction, and a loose one misplaces the soft modes (yarns floating on penalty springs)
//! far more than its residual says. On the 8 × 8 one-filament cell's first three separation
//! increments (24 108 free DOFs, CG): η_max 0.1 took 135 Newton iterations, 10⁻² 81, 10⁻³ 64
//! in 8.5 s, 10⁻⁵ 58 in 18 s (Krylov iterations grow faster than Newton iterations fall);
//! the direct solve 57 in 16.7 s.

/// The forcing-term sequence of one increment's Newton iterations.
#[derive(Debug, Clone)]
pub struct Forcing {
    previous: Option<(f64, f64)>,
}

/// γ, α, η_max and the floor of the terms.
const GAMMA: f64 = 0.9;
const ALPHA: f64 = 2.0;
const ETA_MAX: f64 = 1e-3;
const ETA_MIN: f64 = 1e-12;

impl Default for Forcing {
    fn default() -> Self {
        Self::new()
    }
}

impl Forcing {
    pub fn new() -> Self {
        Self { previous: None }
    }

    /// The relative tolerance of the linear solve at residual norm `residual`, the Newton
    /// iteration stopping at `target`.
    pub fn next(&mut self, residual: f64, target: f64) -> f64 {
        let eta = match self.previous {
            None => ETA_MAX,
            Some((r_prev, eta_prev)) => {
                let e = GAMMA * (residual / r_prev).powf(ALPHA);
                let guard = GAMMA * eta_prev.powf(ALPHA);
                if guard > 0.1 {
                    e.max(guard)
                } else {
                    e
                }
            }
        };
        let floor = if residual > 0.0 {
            0.5 * target / residual
        } else {
            ETA_MAX
        };
        let eta = eta.min(ETA_MAX).max(floor.min(ETA_MAX)).max(ETA_MIN);
        self.previous = Some((residual, eta));
        eta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_follow_the_residual_ratio_squared() {
        let mut f = Forcing::new();
        assert_eq!(f.next(1.0, 1e-12), ETA_MAX);
        // Residual ÷ 100: 0.9 · 10⁻⁴ (the safeguard 0.9 η² is far below 0.1).
        let e = f.next(1e-2, 1e-12);
        assert!((e - 0.9e-4).abs() < 1e-18, "{e}");
        // Quadratic phase: ratio 10⁻³ → 0.9 · 10⁻⁶.
        let e = f.next(1e-5, 1e-12);
        assert!((e - 0.9e-6).abs() < 1e-20, "{e}");
    }

    #[test]
    fn a_stagnating_residual_is_solved_loosely_and_never_beyond_the_tolerance() {
        let mut f = Forcing::new();
        f.next(1.0, 1e-12);
        // No progress: the ratio is 1, capped at η_max.
        assert_eq!(f.next(1.0, 1e-12), ETA_MAX);
        // The floor: a solve to 0.9 · (10⁻²)² = 9·10⁻⁵ would take the linear residual to
        // 9·10⁻⁷, far below the Newton target 10⁻⁵; half the target, 5·10⁻⁴, is enough.
        let mut f = Forcing::new();
        f.next(1.0, 1e-5);
        assert_eq!(f.next(1e-2, 1e-5), 0.5 * 1e-5 / 1e-2);
    }
}

//! Gradual reduction of interpenetrations (paper eq. 11), for the separation of initially
//! interpenetrating yarns: g*_N = g_N − min(g_ini + Δg_red, 0), g_ini the gap at the start of
//! the increment. A contact element that starts the increment at g_ini < 0 is then only asked to
//! reduce its penetration by Δg_red in that increment, so increments of displacement stay small
//! enough for Newton; once g_ini + Δg_red ≥ 0 the response is the standard one.

use tela_core::contact::GapReduction;
use tela_core::prelude::*;

/// Gradual gap reduction (eq. 11): each increment removes at most `max_reduction` of the
/// penetration an element had at its start (in proportion for an increment cut back from the
/// stage's nominal size, so that cut-backs make the work of an increment smaller).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct Gradual {
    /// Largest reduction Δg_red of a penetration per increment [length].
    pub max_reduction: f64,
    /// Ratchet: g_ini of the elements of a pair of filaments is never deeper than the
    /// zero-force gap of that pair's last converged increment (its deepest g_ini + Δg_red).
    /// The paper's g_ini is the gap at the start of each increment: a penetration that other
    /// forces deepen between increments is then forgiven at every start, and the macro-filaments
    /// of a binder pulled round a yarn's edge creep through it, increment after increment, under
    /// any persistent force above ε·Δg_red per unit length. With the ratchet a pair's target
    /// only moves towards separation, and a deepening is resisted by the whole of its excess.
    /// Default true (the 2 × 2 cell with 7 macro-filaments per yarn ends its separation with
    /// binders crept through the weft columns without it); false: the paper's g_ini.
    #[serde(default = "yes")]
    pub ratchet: bool,
}

fn yes() -> bool {
    true
}

impl Validate for Gradual {
    fn validate(&self) -> Result<(), ParamError> {
        positive("max_reduction", self.max_reduction)
    }
}
register_plugin!(tela_core::contact::GapReduction, Gradual);

impl GapReduction for Gradual {
    fn adjusted_gap(&self, g: f64, g_initial: f64, share: f64) -> f64 {
        g - (g_initial + self.max_reduction * share).min(0.0)
    }
    fn ratchet(&self) -> bool {
        self.ratchet
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_increment_removes_at_most_the_reduction() {
        let r = Gradual {
            max_reduction: 0.1,
            ratchet: false,
        };
        // Deep start: the law sees no penetration until g < g_ini + Δ = −0.4.
        assert!((r.adjusted_gap(-0.4, -0.5, 1.0) - 0.0).abs() < 1e-15);
        assert!(r.adjusted_gap(-0.45, -0.5, 1.0) < 0.0 && r.adjusted_gap(-0.35, -0.5, 1.0) > 0.0);
        // Shallow start: the standard gap.
        assert_eq!(r.adjusted_gap(-0.03, -0.05, 1.0), -0.03);
        assert_eq!(r.adjusted_gap(0.2, 0.3, 1.0), 0.2);
        // A half increment removes half as much: zero force at g = −0.5 + 0.05.
        assert!(r.adjusted_gap(-0.45, -0.5, 0.5).abs() < 1e-15);
    }
}

//! Penalty contact with a quadratic regularisation near zero gap, and Coulomb friction with an
//! elastic-slip regularisation: a smooth saturation (default) or the return mapping.
//!
//! Normal (g < 0 a penetration, ε the penalty, g₀ the regularisation width; per unit length),
//! C¹ either way:
//! * zone `Penetration` (default): f_N = ε g²/(2g₀) for −g₀ < g < 0, −ε (g + g₀/2) for g ≤ −g₀,
//!   0 for g ≥ 0 — no force and no stiffness at contact (g = 0);
//! * zone `Centred`: with h = g₀/2, f_N = ε (h − g)²/(4h) for −h < g < h, −ε g for g ≤ −h, 0 for
//!   g ≥ h — touching filaments carry ε h/4 and have the stiffness ε/2.
//!
//! Friction, `transition: Sharp`: k_T = μ f_N / δ_el; trial t* = tₙ − k_T Δu_T (Δu_T the
//! tangential slip of the increment); stick if |t*| ≤ μ f_N (t = t*), else slip,
//! t = μ f_N t*/|t*|. The derivatives with respect to the slip and to f_N are exact (the slip
//! tangent is non-symmetric).
//!
//! Friction, `transition: Smooth` (the default): the same trial t*, taken as it is up to
//! x₀ = 0.9 of the bound and bent smoothly onto it beyond: t = μ f_N φ(|t*|/μf_N) t*/|t*|,
//! φ(x) = x for x ≤ x₀ and 1 − (1 − x₀) e^{−(x − x₀)/(1 − x₀)} beyond (C¹, φ' ≤ 1) — so that
//! the law has no status: force and tangent are C¹ in the slip and in f_N, and Newton needs no
//! freezing of statuses.

use tela_core::contact::{ContactLaw, Friction, FrictionState, LawScale};
use tela_core::prelude::*;

/// How the penalty ε [force/length²: line load per unit penetration] is given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Penalty {
    /// ε = the filaments' axial modulus E (penetration ≈ line load / E).
    Auto,
    /// ε = factor × E.
    Relative(f64),
    /// ε in force/length².
    Absolute(f64),
}

impl Penalty {
    pub fn value(&self, scale: &LawScale) -> f64 {
        match *self {
            Penalty::Auto => scale.modulus,
            Penalty::Relative(f) => f * scale.modulus,
            Penalty::Absolute(v) => v,
        }
    }
}

/// Where the quadratic regularisation of the normal law lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Zone {
    /// Inside the penetration, [−g₀, 0]: nothing at contact.
    #[default]
    Penetration,
    /// Centred on contact, [−g₀/2, g₀/2]: touching filaments have stiffness ε/2. A stack of
    /// yarns resting on one another at zero gap is held by its contacts (with `Penetration` it
    /// floats at zero stiffness and Newton's correction of the floating mode is unbounded).
    Centred,
}

fn auto() -> Penalty {
    Penalty::Auto
}
fn d_reg() -> f64 {
    0.01
}
fn d_slip() -> f64 {
    1e-3
}

/// How friction's stick turns into slip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Transition {
    /// Return mapping onto the Coulomb cone: a stick/slip status per element, which the solver
    /// freezes when it keeps switching (`Newton(freeze_friction_after)`).
    Sharp,
    /// The elastic trial bent smoothly onto μ f_N past 0.9 of it: no status, a C¹ force and
    /// tangent (default: the 2 × 2 × 7 interlock cell with friction comes to rest with it and
    /// fails in its stiffening with `Sharp`, docs/PERFORMANCE.md).
    #[default]
    Smooth,
}

/// Penalty contact with a quadratic regularisation near zero gap and Coulomb friction with an
/// elastic-slip regularisation (return mapping, or a smooth saturation).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct PenaltyCoulomb {
    /// Penalty: `Auto` (the filaments' modulus E), `Relative(factor)` × E, or
    /// `Absolute(value)` [force/length²]. The penetration is about line load / ε.
    #[serde(default = "auto")]
    pub penalty: Penalty,
    /// Width g₀ of the quadratic regularisation, × the smaller radius (and × the stage's factor,
    /// 1 but where a load case narrows it: `InitialConfiguration(relaxation_regularisation)`).
    #[serde(default = "d_reg")]
    pub regularisation: f64,
    /// Where the regularisation lies: `Penetration` ([−g₀, 0], default) or `Centred`
    /// ([−g₀/2, g₀/2]: stiffness at contact).
    #[serde(default)]
    pub zone: Zone,
    /// Coulomb friction coefficient μ (0: frictionless).
    #[serde(default)]
    pub friction: f64,
    /// Elastic slip δ_el before sliding, × the smaller radius.
    #[serde(default = "d_slip")]
    pub slip_length: f64,
    /// How stick turns into slip: `Smooth` (saturation, default) or `Sharp` (return mapping).
    #[serde(default)]
    pub transition: Transition,
}

impl Validate for PenaltyCoulomb {
    fn validate(&self) -> Result<(), ParamError> {
        match self.penalty {
            Penalty::Relative(v) | Penalty::Absolute(v) => positive("penalty", v)?,
            Penalty::Auto => {}
        }
        positive("regularisation", self.regularisation)?;
        non_negative("friction", self.friction)?;
        positive("slip_length", self.slip_length)
    }
}
register_plugin!(tela_core::contact::ContactLaw, PenaltyCoulomb);

/// The regularised normal law: (f_N, df_N/dg) per unit length.
pub fn regularised_penalty(g: f64, eps: f64, g0: f64) -> (f64, f64) {
    if g >= 0.0 {
        (0.0, 0.0)
    } else if g > -g0 {
        (eps * g * g / (2.0 * g0), eps * g / g0)
    } else {
        (-eps * (g + 0.5 * g0), -eps)
    }
}

/// The regularisation centred on contact: (f_N, df_N/dg) per unit length, h = g₀/2.
pub fn centred_penalty(g: f64, eps: f64, g0: f64) -> (f64, f64) {
    let h = 0.5 * g0;
    if g >= h {
        (0.0, 0.0)
    } else if g > -h {
        (
            eps * (h - g) * (h - g) / (4.0 * h),
            -eps * (h - g) / (2.0 * h),
        )
    } else {
        (-eps * g, -eps)
    }
}

/// The elastic trial both transitions start from: t* = tₙ − k_T Δu_T, k_T = μ f_N/δ, the
/// bound μ f_N and ∂t*/∂f_N.
struct Trial {
    limit: f64,
    kt: f64,
    t: Vector3<f64>,
    d_fn: Vector3<f64>,
}

impl Trial {
    /// None without friction (μ = 0, or no normal force).
    fn of(
        mu: f64,
        delta: f64,
        slip: Vector3<f64>,
        f_n: f64,
        start: &FrictionState,
    ) -> Option<Self> {
        if mu == 0.0 || f_n <= 0.0 {
            return None;
        }
        let kt = mu * f_n / delta;
        Some(Trial {
            limit: mu * f_n,
            kt,
            t: start.traction - slip * kt,
            d_fn: -slip * (mu / delta),
        })
    }

    /// The trial taken as it is: stick.
    fn stick(&self, violation: f64) -> Friction {
        Friction {
            traction: self.t,
            d_slip: -Matrix3::identity() * self.kt,
            d_normal: self.d_fn,
            state: FrictionState {
                traction: self.t,
                sticking: true,
                frozen: None,
            },
            violation,
        }
    }

    /// The trial mapped to `traction`, with ∂t/∂t* `dt_dtrial` and ∂t/∂f_N at fixed t*
    /// `d_explicit`: slip.
    fn slide(
        &self,
        traction: Vector3<f64>,
        dt_dtrial: Matrix3<f64>,
        d_explicit: Vector3<f64>,
        violation: f64,
    ) -> Friction {
        Friction {
            traction,
            d_slip: dt_dtrial * (-self.kt),
            d_normal: d_explicit + dt_dtrial * self.d_fn,
            state: FrictionState {
                traction,
                sticking: false,
                frozen: None,
            },
            violation,
        }
    }
}

/// Coulomb friction with elastic slip: the return mapping and its exact derivatives.
pub fn coulomb(
    mu: f64,
    delta: f64,
    slip: Vector3<f64>,
    f_n: f64,
    start: &FrictionState,
) -> Friction {
    let Some(trial) = Trial::of(mu, delta, slip, f_n, start) else {
        return Friction::none();
    };
    let (norm, limit) = (trial.t.norm(), trial.limit);
    let stick = start.frozen.unwrap_or(norm <= limit);
    let violation = if stick {
        (norm - limit).max(0.0)
    } else {
        (limit - norm).max(0.0)
    } / limit;
    if stick || norm == 0.0 {
        return trial.stick(violation);
    }
    let u = trial.t / norm;
    let proj = (Matrix3::identity() - u * u.transpose()) * (limit / norm);
    trial.slide(u * limit, proj, u * mu, violation)
}

/// Where the smooth law leaves the elastic trial: x₀ of the saturation φ.
pub const SMOOTH_KNEE: f64 = 0.9;

/// The saturation φ(x) and φ'(x): x up to the knee x₀, then 1 − (1 − x₀) e^{−(x − x₀)/(1 − x₀)}
/// (C¹ at x₀, φ' ≤ 1, φ → 1).
fn saturation(x: f64) -> (f64, f64) {
    if x <= SMOOTH_KNEE {
        (x, 1.0)
    } else {
        let w = 1.0 - SMOOTH_KNEE;
        let e = (-(x - SMOOTH_KNEE) / w).exp();
        (1.0 - w * e, e)
    }
}

/// Coulomb friction saturating smoothly: the return mapping's elastic trial t* = tₙ − k_T Δu_T,
/// taken as it is up to x₀ = [`SMOOTH_KNEE`] of the bound and bent smoothly onto it beyond,
/// t = μ f_N φ(|t*|/μf_N) t*/|t*|; and its exact derivatives.
pub fn coulomb_smooth(
    mu: f64,
    delta: f64,
    slip: Vector3<f64>,
    f_n: f64,
    start: &FrictionState,
) -> Friction {
    let Some(trial) = Trial::of(mu, delta, slip, f_n, start) else {
        return Friction::none();
    };
    let (m, limit) = (trial.t.norm(), trial.limit);
    let x = m / limit;
    if x <= SMOOTH_KNEE {
        return trial.stick(0.0);
    }
    let (phi, d_phi) = saturation(x);
    let u = trial.t / m;
    let uu = u * u.transpose();
    // ∂t/∂t* = φ' uuᵀ + (μf_N φ/|t*|)(I − uuᵀ); ∂t/∂(μf_N) at fixed t* = (φ − xφ') u.
    let dt_dtrial = uu * d_phi + (Matrix3::identity() - uu) * (limit * phi / m);
    trial.slide(
        u * (limit * phi),
        dt_dtrial,
        u * (mu * (phi - x * d_phi)),
        0.0,
    )
}

impl ContactLaw for PenaltyCoulomb {
    fn normal_force(&self, g: f64, scale: &LawScale) -> (f64, f64) {
        let (eps, g0) = (
            self.penalty.value(scale),
            self.regularisation * scale.regularisation * scale.radius,
        );
        match self.zone {
            Zone::Penetration => regularised_penalty(g, eps, g0),
            Zone::Centred => centred_penalty(g, eps, g0),
        }
    }
    fn friction(
        &self,
        slip: Vector3<f64>,
        f_n: f64,
        start: &FrictionState,
        scale: &LawScale,
    ) -> Friction {
        let law = match self.transition {
            Transition::Sharp => coulomb,
            Transition::Smooth => coulomb_smooth,
        };
        law(
            self.friction * scale.friction,
            self.slip_length * scale.radius,
            slip,
            f_n,
            start,
        )
    }
    fn symmetric(&self) -> bool {
        self.friction == 0.0
    }
    /// The regularised normal law is C¹ (g₀ > 0); Coulomb friction has a stick/slip status
    /// unless its transition is smooth.
    fn smooth(&self) -> bool {
        self.friction == 0.0 || self.transition == Transition::Smooth
    }
    /// C¹ in the gap for any g₀ > 0, either zone.
    fn normal_smooth(&self) -> bool {
        true
    }
    /// Linear, then quadratic over the regularisation's width, then zero.
    fn pieces(&self, scale: &LawScale) -> Option<Vec<f64>> {
        let g0 = self.regularisation * scale.regularisation * scale.radius;
        Some(match self.zone {
            Zone::Penetration => vec![-g0, 0.0],
            Zone::Centred => vec![-0.5 * g0, 0.5 * g0],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_law_is_c1_and_its_derivative_is_exact() {
        let (eps, g0) = (1000.0, 0.01);
        // Continuity of value and slope at −g₀ and 0.
        let (a, da) = regularised_penalty(-g0 - 1e-12, eps, g0);
        let (b, db) = regularised_penalty(-g0 + 1e-12, eps, g0);
        assert!((a - b).abs() < 1e-6 && (da - db).abs() < 1e-6);
        assert_eq!(regularised_penalty(1e-3, eps, g0), (0.0, 0.0));
        for g in [-0.05, -0.011, -0.009, -0.002] {
            let h = 1e-7;
            let fd = (regularised_penalty(g + h, eps, g0).0
                - regularised_penalty(g - h, eps, g0).0)
                / (2.0 * h);
            assert!(
                (fd - regularised_penalty(g, eps, g0).1).abs() < 1e-5 * eps,
                "g = {g}"
            );
        }
    }

    /// The centred zone: C¹ at ±g₀/2, exact derivative, the plain penalty −εg below the zone,
    /// and at contact the force ε g₀/8 and the stiffness ε/2.
    #[test]
    fn centred_law_is_c1_with_stiffness_at_contact() {
        let (eps, g0) = (1000.0, 0.02);
        let h = g0 / 2.0;
        for at in [-h, h] {
            let (a, da) = centred_penalty(at - 1e-12, eps, g0);
            let (b, db) = centred_penalty(at + 1e-12, eps, g0);
            assert!((a - b).abs() < 1e-6 && (da - db).abs() < 1e-6, "at {at}");
        }
        assert_eq!(centred_penalty(h + 1e-3, eps, g0), (0.0, 0.0));
        assert_eq!(centred_penalty(-0.05, eps, g0), (eps * 0.05, -eps));
        let (f0, k0) = centred_penalty(0.0, eps, g0);
        assert!((f0 - eps * g0 / 8.0).abs() < 1e-12 && (k0 + eps / 2.0).abs() < 1e-12);
        for g in [-0.05, -0.011, -0.009, -0.002, 0.004, 0.0099] {
            let d = 1e-7;
            let fd =
                (centred_penalty(g + d, eps, g0).0 - centred_penalty(g - d, eps, g0).0) / (2.0 * d);
            assert!(
                (fd - centred_penalty(g, eps, g0).1).abs() < 1e-5 * eps,
                "g = {g}"
            );
        }
    }

    /// A stage without friction (`LawScale::friction` 0) has none, whatever the slip; with it
    /// the law slides at μ f_N.
    #[test]
    fn stage_friction_factor_switches_friction() {
        let law = PenaltyCoulomb {
            penalty: Penalty::Relative(2e-2),
            regularisation: 0.5,
            zone: Zone::Penetration,
            friction: 0.3,
            slip_length: 0.1,
            transition: Default::default(),
        };
        let mut scale = LawScale::new(276000.0, 0.1);
        let slip = Vector3::new(0.05, 0.0, 0.0);
        let start = FrictionState::default();
        let on = law.friction(slip, 2.0, &start, &scale);
        assert!(
            (on.traction.norm() - 0.3 * 2.0).abs() < 1e-12,
            "{:?}",
            on.traction
        );
        scale.friction = 0.0;
        let off = law.friction(slip, 2.0, &start, &scale);
        assert_eq!(off.traction, Vector3::zeros());
        assert_eq!(off.d_slip, Matrix3::zeros());
    }

    /// A stage's factor on the regularisation width acts as the law's own width times it: the
    /// same force and stiffness at every gap, for both zones; and in the quadratic zone the
    /// penetration that carries a line load f is √(2 g₀ f/ε), so that ÷25 on g₀ divides it by 5.
    #[test]
    fn stage_regularisation_factor_narrows_the_zone() {
        for zone in [Zone::Penetration, Zone::Centred] {
            let law = |reg: f64| PenaltyCoulomb {
                penalty: Penalty::Relative(2e-2),
                regularisation: reg,
                zone,
                friction: 0.0,
                slip_length: 0.1,
                transition: Default::default(),
            };
            let mut narrowed = LawScale::new(276000.0, 0.1);
            narrowed.regularisation = 0.04;
            let plain = LawScale::new(276000.0, 0.1);
            for g in [-0.06, -0.02, -0.004, -0.001, -1e-4, 0.0005] {
                assert_eq!(
                    law(0.5).normal_force(g, &narrowed),
                    law(0.02).normal_force(g, &plain),
                    "{zone:?} g = {g}"
                );
            }
        }
        let (eps, f) = (2e-2 * 276000.0, 1.0);
        let depth = |g0: f64| {
            let (mut lo, mut hi) = (-g0, 0.0);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if regularised_penalty(mid, eps, g0).0 > f {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            -0.5 * (lo + hi)
        };
        let (wide, narrow) = (depth(0.05), depth(0.002));
        assert!((wide - (2.0 * 0.05 * f / eps).sqrt()).abs() < 1e-12);
        assert!((wide / narrow - 5.0).abs() < 1e-9, "{wide} / {narrow}");
    }

    #[test]
    fn friction_tangents_match_finite_differences_in_stick_and_slip() {
        let start = FrictionState {
            traction: Vector3::new(0.3, -0.1, 0.0),
            sticking: true,
            frozen: None,
        };
        for (slip, f_n) in [
            (Vector3::new(1e-4, 2e-4, 0.0), 10.0),
            (Vector3::new(0.02, -0.01, 0.0), 10.0),
        ] {
            let f = coulomb(0.3, 1e-3, slip, f_n, &start);
            let h = 1e-9;
            for j in 0..3 {
                let mut sp = slip;
                sp[j] += h;
                let mut sm = slip;
                sm[j] -= h;
                let fd = (coulomb(0.3, 1e-3, sp, f_n, &start).traction
                    - coulomb(0.3, 1e-3, sm, f_n, &start).traction)
                    / (2.0 * h);
                assert!(
                    (fd - f.d_slip.column(j)).norm() < 1e-4 * (1.0 + f.d_slip.norm()),
                    "slip {j}: {fd} vs {}",
                    f.d_slip.column(j)
                );
            }
            let hf = 1e-6;
            let fd = (coulomb(0.3, 1e-3, slip, f_n + hf, &start).traction
                - coulomb(0.3, 1e-3, slip, f_n - hf, &start).traction)
                / (2.0 * hf);
            assert!(
                (fd - f.d_normal).norm() < 1e-6 * (1.0 + f.d_normal.norm()),
                "{fd} vs {}",
                f.d_normal
            );
        }
        // Slip is bounded by μ f_N, stick is elastic.
        let far = coulomb(
            0.3,
            1e-3,
            Vector3::new(1.0, 0.0, 0.0),
            10.0,
            &FrictionState::default(),
        );
        assert!((far.traction.norm() - 3.0).abs() < 1e-12 && !far.state.sticking);
    }

    /// The smooth transition: its tangents against central differences in the slip and in f_N
    /// — from rest, inside the cone, past the knee, beyond the bound (f_N dropped below the
    /// start's traction) and in a long slide; with no slip it keeps a start's traction below
    /// the knee whatever f_N; a long slide saturates at μ f_N; at rest its stiffness is the
    /// sharp law's stick stiffness; φ is C¹ at the knee.
    #[test]
    fn smooth_friction_is_c1_keeps_its_traction_and_saturates() {
        let (mu, delta) = (0.3, 1e-3);
        let states = [
            Vector3::zeros(),
            Vector3::new(0.3, -0.1, 0.0),
            Vector3::new(2.9, 0.5, 0.0),
            Vector3::new(-3.5, 0.0, 0.0),
        ];
        for t0 in states {
            let start = FrictionState {
                traction: t0,
                sticking: true,
                frozen: None,
            };
            for slip in [
                Vector3::new(1e-4, 2e-4, 0.0),
                Vector3::new(-3e-4, 1e-4, 0.0),
                Vector3::new(0.02, -0.01, 0.0),
            ] {
                let f_n = 10.0;
                let f = coulomb_smooth(mu, delta, slip, f_n, &start);
                let h = 1e-9;
                for j in 0..3 {
                    let (mut sp, mut sm) = (slip, slip);
                    sp[j] += h;
                    sm[j] -= h;
                    let fd = (coulomb_smooth(mu, delta, sp, f_n, &start).traction
                        - coulomb_smooth(mu, delta, sm, f_n, &start).traction)
                        / (2.0 * h);
                    assert!(
                        (fd - f.d_slip.column(j)).norm() < 1e-5 * (1.0 + f.d_slip.norm()),
                        "t₀ {t0:?} slip {j}: {fd} vs {}",
                        f.d_slip.column(j)
                    );
                }
                let hf = 1e-6;
                let fd = (coulomb_smooth(mu, delta, slip, f_n + hf, &start).traction
                    - coulomb_smooth(mu, delta, slip, f_n - hf, &start).traction)
                    / (2.0 * hf);
                assert!(
                    (fd - f.d_normal).norm() < 1e-6 * (1.0 + f.d_normal.norm()),
                    "t₀ {t0:?}: {fd} vs {}",
                    f.d_normal
                );
                assert!(f.traction.norm() <= mu * f_n * (1.0 + 1e-15));
            }
        }
        // No slip: the start's traction, for any f_N that bounds it.
        let start = FrictionState {
            traction: Vector3::new(0.3, -0.1, 0.0),
            sticking: true,
            frozen: None,
        };
        for f_n in [2.0, 10.0, 50.0] {
            let f = coulomb_smooth(mu, delta, Vector3::zeros(), f_n, &start);
            assert!((f.traction - start.traction).norm() < 1e-12, "f_N {f_n}");
        }
        // A long slide (100 δ): μ f_N against the slip, the start's traction remembered only in
        // a direction off by |ζ tₙ|/(slip/δ) (here 4·10⁻⁴).
        let far = coulomb_smooth(mu, delta, Vector3::new(0.1, 0.0, 0.0), 10.0, &start);
        assert!((far.traction.norm() - 3.0).abs() < 1e-12);
        assert!(
            (far.traction / 3.0 + Vector3::x()).norm() < 5e-4,
            "{}",
            far.traction
        );
        assert!(!far.state.sticking && far.violation == 0.0);
        // At rest, the stick stiffness μ f_N/δ of the sharp law.
        let rest = FrictionState::default();
        let s = Vector3::new(1e-7, 0.0, 0.0);
        let (a, b) = (
            coulomb_smooth(mu, delta, s, 10.0, &rest),
            coulomb(mu, delta, s, 10.0, &rest),
        );
        assert!((a.d_slip - b.d_slip).norm() < 1e-6 * b.d_slip.norm());
        // φ and φ' are continuous at the knee.
        let (lo, hi) = (
            saturation(SMOOTH_KNEE - 1e-12),
            saturation(SMOOTH_KNEE + 1e-12),
        );
        assert!((lo.0 - hi.0).abs() < 1e-9 && (lo.1 - hi.1).abs() < 1e-9);
    }
}

//! A contact law for Tela, built as a shared library and loaded at run time with
//! `tela run --plugin PATH` (see README.md).
//!
//! Normal force per unit length, a power of the penetration (g < 0), C¹ at contact for m > 1:
//! f_N = ε g₀ (−g/g₀)^m for g < 0, 0 for g ≥ 0, with ε = penalty × E and g₀ = width × r.
//! At equilibrium under a line load q the penetration is −g = g₀ (q / (ε g₀))^{1/m}.
//!
//! Friction: a regularised Coulomb rule without memory, t = −μ f_N s / √(|s|² + δ²) for the
//! slip s of the increment (δ = slip_length × r): |t| → μ f_N once |s| ≫ δ.

// --- library tutorial: begin
use tela_core::contact::{ContactLaw, Friction, FrictionState, LawScale};
use tela_core::prelude::*;

fn one() -> f64 {
    1.0
}
fn d_width() -> f64 {
    0.01
}
fn d_exponent() -> f64 {
    1.5
}
fn d_slip() -> f64 {
    1e-3
}

/// Power-law contact, f_N = ε g₀ (−g/g₀)^m in penetration, with a regularised Coulomb
/// friction t = −μ f_N s/√(|s|² + δ²) (no stick state).
#[derive(Debug, Clone, Serialize, Deserialize, Params)]
#[serde(deny_unknown_fields)]
pub struct PowerLaw {
    /// ε, × the filaments' modulus E [force/length²].
    #[serde(default = "one")]
    pub penalty: f64,
    /// g₀, × the smaller radius: the penetration at which f_N = ε g₀.
    #[serde(default = "d_width")]
    pub width: f64,
    /// The exponent m ≥ 1 (1: a linear penalty with a kink at contact).
    #[serde(default = "d_exponent")]
    pub exponent: f64,
    /// Coulomb friction coefficient μ (0: frictionless).
    #[serde(default)]
    pub friction: f64,
    /// δ, × the smaller radius: the slip over which friction reaches μ f_N.
    #[serde(default = "d_slip")]
    pub slip_length: f64,
}

impl Validate for PowerLaw {
    fn validate(&self) -> Result<(), ParamError> {
        positive("penalty", self.penalty)?;
        positive("width", self.width)?;
        if self.exponent < 1.0 {
            return Err(ParamError::new(
                "exponent",
                format!("must be at least 1, got {}", self.exponent),
            ));
        }
        non_negative("friction", self.friction)?;
        positive("slip_length", self.slip_length)
    }
}

register_plugin!(tela_core::contact::ContactLaw, PowerLaw);

impl ContactLaw for PowerLaw {
    fn normal_force(&self, g: f64, scale: &LawScale) -> (f64, f64) {
        let (eps, g0) = (self.penalty * scale.modulus, self.width * scale.radius);
        if g >= 0.0 {
            return (0.0, 0.0);
        }
        let x = -g / g0;
        let m = self.exponent;
        (eps * g0 * x.powf(m), -eps * m * x.powf(m - 1.0))
    }

    fn friction(&self, s: Vector3<f64>, f_n: f64, _: &FrictionState, scale: &LawScale) -> Friction {
        let (mu, delta) = (
            self.friction * scale.friction,
            self.slip_length * scale.radius,
        );
        if mu == 0.0 || f_n <= 0.0 {
            return Friction::none();
        }
        let rho = (s.norm_squared() + delta * delta).sqrt();
        let t = -s * (mu * f_n / rho);
        let mut f = Friction::none();
        f.traction = t;
        f.d_slip = (Matrix3::identity() / rho - s * s.transpose() / rho.powi(3)) * (-mu * f_n);
        f.d_normal = -s * (mu / rho);
        f.state.traction = t;
        f
    }

    fn symmetric(&self) -> bool {
        self.friction == 0.0
    }

    fn smooth(&self) -> bool {
        self.exponent > 1.0
    }
}

// The library's two symbols: its stamp and the registration of its plugins.
tela_core::export_plugins! {
    tela_core::contact::ContactLaw: PowerLaw,
}
// --- library tutorial: end

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> PowerLaw {
        PowerLaw {
            penalty: 1.0,
            width: 0.01,
            exponent: 2.5,
            friction: 0.3,
            slip_length: 1e-3,
        }
    }
    const SCALE: LawScale = LawScale {
        modulus: 1e3,
        radius: 0.1,
        regularisation: 1.0,
        friction: 1.0,
    };

    /// df_N/dg against central differences, and the force at g = −g₀ is ε g₀.
    #[test]
    fn normal_derivative_matches_differences() {
        let l = law();
        let g0 = 0.01 * 0.1;
        assert!((l.normal_force(-g0, &SCALE).0 / (1e3 * g0) - 1.0).abs() < 1e-12);
        for g in [-3e-3, -1e-3, -2e-4] {
            let h = 1e-8;
            let fd =
                (l.normal_force(g + h, &SCALE).0 - l.normal_force(g - h, &SCALE).0) / (2.0 * h);
            let (_, d) = l.normal_force(g, &SCALE);
            assert!((d - fd).abs() < 1e-6 * d.abs(), "{g}: {d} vs {fd}");
        }
        assert_eq!(l.normal_force(1e-4, &SCALE), (0.0, 0.0));
    }

    /// ∂t/∂s and ∂t/∂f_N against central differences; |t| → μ f_N for a long slip.
    #[test]
    fn friction_derivatives_match_differences() {
        let l = law();
        let st = FrictionState::default();
        let (s, f_n, h) = (Vector3::new(3e-5, -1e-4, 0.0), 2.0, 1e-9);
        let f = l.friction(s, f_n, &st, &SCALE);
        for j in 0..3 {
            let mut e = Vector3::zeros();
            e[j] = h;
            let fd = (l.friction(s + e, f_n, &st, &SCALE).traction
                - l.friction(s - e, f_n, &st, &SCALE).traction)
                / (2.0 * h);
            assert!(
                (f.d_slip.column(j) - fd).norm() < 1e-6 * f.d_slip.norm(),
                "column {j}"
            );
        }
        let fd = (l.friction(s, f_n + 1e-6, &st, &SCALE).traction
            - l.friction(s, f_n - 1e-6, &st, &SCALE).traction)
            / 2e-6;
        assert!((f.d_normal - fd).norm() < 1e-8);
        let long = l.friction(Vector3::new(1.0, 0.0, 0.0), f_n, &st, &SCALE);
        assert!((long.traction.norm() / (0.3 * f_n) - 1.0).abs() < 1e-6);
    }
}

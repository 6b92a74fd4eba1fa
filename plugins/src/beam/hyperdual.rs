//! Second-order forward automatic differentiation: a value with its gradient and Hessian over
//! `N` variables, for beam models whose energy is easier to write than to differentiate twice
//! (the rod's rotations). Exact to round-off: no step size, so the tangent is the exact second
//! derivative of the energy and symmetric by construction.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic a strain or energy expression needs, for `f64` and [`Dual2`].
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Mul<f64, Output = Self>
{
    fn cst(v: f64) -> Self;
    fn val(&self) -> f64;
    fn sqrt(self) -> Self;
    fn atan(self) -> Self;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
}

impl Scalar for f64 {
    fn cst(v: f64) -> Self {
        v
    }
    fn val(&self) -> f64 {
        *self
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn atan(self) -> Self {
        f64::atan(self)
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
}

/// v, ∂v/∂uᵢ, ∂²v/∂uᵢ∂uⱼ.
#[derive(Debug, Clone, Copy)]
pub struct Dual2<const N: usize> {
    pub v: f64,
    pub g: [f64; N],
    pub h: [[f64; N]; N],
}

impl<const N: usize> Dual2<N> {
    /// The variable uᵢ = v.
    pub fn var(i: usize, v: f64) -> Self {
        let mut d = Self::cst(v);
        d.g[i] = 1.0;
        d
    }
    /// f(self) from f, f′, f″ at the value (chain rule).
    fn chain(self, f: f64, d1: f64, d2: f64) -> Self {
        let mut out = Self::cst(f);
        for i in 0..N {
            out.g[i] = d1 * self.g[i];
            let a = d2 * self.g[i];
            for j in i..N {
                let v = d1 * self.h[i][j] + a * self.g[j];
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
}

impl<const N: usize> Add for Dual2<N> {
    type Output = Self;
    fn add(mut self, b: Self) -> Self {
        self.v += b.v;
        for i in 0..N {
            self.g[i] += b.g[i];
            for j in 0..N {
                self.h[i][j] += b.h[i][j];
            }
        }
        self
    }
}
impl<const N: usize> Sub for Dual2<N> {
    type Output = Self;
    fn sub(self, b: Self) -> Self {
        self + (-b)
    }
}
impl<const N: usize> Neg for Dual2<N> {
    type Output = Self;
    fn neg(self) -> Self {
        self * -1.0
    }
}
impl<const N: usize> Mul for Dual2<N> {
    type Output = Self;
    fn mul(self, b: Self) -> Self {
        // The Hessians are symmetric: compute the upper triangle, mirror it.
        let mut out = Self::cst(self.v * b.v);
        for i in 0..N {
            out.g[i] = self.v * b.g[i] + b.v * self.g[i];
            for j in i..N {
                let v = self.v * b.h[i][j]
                    + b.v * self.h[i][j]
                    + self.g[i] * b.g[j]
                    + b.g[i] * self.g[j];
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
}
impl<const N: usize> Div for Dual2<N> {
    type Output = Self;
    fn div(self, b: Self) -> Self {
        let r = 1.0 / b.v;
        self * b.chain(r, -r * r, 2.0 * r * r * r)
    }
}
impl<const N: usize> Add<f64> for Dual2<N> {
    type Output = Self;
    fn add(mut self, b: f64) -> Self {
        self.v += b;
        self
    }
}
impl<const N: usize> Mul<f64> for Dual2<N> {
    type Output = Self;
    fn mul(mut self, b: f64) -> Self {
        self.v *= b;
        for i in 0..N {
            self.g[i] *= b;
            for j in 0..N {
                self.h[i][j] *= b;
            }
        }
        self
    }
}

impl<const N: usize> Scalar for Dual2<N> {
    fn cst(v: f64) -> Self {
        Self {
            v,
            g: [0.0; N],
            h: [[0.0; N]; N],
        }
    }
    fn val(&self) -> f64 {
        self.v
    }
    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        self.chain(s, 0.5 / s, -0.25 / (s * self.v))
    }
    fn atan(self) -> Self {
        let d = 1.0 / (1.0 + self.v * self.v);
        self.chain(self.v.atan(), d, -2.0 * self.v * d * d)
    }
    fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(s, c, -s)
    }
    fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(c, -s, -c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gradient and Hessian of f(x, y) = atan(x y) / sqrt(x² + y) + sin(x) cos(y) against the
    /// hand-derived ones, by central differences of the f64 version.
    #[test]
    fn derivatives_match_finite_differences() {
        fn f<S: Scalar>(x: S, y: S) -> S {
            (x * y).atan() / (x * x + y).sqrt() + x.sin() * y.cos()
        }
        let (x0, y0) = (0.7, 1.3);
        let d = f(Dual2::<2>::var(0, x0), Dual2::<2>::var(1, y0));
        let h = 1e-4;
        let fx = |x: f64, y: f64| f(x, y);
        let gx = (fx(x0 + h, y0) - fx(x0 - h, y0)) / (2.0 * h);
        let gy = (fx(x0, y0 + h) - fx(x0, y0 - h)) / (2.0 * h);
        let hxy = (fx(x0 + h, y0 + h) - fx(x0 + h, y0 - h) - fx(x0 - h, y0 + h)
            + fx(x0 - h, y0 - h))
            / (4.0 * h * h);
        let hxx = (fx(x0 + h, y0) - 2.0 * fx(x0, y0) + fx(x0 - h, y0)) / (h * h);
        assert!((d.v - fx(x0, y0)).abs() < 1e-15);
        assert!((d.g[0] - gx).abs() < 1e-7 && (d.g[1] - gy).abs() < 1e-7);
        assert!((d.h[0][1] - hxy).abs() < 1e-5 && (d.h[1][0] - hxy).abs() < 1e-5);
        assert!((d.h[0][0] - hxx).abs() < 1e-5);
    }
}

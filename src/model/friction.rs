//! The nonlinear element f(v) and its slope ∂f/∂v, one per system.
//!
//! For the friction systems v = δ1' (or δ' for Den Hartog) and f is a friction law; for the
//! linear variant f is the viscous coupling 2ζ1·v of eq. (5); for Duffing f = γ·x³ of the
//! displacement. All evaluate at one sample, so the CPU twin and the WGSL kernel share one form.

use crate::params::{FrictionKind, Params, System};

/// The nonlinearity of one point, with its numbers resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// f = tanh(σv), ∂f/∂v = σ(1 − tanh²(σv)), eq. (31a,b).
    Tanh { sigma: f64 },
    /// f = [μk + (1 − μk)e^(−α|v|)]·tanh(σv), eq. (40a); slope eq. (40b).
    Decaying { sigma: f64, mu_k: f64, alpha: f64 },
    /// f = 2ζ1·v, eq. (5).
    Viscous { zeta1: f64 },
    /// f = γ·x³ (Duffing).
    Cubic { gamma: f64 },
}

impl Law {
    pub fn of(p: &Params) -> Law {
        match p.system {
            System::Linear => Law::Viscous { zeta1: p.zeta1 },
            System::Duffing => Law::Cubic { gamma: p.gamma },
            _ => match p.friction {
                FrictionKind::Tanh => Law::Tanh { sigma: p.sigma },
                FrictionKind::Decaying => Law::Decaying {
                    sigma: p.sigma,
                    mu_k: p.mu_k,
                    alpha: p.alpha,
                },
            },
        }
    }

    /// f(v).
    #[inline]
    pub fn force(&self, v: f64) -> f64 {
        self.eval(v).0
    }

    /// (f(v), ∂f/∂v).
    #[inline]
    pub fn eval(&self, v: f64) -> (f64, f64) {
        match *self {
            Law::Tanh { sigma } => {
                let t = tanh_fast(sigma * v);
                (t, sigma * (1.0 - t * t))
            }
            Law::Decaying { sigma, mu_k, alpha } => {
                let t = tanh_fast(sigma * v);
                let e = (-alpha * v.abs()).exp();
                let m = mu_k + (1.0 - mu_k) * e;
                let sgn = if v > 0.0 {
                    1.0
                } else if v < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                (
                    m * t,
                    sigma * m * (1.0 - t * t) - alpha * (1.0 - mu_k) * e * sgn * t,
                )
            }
            Law::Viscous { zeta1 } => (2.0 * zeta1 * v, 2.0 * zeta1),
            Law::Cubic { gamma } => (gamma * v * v * v, 3.0 * gamma * v * v),
        }
    }

    /// The velocity below which a sample counts as stuck in `stick_fraction`.
    ///
    /// For the regularised laws: |v| < atanh(0.99)/σ, i.e. the smoothed law is below 99 % of
    /// its saturation, the regularised analogue of |T_f| < T_sf. For the viscous and cubic
    /// laws there is no stick; a tiny absolute threshold (1e-6) counts only true rests.
    pub fn stick_threshold(&self) -> f64 {
        match *self {
            Law::Tanh { sigma } | Law::Decaying { sigma, .. } => 0.99f64.atanh() / sigma,
            Law::Viscous { .. } | Law::Cubic { .. } => 1e-6,
        }
    }
}

/// tanh(x) = 1 − 2/(e^{2x} + 1), exact to a few ulps and cheaper than libm's tanh;
/// saturates cleanly for |x| > 20 where tanh is 1 to double precision.
#[inline]
pub fn tanh_fast(x: f64) -> f64 {
    if x > 20.0 {
        1.0
    } else if x < -20.0 {
        -1.0
    } else if x.abs() < 1e-3 {
        // Near zero the subtraction would lose digits: use the series to O(x^7).
        let x2 = x * x;
        x * (1.0 - x2 / 3.0 * (1.0 - 0.4 * x2 * (1.0 - 17.0 / 42.0 * x2)))
    } else {
        let e = (2.0 * x).exp();
        1.0 - 2.0 / (e + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_fast_matches_std() {
        for i in -4000..=4000 {
            let x = i as f64 * 0.01 + 0.000_37;
            let d = (tanh_fast(x) - x.tanh()).abs();
            assert!(d < 4e-16 * (1.0 + x.tanh().abs()), "x = {x}: {d}");
        }
    }

    #[test]
    fn slopes_match_finite_differences() {
        let laws = [
            Law::Tanh { sigma: 50.0 },
            Law::Decaying {
                sigma: 50.0,
                mu_k: 0.9,
                alpha: 2.0,
            },
            Law::Viscous { zeta1: 0.4 },
            Law::Cubic { gamma: 0.1 },
        ];
        for law in laws {
            for i in 1..200 {
                let v = -1.0 + i as f64 * 0.0101;
                let h = 1e-6;
                let fd = (law.force(v + h) - law.force(v - h)) / (2.0 * h);
                let (_, df) = law.eval(v);
                // Central differences have O(h² f''') error; relative 1e-6 is ample at h = 1e-6.
                assert!(
                    (fd - df).abs() <= 1e-6 * (1.0 + df.abs()),
                    "{law:?} at v = {v}: {fd} vs {df}"
                );
            }
        }
    }
}

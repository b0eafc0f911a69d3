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
    Tanh {
        /// σ, the conditioning factor of eq. (31).
        sigma: f64,
    },
    /// f = [μk + (1 − μk)e^(−α|v|)]·tanh(σv), eq. (40a); slope eq. (40b).
    Decaying {
        /// σ, the conditioning factor of eq. (40).
        sigma: f64,
        /// μk, the kinetic friction coefficient normalised by μs = 1, eq. (38)-(40).
        mu_k: f64,
        /// α, the decay rate of eq. (38)-(40).
        alpha: f64,
    },
    /// f = 2ζ1·v, eq. (5).
    Viscous {
        /// ζ1, the viscous damping ratio of the linear variant, eq. (5).
        zeta1: f64,
    },
    /// f = γ·x³ (Duffing).
    Cubic {
        /// γ, the cubic stiffness of the Duffing oscillator.
        gamma: f64,
    },
    /// Exact (set-valued) Coulomb friction, |f| ≤ 1 in stick and f = μ(|v|)·sign(v) in slip
    /// with μ(u) = μk + (1 − μk)e^(−αu) (μk = 1: Coulomb's constant law), solved by the
    /// dynamic Lagrangian of [`crate::hbm::dlft`]. Its argument is not the slip v but the
    /// Lagrangian predictor λ = f + ε·v, and `eval` is the projection F(λ) onto the law and
    /// its slope: F(λ) = λ, F' = 1 where |λ| ≤ 1 (stick); in slip F(λ) = sign(λ)·μ(u) with u ≥ 0
    /// the root of μ(u) + ε·u = |λ|, F' = μ'(u)/(μ'(u) + ε).
    Coulomb {
        /// μk, the kinetic coefficient normalised by μs = 1 (1 for Coulomb's constant law).
        mu_k: f64,
        /// α, the decay rate of μ(u) (0 for Coulomb's constant law).
        alpha: f64,
        /// ε, the penalty of the dynamic Lagrangian (friction per unit slip velocity), chosen
        /// per point by [`crate::hbm::dlft::penalty`]; it does not change a converged solution.
        epsilon: f64,
    },
}

impl Law {
    /// The law of `p`'s system: viscous for the linear variant, cubic for Duffing, otherwise
    /// `p`'s friction law with its σ (and μk, α).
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
                FrictionKind::Coulomb => Law::coulomb(1.0, 0.0),
                FrictionKind::CoulombDecaying => Law::coulomb(p.mu_k, p.alpha),
            },
        }
    }

    /// The exact Coulomb law with μk and α, its penalty ε not yet chosen (NaN): the operators
    /// of a point set it ([`crate::hbm::dlft`]), from that point's stuck dynamic stiffness.
    pub fn coulomb(mu_k: f64, alpha: f64) -> Law {
        Law::Coulomb {
            mu_k,
            alpha,
            epsilon: f64::NAN,
        }
    }

    /// True for the exact (set-valued) laws, whose argument is the dynamic Lagrangian's
    /// predictor λ rather than the slip velocity.
    pub fn is_exact(&self) -> bool {
        matches!(self, Law::Coulomb { .. })
    }

    /// The kinetic friction μ(u) = μk + (1 − μk)e^(−αu) of a slip speed u ≥ 0 and its slope, for
    /// the exact laws (1, 0 for the others' saturation).
    #[inline]
    pub fn kinetic(&self, u: f64) -> (f64, f64) {
        match *self {
            Law::Coulomb { mu_k, alpha, .. } | Law::Decaying { mu_k, alpha, .. } => {
                if mu_k == 1.0 || alpha == 0.0 {
                    (1.0, 0.0)
                } else {
                    let e = exp_fast(-alpha * u);
                    (mu_k + (1.0 - mu_k) * e, -alpha * (1.0 - mu_k) * e)
                }
            }
            _ => (1.0, 0.0),
        }
    }

    /// The law of a driveline clutch (unit saturation: its torque is T_sf·f).
    pub fn of_clutch(c: &crate::params::network::ClutchLaw) -> Law {
        match c.kind {
            FrictionKind::Tanh => Law::Tanh { sigma: c.sigma },
            FrictionKind::Decaying => Law::Decaying {
                sigma: c.sigma,
                mu_k: c.mu_k,
                alpha: c.alpha,
            },
            FrictionKind::Coulomb => Law::coulomb(1.0, 0.0),
            FrictionKind::CoulombDecaying => Law::coulomb(c.mu_k, c.alpha),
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
                let e = exp_fast(-alpha * v.abs());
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
            Law::Coulomb { epsilon, .. } => {
                // v is λ here: stick inside the bound, the projection onto the law outside.
                let a = v.abs();
                if a <= 1.0 {
                    return (v, 1.0);
                }
                let (mu, dmu) = self.slip_root(a, epsilon);
                (mu.copysign(v), dmu / (dmu + epsilon))
            }
        }
    }

    /// For the exact laws in slip (|λ| > 1): μ(u) and μ'(u) at the root u ≥ 0 of
    /// μ(u) + ε·u = |λ|. g(u) = μ(u) + εu is convex and increasing where ε > max|μ'| =
    /// α(1 − μk) (the penalty guarantees it), and g(u0) ≥ |λ| at u0 = (|λ| − μk)/ε, so Newton
    /// from u0 decreases monotonically onto the root; a dozen steps reach round-off.
    #[inline]
    fn slip_root(&self, lambda_abs: f64, epsilon: f64) -> (f64, f64) {
        let (mu_k, alpha) = match *self {
            Law::Coulomb { mu_k, alpha, .. } => (mu_k, alpha),
            _ => (1.0, 0.0),
        };
        if mu_k == 1.0 || alpha == 0.0 {
            return (1.0, 0.0);
        }
        let mut u = ((lambda_abs - mu_k) / epsilon).max(0.0);
        for _ in 0..COULOMB_ROOT_STEPS {
            let (mu, dmu) = self.kinetic(u);
            let g = mu + epsilon * u - lambda_abs;
            let step = g / (dmu + epsilon);
            u = (u - step).max(0.0);
            if step.abs() <= 1e-15 * (1.0 + u) {
                break;
            }
        }
        self.kinetic(u)
    }

    /// The velocity below which a sample counts as stuck in `stick_fraction`.
    ///
    /// For the regularised laws: |v| < atanh(0.99)/σ, i.e. the smoothed law is below 99 % of
    /// its saturation, the regularised analogue of |T_f| < T_sf. For the viscous and cubic
    /// laws there is no stick; a tiny absolute threshold (1e-6) counts only true rests.
    pub fn stick_threshold(&self) -> f64 {
        match *self {
            Law::Tanh { sigma } | Law::Decaying { sigma, .. } => 0.99f64.atanh() / sigma,
            // The exact laws classify stick by |λ| ≤ 1, not by a velocity threshold; a
            // velocity count then counts only true rests.
            Law::Viscous { .. } | Law::Cubic { .. } | Law::Coulomb { .. } => 1e-6,
        }
    }
}

/// The most Newton steps of the slip root of the exact decaying law (it converges
/// monotonically and quadratically; 12 is far more than f64 needs from its start).
pub const COULOMB_ROOT_STEPS: usize = 12;

impl Law {
    /// f and ∂f/∂v at every sample: `f[k], g[k] = eval(v[k])`, the hot loop of the residue.
    ///
    /// The law is resolved once, outside the loop, and the loop body is branch-free
    /// ([`tanh_fast`], [`exp_fast`]), so it vectorises; an AVX2 build of the same code
    /// runs where the CPU has it. Results equal [`Law::eval`] sample by sample.
    pub fn eval_slice(&self, v: &[f64], f: &mut [f64], g: &mut [f64]) {
        assert!(f.len() >= v.len() && g.len() >= v.len());
        #[cfg(target_arch = "x86_64")]
        {
            if crate::linalg::avx2() {
                // SAFETY: AVX2 is present (checked just above).
                unsafe { eval_slice_avx2(self, v, f, g) };
                return;
            }
        }
        eval_slice_generic(self, v, f, g);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn eval_slice_avx2(law: &Law, v: &[f64], f: &mut [f64], g: &mut [f64]) {
    eval_slice_with::<Fused>(law, v, f, g)
}

fn eval_slice_generic(law: &Law, v: &[f64], f: &mut [f64], g: &mut [f64]) {
    eval_slice_with::<Plain>(law, v, f, g)
}

/// a·b + c, rounded twice ([`Plain`]) or once ([`Fused`], a hardware FMA where the caller is
/// built with it), so that one source serves both builds of the hot loops.
pub trait MulAdd {
    /// a·b + c.
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

/// a·b + c with two roundings (no FMA instruction needed).
pub struct Plain;

impl MulAdd for Plain {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// a·b + c with one rounding; only for code compiled with the `fma` target feature (elsewhere
/// `f64::mul_add` is a library call).
pub struct Fused;

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

#[inline(always)]
fn eval_slice_with<A: MulAdd>(law: &Law, v: &[f64], f: &mut [f64], g: &mut [f64]) {
    let (f, g) = (&mut f[..v.len()], &mut g[..v.len()]);
    match *law {
        Law::Tanh { sigma } => {
            for ((&x, fo), go) in v.iter().zip(f.iter_mut()).zip(g.iter_mut()) {
                let t = tanh_with::<A>(sigma * x);
                *fo = t;
                *go = sigma * A::mul_add(-t, t, 1.0);
            }
        }
        Law::Decaying { sigma, mu_k, alpha } => {
            // The arithmetic of `eval`, with the law's numbers hoisted out of the loop.
            for ((&x, fo), go) in v.iter().zip(f.iter_mut()).zip(g.iter_mut()) {
                let t = tanh_with::<A>(sigma * x);
                let e = exp_fast(-alpha * x.abs());
                let m = mu_k + (1.0 - mu_k) * e;
                let sgn = if x > 0.0 {
                    1.0
                } else if x < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                *fo = m * t;
                *go = sigma * m * (1.0 - t * t) - alpha * (1.0 - mu_k) * e * sgn * t;
            }
        }
        // Coulomb's constant law: the projection onto [−1, 1] and its 0/1 slope, branch-free.
        Law::Coulomb { mu_k, alpha, .. } if mu_k == 1.0 || alpha == 0.0 => {
            for ((&x, fo), go) in v.iter().zip(f.iter_mut()).zip(g.iter_mut()) {
                *fo = x.clamp(-1.0, 1.0);
                *go = f64::from(u8::from(x.abs() <= 1.0));
            }
        }
        Law::Viscous { .. } | Law::Cubic { .. } | Law::Coulomb { .. } => {
            for ((&x, fo), go) in v.iter().zip(f.iter_mut()).zip(g.iter_mut()) {
                (*fo, *go) = law.eval(x);
            }
        }
    }
}

/// e^x for x ≤ 0 (the only use here: e^(−2|x|) and e^(−α|v|)), branch-free so that loops over
/// samples vectorise. Cody–Waite reduction x = k·ln2 + r, |r| ≤ ln2/2, and the Taylor
/// polynomial of degree 13 (truncation < 5e-18 relative); 2^k is put into the exponent bits.
/// Inputs below −700 are clamped (e^−700 ≈ 1e-304, far below anything that matters here).
#[inline(always)]
pub fn exp_fast(x: f64) -> f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // ln 2 split (fdlibm's bits) so that k·LN2_HI is exact for |k| < 2^20.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let x = x.clamp(-700.0, 0.0);
    let y = x * LOG2E + SHIFTER;
    let kf = y - SHIFTER;
    let r = (x - kf * LN2_HI) - kf * LN2_LO;
    // Horner for Σ r^j/j!, j = 0..=13.
    // Plain multiply-adds (no `mul_add`): without FMA hardware `mul_add` is a libm call, and
    // these roundings already stay within an ulp or two.
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // 2^k: k sits in the low bits of y; (k + 1023) << 52 is its biased exponent (k ≥ −1010).
    let scale = f64::from_bits(y.to_bits().wrapping_add(1023) << 52);
    p * scale
}

/// tanh(x), exact to a few ulps (within 4e-16 absolute of libm's) and branch-free, so that
/// loops over samples vectorise.
///
/// With a = min(|x|, 20) and e = e^(−2a) = 2^k·e^r (k = round(−2a/ln 2), |r| ≤ ln2/2), e^r is
/// the [6/6] Padé approximant P(r)/Q(r), Q(r) = P(−r); its error at |r| ≤ ln2/2 is below
/// 2e-19, far under the rounding. Writing P = E + r·O, Q = E − r·O (E, O even polynomials in
/// r) and s = 2^k,
///
///   tanh a = (1 − e)/(1 + e) = (Q − sP)/(Q + sP) = ((1 − s)E − (1 + s)rO) / ((1 + s)E − (1 − s)rO),
///
/// one division per sample, and for k = 0 the numerator is −2rO exactly: no cancellation near
/// zero, so no series branch is needed for small |x|. Saturates to ±1 (tanh 20 = 1 − 8e-18).
#[inline(always)]
pub fn tanh_fast(x: f64) -> f64 {
    tanh_with::<Plain>(x)
}

/// [`tanh_fast`] with the multiply-adds of `A` (the FMA build rounds each once: within the
/// same few ulps of libm, not bitwise equal to [`tanh_fast`]).
#[inline(always)]
pub fn tanh_with<A: MulAdd>(x: f64) -> f64 {
    const M2LOG2E: f64 = -2.0 * std::f64::consts::LOG2_E;
    // ln 2 split (fdlibm's bits) so that k·LN2_HI is exact for |k| < 2^20.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    // The [6/6] Padé coefficients of e^r: c_j = (12 − j)!·6! / (12!·j!·(6 − j)!).
    const C1: f64 = 1.0 / 2.0;
    const C2: f64 = 5.0 / 44.0;
    const C3: f64 = 1.0 / 66.0;
    const C4: f64 = 1.0 / 792.0;
    const C5: f64 = 1.0 / 15_840.0;
    const C6: f64 = 1.0 / 665_280.0;
    let fma = A::mul_add;
    let a = x.abs().min(20.0);
    let y = fma(a, M2LOG2E, SHIFTER);
    let kf = y - SHIFTER;
    let r = fma(-kf, LN2_LO, fma(-kf, LN2_HI, -2.0 * a));
    let r2 = r * r;
    let even = fma(r2, fma(r2, fma(r2, C6, C4), C2), 1.0);
    let odd = r * fma(r2, fma(r2, C5, C3), C1);
    // s = 2^k: k sits in the low bits of y; (k + 1023) << 52 is its biased exponent (k ≥ −58).
    let s = f64::from_bits(y.to_bits().wrapping_add(1023) << 52);
    let num = fma(1.0 - s, even, -(1.0 + s) * odd);
    let den = fma(1.0 + s, even, -(1.0 - s) * odd);
    (num / den).copysign(x)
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
    fn fused_tanh_matches_std() {
        // The FMA form (as the AVX2 build runs it; here `f64::mul_add`, exact everywhere).
        for i in -4000..=4000 {
            let x = i as f64 * 0.01 + 0.000_37;
            let d = (tanh_with::<Fused>(x) - x.tanh()).abs();
            assert!(d < 4e-16 * (1.0 + x.tanh().abs()), "x = {x}: {d}");
        }
    }

    #[test]
    fn tanh_fast_keeps_relative_accuracy_near_zero() {
        // The k = 0 numerator −2rO has no cancellation: a few ulps relative, down to tiny x
        // (five roundings, r, rO, E, the difference and the quotient: within 3 ulps = 5e-16).
        for i in 0..400 {
            let x = 10f64.powf(-12.0 + i as f64 * 0.03) * if i % 2 == 0 { 1.0 } else { -1.0 };
            let (a, b) = (tanh_fast(x), x.tanh());
            assert!((a - b).abs() <= 5e-16 * b.abs(), "x = {x}: {a} vs {b}");
        }
        assert_eq!(tanh_fast(0.0), 0.0);
        assert_eq!(tanh_fast(1e3), 1.0);
        assert_eq!(tanh_fast(-1e3), -1.0);
    }

    #[test]
    fn exp_fast_matches_std() {
        for i in 0..=70_000 {
            let x = -(i as f64) * 0.01 - 0.000_37 * (i % 7) as f64;
            let (a, b) = (exp_fast(x), x.exp());
            // A few ulps: Taylor truncation < 5e-18, Horner and scaling roundings ~2 ulp.
            assert!((a - b).abs() <= 4e-16 * b, "x = {x}: {a} vs {b}");
        }
    }

    #[test]
    fn eval_slice_equals_eval() {
        let v: Vec<f64> = (0..1001).map(|i| (i as f64 - 500.0) * 0.0013).collect();
        // The build that runs without AVX2 has the plain multiply-adds of `Law::eval`: bitwise.
        for law in test_laws() {
            let (mut f, mut g) = (vec![0.0; v.len()], vec![0.0; v.len()]);
            eval_slice_generic(&law, &v, &mut f, &mut g);
            for k in 0..v.len() {
                assert_eq!((f[k], g[k]), law.eval(v[k]), "{law:?} at v = {}", v[k]);
            }
        }
        // The dispatched build (AVX2 + FMA where the CPU has them) to a few ulps.
        for law in test_laws() {
            let (mut f, mut g) = (vec![0.0; v.len()], vec![0.0; v.len()]);
            law.eval_slice(&v, &mut f, &mut g);
            let slope_scale = v.iter().fold(0.0f64, |m, &x| m.max(law.eval(x).1.abs()));
            for k in 0..v.len() {
                // The same formulas; where the CPU has FMA the slice rounds each multiply-add
                // once, so the two agree to a few ulps (4e-16 relative), not bitwise. The slope
                // σ(1 − t²) of a saturated law has t within an ulp of 1 in either form, so
                // its difference is up to 2σ ulps of 1 (here 1e-15 of the largest slope).
                let (fe, ge) = law.eval(v[k]);
                assert!(
                    (f[k] - fe).abs() <= 4e-16 * (1.0 + fe.abs())
                        && (g[k] - ge).abs() <= 4e-16 * (1.0 + ge.abs()) + 1e-15 * slope_scale,
                    "{law:?} at v = {}: ({}, {}) vs ({fe}, {ge})",
                    v[k],
                    f[k],
                    g[k]
                );
            }
        }
    }

    /// One law of each kind, at the paper's σ.
    fn test_laws() -> [Law; 6] {
        [
            Law::Coulomb {
                mu_k: 1.0,
                alpha: 0.0,
                epsilon: 3.0,
            },
            Law::Coulomb {
                mu_k: 0.3,
                alpha: 10.0,
                epsilon: 15.0,
            },
            Law::Tanh { sigma: 50.0 },
            Law::Decaying {
                sigma: 50.0,
                mu_k: 0.9,
                alpha: 2.0,
            },
            Law::Viscous { zeta1: 0.4 },
            Law::Cubic { gamma: 0.1 },
        ]
    }

    #[test]
    fn slopes_match_finite_differences() {
        for law in test_laws() {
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

    /// The exact laws' projection: λ = F(λ) + ε·u·sign(λ) with F = sign(λ)·μ(u) in slip (the
    /// relation the dynamic Lagrangian rests on), F = λ in stick, and the slope against
    /// central differences away from the kink at |λ| = 1.
    #[test]
    fn coulomb_projection_is_consistent_and_its_slope_is_right() {
        for law in &test_laws()[..2] {
            let Law::Coulomb { epsilon, .. } = *law else {
                unreachable!()
            };
            for i in 0..=600 {
                let lambda = -3.0 + i as f64 * 0.01 + 0.000_7;
                let (f, df) = law.eval(lambda);
                if lambda.abs() <= 1.0 {
                    assert_eq!((f, df), (lambda, 1.0));
                    continue;
                }
                let u = (lambda.abs() - f.abs()) / epsilon;
                let (mu, _) = law.kinetic(u);
                // The root is solved to round-off: 1e-14 of |λ| ≤ 3.
                assert!(
                    u >= 0.0 && (f.abs() - mu).abs() <= 1e-14,
                    "{law:?} {lambda}"
                );
                assert_eq!(f.signum(), lambda.signum());
                if (lambda.abs() - 1.0).abs() > 1e-3 {
                    let h = 1e-6;
                    let fd = (law.force(lambda + h) - law.force(lambda - h)) / (2.0 * h);
                    // As above: O(h²) central differences of a smooth branch.
                    assert!((fd - df).abs() <= 1e-6, "{law:?} at {lambda}: {fd} vs {df}");
                }
            }
        }
    }
}

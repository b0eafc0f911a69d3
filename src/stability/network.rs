//! Floquet stability of a network's periodic solution: the verdict and the largest multiplier,
//! at a cost that follows the interfaces, the harmonics and the network's size, not σ.
//!
//! [`network_floquet`] decides in two ways, both independent of the harmonic balance's
//! truncation: where no clutch law falls, by the **energy bound** below (stable, no work);
//! otherwise by the multipliers of the monodromy matrix, `stability::network_monodromy` (an
//! exponential splitting exact in the stiff friction), whose largest |μ| it reports in every
//! case. [`count_unstable_exponents`] is a frequency-domain cross-check of the verdict
//! (the argument principle on the condensed Hill determinant, below); the tests hold the two
//! and the built-in model's monodromy to one another.
//!
//! A perturbation δθ = e^{λt}·Σ_n Θ_n e^{inΩt} of a periodic solution obeys, harmonic by
//! harmonic, Z(s_n)·Θ_n + B·δF_n = 0 with s_n = λ + inΩ, and the clutches respond to their
//! slip perturbation δu = Bᵀδθ' by δF = T_sf·g(t)·δu (g = ∂f/∂v along the orbit). Condensed onto
//! the interfaces exactly as the harmonic balance is (`params::network`), δF_n = −Ẑ(s_n)·δu_n/s_n,
//! so the Floquet exponents λ are the zeros of det T(λ) with
//!
//! ```text
//!     T(λ)[n, m] = Ẑ(λ + inΩ)/(λ + inΩ)·δ_nm + T_sf·ĝ_{n−m},     n, m = −nh..nh,
//! ```
//!
//! ĝ_k the complex Fourier coefficients of each clutch's slope (a Hill matrix of nf·(2nh + 1)
//! rows, nonlinear in λ). T(0) is the Newton Jacobian in complex form. The periodic solution is
//! unstable where some λ has Re λ > 0: we count the zeros of det T in the right part of one
//! strip of exponents, Re λ ∈ (ε, R], Im λ ∈ (c − Ω/2, c + Ω/2] (exponents repeat every iΩ; the
//! central strip is the one the truncation resolves; c = Ω/100 keeps a period-doubling pair
//! off the edges), by the argument principle: the winding of det T along the rectangle's edge,
//! sampled adaptively. No pole of T lies inside: Ẑ(s)/s has its poles at the stuck network's
//! eigenvalues (Re < 0 where it is damped) and at s = 0 (Re λ = 0). The count settles at the
//! case's nh, but where the rightmost exponent lies does not (a bisection of it at nh = 12 was
//! 2-50 % off the monodromy's multiplier): the multiplier comes from the monodromy matrix.
//!
//! **The energy bound.** The perturbation obeys M·δθ'' + (C + B·G(t)·Bᵀ)·δθ' + K·δθ = 0 with
//! M ≻ 0 and C, K ⪰ 0 (springs and dampers) and G = diag(T_sf,j·g_j(t)). Its energy
//! E = ½δθ'ᵀMδθ' + ½δθᵀKδθ changes at dE/dt = −δθ'ᵀ(C + BGBᵀ)δθ' ≤ Σ_j g⁻_j·(b_jᵀδθ')², with
//! g⁻_j the steepest fall T_sf,j·max(−g_j) of clutch j's law. So E(t) ≤ E(0)·e^{2ρt} with ρ the
//! largest eigenvalue of D^½·BᵀM⁻¹B·D^½ (D = diag g⁻), and every exponent has Re λ ≤ ρ (a mode
//! with E ≡ 0 has δθ' ≡ 0, λ = 0). Two consequences:
//! * a network whose laws never fall (tanh, eq. 31; the decaying law, eq. 40, with μk = 1 or
//!   α = 0) has ρ = 0: every periodic solution is stable (|μ| ≤ 1), the verdict of the exact
//!   system, not of a truncation of it;
//! * for a falling law (eq. 40: g ≥ −α(1 − μk)), the contour's right edge is a little beyond ρ
//!   (Gershgorin's bound of it), not at the clutches' steepest positive slope, which keeps the
//!   contour short where σ is large.

use crate::error::Result;
use crate::hbm::aft::Aft;
use crate::model::Law;
use crate::params::{HbmSettings, Params};
use rustfft::num_complex::Complex64;

/// The verdict on one periodic solution of a network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkFloquet {
    /// Floquet multipliers with |μ| > 1 + 1e-6 (0 by the energy bound where no law falls).
    pub unstable: Option<usize>,
    /// max |μ| of the monodromy matrix (neutral rotations of parts tied to ground by dampers or
    /// clutches only are not multipliers of it: `stability::network_monodromy`).
    pub max_multiplier: f64,
    /// How the verdict was reached.
    pub method: VerdictMethod,
}

impl NetworkFloquet {
    /// Stable (no multiplier outside the unit circle), unstable, or unknown.
    pub fn stable(&self) -> Option<bool> {
        self.unstable.map(|k| k == 0)
    }
}

/// [`count_unstable_exponents`]'s answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentCount {
    /// Floquet exponents with Re λ > ε in one strip; `None` where the count did not settle
    /// (the winding was not close to an integer, or the sampling budget ran out).
    pub unstable: Option<usize>,
    /// Evaluations of det T(λ) it took (0 where the energy bound decided).
    pub evaluations: usize,
}

/// How [`network_floquet`] reached its verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerdictMethod {
    /// No law of the network falls (ρ = 0 in the module doc's energy bound): stable.
    EnergyBound,
    /// The multipliers of the monodromy matrix, |μ| ≤ 1 + 1e-6 as the built-in model's.
    Monodromy,
    /// Exact clutches with a falling law: the multipliers of the event-driven period map's
    /// monodromy matrix (`stability::network_coulomb`).
    EventDrivenMonodromy,
}

impl VerdictMethod {
    /// The name written into reports.
    pub fn as_str(self) -> &'static str {
        match self {
            VerdictMethod::EnergyBound => "energy bound",
            VerdictMethod::Monodromy => "monodromy",
            VerdictMethod::EventDrivenMonodromy => "monodromy (event-driven period map)",
        }
    }
}

/// ρ of the module doc's energy bound: every Floquet exponent of a periodic solution of `net`
/// has Re λ ≤ ρ. Gershgorin's bound of the largest eigenvalue of D^½·BᵀM⁻¹B·D^½, with
/// D = diag(g⁻_j) the steepest fall of each clutch's law times its capacity.
pub fn growth_bound(net: &crate::params::network::Network) -> f64 {
    use crate::params::network::Node;
    use crate::params::FrictionKind;
    let fall: Vec<f64> = net
        .clutches
        .iter()
        .map(|c| match c.law.kind {
            // f' = σ·m·(1 − tanh²) − α(1 − μk)·e^{−α|v|}·sgn(v)·tanh(σv) ≥ −α(1 − μk), eq. (40b).
            FrictionKind::Decaying | FrictionKind::CoulombDecaying => {
                c.capacity * c.law.alpha * (1.0 - c.law.mu_k)
            }
            // Coulomb's exact law is monotone like tanh: the same energy argument holds for
            // the difference of two solutions (module doc).
            FrictionKind::Tanh | FrictionKind::Coulomb => 0.0,
        })
        .collect();
    // (BᵀM⁻¹B)_ij = Σ over the inertias both clutches touch of ±1/I.
    let touch = |c: &crate::params::network::Clutch, inertia: usize| -> f64 {
        match (c.ends[0], c.ends[1]) {
            (Node::Inertia(a), _) if a == inertia => 1.0,
            (_, Node::Inertia(b)) if b == inertia => -1.0,
            _ => 0.0,
        }
    };
    let nf = net.clutches.len();
    (0..nf)
        .map(|i| {
            (0..nf)
                .map(|j| {
                    let bmb: f64 = (0..net.inertias.len())
                        .map(|n| {
                            touch(&net.clutches[i], n) * touch(&net.clutches[j], n)
                                / net.inertias[n]
                        })
                        .sum();
                    (fall[i] * fall[j]).sqrt() * bmb.abs()
                })
                .sum::<f64>()
        })
        .fold(0.0, f64::max)
}

impl ExponentCount {
    /// Stable (no exponent to the right of ε), unstable, or unknown.
    pub fn stable(&self) -> Option<bool> {
        self.unstable.map(|k| k == 0)
    }
}

/// det T(λ) as (ln |det|, arg det) of one periodic solution.
struct Hill<'a> {
    net: &'a crate::params::network::Network,
    omega: f64,
    nh: usize,
    nf: usize,
    /// T_sf,j·ĝ^{(j)}_k for k = −2nh..=2nh (index k + 2nh), per clutch.
    g: Vec<Vec<Complex64>>,
    mat: Vec<Complex64>,
    evaluations: usize,
}

impl Hill<'_> {
    fn log_det(&mut self, lambda: Complex64) -> Option<(f64, f64)> {
        self.evaluations += 1;
        let (nh, nf) = (self.nh, self.nf);
        let d = nf * (2 * nh + 1);
        self.mat.clear();
        self.mat.resize(d * d, Complex64::new(0.0, 0.0));
        for a in 0..=2 * nh {
            let n = a as f64 - nh as f64;
            let s = lambda + Complex64::new(0.0, n * self.omega);
            let zh = self.net.impedance(s);
            for i in 0..nf {
                for j in 0..nf {
                    self.mat[(a * nf + i) * d + a * nf + j] += zh[i * nf + j] / s;
                }
                for b in 0..=2 * nh {
                    // ĝ_{n−m} with n − m = a − b.
                    let k = a + 2 * nh - b;
                    self.mat[(a * nf + i) * d + b * nf + i] += self.g[i][k];
                }
            }
        }
        lu_log_det(&mut self.mat, d)
    }
}

/// ln |det A| and arg det A of a dense complex matrix (row-major, destroyed), by LU with
/// partial pivoting; `None` where A is singular or not finite.
fn lu_log_det(a: &mut [Complex64], d: usize) -> Option<(f64, f64)> {
    let (mut log_abs, mut arg) = (0.0, 0.0);
    for k in 0..d {
        let p =
            (k..d).max_by(|&x, &y| a[x * d + k].norm_sqr().total_cmp(&a[y * d + k].norm_sqr()))?;
        if p != k {
            for j in 0..d {
                a.swap(k * d + j, p * d + j);
            }
            arg += std::f64::consts::PI;
        }
        let pivot = a[k * d + k];
        if !(pivot.norm_sqr() > 0.0 && pivot.is_finite()) {
            return None;
        }
        log_abs += pivot.norm().ln();
        arg += pivot.arg();
        let inv = Complex64::new(1.0, 0.0) / pivot;
        for r in k + 1..d {
            let f = a[r * d + k] * inv;
            if f.norm_sqr() == 0.0 {
                continue;
            }
            for j in k + 1..d {
                let v = a[k * d + j];
                a[r * d + j] -= f * v;
            }
        }
    }
    Some((log_abs, arg))
}

/// The angle difference b − a wrapped to (−π, π].
fn wrap(x: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut y = x % t;
    if y > std::f64::consts::PI {
        y -= t;
    } else if y <= -std::f64::consts::PI {
        y += t;
    }
    y
}

/// Samples per edge of the contour before refinement.
const PIECES: usize = 8;

/// The largest number of det evaluations one count may take before it is called unknown.
const BUDGET: usize = 20_000;

/// The winding number of det T along the rectangle [x0, x1] × [y0, y1] (counter-clockwise),
/// sampled so that the argument turns by less than π/4 between samples.
fn winding(h: &mut Hill, x0: f64, x1: f64, y0: f64, y1: f64) -> Option<f64> {
    let corners = [
        Complex64::new(x0, y0),
        Complex64::new(x1, y0),
        Complex64::new(x1, y1),
        Complex64::new(x0, y1),
        Complex64::new(x0, y0),
    ];
    let mut total = 0.0;
    for edge in corners.windows(2) {
        let (a, b) = (edge[0], edge[1]);
        let length = (b - a).norm();
        // A stack of sub-segments (t0, t1, arg0, arg1) along a → b.
        let at = |t: f64| a + (b - a) * t;
        let arg_at = |h: &mut Hill, t: f64| h.log_det(at(t)).map(|x| x.1);
        // At least PIECES samples per edge before the adaptive refinement, so that a turn of
        // the argument cannot hide between two samples that happen to agree.
        let ts: Vec<f64> = (0..=PIECES).map(|k| k as f64 / PIECES as f64).collect();
        let args: Vec<f64> = ts.iter().map(|&t| arg_at(h, t)).collect::<Option<_>>()?;
        let mut stack: Vec<(f64, f64, f64, f64)> = (0..PIECES)
            .rev()
            .map(|k| (ts[k], ts[k + 1], args[k], args[k + 1]))
            .collect();
        while let Some((t0, t1, a0, a1)) = stack.pop() {
            let step = wrap(a1 - a0);
            if step.abs() < std::f64::consts::FRAC_PI_4
                || (t1 - t0) * length < 1e-12 * length.max(1.0)
            {
                if step.abs() >= std::f64::consts::FRAC_PI_2 {
                    // Unresolved even at the finest step: a zero on the path.
                    return None;
                }
                total += step;
                continue;
            }
            if h.evaluations > BUDGET {
                return None;
            }
            let tm = 0.5 * (t0 + t1);
            let am = arg_at(h, tm)?;
            // Later half first onto the stack, so the path is summed in order (not needed
            // for the sum, but it keeps the stack small).
            stack.push((tm, t1, am, a1));
            stack.push((t0, tm, a0, am));
        }
    }
    Some(total / std::f64::consts::TAU)
}

/// The Floquet verdict of the periodic solution `coeffs` (nf slip signals) of `params`'
/// network at Ω, and its largest multiplier (module doc). Errs where `params` is not a
/// driveline.
pub fn network_floquet(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<NetworkFloquet> {
    let net = params.driveline()?;
    if params.has_exact_friction() {
        // Exact clutches: the energy bound holds for a set-valued law that does not fall (a
        // maximal monotone one: two orbits' difference loses energy in every clutch), so the
        // verdict is stable at no cost; its multipliers are not located by default. A falling
        // exact law: the event-driven period map's monodromy (`network_coulomb`).
        if growth_bound(net) == 0.0 {
            return Ok(NetworkFloquet {
                unstable: Some(0),
                max_multiplier: f64::NAN,
                method: VerdictMethod::EnergyBound,
            });
        }
        let m = super::network_coulomb::network_coulomb_floquet(params, omega, settings, coeffs)?;
        return Ok(NetworkFloquet {
            unstable: Some(m.unstable()),
            max_multiplier: m.max_multiplier(),
            method: VerdictMethod::EventDrivenMonodromy,
        });
    }
    if net.n_interfaces() == 0 {
        // A linear network is as stable as its stuck network: damped everywhere it is damped.
        return Ok(NetworkFloquet {
            unstable: Some(0),
            max_multiplier: f64::NAN,
            method: VerdictMethod::EnergyBound,
        });
    }
    let steps = super::network_monodromy::network_steps(net, omega, settings);
    let multipliers =
        super::network_monodromy::network_multipliers(params, omega, settings, coeffs, steps)?;
    let max_multiplier = multipliers.iter().map(|z| z.norm()).fold(0.0, f64::max);
    Ok(if growth_bound(net) == 0.0 {
        NetworkFloquet {
            unstable: Some(0),
            max_multiplier,
            method: VerdictMethod::EnergyBound,
        }
    } else {
        NetworkFloquet {
            unstable: Some(multipliers.iter().filter(|z| z.norm() > 1.0 + 1e-6).count()),
            max_multiplier,
            method: VerdictMethod::Monodromy,
        }
    })
}

/// The number of Floquet exponents with Re λ > 0 of the periodic solution `coeffs` by the
/// argument principle on the condensed Hill determinant (module doc), a frequency-domain
/// cross-check of [`network_floquet`]. Errs where `params` is not a driveline.
pub fn count_unstable_exponents(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<ExponentCount> {
    let net = params.driveline()?;
    let (nh, nf, n) = (settings.harmonics, net.n_interfaces(), settings.samples);
    let dim = 2 * nh + 1;
    let rho = growth_bound(net);
    if nf == 0 || rho == 0.0 {
        // No clutch, or no law that falls: the energy bound.
        return Ok(ExponentCount {
            unstable: Some(0),
            evaluations: 0,
        });
    }
    let aft = Aft::new(n);
    let mut ws = aft.scratch();
    let g: Vec<Vec<Complex64>> = (0..nf)
        .map(|j| {
            let mut v = vec![0.0; n];
            aft.synthesize(&coeffs[j * dim..(j + 1) * dim], &mut v, &mut ws);
            let law = Law::of_clutch(&net.clutches[j].law);
            let cap = net.clutches[j].capacity;
            let slopes: Vec<f64> = v.iter().map(|&x| cap * law.eval(x).1).collect();
            (0..=4 * nh)
                .map(|i| {
                    let k = i as f64 - 2.0 * nh as f64;
                    slopes
                        .iter()
                        .enumerate()
                        .map(|(t, &s)| {
                            Complex64::from_polar(
                                s,
                                -k * std::f64::consts::TAU * t as f64 / n as f64,
                            )
                        })
                        .sum::<Complex64>()
                        / n as f64
                })
                .collect()
        })
        .collect();
    let mut h = Hill {
        net,
        omega,
        nh,
        nf,
        g,
        mat: Vec::new(),
        evaluations: 0,
    };
    // The strip of one set of exponents, nudged off a period-doubling pair's edge; ε is the
    // exponent of |μ| = 1 + 1e-6; no exponent lies right of ρ (the energy bound), so the
    // right edge is there with room, away from any zero on it.
    let (y0, y1) = (-0.5 * omega + 0.01 * omega, 0.5 * omega + 0.01 * omega);
    let eps = 1e-6 * omega / std::f64::consts::TAU;
    let right = 1.25 * rho + 10.0 * eps;
    let count = |h: &mut Hill, x0: f64| -> Option<usize> {
        // The winding along the rectangle's edge, rounded where it is close to an integer.
        let w = winding(h, x0, right, y0, y1)?;
        let k = w.round();
        ((w - k).abs() < 0.2 && k >= 0.0).then_some(k as usize)
    };
    let unstable = count(&mut h, eps);
    Ok(ExponentCount {
        unstable,
        evaluations: h.evaluations,
    })
}

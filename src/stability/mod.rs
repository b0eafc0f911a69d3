//! Stability of periodic solutions: Floquet exponents by Hill's method, cross-checked by the
//! monodromy matrix ([`monodromy`]).
//!
//! Every system is the first-order state z' = F(τ, z) of [`crate::model::state_space`], whose
//! linearisation about a periodic orbit has the form z' = (A0 + g(τ)·A1)·z, where A1 is the
//! coupling B of the one friction element there and g = ∂f/∂v the slope of its law along the
//! orbit (the diagonal of the HB Jacobian's friction block, eq. 32). The state of the torsional
//! systems is (δ1', δ2, δ2'): δ1 grows without bound under a mean torque, only δ1' is periodic,
//! and δ1 itself does not enter eq. (4), so they have exactly 3 exponents, none of them
//! trivially zero; the one-mass systems have 2, in (δ, δ') and (x, x').
//!
//! **Hill's method.** With z = e^{λτ}·p(τ), p periodic and truncated to nh harmonics in the
//! layout of eq. (19), λ·p = (Â − Ω·D)·p: a real eigenproblem of size n·(2nh + 1), where each
//! block of Â is A0_ij·I + A1_ij·G with G = Δ⁺·diag(g)·Δ, the friction matrix of the HB
//! Jacobian (built by [`crate::hbm::jacobian::friction_matrix_fast`]), and D the derivative
//! operator (i·n on each harmonic). Its spectrum holds each exponent λ_j many times, as the
//! copies λ_j + i·kΩ, plus truncation artefacts near the highest harmonics.
//!
//! **Which eigenvalues are physical (the criterion).** The eigenvector of a copy λ + i·kΩ is
//! the physical one shifted by k harmonics: p(τ)·e^{−ikΩτ}. So for every eigenvector we compute
//! its mean harmonic index m̄ = Σ_k k·|P_k|² / Σ_k |P_k|² over the complex-exponential
//! coefficients P_k, k = −nh..nh (summed over the state components): m̄ ≈ −k for the copy k.
//! We keep the n eigenvalues with the smallest score |m̄| + |Im λ|/Ω: both terms grow with
//! |k|, the first being the eigenvector criterion of Lazarus & Thomas (2010), the second the
//! imaginary-part criterion. Used together they also settle the ties the first leaves alone:
//! a real λ has a real eigenvector, so m̄ = 0 exactly; and in a symmetric system (Duffing) the
//! copies λ + i·(odd k)Ω live on the even harmonics, where m̄ = 0 too, and at low nh they are
//! poorly resolved: the second term then picks the copy with the smallest frequency shift,
//! the one consistent with the HB Jacobian (λ = 0 exactly where J is singular: at the folds).
//! Only the eigenvalues with |Im λ| ≤ (1/2 + [`CANDIDATE_BAND`])·Ω are candidates, so the
//! eigenvectors (one complex inverse iteration each) are computed for a few of them only.
//! The multipliers μ = e^{λT}, T = 2π/Ω, do not depend on which copy is picked, once the
//! copies are resolved (nh large enough).

pub mod coulomb;
pub mod labels;
pub mod monodromy;
pub mod network;
pub mod network_coulomb;
pub mod network_monodromy;

use crate::error::{Error, Result};
use crate::hbm::aft::Aft;
use crate::hbm::jacobian::friction_matrix_fast;
use crate::linalg::eigen::Hessenberg;
use crate::model::StateSpace;
use crate::params::{HbmSettings, Params};
use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;
use serde::Serialize;

/// Eigenvalues with |Im λ| ≤ (1/2 + CANDIDATE_BAND)·Ω are candidates for the physical set.
pub const CANDIDATE_BAND: f64 = 1.0;

/// A multiplier of modulus above 1 + STABILITY_TOLERANCE makes a solution unstable. It absorbs
/// the round-off of the eigensolver; a solution at a fold has |μ| = 1 exactly.
pub const STABILITY_TOLERANCE: f64 = 1e-6;

/// The relative tolerance on Liouville's identity Σ Re λ_j = (1/T)∫ tr A dτ that accepts a
/// selection of Hill exponents (relative to Ω + |mean trace|; resolved copies agree to about
/// [`cluster_tolerance`], far tighter).
pub const LIOUVILLE_TOLERANCE: f64 = 1e-3;

/// A complex number for the JSON outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl From<Complex64> for Complex {
    fn from(z: Complex64) -> Self {
        Complex { re: z.re, im: z.im }
    }
}

impl From<Complex> for Complex64 {
    fn from(z: Complex) -> Self {
        Complex64::new(z.re, z.im)
    }
}

/// The Floquet exponents and multipliers of one periodic solution.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stability {
    /// The n physical Floquet exponents λ (folded into |Im λ| ≤ Ω/2), sorted by Re λ descending.
    pub exponents: Vec<Complex>,
    /// μ = e^{λT}, T = 2π/Ω, in the same order: the leading (largest |μ|) first.
    pub multipliers: Vec<Complex>,
    /// max |μ|.
    pub max_multiplier: f64,
    /// max |μ| ≤ 1 + [`STABILITY_TOLERANCE`].
    pub stable: bool,
    /// Which method gave the numbers: "hill" or "monodromy".
    pub method: &'static str,
}

impl Stability {
    /// From exponents (any copy): folds them, computes and sorts the multipliers.
    pub fn from_exponents(omega: f64, exps: &[Complex64], method: &'static str) -> Stability {
        let period = std::f64::consts::TAU / omega;
        let mut pairs: Vec<(Complex64, Complex64)> = exps
            .iter()
            .map(|&l| {
                let l = fold(l, omega);
                (l, (l * period).exp())
            })
            .collect();
        pairs.sort_by(|x, y| {
            y.1.norm()
                .total_cmp(&x.1.norm())
                .then(y.0.im.total_cmp(&x.0.im))
        });
        Stability::finish(pairs, method)
    }

    /// From multipliers (the monodromy matrix's eigenvalues).
    pub fn from_multipliers(omega: f64, mus: &[Complex64], method: &'static str) -> Stability {
        let period = std::f64::consts::TAU / omega;
        let mut pairs: Vec<(Complex64, Complex64)> = mus
            .iter()
            .map(|&m| (fold(m.ln() / period, omega), m))
            .collect();
        pairs.sort_by(|x, y| {
            y.1.norm()
                .total_cmp(&x.1.norm())
                .then(y.0.im.total_cmp(&x.0.im))
        });
        Stability::finish(pairs, method)
    }

    fn finish(pairs: Vec<(Complex64, Complex64)>, method: &'static str) -> Stability {
        let max_multiplier = pairs.first().map(|p| p.1.norm()).unwrap_or(0.0);
        Stability {
            exponents: pairs.iter().map(|p| p.0.into()).collect(),
            multipliers: pairs.iter().map(|p| p.1.into()).collect(),
            max_multiplier,
            stable: max_multiplier <= 1.0 + STABILITY_TOLERANCE,
            method,
        }
    }

    /// The number of multipliers outside the unit circle (beyond the tolerance).
    pub fn unstable_count(&self) -> usize {
        self.multipliers
            .iter()
            .filter(|m| Complex64::from(**m).norm() > 1.0 + STABILITY_TOLERANCE)
            .count()
    }
}

/// Folds an exponent into the strip −Ω/2 < Im λ ≤ Ω/2 (copies differ by i·kΩ).
pub fn fold(l: Complex64, omega: f64) -> Complex64 {
    let k = (l.im / omega).round();
    let mut im = l.im - k * omega;
    if im <= -0.5 * omega {
        im += omega;
    }
    Complex64::new(l.re, im)
}

/// The linearised state equations of the model as (n, A0, A1), A1 the coupling of its one
/// friction element (row-major n×n): what Hill's method and the monodromy matrix are written for.
pub fn one_element_matrices(
    params: &Params,
    omega: f64,
    method: &'static str,
) -> Result<(usize, Vec<f64>, Vec<f64>)> {
    if params.system == crate::params::System::Driveline {
        // A network's stability is the condensed Hill determinant's (`stability::network`).
        return Err(crate::error::InvalidInput::new(
            "system",
            "driveline",
            format!("a built-in system for {method} (stability::network takes a network)"),
        )
        .into());
    }
    let lin = StateSpace::new(params, omega).linearisation();
    let a1 = lin
        .single_coupling()
        .ok_or(Error::FrictionElements {
            method,
            found: lin.couplings.len(),
        })?
        .to_vec();
    Ok((lin.dim, lin.a0, a1))
}

/// The real Hill matrix (Â − Ω·D) of size n·(2nh+1), row-major, from the slopes g = ∂f/∂v at
/// the N samples of one period (as an [`crate::eval::Evaluator`] returns them).
pub fn hill_matrix(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    aft: &Aft,
    slopes: &[f64],
) -> Result<DMatrix<f64>> {
    let nh = settings.harmonics;
    let dim = settings.n_coeffs();
    let (ns, a0, a1) = one_element_matrices(params, omega, "Hill's method")?;
    let mut gh = vec![0.0; 4 * nh + 1];
    let mut ws = aft.scratch();
    aft.analyze(slopes, &mut gh, &mut ws);
    let mut g = vec![0.0; dim * dim];
    friction_matrix_fast(&gh, nh, &mut g);
    let size = ns * dim;
    let mut h = DMatrix::<f64>::zeros(size, size);
    for i in 0..ns {
        for j in 0..ns {
            let (c0, c1) = (a0[i * ns + j], a1[i * ns + j]);
            for r in 0..dim {
                if c0 != 0.0 {
                    h[(i * dim + r, j * dim + r)] += c0;
                }
                if c1 != 0.0 {
                    for c in 0..dim {
                        h[(i * dim + r, j * dim + c)] += c1 * g[r * dim + c];
                    }
                }
            }
        }
        // − Ω·D on the block diagonal: d/dτ of sin nΩτ is nΩ·cos, of cos is −nΩ·sin.
        for n in 1..=nh {
            let (s, c) = (i * dim + 2 * n - 1, i * dim + 2 * n);
            let w = n as f64 * omega;
            h[(s, c)] += w;
            h[(c, s)] -= w;
        }
    }
    Ok(h)
}

/// All eigenvalues of a real square matrix: Hessenberg QR on the active block only
/// ([`crate::linalg::eigen`]), or nalgebra's real Schur form where that does not converge.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    // nalgebra stores columns: the buffer is Mᵀ row by row, which has M's eigenvalues.
    let mut work = m.as_slice().to_vec();
    match crate::linalg::eigen::eigenvalues(&mut work, m.nrows()) {
        Some(e) => Ok(e),
        None => schur_eigenvalues(m),
    }
}

/// The eigenvalues from nalgebra's real Schur form: the fallback of the Hessenberg QR.
fn schur_eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    let n = m.nrows();
    let schur = nalgebra::linalg::Schur::try_new(m.clone(), f64::EPSILON, 100 * n.max(10))
        .ok_or(Error::SchurNotConverged { size: n })?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

/// The mean harmonic index m̄ = Σ k·|P_k|² / Σ |P_k|² of a Hill eigenvector (n state blocks of
/// 2nh + 1 real-layout coefficients, complex): the criterion of the module docs.
pub fn mean_harmonic_index(v: &DVector<Complex64>, ns: usize, nh: usize) -> f64 {
    let dim = 2 * nh + 1;
    let (mut num, mut den) = (0.0, 0.0);
    for b in 0..ns {
        let x = &v.as_slice()[b * dim..(b + 1) * dim];
        den += x[0].norm_sqr();
        for n in 1..=nh {
            let (s, c) = (x[2 * n - 1], x[2 * n]);
            // c·cos + s·sin = ((c − i s)/2)·e^{inθ} + ((c + i s)/2)·e^{−inθ}.
            let i = Complex64::new(0.0, 1.0);
            let plus = ((c - i * s) * 0.5).norm_sqr();
            let minus = ((c + i * s) * 0.5).norm_sqr();
            num += n as f64 * (plus - minus);
            den += plus + minus;
        }
    }
    if den > 0.0 {
        num / den
    } else {
        f64::INFINITY
    }
}

/// (cluster size, index of its best candidate eigenvalue).
type Ranked = (usize, usize);

/// Two folded exponents closer than this are copies of one exponent (the copies of a
/// resolved exponent agree to the truncation error of Hill's matrix).
pub fn cluster_tolerance(omega: f64, l: Complex64) -> f64 {
    1e-6 * (omega + l.norm())
}

/// Floquet exponents and multipliers by Hill's method, from the slopes at the N samples.
pub fn hill(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    aft: &Aft,
    slopes: &[f64],
) -> Result<Stability> {
    let h = hill_matrix(params, omega, settings, aft, slopes)?;
    let (ns, a0, a1) = one_element_matrices(params, omega, "Hill's method")?;
    // One Hessenberg reduction for the spectrum and the candidates' eigenvectors (h is stored
    // by columns: its transpose's buffer is h row by row).
    let hess = Hessenberg::new(h.transpose().data.into(), h.nrows());
    let eig = match hess.eigenvalues() {
        Some(e) => e,
        // The same QR would stall again on the same matrix: straight to the Schur form.
        None => schur_eigenvalues(&h)?,
    };
    let eigenvector = |l: Complex64| hess.eigenvector(l).map(DVector::from_vec);
    let (exps, counts) = select_physical(&eigenvector, &eig, omega, ns, settings.harmonics)?;
    // Liouville: Σ λ_j = (1/T)∫ tr A dτ = tr A0 + ḡ·tr A1, exactly, for the true exponents.
    let g_mean = slopes.iter().sum::<f64>() / slopes.len() as f64;
    let trace_mean: f64 = (0..ns)
        .map(|i| a0[i * ns + i] + g_mean * a1[i * ns + i])
        .sum();
    let tol = LIOUVILLE_TOLERANCE * (omega + trace_mean.abs());
    let sum = |e: &[Complex64]| e.iter().map(|l| l.re).sum::<f64>();
    if (sum(&exps) - trace_mean).abs() <= tol {
        return Ok(Stability::from_exponents(omega, &exps, "hill"));
    }
    // All but the last resolved (recurring copies) and closed under conjugation: the last one
    // is then real, and Liouville gives it (a stiff stuck mode is often unresolved, e^{λT} ≈ 0).
    let head = &exps[..ns - 1];
    let closed = head.iter().all(|l| {
        l.im.abs() <= cluster_tolerance(omega, *l)
            || head.iter().any(|m| {
                (fold(m.conj(), omega) - fold(*l, omega)).norm() <= cluster_tolerance(omega, *l)
            })
    });
    if counts[..ns - 1].iter().all(|&c| c >= 2) && closed {
        let mut e = head.to_vec();
        let re = trace_mean - sum(head);
        // The product of the multipliers is e^{T·trace_mean} > 0: the last one's sign follows.
        let period = std::f64::consts::TAU / omega;
        let prod: Complex64 = head.iter().map(|l| (l * period).exp()).product();
        let im = if prod.re < 0.0 { 0.5 * omega } else { 0.0 };
        e.push(Complex64::new(re, im));
        return Ok(Stability::from_exponents(omega, &e, "hill+liouville"));
    }
    Err(Error::HillUnresolved {
        omega,
        harmonics: settings.harmonics,
        liouville_error: (sum(&exps) - trace_mean).abs(),
    })
}

/// The share of the energy of g = ∂f/∂v (over the N samples) in harmonics above 2nh: Hill's
/// matrix holds g's harmonics up to 2nh only, so where this share is not negligible the
/// truncated matrix cannot resolve the exponents (a sharp stick-slip: g jumps between σ and 0).
pub fn slope_tail(aft: &Aft, slopes: &[f64], nh: usize) -> f64 {
    SlopeSpectrum::new(aft, slopes).tail(nh)
}

/// The energy of g = ∂f/∂v per harmonic (Parseval over the real layout), once per point, for
/// the shares above every truncation.
pub struct SlopeSpectrum {
    /// above[k]: the energy in harmonics above k.
    above: Vec<f64>,
    total: f64,
}

impl SlopeSpectrum {
    /// The spectrum of the slopes g = ∂f/∂v at the N samples of one period (the AFT's analysis).
    pub fn new(aft: &Aft, slopes: &[f64]) -> SlopeSpectrum {
        let n_full = aft.samples / 2 - 1;
        let mut gh = vec![0.0; 2 * n_full + 1];
        aft.analyze(slopes, &mut gh, &mut aft.scratch());
        // The mean counts once, each (sin, cos) pair with weight 1/2.
        let energy = |k: usize| {
            if k == 0 {
                gh[0] * gh[0]
            } else {
                0.5 * (gh[2 * k - 1].powi(2) + gh[2 * k].powi(2))
            }
        };
        let mut above = vec![0.0; n_full + 1];
        for k in (0..n_full).rev() {
            above[k] = above[k + 1] + energy(k + 1);
        }
        SlopeSpectrum {
            total: above[0] + energy(0),
            above,
        }
    }

    /// The share of the energy above harmonic 2nh (zero past the samples' Nyquist limit).
    pub fn tail(&self, nh: usize) -> f64 {
        let tail = self.above.get(2 * nh).copied().unwrap_or(0.0);
        if self.total > 0.0 {
            tail / self.total
        } else {
            0.0
        }
    }

    /// The fewest harmonics k ≤ nh whose Hill matrix holds all but [`HILL_REDUCED_TAIL`] of
    /// g's energy.
    pub fn reduced_harmonics(&self, nh: usize) -> usize {
        (1..nh)
            .find(|&k| self.tail(k) <= HILL_REDUCED_TAIL)
            .unwrap_or(nh)
    }
}

/// Where g's harmonics above 2k hold at most this share of its energy (1e-12 in amplitude),
/// Hill's matrix of k harmonics gives the exponents: on the paper sweep's pure-stick points
/// they agree with those of the full nh = 12 matrix to 1e-12 (the error follows the square
/// root of the share), at (k/nh)³ of the cost.
pub const HILL_REDUCED_TAIL: f64 = 1e-24;

/// Above this [`slope_tail`], Hill's method is not tried (1e-6 of the energy, 1e-3 in
/// amplitude): the monodromy matrix is used at once.
pub const HILL_TAIL_LIMIT: f64 = 1e-6;

/// Hill's multipliers where its spectrum is resolved; the monodromy matrix along the same
/// orbit where it is not (a sharp stick-slip needs far more harmonics than the HB itself:
/// then `method` says "monodromy"). Unresolved means: g has energy above harmonic 2nh
/// ([`slope_tail`] > [`HILL_TAIL_LIMIT`]), or Hill's selection fails Liouville's identity.
/// Hill's matrix is built with the fewest harmonics that hold g to [`HILL_REDUCED_TAIL`]
/// (falling back to all nh where that one is not resolved).
pub fn floquet(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    aft: &Aft,
    slopes: &[f64],
    coeffs: &[f64],
) -> Result<Stability> {
    if params.has_exact_friction() {
        // A non-smooth orbit: the event-driven period map's monodromy matrix (`coulomb`).
        return coulomb::coulomb_floquet(params, omega, settings, coeffs);
    }
    let spectrum = SlopeSpectrum::new(aft, slopes);
    let nh = settings.harmonics;
    if spectrum.tail(nh) > HILL_TAIL_LIMIT {
        let steps = monodromy::auto_steps(params, omega, slopes)?;
        return monodromy::monodromy(params, omega, settings, coeffs, steps);
    }
    // A smooth g (pure stick) needs far fewer harmonics than the solution: the smallest Hill
    // matrix that holds it, then the full one where that one's spectrum is not resolved.
    let k = spectrum.reduced_harmonics(nh);
    if k < nh {
        let reduced = HbmSettings {
            harmonics: k,
            ..*settings
        };
        if let Ok(s) = hill(params, omega, &reduced, aft, slopes) {
            return Ok(s);
        }
    }
    match hill(params, omega, settings, aft, slopes) {
        Ok(s) => Ok(s),
        Err(_) => {
            let steps = monodromy::auto_steps(params, omega, slopes)?;
            monodromy::monodromy(params, omega, settings, coeffs, steps)
        }
    }
}

/// The n physical exponents among Hill's eigenvalues `eig` (see the module docs): the folded
/// values repeated most often in the spectrum first (each resolved exponent recurs as its
/// copies λ + i·kΩ, a truncation artefact does not), ties broken by the score
/// |m̄| + |Im λ|/Ω of the candidates (|Im λ| ≤ (1/2 + CANDIDATE_BAND)·Ω).
pub fn select_physical(
    eigenvector: &dyn Fn(Complex64) -> Option<DVector<Complex64>>,
    eig: &[Complex64],
    omega: f64,
    ns: usize,
    nh: usize,
) -> Result<(Vec<Complex64>, Vec<usize>)> {
    let folded: Vec<Complex64> = eig.iter().map(|&l| fold(l, omega)).collect();
    // Clusters of folded values: (representative folded value, members' indices).
    let mut clusters: Vec<(Complex64, Vec<usize>)> = Vec::new();
    for (i, &f) in folded.iter().enumerate() {
        match clusters
            .iter_mut()
            .find(|(c, _)| (*c - f).norm() <= cluster_tolerance(omega, f))
        {
            Some((_, members)) => members.push(i),
            None => clusters.push((f, vec![i])),
        }
    }
    let band = (0.5 + CANDIDATE_BAND) * omega;
    // Per cluster: its count and its best candidate (the member with the smallest |Im λ|).
    let mut ranked: Vec<(usize, usize)> = clusters
        .iter()
        .filter_map(|(_, members)| {
            members
                .iter()
                .copied()
                .filter(|&i| eig[i].im.abs() <= band)
                .min_by(|&a, &b| eig[a].im.abs().total_cmp(&eig[b].im.abs()))
                .map(|best| (members.len(), best))
        })
        .collect();
    if ranked.len() < ns {
        return Err(Error::HillExponentsMissing {
            omega,
            found: ranked.len(),
            expected: ns,
        });
    }
    ranked.sort_by(|a, b| {
        b.0.cmp(&a.0)
            .then(eig[a.1].im.abs().total_cmp(&eig[b.1].im.abs()))
    });
    // All but the last resolved: the caller completes the set by Liouville, no scores needed.
    if ranked[ns - 1].0 < 2 && ns >= 2 && ranked[ns - 2].0 >= 2 {
        let picks: Vec<(usize, usize)> = ranked[..ns].to_vec();
        return Ok((
            picks.iter().map(|r| eig[r.1]).collect(),
            picks.iter().map(|r| r.0).collect(),
        ));
    }
    // The eigenvector score is needed only to rank the clusters tied at the cut (at most the
    // 2n + 2 of them with the smallest |Im λ|: the others score worse on that term alone).
    let cut = ranked[ns - 1].0;
    let (mut sure, mut tied): (Vec<Ranked>, Vec<Ranked>) = ranked
        .into_iter()
        .filter(|r| r.0 >= cut)
        .partition(|r| r.0 > cut);
    tied.truncate(2 * ns + 2);
    let need = ns - sure.len();
    if tied.len() > need {
        let mut scored: Vec<(f64, (usize, usize))> = tied
            .iter()
            .map(|&r| {
                let l = eig[r.1];
                let m = eigenvector(l)
                    .map(|v| mean_harmonic_index(&v, ns, nh).abs())
                    .unwrap_or(f64::INFINITY);
                (m + l.im.abs() / omega, r)
            })
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        tied = scored.into_iter().map(|s| s.1).collect();
    }
    sure.extend(tied.into_iter().take(need));
    Ok((
        sure.iter().map(|r| eig[r.1]).collect(),
        sure.iter().map(|r| r.0).collect(),
    ))
}

/// Hill's method from the coefficients of a solution (the slopes are evaluated on the host).
pub fn hill_from_coeffs(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<Stability> {
    let aft = Aft::new(settings.samples);
    let slopes = slopes_of(params, omega, settings, &aft, coeffs);
    hill(params, omega, settings, &aft, &slopes)
}

/// ∂f/∂v at the N samples of the solution `coeffs`.
pub fn slopes_of(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    aft: &Aft,
    coeffs: &[f64],
) -> Vec<f64> {
    let ops = crate::model::Operators::new(params, omega, settings);
    let mut vc = vec![0.0; settings.n_coeffs()];
    crate::model::Operators::apply(&ops.p, coeffs, &mut vc);
    let mut v = vec![0.0; settings.samples];
    let mut ws = aft.scratch();
    aft.synthesize(&vc, &mut v, &mut ws);
    v.iter().map(|&x| ops.laws[0].eval(x).1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{FrictionKind, System};

    /// With constant coefficients (Duffing with γ = 0, the linear driveline with f = 2ζ1·v)
    /// Hill's spectrum is exactly {λ_j + i·kΩ}, λ_j the eigenvalues of A0 + g·A1, with all
    /// copies resolved: the selection must return λ_j themselves (folded), whatever Ω.
    #[test]
    fn selection_returns_the_exponents_of_constant_coefficient_systems() {
        let cases = [
            Params {
                system: System::Duffing,
                zeta: 0.05,
                gamma: 0.0,
                force: 0.5,
                ..Params::default()
            },
            Params {
                system: System::Linear,
                zeta: 0.02,
                zeta1: 0.4,
                friction: FrictionKind::Tanh,
                ..Params::default()
            },
        ];
        for p in cases {
            let settings = HbmSettings::new(6, 32).unwrap();
            let aft = Aft::new(32);
            let g = match p.system {
                System::Linear => 2.0 * p.zeta1,
                _ => 0.0,
            };
            let (ns, a0, a1) = one_element_matrices(&p, 0.5, "the test").unwrap();
            let a: Vec<f64> = a0.iter().zip(&a1).map(|(x, y)| x + g * y).collect();
            let exact = eigenvalues(&DMatrix::from_row_slice(ns, ns, &a)).unwrap();
            for omega in [0.3, 0.77, 1.9] {
                let st = hill(&p, omega, &settings, &aft, &vec![g; 32]).unwrap();
                assert_eq!(st.method, "hill");
                let want = Stability::from_exponents(omega, &exact, "exact");
                for (x, y) in st.multipliers.iter().zip(&want.multipliers) {
                    let d = (Complex64::from(*x) - Complex64::from(*y)).norm();
                    // Same matrix entries, two eigensolvers: agreement to round-off.
                    assert!(d < 1e-9, "{:?} Omega = {omega}: {x:?} vs {y:?}", p.system);
                }
                for (x, y) in st.exponents.iter().zip(&want.exponents) {
                    let d = (Complex64::from(*x) - Complex64::from(*y)).norm();
                    assert!(d < 1e-9, "{:?} Omega = {omega}: λ {x:?} vs {y:?}", p.system);
                }
            }
        }
    }

    #[test]
    fn folding_keeps_the_multiplier() {
        let omega = 0.7;
        let period = std::f64::consts::TAU / omega;
        for l in [
            Complex64::new(-0.1, 2.3),
            Complex64::new(0.2, -5.0),
            Complex64::new(0.0, 0.35),
        ] {
            let f = fold(l, omega);
            assert!(f.im > -0.5 * omega && f.im <= 0.5 * omega + 1e-15);
            assert!(((l * period).exp() - (f * period).exp()).norm() < 1e-12);
        }
    }
}

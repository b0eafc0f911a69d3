//! The Floquet multipliers of a network's periodic solution by its monodromy matrix, integrated
//! by an exponential splitting that is exact in the stiff friction part.
//!
//! The perturbation obeys M·δθ'' + C·δθ' + K·δθ + B·G(t)·Bᵀ·δθ' = 0 with G = diag(T_sf,j·g_j(t))
//! the clutches' slopes along the orbit (`stability::network`). Two things make a plain RK4
//! monodromy (the built-in model's, `stability::monodromy`) a poor fit: a stuck clutch's slope
//! σ·T_sf/I reaches 10⁶ s⁻¹ in SI cases (2^18 steps of a (2N)² product per point), and a part
//! of the network tied to ground by dampers or clutches only has neutral rotations (multiplier
//! 1 whatever the orbit). So:
//!
//! * **The state** is y = [q; w] with q = Uᵀ·δθ, U an orthonormal basis of range(K), and
//!   w = δθ' (r + N components, r = rank K): K·δθ = U·Λ·q, so the neutral rotations
//!   (δθ ∈ null K, δθ' = 0) drop out exactly and the multipliers are the physical ones (on
//!   the paper's system, y is the built-in model's [δ2, δ1', δ2'] up to a change of basis).
//! * **Strang splitting** per step h: y' = A0·y (the linear network, its exponential e^{A0·h}
//!   formed once per Ω) and w' = −M⁻¹·B·G·Bᵀ·w (the friction, G frozen at the step's middle),
//!   whose exponential is I + M⁻¹·B·W·Bᵀ with W = (e^{−h·G·S} − I)·S⁻¹, S = BᵀM⁻¹B (nf × nf,
//!   positive definite where no clutches form a loop): with S = L·Lᵀ,
//!   W = L⁻ᵀ·Q·(e^{−h·Λ} − I)·Qᵀ·L⁻¹ for the symmetric Lᵀ·G·L = Q·Λ·Qᵀ. Exact for any G, so a
//!   stuck clutch (h·g·s ≫ 1: its slip perturbation is wiped out within the step) costs what
//!   a slipping one does; Φ(T) = e^{A0·h/2}·S_{n−1}·e^{A0·h}·…·S_0·e^{A0·h/2}, second order
//!   in h where G is smooth.
//!
//! Cost per point: `steps` products of an (r + N)² matrix, plus nf-rank updates: it follows the
//! network's size, not σ. The step count resolves both the linear network (h·‖A0‖ ≤ 1/8) and
//! the orbit (at least 8 steps per sample of the harmonic balance).

use crate::error::Result;
use crate::hbm::aft::Aft;
use crate::model::Law;
use crate::params::network::{Network, Node};
use crate::params::{HbmSettings, Params};
use nalgebra::{DMatrix, SymmetricEigen};
use rustfft::num_complex::Complex64;

/// The first step count of [`network_multipliers`] at Ω: one step per sample of the harmonic
/// balance, between 256 and 2^13. On the paper's system the multipliers then agree with the
/// built-in model's RK4 monodromy (2048 steps and more, converged to ~1e-9) to 1e-5 relative
/// or better (`tests/driveline.rs`).
pub fn network_steps(_net: &Network, _omega: f64, settings: &HbmSettings) -> usize {
    settings.samples.clamp(256, 1 << 13)
}

/// Simpson panels per step for the slopes' average over the step.
const SUBSTEPS: usize = 2;

/// The largest step count [`network_multipliers`] doubles to.
const MAX_STEPS: usize = 1 << 15;

/// The change of max |μ| between two successive Richardson combinations (relative) below
/// which the finer is taken.
const CHANGE_TOLERANCE: f64 = 2e-5;

/// The Floquet multipliers (all r + N of them, in no order) of the periodic solution `coeffs`
/// (nf slip signals) of `params`' network at Ω. The monodromy matrices with s and 2s
/// splitting steps are combined by one Richardson step Φ = (4·Φ_{2s} − Φ_s)/3 (the splitting
/// is symmetric, so its error is even in h and the combination cancels the h² term), and s
/// doubles from `steps` (see [`network_steps`]) until max |μ| of two successive combinations
/// differs by less than 2e-5 (relative); the finer is taken. (Where a stuck clutch is very
/// stiff the error of the smaller multipliers can be first order in h; the largest, which is
/// what is reported, is held to the tolerance.) Errs where `params` is not
/// a driveline, or where the eigenvalue iteration fails.
pub fn network_multipliers(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
    steps: usize,
) -> Result<Vec<Complex64>> {
    let net = params.driveline()?;
    let propagator = Propagator::new(net)?;
    let m = propagator.m;
    let largest = |phi: &[f64]| -> Result<f64> {
        Ok(multipliers(phi, m)?
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max))
    };
    let richardson = |fine: &[f64], coarse: &[f64]| -> Vec<f64> {
        fine.iter()
            .zip(coarse)
            .map(|(f, c)| (4.0 * f - c) / 3.0)
            .collect()
    };
    let mut steps = steps;
    let mut coarse = propagator.monodromy(net, omega, settings, coeffs, steps);
    let mut fine = propagator.monodromy(net, omega, settings, coeffs, 2 * steps);
    let mut previous = richardson(&fine, &coarse);
    let mut previous_largest = largest(&previous)?;
    loop {
        if 4 * steps > MAX_STEPS {
            return multipliers(&previous, m);
        }
        steps *= 2;
        coarse = std::mem::take(&mut fine);
        fine = propagator.monodromy(net, omega, settings, coeffs, 2 * steps);
        let combined = richardson(&fine, &coarse);
        let combined_largest = largest(&combined)?;
        let change = (combined_largest - previous_largest).abs();
        if change <= CHANGE_TOLERANCE * combined_largest.max(1e-3) {
            return multipliers(&combined, m);
        }
        previous = combined;
        previous_largest = combined_largest;
    }
}

/// The eigenvalues of the row-major m × m matrix `phi`.
fn multipliers(phi: &[f64], m: usize) -> Result<Vec<Complex64>> {
    let mut a = phi.to_vec();
    crate::linalg::eigen::eigenvalues(&mut a, m)
        .or_else(|| {
            let schur = DMatrix::from_row_slice(m, m, phi).try_schur(1e-14, 10_000)?;
            Some(schur.complex_eigenvalues().iter().copied().collect())
        })
        .ok_or(crate::error::Error::SchurNotConverged { size: m })
}

/// max |μ| of [`network_multipliers`] at the default step count.
pub fn network_max_multiplier(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<f64> {
    let steps = network_steps(params.driveline()?, omega, settings);
    Ok(network_multipliers(params, omega, settings, coeffs, steps)?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}

/// What the splitting needs of the network, formed once per point.
struct Propagator {
    linear: LinearPart,
    /// r + N, the state size.
    m: usize,
    /// B (N × nf) and M⁻¹B, row-major.
    b: Vec<f64>,
    m_inv_b: Vec<f64>,
    /// L of S = BᵀM⁻¹B = L·Lᵀ and its inverse.
    l: DMatrix<f64>,
    l_inv: DMatrix<f64>,
}

impl Propagator {
    fn new(net: &Network) -> Result<Propagator> {
        let linear = LinearPart::new(net);
        let (n, nf) = (net.inertias.len(), net.clutches.len());
        let mut b = DMatrix::<f64>::zeros(n, nf);
        for (j, c) in net.clutches.iter().enumerate() {
            if let Node::Inertia(a) = c.ends[0] {
                b[(a, j)] += 1.0;
            }
            if let Node::Inertia(e) = c.ends[1] {
                b[(e, j)] -= 1.0;
            }
        }
        let mut m_inv_b = b.clone();
        for (i, mut row) in m_inv_b.row_iter_mut().enumerate() {
            row /= net.inertias[i];
        }
        let s = b.transpose() * &m_inv_b;
        // Positive definite: `Network::new` refuses clutches that form a loop (B of full rank).
        let loops = || {
            crate::error::InvalidInput::new(
                "clutch",
                nf,
                "clutches that form no loop (BᵀM⁻¹B positive definite)",
            )
        };
        let l = s.cholesky().ok_or_else(loops)?.l();
        let l_inv = l.clone().try_inverse().ok_or_else(loops)?;
        let row_major = |x: &DMatrix<f64>| x.transpose().as_slice().to_vec();
        Ok(Propagator {
            m: linear.rank + n,
            b: row_major(&b),
            m_inv_b: row_major(&m_inv_b),
            linear,
            l,
            l_inv,
        })
    }

    /// Φ(T), row-major, with `steps` steps.
    fn monodromy(
        &self,
        net: &Network,
        omega: f64,
        settings: &HbmSettings,
        coeffs: &[f64],
        steps: usize,
    ) -> Vec<f64> {
        let (m, r, n, nf) = (
            self.m,
            self.linear.rank,
            net.inertias.len(),
            net.clutches.len(),
        );
        let h = std::f64::consts::TAU / omega / steps as f64;
        let a0 = DMatrix::from_row_slice(m, m, &self.linear.a0);
        let row_major = |x: DMatrix<f64>| x.transpose().as_slice().to_vec();
        let full = row_major((&a0 * h).exp());
        let half = row_major((&a0 * (0.5 * h)).exp());

        // The slopes T_sf,j·g_j of every step, averaged over it by the composite Simpson rule
        // on SUBSTEPS panels (the slip synthesised at 2·SUBSTEPS·steps points): the friction
        // flow of one clutch over a step is e^{−s·∫g}, so the average, not the middle value,
        // is what it needs where g changes within the step (a clutch sticking or breaking
        // loose).
        let dim = 2 * settings.harmonics + 1;
        let per_step = 2 * SUBSTEPS;
        let fine = Aft::new(per_step * steps);
        let mut scratch = fine.scratch();
        let mut slip = vec![0.0; per_step * steps];
        let slopes: Vec<Vec<f64>> = (0..nf)
            .map(|j| {
                fine.synthesize(&coeffs[j * dim..(j + 1) * dim], &mut slip, &mut scratch);
                let law = Law::of_clutch(&net.clutches[j].law);
                let cap = net.clutches[j].capacity;
                let (mut f, mut g) = (vec![0.0; slip.len()], vec![0.0; slip.len()]);
                law.eval_slice(&slip, &mut f, &mut g);
                g.iter_mut().for_each(|x| *x *= cap);
                let at = |i: usize| g[i % g.len()];
                (0..steps)
                    .map(|k| {
                        let first = k * per_step;
                        let sum: f64 = (0..=per_step)
                            .map(|i| {
                                let weight = if i == 0 || i == per_step {
                                    1.0
                                } else if i % 2 == 1 {
                                    4.0
                                } else {
                                    2.0
                                };
                                weight * at(first + i)
                            })
                            .sum();
                        sum / (3.0 * per_step as f64)
                    })
                    .collect()
            })
            .collect();

        let mut phi = half.clone();
        let mut next = vec![0.0; m * m];
        let (mut bt_w, mut update) = (vec![0.0; nf], vec![0.0; nf]);
        let (mut g, mut w) = (vec![0.0; nf], vec![0.0; nf * nf]);
        for k in 0..steps {
            for (j, g) in g.iter_mut().enumerate() {
                *g = slopes[j][k];
            }
            friction_w(&self.l, &self.l_inv, &g, h, &mut w);
            // The friction step on the velocity rows: w_rows += M⁻¹B·W·(Bᵀ·w_rows), column by
            // column.
            for col in 0..m {
                for (j, t) in bt_w.iter_mut().enumerate() {
                    *t = (0..n)
                        .map(|i| self.b[i * nf + j] * phi[(r + i) * m + col])
                        .sum();
                }
                for (j, u) in update.iter_mut().enumerate() {
                    *u = (0..nf).map(|l| w[j * nf + l] * bt_w[l]).sum();
                }
                for i in 0..n {
                    let row = &self.m_inv_b[i * nf..(i + 1) * nf];
                    phi[(r + i) * m + col] +=
                        row.iter().zip(&update).map(|(a, u)| a * u).sum::<f64>();
                }
            }
            // The linear step: a half step after the last friction step, full steps between.
            let e = if k + 1 == steps { &half } else { &full };
            for i in 0..m {
                let out = &mut next[i * m..(i + 1) * m];
                out.iter_mut().for_each(|x| *x = 0.0);
                for l in 0..m {
                    let factor = e[i * m + l];
                    let source = &phi[l * m..(l + 1) * m];
                    for (o, s) in out.iter_mut().zip(source) {
                        *o += factor * s;
                    }
                }
            }
            std::mem::swap(&mut phi, &mut next);
        }
        phi
    }
}

/// W = (e^{−h·G·S} − I)·S⁻¹ = L⁻ᵀ·Q·(e^{−h·Λ} − I)·Qᵀ·L⁻¹ with Lᵀ·G·L = Q·Λ·Qᵀ, G the
/// diagonal `slopes`, into `w` (nf × nf, row-major).
fn friction_w(l: &DMatrix<f64>, l_inv: &DMatrix<f64>, slopes: &[f64], h: f64, w: &mut [f64]) {
    let nf = slopes.len();
    if nf == 1 {
        // W = (e^{−h·g·s} − 1)/s with s = l².
        let s = l[(0, 0)] * l[(0, 0)];
        w[0] = (-h * slopes[0] * s).exp_m1() / s;
        return;
    }
    if nf == 2 {
        friction_w_2(l, l_inv, slopes, h, w);
        return;
    }
    let g = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(slopes));
    let eig = SymmetricEigen::new(l.transpose() * g * l);
    let mut d = eig.eigenvectors.clone();
    for (j, mut col) in d.column_iter_mut().enumerate() {
        col *= (-h * eig.eigenvalues[j]).exp_m1();
    }
    let full = l_inv.transpose() * (d * eig.eigenvectors.transpose()) * l_inv;
    for i in 0..nf {
        for j in 0..nf {
            w[i * nf + j] = full[(i, j)];
        }
    }
}

/// [`friction_w`] for nf = 2 without allocating: the symmetric 2 × 2 eigenproblem of
/// Lᵀ·G·L in closed form (L lower triangular).
fn friction_w_2(l: &DMatrix<f64>, l_inv: &DMatrix<f64>, slopes: &[f64], h: f64, w: &mut [f64]) {
    let (l00, l10, l11) = (l[(0, 0)], l[(1, 0)], l[(1, 1)]);
    let (g0, g1) = (slopes[0], slopes[1]);
    // Lᵀ·G·L = [[a, b], [b, c]].
    let a = l00 * l00 * g0 + l10 * l10 * g1;
    let b = l10 * l11 * g1;
    let c = l11 * l11 * g1;
    let mean = 0.5 * (a + c);
    let radius = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (lambda0, lambda1) = (mean + radius, mean - radius);
    // The unit eigenvector of λ0: (cos θ, sin θ) with tan 2θ = 2b / (a − c).
    let theta = 0.5 * (2.0 * b).atan2(a - c);
    let (co, si) = (theta.cos(), theta.sin());
    let (e0, e1) = ((-h * lambda0).exp_m1(), (-h * lambda1).exp_m1());
    // Q·diag(e)·Qᵀ with Q = [[co, −si], [si, co]].
    let inner = [
        e0 * co * co + e1 * si * si,
        (e0 - e1) * co * si,
        e0 * si * si + e1 * co * co,
    ];
    let (i00, i10, i11) = (l_inv[(0, 0)], l_inv[(1, 0)], l_inv[(1, 1)]);
    // L⁻ᵀ·X·L⁻¹ with X symmetric and L⁻¹ = [[i00, 0], [i10, i11]].
    let x = |r: usize, c: usize| match (r, c) {
        (0, 0) => inner[0],
        (1, 1) => inner[2],
        _ => inner[1],
    };
    let linv = |r: usize, c: usize| match (r, c) {
        (0, 0) => i00,
        (1, 0) => i10,
        (1, 1) => i11,
        _ => 0.0,
    };
    for r in 0..2 {
        for col in 0..2 {
            let mut sum = 0.0;
            for p in 0..2 {
                for q in 0..2 {
                    sum += linv(p, r) * x(p, q) * linv(q, col);
                }
            }
            w[r * 2 + col] = sum;
        }
    }
}

/// The linear network in the state y = [q; w] of the module doc: A0 (row-major, m × m with
/// m = rank K + N) and the rank of K.
struct LinearPart {
    a0: Vec<f64>,
    rank: usize,
}

impl LinearPart {
    fn new(net: &Network) -> LinearPart {
        let n = net.inertias.len();
        let mut k = DMatrix::<f64>::zeros(n, n);
        let mut c = DMatrix::<f64>::zeros(n, n);
        for sp in &net.springs {
            for (matrix, value) in [(&mut k, sp.stiffness), (&mut c, sp.damping)] {
                stamp(matrix, &sp.ends, value);
            }
        }
        let eig = SymmetricEigen::new(k.clone());
        let scale = eig.eigenvalues.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        // The range of K: eigenvalues above round-off of the largest (K ⪰ 0).
        let kept: Vec<usize> = (0..n)
            .filter(|&i| eig.eigenvalues[i] > 1e-12 * scale)
            .collect();
        let r = kept.len();
        let m = r + n;
        let mut a0 = vec![0.0; m * m];
        // q' = Uᵀ·w.
        for (row, &i) in kept.iter().enumerate() {
            for col in 0..n {
                a0[row * m + r + col] = eig.eigenvectors[(col, i)];
            }
        }
        // w' = −M⁻¹·(U·Λ·q + C·w).
        for row in 0..n {
            let inv = 1.0 / net.inertias[row];
            for (col, &i) in kept.iter().enumerate() {
                a0[(r + row) * m + col] = -inv * eig.eigenvectors[(row, i)] * eig.eigenvalues[i];
            }
            for col in 0..n {
                a0[(r + row) * m + r + col] = -inv * c[(row, col)];
            }
        }
        LinearPart { a0, rank: r }
    }
}

/// Adds a two-terminal element of value `value` between `ends` into a symmetric N × N matrix.
fn stamp(matrix: &mut DMatrix<f64>, ends: &[Node; 2], value: f64) {
    let index = |node: Node| match node {
        Node::Inertia(i) => Some(i),
        Node::Ground => None,
    };
    let (a, b) = (index(ends[0]), index(ends[1]));
    if let Some(a) = a {
        matrix[(a, a)] += value;
    }
    if let Some(b) = b {
        matrix[(b, b)] += value;
    }
    if let (Some(a), Some(b)) = (a, b) {
        matrix[(a, b)] -= value;
        matrix[(b, a)] -= value;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// W of the friction step against its definition (e^{−h·G·S} − I)·S⁻¹ by nalgebra's
    /// matrix exponential, for one and two clutches, slopes of both signs and steps from
    /// mild to very stiff (h·g·s up to 1e3). 1e-12 relative: both are accurate to round-off.
    #[test]
    fn the_friction_step_is_the_exponential_of_its_generator() {
        for (s, slopes, h) in [
            (vec![1.1], vec![50.0], 0.01),
            (vec![1.1], vec![-7.0], 0.3),
            (vec![2.0, -0.5, -0.5, 1.5], vec![30.0, 0.2], 0.01),
            (vec![2.0, -0.5, -0.5, 1.5], vec![-3.0, 800.0], 0.5),
            (vec![255.0, -250.0, -250.0, 333.0], vec![1e4, 600.0], 1e-4),
        ] {
            let nf = slopes.len();
            let s = DMatrix::from_row_slice(nf, nf, &s);
            let l = s.clone().cholesky().unwrap().l();
            let l_inv = l.clone().try_inverse().unwrap();
            let mut w = vec![0.0; nf * nf];
            friction_w(&l, &l_inv, &slopes, h, &mut w);
            let g = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&slopes));
            let reference = ((&g * &s) * (-h)).exp() - DMatrix::identity(nf, nf);
            let reference = reference * s.clone().try_inverse().unwrap();
            let scale = reference.amax();
            for i in 0..nf {
                for j in 0..nf {
                    assert!(
                        (w[i * nf + j] - reference[(i, j)]).abs() <= 1e-12 * scale,
                        "{:?}: W[{i}{j}] {} against {}",
                        slopes,
                        w[i * nf + j],
                        reference[(i, j)]
                    );
                }
            }
        }
    }
}

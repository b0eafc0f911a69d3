//! Exact Coulomb friction in the harmonic balance: the dynamic Lagrangian frequency-time
//! method (DLFT) of Nacivet, Pierre, Thouverez and Jézéquel, *A dynamic Lagrangian
//! frequency–time method for the vibration of dry-friction-damped systems*, J. Sound Vib. 265
//! (2003) 201–219, written here at the velocity level, because the interface variable of
//! eq. (4) is the slip velocity δ1' and it has a mean (the mean slip is an unknown of the
//! balance, as in the paper; the zeroth harmonic is kept).
//!
//! Every model is R(a) = A·a + M·c − Q (`model`), c the Fourier coefficients of the
//! interface's friction f (normalised by T_sf, |f| ≤ 1) and v = P·a its slip. Per Newton
//! evaluation:
//!
//! 1. the friction that the linear part alone would need, c_lin = M⁻¹(Q − A·a), plus a
//!    penalty ε times the slip gives the predictor λ̂ = c_lin + ε·P·a = X·a + q̂, with
//!    X = ε·P − M⁻¹A and q̂ = M⁻¹Q, per harmonic ([`fill_arguments`]);
//! 2. λ(τ_k) = Δ·λ̂ at the N samples is projected onto the law sample by sample
//!    ([`crate::model::Law::Coulomb`]): stick where |λ| ≤ 1 (f = λ), slip on the bound
//!    otherwise (f = sign λ, or sign λ·μ(u) with μ(u) + ε·u = |λ| for the decaying law);
//! 3. c = Δ⁺ f and R = A·a + M·c − Q as for any law, and the Jacobian J = A + M·Δ⁺ diag(F')
//!    Δ·X: in stick the predictor's row (F' = 1), in slip zero (μ'/(μ' + ε) for the decaying
//!    law).
//!
//! So the exact law is the existing harmonic balance with the argument operator X and offset
//! q̂ in place of P and 0, and a piecewise-linear "law" of λ: the AFT, the fast friction
//! Jacobian, Newton, the sweeps and the WGSL kernel run unchanged. At R = 0, c = c_lin (in the
//! retained harmonics), so λ = f + ε·v up to the harmonics above nh: a sample in stick has
//! v = 0 and a sample in slip has f on the law; ε changes the path of Newton, not the solution
//! (a test shows two values giving one converged point to 1e-9). In pure stick every sample
//! is inside the bound, F is the identity and R = ε·M·P·a: the solution is a = 0 exactly, the
//! stuck linear system with no slip at all.
//!
//! **The penalty** ([`penalty`]): ε has the units of the friction per unit slip, and the stuck
//! interface's dynamic stiffness per harmonic, K_n = (M_n⁻¹A_n)/P_n, is the friction one unit of
//! slip velocity at harmonic n would take from the linear part. ε is the geometric mean of
//! |K_n| over n = 1..nh (the mean harmonic has K_0 = 0 where the linear part does not hold a
//! mean slip): the predictor then weighs the linear balance and the slip alike across the
//! retained harmonics. For the decaying law ε is at least 2α(1 − μk), twice the steepest fall
//! of μ, so that μ(u) + ε·u is increasing and the slip projection is single valued.

use crate::hbm::aft::{Aft, AftScratch};
use crate::model::{Law, Operators};
use crate::params::{HbmSettings, Params};
use rustfft::num_complex::Complex64;

/// Whether any interface of `ops` has an exact law (and so needs [`fill_arguments`]).
pub fn has_exact_law(ops: &Operators) -> bool {
    ops.laws.iter().any(Law::is_exact)
}

/// ε for interface `i` of `ops` (see the module doc): the geometric mean of |K_n| =
/// |(M_n⁻¹A_n)_ii / P_n,ii| over n = 1..nh, at least 2α(1 − μk) for the decaying law, and a
/// finite positive number where the stiffness is degenerate (1, the scale of f).
pub fn penalty(ops: &Operators, minv_a: &[Complex64], i: usize) -> f64 {
    let nf = ops.interfaces;
    let at = |n: usize| (n * nf + i) * nf + i;
    let mut log_sum = 0.0;
    let mut count = 0usize;
    for n in 1..=ops.harmonics {
        let p = ops.p[at(n)];
        if p.norm() == 0.0 {
            continue;
        }
        let k = (minv_a[at(n)] / p).norm();
        if k.is_finite() && k > 0.0 {
            log_sum += k.ln();
            count += 1;
        }
    }
    let mut epsilon = if count > 0 {
        (log_sum / count as f64).exp()
    } else {
        1.0
    };
    if let Law::Coulomb { mu_k, alpha, .. } = ops.laws[i] {
        epsilon = epsilon.max(2.0 * alpha * (1.0 - mu_k));
    }
    epsilon
}

/// Fills `ops.arg` and `ops.arg_offset`, the operator and offset of the nonlinearity's
/// argument: P and 0 for the smoothed laws, X = ε·P − M⁻¹A and q̂ = M⁻¹Q for the exact ones
/// (the module doc), with each exact law's ε chosen by [`penalty`] and stored in it.
pub fn fill_arguments(ops: &mut Operators) {
    fill(ops, None);
}

/// [`fill_arguments`] with the exact laws' ε given (one per interface; the smoothed ones'
/// entries are ignored) rather than chosen: the Ω-derivative of the residue is taken at a
/// fixed ε, since ε is a parameter of the iteration and not of the solution.
pub fn fill_arguments_pinned(ops: &mut Operators, epsilon: &[f64]) {
    fill(ops, Some(epsilon));
}

/// Each interface's ε (NaN for the smoothed laws).
pub fn penalties(ops: &Operators) -> Vec<f64> {
    ops.laws
        .iter()
        .map(|l| match *l {
            Law::Coulomb { epsilon, .. } => epsilon,
            _ => f64::NAN,
        })
        .collect()
}

fn fill(ops: &mut Operators, pinned: Option<&[f64]>) {
    let nf = ops.interfaces;
    let nh = ops.harmonics;
    let dim = 2 * nh + 1;
    ops.arg.clear();
    ops.arg.extend_from_slice(&ops.p);
    ops.arg_offset.clear();
    ops.arg_offset.resize(nf * dim, 0.0);
    if !has_exact_law(ops) {
        return;
    }
    // M_n⁻¹A_n and M_n⁻¹Q_n per harmonic (nf×nf complex blocks, entry (n, i, j) at
    // (n·nf + i)·nf + j as in `Operators`).
    let blocks = (nh + 1) * nf * nf;
    let mut minv_a = vec![Complex64::new(0.0, 0.0); blocks];
    let mut minv = vec![Complex64::new(0.0, 0.0); nf * nf];
    for n in 0..=nh {
        let base = n * nf * nf;
        invert(&ops.m[base..base + nf * nf], nf, &mut minv);
        for i in 0..nf {
            for j in 0..nf {
                let mut s = Complex64::new(0.0, 0.0);
                for k in 0..nf {
                    s += minv[i * nf + k] * ops.a[base + k * nf + j];
                }
                minv_a[base + i * nf + j] = s;
            }
            // q̂_i = Σ_k (M⁻¹)_ik·Q_k, on (sin, cos) as the complex s + i·c (n = 0: real).
            let mut s = Complex64::new(0.0, 0.0);
            for k in 0..nf {
                let q = if n == 0 {
                    Complex64::new(ops.q[k * dim], 0.0)
                } else {
                    Complex64::new(ops.q[k * dim + 2 * n - 1], ops.q[k * dim + 2 * n])
                };
                s += minv[i * nf + k] * q;
            }
            if n == 0 {
                ops.arg_offset[i * dim] = s.re;
            } else {
                ops.arg_offset[i * dim + 2 * n - 1] = s.re;
                ops.arg_offset[i * dim + 2 * n] = s.im;
            }
        }
    }
    let mut epsilon = vec![0.0; nf];
    for (i, e) in epsilon.iter_mut().enumerate() {
        if ops.laws[i].is_exact() {
            *e = match pinned {
                Some(given) => given[i],
                None => penalty(ops, &minv_a, i),
            };
            if let Law::Coulomb { epsilon: le, .. } = &mut ops.laws[i] {
                *le = *e;
            }
        }
    }
    // X_n = diag(ε)·P_n − M_n⁻¹A_n for the exact interfaces' rows; a smoothed interface of a
    // mixed network keeps its row of P and no offset.
    for n in 0..=nh {
        let base = n * nf * nf;
        for i in 0..nf {
            if !ops.laws[i].is_exact() {
                continue;
            }
            for j in 0..nf {
                let k = base + i * nf + j;
                ops.arg[k] = epsilon[i] * ops.p[k] - minv_a[k];
            }
        }
    }
    for i in 0..nf {
        if !ops.laws[i].is_exact() {
            ops.arg_offset[i * dim..(i + 1) * dim]
                .iter_mut()
                .for_each(|x| *x = 0.0);
        }
    }
    // The mean rows of a real operator stay real (n = 0 acts on the real mean only).
    for i in 0..nf {
        for j in 0..nf {
            let k = i * nf + j;
            ops.arg[k].im = 0.0;
        }
    }
}

/// Interface `i`'s slip velocity `v` and friction `f` (unit saturation) at the N samples of
/// the solution `coeffs`. For a smoothed law v = Δ·P·a and f = f(v). For an exact law the
/// projection gives f = F(λ) and the slip is read from the dynamic Lagrangian itself,
/// v = (λ − f)/ε: exactly zero at the samples in stick, and in slip the root u of the slip
/// projection, with the retained harmonics of P·a (at R = 0, Δ⁺(λ − f) = ε·P·a). The series
/// P·a itself rings (Gibbs) through a stick interval and would not give a true zero there.
#[allow(clippy::too_many_arguments)]
pub fn slip_and_friction(
    ops: &Operators,
    i: usize,
    coeffs: &[f64],
    aft: &Aft,
    ws: &mut AftScratch,
    tmp: &mut [f64],
    v: &mut [f64],
    f: &mut [f64],
) {
    let law = ops.laws[i];
    if let Law::Coulomb { epsilon, .. } = law {
        ops.argument_of(i, coeffs, tmp);
        aft.synthesize(tmp, v, ws);
        for (x, fx) in v.iter_mut().zip(f.iter_mut()) {
            let lambda = *x;
            *fx = law.force(lambda);
            *x = (lambda - *fx) / epsilon;
        }
        return;
    }
    Operators::apply_block_row(&ops.p, ops.interfaces, i, coeffs, tmp);
    aft.synthesize(tmp, v, ws);
    for (x, fx) in v.iter().zip(f.iter_mut()) {
        *fx = law.force(*x);
    }
}

/// ∂R/∂Ω at (a, Ω) for operators with an exact law, at the fixed ε of `ops`:
/// ∂R/∂Ω = A'·a + M'·c − Q' + M·G·(X'·a + q̂'), G·x = Δ⁺(F'·Δx) with the projection's slopes
/// `slopes` (nf·N). X = ε·P − M⁻¹A and q̂ = M⁻¹Q hold inverses of M, so their derivatives are
/// taken by central differences of the operators (smooth in Ω; h = 10⁻⁶·max(Ω, 10⁻³) leaves
/// an O(h²) error near 10⁻¹² of the scale, ample for a continuation's tangent), as are A', M'
/// and Q' with them, so that one formula serves the built-in systems and the networks.
#[allow(clippy::too_many_arguments)]
pub fn r_omega(
    params: &Params,
    settings: &HbmSettings,
    ops: &Operators,
    a: &[f64],
    omega: f64,
    slopes: &[f64],
    aft: &Aft,
    ws: &mut AftScratch,
    out: &mut [f64],
) {
    let nf = ops.interfaces;
    let per = 2 * ops.harmonics + 1;
    let n = aft.samples;
    let epsilon = penalties(ops);
    let mut tmp = vec![0.0; per];
    let mut samples = vec![0.0; n];
    // c at (a, Ω): the projection of λ, as the residue took it.
    let mut c = vec![0.0; nf * per];
    for i in 0..nf {
        ops.argument_of(i, a, &mut tmp);
        aft.synthesize(&tmp, &mut samples, ws);
        for x in samples.iter_mut() {
            *x = ops.laws[i].force(*x);
        }
        aft.analyze(&samples, &mut c[i * per..(i + 1) * per], ws);
    }
    // L = A·a + M·c − Q and y = X·a + q̂ with the operators at Ω ± h.
    let side = |w: f64| -> (Vec<f64>, Vec<f64>) {
        let mut o = Operators::new(params, w, settings);
        fill_arguments_pinned(&mut o, &epsilon);
        let mut l = vec![0.0; nf * per];
        let mut y = vec![0.0; nf * per];
        for i in 0..nf {
            let li = &mut l[i * per..(i + 1) * per];
            Operators::apply_block_row(&o.a, nf, i, a, li);
            Operators::apply_block_row_add(&o.m, nf, i, &c, li);
            for (x, q) in li.iter_mut().zip(&o.q[i * per..(i + 1) * per]) {
                *x -= q;
            }
            o.argument_of(i, a, &mut y[i * per..(i + 1) * per]);
        }
        (l, y)
    };
    let h = 1e-6 * omega.abs().max(1e-3);
    let (l_plus, y_plus) = side(omega + h);
    let (l_minus, y_minus) = side(omega - h);
    for k in 0..nf * per {
        out[k] = (l_plus[k] - l_minus[k]) / (2.0 * h);
    }
    // M·G·y', y' = (y₊ − y₋)/2h, interface by interface.
    let mut g = vec![0.0; nf * per];
    for i in 0..nf {
        for (t, (p, m)) in tmp
            .iter_mut()
            .zip(y_plus[i * per..].iter().zip(&y_minus[i * per..]))
        {
            *t = (p - m) / (2.0 * h);
        }
        aft.synthesize(&tmp, &mut samples, ws);
        for (x, s) in samples.iter_mut().zip(&slopes[i * n..(i + 1) * n]) {
            *x *= s;
        }
        aft.analyze(&samples, &mut g[i * per..(i + 1) * per], ws);
    }
    for i in 0..nf {
        Operators::apply_block_row_add(&ops.m, nf, i, &g, &mut out[i * per..(i + 1) * per]);
    }
}

/// The inverse of an nf×nf complex matrix (row-major) by Gauss–Jordan with partial pivoting;
/// nf is the number of clutches, a handful. A singular M (no model here has one) gives
/// non-finite entries, which the solve then reports as not converged.
fn invert(m: &[Complex64], nf: usize, out: &mut [Complex64]) {
    if nf == 1 {
        out[0] = Complex64::new(1.0, 0.0) / m[0];
        return;
    }
    let mut a: Vec<Complex64> = m.to_vec();
    out.iter_mut().for_each(|z| *z = Complex64::new(0.0, 0.0));
    for i in 0..nf {
        out[i * nf + i] = Complex64::new(1.0, 0.0);
    }
    for col in 0..nf {
        let pivot = (col..nf)
            .max_by(|&x, &y| a[x * nf + col].norm().total_cmp(&a[y * nf + col].norm()))
            .unwrap_or(col);
        if pivot != col {
            for j in 0..nf {
                a.swap(col * nf + j, pivot * nf + j);
                out.swap(col * nf + j, pivot * nf + j);
            }
        }
        let d = Complex64::new(1.0, 0.0) / a[col * nf + col];
        for j in 0..nf {
            a[col * nf + j] *= d;
            out[col * nf + j] *= d;
        }
        for r in 0..nf {
            if r == col {
                continue;
            }
            let f = a[r * nf + col];
            if f.norm() == 0.0 {
                continue;
            }
            for j in 0..nf {
                let (ac, oc) = (a[col * nf + j], out[col * nf + j]);
                a[r * nf + j] -= f * ac;
                out[r * nf + j] -= f * oc;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invert_gives_the_inverse() {
        let nf = 3;
        let m: Vec<Complex64> = (0..nf * nf)
            .map(|k| {
                Complex64::new(
                    1.0 + (k as f64 * 0.7).sin() + if k % 4 == 0 { 3.0 } else { 0.0 },
                    (k as f64 * 1.3).cos(),
                )
            })
            .collect();
        let mut inv = vec![Complex64::new(0.0, 0.0); nf * nf];
        invert(&m, nf, &mut inv);
        for i in 0..nf {
            for j in 0..nf {
                let mut s = Complex64::new(0.0, 0.0);
                for k in 0..nf {
                    s += m[i * nf + k] * inv[k * nf + j];
                }
                let e = if i == j { 1.0 } else { 0.0 };
                // A well-conditioned 3×3: round-off only.
                assert!((s - e).norm() < 1e-13, "({i},{j}) = {s}");
            }
        }
    }
}

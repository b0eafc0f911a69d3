//! The operators of the exact Coulomb law's dynamic Lagrangian (`hbm::dlft` has the method):
//! the argument operator X = ε·P − M⁻¹A and offset q̂ = M⁻¹Q that take P's and 0's place for
//! an exact interface, and the penalty ε, chosen per interface from the stuck interface's
//! dynamic stiffness. Here, in the model layer, because [`super::Operators::set`] fills them
//! with the other operators of a point.

use super::{Law, Operators};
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

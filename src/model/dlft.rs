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

/// What Newton's Jacobian adds on a bridged clutch's mean row ([`bridge_means`]), times 1/N.
///
/// That row is R0_j = γ_j − c0_j, and ∂c0_j/∂γ_j is the fraction of samples in stick: the
/// exact entry is the fraction k/N that slips, zero in pure stick, where every γ_j that keeps
/// the clutch stuck is a solution (the split of the mean torque between the clutch and its
/// spring is statically indeterminate: it is the pre-twist the spring was left with). With
/// 0.01/N added, the step leaves γ_j where it is in pure stick (the residue there does not
/// depend on it; the row and column are decoupled), the history a slowly swept clutch keeps;
/// where k ≥ 1 samples slip the entry is within 1 % of the exact one, so Newton converges on
/// that unknown as on the others (a grazing point, one sample on the bound, contracts by 0.01
/// a step). Not smaller: in pure stick the row's round-off (~1e-16) becomes a step of
/// 1e-16·N/0.01 ≈ 5e-12 at N = 512, 20 times below the step test of eq. (30) at ε = 1e-10.
/// Only the Jacobian changes, never the residue: a converged point solves R = 0 exactly.
pub const BRIDGED_PIVOT: f64 = 0.01;

/// The exact clutches whose mean slip the network itself holds at zero (a spring in parallel,
/// directly or through other springs: both ends in one stiffness component) and whose mean
/// friction therefore enters no mean row: the mean block M0 has a zero column there and
/// M0⁻¹ does not exist. Their mean friction is then set by the slips, not by the mean
/// balance (it is statically indeterminate between the clutch and the spring in pure stick).
///
/// For each such clutch j the mean rows are first turned (an orthogonal change of rows, which
/// keeps ‖R‖) so that row j is the network's constraint u0_j = 0; its unknown a0_j, which that
/// row would hold at zero, then carries the clutch's mean friction γ_j (unit saturation), and
/// row j becomes the consistency R0_j = γ_j − c0_j: the mean of the projected friction equals
/// the predictor's, so the slip read back, (λ − f)/ε, has no mean, as the network requires.
/// The predictor's mean is γ_j (so X0's row j is the unit row and q̂0_j = 0). In pure stick
/// every feasible γ_j solves the balance; Newton keeps the one it starts from
/// ([`BRIDGED_PIVOT`]): 0 from a cold start (the spring carries the mean torque, as in the tanh
/// law's limit), and along a sweep the value the last slip left. Returns the clutches.
pub fn bridge_means(ops: &mut Operators) -> Vec<usize> {
    let nf = ops.interfaces;
    let dim = 2 * ops.harmonics + 1;
    let at = |i: usize, j: usize| i * nf + j;
    let bridged: Vec<usize> = (0..nf)
        .filter(|&j| {
            ops.laws[j].is_exact()
                && (0..nf).all(|i| ops.m[at(i, j)].norm() == 0.0)
                && (0..nf).any(|i| ops.a[at(i, j)].norm() > 0.0)
        })
        .collect();
    if bridged.is_empty() {
        return bridged;
    }
    // H: rows j ∈ bridged are A0's column j (the combination of mean rows that reads u0_j
    // alone: the rows are an orthonormal basis of the mean balance's left null space, which
    // holds the unit row of a clutch whose incidence is zero), the other rows an orthonormal
    // completion in index order.
    let mut h = vec![vec![0.0f64; nf]; nf];
    let mut taken = vec![false; nf];
    for &j in &bridged {
        let col: Vec<f64> = (0..nf).map(|i| ops.a[at(i, j)].re).collect();
        let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt();
        h[j] = col.iter().map(|x| x / norm).collect();
        taken[j] = true;
    }
    let mut basis: Vec<Vec<f64>> = bridged.iter().map(|&j| h[j].clone()).collect();
    let mut free_rows = (0..nf).filter(|&i| !taken[i]);
    for k in 0..nf {
        if basis.len() == nf {
            break;
        }
        let mut v = vec![0.0; nf];
        v[k] = 1.0;
        for b in &basis {
            let d: f64 = b.iter().zip(&v).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-8 {
            v.iter_mut().for_each(|x| *x /= norm);
            if let Some(row) = free_rows.next() {
                h[row] = v.clone();
            }
            basis.push(v);
        }
    }
    let turn = |x: &[Complex64]| -> Vec<Complex64> {
        (0..nf * nf)
            .map(|k| {
                let (i, j) = (k / nf, k % nf);
                (0..nf).map(|l| x[at(l, j)] * h[i][l]).sum()
            })
            .collect()
    };
    let a0 = turn(&ops.a[..nf * nf]);
    let m0 = turn(&ops.m[..nf * nf]);
    let q0: Vec<f64> = (0..nf)
        .map(|i| (0..nf).map(|l| h[i][l] * ops.q[l * dim]).sum())
        .collect();
    ops.a[..nf * nf].copy_from_slice(&a0);
    ops.m[..nf * nf].copy_from_slice(&m0);
    for i in 0..nf {
        ops.q[i * dim] = q0[i];
    }
    for &j in &bridged {
        // Row j is u0_j = 0 up to round-off: write it exactly, then make it the consistency.
        for k in 0..nf {
            ops.a[at(j, k)] = Complex64::new(if k == j { 1.0 } else { 0.0 }, 0.0);
            ops.m[at(j, k)] = Complex64::new(if k == j { -1.0 } else { 0.0 }, 0.0);
        }
        ops.q[j * dim] = 0.0;
    }
    bridged
}

fn fill(ops: &mut Operators, pinned: Option<&[f64]>) {
    let nf = ops.interfaces;
    let nh = ops.harmonics;
    let dim = 2 * nh + 1;
    ops.arg.clear();
    ops.arg.extend_from_slice(&ops.p);
    ops.arg_offset.clear();
    ops.arg_offset.resize(nf * dim, 0.0);
    ops.bridged.clear();
    if !has_exact_law(ops) {
        return;
    }
    let bridged = bridge_means(ops);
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
    // A bridged clutch's predictor mean is γ (`bridge_means`), not c_lin + ε·u0.
    for &j in &bridged {
        for k in 0..nf {
            ops.arg[j * nf + k] = Complex64::new(if k == j { 1.0 } else { 0.0 }, 0.0);
        }
        ops.arg_offset[j * dim] = 0.0;
    }
    ops.bridged = bridged;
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

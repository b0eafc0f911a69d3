//! The friction Jacobian G = Δ⁺·diag(∂f/∂v)·Δ of eq. (27)-(28), (32), and the assembly of
//! J = A + M·G·P.
//!
//! The fast form: with g = ∂f/∂v sampled at N points and its real Fourier coefficients
//! g0, gs_k, gc_k up to k = 2nh (one FFT), products of sines and cosines give
//!
//! ```text
//!   G[0][0]       = g0             G[0][s n] = gs_n/2                     G[0][c n] = gc_n/2
//!   G[s m][0]     = gs_m           G[s m][s n] = (gc_|m−n| − gc_(m+n))/2
//!   G[c m][0]     = gc_m           G[s m][c n] = (gs_(m+n) + sgn(m−n)·gs_|m−n|)/2
//!                                  G[c m][s n] = (gs_(m+n) + sgn(n−m)·gs_|n−m|)/2
//!                                  G[c m][c n] = (gc_|m−n| + gc_(m+n))/2
//! ```
//!
//! with gc_0 = 2·g0. This is exact, not an approximation: for N > 4nh every frequency m + n ≤ 2nh
//! lies below N/2, where the sampled sines and cosines stay orthogonal. So the whole matrix costs
//! one FFT plus O(nh²) instead of the O(N·nh²) of eq. (27) as written ([`friction_matrix_direct`],
//! kept as the reference).

use crate::model::Operators;

/// Index of sin n in the real layout.
#[inline]
fn si(n: usize) -> usize {
    2 * n - 1
}
/// Index of cos n.
#[inline]
fn ci(n: usize) -> usize {
    2 * n
}

/// The fast friction matrix from `gh`, the coefficients of g up to harmonic 2nh
/// (length 4nh + 1, same layout). `out` is (2nh+1)² row-major.
pub fn friction_matrix_fast(gh: &[f64], nh: usize, out: &mut [f64]) {
    let dim = 2 * nh + 1;
    debug_assert!(gh.len() > 4 * nh);
    debug_assert_eq!(out.len(), dim * dim);
    let g0 = gh[0];
    // gc(k), gs(k) with gc(0) = 2·g0 and gs(0) = 0.
    let gc = |k: usize| if k == 0 { 2.0 * g0 } else { gh[2 * k] };
    let gs = |k: usize| if k == 0 { 0.0 } else { gh[2 * k - 1] };
    out[0] = g0;
    for n in 1..=nh {
        out[si(n)] = 0.5 * gs(n);
        out[ci(n)] = 0.5 * gc(n);
        out[si(n) * dim] = gs(n);
        out[ci(n) * dim] = gc(n);
    }
    for m in 1..=nh {
        let rs = si(m) * dim;
        let rc = ci(m) * dim;
        for n in 1..=nh {
            let d = m.abs_diff(n);
            let sum = m + n;
            let sgn_mn = match m.cmp(&n) {
                std::cmp::Ordering::Greater => 1.0,
                std::cmp::Ordering::Less => -1.0,
                std::cmp::Ordering::Equal => 0.0,
            };
            out[rs + si(n)] = 0.5 * (gc(d) - gc(sum));
            out[rs + ci(n)] = 0.5 * (gs(sum) + sgn_mn * gs(d));
            out[rc + si(n)] = 0.5 * (gs(sum) - sgn_mn * gs(d));
            out[rc + ci(n)] = 0.5 * (gc(d) + gc(sum));
        }
    }
}

/// Δ⁺·diag(g)·Δ as written in eq. (27)-(28): O(N·nh²). The reference for the fast form.
pub fn friction_matrix_direct(g: &[f64], nh: usize, out: &mut [f64]) {
    let dim = 2 * nh + 1;
    let samples = g.len();
    out.iter_mut().for_each(|x| *x = 0.0);
    let mut basis = vec![0.0; dim];
    for (k, &gk) in g.iter().enumerate() {
        let th = std::f64::consts::TAU * k as f64 / samples as f64;
        basis[0] = 1.0;
        for n in 1..=nh {
            let (s, c) = (n as f64 * th).sin_cos();
            basis[si(n)] = s;
            basis[ci(n)] = c;
        }
        for i in 0..dim {
            // Δ⁺ row weights: 1/N for the mean, 2/N for sin and cos.
            let wi = if i == 0 { 1.0 } else { 2.0 } / samples as f64 * basis[i] * gk;
            let row = &mut out[i * dim..(i + 1) * dim];
            for (o, b) in row.iter_mut().zip(&basis) {
                *o += wi * b;
            }
        }
    }
}

/// J = A + M·G·P, with `g_matrix` = G. `jac` is (2nh+1)² row-major.
pub fn assemble(ops: &Operators, g_matrix: &[f64], jac: &mut [f64]) {
    let nh = ops.harmonics;
    let dim = 2 * nh + 1;
    // M·G: M is block diagonal, so it mixes the (sin, cos) rows of each harmonic.
    // (M·G)[row of harmonic m] = M_m applied to the pair of rows.
    // Then ·P: P mixes the (sin, cos) columns of each harmonic.
    jac.copy_from_slice(g_matrix);
    // Rows.
    {
        let m0 = ops.m[0].re;
        for x in jac[..dim].iter_mut() {
            *x *= m0;
        }
        for m in 1..=nh {
            let o = ops.m[m];
            let (rs, rc) = (si(m) * dim, ci(m) * dim);
            for j in 0..dim {
                let s = jac[rs + j];
                let c = jac[rc + j];
                jac[rs + j] = o.re * s - o.im * c;
                jac[rc + j] = o.im * s + o.re * c;
            }
        }
    }
    // Columns: (X·P)[:, pair n] = X[:, pair n]·P_n where P_n = [[p, −q], [q, p]].
    {
        let p0 = ops.p[0].re;
        for n in 1..=nh {
            let o = ops.p[n];
            let (cs, cc) = (si(n), ci(n));
            for i in 0..dim {
                let xs = jac[i * dim + cs];
                let xc = jac[i * dim + cc];
                jac[i * dim + cs] = xs * o.re + xc * o.im;
                jac[i * dim + cc] = -xs * o.im + xc * o.re;
            }
        }
        for i in 0..dim {
            jac[i * dim] *= p0;
        }
    }
    // + A.
    jac[0] += ops.a[0].re;
    for n in 1..=nh {
        let o = ops.a[n];
        let (s, c) = (si(n), ci(n));
        jac[s * dim + s] += o.re;
        jac[s * dim + c] -= o.im;
        jac[c * dim + s] += o.im;
        jac[c * dim + c] += o.re;
    }
}

/// The reference Jacobian of eq. (27) as written: dense products, O(N·nh²) for G plus O(nh³).
pub fn jacobian_direct(ops: &Operators, g: &[f64]) -> Vec<f64> {
    let nh = ops.harmonics;
    let dim = 2 * nh + 1;
    let mut gm = vec![0.0; dim * dim];
    friction_matrix_direct(g, nh, &mut gm);
    let a = Operators::dense(&ops.a);
    let m = Operators::dense(&ops.m);
    let p = Operators::dense(&ops.p);
    let mul = |x: &[f64], y: &[f64]| {
        let mut z = vec![0.0; dim * dim];
        for i in 0..dim {
            for k in 0..dim {
                let xik = x[i * dim + k];
                if xik != 0.0 {
                    for j in 0..dim {
                        z[i * dim + j] += xik * y[k * dim + j];
                    }
                }
            }
        }
        z
    };
    let mgp = mul(&mul(&m, &gm), &p);
    mgp.iter().zip(&a).map(|(x, y)| x + y).collect()
}

//! The friction Jacobian G = Δ⁺·diag(∂f/∂v)·Δ of eq. (27)-(28), (32), and the assembly of
//! J = A + M·G·P.
//!
//! "P" here is the operator of the nonlinearity's argument, `Operators::arg`: P itself for the
//! smoothed laws, the dynamic Lagrangian's X = ε·P − M⁻¹A for the exact Coulomb laws, whose
//! "slopes" are then those of the projection, F'(λ) ([`super::dlft`]).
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
    // Entry (m, n) needs gc/gs at |m − n| and m + n. Only m = n reaches index 0 (where gc and
    // gs are special), so the row is split at n = m and read straight from `gh` elsewhere:
    // no branch per entry. gc(k) = gh[2k], gs(k) = gh[2k − 1] for k ≥ 1.
    for m in 1..=nh {
        let rs = si(m) * dim;
        let rc = ci(m) * dim;
        let mut entry = |n: usize, gcd: f64, gsd: f64, sgn_mn: f64| {
            let (gcs, gss) = (gh[2 * (m + n)], gh[2 * (m + n) - 1]);
            out[rs + si(n)] = 0.5 * (gcd - gcs);
            out[rs + ci(n)] = 0.5 * (gss + sgn_mn * gsd);
            out[rc + si(n)] = 0.5 * (gss - sgn_mn * gsd);
            out[rc + ci(n)] = 0.5 * (gcd + gcs);
        };
        for n in 1..m {
            let d = m - n;
            entry(n, gh[2 * d], gh[2 * d - 1], 1.0);
        }
        entry(m, 2.0 * g0, 0.0, 0.0);
        for n in m + 1..=nh {
            let d = n - m;
            entry(n, gh[2 * d], gh[2 * d - 1], -1.0);
        }
    }
}

/// The length of the scratch that [`jacobian_fast`] needs for nh harmonics.
pub fn jacobian_scratch_len(nh: usize) -> usize {
    2 * (4 * nh + 1)
}

/// J = A + M·G·P in one pass, written straight into `jac` (the LU buffer), from `gh`, the
/// coefficients of g = ∂f/∂v up to harmonic 2nh (as for [`friction_matrix_fast`]).
///
/// Same entries as [`friction_matrix_fast`] followed by [`assemble`], computed 2×2 block by
/// 2×2 block: J_mn = M_m·G_mn·P_n (+ A_m on the diagonal). The products with M or P are
/// skipped where the model has M = 1 (simplified, Den Hartog, Duffing) or P = 1 (the
/// torsional systems), which is exact. `scratch` has [`jacobian_scratch_len`] entries.
pub fn jacobian_fast(ops: &Operators, gh: &[f64], scratch: &mut [f64], jac: &mut [f64]) {
    jacobian_fast_strided(ops, gh, scratch, jac, 2 * ops.harmonics + 1)
}

/// [`jacobian_fast`] into rows of stride `ld` ≥ 2nh + 1 (entry (i, j) at `jac[i·ld + j]`), the
/// padded layout of [`crate::linalg::lu_factor_strided`]. Padding entries are not written.
pub fn jacobian_fast_strided(
    ops: &Operators,
    gh: &[f64],
    scratch: &mut [f64],
    jac: &mut [f64],
    ld: usize,
) {
    let nh = ops.harmonics;
    let one = |z: &rustfft::num_complex::Complex64| z.re == 1.0 && z.im == 0.0;
    let m_one = ops.m[1..].iter().all(one);
    let p_one = ops.arg[1..].iter().all(one);
    match (m_one, p_one) {
        (true, true) => jacobian_blocks::<false, false>(ops, gh, nh, scratch, jac, ld),
        (true, false) => jacobian_blocks::<false, true>(ops, gh, nh, scratch, jac, ld),
        (false, true) => jacobian_blocks::<true, false>(ops, gh, nh, scratch, jac, ld),
        (false, false) => jacobian_blocks::<true, true>(ops, gh, nh, scratch, jac, ld),
    }
}

#[inline(always)]
fn jacobian_blocks<const USE_M: bool, const USE_P: bool>(
    ops: &Operators,
    gh: &[f64],
    nh: usize,
    scratch: &mut [f64],
    jac: &mut [f64],
    ld: usize,
) {
    let dim = 2 * nh + 1;
    let k = 2 * nh;
    assert!(
        ld >= dim
            && gh.len() > 4 * nh
            && jac.len() >= (dim - 1) * ld + dim
            && scratch.len() >= 2 * (2 * k + 1)
    );
    // gc and gs over j = −2nh..=2nh: gc even, gs odd (sgn(j)·gs_|j|), so the sign factors of
    // the block formulas become plain indexing. gc_0 = 2·g0, gs_0 = 0.
    let (gce, gso) = scratch.split_at_mut(2 * k + 1);
    gce[k] = 2.0 * gh[0];
    gso[k] = 0.0;
    for j in 1..=k {
        gce[k + j] = gh[2 * j];
        gce[k - j] = gh[2 * j];
        gso[k + j] = gh[2 * j - 1];
        gso[k - j] = -gh[2 * j - 1];
    }
    let m0 = ops.m[0].re;
    let p0 = ops.arg[0].re;
    // Row 0: m0·[g0, gs_n/2, gc_n/2]·P.
    jac[0] = m0 * gh[0] * p0 + ops.a[0].re;
    for n in 1..=nh {
        let x = 0.5 * m0 * gso[k + n];
        let y = 0.5 * m0 * gce[k + n];
        let (xs, xc) = if USE_P {
            let p = ops.arg[n];
            (x * p.re + y * p.im, -x * p.im + y * p.re)
        } else {
            (x, y)
        };
        jac[si(n)] = xs;
        jac[ci(n)] = xc;
    }
    for m in 1..=nh {
        let (rs, rc) = (si(m) * ld, ci(m) * ld);
        let mm = ops.m[m];
        // Column 0: M_m·[gs_m, gc_m]·p0.
        let (s, c) = (gso[k + m], gce[k + m]);
        let (s, c) = if USE_M {
            (mm.re * s - mm.im * c, mm.im * s + mm.re * c)
        } else {
            (s, c)
        };
        jac[rs] = s * p0;
        jac[rc] = c * p0;
        for n in 1..=nh {
            let (gd_c, gd_s) = (gce[k + m - n], gso[k + m - n]);
            let (gp_c, gp_s) = (gce[k + m + n], gso[k + m + n]);
            let ss = 0.5 * (gd_c - gp_c);
            let sc = 0.5 * (gp_s + gd_s);
            let cs = 0.5 * (gp_s - gd_s);
            let cc = 0.5 * (gd_c + gp_c);
            let (x00, x01, x10, x11) = if USE_M {
                (
                    mm.re * ss - mm.im * cs,
                    mm.re * sc - mm.im * cc,
                    mm.im * ss + mm.re * cs,
                    mm.im * sc + mm.re * cc,
                )
            } else {
                (ss, sc, cs, cc)
            };
            let (y00, y01, y10, y11) = if USE_P {
                let p = ops.arg[n];
                (
                    x00 * p.re + x01 * p.im,
                    -x00 * p.im + x01 * p.re,
                    x10 * p.re + x11 * p.im,
                    -x10 * p.im + x11 * p.re,
                )
            } else {
                (x00, x01, x10, x11)
            };
            jac[rs + si(n)] = y00;
            jac[rs + ci(n)] = y01;
            jac[rc + si(n)] = y10;
            jac[rc + ci(n)] = y11;
        }
        let a = ops.a[m];
        jac[rs + si(m)] += a.re;
        jac[rs + ci(m)] -= a.im;
        jac[rc + si(m)] += a.im;
        jac[rc + ci(m)] += a.re;
    }
}

/// J = A + M·G·P for nf interfaces (a network), into rows of stride `ld`: block (i, j) of
/// (2nh+1)² is A_ij + Σ_k M_ik·G_k·P_kj, with G_k the friction matrix of interface k from
/// `gh_all` (nf rows of the 4nh + 1 coefficients of ∂f_k/∂v_k, as [`friction_matrix_fast`]
/// takes them). Blocks of M and P that vanish at every harmonic are skipped (a network has
/// P = 1 and M diagonal but at n = 0). `tmp` is resized to 2·(2nh+1)².
pub fn jacobian_interfaces(
    ops: &Operators,
    gh_all: &[f64],
    tmp: &mut Vec<f64>,
    jac: &mut [f64],
    ld: usize,
) {
    let nf = ops.interfaces;
    let nh = ops.harmonics;
    let d = 2 * nh + 1;
    let total = nf * d;
    let gl = 4 * nh + 1;
    tmp.resize(2 * d * d, 0.0);
    for row in 0..total {
        jac[row * ld..row * ld + total]
            .iter_mut()
            .for_each(|x| *x = 0.0);
    }
    let at = |n: usize, i: usize, j: usize| (n * nf + i) * nf + j;
    let nonzero = |op: &[rustfft::num_complex::Complex64], i: usize, j: usize| {
        (0..=nh).any(|n| op[at(n, i, j)].norm_sqr() != 0.0)
    };
    let one = rustfft::num_complex::Complex64::new(1.0, 0.0);
    let identity = |op: &[rustfft::num_complex::Complex64], i: usize, j: usize| {
        (0..=nh).all(|n| op[at(n, i, j)] == one)
    };
    for k in 0..nf {
        let (g, x) = tmp.split_at_mut(d * d);
        friction_matrix_fast(&gh_all[k * gl..(k + 1) * gl], nh, g);
        for j in (0..nf).filter(|&j| nonzero(&ops.arg, k, j)) {
            // X = G_k·P_kj: P mixes the (sin, cos) columns of each harmonic. A network has
            // P = 1 (X = G, exactly), so the product is skipped there.
            let plain = identity(&ops.arg, k, j);
            if !plain {
                x.copy_from_slice(g);
                let p0 = ops.arg[at(0, k, j)].re;
                for r in 0..d {
                    x[r * d] *= p0;
                    for n in 1..=nh {
                        let o = ops.arg[at(n, k, j)];
                        let (xs, xc) = (x[r * d + si(n)], x[r * d + ci(n)]);
                        x[r * d + si(n)] = xs * o.re + xc * o.im;
                        x[r * d + ci(n)] = -xs * o.im + xc * o.re;
                    }
                }
            }
            let x: &[f64] = if plain { g } else { x };
            for i in (0..nf).filter(|&i| nonzero(&ops.m, i, k)) {
                // Block (i, j) += M_ik·X: M mixes the (sin, cos) rows of each harmonic.
                let m0 = ops.m[at(0, i, k)].re;
                let (r0, c0) = (i * d, j * d);
                if m0 != 0.0 {
                    for col in 0..d {
                        jac[r0 * ld + c0 + col] += m0 * x[col];
                    }
                }
                for n in 1..=nh {
                    let o = ops.m[at(n, i, k)];
                    if o.norm_sqr() == 0.0 {
                        continue;
                    }
                    let (rs, rc) = ((r0 + si(n)) * ld + c0, (r0 + ci(n)) * ld + c0);
                    if o.im == 0.0 {
                        // A real M_n (a network's capacities): the rows scale apart, the same
                        // sums less the terms 0·x (the sign of a zero aside).
                        for col in 0..d {
                            jac[rs + col] += o.re * x[si(n) * d + col];
                            jac[rc + col] += o.re * x[ci(n) * d + col];
                        }
                        continue;
                    }
                    for col in 0..d {
                        let (s, c) = (x[si(n) * d + col], x[ci(n) * d + col]);
                        jac[rs + col] += o.re * s - o.im * c;
                        jac[rc + col] += o.im * s + o.re * c;
                    }
                }
            }
        }
    }
    for i in 0..nf {
        for j in 0..nf {
            let (r0, c0) = (i * d, j * d);
            jac[r0 * ld + c0] += ops.a[at(0, i, j)].re;
            for n in 1..=nh {
                let o = ops.a[at(n, i, j)];
                let (s, c) = (si(n), ci(n));
                jac[(r0 + s) * ld + c0 + s] += o.re;
                jac[(r0 + s) * ld + c0 + c] -= o.im;
                jac[(r0 + c) * ld + c0 + s] += o.im;
                jac[(r0 + c) * ld + c0 + c] += o.re;
            }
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
        let p0 = ops.arg[0].re;
        for n in 1..=nh {
            let o = ops.arg[n];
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
    let p = Operators::dense(&ops.arg);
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

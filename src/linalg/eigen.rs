//! Eigenvalues of a small dense real matrix (no eigenvectors): Householder reduction to upper
//! Hessenberg form, then the Francis implicit double-shift QR iteration restricted to the
//! active block (EISPACK's `orthes` and `hqr`, as in Numerical Recipes §11.5-11.6).
//!
//! Why not nalgebra's `Schur`: it accumulates Q, which Hill's method does not need (it wants
//! the spectrum only), and it has no exceptional shifts nor, without Q, an iteration limit.
//! Here only the active block is updated, along contiguous rows: on the 75 × 75 Hill matrices
//! of the paper's case 0.60 ms against 1.01 ms for `Schur::try_new` (0.66 ms for nalgebra's
//! Q-free path), measured 2026-12-14 on the 2-vCPU Xeon of BENCHMARKS.md. A matrix on which
//! the iteration stalls (30 sweeps for one eigenvalue, after two exceptional shifts) returns
//! `None`, and the caller falls back to the Schur form.

use rustfft::num_complex::Complex64;

/// The most QR sweeps spent on one eigenvalue (or pair) before giving up.
const MAX_SWEEPS: usize = 30;

/// All eigenvalues of the row-major n × n matrix `a` (destroyed), or `None` where the QR
/// iteration does not converge.
pub fn eigenvalues(a: &mut [f64], n: usize) -> Option<Vec<Complex64>> {
    assert_eq!(a.len(), n * n, "a is n x n");
    if n == 0 {
        return Some(Vec::new());
    }
    hessenberg(a, n, None);
    hqr(a, n)
}

/// A real matrix A reduced to upper Hessenberg form H = Qᵀ·A·Q, Q kept as its reflectors:
/// the eigenvalues come from H, and an eigenvector by inverse iteration on H, O(n²) per
/// eigenvalue where a dense complex LU of A − λI costs O(n³).
pub struct Hessenberg {
    n: usize,
    h: Vec<f64>,
    /// (m, u, h): the reflector I − u·uᵀ/h acting on rows and columns m.., in order.
    reflectors: Reflectors,
    /// max |a_ij| of A, the scale of the inverse iteration's shift.
    scale: f64,
}

impl Hessenberg {
    /// The reduction of the row-major n × n `a`.
    pub fn new(mut a: Vec<f64>, n: usize) -> Hessenberg {
        assert_eq!(a.len(), n * n, "a is n x n");
        let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
        let mut reflectors = Vec::new();
        hessenberg(&mut a, n, Some(&mut reflectors));
        Hessenberg {
            n,
            h: a,
            reflectors,
            scale,
        }
    }

    /// All eigenvalues of A, or `None` where the QR iteration does not converge.
    pub fn eigenvalues(&self) -> Option<Vec<Complex64>> {
        if self.n == 0 {
            return Some(Vec::new());
        }
        hqr(&mut self.h.clone(), self.n)
    }

    /// The unit eigenvector of A for the (approximate) eigenvalue `l`: two steps of inverse
    /// iteration on H with l shifted by 1e-10·max|a_ij| (so that H − σI is not exactly
    /// singular), mapped back by Q. `None` where the iteration breaks down.
    pub fn eigenvector(&self, l: Complex64) -> Option<Vec<Complex64>> {
        let n = self.n;
        let sigma = l + Complex64::new(1e-10 * self.scale, 1e-10 * self.scale);
        // LU of H − σI with partial pivoting between neighbouring rows (the only candidates
        // in a Hessenberg matrix): row k+1 loses its entry in column k.
        let mut c: Vec<Complex64> = self.h.iter().map(|&x| Complex64::new(x, 0.0)).collect();
        for i in 0..n {
            c[i * n + i] -= sigma;
        }
        let mut swapped = vec![false; n];
        let mut multiplier = vec![Complex64::new(0.0, 0.0); n];
        for k in 0..n.saturating_sub(1) {
            if c[(k + 1) * n + k].norm() > c[k * n + k].norm() {
                for j in k..n {
                    c.swap(k * n + j, (k + 1) * n + j);
                }
                swapped[k] = true;
            }
            let pivot = c[k * n + k];
            if pivot.norm() == 0.0 {
                return None;
            }
            let m = c[(k + 1) * n + k] / pivot;
            multiplier[k] = m;
            for j in k + 1..n {
                let ckj = c[k * n + j];
                c[(k + 1) * n + j] -= m * ckj;
            }
        }
        // A start with no special structure, so it has a component along any eigenvector.
        let mut w: Vec<Complex64> = (0..n)
            .map(|i| Complex64::new(1.0 + 0.37 * (i as f64).sin(), 0.21 * (i as f64 * 1.7).cos()))
            .collect();
        for _ in 0..2 {
            for k in 0..n.saturating_sub(1) {
                if swapped[k] {
                    w.swap(k, k + 1);
                }
                let wk = w[k];
                w[k + 1] -= multiplier[k] * wk;
            }
            for i in (0..n).rev() {
                let mut x = w[i];
                for j in i + 1..n {
                    x -= c[i * n + j] * w[j];
                }
                w[i] = x / c[i * n + i];
            }
            let norm = w.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            if !(norm.is_finite() && norm > 0.0) {
                return None;
            }
            w.iter_mut().for_each(|z| *z /= norm);
        }
        // v = Q·w = P_1·P_2 ⋯ P_k·w: the last reflector first.
        for (m, u, h) in self.reflectors.iter().rev() {
            let d: Complex64 = u
                .iter()
                .zip(&w[*m..])
                .map(|(a, b)| b * *a)
                .sum::<Complex64>()
                / *h;
            for (x, a) in w[*m..].iter_mut().zip(u) {
                *x -= d * *a;
            }
        }
        Some(w)
    }
}

/// The reflectors of a Hessenberg reduction: (first row m, u[m..], h).
type Reflectors = Vec<(usize, Vec<f64>, f64)>;

/// Reduces `a` to upper Hessenberg form by Householder reflections (similarity transforms,
/// so the eigenvalues are kept), zeroing what lies below the subdiagonal; the reflectors go
/// to `keep` where it is given. Compiled for AVX2 + FMA where the CPU has both (the same
/// operations, in wider registers).
fn hessenberg(a: &mut [f64], n: usize, keep: Option<&mut Reflectors>) {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { hessenberg_avx2(a, n, keep) };
    }
    hessenberg_body(a, n, keep)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn hessenberg_avx2(a: &mut [f64], n: usize, keep: Option<&mut Reflectors>) {
    hessenberg_body(a, n, keep)
}

#[inline(always)]
fn hessenberg_body(a: &mut [f64], n: usize, mut keep: Option<&mut Reflectors>) {
    let mut u = vec![0.0; n];
    let mut f = vec![0.0; n];
    for m in 1..n.saturating_sub(1) {
        let scale: f64 = (m..n).map(|i| a[i * n + m - 1].abs()).sum();
        if scale == 0.0 {
            continue;
        }
        let mut h = 0.0;
        for i in m..n {
            u[i] = a[i * n + m - 1] / scale;
            h += u[i] * u[i];
        }
        let g = -h.sqrt().copysign(u[m]);
        h -= u[m] * g;
        u[m] -= g;
        // (I − u·uᵀ/h)·A, columns m.. (column m − 1 is set below): f = uᵀA/h row by row,
        // then the rank-one update, both along contiguous rows.
        f[m..].iter_mut().for_each(|x| *x = 0.0);
        for i in m..n {
            let ui = u[i];
            for (fj, aij) in f[m..].iter_mut().zip(&a[i * n + m..(i + 1) * n]) {
                *fj += ui * aij;
            }
        }
        for i in m..n {
            let c = u[i] / h;
            for (aij, fj) in a[i * n + m..(i + 1) * n].iter_mut().zip(&f[m..]) {
                *aij -= c * fj;
            }
        }
        // A·(I − u·uᵀ/h), every row; each row's dot product in four partial sums, so that
        // it is not one chain of dependent additions.
        for i in 0..n {
            let row = &mut a[i * n + m..(i + 1) * n];
            let mut part = [0.0f64; 4];
            let (body, tail) = row.split_at(row.len() - row.len() % 4);
            for (x4, y4) in body.chunks_exact(4).zip(u[m..].chunks_exact(4)) {
                for l in 0..4 {
                    part[l] += x4[l] * y4[l];
                }
            }
            let mut dot = (part[0] + part[1]) + (part[2] + part[3]);
            for (x, y) in tail.iter().zip(&u[m + body.len()..]) {
                dot += x * y;
            }
            let d = dot / h;
            for (x, y) in row.iter_mut().zip(&u[m..]) {
                *x -= d * y;
            }
        }
        a[m * n + m - 1] = scale * g;
        for i in m + 1..n {
            a[i * n + m - 1] = 0.0;
        }
        if let Some(k) = keep.as_deref_mut() {
            k.push((m, u[m..].to_vec(), h));
        }
    }
}

/// The eigenvalues of the upper Hessenberg `a` (destroyed) by the double-shift QR iteration.
/// Compiled for AVX2 + FMA where the CPU has both, as [`hessenberg`].
fn hqr(a: &mut [f64], n: usize) -> Option<Vec<Complex64>> {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { hqr_avx2(a, n) };
    }
    hqr_body(a, n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn hqr_avx2(a: &mut [f64], n: usize) -> Option<Vec<Complex64>> {
    hqr_body(a, n)
}

#[inline(always)]
#[allow(clippy::many_single_char_names)]
fn hqr_body(a: &mut [f64], n: usize) -> Option<Vec<Complex64>> {
    let at = |i: isize, j: isize| (i as usize) * n + j as usize;
    let mut wr = vec![0.0; n];
    let mut wi = vec![0.0; n];
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += a[i * n + j].abs();
        }
    }
    let mut nn = n as isize - 1;
    let mut t = 0.0;
    let (mut p, mut q, mut r) = (0.0f64, 0.0f64, 0.0f64);
    while nn >= 0 {
        let mut its = 0;
        loop {
            // The lowest l with a negligible subdiagonal a[l][l−1] (l = 0: none).
            let mut l = nn;
            while l >= 1 {
                let mut s = a[at(l - 1, l - 1)].abs() + a[at(l, l)].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[at(l, l - 1)].abs() + s == s {
                    a[at(l, l - 1)] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[at(nn, nn)];
            if l == nn {
                // One real root.
                wr[nn as usize] = x + t;
                wi[nn as usize] = 0.0;
                nn -= 1;
                break;
            }
            let mut y = a[at(nn - 1, nn - 1)];
            let mut w = a[at(nn, nn - 1)] * a[at(nn - 1, nn)];
            if l == nn - 1 {
                // Two roots: the 2 × 2 block's.
                p = 0.5 * (y - x);
                q = p * p + w;
                let mut z = q.abs().sqrt();
                x += t;
                let (i, k) = ((nn - 1) as usize, nn as usize);
                if q >= 0.0 {
                    z = p + z.copysign(p);
                    wr[i] = x + z;
                    wr[k] = if z != 0.0 { x - w / z } else { x + z };
                    wi[i] = 0.0;
                    wi[k] = 0.0;
                } else {
                    wr[i] = x + p;
                    wr[k] = x + p;
                    wi[i] = -z;
                    wi[k] = z;
                }
                nn -= 2;
                break;
            }
            if its == MAX_SWEEPS {
                return None;
            }
            if its == 10 || its == 20 {
                // An exceptional shift, for the rare cycles of the standard one.
                t += x;
                for i in 0..=nn {
                    a[at(i, i)] -= x;
                }
                let s = a[at(nn, nn - 1)].abs() + a[at(nn - 1, nn - 2)].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            its += 1;
            // The shift, and the lowest m where two consecutive subdiagonals are small.
            let mut m = nn - 2;
            while m >= l {
                let z = a[at(m, m)];
                let rr = x - z;
                let ss = y - z;
                p = (rr * ss - w) / a[at(m + 1, m)] + a[at(m, m + 1)];
                q = a[at(m + 1, m + 1)] - z - rr - ss;
                r = a[at(m + 2, m + 1)];
                let s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if m == l {
                    break;
                }
                let u = a[at(m, m - 1)].abs() * (q.abs() + r.abs());
                let v = p.abs() * (a[at(m - 1, m - 1)].abs() + z.abs() + a[at(m + 1, m + 1)].abs());
                if u + v == v {
                    break;
                }
                m -= 1;
            }
            for i in m + 2..=nn {
                a[at(i, i - 2)] = 0.0;
                if i != m + 2 {
                    a[at(i, i - 3)] = 0.0;
                }
            }
            // The double QR step on rows l..=nn and columns m..=nn.
            let mut k = m;
            while k < nn {
                if k != m {
                    p = a[at(k, k - 1)];
                    q = a[at(k + 1, k - 1)];
                    r = if k != nn - 1 {
                        a[at(k + 2, k - 1)]
                    } else {
                        0.0
                    };
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                let s = (p * p + q * q + r * r).sqrt().copysign(p);
                if s != 0.0 {
                    if k == m {
                        if l != m {
                            a[at(k, k - 1)] = -a[at(k, k - 1)];
                        }
                    } else {
                        a[at(k, k - 1)] = -s * x;
                    }
                    p += s;
                    x = p / s;
                    y = q / s;
                    let z = r / s;
                    q /= p;
                    r /= p;
                    // Rows k, k+1 (and k+2), columns k..=nn: three contiguous row slices.
                    let (ku, nu) = (k as usize, nn as usize);
                    let (head, tail) = a.split_at_mut((ku + 1) * n);
                    let row0 = &mut head[ku * n + ku..ku * n + nu + 1];
                    if k != nn - 1 {
                        let (mid, low) = tail.split_at_mut(n);
                        let row1 = &mut mid[ku..nu + 1];
                        let row2 = &mut low[ku..nu + 1];
                        for ((a0, a1), a2) in row0.iter_mut().zip(row1).zip(row2) {
                            let pp = *a0 + q * *a1 + r * *a2;
                            *a2 -= pp * z;
                            *a1 -= pp * y;
                            *a0 -= pp * x;
                        }
                    } else {
                        let row1 = &mut tail[ku..nu + 1];
                        for (a0, a1) in row0.iter_mut().zip(row1) {
                            let pp = *a0 + q * *a1;
                            *a1 -= pp * y;
                            *a0 -= pp * x;
                        }
                    }
                    let mmin = if nn < k + 3 { nn } else { k + 3 };
                    for i in l as usize..=mmin as usize {
                        let row = &mut a[i * n + ku..i * n + ku + 3.min(n - ku)];
                        let mut pp = x * row[0] + y * row[1];
                        if k != nn - 1 {
                            pp += z * row[2];
                            row[2] -= pp * r;
                        }
                        row[1] -= pp * q;
                        row[0] -= pp;
                    }
                }
                k += 1;
            }
        }
    }
    Some(
        wr.into_iter()
            .zip(wi)
            .map(|(re, im)| Complex64::new(re, im))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::random_matrix as random;
    use nalgebra::DMatrix;

    /// Every eigenvalue of `a` within `tol` of one of `b`, and the other way round.
    fn same_spectrum(a: &[Complex64], b: &[Complex64], tol: f64) -> bool {
        let near = |x: &Complex64, ys: &[Complex64]| ys.iter().any(|y| (x - y).norm() <= tol);
        a.len() == b.len() && a.iter().all(|x| near(x, b)) && b.iter().all(|y| near(y, a))
    }

    /// Against nalgebra's real Schur form, on random matrices of the sizes Hill's method
    /// builds (2·(2nh+1) and 3·(2nh+1)). Both are backward stable: the spectra agree to
    /// ~n·ε·‖A‖ times the eigenvalues' condition, which stays below 1e-9 for these.
    #[test]
    fn agrees_with_the_schur_form_on_random_matrices() {
        for (n, seed) in [(3, 1), (7, 2), (10, 3), (26, 4), (39, 5), (75, 6), (100, 7)] {
            let a = random(n, seed);
            let m = DMatrix::from_row_slice(n, n, &a);
            let reference: Vec<Complex64> = nalgebra::linalg::Schur::new(m)
                .complex_eigenvalues()
                .iter()
                .copied()
                .collect();
            let mut work = a.clone();
            let ours = eigenvalues(&mut work, n).expect("converges");
            assert!(
                same_spectrum(&ours, &reference, 1e-9),
                "n = {n}: {ours:?} vs {reference:?}"
            );
        }
    }

    /// Eigenvectors by inverse iteration on H, mapped back by Q: A·v = λ·v to round-off for
    /// every eigenvalue of random matrices (real and complex λ), ‖v‖ = 1. The residual of
    /// two inverse steps from a shift 1e-10·max|a| away is ~1e-10·‖A‖; 1e-8 bounds it.
    #[test]
    fn eigenvectors_satisfy_the_eigen_equation() {
        for (n, seed) in [(5, 11), (26, 12), (75, 13)] {
            let a = random(n, seed);
            let hess = Hessenberg::new(a.clone(), n);
            let eig = hess.eigenvalues().unwrap();
            assert!(
                eig.iter().any(|l| l.im.abs() > 1e-3),
                "a complex pair is tested"
            );
            for l in eig {
                let v = hess.eigenvector(l).unwrap();
                let norm = v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
                assert!((norm - 1.0).abs() < 1e-12);
                let r = (0..n)
                    .map(|i| {
                        let av: Complex64 = (0..n).map(|j| v[j] * a[i * n + j]).sum();
                        (av - l * v[i]).norm_sqr()
                    })
                    .sum::<f64>()
                    .sqrt();
                assert!(r < 1e-8, "n = {n}, λ = {l}: |Av − λv| = {r:e}");
            }
        }
    }

    /// Known spectra: a block diagonal of rotations (±i·ω and a real decay) hidden by a
    /// similarity transform, a triangular matrix, and the empty and 1 × 1 cases.
    #[test]
    fn finds_known_spectra() {
        // diag(−0.5, [[−0.1, 2], [−2, −0.1]], [[0, 3], [−3, 0]]) under S = I + 0.3·R.
        let n = 5;
        let mut d = vec![0.0; n * n];
        d[0] = -0.5;
        d[n + 1] = -0.1;
        d[n + 2] = 2.0;
        d[2 * n + 1] = -2.0;
        d[2 * n + 2] = -0.1;
        d[3 * n + 4] = 3.0;
        d[4 * n + 3] = -3.0;
        let s = DMatrix::from_row_slice(n, n, &random(n, 9)) * 0.3 + DMatrix::identity(n, n);
        let a = &s * DMatrix::from_row_slice(n, n, &d) * s.try_inverse().unwrap();
        let mut work: Vec<f64> = a.transpose().as_slice().to_vec();
        let ours = eigenvalues(&mut work, n).unwrap();
        let expected = [
            Complex64::new(-0.5, 0.0),
            Complex64::new(-0.1, 2.0),
            Complex64::new(-0.1, -2.0),
            Complex64::new(0.0, 3.0),
            Complex64::new(0.0, -3.0),
        ];
        assert!(same_spectrum(&ours, &expected, 1e-12), "{ours:?}");
        // Upper triangular: the diagonal.
        let mut tri = vec![1.0, 5.0, -2.0, 0.0, 2.5, 7.0, 0.0, 0.0, -4.0];
        let e = eigenvalues(&mut tri, 3).unwrap();
        let diag = [2.5, 1.0, -4.0].map(|x| Complex64::new(x, 0.0));
        assert!(same_spectrum(&e, &diag, 1e-14), "{e:?}");
        assert_eq!(eigenvalues(&mut [], 0), Some(vec![]));
        assert_eq!(
            eigenvalues(&mut [4.0], 1),
            Some(vec![Complex64::new(4.0, 0.0)])
        );
    }
}

//! A small dense LU with partial pivoting, in place, allocation-free: the (2nh+1)-square
//! Newton systems are too small for a general-purpose library to pay off per call.
//!
//! The factorisation also works on rows with a stride `ld` ≥ n ([`padded_stride`] rounds n up
//! to a multiple of four, so rows start on 32-byte boundaries relative to the buffer).
//! Padding entries may hold anything and are never read. The Newton hot path assembles its
//! Jacobian straight into such a buffer, the point's own LU storage.

/// The padded row stride for an n×n matrix in [`lu_factor_strided`]:
/// n rounded up to a multiple of four.
pub fn padded_stride(n: usize) -> usize {
    n.div_ceil(4) * 4
}

/// Factors `a` (n×n, row-major) in place as P·A = L·U; `piv` receives the row order.
/// Returns false when a pivot is zero or not finite (singular to working precision).
pub fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    assert!(
        a.len() >= n * n && piv.len() >= n,
        "lu_factor: buffers too short for n = {n}"
    );
    lu_factor_generic(a, n, n, piv)
}

/// [`lu_factor`] on rows of stride `ld` (entry (i, j) at `a[i·ld + j]`).
///
/// An explicit AVX2 kernel (whole four-lane row updates at fixed column offsets in the
/// padded layout) was measured against this code at n = 25 and was 20 % slower: the small
/// factorisation is bound by the pivot search and the dependency from one column to the
/// next, not by the width of the row updates (see BENCHMARKS.md).
pub fn lu_factor_strided(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> bool {
    assert!(
        ld >= n && a.len() >= n.saturating_sub(1) * ld + n && piv.len() >= n,
        "lu_factor_strided: buffers too short for n = {n}, ld = {ld}"
    );
    lu_factor_generic(a, n, ld, piv)
}

/// Whether the running CPU has AVX2 (cached by the standard library after the first call).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Pivot search, row swap and the test for singularity, shared by both builds. Returns the
/// reciprocal pivot, or None when singular.
#[inline(always)]
fn pivot(
    a: &mut [f64],
    n: usize,
    ld: usize,
    k: usize,
    tiny: f64,
    piv: &mut [usize],
) -> Option<f64> {
    let mut p = k;
    let mut best = a[k * ld + k].abs();
    for i in k + 1..n {
        let v = a[i * ld + k].abs();
        if v > best {
            best = v;
            p = i;
        }
    }
    if best.is_nan() || best <= tiny {
        return None;
    }
    if p != k {
        let (top, bottom) = a.split_at_mut(p * ld);
        top[k * ld..k * ld + n].swap_with_slice(&mut bottom[..n]);
        piv.swap(k, p);
    }
    Some(1.0 / a[k * ld + k])
}

/// The largest |a_ij| (zero or non-finite: singular), and the pivot threshold from it.
#[inline(always)]
fn start(a: &[f64], n: usize, ld: usize, piv: &mut [usize]) -> Option<f64> {
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    let mut scale = 0.0f64;
    for i in 0..n {
        for &x in &a[i * ld..i * ld + n] {
            let v = x.abs();
            // NaN compares false: caught by the finiteness test below through `bad`.
            scale = if v > scale || v.is_nan() { v } else { scale };
        }
    }
    (scale.is_finite() && scale > 0.0).then_some(scale * 1e-300)
}

fn lu_factor_generic(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> bool {
    let Some(tiny) = start(a, n, ld, piv) else {
        return false;
    };
    for k in 0..n {
        let Some(inv) = pivot(a, n, ld, k, tiny, piv) else {
            return false;
        };
        let (top, bottom) = a.split_at_mut((k + 1) * ld);
        let row_k = &top[k * ld + k + 1..k * ld + n];
        for i in 0..n - k - 1 {
            let row_i = &mut bottom[i * ld..i * ld + n];
            let l = row_i[k] * inv;
            row_i[k] = l;
            if l != 0.0 {
                for (x, u) in row_i[k + 1..].iter_mut().zip(row_k) {
                    *x -= l * u;
                }
            }
        }
    }
    true
}

/// Solves A·x = b with the factors of [`lu_factor`]; `x` receives the solution.
pub fn lu_solve(lu: &[f64], n: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
    lu_solve_strided(lu, n, n, piv, b, x)
}

/// [`lu_solve`] for factors of [`lu_factor_strided`] with row stride `ld`.
pub fn lu_solve_strided(lu: &[f64], n: usize, ld: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
    let x = &mut x[..n];
    for (xi, &p) in x.iter_mut().zip(&piv[..n]) {
        *xi = b[p];
    }
    for i in 1..n {
        let row = &lu[i * ld..i * ld + i];
        let s: f64 = row.iter().zip(&x[..i]).map(|(l, y)| l * y).sum();
        x[i] -= s;
    }
    for i in (0..n).rev() {
        let row = &lu[i * ld + i + 1..i * ld + n];
        let s: f64 = row.iter().zip(&x[i + 1..]).map(|(u, y)| u * y).sum();
        x[i] = (x[i] - s) / lu[i * ld + i];
    }
}

/// ‖x‖₂.
#[inline]
pub fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_random_system() {
        let n = 25;
        let mut a: Vec<f64> = (0..n * n)
            .map(|i| (((i * 2_654_435_761usize) % 1000) as f64) / 500.0 - 1.0)
            .collect();
        let a0 = a.clone();
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 3.0).collect();
        let mut piv = vec![0; n];
        assert!(lu_factor(&mut a, n, &mut piv));
        let mut x = vec![0.0; n];
        lu_solve(&a, n, &piv, &b, &mut x);
        for i in 0..n {
            let r: f64 = (0..n).map(|j| a0[i * n + j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-10, "row {i}: {r}");
        }
    }

    #[test]
    fn strided_and_plain_factors_agree() {
        // The padded AVX2 path and the plain one do the same operations in the same order:
        // their factors and solutions are equal to rounding (here: bitwise, no FMA).
        for n in [1, 2, 3, 5, 8, 13, 25, 49] {
            let a: Vec<f64> = (0..n * n)
                .map(|i| (((i * 2_654_435_761usize) % 1000) as f64) / 500.0 - 1.0)
                .collect();
            let ld = padded_stride(n);
            let mut s = vec![f64::NAN; n * ld];
            for i in 0..n {
                s[i * ld..i * ld + n].copy_from_slice(&a[i * n..i * n + n]);
            }
            let mut p = a.clone();
            let (mut pp, mut ps) = (vec![0; n], vec![0; n]);
            assert!(lu_factor(&mut p, n, &mut pp));
            assert!(lu_factor_strided(&mut s, n, ld, &mut ps));
            assert_eq!(pp, ps, "n = {n}");
            for i in 0..n {
                assert_eq!(
                    &p[i * n..i * n + n],
                    &s[i * ld..i * ld + n],
                    "n = {n}, row {i}"
                );
            }
            let b: Vec<f64> = (0..n).map(|i| i as f64 - 3.0).collect();
            let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
            lu_solve(&p, n, &pp, &b, &mut x);
            lu_solve_strided(&s, n, ld, &ps, &b, &mut y);
            assert_eq!(x, y);
        }
    }

    #[test]
    fn refuses_a_singular_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 4.0];
        let mut piv = vec![0; 2];
        assert!(!lu_factor(&mut a, 2, &mut piv));
    }
}

//! A small dense LU with partial pivoting, in place, allocation-free: the (2nh+1)-square
//! Newton systems are too small for a general-purpose library to pay off per call.

/// Factors `a` (n×n, row-major) in place as P·A = L·U; `piv` receives the row order.
/// Returns false when a pivot is zero or not finite (singular to working precision).
pub fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    debug_assert_eq!(a.len(), n * n);
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    let mut scale = 0.0f64;
    for x in a.iter() {
        scale = scale.max(x.abs());
    }
    if !scale.is_finite() || scale == 0.0 {
        return false;
    }
    let tiny = scale * 1e-300;
    for k in 0..n {
        // Pivot: the largest |a[i][k]| for i >= k.
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best.is_nan() || best <= tiny {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            piv.swap(k, p);
        }
        let inv = 1.0 / a[k * n + k];
        let (top, bottom) = a.split_at_mut((k + 1) * n);
        let row_k = &top[k * n..k * n + n];
        for i in 0..n - k - 1 {
            let row_i = &mut bottom[i * n..i * n + n];
            let l = row_i[k] * inv;
            row_i[k] = l;
            if l != 0.0 {
                for j in k + 1..n {
                    row_i[j] -= l * row_k[j];
                }
            }
        }
    }
    true
}

/// Solves A·x = b with the factors of [`lu_factor`]; `x` receives the solution.
pub fn lu_solve(lu: &[f64], n: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
    for i in 0..n {
        x[i] = b[piv[i]];
    }
    for i in 0..n {
        let mut s = x[i];
        for j in 0..i {
            s -= lu[i * n + j] * x[j];
        }
        x[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for j in i + 1..n {
            s -= lu[i * n + j] * x[j];
        }
        x[i] = s / lu[i * n + i];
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
    fn refuses_a_singular_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 4.0];
        let mut piv = vec![0; 2];
        assert!(!lu_factor(&mut a, 2, &mut piv));
    }
}

//! A small dense LU with partial pivoting, in place, allocation-free: the (2nh+1)-square
//! Newton systems are too small for a general-purpose library to pay off per call.
//!
//! The factorisation also works on rows with a stride `ld` ≥ n ([`padded_stride`] rounds n up
//! to a multiple of four, so rows start on 32-byte boundaries relative to the buffer).
//! Padding entries may hold anything and are never read. The Newton hot path assembles its
//! Jacobian straight into such a buffer, the point's own LU storage.
//!
//! [`eigen`] holds the eigenvalue routine of Hill's method.

pub mod eigen;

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
/// Where `ld` is a multiple of four and the CPU has AVX2 and FMA, an explicit kernel runs:
/// whole four-lane row updates x ← x − l·u with fused multiply-adds over the padded rows (the
/// first vector masked so that the L part of a row is left alone), and the pivot search for
/// column k + 1 fused into the update of column k, so no separate strided pass over the
/// column is made. It zeroes the padding entries j ∈ [n, ld) of every row (so that whole
/// vectors can be read there); otherwise padding may hold anything. Its factors differ from
/// the plain code's by rounding only (one rounding per update instead of two).
pub fn lu_factor_strided(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> bool {
    assert!(
        ld >= n && a.len() >= n.saturating_sub(1) * ld + n && piv.len() >= n,
        "lu_factor_strided: buffers too short for n = {n}, ld = {ld}"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if ld % 4 == 0 && a.len() >= n * ld && avx2_fma() {
            // SAFETY: AVX2 and FMA are present (checked just above); the buffer holds n whole
            // rows of ld entries (checked), which is every address the kernel touches.
            return unsafe { lu_factor_avx2::<false>(a, n, ld, piv) };
        }
    }
    lu_factor_generic(a, n, ld, piv)
}

/// [`lu_factor_strided`] for a matrix with many exact zeros below the diagonal, such as a
/// network's Newton system (its interfaces couple only through the per-harmonic blocks of A
/// and the mean row, so the rows of one interface stay zero in another's columns until
/// elimination fills them). The AVX2 kernel (`lu_factor_avx2_pairs`) skips the rows whose
/// multipliers are exactly zero (which changes nothing: x − 0·u = x, as the plain code does)
/// and eliminates two columns per pass over the rows; its factors equal
/// [`lu_factor_strided`]'s bit for bit. Workload (i) (dim 50): 37 % fewer instructions in
/// its factorisations (callgrind, 2026-12-23). The dense systems of one interface keep
/// [`lu_factor_strided`], whose timings the built-in cases were tuned with.
pub fn lu_factor_strided_sparse(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> bool {
    assert!(
        ld >= n && a.len() >= n.saturating_sub(1) * ld + n && piv.len() >= n,
        "lu_factor_strided_sparse: buffers too short for n = {n}, ld = {ld}"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if ld % 4 == 0 && a.len() >= n * ld && avx2_fma() {
            // SAFETY: as in `lu_factor_strided`.
            return unsafe { lu_factor_avx2_pairs(a, n, ld, piv) };
        }
    }
    lu_factor_generic(a, n, ld, piv)
}

/// Whether the running CPU has AVX2 and FMA (cached by the standard library).
#[cfg(target_arch = "x86_64")]
#[inline]
pub(crate) fn avx2_fma() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// The AVX2 + FMA factorisation of [`lu_factor_strided`] (ld a multiple of 4, n·ld entries);
/// `SKIP_ZEROS`: leave the rows with a zero multiplier alone ([`lu_factor_strided_sparse`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lu_factor_avx2<const SKIP_ZEROS: bool>(
    a: &mut [f64],
    n: usize,
    ld: usize,
    piv: &mut [usize],
) -> bool {
    use std::arch::x86_64::*;
    let nv = ld / 4;
    let base = a.as_mut_ptr();
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    // Zero the padding; the largest |a_ij| and a NaN test, in whole vectors with independent
    // accumulators per row (a single running max would be a chain of max latencies).
    let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let mut big = [_mm256_setzero_pd(); 4];
    let mut bad = _mm256_setzero_pd();
    for (i, row) in a[..n * ld].chunks_exact_mut(ld).enumerate() {
        row[n..].fill(0.0);
        let acc = &mut big[i % 4];
        for v in 0..nv {
            let x = _mm256_loadu_pd(row.as_ptr().add(4 * v));
            *acc = _mm256_max_pd(*acc, _mm256_and_pd(x, abs_mask));
            bad = _mm256_or_pd(bad, _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x));
        }
    }
    let big = _mm256_max_pd(_mm256_max_pd(big[0], big[1]), _mm256_max_pd(big[2], big[3]));
    let mut lanes = [0.0f64; 4];
    _mm256_storeu_pd(lanes.as_mut_ptr(), big);
    let scale = lanes.iter().fold(0.0f64, |m, &v| m.max(v));
    // Infinite entries make the scale infinite; NaN ones set `bad`.
    if _mm256_movemask_pd(bad) != 0 || !(scale > 0.0 && scale.is_finite()) {
        return false;
    }
    let tiny = scale * 1e-300;
    // The pivot of column 0; later columns' pivots are found while their column is updated.
    let (mut best_row, mut best) = (0, a[0].abs());
    for i in 1..n {
        let v = a[i * ld].abs();
        if v > best {
            best = v;
            best_row = i;
        }
    }
    let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
    for k in 0..n {
        // NaN-safe: a NaN pivot fails this test too.
        if best.is_nan() || best <= tiny {
            return false;
        }
        if best_row != k {
            let (rk, rp) = (base.add(k * ld), base.add(best_row * ld));
            for v in 0..nv {
                let x = _mm256_loadu_pd(rk.add(4 * v));
                let y = _mm256_loadu_pd(rp.add(4 * v));
                _mm256_storeu_pd(rk.add(4 * v), y);
                _mm256_storeu_pd(rp.add(4 * v), x);
            }
            piv.swap(k, best_row);
        }
        let row_k = base.add(k * ld);
        let inv = 1.0 / *row_k.add(k);
        // Row k's U part from the vector holding column k + 1 on; the lanes at j ≤ k (its
        // L part and the pivot) are masked to zero, so they leave the rows below unchanged.
        let v0 = (k + 1) / 4;
        let first = _mm256_add_pd(lane, _mm256_set1_pd((4 * v0) as f64));
        let keep = _mm256_cmp_pd::<_CMP_GT_OQ>(first, _mm256_set1_pd(k as f64));
        // Where column k lies in that vector, the multiplier is blended in there: a scalar
        // store into a vector the next column loads whole would stall store forwarding.
        let at_k = _mm256_cmp_pd::<_CMP_EQ_OQ>(first, _mm256_set1_pd(k as f64));
        let k_in_first = 4 * v0 <= k;
        let u0 = _mm256_and_pd(_mm256_loadu_pd(row_k.add(4 * v0)), keep);
        let next = k + 1;
        best = -1.0;
        best_row = next;
        for i in next..n {
            let row_i = base.add(i * ld);
            let l = *row_i.add(k) * inv;
            if SKIP_ZEROS && l == 0.0 {
                // Nothing to subtract: only the pivot search for column k + 1 visits the row.
                if next < n {
                    let c = (*row_i.add(next)).abs();
                    if c > best {
                        best = c;
                        best_row = i;
                    }
                }
                continue;
            }
            let lv = _mm256_set1_pd(l);
            let x = _mm256_loadu_pd(row_i.add(4 * v0));
            let x = _mm256_blendv_pd(_mm256_fnmadd_pd(lv, u0, x), lv, at_k);
            _mm256_storeu_pd(row_i.add(4 * v0), x);
            for v in v0 + 1..nv {
                let u = _mm256_loadu_pd(row_k.add(4 * v));
                let x = _mm256_loadu_pd(row_i.add(4 * v));
                _mm256_storeu_pd(row_i.add(4 * v), _mm256_fnmadd_pd(lv, u, x));
            }
            if !k_in_first {
                // Column k closes the previous vector, which no later column loads whole.
                *row_i.add(k) = l;
            }
            if next < n {
                let c = (*row_i.add(next)).abs();
                if c > best {
                    best = c;
                    best_row = i;
                }
            }
        }
    }
    true
}

/// [`lu_factor_avx2`] with zero multipliers skipped and the eliminations taken two columns
/// at a time: column k's multipliers and column k + 1's update first (a scalar pass that also
/// finds the pivot of k + 1), row k + 1's update, then one pass over the rows below that
/// subtracts both steps, x ← (x − l₁·u₁) − l₂·u₂ by two fused multiply-adds in that order.
/// Every entry sees the same roundings in the same order as one column at a time, and the
/// pivots are the same (the first largest entry of each updated column), so the factors
/// equal [`lu_factor_avx2`]'s bit for bit; but each row is loaded and stored once per two
/// columns, which is what bounds a rank-one update (two loads and a store per fused
/// multiply-add).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lu_factor_avx2_pairs(a: &mut [f64], n: usize, ld: usize, piv: &mut [usize]) -> bool {
    use std::arch::x86_64::*;
    let nv = ld / 4;
    let base = a.as_mut_ptr();
    for (i, p) in piv.iter_mut().enumerate().take(n) {
        *p = i;
    }
    let abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
    let mut big = [_mm256_setzero_pd(); 4];
    let mut bad = _mm256_setzero_pd();
    for (i, row) in a[..n * ld].chunks_exact_mut(ld).enumerate() {
        row[n..].fill(0.0);
        let acc = &mut big[i % 4];
        for v in 0..nv {
            let x = _mm256_loadu_pd(row.as_ptr().add(4 * v));
            *acc = _mm256_max_pd(*acc, _mm256_and_pd(x, abs_mask));
            bad = _mm256_or_pd(bad, _mm256_cmp_pd::<_CMP_UNORD_Q>(x, x));
        }
    }
    let big = _mm256_max_pd(_mm256_max_pd(big[0], big[1]), _mm256_max_pd(big[2], big[3]));
    let mut lanes = [0.0f64; 4];
    _mm256_storeu_pd(lanes.as_mut_ptr(), big);
    let scale = lanes.iter().fold(0.0f64, |m, &v| m.max(v));
    if _mm256_movemask_pd(bad) != 0 || !(scale > 0.0 && scale.is_finite()) {
        return false;
    }
    let tiny = scale * 1e-300;
    let at = |i: usize, j: usize| base.add(i * ld + j);
    let swap_rows = |r: usize, s: usize| {
        let (rr, rs) = (base.add(r * ld), base.add(s * ld));
        for v in 0..nv {
            let x = _mm256_loadu_pd(rr.add(4 * v));
            let y = _mm256_loadu_pd(rs.add(4 * v));
            _mm256_storeu_pd(rr.add(4 * v), y);
            _mm256_storeu_pd(rs.add(4 * v), x);
        }
    };
    let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
    let mut k = 0;
    while k < n {
        // The pivot of column k (up to date): its first largest entry.
        let (mut best, mut p) = (-1.0f64, k);
        for i in k..n {
            let v = (*at(i, k)).abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best.is_nan() || best <= tiny {
            return false;
        }
        if p != k {
            swap_rows(k, p);
            piv.swap(k, p);
        }
        if k + 1 == n {
            break;
        }
        let k1 = k + 1;
        let inv1 = 1.0 / *at(k, k);
        // Column k's multipliers; column k + 1 updated by step k, and its pivot.
        let u1_next = *at(k, k1);
        let (mut best, mut p) = (-1.0f64, k1);
        for i in k1..n {
            let l = *at(i, k) * inv1;
            *at(i, k) = l;
            let x = (-l).mul_add(u1_next, *at(i, k1));
            *at(i, k1) = x;
            let c = x.abs();
            if c > best {
                best = c;
                p = i;
            }
        }
        if best.is_nan() || best <= tiny {
            return false;
        }
        if p != k1 {
            swap_rows(k1, p);
            piv.swap(k1, p);
        }
        // Columns ≥ k + 2 from the vector holding column k + 2 on; lanes below it are kept.
        let v0 = (k + 2) / 4;
        let first = _mm256_add_pd(lane, _mm256_set1_pd((4 * v0) as f64));
        let keep = _mm256_cmp_pd::<_CMP_GT_OQ>(first, _mm256_set1_pd(k1 as f64));
        let at_k1 = _mm256_cmp_pd::<_CMP_EQ_OQ>(first, _mm256_set1_pd(k1 as f64));
        let k1_in_first = 4 * v0 <= k1;
        let (row_k, row_k1) = (at(k, 0), at(k1, 0));
        // Row k + 1 by step k.
        let l1v = _mm256_set1_pd(*row_k1.add(k));
        if !(*row_k1.add(k) == 0.0) {
            for v in v0..nv {
                let u = _mm256_loadu_pd(row_k.add(4 * v));
                let x = _mm256_loadu_pd(row_k1.add(4 * v));
                let y = _mm256_fnmadd_pd(l1v, u, x);
                let y = if v == v0 {
                    _mm256_blendv_pd(x, y, keep)
                } else {
                    y
                };
                _mm256_storeu_pd(row_k1.add(4 * v), y);
            }
        }
        let inv2 = 1.0 / *row_k1.add(k1);
        for i in k + 2..n {
            let row_i = at(i, 0);
            let l1 = *row_i.add(k);
            let l2 = *row_i.add(k1) * inv2;
            if l1 == 0.0 && l2 == 0.0 {
                continue;
            }
            let (l1v, l2v) = (_mm256_set1_pd(l1), _mm256_set1_pd(l2));
            let x = _mm256_loadu_pd(row_i.add(4 * v0));
            let y = _mm256_fnmadd_pd(
                l2v,
                _mm256_loadu_pd(row_k1.add(4 * v0)),
                _mm256_fnmadd_pd(l1v, _mm256_loadu_pd(row_k.add(4 * v0)), x),
            );
            let y = _mm256_blendv_pd(_mm256_blendv_pd(x, y, keep), l2v, at_k1);
            _mm256_storeu_pd(row_i.add(4 * v0), y);
            for v in v0 + 1..nv {
                let x = _mm256_loadu_pd(row_i.add(4 * v));
                let y = _mm256_fnmadd_pd(
                    l2v,
                    _mm256_loadu_pd(row_k1.add(4 * v)),
                    _mm256_fnmadd_pd(l1v, _mm256_loadu_pd(row_k.add(4 * v)), x),
                );
                _mm256_storeu_pd(row_i.add(4 * v), y);
            }
            if !k1_in_first {
                *row_i.add(k1) = l2;
            }
        }
        k += 2;
    }
    true
}

/// Whether the running CPU has AVX2 (cached by the standard library after the first call).
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn avx2() -> bool {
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
///
/// Where the AVX2 factorisation made the factors (ld a multiple of four, padding zeroed) and
/// n ≤ 64, the substitutions run as four-lane dot products over whole rows: the unknowns not
/// yet found are held at zero, so the entries of the other triangle contribute nothing.
pub fn lu_solve_strided(lu: &[f64], n: usize, ld: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if ld % 4 == 0 && n <= SOLVE_MAX && lu.len() >= n * ld && avx2_fma() {
            // SAFETY: AVX2 and FMA are present (checked); the factors hold n rows of ld
            // entries (checked) and the kernel reads no further.
            unsafe { lu_solve_avx2(lu, n, ld, piv, b, x) };
            return;
        }
    }
    lu_solve_generic(lu, n, ld, piv, b, x)
}

/// The largest n [`lu_solve_avx2`] serves (its work vectors live on the stack).
#[cfg(target_arch = "x86_64")]
const SOLVE_MAX: usize = 64;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lu_solve_avx2(lu: &[f64], n: usize, ld: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
    use std::arch::x86_64::*;
    // Blocks of four rows. A block's products with the blocks already solved are four
    // independent vector dot products (no dependency chain through the unknowns just found);
    // then its 4×4 triangle is solved in registers and stored as one vector, so the next
    // blocks' vector loads of it are forwarded from that store.
    #[inline(always)]
    unsafe fn hsum4(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> __m256d {
        // (Σa, Σb, Σc, Σd) as one vector.
        let ab = _mm256_hadd_pd(a, b);
        let cd = _mm256_hadd_pd(c, d);
        let lo = _mm256_permute2f128_pd::<0x20>(ab, cd);
        let hi = _mm256_permute2f128_pd::<0x31>(ab, cd);
        _mm256_add_pd(lo, hi)
    }
    let nb = n.div_ceil(4);
    let mut y = [0.0f64; SOLVE_MAX + 4];
    let mut z = [0.0f64; SOLVE_MAX + 4];
    let base = lu.as_ptr();
    // Rows past n (in the last block) read as zero rows with a unit diagonal.
    let row = |i: usize| {
        if i < n {
            base.add(i * ld)
        } else {
            std::ptr::null()
        }
    };
    let entry = |i: usize, j: usize| {
        if i < n && j < n {
            *base.add(i * ld + j)
        } else {
            0.0
        }
    };
    // Rows r0..r0 + 4 times the unknowns in vectors `vectors`: four sums.
    let block_dots = |r0: usize, vectors: std::ops::Range<usize>, x: &[f64]| -> [f64; 4] {
        let mut acc = [_mm256_setzero_pd(); 4];
        for (q, a) in acc.iter_mut().enumerate() {
            let p = row(r0 + q);
            if p.is_null() {
                continue;
            }
            for v in vectors.clone() {
                *a = _mm256_fmadd_pd(
                    _mm256_loadu_pd(p.add(4 * v)),
                    _mm256_loadu_pd(x.as_ptr().add(4 * v)),
                    *a,
                );
            }
        }
        let mut t = [0.0f64; 4];
        _mm256_storeu_pd(t.as_mut_ptr(), hsum4(acc[0], acc[1], acc[2], acc[3]));
        t
    };
    for blk in 0..nb {
        let r0 = 4 * blk;
        let mut t = block_dots(r0, 0..blk, &y);
        for (q, tq) in t.iter_mut().enumerate() {
            let i = r0 + q;
            *tq = if i < n { b[piv[i]] - *tq } else { 0.0 };
        }
        // Unit lower 4×4 triangle.
        let y0 = t[0];
        let y1 = t[1] - entry(r0 + 1, r0) * y0;
        let y2 = t[2] - entry(r0 + 2, r0) * y0 - entry(r0 + 2, r0 + 1) * y1;
        let y3 =
            t[3] - entry(r0 + 3, r0) * y0 - entry(r0 + 3, r0 + 1) * y1 - entry(r0 + 3, r0 + 2) * y2;
        _mm256_storeu_pd(y.as_mut_ptr().add(r0), _mm256_set_pd(y3, y2, y1, y0));
    }
    for blk in (0..nb).rev() {
        let r0 = 4 * blk;
        let mut t = block_dots(r0, blk + 1..nb, &z);
        let d = |q: usize| {
            if r0 + q < n {
                entry(r0 + q, r0 + q)
            } else {
                1.0
            }
        };
        let mut inv = [0.0f64; 4];
        _mm256_storeu_pd(
            inv.as_mut_ptr(),
            _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_set_pd(d(3), d(2), d(1), d(0))),
        );
        for (q, tq) in t.iter_mut().enumerate() {
            *tq = y[r0 + q] - *tq;
        }
        // Upper 4×4 triangle.
        let z3 = t[3] * inv[3];
        let z2 = (t[2] - entry(r0 + 2, r0 + 3) * z3) * inv[2];
        let z1 = (t[1] - entry(r0 + 1, r0 + 2) * z2 - entry(r0 + 1, r0 + 3) * z3) * inv[1];
        let z0 = (t[0] - entry(r0, r0 + 1) * z1 - entry(r0, r0 + 2) * z2 - entry(r0, r0 + 3) * z3)
            * inv[0];
        _mm256_storeu_pd(z.as_mut_ptr().add(r0), _mm256_set_pd(z3, z2, z1, z0));
    }
    x[..n].copy_from_slice(&z[..n]);
}

fn lu_solve_generic(lu: &[f64], n: usize, ld: usize, piv: &[usize], b: &[f64], x: &mut [f64]) {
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

/// Entries uniform in [−1, 1) from a 64-bit LCG (Knuth's MMIX constants): a well
/// conditioned random matrix (a linear index formula such as (i·c mod m) gives matrices
/// whose rows are arithmetic progressions: singular, and useless for comparing roundings).
/// Shared by the LU and eigenvalue tests.
#[cfg(test)]
pub(crate) fn random_matrix(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..n * n)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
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
        // The padded path (the AVX2 + FMA kernel where the CPU has it) and the plain one pick
        // the same pivots and differ by rounding only: the FMA kernel rounds each update once
        // instead of twice, so factors and solutions agree to a few ulps of growth-bounded
        // quantities (1e-12 relative is 10⁴ ulps: ample for n ≤ 49, and far below any
        // algorithmic difference, which would show at O(1)).
        for n in [1, 2, 3, 4, 5, 7, 8, 9, 13, 16, 25, 31, 49] {
            let a = random_matrix(n, n as u64);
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
            let big = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for i in 0..n {
                for j in 0..n {
                    let (x, y) = (p[i * n + j], s[i * ld + j]);
                    assert!(
                        (x - y).abs() <= 1e-12 * big,
                        "n = {n}, ({i}, {j}): {x} vs {y}"
                    );
                }
            }
            let b: Vec<f64> = (0..n).map(|i| i as f64 - 3.0).collect();
            let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
            lu_solve(&p, n, &pp, &b, &mut x);
            lu_solve_strided(&s, n, ld, &ps, &b, &mut y);
            for i in 0..n {
                let r: f64 = (0..n).map(|j| a[i * n + j] * y[j]).sum::<f64>() - b[i];
                assert!(r.abs() < 1e-10, "n = {n}, row {i}: residual {r}");
                assert!((x[i] - y[i]).abs() <= 1e-10 * (1.0 + x[i].abs()), "n = {n}");
            }
        }
    }

    #[test]
    fn the_sparse_factorisation_equals_the_dense_one() {
        // Two interfaces' worth of a network's Newton system: dense diagonal blocks, the
        // off-diagonal blocks zero but for a 2×2 block per harmonic and a mean row. Skipping
        // the zero multipliers changes nothing: the same pivots and factors, bit for bit.
        let (d, nf) = (25, 2);
        let n = d * nf;
        let mut a = random_matrix(n, 7);
        for i in 0..n {
            for j in 0..n {
                let (bi, bj) = (i / d, j / d);
                let (ri, rj) = (i % d, j % d);
                let same_harmonic = ri.div_ceil(2) == rj.div_ceil(2);
                if bi != bj && !same_harmonic && ri != 0 {
                    a[i * n + j] = 0.0;
                }
            }
        }
        let ld = padded_stride(n);
        let mut dense = vec![0.0; n * ld];
        for i in 0..n {
            dense[i * ld..i * ld + n].copy_from_slice(&a[i * n..i * n + n]);
        }
        same_factors(&dense, n, ld);
        // Dense matrices of odd and even sizes too (the pairs of columns and a last one).
        for n in [1, 2, 3, 4, 5, 8, 13, 25, 31, 49] {
            let a = random_matrix(n, 100 + n as u64);
            let ld = padded_stride(n);
            let mut m = vec![0.0; n * ld];
            for i in 0..n {
                m[i * ld..i * ld + n].copy_from_slice(&a[i * n..i * n + n]);
            }
            same_factors(&m, n, ld);
        }
    }

    /// The factors of `lu_factor_strided` and `lu_factor_strided_sparse` of `a`: the same
    /// pivots and entries, bit for bit (== compares -0 and 0 equal, which is all that may
    /// differ).
    fn same_factors(a: &[f64], n: usize, ld: usize) {
        let (mut dense, mut sparse) = (a.to_vec(), a.to_vec());
        let (mut pd, mut ps) = (vec![0; n], vec![0; n]);
        assert!(lu_factor_strided(&mut dense, n, ld, &mut pd));
        assert!(lu_factor_strided_sparse(&mut sparse, n, ld, &mut ps));
        assert_eq!(pd, ps, "n = {n}");
        for (e, (x, y)) in dense.iter().zip(&sparse).enumerate() {
            assert!(x == y, "n = {n}, entry {e}: {x} against {y}");
        }
    }

    #[test]
    fn strided_factors_reproduce_the_matrix() {
        // P·A = L·U entry by entry, for the padded path with garbage (NaN) in the padding, on
        // a matrix whose pivots move (small diagonal): the fused pivot search must find the
        // largest entry of each column.
        for n in [6, 12, 25, 32] {
            let a: Vec<f64> = (0..n * n)
                .map(|i| {
                    let (r, c) = (i / n, i % n);
                    let v = (((i * 40_503usize) % 977) as f64) / 488.0 - 1.0;
                    if r == c {
                        1e-3 * v
                    } else {
                        v
                    }
                })
                .collect();
            let ld = padded_stride(n);
            let mut s = vec![f64::NAN; n * ld];
            for i in 0..n {
                s[i * ld..i * ld + n].copy_from_slice(&a[i * n..i * n + n]);
            }
            let mut piv = vec![0; n];
            assert!(lu_factor_strided(&mut s, n, ld, &mut piv));
            for i in 0..n {
                for j in 0..n {
                    let lu: f64 = (0..=i.min(j))
                        .map(|k| {
                            let l = if k == i { 1.0 } else { s[i * ld + k] };
                            l * s[k * ld + j]
                        })
                        .sum();
                    let want = a[piv[i] * n + j];
                    assert!(
                        (lu - want).abs() < 1e-12,
                        "n = {n}, ({i}, {j}): {lu} vs {want}"
                    );
                }
                // Partial pivoting: every multiplier is at most 1 in magnitude.
                for k in 0..i {
                    assert!(s[i * ld + k].abs() <= 1.0, "n = {n}, l({i}, {k})");
                }
            }
        }
    }

    #[test]
    fn refuses_a_singular_matrix() {
        let mut a = vec![1.0, 2.0, 2.0, 4.0];
        let mut piv = vec![0; 2];
        assert!(!lu_factor(&mut a, 2, &mut piv));
    }
}

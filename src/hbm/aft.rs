//! The alternating frequency-time (AFT) transforms of eq. (22) with rustfft: a real signal of N
//! samples as one complex FFT of N/2, split per harmonic (see [`Aft`]).
//!
//! Δ maps coefficients (a0, a1 = sin, a2 = cos, ...) to N samples at τ_k = k·P/N; Δ⁺ is the
//! exact discrete projection (1/N for the mean, 2/N for the sin and cos rows), which equals
//! (ΔᵀΔ)⁻¹Δᵀ because the sampled sin/cos columns are orthogonal for n < N/2. No pseudo-inverse
//! is computed numerically.

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// FFT plans for one N, made once and shared; each thread keeps its own [`AftScratch`].
///
/// A real signal of N = 2M samples is transformed as the M-point complex signal
/// z_m = x_2m + i·x_2m+1 (one complex FFT of half the length), with the even/odd split
/// undone per harmonic. Only the harmonics 0..=nh are formed or read, so the split costs
/// O(nh) instead of O(N) (a general real FFT does it for all N/2 bins, and that pass was an
/// eighth of a Newton iteration).
#[derive(Clone)]
pub struct Aft {
    /// N, the samples per period.
    pub samples: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
    /// e^{+2πik/N}, k = 0..M.
    twiddles: Vec<Complex64>,
}

impl std::fmt::Debug for Aft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Aft {{ samples: {} }}", self.samples)
    }
}

/// Per-thread buffers of an [`Aft`], so that no transform allocates.
pub struct AftScratch {
    /// The half-length complex signal / spectrum of `analyze`, M entries.
    half: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl Aft {
    /// Plans for N samples; N must be even (the settings allow powers of two only).
    ///
    /// Plans are made once per N and process: every evaluator, Newton and column workspace
    /// (one per thread and segment, several per sweep) shares them, since planning an FFT
    /// costs as much as many transforms.
    pub fn new(samples: usize) -> Aft {
        use std::collections::HashMap;
        use std::sync::{Mutex, OnceLock};
        static PLANS: OnceLock<Mutex<HashMap<usize, Aft>>> = OnceLock::new();
        let plans = PLANS.get_or_init(|| Mutex::new(HashMap::new()));
        // A poisoned lock only means another thread panicked while planning: plan afresh.
        if let Ok(mut map) = plans.lock() {
            return map
                .entry(samples)
                .or_insert_with(|| Aft::plan(samples))
                .clone();
        }
        Aft::plan(samples)
    }

    fn plan(samples: usize) -> Aft {
        assert!(
            samples >= 2 && samples % 2 == 0,
            "the AFT needs an even number of samples, got {samples}"
        );
        let m = samples / 2;
        let mut planner = FftPlanner::<f64>::new();
        let twiddles = (0..=m)
            .map(|k| Complex64::from_polar(1.0, std::f64::consts::TAU * k as f64 / samples as f64))
            .collect();
        Aft {
            samples,
            forward: planner.plan_fft_forward(m),
            inverse: planner.plan_fft_inverse(m),
            twiddles,
        }
    }

    /// Fresh buffers for this N's transforms, one set per thread.
    pub fn scratch(&self) -> AftScratch {
        let m = self.samples / 2;
        let len = self
            .forward
            .get_inplace_scratch_len()
            .max(self.inverse.get_inplace_scratch_len());
        AftScratch {
            half: vec![Complex64::new(0.0, 0.0); m],
            scratch: vec![Complex64::new(0.0, 0.0); len],
        }
    }

    /// x = Δ·coeffs: samples of a0 + Σ a_{2n−1} sin(nθ_k) + a_{2n} cos(nθ_k), θ_k = 2πk/N.
    ///
    /// With the Hermitian spectrum X_n = (a_{2n} − i·a_{2n−1})/2 (X_0 = a0), x_j = Σ X_k e^{ijθ_k}
    /// over all N bins; its even and odd samples are z_m = x_2m + i·x_2m+1 = IFFT_M(Z) with
    /// Z_k = (X_k + X̄_{M−k}) + i·e^{2πik/N}·(X_k − X̄_{M−k}). X_k vanishes above nh, so Z_k is
    /// nonzero only for k ≤ nh (the X_k terms) and k ≥ M − nh (the X̄_{M−k} terms). The
    /// transform runs in place in `out`, viewed as M complex numbers.
    pub fn synthesize(&self, coeffs: &[f64], out: &mut [f64], ws: &mut AftScratch) {
        let nh = (coeffs.len() - 1) / 2;
        let m = self.samples / 2;
        let half = as_complex_mut(&mut out[..self.samples]);
        let xk = |k: usize| -> Complex64 {
            if k == 0 {
                Complex64::new(coeffs[0], 0.0)
            } else if k <= nh {
                Complex64::new(0.5 * coeffs[2 * k], -0.5 * coeffs[2 * k - 1])
            } else {
                Complex64::new(0.0, 0.0)
            }
        };
        // (a + b) + i·w·(a − b) for a = X_k, b = X̄_{M−k}, w = e^{2πik/N}.
        let z = |a: Complex64, b: Complex64, w: Complex64| {
            let d = a - b;
            let wd = Complex64::new(w.re * d.re - w.im * d.im, w.re * d.im + w.im * d.re);
            Complex64::new(a.re + b.re - wd.im, a.im + b.im + wd.re)
        };
        if 2 * nh < m {
            half.fill(Complex64::new(0.0, 0.0));
            for k in 0..=nh {
                half[k] = z(xk(k), Complex64::new(0.0, 0.0), self.twiddles[k]);
            }
            for k in m - nh..m {
                half[k] = z(Complex64::new(0.0, 0.0), xk(m - k).conj(), self.twiddles[k]);
            }
        } else {
            for (k, h) in half.iter_mut().enumerate() {
                *h = z(xk(k), xk(m - k).conj(), self.twiddles[k]);
            }
        }
        self.inverse.process_with_scratch(half, &mut ws.scratch);
    }

    /// coeffs = Δ⁺·x for harmonics 0..=nh (coeffs has length 2nh + 1).
    ///
    /// Z = FFT_M(z), z_m = x_2m + i·x_2m+1; then X_k = E_k + e^{−2πik/N}·O_k with
    /// E_k = (Z_k + Z̄_{M−k})/2, O_k = (Z_k − Z̄_{M−k})/(2i), for k = 0..=nh only.
    pub fn analyze(&self, x: &[f64], coeffs: &mut [f64], ws: &mut AftScratch) {
        let nh = (coeffs.len() - 1) / 2;
        let m = self.samples / 2;
        let half = &mut ws.half;
        half.copy_from_slice(as_complex(&x[..self.samples]));
        self.forward.process_with_scratch(half, &mut ws.scratch);
        let inv_n = 1.0 / self.samples as f64;
        // X_k·(2/N) from Z_k and Z_{M−k} (k = 0 pairs Z_0 with itself).
        let bin = |k: usize| -> Complex64 {
            let a = half[k];
            let b = half[if k == 0 { 0 } else { m - k }].conj();
            let (e, d) = (a + b, a - b);
            // o = d/(2i) = −i·d/2; X = e/2 + w̄·o with w = e^{2πik/N}.
            let o = Complex64::new(0.5 * d.im, -0.5 * d.re);
            let w = self.twiddles[k];
            Complex64::new(
                0.5 * e.re + w.re * o.re + w.im * o.im,
                0.5 * e.im + w.re * o.im - w.im * o.re,
            )
        };
        coeffs[0] = bin(0).re * inv_n;
        for n in 1..=nh.min(m - 1) {
            let z = bin(n);
            coeffs[2 * n - 1] = -2.0 * z.im * inv_n;
            coeffs[2 * n] = 2.0 * z.re * inv_n;
        }
    }
}

/// `x` (even length) as complex numbers (re, im) = (x_2m, x_2m+1).
fn as_complex(x: &[f64]) -> &[Complex64] {
    assert!(x.len() % 2 == 0);
    // SAFETY: Complex64 is #[repr(C)] { re: f64, im: f64 }: two f64 with f64's alignment, so
    // an even-length f64 slice is a valid slice of half as many Complex64, over the same
    // memory and lifetime.
    unsafe { std::slice::from_raw_parts(x.as_ptr().cast::<Complex64>(), x.len() / 2) }
}

/// [`as_complex`] for a mutable slice.
fn as_complex_mut(x: &mut [f64]) -> &mut [Complex64] {
    assert!(x.len() % 2 == 0);
    // SAFETY: as in `as_complex`; the borrow of `x` is held by the result.
    unsafe { std::slice::from_raw_parts_mut(x.as_mut_ptr().cast::<Complex64>(), x.len() / 2) }
}

/// Direct (O(N·nh)) synthesis, the reference for tests and the shape of the WGSL kernel.
pub fn synthesize_direct(coeffs: &[f64], samples: usize, out: &mut [f64]) {
    let nh = (coeffs.len() - 1) / 2;
    for (k, o) in out.iter_mut().enumerate().take(samples) {
        let th = std::f64::consts::TAU * k as f64 / samples as f64;
        let mut s = coeffs[0];
        for n in 1..=nh {
            let (sn, cn) = (n as f64 * th).sin_cos();
            s += coeffs[2 * n - 1] * sn + coeffs[2 * n] * cn;
        }
        *o = s;
    }
}

/// Direct projection Δ⁺·x, the reference for tests.
pub fn analyze_direct(x: &[f64], coeffs: &mut [f64]) {
    let nh = (coeffs.len() - 1) / 2;
    let samples = x.len();
    let inv_n = 1.0 / samples as f64;
    coeffs.iter_mut().for_each(|c| *c = 0.0);
    for (k, &xk) in x.iter().enumerate() {
        let th = std::f64::consts::TAU * k as f64 / samples as f64;
        coeffs[0] += xk * inv_n;
        for n in 1..=nh {
            let (sn, cn) = (n as f64 * th).sin_cos();
            coeffs[2 * n - 1] += 2.0 * inv_n * xk * sn;
            coeffs[2 * n] += 2.0 * inv_n * xk * cn;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_length_transforms_match_the_direct_sums_for_several_sizes() {
        // Pruned (2nh < N/2) and full-band (2nh ≥ N/2, every bin formed) paths. The direct
        // sums add 2nh + 1 terms with sin_cos rounding, so their error grows with Σ|a|:
        // 1e-12·(1 + Σ|a|) is round-off of either form.
        for (n, nh) in [
            (8usize, 1usize),
            (16, 7),
            (64, 3),
            (256, 12),
            (1024, 24),
            (1024, 200),
        ] {
            let coeffs: Vec<f64> = (0..2 * nh + 1)
                .map(|i| ((i * 7919 + n) % 13) as f64 * 0.1 - 0.6)
                .collect();
            let aft = Aft::new(n);
            let mut ws = aft.scratch();
            let tol = 1e-12 * (1.0 + coeffs.iter().map(|c| c.abs()).sum::<f64>());
            let (mut x, mut xd) = (vec![0.0; n], vec![0.0; n]);
            aft.synthesize(&coeffs, &mut x, &mut ws);
            synthesize_direct(&coeffs, n, &mut xd);
            for (a, b) in x.iter().zip(&xd) {
                assert!((a - b).abs() < tol, "N = {n}, nh = {nh}: {a} vs {b}");
            }
            // A signal with content above nh too: the projection keeps harmonics 0..=nh of it.
            let y: Vec<f64> = (0..n)
                .map(|k| {
                    x[k] + 0.3 * (std::f64::consts::TAU * ((nh + 1) * k) as f64 / n as f64).cos()
                })
                .collect();
            let (mut c, mut cd) = (vec![0.0; 2 * nh + 1], vec![0.0; 2 * nh + 1]);
            aft.analyze(&y, &mut c, &mut ws);
            analyze_direct(&y, &mut cd);
            for (a, b) in c.iter().zip(&cd) {
                assert!((a - b).abs() < tol, "N = {n}, nh = {nh}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn fft_and_direct_forms_agree() {
        let nh = 12;
        let n = 256;
        let coeffs: Vec<f64> = (0..2 * nh + 1)
            .map(|i| ((i * 7919) % 13) as f64 * 0.1 - 0.6)
            .collect();
        let aft = Aft::new(n);
        let mut ws = aft.scratch();
        let mut x = vec![0.0; n];
        let mut xd = vec![0.0; n];
        aft.synthesize(&coeffs, &mut x, &mut ws);
        synthesize_direct(&coeffs, n, &mut xd);
        for (a, b) in x.iter().zip(&xd) {
            assert!((a - b).abs() < 1e-12);
        }
        let mut back = vec![0.0; 2 * nh + 1];
        aft.analyze(&x, &mut back, &mut ws);
        for (a, b) in back.iter().zip(&coeffs) {
            assert!((a - b).abs() < 1e-12);
        }
        let mut backd = vec![0.0; 2 * nh + 1];
        analyze_direct(&x, &mut backd);
        for (a, b) in backd.iter().zip(&coeffs) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}

//! The alternating frequency-time (AFT) transforms of eq. (22) with rustfft (real plans).
//!
//! Δ maps coefficients (a0, a1 = sin, a2 = cos, ...) to N samples at τ_k = k·P/N; Δ⁺ is the
//! exact discrete projection (1/N for the mean, 2/N for the sin and cos rows), which equals
//! (ΔᵀΔ)⁻¹Δᵀ because the sampled sin/cos columns are orthogonal for n < N/2. No pseudo-inverse
//! is computed numerically.

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex64;
use std::sync::Arc;

/// FFT plans for one N, made once and shared; each thread keeps its own [`AftScratch`].
#[derive(Clone)]
pub struct Aft {
    pub samples: usize,
    forward: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn ComplexToReal<f64>>,
}

impl std::fmt::Debug for Aft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Aft {{ samples: {} }}", self.samples)
    }
}

/// Per-thread buffers of an [`Aft`], so that no transform allocates.
pub struct AftScratch {
    spectrum: Vec<Complex64>,
    time: Vec<f64>,
    fwd_scratch: Vec<Complex64>,
    inv_scratch: Vec<Complex64>,
}

impl Aft {
    pub fn new(samples: usize) -> Aft {
        let mut planner = RealFftPlanner::<f64>::new();
        Aft {
            samples,
            forward: planner.plan_fft_forward(samples),
            inverse: planner.plan_fft_inverse(samples),
        }
    }

    pub fn scratch(&self) -> AftScratch {
        AftScratch {
            spectrum: self.forward.make_output_vec(),
            time: self.forward.make_input_vec(),
            fwd_scratch: self.forward.make_scratch_vec(),
            inv_scratch: self.inverse.make_scratch_vec(),
        }
    }

    /// x = Δ·coeffs: samples of a0 + Σ a_{2n−1} sin(nθ_k) + a_{2n} cos(nθ_k), θ_k = 2πk/N.
    pub fn synthesize(&self, coeffs: &[f64], out: &mut [f64], ws: &mut AftScratch) {
        let nh = (coeffs.len() - 1) / 2;
        let spec = &mut ws.spectrum;
        for z in spec.iter_mut() {
            *z = Complex64::new(0.0, 0.0);
        }
        spec[0] = Complex64::new(coeffs[0], 0.0);
        // x_k = Σ Y_n e^{+inθ_k} over the Hermitian spectrum: a_c cos + a_s sin = 2 Re(Y_n e^{inθ})
        // with Y_n = (a_c − i·a_s)/2.
        for n in 1..=nh {
            spec[n] = Complex64::new(0.5 * coeffs[2 * n], -0.5 * coeffs[2 * n - 1]);
        }
        self.inverse
            .process_with_scratch(spec, out, &mut ws.inv_scratch)
            .expect("inverse FFT lengths are fixed at plan time");
    }

    /// coeffs = Δ⁺·x for harmonics 0..=nh (coeffs has length 2nh + 1).
    pub fn analyze(&self, x: &[f64], coeffs: &mut [f64], ws: &mut AftScratch) {
        let nh = (coeffs.len() - 1) / 2;
        ws.time.copy_from_slice(x);
        self.forward
            .process_with_scratch(&mut ws.time, &mut ws.spectrum, &mut ws.fwd_scratch)
            .expect("forward FFT lengths are fixed at plan time");
        let inv_n = 1.0 / self.samples as f64;
        coeffs[0] = ws.spectrum[0].re * inv_n;
        for n in 1..=nh {
            let z = ws.spectrum[n];
            coeffs[2 * n - 1] = -2.0 * z.im * inv_n;
            coeffs[2 * n] = 2.0 * z.re * inv_n;
        }
    }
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

//! The per-point result columns of sweep.csv, computed from one period of N samples.
//!
//! Both the harmonic balance and the time integrations fill these through
//! [`Summary::from_samples`], so their columns are comparable one to one.

use crate::hbm::aft::{Aft, AftScratch};
use crate::model::{Law, Operators};
use crate::params::{HbmSettings, Params, System};
use serde::Serialize;

/// One period of a solution at N samples, τ_k = k·P/N.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Waveforms {
    /// δ1' (or δ' for the one-mass systems), the `d1p` columns.
    pub d1p: Vec<f64>,
    /// δ2 (or δ, x), the `d2` columns.
    pub d2: Vec<f64>,
    /// The transmitted friction torque T_f = f(v) (or the nonlinear force).
    pub tf: Vec<f64>,
    /// The excitation T_m + T_p·sin(Ωτ) (F·cos(Ωτ) for Duffing).
    pub excitation: Vec<f64>,
    /// The Fourier coefficients b of δ2 (layout of eq. 19b).
    pub d2_coeffs: Vec<f64>,
    /// The Fourier coefficients c of T_f.
    pub tf_coeffs: Vec<f64>,
}

impl Waveforms {
    /// Reconstructs the waveforms of a harmonic-balance solution `coeffs` (eq. 19-22).
    pub fn from_coeffs(
        params: &Params,
        omega: f64,
        settings: &HbmSettings,
        coeffs: &[f64],
    ) -> Self {
        let ops = Operators::new(params, omega, settings);
        let aft = Aft::new(settings.samples);
        let mut ws = aft.scratch();
        let n = settings.samples;
        let dim = settings.n_coeffs();
        let mut tmp = vec![0.0; dim];
        // The slip and the friction (for an exact law from its projection, `hbm::dlft`).
        let mut v = vec![0.0; n];
        let mut tf = vec![0.0; n];
        crate::hbm::dlft::slip_and_friction(
            &ops, 0, coeffs, &aft, &mut ws, &mut tmp, &mut v, &mut tf,
        );
        let mut c = vec![0.0; dim];
        aft.analyze(&tf, &mut c, &mut ws);
        // d1p = V·a (the slip itself where V = P, the friction systems).
        let d1p = if ops.d1p == ops.p {
            v
        } else {
            Operators::apply(&ops.d1p, coeffs, &mut tmp);
            let mut d1p = vec![0.0; n];
            aft.synthesize(&tmp, &mut d1p, &mut ws);
            d1p
        };
        // δ2 = S·a + T·c.
        let mut b = vec![0.0; dim];
        Operators::apply(&ops.s, coeffs, &mut b);
        Operators::apply_add(&ops.t, &c, &mut b);
        let mut d2 = vec![0.0; n];
        aft.synthesize(&b, &mut d2, &mut ws);
        let excitation = (0..n)
            .map(|k| {
                let th = std::f64::consts::TAU * k as f64 / n as f64;
                match params.system {
                    System::Duffing => params.force * th.cos(),
                    _ => params.tm + params.tp * th.sin(),
                }
            })
            .collect();
        Waveforms {
            d1p,
            d2,
            tf,
            excitation,
            d2_coeffs: b,
            tf_coeffs: c,
        }
    }
}

/// The result columns of one point (see the README for their meaning).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// max δ1' over the period (δ' for the one-mass systems).
    pub d1p_max: f64,
    /// min δ1' over the period.
    pub d1p_min: f64,
    /// The mean of δ1' over the period.
    pub d1p_mean: f64,
    /// max δ2 over the period (δ, x for the one-mass systems).
    pub d2_max: f64,
    /// min δ2 over the period.
    pub d2_min: f64,
    /// The mean of δ2 over the period.
    pub d2_mean: f64,
    /// sqrt(mean(δ2²)), the mean included.
    pub d2_rms: f64,
    /// sqrt(mean((δ2 − mean δ2)²)).
    pub d2_rms_ac: f64,
    /// max of the friction torque T_f = f(δ1') over the period.
    pub tf_max: f64,
    /// min of T_f over the period.
    pub tf_min: f64,
    /// The share of samples with |d1p| below [`Law::stick_threshold`].
    pub stick_fraction: f64,
    /// d2_amp_n = sqrt(b_{2n−1}² + b_{2n}²), d2_amp_0 = |b0|, n = 0..=nh.
    pub d2_amp: Vec<f64>,
    /// (max δ − min δ)/(2·T_p): Den Hartog's magnification factor x0/(T_p/K).
    pub magnification: Option<f64>,
}

#[inline(always)]
fn max_min_mean(x: &[f64]) -> (f64, f64, f64) {
    // Four independent running extremes (lanes of one vector), as in `sum_of`. Plain
    // comparisons skip NaN, as f64::max does, and compile to vector max/min.
    let (mut mx, mut mn) = ([f64::NEG_INFINITY; 4], [f64::INFINITY; 4]);
    let chunks = x.chunks_exact(4);
    for &v in chunks.remainder() {
        mx[0] = if v > mx[0] { v } else { mx[0] };
        mn[0] = if v < mn[0] { v } else { mn[0] };
    }
    for c in chunks {
        for q in 0..4 {
            mx[q] = if c[q] > mx[q] { c[q] } else { mx[q] };
            mn[q] = if c[q] < mn[q] { c[q] } else { mn[q] };
        }
    }
    let mx = mx.into_iter().fold(f64::NEG_INFINITY, f64::max);
    let mn = mn.into_iter().fold(f64::INFINITY, f64::min);
    (mx, mn, sum_of(x, |v| v) / x.len() as f64)
}

/// Σ g(x_k) with four running sums (one vector register), so that the loop vectorises: a
/// single running sum is a chain of dependent additions, four cycles per sample.
#[inline(always)]
fn sum_of(x: &[f64], g: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let tail: f64 = chunks.remainder().iter().map(|&v| g(v)).sum();
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += g(v);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// The sample reductions behind the columns (max, min, means, rms, stuck samples).
struct Reductions {
    d1p: (f64, f64, f64),
    d2: (f64, f64, f64),
    tf: (f64, f64),
    d2_rms: f64,
    d2_rms_ac: f64,
    stuck: f64,
}

impl Reductions {
    /// Runs once per sweep point and atlas cell: an AVX2 build of the same code (four-wide
    /// lanes of `sum_of` and `max_min_mean`) runs where the CPU has it.
    fn of(d1p: &[f64], d2: &[f64], tf: &[f64], stick_threshold: f64) -> Reductions {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::linalg::avx2() {
                // SAFETY: AVX2 is present (checked just above).
                return unsafe { Self::of_avx2(d1p, d2, tf, stick_threshold) };
            }
        }
        Self::of_generic(d1p, d2, tf, stick_threshold)
    }

    /// The same sums and extremes with explicit four-lane vectors (the compiler does not
    /// vectorise the compare-select extremes well). Sums run in another order than
    /// `of_generic`'s, so the two agree to rounding; extremes and counts exactly.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn of_avx2(d1p: &[f64], d2: &[f64], tf: &[f64], stick_threshold: f64) -> Reductions {
        use std::arch::x86_64::*;
        /// (max, min, Σx, Σg(x)) with g = x² or the stuck indicator (`thr` > 0).
        #[inline(always)]
        unsafe fn pass(x: &[f64], mean: f64, thr: Option<f64>) -> (f64, f64, f64, f64) {
            let (mut mx, mut mn) = (
                _mm256_set1_pd(f64::NEG_INFINITY),
                _mm256_set1_pd(f64::INFINITY),
            );
            let (mut s, mut g) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            let m = _mm256_set1_pd(mean);
            let abs = _mm256_castsi256_pd(_mm256_set1_epi64x(i64::MAX));
            let t = _mm256_set1_pd(thr.unwrap_or(0.0));
            let one = _mm256_set1_pd(1.0);
            let chunks = x.chunks_exact(4);
            let tail = chunks.remainder();
            for c in chunks {
                let v = _mm256_loadu_pd(c.as_ptr());
                // max(v, acc): a NaN v leaves acc (NaN is skipped, as f64::max does).
                mx = _mm256_max_pd(v, mx);
                mn = _mm256_min_pd(v, mn);
                s = _mm256_add_pd(s, v);
                g = match thr {
                    Some(_) => {
                        let stuck = _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_and_pd(v, abs), t);
                        _mm256_add_pd(g, _mm256_and_pd(stuck, one))
                    }
                    None => {
                        let d = _mm256_sub_pd(v, m);
                        _mm256_add_pd(g, _mm256_mul_pd(d, d))
                    }
                };
            }
            let mut lanes = [[0.0f64; 4]; 4];
            _mm256_storeu_pd(lanes[0].as_mut_ptr(), mx);
            _mm256_storeu_pd(lanes[1].as_mut_ptr(), mn);
            _mm256_storeu_pd(lanes[2].as_mut_ptr(), s);
            _mm256_storeu_pd(lanes[3].as_mut_ptr(), g);
            let mut out = (
                lanes[0].iter().copied().fold(f64::NEG_INFINITY, f64::max),
                lanes[1].iter().copied().fold(f64::INFINITY, f64::min),
                (lanes[2][0] + lanes[2][1]) + (lanes[2][2] + lanes[2][3]),
                (lanes[3][0] + lanes[3][1]) + (lanes[3][2] + lanes[3][3]),
            );
            for &v in tail {
                out.0 = if v > out.0 { v } else { out.0 };
                out.1 = if v < out.1 { v } else { out.1 };
                out.2 += v;
                out.3 += match thr {
                    Some(t) => (v.abs() < t) as u8 as f64,
                    None => (v - mean) * (v - mean),
                };
            }
            out
        }
        let n1 = d1p.len() as f64;
        let n2 = d2.len() as f64;
        let (d1_max, d1_min, d1_sum, stuck) = pass(d1p, 0.0, Some(stick_threshold));
        let (d2_max, d2_min, d2_sum, d2_sq) = pass(d2, 0.0, None);
        let mean = d2_sum / n2;
        let (_, _, _, d2_ac) = pass(d2, mean, None);
        let (tf_max, tf_min, _, _) = pass(tf, 0.0, None);
        Reductions {
            d1p: (d1_max, d1_min, d1_sum / n1),
            d2: (d2_max, d2_min, mean),
            tf: (tf_max, tf_min),
            d2_rms: (d2_sq / n2).sqrt(),
            d2_rms_ac: (d2_ac / n2).sqrt(),
            stuck,
        }
    }

    #[inline(always)]
    fn of_generic(d1p: &[f64], d2: &[f64], tf: &[f64], stick_threshold: f64) -> Reductions {
        let d1p_r = max_min_mean(d1p);
        let d2_r = max_min_mean(d2);
        let (tf_max, tf_min, _) = max_min_mean(tf);
        let n = d2.len() as f64;
        let mean = d2_r.2;
        Reductions {
            d1p: d1p_r,
            d2: d2_r,
            tf: (tf_max, tf_min),
            d2_rms: (sum_of(d2, |v| v * v) / n).sqrt(),
            d2_rms_ac: (sum_of(d2, |v| (v - mean) * (v - mean)) / n).sqrt(),
            stuck: sum_of(d1p, |v| if v.abs() < stick_threshold { 1.0 } else { 0.0 }),
        }
    }
}

impl Summary {
    /// The columns from one period of samples and the harmonics of δ2.
    pub fn from_samples(
        d1p: &[f64],
        d2: &[f64],
        tf: &[f64],
        d2_coeffs: &[f64],
        stick_threshold: f64,
        system: System,
        tp: f64,
    ) -> Summary {
        let Reductions {
            d1p: (d1p_max, d1p_min, d1p_mean),
            d2: (d2_max, d2_min, d2_mean),
            tf: (tf_max, tf_min),
            d2_rms,
            d2_rms_ac,
            stuck,
        } = Reductions::of(d1p, d2, tf, stick_threshold);
        let nh = (d2_coeffs.len() - 1) / 2;
        let mut d2_amp = Vec::with_capacity(nh + 1);
        d2_amp.push(d2_coeffs[0].abs());
        for k in 1..=nh {
            d2_amp.push(d2_coeffs[2 * k - 1].hypot(d2_coeffs[2 * k]));
        }
        let magnification =
            (system == System::DenHartog && tp > 0.0).then(|| (d2_max - d2_min) / (2.0 * tp));
        Summary {
            d1p_max,
            d1p_min,
            d1p_mean,
            d2_max,
            d2_min,
            d2_mean,
            d2_rms,
            d2_rms_ac,
            tf_max,
            tf_min,
            stick_fraction: stuck / d1p.len() as f64,
            d2_amp,
            magnification,
        }
    }

    /// The columns of a harmonic-balance solution. Uses a per-thread [`SummaryWorkspace`], so
    /// that calling it once per sweep point neither re-plans the FFT nor allocates buffers.
    pub fn from_coeffs(
        params: &Params,
        omega: f64,
        settings: &HbmSettings,
        coeffs: &[f64],
    ) -> Summary {
        thread_local! {
            static WORKSPACE: std::cell::RefCell<Option<SummaryWorkspace>> =
                const { std::cell::RefCell::new(None) };
        }
        WORKSPACE.with(|cell| {
            let mut slot = cell.borrow_mut();
            let ws = match slot.as_mut() {
                Some(ws) if ws.fits(settings) => ws,
                _ => slot.insert(SummaryWorkspace::new(settings)),
            };
            ws.summary(params, omega, coeffs)
        })
    }

    /// The columns of sampled waveforms (a harmonic-balance solution or a time integration),
    /// with the stick threshold of `params`' friction law.
    pub fn from_waveforms(params: &Params, w: &Waveforms) -> Summary {
        Summary::from_samples(
            &w.d1p,
            &w.d2,
            &w.tf,
            &w.d2_coeffs,
            Law::of(params).stick_threshold(),
            params.system,
            params.tp,
        )
    }
}

/// Buffers and FFT plans for [`Summary`]s of harmonic-balance solutions, made once and reused
/// (the sweep.csv columns are computed for every point, so this is on the hot path).
///
/// Same arithmetic as [`Waveforms::from_coeffs`] + [`Summary::from_waveforms`], without the
/// excitation waveform, which no column needs.
pub struct SummaryWorkspace {
    settings: HbmSettings,
    aft: Aft,
    scratch: AftScratch,
    ops: Option<Operators>,
    tmp: Vec<f64>,
    c: Vec<f64>,
    b: Vec<f64>,
    v: Vec<f64>,
    tf: Vec<f64>,
    slope: Vec<f64>,
    d1p: Vec<f64>,
    d2: Vec<f64>,
}

impl SummaryWorkspace {
    /// Buffers and FFT plans for nh and N of `settings`.
    pub fn new(settings: &HbmSettings) -> SummaryWorkspace {
        let aft = Aft::new(settings.samples);
        let scratch = aft.scratch();
        let (n, dim) = (settings.samples, settings.n_coeffs());
        SummaryWorkspace {
            settings: *settings,
            aft,
            scratch,
            ops: None,
            tmp: vec![0.0; dim],
            c: vec![0.0; dim],
            b: vec![0.0; dim],
            v: vec![0.0; n],
            tf: vec![0.0; n],
            slope: vec![0.0; n],
            d1p: vec![0.0; n],
            d2: vec![0.0; n],
        }
    }

    /// Whether this workspace serves `settings` (same nh and N).
    pub fn fits(&self, settings: &HbmSettings) -> bool {
        self.settings.harmonics == settings.harmonics && self.settings.samples == settings.samples
    }

    /// The columns of the solution `coeffs` at Ω = `omega`.
    pub fn summary(&mut self, params: &Params, omega: f64, coeffs: &[f64]) -> Summary {
        if coeffs.len() != self.settings.n_coeffs() {
            // A solution with another nh: re-plan for it (never inside one sweep).
            *self = SummaryWorkspace::new(&HbmSettings {
                harmonics: (coeffs.len().max(1) - 1) / 2,
                ..self.settings
            });
        }
        let settings = self.settings;
        let ops = match self.ops.as_mut() {
            Some(ops) => {
                ops.set(params, omega, &settings);
                ops
            }
            None => self.ops.insert(Operators::new(params, omega, &settings)),
        };
        let (aft, ws) = (&self.aft, &mut self.scratch);
        // The nonlinearity's argument and force (for an exact law the projection's slip and
        // friction, `hbm::dlft::slip_and_friction`).
        if ops.laws[0].is_exact() {
            crate::hbm::dlft::slip_and_friction(
                ops,
                0,
                coeffs,
                aft,
                ws,
                &mut self.tmp,
                &mut self.v,
                &mut self.tf,
            );
        } else {
            Operators::apply(&ops.p, coeffs, &mut self.tmp);
            aft.synthesize(&self.tmp, &mut self.v, ws);
            ops.laws[0].eval_slice(&self.v, &mut self.tf, &mut self.slope);
        }
        aft.analyze(&self.tf, &mut self.c, ws);
        // d1p = V·a: for the friction systems V = P (the slip velocity is δ1' itself), and
        // the samples of v serve as they are.
        let d1p = if ops.d1p == ops.p {
            &self.v
        } else {
            Operators::apply(&ops.d1p, coeffs, &mut self.tmp);
            aft.synthesize(&self.tmp, &mut self.d1p, ws);
            &self.d1p
        };
        // δ2 = S·a + T·c.
        Operators::apply(&ops.s, coeffs, &mut self.b);
        Operators::apply_add(&ops.t, &self.c, &mut self.b);
        aft.synthesize(&self.b, &mut self.d2, ws);
        Summary::from_samples(
            d1p,
            &self.d2,
            &self.tf,
            &self.b,
            ops.laws[0].stick_threshold(),
            params.system,
            params.tp,
        )
    }
}

/// How many samples the smoothed friction law's reversal spans, at the steepest zero crossing
/// of the slip velocity: the width of |σ·v| < atanh(0.99) divided by the sample spacing.
///
/// Below about one sample the AFT sees a step: the residue becomes piecewise constant in the
/// unknowns and Newton cannot converge (or converges to a sampling artefact). The cure is a
/// smaller σ (in proportion to the slip velocity) or more samples N. `None` where the velocity
/// never changes sign (pure slip in one direction, or pure stick) or the law has no reversal.
pub fn samples_per_reversal(v: &[f64], law: &Law) -> Option<f64> {
    let sigma = match *law {
        Law::Tanh { sigma } | Law::Decaying { sigma, .. } => sigma,
        _ => return None,
    };
    let n = v.len();
    let mut steepest: Option<f64> = None;
    for k in 0..n {
        let (a, b) = (v[k], v[(k + 1) % n]);
        if (a < 0.0) != (b < 0.0) {
            let per_sample = (b - a).abs();
            steepest = Some(steepest.map_or(per_sample, |s: f64| s.max(per_sample)));
        }
    }
    // Width in v of the transition band, over the change of v per sample.
    steepest.map(|dv| 2.0 * 0.99f64.atanh() / sigma / dv.max(1e-300))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_reductions_equal_the_plain_ones() {
        // 256 samples (the paper's N) and lengths with a tail; extremes and the stuck count
        // must be equal exactly, sums to rounding (another summation order: 1e-14 relative).
        for n in [256usize, 255, 7, 1] {
            let d1p: Vec<f64> = (0..n).map(|k| (0.37 * k as f64).sin() * 0.05).collect();
            let d2: Vec<f64> = (0..n)
                .map(|k| 0.5 + (0.11 * k as f64).cos() + 1e-3 * (k % 5) as f64)
                .collect();
            let tf: Vec<f64> = d1p.iter().map(|v| (50.0 * v).tanh()).collect();
            let thr = 0.99f64.atanh() / 50.0;
            let a = Reductions::of(&d1p, &d2, &tf, thr);
            let b = Reductions::of_generic(&d1p, &d2, &tf, thr);
            assert_eq!((a.d1p.0, a.d1p.1), (b.d1p.0, b.d1p.1));
            assert_eq!((a.d2.0, a.d2.1), (b.d2.0, b.d2.1));
            assert_eq!(a.tf, b.tf);
            assert_eq!(a.stuck, b.stuck);
            for (x, y) in [
                (a.d1p.2, b.d1p.2),
                (a.d2.2, b.d2.2),
                (a.d2_rms, b.d2_rms),
                (a.d2_rms_ac, b.d2_rms_ac),
            ] {
                assert!(
                    (x - y).abs() <= 1e-14 * (1.0 + y.abs()),
                    "n = {n}: {x} vs {y}"
                );
            }
        }
    }
}

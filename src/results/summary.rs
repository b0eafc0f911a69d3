//! The per-point result columns of sweep.csv, computed from one period of N samples.
//!
//! Both the harmonic balance and the time integrations fill these through
//! [`Summary::from_samples`], so their columns are comparable one to one.

use crate::hbm::aft::Aft;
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
        // The nonlinearity's argument and force.
        Operators::apply(&ops.p, coeffs, &mut tmp);
        let mut v = vec![0.0; n];
        aft.synthesize(&tmp, &mut v, &mut ws);
        let tf: Vec<f64> = v.iter().map(|&x| ops.law.force(x)).collect();
        let mut c = vec![0.0; dim];
        aft.analyze(&tf, &mut c, &mut ws);
        // d1p = V·a.
        Operators::apply(&ops.d1p, coeffs, &mut tmp);
        let mut d1p = vec![0.0; n];
        aft.synthesize(&tmp, &mut d1p, &mut ws);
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
    pub d1p_max: f64,
    pub d1p_min: f64,
    pub d1p_mean: f64,
    pub d2_max: f64,
    pub d2_min: f64,
    pub d2_mean: f64,
    /// sqrt(mean(δ2²)), the mean included.
    pub d2_rms: f64,
    /// sqrt(mean((δ2 − mean δ2)²)).
    pub d2_rms_ac: f64,
    pub tf_max: f64,
    pub tf_min: f64,
    /// The share of samples with |d1p| below [`Law::stick_threshold`].
    pub stick_fraction: f64,
    /// d2_amp_n = sqrt(b_{2n−1}² + b_{2n}²), d2_amp_0 = |b0|, n = 0..=nh.
    pub d2_amp: Vec<f64>,
    /// (max δ − min δ)/(2·T_p): Den Hartog's magnification factor x0/(T_p/K).
    pub magnification: Option<f64>,
}

fn max_min_mean(x: &[f64]) -> (f64, f64, f64) {
    let mut mx = f64::NEG_INFINITY;
    let mut mn = f64::INFINITY;
    let mut s = 0.0;
    for &v in x {
        mx = mx.max(v);
        mn = mn.min(v);
        s += v;
    }
    (mx, mn, s / x.len() as f64)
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
        let (d1p_max, d1p_min, d1p_mean) = max_min_mean(d1p);
        let (d2_max, d2_min, d2_mean) = max_min_mean(d2);
        let (tf_max, tf_min, _) = max_min_mean(tf);
        let n = d2.len() as f64;
        let d2_rms = (d2.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let d2_rms_ac = (d2.iter().map(|v| (v - d2_mean).powi(2)).sum::<f64>() / n).sqrt();
        let stuck = d1p.iter().filter(|v| v.abs() < stick_threshold).count();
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
            stick_fraction: stuck as f64 / d1p.len() as f64,
            d2_amp,
            magnification,
        }
    }

    /// The columns of a harmonic-balance solution.
    pub fn from_coeffs(
        params: &Params,
        omega: f64,
        settings: &HbmSettings,
        coeffs: &[f64],
    ) -> Summary {
        let w = Waveforms::from_coeffs(params, omega, settings, coeffs);
        Summary::from_waveforms(params, &w)
    }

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

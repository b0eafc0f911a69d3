//! The one-term harmonic balance of the simplified system, eq. (8)-(18).

use crate::params::Params;
use serde::Serialize;
use std::f64::consts::PI;

/// Eq. (17): δ1' = A + B·sin(Ωτ + φ), with the switching times of eq. (9b), (10b).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OneTerm {
    /// A, the mean slip velocity, eq. (17a).
    pub mean_velocity: f64,
    /// B, eq. (17b).
    pub amplitude: f64,
    /// φ, eq. (17c).
    pub phase: f64,
    /// τ1 of eq. (9b): δ1' crosses zero upwards and T_f switches to +1.
    pub tau1: f64,
    /// τ2 of eq. (10b): δ1' crosses zero downwards and T_f switches to −1.
    pub tau2: f64,
    /// Ω, the excitation frequency the solution is for.
    pub omega: f64,
}

/// Why eq. (17) does not apply.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("the one-term closed form (eq. 17) does not apply: {0}")]
pub struct NotApplicable(pub String);

/// Eq. (17a-c) at Ω, with its continuous-slip assumption checked: the drive torque must beat the
/// friction at both switching instants, T_e(τ1) > 1 and T_e(τ2) < −1 (which needs at least
/// T_p > 1 + |T_m|). Otherwise the motion sticks and eq. (17) does not describe it.
pub fn one_term(p: &Params, omega: f64) -> Result<OneTerm, NotApplicable> {
    let (tm, tp, i1) = (p.tm, p.tp, p.i1);
    if tm.abs() >= 1.0 {
        return Err(NotApplicable(format!(
            "|T_m| = {} >= 1: pure one-way slip, eq. (14) needs |T_m| < 1",
            tm.abs()
        )));
    }
    let cos_m = (tm * PI / 2.0).cos();
    let disc = tp * tp * PI * PI - 16.0 * cos_m * cos_m;
    if disc <= 0.0 {
        return Err(NotApplicable(format!(
            "T_p·π = {} <= 4·cos(T_m·π/2) = {}: B of eq. (17b) is not real",
            tp * PI,
            4.0 * cos_m
        )));
    }
    let b = disc.sqrt() / (i1 * PI * omega);
    let a = b * (tm * PI / 2.0).sin();
    let phase = -(disc.sqrt() / (tp * PI)).asin();
    let asin_ab = tm * PI / 2.0; // eq. (14)
    let tau1 = (-asin_ab - phase) / omega;
    let tau2 = (PI + asin_ab - phase) / omega;
    let te = |tau: f64| tm + tp * (omega * tau).sin();
    let (t1, t2) = (te(tau1), te(tau2));
    if !(t1 > 1.0 && t2 < -1.0) {
        return Err(NotApplicable(format!(
            "the motion sticks: T_e(τ1) = {t1:.4} must exceed 1 and T_e(τ2) = {t2:.4} must be below −1 \
             for continuous slip (this needs at least T_p > 1 + |T_m| = {})",
            1.0 + tm.abs()
        )));
    }
    Ok(OneTerm {
        mean_velocity: a,
        amplitude: b,
        phase,
        tau1,
        tau2,
        omega,
    })
}

impl OneTerm {
    /// δ1'(τ) of eq. (8a).
    pub fn velocity(&self, tau: f64) -> f64 {
        self.mean_velocity + self.amplitude * (self.omega * tau + self.phase).sin()
    }

    /// T_f(τ) of eq. (11): +1 on [τ1, τ2), −1 elsewhere in the period.
    pub fn friction(&self, tau: f64) -> f64 {
        let period = 2.0 * PI / self.omega;
        let t = (tau - self.tau1).rem_euclid(period);
        if t < self.tau2 - self.tau1 {
            1.0
        } else {
            -1.0
        }
    }

    /// (T_cn, T_sn) of eq. (12c,d).
    pub fn friction_harmonic(&self, n: usize) -> (f64, f64) {
        let nf = n as f64;
        let w = nf * self.omega;
        let tc = 2.0 / (nf * PI) * ((w * self.tau2).sin() - (w * self.tau1).sin());
        let ts = -2.0 / (nf * PI) * ((w * self.tau2).cos() - (w * self.tau1).cos());
        (tc, ts)
    }

    /// δ2(τ) of eq. (18) with `terms` harmonics of T_f, for damping ζ and mean torque T_m.
    pub fn d2(&self, tau: f64, zeta: f64, tm: f64, terms: usize) -> f64 {
        let mut d = tm;
        for n in 1..=terms {
            let (tc, ts) = self.friction_harmonic(n);
            let nw = n as f64 * self.omega;
            let lam = ((1.0 - nw * nw).powi(2) + (2.0 * zeta * nw).powi(2)).sqrt();
            // ψ_n of eq. (18c), in the right quadrant above resonance (atan2, not tan⁻¹).
            let psi = -(2.0 * zeta * nw).atan2(1.0 - nw * nw);
            d += (tc * (nw * tau + psi).cos() + ts * (nw * tau + psi).sin()) / lam;
        }
        d
    }

    /// max and min of δ2 over one period from eq. (18), sampled at `samples` points.
    pub fn d2_max_min(&self, zeta: f64, tm: f64, terms: usize, samples: usize) -> (f64, f64) {
        let period = 2.0 * PI / self.omega;
        let mut mx = f64::NEG_INFINITY;
        let mut mn = f64::INFINITY;
        for k in 0..samples {
            let v = self.d2(k as f64 * period / samples as f64, zeta, tm, terms);
            mx = mx.max(v);
            mn = mn.min(v);
        }
        (mx, mn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::System;

    #[test]
    fn sticking_case_is_refused() {
        let p = Params {
            system: System::Simplified,
            i1: 0.04,
            zeta: 0.001,
            tm: 0.5,
            tp: 1.0,
            ..Default::default()
        };
        let e = one_term(&p, 0.5).unwrap_err();
        assert!(e.0.contains("sticks"), "{e}");
    }

    #[test]
    fn fig6_case_applies_and_balances_the_mean() {
        let p = Params {
            system: System::Simplified,
            i1: 0.01,
            zeta: 0.001,
            tm: 0.5,
            tp: 4.5,
            ..Default::default()
        };
        let s = one_term(&p, 0.5).unwrap();
        // The mean of T_f over a period must equal T_m (eq. 13a).
        let period = 2.0 * PI / 0.5;
        let m: f64 = (0..100_000)
            .map(|k| s.friction(k as f64 * period / 100_000.0))
            .sum::<f64>()
            / 100_000.0;
        assert!((m - 0.5).abs() < 1e-4, "{m}");
    }
}

//! Den Hartog's non-stop solution of eq. (44) with ζ = 0 (Den Hartog 1931).
//!
//! In the half period from the lowest to the highest position (δ' ≥ 0, f = +1) the motion is
//! δ(t) = cos t + Ω·U·sin t + T_p·V·sin(Ωt + φ) − 1, with V = 1/(1 − Ω²),
//! U = sin(π/Ω)/(Ω·(1 + cos(π/Ω))), T_p·V·cos φ = −U and T_p·V·sin φ = −x0, which gives
//! x0/(T_p/K) = sqrt(V² − U²/T_p²). It holds only where the motion has no stops: x0 real, the
//! velocity non-negative over the half period, and the net force at each reversal larger than
//! the friction (Ω²·x0 > 1, so the mass moves on at once). [`non_stop`] checks all three.

use serde::Serialize;
use std::f64::consts::PI;

/// Den Hartog's solution at one Ω.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NonStop {
    /// Ω, the excitation frequency the solution is for.
    pub omega: f64,
    /// x0, the amplitude (dimensionless, δ of eq. 42c).
    pub amplitude: f64,
    /// x0/(T_p/K), the magnification factor of Fig. 18.
    pub magnification: f64,
}

/// Why the non-stop solution does not hold at Ω.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[error("Den Hartog's non-stop solution does not hold at Omega = {omega}: {reason}")]
pub struct HasStops {
    /// Ω, where the solution was asked for.
    pub omega: f64,
    /// Which of the three conditions fails there, with the numbers.
    pub reason: String,
}

/// V and U of the closed form.
pub fn v_u(omega: f64) -> (f64, f64) {
    let v = 1.0 / (1.0 - omega * omega);
    let u = (PI / omega).sin() / (omega * (1.0 + (PI / omega).cos()));
    (v, u)
}

/// The non-stop solution at Ω for excitation amplitude T_p (friction T_sf = 1, ζ = 0); errs
/// with [`HasStops`] at Ω = 1, where U is infinite, or where the motion would stop.
pub fn non_stop(tp: f64, omega: f64) -> Result<NonStop, HasStops> {
    let stops = |reason: String| HasStops { omega, reason };
    if (omega - 1.0).abs() < 1e-9 {
        return Err(stops("resonance: V is infinite at Omega = 1".into()));
    }
    let (v, u) = v_u(omega);
    if !u.is_finite() {
        return Err(stops("U is infinite (cos(pi/Omega) = -1)".into()));
    }
    let arg = tp * tp * v * v - u * u;
    if arg <= 0.0 {
        return Err(stops(format!(
            "T_p^2 V^2 - U^2 = {arg:.4e} <= 0: no real amplitude"
        )));
    }
    let x0 = arg.sqrt();
    if omega * omega * x0 <= 1.0 {
        return Err(stops(format!(
            "the net force at a reversal, Omega^2 x0 = {:.4}, does not exceed the friction 1: the mass stops",
            omega * omega * x0
        )));
    }
    // δ'(t) over the half period must stay >= 0.
    let half = PI / omega;
    let k = 4000;
    for i in 1..k {
        let t = half * i as f64 / k as f64;
        let vel = -t.sin() + omega * u * t.cos() - omega * u * (omega * t).cos()
            + omega * x0 * (omega * t).sin();
        if vel < -1e-12 * (1.0 + omega * x0) {
            return Err(stops(format!(
                "the velocity changes sign within a half period (at t = {t:.4}): the motion stops"
            )));
        }
    }
    Ok(NonStop {
        omega,
        amplitude: x0,
        magnification: x0 / tp,
    })
}

/// δ(t) and δ'(t) of the non-stop motion over a full period, t from the lowest position.
pub fn motion(s: &NonStop, t: f64) -> (f64, f64) {
    let w = s.omega;
    let (_, u) = v_u(w);
    let half = PI / w;
    let tt = t.rem_euclid(2.0 * half);
    let (sign, t) = if tt < half {
        (1.0, tt)
    } else {
        (-1.0, tt - half)
    };
    let x0 = s.amplitude;
    let d = t.cos() + w * u * t.sin() - u * (w * t).sin() - x0 * (w * t).cos() - 1.0;
    let dv = -t.sin() + w * u * t.cos() - w * u * (w * t).cos() + w * x0 * (w * t).sin();
    (sign * d, sign * dv)
}

/// The Ω where the non-stop solution holds, as intervals, scanning `omegas`.
pub fn valid_intervals(tp: f64, omegas: &[f64]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    let mut open: Option<f64> = None;
    let mut last = f64::NAN;
    for &w in omegas {
        let ok = non_stop(tp, w).is_ok();
        match (ok, open) {
            (true, None) => open = Some(w),
            (false, Some(lo)) => {
                out.push([lo, last]);
                open = None;
            }
            _ => {}
        }
        last = w;
    }
    if let Some(lo) = open {
        out.push([lo, last]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_motion_satisfies_the_equation_and_the_ends() {
        let s = non_stop(1.25, 0.9).unwrap();
        let (d0, v0) = motion(&s, 0.0);
        assert!((d0 + s.amplitude).abs() < 1e-12 && v0.abs() < 1e-12);
        let (dh, vh) = motion(&s, PI / 0.9 - 1e-12);
        assert!(
            (dh - s.amplitude).abs() < 1e-9 && vh.abs() < 1e-9,
            "{dh} {vh}"
        );
        // Check δ'' + δ + 1 = T_p sin(Ωt + φ) by finite differences on the first half period.
        let (v, u) = v_u(0.9);
        let phi = (-s.amplitude).atan2(-u) - 0.0; // T_p·V·(cos φ, sin φ) = (−U, −x0)
        let sgn = if v > 0.0 { 0.0 } else { PI };
        for i in 1..50 {
            let t = i as f64 * 0.04;
            let h = 1e-4;
            let acc = (motion(&s, t + h).0 - 2.0 * motion(&s, t).0 + motion(&s, t - h).0) / (h * h);
            let lhs = acc + motion(&s, t).0 + 1.0;
            let rhs = 1.25 * (0.9 * t + phi + sgn).sin();
            assert!((lhs - rhs).abs() < 1e-5, "t = {t}: {lhs} vs {rhs}");
        }
    }

    #[test]
    fn low_frequencies_have_stops() {
        assert!(non_stop(1.25, 0.3).is_err());
        assert!(non_stop(1.25, 0.9).is_ok());
        // F/P = 0.8 > π/4: above resonance the non-stop amplitude is not real.
        assert!(non_stop(1.25, 1.5).is_err());
    }
}

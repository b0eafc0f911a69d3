//! Pure stick and the stick-slip boundary, eq. (33)-(37).
//!
//! Under pure stick the torsional system is the one-mass oscillator of eq. (33). Its steady
//! response (34) gives the torque the friction interface must carry, eq. (36):
//! T_f(τ) = T_m + T_p·sin(Ωτ) + I1·Ω²·(δ(τ) − T_m). Its largest magnitude over a period is
//! |T_m| + T_p·|1 + I1·Ω²/(1 − (I1 + 1)·Ω² + 2iζΩ)|, and stick holds while that stays within the
//! saturation torque T_sf = 1, eq. (37).

use crate::params::{OmegaRange, Params, System};
use rustfft::num_complex::Complex64;
use serde::Serialize;

/// max_τ |T_f(τ)| under pure stick (eq. 36); `None` where the system has no stick state
/// (the linear variant and Duffing).
pub fn max_stick_torque(p: &Params, omega: f64) -> Option<f64> {
    match p.system {
        System::Torsional => {
            let den = Complex64::new(1.0 - (p.i1 + 1.0) * omega * omega, 2.0 * p.zeta * omega);
            let amp = (Complex64::new(1.0, 0.0) + p.i1 * omega * omega / den).norm();
            Some(p.tm.abs() + p.tp * amp)
        }
        // Eq. (7a) stuck: δ1' = 0 needs f = T_e, so |T_f| peaks at |T_m| + T_p at every Ω.
        System::Simplified => Some(p.tm.abs() + p.tp),
        // Eq. (44) stuck: δ' = 0 with δ = T_m needs f = T_p·sin(Ωτ).
        System::DenHartog => Some(p.tp),
        System::Linear | System::Duffing => None,
        // Every clutch stuck: max over the clutches of max_t |F_j(t)|/T_sf,j.
        System::Driveline => p.network.as_ref().map(|n| n.stuck_torque_ratio(omega)),
    }
}

/// True where the motion is pure stick at Ω, eq. (37).
pub fn is_pure_stick(p: &Params, omega: f64) -> bool {
    max_stick_torque(p, omega).is_some_and(|t| t <= 1.0)
}

/// The stick-slip boundaries in a range and the intervals of pure stick.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StickBoundary {
    /// Ω where max|T_f| crosses T_sf, located to 1e-9.
    pub boundaries: Vec<f64>,
    /// [lo, hi] intervals of pure stick, clipped to the range.
    pub stick_intervals: Vec<[f64; 2]>,
}

/// Locates every crossing of max|T_f| = 1 in `range`. The grid step only brackets the
/// crossings; each is then refined by bisection to 1e-9 in Ω.
pub fn stick_boundary(p: &Params, range: &OmegaRange) -> StickBoundary {
    let margin = |w: f64| max_stick_torque(p, w).map(|t| t - 1.0);
    let grid = range.points();
    let mut boundaries = Vec::new();
    if margin(grid[0]).is_none() {
        return StickBoundary {
            boundaries,
            stick_intervals: vec![],
        };
    }
    let m = |w: f64| margin(w).expect("system has a stick state");
    let mut last = grid[0];
    let mut fl = m(last);
    // The stop of the range may fall between grid points: include it.
    let mut pts = grid.clone();
    if (range.stop - last_of(&grid)).abs() > 1e-12 {
        pts.push(range.stop);
    }
    for &w in &pts[1..] {
        let fw = m(w);
        if (fl <= 0.0) != (fw <= 0.0) {
            let (mut lo, mut hi) = (last, w);
            let flo_stuck = fl <= 0.0;
            while hi - lo > 1e-10 {
                let mid = 0.5 * (lo + hi);
                if (m(mid) <= 0.0) == flo_stuck {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            boundaries.push(0.5 * (lo + hi));
        }
        last = w;
        fl = fw;
    }
    // Stick intervals: between consecutive edges (range ends and boundaries) where the midpoint sticks.
    let mut edges = vec![range.start];
    edges.extend(&boundaries);
    edges.push(range.stop);
    let mut stick_intervals: Vec<[f64; 2]> = Vec::new();
    for w in edges.windows(2) {
        let mid = 0.5 * (w[0] + w[1]);
        if m(mid) <= 0.0 {
            stick_intervals.push([w[0], w[1]]);
        }
    }
    StickBoundary {
        boundaries,
        stick_intervals,
    }
}

fn last_of(v: &[f64]) -> f64 {
    *v.last().expect("non-empty grid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_case_boundary_is_just_above_one_half() {
        let p = Params::default();
        let b = stick_boundary(&p, &OmegaRange::new(0.05, 2.0, 0.01).unwrap());
        // One crossing between 0.5 and 0.55; stick above it up to the end of the range.
        let above: Vec<f64> = b.boundaries.iter().copied().filter(|&w| w > 0.45).collect();
        assert_eq!(above.len(), 1, "{b:?}");
        assert!(above[0] > 0.5 && above[0] < 0.55, "{b:?}");
        assert!((max_stick_torque(&p, above[0]).unwrap() - 1.0).abs() < 1e-8);
        assert_eq!(b.stick_intervals.last().unwrap()[1], 2.0);
    }
}

//! Floquet multipliers of an orbit with exact Coulomb friction (`--friction coulomb`): the
//! monodromy matrix of the non-smooth flow, by central differences of the event-driven
//! integration's period map.
//!
//! The flow is non-smooth: at every stick/slip transition the variational equation jumps by
//! a saltation matrix (Leine and Nijmeijer, *Dynamics and Bifurcations of Non-Smooth
//! Mechanical Systems*, Springer 2004, ch. 3), and in stick the slip direction is held at
//! zero. Hill's matrix of the projected Jacobian misses both, and so does the smooth
//! monodromy integration of [`super::monodromy`]. The period map P of the event-driven
//! integration ([`crate::integrate::drivers::CoulombDriver`], which locates every transition)
//! contains them: a perturbed trajectory meets each transition at its own shifted time and
//! sticks where the orbit sticks, which is what the saltation matrices account for to first
//! order. So Φ = ∂P/∂x at the orbit's state x* is taken by central differences of P, after the
//! integration has settled onto the orbit from the harmonic-balance state (so that x* is the
//! integration's own fixed point, not the truncated series'). This holds where the perturbed
//! trajectories keep the orbit's sequence of transitions (any orbit that does not graze a
//! transition); at a grazing orbit the multipliers jump, as they physically do.

use super::{eigenvalues, Stability};
use crate::error::{Error, Result};
use crate::ode::dopri5::Tolerances;
use crate::ode::drivers::{CoulombDriver, Driver};
use crate::ode::models::{Coulomb, Mode};
use crate::params::{HbmSettings, Params};
use nalgebra::DMatrix;
use rustfft::num_complex::Complex64;
use std::f64::consts::TAU;

/// Newton steps on the fixed point P(x) = x allowed from the harmonic-balance state.
pub const NEWTON_STEPS: usize = 8;

/// P(x*) and x* closer than this (relative to the state's size): x* is the orbit's state.
pub const SETTLE_TOLERANCE: f64 = 1e-10;

/// The integration's tolerances: tight, since the differences divide its error by the step.
const TOLERANCES: Tolerances = Tolerances {
    rtol: 1e-11,
    atol: 1e-13,
};

/// The relative step of the central differences: the integration's error (~1e-11) over the
/// step stays near 1e-5, the O(h²) truncation below it.
const STEP: f64 = 1e-6;

/// The state one period after `y` (from τ = 0, the forcing's phase of the orbit).
fn period_map(params: &Params, omega: f64, y: &[f64]) -> Result<Vec<f64>> {
    let period = TAU / omega;
    let rhs = Coulomb::new(params, omega, Mode::Stick);
    let mut driver = CoulombDriver::new(rhs, 0.0, y, TOLERANCES, period / 10.0);
    driver
        .advance(period, &[], &mut |_, _, _| {})
        .map_err(|source| Error::TimeIntegration { omega, source })?;
    Ok(driver.state().to_vec())
}

fn relative_gap(a: &[f64], b: &[f64]) -> f64 {
    let size = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / size
}

/// Φ = ∂P/∂x at `y` by central differences.
fn jacobian(params: &Params, omega: f64, y: &[f64]) -> Result<DMatrix<f64>> {
    let ns = y.len();
    let mut phi = DMatrix::<f64>::zeros(ns, ns);
    for j in 0..ns {
        let h = STEP * (1.0 + y[j].abs());
        let (mut plus, mut minus) = (y.to_vec(), y.to_vec());
        plus[j] += h;
        minus[j] -= h;
        let (p, m) = (
            period_map(params, omega, &plus)?,
            period_map(params, omega, &minus)?,
        );
        for i in 0..ns {
            phi[(i, j)] = (p[i] - m[i]) / (2.0 * h);
        }
    }
    Ok(phi)
}

/// The Floquet multipliers of the harmonic-balance solution `coeffs` at Ω of a built-in
/// system with exact Coulomb friction (module doc). The orbit's state x* = P(x*) is found by
/// Newton on P(x) − x from the harmonic-balance state (close to it, by the truncated series'
/// error), with Φ from the differences: a few steps reach [`SETTLE_TOLERANCE`] where plain
/// iteration would need ~1/(1 − |μ|) periods (|μ| ≈ 0.99 in pure stick near resonance). Errs
/// where no fixed point is found (a subharmonic or chaotic response: not located).
pub fn coulomb_floquet(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<Stability> {
    let mut y = crate::ode::state_from_coeffs(params, omega, settings, coeffs);
    let ns = y.len();
    for _ in 0..NEWTON_STEPS {
        let py = period_map(params, omega, &y)?;
        let phi = jacobian(params, omega, &y)?;
        if relative_gap(&py, &y) <= SETTLE_TOLERANCE {
            let mus: Vec<Complex64> = eigenvalues(&phi)?;
            return Ok(Stability::from_multipliers(
                omega,
                &mus,
                "monodromy (event-driven period map)",
            ));
        }
        let residual = nalgebra::DVector::from_iterator(ns, py.iter().zip(&y).map(|(p, x)| p - x));
        let step = (phi - DMatrix::<f64>::identity(ns, ns))
            .lu()
            .solve(&residual)
            .ok_or(Error::ExactFrictionStability {
                what: "the event-driven period map (a multiplier at +1: no isolated orbit)",
            })?;
        for (x, d) in y.iter_mut().zip(step.iter()) {
            *x -= d;
        }
    }
    Err(Error::ExactFrictionStability {
        what: "the event-driven period map (no fixed point found from the harmonic-balance state)",
    })
}

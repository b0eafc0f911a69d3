//! Floquet multipliers of a network's orbit with exact Coulomb clutches (`friction =
//! "coulomb"` or `"coulomb-decaying"` in a driveline case): the monodromy matrix of the
//! non-smooth flow by central differences of the event-driven period map, the network form of
//! [`super::coulomb`].
//!
//! The flow jumps at every stick/slip transition of every clutch (the saltation matrices of
//! Leine and Nijmeijer, *Dynamics and Bifurcations of Non-Smooth Mechanical Systems*,
//! Springer 2004, ch. 3) and holds each stuck clutch's slip at zero. The event-driven
//! integration [`crate::ode::network::CoulombNetworkDriver`] locates each
//! transition, so its period map P carries both: a perturbed trajectory meets every transition
//! at its own shifted time and sticks where the orbit sticks. Φ = ∂P/∂x is taken by central
//! differences at the integration's own fixed point x* = P(x*) (found by Newton on P(x) − x
//! from the harmonic-balance state), not at the truncated series' state.
//!
//! **Coordinates.** A part of the network tied to ground only through dampers and clutches (a
//! floating stiffness component, `Network::stiffness_component`) may turn at a mean speed; its
//! rigid rotation is neutral (the equations see its angles only through Kθ), a multiplier 1
//! that is not the orbit's. The map is taken on the angles relative to each floating
//! component's first inertia and on every speed: before and after each period the component
//! is turned back by that inertia's angle, which is dropped from the state. The state has
//! 2N − (floating components) entries; for the paper's system written as a network that is
//! the built-in model's three (δ2, δ1', δ2' up to a linear change of coordinates, which keeps
//! the multipliers).
//!
//! **Why this and not Hill or the smooth monodromy.** The projected law's Jacobian is zero in
//! slip and the predictor's in stick: Hill's matrix of it misses the saltations, and the
//! exponential splitting of [`super::network_monodromy`] integrates a smooth law. The
//! differences cost 2·(state) period integrations per Newton step, so this runs where it is
//! needed: for a falling law (μk < 1, where the energy bound of [`super::network`] does not
//! decide) every converged point; for a law that does not fall the energy bound gives the
//! verdict and this the multipliers only on request ([`network_coulomb_floquet`]).

use super::eigenvalues;
use crate::error::{Error, Result};
use crate::ode::dopri5::Tolerances;
use crate::ode::drivers::DriverError;
use crate::ode::network::{network_state_from_hbm, CoulombNetworkDriver};
use crate::params::network::Network;
use crate::params::{HbmSettings, Params};
use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;
use std::f64::consts::TAU;

/// Steps on the fixed point P(x) = x allowed from the harmonic-balance state (chord steps,
/// one period integration each, with Φ taken afresh where one does not halve the gap).
pub const NEWTON_STEPS: usize = 16;

/// P(x*) and x* closer than this, per kind of coordinate (relative to the largest angle or
/// speed of the state): x* is the orbit's state.
pub const SETTLE_TOLERANCE: f64 = 1e-10;

/// Where Newton on P(x) = x stalls above [`SETTLE_TOLERANCE`] (the integration's own error, a
/// few 1e-9 on a network whose parts turn at a mean speed, where each period adds the drift's
/// round-off), the best state within this gap is taken: Φ at a point 1e-7 off the orbit
/// differs from Φ on it by ~1e-7 of its second derivative, below the differences' 1e-5.
pub const STALL_TOLERANCE: f64 = 1e-7;

/// The integration's tolerances: tight, since the differences divide its error by the step.
const TOLERANCES: Tolerances = Tolerances {
    rtol: 1e-11,
    atol: 1e-13,
};

/// The relative step of the central differences: the integration's error (~1e-11) over the
/// step stays near 1e-5, the O(h²) truncation below it.
const STEP: f64 = 1e-6;

/// The multipliers of one orbit and the Newton steps its fixed point took.
#[derive(Debug, Clone)]
pub struct CoulombMultipliers {
    /// The eigenvalues of Φ, largest modulus first.
    pub multipliers: Vec<Complex64>,
    /// Steps on P(x) = x from the harmonic-balance state to the state Φ was taken at.
    pub newton_steps: usize,
    /// Period integrations it took (the map and its differences).
    pub periods: usize,
}

impl CoulombMultipliers {
    /// max |μ| (0 for an empty state).
    pub fn max_multiplier(&self) -> f64 {
        self.multipliers
            .iter()
            .map(|m| m.norm())
            .fold(0.0, f64::max)
    }

    /// Multipliers with |μ| > 1 + [`super::STABILITY_TOLERANCE`].
    pub fn unstable(&self) -> usize {
        self.multipliers
            .iter()
            .filter(|m| m.norm() > 1.0 + super::STABILITY_TOLERANCE)
            .count()
    }
}

/// The reduced coordinates of the module doc: which entries of z = [θ, θ'] are kept and
/// how each floating component is turned back.
struct Reduced<'a> {
    net: &'a Network,
    /// For inertia i, the first inertia of its floating component (`None`: grounded).
    first_member: Vec<Option<usize>>,
    /// The indices of z kept in the state x.
    kept: Vec<usize>,
}

impl<'a> Reduced<'a> {
    fn new(net: &'a Network) -> Self {
        let n = net.n_inertias();
        let first_member: Vec<Option<usize>> = (0..n)
            .map(|i| {
                net.stiffness_component(i)
                    .and_then(|c| (0..n).find(|&m| net.stiffness_component(m) == Some(c)))
            })
            .collect();
        let kept = (0..2 * n)
            .filter(|&k| k >= n || first_member[k] != Some(k))
            .collect();
        Reduced {
            net,
            first_member,
            kept,
        }
    }

    /// z turned back (each floating component by its first inertia's angle), as x.
    fn reduce(&self, z: &[f64]) -> Vec<f64> {
        let mut z = z.to_vec();
        for (i, m) in self.first_member.iter().enumerate() {
            if let Some(m) = *m {
                if m != i {
                    z[i] -= z[m];
                }
            }
        }
        self.kept.iter().map(|&k| z[k]).collect()
    }

    /// x as z, each floating component's first inertia at angle 0.
    fn expand(&self, x: &[f64]) -> Vec<f64> {
        let mut z = vec![0.0; 2 * self.net.n_inertias()];
        for (&k, &v) in self.kept.iter().zip(x) {
            z[k] = v;
        }
        z
    }

    /// Whether entry `k` of x is an angle (else a speed).
    fn is_angle(&self, k: usize) -> bool {
        self.kept[k] < self.net.n_inertias()
    }

    /// The largest |angle| and |speed| of x (each at least `f64::MIN_POSITIVE`).
    fn sizes(&self, x: &[f64]) -> (f64, f64) {
        let mut s = (f64::MIN_POSITIVE, f64::MIN_POSITIVE);
        for (k, v) in x.iter().enumerate() {
            if self.is_angle(k) {
                s.0 = s.0.max(v.abs());
            } else {
                s.1 = s.1.max(v.abs());
            }
        }
        s
    }
}

/// The reduced state one period after x (from t = 0, the applied torques' phase).
fn period_map(red: &Reduced<'_>, omega: f64, x: &[f64]) -> Result<Vec<f64>> {
    let period = TAU / omega;
    let z0 = red.expand(x);
    let h_max = period / (10.0 * red.net.max_order().max(1) as f64);
    let mut driver = CoulombNetworkDriver::new(red.net, omega, 0.0, &z0, TOLERANCES, h_max);
    driver
        .advance(period, &[], &mut |_, _, _, _| {})
        .map_err(|source: DriverError| Error::TimeIntegration { omega, source })?;
    Ok(red.reduce(&driver.stepper.y))
}

/// max over the entries of |a − b| relative to the largest entry of b's kind.
fn relative_gap(red: &Reduced<'_>, a: &[f64], b: &[f64]) -> f64 {
    let (angles, speeds) = red.sizes(b);
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(k, (x, y))| (x - y).abs() / if red.is_angle(k) { angles } else { speeds })
        .fold(0.0, f64::max)
}

/// Φ = ∂P/∂x at x by central differences, each entry's step relative to the size of its kind.
fn jacobian(red: &Reduced<'_>, omega: f64, x: &[f64]) -> Result<DMatrix<f64>> {
    let ns = x.len();
    let (angles, speeds) = red.sizes(x);
    let mut phi = DMatrix::<f64>::zeros(ns, ns);
    for j in 0..ns {
        let size = if red.is_angle(j) { angles } else { speeds };
        let h = STEP * (x[j].abs() + size);
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[j] += h;
        minus[j] -= h;
        let (p, m) = (
            period_map(red, omega, &plus)?,
            period_map(red, omega, &minus)?,
        );
        for i in 0..ns {
            phi[(i, j)] = (p[i] - m[i]) / (2.0 * h);
        }
    }
    Ok(phi)
}

/// The Floquet multipliers of the harmonic-balance solution `coeffs` (nf slip signals) of
/// `params`' network at Ω with exact clutches (module doc). Errs where `params` is not a
/// driveline, where the integration fails, and where no fixed point of the period map is found
/// from the harmonic-balance state (a subharmonic or chaotic response: not located).
pub fn network_coulomb_floquet(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<CoulombMultipliers> {
    let net = params.driveline()?;
    let red = Reduced::new(net);
    let z = network_state_from_hbm(net, omega, settings, coeffs)?;
    let mut x = red.reduce(&z);
    let ns = x.len();
    let mut periods = 0;
    let finish = |red: &Reduced<'_>, x: &[f64], step: usize, periods: &mut usize| {
        let phi = jacobian(red, omega, x)?;
        *periods += 2 * x.len();
        let mut multipliers = eigenvalues(&phi)?;
        multipliers.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
        Ok(CoulombMultipliers {
            multipliers,
            newton_steps: step,
            periods: *periods,
        })
    };
    // A chord iteration: Φ from the start is kept while each step cuts the gap tenfold (Φ
    // changes little near the orbit), taken afresh where it does not; Φ of the result at
    // the end. The state closest to the orbit so far: (gap, state, its step).
    let mut best: Option<(f64, Vec<f64>, usize)> = None;
    let mut chord: Option<nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>> = None;
    let mut previous = f64::INFINITY;
    for step in 0..NEWTON_STEPS {
        let px = period_map(&red, omega, &x)?;
        periods += 1;
        let gap = relative_gap(&red, &px, &x);
        if gap <= SETTLE_TOLERANCE {
            return finish(&red, &x, step, &mut periods);
        }
        // A chord step that cuts the gap less than tenfold: Φ afresh (Newton's own rate).
        let slow = gap > 0.1 * previous;
        let stalled = gap > 0.5 * previous;
        if stalled && best.as_ref().is_some_and(|b| b.0 <= STALL_TOLERANCE) {
            // The integration's noise floor: the best state's Φ (STALL_TOLERANCE).
            let (_, at_x, at) = best.take().expect("checked");
            return finish(&red, &at_x, at, &mut periods);
        }
        if best.as_ref().is_none_or(|b| gap < b.0) {
            best = Some((gap, x.clone(), step));
        }
        if chord.is_none() || slow {
            let phi = jacobian(&red, omega, &x)?;
            periods += 2 * ns;
            // Least squares: a clutch with a spring in parallel that stays stuck holds any
            // pre-twist, a multiplier at +1 whose direction the step leaves alone (a
            // continuum of orbits, the one the harmonic balance chose among them is kept).
            chord = Some((phi - DMatrix::<f64>::identity(ns, ns)).svd(true, true));
        }
        let svd = chord.as_ref().expect("set above");
        let residual = DVector::from_iterator(ns, px.iter().zip(&x).map(|(p, y)| p - y));
        // Singular values below 1e-5 of the largest are the differences' noise (STEP's doc).
        let floor = 1e-5 * svd.singular_values.max();
        let delta = svd
            .solve(&residual, floor)
            .map_err(|_| Error::ExactFrictionStability {
                what: "a network's event-driven period map (no step on P(x) = x)",
            })?;
        for (v, d) in x.iter_mut().zip(delta.iter()) {
            *v -= d;
        }
        previous = gap;
    }
    match best {
        Some((gap, at_x, at)) if gap <= STALL_TOLERANCE => finish(&red, &at_x, at, &mut periods),
        _ => Err(Error::ExactFrictionStability {
            what: "a network's event-driven period map (no fixed point found from the harmonic-balance state)",
        }),
    }
}

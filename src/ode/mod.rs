//! Ordinary differential equations of the built-in systems: the Dormand–Prince integrator
//! ([`dopri5`]), the smooth and the exact-Coulomb right-hand sides ([`models`]) and the drivers
//! that advance them, event by event for the exact law ([`drivers`]).
//!
//! A layer below [`crate::stability`], so that the exact law's monodromy matrix
//! (`stability::coulomb`) integrates the same event-driven flow as `integrate`'s steady states;
//! [`crate::integrate`] re-exports all three modules under their old paths.

pub mod dopri5;
pub mod drivers;
pub mod models;
pub mod network;

use crate::params::{HbmSettings, Params};

/// The state at τ = 0 of a harmonic-balance solution, in the order of
/// [`crate::model::state_space`]: the slip and δ2 at the first sample and δ2' from δ2's sine
/// coefficients (for the one-mass systems δ' is the slip itself). The exact law's slip is
/// the projection's (`hbm::dlft::slip_and_friction`).
pub fn state_from_coeffs(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Vec<f64> {
    use crate::hbm::aft::Aft;
    use crate::model::{Operators, StateSpace};
    let ops = Operators::new(params, omega, settings);
    let aft = Aft::new(settings.samples);
    let mut ws = aft.scratch();
    let (n, dim) = (settings.samples, settings.n_coeffs());
    let (mut tmp, mut v, mut f) = (vec![0.0; dim], vec![0.0; n], vec![0.0; n]);
    crate::hbm::dlft::slip_and_friction(&ops, 0, coeffs, &aft, &mut ws, &mut tmp, &mut v, &mut f);
    let d1p0 = if ops.d1p == ops.p {
        v[0]
    } else {
        Operators::apply(&ops.d1p, coeffs, &mut tmp);
        tmp[0] + (1..=settings.harmonics).map(|k| tmp[2 * k]).sum::<f64>()
    };
    // δ2 = S·a + T·c, c = Δ⁺ f; at τ = 0 the sines vanish.
    let mut c = vec![0.0; dim];
    aft.analyze(&f, &mut c, &mut ws);
    let mut b = vec![0.0; dim];
    Operators::apply(&ops.s, coeffs, &mut b);
    Operators::apply_add(&ops.t, &c, &mut b);
    let d20 = b[0] + (1..=settings.harmonics).map(|k| b[2 * k]).sum::<f64>();
    let model = StateSpace::new(params, omega);
    let d2p = if model.dim == 3 {
        (1..=settings.harmonics)
            .map(|k| k as f64 * omega * b[2 * k - 1])
            .sum()
    } else {
        d1p0
    };
    model.state_from(d1p0, d20, d2p)
}

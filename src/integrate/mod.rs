//! Time-domain validation of the harmonic balance: direct integration of the equations of motion.
//!
//! Two integrations of the state equations of [`crate::model::state_space`], both checked
//! against closed forms in `tests/time_domain.rs`:
//!
//! * **The smoothed law** (tanh of eq. 31, the decaying law of eq. 40, the viscous coupling of
//!   eq. 5, Duffing's cubic) by a Dormand–Prince RK5(4) with adaptive steps and dense output
//!   ([`dopri5`]), exactly the equations the MHBM balances, so differences are the MHBM's own
//!   truncation and convergence error.
//! * **Exact Coulomb friction**, event-driven ([`drivers::CoulombDriver`]): stick while the
//!   torque that holds δ1' = 0 stays within ±1 (eq. 4a with δ1'' = 0 for the torsional system),
//!   slip with f = ±1 or the decaying law's kinetic value (eq. 38); every transition is located by
//!   root finding on the dense output and the integration restarts there. The difference from the
//!   smoothed integration is the effect of the regularisation σ.
//!
//! **Steady state** ([`steady_state`]): integrate period by period from τ = 0 until two successive
//! periods agree (largest difference over the N samples of δ1' and δ2, relative to each signal's
//! peak, below `period_tol`; because the successive difference of a transient decaying by ρ per
//! period understates its distance from the orbit by ρ/(1 − ρ), the extrapolated remainder must be
//! below `period_tol` too). The last period, sampled at τ_k = k·P/N like the AFT, fills the
//! sweep.csv columns through [`crate::results::Summary::from_samples`], with the δ2 harmonics from
//! an FFT of the samples. No convergence within `max_periods` is reported as
//! [`Periodicity::NotPeriodic`] (with a period-k test for subharmonics) and never summarised.
//!
//! **Stiffness.** The tanh law at σ = 50 has ∂f/∂v = σ in stick, so the δ1' equation has the
//! eigenvalue −σ(1 + I1)/I1 (torsional) or −σ/I1 (simplified), and DOPRI5's stability boundary
//! (|hλ| ≈ 3.3) caps the step there at ≈ 0.06 for the paper's I1 = 10 and at ≈ 6.6e-4 for
//! I1 = 0.01. Measured steady states (steps per period, rtol 1e-6 → 1e-9; `tests/time_domain.rs`):
//!
//! | case                                   | tanh σ = 50   | exact Coulomb |
//! |----------------------------------------|---------------|---------------|
//! | paper case, Ω = 0.25 (54 % stick)      | 397 → 1440    | 77 → 309      |
//! | paper case, σ = 500, Ω = 0.25          | 1795 → 3901   | 77 → 309      |
//! | torsional I1 = 0.1, Ω = 0.5            | 957 → 3080    | 63 → 259      |
//! | simplified I1 = 0.01, T_p = 1.2, Ω = 0.5 (42 % stick) | 5674 → 10269 | 65 → 258 |
//!
//! At I1 = 0.01 the tanh count barely moves with the tolerance (stability-limited: the bound is
//! 8000 steps per period), but even that is ~0.2-0.4 s per steady state on one core, so no
//! implicit (Rosenbrock/Radau) method is provided; the exact-Coulomb integration, which has no
//! fast mode at all, is 20-90 times cheaper wherever stick dominates.
//!
//! **Torsional networks** (`system = "driveline"`) integrate their whole state [θ, θ'] with the
//! smooth laws by DOPRI5 in [`network`] ([`network_steady_state`]), period after period from
//! rest or from a harmonic-balance solution, into the [`crate::results::driveline::NetworkPeriod`] that
//! the harmonic balance fills too; with exact Coulomb clutches, event-driven, in
//! [`network_coulomb`] ([`network_coulomb_steady_state`]).

// The integrator and the built-in systems' right-hand sides live a layer down (`ode`), where
// the exact law's Floquet multipliers (`stability::coulomb`) can reach them too.
pub use crate::ode::{dopri5, drivers, models};
pub mod network;
pub mod network_coulomb;
pub mod network_report;
pub mod steady;
pub mod time_report;
pub mod validate;

pub use dopri5::{Dopri5, Stats, Tolerances};
pub use network::{
    network_state_from_hbm, network_steady_state, NetworkIntegration, NetworkStart,
    NetworkSteadyState,
};
pub use network_coulomb::{network_coulomb_steady_state, CoulombSteadyState};
pub use steady::{
    solve_mhbm, state_from_coeffs, steady_state, steady_state_observed, Initial, PeriodSamples,
    Periodicity, SteadyState,
};
pub use validate::{
    validate, validate_observed, Comparison, ValidationConfig, ValidationPoint, ValidationReport,
};

use crate::error::InvalidInput;
use crate::params::System;
use serde::Serialize;

/// Which integration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The case's smooth law by DOPRI5.
    Smooth,
    /// Exact Coulomb friction, event-driven.
    Coulomb,
}

impl Method {
    /// The name in CSV and reports: `tanh` for the smoothed friction laws (tanh or decaying,
    /// both regularised by tanh(σv)), `rk45` for the smooth nonlinearities (viscous, cubic).
    pub fn label(self, system: System) -> &'static str {
        match self {
            Method::Smooth if system.has_friction() => "tanh",
            Method::Smooth => "rk45",
            Method::Coulomb => "coulomb",
        }
    }
}

/// Settings of the time integrations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IntegrationSettings {
    /// Relative tolerance of DOPRI5's error norm.
    pub rtol: f64,
    /// Absolute tolerance of DOPRI5's error norm.
    pub atol: f64,
    /// Two successive periods agree when their largest relative difference is below this.
    pub period_tol: f64,
    /// Periods integrated before the first comparison (the stated transient).
    pub transient_periods: usize,
    /// The limit: no convergence by then means not periodic.
    pub max_periods: usize,
    /// Periods kept for the time histories (K of `stickslip time`).
    pub record_periods: usize,
    /// Report progress to the observer of [`steady_state_observed`] / [`validate_observed`]
    /// (the CLI draws a progress bar on stderr from it).
    pub progress: bool,
}

impl Default for IntegrationSettings {
    fn default() -> Self {
        IntegrationSettings {
            rtol: 1e-9,
            atol: 1e-11,
            period_tol: 1e-6,
            transient_periods: 2,
            max_periods: 20_000,
            record_periods: 1,
            progress: false,
        }
    }
}

impl IntegrationSettings {
    /// Checks the settings before any integration: rtol in [1e-14, 0.1), atol in (0, 0.1),
    /// period_tol in (0, 1), 1 ≤ record_periods ≤ max_periods and transient_periods <
    /// max_periods. Errs with the offending field, spelled as the CLI flag.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        let pos = |field: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v < max {
                Ok(())
            } else {
                Err(InvalidInput::new(
                    field,
                    v,
                    format!("a number in (0, {max})"),
                ))
            }
        };
        pos("rtol", self.rtol, 0.1)?;
        pos("atol", self.atol, 0.1)?;
        pos("period-tol", self.period_tol, 1.0)?;
        if self.rtol < 1e-14 {
            return Err(InvalidInput::new(
                "rtol",
                self.rtol,
                "at least 1e-14 (below that, round-off dominates the error estimate)",
            ));
        }
        if self.max_periods == 0 {
            return Err(InvalidInput::new("max-periods", 0, "an integer >= 1"));
        }
        if self.record_periods == 0 {
            return Err(InvalidInput::new("periods", 0, "an integer >= 1"));
        }
        if self.record_periods > self.max_periods {
            return Err(InvalidInput::new(
                "periods",
                self.record_periods,
                format!("at most max-periods = {}", self.max_periods),
            ));
        }
        if self.transient_periods >= self.max_periods {
            return Err(InvalidInput::new(
                "transient-periods",
                self.transient_periods,
                format!("fewer than max-periods = {}", self.max_periods),
            ));
        }
        Ok(())
    }
}

/// Whether a transient has settled onto its period-P orbit: the last two periods differ by
/// `diff` ≤ `tol`, and the transient that is left is within `tol` too. The successive difference
/// of a transient decaying by ρ = diff/prev_diff per period understates its distance from the
/// orbit by ρ/(1 − ρ) (lightly damped systems: ρ → 1), so that is added; a difference below
/// tol/100 is settled whatever ρ. Shared by the steady states of the built-in systems and of
/// networks.
pub fn settled(diff: f64, prev_diff: f64, tol: f64) -> bool {
    if !(diff.is_finite() && diff <= tol) {
        return false;
    }
    let rho = diff / prev_diff;
    let remaining = if rho.is_finite() && rho < 1.0 {
        diff * rho / (1.0 - rho)
    } else {
        f64::INFINITY
    };
    remaining <= tol || diff <= 1e-2 * tol
}

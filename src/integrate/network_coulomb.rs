//! Event-driven integration of a torsional network (`system = "driveline"`) with exact
//! Coulomb friction in every clutch: the set-valued law whose tanh(σv) regularisation the
//! harmonic balance and [`super::network`] integrate.
//!
//! **The law.** A clutch of capacity T_sf sticks (slip θa' − θb' = 0) while the torque that
//! holds it stays within |T| ≤ T_sf, and slips with T = T_sf·μ(|v|)·sign(v) otherwise:
//! μ = 1 for the tanh law, μ = μk + (1 − μk)e^{−α|v|} for the decaying law (eq. 38, with μs = 1
//! in stick). σ is not used.
//!
//! **Between events** the clutches split into a stuck set S and slipping ones of known sign.
//! With M the inertias, F(t, θ, θ') = T(t) − Kθ − Cθ' the spring, damper and applied torques and
//! B the clutch incidence (column j = e_a − e_b, so the slips are Bᵀθ'),
//!
//! M θ'' = F − B_slip·f_slip − B_S·λ,   with λ such that B_Sᵀ θ'' = 0,
//!
//! i.e. (B_Sᵀ M⁻¹ B_S) λ = B_Sᵀ M⁻¹ (F − B_slip·f_slip): a linear solve of |S| unknowns (by
//! the SVD's least-squares solution where stuck clutches close a loop and the constraints are
//! redundant). The stuck slips stay zero as a linear invariant of every Runge–Kutta stage, so
//! DOPRI5 integrates the reduced motion without the tanh law's fast mode.
//!
//! **Events** (the first sign change of any guard, scanned at interior points of each step and
//! located by Illinois regula falsi on the dense output to 1e-14 relative, as
//! [`super::drivers::CoulombDriver`] does): a slipping clutch's slip reaches zero (guard
//! sign·slip), or a stuck clutch's λ reaches its capacity (guard 1 − |λ|/T_sf). At an event:
//!
//! 1. a stuck clutch whose |λ| reached capacity breaks loose in the direction of λ; a slipping
//!    one whose slip reached zero joins the candidate stuck set;
//! 2. the speeds are projected (in the metric M) onto B_Sᵀθ' = 0 for the candidate set, which
//!    only removes the round-off-sized slip left at the located time;
//! 3. the stuck set is made consistent: λ is solved for the candidate set, the clutch whose
//!    |λ|/T_sf most exceeds 1 is released (slipping in the direction of its λ), and this repeats
//!    until every stuck clutch holds. A clutch that has just come to rest is not released in
//!    the direction it slipped before (its slip was decelerating in that direction, so only
//!    round-off can ask for it), as the single-clutch driver does.
//!
//! More than 50 events within 1e-9·max(|t|, 1) of each other are reported as
//! [`DriverError::Zeno`].
//!
//! **Steady state** exactly as [`super::network::network_steady_state`]: period after period,
//! each floating stiffness component turned back by its first inertia's angle at the start of
//! a period, until two successive periods agree on the slips, speeds and non-drifting twists.
//! The clutch torques of the reported period are the exact ones (λ in stick, the slip torque
//! otherwise).

use super::dopri5::Tolerances;
use super::drivers::DriverError;
use super::network::{
    compared, consistent_mean_speeds, initial_state, network_of, period_difference,
    NetworkIntegration, NetworkStart, NetworkSteadyState, PeriodRecord,
};
use crate::error::{Error, InvalidInput, Result};
use crate::model::network::TwistKind;
use crate::params::{HbmSettings, Params};
use crate::results::driveline::NetworkPeriod;
use std::f64::consts::TAU;

pub use crate::ode::network::{
    ClutchMode, CoulombNetwork, CoulombNetworkDriver, NetworkSampleSink,
};

/// The result of [`network_coulomb_steady_state`]: the steady state in the layout of the
/// smooth integration, and the number of stick/slip events.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CoulombSteadyState {
    /// The steady state (`period.torques` are the exact clutch torques).
    pub steady: NetworkSteadyState,
    /// Stick/slip events over the whole run.
    pub events: usize,
    /// Events in the last period.
    pub events_per_period: usize,
}

/// Integrates `params`' network at Ω with exact Coulomb clutches (module doc) from `start`
/// until two successive periods agree (or `cfg.max_periods`), and returns the last period.
///
/// Errs as [`super::network::network_steady_state`] does, and with [`Error::TimeIntegration`]
/// (its source [`DriverError::Zeno`]) where the events do not progress.
pub fn network_coulomb_steady_state(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    start: NetworkStart,
    cfg: &NetworkIntegration,
) -> Result<CoulombSteadyState> {
    if !(omega.is_finite() && omega > 0.0) {
        return Err(InvalidInput::new("omega", omega, "a finite number > 0").into());
    }
    let net = network_of(params)?;
    params.validate()?;
    settings.validate()?;
    cfg.validate()?;
    let n = net.n_inertias();
    let (y0, start_text) = initial_state(net, omega, settings, start)?;
    let started = std::time::Instant::now();
    let period = TAU / omega;
    let samples = settings.samples;
    let tol = Tolerances {
        rtol: cfg.rtol,
        atol: cfg.atol,
    };
    let h_max = period / (10.0 * net.max_order().max(1) as f64);
    let mut driver = CoulombNetworkDriver::new(net, omega, 0.0, &y0, tol, h_max);
    let fail = |source: DriverError| Error::TimeIntegration { omega, source };
    let nf = net.n_interfaces();
    // One period's clutch torques and accelerations at the samples.
    type Samples = (Vec<Vec<f64>>, Vec<Vec<f64>>);
    let mut last: Option<(PeriodRecord, super::network::Compared, Samples)> = None;
    let mut diff = f64::NAN;
    let mut prev_diff = f64::NAN;
    let mut periodic = false;
    let mut periods = 0;
    let mut steps_per_period = 0;
    let mut events_per_period = 0;
    let mut offsets = vec![0.0; n];
    let first_member: Vec<Option<usize>> = (0..n)
        .map(|i| {
            net.stiffness_component(i)
                .and_then(|c| (0..n).find(|&m| net.stiffness_component(m) == Some(c)))
        })
        .collect();
    for k in 0..cfg.max_periods {
        let t0 = k as f64 * period;
        let t1 = (k + 1) as f64 * period;
        // Turn each floating component back by its first member's angle: the right-hand side
        // (and λ) depends on the angles only through Kθ, which does not change.
        let shift: Vec<f64> = first_member
            .iter()
            .map(|m| m.map_or(0.0, |m| driver.stepper.y[m]))
            .collect();
        for i in 0..n {
            driver.stepper.y[i] -= shift[i];
            offsets[i] += shift[i];
        }
        let times: Vec<f64> = (0..samples)
            .map(|j| t0 + period * j as f64 / samples as f64)
            .collect();
        let mut states = vec![vec![0.0; 2 * n]; samples];
        let mut torques = vec![vec![0.0; samples]; nf];
        let mut accels = vec![vec![0.0; samples]; n];
        let mut record = |j: usize, t: f64, z: &[f64], rhs: &CoulombNetwork<'_>| {
            states[j].copy_from_slice(z);
            let f = rhs.clutch_torques(t, z);
            let mut a = vec![0.0; n];
            rhs.accelerations(t, z, &f, &mut a);
            for (c, v) in f.iter().enumerate() {
                torques[c][j] = *v;
            }
            for (i, v) in a.iter().enumerate() {
                accels[i][j] = *v;
            }
        };
        let z0 = driver.stepper.y.clone();
        record(0, t0, &z0, &driver.rhs);
        let theta0: Vec<f64> = z0[..n].to_vec();
        let steps_before = driver.stepper.stats.accepted;
        let events_before = driver.events;
        driver.advance(t1, &times, &mut record).map_err(&fail)?;
        for z in states.iter_mut() {
            for i in 0..n {
                z[i] += offsets[i];
            }
        }
        steps_per_period = driver.stepper.stats.accepted - steps_before;
        events_per_period = driver.events - events_before;
        periods = k + 1;
        let mean_speeds: Vec<f64> = (0..n)
            .map(|i| (driver.stepper.y[i] - theta0[i]) / period)
            .collect();
        let rec = PeriodRecord {
            states,
            mean_speeds,
        };
        let cmp = compared(net, &rec);
        if let Some((_, before, _)) = &last {
            prev_diff = diff;
            diff = period_difference(&cmp, before);
        }
        last = Some((rec, cmp, (torques, accels)));
        if periods >= cfg.min_periods && super::settled(diff, prev_diff, cfg.period_tol) {
            periodic = true;
            break;
        }
    }
    let (rec, _, (torques, accels)) = last.expect("at least one period (max_periods >= 2)");
    let (mean_speeds, mean_speed_spread) = consistent_mean_speeds(net, &rec.mean_speeds);
    let kinds: Vec<TwistKind> = net
        .springs
        .iter()
        .map(|s| net.twist_kind(&s.ends, &mean_speeds))
        .collect();
    let column =
        |f: &dyn Fn(&[f64]) -> f64| -> Vec<f64> { rec.states.iter().map(|z| f(z)).collect() };
    let slips = (0..nf)
        .map(|j| column(&|z| net.slip_of(j, &z[n..])))
        .collect();
    let twists = (0..net.springs.len())
        .map(|s| column(&|z| net.twist_of(s, &z[..n])))
        .collect();
    let angles = (0..n).map(|i| column(&|z| z[i])).collect();
    let speeds = (0..n).map(|i| column(&|z| z[n + i])).collect();
    let steady = NetworkSteadyState {
        omega,
        period: NetworkPeriod {
            slips,
            torques,
            twists,
            accels,
            kinds,
        },
        angles,
        speeds,
        periods,
        difference: diff,
        periodic,
        mean_speeds,
        mean_speed_spread,
        start: start_text,
        initial_state: y0,
        final_state: (0..2 * n)
            .map(|i| driver.stepper.y[i] + if i < n { offsets[i] } else { 0.0 })
            .collect(),
        stats: driver.stepper.stats,
        steps_per_period,
        elapsed_s: started.elapsed().as_secs_f64(),
    };
    Ok(CoulombSteadyState {
        steady,
        events: driver.events,
        events_per_period,
    })
}

//! Steady state by brute-force integration: period after period until two successive periods
//! agree, then the last period sampled at N points and summarised by the same code as sweep.csv.

use super::dopri5::{Stats, Tolerances};
use super::drivers::{CoulombDriver, Driver, SmoothDriver};
use super::models::{Coulomb, Mode, Smooth};
use super::{IntegrationSettings, Method};
use crate::error::{Error, InvalidInput, Result};
use crate::hbm::aft::Aft;
use crate::model::{Law, StateSpace};
use crate::newton::Solution;
use crate::observe::{Observer, Silent, Task};
use crate::params::{HbmSettings, Params, System};
use crate::results::{Summary, Waveforms};
use serde::Serialize;
use std::collections::VecDeque;
use std::f64::consts::TAU;

/// Where a time integration starts (τ = 0, the excitation's phase zero).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Initial {
    /// The harmonic-balance solution at Ω, evaluated at τ = 0 (falls back to rest, and says
    /// so, if Newton does not converge).
    Mhbm,
    /// All states zero.
    Rest,
    /// An explicit state in the order of [`crate::model::state_space`].
    State(Vec<f64>),
}

/// How the trajectory ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Periodicity {
    /// Two successive periods agree within `period_tol` (and the geometric extrapolation of the
    /// remaining transient is within it too).
    Periodic,
    /// No convergence to a period-P orbit within `max_periods`. `subharmonic` is k where the
    /// motion repeats after k periods instead (k = 2..4), `None` where it repeats after none of
    /// them (quasi-periodic or chaotic). Such a response is never summarised into numbers.
    NotPeriodic {
        /// The largest relative difference between the last two periods (as `difference`).
        last_difference: f64,
        /// k = 2..4 where the motion repeats after k periods (within 10·`period_tol`).
        subharmonic: Option<usize>,
    },
}

/// One period of samples.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PeriodSamples {
    /// τ of each sample (k·P/N from the start of this period).
    pub tau: Vec<f64>,
    /// δ1' (δ' and x' for the one-mass systems) at each sample, the `d1p` column.
    pub d1p: Vec<f64>,
    /// δ2 (δ and x for the one-mass systems) at each sample, the `d2` column.
    pub d2: Vec<f64>,
    /// The transmitted friction torque T_f (or the nonlinear force) at each sample.
    pub tf: Vec<f64>,
    /// The excitation T_m + T_p·sin(Ωτ), eq. (3a) (F·cos(Ωτ) for Duffing), at each sample.
    pub excitation: Vec<f64>,
}

impl PeriodSamples {
    fn new(n: usize) -> Self {
        PeriodSamples {
            tau: vec![0.0; n],
            d1p: vec![0.0; n],
            d2: vec![0.0; n],
            tf: vec![0.0; n],
            excitation: vec![0.0; n],
        }
    }
}

/// The result of one steady-state integration.
#[derive(Debug, Clone, Serialize)]
pub struct SteadyState {
    /// Ω, the dimensionless excitation frequency (eq. 2i).
    pub omega: f64,
    /// Which integration (the smooth law or exact Coulomb).
    pub method: Method,
    /// What the integration started from, in words.
    pub initial: String,
    /// The state at τ = 0, in the order of [`crate::model::state_space`].
    pub initial_state: Vec<f64>,
    /// Whether the trajectory settled to a period-P orbit.
    pub periodicity: Periodicity,
    /// Periods integrated in all.
    pub periods: usize,
    /// The largest relative difference between the last two periods.
    pub difference: f64,
    /// DOPRI5's step and evaluation counts over the whole run.
    pub stats: Stats,
    /// Stick/slip transitions in the last period (exact Coulomb).
    pub events_per_period: usize,
    /// Accepted steps in the last period.
    pub steps_per_period: usize,
    /// The last `record_periods` periods, oldest first (τ measured from τ = 0).
    pub history: Vec<PeriodSamples>,
    /// The last period with its Fourier coefficients (δ2 by FFT of the N samples).
    pub waveforms: Waveforms,
    /// The sweep.csv columns; `None` where the response is not periodic.
    pub summary: Option<Summary>,
    /// Wall-clock time of the run, in seconds.
    pub elapsed_s: f64,
}

impl SteadyState {
    /// Whether two successive periods agreed ([`Periodicity::Periodic`]).
    pub fn is_periodic(&self) -> bool {
        self.periodicity == Periodicity::Periodic
    }
}

/// The Ω that a time integration accepts: a period of 2π/Ω time units takes DOPRI5 steps in
/// proportion to its length at low Ω (below 1e-3 a period is over 6,000 time units: millions of
/// steps per period), and at high Ω the steady state needs ever more periods (above 1e3, more
/// than the default 20,000 periods to decay the transient) and the step underflows.
pub const INTEGRATION_OMEGA: (f64, f64) = (1e-3, 1e3);

/// The most samples a time history writes (periods × N): time.csv stays below about 100 MB.
pub const MAX_HISTORY_SAMPLES: usize = 1 << 20;

/// Checks that a time integration at `omega` is bounded work ([`INTEGRATION_OMEGA`]) for a
/// system whose time unit is that of its natural frequency (the built-in systems).
pub fn check_integration_omega(omega: f64) -> std::result::Result<(), InvalidInput> {
    check_integration_omega_scaled(omega, 1.0)
}

/// The frequency scale of `params`' time unit: 1 for the built-in systems (dimensionless, their
/// natural frequency is of order 1), and for a driveline the largest of √(k/I) and c/I over its
/// inertias (k and c the sums of the springs and dampers at the inertia): the rate of its
/// fastest local motion, which sets the steps a period takes and how fast a transient decays
/// ([`INTEGRATION_OMEGA`] is in units of it; an SI driveline at 6000 rpm runs at Ω ≈ 1257 rad/s
/// with modes of hundreds of rad/s).
pub fn frequency_scale(params: &Params) -> f64 {
    let Some(net) = params
        .network
        .as_ref()
        .filter(|_| params.system == System::Driveline)
    else {
        return 1.0;
    };
    let n = net.n_inertias();
    let (mut k, mut c) = (vec![0.0; n], vec![0.0; n]);
    for s in &net.springs {
        for e in s.ends {
            if let Some(i) = e.index() {
                k[i] += s.stiffness;
                c[i] += s.damping;
            }
        }
    }
    let scale = (0..n)
        .map(|i| (k[i] / net.inertias[i]).sqrt().max(c[i] / net.inertias[i]))
        .fold(0.0f64, f64::max);
    if scale.is_finite() && scale > 0.0 {
        scale
    } else {
        1.0
    }
}

/// [`check_integration_omega`] for a system of frequency scale `scale` ([`frequency_scale`]):
/// Ω/scale within [`INTEGRATION_OMEGA`].
pub fn check_integration_omega_scaled(
    omega: f64,
    scale: f64,
) -> std::result::Result<(), InvalidInput> {
    let (lo, hi) = (INTEGRATION_OMEGA.0 * scale, INTEGRATION_OMEGA.1 * scale);
    if !(omega.is_finite() && omega >= lo && omega <= hi) {
        let unit = if scale == 1.0 {
            String::new()
        } else {
            format!(
                " (1e-3 to 1e3 times this network's frequency scale {scale:.6e}, the largest of sqrt(k/I) and c/I at its inertias)"
            )
        };
        return Err(InvalidInput::new(
            "omega",
            format!("{omega:?}"),
            format!(
                "a number from {lo:e} to {hi:e}{unit} for a time integration (a period of 2*pi/Omega time units: outside this the integration is unbounded work)"
            ),
        ));
    }
    Ok(())
}

/// Checks everything before any work starts.
pub fn check_inputs(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    method: Method,
    cfg: &IntegrationSettings,
) -> std::result::Result<(), InvalidInput> {
    if !(omega.is_finite() && omega > 0.0) {
        return Err(InvalidInput::new("omega", omega, "a finite number > 0"));
    }
    check_integration_omega(omega)?;
    if cfg.record_periods.saturating_mul(settings.samples) > MAX_HISTORY_SAMPLES {
        return Err(InvalidInput::new(
            "periods",
            cfg.record_periods,
            format!(
                "at most {} periods at N = {} (periods x N <= {MAX_HISTORY_SAMPLES} samples written)",
                (MAX_HISTORY_SAMPLES / settings.samples).max(1),
                settings.samples
            ),
        ));
    }
    if params.system == System::Driveline {
        return Err(InvalidInput::new(
            "system",
            "driveline",
            "a built-in system (integrate::network integrates a driveline's whole network)",
        ));
    }
    params.validate()?;
    settings.validate()?;
    cfg.validate()?;
    if method == Method::Coulomb && !Coulomb::supports(params.system) {
        return Err(InvalidInput::new(
            "method",
            format!("coulomb for system {}", params.system.as_str()),
            "exact Coulomb friction for torsional, simplified or den-hartog only",
        ));
    }
    Ok(())
}

/// Solves the harmonic balance at one Ω from a robust start (zeros, eq. 17, σ-homotopy).
pub fn solve_mhbm(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
) -> Result<(Solution, String)> {
    let mut solver = crate::solver::Solver::cpu_sequential(*settings);
    solver.newton_mut().parallel = true;
    crate::sweep::robust_start(&mut solver, params, omega)
}

/// The state at τ = 0 of a harmonic-balance solution, in the order of
/// [`crate::model::state_space`].
pub fn state_from_coeffs(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Vec<f64> {
    crate::ode::state_from_coeffs(params, omega, settings, coeffs)
}

fn relative_difference(a: &PeriodSamples, b: &PeriodSamples) -> f64 {
    let peak = |x: &[f64]| x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-9);
    let diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()))
    };
    let d1 = diff(&a.d1p, &b.d1p) / peak(&b.d1p);
    let d2 = diff(&a.d2, &b.d2) / peak(&b.d2);
    d1.max(d2)
}

/// Integrates to a periodic steady state at Ω (see the module doc of [`super`]).
pub fn steady_state(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    method: Method,
    initial: &Initial,
    cfg: &IntegrationSettings,
) -> Result<SteadyState> {
    steady_state_observed(params, omega, settings, method, initial, cfg, &Silent)
}

/// [`steady_state`], reporting the periods integrated to `observer` where `cfg.progress`.
pub fn steady_state_observed(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    method: Method,
    initial: &Initial,
    cfg: &IntegrationSettings,
    observer: &dyn Observer,
) -> Result<SteadyState> {
    // The case's own law is exact Coulomb: its integration is the event-driven one (the
    // smooth integrator would take the projection of the harmonic balance for a velocity law).
    let method = if params.has_exact_friction() {
        Method::Coulomb
    } else {
        method
    };
    check_inputs(params, omega, settings, method, cfg)?;
    let model = StateSpace::new(params, omega);
    let dim = model.dim;
    let (d1p_state, d2_state) = (model.d1p_state, model.d2_state);
    let (y0, initial_text) = match initial {
        Initial::Rest => (vec![0.0; dim], "rest".to_string()),
        Initial::State(s) => {
            if s.len() != dim {
                return Err(Error::WrongLength {
                    what: "initial state",
                    expected: dim,
                    found: s.len(),
                });
            }
            if let Some(v) = s.iter().find(|v| !v.is_finite()) {
                return Err(InvalidInput::new("initial-state", v, "finite numbers").into());
            }
            (s.clone(), "explicit state".to_string())
        }
        Initial::Mhbm => {
            let (sol, how) = solve_mhbm(params, omega, settings)?;
            if sol.converged() {
                (
                    state_from_coeffs(params, omega, settings, &sol.coeffs),
                    format!(
                        "MHBM solution at tau = 0 (nh = {}, start: {how})",
                        settings.harmonics
                    ),
                )
            } else {
                (
                    vec![0.0; dim],
                    "rest (the MHBM did not converge at this Omega)".to_string(),
                )
            }
        }
    };
    let started = std::time::Instant::now();
    let period = TAU / omega;
    let n = settings.samples;
    let tol = Tolerances {
        rtol: cfg.rtol,
        atol: cfg.atol,
    };
    // At most a tenth of a period per step, so that the dense output follows the forcing.
    let h_max = period / 10.0;
    let mut driver: Box<dyn Driver> = match method {
        Method::Smooth => Box::new(SmoothDriver::new(
            Smooth::new(params, omega),
            0.0,
            &y0,
            tol,
            h_max,
        )),
        Method::Coulomb => Box::new(CoulombDriver::new(
            Coulomb::new(params, omega, Mode::Stick),
            0.0,
            &y0,
            tol,
            h_max,
        )),
    };
    let keep = cfg.record_periods.max(5);
    let mut history: VecDeque<PeriodSamples> = VecDeque::with_capacity(keep + 1);
    let report = cfg.progress;
    if report {
        observer.start(&Task {
            label: format!("{} Omega = {omega}", method.label(params.system)),
            total: cfg.max_periods as u64,
            unit: "period",
        });
    }
    let mut times = vec![0.0; n];
    let mut prev_diff = f64::NAN;
    let mut diff = f64::NAN;
    let mut converged = false;
    let mut periods = 0;
    let mut steps_before = 0;
    let mut steps_per_period = 0;
    let mut events_before = 0;
    let mut events_per_period = 0;
    for k in 0..cfg.max_periods {
        let t0 = k as f64 * period;
        let t1 = (k + 1) as f64 * period;
        for (j, t) in times.iter_mut().enumerate() {
            *t = t0 + period * j as f64 / n as f64;
        }
        let mut s = PeriodSamples::new(n);
        s.tau.copy_from_slice(&times);
        {
            let y = driver.state();
            s.d1p[0] = y[d1p_state];
            s.d2[0] = y[d2_state];
            s.tf[0] = driver.tf_now();
        }
        {
            let mut sink = |j: usize, y: &[f64], tf: f64| {
                s.d1p[j] = y[d1p_state];
                s.d2[j] = y[d2_state];
                s.tf[j] = tf;
            };
            driver
                .advance(t1, &times[1..], &mut |j, y, tf| sink(j + 1, y, tf))
                .map_err(|source| Error::TimeIntegration { omega, source })?;
        }
        for (e, t) in s.excitation.iter_mut().zip(&times) {
            *e = model.excitation(*t);
        }
        periods = k + 1;
        let st = driver.stats();
        steps_per_period = st.accepted - steps_before;
        steps_before = st.accepted;
        events_per_period = driver.events() - events_before;
        events_before = driver.events();
        if let Some(last) = history.back() {
            if k >= cfg.transient_periods {
                prev_diff = diff;
                diff = relative_difference(&s, last);
            }
        }
        history.push_back(s);
        if history.len() > keep {
            history.pop_front();
        }
        if report {
            let message = if diff.is_finite() {
                format!("difference {diff:.2e} (tol {:.0e})", cfg.period_tol)
            } else {
                String::new()
            };
            observer.advance(1, &message);
        }
        if !converged && super::settled(diff, prev_diff, cfg.period_tol) {
            converged = true;
        }
        // Once steady, go on only until the K periods asked for are on record.
        if converged && history.len() >= cfg.record_periods {
            break;
        }
    }
    if report {
        observer.finish();
    }
    let periodicity = if converged {
        Periodicity::Periodic
    } else {
        let last = history.back().expect("at least one period");
        let subharmonic = (2..=4).find(|&k| {
            history.len() > k
                && relative_difference(last, &history[history.len() - 1 - k])
                    <= 10.0 * cfg.period_tol
        });
        Periodicity::NotPeriodic {
            last_difference: diff,
            subharmonic,
        }
    };
    let last = history.back().expect("at least one period").clone();
    let aft = Aft::new(n);
    let mut ws = aft.scratch();
    let mut d2_coeffs = vec![0.0; settings.n_coeffs()];
    aft.analyze(&last.d2, &mut d2_coeffs, &mut ws);
    let mut tf_coeffs = vec![0.0; settings.n_coeffs()];
    aft.analyze(&last.tf, &mut tf_coeffs, &mut ws);
    let waveforms = Waveforms {
        d1p: last.d1p.clone(),
        d2: last.d2.clone(),
        tf: last.tf.clone(),
        excitation: last.excitation.clone(),
        d2_coeffs,
        tf_coeffs,
    };
    let summary = converged.then(|| {
        // Exact Coulomb holds δ1' = 0 exactly in stick: count exactly those samples.
        let threshold = match method {
            Method::Smooth => Law::of(params).stick_threshold(),
            Method::Coulomb => f64::MIN_POSITIVE,
        };
        Summary::from_samples(
            &waveforms.d1p,
            &waveforms.d2,
            &waveforms.tf,
            &waveforms.d2_coeffs,
            threshold,
            params.system,
            params.tp,
        )
    });
    let skip = history.len().saturating_sub(cfg.record_periods);
    Ok(SteadyState {
        omega,
        method,
        initial: initial_text,
        initial_state: y0,
        periodicity,
        periods,
        difference: diff,
        stats: driver.stats(),
        events_per_period,
        steps_per_period,
        history: history.into_iter().skip(skip).collect(),
        waveforms,
        summary,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// Which systems have an exact-Coulomb form.
pub fn coulomb_supported(system: System) -> bool {
    Coulomb::supports(system)
}

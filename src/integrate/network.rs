//! Direct time integration of a torsional network (`system = "driveline"`): the state
//! equations of [`Network::rates`] (smooth laws, the same tanh or decaying law, σ and capacity
//! the harmonic balance uses) by DOPRI5, period after period, to a periodic steady state, whose
//! last period fills a [`NetworkPeriod`] exactly as [`NetworkPeriod::from_hbm`] fills one from
//! a harmonic-balance solution, so that the two compare element by element.
//!
//! **Periods.** The period is P = 2π/Ω (Ω the fundamental of [`Network::torque_at`]); period k
//! is sampled at t = kP + jP/N, j = 0..N, like the AFT. Two successive periods are compared on
//! quantities that are periodic in a steady state even where parts of the network turn at a
//! mean speed:
//!
//! * every clutch's slip,
//! * every inertia's speed minus its mean speed over the period, and that mean speed itself,
//! * every spring's twist whose ends do not drift apart ([`TwistKind::Drifting`] twists grow
//!   without bound and are left out),
//!
//! never on raw angles, which grow without bound on a turning part. Each signal's largest
//! difference is taken relative to its size, floored at 1e-6 of the largest size of its kind:
//! a twist's size is the larger of its peak |x| and its peak-to-peak; a speed's the larger of
//! |mean| and the peak of the speed minus its mean; a slip's the larger of its own and its two
//! ends' speed sizes, because a slip is the difference of two speeds that DOPRI5 holds to
//! rtol·|speed| each, and a stuck clutch's creep (10⁻³ of the speeds) judged on its own would
//! sit on that round-off (~1e-8 relative) and never settle below `period_tol`.
//! The periods agree when the largest of these is below `period_tol` and, as in
//! [`super::steady`], the geometric extrapolation of the remaining transient (ρ/(1 − ρ) times
//! the last difference, ρ the ratio of the last two) is below it too. No agreement within
//! `max_periods` is reported as `periodic = false`, with the last difference; such a period
//! is still returned (it is the last one integrated), and
//! [`NetworkSteadyState::require_periodic`] turns it into [`Error::NotPeriodic`].
//!
//! **Mean speeds and twist kinds.** Each inertia's mean speed over the last period is
//! (θ(t + P) − θ(t))/P. In a periodic steady state every inertia of one floating stiffness
//! component ([`Network::stiffness_component`]) turns at exactly the same mean speed and a
//! grounded one at none, so the measured speeds are averaged over each component (and set to
//! 0 where grounded) before [`Network::twist_kind`] classifies the springs; otherwise the
//! remaining transient (of order `period_tol`) would make a spring's two ends differ by more
//! than that function's 1e-9 and call a determined twist drifting. The largest correction is
//! reported as [`NetworkSteadyState::mean_speed_spread`].
//!
//! **Bounded angles.** At the start of every period each floating stiffness component is
//! turned back by the angle of its first inertia. No spring ties such a component to anything
//! outside it, so K·θ, and with it the right-hand side, does not change (the stepper's
//! first-same-as-last stage stays valid); the angles in the stepper stay of the size of the
//! twists instead of growing by the mean speed times t, so their error control (rtol·|θ|)
//! does not loosen period after period. The angles reported (`angles`, the twists,
//! `final_state`) have the turns added back.
//!
//! **Starts.** From rest, from an explicit state, or from a harmonic-balance solution at the
//! same Ω ([`NetworkStart::Hbm`]): θ(0) = Σ of the angle coefficients of [`Network::response`]
//! at t = 0 (the mean plus every cosine coefficient) and θ'(0) = the mean speed v0 plus the
//! derivative of the harmonics (Σ hΩ·sine coefficient), so an integration from there only has
//! to remove the harmonic balance's own truncation error and converges in a few periods.
//!
//! **Stiffness.** In stick the tanh law's slope σ·T_sf couples the two ends of a clutch with
//! the eigenvalue ≈ −σ·T_sf·(1/I_a + 1/I_b), and DOPRI5's stability boundary (|hλ| ≈ 3.3)
//! caps the step there; with the moderate inertias of a driveline and σ = 30-50 that is a few
//! hundred steps per period, so no implicit method is needed.

use super::dopri5::{Dopri5, Stats, Tolerances};
use super::drivers::DriverError;
use crate::error::{Error, InvalidInput, Result};
use crate::model::network::TwistKind;
use crate::model::Law;
use crate::params::network::Network;
use crate::params::{HbmSettings, Params};
use crate::results::driveline::NetworkPeriod;
use serde::Serialize;
use std::f64::consts::TAU;

/// Where a network's time integration starts (t = 0, every torque at its phase zero).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NetworkStart {
    /// Every angle and speed zero.
    Rest,
    /// An explicit state z = [θ (N angles), θ' (N speeds)].
    State(Vec<f64>),
    /// A harmonic-balance solution at the same Ω and settings: its nf slip signals'
    /// coefficients (2nh + 1 each, interface after interface), evaluated at t = 0 through
    /// [`network_state_from_hbm`].
    Hbm(Vec<f64>),
}

/// Settings of a network's steady-state integration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NetworkIntegration {
    /// Relative tolerance of DOPRI5's error norm.
    pub rtol: f64,
    /// Absolute tolerance of DOPRI5's error norm.
    pub atol: f64,
    /// Two successive periods agree when their largest relative difference (module doc) is
    /// below this.
    pub period_tol: f64,
    /// Periods integrated before the first comparison can end the run (at least 2: the first
    /// comparison is between periods 1 and 2).
    pub min_periods: usize,
    /// The limit: no agreement by then is reported as not periodic.
    pub max_periods: usize,
}

impl Default for NetworkIntegration {
    /// rtol 1e-10 and atol 1e-12 (integration errors of ~1e-9 at most, far below both
    /// `period_tol` = 1e-7 and any comparison with the harmonic balance), 2 to 2000 periods.
    fn default() -> Self {
        NetworkIntegration {
            rtol: 1e-10,
            atol: 1e-12,
            period_tol: 1e-7,
            min_periods: 2,
            max_periods: 2000,
        }
    }
}

impl NetworkIntegration {
    /// Checks rtol in [1e-14, 0.1), atol in (0, 0.1), period_tol in (0, 1) and
    /// 2 ≤ min_periods ≤ max_periods; errs with the offending field.
    pub fn validate(&self) -> std::result::Result<(), InvalidInput> {
        let within = |field: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v >= lo && v < hi {
                Ok(())
            } else {
                Err(InvalidInput::new(
                    field,
                    v,
                    format!("a number in [{lo:e}, {hi}) and > 0"),
                ))
            }
        };
        within("rtol", self.rtol, 1e-14, 0.1)?;
        within("atol", self.atol, 0.0, 0.1)?;
        within("period-tol", self.period_tol, 0.0, 1.0)?;
        if self.min_periods < 2 {
            return Err(InvalidInput::new(
                "min-periods",
                self.min_periods,
                "an integer >= 2 (two periods are needed for one comparison)",
            ));
        }
        if self.max_periods < self.min_periods {
            return Err(InvalidInput::new(
                "max-periods",
                self.max_periods,
                format!("an integer >= min-periods = {}", self.min_periods),
            ));
        }
        Ok(())
    }
}

/// The result of one network steady-state integration.
#[derive(Debug, Clone, Serialize)]
pub struct NetworkSteadyState {
    /// Ω, the fundamental of the torques.
    pub omega: f64,
    /// The last period integrated, sampled at t = t0 + jP/N (t0 its start), in the layout of
    /// [`NetworkPeriod::from_hbm`]: the twists include the mean twist (and, for drifting
    /// springs, the drift); `kinds` from the mean speeds below.
    pub period: NetworkPeriod,
    /// Every inertia's angle at the samples of the last period (unbounded on turning parts).
    pub angles: Vec<Vec<f64>>,
    /// Every inertia's speed at the samples of the last period.
    pub speeds: Vec<Vec<f64>>,
    /// Periods integrated in all.
    pub periods: usize,
    /// The largest relative difference between the last two periods (module doc; `nan` where
    /// only one period was integrated).
    pub difference: f64,
    /// Whether two successive periods agreed within `period_tol`.
    pub periodic: bool,
    /// Each inertia's mean speed over the last period, averaged over its floating stiffness
    /// component and 0 where it is grounded (module doc).
    pub mean_speeds: Vec<f64>,
    /// The largest |measured − averaged| of the mean speeds: how far the last period still is
    /// from a steady state in the mean motion.
    pub mean_speed_spread: f64,
    /// What the integration started from, in words.
    pub start: String,
    /// The state z = [θ, θ'] at t = 0.
    pub initial_state: Vec<f64>,
    /// The state at the end of the last period (t = periods·P): where a continuation at the
    /// next Ω may start.
    pub final_state: Vec<f64>,
    /// DOPRI5's counts over the whole run.
    pub stats: Stats,
    /// Accepted steps in the last period.
    pub steps_per_period: usize,
    /// Wall-clock time of the run, in seconds.
    pub elapsed_s: f64,
}

impl NetworkSteadyState {
    /// `self` where the periods agreed, [`Error::NotPeriodic`] otherwise.
    pub fn require_periodic(self) -> Result<Self> {
        if self.periodic {
            Ok(self)
        } else {
            Err(Error::NotPeriodic {
                periods: self.periods,
                periodicity: format!(
                    "successive periods still differ by {:.3e} at Omega = {}",
                    self.difference, self.omega
                ),
            })
        }
    }
}

/// The network of a driveline's parameters, or the error that names what is missing.
pub(super) fn network_of(params: &Params) -> std::result::Result<&Network, InvalidInput> {
    params.driveline()
}

pub use crate::ode::network::network_state_from_hbm;

/// One period's samples of the full state, with what the comparison needs.
pub(super) struct PeriodRecord {
    /// z at each sample (2N entries each).
    pub(super) states: Vec<Vec<f64>>,
    /// (θ(t0 + P) − θ(t0))/P per inertia.
    pub(super) mean_speeds: Vec<f64>,
}

/// The measured mean speeds averaged over each floating stiffness component, 0 where
/// grounded; and the largest correction.
pub(super) fn consistent_mean_speeds(net: &Network, measured: &[f64]) -> (Vec<f64>, f64) {
    let n = net.n_inertias();
    let mut sums: Vec<(f64, usize)> = Vec::new();
    for (i, v) in measured.iter().enumerate() {
        if let Some(c) = net.stiffness_component(i) {
            if sums.len() <= c {
                sums.resize(c + 1, (0.0, 0));
            }
            sums[c].0 += v;
            sums[c].1 += 1;
        }
    }
    let speeds: Vec<f64> = (0..n)
        .map(|i| {
            net.stiffness_component(i)
                .map_or(0.0, |c| sums[c].0 / sums[c].1 as f64)
        })
        .collect();
    let spread = measured
        .iter()
        .zip(&speeds)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    (speeds, spread)
}

/// The signals compared between periods (module doc): slips, speeds minus their mean, and the
/// twists of springs that do not drift, each row one signal; plus the mean speeds.
pub(super) struct Compared {
    slips: Vec<Vec<f64>>,
    /// Each slip's size: the larger of its own (peak |u| or peak-to-peak) and its two ends'
    /// speed sizes.
    slip_sizes: Vec<f64>,
    speeds_ac: Vec<Vec<f64>>,
    /// Each speed's size: the larger of |mean| and the peak of the speed minus its mean.
    speed_sizes: Vec<f64>,
    twists: Vec<Vec<f64>>,
    twist_sizes: Vec<f64>,
    mean_speeds: Vec<f64>,
}

pub(super) fn compared(net: &Network, rec: &PeriodRecord) -> Compared {
    let n = net.n_inertias();
    let (means, _) = consistent_mean_speeds(net, &rec.mean_speeds);
    let level = |x: &[f64]| peak(x).max(peak_to_peak(x));
    let slips: Vec<Vec<f64>> = (0..net.n_interfaces())
        .map(|j| rec.states.iter().map(|z| net.slip_of(j, &z[n..])).collect())
        .collect();
    let mut speeds_ac = Vec::with_capacity(n);
    let mut speed_sizes = Vec::with_capacity(n);
    for i in 0..n {
        let m = rec.states.iter().map(|z| z[n + i]).sum::<f64>() / rec.states.len() as f64;
        let ac: Vec<f64> = rec.states.iter().map(|z| z[n + i] - m).collect();
        speed_sizes.push(peak(&ac).max(m.abs()));
        speeds_ac.push(ac);
    }
    let slip_sizes = net
        .clutches
        .iter()
        .zip(&slips)
        .map(|(c, u)| {
            let end = |k: usize| c.ends[k].index().map_or(0.0, |i| speed_sizes[i]);
            level(u).max(end(0)).max(end(1))
        })
        .collect();
    let twists: Vec<Vec<f64>> = net
        .springs
        .iter()
        .enumerate()
        .filter(|(_, s)| net.twist_kind(&s.ends, &means) != TwistKind::Drifting)
        .map(|(s, _)| {
            rec.states
                .iter()
                .map(|z| net.twist_of(s, &z[..n]))
                .collect()
        })
        .collect();
    let twist_sizes = twists.iter().map(|x| level(x)).collect();
    Compared {
        slips,
        slip_sizes,
        speeds_ac,
        speed_sizes,
        twists,
        twist_sizes,
        mean_speeds: rec.mean_speeds.clone(),
    }
}

fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

fn peak_to_peak(x: &[f64]) -> f64 {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    hi - lo
}

/// The largest relative difference of one kind of signal (rows of `a` against `b`), each row
/// relative to its size in `sizes`, floored at 1e-6 of the kind's largest size.
fn group_difference(a: &[Vec<f64>], b: &[Vec<f64>], sizes: &[f64]) -> f64 {
    let floor = 1e-6 * sizes.iter().fold(0.0f64, |m, &s| m.max(s)) + 1e-300;
    a.iter()
        .zip(b)
        .zip(sizes)
        .map(|((x, y), &s)| {
            let d = x
                .iter()
                .zip(y)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            d / s.max(floor)
        })
        .fold(0.0f64, f64::max)
}

/// The largest relative difference between two successive periods (module doc).
pub(super) fn period_difference(a: &Compared, b: &Compared) -> f64 {
    let slips = group_difference(&a.slips, &b.slips, &b.slip_sizes);
    let speeds = group_difference(&a.speeds_ac, &b.speeds_ac, &b.speed_sizes);
    // The twists compared are those that do not drift in the later period; a spring that
    // changes kind between the two (a transient still far from the orbit) is a difference of 1.
    let twists = if a.twists.len() == b.twists.len() {
        group_difference(&a.twists, &b.twists, &b.twist_sizes)
    } else {
        1.0
    };
    let floor = 1e-6 * b.speed_sizes.iter().fold(0.0f64, |m, &s| m.max(s)) + 1e-300;
    let means = a
        .mean_speeds
        .iter()
        .zip(&b.mean_speeds)
        .zip(&b.speed_sizes)
        .map(|((x, y), &s)| (x - y).abs() / s.max(floor))
        .fold(0.0f64, f64::max);
    slips.max(speeds).max(twists).max(means)
}

/// The state z = [θ, θ'] at t = 0 of `start`, with what it is in words; errs on a state of
/// the wrong length or not finite.
pub(super) fn initial_state(
    net: &Network,
    omega: f64,
    settings: &HbmSettings,
    start: NetworkStart,
) -> Result<(Vec<f64>, String)> {
    let n = net.n_inertias();
    let (y0, start_text) = match start {
        NetworkStart::Rest => (vec![0.0; 2 * n], "rest".to_string()),
        NetworkStart::State(z) => {
            if z.len() != 2 * n {
                return Err(Error::WrongLength {
                    what: "initial state [angles, speeds]",
                    expected: 2 * n,
                    found: z.len(),
                });
            }
            (z, "explicit state".to_string())
        }
        NetworkStart::Hbm(coeffs) => (
            network_state_from_hbm(net, omega, settings, &coeffs)?,
            format!(
                "harmonic-balance solution at t = 0 (nh = {})",
                settings.harmonics
            ),
        ),
    };
    if let Some(v) = y0.iter().find(|v| !v.is_finite()) {
        return Err(InvalidInput::new("initial-state", v, "finite numbers").into());
    }
    Ok((y0, start_text))
}

/// Integrates `params`' network at Ω from `start` until two successive periods agree (or
/// `cfg.max_periods`), and returns the last period (see the module doc). `settings` gives N,
/// the samples per period, and, for [`NetworkStart::Hbm`], the layout of the coefficients.
///
/// Errs before any work for an Ω that is not finite and > 0, parameters that are not a
/// driveline with its network, invalid `settings` or `cfg`, and a start of the wrong length or
/// not finite; during it, with [`Error::TimeIntegration`] where a step fails.
pub fn network_steady_state(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    start: NetworkStart,
    cfg: &NetworkIntegration,
) -> Result<NetworkSteadyState> {
    if !(omega.is_finite() && omega > 0.0) {
        return Err(InvalidInput::new("omega", omega, "a finite number > 0").into());
    }
    if params.has_exact_friction() {
        // Exact Coulomb clutches: the network's own integration is the event-driven one (the
        // smooth right-hand side would take the projection for a velocity law).
        return super::network_coulomb::network_coulomb_steady_state(
            params, omega, settings, start, cfg,
        )
        .map(|r| r.steady);
    }
    let net = network_of(params)?;
    params.validate()?;
    settings.validate()?;
    cfg.validate()?;
    let n = net.n_inertias();
    let (y0, start_text) = initial_state(net, omega, settings, start)?;
    let started = std::time::Instant::now();
    let rhs = (2 * n, |t: f64, z: &[f64], dz: &mut [f64]| {
        net.rates(omega, t, z, dz)
    });
    let period = TAU / omega;
    let samples = settings.samples;
    let tol = Tolerances {
        rtol: cfg.rtol,
        atol: cfg.atol,
    };
    // At most a tenth of the highest order's period per step, so that the dense output
    // follows the forcing even where the error estimate would allow more.
    let h_max = period / (10.0 * net.max_order().max(1) as f64);
    let mut stepper = Dopri5::new(&rhs, 0.0, &y0, tol, h_max, 0.0);
    let fail = |source: DriverError| Error::TimeIntegration { omega, source };
    let mut last: Option<(PeriodRecord, Compared)> = None;
    let mut diff = f64::NAN;
    let mut prev_diff = f64::NAN;
    let mut periodic = false;
    let mut periods = 0;
    let mut steps_per_period = 0;
    // The angle each floating component has been turned back by (per inertia; module doc).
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
        // does not change (no spring ties the component to anything outside it), so the
        // stepper's first-same-as-last stage stays valid, and the angles stay bounded.
        let shift: Vec<f64> = first_member
            .iter()
            .map(|m| m.map_or(0.0, |m| stepper.y[m]))
            .collect();
        for i in 0..n {
            stepper.y[i] -= shift[i];
            offsets[i] += shift[i];
        }
        let times: Vec<f64> = (0..samples)
            .map(|j| t0 + period * j as f64 / samples as f64)
            .collect();
        let mut states = vec![vec![0.0; 2 * n]; samples];
        states[0].copy_from_slice(&stepper.y);
        let theta0: Vec<f64> = stepper.y[..n].to_vec();
        let steps_before = stepper.stats.accepted;
        let mut next = 1;
        while stepper.t < t1 {
            let lim = t1 - stepper.t;
            let d = stepper.step(&rhs, lim).map_err(|e| fail(e.into()))?;
            // The step that reaches t1 to round-off ends the period exactly there.
            let hi = if t1 - d.t1() < 1e-12 * t1.abs().max(1.0) {
                t1
            } else {
                d.t1()
            };
            while next < samples && times[next] <= hi {
                d.eval(times[next], &mut states[next]);
                next += 1;
            }
            if hi == t1 {
                stepper.t = t1;
            }
        }
        for z in states.iter_mut() {
            for i in 0..n {
                z[i] += offsets[i];
            }
        }
        steps_per_period = stepper.stats.accepted - steps_before;
        periods = k + 1;
        let mean_speeds: Vec<f64> = (0..n)
            .map(|i| (stepper.y[i] - theta0[i]) / period)
            .collect();
        let rec = PeriodRecord {
            states,
            mean_speeds,
        };
        let cmp = compared(net, &rec);
        if let Some((_, before)) = &last {
            prev_diff = diff;
            diff = period_difference(&cmp, before);
        }
        last = Some((rec, cmp));
        if periods >= cfg.min_periods && super::settled(diff, prev_diff, cfg.period_tol) {
            periodic = true;
            break;
        }
    }
    let (rec, _) = last.expect("at least one period (max_periods >= 2)");
    let (mean_speeds, mean_speed_spread) = consistent_mean_speeds(net, &rec.mean_speeds);
    let kinds: Vec<TwistKind> = net
        .springs
        .iter()
        .map(|s| net.twist_kind(&s.ends, &mean_speeds))
        .collect();
    let column =
        |f: &dyn Fn(&[f64]) -> f64| -> Vec<f64> { rec.states.iter().map(|z| f(z)).collect() };
    let slips = (0..net.n_interfaces())
        .map(|j| column(&|z| net.slip_of(j, &z[n..])))
        .collect::<Vec<_>>();
    let torques = net
        .clutches
        .iter()
        .zip(&slips)
        .map(|(c, s)| {
            let law = Law::of_clutch(&c.law);
            s.iter().map(|&u| c.capacity * law.force(u)).collect()
        })
        .collect();
    let twists = (0..net.springs.len())
        .map(|s| column(&|z| net.twist_of(s, &z[..n])))
        .collect();
    let mut accels = vec![vec![0.0; samples]; n];
    let mut dz = vec![0.0; 2 * n];
    let t_start = (periods - 1) as f64 * period;
    for (j, z) in rec.states.iter().enumerate() {
        net.rates(
            omega,
            t_start + period * j as f64 / samples as f64,
            z,
            &mut dz,
        );
        for i in 0..n {
            accels[i][j] = dz[n + i];
        }
    }
    let angles = (0..n).map(|i| column(&|z| z[i])).collect();
    let speeds = (0..n).map(|i| column(&|z| z[n + i])).collect();
    Ok(NetworkSteadyState {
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
            .map(|i| stepper.y[i] + if i < n { offsets[i] } else { 0.0 })
            .collect(),
        stats: stepper.stats,
        steps_per_period,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

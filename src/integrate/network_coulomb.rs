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

use super::dopri5::{Dense, Dopri5, Rhs, Tolerances};
use super::drivers::DriverError;
use super::network::{
    compared, consistent_mean_speeds, initial_state, network_of, period_difference,
    NetworkIntegration, NetworkStart, NetworkSteadyState, PeriodRecord,
};
use crate::error::{Error, InvalidInput, Result};
use crate::model::network::TwistKind;
use crate::params::network::{Network, Node};
use crate::params::{HbmSettings, Params};
use crate::results::driveline::NetworkPeriod;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::TAU;

/// A clutch's state between events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClutchMode {
    /// Stuck: its two ends share one speed, it transmits the constraint torque λ.
    Stick,
    /// Slipping with the sign of its slip (+1 or −1).
    Slip(i8),
}

/// The equations of motion of a network with exact Coulomb clutches in given modes.
pub struct CoulombNetwork<'a> {
    /// The network.
    pub net: &'a Network,
    /// Ω, the fundamental of the applied torques.
    pub omega: f64,
    /// Each clutch's mode.
    pub modes: Vec<ClutchMode>,
}

impl<'a> CoulombNetwork<'a> {
    /// The clutch j's column of B as (inertia, ±1) pairs (ground ends drop out).
    fn column(&self, j: usize) -> impl Iterator<Item = (usize, f64)> {
        let e = self.net.clutches[j].ends;
        let a = e[0].index().map(|i| (i, 1.0));
        let b = e[1].index().map(|i| (i, -1.0));
        a.into_iter().chain(b)
    }

    /// T(t) − Kθ − Cθ' on every inertia.
    fn free_torques(&self, t: f64, z: &[f64]) -> Vec<f64> {
        let n = self.net.n_inertias();
        let (theta, speed) = z.split_at(n);
        let mut out = vec![0.0; n];
        self.net.torque_at(self.omega, t, &mut out);
        for (s, spring) in self.net.springs.iter().enumerate() {
            let f = spring.stiffness * self.net.twist_of(s, theta)
                + spring.damping * self.net.twist_of(s, speed);
            let [a, b]: [Node; 2] = spring.ends;
            if let Some(i) = a.index() {
                out[i] -= f;
            }
            if let Some(i) = b.index() {
                out[i] += f;
            }
        }
        out
    }

    /// The torque of slipping clutch j at slip v in direction `sign`: T_sf·μ(|v|)·sign.
    fn slip_torque(&self, j: usize, v: f64, sign: i8) -> f64 {
        let c = &self.net.clutches[j];
        let mu = c.law.mu_k + (1.0 - c.law.mu_k) * (-c.law.alpha * v.abs()).exp();
        c.capacity * mu * sign as f64
    }

    /// Every clutch's torque at (t, z) in the current modes (λ for the stuck ones).
    pub fn clutch_torques(&self, t: f64, z: &[f64]) -> Vec<f64> {
        self.torques_with(&self.modes, t, z)
    }

    fn torques_with(&self, modes: &[ClutchMode], t: f64, z: &[f64]) -> Vec<f64> {
        let n = self.net.n_inertias();
        let mut g = self.free_torques(t, z);
        let mut torques = vec![0.0; modes.len()];
        let mut stuck = Vec::new();
        for (j, m) in modes.iter().enumerate() {
            match *m {
                ClutchMode::Slip(s) => {
                    let f = self.slip_torque(j, self.net.slip_of(j, &z[n..]), s);
                    torques[j] = f;
                    for (i, b) in self.column(j) {
                        g[i] -= b * f;
                    }
                }
                ClutchMode::Stick => stuck.push(j),
            }
        }
        if stuck.is_empty() {
            return torques;
        }
        let inertias = &self.net.inertias;
        let m = stuck.len();
        let mut a = DMatrix::<f64>::zeros(m, m);
        let mut r = DVector::<f64>::zeros(m);
        for (k, &jk) in stuck.iter().enumerate() {
            for (i, b) in self.column(jk) {
                r[k] += b * g[i] / inertias[i];
            }
            for (l, &jl) in stuck.iter().enumerate() {
                for (i, bk) in self.column(jk) {
                    for (i2, bl) in self.column(jl) {
                        if i == i2 {
                            a[(k, l)] += bk * bl / inertias[i];
                        }
                    }
                }
            }
        }
        let lambda = a
            .clone()
            .lu()
            .solve(&r)
            .filter(|x| x.iter().all(|v| v.is_finite()))
            .unwrap_or_else(|| {
                a.svd(true, true)
                    .solve(&r, 1e-12)
                    .unwrap_or_else(|_| DVector::zeros(m))
            });
        for (k, &j) in stuck.iter().enumerate() {
            torques[j] = lambda[k];
        }
        torques
    }

    /// θ'' from the clutch torques `torques` and the free torques.
    fn accelerations(&self, t: f64, z: &[f64], torques: &[f64], out: &mut [f64]) {
        let g = self.free_torques(t, z);
        out.copy_from_slice(&g);
        for (j, &f) in torques.iter().enumerate() {
            for (i, b) in self.column(j) {
                out[i] -= b * f;
            }
        }
        for (o, inertia) in out.iter_mut().zip(&self.net.inertias) {
            *o /= inertia;
        }
    }

    /// The guard of the current modes: ≥ 0 while every mode holds (the smallest of the
    /// slipping clutches' sign·slip and the stuck ones' 1 − |λ|/T_sf).
    fn guard(&self, t: f64, z: &[f64]) -> f64 {
        let n = self.net.n_inertias();
        let torques = self.clutch_torques(t, z);
        self.modes
            .iter()
            .enumerate()
            .map(|(j, m)| match *m {
                ClutchMode::Slip(s) => s as f64 * self.net.slip_of(j, &z[n..]),
                ClutchMode::Stick => 1.0 - torques[j].abs() / self.net.clutches[j].capacity,
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Projects the speeds of `z` (metric M) onto zero slip for every clutch of `stuck`.
    fn project(&self, stuck: &[usize], z: &mut [f64]) {
        if stuck.is_empty() {
            return;
        }
        let n = self.net.n_inertias();
        let inertias = &self.net.inertias;
        let m = stuck.len();
        let mut a = DMatrix::<f64>::zeros(m, m);
        let mut r = DVector::<f64>::zeros(m);
        for (k, &jk) in stuck.iter().enumerate() {
            r[k] = self.net.slip_of(jk, &z[n..]);
            for (l, &jl) in stuck.iter().enumerate() {
                for (i, bk) in self.column(jk) {
                    for (i2, bl) in self.column(jl) {
                        if i == i2 {
                            a[(k, l)] += bk * bl / inertias[i];
                        }
                    }
                }
            }
        }
        let Ok(mu) = a.svd(true, true).solve(&r, 1e-12) else {
            return;
        };
        for (k, &j) in stuck.iter().enumerate() {
            for (i, b) in self.column(j) {
                z[n + i] -= b * mu[k] / inertias[i];
            }
        }
    }

    /// Sets the modes at (t, z) from the candidate modes (module doc, steps 2 and 3):
    /// projects the speeds onto the candidate stuck set, then releases the clutch whose λ most
    /// exceeds its capacity until every stuck one holds. `arrived[j]` is the sign clutch j
    /// slipped with just before it came to rest (0 where it did not).
    fn settle_modes(&mut self, t: f64, z: &mut [f64], arrived: &[i8]) {
        let stuck: Vec<usize> = (0..self.modes.len())
            .filter(|&j| self.modes[j] == ClutchMode::Stick)
            .collect();
        self.project(&stuck, z);
        for _ in 0..=self.modes.len() {
            let torques = self.clutch_torques(t, z);
            let worst = (0..self.modes.len())
                .filter(|&j| self.modes[j] == ClutchMode::Stick)
                .map(|j| {
                    let excess = torques[j].abs() / self.net.clutches[j].capacity - 1.0;
                    let sign: i8 = if torques[j] > 0.0 { 1 } else { -1 };
                    (j, excess, sign)
                })
                .filter(|&(j, excess, sign)| excess > 0.0 && arrived[j] != sign)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match worst {
                Some((j, _, sign)) => self.modes[j] = ClutchMode::Slip(sign),
                None => break,
            }
        }
    }
}

impl Rhs for CoulombNetwork<'_> {
    fn dim(&self) -> usize {
        2 * self.net.n_inertias()
    }
    fn eval(&self, t: f64, z: &[f64], dz: &mut [f64]) {
        let n = self.net.n_inertias();
        let torques = self.clutch_torques(t, z);
        dz[..n].copy_from_slice(&z[n..]);
        self.accelerations(t, z, &torques, &mut dz[n..]);
    }
}

/// Interior points per step at which the guard's sign is checked, so that a brief excursion
/// within one step is not stepped over.
const EVENT_SCAN: usize = 8;

/// Receives a sample: its index, time, state and the equations in the mode that holds there.
pub type NetworkSampleSink<'s, 'a> = dyn FnMut(usize, f64, &[f64], &CoulombNetwork<'a>) + 's;

/// The event-driven integration: the modes, the stepper and the Zeno guard.
pub struct CoulombNetworkDriver<'a> {
    /// The equations in the current modes.
    pub rhs: CoulombNetwork<'a>,
    /// The stepper, restarted at each event.
    pub stepper: Dopri5,
    /// Events so far.
    pub events: usize,
    burst: usize,
    burst_start: f64,
}

impl<'a> CoulombNetworkDriver<'a> {
    /// Starts at (t0, z0): clutches with a slip slip in its direction; those at rest stick
    /// where the stuck set can hold them (module doc, step 3). The speeds are projected onto
    /// the stuck set's zero slips.
    pub fn new(
        net: &'a Network,
        omega: f64,
        t0: f64,
        z0: &[f64],
        tol: Tolerances,
        h_max: f64,
    ) -> Self {
        let n = net.n_inertias();
        let modes = (0..net.n_interfaces())
            .map(|j| {
                let v = net.slip_of(j, &z0[n..]);
                if v > 0.0 {
                    ClutchMode::Slip(1)
                } else if v < 0.0 {
                    ClutchMode::Slip(-1)
                } else {
                    ClutchMode::Stick
                }
            })
            .collect();
        let mut rhs = CoulombNetwork { net, omega, modes };
        let mut z = z0.to_vec();
        rhs.settle_modes(t0, &mut z, &vec![0; net.n_interfaces()]);
        let stepper = Dopri5::new(&rhs, t0, &z, tol, h_max, 0.0);
        CoulombNetworkDriver {
            rhs,
            stepper,
            events: 0,
            burst: 0,
            burst_start: t0,
        }
    }

    /// The first sign change of the guard on the step: None if every mode holds throughout.
    fn locate(&self, d: &Dense) -> Option<f64> {
        let mut y = vec![0.0; self.stepper.y.len()];
        let g = |t: f64, y: &mut [f64]| {
            d.eval(t, y);
            self.rhs.guard(t, y)
        };
        let mut ta = d.t0;
        let mut ga = g(ta, &mut y).max(0.0);
        for j in 1..=EVENT_SCAN {
            let tb = d.t0 + d.h * j as f64 / EVENT_SCAN as f64;
            let gb = g(tb, &mut y);
            if gb < 0.0 {
                return Some(illinois(&g, ta, ga, tb, gb, &mut y));
            }
            ta = tb;
            ga = gb;
        }
        None
    }

    /// Changes the modes at the located event time `te` (state `ze`, just past the crossing)
    /// and restarts the stepper there.
    fn transition(&mut self, te: f64, ze: &mut [f64]) -> std::result::Result<(), DriverError> {
        let n = self.rhs.net.n_inertias();
        let torques = self.rhs.clutch_torques(te, ze);
        let mut arrived = vec![0i8; self.rhs.modes.len()];
        for j in 0..self.rhs.modes.len() {
            match self.rhs.modes[j] {
                ClutchMode::Slip(s) => {
                    if s as f64 * self.rhs.net.slip_of(j, &ze[n..]) <= 0.0 {
                        arrived[j] = s;
                        self.rhs.modes[j] = ClutchMode::Stick;
                    }
                }
                ClutchMode::Stick => {
                    if torques[j].abs() >= self.rhs.net.clutches[j].capacity {
                        self.rhs.modes[j] = ClutchMode::Slip(if torques[j] > 0.0 { 1 } else { -1 });
                    }
                }
            }
        }
        self.rhs.settle_modes(te, ze, &arrived);
        self.events += 1;
        if te - self.burst_start < 1e-9 * te.abs().max(1.0) {
            self.burst += 1;
            if self.burst > 50 {
                return Err(DriverError::Zeno {
                    t: te,
                    count: self.burst,
                    span: te - self.burst_start,
                });
            }
        } else {
            self.burst = 0;
            self.burst_start = te;
        }
        self.stepper.restart(&self.rhs, te, ze);
        Ok(())
    }

    /// Advances to `t_end`, calling `sink(j, t, z, driver)` for each `times[j]` in
    /// (t, t_end] (ascending) in the mode that holds there.
    pub fn advance(
        &mut self,
        t_end: f64,
        times: &[f64],
        sink: &mut NetworkSampleSink<'_, 'a>,
    ) -> std::result::Result<(), DriverError> {
        let mut next = times
            .iter()
            .position(|&s| s > self.stepper.t)
            .unwrap_or(times.len());
        let mut buf = vec![0.0; self.stepper.y.len()];
        while self.stepper.t < t_end {
            let lim = t_end - self.stepper.t;
            let d = self.stepper.step(&self.rhs, lim)?.clone();
            let hi = if t_end - d.t1() < 1e-12 * t_end.abs().max(1.0) {
                t_end
            } else {
                d.t1()
            };
            let event = self.locate(&d);
            let upto = event.unwrap_or(hi);
            while next < times.len() && times[next] <= upto {
                d.eval(times[next], &mut buf);
                sink(next, times[next], &buf, &self.rhs);
                next += 1;
            }
            match event {
                None => {
                    if hi == t_end {
                        self.stepper.t = t_end;
                    }
                }
                Some(te) => {
                    let mut ze = vec![0.0; buf.len()];
                    d.eval(te, &mut ze);
                    self.transition(te, &mut ze)?;
                }
            }
        }
        Ok(())
    }
}

/// Modified regula falsi (Illinois) on [a, b] with g(a) ≥ 0 > g(b); returns the end with
/// g < 0 bracketed to 1e-14 relative, just past the crossing, so that the new mode is the one
/// asked for there.
fn illinois(
    g: &dyn Fn(f64, &mut [f64]) -> f64,
    mut a: f64,
    mut ga: f64,
    mut b: f64,
    mut gb: f64,
    y: &mut [f64],
) -> f64 {
    let mut side = 0i8;
    for _ in 0..200 {
        if (b - a).abs() <= 1e-14 * b.abs().max(1.0) {
            break;
        }
        let mut c = if ga - gb != 0.0 {
            (a * gb - b * ga) / (gb - ga)
        } else {
            0.5 * (a + b)
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let gc = g(c, y);
        if gc >= 0.0 {
            a = c;
            ga = gc;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = c;
            gb = gc;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
    }
    b
}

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

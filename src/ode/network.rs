//! The equations of a torsional network (`system = "driveline"`) with exact Coulomb friction
//! in every clutch and their event-driven integration (the steady state that
//! `integrate::network_coulomb` runs with it, and the period map of
//! `stability::network_coulomb`), and the state of a harmonic-balance solution at t = 0.
//! Here, below `stability`, so that both can use them.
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

use super::dopri5::{Dense, Dopri5, Rhs, Tolerances};
use super::drivers::{DriverError, ZenoGuard};
use crate::error::{Error, Result};
use crate::hbm::aft::Aft;
use crate::model::Law;
use crate::params::network::{Network, Node};
use crate::params::{HbmSettings, Params};
use nalgebra::{DMatrix, DVector};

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
    pub fn accelerations(&self, t: f64, z: &[f64], torques: &[f64], out: &mut [f64]) {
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
    zeno: ZenoGuard,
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
            zeno: ZenoGuard::new(t0),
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
                return Some(super::drivers::CoulombDriver::illinois(
                    &g, ta, ga, tb, gb, &mut y,
                ));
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
        self.zeno.event(te)?;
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

/// The state z = [θ(0), θ'(0)] of a harmonic-balance solution `coeffs` (nf slip signals of
/// 2nh + 1 coefficients) at Ω: the angles' coefficients from [`Network::response`] (the
/// clutch torques' coefficients by the AFT of T_sf·f(slip) at N samples, as
/// `results::driveline::NetworkPeriod::from_hbm` computes them), θ_i(0) = mean + Σ cosine coefficients and
/// θ_i'(0) = v0_i + Σ hΩ·sine coefficient.
pub fn network_state_from_hbm(
    net: &Network,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
) -> Result<Vec<f64>> {
    let nh = settings.harmonics;
    let dim = settings.coeffs_per_interface();
    let nf = net.n_interfaces();
    if coeffs.len() != nf * dim {
        return Err(Error::WrongLength {
            what: "harmonic-balance coefficients (nf slip signals of 2nh + 1)",
            expected: nf * dim,
            found: coeffs.len(),
        });
    }
    let aft = Aft::new(settings.samples);
    let mut ws = aft.scratch();
    let mut torque = vec![0.0; nf * dim];
    let mut v = vec![0.0; settings.samples];
    if net.clutches.iter().any(|c| c.law.kind.is_exact()) {
        // An exact law's friction is the projection of the dynamic Lagrangian's predictor,
        // which needs the condensed operators (`hbm::dlft::slip_and_friction`).
        let params = Params {
            system: crate::params::System::Driveline,
            network: Some(crate::params::network::NetworkRef(std::sync::Arc::new(
                net.clone(),
            ))),
            ..Params::default()
        };
        let ops = crate::model::Operators::new(&params, omega, settings);
        let (mut tmp, mut f) = (vec![0.0; dim], vec![0.0; settings.samples]);
        for (j, c) in net.clutches.iter().enumerate() {
            crate::hbm::dlft::slip_and_friction(
                &ops, j, coeffs, &aft, &mut ws, &mut tmp, &mut v, &mut f,
            );
            f.iter_mut().for_each(|x| *x *= c.capacity);
            aft.analyze(&f, &mut torque[j * dim..(j + 1) * dim], &mut ws);
        }
    } else {
        for (j, c) in net.clutches.iter().enumerate() {
            aft.synthesize(&coeffs[j * dim..(j + 1) * dim], &mut v, &mut ws);
            let law = Law::of_clutch(&c.law);
            let f: Vec<f64> = v.iter().map(|&x| c.capacity * law.force(x)).collect();
            aft.analyze(&f, &mut torque[j * dim..(j + 1) * dim], &mut ws);
        }
    }
    let resp = net.response(omega, nh, coeffs, &torque);
    let n = net.n_inertias();
    let mut z = vec![0.0; 2 * n];
    for i in 0..n {
        let a = &resp.angles[i];
        z[i] = a[0] + (1..=nh).map(|h| a[2 * h]).sum::<f64>();
        z[n + i] = resp.mean_speeds[i]
            + (1..=nh)
                .map(|h| h as f64 * omega * a[2 * h - 1])
                .sum::<f64>();
    }
    Ok(z)
}

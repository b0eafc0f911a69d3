//! Dormand–Prince RK5(4)7M with adaptive steps and dense output, after Hairer's DOPRI5
//! (Hairer, Nørsett & Wanner, *Solving ODEs I*, 2nd ed., §II.4-II.6 and the code `dopri5.f`).
//!
//! Written here rather than taken from a crate because the validation needs three things at
//! once that the Rust ODE crates did not all give us: the exact controller and error norm of
//! DOPRI5 (so our step counts are comparable with scipy's `RK45` and MATLAB's `ode45`), the
//! 4th-order dense output of Hairer's `CONTD5` (for sampling a period at exact times and for
//! locating stick–slip events by root finding), and the ability to stop, change the right-hand
//! side and restart exactly at an event. The stepper is ~200 lines and is tested for its order.
//!
//! * Error norm: err = sqrt(1/n · Σ (ê_i / (atol + rtol·max(|y0_i|, |y1_i|)))²), Hairer (4.11).
//! * Controller: the PI (Lund-stabilised) controller of `dopri5.f`, β = 0.04, safety 0.9,
//!   step ratio within [0.2, 10]; after a rejection the next step may not grow.

/// The Butcher tableau of Dormand & Prince (1980), 7 stages, FSAL.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
/// b − b̂: the embedded 4th-order error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
/// Dense output (Hairer's CONTD5, Shampine 1986).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// A right-hand side y' = F(t, y).
pub trait Rhs {
    /// n, the length of the state y.
    fn dim(&self) -> usize;
    /// Writes F(t, y) into `dy` (length n).
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]);
}

impl<F: Fn(f64, &[f64], &mut [f64])> Rhs for (usize, F) {
    fn dim(&self) -> usize {
        self.0
    }
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        (self.1)(t, y, dy)
    }
}

/// Tolerances of the error norm.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Tolerances {
    /// rtol, the relative tolerance of Hairer (4.11), per component.
    pub rtol: f64,
    /// atol, the absolute tolerance of Hairer (4.11), per component.
    pub atol: f64,
}

/// Work counters, for the reports and the stiffness measurements.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Stats {
    /// Steps accepted by the error test.
    pub accepted: usize,
    /// Steps rejected (error too large, or a non-finite trial) and retried smaller.
    pub rejected: usize,
    /// Evaluations of F, HINIT's included.
    pub rhs_evaluations: usize,
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Stats) {
        self.accepted += o.accepted;
        self.rejected += o.rejected;
        self.rhs_evaluations += o.rhs_evaluations;
    }
}

/// The continuous extension of the last accepted step on [t0, t0 + h].
#[derive(Debug, Clone)]
pub struct Dense {
    /// The start of the step.
    pub t0: f64,
    /// The step length: the extension holds on [t0, t0 + h].
    pub h: f64,
    r: [Vec<f64>; 5],
}

impl Dense {
    /// y(t) for t in [t0, t0 + h] (4th order, Hairer's CONTD5).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.r[0][i]
                + th * (self.r[1][i]
                    + th1 * (self.r[2][i] + th * (self.r[3][i] + th1 * self.r[4][i])));
        }
    }

    /// Component i of y(t).
    pub fn eval_component(&self, t: f64, i: usize) -> f64 {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        self.r[0][i]
            + th * (self.r[1][i] + th1 * (self.r[2][i] + th * (self.r[3][i] + th1 * self.r[4][i])))
    }

    /// t0 + h, the end of the step.
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }
}

/// Why a step could not be taken.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The step h fell below 1e-14·max(|t|, 1) at time t (a stiff or singular right-hand side).
    #[error("step size underflow at t = {t} (h = {h:e})")]
    StepTooSmall {
        /// Where the stepper stood.
        t: f64,
        /// The step it would have tried.
        h: f64,
    },
    /// F or the trial state stayed NaN or infinite down to the smallest step, from time t.
    #[error("non-finite state at t = {t}")]
    NonFinite {
        /// Where the stepper stood.
        t: f64,
    },
}

/// The stepper: one state, advanced one accepted step at a time.
pub struct Dopri5 {
    /// The current time, the end of the last accepted step.
    pub t: f64,
    /// The state y(t).
    pub y: Vec<f64>,
    /// The tolerances of the error norm.
    pub tol: Tolerances,
    /// The step to try next.
    pub h: f64,
    /// The largest step allowed (a fraction of the excitation period keeps the dense output
    /// resolving the forcing even where the error estimate would allow more).
    pub h_max: f64,
    /// The work so far.
    pub stats: Stats,
    k: [Vec<f64>; 7],
    y1: Vec<f64>,
    ys: Vec<f64>,
    fac_old: f64,
    last_rejected: bool,
    fsal_valid: bool,
    /// The continuous extension of the last accepted step (of length 0 before the first).
    pub dense: Dense,
}

fn norm_sq_err(err: &[f64], y0: &[f64], y1: &[f64], tol: &Tolerances) -> f64 {
    let n = err.len() as f64;
    let s: f64 = err
        .iter()
        .zip(y0.iter().zip(y1))
        .map(|(e, (a, b))| {
            let sc = tol.atol + tol.rtol * a.abs().max(b.abs());
            (e / sc).powi(2)
        })
        .sum();
    (s / n).sqrt()
}

impl Dopri5 {
    /// A stepper at (t, y). The first step is chosen by Hairer's `HINIT` unless `h0 > 0`.
    pub fn new(rhs: &dyn Rhs, t: f64, y: &[f64], tol: Tolerances, h_max: f64, h0: f64) -> Self {
        let n = y.len();
        let z = || vec![0.0; n];
        let mut s = Dopri5 {
            t,
            y: y.to_vec(),
            tol,
            h: h0,
            h_max,
            stats: Stats::default(),
            k: [z(), z(), z(), z(), z(), z(), z()],
            y1: z(),
            ys: z(),
            fac_old: 1e-4,
            last_rejected: false,
            fsal_valid: false,
            dense: Dense {
                t0: t,
                h: 0.0,
                r: [y.to_vec(), z(), z(), z(), z()],
            },
        };
        s.restart(rhs, t, y);
        if h0 <= 0.0 {
            s.h = s.initial_step(rhs);
        }
        s
    }

    /// Restarts at (t, y) after a discontinuity of the right-hand side, keeping the step size.
    pub fn restart(&mut self, rhs: &dyn Rhs, t: f64, y: &[f64]) {
        self.t = t;
        self.y.copy_from_slice(y);
        rhs.eval(t, &self.y, &mut self.k[0]);
        self.stats.rhs_evaluations += 1;
        self.fsal_valid = true;
        self.fac_old = 1e-4;
        self.last_rejected = false;
    }

    /// Hairer's HINIT: a first step from an explicit Euler step's estimate of y''.
    fn initial_step(&mut self, rhs: &dyn Rhs) -> f64 {
        let n = self.y.len() as f64;
        let sc: Vec<f64> = self
            .y
            .iter()
            .map(|v| self.tol.atol + self.tol.rtol * v.abs())
            .collect();
        let dnf = (self.k[0]
            .iter()
            .zip(&sc)
            .map(|(f, s)| (f / s).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let dny = (self
            .y
            .iter()
            .zip(&sc)
            .map(|(f, s)| (f / s).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            0.01 * dny / dnf
        };
        h = h.min(self.h_max);
        for i in 0..self.y.len() {
            self.y1[i] = self.y[i] + h * self.k[0][i];
        }
        rhs.eval(self.t + h, &self.y1, &mut self.k[1]);
        self.stats.rhs_evaluations += 1;
        let der2 = (self.k[1]
            .iter()
            .zip(&self.k[0])
            .zip(&sc)
            .map(|((a, b), s)| ((a - b) / s).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
            / h;
        let der12 = dnf.max(der2);
        let h1 = if der12 <= 1e-15 {
            (1e-6f64).max(h * 1e-3)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(self.h_max)
    }

    /// Takes one accepted step of at most `h_limit` (the next stop); returns its dense output.
    /// Errs when the step underflows or the state stays non-finite down to the smallest step.
    pub fn step(&mut self, rhs: &dyn Rhs, h_limit: f64) -> Result<&Dense, StepError> {
        const BETA: f64 = 0.04;
        const EXPO1: f64 = 0.2 - BETA * 0.75;
        const SAFE: f64 = 0.9;
        const FACC1: f64 = 1.0 / 0.2;
        const FACC2: f64 = 1.0 / 10.0;
        let n = self.y.len();
        if !self.fsal_valid {
            rhs.eval(self.t, &self.y, &mut self.k[0]);
            self.stats.rhs_evaluations += 1;
            self.fsal_valid = true;
        }
        loop {
            let mut h = self.h.min(self.h_max).min(h_limit);
            // Land exactly on the stop when the step would end just short of it.
            if h_limit - h < 1e-10 * h_limit.abs().max(1.0) {
                h = h_limit;
            }
            if h <= 1e-14 * self.t.abs().max(1.0) {
                return Err(StepError::StepTooSmall { t: self.t, h });
            }
            let t = self.t;
            let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
            let y = &self.y;
            let ys = &mut self.ys;
            for i in 0..n {
                ys[i] = y[i] + h * A21 * k1[i];
            }
            rhs.eval(t + C2 * h, ys, k2);
            for i in 0..n {
                ys[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
            }
            rhs.eval(t + C3 * h, ys, k3);
            for i in 0..n {
                ys[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
            }
            rhs.eval(t + C4 * h, ys, k4);
            for i in 0..n {
                ys[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
            }
            rhs.eval(t + C5 * h, ys, k5);
            for i in 0..n {
                ys[i] = y[i]
                    + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
            }
            rhs.eval(t + h, ys, k6);
            let y1 = &mut self.y1;
            for i in 0..n {
                y1[i] = y[i]
                    + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
            }
            rhs.eval(t + h, y1, k7);
            self.stats.rhs_evaluations += 6;
            for i in 0..n {
                ys[i] = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            }
            let err = norm_sq_err(ys, y, y1, &self.tol);
            if !err.is_finite() || y1.iter().any(|v| !v.is_finite()) {
                // Treat as a hard rejection: shrink and retry; give up only at underflow.
                self.stats.rejected += 1;
                self.h = h * 0.1;
                self.last_rejected = true;
                if self.h <= 1e-14 * t.abs().max(1.0) {
                    return Err(StepError::NonFinite { t });
                }
                continue;
            }
            let fac11 = err.powf(EXPO1);
            if err <= 1.0 {
                // Accepted: Lund stabilisation of the step ratio.
                let mut fac = fac11 / self.fac_old.powf(BETA);
                fac = FACC2.max(FACC1.min(fac / SAFE));
                let mut hnew = h / fac;
                if self.last_rejected {
                    hnew = hnew.min(h);
                }
                self.fac_old = err.max(1e-4);
                self.last_rejected = false;
                self.stats.accepted += 1;
                // Dense output of [t, t + h].
                let d = &mut self.dense;
                d.t0 = t;
                d.h = h;
                for i in 0..n {
                    let ydiff = y1[i] - y[i];
                    let bspl = h * k1[i] - ydiff;
                    d.r[0][i] = y[i];
                    d.r[1][i] = ydiff;
                    d.r[2][i] = bspl;
                    d.r[3][i] = ydiff - h * k7[i] - bspl;
                    d.r[4][i] = h
                        * (D1 * k1[i]
                            + D3 * k3[i]
                            + D4 * k4[i]
                            + D5 * k5[i]
                            + D6 * k6[i]
                            + D7 * k7[i]);
                }
                // FSAL: k7 is the next k1.
                std::mem::swap(k1, k7);
                self.y.copy_from_slice(&self.y1);
                self.t = t + h;
                self.h = hnew;
                return Ok(&self.dense);
            }
            self.stats.rejected += 1;
            self.h = h / FACC1.min(fac11 / SAFE);
            self.last_rejected = true;
        }
    }

    /// Integrates to `t_end` without events.
    pub fn advance_to(&mut self, rhs: &dyn Rhs, t_end: f64) -> Result<(), StepError> {
        while self.t < t_end {
            let lim = t_end - self.t;
            self.step(rhs, lim)?;
            if t_end - self.t < 1e-13 * t_end.abs().max(1.0) {
                self.t = t_end;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_oscillator_and_its_dense_output() {
        // y'' = −y: y = (cos t, −sin t) from (1, 0).
        let rhs = (2usize, |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        });
        let tol = Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
        };
        let mut s = Dopri5::new(&rhs, 0.0, &[1.0, 0.0], tol, 1.0, 0.0);
        let mut worst: f64 = 0.0;
        let mut buf = [0.0; 2];
        while s.t < 10.0 {
            let d = s.step(&rhs, 10.0 - s.t).unwrap().clone();
            for j in 1..4 {
                let t = d.t0 + d.h * j as f64 / 4.0;
                d.eval(t, &mut buf);
                worst = worst.max((buf[0] - t.cos()).abs());
            }
        }
        assert!((s.t - 10.0).abs() < 1e-12);
        // Global error at rtol 1e-10 over ~1.6 periods: a few 1e-10 at most.
        assert!((s.y[0] - 10f64.cos()).abs() < 1e-8, "{}", s.y[0]);
        // The dense output is 4th order: its error stays within a few times the step error.
        assert!(worst < 1e-8, "dense output error {worst}");
    }
}

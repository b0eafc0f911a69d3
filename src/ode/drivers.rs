//! Drivers: the smooth integration and the event-driven exact-Coulomb integration behind one
//! interface that advances to a time and reports the states at requested sample times.

use super::dopri5::{Dense, Dopri5, Stats, StepError, Tolerances};
use super::models::{Coulomb, Mode, Smooth};

/// A state at a sample time, with the transmitted torque there.
pub type SampleSink<'a> = dyn FnMut(usize, &[f64], f64) + 'a;

/// Advances a trajectory and samples it.
pub trait Driver {
    /// Advances to `t_end`; for each `times[j]` in (t, t_end] (sorted) calls `sink(j, y, tf)`.
    fn advance(
        &mut self,
        t_end: f64,
        times: &[f64],
        sink: &mut SampleSink<'_>,
    ) -> Result<(), DriverError>;
    /// The current state, in [`crate::model::state_space`]'s order.
    fn state(&self) -> &[f64];
    /// The current (dimensionless) time τ.
    fn time(&self) -> f64;
    /// T_f at the current state.
    fn tf_now(&self) -> f64;
    /// The stepper's counts of steps and right-hand-side evaluations so far.
    fn stats(&self) -> Stats;
    /// Stick/slip transitions so far (0 for the smooth law).
    fn events(&self) -> usize;
}

/// Why a trajectory could not be continued.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    /// A DOPRI5 step failed.
    #[error(transparent)]
    Step(#[from] StepError),
    /// More than 50 transitions in a row fell within 1e-9·max(|t|, 1) of each other.
    #[error("{count} stick-slip transitions within {span:e} time units near t = {t}: the event sequence does not progress (Zeno behaviour)")]
    Zeno {
        /// The time of the last transition.
        t: f64,
        /// The transitions in the burst.
        count: usize,
        /// The time they spanned.
        span: f64,
    },
}

/// The Zeno guard of the event-driven drivers: counts the events at (nearly) the same time in
/// a row and errs with [`DriverError::Zeno`] past 50 within 1e-9·max(|t|, 1).
#[derive(Debug, Clone)]
pub(super) struct ZenoGuard {
    burst: usize,
    burst_start: f64,
}

impl ZenoGuard {
    /// No events yet; the first burst starts at `t0`.
    pub(super) fn new(t0: f64) -> ZenoGuard {
        ZenoGuard {
            burst: 0,
            burst_start: t0,
        }
    }

    /// An event at `te`.
    pub(super) fn event(&mut self, te: f64) -> Result<(), DriverError> {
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
        Ok(())
    }
}

/// The index of the first of the (ascending) `times` after `t`: the samples still to come.
fn first_sample_after(times: &[f64], t: f64) -> usize {
    times.iter().position(|&s| s > t).unwrap_or(times.len())
}

/// Where a step that ends at `t1` ends the span to `t_end`: `t_end` itself when the step
/// reaches it to round-off, so that the last sample and the final time are exact.
fn span_end(t1: f64, t_end: f64) -> f64 {
    if t_end - t1 < 1e-12 * t_end.abs().max(1.0) {
        t_end
    } else {
        t1
    }
}

/// Evaluates the samples of `times` from index `*next` that fall in [.., t_hi] on `dense`.
fn sample_span(
    dense: &Dense,
    t_hi: f64,
    times: &[f64],
    next: &mut usize,
    buf: &mut [f64],
    tf: &dyn Fn(f64, &[f64]) -> f64,
    sink: &mut SampleSink<'_>,
) {
    while *next < times.len() && times[*next] <= t_hi {
        let t = times[*next];
        dense.eval(t, buf);
        sink(*next, buf, tf(t, buf));
        *next += 1;
    }
}

/// The smooth law (tanh, decaying, viscous, cubic) by DOPRI5.
pub struct SmoothDriver {
    /// The right-hand side integrated.
    pub rhs: Smooth,
    /// The stepper, with the current time and state.
    pub stepper: Dopri5,
    buf: Vec<f64>,
}

impl SmoothDriver {
    /// Starts at (t0, y0) with the tolerances `tol` and steps no longer than `h_max`.
    pub fn new(rhs: Smooth, t0: f64, y0: &[f64], tol: Tolerances, h_max: f64) -> Self {
        let stepper = Dopri5::new(&rhs, t0, y0, tol, h_max, 0.0);
        SmoothDriver {
            rhs,
            stepper,
            buf: vec![0.0; y0.len()],
        }
    }
}

impl Driver for SmoothDriver {
    fn advance(
        &mut self,
        t_end: f64,
        times: &[f64],
        sink: &mut SampleSink<'_>,
    ) -> Result<(), DriverError> {
        let mut next = first_sample_after(times, self.stepper.t);
        let rhs = &self.rhs;
        let tf = |_t: f64, y: &[f64]| rhs.tf(y);
        while self.stepper.t < t_end {
            let lim = t_end - self.stepper.t;
            let d = self.stepper.step(rhs, lim)?;
            let hi = span_end(d.t1(), t_end);
            sample_span(d, hi, times, &mut next, &mut self.buf, &tf, sink);
            if hi == t_end {
                self.stepper.t = t_end;
            }
        }
        Ok(())
    }
    fn state(&self) -> &[f64] {
        &self.stepper.y
    }
    fn time(&self) -> f64 {
        self.stepper.t
    }
    fn tf_now(&self) -> f64 {
        self.rhs.tf(&self.stepper.y)
    }
    fn stats(&self) -> Stats {
        self.stepper.stats
    }
    fn events(&self) -> usize {
        0
    }
}

/// Exact Coulomb friction, event-driven: each mode is a smooth ODE; transitions are located
/// by root finding on the dense output and the integration restarts there.
pub struct CoulombDriver {
    /// The right-hand side integrated, with the current mode.
    pub rhs: Coulomb,
    /// The stepper, with the current time and state; restarted at each transition.
    pub stepper: Dopri5,
    events: usize,
    zeno: ZenoGuard,
    buf: Vec<f64>,
}

/// Interior points per step at which the event function's sign is checked, so that a brief
/// excursion within one step (slip and back) is not stepped over.
const EVENT_SCAN: usize = 8;

impl CoulombDriver {
    /// Starts at (t0, y0). The mode follows from the state: slip in the direction of the slip
    /// velocity v ≠ 0 (δ1', δ'), or, at v = 0, stick while the holding torque is within ±1.
    pub fn new(mut rhs: Coulomb, t0: f64, y0: &[f64], tol: Tolerances, h_max: f64) -> Self {
        let v = rhs.slip_velocity(y0);
        rhs.mode = if v > 0.0 {
            Mode::Slip(1)
        } else if v < 0.0 {
            Mode::Slip(-1)
        } else {
            rhs.mode_at_rest(t0, y0)
        };
        let stepper = Dopri5::new(&rhs, t0, y0, tol, h_max, 0.0);
        CoulombDriver {
            rhs,
            stepper,
            events: 0,
            zeno: ZenoGuard::new(t0),
            buf: vec![0.0; y0.len()],
        }
    }

    /// The event function of the current mode: positive while the mode holds.
    fn guard(rhs: &Coulomb, t: f64, y: &[f64]) -> f64 {
        match rhs.mode {
            Mode::Slip(s) => s as f64 * rhs.slip_velocity(y),
            Mode::Stick => 1.0 - rhs.stick_torque(t, y).abs(),
        }
    }

    /// The first sign change of the guard on the step: None if the mode holds throughout.
    fn locate(&self, d: &Dense) -> Option<f64> {
        let n = self.buf.len();
        let mut y = vec![0.0; n];
        let g = |t: f64, y: &mut [f64]| {
            d.eval(t, y);
            Self::guard(&self.rhs, t, y)
        };
        let mut ta = d.t0;
        let mut ga = g(ta, &mut y).max(0.0);
        for j in 1..=EVENT_SCAN {
            let tb = d.t0 + d.h * j as f64 / EVENT_SCAN as f64;
            let gb = g(tb, &mut y);
            if gb < 0.0 {
                return Some(Self::illinois(&g, ta, ga, tb, gb, &mut y));
            }
            ta = tb;
            ga = gb;
        }
        None
    }

    /// Modified regula falsi (Illinois) on [a, b] with g(a) ≥ 0 > g(b); returns the end with
    /// g < 0 bracketed to 1e-14 relative, just past the crossing, so that the new mode is the
    /// one asked for there (`ode::network`'s driver locates its events with it too).
    pub(super) fn illinois(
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
}

impl Driver for CoulombDriver {
    fn advance(
        &mut self,
        t_end: f64,
        times: &[f64],
        sink: &mut SampleSink<'_>,
    ) -> Result<(), DriverError> {
        let mut next = first_sample_after(times, self.stepper.t);
        let slip = self.rhs.model.elements[0].slip_state;
        while self.stepper.t < t_end {
            let lim = t_end - self.stepper.t;
            let d = self.stepper.step(&self.rhs, lim)?.clone();
            let event = self.locate(&d);
            let rhs = &self.rhs;
            let tf = |t: f64, y: &[f64]| rhs.tf(t, y);
            match event {
                None => {
                    let hi = span_end(d.t1(), t_end);
                    sample_span(&d, hi, times, &mut next, &mut self.buf, &tf, sink);
                    if hi == t_end {
                        self.stepper.t = t_end;
                    }
                    if self.rhs.mode == Mode::Stick {
                        // Hold v = 0 exactly against round-off.
                        self.stepper.y[slip] = 0.0;
                    }
                }
                Some(te) => {
                    // Samples up to the event belong to the old mode.
                    let mut before = next;
                    while before < times.len() && times[before] < te {
                        before += 1;
                    }
                    let span_end = if before > 0 { times[before - 1] } else { te };
                    sample_span(
                        &d,
                        span_end.min(te),
                        &times[..before],
                        &mut next,
                        &mut self.buf,
                        &tf,
                        sink,
                    );
                    let mut ye = vec![0.0; self.buf.len()];
                    d.eval(te, &mut ye);
                    let old = self.rhs.mode;
                    ye[slip] = 0.0;
                    self.rhs.mode = match old {
                        // Velocity reached zero: stick if the holding torque is within ±1,
                        // otherwise slip on in the other direction.
                        Mode::Slip(s) => match self.rhs.mode_at_rest(te, &ye) {
                            Mode::Slip(n) if n == s => Mode::Stick,
                            m => m,
                        },
                        // The holding torque reached ±1: break away in its direction.
                        Mode::Stick => {
                            let f = self.rhs.stick_torque(te, &ye);
                            Mode::Slip(if f > 0.0 { 1 } else { -1 })
                        }
                    };
                    self.events += 1;
                    self.zeno.event(te)?;
                    self.stepper.restart(&self.rhs, te, &ye);
                }
            }
        }
        Ok(())
    }
    fn state(&self) -> &[f64] {
        &self.stepper.y
    }
    fn time(&self) -> f64 {
        self.stepper.t
    }
    fn tf_now(&self) -> f64 {
        self.rhs.tf(self.stepper.t, &self.stepper.y)
    }
    fn stats(&self) -> Stats {
        self.stepper.stats
    }
    fn events(&self) -> usize {
        self.events
    }
}

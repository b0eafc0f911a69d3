//! The time integrations' right-hand sides: the smooth law and the exact (set-valued) Coulomb
//! law, both on the state equations of [`crate::model::state_space`] (its state order: the
//! torsional systems in [δ1', δ2, δ2'], the one-mass systems in [δ, δ'] and [x, x']).

use super::dopri5::Rhs;
use crate::model::StateSpace;
use crate::params::{FrictionKind, Params, System};

/// The smooth equations with the case's law (tanh, decaying, viscous or cubic).
pub struct Smooth {
    /// The state equations.
    pub model: StateSpace,
}

impl Smooth {
    /// The state equations of `params`' system at Ω = `omega`.
    pub fn new(params: &Params, omega: f64) -> Self {
        Smooth {
            model: StateSpace::new(params, omega),
        }
    }

    /// The transmitted torque (or nonlinear force) at a state.
    #[inline]
    pub fn tf(&self, y: &[f64]) -> f64 {
        self.model.law.force(self.model.slip_velocity(0, y))
    }
}

impl Rhs for Smooth {
    fn dim(&self) -> usize {
        self.model.dim
    }

    #[inline]
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.model.rates(t, y, dy);
    }
}

/// The state of the exact-Coulomb interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Sliding with sign(v) = ±1 (v the slip velocity, δ1' or δ').
    Slip(i8),
    /// v = 0 held by static friction.
    Stick,
}

/// The exact (set-valued) Coulomb law: |T_f| ≤ 1 in stick, T_f = sign(v)·g(|v|) in slip with
/// g = 1 (Coulomb) or μk + (1 − μk)·e^(−α|v|) (eq. 38, the decaying law without its σ).
pub struct Coulomb {
    /// The state equations.
    pub model: StateSpace,
    /// The current mode (stick, or slip in one direction); the drivers switch it at events.
    pub mode: Mode,
}

impl Coulomb {
    /// Only the friction systems have a stick state.
    pub fn supports(system: System) -> bool {
        StateSpace::has_stick_state(system)
    }

    /// The state equations of `params`' system at Ω = `omega`, starting in `mode`.
    pub fn new(params: &Params, omega: f64, mode: Mode) -> Self {
        Coulomb {
            model: StateSpace::new(params, omega),
            mode,
        }
    }

    /// The slip velocity v (δ1' or δ') at a state.
    #[inline]
    pub fn slip_velocity(&self, y: &[f64]) -> f64 {
        self.model.slip_velocity(0, y)
    }

    /// The kinetic friction magnitude at slip speed |v|.
    #[inline]
    pub fn kinetic(&self, speed: f64) -> f64 {
        let p = &self.model.params;
        match p.friction {
            FrictionKind::Tanh | FrictionKind::Coulomb => 1.0,
            FrictionKind::Decaying | FrictionKind::CoulombDecaying => {
                p.mu_k + (1.0 - p.mu_k) * (-p.alpha * speed).exp()
            }
        }
    }

    /// The friction torque that holds v = 0 (and v' = 0) at (t, y):
    /// [`StateSpace::holding_force`].
    #[inline]
    pub fn stick_torque(&self, t: f64, y: &[f64]) -> f64 {
        self.model.holding_force(0, t, y)
    }

    /// T_f at (t, y) in the current mode.
    #[inline]
    pub fn tf(&self, t: f64, y: &[f64]) -> f64 {
        match self.mode {
            Mode::Stick => self.stick_torque(t, y),
            Mode::Slip(s) => s as f64 * self.kinetic(self.slip_velocity(y).abs()),
        }
    }

    /// The mode that follows a state with v = 0: stick while the torque needed stays within
    /// the static limit 1, otherwise slip in the direction of that torque.
    pub fn mode_at_rest(&self, t: f64, y: &[f64]) -> Mode {
        let f = self.stick_torque(t, y);
        if f.abs() <= 1.0 {
            Mode::Stick
        } else {
            Mode::Slip(if f > 0.0 { 1 } else { -1 })
        }
    }
}

impl Rhs for Coulomb {
    fn dim(&self) -> usize {
        self.model.dim
    }

    #[inline]
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        if !Coulomb::supports(self.model.params.system) {
            dy.iter_mut().for_each(|d| *d = f64::NAN);
            return;
        }
        let f = self.tf(t, y);
        let stuck = self.mode == Mode::Stick;
        self.model.rates_with(t, y, |_| f, |_| stuck, dy);
    }
}

//! The equations of motion as first-order systems, for the time integrations.
//!
//! State layout (shared by the smooth and the exact-Coulomb forms):
//!
//! | system              | y                  | d1p   | d2  |
//! |---------------------|--------------------|-------|-----|
//! | torsional, linear, simplified | [δ1', δ2, δ2'] | δ1' | δ2 |
//! | den-hartog, duffing | [δ', δ]            | δ'    | δ   |
//!
//! δ1 itself never enters the equations (only its velocity does), so it is not integrated:
//! with a mean slip it grows without bound and would spoil the period comparison.

use super::dopri5::Rhs;
use crate::model::Law;
use crate::params::{FrictionKind, Params, System};

/// The number of states of a system.
pub fn state_dim(system: System) -> usize {
    match system {
        System::Torsional | System::Simplified | System::Linear => 3,
        System::DenHartog | System::Duffing => 2,
    }
}

/// The excitation at τ: T_m + T_p·sin(Ωτ), eq. (3a), or F·cos(Ωτ) for Duffing.
#[inline]
pub fn excitation(p: &Params, omega: f64, tau: f64) -> f64 {
    match p.system {
        System::Duffing => p.force * (omega * tau).cos(),
        _ => p.tm + p.tp * (omega * tau).sin(),
    }
}

/// The smooth equations with the case's law (tanh, decaying, viscous or cubic).
pub struct Smooth {
    pub params: Params,
    pub omega: f64,
    pub law: Law,
}

impl Smooth {
    pub fn new(params: &Params, omega: f64) -> Self {
        Smooth {
            params: *params,
            omega,
            law: Law::of(params),
        }
    }

    /// The transmitted torque (or nonlinear force) at a state.
    #[inline]
    pub fn tf(&self, y: &[f64]) -> f64 {
        match self.params.system {
            System::Duffing => self.law.force(y[1]),
            _ => self.law.force(y[0]),
        }
    }
}

impl Rhs for Smooth {
    fn dim(&self) -> usize {
        state_dim(self.params.system)
    }

    #[inline]
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let p = &self.params;
        let te = excitation(p, self.omega, t);
        match p.system {
            System::Torsional | System::Linear => {
                let f = self.law.force(y[0]);
                // Eq. (4a) / (5a) solved for δ1''.
                dy[0] = (te + p.i1 * (2.0 * p.zeta * y[2] + y[1]) - (1.0 + p.i1) * f) / p.i1;
                dy[1] = y[2];
                // Eq. (4b) / (5b).
                dy[2] = f - 2.0 * p.zeta * y[2] - y[1];
            }
            System::Simplified => {
                let f = self.law.force(y[0]);
                dy[0] = (te - f) / p.i1; // eq. (7a)
                dy[1] = y[2];
                dy[2] = f - 2.0 * p.zeta * y[2] - y[1]; // eq. (7b)
            }
            System::DenHartog => {
                // Eq. (43): δ'' + 2ζδ' + δ + f(δ') = T_m + T_p sin Ωτ.
                dy[0] = te - 2.0 * p.zeta * y[0] - y[1] - self.law.force(y[0]);
                dy[1] = y[0];
            }
            System::Duffing => {
                dy[0] = te - 2.0 * p.zeta * y[0] - y[1] - self.law.force(y[1]);
                dy[1] = y[0];
            }
        }
    }
}

/// The state of the exact-Coulomb interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Sliding with sign(δ1') = ±1.
    Slip(i8),
    /// δ1' = 0 held by static friction.
    Stick,
}

/// The exact (set-valued) Coulomb law: |T_f| ≤ 1 in stick, T_f = sign(v)·g(|v|) in slip with
/// g = 1 (Coulomb) or μk + (1 − μk)·e^(−α|v|) (eq. 38, the decaying law without its σ).
pub struct Coulomb {
    pub params: Params,
    pub omega: f64,
    pub mode: Mode,
}

impl Coulomb {
    /// Only the friction systems have a stick state.
    pub fn supports(system: System) -> bool {
        matches!(
            system,
            System::Torsional | System::Simplified | System::DenHartog
        )
    }

    pub fn new(params: &Params, omega: f64, mode: Mode) -> Self {
        Coulomb {
            params: *params,
            omega,
            mode,
        }
    }

    /// The kinetic friction magnitude at slip speed |v|.
    #[inline]
    pub fn kinetic(&self, speed: f64) -> f64 {
        match self.params.friction {
            FrictionKind::Tanh => 1.0,
            FrictionKind::Decaying => {
                let p = &self.params;
                p.mu_k + (1.0 - p.mu_k) * (-p.alpha * speed).exp()
            }
        }
    }

    /// The friction torque that holds δ1' = 0 (and δ1'' = 0) at (t, y).
    /// Torsional: eq. (4a) with δ1'' = δ1' = 0, T_f = (T_e + I1·(2ζδ2' + δ2))/(1 + I1).
    /// Simplified: eq. (7a), T_f = T_e. Den Hartog: eq. (43) with δ' = δ'' = 0, T_f = T_e − δ.
    #[inline]
    pub fn stick_torque(&self, t: f64, y: &[f64]) -> f64 {
        let p = &self.params;
        let te = excitation(p, self.omega, t);
        match p.system {
            System::Torsional => (te + p.i1 * (2.0 * p.zeta * y[2] + y[1])) / (1.0 + p.i1),
            System::Simplified => te,
            System::DenHartog => te - y[1],
            System::Linear | System::Duffing => f64::NAN,
        }
    }

    /// T_f at (t, y) in the current mode.
    #[inline]
    pub fn tf(&self, t: f64, y: &[f64]) -> f64 {
        match self.mode {
            Mode::Stick => self.stick_torque(t, y),
            Mode::Slip(s) => s as f64 * self.kinetic(y[0].abs()),
        }
    }

    /// The mode that follows a state with δ1' = 0: stick while the torque needed stays within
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
        state_dim(self.params.system)
    }

    #[inline]
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let p = &self.params;
        let te = excitation(p, self.omega, t);
        let f = self.tf(t, y);
        let stuck = self.mode == Mode::Stick;
        match p.system {
            System::Torsional => {
                dy[0] = if stuck {
                    0.0
                } else {
                    (te + p.i1 * (2.0 * p.zeta * y[2] + y[1]) - (1.0 + p.i1) * f) / p.i1
                };
                dy[1] = y[2];
                dy[2] = f - 2.0 * p.zeta * y[2] - y[1];
            }
            System::Simplified => {
                dy[0] = if stuck { 0.0 } else { (te - f) / p.i1 };
                dy[1] = y[2];
                dy[2] = f - 2.0 * p.zeta * y[2] - y[1];
            }
            System::DenHartog => {
                dy[0] = if stuck {
                    0.0
                } else {
                    te - 2.0 * p.zeta * y[0] - y[1] - f
                };
                dy[1] = y[0];
            }
            System::Linear | System::Duffing => dy.iter_mut().for_each(|d| *d = f64::NAN),
        }
    }
}

//! The systems of the paper as first-order state equations z' = F(τ, z): the one form that the
//! time integrations, Hill's method and the monodromy matrix all consume.
//!
//! **State order.** Each generalised coordinate contributes its displacement and then its
//! velocity; a coordinate whose displacement never enters the equations contributes its
//! velocity only. δ1 of the drive side is such a coordinate (only δ1' enters eq. 4, and with a
//! mean slip δ1 grows without bound, which would spoil every period comparison), so:
//!
//! | system                        | z                  | slip velocity v | d1p | d2 |
//! |-------------------------------|--------------------|-----------------|-----|----|
//! | torsional, linear, simplified | [δ1', δ2, δ2']     | z0 = δ1'        | z0  | z1 |
//! | den-hartog                    | [δ, δ']            | z1 = δ'         | z1  | z0 |
//! | duffing                       | [x, x']            | z0 = x (cubic spring) | z1 | z0 |
//!
//! **Friction elements.** Every nonlinearity is an element k with its argument v_k, one state
//! component (the relative velocity of a friction interface; Duffing's cubic spring takes the
//! displacement x), and its force f_k(v_k) from the case's law. Today every system has one.
//!
//! **Linearisation.** About an orbit, z' = (A0 + Σ_k g_k(τ)·B_k)·z with g_k = ∂f_k/∂v_k along
//! it (for Hill's method and the monodromy matrix):
//!
//! | system      | A0                                 | B (times g)                               |
//! |-------------|------------------------------------|-------------------------------------------|
//! | torsional   | `[[0,1,2ζ],[0,0,1],[0,−1,−2ζ]]`      | `[[−(1+I1)/I1,0,0],[0,0,0],[1,0,0]]`        |
//! | linear      | as torsional, g = 2ζ1              |                                           |
//! | simplified  | `[[0,0,0],[0,0,1],[0,−1,−2ζ]]`       | `[[−1/I1,0,0],[0,0,0],[1,0,0]]`             |
//! | den-hartog  | `[[0,1],[−1,−2ζ]]`                   | `[[0,0],[0,−1]]`                            |
//! | duffing     | `[[0,1],[−1,−2ζ]]`                   | `[[0,0],[−1,0]]`, g = 3γx²                  |

use super::Law;
use crate::params::{Params, System};

/// One nonlinear element: a friction interface (or Duffing's cubic spring).
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionElement {
    /// The state component that is the argument v of the element's law: the slip velocity
    /// (δ1', δ'), or the displacement x for Duffing's spring.
    pub slip_state: usize,
}

/// The linearised state equations z' = (A0 + Σ_k g_k·B_k)·z, matrices row-major dim × dim.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// The number of states.
    pub dim: usize,
    /// A0, the part that does not depend on the orbit.
    pub a0: Vec<f64>,
    /// B_k, the coefficient of the slope g_k = ∂f_k/∂v_k of element k, one per element.
    pub couplings: Vec<Vec<f64>>,
}

impl Linearisation {
    /// B of the one element, or `None` where the model has several (or none).
    pub fn single_coupling(&self) -> Option<&[f64]> {
        match self.couplings.as_slice() {
            [b] => Some(b),
            _ => None,
        }
    }
}

/// The first-order state equations of one system at one excitation frequency Ω.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// The parameter set.
    pub params: Params,
    /// Ω, the excitation frequency.
    pub omega: f64,
    /// The smooth law f of every element (tanh, decaying, viscous or cubic).
    pub law: Law,
    /// The number of states.
    pub dim: usize,
    /// The nonlinear elements, in the order of their forces and slopes.
    pub elements: Vec<FrictionElement>,
    /// The state reported as δ1' (δ' and x' for the one-mass systems): the `d1p` column.
    pub d1p_state: usize,
    /// The state reported as δ2 (δ and x for the one-mass systems): the `d2` column.
    pub d2_state: usize,
}

impl StateSpace {
    /// The state equations of `params` at Ω.
    pub fn new(params: &Params, omega: f64) -> StateSpace {
        let (dim, slip, d1p, d2) = match params.system {
            System::Torsional | System::Simplified | System::Linear => (3, 0, 0, 1),
            System::DenHartog => (2, 1, 1, 0),
            System::Duffing => (2, 0, 1, 0),
            System::Driveline => (0, 0, 0, 0),
        };
        StateSpace {
            params: params.clone(),
            omega,
            law: Law::of(params),
            dim,
            elements: vec![FrictionElement { slip_state: slip }],
            d1p_state: d1p,
            d2_state: d2,
        }
    }

    /// The number of states of a system (and of its Floquet exponents).
    pub fn dim_of(system: System) -> usize {
        match system {
            System::Torsional | System::Simplified | System::Linear => 3,
            System::DenHartog | System::Duffing => 2,
            // 2N, the network's own size: see `Network::rates`.
            System::Driveline => 0,
        }
    }

    /// Whether the system has a stick state (an exact-Coulomb form): the friction systems.
    pub fn has_stick_state(system: System) -> bool {
        system.has_friction()
    }

    /// The excitation at τ: T_m + T_p·sin(Ωτ), eq. (3a), or F·cos(Ωτ) for Duffing.
    #[inline]
    pub fn excitation(&self, tau: f64) -> f64 {
        let p = &self.params;
        match p.system {
            System::Duffing => p.force * (self.omega * tau).cos(),
            _ => p.tm + p.tp * (self.omega * tau).sin(),
        }
    }

    /// v_k, the argument of element k's law at state z.
    #[inline]
    pub fn slip_velocity(&self, element: usize, z: &[f64]) -> f64 {
        z[self.elements[element].slip_state]
    }

    /// The state with these values of δ1', δ2 and δ2' (δ', δ and δ' again for the one-mass
    /// systems, whose δ2' is their δ1').
    pub fn state_from(&self, d1p: f64, d2: f64, d2p: f64) -> Vec<f64> {
        match self.params.system {
            System::Torsional | System::Simplified | System::Linear => vec![d1p, d2, d2p],
            System::DenHartog | System::Duffing => vec![d2, d1p],
            System::Driveline => {
                unreachable!("a network has its own state equations (model::network)")
            }
        }
    }

    /// z' = F(τ, z) with the smooth law (eq. 4, 5, 7, 43, Duffing).
    #[inline]
    pub fn rates(&self, tau: f64, z: &[f64], dz: &mut [f64]) {
        self.rates_with(
            tau,
            z,
            |k| self.law.force(self.slip_velocity(k, z)),
            |_| false,
            dz,
        );
    }

    /// z' = F(τ, z) with the force of element k given by `force(k)` (the exact Coulomb law's
    /// value, say) and, where `held(k)`, its slip velocity held at zero (its rate is zero).
    #[inline]
    pub fn rates_with(
        &self,
        tau: f64,
        z: &[f64],
        force: impl Fn(usize) -> f64,
        held: impl Fn(usize) -> bool,
        dz: &mut [f64],
    ) {
        let p = &self.params;
        let te = self.excitation(tau);
        match p.system {
            System::Torsional | System::Linear => {
                let f = force(0);
                // Eq. (4a) / (5a) solved for δ1''.
                dz[0] = if held(0) {
                    0.0
                } else {
                    (te + p.i1 * (2.0 * p.zeta * z[2] + z[1]) - (1.0 + p.i1) * f) / p.i1
                };
                dz[1] = z[2];
                // Eq. (4b) / (5b).
                dz[2] = f - 2.0 * p.zeta * z[2] - z[1];
            }
            System::Simplified => {
                let f = force(0);
                dz[0] = if held(0) { 0.0 } else { (te - f) / p.i1 }; // eq. (7a)
                dz[1] = z[2];
                dz[2] = f - 2.0 * p.zeta * z[2] - z[1]; // eq. (7b)
            }
            System::DenHartog => {
                // Eq. (43): δ'' + 2ζδ' + δ + f(δ') = T_m + T_p sin Ωτ.
                dz[0] = z[1];
                dz[1] = if held(0) {
                    0.0
                } else {
                    te - 2.0 * p.zeta * z[1] - z[0] - force(0)
                };
            }
            System::Duffing => {
                // x'' + 2ζx' + x + γx³ = F cos Ωτ.
                dz[0] = z[1];
                dz[1] = te - 2.0 * p.zeta * z[1] - z[0] - force(0);
            }
            System::Driveline => {
                unreachable!("a network has its own state equations (model::network)")
            }
        }
    }

    /// The force of element k that holds its slip velocity at zero (v_k' = 0) at (τ, z).
    /// Torsional: eq. (4a) with δ1'' = δ1' = 0, T_f = (T_e + I1·(2ζδ2' + δ2))/(1 + I1).
    /// Simplified: eq. (7a), T_f = T_e. Den Hartog: eq. (43) with δ' = δ'' = 0, T_f = T_e − δ.
    /// NaN for the systems without a stick state (linear, Duffing).
    #[inline]
    pub fn holding_force(&self, element: usize, tau: f64, z: &[f64]) -> f64 {
        debug_assert_eq!(element, 0, "every system has one element");
        let p = &self.params;
        let te = self.excitation(tau);
        match p.system {
            System::Torsional => (te + p.i1 * (2.0 * p.zeta * z[2] + z[1])) / (1.0 + p.i1),
            System::Simplified => te,
            System::DenHartog => te - z[0],
            System::Linear | System::Duffing | System::Driveline => f64::NAN,
        }
    }

    /// A0 and the B_k of the linearised equations (see the module table).
    pub fn linearisation(&self) -> Linearisation {
        let p = &self.params;
        let z = p.zeta;
        let (a0, b) = match p.system {
            System::Torsional | System::Linear => {
                let i1 = p.i1;
                (
                    vec![0.0, 1.0, 2.0 * z, 0.0, 0.0, 1.0, 0.0, -1.0, -2.0 * z],
                    vec![-(1.0 + i1) / i1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
                )
            }
            System::Simplified => (
                vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, -2.0 * z],
                vec![-1.0 / p.i1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
            ),
            System::DenHartog => (vec![0.0, 1.0, -1.0, -2.0 * z], vec![0.0, 0.0, 0.0, -1.0]),
            System::Duffing => (vec![0.0, 1.0, -1.0, -2.0 * z], vec![0.0, 0.0, -1.0, 0.0]),
            System::Driveline => {
                unreachable!("a network has its own state equations (model::network)")
            }
        };
        Linearisation {
            dim: self.dim,
            a0,
            couplings: vec![b],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FrictionKind;

    /// The linearisation is the Jacobian of the right-hand side: A0 + g·B against central
    /// differences of F in z, at a state where every law has a non-trivial slope.
    #[test]
    fn the_linearisation_is_the_jacobian_of_the_rates() {
        for system in System::ALL {
            for friction in [FrictionKind::Tanh, FrictionKind::Decaying] {
                let params = Params {
                    system,
                    friction,
                    ..Params::default()
                };
                let model = StateSpace::new(&params, 0.7);
                let n = model.dim;
                assert_eq!(n, StateSpace::dim_of(system));
                let z: Vec<f64> = [0.013, -0.4, 0.25][..n].to_vec();
                let tau = 1.3;
                let (_, g) = model.law.eval(model.slip_velocity(0, &z));
                let lin = model.linearisation();
                let b = lin.single_coupling().expect("one element");
                let h = 1e-7;
                for j in 0..n {
                    let (mut zp, mut zm) = (z.clone(), z.clone());
                    zp[j] += h;
                    zm[j] -= h;
                    let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
                    model.rates(tau, &zp, &mut fp);
                    model.rates(tau, &zm, &mut fm);
                    for i in 0..n {
                        let fd = (fp[i] - fm[i]) / (2.0 * h);
                        let an = lin.a0[i * n + j] + g * b[i * n + j];
                        assert!(
                            (fd - an).abs() <= 1e-5 * (1.0 + an.abs()),
                            "{system:?} {friction:?} ∂F{i}/∂z{j}: {fd} vs {an}"
                        );
                    }
                }
            }
        }
    }

    /// Holding element 0 with its holding force keeps its slip velocity's rate at zero, and
    /// the same force unheld gives that rate as zero too (the force is the one that holds).
    #[test]
    fn the_holding_force_holds() {
        for system in [System::Torsional, System::Simplified, System::DenHartog] {
            let params = Params {
                system,
                ..Params::default()
            };
            let model = StateSpace::new(&params, 0.4);
            let mut z = vec![0.2, -0.1, 0.3][..model.dim].to_vec();
            z[model.elements[0].slip_state] = 0.0;
            let f = model.holding_force(0, 0.9, &z);
            let mut dz = vec![0.0; model.dim];
            model.rates_with(0.9, &z, |_| f, |_| false, &mut dz);
            let rate = dz[model.elements[0].slip_state];
            assert!(rate.abs() < 1e-12, "{system:?}: {rate}");
        }
    }
}

//! Closed forms: the linear means (eq. 6), the one-term HBM of the simplified system
//! (eq. 17-18), pure stick (eq. 33-37) and Den Hartog's non-stop solution of eq. (44).
//! They consume parameters; they never call the solvers.

pub mod den_hartog;
pub mod one_term;
pub mod stick;

use crate::params::Params;

/// Eq. (6a,b): the means of the linear variant, ⟨δ1'⟩ = T_m/(2ζ1) and ⟨δ2⟩ = T_m, at every Ω.
pub fn linear_means(p: &Params) -> (f64, f64) {
    (p.tm / (2.0 * p.zeta1), p.tm)
}

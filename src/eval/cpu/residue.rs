//! CPU twin of `shaders/residue.wgsl`: for one point, a → v(τ_k) → f, ∂f/∂v → c → R (eq. 26).

use crate::hbm::aft::{Aft, AftScratch};
use crate::model::Operators;

/// Per-thread buffers of [`residue`].
pub struct ResidueScratch {
    /// nh, the harmonics the buffers are sized for.
    pub harmonics: usize,
    /// P·a, the 2nh + 1 coefficients of the nonlinearity's argument v (δ1', δ' or Duffing's x).
    pub v_coeffs: Vec<f64>,
    /// v(τ_k) = Δ·P·a at the N samples, eq. (22a).
    pub v: Vec<f64>,
    /// f(v(τ_k)) at the N samples (eq. 31 or 40 for friction).
    pub f: Vec<f64>,
    /// c = Δ⁺ f, the 2nh + 1 coefficients of f.
    pub c: Vec<f64>,
    /// The transforms' own buffers.
    pub aft: AftScratch,
}

impl ResidueScratch {
    /// Buffers for nh = `harmonics` and the N samples of `aft`.
    pub fn new(aft: &Aft, harmonics: usize) -> Self {
        let dim = 2 * harmonics + 1;
        ResidueScratch {
            harmonics,
            v_coeffs: vec![0.0; dim],
            v: vec![0.0; aft.samples],
            f: vec![0.0; aft.samples],
            c: vec![0.0; dim],
            aft: aft.scratch(),
        }
    }
}

/// R = A·a + M·c − Q with c = Δ⁺ f(Δ·P·a); `slopes` receives ∂f/∂v at the N samples.
pub fn residue(
    ops: &Operators,
    aft: &Aft,
    coeffs: &[f64],
    ws: &mut ResidueScratch,
    out_residue: &mut [f64],
    slopes: &mut [f64],
) {
    // v = Δ·P·a: the argument of the nonlinearity at the samples, eq. (22a).
    Operators::apply(&ops.p, coeffs, &mut ws.v_coeffs);
    aft.synthesize(&ws.v_coeffs, &mut ws.v, &mut ws.aft);
    // f and ∂f/∂v at each sample, eq. (31) / (40).
    ops.law.eval_slice(&ws.v, &mut ws.f, slopes);
    // c = Δ⁺ f.
    aft.analyze(&ws.f, &mut ws.c, &mut ws.aft);
    // R = A·a + M·c − Q.
    Operators::apply(&ops.a, coeffs, out_residue);
    Operators::apply_add(&ops.m, &ws.c, out_residue);
    for (r, q) in out_residue.iter_mut().zip(&ops.q) {
        *r -= q;
    }
}

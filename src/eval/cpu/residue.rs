//! CPU twin of `shaders/residue.wgsl`: for one point, a → v(τ_k) → f, ∂f/∂v → c → R (eq. 26).

use crate::hbm::aft::{Aft, AftScratch};
use crate::model::Operators;

/// Per-thread buffers of [`residue`].
pub struct ResidueScratch {
    pub harmonics: usize,
    pub v_coeffs: Vec<f64>,
    pub v: Vec<f64>,
    pub f: Vec<f64>,
    pub c: Vec<f64>,
    pub aft: AftScratch,
}

impl ResidueScratch {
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

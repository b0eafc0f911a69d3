//! CPU twin of `shaders/residue.wgsl`: for one point, a → v(τ_k) → f, ∂f/∂v → c → R (eq. 26).
//! [`residue`] is the kernel at nf = 1 and `residue_interfaces` its loops over nf interfaces
//! (one sample loop per interface, then R block row by block row); keep the two in sync.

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
    /// The coefficients of every interface's f, nf·(2nh + 1) (networks with nf > 1).
    pub c_all: Vec<f64>,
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
            c_all: Vec::new(),
            aft: aft.scratch(),
        }
    }
}

/// R = A·a + M·c − Q with c = Δ⁺ f(Δ·(arg·a + arg_offset)) (arg = P, no offset, for the
/// smoothed laws); `slopes` receives ∂f/∂v at the N samples (nf·N
/// for nf interfaces, one sample loop per interface).
pub fn residue(
    ops: &Operators,
    aft: &Aft,
    coeffs: &[f64],
    ws: &mut ResidueScratch,
    out_residue: &mut [f64],
    slopes: &mut [f64],
) {
    if ops.interfaces != 1 {
        return residue_interfaces(ops, aft, coeffs, ws, out_residue, slopes);
    }
    // v = Δ·P·a: the argument of the nonlinearity at the samples, eq. (22a) (for the exact
    // laws the dynamic Lagrangian's predictor λ = Δ·(X·a + q̂), `hbm::dlft`).
    Operators::apply(&ops.arg, coeffs, &mut ws.v_coeffs);
    if ops.laws[0].is_exact() {
        for (x, o) in ws.v_coeffs.iter_mut().zip(&ops.arg_offset) {
            *x += o;
        }
    }
    aft.synthesize(&ws.v_coeffs, &mut ws.v, &mut ws.aft);
    // f and ∂f/∂v at each sample, eq. (31) / (40).
    ops.laws[0].eval_slice(&ws.v, &mut ws.f, slopes);
    // c = Δ⁺ f.
    aft.analyze(&ws.f, &mut ws.c, &mut ws.aft);
    // R = A·a + M·c − Q.
    Operators::apply(&ops.a, coeffs, out_residue);
    Operators::apply_add(&ops.m, &ws.c, out_residue);
    for (r, q) in out_residue.iter_mut().zip(&ops.q) {
        *r -= q;
    }
}

/// [`residue`] for nf interfaces: v_i = Σ_j P_ij·a_j, f_i and ∂f_i/∂v_i at the samples of each,
/// c_i = Δ⁺ f_i, then R_i = Σ_j (A_ij·a_j + M_ij·c_j) − Q_i, block by block per harmonic.
fn residue_interfaces(
    ops: &Operators,
    aft: &Aft,
    coeffs: &[f64],
    ws: &mut ResidueScratch,
    out_residue: &mut [f64],
    slopes: &mut [f64],
) {
    let nf = ops.interfaces;
    let dim = 2 * ops.harmonics + 1;
    let n = aft.samples;
    ws.c_all.resize(nf * dim, 0.0);
    for i in 0..nf {
        Operators::apply_block_row(&ops.arg, nf, i, coeffs, &mut ws.v_coeffs);
        if ops.laws[i].is_exact() {
            for (x, o) in ws.v_coeffs.iter_mut().zip(&ops.arg_offset[i * dim..]) {
                *x += o;
            }
        }
        aft.synthesize(&ws.v_coeffs, &mut ws.v, &mut ws.aft);
        ops.laws[i].eval_slice(&ws.v, &mut ws.f, &mut slopes[i * n..(i + 1) * n]);
        aft.analyze(&ws.f, &mut ws.c_all[i * dim..(i + 1) * dim], &mut ws.aft);
    }
    for i in 0..nf {
        let r = &mut out_residue[i * dim..(i + 1) * dim];
        Operators::apply_block_row(&ops.a, nf, i, coeffs, r);
        Operators::apply_block_row_add(&ops.m, nf, i, &ws.c_all, r);
        for (x, q) in r.iter_mut().zip(&ops.q[i * dim..(i + 1) * dim]) {
            *x -= q;
        }
    }
}

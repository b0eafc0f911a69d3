//! Exact Coulomb friction in the harmonic balance: the dynamic Lagrangian frequency-time
//! method (DLFT) of Nacivet, Pierre, Thouverez and Jézéquel, *A dynamic Lagrangian
//! frequency–time method for the vibration of dry-friction-damped systems*, J. Sound Vib. 265
//! (2003) 201–219, written here at the velocity level, because the interface variable of
//! eq. (4) is the slip velocity δ1' and it has a mean (the mean slip is an unknown of the
//! balance, as in the paper; the zeroth harmonic is kept).
//!
//! Every model is R(a) = A·a + M·c − Q (`model`), c the Fourier coefficients of the
//! interface's friction f (normalised by T_sf, |f| ≤ 1) and v = P·a its slip. Per Newton
//! evaluation:
//!
//! 1. the friction that the linear part alone would need, c_lin = M⁻¹(Q − A·a), plus a
//!    penalty ε times the slip gives the predictor λ̂ = c_lin + ε·P·a = X·a + q̂, with
//!    X = ε·P − M⁻¹A and q̂ = M⁻¹Q, per harmonic ([`fill_arguments`]);
//! 2. λ(τ_k) = Δ·λ̂ at the N samples is projected onto the law sample by sample
//!    ([`crate::model::Law::Coulomb`]): stick where |λ| ≤ 1 (f = λ), slip on the bound
//!    otherwise (f = sign λ, or sign λ·μ(u) with μ(u) + ε·u = |λ| for the decaying law);
//! 3. c = Δ⁺ f and R = A·a + M·c − Q as for any law, and the Jacobian J = A + M·Δ⁺ diag(F')
//!    Δ·X: in stick the predictor's row (F' = 1), in slip zero (μ'/(μ' + ε) for the decaying
//!    law).
//!
//! So the exact law is the existing harmonic balance with the argument operator X and offset
//! q̂ in place of P and 0, and a piecewise-linear "law" of λ: the AFT, the fast friction
//! Jacobian, Newton, the sweeps and the WGSL kernel run unchanged. At R = 0, c = c_lin (in the
//! retained harmonics), so Δ⁺(λ − f) = ε·P·a: the slip's harmonics are those of (λ − f)/ε,
//! which is zero at the samples in stick and the projection's slip speed in slip. In pure
//! stick every sample is inside the bound, F is the identity and R = ε·M·P·a: the solution is
//! a = 0 for every ε, the stuck linear system with no slip at all.
//!
//! **What ε does and does not change.** In the continuous limit (nh → ∞) the slip vanishes
//! on the stick intervals and ε drops out. At a finite nh the band-limited slip P·a rings
//! through a stick interval (it cannot be zero on an interval), the stuck samples carry
//! f = c_lin + ε·v of it, and the converged point moves with ε at the level of that truncation
//! error: measured 7e-4 in δ2 rms for ε × 10 at Table 1's Ω = 0.4 (nh = 24), below the 0.12 %
//! by which the balance differs from the event-driven integration there; zero in pure stick
//! (`tests/exact_coulomb.rs`). This is the velocity-level form NLvib ships
//! (`HB_residual_friction1D`, Krack and Gross 2019); the displacement-level form, which marches
//! the stick state in time, does not apply here, since the slip δ1 drifts under T_m.
//!
//! **A clutch with a spring in parallel** (a network's friction washer,
//! [`crate::model::dlft::bridge_means`]): the spring holds its mean slip at zero, so its mean
//! friction enters no mean row, M0 has a zero column there and c_lin has no mean. Its mean
//! unknown then carries the mean friction γ (the predictor's mean is γ) and its mean row is
//! the consistency γ − c0 = 0, so the slip read back has no mean, as the spring requires. In
//! pure stick every γ that keeps the clutch stuck solves the balance (the spring's pre-twist is
//! history); Newton's Jacobian gets a small pivot on that row
//! ([`crate::model::dlft::BRIDGED_PIVOT`]) so that it keeps the γ it starts from.
//!
//! **The penalty** ([`penalty`]): ε has the units of the friction per unit slip, and the stuck
//! interface's dynamic stiffness per harmonic, K_n = (M_n⁻¹A_n)/P_n, is the friction one unit of
//! slip velocity at harmonic n would take from the linear part. ε is the geometric mean of
//! |K_n| over n = 1..nh (the mean harmonic has K_0 = 0 where the linear part does not hold a
//! mean slip): the predictor then weighs the linear balance and the slip alike across the
//! retained harmonics. For the decaying law ε is at least 2α(1 − μk), twice the steepest fall
//! of μ, so that μ(u) + ε·u is increasing and the slip projection is single valued.

use crate::hbm::aft::{Aft, AftScratch};
pub use crate::model::dlft::{
    fill_arguments, fill_arguments_pinned, has_exact_law, penalties, penalty,
};
use crate::model::{Law, Operators};
use crate::params::{HbmSettings, Params};

/// Interface `i`'s slip velocity `v` and friction `f` (unit saturation) at the N samples of
/// the solution `coeffs`. For a smoothed law v = Δ·P·a and f = f(v). For an exact law the
/// projection gives f = F(λ) and the slip is read from the dynamic Lagrangian itself,
/// v = (λ − f)/ε: exactly zero at the samples in stick, and in slip the root u of the slip
/// projection, with the retained harmonics of P·a (at R = 0, Δ⁺(λ − f) = ε·P·a). The series
/// P·a itself rings (Gibbs) through a stick interval and would not give a true zero there.
#[allow(clippy::too_many_arguments)]
pub fn slip_and_friction(
    ops: &Operators,
    i: usize,
    coeffs: &[f64],
    aft: &Aft,
    ws: &mut AftScratch,
    tmp: &mut [f64],
    v: &mut [f64],
    f: &mut [f64],
) {
    let law = ops.laws[i];
    if let Law::Coulomb { epsilon, .. } = law {
        ops.argument_of(i, coeffs, tmp);
        aft.synthesize(tmp, v, ws);
        for (x, fx) in v.iter_mut().zip(f.iter_mut()) {
            let lambda = *x;
            *fx = law.force(lambda);
            *x = (lambda - *fx) / epsilon;
        }
        return;
    }
    Operators::apply_block_row(&ops.p, ops.interfaces, i, coeffs, tmp);
    aft.synthesize(tmp, v, ws);
    for (x, fx) in v.iter().zip(f.iter_mut()) {
        *fx = law.force(*x);
    }
}

/// ∂R/∂Ω at (a, Ω) for operators with an exact law, at the fixed ε of `ops`:
/// ∂R/∂Ω = A'·a + M'·c − Q' + M·G·(X'·a + q̂'), G·x = Δ⁺(F'·Δx) with the projection's slopes
/// `slopes` (nf·N). X = ε·P − M⁻¹A and q̂ = M⁻¹Q hold inverses of M, so their derivatives are
/// taken by central differences of the operators (smooth in Ω; h = 10⁻⁶·max(Ω, 10⁻³) leaves
/// an O(h²) error near 10⁻¹² of the scale, ample for a continuation's tangent), as are A', M'
/// and Q' with them, so that one formula serves the built-in systems and the networks.
#[allow(clippy::too_many_arguments)]
pub fn r_omega(
    params: &Params,
    settings: &HbmSettings,
    ops: &Operators,
    a: &[f64],
    omega: f64,
    slopes: &[f64],
    aft: &Aft,
    ws: &mut AftScratch,
    out: &mut [f64],
) {
    let nf = ops.interfaces;
    let per = 2 * ops.harmonics + 1;
    let n = aft.samples;
    let epsilon = penalties(ops);
    let mut tmp = vec![0.0; per];
    let mut samples = vec![0.0; n];
    // c at (a, Ω): the projection of λ, as the residue took it.
    let mut c = vec![0.0; nf * per];
    for i in 0..nf {
        ops.argument_of(i, a, &mut tmp);
        aft.synthesize(&tmp, &mut samples, ws);
        for x in samples.iter_mut() {
            *x = ops.laws[i].force(*x);
        }
        aft.analyze(&samples, &mut c[i * per..(i + 1) * per], ws);
    }
    // L = A·a + M·c − Q and y = X·a + q̂ with the operators at Ω ± h.
    let side = |w: f64| -> (Vec<f64>, Vec<f64>) {
        let mut o = Operators::new(params, w, settings);
        fill_arguments_pinned(&mut o, &epsilon);
        let mut l = vec![0.0; nf * per];
        let mut y = vec![0.0; nf * per];
        for i in 0..nf {
            let li = &mut l[i * per..(i + 1) * per];
            Operators::apply_block_row(&o.a, nf, i, a, li);
            Operators::apply_block_row_add(&o.m, nf, i, &c, li);
            for (x, q) in li.iter_mut().zip(&o.q[i * per..(i + 1) * per]) {
                *x -= q;
            }
            o.argument_of(i, a, &mut y[i * per..(i + 1) * per]);
        }
        (l, y)
    };
    let h = 1e-6 * omega.abs().max(1e-3);
    let (l_plus, y_plus) = side(omega + h);
    let (l_minus, y_minus) = side(omega - h);
    for k in 0..nf * per {
        out[k] = (l_plus[k] - l_minus[k]) / (2.0 * h);
    }
    // M·G·y', y' = (y₊ − y₋)/2h, interface by interface.
    let mut g = vec![0.0; nf * per];
    for i in 0..nf {
        for (t, (p, m)) in tmp
            .iter_mut()
            .zip(y_plus[i * per..].iter().zip(&y_minus[i * per..]))
        {
            *t = (p - m) / (2.0 * h);
        }
        aft.synthesize(&tmp, &mut samples, ws);
        for (x, s) in samples.iter_mut().zip(&slopes[i * n..(i + 1) * n]) {
            *x *= s;
        }
        aft.analyze(&samples, &mut g[i * per..(i + 1) * per], ws);
    }
    for i in 0..nf {
        Operators::apply_block_row_add(&ops.m, nf, i, &g, &mut out[i * per..(i + 1) * per]);
    }
}

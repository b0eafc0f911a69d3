//! The systems of the paper: their harmonic-balance operators (here) and their first-order
//! state-space form ([`state_space`]: the state, the right-hand side and its linearisation, for
//! the time integrations, Hill's method and the monodromy matrix).
//!
//! Every model is written in one form, so that one AFT, one Jacobian and one GPU kernel serve
//! them all. With `a` the unknown Fourier coefficients (layout of eq. 19: a0, a1 = sin 1Ωτ,
//! a2 = cos 1Ωτ, ...), `v = Δ·P·a` the argument of the nonlinearity at the N samples and
//! `c = Δ⁺ f(v)` its Fourier coefficients:
//!
//! ```text
//!     R(a) = A·a + M·c − Q,          J = ∂R/∂a = A + M·(Δ⁺ diag(∂f/∂v) Δ)·P
//! ```
//!
//! A, M and P are block diagonal with one 2×2 block per harmonic n. Each block has the form
//! [[p, −q], [q, p]] acting on (sin, cos): it is the complex number p + iq acting on s + ic.
//! D of eq. (23) is i·n and H of eq. (21e) is (1 − n²Ω²) + i·2ζnΩ. So every operator is stored
//! as nh + 1 complex numbers (the n = 0 entry uses its real part only).
//!
//! | system      | unknowns | A            | M                      | P     | δ2 (d2) |
//! |-------------|----------|--------------|------------------------|-------|---------|
//! | torsional   | δ1'      | I1·Ω·D       | 1 + I1·Ω²·D²·H⁻¹ (26)  | 1     | H⁻¹·c (21b) |
//! | simplified  | δ1'      | I1·Ω·D (7a)  | 1                      | 1     | H⁻¹·c (7b)  |
//! | linear      | δ1'      | as torsional, with f = 2ζ1·v (5)      || 1     | H⁻¹·c       |
//! | den-hartog  | δ        | H (44)       | 1                      | Ω·D   | δ itself    |
//! | duffing     | x        | H            | 1                      | 1     | x itself    |

pub mod dlft;
pub mod friction;
pub mod network;
pub mod state_space;
pub mod units;

pub use friction::Law;
pub use state_space::{FrictionElement, Linearisation, StateSpace};

use crate::params::{HbmSettings, Params, System};
use rustfft::num_complex::Complex64;

/// The linear operators of one point (one Ω, one parameter set), per harmonic n = 0..=nh.
///
/// With nf interfaces (a driveline network) A, M and P hold an nf×nf complex block per
/// harmonic, entry (n, i, j) at `(n·nf + i)·nf + j`, acting on the nf signals one after another
/// (2nh + 1 coefficients each); Q and the unknowns have that layout too. The built-in systems
/// have nf = 1, where the blocks are the numbers of the table above.
#[derive(Debug, Clone, PartialEq)]
pub struct Operators {
    /// nh, the number of harmonics: every per-harmonic operator holds nh + 1 entries (blocks).
    pub harmonics: usize,
    /// nf, the interfaces (nonlinear elements); 1 for the built-in systems.
    pub interfaces: usize,
    /// A_n, acting on the unknowns.
    pub a: Vec<Complex64>,
    /// M_n, acting on the coefficients c of f.
    pub m: Vec<Complex64>,
    /// P_n: the coefficients of the nonlinearity's argument v are P·a.
    pub p: Vec<Complex64>,
    /// The coefficients of d1p (δ1', or δ' for the one-mass systems) are V·a.
    pub d1p: Vec<Complex64>,
    /// δ2 = S·a + T·c: S for the one-mass systems (δ itself), T = H⁻¹ for the torsional ones.
    pub s: Vec<Complex64>,
    /// T_n, acting on c in δ2 = S·a + T·c: H_n⁻¹ for the torsional systems (eq. 21b, 7b), zero
    /// for the one-mass ones.
    pub t: Vec<Complex64>,
    /// Q, the excitation in the real layout (length nf·(2nh + 1)).
    pub q: Vec<f64>,
    /// The nonlinearity of each interface (one for the built-in systems).
    pub laws: Vec<Law>,
    /// The operator of the nonlinearity's argument (same layout as P): the argument's
    /// coefficients are arg·a + arg_offset. P itself for the smoothed laws (v = P·a); for the
    /// exact Coulomb laws the dynamic Lagrangian's X = ε·P − M⁻¹A ([`crate::hbm::dlft`]).
    pub arg: Vec<Complex64>,
    /// The argument's offset in the real layout of Q: zero for the smoothed laws, M⁻¹Q for
    /// the exact ones.
    pub arg_offset: Vec<f64>,
    /// The exact interfaces whose mean unknown carries their mean friction, not their mean
    /// slip (a clutch with a spring in parallel: `dlft::bridge_means`); empty elsewhere.
    pub bridged: Vec<usize>,
}

/// H_n = (1 − n²Ω²) + i·2ζnΩ, eq. (21e): the downstream path (or the one-mass oscillator).
#[inline]
pub fn h_block(n: usize, omega: f64, zeta: f64) -> Complex64 {
    let w = n as f64 * omega;
    Complex64::new(1.0 - w * w, 2.0 * zeta * w)
}

impl Operators {
    /// The operators of `params`' system at Ω = `omega`, truncated to `settings.harmonics`.
    pub fn new(params: &Params, omega: f64, settings: &HbmSettings) -> Operators {
        let mut ops = Operators {
            harmonics: 0,
            interfaces: 1,
            a: Vec::new(),
            m: Vec::new(),
            p: Vec::new(),
            d1p: Vec::new(),
            s: Vec::new(),
            t: Vec::new(),
            q: Vec::new(),
            laws: Vec::new(),
            arg: Vec::new(),
            arg_offset: Vec::new(),
            bridged: Vec::new(),
        };
        ops.set(params, omega, settings);
        ops
    }

    /// Rebuilds these operators in place for another point, reusing their buffers (the hot
    /// paths solve one point after another and should not allocate for each).
    pub fn set(&mut self, params: &Params, omega: f64, settings: &HbmSettings) {
        let nh = settings.harmonics;
        let zero = Complex64::new(0.0, 0.0);
        let one = Complex64::new(1.0, 0.0);
        let refill = |v: &mut Vec<Complex64>, x: Complex64| {
            v.clear();
            v.resize(nh + 1, x);
        };
        let ops = self;
        ops.harmonics = nh;
        if let (System::Driveline, Some(net)) = (params.system, params.network.as_ref()) {
            let nf = net.n_interfaces();
            ops.interfaces = nf;
            let blocks = (nh + 1) * nf * nf;
            for v in [&mut ops.a, &mut ops.m, &mut ops.p] {
                v.clear();
                v.resize(blocks, zero);
            }
            for v in [&mut ops.d1p, &mut ops.s, &mut ops.t] {
                v.clear();
            }
            ops.q.clear();
            ops.q.resize(nf * (2 * nh + 1), 0.0);
            ops.laws.clear();
            ops.laws
                .extend(net.clutches.iter().map(|c| Law::of_clutch(&c.law)));
            net.fill_operators(omega, nh, &mut ops.a, &mut ops.m, &mut ops.p, &mut ops.q);
            dlft::fill_arguments(ops);
            return;
        }
        ops.interfaces = 1;
        refill(&mut ops.a, zero);
        refill(&mut ops.m, one);
        refill(&mut ops.p, one);
        refill(&mut ops.d1p, one);
        refill(&mut ops.s, zero);
        refill(&mut ops.t, zero);
        ops.q.clear();
        ops.q.resize(2 * nh + 1, 0.0);
        ops.laws.clear();
        ops.laws.push(Law::of(params));
        let i1 = params.i1;
        for n in 0..=nh {
            let h = h_block(n, omega, params.zeta);
            let d = Complex64::new(0.0, n as f64); // D_n = i·n, eq. (23)
            match params.system {
                System::Torsional | System::Linear => {
                    ops.a[n] = i1 * omega * d;
                    // 1 + I1·Ω²·D²·H⁻¹ of eq. (26).
                    ops.m[n] = one + i1 * omega * omega * d * d / h;
                    ops.t[n] = one / h;
                }
                System::Simplified => {
                    ops.a[n] = i1 * omega * d;
                    ops.t[n] = one / h;
                }
                System::DenHartog => {
                    ops.a[n] = h;
                    ops.p[n] = omega * d;
                    ops.d1p[n] = omega * d;
                    ops.s[n] = one;
                }
                System::Duffing => {
                    ops.a[n] = h;
                    ops.d1p[n] = omega * d;
                    ops.s[n] = one;
                }
                System::Driveline => {
                    unreachable!("a driveline carries its network (Params::validate)")
                }
            }
        }
        match params.system {
            System::Duffing => {
                // F·cos(Ωτ): the cos-1 slot.
                ops.q[2] = params.force;
            }
            _ => {
                // T_m + T_p·sin(Ωτ), eq. (3a): the mean and the sin-1 slot.
                ops.q[0] = params.tm;
                if nh >= 1 {
                    ops.q[1] = params.tp;
                }
            }
        }
        dlft::fill_arguments(ops);
    }

    /// The coefficients of the nonlinearity's argument of interface `i`: arg·a + arg_offset
    /// (v = P·a for the smoothed laws, the predictor λ̂ for the exact ones).
    pub fn argument_of(&self, i: usize, coeffs: &[f64], out: &mut [f64]) {
        let dim = out.len();
        if self.interfaces == 1 {
            Self::apply(&self.arg, coeffs, out);
        } else {
            Self::apply_block_row(&self.arg, self.interfaces, i, coeffs, out);
        }
        for (x, o) in out.iter_mut().zip(&self.arg_offset[i * dim..(i + 1) * dim]) {
            *x += o;
        }
    }

    /// Applies a per-harmonic operator to a real-layout vector: y = op·x.
    #[inline]
    pub fn apply(op: &[Complex64], x: &[f64], y: &mut [f64]) {
        y[0] = op[0].re * x[0];
        for n in 1..op.len() {
            let (s, c) = (x[2 * n - 1], x[2 * n]);
            let o = op[n];
            y[2 * n - 1] = o.re * s - o.im * c;
            y[2 * n] = o.im * s + o.re * c;
        }
    }

    /// The same, added: y += op·x.
    #[inline]
    pub fn apply_add(op: &[Complex64], x: &[f64], y: &mut [f64]) {
        y[0] += op[0].re * x[0];
        for n in 1..op.len() {
            let (s, c) = (x[2 * n - 1], x[2 * n]);
            let o = op[n];
            y[2 * n - 1] += o.re * s - o.im * c;
            y[2 * n] += o.im * s + o.re * c;
        }
    }

    /// Row i of an nf×nf block operator applied to the nf signals of `x`:
    /// y = Σ_j op_ij·x_j (y has 2nh + 1 entries). Zero blocks are skipped.
    pub fn apply_block_row(op: &[Complex64], nf: usize, i: usize, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        Self::apply_block_row_add(op, nf, i, x, y);
    }

    /// The same, added: y += Σ_j op_ij·x_j.
    pub fn apply_block_row_add(op: &[Complex64], nf: usize, i: usize, x: &[f64], y: &mut [f64]) {
        let dim = y.len();
        let nh = (dim - 1) / 2;
        for j in 0..nf {
            let xj = &x[j * dim..(j + 1) * dim];
            let at = |n: usize| op[(n * nf + i) * nf + j];
            let o = at(0);
            y[0] += o.re * xj[0];
            for n in 1..=nh {
                let o = at(n);
                if o.re == 0.0 && o.im == 0.0 {
                    continue;
                }
                let (s, c) = (xj[2 * n - 1], xj[2 * n]);
                y[2 * n - 1] += o.re * s - o.im * c;
                y[2 * n] += o.im * s + o.re * c;
            }
        }
    }

    /// The dense 2nh+1 square matrix of a per-harmonic operator (for tests and reference forms).
    pub fn dense(op: &[Complex64]) -> Vec<f64> {
        let n = 2 * (op.len() - 1) + 1;
        let mut m = vec![0.0; n * n];
        m[0] = op[0].re;
        for k in 1..op.len() {
            let (i, j) = (2 * k - 1, 2 * k);
            m[i * n + i] = op[k].re;
            m[i * n + j] = -op[k].im;
            m[j * n + i] = op[k].im;
            m[j * n + j] = op[k].re;
        }
        m
    }
}

/// Whether the unknowns of a system are a velocity (δ1') or a displacement (δ, x).
pub fn unknowns_are_velocity(system: System) -> bool {
    matches!(
        system,
        System::Torsional | System::Simplified | System::Linear
    )
}

/// ∂A/∂Ω, ∂M/∂Ω and ∂P/∂Ω of one point, per harmonic (same storage as [`Operators`]), and
/// ∂Q/∂Ω where Q depends on Ω (a network's). Used by the arclength continuation's bordered
/// Newton system, ∂R/∂Ω = A'·a + M'·c + M·G·P'·a − Q'.
#[derive(Debug, Clone, PartialEq)]
pub struct OmegaDerivative {
    /// ∂A_n/∂Ω.
    pub a: Vec<Complex64>,
    /// ∂M_n/∂Ω (zero but for the torsional and linear systems).
    pub m: Vec<Complex64>,
    /// ∂P_n/∂Ω (zero but for Den Hartog's).
    pub p: Vec<Complex64>,
    /// True where P' = 0 (all systems but Den Hartog's): the M·G·P'·a term vanishes.
    pub p_is_zero: bool,
    /// ∂Q/∂Ω in the real layout of Q; empty where Q does not depend on Ω (the built-in
    /// systems). A network's condensed excitation Q_n depends on Ω, its M and P do not:
    /// ∂R/∂Ω = A'·a − Q' there.
    pub q: Vec<f64>,
}

impl Operators {
    /// The analytic derivatives of A, M and P with respect to Ω (see [`OmegaDerivative`]).
    ///
    /// With D_n = i·n and H_n = (1 − n²Ω²) + i·2ζnΩ (eq. 21e, 23), H'_n = −2n²Ω + i·2ζn:
    /// torsional and linear A' = I1·D, M' = I1·D²·(2Ω/H − Ω²H'/H²); simplified A' = I1·D;
    /// Den Hartog A' = H', P' = D; Duffing A' = H'. A driveline's come from its condensation
    /// ([`crate::params::network::Network::fill_operators_d_omega`]).
    pub fn d_omega(params: &Params, omega: f64, settings: &HbmSettings) -> OmegaDerivative {
        let nh = settings.harmonics;
        let zero = Complex64::new(0.0, 0.0);
        if let (System::Driveline, Some(net)) = (params.system, params.network.as_ref()) {
            // nf×nf blocks per harmonic, as in `Operators::set` (Network::fill_operators_d_omega).
            let nf = net.n_interfaces();
            let blocks = (nh + 1) * nf * nf;
            let mut out = OmegaDerivative {
                a: vec![zero; blocks],
                m: vec![zero; blocks],
                p: vec![zero; blocks],
                p_is_zero: true,
                q: vec![0.0; nf * (2 * nh + 1)],
            };
            net.fill_operators_d_omega(omega, nh, &mut out.a, &mut out.q);
            return out;
        }
        let mut out = OmegaDerivative {
            a: vec![zero; nh + 1],
            m: vec![zero; nh + 1],
            p: vec![zero; nh + 1],
            p_is_zero: params.system != System::DenHartog,
            q: Vec::new(),
        };
        let i1 = params.i1;
        for n in 0..=nh {
            let h = h_block(n, omega, params.zeta);
            let nf = n as f64;
            let dh = Complex64::new(-2.0 * nf * nf * omega, 2.0 * params.zeta * nf);
            let d = Complex64::new(0.0, nf);
            match params.system {
                System::Torsional | System::Linear => {
                    out.a[n] = i1 * d;
                    out.m[n] = i1 * d * d * (2.0 * omega / h - omega * omega * dh / (h * h));
                }
                System::Simplified => out.a[n] = i1 * d,
                System::DenHartog => {
                    out.a[n] = dh;
                    out.p[n] = d;
                }
                System::Duffing => out.a[n] = dh,
                System::Driveline => {
                    unreachable!("a driveline carries its network (Params::validate)")
                }
            }
        }
        out
    }

    /// Applies the inverse of a per-harmonic operator: y = op⁻¹·x. Entries must be non-zero.
    #[inline]
    pub fn apply_inverse(op: &[Complex64], x: &[f64], y: &mut [f64]) {
        y[0] = x[0] / op[0].re;
        for n in 1..op.len() {
            let (s, c) = (x[2 * n - 1], x[2 * n]);
            let o = Complex64::new(1.0, 0.0) / op[n];
            y[2 * n - 1] = o.re * s - o.im * c;
            y[2 * n] = o.im * s + o.re * c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FrictionKind;

    /// The analytic Ω-derivatives against central differences of the operators themselves.
    #[test]
    fn d_omega_matches_finite_differences() {
        let settings = HbmSettings::new(5, 32).unwrap();
        for system in System::ALL {
            let p = Params {
                system,
                friction: FrictionKind::Tanh,
                ..Params::default()
            };
            let w = 0.73;
            let h = 1e-6;
            let d = Operators::d_omega(&p, w, &settings);
            let plus = Operators::new(&p, w + h, &settings);
            let minus = Operators::new(&p, w - h, &settings);
            for n in 0..=5 {
                for (name, an, fp, fm) in [
                    ("a", d.a[n], plus.a[n], minus.a[n]),
                    ("m", d.m[n], plus.m[n], minus.m[n]),
                    ("p", d.p[n], plus.p[n], minus.p[n]),
                ] {
                    let fd = (fp - fm) / (2.0 * h);
                    // Central differences: O(h²·f''') ≈ 1e-12·scale; 1e-6 relative is ample.
                    assert!(
                        (fd - an).norm() <= 1e-6 * (1.0 + an.norm()),
                        "{system:?} {name}_{n}: fd {fd} vs {an}"
                    );
                }
            }
        }
    }
}

//! The monodromy matrix: the variational equations Φ' = (A0 + g(τ)·A1)·Φ, Φ(0) = I, of the
//! linearised state equations of [`crate::model::state_space`], integrated by RK4 over one
//! period T = 2π/Ω along the orbit reconstructed from the HB coefficients; its eigenvalues are
//! the Floquet multipliers. An independent check of Hill's method.

use super::{one_element_matrices, Stability};
use crate::error::Result;
use crate::hbm::aft::Aft;
use crate::model::Operators;
use crate::params::{HbmSettings, Params};
use nalgebra::DMatrix;
use rustfft::num_complex::Complex64;

/// RK4 steps for a monodromy integration: 4 steps per unit of T·max‖A(τ)‖ (h·rate ≤ 1/4,
/// well inside RK4's stability limit of 2.8; the multipliers then agree with 4× as many steps
/// to ~1e-9 on the paper's case), a multiple of 256 between 2048 and 2^18.
pub fn auto_steps(params: &Params, omega: f64, slopes: &[f64]) -> Result<usize> {
    if params.has_exact_friction() {
        return Err(crate::error::Error::ExactFrictionStability {
            what: "the monodromy matrix",
        });
    }
    let (ns, a0, a1) = one_element_matrices(params, omega, "the monodromy matrix")?;
    let g_max = slopes.iter().fold(0.0f64, |m, g| m.max(g.abs()));
    let rate = (0..ns)
        .map(|i| {
            (0..ns)
                .map(|j| a0[i * ns + j].abs() + g_max * a1[i * ns + j].abs())
                .sum::<f64>()
        })
        .fold(0.0f64, f64::max)
        .max(omega);
    let period = std::f64::consts::TAU / omega;
    Ok(((period * rate * 4.0 / 256.0).ceil() as usize * 256).clamp(1 << 11, 1 << 18))
}

/// The monodromy matrix Φ(T) (n×n) of a solution, by RK4 with `steps` steps over the period.
/// The orbit's nonlinearity argument v(τ) is synthesised at the 2·steps half-steps by one FFT.
pub fn monodromy_matrix(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
    steps: usize,
) -> Result<DMatrix<f64>> {
    let (ns, a0, a1) = one_element_matrices(params, omega, "the monodromy matrix")?;
    let law = crate::model::Law::of(params);
    let ops = Operators::new(params, omega, settings);
    // v = P·a, the nonlinearity's argument, at τ_k = k·h/2.
    let mut vc = vec![0.0; settings.n_coeffs()];
    Operators::apply(&ops.p, coeffs, &mut vc);
    let fine = Aft::new(2 * steps);
    let mut v = vec![0.0; 2 * steps];
    fine.synthesize(&vc, &mut v, &mut fine.scratch());
    // ∂f/∂v at every half-step by the residue's vector loop: 2·steps samples, 4096 and more.
    let (mut f, mut g) = (vec![0.0; v.len()], vec![0.0; v.len()]);
    law.eval_slice(&v, &mut f, &mut g);
    let h = std::f64::consts::TAU / omega / steps as f64;
    let phi = match ns {
        2 => rk4_monodromy_fastest::<2>(&a0, &a1, &g, h, steps),
        3 => rk4_monodromy_fastest::<3>(&a0, &a1, &g, h, steps),
        _ => unreachable!("every system has 2 or 3 states"),
    };
    Ok(DMatrix::from_row_slice(ns, ns, &phi))
}

/// RK4 on Φ' = (A0 + g(τ)·A1)·Φ, Φ(0) = I, with g at the 2·steps half-steps; the state count
/// N is a constant so that the N×N products are unrolled and kept in registers (the loop runs
/// 2048 to 2^18 times per point). Returns Φ(T) row-major.
fn rk4_monodromy<const N: usize>(
    a0: &[f64],
    a1: &[f64],
    g: &[f64],
    h: f64,
    steps: usize,
) -> Vec<f64> {
    rk4_steps::<N>(a0, a1, g, h, steps, 0)
}

/// The product of RK4's step matrices of the steps `first..steps` (of `steps` over the
/// period), row-major: Φ(T) from Φ(τ_first) = I.
fn rk4_steps<const N: usize>(
    a0: &[f64],
    a1: &[f64],
    g: &[f64],
    h: f64,
    steps: usize,
    first: usize,
) -> Vec<f64> {
    type M<const N: usize> = [[f64; N]; N];
    let load =
        |x: &[f64]| -> M<N> { std::array::from_fn(|i| std::array::from_fn(|j| x[i * N + j])) };
    let (a0, a1) = (load(a0), load(a1));
    let a_at = |k: usize| -> M<N> {
        let gk = g[k % (2 * steps)];
        std::array::from_fn(|i| std::array::from_fn(|j| a0[i][j] + gk * a1[i][j]))
    };
    // Summed in the order k = 0, 1, ... from zero, as a plain dot product.
    let mul = |a: &M<N>, b: &M<N>| -> M<N> {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let mut s = 0.0;
                for k in 0..N {
                    s += a[i][k] * b[k][j];
                }
                s
            })
        })
    };
    let axpy = |x: &M<N>, c: f64, y: &M<N>| -> M<N> {
        std::array::from_fn(|i| std::array::from_fn(|j| x[i][j] + c * y[i][j]))
    };
    let eye: M<N> = std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j)));
    let mut phi = eye;
    let mut a_start = a_at(2 * first);
    for s in first..steps {
        let a_mid = a_at(2 * s + 1);
        let a_end = a_at(2 * s + 2);
        // RK4 on a linear equation is Φ ← M·Φ with the step matrix M below (k1 = A_s·Φ,
        // k2 = A_m·(I + h/2·A_s)·Φ, ...). M does not depend on Φ, so the steps' M overlap
        // in the pipeline and only one product per step is a chain.
        let k2 = mul(&a_mid, &axpy(&eye, 0.5 * h, &a_start));
        let k3 = mul(&a_mid, &axpy(&eye, 0.5 * h, &k2));
        let k4 = mul(&a_end, &axpy(&eye, h, &k3));
        let step: M<N> = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                eye[i][j] + h / 6.0 * (a_start[i][j] + 2.0 * k2[i][j] + 2.0 * k3[i][j] + k4[i][j])
            })
        });
        phi = mul(&step, &phi);
        a_start = a_end;
    }
    phi.iter().flatten().copied().collect()
}

/// [`rk4_monodromy`], by its AVX2 + FMA form where the CPU has both.
fn rk4_monodromy_fastest<const N: usize>(
    a0: &[f64],
    a1: &[f64],
    g: &[f64],
    h: f64,
    steps: usize,
) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above).
        return unsafe { rk4_monodromy_avx2::<N>(a0, a1, g, h, steps) };
    }
    rk4_monodromy::<N>(a0, a1, g, h, steps)
}

/// Steps whose matrices [`rk4_monodromy_avx2`] forms at once, one per lane of a vector.
const LANES: usize = 4;

/// [`rk4_monodromy`] with the step matrices of [`LANES`] consecutive steps formed together,
/// each entry a vector of their values: they depend on g alone, not on Φ, so the steps are
/// independent there, and a 3 × 3 product does not fill a vector by itself. Φ ← M·Φ then
/// runs through them in order. Products and sums in FMA form, so the result differs from
/// [`rk4_monodromy`]'s by rounding (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rk4_monodromy_avx2<const N: usize>(
    a0: &[f64],
    a1: &[f64],
    g: &[f64],
    h: f64,
    steps: usize,
) -> Vec<f64> {
    // Plain loops, no closures: a closure is not compiled with the function's target
    // features, and its `mul_add` would be a call.
    type ML<const N: usize> = [[[f64; LANES]; N]; N];
    let zero: ML<N> = [[[0.0; LANES]; N]; N];
    let eye = |i: usize, j: usize| f64::from(i == j);
    let mut phi = [[0.0f64; N]; N];
    for (i, row) in phi.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let full = steps - steps % LANES;
    let (mut a_start, mut a_mid, mut a_end) = (zero, zero, zero);
    let (mut x, mut k2, mut k3, mut k4, mut step) = (zero, zero, zero, zero, zero);
    for s0 in (0..full).step_by(LANES) {
        // A(τ) at each lane's three half-steps.
        for (k, at) in [(0, &mut a_start), (1, &mut a_mid), (2, &mut a_end)] {
            let mut gk = [0.0; LANES];
            for (l, v) in gk.iter_mut().enumerate() {
                *v = g[(2 * (s0 + l) + k) % (2 * steps)];
            }
            for i in 0..N {
                for j in 0..N {
                    for l in 0..LANES {
                        at[i][j][l] = gk[l].mul_add(a1[i * N + j], a0[i * N + j]);
                    }
                }
            }
        }
        // k2 = A_m·(I + h/2·A_s), k3 = A_m·(I + h/2·k2), k4 = A_e·(I + h·k3).
        macro_rules! stage {
            ($c:expr, $a:expr, $prev:expr, $out:expr) => {
                for i in 0..N {
                    for j in 0..N {
                        for l in 0..LANES {
                            x[i][j][l] = ($c).mul_add($prev[i][j][l], eye(i, j));
                        }
                    }
                }
                for i in 0..N {
                    for j in 0..N {
                        let mut acc = [0.0; LANES];
                        for k in 0..N {
                            for l in 0..LANES {
                                acc[l] = $a[i][k][l].mul_add(x[k][j][l], acc[l]);
                            }
                        }
                        $out[i][j] = acc;
                    }
                }
            };
        }
        stage!(0.5 * h, a_mid, a_start, k2);
        stage!(0.5 * h, a_mid, k2, k3);
        stage!(h, a_end, k3, k4);
        for i in 0..N {
            for j in 0..N {
                for l in 0..LANES {
                    let sum =
                        2.0f64.mul_add(k2[i][j][l] + k3[i][j][l], a_start[i][j][l] + k4[i][j][l]);
                    step[i][j][l] = (h / 6.0).mul_add(sum, eye(i, j));
                }
            }
        }
        for l in 0..LANES {
            let mut next = [[0.0f64; N]; N];
            for i in 0..N {
                for j in 0..N {
                    let mut acc = 0.0;
                    for k in 0..N {
                        acc = step[i][k][l].mul_add(phi[k][j], acc);
                    }
                    next[i][j] = acc;
                }
            }
            phi = next;
        }
    }
    let mut out = vec![0.0; N * N];
    if full < steps {
        // The last few steps, one at a time: Φ(T) = (their product)·Φ(τ_full).
        let rest = rk4_steps::<N>(a0, a1, g, h, steps, full);
        for i in 0..N {
            for j in 0..N {
                out[i * N + j] = (0..N).map(|k| rest[i * N + k] * phi[k][j]).sum();
            }
        }
    } else {
        for i in 0..N {
            out[i * N..(i + 1) * N].copy_from_slice(&phi[i]);
        }
    }
    out
}

/// Floquet multipliers from the monodromy matrix (the cross-check of Hill's method).
pub fn monodromy(
    params: &Params,
    omega: f64,
    settings: &HbmSettings,
    coeffs: &[f64],
    steps: usize,
) -> Result<Stability> {
    let phi = monodromy_matrix(params, omega, settings, coeffs, steps)?;
    let mus: Vec<Complex64> = super::eigenvalues(&phi)?;
    Ok(Stability::from_multipliers(omega, &mus, "monodromy"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::System;

    /// The AVX2 + FMA form gives the plain form's Φ(T) to rounding, for the 3-state driveline
    /// and the 2-state oscillators, with a slope pattern like a stick-slip orbit's (g from 0
    /// to 50 and back twice a period) and a step count that leaves a remainder for the
    /// one-at-a-time tail. Each step rounds differently at 1e-16 of ‖M‖ ≈ 1; over ~2800
    /// near-identity steps those differences add to well under 1e-12 of ‖Φ‖ (the bound used).
    #[test]
    fn the_vector_form_gives_the_plain_form_to_rounding() {
        for system in [System::Torsional, System::DenHartog, System::Duffing] {
            let params = Params {
                system,
                ..Params::default()
            };
            let omega = 0.5;
            let (ns, a0, a1) = one_element_matrices(&params, omega, "the test").unwrap();
            let steps = 2816 + 3;
            let g: Vec<f64> = (0..2 * steps)
                .map(|k| {
                    let tau = k as f64 / (2 * steps) as f64;
                    25.0 * (1.0 + (5.0 * (4.0 * std::f64::consts::PI * tau).sin()).tanh())
                })
                .collect();
            let h = std::f64::consts::TAU / omega / steps as f64;
            let (plain, fast) = match ns {
                2 => (
                    rk4_monodromy::<2>(&a0, &a1, &g, h, steps),
                    rk4_monodromy_fastest::<2>(&a0, &a1, &g, h, steps),
                ),
                _ => (
                    rk4_monodromy::<3>(&a0, &a1, &g, h, steps),
                    rk4_monodromy_fastest::<3>(&a0, &a1, &g, h, steps),
                ),
            };
            let scale = plain.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let diff = plain
                .iter()
                .zip(&fast)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(scale.is_finite() && scale > 0.0, "{system:?}: {plain:?}");
            assert!(diff <= 1e-12 * scale, "{system:?}: {diff} of {scale}");
        }
    }
}

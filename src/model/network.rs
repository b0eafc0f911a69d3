//! The harmonic-balance side of a torsional network (`params::network`, whose module doc
//! derives the condensation): the per-harmonic interface operators, the recovery of every
//! inertia's response from the interface solution, and the network's state equations.

use crate::params::network::{
    Network, Node, PROJ_PHI_PHI, PROJ_PHI_PSI, PROJ_PSI_PHI, PROJ_PSI_PSI,
};
use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;

impl Network {
    /// The per-harmonic operators at Ω for nh harmonics, in the layout of
    /// [`super::Operators`] with nf interfaces: `a`, `m`, `p` hold nf×nf complex blocks per
    /// harmonic (entry (n, i, j) at `(n·nf + i)·nf + j`), `q` the interfaces one after another.
    pub fn fill_operators(
        &self,
        omega: f64,
        nh: usize,
        a: &mut [Complex64],
        m: &mut [Complex64],
        p: &mut [Complex64],
        q: &mut [f64],
    ) {
        let red = &*self.reduced;
        let nf = red.nf;
        let dim = 2 * nh + 1;
        let zero = Complex64::new(0.0, 0.0);
        a.iter_mut()
            .chain(m.iter_mut())
            .chain(p.iter_mut())
            .for_each(|z| *z = zero);
        q.iter_mut().for_each(|x| *x = 0.0);
        let cap: Vec<f64> = self.clutches.iter().map(|c| c.capacity).collect();
        let at = |n: usize, i: usize, j: usize| (n * nf + i) * nf + j;
        for i in 0..nf {
            for j in 0..nf {
                a[at(0, i, j)] = Complex64::new(red.a0[(i, j)], 0.0);
                m[at(0, i, j)] = Complex64::new(red.m0[(i, j)] * cap[j], 0.0);
            }
            q[i * dim] = red.q0[i];
        }
        LANE_WORK.with(|cell| {
            let mut ws = cell.borrow_mut();
            // The harmonics in batches of LANES (the last batch padded with its last harmonic).
            for first in (1..=nh).step_by(lanes::LANES) {
                let ns = std::array::from_fn(|l| (first + l).min(nh));
                lanes::condense(self, omega, ns, &mut ws);
                for (l, &n) in ns.iter().enumerate().take(nh + 1 - first) {
                    let w = n as f64 * omega;
                    for i in 0..nf {
                        m[at(n, i, i)] = Complex64::new(cap[i], 0.0);
                    }
                    let iw = Complex64::new(0.0, w);
                    for i in 0..nf {
                        for j in 0..nf {
                            a[at(n, i, j)] = lanes::lane(&ws.zhat[i * nf + j], l) / iw;
                        }
                        let qi = lanes::lane(&ws.q[i], l);
                        q[i * dim + 2 * n - 1] = qi.re;
                        q[i * dim + 2 * n] = qi.im;
                    }
                }
            }
        });
        for n in 0..=nh {
            for i in 0..nf {
                p[at(n, i, i)] = Complex64::new(1.0, 0.0);
            }
        }
    }

    /// ∂/∂Ω of the operators of [`Network::fill_operators`] at Ω, in their layout: `da` the
    /// nf×nf blocks of ∂A_n/∂Ω, `dq` ∂Q/∂Ω (the interfaces one after another). M = diag(T_sf),
    /// P = 1 and the mean block (A0, M0, Q0) do not depend on Ω, so these two are all of it.
    ///
    /// With w = nΩ, A_n = Ẑ(w)/(iw) gives ∂A_n/∂Ω = n·(Ẑ'(w) − Ẑ(w)/w)/(iw) and
    /// ∂Q_n/∂Ω = n·Q'(w), where ' is d/dw of [`Network::condensed_d_w`]. The arclength
    /// continuation's bordered Newton system takes ∂R/∂Ω = ∂A/∂Ω·a − ∂Q/∂Ω from them.
    pub fn fill_operators_d_omega(
        &self,
        omega: f64,
        nh: usize,
        da: &mut [Complex64],
        dq: &mut [f64],
    ) {
        let nf = self.reduced.nf;
        let dim = 2 * nh + 1;
        da.iter_mut().for_each(|z| *z = Complex64::new(0.0, 0.0));
        dq.iter_mut().for_each(|x| *x = 0.0);
        for n in 1..=nh {
            let w = n as f64 * omega;
            let (zhat, dzhat, dq_w) = self.condensed_d_w(w, &self.torque_harmonic(n));
            let scale = n as f64 / Complex64::new(0.0, w);
            for i in 0..nf {
                for j in 0..nf {
                    da[(n * nf + i) * nf + j] = scale * (dzhat[(i, j)] - zhat[(i, j)] / w);
                }
                dq[i * dim + 2 * n - 1] = n as f64 * dq_w[i].re;
                dq[i * dim + 2 * n] = n as f64 * dq_w[i].im;
            }
        }
    }

    /// Ẑ(w) and the derivatives dẐ/dw and dQ/dw of the condensation (module doc of
    /// `params::network`) for an excitation vector `t` (N entries), by a dense LU of ΦᵀZΦ.
    ///
    /// Z(w) = K − w²M + iwC is symmetric (so is each of K, C, M), hence ΨᵀZΦ = (ΦᵀZΨ)ᵀ and,
    /// with X = (ΦᵀZΦ)⁻¹ΦᵀZΨ and y = (ΦᵀZΦ)⁻¹ΦᵀT, the condensation is Ẑ = UᵀZU and
    /// Q = UᵀT with U = Ψ − ΦX. Differentiating, the terms in dX cancel in Ẑ' (ΦᵀZU = 0) and
    /// dXᵀ·ΦᵀT = UᵀZ'Φy in Q': with Z' = dZ/dw = −2wM + iC,
    ///
    /// ```text
    ///     dẐ/dw = UᵀZ'U,      dQ/dw = −UᵀZ'Φy
    /// ```
    ///
    /// one factorisation of ΦᵀZΦ per harmonic, as for Ẑ itself. Where ΦᵀZΦ is singular (an
    /// undamped resonance of the stuck network) every entry is NaN.
    #[allow(clippy::type_complexity)]
    pub fn condensed_d_w(
        &self,
        w: f64,
        t: &[Complex64],
    ) -> (DMatrix<Complex64>, DMatrix<Complex64>, DVector<Complex64>) {
        let red = &*self.reduced;
        let nf = red.nf;
        let z_pp = self.projected(w, PROJ_PSI_PSI);
        let dz_pp = self.projected_d_w(w, PROJ_PSI_PSI);
        let m = red.phi.ncols();
        if m == 0 {
            // Every inertia is an interface's end: Ẑ = ΨᵀZΨ and Q = ΨᵀT, which is constant.
            return (z_pp, dz_pp, DVector::zeros(nf));
        }
        let to_c = |x: &DMatrix<f64>| x.map(|v| Complex64::new(v, 0.0));
        let t = DVector::from_column_slice(t);
        let t_phi = to_c(&red.phi).transpose() * &t;
        let z_fp = self.projected(w, PROJ_PHI_PSI);
        let z_pf = self.projected(w, PROJ_PSI_PHI);
        let dz_ff = self.projected_d_w(w, PROJ_PHI_PHI);
        let dz_fp = self.projected_d_w(w, PROJ_PHI_PSI);
        let dz_pf = self.projected_d_w(w, PROJ_PSI_PHI);
        let mut rhs = DMatrix::zeros(m, nf + 1);
        rhs.view_mut((0, 0), (m, nf)).copy_from(&z_fp);
        rhs.set_column(nf, &t_phi);
        let Some(sol) = self.projected(w, PROJ_PHI_PHI).lu().solve(&rhs) else {
            let nan = Complex64::new(f64::NAN, f64::NAN);
            return (
                DMatrix::from_element(nf, nf, nan),
                DMatrix::from_element(nf, nf, nan),
                DVector::from_element(nf, nan),
            );
        };
        let x = sol.columns(0, nf).into_owned();
        let y = sol.column(nf).into_owned();
        let zhat = &z_pp - &z_pf * &x;
        // UᵀZ'U = Z'ψψ − Z'ψφX − XᵀZ'φψ + XᵀZ'φφX.
        let dz_ff_x = &dz_ff * &x;
        let dzhat = &dz_pp - &dz_pf * &x - x.transpose() * &dz_fp + x.transpose() * &dz_ff_x;
        // −UᵀZ'Φy = −Z'ψφy + XᵀZ'φφy.
        let dq = x.transpose() * (&dz_ff * &y) - &dz_pf * &y;
        (zhat, dzhat, dq)
    }

    /// dZ/dw = −2wM + iC projected: the block pᵀZ'q (see [`Network::condensed_d_w`]).
    fn projected_d_w(&self, w: f64, which: usize) -> DMatrix<Complex64> {
        let [k, c, mm] = &self.reduced.proj[which];
        DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| {
            Complex64::new(-2.0 * w * mm[(i, j)], c[(i, j)])
        })
    }

    /// The clutch torques with every clutch stuck (δ = 0, so F_n = Q_n of the condensation,
    /// and M0·F0 = Q0 at the mean, least squares where a stuck clutch shares its mean torque
    /// with a parallel spring and the split is statically indeterminate), as max over the
    /// clutches of max_t |F_j(t)|/T_sf,j: pure stick where it is ≤ 1 (eq. 37 for a network).
    pub fn stuck_torque_ratio(&self, omega: f64) -> f64 {
        let red = &*self.reduced;
        let nf = red.nf;
        if nf == 0 {
            return 0.0;
        }
        let nh = self.max_order();
        let f0 = red
            .m0
            .clone()
            .svd(true, true)
            .solve(&red.q0, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(nf));
        // The banded solve of the operators (sweeps ask this at every start and boundary).
        let harmonics: Vec<(f64, DVector<Complex64>)> = CONDENSE.with(|cell| {
            let mut ws = cell.borrow_mut();
            (1..=nh)
                .map(|n| {
                    let w = n as f64 * omega;
                    self.condense_q_into(w, n, &mut ws);
                    (w, DVector::from_column_slice(&ws.q))
                })
                .collect()
        });
        let excited: Vec<usize> = (0..nh)
            .filter(|&n| harmonics[n].1.iter().any(|q| q.norm() > 0.0))
            .collect();
        let mut worst = 0.0f64;
        if excited.len() <= 1 {
            // One harmonic: max_t |F0 + |Q|·sin(·)| = |F0| + |Q| exactly.
            for j in 0..nf {
                let amp = excited.first().map_or(0.0, |&n| harmonics[n].1[j].norm());
                worst = worst.max((f0[j].abs() + amp) / self.clutches[j].capacity);
            }
            return worst;
        }
        // Several orders: the maximum of the sampled waveform (512 samples per harmonic, so the
        // sampled peak is within (π/512)²/2 ≈ 2e-5 of the true one).
        let samples = 512 * nh;
        for j in 0..nf {
            let cap = self.clutches[j].capacity;
            for k in 0..samples {
                let th = std::f64::consts::TAU * k as f64 / samples as f64;
                let mut v = f0[j];
                for (n, (_, q)) in harmonics.iter().enumerate() {
                    let (s, c) = ((n + 1) as f64 * th).sin_cos();
                    v += q[j].re * s + q[j].im * c;
                }
                worst = worst.max(v.abs() / cap);
            }
        }
        worst
    }

    /// Ẑ(w) and Q(w) of harmonic n (w = nΩ) into `ws`, allocation-free: ΦᵀZΦ is factorised
    /// within its band (partial pivoting widens the upper band to lower + upper), so a chain
    /// costs O(N) per harmonic; [`Network::condensed`] is the dense reference.
    #[cfg(test)]
    fn condense_into(&self, w: f64, n: usize, ws: &mut CondenseWork) {
        self.condense_at(Complex64::new(0.0, w), n, false, ws)
    }

    /// Q(w) of harmonic n alone into `ws.q` ([`Network::condense_into`] without Ẑ: one
    /// right-hand side instead of nf + 1; `ws.zhat` then holds ΨᵀZΨ only).
    fn condense_q_into(&self, w: f64, n: usize, ws: &mut CondenseWork) {
        self.condense_at(Complex64::new(0.0, w), n, true, ws)
    }

    /// Ẑ(s) of the interfaces at a complex frequency s (nf×nf, row-major): the interface
    /// impedance of the stuck network, Z(s) = K + s·C + s²·M; at s = iw it is the Ẑ of the
    /// operators. Floquet analysis evaluates it at s = λ + inΩ.
    pub fn impedance(&self, s: Complex64) -> Vec<Complex64> {
        CONDENSE.with(|cell| {
            let mut ws = cell.borrow_mut();
            // n = 0: no excitation column is needed, Ẑ alone.
            self.condense_at(s, 0, false, &mut ws);
            ws.zhat.clone()
        })
    }

    /// [`Network::condense_into`] at a complex s; `n` ≥ 1 selects the excitation of harmonic
    /// n for Q (none for n = 0); `q_only` skips Ẑ ([`Network::condense_q_into`]).
    fn condense_at(&self, s: Complex64, n: usize, q_only: bool, ws: &mut CondenseWork) {
        let red = &*self.reduced;
        let pk = &red.packed;
        let nf = red.nf;
        let m = red.phi.ncols();
        let (re, im) = (s.re, s.im);
        let (s2re, s2im) = (re * re - im * im, 2.0 * re * im);
        // K + s·C + s²·M of one packed entry (K − w²M + iwC at s = iw, bit for bit).
        let z = |blk: &[Vec<f64>; 3], e: usize| {
            let (k, c, mm) = (blk[0][e], blk[1][e], blk[2][e]);
            Complex64::new(k + re * c + s2re * mm, im * c + s2im * mm)
        };
        let excite = |t: &Vec<Vec<(f64, f64)>>, i: usize| {
            n.checked_sub(1)
                .and_then(|k| t.get(k))
                .map_or(Complex64::new(0.0, 0.0), |v| Complex64::new(v[i].0, v[i].1))
        };
        ws.zhat.clear();
        ws.q.clear();
        for i in 0..nf {
            for j in 0..nf {
                ws.zhat.push(z(&pk.pp, i * nf + j));
            }
            ws.q.push(excite(&red.t_psi, i));
        }
        if m == 0 {
            return;
        }
        let (lo, hi) = red.band;
        // Every row update spans the pivot row's columns k ..= k + lo + hi (partial pivoting
        // widens the upper band to lo + hi). Near the bottom some of these columns lie past m:
        // the band storage holds exact zeros there and `x` gets as many zero rows below, so
        // the span can stay fixed (the extra terms are 0·0) and the kernel is specialised on
        // it: short fixed-length loops unroll, where the clipped lengths of a general loop
        // cost several times the arithmetic (workload (i): 17k instructions per harmonic).
        let len = lo + hi + 1;
        let width = pk.width;
        // K + s·C + s²·M of every entry of a packed block, in order (the closure `z` above,
        // over whole slices so that no entry pays an index check).
        fn zs(
            blk: &[Vec<f64>; 3],
            len: usize,
            (re, im, s2re, s2im): (f64, f64, f64, f64),
        ) -> impl Iterator<Item = Complex64> + '_ {
            blk[0][..len]
                .iter()
                .zip(&blk[1][..len])
                .zip(&blk[2][..len])
                .map(move |((&k, &c), &mm)| {
                    Complex64::new(k + re * c + s2re * mm, im * c + s2im * mm)
                })
        }
        let sv = (re, im, s2re, s2im);
        // A harmonic that no torque drives has Q = 0 and no excitation column to solve for.
        let excited = n.checked_sub(1).is_some_and(|k| {
            red.t_phi
                .get(k)
                .is_some_and(|t| t.iter().any(|&(a, b)| a != 0.0 || b != 0.0))
        });
        // Q alone needs only the excitation column (and none where no torque drives n).
        let fp_cols = if q_only { 0 } else { nf };
        if q_only && !excited {
            return;
        }
        let cols = fp_cols + usize::from(excited);
        ws.a.clear();
        ws.a.extend(zs(&pk.ff, m * width, sv));
        // The right-hand sides column by column, each with len − 1 zeros below its m rows.
        let ld = m + len - 1;
        ws.x.clear();
        ws.x.resize(cols * ld, Complex64::new(0.0, 0.0));
        if !q_only {
            for (e, v) in zs(&pk.fp, m * nf, sv).enumerate() {
                ws.x[(e % nf) * ld + e / nf] = v;
            }
        }
        if excited {
            for i in 0..m {
                ws.x[fp_cols * ld + i] = excite(&red.t_phi, i);
            }
        }
        let shape = BandShape { m, lo, width };
        let CondenseWork { a, x, inv, piv, .. } = &mut *ws;
        let a = &mut a[..m * width];
        macro_rules! solve {
            ($len:literal) => {{
                if band_factor(a, inv, piv, shape, $len) {
                    for column in x.chunks_exact_mut(ld) {
                        band_solve(a, inv, piv, shape, $len, column);
                    }
                } else {
                    x.iter_mut()
                        .for_each(|v| *v = Complex64::new(f64::NAN, f64::NAN));
                }
            }};
        }
        // The span fixed at compile time where it is small (its loops unroll).
        match len {
            1 => solve!(1),
            2 => solve!(2),
            3 => solve!(3),
            4 => solve!(4),
            5 => solve!(5),
            6 => solve!(6),
            7 => solve!(7),
            8 => solve!(8),
            9 => solve!(9),
            _ => {
                if band_factor(a, inv, piv, shape, len) {
                    for column in x.chunks_exact_mut(ld) {
                        band_solve(a, inv, piv, shape, len, column);
                    }
                } else {
                    x.iter_mut()
                        .for_each(|v| *v = Complex64::new(f64::NAN, f64::NAN));
                }
            }
        }
        // Ẑ −= ΨᵀZΦ·X[:, :nf], Q −= ΨᵀZΦ·X[:, nf]: ΨᵀZΦ is nonzero only next to the clutches,
        // at the entries listed once per network.
        for &e in &pk.pf_nonzero {
            let (i, r) = (e / m, e % m);
            let zpf = z(&pk.pf, e);
            for j in 0..fp_cols {
                ws.zhat[i * nf + j] -= zpf * ws.x[j * ld + r];
            }
            if excited {
                ws.q[i] -= zpf * ws.x[fp_cols * ld + r];
            }
        }
    }

    /// Z(w) = K − w²M + iwC projected: returns the four blocks pᵀZq.
    fn projected(&self, w: f64, which: usize) -> DMatrix<Complex64> {
        let [k, c, mm] = &self.reduced.proj[which];
        DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| {
            Complex64::new(k[(i, j)] - w * w * mm[(i, j)], w * c[(i, j)])
        })
    }

    /// Ẑ(w) and Q(w) of the module doc for an excitation vector `t` (N entries), by a dense
    /// LU: the reference of the banded per-harmonic solve the operators use.
    pub fn condensed(&self, w: f64, t: &[Complex64]) -> (DMatrix<Complex64>, DVector<Complex64>) {
        let red = &*self.reduced;
        let t = DVector::from_column_slice(t);
        let to_c = |m: &DMatrix<f64>| m.map(|x| Complex64::new(x, 0.0));
        let (phi, psi) = (to_c(&red.phi), to_c(&red.psi));
        let zpp = self.projected(w, PROJ_PSI_PSI);
        let tpsi = psi.transpose() * &t;
        if red.phi.ncols() == 0 {
            return (zpp, tpsi);
        }
        let zff = self.projected(w, PROJ_PHI_PHI);
        let zfp = self.projected(w, PROJ_PHI_PSI);
        let zpf = self.projected(w, PROJ_PSI_PHI);
        let tphi = phi.transpose() * &t;
        let nf = red.nf;
        let mut rhs = DMatrix::zeros(zff.nrows(), nf + 1);
        rhs.view_mut((0, 0), (zff.nrows(), nf)).copy_from(&zfp);
        rhs.set_column(nf, &tphi);
        let lu = zff.lu();
        let x = lu
            .solve(&rhs)
            .unwrap_or_else(|| rhs.map(|_| Complex64::new(f64::NAN, 0.0)));
        let zhat = zpp - &zpf * x.columns(0, nf);
        let q = tpsi - &zpf * x.column(nf);
        (zhat, q)
    }

    /// The response of every inertia from a converged solution: `slip` the nf slip
    /// coefficient vectors (2nh + 1 each, interface after interface), `torque` the clutch
    /// torques' coefficients (T_sf·Δ⁺f, the same layout).
    pub fn response(&self, omega: f64, nh: usize, slip: &[f64], torque: &[f64]) -> NetworkResponse {
        let red = &*self.reduced;
        let (n, nf) = (red.n, red.nf);
        let dim = 2 * nh + 1;
        let mut angles = vec![vec![0.0; dim]; n];
        // Mean: w from S'·w = [T0w' − G'ᵀF0; u0], v0 = N0'·w, then K·θ0 = T0 − B·F0 − C·v0.
        let f0 = DVector::from_fn(nf, |j, _| torque[j * dim]);
        let u0 = DVector::from_fn(nf, |j, _| slip[j * dim]);
        let rr = red.n0.ncols();
        let mut rhs = DVector::zeros(rr + nf);
        if rr > 0 {
            let top = &red.t0w - red.g_red.transpose() * &f0;
            rhs.rows_mut(0, rr).copy_from(&top);
        }
        rhs.rows_mut(rr, nf).copy_from(&u0);
        let wv = &red.s_pinv * rhs;
        let v0 = &red.n0 * wv;
        let theta0 = &red.k_pinv * (&red.t0 - &red.b * &f0 - &red.c * &v0);
        for i in 0..n {
            angles[i][0] = theta0[i];
        }
        let to_c = |m: &DMatrix<f64>| m.map(|x| Complex64::new(x, 0.0));
        let (phi, psi) = (to_c(&red.phi), to_c(&red.psi));
        for h in 1..=nh {
            let w = h as f64 * omega;
            let iw = Complex64::new(0.0, w);
            let delta = DVector::from_fn(nf, |j, _| {
                Complex64::new(slip[j * dim + 2 * h - 1], slip[j * dim + 2 * h]) / iw
            });
            let t = DVector::from_vec(self.torque_harmonic(h));
            let mut theta = &psi * &delta;
            if red.phi.ncols() > 0 {
                let zff = self.projected(w, PROJ_PHI_PHI);
                let zfp = self.projected(w, PROJ_PHI_PSI);
                let rhs = phi.transpose() * &t - zfp * &delta;
                if let Some(x) = zff.lu().solve(&rhs) {
                    theta += &phi * x;
                } else {
                    theta.fill(Complex64::new(f64::NAN, f64::NAN));
                }
            }
            for i in 0..n {
                angles[i][2 * h - 1] = theta[i].re;
                angles[i][2 * h] = theta[i].im;
            }
        }
        NetworkResponse {
            angles,
            mean_speeds: v0.iter().copied().collect(),
        }
    }

    /// How the two ends of an element move apart at the mean: `Determined` where their mean
    /// twist is fixed by the dynamics, `Offset` where both turn at one speed but in different
    /// floating parts (the mean twist is arbitrary), `Drifting` where their mean speeds differ.
    pub fn twist_kind(&self, ends: &[Node; 2], mean_speeds: &[f64]) -> TwistKind {
        let red = &*self.reduced;
        let speed = |nd: Node| nd.index().map_or(0.0, |i| mean_speeds[i]);
        let comp = |nd: Node| nd.index().map_or(usize::MAX, |i| red.component[i]);
        let scale = mean_speeds.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        if (speed(ends[0]) - speed(ends[1])).abs() > 1e-9 * scale.max(1.0) {
            TwistKind::Drifting
        } else if comp(ends[0]) == comp(ends[1]) {
            TwistKind::Determined
        } else {
            TwistKind::Offset
        }
    }

    /// Whether inertia i's stiffness component is tied to ground by springs.
    pub fn is_grounded(&self, i: usize) -> bool {
        self.reduced.grounded[i]
    }

    /// The floating stiffness component of inertia i (the inertias that springs with k > 0
    /// join, numbered from 0 in file order of their first member), or `None` where springs tie
    /// it to ground. In a periodic steady state every inertia of one component turns at the
    /// same mean speed, and a grounded one at none.
    pub fn stiffness_component(&self, i: usize) -> Option<usize> {
        let c = self.reduced.component[i];
        (c != usize::MAX).then_some(c)
    }

    /// The state equations z' = F(t, z) of the whole network with smooth laws, z = [θ, θ']
    /// (2N states): M·θ'' = T(t) − C·θ' − K·θ − B·F(Bᵀθ').
    pub fn rates(&self, omega: f64, t: f64, z: &[f64], dz: &mut [f64]) {
        let red = &*self.reduced;
        let n = red.n;
        let (theta, speed) = z.split_at(n);
        let mut torque = vec![0.0; n];
        self.torque_at(omega, t, &mut torque);
        for (j, cl) in self.clutches.iter().enumerate() {
            let slip = self.slip_of(j, speed);
            let f = cl.capacity * crate::model::Law::of_clutch(&cl.law).force(slip);
            for i in 0..n {
                torque[i] -= red.b[(i, j)] * f;
            }
        }
        for i in 0..n {
            let mut acc = torque[i];
            for jj in 0..n {
                acc -= red.k[(i, jj)] * theta[jj] + red.c[(i, jj)] * speed[jj];
            }
            dz[i] = speed[i];
            dz[n + i] = acc / self.inertias[i];
        }
    }
}

/// Reused buffers of [`Network::condense_into`], one per thread.
#[derive(Default)]
struct CondenseWork {
    a: Vec<Complex64>,
    /// The reciprocal pivots of the band elimination.
    inv: Vec<Complex64>,
    /// Its row interchanges.
    piv: Vec<usize>,
    x: Vec<Complex64>,
    zhat: Vec<Complex64>,
    q: Vec<Complex64>,
}

thread_local! {
    static CONDENSE: std::cell::RefCell<CondenseWork> = std::cell::RefCell::new(CondenseWork::default());
    static LANE_WORK: std::cell::RefCell<lanes::LaneWork> = std::cell::RefCell::new(lanes::LaneWork::default());
}

/// The sizes of a band matrix for [`band_factor`]: m rows of band storage `width` wide, row i
/// holding columns i − lo ..= i − lo + width − 1 (column j at offset j + lo − i).
#[derive(Clone, Copy)]
struct BandShape {
    m: usize,
    lo: usize,
    width: usize,
}

/// Factors the band matrix `a` in place by Gaussian elimination with partial pivoting inside
/// the band (LAPACK's gbtrf layout): row k of U at offsets lo ..= lo + len − 1 of row k, with
/// len = lo + hi + 1 (pivoting widens the upper band to lo + hi); the multiplier of row r > k
/// at step k in row r's column k, at the step's row order; `piv[k]` the row swapped with k and
/// `inv[k]` the reciprocal pivot. `a` holds exact zeros at columns ≥ m, so every span can
/// have the fixed length len. False where a pivot is zero (singular).
#[inline(always)]
fn band_factor(
    a: &mut [Complex64],
    inv: &mut Vec<Complex64>,
    piv: &mut Vec<usize>,
    shape: BandShape,
    len: usize,
) -> bool {
    let BandShape { m, lo, width } = shape;
    let one = Complex64::new(1.0, 0.0);
    inv.clear();
    piv.clear();
    for k in 0..m {
        let last = (k + lo).min(m - 1);
        let mut p = k;
        let mut best = a[k * width + lo].norm_sqr();
        for r in k + 1..=last {
            let v = a[r * width + k + lo - r].norm_sqr();
            if v > best {
                best = v;
                p = r;
            }
        }
        if best == 0.0 {
            return false;
        }
        if p != k {
            let (top, bottom) = a.split_at_mut(p * width);
            let off_p = k + lo - p;
            top[k * width + lo..][..len].swap_with_slice(&mut bottom[off_p..][..len]);
        }
        piv.push(p);
        let (a_top, a_rest) = a.split_at_mut((k + 1) * width);
        let row_k = &a_top[k * width + lo..][..len];
        let inv_k = one / row_k[0];
        inv.push(inv_k);
        for r in k + 1..=last {
            let off = k + lo - r;
            let row_r = &mut a_rest[(r - k - 1) * width + off..][..len];
            let f = row_r[0] * inv_k;
            row_r[0] = f;
            if f.norm_sqr() == 0.0 {
                continue;
            }
            for (t, &v) in row_r[1..].iter_mut().zip(&row_k[1..]) {
                *t -= f * v;
            }
        }
    }
    true
}

/// Solves with the factors of [`band_factor`] for one right-hand side `x` in place (m
/// entries, then len − 1 zeros that the fixed-length back substitution reads). The same
/// operations, in the same order, as eliminating `x` alongside the matrix.
#[inline(always)]
fn band_solve(
    a: &[Complex64],
    inv: &[Complex64],
    piv: &[usize],
    shape: BandShape,
    len: usize,
    x: &mut [Complex64],
) {
    let BandShape { m, lo, width } = shape;
    for (k, &p) in piv.iter().enumerate() {
        if p != k {
            x.swap(k, p);
        }
        let x_k = x[k];
        let last = (k + lo).min(m - 1);
        for r in k + 1..=last {
            let f = a[r * width + k + lo - r];
            if f.norm_sqr() == 0.0 {
                continue;
            }
            x[r] -= f * x_k;
        }
    }
    for (k, &inv_k) in inv.iter().enumerate().rev() {
        let row_k = &a[k * width + lo..][..len];
        let below = &x[k + 1..][..len - 1];
        let mut v = x[k];
        for (&u, &y) in row_k[1..].iter().zip(below) {
            v -= u * y;
        }
        x[k] = v * inv_k;
    }
}

/// See [`Network::twist_kind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwistKind {
    /// The mean twist is fixed by the dynamics.
    Determined,
    /// Both ends turn at one mean speed, in different floating parts: the mean twist is
    /// arbitrary (only its oscillation is defined).
    Offset,
    /// The ends' mean speeds differ: the twist grows without bound.
    Drifting,
}

/// Every inertia's angle from a harmonic-balance solution.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkResponse {
    /// θ_i's Fourier coefficients (2nh + 1 each; the mean entry is θ0 without the drift).
    pub angles: Vec<Vec<f64>>,
    /// The mean speed v0 of each inertia (0 where it is tied to ground).
    pub mean_speeds: Vec<f64>,
}

/// The per-harmonic condensation of [`Network::fill_operators`] for [`LANES`] harmonics at
/// once: every complex number of the band elimination becomes [`LANES`] of them, one per
/// harmonic, in the lanes of one vector register (with AVX2) or of two SSE2 ones. The
/// harmonics share the band's structure, only the values and the pivots differ, so each
/// operation of the scalar code ([`Network::condense_at`]) runs once for all of them; a
/// lane's pivot choice is its own, made with lane masks (a row interchange swaps only the
/// lanes that chose it). Per lane, these are the scalar code's operations in the same order
/// (no fused multiply-add), so the results equal its own bit for bit but for the sign of
/// zeros; the scalar code stays for the Floquet impedance at complex s and the stuck torques.
mod lanes {
    use super::Network;
    use rustfft::num_complex::Complex64;

    /// Harmonics per batch.
    pub(super) const LANES: usize = 4;
    type Lane = [f64; LANES];

    /// [`LANES`] complex numbers, real and imaginary parts apart.
    #[derive(Clone, Copy, Default)]
    pub(super) struct C4 {
        pub(super) re: Lane,
        pub(super) im: Lane,
    }

    /// Lane by lane a − b·c as num-complex computes b·c and the difference.
    #[inline(always)]
    fn mul_sub(a: C4, b: C4, c: C4) -> C4 {
        let mut out = a;
        for l in 0..LANES {
            let re = b.re[l] * c.re[l] - b.im[l] * c.im[l];
            let im = b.re[l] * c.im[l] + b.im[l] * c.re[l];
            out.re[l] = a.re[l] - re;
            out.im[l] = a.im[l] - im;
        }
        out
    }

    /// Lane by lane b·c (num-complex's product).
    #[inline(always)]
    fn mul(b: C4, c: C4) -> C4 {
        let mut out = C4::default();
        for l in 0..LANES {
            out.re[l] = b.re[l] * c.re[l] - b.im[l] * c.im[l];
            out.im[l] = b.re[l] * c.im[l] + b.im[l] * c.re[l];
        }
        out
    }

    /// Lane by lane 1/b, as num-complex divides 1 + 0i by b.
    #[inline(always)]
    fn recip(b: C4) -> C4 {
        let mut out = C4::default();
        for l in 0..LANES {
            let n = b.re[l] * b.re[l] + b.im[l] * b.im[l];
            out.re[l] = (1.0 * b.re[l] + 0.0 * b.im[l]) / n;
            out.im[l] = (0.0 * b.re[l] - 1.0 * b.im[l]) / n;
        }
        out
    }

    #[inline(always)]
    fn norm_sqr(b: C4) -> Lane {
        let mut out = [0.0; LANES];
        for l in 0..LANES {
            out[l] = b.re[l] * b.re[l] + b.im[l] * b.im[l];
        }
        out
    }

    /// Swaps the lanes of `a` and `b` where `mask` is set.
    #[inline(always)]
    fn swap_where(a: &mut C4, b: &mut C4, mask: [bool; LANES]) {
        for l in 0..LANES {
            let (ar, ai, br, bi) = (a.re[l], a.im[l], b.re[l], b.im[l]);
            a.re[l] = if mask[l] { br } else { ar };
            a.im[l] = if mask[l] { bi } else { ai };
            b.re[l] = if mask[l] { ar } else { br };
            b.im[l] = if mask[l] { ai } else { bi };
        }
    }

    /// Reused buffers of [`condense`], one per thread.
    #[derive(Default)]
    pub(super) struct LaneWork {
        a: Vec<C4>,
        x: Vec<C4>,
        inv: Vec<C4>,
        /// Ẑ of every lane, nf×nf row-major.
        pub(super) zhat: Vec<C4>,
        /// Q of every lane.
        pub(super) q: Vec<C4>,
    }

    /// Ẑ(w) and Q(w) of the harmonics `ns` (w = n·Ω, lane by lane) into `ws.zhat`, `ws.q`,
    /// as [`Network::condense_at`] at s = iw for each; a lane whose stuck network is singular
    /// at its w gets NaN.
    pub(super) fn condense(net: &Network, omega: f64, ns: [usize; LANES], ws: &mut LaneWork) {
        #[cfg(target_arch = "x86_64")]
        {
            if crate::linalg::avx2_fma() {
                // SAFETY: AVX2 and FMA are present (checked just above); the body is safe code.
                unsafe { condense_avx2(net, omega, ns, ws) };
                return;
            }
        }
        condense_body(net, omega, ns, ws)
    }

    /// [`condense_body`] compiled for AVX2 (its lane loops become single vector operations).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn condense_avx2(net: &Network, omega: f64, ns: [usize; LANES], ws: &mut LaneWork) {
        condense_body(net, omega, ns, ws)
    }

    #[inline(always)]
    fn condense_body(net: &Network, omega: f64, ns: [usize; LANES], ws: &mut LaneWork) {
        let red = &*net.reduced;
        let pk = &red.packed;
        let nf = red.nf;
        let m = red.phi.ncols();
        // s = iw per lane, and s² (the scalar code's arithmetic at re = 0).
        let mut re = [0.0; LANES];
        let mut im = [0.0; LANES];
        let mut s2re = [0.0; LANES];
        let mut s2im = [0.0; LANES];
        for l in 0..LANES {
            re[l] = 0.0;
            im[l] = ns[l] as f64 * omega;
            s2re[l] = re[l] * re[l] - im[l] * im[l];
            s2im[l] = 2.0 * re[l] * im[l];
        }
        let z = |blk: &[Vec<f64>; 3], e: usize| {
            let (k, c, mm) = (blk[0][e], blk[1][e], blk[2][e]);
            let mut out = C4::default();
            for l in 0..LANES {
                out.re[l] = k + re[l] * c + s2re[l] * mm;
                out.im[l] = im[l] * c + s2im[l] * mm;
            }
            out
        };
        let excite = |t: &Vec<Vec<(f64, f64)>>, i: usize| {
            let mut out = C4::default();
            for l in 0..LANES {
                if let Some(v) = ns[l].checked_sub(1).and_then(|k| t.get(k)) {
                    out.re[l] = v[i].0;
                    out.im[l] = v[i].1;
                }
            }
            out
        };
        ws.zhat.clear();
        ws.q.clear();
        for i in 0..nf {
            for j in 0..nf {
                ws.zhat.push(z(&pk.pp, i * nf + j));
            }
            ws.q.push(excite(&red.t_psi, i));
        }
        if m == 0 {
            return;
        }
        let (lo, hi) = red.band;
        // The fixed span of every row operation (see `condense_at`).
        let len = lo + hi + 1;
        let width = pk.width;
        let excited = ns.iter().any(|&n| {
            n.checked_sub(1).is_some_and(|k| {
                red.t_phi
                    .get(k)
                    .is_some_and(|t| t.iter().any(|&(a, b)| a != 0.0 || b != 0.0))
            })
        });
        let cols = if excited { nf + 1 } else { nf };
        ws.a.clear();
        ws.a.extend((0..m * width).map(|e| z(&pk.ff, e)));
        ws.x.clear();
        ws.x.resize((m + len - 1) * cols, C4::default());
        for i in 0..m {
            for j in 0..nf {
                ws.x[i * cols + j] = z(&pk.fp, i * nf + j);
            }
            if excited {
                ws.x[i * cols + nf] = excite(&red.t_phi, i);
            }
        }
        let LaneWork { a, x, inv, .. } = &mut *ws;
        let (a, x) = (&mut a[..m * width], &mut x[..]);
        inv.clear();
        let mut singular = [false; LANES];
        for k in 0..m {
            let last = (k + lo).min(m - 1);
            let mut best = norm_sqr(a[k * width + lo]);
            let mut p = [k; LANES];
            for r in k + 1..=last {
                let v = norm_sqr(a[r * width + k + lo - r]);
                for l in 0..LANES {
                    if v[l] > best[l] {
                        best[l] = v[l];
                        p[l] = r;
                    }
                }
            }
            for l in 0..LANES {
                singular[l] |= best[l] == 0.0;
            }
            for r in k + 1..=last {
                let mask = std::array::from_fn(|l| p[l] == r);
                if !mask.iter().any(|&b| b) {
                    continue;
                }
                let (top, bottom) = a.split_at_mut(r * width);
                let off_r = k + lo - r;
                for (u, v) in top[k * width + lo..][..len]
                    .iter_mut()
                    .zip(&mut bottom[off_r..][..len])
                {
                    swap_where(u, v, mask);
                }
                let (top, bottom) = x.split_at_mut(r * cols);
                for (u, v) in top[k * cols..][..cols].iter_mut().zip(&mut bottom[..cols]) {
                    swap_where(u, v, mask);
                }
            }
            let (a_top, a_rest) = a.split_at_mut((k + 1) * width);
            let row_k = &a_top[k * width + lo..][..len];
            let inv_k = recip(row_k[0]);
            inv.push(inv_k);
            let (x_top, x_rest) = x.split_at_mut((k + 1) * cols);
            let x_k = &x_top[k * cols..][..cols];
            for r in k + 1..=last {
                let off = k + lo - r;
                let row_r = &mut a_rest[(r - k - 1) * width + off..][..len];
                let f = mul(row_r[0], inv_k);
                // A zero multiplier in every lane leaves the row as it is (the scalar code
                // skips it); in some lanes only, those lanes subtract exact zeros.
                if norm_sqr(f).iter().all(|&v| v == 0.0) {
                    continue;
                }
                for (t, &v) in row_r[1..].iter_mut().zip(&row_k[1..]) {
                    *t = mul_sub(*t, f, v);
                }
                let x_r = &mut x_rest[(r - k - 1) * cols..][..cols];
                for (t, &v) in x_r.iter_mut().zip(x_k) {
                    *t = mul_sub(*t, f, v);
                }
            }
        }
        for (k, &inv_k) in inv.iter().enumerate().rev() {
            let row_k = &a[k * width + lo..][..len];
            let (x_top, x_rest) = x.split_at_mut((k + 1) * cols);
            let x_k = &mut x_top[k * cols..][..cols];
            for (j, xj) in x_k.iter_mut().enumerate() {
                let mut v = *xj;
                for (c, &u) in row_k[1..].iter().enumerate() {
                    v = mul_sub(v, u, x_rest[c * cols + j]);
                }
                *xj = mul(v, inv_k);
            }
        }
        for &e in &pk.pf_nonzero {
            let (i, r) = (e / m, e % m);
            let zpf = z(&pk.pf, e);
            for j in 0..nf {
                ws.zhat[i * nf + j] = mul_sub(ws.zhat[i * nf + j], zpf, ws.x[r * cols + j]);
            }
            if excited {
                ws.q[i] = mul_sub(ws.q[i], zpf, ws.x[r * cols + nf]);
            }
        }
        for l in (0..LANES).filter(|&l| singular[l]) {
            for v in ws.zhat.iter_mut().chain(ws.q.iter_mut()) {
                v.re[l] = f64::NAN;
                v.im[l] = f64::NAN;
            }
        }
    }

    /// Lane `l` of `v` as one complex number.
    pub(super) fn lane(v: &C4, l: usize) -> Complex64 {
        Complex64::new(v.re[l], v.im[l])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::network::NetworkSpec;

    fn chain(n: usize) -> Network {
        let mut text = String::from("inertia = [{ name = \"m0\", inertia = 4.0 }");
        for k in 1..n {
            text.push_str(&format!(
                ", {{ name = \"m{k}\", inertia = {} }}",
                0.3 + 0.05 * k as f64
            ));
        }
        text.push_str("]\nspring = [");
        let mut springs: Vec<String> = (1..n - 1)
            .map(|k| format!("{{ name = \"s{k}\", between = [\"m{k}\", \"m{}\"], stiffness = {}, damping = 0.03 }}", k + 1, 3.0 + k as f64))
            .collect();
        springs.push(format!(
            "{{ name = \"g\", between = [\"m{}\", \"ground\"], stiffness = 2.0, damping = 0.05 }}",
            n - 1
        ));
        springs.push("{ name = \"x\", between = [\"m2\", \"m5\"], stiffness = 0.7 }".into());
        text.push_str(&springs.join(", "));
        text.push_str("]\nclutch = [{ name = \"c1\", between = [\"m0\", \"m1\"], capacity = 1.0 }, { name = \"c2\", between = [\"m4\", \"m5\"], capacity = 0.4 }, { name = \"c3\", between = [\"m7\", \"ground\"], capacity = 0.2 }]\n");
        text.push_str("torque = [{ name = \"t\", at = \"m0\", mean = 0.5, orders = [{ order = 1, amplitude = 1.5 }, { order = 3, amplitude = 0.5, phase = 0.3 }] }]\n");
        let spec: NetworkSpec = toml::from_str(&text).unwrap();
        Network::new(spec).unwrap()
    }

    /// The banded, allocation-free condensation against the dense LU of nalgebra, on a chain
    /// with a cross spring (a wider band), a clutch to ground and excited and quiet harmonics.
    #[test]
    fn the_banded_condensation_equals_the_dense_one() {
        let net = chain(12);
        let mut ws = CondenseWork::default();
        for n in 1..=4 {
            for w in [0.2, 0.77, 1.9] {
                let wn = n as f64 * w;
                let (zhat, q) = net.condensed(wn, &net.torque_harmonic(n));
                net.condense_into(wn, n, &mut ws);
                let nf = net.n_interfaces();
                let scale = zhat.iter().fold(1.0f64, |m, z| m.max(z.norm()));
                for i in 0..nf {
                    for j in 0..nf {
                        // Two eliminations of one well-conditioned system: round-off, 1e-12.
                        assert!((zhat[(i, j)] - ws.zhat[i * nf + j]).norm() < 1e-12 * scale);
                    }
                    assert!((q[i] - ws.q[i]).norm() < 1e-12 * (1.0 + q[i].norm()));
                }
            }
        }
    }

    /// A network from its elements: `inertias`, springs (a, b, k, c) and clutches (a, b),
    /// "ground" for the reference; a torque of orders 1 and 3 at `driven`.
    fn network(
        inertias: &[f64],
        springs: &[(&str, &str, f64, f64)],
        clutches: &[(&str, &str)],
        driven: &str,
    ) -> Network {
        let mut text = String::from("inertia = [");
        let names: Vec<String> = (0..inertias.len())
            .map(|i| format!("{{ name = \"m{i}\", inertia = {} }}", inertias[i]))
            .collect();
        text.push_str(&names.join(", "));
        text.push_str("]\nspring = [");
        let list: Vec<String> = springs
            .iter()
            .enumerate()
            .map(|(e, (a, b, k, c))| {
                format!("{{ name = \"s{e}\", between = [\"{a}\", \"{b}\"], stiffness = {k}, damping = {c} }}")
            })
            .collect();
        text.push_str(&list.join(", "));
        text.push_str("]\nclutch = [");
        let list: Vec<String> = clutches
            .iter()
            .enumerate()
            .map(|(e, (a, b))| {
                format!(
                    "{{ name = \"c{e}\", between = [\"{a}\", \"{b}\"], capacity = {} }}",
                    1.0 + 0.1 * e as f64
                )
            })
            .collect();
        text.push_str(&list.join(", "));
        text.push_str(&format!("]\ntorque = [{{ name = \"t\", at = \"{driven}\", orders = [{{ order = 1, amplitude = 1.5 }}, {{ order = 3, amplitude = 0.5, phase = 0.3 }}] }}]\n"));
        let spec: NetworkSpec = toml::from_str(&text).unwrap();
        Network::new(spec).unwrap()
    }

    /// A tree: a trunk of 6 inertias to ground with two branches of 3, numbered so that the
    /// file order is not banded (RCM reorders it), clutches on the trunk and on a branch.
    fn tree() -> Network {
        let springs = [
            ("m0", "m5", 3.0, 0.02),
            ("m5", "m9", 4.0, 0.03),
            ("m9", "m2", 5.0, 0.01),
            ("m2", "m11", 2.5, 0.02),
            ("m11", "ground", 2.0, 0.05),
            ("m5", "m7", 1.5, 0.01),
            ("m7", "m3", 1.2, 0.02),
            ("m3", "m10", 0.9, 0.0),
            ("m2", "m4", 2.2, 0.04),
            ("m4", "m8", 1.1, 0.01),
            ("m8", "m6", 0.8, 0.02),
            ("m6", "m1", 0.6, 0.03),
        ];
        let inertias: Vec<f64> = (0..12).map(|i| 0.4 + 0.07 * i as f64).collect();
        network(&inertias, &springs, &[("m0", "m1"), ("m7", "m3")], "m0")
    }

    /// A dense-ish network: 9 inertias, a spring between about half of all pairs (random
    /// stiffness and damping from an LCG), two to ground, three clutches (no loop).
    fn random_network() -> Network {
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 9;
        let names: Vec<String> = (0..n).map(|i| format!("m{i}")).collect();
        let mut springs: Vec<(String, String, f64, f64)> = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                // The chain i – i + 1 always, so that every inertia has an element.
                if j == i + 1 || next() < 0.5 {
                    springs.push((
                        names[i].clone(),
                        names[j].clone(),
                        0.5 + 4.0 * next(),
                        0.05 * next(),
                    ));
                }
            }
        }
        springs.push((names[n - 1].clone(), "ground".into(), 2.0, 0.05));
        springs.push((names[3].clone(), "ground".into(), 1.0, 0.02));
        let refs: Vec<(&str, &str, f64, f64)> = springs
            .iter()
            .map(|(a, b, k, c)| (a.as_str(), b.as_str(), *k, *c))
            .collect();
        let inertias: Vec<f64> = (0..n).map(|_| 0.3 + next()).collect();
        network(
            &inertias,
            &refs,
            &[("m0", "m1"), ("m4", "m6"), ("m8", "ground")],
            "m2",
        )
    }

    /// The largest |Ẑ_ij| (the scale of the relative tolerances below).
    fn largest(zhat: &DMatrix<Complex64>) -> f64 {
        zhat.iter().fold(0.0f64, |m, z| m.max(z.norm()))
    }

    /// The band elimination (scalar, and the batched lanes of the operators) against the
    /// dense LU of nalgebra on a chain, a tree (reordered by reverse Cuthill–McKee) and a
    /// dense-ish random network, at frequencies across and between their resonances.
    #[test]
    fn band_and_lane_condensations_equal_the_dense_one_on_chains_trees_and_dense_networks() {
        let nets = [
            ("chain", chain(12)),
            ("tree", tree()),
            ("random", random_network()),
        ];
        let mut ws = CondenseWork::default();
        let mut lane_ws = lanes::LaneWork::default();
        let mut worst = 0.0f64;
        for (name, net) in &nets {
            let nf = net.n_interfaces();
            for omega in [0.05, 0.21, 0.77, 1.3, 2.9] {
                for first in [1, 5] {
                    let ns = std::array::from_fn(|l| first + l);
                    lanes::condense(net, omega, ns, &mut lane_ws);
                    for (l, &n) in ns.iter().enumerate() {
                        let w = n as f64 * omega;
                        let (zhat, q) = net.condensed(w, &net.torque_harmonic(n));
                        net.condense_q_into(w, n, &mut ws);
                        let q_alone = ws.q.clone();
                        net.condense_into(w, n, &mut ws);
                        assert_eq!(q_alone, ws.q, "Q alone is the same solve's column");
                        let scale = largest(&zhat);
                        let q_scale = q.iter().fold(1e-300f64, |m, v| m.max(v.norm()));
                        for i in 0..nf {
                            for j in 0..nf {
                                let band = ws.zhat[i * nf + j];
                                // Bit for bit: the lanes run the scalar code's operations.
                                assert_eq!(lanes::lane(&lane_ws.zhat[i * nf + j], l), band);
                                let err = (zhat[(i, j)] - band).norm() / scale;
                                worst = worst.max(err);
                                // Two backward-stable eliminations (partial pivoting) of one
                                // system, well away from its undamped resonances: they agree
                                // to tens of ulps of the largest entry (measured: 9.3e-15
                                // at worst, on the random network).
                                assert!(err < 1e-13, "{name}, w = {w}, Ẑ({i}, {j}): {err:e}");
                            }
                            assert_eq!(lanes::lane(&lane_ws.q[i], l), ws.q[i]);
                            let err = (q[i] - ws.q[i]).norm() / q_scale;
                            assert!(err < 1e-13, "{name}, w = {w}, Q({i}): {err:e}");
                        }
                    }
                }
            }
        }
        eprintln!("largest relative difference, band against dense: {worst:e}");
    }

    /// The band of a network's stuck ΦᵀZΦ in the order of its Φ's columns, and in their file
    /// order (each group numbered by its first inertia, as the merge basis makes them).
    fn bands(net: &Network) -> ((usize, usize), (usize, usize)) {
        let red = &*net.reduced;
        let phi = &red.phi;
        let mass = DMatrix::from_diagonal(&DVector::from_vec(net.inertias.clone()));
        let [k, c, m] = [&red.k, &red.c, &mass].map(|x| phi.transpose() * x * phi);
        let nonzero = |i: usize, j: usize| k[(i, j)] != 0.0 || c[(i, j)] != 0.0 || m[(i, j)] != 0.0;
        let cols = phi.ncols();
        let first = |j: usize| (0..phi.nrows()).find(|&i| phi[(i, j)] != 0.0).unwrap();
        let mut file: Vec<usize> = (0..cols).collect();
        file.sort_by_key(|&j| first(j));
        let now: Vec<usize> = (0..cols).collect();
        assert_eq!(
            crate::params::network::bandwidths(cols, &now, nonzero),
            red.band
        );
        (
            red.band,
            crate::params::network::bandwidths(cols, &file, nonzero),
        )
    }

    /// Reverse Cuthill–McKee gives the tree's stuck network a narrower band than its file
    /// order (so its elimination is cheaper), and leaves a chain written in order as it is.
    #[test]
    fn the_stuck_network_is_ordered_to_a_narrow_band() {
        let (now, file) = bands(&tree());
        eprintln!("tree: band {now:?}, file order {file:?}");
        let cost = |(lo, hi): (usize, usize)| lo * (lo + hi + 1);
        assert!(
            cost(now) < cost(file),
            "tree: {now:?} against the file order's {file:?}"
        );
        let (now, file) = bands(&chain(12));
        assert_eq!(now, file, "a chain in order keeps its order");
    }

    /// A lane whose stuck network is singular at its w (an undamped resonance) is NaN, and
    /// only that lane.
    #[test]
    fn a_singular_lane_is_nan_alone() {
        // Three inertias joined by two clutches, an undamped spring to ground: stuck, they
        // turn as one (J = 2) on that spring (k = 8; the damped spring m0–m2 is inside the
        // group), exactly singular at w = 2.
        let net = network(
            &[0.5, 1.0, 0.5],
            &[("m1", "ground", 8.0, 0.0), ("m0", "m2", 1.0, 0.1)],
            &[("m0", "m1"), ("m1", "m2")],
            "m0",
        );
        let mut lane_ws = lanes::LaneWork::default();
        let omega = 2.0;
        lanes::condense(&net, omega, [1, 2, 3, 4], &mut lane_ws);
        let z = |l: usize| lanes::lane(&lane_ws.zhat[0], l);
        assert!(z(0).re.is_nan(), "{:?}", z(0));
        assert!((1..4).all(|l| z(l).re.is_finite()));
    }
}

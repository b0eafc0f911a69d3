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
        CONDENSE.with(|cell| {
            let mut ws = cell.borrow_mut();
            for n in 1..=nh {
                let w = n as f64 * omega;
                for i in 0..nf {
                    m[at(n, i, i)] = Complex64::new(cap[i], 0.0);
                }
                self.condense_into(w, n, &mut ws);
                let iw = Complex64::new(0.0, w);
                for i in 0..nf {
                    for j in 0..nf {
                        a[at(n, i, j)] = ws.zhat[i * nf + j] / iw;
                    }
                    q[i * dim + 2 * n - 1] = ws.q[i].re;
                    q[i * dim + 2 * n] = ws.q[i].im;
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
                    self.condense_into(w, n, &mut ws);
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
    fn condense_into(&self, w: f64, n: usize, ws: &mut CondenseWork) {
        self.condense_at(Complex64::new(0.0, w), n, ws)
    }

    /// Ẑ(s) of the interfaces at a complex frequency s (nf×nf, row-major): the interface
    /// impedance of the stuck network, Z(s) = K + s·C + s²·M; at s = iw it is the Ẑ of the
    /// operators. Floquet analysis evaluates it at s = λ + inΩ.
    pub fn impedance(&self, s: Complex64) -> Vec<Complex64> {
        CONDENSE.with(|cell| {
            let mut ws = cell.borrow_mut();
            // n = 0: no excitation column is needed, Ẑ alone.
            self.condense_at(s, 0, &mut ws);
            ws.zhat.clone()
        })
    }

    /// [`Network::condense_into`] at a complex s; `n` ≥ 1 selects the excitation of harmonic
    /// n for Q (none for n = 0).
    fn condense_at(&self, s: Complex64, n: usize, ws: &mut CondenseWork) {
        let red = &*self.reduced;
        let pk = &red.packed;
        let nf = red.nf;
        let m = red.phi.ncols();
        let cols = nf + 1;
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
        let upper = lo + hi;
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
        ws.a.clear();
        ws.a.extend(zs(&pk.ff, m * width, sv));
        ws.x.clear();
        let mut fp = zs(&pk.fp, m * nf, sv);
        for i in 0..m {
            ws.x.extend(fp.by_ref().take(nf));
            ws.x.push(excite(&red.t_phi, i));
        }
        let (a, x) = (&mut ws.a[..m * width], &mut ws.x[..m * cols]);
        // Row i of the band holds columns i − lo ..= i + lo + hi at offsets 0 ..= width − 1:
        // column j at offset j + lo − i. Row operations are then slice operations.
        // Gaussian elimination with partial pivoting inside the band.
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
            // Columns k ..= right of row k (offsets lo ..= lo + len − 1).
            let len = (k + upper).min(m - 1) - k + 1;
            if p != k {
                let (top, bottom) = a.split_at_mut(p * width);
                let off_p = k + lo - p;
                top[k * width + lo..k * width + lo + len]
                    .swap_with_slice(&mut bottom[off_p..off_p + len]);
                let (top, bottom) = x.split_at_mut(p * cols);
                top[k * cols..(k + 1) * cols].swap_with_slice(&mut bottom[..cols]);
            }
            if best == 0.0 {
                x.iter_mut()
                    .for_each(|v| *v = Complex64::new(f64::NAN, f64::NAN));
                break;
            }
            let (a_top, a_rest) = a.split_at_mut((k + 1) * width);
            let row_k = &a_top[k * width + lo..k * width + lo + len];
            let inv = Complex64::new(1.0, 0.0) / row_k[0];
            let (x_top, x_rest) = x.split_at_mut((k + 1) * cols);
            let x_k = &x_top[k * cols..];
            for r in k + 1..=last {
                let off = k + lo - r;
                let row_r = &mut a_rest[(r - k - 1) * width + off..][..len];
                let f = row_r[0] * inv;
                if f.norm_sqr() == 0.0 {
                    continue;
                }
                for (t, &v) in row_r.iter_mut().zip(row_k) {
                    *t -= f * v;
                }
                let x_r = &mut x_rest[(r - k - 1) * cols..][..cols];
                for (t, &v) in x_r.iter_mut().zip(x_k) {
                    *t -= f * v;
                }
            }
        }
        for k in (0..m).rev() {
            let len = (k + upper).min(m - 1) - k + 1;
            let row_k = &a[k * width + lo..k * width + lo + len];
            let inv = Complex64::new(1.0, 0.0) / row_k[0];
            let (x_top, x_rest) = x.split_at_mut((k + 1) * cols);
            let x_k = &mut x_top[k * cols..];
            for (j, xj) in x_k.iter_mut().enumerate() {
                let mut v = *xj;
                for (c, &u) in row_k[1..].iter().enumerate() {
                    v -= u * x_rest[c * cols + j];
                }
                *xj = v * inv;
            }
        }
        // Ẑ −= ΨᵀZΦ·X[:, :nf], Q −= ΨᵀZΦ·X[:, nf]: ΨᵀZΦ is nonzero only next to the clutches.
        for i in 0..nf {
            for r in 0..m {
                let e = i * m + r;
                if pk.pf[0][e] == 0.0 && pk.pf[1][e] == 0.0 && pk.pf[2][e] == 0.0 {
                    continue;
                }
                let zpf = z(&pk.pf, e);
                for j in 0..nf {
                    ws.zhat[i * nf + j] -= zpf * ws.x[r * cols + j];
                }
                ws.q[i] -= zpf * ws.x[r * cols + nf];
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
    x: Vec<Complex64>,
    zhat: Vec<Complex64>,
    q: Vec<Complex64>,
}

thread_local! {
    static CONDENSE: std::cell::RefCell<CondenseWork> = std::cell::RefCell::new(CondenseWork::default());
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
}

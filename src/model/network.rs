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
        for n in 1..=nh {
            let w = n as f64 * omega;
            for i in 0..nf {
                m[at(n, i, i)] = Complex64::new(cap[i], 0.0);
            }
            let (zhat, qn) = self.condensed(w, &self.torque_harmonic(n));
            let iw = Complex64::new(0.0, w);
            for i in 0..nf {
                for j in 0..nf {
                    a[at(n, i, j)] = zhat[(i, j)] / iw;
                }
                q[i * dim + 2 * n - 1] = qn[i].re;
                q[i * dim + 2 * n] = qn[i].im;
            }
        }
        for n in 0..=nh {
            for i in 0..nf {
                p[at(n, i, i)] = Complex64::new(1.0, 0.0);
            }
        }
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
        let harmonics: Vec<(f64, DVector<Complex64>)> = (1..=nh)
            .map(|n| {
                let w = n as f64 * omega;
                (w, self.condensed(w, &self.torque_harmonic(n)).1)
            })
            .collect();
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

    /// Z(w) = K − w²M + iwC projected: returns the four blocks pᵀZq.
    fn projected(&self, w: f64, which: usize) -> DMatrix<Complex64> {
        let [k, c, mm] = &self.reduced.proj[which];
        DMatrix::from_fn(k.nrows(), k.ncols(), |i, j| {
            Complex64::new(k[(i, j)] - w * w * mm[(i, j)], w * c[(i, j)])
        })
    }

    /// Ẑ(w) and Q(w) of the module doc for an excitation vector `t` (N entries).
    fn condensed(&self, w: f64, t: &[Complex64]) -> (DMatrix<Complex64>, DVector<Complex64>) {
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

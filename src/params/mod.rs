//! Validated, dimensionless parameters of a problem (eq. 2, 42) and of the harmonic balance.
//!
//! Every setter validates and returns `Result`, so a value that is not allowed is refused with
//! the field's name, the value and what is allowed, before any work starts.

pub mod network;

use crate::error::InvalidInput;
use network::NetworkRef;
use serde::{Deserialize, Serialize};

/// Which equations of motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum System {
    /// The 2-DOF torsional system with a sole dry-friction path, eq. (4a)-(4b).
    Torsional,
    /// The decoupled simplified system, eq. (7a)-(7b).
    Simplified,
    /// The friction replaced by a viscous coupling 2ζ1·δ1', eq. (5a)-(5b).
    Linear,
    /// Den Hartog's friction damper, eq. (43)-(44).
    DenHartog,
    /// The Duffing oscillator x'' + 2ζx' + x + γx³ = F·cos(Ωτ): a textbook check for continuation.
    Duffing,
    /// A torsional network of the case's elements (`[[inertia]]`, `[[spring]]`, `[[clutch]]`,
    /// `[[torque]]`): [`Params::network`].
    Driveline,
}

impl System {
    /// The built-in systems, in the order the CLI lists them (the driveline is the case's own
    /// network and has no built-in parameters).
    pub const ALL: [System; 5] = [
        System::Torsional,
        System::Simplified,
        System::Linear,
        System::DenHartog,
        System::Duffing,
    ];

    /// The kebab-case name used by the CLI flag `--system`, case files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            System::Torsional => "torsional",
            System::Simplified => "simplified",
            System::Linear => "linear",
            System::DenHartog => "den-hartog",
            System::Duffing => "duffing",
            System::Driveline => "driveline",
        }
    }

    /// The system named `s` (see [`System::as_str`]); errs with the allowed names otherwise.
    pub fn parse(s: &str) -> Result<Self, InvalidInput> {
        System::ALL
            .into_iter()
            .chain([System::Driveline])
            .find(|k| k.as_str() == s)
            .ok_or_else(|| {
                InvalidInput::new(
                    "system",
                    s,
                    "one of torsional, simplified, linear, den-hartog, duffing, driveline",
                )
            })
    }

    /// True where the nonlinearity is a friction law (tanh or decaying) of a velocity.
    pub fn has_friction(self) -> bool {
        matches!(
            self,
            System::Torsional | System::Simplified | System::DenHartog | System::Driveline
        )
    }
}

/// Which friction law f(δ1').
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionKind {
    /// Regularised Coulomb law f = tanh(σ·v), eq. (31).
    Tanh,
    /// Negative-slope law f = [μk + (1 − μk)·e^(−α|v|)]·tanh(σ·v), eq. (40).
    Decaying,
    /// Exact Coulomb friction, no σ: |T_f| ≤ T_sf in stick, T_f = T_sf·sign(v) in slip
    /// (the set-valued law that eq. 31 regularises), solved by the dynamic Lagrangian
    /// ([`crate::hbm::dlft`]).
    Coulomb,
    /// The exact set-valued form of the negative-slope law (38)-(40), no σ: μs = 1 in stick,
    /// T_f = T_sf·[μk + (1 − μk)·e^(−α|v|)]·sign(v) in slip.
    CoulombDecaying,
}

impl FrictionKind {
    /// The name used by the CLI flag `--friction`, case files and reports.
    pub fn as_str(self) -> &'static str {
        match self {
            FrictionKind::Tanh => "tanh",
            FrictionKind::Decaying => "decaying",
            FrictionKind::Coulomb => "coulomb",
            FrictionKind::CoulombDecaying => "coulomb-decaying",
        }
    }

    /// The law named `s`; errs with the allowed names otherwise.
    pub fn parse(s: &str) -> Result<Self, InvalidInput> {
        match s {
            "tanh" => Ok(FrictionKind::Tanh),
            "decaying" => Ok(FrictionKind::Decaying),
            "coulomb" => Ok(FrictionKind::Coulomb),
            "coulomb-decaying" => Ok(FrictionKind::CoulombDecaying),
            _ => Err(InvalidInput::new(
                "friction",
                s,
                "one of tanh, decaying, coulomb, coulomb-decaying",
            )),
        }
    }

    /// True for the exact (set-valued) laws, which have no σ.
    pub fn is_exact(self) -> bool {
        matches!(self, FrictionKind::Coulomb | FrictionKind::CoulombDecaying)
    }

    /// True for the laws with a kinetic level μk(v) (eq. 38-40), smoothed or exact.
    pub fn is_decaying(self) -> bool {
        matches!(self, FrictionKind::Decaying | FrictionKind::CoulombDecaying)
    }

    /// The smoothed counterpart of an exact law (coulomb → tanh, coulomb-decaying →
    /// decaying); the other laws as they are.
    pub fn smoothed(self) -> FrictionKind {
        match self {
            FrictionKind::Coulomb => FrictionKind::Tanh,
            FrictionKind::CoulombDecaying => FrictionKind::Decaying,
            k => k,
        }
    }

    /// The exact counterpart of a friction law (decaying → coulomb-decaying, every other
    /// → coulomb).
    pub fn exact(self) -> FrictionKind {
        if self.is_decaying() {
            FrictionKind::CoulombDecaying
        } else {
            FrictionKind::Coulomb
        }
    }
}

/// The dimensionless parameters of one problem. Fields are public for reading; use the
/// validating setters (or [`Params::validate`]) to change them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// The equations of motion the parameters belong to.
    pub system: System,
    /// The friction law f(δ1') of the friction systems; ignored by linear and Duffing.
    pub friction: FrictionKind,
    /// I1 = Ī1/Ī2, eq. (2b). Torsional, simplified, linear.
    pub i1: f64,
    /// ζ, eq. (2d) / (42b): viscous damping ratio of the downstream path (or of the damper).
    pub zeta: f64,
    /// ζ1 of the linear variant, eq. (5).
    pub zeta1: f64,
    /// T_m = T̄_m/T̄_sf, eq. (2e): mean torque.
    pub tm: f64,
    /// T_p = T̄_p/T̄_sf, eq. (2f): pulsating torque amplitude.
    pub tp: f64,
    /// σ, the conditioning factor of eq. (31) and (40).
    pub sigma: f64,
    /// μk, the kinetic friction coefficient normalised by μs = 1, eq. (38)-(40).
    pub mu_k: f64,
    /// α, the decay rate of eq. (38)-(40).
    pub alpha: f64,
    /// γ, the cubic stiffness of the Duffing oscillator.
    pub gamma: f64,
    /// F, the forcing amplitude of the Duffing oscillator (cos Ωτ).
    pub force: f64,
    /// The network of the driveline system (`None` for the built-in systems).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<NetworkRef>,
}

impl Default for Params {
    /// The paper's driveline case (Table 1, Fig. 12): I1 = 10, ζ = 0.02, T_m = 0.5, T_p = 1.5, σ = 50.
    fn default() -> Self {
        Params {
            system: System::Torsional,
            friction: FrictionKind::Tanh,
            i1: 10.0,
            zeta: 0.02,
            zeta1: 0.4,
            tm: 0.5,
            tp: 1.5,
            sigma: 50.0,
            mu_k: 1.0,
            alpha: 2.0,
            gamma: 0.1,
            force: 0.5,
            network: None,
        }
    }
}

fn finite(field: &str, v: f64) -> Result<f64, InvalidInput> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(InvalidInput::new(field, v, "a finite number"))
    }
}

fn positive(field: &str, v: f64) -> Result<f64, InvalidInput> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(InvalidInput::new(field, v, "a number > 0"))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, InvalidInput> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(InvalidInput::new(field, v, "a number >= 0"))
    }
}

impl Params {
    /// Checks every field. Called once after a case and its flags are merged.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        if self.system == System::Driveline && self.network.is_none() {
            return Err(InvalidInput::new(
                "system",
                "driveline",
                "a case file with [[inertia]], [[spring]], [[clutch]] and [[torque]] elements",
            ));
        }
        positive("i1", self.i1)?;
        non_negative("zeta", self.zeta)?;
        positive("zeta1", self.zeta1)?;
        finite("tm", self.tm)?;
        non_negative("tp", self.tp)?;
        positive("sigma", self.sigma)?;
        finite("mu-k", self.mu_k)?;
        if !(self.mu_k > 0.0 && self.mu_k <= 1.0) {
            return Err(InvalidInput::new("mu-k", self.mu_k, "a number in (0, 1]"));
        }
        non_negative("alpha", self.alpha)?;
        finite("gamma", self.gamma)?;
        finite("force", self.force)?;
        Ok(())
    }

    /// Sets I1 (eq. 2b); errs unless it is finite and > 0.
    pub fn set_i1(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.i1 = positive("i1", v)?;
        Ok(self)
    }
    /// Sets ζ (eq. 2d); errs unless it is finite and ≥ 0.
    pub fn set_zeta(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.zeta = non_negative("zeta", v)?;
        Ok(self)
    }
    /// Sets ζ1 (eq. 5); errs unless it is finite and > 0.
    pub fn set_zeta1(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.zeta1 = positive("zeta1", v)?;
        Ok(self)
    }
    /// Sets T_m (eq. 2e); errs unless it is finite.
    pub fn set_tm(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.tm = finite("tm", v)?;
        Ok(self)
    }
    /// Sets T_p (eq. 2f); errs unless it is finite and ≥ 0.
    pub fn set_tp(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.tp = non_negative("tp", v)?;
        Ok(self)
    }
    /// Sets σ (eq. 31, 40); errs unless it is finite and > 0.
    pub fn set_sigma(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.sigma = positive("sigma", v)?;
        Ok(self)
    }
    /// Sets μk (eq. 38-40); errs unless it lies in (0, 1].
    pub fn set_mu_k(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        finite("mu-k", v)?;
        if !(v > 0.0 && v <= 1.0) {
            return Err(InvalidInput::new("mu-k", v, "a number in (0, 1]"));
        }
        self.mu_k = v;
        Ok(self)
    }
    /// Sets α (eq. 38-40); errs unless it is finite and ≥ 0.
    pub fn set_alpha(&mut self, v: f64) -> Result<&mut Self, InvalidInput> {
        self.alpha = non_negative("alpha", v)?;
        Ok(self)
    }

    /// Sets a parameter by its flag name (`tm`, `tp`, `i1`, `zeta`, `zeta1`, `mu-k`, `alpha`,
    /// `sigma`, `gamma`, `force`): the atlas varies one of them.
    pub fn set_by_name(&mut self, name: &str, v: f64) -> Result<&mut Self, InvalidInput> {
        if let Some(net) = self.network.as_ref().filter(|_| name.contains('.')) {
            let changed = net.with_value(name, v)?;
            self.network = Some(NetworkRef(std::sync::Arc::new(changed)));
            return Ok(self);
        }
        match name {
            "tm" => self.set_tm(v),
            "tp" => self.set_tp(v),
            "i1" => self.set_i1(v),
            "zeta" => self.set_zeta(v),
            "zeta1" => self.set_zeta1(v),
            "mu-k" => self.set_mu_k(v),
            "alpha" => self.set_alpha(v),
            "sigma" => self.set_sigma(v),
            "gamma" => {
                self.gamma = finite("gamma", v)?;
                Ok(self)
            }
            "force" => {
                self.force = finite("force", v)?;
                Ok(self)
            }
            _ => Err(InvalidInput::new(
                "vary",
                name,
                "one of tm, tp, i1, zeta, zeta1, mu-k, alpha, sigma, gamma, force",
            )),
        }
    }

    /// The driveline's network; errs (field `system`) for a built-in system.
    pub fn driveline(&self) -> Result<&network::Network, InvalidInput> {
        self.network.as_deref().ok_or_else(|| {
            InvalidInput::new(
                "system",
                self.system.as_str(),
                "a driveline with its network ([[inertia]], [[spring]], [[clutch]], [[torque]])",
            )
        })
    }

    /// σ of the friction law: the case's σ, or a driveline's largest clutch σ.
    pub fn sigma_max(&self) -> f64 {
        match &self.network {
            Some(n) => n.clutches.iter().map(|c| c.law.sigma).fold(0.0, f64::max),
            None => self.sigma,
        }
    }

    /// These parameters with the conditioning σ set to `sigma` (a driveline's clutches all
    /// scaled by sigma / [`Params::sigma_max`], keeping their ratios): the σ-homotopy of a
    /// robust start. Errs as the setters do.
    pub fn with_sigma(&self, sigma: f64) -> Result<Params, InvalidInput> {
        let mut p = self.clone();
        match &self.network {
            Some(n) => {
                let scale = sigma / self.sigma_max();
                let mut spec = n.spec.clone();
                for c in spec.clutch.iter_mut() {
                    c.sigma = c.sigma.map(|s| s * scale);
                }
                p.network = Some(NetworkRef(std::sync::Arc::new(network::Network::new(
                    spec,
                )?)));
            }
            None => {
                p.set_sigma(sigma)?;
            }
        }
        Ok(p)
    }

    /// These parameters with every exact Coulomb law replaced by its smoothed counterpart
    /// (coulomb → tanh, coulomb-decaying → decaying) at the σ already given (a clutch without
    /// one takes 50, the default): the first stage of an exact law's robust start.
    pub fn smoothed(&self) -> Result<Params, InvalidInput> {
        let mut p = self.clone();
        match &self.network {
            Some(n) => {
                let mut spec = n.spec.clone();
                for (c, resolved) in spec.clutch.iter_mut().zip(&n.clutches) {
                    if resolved.law.kind.is_exact() {
                        c.friction = Some(resolved.law.kind.smoothed().as_str().to_string());
                        if c.sigma.is_none() {
                            c.sigma = Some(50.0);
                        }
                    }
                }
                p.network = Some(NetworkRef(std::sync::Arc::new(network::Network::new(
                    spec,
                )?)));
            }
            None => p.friction = self.friction.smoothed(),
        }
        Ok(p)
    }

    /// True where a friction law is exact Coulomb (set-valued, `--friction coulomb`): the
    /// case's law, or any of a driveline's clutches.
    pub fn has_exact_friction(&self) -> bool {
        match &self.network {
            Some(n) => n.clutches.iter().any(|c| c.law.kind.is_exact()),
            None => self.friction.is_exact(),
        }
    }

    /// True where a friction law has a kinetic level below its static one (the decaying law,
    /// eq. 40, with μk < 1): the case's law, or any of a driveline's clutches.
    pub fn has_falling_friction(&self) -> bool {
        match &self.network {
            Some(n) => n
                .clutches
                .iter()
                .any(|c| c.law.kind.is_decaying() && c.law.mu_k < 1.0),
            None => self.friction.is_decaying() && self.mu_k < 1.0,
        }
    }

    /// These parameters with every decaying law's μk (eq. 40) moved from 1 (t = 0: the
    /// tanh law of eq. 31) to its own value (t = 1), as μk(t) = 1 − (1 − μk)·t: the
    /// μk-homotopy of a robust start, for the case's law or for every clutch of a driveline
    /// at once. Errs as the setters do.
    pub fn with_kinetic_blend(&self, t: f64) -> Result<Params, InvalidInput> {
        let blend = |mu_k: f64| 1.0 - (1.0 - mu_k) * t;
        let mut p = self.clone();
        match &self.network {
            Some(n) => {
                let mut spec = n.spec.clone();
                for (c, resolved) in spec.clutch.iter_mut().zip(&n.clutches) {
                    if resolved.law.kind.is_decaying() {
                        c.mu_k = Some(blend(resolved.law.mu_k));
                    }
                }
                p.network = Some(NetworkRef(std::sync::Arc::new(network::Network::new(
                    spec,
                )?)));
            }
            None => {
                p.mu_k = blend(self.mu_k);
            }
        }
        Ok(p)
    }

    /// Reads a parameter by its flag name (see [`Params::set_by_name`]).
    pub fn get_by_name(&self, name: &str) -> Option<f64> {
        if let Some(net) = self.network.as_ref().filter(|_| name.contains('.')) {
            return net.value(name).ok();
        }
        Some(match name {
            "tm" => self.tm,
            "tp" => self.tp,
            "i1" => self.i1,
            "zeta" => self.zeta,
            "zeta1" => self.zeta1,
            "mu-k" => self.mu_k,
            "alpha" => self.alpha,
            "sigma" => self.sigma,
            "gamma" => self.gamma,
            "force" => self.force,
            _ => return None,
        })
    }
}

/// Settings of the harmonic balance and of Newton's method.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HbmSettings {
    /// nh, the number of harmonics of eq. (19). The paper's default is 12.
    pub harmonics: usize,
    /// N, samples per period for the AFT, eq. (22). A power of two larger than 4·nh.
    pub samples: usize,
    /// ε of eq. (30): ‖Δa‖ ≤ ε(1 + ‖a‖) and ‖R‖ ≤ ε.
    pub tol: f64,
    /// Newton iterations before giving up.
    pub max_iterations: usize,
    /// nf, the friction interfaces: the unknowns are nf slip signals of 2nh + 1 coefficients
    /// each, one after another (1 for the built-in systems).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub interfaces: usize,
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

impl Default for HbmSettings {
    /// The paper's 12 harmonics with N = 256 samples, ε = 1e-10 and 60 Newton iterations.
    fn default() -> Self {
        HbmSettings {
            harmonics: 12,
            samples: 256,
            tol: 1e-10,
            max_iterations: 60,
            interfaces: 1,
        }
    }
}

impl HbmSettings {
    /// nh harmonics and N samples with the default tolerance and iteration limit; errs as
    /// [`HbmSettings::validate`] does.
    pub fn new(harmonics: usize, samples: usize) -> Result<Self, InvalidInput> {
        let s = HbmSettings {
            harmonics,
            samples,
            ..Default::default()
        };
        s.validate()?;
        Ok(s)
    }

    /// Checks that 1 ≤ nh ≤ 512, N is a power of two larger than 4·nh and at most
    /// [`MAX_SAMPLES`], ε within [`TOL_RANGE`] and at least one iteration is allowed; errs with
    /// the first field that is not.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        if self.harmonics == 0 {
            return Err(InvalidInput::new("harmonics", 0, "an integer >= 1"));
        }
        if self.harmonics > 512 {
            return Err(InvalidInput::new(
                "harmonics",
                self.harmonics,
                "an integer <= 512",
            ));
        }
        if !self.samples.is_power_of_two() || self.samples <= 4 * self.harmonics {
            return Err(InvalidInput::new(
                "samples",
                self.samples,
                format!(
                    "a power of two larger than 4*harmonics = {} (e.g. {})",
                    4 * self.harmonics,
                    (4 * self.harmonics + 1).next_power_of_two()
                ),
            ));
        }
        if self.samples > MAX_SAMPLES {
            return Err(InvalidInput::new(
                "samples",
                self.samples,
                format!(
                    "a power of two from {} to {MAX_SAMPLES} (512 harmonics need only 4096)",
                    (4 * self.harmonics + 1).next_power_of_two()
                ),
            ));
        }
        let (tol_min, tol_max) = TOL_RANGE;
        if !(self.tol.is_finite() && self.tol >= tol_min && self.tol <= tol_max) {
            return Err(InvalidInput::new(
                "tol",
                self.tol,
                format!("a number from {tol_min:e} to {tol_max:e}"),
            ));
        }
        if self.max_iterations == 0 {
            return Err(InvalidInput::new("max-iterations", 0, "an integer >= 1"));
        }
        if self.interfaces > 64 {
            return Err(InvalidInput::new(
                "clutch",
                self.interfaces,
                "at most 64 clutches",
            ));
        }
        Ok(())
    }

    /// nf·(2·nh + 1), the length of a point's unknowns (2nh + 1 for one interface).
    pub fn n_coeffs(&self) -> usize {
        self.interfaces * self.coeffs_per_interface()
    }

    /// 2·nh + 1, the coefficients of one signal.
    pub fn coeffs_per_interface(&self) -> usize {
        2 * self.harmonics + 1
    }

    /// nf·N, the slopes ∂f/∂v of a point (N per interface, one after another).
    pub fn slopes_len(&self) -> usize {
        self.interfaces * self.samples
    }
}

/// The largest N. Aliasing needs only N > 4·nh, so the 512 harmonics allowed need 4096; N is
/// capped at 16 times that because a point's AFT work and buffers grow with N (at 65,536 a
/// point holds about 1.5 MB of samples per interface and a Newton step costs ~0.1 s), so a
/// larger N buys no accuracy and only makes a run that seems to hang or runs out of memory.
pub const MAX_SAMPLES: usize = 65_536;

/// The Newton tolerance ε allowed: below 1e-14 the residue of eq. (30) is round-off (it cannot
/// be met reliably in f64), above 1e-2 a "converged" solution is no solution.
pub const TOL_RANGE: (f64, f64) = (1e-14, 1e-2);

/// The smallest Ω accepted, in the case's dimensionless time unit: below it a period is over
/// 6·10⁶ time units long (a time integration of it, or a grid reaching down there, is no
/// longer the driven steady state this program is about).
pub const OMEGA_MIN: f64 = 1e-6;

/// The largest Ω accepted: far above every resonance of the systems here (Ω of order 1).
pub const OMEGA_MAX: f64 = 1e6;

/// `x`, a point of a grid of spacing `step`, rounded to 13 significant digits of the larger of
/// |x| and the step, so that a grid prints cleanly (0.3, not 0.30000000000000004) at any
/// magnitude: far above the round-off of `start + i·step` (~1e-16 relative), far below the step
/// (at least 1e-9 of STOP, see [`OmegaRange::validate`]), and no fixed number of decimal places
/// (1e-13 stays 1e-13; a point that is zero to round-off is 0).
pub fn round_to_step(x: f64, step: f64) -> f64 {
    if !(x.is_finite() && step.is_finite() && step > 0.0) {
        return x;
    }
    let digits = 12 - x.abs().max(step).log10().floor() as i32;
    // Scaled by an exact power of ten and divided by it again (not multiplied by 10^-k,
    // which is inexact): 1e12 / 1e18 is the double nearest 1e-6.
    let k = if digits >= 0 {
        x * 10f64.powi(digits)
    } else {
        x / 10f64.powi(-digits)
    };
    if !k.is_finite() || k.abs() > 2f64.powi(52) {
        return x;
    }
    // `+ 0.0`: a point that rounds to zero from below is 0, not -0.
    let r = if digits >= 0 {
        k.round() / 10f64.powi(digits)
    } else {
        k.round() * 10f64.powi(-digits)
    };
    r + 0.0
}

/// An Ω grid START:STOP:STEP with START < STOP and STEP > 0 (direction is a separate choice).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OmegaRange {
    /// The lowest Ω of the grid, > 0.
    pub start: f64,
    /// The highest Ω of the grid, > `start`.
    pub stop: f64,
    /// The spacing ΔΩ between grid points, > 0.
    pub step: f64,
}

impl OmegaRange {
    /// The grid `start:stop:step`; errs as [`OmegaRange::validate`] does (field `omega`).
    pub fn new(start: f64, stop: f64, step: f64) -> Result<Self, InvalidInput> {
        let r = OmegaRange { start, stop, step };
        r.validate("omega")?;
        Ok(r)
    }

    /// Parses `START:STOP:STEP`; errs, naming `field`, when it is not three numbers or the
    /// range is not valid.
    pub fn parse(field: &str, s: &str) -> Result<Self, InvalidInput> {
        let parts: Vec<&str> = s.split(':').collect();
        let bad = || {
            InvalidInput::new(
                field,
                s,
                "START:STOP:STEP with 0 < START < STOP and STEP > 0",
            )
        };
        if parts.len() != 3 {
            return Err(bad());
        }
        let mut v = [0.0; 3];
        for (x, p) in v.iter_mut().zip(&parts) {
            *x = p.trim().parse::<f64>().map_err(|_| bad())?;
        }
        let r = OmegaRange {
            start: v[0],
            stop: v[1],
            step: v[2],
        };
        r.validate(field)?;
        Ok(r)
    }

    /// Checks [`OMEGA_MIN`] ≤ START < STOP ≤ [`OMEGA_MAX`], STEP > 0 and at least 10⁻⁹ of STOP
    /// (so that neighbouring points differ in their leading digits), all finite, and at most 10⁷
    /// points; errs naming `field`.
    pub fn validate(&self, field: &str) -> Result<(), InvalidInput> {
        let text = format!("{}:{}:{}", self.start, self.stop, self.step);
        if !(self.start.is_finite() && self.stop.is_finite() && self.step.is_finite()) {
            return Err(InvalidInput::new(
                field,
                text,
                "finite numbers START:STOP:STEP",
            ));
        }
        if self.start <= 0.0 {
            return Err(InvalidInput::new(
                field,
                text,
                "Omega > 0 (START must be > 0)",
            ));
        }
        if self.start < OMEGA_MIN || self.stop > OMEGA_MAX {
            return Err(InvalidInput::new(
                field,
                text,
                format!("Omega from {OMEGA_MIN:e} to {OMEGA_MAX:e}"),
            ));
        }
        if self.stop <= self.start {
            return Err(InvalidInput::new(
                field,
                text,
                "a non-empty range with START < STOP (choose the order with --direction)",
            ));
        }
        if self.step <= 0.0 {
            return Err(InvalidInput::new(field, text, "STEP > 0"));
        }
        if self.step < 1e-9 * self.stop {
            return Err(InvalidInput::new(
                field,
                text,
                "STEP >= 1e-9 * STOP (finer steps are lost in the grid's round-off)",
            ));
        }
        if (self.stop - self.start) / self.step > 10_000_000.0 {
            return Err(InvalidInput::new(field, text, "at most 10^7 grid points"));
        }
        Ok(())
    }

    /// The grid points in increasing order, START and STOP included (STOP when it lies on the
    /// grid to 1e-9 of a step; otherwise the last point below it).
    pub fn points(&self) -> Vec<f64> {
        let n = ((self.stop - self.start) / self.step + 1e-9).floor() as usize;
        (0..=n)
            .map(|i| round_to_step(self.start + i as f64 * self.step, self.step))
            .collect()
    }
}

impl std::fmt::Display for OmegaRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.start, self.stop, self.step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_includes_both_ends() {
        let r = OmegaRange::new(0.12, 1.0, 0.002).unwrap();
        let p = r.points();
        assert_eq!(p.len(), 441);
        assert_eq!(p[0], 0.12);
        assert_eq!(*p.last().unwrap(), 1.0);
    }

    #[test]
    fn tiny_grids_keep_their_values() {
        // 12 decimal places made these 0.0; 13 significant digits keep them exact.
        let p = OmegaRange::new(1e-6, 5e-6, 1e-6).unwrap().points();
        assert_eq!(p, vec![1e-6, 2e-6, 3e-6, 4e-6, 5e-6]);
        assert!(OmegaRange::new(1e-13, 5e-13, 1e-13).is_err());
        assert!(OmegaRange::new(1.0, 2.0, 1e-12).is_err());
        assert_eq!(round_to_step(0.1 + 0.2, 0.1), 0.3);
        assert_eq!(round_to_step(12.0 + 3.0 * 0.1, 0.1), 12.3);
        assert_eq!(round_to_step(0.12 + 1521.0 * 0.0005, 0.0005), 0.8805);
        assert_eq!(round_to_step(-0.3 + 3.0 * 0.1, 0.1), 0.0);
        assert_eq!(round_to_step(3e-13 + 1e-29, 1e-13), 3e-13);
    }

    #[test]
    fn samples_and_tolerance_are_bounded() {
        assert!(HbmSettings::new(12, MAX_SAMPLES).is_ok());
        assert!(HbmSettings::new(12, 2 * MAX_SAMPLES).is_err());
        let mut s = HbmSettings {
            tol: 1e10,
            ..HbmSettings::default()
        };
        assert_eq!(s.validate().unwrap_err().field, "tol");
        s.tol = 1e-15;
        assert!(s.validate().is_err());
        s.tol = 1e-14;
        assert!(s.validate().is_ok());
    }

    #[test]
    fn samples_must_exceed_four_harmonics() {
        assert!(HbmSettings::new(12, 256).is_ok());
        assert!(HbmSettings::new(12, 48).is_err());
        assert!(HbmSettings::new(12, 64).is_ok());
        assert!(HbmSettings::new(12, 100).is_err());
        assert!(HbmSettings::new(0, 256).is_err());
    }
}

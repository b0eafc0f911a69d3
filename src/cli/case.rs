//! The problem flags shared by the commands; the case model and its validation are
//! [`stickslip::case`].

use clap::Args;
use std::path::PathBuf;
pub use stickslip::case::{caption, CaseFile, Overrides, Problem};
use stickslip::error::Result;

/// The problem flags shared by `sweep`, `boundary`, `atlas`, `time`, `validate`, ...
#[derive(Debug, Clone, Default, Args)]
pub struct ProblemArgs {
    /// A TOML case file (see cases/); flags override its keys.
    #[arg(value_name = "CASE.toml")]
    pub case: Option<PathBuf>,
    /// torsional | simplified | linear | den-hartog | duffing
    #[arg(long)]
    pub system: Option<String>,
    /// I1 = Ī1/Ī2, eq. (2b)
    #[arg(long, allow_hyphen_values = true)]
    pub i1: Option<f64>,
    /// ζ, eq. (2d)
    #[arg(long, allow_hyphen_values = true)]
    pub zeta: Option<f64>,
    /// ζ1 of the linear variant, eq. (5)
    #[arg(long, allow_hyphen_values = true)]
    pub zeta1: Option<f64>,
    /// T_m, mean torque / T_sf, eq. (2e)
    #[arg(long, allow_hyphen_values = true)]
    pub tm: Option<f64>,
    /// T_p, pulsating torque / T_sf, eq. (2f)
    #[arg(long, allow_hyphen_values = true)]
    pub tp: Option<f64>,
    /// tanh (eq. 31) | decaying (eq. 40) | coulomb (exact, no σ) | coulomb-decaying (exact eq. 38-40)
    #[arg(long)]
    pub friction: Option<String>,
    /// σ, the conditioning factor of eq. (31)
    #[arg(long, allow_hyphen_values = true)]
    pub sigma: Option<f64>,
    /// μk of eq. (40), in (0, 1]
    #[arg(long = "mu-k", allow_hyphen_values = true)]
    pub mu_k: Option<f64>,
    /// α of eq. (40), >= 0
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<f64>,
    /// γ, cubic stiffness (duffing)
    #[arg(long, allow_hyphen_values = true)]
    pub gamma: Option<f64>,
    /// F, forcing amplitude (duffing)
    #[arg(long, allow_hyphen_values = true)]
    pub force: Option<f64>,
    /// nh, the number of harmonics (default 12)
    #[arg(long)]
    pub harmonics: Option<usize>,
    /// N, samples per period: a power of two > 4·nh (default 256)
    #[arg(long)]
    pub samples: Option<usize>,
    /// ε of eq. (30) (default 1e-10)
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// Newton iterations before a point is declared failed (default 60)
    #[arg(long = "max-iterations")]
    pub max_iterations: Option<usize>,
    /// Ω grid START:STOP:STEP (START < STOP; the order is --direction)
    #[arg(long, allow_hyphen_values = true)]
    pub omega: Option<String>,
    /// auto | up | down | both
    #[arg(long)]
    pub direction: Option<String>,
    /// auto | cpu | gpu
    #[arg(long)]
    pub backend: Option<String>,
}

impl ProblemArgs {
    /// Reads the case file (if any), applies the flags, and validates everything.
    pub fn resolve(&self) -> Result<Problem> {
        self.overrides().resolve(self.case.as_deref())
    }

    /// The flags as overrides of the case file.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            system: self.system.clone(),
            i1: self.i1,
            zeta: self.zeta,
            zeta1: self.zeta1,
            tm: self.tm,
            tp: self.tp,
            friction: self.friction.clone(),
            sigma: self.sigma,
            mu_k: self.mu_k,
            alpha: self.alpha,
            gamma: self.gamma,
            force: self.force,
            harmonics: self.harmonics,
            samples: self.samples,
            tol: self.tol,
            max_iterations: self.max_iterations,
            omega: self.omega.clone(),
            direction: self.direction.clone(),
            backend: self.backend.clone(),
        }
    }
}

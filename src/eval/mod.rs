//! The evaluator interface: the one place where the backend differs.
//!
//! For every point of a batch (Ω, parameters, coefficients `a`), an evaluator returns the
//! residue R of eq. (26) and the diagonal friction Jacobian ∂f/∂v at the N samples, eq. (32).
//! Newton, the sweeps and everything above them only see this trait; the CPU assembles and
//! solves the small Newton systems from what it returns.

pub mod backend;
pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;

use crate::error::Result;
use crate::model::Operators;
use crate::params::{HbmSettings, Params};
use serde::{Deserialize, Serialize};

/// One point of a batch: an excitation frequency and a parameter set.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Ω, eq. (2i).
    pub omega: f64,
    /// The dimensionless parameters at this point (an atlas varies them between points).
    pub params: Params,
}

/// A batch of independent points, all with the same harmonic-balance settings.
pub struct Batch<'a> {
    /// nh, N and the Newton settings shared by every point.
    pub settings: &'a HbmSettings,
    /// The points, in the order of the rows of `coeffs` and of the results.
    pub points: &'a [Point],
    /// The operators of each point, built once per Newton solve on the host. A device backend
    /// may rebuild them from `points` instead.
    pub ops: &'a [Operators],
    /// The unknowns, `points.len()` rows of 2nh + 1 values.
    pub coeffs: &'a [f64],
}

impl Batch<'_> {
    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// True when the batch holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// That there is one row of 2nh + 1 coefficients and one operator set per point: what
    /// every evaluator checks before any work. Errs with [`crate::error::Error::WrongLength`].
    pub fn check_lengths(&self) -> crate::error::Result<()> {
        let dim = self.settings.n_coeffs();
        if self.coeffs.len() != self.len() * dim {
            return Err(crate::error::Error::WrongLength {
                what: "batch coefficients",
                expected: self.len() * dim,
                found: self.coeffs.len(),
            });
        }
        if let Some(op) = self
            .ops
            .iter()
            .find(|o| o.interfaces != self.settings.interfaces)
        {
            return Err(crate::error::Error::WrongLength {
                what: "interfaces of the operators (the settings' nf)",
                expected: self.settings.interfaces,
                found: op.interfaces,
            });
        }
        if self.ops.len() != self.len() {
            return Err(crate::error::Error::WrongLength {
                what: "batch operators",
                expected: self.len(),
                found: self.ops.len(),
            });
        }
        Ok(())
    }
}

/// What an evaluator returns for a batch. Buffers are reused between calls.
#[derive(Debug, Default, Clone)]
pub struct Evaluation {
    /// R of eq. (26), one row of 2nh + 1 per point.
    pub residues: Vec<f64>,
    /// ∂f/∂v at the N samples, one row of N per point: the diagonal of eq. (32).
    pub slopes: Vec<f64>,
}

impl Evaluation {
    /// Sizes both buffers for `points` rows of 2nh + 1 residues and N slopes.
    pub fn resize(&mut self, points: usize, settings: &HbmSettings) {
        self.residues.resize(points * settings.n_coeffs(), 0.0);
        self.slopes.resize(points * settings.slopes_len(), 0.0);
    }
}

/// Which backend ran a computation, for the JSON outputs.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BackendInfo {
    /// "cpu" or "gpu".
    pub kind: String,
    /// Adapter name (GPU) or CPU model.
    pub name: String,
    /// The graphics API (Vulkan, GL, ...) for the GPU; "rayon" for the CPU.
    pub api: String,
    /// Driver and its version, where known.
    pub driver: String,
    /// Arithmetic precision of the evaluator (f64 on the CPU, f32 on the device).
    pub precision: String,
}

/// Evaluates residues and friction-Jacobian diagonals for batches of points.
pub trait Evaluator: Send {
    /// What runs the batches (kind, adapter or CPU, API, driver, precision), for the reports.
    fn info(&self) -> BackendInfo;
    /// Fills `out` (resized here) for every point of `batch`.
    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()>;
    /// True where results are single precision and must be polished in f64 on the host.
    fn needs_polish(&self) -> bool {
        false
    }
}

/// A borrowed evaluator is an evaluator: a [`crate::solver::Solver`] may run on one the caller
/// keeps.
impl<E: Evaluator + ?Sized> Evaluator for &mut E {
    fn info(&self) -> BackendInfo {
        (**self).info()
    }
    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
        (**self).evaluate(batch, out)
    }
    fn needs_polish(&self) -> bool {
        (**self).needs_polish()
    }
}

/// The CPU model name from /proc/cpuinfo, for reports.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|x| x.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

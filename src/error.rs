//! Error types of the library. `anyhow` is used only in `main`.

use thiserror::Error;

/// Why a Newton solve stopped without converging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Both criteria of eq. (30) hold.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
    /// Backtracking could not reduce ‖R‖ (the step fell below the smallest fraction).
    LineSearchFailed,
    /// The residue or the step became NaN or infinite.
    NonFinite,
    /// The Jacobian was singular to working precision.
    SingularJacobian,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::Converged => "converged",
            StopReason::MaxIterations => "max-iterations",
            StopReason::LineSearchFailed => "line-search-failed",
            StopReason::NonFinite => "non-finite",
            StopReason::SingularJacobian => "singular-jacobian",
        }
    }
}

/// A parameter, flag or case-file entry that is not allowed. Raised before any work starts.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("invalid {field} = {value}: {allowed}")]
pub struct InvalidInput {
    /// The field, as the user spells it (`i1`, `omega`, `harmonics`, ...).
    pub field: String,
    /// The offending value, as given.
    pub value: String,
    /// What is allowed instead.
    pub allowed: String,
}

impl InvalidInput {
    pub fn new(field: impl Into<String>, value: impl ToString, allowed: impl Into<String>) -> Self {
        InvalidInput {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Errors of the stickslip library.
#[derive(Debug, Error)]
pub enum Error {
    #[error(transparent)]
    Invalid(#[from] InvalidInput),
    #[error("wrong length of {what}: expected {expected}, found {found}")]
    WrongLength {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("Newton diverged at Omega = {omega}: {reason:?} after {iterations} iterations")]
    NewtonDiverged {
        omega: f64,
        reason: StopReason,
        iterations: usize,
    },
    #[error("case file {path}: {message}")]
    CaseFile { path: String, message: String },
    #[error("backend: {0}")]
    Backend(String),
    #[error("I/O error on {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("rendering {path}: {message}")]
    Render { path: String, message: String },
    /// A time integration could not be continued (a step failed, or the events stalled).
    #[error("time integration at Omega = {omega}: {source}")]
    TimeIntegration {
        omega: f64,
        #[source]
        source: crate::integrate::drivers::DriverError,
    },
    /// The real Schur form (the eigensolvers' fallback) did not converge.
    #[error("Schur decomposition of a {size}x{size} matrix did not converge")]
    SchurNotConverged { size: usize },
    /// Hill's method found fewer distinct candidates than the system has exponents.
    #[error("Hill's method at Omega = {omega}: only {found} of {expected} physical exponents could be identified")]
    HillExponentsMissing {
        omega: f64,
        found: usize,
        expected: usize,
    },
    /// Hill's selection fails Liouville's identity: the truncation does not resolve the spectrum.
    #[error("Hill's method at Omega = {omega}: the spectrum is not resolved with {harmonics} harmonics (Liouville's identity fails by {liouville_error:.3e})")]
    HillUnresolved {
        omega: f64,
        harmonics: usize,
        liouville_error: f64,
    },
    /// A method written for one friction element was given a model with another number.
    #[error("{method} handles one friction element; the model has {found}")]
    FrictionElements { method: &'static str, found: usize },
    #[error("{0}")]
    Other(String),
}

impl Error {
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

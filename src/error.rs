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

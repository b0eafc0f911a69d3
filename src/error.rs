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
    /// The kebab-case name, as written in reports (the same spelling serde uses).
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
    /// The error for `field` = `value`, with `allowed` saying what would be accepted.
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
    /// An input that validation rejected (see [`InvalidInput`]).
    #[error(transparent)]
    Invalid(#[from] InvalidInput),
    /// Floquet multipliers asked of an orbit with exact Coulomb friction: its flow is
    /// non-smooth (saltation at every stick/slip transition), which neither Hill's matrix of
    /// the projected Jacobian nor the smooth monodromy integration resolves; `stable` is left
    /// empty (not located) rather than guessed.
    #[error(
        "{what}: Floquet multipliers are not located for exact Coulomb friction (a non-smooth orbit; use a smoothed law, --friction tanh, for stability)"
    )]
    ExactFrictionStability {
        /// What was asked.
        what: &'static str,
    },
    /// A vector or batch given to a solver, evaluator or writer has the wrong length.
    #[error("wrong length of {what}: expected {expected}, found {found}")]
    WrongLength {
        /// Which argument (`guesses`, `points`, ...).
        what: &'static str,
        /// The length the call needs.
        expected: usize,
        /// The length it was given.
        found: usize,
    },
    /// Newton's method (eq. 29) did not converge at a point where a solution is required.
    #[error("Newton diverged at Omega = {omega}: {reason:?} after {iterations} iterations")]
    NewtonDiverged {
        /// Ω of the point, the dimensionless excitation frequency (eq. 2i).
        omega: f64,
        /// Why the iteration stopped.
        reason: StopReason,
        /// The iterations spent before it stopped.
        iterations: usize,
    },
    /// A case file (TOML) could not be read or parsed.
    #[error("case file {path}: {message}")]
    CaseFile {
        /// The case file's path.
        path: String,
        /// The reader's or the TOML parser's message.
        message: String,
    },
    /// A result file given to read (`plot`'s CSV, an .npy) that is not one stickslip wrote,
    /// or lacks what is asked of it (exit code 2).
    #[error("{path}: {message}")]
    ResultFile {
        /// The file's path.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// The evaluation backend failed (no device, a device lost, a shader or buffer error).
    #[error("backend: {0}")]
    Backend(String),
    /// Reading or writing a file failed.
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file or directory concerned.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising or parsing JSON (a report, a cached result) failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// Drawing or encoding a plot failed.
    #[error("rendering {path}: {message}")]
    Render {
        /// The image being drawn.
        path: String,
        /// The plotting or encoding library's message.
        message: String,
    },
    /// A time integration could not be continued (a step failed, or the events stalled).
    #[error("time integration at Omega = {omega}: {source}")]
    TimeIntegration {
        /// Ω of the run, the dimensionless excitation frequency (eq. 2i).
        omega: f64,
        /// What the driver reported.
        #[source]
        source: crate::integrate::drivers::DriverError,
    },
    /// The real Schur form (the eigensolvers' fallback) did not converge.
    #[error("Schur decomposition of a {size}x{size} matrix did not converge")]
    SchurNotConverged {
        /// The order of the matrix.
        size: usize,
    },
    /// Hill's method found fewer distinct candidates than the system has exponents.
    #[error("Hill's method at Omega = {omega}: only {found} of {expected} physical exponents could be identified")]
    HillExponentsMissing {
        /// Ω of the point, the dimensionless excitation frequency (eq. 2i).
        omega: f64,
        /// The distinct candidates found.
        found: usize,
        /// The number of Floquet exponents (the state dimension).
        expected: usize,
    },
    /// Hill's selection fails Liouville's identity: the truncation does not resolve the spectrum.
    #[error("Hill's method at Omega = {omega}: the spectrum is not resolved with {harmonics} harmonics (Liouville's identity fails by {liouville_error:.3e})")]
    HillUnresolved {
        /// Ω of the point, the dimensionless excitation frequency (eq. 2i).
        omega: f64,
        /// The harmonics nh of the Hill truncation.
        harmonics: usize,
        /// |Σ Re λ − (1/T)∫ tr A dτ|, the misfit of Liouville's identity.
        liouville_error: f64,
    },
    /// A method written for one friction element was given a model with another number.
    #[error("{method} handles one friction element; the model has {found}")]
    FrictionElements {
        /// The method's name.
        method: &'static str,
        /// The model's number of friction elements.
        found: usize,
    },
    /// The parallel segments of a branch did not tile its grid (an internal invariant).
    #[error("parallel sweep: a segment over {start}..{end} where one from {due} was due")]
    SegmentGap {
        /// The segment's first grid index.
        start: usize,
        /// One past its last grid index.
        end: usize,
        /// The grid index the next segment had to start at.
        due: usize,
    },
    /// A time integration ended without a periodic steady state where a figure needs one.
    #[error("no periodic steady state within {periods} periods ({periodicity}): not drawn")]
    NotPeriodic {
        /// The periods integrated.
        periods: usize,
        /// What the integration found instead (subharmonic, not settled, ...).
        periodicity: String,
    },
    /// A figure's harmonic-balance point did not converge.
    #[error("{figure}: the MHBM did not converge at Omega = {omega}")]
    FigureNotConverged {
        /// The figure's id (`fig13`, ...).
        figure: String,
        /// Ω, eq. (2i).
        omega: f64,
    },
    /// `validate --strict`: the harmonic balance and the integrations disagree somewhere.
    #[error("validate: {disagree} of {points} points disagree (see {report})")]
    ValidationDisagrees {
        /// Points where they disagree.
        disagree: usize,
        /// Points compared.
        points: usize,
        /// The report that lists them.
        report: String,
    },
    /// An `--out` folder that is not a folder, or cannot be made or written (exit code 2).
    #[error("output folder {path}: {reason}")]
    OutputPath {
        /// The folder, as given (normalised).
        path: String,
        /// Why it cannot be used, and what to give instead.
        reason: String,
    },
    /// Another run holds the `--out` folder's lock (exit code 2).
    #[error("output folder {path} is in use by another stickslip run (pid {pid}); wait for it to end or give another --out")]
    OutputBusy {
        /// The folder.
        path: String,
        /// The holder's pid, as its lock file records it.
        pid: String,
    },
    /// A run that needs more memory or disk than is free, refused before any work (exit 2).
    #[error("{what} needs about {needed} of {resource}, and {free} is free: make the grid smaller (fewer points, lanes or harmonics) or free some")]
    TooLarge {
        /// The run (`sweep of 10000001 points`).
        what: String,
        /// `memory` or `disk space`.
        resource: &'static str,
        /// The estimate.
        needed: String,
        /// What is free.
        free: String,
    },
    /// The run completed and its results are written, but no point converged (exit code 3).
    #[error("{command}: none of the {points} points converged (results written to {path})")]
    NothingConverged {
        /// The command (`sweep`, `atlas`, `harmonics`).
        command: &'static str,
        /// The points solved.
        points: usize,
        /// The output folder.
        path: String,
    },
    /// A thread pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
}

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }
}

/// The library's result type, [`Error`](enum@Error) by default.
pub type Result<T, E = Error> = std::result::Result<T, E>;

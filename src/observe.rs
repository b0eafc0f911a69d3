//! Progress and warnings of long computations, for whoever runs them.
//!
//! The library prints nothing. A computation that takes long (a time integration to a steady
//! state, a validation over many Ω) reports to an [`Observer`] that its caller passes in: the
//! CLI draws progress bars from it, a Rust caller may log, show or ignore it ([`Silent`]).
//! Observers are shared by the threads of a computation, so their methods take `&self`.

/// A unit of work with a known size, as reported to [`Observer::start`].
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// What runs, e.g. "tanh integration Omega = 0.25".
    pub label: String,
    /// How many units of work it has at most.
    pub total: u64,
    /// What a unit is ("period", "Omega").
    pub unit: &'static str,
}

/// Receives the progress and warnings of a computation. Every method has an empty default.
pub trait Observer: Sync {
    /// `task` starts; what follows until [`Observer::finish`] belongs to it.
    fn start(&self, _task: &Task) {}
    /// `units` more units of the task are done; `message` says where it stands.
    fn advance(&self, _units: u64, _message: &str) {}
    /// The task ended (done, converged early, or failed).
    fn finish(&self) {}
    /// Something worth saying about the run (a method's statistics).
    fn note(&self, _message: &str) {}
    /// Something the caller should know that does not stop the computation.
    fn warning(&self, _message: &str) {}
}

/// The observer that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Observer for Silent {}

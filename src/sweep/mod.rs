//! Sweeps in Ω: continuation strategies over the harmonic balance, all on one
//! [`crate::solver::Solver`].
//!
//! - [`grid`]: the shared grid continuation (the plan of the legs, the robust start, the
//!   [`Tracker`] that takes every continuation step);
//! - [`sequential`]: the paper's sweep, one point after the other;
//! - [`coarse_fine`]: a coarse continuation, then every fine point in batches, replayed to the
//!   sequential sweep's points;
//! - [`parallel`]: the sequential sweep cut into segments on all cores;
//! - [`atlas`]: Ω × a parameter, one continuation per lane, all lanes in one batch per step;
//! - [`arclength`]: pseudo-arclength continuation round folds;
//! - [`scratch`]: sweep points kept on disk while a streamed run goes;
//! - [`strategy`]: the choice among the grid strategies, as `stickslip sweep --strategy` runs it.
//!
//! Strategies compute; they write no file and print nothing. What a caller may want to show
//! (progress, warnings) comes back in their results or through an observer.

pub mod arclength;
pub mod atlas;
pub mod coarse_fine;
pub mod grid;
pub mod parallel;
pub mod resolve;
pub mod scratch;
pub mod sequential;
pub mod strategy;

pub use grid::{
    continue_branch, continue_branch_into, plan, plan_branches, robust_start, Branch, Direction,
    Leg, PointSink, StartInfo, Step, SweepConfig, SweepPoint, SweepResult, Tracker,
};
pub use parallel::{
    parallel_segments, parallel_segments_into, parallel_segments_with_stats,
    parallel_segments_with_work, NoWork, PointWork, SegmentOptions, SegmentReport,
};
pub use sequential::{sweep, sweep_with_newton, sweep_with_stats};
pub use strategy::{run_strategy, Strategy, StrategyOutcome};

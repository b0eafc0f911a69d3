//! # stickslip
//!
//! Nonlinear frequency response of torsional drivelines whose power flows through a
//! dry-friction path (a torque-converter clutch, a dual-clutch transmission) and of classical
//! friction dampers, by the multi-term harmonic balance method (MHBM) of Duan and Singh
//! (J. Sound Vib., 2005). Equation numbers in this crate are the paper's.
//!
//! ## Data flow
//!
//! ```text
//! case (TOML + flags) --validate--> Params, HbmSettings, OmegaRange     [case, params]
//!         |
//!         v
//! model: each system as R(a) = A·a + M·c(a) − Q (A, M, P per harmonic,    [model]
//!         |   eq. 21, 23, 26) and as state equations z' = F(τ, z) with its
//!         |   friction elements and linearisation; f and ∂f/∂v (eq. 31, 40);
//!         |   a driveline network condensed onto its nf clutches (nf×nf blocks)
//!         v
//! harmonic balance: AFT with rustfft (eq. 22), Δ⁺ as the exact projection, [hbm]
//!         |   the friction Jacobian from the harmonics of ∂f/∂v (fast eq. 27)
//!         v
//! evaluator: residues + ∂f/∂v at the samples, for a batch of points       [eval]
//!         |   CPU twin (rayon, f64) or WGSL kernel (wgpu, f32), one trait
//!         v
//! Newton: batched, backtracking on ‖R‖, eq. (29)-(30); LU on the host     [newton]
//!         v
//! solver: Newton + the evaluator + its f64 twin; polishes device points   [solver]
//!         v
//! sweep: continuation in Ω from pure stick (eq. 33-37): the sequential     [sweep]
//!         |   grid, coarse-fine batches, parallel segments, atlas lanes,
//!         |   pseudo-arclength; no files, no printing (an AtlasSink, observe)
//!         v
//! results: the sweep table, annotations (stick intervals, boundaries,      [results]
//!         |   peaks), stability labels, the sweep.json/atlas.json reports,
//!         |   the atomic and streamed writers
//!         v
//! render: PNG figures from a table plus annotations                        [render]
//! ```
//!
//! Beside the flow: [`analytic`] holds the closed forms (eq. 6, 17-18, 34-36 and Den
//! Hartog's solution); [`stability`] the Floquet multipliers (Hill's method, the monodromy
//! matrix) and the bifurcation labels; [`integrate`] the time integrations of the same model
//! and their comparison with the harmonic balance; [`observe`] the progress and warnings a
//! caller may show; [`reproduce`] the paper's gallery. Models describe equations and never
//! call a solver; the [`eval::Evaluator`] trait is the only place where the backend differs,
//! and the [`solver::Solver`] the only place that decides how a device solution becomes an
//! f64 one. `ARCHITECTURE.md` gives the layers and where each equation lives; the command
//! line (`src/cli`, the binary) parses, calls this library, writes and reports.
//!
//! ## A sweep from Rust
//!
//! The paper's driveline (Table 1), swept down from pure stick over part of its range, then
//! the sweep.csv columns of every point read from the table:
//!
//! ```
//! use stickslip::results::{Column, SweepTable};
//! use stickslip::solver::Solver;
//! use stickslip::sweep::{run_strategy, Direction, Strategy, SweepConfig};
//! use stickslip::{HbmSettings, OmegaRange, Params};
//!
//! let cfg = SweepConfig {
//!     params: Params::default(), // I1 = 10, ζ = 0.02, T_m = 0.5, T_p = 1.5, σ = 50
//!     settings: HbmSettings::default(), // nh = 12, N = 256
//!     range: OmegaRange::new(0.5, 1.0, 0.01)?,
//!     direction: Direction::Auto,
//! };
//! // The CPU backend; `Solver::new` takes any evaluator (`eval::backend::select` for a GPU).
//! let mut solver = Solver::cpu(cfg.settings);
//! let sweep = run_strategy(Strategy::Sequential, &mut solver, &cfg)?.sweep;
//! assert_eq!(sweep.failed(), 0);
//!
//! let table = SweepTable::from_sweep(&sweep, &cfg.params, &cfg.settings);
//! let rms = table.column(Column::D2Rms)?;
//! let (i, peak) = rms
//!     .iter()
//!     .enumerate()
//!     .max_by(|a, b| a.1.total_cmp(b.1))
//!     .expect("points");
//! println!("max d2_rms = {peak:.4} at Omega = {}", table.omega[i]);
//! # Ok::<(), stickslip::Error>(())
//! ```
//!
//! `examples/` has runnable programs for a sweep, an atlas, a time history and a custom plot
//! (`cargo run --release --example sweep`).

#![warn(missing_docs)]

pub mod analytic;
pub mod bytes;
pub mod case;
pub mod error;
pub mod eval;
pub mod hbm;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod newton;
pub mod observe;
pub mod ode;
pub mod params;
pub mod render;
pub mod reproduce;
pub mod results;
pub mod solver;
pub mod stability;
pub mod sweep;

pub use error::{Error, InvalidInput, Result, StopReason};
pub use eval::{cpu::CpuEvaluator, Evaluator, Point};
pub use newton::{Newton, Solution};
pub use params::{FrictionKind, HbmSettings, OmegaRange, Params, System};

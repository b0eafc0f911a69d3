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
//! case (TOML + flags) --validate--> Params, HbmSettings, OmegaRange          [params, cli]
//!         |
//!         v
//! model: a system + a nonlinearity, written as R(a) = A·a + M·c(a) − Q     [model]
//!         |   A, M, P per harmonic (eq. 21, 23, 26); f and ∂f/∂v (eq. 31, 40)
//!         v
//! harmonic balance: AFT with rustfft (eq. 22), Δ⁺ as the exact projection,  [hbm]
//!         |   the friction Jacobian from the harmonics of ∂f/∂v (fast form of eq. 27)
//!         v
//! evaluator: residues + ∂f/∂v at the samples, for a batch of points          [eval]
//!         |   CPU twin (rayon, f64) or WGSL kernels (wgpu, f32) behind one trait
//!         v
//! Newton: batched, backtracking on ‖R‖, eq. (29)-(30); LU on the host        [newton]
//!         v
//! sweep: continuation in Ω from pure stick (eq. 33-37), both directions      [sweep]
//!         |   grid or pseudo-arclength; one sweep cut into segments on all cores
//!         |   (a reduced-harmonic scout finds each start, checked against the sweep)
//!         v
//! stability: Floquet multipliers by Hill's method (eigenvalues by Hessenberg  [stability]
//!         |   QR, the smallest matrix that holds ∂f/∂v), or the monodromy matrix
//!         v
//! results: the sweep.csv columns, JSON, atomic writers                       [results]
//!         v
//! render: PNG response maps                                                  [render]
//! ```
//!
//! Beside the flow and reading from it: [`analytic`] holds the closed forms (eq. 6, 17-18,
//! 34-36 and Den Hartog's solution). Models describe equations and never call a solver; the
//! [`eval::Evaluator`] trait is the only place where the backend differs.

pub mod analytic;
pub mod case;
pub mod error;
pub mod eval;
pub mod hbm;
pub mod integrate;
pub mod linalg;
pub mod model;
pub mod newton;
pub mod observe;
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

//! Results: the per-point columns, peaks and their classification, and the writers.

pub mod atlas_files;
pub mod npy;
pub mod peaks;
pub mod summary;
pub mod write;

pub use summary::{Summary, Waveforms};

//! Results: the table of a sweep (the sweep.csv columns), what its plots mark (stick
//! intervals, boundaries, peaks per branch, bifurcation labels), the stability of a sweep, the
//! sweep.json report, and the writers.

pub mod annotations;
pub mod atlas_files;
pub mod budget;
pub mod driveline;
pub mod grid_stream;
pub mod harmonic_map;
pub mod npy;
pub mod outdir;
pub mod peaks;
pub mod report;
pub mod spill;
pub mod stability;
pub mod summary;
pub mod table;
pub mod write;

pub use crate::stability::labels::{Label, LabelKind};
pub use annotations::{Annotations, SpecialPoint};
pub use report::{arclength_outputs, grid_outputs, Provenance, SweepOutputs, SweepReport};
pub use summary::{Summary, Waveforms};
pub use table::{Column, Signal, SweepTable};

//! The CPU backend: the Rust twin of each WGSL kernel, run over a batch with rayon.
//! It never needs a wgpu device.

pub mod residue;

use super::{BackendInfo, Batch, Evaluation, Evaluator};
use crate::error::Result;
use crate::hbm::aft::Aft;
use rayon::prelude::*;
pub use residue::{residue, ResidueScratch};

/// Below this many points a batch runs on the calling thread: rayon's hand-off costs more
/// than a point of work (a few µs).
const PARALLEL_THRESHOLD: usize = 8;

/// Evaluates batches in f64 on the host.
pub struct CpuEvaluator {
    aft: Aft,
    scratch: ResidueScratch,
    parallel: bool,
}

impl CpuEvaluator {
    /// An evaluator for N = `samples` and nh = `harmonics`, parallel over the points of a batch
    /// (a batch with other settings re-plans it).
    pub fn new(samples: usize, harmonics: usize) -> CpuEvaluator {
        let aft = Aft::new(samples);
        let scratch = ResidueScratch::new(&aft, harmonics);
        CpuEvaluator {
            aft,
            scratch,
            parallel: true,
        }
    }

    /// Runs every batch on the calling thread (for the single-thread benchmarks, or when the
    /// caller already parallelises over batches).
    pub fn sequential(mut self) -> Self {
        self.parallel = false;
        self
    }
}

impl Evaluator for CpuEvaluator {
    fn info(&self) -> BackendInfo {
        BackendInfo {
            kind: "cpu".into(),
            name: super::cpu_model(),
            api: if self.parallel {
                format!("rayon ({} threads)", rayon::current_num_threads())
            } else {
                "single thread".into()
            },
            driver: "-".into(),
            precision: "f64".into(),
        }
    }

    fn evaluate(&mut self, batch: &Batch, out: &mut Evaluation) -> Result<()> {
        let settings = batch.settings;
        let dim = settings.n_coeffs();
        let n = settings.slopes_len();
        if settings.samples != self.aft.samples || self.scratch.harmonics != settings.harmonics {
            self.aft = Aft::new(settings.samples);
            self.scratch = ResidueScratch::new(&self.aft, settings.harmonics);
        }
        batch.check_lengths()?;
        out.resize(batch.len(), settings);
        if !self.parallel || batch.len() < PARALLEL_THRESHOLD {
            for i in 0..batch.len() {
                residue(
                    &batch.ops[i],
                    &self.aft,
                    &batch.coeffs[i * dim..(i + 1) * dim],
                    &mut self.scratch,
                    &mut out.residues[i * dim..(i + 1) * dim],
                    &mut out.slopes[i * n..(i + 1) * n],
                );
            }
        } else {
            let aft = &self.aft;
            let nh = settings.harmonics;
            out.residues
                .par_chunks_mut(dim)
                .zip(out.slopes.par_chunks_mut(n))
                .enumerate()
                .for_each_init(
                    || ResidueScratch::new(aft, nh),
                    |ws, (i, (r, g))| {
                        residue(
                            &batch.ops[i],
                            aft,
                            &batch.coeffs[i * dim..(i + 1) * dim],
                            ws,
                            r,
                            g,
                        )
                    },
                );
        }
        Ok(())
    }
}

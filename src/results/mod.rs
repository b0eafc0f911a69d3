//! Results: the table of a sweep (the sweep.csv columns), what its plots mark (stick
//! intervals, boundaries, peaks per branch, bifurcation labels), the stability of a sweep, the
//! sweep.json report, and the writers.

pub mod annotations;
pub mod arclength_stream;
pub mod atlas_files;
pub mod atlas_merge;
pub mod budget;
pub mod driveline;
pub mod driveline_stream;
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

/// The identity of the running program: a 64-bit hash of its executable's bytes, in hex (or
/// `unknown` where the executable cannot be read). Shards of one atlas must come from one
/// build (two builds of one version may differ in the last bit of a cell), so the atlas's
/// fingerprint records it. A word-wise multiply–xor hash: it only tells builds apart, it is no
/// defence against tampering. Computed once per process.
pub fn build_id() -> &'static str {
    static ID: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    ID.get_or_init(|| {
        use std::io::Read;
        let Some(mut file) = std::env::current_exe()
            .ok()
            .and_then(|p| std::fs::File::open(p).ok())
        else {
            return "unknown".to_string();
        };
        // Streamed in 1 MiB chunks: the executable is tens of MB, and a merge or a shard
        // should not hold it in memory.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut buf = vec![0u8; 1 << 20];
        let mut len: u64 = 0;
        loop {
            let n = match file.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(_) => return "unknown".to_string(),
            };
            // Chunks are whole 8-byte words except the last read's tail (reads of a regular
            // file fill the buffer until its end).
            let mut words = buf[..n].chunks_exact(8);
            for w in &mut words {
                let x = u64::from_le_bytes(w.try_into().expect("8 bytes"));
                h = (h ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29);
            }
            for &b in words.remainder() {
                h = (h ^ b as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            }
            len += n as u64;
        }
        h ^= len;
        format!("{h:016x}")
    })
}

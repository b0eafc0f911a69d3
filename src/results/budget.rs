//! Limits before work: what a run will hold in memory and write to disk, estimated from its
//! size and checked against what the machine has free, so that a run too large is refused at
//! once (exit code 2) with its estimate instead of failing hours in, or filling the disk.

use crate::error::{Error, Result};
use crate::params::HbmSettings;
use std::path::Path;

/// Bytes a sweep that holds its points until it writes keeps per Ω point (the library's calls
/// that return a whole result; an atlas lane): the solution, its summary and the table row as
/// text. Measured at nh = 12 and one interface: about 3.9 kB; this
/// grows with the unknowns and stays above it. Also what a point of a streamed run's window or
/// chunk takes.
pub fn point_memory(settings: &HbmSettings) -> u64 {
    4096 + 256 * settings.n_coeffs() as u64
}

/// Bytes a streamed grid sweep (`sweep`, the sequential strategy) keeps per point beyond its
/// window ([`crate::results::grid_stream`]): with `plots`, the figure columns (omega, the d1p
/// and d2 extremes and means, d2_rms, the stick fraction, |b_0|..|b_nh|: nh + 11 numbers) as
/// f64 and the row's branch, counted twice for the copies the plots make of their curves;
/// without, omega, d2_rms and the branch (for the peaks).
pub fn streamed_point_memory(settings: &HbmSettings, plots: bool) -> u64 {
    if plots {
        2 * (8 * (settings.harmonics as u64 + 11) + 48)
    } else {
        96
    }
}

/// Bytes a streamed driveline sweep ([`crate::results::driveline_stream`]) keeps per point
/// beyond its window: with `plots`, the slim row the maps draw (Ω, rpm, the flags, per clutch
/// its six numbers, per spring its two twist rms, and the row's three list headers and
/// allocations), counted twice for the copies the plots make of their curves; without,
/// nothing (the counts are scalars; failed points go to a scratch file).
pub fn streamed_driveline_point_memory(clutches: usize, springs: usize, plots: bool) -> u64 {
    if plots {
        2 * (192 + 48 * clutches as u64 + 64 * springs as u64)
    } else {
        0
    }
}

/// The fixed memory of a streamed run: `window` points held whole at [`point_memory`] each (a
/// grid sweep's window, a harmonic map's chunk).
pub fn window_memory(settings: &HbmSettings, window: usize) -> u64 {
    window as u64 * point_memory(settings)
}

/// Bytes of memory a point of `--strategy segments` costs while it waits in its segment's
/// scratch file ([`crate::sweep::scratch::PointFile`]): its 8-byte offset, counted twice for the
/// offsets' vector growing by doubling.
pub const SCRATCH_POINT_MEMORY: u64 = 16;

/// Bytes of disk a point of `--strategy segments` takes in its segment's scratch file while
/// its branch runs: every field as its bits (Ω, the coefficients, Newton's counters and
/// residuals: 8 bytes each) and a few flag bytes. (Counted for every point of both legs, an
/// upper bound: a leg's files are removed before the next leg's are written.) The same for an
/// alternate or primary solution a coarse-fine map keeps in scratch files where it is
/// multi-valued (`harmonics`, `--strategy coarse-fine`: counted as one a grid point).
pub fn scratch_point_disk(settings: &HbmSettings) -> u64 {
    8 * settings.n_coeffs() as u64 + 64
}

/// The memory `--strategy segments` holds per branch beyond its points in scratch files, on
/// `threads` workers: per segment, its first three points (compared with the check of the one
/// before), the three check points past its end and its continuation's state (three
/// solutions), nine points at [`point_memory`]; the segments are the planned ones (one per
/// thread) and the tails that idle workers take, a few per thread: counted four per thread.
pub fn segments_memory(settings: &HbmSettings, threads: usize) -> u64 {
    4 * threads.max(1) as u64 * 9 * point_memory(settings)
}

/// Bytes a chunked harmonic map keeps per fine point beyond its chunk: its share of the
/// coarse continuation's solutions (one in `coarse_factor`, with the probes' up to three per
/// coarse point), two flags, and where the grid is multi-valued the probes' jobs (up to
/// four a point, 24 bytes each) and the in-memory index of the alternate and primary
/// solutions that wait in scratch files (`sweep::scratch::IndexedPoints`, about 30 bytes a
/// solution): measured about 185 bytes per alternate, counted here as 192 at every point.
pub fn harmonics_point_memory(settings: &HbmSettings, coarse_factor: usize) -> u64 {
    let solution = 8 * settings.n_coeffs() as u64 + 128;
    3 * solution / coarse_factor.max(1) as u64 + 2 + 192
}

/// Bytes written per row of `columns` numbers as CSV text (about 24 characters a number) and
/// once more as binary or JSON beside it.
pub fn row_disk(columns: usize) -> u64 {
    32 * columns as u64
}

/// Refuses a run that needs more than is free: `memory` bytes of memory and `disk` bytes in
/// the file system of `out` (or the nearest folder above it that exists). Where the free
/// amount cannot be read, that check is skipped. `what` names the run in the message.
pub fn check(what: &str, memory: u64, disk: u64, out: &Path) -> Result<()> {
    if let Some(free) = available_memory() {
        if memory > free {
            return Err(too_large(what, "memory", memory, free));
        }
    }
    if let Some(free) = available_disk(out) {
        if disk > free {
            return Err(too_large(what, "disk space", disk, free));
        }
    }
    Ok(())
}

fn too_large(what: &str, resource: &'static str, needed: u64, free: u64) -> Error {
    Error::TooLarge {
        what: what.to_string(),
        resource,
        needed: human(needed),
        free: human(free),
    }
}

/// `bytes` as "3.2 GB".
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.0} kB", (b / 1e3).ceil())
    }
}

/// MemAvailable of /proc/meminfo, in bytes.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The bytes an unprivileged process may still write in the file system of `path` (statvfs).
fn available_disk(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let mut p = crate::results::outdir::normalise(path);
    while !p.exists() {
        if !p.pop() || p.as_os_str().is_empty() {
            p = std::path::PathBuf::from(".");
            break;
        }
    }
    let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
    // SAFETY: statvfs writes into the zeroed struct it is given; `c` is a valid C string.
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::statvfs(c.as_ptr(), &mut st) };
    if rc != 0 {
        return None;
    }
    Some((st.f_bavail as u64).saturating_mul(st.f_frsize as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_larger_than_the_machine_is_refused_with_its_estimate() {
        let t = tempfile::tempdir().unwrap();
        let e = check("test", u64::MAX / 2, 0, t.path()).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("memory") && text.contains("GB"), "{text}");
        let e = check("test", 0, u64::MAX / 2, &t.path().join("not/yet")).unwrap_err();
        assert!(e.to_string().contains("disk space"), "{e}");
        check("test", 1, 1, t.path()).unwrap();
    }
}

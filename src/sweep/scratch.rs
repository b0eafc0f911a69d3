//! Grid sweep points kept on disk while a streamed run goes: the segments of
//! `--strategy segments` before they are put in order, and the alternate solutions (and the
//! primary ones the probes compare against) of a multi-valued coarse-fine map. A point is
//! written whole (Ω, branch, coefficients, Newton's counters, as the bits of each f64), so that
//! what reads it back is the point that was written, to the bit ([`crate::bytes`]); in memory each costs the
//! eight bytes of its offset.
//!
//! A [`PointFile`] without a folder holds its points instead: the library's calls that return
//! their points whole use that, the streamed commands give the staging folder.
//!
//! (The arclength store keeps another shape of point, `arclength::store`, and the results
//! layer's `spill` keeps report records, both in the same binary form.)

use super::grid::{Branch, SweepPoint};
use crate::bytes::{Decoder, Encoder};
use crate::error::{Error, Result, StopReason};
use crate::newton::Solution;
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Scratch files made by this process (their names are unique in a staging folder).
static FILES: AtomicUsize = AtomicUsize::new(0);

/// Sweep points by number, in memory or in a scratch file.
#[derive(Debug)]
pub struct PointFile {
    store: Store,
    len: usize,
}

#[derive(Debug)]
enum Store {
    Held(Vec<SweepPoint>),
    Disk(Disk),
}

/// A scratch file and where each point starts in it; removed when dropped.
#[derive(Debug)]
struct Disk {
    path: PathBuf,
    writer: BufWriter<File>,
    /// Byte offset of point k, and of the end after the last.
    offsets: Vec<u64>,
    /// Whether the writer has bytes not yet in the file.
    dirty: bool,
}

impl Drop for Disk {
    fn drop(&mut self) {
        // A scratch file is no part of the result set: gone however the run ends.
        let _ = std::fs::remove_file(&self.path);
    }
}

impl PointFile {
    /// An empty file in `dir` (a run's staging folder), or held in memory where `dir` is
    /// `None`.
    pub fn new(dir: Option<&Path>) -> Result<PointFile> {
        let store = match dir {
            None => Store::Held(Vec::new()),
            Some(dir) => {
                let n = FILES.fetch_add(1, Ordering::Relaxed);
                let path = dir.join(format!(".spill-points-{n}"));
                let file = File::options()
                    .read(true)
                    .write(true)
                    .create_new(true)
                    .open(&path)
                    .map_err(|e| Error::io(&path, e))?;
                Store::Disk(Disk {
                    path,
                    writer: BufWriter::new(file),
                    offsets: vec![0],
                    dirty: false,
                })
            }
        };
        Ok(PointFile { store, len: 0 })
    }

    /// An empty file of the same kind (in memory, or in the same folder).
    pub fn like(&self) -> Result<PointFile> {
        match &self.store {
            Store::Held(_) => PointFile::new(None),
            Store::Disk(d) => PointFile::new(d.path.parent()),
        }
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends a point; returns its number.
    pub fn push(&mut self, p: SweepPoint) -> Result<usize> {
        match &mut self.store {
            Store::Held(v) => v.push(p),
            Store::Disk(d) => {
                let mut bytes = Encoder::with_capacity(8 * p.solution.coeffs.len() + 96);
                encode(&p, &mut bytes);
                d.writer
                    .write_all(bytes.bytes())
                    .map_err(|e| Error::io(&d.path, e))?;
                let end = d.offsets.last().copied().unwrap_or(0) + bytes.bytes().len() as u64;
                d.offsets.push(end);
                d.dirty = true;
            }
        }
        self.len += 1;
        Ok(self.len - 1)
    }

    /// Point `k` (a copy; the file keeps it).
    pub fn get(&mut self, k: usize) -> Result<SweepPoint> {
        match &mut self.store {
            Store::Held(v) => Ok(v[k].clone()),
            Store::Disk(d) => d.read(k),
        }
    }

    /// Every point in the order of `order` (numbers of this file); the file is used up.
    pub fn into_order(self, order: Vec<usize>) -> Result<Points> {
        let store = match self.store {
            Store::Held(v) => {
                let mut slots: Vec<Option<SweepPoint>> = v.into_iter().map(Some).collect();
                let points: Option<Vec<SweepPoint>> =
                    order.iter().map(|&k| slots.get_mut(k)?.take()).collect();
                let points = points.ok_or(Error::WrongLength {
                    what: "the order of scratch points (a number twice or out of range)",
                    expected: slots.len(),
                    found: order.len(),
                })?;
                Read::Held(points.into_iter())
            }
            Store::Disk(d) => Read::Disk {
                disk: d,
                order: order.into_iter(),
            },
        };
        Ok(Points { store })
    }

    /// Every point in the order written; the file is used up.
    pub fn into_points(self) -> Result<Points> {
        let n = self.len;
        self.into_order((0..n).collect())
    }
}

/// Points at indices of a fine grid, any number at an index, kept in a [`PointFile`]: the
/// alternate solutions of a coarse-fine sweep, and the primary solutions its probes compare
/// against. In memory, about 30 bytes a point: the file's offset, a link to the point before
/// at the same index, and a map entry per index that has points (a `BTreeMap` of `Vec`s took
/// about 100).
#[derive(Debug)]
pub struct IndexedPoints {
    file: PointFile,
    /// Per grid index with points: the number of its latest point.
    latest: HashMap<usize, u32>,
    /// Per point: the number of the point added before it at the same index ([`NONE`] for
    /// the first).
    before: Vec<u32>,
}

/// No point before.
const NONE: u32 = u32::MAX;

impl IndexedPoints {
    /// None yet, in a scratch file of `dir` (or held, where `dir` is `None`).
    pub fn new(dir: Option<&Path>) -> Result<IndexedPoints> {
        Ok(IndexedPoints {
            file: PointFile::new(dir)?,
            latest: HashMap::new(),
            before: Vec::new(),
        })
    }

    /// The number of points.
    pub fn len(&self) -> usize {
        self.file.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.file.is_empty()
    }

    /// Adds a point at grid index `i`.
    pub fn push(&mut self, i: usize, p: SweepPoint) -> Result<()> {
        let k = self.file.push(p)?;
        let k = u32::try_from(k).map_err(|_| Error::WrongLength {
            what: "indexed scratch points (at most 2^32 - 1)",
            expected: NONE as usize,
            found: k,
        })?;
        self.before.push(self.latest.insert(i, k).unwrap_or(NONE));
        Ok(())
    }

    /// The numbers of the points at grid index `i`, in the order added.
    fn numbers(&self, i: usize) -> Vec<usize> {
        let mut numbers = Vec::new();
        let mut k = self.latest.get(&i).copied().unwrap_or(NONE);
        while k != NONE {
            numbers.push(k as usize);
            k = self.before[k as usize];
        }
        numbers.reverse();
        numbers
    }

    /// The points at grid index `i`, in the order added.
    pub fn at(&mut self, i: usize) -> Result<Vec<SweepPoint>> {
        self.numbers(i)
            .into_iter()
            .map(|k| self.file.get(k))
            .collect()
    }

    /// Every point by grid index, and at one index in the order added (what a stable sort
    /// by Ω of the points in the order added gives, on an ascending grid); used up.
    pub fn into_sorted(self) -> Result<Points> {
        let mut indices: Vec<usize> = self.latest.keys().copied().collect();
        indices.sort_unstable();
        let order = indices.into_iter().flat_map(|i| self.numbers(i)).collect();
        self.file.into_order(order)
    }
}

impl Disk {
    fn read(&mut self, k: usize) -> Result<SweepPoint> {
        if self.dirty {
            self.writer.flush().map_err(|e| Error::io(&self.path, e))?;
            self.dirty = false;
        }
        let (start, end) = (self.offsets[k], self.offsets[k + 1]);
        let mut bytes = vec![0u8; (end - start) as usize];
        self.writer
            .get_ref()
            .read_exact_at(&mut bytes, start)
            .map_err(|e| Error::io(&self.path, e))?;
        decode(&bytes).ok_or_else(|| {
            Error::io(
                &self.path,
                std::io::Error::new(std::io::ErrorKind::InvalidData, "a point does not decode"),
            )
        })
    }
}

/// The points of a [`PointFile`] being read, in the order asked for.
pub struct Points {
    store: Read,
}

enum Read {
    Held(std::vec::IntoIter<SweepPoint>),
    Disk {
        disk: Disk,
        order: std::vec::IntoIter<usize>,
    },
}

impl Iterator for Points {
    type Item = Result<SweepPoint>;

    fn next(&mut self) -> Option<Self::Item> {
        match &mut self.store {
            Read::Held(v) => v.next().map(Ok),
            Read::Disk { disk, order } => order.next().map(|k| disk.read(k)),
        }
    }
}

const REASONS: [StopReason; 5] = [
    StopReason::Converged,
    StopReason::MaxIterations,
    StopReason::LineSearchFailed,
    StopReason::NonFinite,
    StopReason::SingularJacobian,
];

/// A point's bytes.
fn encode(p: &SweepPoint, out: &mut Encoder) {
    out.f64(p.omega);
    out.bool(matches!(p.branch, Branch::Down));
    out.bool(p.restarted);
    let s = &p.solution;
    out.f64s(&s.coeffs);
    out.usize(s.iterations);
    out.f64(s.residual);
    out.f64(s.step);
    out.u8(REASONS
        .iter()
        .position(|r| *r == s.reason)
        .expect("every reason is listed") as u8);
    match s.device_residual {
        None => out.bool(false),
        Some(r) => {
            out.bool(true);
            out.f64(r);
        }
    }
}

/// Reads the bytes [`encode`] wrote (all of them).
fn decode(bytes: &[u8]) -> Option<SweepPoint> {
    let mut i = Decoder::new(bytes);
    let omega = i.f64()?;
    let branch = if i.bool()? { Branch::Down } else { Branch::Up };
    let restarted = i.bool()?;
    let coeffs = i.f64s()?;
    let iterations = i.usize()?;
    let residual = i.f64()?;
    let step = i.f64()?;
    let reason = *REASONS.get(i.u8()? as usize)?;
    let device_residual = match i.bool()? {
        false => None,
        true => Some(i.f64()?),
    };
    i.is_empty().then_some(SweepPoint {
        omega,
        branch,
        solution: Solution {
            coeffs,
            iterations,
            residual,
            step,
            reason,
            device_residual,
        },
        restarted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(k: usize) -> SweepPoint {
        let x = k as f64;
        SweepPoint {
            omega: 0.1 * x + 1e-17 * x,
            branch: if k % 2 == 0 { Branch::Up } else { Branch::Down },
            solution: Solution {
                coeffs: (0..k % 7).map(|j| (x + j as f64).sin() / 3.0).collect(),
                iterations: k,
                residual: std::f64::consts::PI.powi(-(k as i32)),
                step: -x / 7.0,
                reason: REASONS[k % REASONS.len()],
                device_residual: (k % 3 == 0).then_some(x.sqrt()),
            },
            restarted: k % 4 == 1,
        }
    }

    /// A file in a folder gives back, by number, in order and in any order, the very points a
    /// held one gives (every field, every bit), reads interleaved with writes included.
    #[test]
    fn a_spilled_file_reads_back_as_the_held_one() {
        let t = tempfile::tempdir().unwrap();
        let points: Vec<SweepPoint> = (0..40).map(point).collect();
        for dir in [None, Some(t.path())] {
            let mut f = PointFile::new(dir).unwrap();
            for (k, p) in points.iter().enumerate() {
                assert_eq!(f.push(p.clone()).unwrap(), k);
                // A read between writes sees what was written so far.
                assert_eq!(f.get(k / 2).unwrap(), points[k / 2]);
            }
            assert_eq!(f.len(), points.len());
            let order: Vec<usize> = (0..points.len()).rev().step_by(3).collect();
            let g = {
                let mut g = f.like().unwrap();
                for p in &points {
                    g.push(p.clone()).unwrap();
                }
                g
            };
            let read: Vec<SweepPoint> = f
                .into_order(order.clone())
                .unwrap()
                .map(|p| p.unwrap())
                .collect();
            let want: Vec<SweepPoint> = order.iter().map(|&k| points[k].clone()).collect();
            assert_eq!(read, want);
            let all: Vec<SweepPoint> = g.into_points().unwrap().map(|p| p.unwrap()).collect();
            assert_eq!(all, points);
            let mut by_index = IndexedPoints::new(dir).unwrap();
            let at = |k: usize| (k * 7) % 5;
            for (k, p) in points.iter().enumerate() {
                by_index.push(at(k), p.clone()).unwrap();
            }
            assert_eq!(by_index.len(), points.len());
            let at_3: Vec<SweepPoint> = (0..points.len())
                .filter(|&k| at(k) == 3)
                .map(|k| points[k].clone())
                .collect();
            assert_eq!(by_index.at(3).unwrap(), at_3);
            assert!(by_index.at(9).unwrap().is_empty());
            let mut sorted: Vec<usize> = (0..points.len()).collect();
            sorted.sort_by_key(|&k| at(k));
            let read: Vec<SweepPoint> = by_index
                .into_sorted()
                .unwrap()
                .map(|p| p.unwrap())
                .collect();
            let want: Vec<SweepPoint> = sorted.iter().map(|&k| points[k].clone()).collect();
            assert_eq!(read, want);
        }
        // Dropped: no scratch file is left.
        assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 0);
    }
}

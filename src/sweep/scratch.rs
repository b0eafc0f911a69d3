//! Grid sweep points kept on disk while a streamed run goes: the segments of
//! `--strategy segments` before they are put in order, and the alternate solutions (and the
//! primary ones the probes compare against) of a multi-valued coarse-fine map. A point is
//! written whole (Ω, branch, coefficients, Newton's counters, as the bits of each f64), so that
//! what reads it back is the point that was written, to the bit; in memory each costs the
//! eight bytes of its offset.
//!
//! A [`PointFile`] without a folder holds its points instead: the library's calls that return
//! their points whole use that, the streamed commands give the staging folder.
//!
//! (The arclength store keeps another shape of point, `arclength::store`; the results layer's
//! `spill` keeps report records: the sweep layer may not import it.)

use super::grid::{Branch, SweepPoint};
use crate::error::{Error, Result, StopReason};
use crate::newton::Solution;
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
                let mut bytes = Vec::with_capacity(8 * p.solution.coeffs.len() + 96);
                encode(&p, &mut bytes);
                d.writer
                    .write_all(&bytes)
                    .map_err(|e| Error::io(&d.path, e))?;
                let end = d.offsets.last().copied().unwrap_or(0) + bytes.len() as u64;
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

fn put_f64(out: &mut Vec<u8>, x: f64) {
    out.extend_from_slice(&x.to_bits().to_le_bytes());
}

fn put_usize(out: &mut Vec<u8>, x: usize) {
    out.extend_from_slice(&(x as u64).to_le_bytes());
}

const REASONS: [StopReason; 5] = [
    StopReason::Converged,
    StopReason::MaxIterations,
    StopReason::LineSearchFailed,
    StopReason::NonFinite,
    StopReason::SingularJacobian,
];

/// A point's bytes.
fn encode(p: &SweepPoint, out: &mut Vec<u8>) {
    put_f64(out, p.omega);
    out.push(matches!(p.branch, Branch::Down) as u8);
    out.push(p.restarted as u8);
    let s = &p.solution;
    put_usize(out, s.coeffs.len());
    s.coeffs.iter().for_each(|&x| put_f64(out, x));
    put_usize(out, s.iterations);
    put_f64(out, s.residual);
    put_f64(out, s.step);
    out.push(
        REASONS
            .iter()
            .position(|r| *r == s.reason)
            .expect("every reason is listed") as u8,
    );
    match s.device_residual {
        None => out.push(0),
        Some(r) => {
            out.push(1);
            put_f64(out, r);
        }
    }
}

/// Reads the bytes [`encode`] wrote.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        if self.0.len() < n {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn u8(&mut self) -> Option<u8> {
        Some(self.take(1)?[0])
    }
    fn usize(&mut self) -> Option<usize> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?) as usize)
    }
    fn f64(&mut self) -> Option<f64> {
        Some(f64::from_bits(u64::from_le_bytes(
            self.take(8)?.try_into().ok()?,
        )))
    }
}

fn decode(bytes: &[u8]) -> Option<SweepPoint> {
    let mut i = Input(bytes);
    let omega = i.f64()?;
    let branch = if i.u8()? == 0 {
        Branch::Up
    } else {
        Branch::Down
    };
    let restarted = i.u8()? != 0;
    let n = i.usize()?;
    let coeffs = (0..n).map(|_| i.f64()).collect::<Option<Vec<f64>>>()?;
    let iterations = i.usize()?;
    let residual = i.f64()?;
    let step = i.f64()?;
    let reason = *REASONS.get(i.u8()? as usize)?;
    let device_residual = match i.u8()? {
        0 => None,
        _ => Some(i.f64()?),
    };
    (i.0.is_empty()).then_some(SweepPoint {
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
        }
        // Dropped: no scratch file is left.
        assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 0);
    }
}

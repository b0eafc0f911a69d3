//! The points of a curve while it is traced and finished: all held in memory, or (for a
//! streamed sweep, [`super::arclength_sweep_into`]) all but the last few spilled to a scratch
//! file, and read back in order or reversed. A spilled point is written whole (its
//! coefficients, tangent, slopes and multipliers as the bits of each f64), so that what reads
//! it back computes what the held point would give, to the bit.
//!
//! (The records are written in the crate's binary form, [`crate::bytes`], as the grid points of
//! `sweep::scratch` and the report lists of the results layer's spill are.)

use super::ContinuationPoint;
use crate::bytes::{Decoder, Encoder};
use crate::error::{Error, Result};
use crate::stability::network::{NetworkFloquet, VerdictMethod};
use crate::stability::{Complex, Stability};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Points a spilled store keeps in memory at its end: the walk reads the last two (the secant
/// predictor) and takes the last one back (a step past the range's end, replaced by the point
/// on the end).
const TAIL: usize = 4;

/// Scratch files made by this process (their names are unique in a staging folder).
static FILES: AtomicUsize = AtomicUsize::new(0);

/// A curve's points in order.
pub(super) struct PointStore {
    /// All points (held), or the last [`TAIL`] (spilled).
    held: Vec<ContinuationPoint>,
    spill: Option<SpillFile>,
    len: usize,
}

/// The scratch file of a spilled store; removed when dropped.
struct SpillFile {
    dir: PathBuf,
    path: PathBuf,
    writer: Option<BufWriter<File>>,
    count: usize,
}

impl Drop for SpillFile {
    fn drop(&mut self) {
        // A scratch file is no part of the result set: gone however the run ends.
        self.writer = None;
        let _ = std::fs::remove_file(&self.path);
    }
}

impl SpillFile {
    fn create(dir: &Path) -> Result<SpillFile> {
        let n = FILES.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!(".spill-curve-{n}"));
        let file = File::create(&path).map_err(|e| Error::io(&path, e))?;
        Ok(SpillFile {
            dir: dir.to_path_buf(),
            path,
            writer: Some(BufWriter::new(file)),
            count: 0,
        })
    }

    /// Appends a point: its length, its bytes and its length again (so the file also reads
    /// backwards).
    fn write(&mut self, p: &ContinuationPoint) -> Result<()> {
        let mut bytes =
            Encoder::with_capacity(8 * (p.coeffs.len() + p.tangent.len() + p.slopes.len()) + 256);
        encode(p, &mut bytes);
        let n = (bytes.bytes().len() as u64).to_le_bytes();
        let w = self.writer.as_mut().expect("write before reading");
        w.write_all(&n)
            .and_then(|_| w.write_all(bytes.bytes()))
            .and_then(|_| w.write_all(&n))
            .map_err(|e| Error::io(&self.path, e))?;
        self.count += 1;
        Ok(())
    }

    /// The file, flushed and opened for reading.
    fn reader(&mut self) -> Result<File> {
        if let Some(mut w) = self.writer.take() {
            w.flush().map_err(|e| Error::io(&self.path, e))?;
        }
        File::open(&self.path).map_err(|e| Error::io(&self.path, e))
    }
}

impl PointStore {
    /// A store that holds every point.
    pub(super) fn held() -> PointStore {
        PointStore {
            held: Vec::new(),
            spill: None,
            len: 0,
        }
    }

    /// A store that keeps the last few points and spills the others to a scratch file in
    /// `dir`, or holds them all where `dir` is `None`.
    pub(super) fn new(dir: Option<&Path>) -> Result<PointStore> {
        Ok(PointStore {
            held: Vec::new(),
            spill: dir.map(SpillFile::create).transpose()?,
            len: 0,
        })
    }

    /// An empty store of the same kind (held, or spilled to the same folder).
    pub(super) fn like(&self) -> Result<PointStore> {
        PointStore::new(self.spill.as_ref().map(|s| s.dir.as_path()))
    }

    /// The number of points.
    pub(super) fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub(super) fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends a point.
    pub(super) fn push(&mut self, p: ContinuationPoint) -> Result<()> {
        self.held.push(p);
        self.len += 1;
        if let Some(spill) = &mut self.spill {
            if self.held.len() > TAIL {
                let front = self.held.remove(0);
                spill.write(&front)?;
            }
        }
        Ok(())
    }

    /// The last point.
    pub(super) fn last(&self) -> Option<&ContinuationPoint> {
        self.held.last()
    }

    /// The point before the last.
    pub(super) fn before_last(&self) -> Option<&ContinuationPoint> {
        self.held.len().checked_sub(2).map(|i| &self.held[i])
    }

    /// Takes the last point back.
    pub(super) fn pop(&mut self) -> Option<ContinuationPoint> {
        let p = self.held.pop()?;
        self.len -= 1;
        Some(p)
    }

    /// Every point, in order (`reverse`: last first); the store is used up.
    pub(super) fn into_points(mut self, reverse: bool) -> Result<Points> {
        let held = std::mem::take(&mut self.held);
        let file = match self.spill.take() {
            Some(mut spill) => {
                let mut f = spill.reader()?;
                let end = f
                    .seek(SeekFrom::End(0))
                    .map_err(|e| Error::io(&spill.path, e))?;
                if !reverse {
                    f.seek(SeekFrom::Start(0))
                        .map_err(|e| Error::io(&spill.path, e))?;
                }
                Some(FileRead {
                    left: spill.count,
                    reader: BufReader::new(f),
                    position: end,
                    spill,
                })
            }
            None => None,
        };
        Ok(Points {
            held: held.into_iter(),
            file,
            reverse,
            len: self.len,
        })
    }
}

/// The points of a store being read.
pub(super) struct Points {
    held: std::vec::IntoIter<ContinuationPoint>,
    file: Option<FileRead>,
    reverse: bool,
    len: usize,
}

struct FileRead {
    spill: SpillFile,
    reader: BufReader<File>,
    left: usize,
    /// Reading backwards: the byte after the next record to read.
    position: u64,
}

impl FileRead {
    fn next(&mut self, reverse: bool) -> Result<Option<ContinuationPoint>> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        let path = self.spill.path.clone();
        let io = |e| Error::io(&path, e);
        let mut n = [0u8; 8];
        if reverse {
            self.reader
                .seek(SeekFrom::Start(self.position - 8))
                .map_err(io)?;
            self.reader.read_exact(&mut n).map_err(io)?;
            let len = u64::from_le_bytes(n);
            self.position -= 16 + len;
            self.reader
                .seek(SeekFrom::Start(self.position + 8))
                .map_err(io)?;
            let mut bytes = vec![0u8; len as usize];
            self.reader.read_exact(&mut bytes).map_err(io)?;
            return decode(&bytes).map(Some).ok_or_else(|| corrupt(&path));
        }
        self.reader.read_exact(&mut n).map_err(io)?;
        let mut bytes = vec![0u8; u64::from_le_bytes(n) as usize];
        self.reader.read_exact(&mut bytes).map_err(io)?;
        self.reader.read_exact(&mut n).map_err(io)?;
        decode(&bytes).map(Some).ok_or_else(|| corrupt(&path))
    }
}

fn corrupt(path: &Path) -> Error {
    Error::io(
        path,
        std::io::Error::new(std::io::ErrorKind::InvalidData, "a point does not decode"),
    )
}

impl Points {
    /// The number of points (read or not).
    pub(super) fn len(&self) -> usize {
        self.len
    }
}

impl Iterator for Points {
    type Item = Result<ContinuationPoint>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.reverse {
            if let Some(p) = self.held.next_back() {
                return Some(Ok(p));
            }
        }
        if let Some(f) = &mut self.file {
            match f.next(self.reverse) {
                Ok(Some(p)) => return Some(Ok(p)),
                Ok(None) => self.file = None,
                Err(e) => {
                    self.file = None;
                    return Some(Err(e));
                }
            }
        }
        if self.reverse {
            None
        } else {
            self.held.next().map(Ok)
        }
    }
}

fn put_complex(out: &mut Encoder, xs: &[Complex]) {
    out.usize(xs.len());
    for c in xs {
        out.f64(c.re);
        out.f64(c.im);
    }
}

fn complex(i: &mut Decoder) -> Option<Vec<Complex>> {
    let n = i.usize()?;
    (0..n)
        .map(|_| {
            Some(Complex {
                re: i.f64()?,
                im: i.f64()?,
            })
        })
        .collect()
}

/// A point's bytes ([`crate::bytes`]).
fn encode(p: &ContinuationPoint, out: &mut Encoder) {
    out.f64(p.omega);
    out.f64(p.s);
    out.f64s(&p.coeffs);
    out.usize(p.iterations);
    out.f64(p.residual);
    out.bool(p.converged);
    out.f64(p.d_omega_ds);
    match &p.stability {
        None => out.bool(false),
        Some(s) => {
            out.bool(true);
            put_complex(out, &s.exponents);
            put_complex(out, &s.multipliers);
            out.f64(s.max_multiplier);
            out.bool(s.stable);
            out.str(s.method);
        }
    }
    match &p.network_floquet {
        None => out.bool(false),
        Some(f) => {
            out.bool(true);
            match f.unstable {
                None => out.bool(false),
                Some(k) => {
                    out.bool(true);
                    out.usize(k);
                }
            }
            out.f64(f.max_multiplier);
            out.u8(match f.method {
                VerdictMethod::EnergyBound => 0,
                VerdictMethod::Monodromy => 1,
                VerdictMethod::EventDrivenMonodromy => 2,
            });
        }
    }
    out.bool(p.refined);
    out.f64s(&p.tangent);
    out.f64(p.det_sign);
    out.f64s(&p.slopes);
}

/// The method names read back, each kept once for the process (there are a handful).
fn intern(name: String) -> &'static str {
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let n: &'static str = Box::leak(name.into_boxed_str());
    names.push(n);
    n
}

fn decode(bytes: &[u8]) -> Option<ContinuationPoint> {
    let mut i = Decoder::new(bytes);
    let omega = i.f64()?;
    let s = i.f64()?;
    let coeffs = i.f64s()?;
    let iterations = i.usize()?;
    let residual = i.f64()?;
    let converged = i.bool()?;
    let d_omega_ds = i.f64()?;
    let stability = match i.bool()? {
        false => None,
        true => Some(Stability {
            exponents: complex(&mut i)?,
            multipliers: complex(&mut i)?,
            max_multiplier: i.f64()?,
            stable: i.bool()?,
            method: intern(i.string()?),
        }),
    };
    let network_floquet = match i.bool()? {
        false => None,
        true => Some(NetworkFloquet {
            unstable: match i.bool()? {
                false => None,
                true => Some(i.usize()?),
            },
            max_multiplier: i.f64()?,
            method: match i.u8()? {
                0 => VerdictMethod::EnergyBound,
                1 => VerdictMethod::Monodromy,
                _ => VerdictMethod::EventDrivenMonodromy,
            },
        }),
    };
    Some(ContinuationPoint {
        omega,
        s,
        coeffs,
        iterations,
        residual,
        converged,
        d_omega_ds,
        stability,
        network_floquet,
        refined: i.bool()?,
        tangent: i.f64s()?,
        det_sign: i.f64()?,
        slopes: i.f64s()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(k: usize) -> ContinuationPoint {
        let x = k as f64;
        ContinuationPoint {
            omega: 0.1 * x + 1e-17,
            s: std::f64::consts::PI * x,
            coeffs: vec![x, -x / 3.0, f64::NAN],
            iterations: k,
            residual: 1e-13 * x,
            converged: true,
            d_omega_ds: if k % 2 == 0 { -0.0 } else { 0.5 },
            stability: (k % 3 == 0).then(|| Stability {
                exponents: vec![Complex { re: -x, im: 0.25 }],
                multipliers: vec![Complex { re: 0.9, im: -0.1 }],
                max_multiplier: 0.9055,
                stable: true,
                method: "hill",
            }),
            network_floquet: (k % 3 == 1).then_some(NetworkFloquet {
                unstable: (k % 2 == 0).then_some(k),
                max_multiplier: 1.5,
                method: VerdictMethod::Monodromy,
            }),
            refined: k % 5 == 0,
            tangent: vec![1.0 / (x + 1.0); 4],
            det_sign: -1.0,
            slopes: (0..16).map(|j| (j as f64 * x).sin()).collect(),
        }
    }

    /// A spilled store reads back every point exactly, in order and reversed, with the walk's
    /// view of its end (the last two, the last taken back) as a held store gives it; its
    /// scratch files are gone once read.
    #[test]
    fn a_spilled_store_reads_back_as_the_held_one() {
        let t = tempfile::tempdir().unwrap();
        for n in [0, 1, 3, TAIL, TAIL + 1, 40] {
            for reverse in [false, true] {
                let mut held = PointStore::held();
                let mut spilled = PointStore::new(Some(t.path())).unwrap();
                for k in 0..n {
                    held.push(point(k)).unwrap();
                    spilled.push(point(k)).unwrap();
                    assert_eq!(
                        format!("{:?}", held.last()),
                        format!("{:?}", spilled.last())
                    );
                    assert_eq!(
                        format!("{:?}", held.before_last()),
                        format!("{:?}", spilled.before_last())
                    );
                }
                if n > 2 {
                    assert_eq!(format!("{:?}", held.pop()), format!("{:?}", spilled.pop()));
                    held.push(point(99)).unwrap();
                    spilled.push(point(99)).unwrap();
                }
                assert_eq!(held.len(), spilled.len());
                let a: Vec<_> = held.into_points(reverse).unwrap().collect();
                let b: Vec<_> = spilled.into_points(reverse).unwrap().collect();
                assert_eq!(a.len(), b.len());
                for (x, y) in a.into_iter().zip(b) {
                    // Debug prints every f64 exactly (NaN included, unlike ==).
                    assert_eq!(format!("{:?}", x.unwrap()), format!("{:?}", y.unwrap()));
                }
            }
        }
        assert_eq!(std::fs::read_dir(t.path()).unwrap().count(), 0);
    }
}

//! Lists that grow with a run's points (failed points, device residuals, per-point stability)
//! kept on disk while the run streams its rows, and serialised back from there into the
//! report at its end: the report's bytes are those of the list held in memory, and the memory
//! is a record's, whatever the number of points.
//!
//! A record is written in the crate's small binary form ([`crate::bytes`]: f64 as its bits, so
//! every number reads back exactly).

use crate::error::{Error, Result};
use serde::ser::{Error as _, SerializeSeq};
use serde::{Serialize, Serializer};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// A type a [`Spill`] can hold: written to and read back from bytes, exactly.
pub trait Record: Sized {
    /// Appends the record's bytes to `out`.
    fn encode(&self, out: &mut Encoder);
    /// Reads a record back from the bytes [`Record::encode`] wrote.
    fn decode(input: &mut Decoder) -> Option<Self>;
}

pub use crate::bytes::{Decoder, Encoder};

/// Records of one type appended to a file while a run goes, read back in order when the
/// report is serialised.
#[derive(Debug)]
pub struct Spill<T> {
    path: PathBuf,
    file: Option<BufWriter<File>>,
    len: usize,
    buf: Encoder,
    _type: PhantomData<T>,
}

impl<T: Record + Serialize> Spill<T> {
    /// An empty list kept at `path` (a scratch file of the run's staging folder, removed by
    /// [`Spill::remove`] before the set is committed).
    pub fn create(path: &Path) -> Result<Spill<T>> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(Spill {
            path: path.to_path_buf(),
            file: Some(BufWriter::new(file)),
            len: 0,
            buf: Encoder::default(),
            _type: PhantomData,
        })
    }

    /// Appends a record.
    pub fn push(&mut self, record: &T) -> Result<()> {
        self.buf.clear();
        record.encode(&mut self.buf);
        let f = self.file.as_mut().expect("push before finish");
        let n = (self.buf.bytes().len() as u64).to_le_bytes();
        f.write_all(&n)
            .and_then(|_| f.write_all(self.buf.bytes()))
            .map_err(|e| Error::io(&self.path, e))?;
        self.len += 1;
        Ok(())
    }

    /// The number of records.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Flushes the records to the file; afterwards the list can only be read.
    pub fn finish(&mut self) -> Result<()> {
        if let Some(mut f) = self.file.take() {
            f.flush().map_err(|e| Error::io(&self.path, e))?;
        }
        Ok(())
    }

    /// Removes the scratch file.
    pub fn remove(&self) -> Result<()> {
        match std::fs::remove_file(&self.path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(Error::io(&self.path, e)),
        }
    }
}

impl<T> Clone for Spill<T> {
    /// Another reader of the same file (a clone cannot append).
    fn clone(&self) -> Self {
        Spill {
            path: self.path.clone(),
            file: None,
            len: self.len,
            buf: Encoder::default(),
            _type: PhantomData,
        }
    }
}

/// A list of a report: held in memory, or spilled to a scratch file by a streamed run. Both
/// serialise to the same JSON.
#[derive(Debug, Clone)]
pub enum Listed<T> {
    /// In memory.
    Held(Vec<T>),
    /// On disk.
    Spilled(Spill<T>),
}

impl<T: Record + Serialize> Listed<T> {
    /// The number of entries.
    pub fn len(&self) -> usize {
        match self {
            Listed::Held(v) => v.len(),
            Listed::Spilled(s) => s.len(),
        }
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl<T> From<Vec<T>> for Listed<T> {
    fn from(v: Vec<T>) -> Self {
        Listed::Held(v)
    }
}

impl<T: Record + Serialize> Serialize for Listed<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Listed::Held(v) => v.serialize(serializer),
            Listed::Spilled(s) => s.serialize(serializer),
        }
    }
}

impl<T: Record + Serialize> Serialize for Spill<T> {
    /// As the `Vec<T>` of the same records would serialise: one record in memory at a time.
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        let file = File::open(&self.path)
            .map_err(|e| S::Error::custom(format!("{}: {e}", self.path.display())))?;
        let mut reader = BufReader::new(file);
        let mut seq = serializer.serialize_seq(Some(self.len))?;
        let mut bytes = Vec::new();
        for _ in 0..self.len {
            let mut n = [0u8; 8];
            reader
                .read_exact(&mut n)
                .map_err(|e| S::Error::custom(format!("{}: {e}", self.path.display())))?;
            bytes.resize(u64::from_le_bytes(n) as usize, 0);
            reader
                .read_exact(&mut bytes)
                .map_err(|e| S::Error::custom(format!("{}: {e}", self.path.display())))?;
            let record = T::decode(&mut Decoder::new(&bytes)).ok_or_else(|| {
                S::Error::custom(format!("{}: a record does not decode", self.path.display()))
            })?;
            seq.serialize_element(&record)?;
        }
        seq.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize)]
    struct R {
        x: f64,
        name: String,
        n: usize,
        ok: bool,
    }

    impl Record for R {
        fn encode(&self, out: &mut Encoder) {
            out.f64(self.x);
            out.str(&self.name);
            out.usize(self.n);
            out.bool(self.ok);
        }
        fn decode(input: &mut Decoder) -> Option<Self> {
            Some(R {
                x: input.f64()?,
                name: input.string()?,
                n: input.usize()?,
                ok: input.bool()?,
            })
        }
    }

    /// The spilled list serialises to the same JSON as the list held in memory, for numbers
    /// whose shortest form has 17 digits and for the empty list.
    #[test]
    fn a_spilled_list_serialises_as_the_vec_would() {
        let t = tempfile::tempdir().unwrap();
        let records: Vec<R> = (0..50)
            .map(|i| R {
                x: 0.1 * i as f64 + 1e-17 * i as f64 + std::f64::consts::PI.powi(i),
                name: format!("r{i}"),
                n: i as usize,
                ok: i % 3 == 0,
            })
            .collect();
        for n in [0, 1, records.len()] {
            let mut s = Spill::create(&t.path().join(format!("s{n}"))).unwrap();
            for r in &records[..n] {
                s.push(r).unwrap();
            }
            s.finish().unwrap();
            assert_eq!(s.len(), n);
            let held = serde_json::to_string_pretty(&records[..n].to_vec()).unwrap();
            assert_eq!(serde_json::to_string_pretty(&s).unwrap(), held);
            s.remove().unwrap();
        }
    }
}

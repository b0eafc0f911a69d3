//! A small NPY (format version 1.0) writer and reader, so grids load with `numpy.load`.
//!
//! The format (numpy's `format.py`): the magic `\x93NUMPY`, the version bytes `1 0`, a
//! little-endian u16 header length, then an ASCII Python dict
//! `{'descr': '<f8', 'fortran_order': False, 'shape': (rows, cols), }` padded with spaces and
//! a final newline so that the data starts at a multiple of 64 bytes (numpy ≥ 1.9 pads to 64;
//! the spec asks for 16, 64 satisfies both). The data follow in C (row-major) order.
//!
//! The header only depends on the dtype and the shape, so a grid can be written as a stream:
//! the header first (its length is known), then the rows as they are computed.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// The NPY magic string.
const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// Data start at a multiple of this many bytes.
const ALIGN: usize = 64;

/// The element types this crate writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    /// Little-endian f64 (`<f8`).
    F64,
    /// Little-endian u32 (`<u4`), for iteration counts.
    U32,
    /// One byte per value, 0 or 1 (`|b1`, numpy's bool).
    Bool,
    /// One signed byte per value (`|i1`), for the atlas's `stable`: 1, 0 or -1 (undecided).
    I8,
}

impl Dtype {
    /// numpy's `descr` string.
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F64 => "<f8",
            Dtype::U32 => "<u4",
            Dtype::Bool => "|b1",
            Dtype::I8 => "|i1",
        }
    }

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::F64 => 8,
            Dtype::U32 => 4,
            Dtype::Bool | Dtype::I8 => 1,
        }
    }

    fn from_descr(s: &str) -> Option<Dtype> {
        match s {
            "<f8" => Some(Dtype::F64),
            "<u4" => Some(Dtype::U32),
            "|b1" => Some(Dtype::Bool),
            "|i1" => Some(Dtype::I8),
            _ => None,
        }
    }
}

/// The complete header (magic to the final newline) of a C-ordered array.
pub fn header(dtype: Dtype, shape: &[usize]) -> Vec<u8> {
    let shape_text = match shape.len() {
        // A one-element tuple needs its trailing comma in Python.
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        dtype.descr(),
        shape_text
    );
    // 10 bytes of preamble: magic (6), version (2), header length (2); + 1 for the newline.
    let unpadded = 10 + dict.len() + 1;
    let pad = (ALIGN - unpadded % ALIGN) % ALIGN;
    dict.extend(std::iter::repeat_n(' ', pad));
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Appends f64 values in the NPY byte order (little-endian).
pub fn push_f64(out: &mut Vec<u8>, values: impl IntoIterator<Item = f64>) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// A whole f64 array as NPY bytes (header + data).
pub fn encode_f64(shape: &[usize], data: &[f64]) -> Result<Vec<u8>> {
    check_len(shape, data.len())?;
    let mut out = header(Dtype::F64, shape);
    out.reserve(data.len() * 8);
    push_f64(&mut out, data.iter().copied());
    Ok(out)
}

fn check_len(shape: &[usize], len: usize) -> Result<()> {
    let expected: usize = shape.iter().product();
    if expected != len {
        return Err(Error::WrongLength {
            what: "NPY data for its shape",
            expected,
            found: len,
        });
    }
    Ok(())
}

/// Writes a whole f64 array atomically.
pub fn write_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<()> {
    super::write::write_atomic(path, &encode_f64(shape, data)?)
}

/// An array read back from an NPY file (values widened to f64).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    /// The element type the file stores.
    pub dtype: Dtype,
    /// The array's dimensions, C order.
    pub shape: Vec<usize>,
    /// The values in C order, widened to f64 (bool as 0/1).
    pub data: Vec<f64>,
    /// The header's length in bytes, magic included (a multiple of 64 for our files).
    pub header_len: usize,
}

/// Parses NPY v1 bytes written by this crate (C order, the dtypes of [`Dtype`]).
pub fn parse(bytes: &[u8]) -> std::result::Result<NpyArray, String> {
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not an NPY file (bad magic)".into());
    }
    if bytes[6] != 1 || bytes[7] != 0 {
        return Err(format!(
            "NPY version {}.{}, expected 1.0",
            bytes[6], bytes[7]
        ));
    }
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header_len = 10 + hlen;
    if bytes.len() < header_len {
        return Err("truncated NPY header".into());
    }
    let dict = std::str::from_utf8(&bytes[10..header_len]).map_err(|e| e.to_string())?;
    if !dict.ends_with('\n') {
        return Err("NPY header does not end with a newline".into());
    }
    let field = |key: &str| -> std::result::Result<&str, String> {
        let k = format!("'{key}': ");
        let at = dict.find(&k).ok_or(format!("NPY header lacks {key}"))? + k.len();
        Ok(&dict[at..])
    };
    let descr = field("descr")?;
    let descr = descr
        .strip_prefix('\'')
        .and_then(|s| s.split('\'').next())
        .ok_or("bad descr")?;
    let dtype = Dtype::from_descr(descr).ok_or(format!("unsupported dtype {descr}"))?;
    if !field("fortran_order")?.starts_with("False") {
        return Err("only C order is supported".into());
    }
    let shape_text = field("shape")?;
    let close = shape_text.find(')').ok_or("bad shape")?;
    let shape: Vec<usize> = shape_text[1..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|e| e.to_string()))
        .collect::<std::result::Result<_, _>>()?;
    let count: usize = shape.iter().product();
    let body = &bytes[header_len..];
    if body.len() != count * dtype.size() {
        return Err(format!(
            "NPY data has {} bytes, the shape {:?} needs {}",
            body.len(),
            shape,
            count * dtype.size()
        ));
    }
    let data = match dtype {
        Dtype::F64 => body
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
        Dtype::U32 => body
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
            .collect(),
        Dtype::Bool => body.iter().map(|&b| b as f64).collect(),
        Dtype::I8 => body.iter().map(|&b| b as i8 as f64).collect(),
    };
    Ok(NpyArray {
        dtype,
        shape,
        data,
        header_len,
    })
}

/// Reads an NPY file written by this crate.
pub fn read(path: &Path) -> Result<NpyArray> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse(&bytes).map_err(|m| Error::ResultFile {
        path: path.display().to_string(),
        message: m,
    })
}

/// A streamed NPY file: the header is written at creation, values are appended in C order.
pub struct NpyStream<W: Write> {
    /// The element type each pushed value is converted to.
    pub dtype: Dtype,
    out: W,
}

impl<W: Write> NpyStream<W> {
    /// Writes the header for `shape` to `out`.
    pub fn new(mut out: W, dtype: Dtype, shape: &[usize]) -> std::io::Result<Self> {
        out.write_all(&header(dtype, shape))?;
        Ok(NpyStream { dtype, out })
    }

    /// Continues a stream whose header (and some data) `out` already holds.
    pub fn resume(out: W, dtype: Dtype) -> Self {
        NpyStream { dtype, out }
    }

    /// Appends one value, converted to the stream's dtype.
    pub fn push(&mut self, v: f64) -> std::io::Result<()> {
        match self.dtype {
            Dtype::F64 => self.out.write_all(&v.to_le_bytes()),
            Dtype::U32 => self.out.write_all(&(v as u32).to_le_bytes()),
            Dtype::Bool => self.out.write_all(&[(v != 0.0) as u8]),
            Dtype::I8 => self.out.write_all(&[v as i8 as u8]),
        }
    }

    /// The underlying writer (to flush or sync it).
    pub fn get_mut(&mut self) -> &mut W {
        &mut self.out
    }

    /// Ends the stream, returning the writer; the file is complete once every value of the
    /// header's shape was pushed.
    pub fn into_inner(self) -> W {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_parses() {
        for shape in [vec![3usize], vec![81, 441], vec![1, 2, 3]] {
            let h = header(Dtype::F64, &shape);
            assert_eq!(h.len() % 64, 0, "data must start on a 64-byte boundary");
            assert_eq!(*h.last().unwrap(), b'\n');
        }
        let data: Vec<f64> = (0..6).map(|i| i as f64 * 0.5 - 1.0).collect();
        let bytes = encode_f64(&[2, 3], &data).unwrap();
        let back = parse(&bytes).unwrap();
        assert_eq!(back.shape, vec![2, 3]);
        assert_eq!(back.data, data);
        assert!(encode_f64(&[2, 2], &data).is_err());
    }

    #[test]
    fn one_dimensional_shape_has_its_comma() {
        let h = header(Dtype::Bool, &[5]);
        let text = String::from_utf8_lossy(&h[10..]).into_owned();
        assert!(text.contains("'shape': (5,)"), "{text}");
        assert!(text.contains("'descr': '|b1'"));
    }
}

//! The small binary form of the records a run keeps in scratch files while it streams (the
//! results layer's report lists, the sweep layer's grid and arclength points): every f64 as
//! its bits, so that it reads back exactly (JSON text would not round-trip every float through
//! serde_json's default parser); counts as u64, flags as a byte, lists and strings length
//! first. One codec for all of them, below every layer that keeps such files.

/// The bytes of one record under construction.
#[derive(Debug, Default)]
pub struct Encoder(Vec<u8>);

impl Encoder {
    /// An empty record of about `capacity` bytes.
    pub fn with_capacity(capacity: usize) -> Encoder {
        Encoder(Vec::with_capacity(capacity))
    }
    /// An f64, exactly (its bits).
    pub fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_bits().to_le_bytes());
    }
    /// A list of f64, length first.
    pub fn f64s(&mut self, xs: &[f64]) {
        self.usize(xs.len());
        xs.iter().for_each(|&x| self.f64(x));
    }
    /// A count or index.
    pub fn usize(&mut self, x: usize) {
        self.0.extend_from_slice(&(x as u64).to_le_bytes());
    }
    /// A flag.
    pub fn bool(&mut self, x: bool) {
        self.0.push(x as u8);
    }
    /// A small tag (an enum's variant).
    pub fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    /// A string, length first.
    pub fn str(&mut self, s: &str) {
        self.usize(s.len());
        self.0.extend_from_slice(s.as_bytes());
    }
    /// The bytes so far.
    pub fn bytes(&self) -> &[u8] {
        &self.0
    }
    /// Forgets the bytes, keeping the allocation (for the next record).
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

/// The bytes of one record being read; each read is `None` where the bytes run out or do
/// not decode.
#[derive(Debug)]
pub struct Decoder<'a>(&'a [u8]);

impl<'a> Decoder<'a> {
    /// Reads `bytes` from their start.
    pub fn new(bytes: &'a [u8]) -> Decoder<'a> {
        Decoder(bytes)
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if self.0.len() < n {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    /// An f64 written by [`Encoder::f64`].
    pub fn f64(&mut self) -> Option<f64> {
        Some(f64::from_bits(u64::from_le_bytes(
            self.take(8)?.try_into().ok()?,
        )))
    }
    /// A list written by [`Encoder::f64s`].
    pub fn f64s(&mut self) -> Option<Vec<f64>> {
        let n = self.usize()?;
        // A corrupt length must not allocate: no more numbers than bytes left.
        if n > self.0.len() / 8 {
            return None;
        }
        (0..n).map(|_| self.f64()).collect()
    }
    /// A count written by [`Encoder::usize`].
    pub fn usize(&mut self) -> Option<usize> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?) as usize)
    }
    /// A flag written by [`Encoder::bool`].
    pub fn bool(&mut self) -> Option<bool> {
        Some(self.take(1)?[0] != 0)
    }
    /// A tag written by [`Encoder::u8`].
    pub fn u8(&mut self) -> Option<u8> {
        Some(self.take(1)?[0])
    }
    /// A string written by [`Encoder::str`].
    pub fn string(&mut self) -> Option<String> {
        let n = self.usize()?;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind reads back as written, to the bit (a NaN's payload, -0.0, the 17-digit
    /// numbers), and a record cut short reads as `None`, never as garbage.
    #[test]
    fn records_read_back_exactly_and_short_ones_do_not_read() {
        let xs = [
            0.1,
            -0.0,
            f64::from_bits(0x7ff8_0000_0000_1234),
            1e-310,
            1.0 / 3.0,
        ];
        let mut e = Encoder::default();
        e.f64s(&xs);
        e.usize(usize::MAX >> 1);
        e.bool(true);
        e.u8(7);
        e.str("Ω up");
        e.f64(std::f64::consts::PI);
        let bytes = e.bytes().to_vec();
        let mut d = Decoder::new(&bytes);
        let back = d.f64s().unwrap();
        assert!(back
            .iter()
            .zip(&xs)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(d.usize(), Some(usize::MAX >> 1));
        assert_eq!(d.bool(), Some(true));
        assert_eq!(d.u8(), Some(7));
        assert_eq!(d.string().as_deref(), Some("Ω up"));
        assert_eq!(d.f64(), Some(std::f64::consts::PI));
        assert!(d.is_empty());
        assert_eq!(d.f64(), None);
        let mut short = Decoder::new(&bytes[..20]);
        assert_eq!(short.f64s(), None);
    }
}

//! A pointer-free, versioned byte encoding for FMU states (`fmi2SerializeFMUstate`): fixed-width
//! little-endian numbers and length-prefixed texts, framed by a header that names the format
//! version and the model's GUID and closed by a checksum, so truncated, corrupted or foreign bytes
//! are refused instead of being read.

use super::ModelError;

/// Marks the start of a serialized state.
const MAGIC: &[u8; 8] = b"CFMUSTv\0";
/// Bumped whenever the layout of any model's state changes.
pub const FORMAT_VERSION: u16 = 1;

/// Appends values to a buffer.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn f64(&mut self, x: f64) {
        self.buf.extend_from_slice(&x.to_bits().to_le_bytes());
    }
    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn i32(&mut self, x: i32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn bool(&mut self, x: bool) {
        self.buf.push(x as u8);
    }
    pub fn opt_f64(&mut self, x: Option<f64>) {
        self.bool(x.is_some());
        self.f64(x.unwrap_or(0.0));
    }
    pub fn str(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.buf.extend_from_slice(s.as_bytes());
    }
}

/// Reads values back, refusing to run past the end.
#[derive(Debug)]
pub struct Reader<'a> {
    bytes: &'a [u8],
}

fn short(what: &str) -> ModelError {
    ModelError(format!("FMU state is truncated (while reading {what})"))
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ModelError> {
        if self.bytes.len() < n {
            return Err(short(what));
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], ModelError> {
        let mut a = [0; N];
        a.copy_from_slice(self.take(N, what)?);
        Ok(a)
    }
    pub fn f64(&mut self, what: &str) -> Result<f64, ModelError> {
        Ok(f64::from_bits(u64::from_le_bytes(self.array(what)?)))
    }
    /// A Real that must be finite (every Real a model keeps is).
    pub fn finite(&mut self, what: &str) -> Result<f64, ModelError> {
        let x = self.f64(what)?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(ModelError(format!("FMU state holds a non-finite {what}")))
        }
    }
    pub fn u32(&mut self, what: &str) -> Result<u32, ModelError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    pub fn i32(&mut self, what: &str) -> Result<i32, ModelError> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }
    pub fn bool(&mut self, what: &str) -> Result<bool, ModelError> {
        match self.take(1, what)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(ModelError(format!(
                "FMU state holds {b} for the flag {what}"
            ))),
        }
    }
    /// An optional Real: a flag, then the value (exactly 0.0 when absent, so bytes round-trip).
    pub fn opt_f64(&mut self, what: &str) -> Result<Option<f64>, ModelError> {
        let some = self.bool(what)?;
        let x = self.f64(what)?;
        if !some && x.to_bits() != 0 {
            return Err(ModelError(format!(
                "FMU state holds a value for the absent {what}"
            )));
        }
        Ok(some.then_some(x))
    }
    pub fn str(&mut self, what: &str) -> Result<&'a str, ModelError> {
        let n = self.u32(what)? as usize;
        let raw = self.take(n, what)?;
        std::str::from_utf8(raw)
            .map_err(|_| ModelError(format!("FMU state holds a non-UTF-8 {what}")))
    }
    /// Whether every byte was read.
    pub fn finished(&self) -> Result<(), ModelError> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(ModelError(format!(
                "FMU state has {} bytes too many",
                self.bytes.len()
            )))
        }
    }
}

/// FNV-1a, 64 bit: cheap and good enough to catch corrupted bytes (not an authenticity check).
fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Frames a payload: magic, version, GUID, payload length, payload, checksum.
pub fn frame(guid: &str, fill: impl FnOnce(&mut Writer)) -> Vec<u8> {
    let mut payload = Writer::default();
    fill(&mut payload);
    let mut w = Writer::default();
    w.buf.extend_from_slice(MAGIC);
    w.buf.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    w.str(guid);
    w.u32(payload.buf.len() as u32);
    w.buf.extend_from_slice(&payload.buf);
    let sum = checksum(&w.buf);
    w.buf.extend_from_slice(&sum.to_le_bytes());
    w.buf
}

/// Checks the frame of `bytes` for `guid` and returns a reader over its payload.
pub fn unframe<'a>(guid: &str, bytes: &'a [u8]) -> Result<Reader<'a>, ModelError> {
    if bytes.len() < MAGIC.len() + 2 + 4 + 4 + 8 {
        return Err(ModelError(format!(
            "FMU state of {} bytes is too short to be one",
            bytes.len()
        )));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    let mut r = Reader { bytes: body };
    if r.take(MAGIC.len(), "magic")? != MAGIC {
        return Err(ModelError(
            "these bytes are not an FMU state of this product".into(),
        ));
    }
    let version = u16::from_le_bytes(r.array("version")?);
    if version != FORMAT_VERSION {
        return Err(ModelError(format!(
            "FMU state format version {version}; this FMU reads version {FORMAT_VERSION}"
        )));
    }
    let owner = r.str("GUID")?;
    if owner != guid {
        return Err(ModelError(format!(
            "FMU state belongs to the FMU with GUID {owner}, not {guid}"
        )));
    }
    let n = r.u32("payload length")? as usize;
    if r.bytes.len() != n {
        return Err(ModelError(format!(
            "FMU state payload is {} bytes, its header says {n}",
            r.bytes.len()
        )));
    }
    let expected = u64::from_le_bytes(sum.try_into().map_err(|_| short("checksum"))?);
    if checksum(body) != expected {
        return Err(ModelError(
            "FMU state is corrupted (checksum mismatch)".into(),
        ));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        frame("{guid}", |w| {
            w.f64(1.5);
            w.str("rise 10us to 60deg");
            w.opt_f64(None);
            w.bool(true);
        })
    }

    #[test]
    fn round_trip() {
        let bytes = sample();
        let mut r = unframe("{guid}", &bytes).unwrap();
        assert_eq!(r.f64("a").unwrap(), 1.5);
        assert_eq!(r.str("b").unwrap(), "rise 10us to 60deg");
        assert_eq!(r.opt_f64("c").unwrap(), None);
        assert!(r.bool("d").unwrap());
        r.finished().unwrap();
    }

    #[test]
    fn truncated_corrupted_and_foreign_bytes_are_refused() {
        let bytes = sample();
        for n in 0..bytes.len() {
            assert!(unframe("{guid}", &bytes[..n]).is_err(), "truncated to {n}");
        }
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x40;
            assert!(unframe("{guid}", &b).is_err(), "byte {i} flipped");
        }
        assert!(unframe("{other}", &bytes).is_err());
    }
}

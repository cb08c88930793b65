//! The portable byte format of a serialised FMU state.
//!
//! Layout (all integers and floats little-endian, floats as their IEEE-754 bit patterns, so a state
//! restores bit for bit on any host):
//! ```text
//! magic  "CLFMUST\0"           8 bytes
//! format version               u16 (FORMAT_VERSION)
//! GUID length, GUID bytes      u16 + UTF-8 (must equal the restoring FMU's GUID)
//! payload length               u32
//! payload                      the layer's fields, then the model binding's fields, in a fixed order
//! CRC-32 of everything before  u32
//! ```
//! Truncated, corrupted (CRC), foreign (magic or GUID) or future (version) bytes are rejected.

pub const MAGIC: &[u8; 8] = b"CLFMUST\0";
pub const FORMAT_VERSION: u16 = 1;

/// Why a byte vector was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct StateError(pub String);

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Appends fields to a payload.
#[derive(Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn opt_f64(&mut self, v: Option<f64>) {
        self.bool(v.is_some());
        self.f64(v.unwrap_or(0.0));
    }

    /// Wraps the payload in the header and checksum.
    pub fn finish(self, guid: &str) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.buf.len() + guid.len() + 24);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(guid.len() as u16).to_le_bytes());
        out.extend_from_slice(guid.as_bytes());
        out.extend_from_slice(&(self.buf.len() as u32).to_le_bytes());
        out.extend_from_slice(&self.buf);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }
}

/// Reads fields back from a payload, failing (never panicking) on truncation.
pub struct Reader<'a> {
    buf: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Checks the envelope and returns a reader over the payload.
    pub fn open(bytes: &'a [u8], guid: &str) -> Result<Reader<'a>, StateError> {
        let err = |m: &str| Err(StateError(m.to_string()));
        if bytes.len() < MAGIC.len() + 2 + 2 + 4 + 4 {
            return err("serialized FMU state is truncated (shorter than its header)");
        }
        if &bytes[..8] != MAGIC {
            return err("serialized FMU state has a foreign format (bad magic)");
        }
        let (body, crc) = bytes.split_at(bytes.len() - 4);
        let mut head = Reader { buf: &body[8..] };
        let version = u16::from_le_bytes(head.take::<2>()?);
        if version != FORMAT_VERSION {
            return Err(StateError(format!(
                "serialized FMU state has format version {version}, this FMU reads version {FORMAT_VERSION}"
            )));
        }
        let guid_len = u16::from_le_bytes(head.take::<2>()?) as usize;
        let stored_guid = head.bytes(guid_len)?;
        let payload_len = u32::from_le_bytes(head.take::<4>()?) as usize;
        if head.buf.len() != payload_len {
            return err("serialized FMU state is truncated or has trailing bytes (length mismatch)");
        }
        let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if crc32fast::hash(body) != crc {
            return err("serialized FMU state is corrupted (CRC mismatch)");
        }
        if stored_guid != guid.as_bytes() {
            return Err(StateError(format!(
                "serialized FMU state belongs to another FMU (GUID {}, expected {guid})",
                String::from_utf8_lossy(stored_guid)
            )));
        }
        Ok(head)
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], StateError> {
        let b = self.bytes(N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(b);
        Ok(out)
    }
    fn bytes(&mut self, n: usize) -> Result<&'a [u8], StateError> {
        if self.buf.len() < n {
            return Err(StateError("serialized FMU state is truncated".into()));
        }
        let (a, b) = self.buf.split_at(n);
        self.buf = b;
        Ok(a)
    }
    pub fn f64(&mut self) -> Result<f64, StateError> {
        Ok(f64::from_bits(u64::from_le_bytes(self.take::<8>()?)))
    }
    pub fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(self.take::<8>()?))
    }
    pub fn u32(&mut self) -> Result<u32, StateError> {
        Ok(u32::from_le_bytes(self.take::<4>()?))
    }
    pub fn i32(&mut self) -> Result<i32, StateError> {
        Ok(i32::from_le_bytes(self.take::<4>()?))
    }
    pub fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.take::<1>()?[0])
    }
    pub fn bool(&mut self) -> Result<bool, StateError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(StateError(format!("serialized FMU state is corrupted (boolean byte {b})"))),
        }
    }
    pub fn opt_f64(&mut self) -> Result<Option<f64>, StateError> {
        let some = self.bool()?;
        let v = self.f64()?;
        Ok(some.then_some(v))
    }
    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.buf.len()
    }
    /// All payload consumed: anything left means the layout does not match.
    pub fn finish(self) -> Result<(), StateError> {
        if self.buf.is_empty() {
            Ok(())
        } else {
            Err(StateError(format!("serialized FMU state has {} unexpected trailing bytes", self.buf.len())))
        }
    }
}

/// A value with a fixed little-endian encoding in the payload.
pub trait Persist: Sized {
    fn put(&self, w: &mut Writer);
    fn get(r: &mut Reader) -> Result<Self, StateError>;
}

macro_rules! persist_via {
    ($($t:ty => $put:ident, $get:ident);* $(;)?) => {
        $(impl Persist for $t {
            fn put(&self, w: &mut Writer) { w.$put(*self) }
            fn get(r: &mut Reader) -> Result<Self, StateError> { r.$get() }
        })*
    };
}
persist_via!(f64 => f64, f64; u64 => u64, u64; u32 => u32, u32; i32 => i32, i32; u8 => u8, u8; bool => bool, bool);

/// f32 travels widened to f64 (exact, and narrowed back to the same bits), so a model's
/// state has one format in both of the controller's precisions.
impl Persist for f32 {
    fn put(&self, w: &mut Writer) {
        w.f64(f64::from(*self))
    }
    fn get(r: &mut Reader) -> Result<Self, StateError> {
        Ok(r.f64()? as f32)
    }
}

impl<T: Persist + Copy + Default, const N: usize> Persist for [T; N] {
    fn put(&self, w: &mut Writer) {
        self.iter().for_each(|x| x.put(w));
    }
    fn get(r: &mut Reader) -> Result<Self, StateError> {
        let mut out = [T::default(); N];
        for x in &mut out {
            *x = T::get(r)?;
        }
        Ok(out)
    }
}

impl<T: Persist> Persist for Vec<T> {
    fn put(&self, w: &mut Writer) {
        w.u32(self.len() as u32);
        self.iter().for_each(|x| x.put(w));
    }
    fn get(r: &mut Reader) -> Result<Self, StateError> {
        let n = r.u32()? as usize;
        // Each element takes at least one byte: a length beyond the bytes left is corruption.
        if n > r.remaining() {
            return Err(StateError("serialized FMU state is corrupted (list longer than the data)".into()));
        }
        (0..n).map(|_| T::get(r)).collect()
    }
}

impl<T: Persist> Persist for Option<T> {
    fn put(&self, w: &mut Writer) {
        w.bool(self.is_some());
        if let Some(x) = self {
            x.put(w);
        }
    }
    fn get(r: &mut Reader) -> Result<Self, StateError> {
        if r.bool()? {
            T::get(r).map(Some)
        } else {
            Ok(None)
        }
    }
}

/// Implements [`Persist`] for a struct of persistable public fields, listing them once. The
/// exhaustive destructuring means a field added to the struct fails to compile here until it is
/// listed, so a serialised state can never silently miss part of the model's state.
#[macro_export]
macro_rules! persist_struct {
    (<$g:ident> $($seg:ident)::+ { $($field:ident),* $(,)? }) => {
        impl<$g: $crate::state_bytes::Persist + Copy + Default> $crate::state_bytes::Persist for $($seg)::+<$g> {
            fn put(&self, w: &mut $crate::state_bytes::Writer) {
                let Self { $($field),* } = self;
                $( $crate::state_bytes::Persist::put($field, w); )*
            }
            fn get(r: &mut $crate::state_bytes::Reader) -> Result<Self, $crate::state_bytes::StateError> {
                Ok(Self { $($field: $crate::state_bytes::Persist::get(r)?),* })
            }
        }
    };
    ($ty:path { $($field:ident),* $(,)? }) => {
        impl $crate::state_bytes::Persist for $ty {
            fn put(&self, w: &mut $crate::state_bytes::Writer) {
                let Self { $($field),* } = self;
                $( $crate::state_bytes::Persist::put($field, w); )*
            }
            fn get(r: &mut $crate::state_bytes::Reader) -> Result<Self, $crate::state_bytes::StateError> {
                Ok(Self { $($field: $crate::state_bytes::Persist::get(r)?),* })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let mut w = Writer::default();
        w.f64(1.5);
        w.u32(7);
        w.bool(true);
        w.opt_f64(None);
        w.finish("{guid}")
    }

    #[test]
    fn round_trip() {
        let bytes = sample();
        let mut r = Reader::open(&bytes, "{guid}").unwrap();
        assert_eq!(r.f64().unwrap(), 1.5);
        assert_eq!(r.u32().unwrap(), 7);
        assert!(r.bool().unwrap());
        assert_eq!(r.opt_f64().unwrap(), None);
        r.finish().unwrap();
    }

    #[test]
    fn rejects_every_truncation_and_every_flipped_bit() {
        let bytes = sample();
        for n in 0..bytes.len() {
            assert!(Reader::open(&bytes[..n], "{guid}").is_err(), "truncated to {n}");
        }
        for i in 0..bytes.len() * 8 {
            let mut b = bytes.clone();
            b[i / 8] ^= 1 << (i % 8);
            assert!(Reader::open(&b, "{guid}").is_err(), "bit {i} flipped");
        }
        assert!(Reader::open(&bytes, "{other}").is_err());
    }
}

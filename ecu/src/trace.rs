//! PIL trace format (little-endian), shared with `xtask/src/pil.rs`.
//!
//! Input file: `MAGIC` (8 bytes), `u32` record count, `u32` controller preset
//! ([`crate::Preset`] code: 0 default, 1 adaptive, 2 PWM + PID, 3 adaptive with the reference
//! preview), then per record five f64 as raw IEEE-754 bits: t [s], position_ref [m], position
//! [m], pressure [Pa], position_ref_preview [m] (x1* at the preset's ref_preview ahead).
//! Output file: `OUT_MAGIC`, `u32` count, `u32` 0, then per record 20 bytes: coils valve code
//! (0 Closed, 1 Supply, 2 Exhaust), mode code, controller fault code (0 none), [`EcuFaults`]
//! bits, then the controller's velocity estimate and x3 widened to f64, as raw bits.
//!
//! [`EcuFaults`]: crate::task::EcuFaults

/// Input magic.
pub const MAGIC: &[u8; 8] = b"CLTRACE2";
/// Output magic.
pub const OUT_MAGIC: &[u8; 8] = b"CLDECID2";
/// Header length (both files).
pub const HEADER: usize = 16;
/// Input record length.
pub const RECORD: usize = 40;
/// Output record length.
pub const OUT_RECORD: usize = 20;

/// One input record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Reference x1* [m].
    pub position_ref: f64,
    /// Measured position [m].
    pub position: f64,
    /// Measured pressure [Pa].
    pub pressure: f64,
    /// Reference preview: x1* at the preset's ref_preview ahead [m].
    pub position_ref_preview: f64,
}

/// Record count and preset code from a header, if the magic matches.
pub fn parse_header(h: &[u8]) -> Option<(u32, u32)> {
    let magic = h.get(0..8)?;
    if magic != MAGIC {
        return None;
    }
    let n = h.get(8..12)?;
    let p = h.get(12..16)?;
    Some((u32::from_le_bytes([n[0], n[1], n[2], n[3]]), u32::from_le_bytes([p[0], p[1], p[2], p[3]])))
}

fn f64_at(b: &[u8], i: usize) -> Option<f64> {
    let s = b.get(i..i + 8)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(s);
    Some(f64::from_bits(u64::from_le_bytes(a)))
}

/// Decode one record.
pub fn parse_record(b: &[u8]) -> Option<Sample> {
    Some(Sample {
        t: f64_at(b, 0)?,
        position_ref: f64_at(b, 8)?,
        position: f64_at(b, 16)?,
        pressure: f64_at(b, 24)?,
        position_ref_preview: f64_at(b, 32)?,
    })
}

/// Output header for `n` records.
pub fn out_header(n: u32) -> [u8; HEADER] {
    let mut h = [0u8; HEADER];
    h[..8].copy_from_slice(OUT_MAGIC);
    h[8..12].copy_from_slice(&n.to_le_bytes());
    h
}

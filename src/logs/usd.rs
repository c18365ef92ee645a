//! The Crazyflie uSD-deck binary log: parser, writer (v2) and importer.
//!
//! Layout (little-endian):
//!
//! ```text
//! u8  0xBC                      magic
//! u16 version                   1 or 2
//! u16 number of event types
//! per event type:
//!     u16 id                    0xFFFF = "fixedFrequency" (fixed-frequency logging)
//!     NUL-terminated name
//!     u16 number of variables
//!     per variable: NUL-terminated "group.name(T)", T ∈ B b H h I i f e
//!                   (u8 i8 u16 i16 u32 i32 f32 fp16)
//! records, until the CRC:
//!     u16 event id
//!     timestamp                 v2: u64 microseconds; v1: u32 milliseconds
//!     the event's variables' values, packed, in declaration order
//! u32 CRC-32 (zlib / IEEE) of every byte before it
//! ```
//!
//! **Truncation.** The Crazyflie writes the CRC when logging stops cleanly; a file cut short
//! (power lost, card pulled) ends mid-record or right after a record. [`parse`] walks the
//! records from the header: if they end exactly 4 bytes before the end of the file, those 4
//! bytes are the CRC and must match ([`UsdError::CrcMismatch`] otherwise); if they end exactly
//! at the end, the CRC is missing; if the last record is incomplete, every complete record is
//! kept and [`Truncation`] says where the incomplete one starts and how many bytes were lost.
//! One ambiguity is resolved towards truncation: when the records end 4 bytes before the end
//! but those 4 bytes do not match as a CRC and start with a declared event id, they are taken
//! for an incomplete record (a file cut 4 bytes into a record) rather than a corrupt CRC.
//! Corruption that shifts record boundaries (e.g. a flipped event id) can also read as
//! truncation or as an unknown event id.
//!
//! **Damage.** [`parse`] refuses a file with an unknown event id where a record should start, or
//! with a CRC that does not match. [`salvage`] keeps what it can instead: at an unknown id it
//! skips forward to the first offset where [`RESYNC_RECORDS`] records chain (declared ids, times
//! that never go back and none before the last good record), records each skipped span as a
//! [`Damage`], and goes on; a CRC that does not match is reported ([`CrcStatus::Mismatch`]) and
//! the records are kept. Either way the CRC result is in [`Truncation::crc`].
//!
//! **Bounds.** Every read is bounds checked; counts from the header only pre-allocate what the
//! remaining bytes could hold, and the decoded data grow with the records actually present.

use std::collections::HashMap;

use thiserror::Error;

use crate::flight::{Event, EventKind, FlightLog, FlightMeta, Source};
use crate::logs::Imported;
use crate::logs::variables::{self, MOTOR_UNIT, MOTORS, POSITION, QUATERNION, SETPOINT, Series, VELOCITY};

pub const MAGIC: u8 = 0xBC;
/// The pseudo-event id of fixed-frequency logging.
pub const FIXED_FREQUENCY_ID: u16 = 0xFFFF;
pub const FIXED_FREQUENCY: &str = "fixedFrequency";
/// The importer's name in [`Source::Imported::format`].
pub const FORMAT: &str = "usd";
/// Event type ids [`from_flight`] gives the [`EventKind`]s.
pub const TAKEOFF_ID: u16 = 1;
pub const COLLISION_ID: u16 = 2;
pub const LANDING_ID: u16 = 3;

/// A variable's stored type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    F32,
    /// IEEE 754 half precision.
    F16,
}

impl VarType {
    pub const ALL: [VarType; 8] = [VarType::U8, VarType::I8, VarType::U16, VarType::I16, VarType::U32, VarType::I32, VarType::F32, VarType::F16];

    /// The type of the type character in a variable spec (`B b H h I i f e`).
    pub fn from_char(c: char) -> Option<VarType> {
        VarType::ALL.into_iter().find(|t| t.char() == c)
    }

    pub fn char(self) -> char {
        match self {
            VarType::U8 => 'B',
            VarType::I8 => 'b',
            VarType::U16 => 'H',
            VarType::I16 => 'h',
            VarType::U32 => 'I',
            VarType::I32 => 'i',
            VarType::F32 => 'f',
            VarType::F16 => 'e',
        }
    }

    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            VarType::U8 | VarType::I8 => 1,
            VarType::U16 | VarType::I16 | VarType::F16 => 2,
            VarType::U32 | VarType::I32 | VarType::F32 => 4,
        }
    }

    /// Decode one value; `b` holds at least [`VarType::size`] bytes.
    fn decode(self, b: &[u8]) -> f64 {
        match self {
            VarType::U8 => f64::from(b[0]),
            VarType::I8 => f64::from(b[0] as i8),
            VarType::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            VarType::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            VarType::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            VarType::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            VarType::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            VarType::F16 => f16_to_f64(u16::from_le_bytes([b[0], b[1]])),
        }
    }

    /// Encode one value: integers rounded to nearest and saturated (NaN → 0), floats rounded
    /// to nearest.
    fn encode(self, v: f64, out: &mut Vec<u8>) {
        match self {
            VarType::U8 => out.push(v.round() as u8),
            VarType::I8 => out.push(v.round() as i8 as u8),
            VarType::U16 => out.extend((v.round() as u16).to_le_bytes()),
            VarType::I16 => out.extend((v.round() as i16).to_le_bytes()),
            VarType::U32 => out.extend((v.round() as u32).to_le_bytes()),
            VarType::I32 => out.extend((v.round() as i32).to_le_bytes()),
            VarType::F32 => out.extend((v as f32).to_le_bytes()),
            VarType::F16 => out.extend(f64_to_f16(v).to_le_bytes()),
        }
    }
}

/// IEEE 754 half → f64 (exact).
pub fn f16_to_f64(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exponent = i32::from((h >> 10) & 0x1F);
    let mantissa = f64::from(h & 0x3FF);
    sign * match exponent {
        0 => mantissa * 2f64.powi(-24),
        31 if mantissa == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1024.0 + mantissa) * 2f64.powi(e - 25),
    }
}

/// f64 → IEEE 754 half, rounding to nearest, ties to even; overflow → ±inf, NaN → quiet NaN.
pub fn f64_to_f16(x: f64) -> u16 {
    let bits = x.to_bits();
    let sign = ((bits >> 48) & 0x8000) as u16;
    let exponent = ((bits >> 52) & 0x7FF) as i64;
    let mantissa = bits & ((1 << 52) - 1);
    if exponent == 0x7FF {
        return sign | if mantissa == 0 { 0x7C00 } else { 0x7E00 };
    }
    let e = exponent - 1023 + 15;
    if e >= 31 {
        return sign | 0x7C00;
    }
    // Round `m >> shift` to nearest, ties to even.
    let round = |m: u64, shift: u32| -> u64 {
        let kept = m >> shift;
        let rest = m & ((1 << shift) - 1);
        let half = 1 << (shift - 1);
        if rest > half || (rest == half && kept & 1 == 1) { kept + 1 } else { kept }
    };
    if e <= 0 {
        // Subnormal (or zero): value / 2^-24, where the f64 value is (2^52 + mantissa)·2^(exponent−1075).
        if e < -10 {
            return sign;
        }
        let m = if exponent == 0 { mantissa } else { mantissa | (1 << 52) };
        return sign | round(m, (43 - e) as u32) as u16;
    }
    // A carry out of the mantissa bumps the exponent, up to infinity (0x7C00): still correct.
    sign | round(((e as u64) << 52) | mantissa, 42) as u16
}

/// One logged variable of an event type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variable {
    /// `group.name`.
    pub name: String,
    pub ty: VarType,
}

impl Variable {
    pub fn new(name: impl Into<String>, ty: VarType) -> Variable {
        Variable { name: name.into(), ty }
    }

    /// The header spelling, `group.name(T)`.
    pub fn spec(&self) -> String {
        format!("{}({})", self.name, self.ty.char())
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventType {
    pub id: u16,
    pub name: String,
    pub variables: Vec<Variable>,
}

impl EventType {
    /// Bytes of one record of this event in a file of `version`.
    pub fn record_size(&self, version: u16) -> usize {
        2 + timestamp_size(version) + self.variables.iter().map(|v| v.ty.size()).sum::<usize>()
    }
}

fn timestamp_size(version: u16) -> usize {
    if version == 1 { 4 } else { 8 }
}

/// One record's event and time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordTime {
    pub event_id: u16,
    /// Microseconds (v1 milliseconds × 1000) on the Crazyflie clock.
    pub timestamp_us: u64,
}

impl RecordTime {
    pub fn seconds(self) -> f64 {
        self.timestamp_us as f64 / 1e6
    }
}

/// The samples of one variable of one event type.
#[derive(Debug, Clone, PartialEq)]
pub struct VarSeries {
    pub event_id: u16,
    pub name: String,
    pub ty: VarType,
    /// (seconds on the Crazyflie clock, value), in file order.
    pub samples: Series,
}

/// The trailing CRC: there and matching, absent, or there and wrong (only [`salvage`] returns
/// a log with a wrong one; [`parse`] refuses it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrcStatus {
    Verified,
    Missing,
    Mismatch { expected: u32, found: u32 },
}

impl CrcStatus {
    /// A clause for the user: "CRC verified", "no CRC", "CRC mismatch (…)".
    pub fn describe(self) -> String {
        match self {
            CrcStatus::Verified => "CRC verified".into(),
            CrcStatus::Missing => "no CRC to check".into(),
            CrcStatus::Mismatch { expected, found } => format!("CRC mismatch (computed {expected:#010x}, stored {found:#010x})"),
        }
    }
}

/// How many records must chain from an offset for [`salvage`] to resume there: four declared
/// event ids in a row by chance is below 1e-15 for a file with a handful of event types.
pub const RESYNC_RECORDS: usize = 4;

/// A span [`salvage`] could not read: where it starts, how many bytes were skipped to the next
/// record that chains (or to the end), and the event id found where a record should start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Damage {
    pub offset: usize,
    pub bytes_skipped: usize,
    pub unknown_id: u16,
    /// Whether reading resumed after the span (false: the damage ran to the end of the file).
    pub resumed: bool,
}

impl Damage {
    pub fn describe(&self) -> String {
        format!(
            "uSD log is damaged at byte offset {}: event id {:#06x} is not declared where a record should start; skipped {} bytes {}",
            self.offset,
            self.unknown_id,
            self.bytes_skipped,
            if self.resumed { "to the next records that chain" } else { "to the end of the file" }
        )
    }
}

/// What a cut-short file lost; all zero/`None` with [`CrcStatus::Verified`] for a complete file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Truncation {
    /// Complete records decoded.
    pub records_kept: usize,
    pub crc: CrcStatus,
    /// Where the incomplete last record starts, if the file ends mid-record.
    pub incomplete_record_offset: Option<usize>,
    /// Bytes after the last complete record that could not be used (0 when the file ends right
    /// after a complete record, or with a verified CRC).
    pub bytes_lost: usize,
}

impl Truncation {
    pub fn is_complete(&self) -> bool {
        self.crc == CrcStatus::Verified
    }

    /// A sentence for the user, `None` for a complete file.
    pub fn describe(&self) -> Option<String> {
        match (self.crc, self.incomplete_record_offset) {
            (CrcStatus::Verified, _) => None,
            (_, Some(offset)) => Some(format!(
                "uSD log is truncated: the record at byte offset {offset} is incomplete ({} bytes lost); kept {} complete records, {}",
                self.bytes_lost,
                self.records_kept,
                self.crc.describe()
            )),
            (CrcStatus::Missing, None) => {
                Some(format!("uSD log has no CRC (it ends right after a complete record): kept all {} records, unverified", self.records_kept))
            }
            (CrcStatus::Mismatch { .. }, None) => Some(format!(
                "uSD log fails its {}: kept all {} records, but some bytes were changed after the Crazyflie wrote them",
                self.crc.describe(),
                self.records_kept
            )),
        }
    }
}

/// A parsed uSD log.
#[derive(Debug, Clone, PartialEq)]
pub struct UsdLog {
    pub version: u16,
    pub event_types: Vec<EventType>,
    /// Bytes of the header (the offset of the first record).
    pub header_len: usize,
    /// Every complete record's event and time, in file order.
    pub records: Vec<RecordTime>,
    /// One per variable of each event type, in header order.
    pub series: Vec<VarSeries>,
    pub truncation: Truncation,
    /// The spans [`salvage`] skipped, in file order (always empty from [`parse`]).
    pub damage: Vec<Damage>,
}

impl UsdLog {
    pub fn event_type(&self, id: u16) -> Option<&EventType> {
        self.event_types.iter().find(|e| e.id == id)
    }

    /// What [`salvage`] had to work around, as one sentence for the flight's metadata; `None`
    /// when nothing was skipped and the CRC does not contradict the bytes.
    pub fn damage_summary(&self) -> Option<String> {
        let skipped: usize = self.damage.iter().map(|d| d.bytes_skipped).sum();
        let spans: Vec<String> = self.damage.iter().map(|d| format!("{}..{}", d.offset, d.offset + d.bytes_skipped)).collect();
        let crc_failed = matches!(self.truncation.crc, CrcStatus::Mismatch { .. });
        match (spans.is_empty(), crc_failed) {
            (true, false) => None,
            (true, true) => Some(format!("{}; every record read, a value may be corrupt", self.truncation.crc.describe())),
            (false, _) => Some(format!(
                "{skipped} bytes skipped in {} damaged span(s) (bytes {}); {}",
                spans.len(),
                spans.join(", "),
                self.truncation.crc.describe()
            )),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UsdError {
    #[error("bad magic at offset 0: expected 0xBC, found {found:#04x}")]
    BadMagic { found: u8 },
    #[error("unknown version {version} at offset 1: expected 1 or 2")]
    UnknownVersion { version: u16 },
    #[error("unexpected end of file at offset {offset}: expected {expected}")]
    UnexpectedEof { offset: usize, expected: &'static str },
    #[error("NUL terminator missing for the {what} starting at offset {offset}")]
    MissingNul { offset: usize, what: &'static str },
    #[error("invalid UTF-8 in the {what} at offset {offset}")]
    InvalidUtf8 { offset: usize, what: &'static str },
    #[error("malformed variable {spec:?} at offset {offset}: expected `group.name(T)` with one type character T")]
    BadVariableSpec { offset: usize, spec: String },
    #[error("unknown type char {found:?} in variable {spec:?} at offset {offset}: expected one of B b H h I i f e")]
    UnknownType { offset: usize, spec: String, found: char },
    #[error("duplicate event type id {id:#06x} at offset {offset}")]
    DuplicateEventId { offset: usize, id: u16 },
    #[error("unknown event id {id:#06x} at offset {offset}: expected a record of a declared event type")]
    UnknownEventId { offset: usize, id: u16 },
    #[error("CRC mismatch: expected {expected:#010x} (CRC-32 of bytes 0..{offset}), found {found:#010x} at offset {offset}")]
    CrcMismatch { offset: usize, expected: u32, found: u32 },
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }

    fn take(&mut self, n: usize, expected: &'static str) -> Result<&'a [u8], UsdError> {
        if self.remaining() < n {
            return Err(UsdError::UnexpectedEof { offset: self.pos, expected });
        }
        let b = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    fn u16(&mut self, expected: &'static str) -> Result<u16, UsdError> {
        self.take(2, expected).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }

    /// A NUL-terminated UTF-8 string; returns it and its offset.
    fn cstr(&mut self, what: &'static str) -> Result<(String, usize), UsdError> {
        let start = self.pos;
        if self.remaining() == 0 {
            return Err(UsdError::UnexpectedEof { offset: start, expected: what });
        }
        let len = self.bytes[start..].iter().position(|&b| b == 0).ok_or(UsdError::MissingNul { offset: start, what })?;
        let s = std::str::from_utf8(&self.bytes[start..start + len]).map_err(|_| UsdError::InvalidUtf8 { offset: start, what })?;
        self.pos = start + len + 1;
        Ok((s.to_string(), start))
    }
}

fn parse_variable(spec: String, offset: usize) -> Result<Variable, UsdError> {
    let bad = |spec: String| UsdError::BadVariableSpec { offset, spec };
    let Some(body) = spec.strip_suffix(')') else { return Err(bad(spec)) };
    let Some(open) = body.rfind('(') else { return Err(bad(spec)) };
    let (name, ty) = (&body[..open], &body[open + 1..]);
    let mut chars = ty.chars();
    let (Some(c), None) = (chars.next(), chars.next()) else { return Err(bad(spec)) };
    if name.is_empty() {
        return Err(bad(spec));
    }
    match VarType::from_char(c) {
        Some(ty) => Ok(Variable { name: name.to_string(), ty }),
        None => Err(UsdError::UnknownType { offset, spec, found: c }),
    }
}

/// Parse a uSD log (see the module docs for the layout and how truncation is reported);
/// refuses a damaged one.
pub fn parse(bytes: &[u8]) -> Result<UsdLog, UsdError> {
    parse_with(bytes, false)
}

/// Parse a uSD log, keeping every complete record around damaged spans (see the module docs).
/// Header errors are still errors: without the header no record can be read.
pub fn salvage(bytes: &[u8]) -> Result<UsdLog, UsdError> {
    parse_with(bytes, true)
}

fn parse_with(bytes: &[u8], salvaging: bool) -> Result<UsdLog, UsdError> {
    let mut r = Reader { bytes, pos: 0 };
    let magic = r.take(1, "the magic byte 0xBC")?[0];
    if magic != MAGIC {
        return Err(UsdError::BadMagic { found: magic });
    }
    let version = r.u16("the format version (u16)")?;
    if version != 1 && version != 2 {
        return Err(UsdError::UnknownVersion { version });
    }
    let n_types = r.u16("the number of event types (u16)")?;
    // Each event type takes at least 5 bytes (id, empty name, count).
    let mut event_types: Vec<EventType> = Vec::with_capacity(usize::from(n_types).min(r.remaining() / 5));
    let mut index: HashMap<u16, usize> = HashMap::new();
    for _ in 0..n_types {
        let offset = r.pos;
        let id = r.u16("an event type id (u16)")?;
        if index.contains_key(&id) {
            return Err(UsdError::DuplicateEventId { offset, id });
        }
        let (name, _) = r.cstr("event type name")?;
        let n_vars = r.u16("the event type's number of variables (u16)")?;
        // Each variable takes at least 5 bytes ("a(f)" and the NUL).
        let mut variables = Vec::with_capacity(usize::from(n_vars).min(r.remaining() / 5));
        for _ in 0..n_vars {
            let (spec, offset) = r.cstr("variable spec")?;
            variables.push(parse_variable(spec, offset)?);
        }
        index.insert(id, event_types.len());
        event_types.push(EventType { id, name, variables });
    }
    let header_len = r.pos;

    // Series, laid out per event type.
    let mut series = Vec::new();
    let mut first_series = Vec::with_capacity(event_types.len());
    for e in &event_types {
        first_series.push(series.len());
        series.extend(e.variables.iter().map(|v| VarSeries { event_id: e.id, name: v.name.clone(), ty: v.ty, samples: Vec::new() }));
    }
    let sizes: Vec<usize> = event_types.iter().map(|e| e.record_size(version)).collect();
    let ts_size = timestamp_size(version);

    enum Stop {
        End,
        Incomplete,
        Unknown(u16),
        /// [`salvage`] found no records to resume at after damage.
        Damaged,
    }
    let end = bytes.len();
    // The record at `at`, if its id is declared and it fits: (event type index, time).
    let record_at = |at: usize| -> Option<(usize, u64)> {
        let id = u16::from_le_bytes([*bytes.get(at)?, *bytes.get(at + 1)?]);
        let &ti = index.get(&id)?;
        let ts = bytes.get(at + 2..at + sizes[ti])?.get(..ts_size)?;
        let timestamp_us = match version {
            1 => u64::from(u32::from_le_bytes([ts[0], ts[1], ts[2], ts[3]])) * 1000,
            _ => u64::from_le_bytes([ts[0], ts[1], ts[2], ts[3], ts[4], ts[5], ts[6], ts[7]]),
        };
        Some((ti, timestamp_us))
    };
    // Whether reading can resume at `at` after damage: RESYNC_RECORDS records chain from there
    // (or fewer that end exactly at the end of the file or at a CRC), in time order, none
    // before `after_us`.
    let chains = |mut at: usize, mut after_us: u64| -> bool {
        for n in 0..RESYNC_RECORDS {
            if n > 0 && (at == end || at + 4 == end) {
                return true;
            }
            match record_at(at) {
                Some((ti, t)) if t >= after_us => {
                    after_us = t;
                    at += sizes[ti];
                }
                _ => return false,
            }
        }
        true
    };
    let mut records: Vec<RecordTime> = Vec::new();
    let mut damage = Vec::new();
    let mut pos = header_len;
    let stop = loop {
        if pos == end {
            break Stop::End;
        }
        if end - pos < 2 + ts_size {
            break Stop::Incomplete;
        }
        let id = u16::from_le_bytes([bytes[pos], bytes[pos + 1]]);
        if !index.contains_key(&id) {
            if !salvaging {
                break Stop::Unknown(id);
            }
            let last_us = records.last().map_or(0, |r| r.timestamp_us);
            match (pos + 1..end).find(|&at| chains(at, last_us)) {
                Some(next) => {
                    damage.push(Damage { offset: pos, bytes_skipped: next - pos, unknown_id: id, resumed: true });
                    pos = next;
                    continue;
                }
                None => {
                    // A CRC that still matches the bytes before it is not part of the damage.
                    let crc_ok = end >= pos + 4 && crc32fast::hash(&bytes[..end - 4]).to_le_bytes() == bytes[end - 4..];
                    let skipped = end - pos - if crc_ok { 4 } else { 0 };
                    damage.push(Damage { offset: pos, bytes_skipped: skipped, unknown_id: id, resumed: false });
                    break Stop::Damaged;
                }
            }
        }
        let Some((ti, timestamp_us)) = record_at(pos) else { break Stop::Incomplete };
        let record = RecordTime { event_id: id, timestamp_us };
        let t = record.seconds();
        let mut at = pos + 2 + ts_size;
        for (k, v) in event_types[ti].variables.iter().enumerate() {
            series[first_series[ti] + k].samples.push((t, v.ty.decode(&bytes[at..at + v.ty.size()])));
            at += v.ty.size();
        }
        records.push(record);
        pos += sizes[ti];
    };

    let kept = records.len();
    let truncated =
        |offset: usize| Truncation { records_kept: kept, crc: CrcStatus::Missing, incomplete_record_offset: Some(offset), bytes_lost: end - offset };
    let truncation = if end >= 4 && pos == end - 4 {
        // The records end where a CRC would start.
        let found = u32::from_le_bytes([bytes[pos], bytes[pos + 1], bytes[pos + 2], bytes[pos + 3]]);
        let expected = crc32fast::hash(&bytes[..pos]);
        if found == expected {
            Truncation { records_kept: kept, crc: CrcStatus::Verified, incomplete_record_offset: None, bytes_lost: 0 }
        } else if index.contains_key(&u16::from_le_bytes([bytes[pos], bytes[pos + 1]])) {
            // More likely a file cut 4 bytes into a record than a corrupt CRC.
            truncated(pos)
        } else if salvaging {
            Truncation { records_kept: kept, crc: CrcStatus::Mismatch { expected, found }, incomplete_record_offset: None, bytes_lost: 0 }
        } else {
            return Err(UsdError::CrcMismatch { offset: pos, expected, found });
        }
    } else {
        match stop {
            Stop::End => Truncation { records_kept: kept, crc: CrcStatus::Missing, incomplete_record_offset: None, bytes_lost: 0 },
            Stop::Incomplete => truncated(pos),
            Stop::Unknown(id) => return Err(UsdError::UnknownEventId { offset: pos, id }),
            Stop::Damaged => {
                let skipped = damage.last().map_or(0, |d| d.bytes_skipped);
                let crc = if pos + skipped + 4 == end { CrcStatus::Verified } else { CrcStatus::Missing };
                Truncation { records_kept: kept, crc, incomplete_record_offset: None, bytes_lost: 0 }
            }
        }
    };
    Ok(UsdLog { version, event_types, header_len, records, series, truncation, damage })
}

/// What [`write`] writes: event types and records.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct UsdLogSpec {
    pub event_types: Vec<EventType>,
    /// Written in this order.
    pub records: Vec<RecordSpec>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RecordSpec {
    pub event_id: u16,
    pub timestamp_us: u64,
    /// One per variable of the event type, in order.
    pub values: Vec<f64>,
}

impl UsdLogSpec {
    /// Whether [`write`] will write exactly this spec (and [`parse`] read it back): at most
    /// 65535 event types and variables per type, unique ids, names without NUL, variable names
    /// non-empty, every record of a declared event with one value per variable.
    pub fn validate(&self) -> Result<(), String> {
        if self.event_types.len() > usize::from(u16::MAX) {
            return Err(format!("{} event types: at most 65535", self.event_types.len()));
        }
        let mut vars = HashMap::new();
        for e in &self.event_types {
            if vars.insert(e.id, e.variables.len()).is_some() {
                return Err(format!("duplicate event id {:#06x}", e.id));
            }
            if e.name.contains('\0') {
                return Err(format!("event type name {:?} contains NUL", e.name));
            }
            if e.variables.len() > usize::from(u16::MAX) {
                return Err(format!("event type {:?} has {} variables: at most 65535", e.name, e.variables.len()));
            }
            if let Some(v) = e.variables.iter().find(|v| v.name.is_empty() || v.name.contains('\0')) {
                return Err(format!("event type {:?}: bad variable name {:?}", e.name, v.name));
            }
        }
        for (i, r) in self.records.iter().enumerate() {
            match vars.get(&r.event_id) {
                None => return Err(format!("record {i}: undeclared event id {:#06x}", r.event_id)),
                Some(&n) if n != r.values.len() => return Err(format!("record {i}: {} values for {n} variables", r.values.len())),
                Some(_) => {}
            }
        }
        Ok(())
    }
}

/// Write a version-2 uSD log with its CRC. Never fails; where [`UsdLogSpec::validate`] would
/// complain it writes something parseable where it can: NULs are dropped from names, counts
/// cut at 65535, records of undeclared events skipped, missing values written as 0 and extra
/// ones ignored (duplicate event ids are written as they are, and [`parse`] rejects them).
pub fn write(spec: &UsdLogSpec) -> Vec<u8> {
    let mut out = vec![MAGIC];
    out.extend(2u16.to_le_bytes());
    let types = &spec.event_types[..spec.event_types.len().min(usize::from(u16::MAX))];
    out.extend((types.len() as u16).to_le_bytes());
    let put_str = |out: &mut Vec<u8>, s: &str| {
        out.extend(s.bytes().filter(|&b| b != 0));
        out.push(0);
    };
    for e in types {
        out.extend(e.id.to_le_bytes());
        put_str(&mut out, &e.name);
        let vars = &e.variables[..e.variables.len().min(usize::from(u16::MAX))];
        out.extend((vars.len() as u16).to_le_bytes());
        for v in vars {
            put_str(&mut out, &v.spec());
        }
    }
    for r in &spec.records {
        let Some(e) = types.iter().find(|e| e.id == r.event_id) else { continue };
        out.extend(r.event_id.to_le_bytes());
        out.extend(r.timestamp_us.to_le_bytes());
        for (k, v) in e.variables.iter().take(usize::from(u16::MAX)).enumerate() {
            v.ty.encode(r.values.get(k).copied().unwrap_or(0.0), &mut out);
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend(crc.to_le_bytes());
    out
}

/// The event type name of an [`EventKind`] in a uSD log.
pub fn event_name(kind: &EventKind) -> &'static str {
    match kind {
        EventKind::Takeoff => "takeoff",
        EventKind::Collision => "collision",
        EventKind::Landing => "landing",
    }
}

fn event_kind(name: &str) -> Option<EventKind> {
    [EventKind::Takeoff, EventKind::Collision, EventKind::Landing].into_iter().find(|k| event_name(k).eq_ignore_ascii_case(name))
}

/// Index of the sample of `times` nearest to `t` (ties → the earlier one); `times` sorted, non-empty.
fn nearest(times: &[f64], t: f64) -> usize {
    let i = times.partition_point(|&s| s < t);
    if i == 0 {
        0
    } else if i == times.len() || t - times[i - 1] <= times[i] - t {
        i - 1
    } else {
        i
    }
}

/// Microseconds for a time in seconds: rounded; negative and NaN → 0.
fn micros(t: f64) -> u64 {
    (t * 1e6).round() as u64
}

/// A uSD log of a flight: a `fixedFrequency` event (id 0xFFFF) with the variables of the
/// flight's non-empty streams — `stateEstimate.x/y/z`, `stateEstimate.qx/qy/qz/qw`,
/// `stateEstimate.vx/vy/vz`, `ctrltarget.x/y/z/vx/vy/vz/ax/ay/az/yaw` (yaw in degrees) and
/// `motor.m1..m4`, all f32 except motors as u16 (rounded, saturated) when `motor_unit` is
/// "pwm" or "N" (thrusts in newtons become PWM through the inverse of the Crazyflie thrust map) — with one record at each pose time (or, without poses, at the times of the first
/// non-empty stream of velocity, setpoint, motors) holding each stream's sample nearest in time;
/// and event types `takeoff` (id 1), `collision` (2), `landing` (3) without variables, one
/// record per [`Event`]. Records are in time order; times are rounded to microseconds
/// (negative ones to 0). Not written: `extra`, event details, the flight's meta.
pub fn from_flight(flight: &FlightLog) -> UsdLogSpec {
    let f32_vars = |names: &[&str]| names.iter().map(|n| Variable::new(*n, VarType::F32)).collect::<Vec<_>>();
    let pose_t: Vec<f64> = flight.pose.iter().map(|p| p.t).collect();
    let vel_t: Vec<f64> = flight.velocity.iter().map(|v| v.t).collect();
    let set_t: Vec<f64> = flight.setpoint.iter().map(|s| s.t).collect();
    let mot_t: Vec<f64> = flight.motors.iter().map(|m| m.t).collect();
    let times = [&pose_t, &vel_t, &set_t, &mot_t].into_iter().find(|t| !t.is_empty()).cloned().unwrap_or_default();

    let mut variables = Vec::new();
    if !pose_t.is_empty() {
        variables.extend(f32_vars(&POSITION));
        variables.extend(f32_vars(&QUATERNION));
    }
    if !vel_t.is_empty() {
        variables.extend(f32_vars(&VELOCITY));
    }
    if !set_t.is_empty() {
        variables.extend(f32_vars(&SETPOINT));
    }
    // Motors go out as the PWM the firmware logs: simulated thrusts through the inverse thrust map.
    let to_pwm = |f: f64| if flight.motor_unit == "N" { crate::crazyflie::pwm_from_thrust(f) } else { f };
    if !mot_t.is_empty() {
        let ty = if flight.motor_unit == MOTOR_UNIT || flight.motor_unit == "N" { VarType::U16 } else { VarType::F32 };
        variables.extend(MOTORS.iter().map(|n| Variable::new(*n, ty)));
    }

    let mut records: Vec<RecordSpec> = times
        .iter()
        .map(|&t| {
            let mut values = Vec::with_capacity(variables.len());
            if !pose_t.is_empty() {
                let p = &flight.pose[nearest(&pose_t, t)];
                let q = p.orientation.quaternion();
                values.extend([p.position.x, p.position.y, p.position.z, q.i, q.j, q.k, q.w]);
            }
            if !vel_t.is_empty() {
                values.extend(flight.velocity[nearest(&vel_t, t)].velocity.iter());
            }
            if !set_t.is_empty() {
                let s = &flight.setpoint[nearest(&set_t, t)];
                values.extend(s.position.iter().chain(s.velocity.iter()).chain(s.acceleration.iter()));
                values.push(s.yaw.to_degrees());
            }
            if !mot_t.is_empty() {
                values.extend(flight.motors[nearest(&mot_t, t)].motors.map(to_pwm));
            }
            RecordSpec { event_id: FIXED_FREQUENCY_ID, timestamp_us: micros(t), values }
        })
        .collect();
    for e in &flight.events {
        let event_id = match e.kind {
            EventKind::Takeoff => TAKEOFF_ID,
            EventKind::Collision => COLLISION_ID,
            EventKind::Landing => LANDING_ID,
        };
        records.push(RecordSpec { event_id, timestamp_us: micros(e.t), values: vec![] });
    }
    records.sort_by_key(|r| r.timestamp_us);

    let event = |id, kind: EventKind| EventType { id, name: event_name(&kind).into(), variables: vec![] };
    UsdLogSpec {
        event_types: vec![
            EventType { id: FIXED_FREQUENCY_ID, name: FIXED_FREQUENCY.into(), variables },
            event(TAKEOFF_ID, EventKind::Takeoff),
            event(COLLISION_ID, EventKind::Collision),
            event(LANDING_ID, EventKind::Landing),
        ],
        records,
    }
}

/// Import a uSD log: [`parse`], then the shared [`variables`] mapping (times from the earliest
/// record); records of event types named `takeoff`, `collision`, `landing` become [`Event`]s
/// (with an empty detail). The notes say what a truncated file lost, the time offset, and
/// which other variable-less event types were dropped. A damaged log is [`salvage`]d (its
/// flight's source says what was lost) unless `strict`, which refuses it as [`parse`] does.
pub fn import(bytes: &[u8], file_name: &str, strict: bool) -> Result<Imported, UsdError> {
    let log = if strict { parse(bytes)? } else { salvage(bytes)? };
    let mut notes: Vec<String> = log.damage.iter().map(Damage::describe).collect();
    notes.extend(log.truncation.describe());
    let damage = log.damage_summary();
    if damage.is_some() {
        notes.push("kept what could be read (--strict refuses a damaged log); the flight is marked damaged".into());
    }
    // Shift in microseconds, then scale: exact up to f64 rounding.
    let us0 = log.records.iter().map(|r| r.timestamp_us).min().unwrap_or(0);
    let seconds = |r: &RecordTime| (r.timestamp_us - us0) as f64 / 1e6;
    if us0 != 0 {
        notes.push(format!("times are seconds from the first record, at {} s on the Crazyflie clock", us0 as f64 / 1e6));
    }

    // Each event's record times, in file order: a series' samples are its event's records.
    let mut times: HashMap<u16, Vec<f64>> = HashMap::new();
    for r in &log.records {
        times.entry(r.event_id).or_default().push(seconds(r));
    }
    let mut events = Vec::new();
    for e in &log.event_types {
        let t = times.get(&e.id).map_or(&[][..], Vec::as_slice);
        if let Some(kind) = event_kind(&e.name) {
            events.extend(t.iter().map(|&t| Event { t, kind: kind.clone(), detail: String::new() }));
        } else if e.variables.is_empty() && !t.is_empty() {
            notes.push(format!(
                "event type {:?} ({}, no variables) has no flight equivalent: dropped",
                e.name,
                crate::text::count(t.len(), "record", "records")
            ));
        }
    }
    events.sort_by(|a, b| a.t.total_cmp(&b.t));

    let mut source = Source::imported(file_name, FORMAT, bytes);
    if let Source::Imported { damage: slot, .. } = &mut source {
        *slot = damage;
    }
    let meta = FlightMeta { planner: None, condition: None, trial: None, source };
    let vars = log
        .series
        .into_iter()
        .map(|s| {
            let t = times.get(&s.event_id).map_or(&[][..], Vec::as_slice);
            (s.name, s.samples.into_iter().zip(t).map(|(p, &t)| (t, p.1)).collect())
        })
        .collect();
    let mut imported = variables::to_flight(vars, meta, 0.0);
    imported.flight.events = events;
    notes.append(&mut imported.notes);
    imported.notes = notes;
    Ok(imported)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header: `types` = (id, name, variable specs).
    fn header(version: u16, types: &[(u16, &str, &[&str])]) -> Vec<u8> {
        let mut b = vec![MAGIC];
        b.extend(version.to_le_bytes());
        b.extend((types.len() as u16).to_le_bytes());
        for (id, name, vars) in types {
            b.extend(id.to_le_bytes());
            b.extend(name.as_bytes());
            b.push(0);
            b.extend((vars.len() as u16).to_le_bytes());
            for v in *vars {
                b.extend(v.as_bytes());
                b.push(0);
            }
        }
        b
    }

    fn record(b: &mut Vec<u8>, version: u16, id: u16, ts: u64, values: &[u8]) {
        b.extend(id.to_le_bytes());
        if version == 1 {
            b.extend((ts as u32).to_le_bytes());
        } else {
            b.extend(ts.to_le_bytes());
        }
        b.extend(values);
    }

    fn with_crc(mut b: Vec<u8>) -> Vec<u8> {
        let crc = crc32fast::hash(&b);
        b.extend(crc.to_le_bytes());
        b
    }

    const ALL_TYPES: &[&str] = &["a.u8(B)", "a.i8(b)", "a.u16(H)", "a.i16(h)", "a.u32(I)", "a.i32(i)", "a.f32(f)", "a.f16(e)"];

    fn all_type_values(seed: u8) -> Vec<u8> {
        let mut v = vec![200 + seed, (-100i8 - seed as i8) as u8];
        v.extend(60000u16.to_le_bytes());
        v.extend((-30000i16).to_le_bytes());
        v.extend(u32::MAX.to_le_bytes());
        v.extend(i32::MIN.to_le_bytes());
        v.extend(1.5f32.to_le_bytes());
        v.extend(0xC000u16.to_le_bytes());
        v
    }

    /// v2, fixedFrequency with every type + a variable-less "takeoff", three records, CRC.
    fn sample_v2() -> Vec<u8> {
        let mut b = header(2, &[(FIXED_FREQUENCY_ID, FIXED_FREQUENCY, ALL_TYPES), (7, "takeoff", &[])]);
        record(&mut b, 2, FIXED_FREQUENCY_ID, 1_000_000, &all_type_values(0));
        record(&mut b, 2, 7, 1_500_000, &[]);
        record(&mut b, 2, FIXED_FREQUENCY_ID, 2_000_000, &all_type_values(1));
        with_crc(b)
    }

    #[test]
    fn f16_known_values() {
        assert_eq!(f16_to_f64(0x3C00), 1.0);
        assert_eq!(f16_to_f64(0xC000), -2.0);
        assert_eq!(f16_to_f64(0x7BFF), 65504.0);
        assert_eq!(f16_to_f64(0x0001), 2f64.powi(-24)); // smallest subnormal
        assert_eq!(f16_to_f64(0x03FF), 1023.0 * 2f64.powi(-24)); // largest subnormal
        assert_eq!(f16_to_f64(0x0400), 2f64.powi(-14)); // smallest normal
        assert_eq!(f16_to_f64(0x3555), 0.333251953125);
        assert_eq!(f16_to_f64(0x0000), 0.0);
        assert!(f16_to_f64(0x8000) == 0.0 && f16_to_f64(0x8000).is_sign_negative());
        assert_eq!(f16_to_f64(0x7C00), f64::INFINITY);
        assert_eq!(f16_to_f64(0xFC00), f64::NEG_INFINITY);
        assert!(f16_to_f64(0x7E00).is_nan() && f16_to_f64(0x7C01).is_nan() && f16_to_f64(0xFFFF).is_nan());
    }

    #[test]
    fn f16_encoder_inverts_the_decoder_and_rounds_to_nearest_even() {
        for h in 0..=u16::MAX {
            let x = f16_to_f64(h);
            if x.is_nan() {
                assert!(f16_to_f64(f64_to_f16(x)).is_nan());
            } else {
                assert_eq!(f64_to_f16(x), h, "{h:#06x} = {x}");
            }
        }
        assert_eq!(f64_to_f16(1.0 + 2f64.powi(-11)), 0x3C00); // halfway → even
        assert_eq!(f64_to_f16(1.0 + 3.0 * 2f64.powi(-11)), 0x3C02); // halfway → even (up)
        assert_eq!(f64_to_f16(1.0 + 1.1 * 2f64.powi(-11)), 0x3C01);
        assert_eq!(f64_to_f16(65519.0), 0x7BFF);
        assert_eq!(f64_to_f16(65520.0), 0x7C00); // rounds up to infinity
        assert_eq!(f64_to_f16(1e300), 0x7C00);
        assert_eq!(f64_to_f16(-1e300), 0xFC00);
        assert_eq!(f64_to_f16(2f64.powi(-25)), 0x0000); // halfway to the smallest subnormal → even
        assert_eq!(f64_to_f16(1.5 * 2f64.powi(-25)), 0x0001);
        assert_eq!(f64_to_f16(1.5 * 2f64.powi(-24)), 0x0002); // halfway between 1 and 2 → even
        assert_eq!(f64_to_f16(1e-300), 0x0000);
        assert_eq!(f64_to_f16(f64::MIN_POSITIVE / 4.0), 0x0000); // f64 subnormal
        assert_eq!(f64_to_f16(1023.5 * 2f64.powi(-24)), 0x0400); // largest subnormal rounds into the normals
    }

    #[test]
    fn type_chars_round_trip() {
        for t in VarType::ALL {
            assert_eq!(VarType::from_char(t.char()), Some(t));
        }
        assert_eq!(VarType::from_char('d'), None);
    }

    #[test]
    fn parses_v2_every_type_with_verified_crc() {
        let b = sample_v2();
        let log = parse(&b).unwrap();
        assert_eq!(log.version, 2);
        assert_eq!(log.event_types.len(), 2);
        assert_eq!(log.event_types[0].variables.iter().map(|v| v.ty.char()).collect::<String>(), "BbHhIife");
        assert_eq!(log.event_types[0].variables[6].name, "a.f32");
        assert_eq!(log.truncation, Truncation { records_kept: 3, crc: CrcStatus::Verified, incomplete_record_offset: None, bytes_lost: 0 });
        assert_eq!(log.truncation.describe(), None);
        assert_eq!(
            log.records,
            vec![
                RecordTime { event_id: FIXED_FREQUENCY_ID, timestamp_us: 1_000_000 },
                RecordTime { event_id: 7, timestamp_us: 1_500_000 },
                RecordTime { event_id: FIXED_FREQUENCY_ID, timestamp_us: 2_000_000 },
            ]
        );
        let values: Vec<Vec<f64>> = log.series.iter().map(|s| s.samples.iter().map(|p| p.1).collect()).collect();
        assert_eq!(
            values,
            vec![
                vec![200.0, 201.0],
                vec![-100.0, -101.0],
                vec![60000.0; 2],
                vec![-30000.0; 2],
                vec![4294967295.0; 2],
                vec![-2147483648.0; 2],
                vec![1.5; 2],
                vec![-2.0; 2],
            ]
        );
        assert_eq!(log.series[0].samples.iter().map(|p| p.0).collect::<Vec<_>>(), vec![1.0, 2.0]);
    }

    #[test]
    fn parses_v1_millisecond_timestamps() {
        let mut b = header(1, &[(3, "ev", &["g.x(f)", "g.n(H)"])]);
        let mut values = 0.25f32.to_le_bytes().to_vec();
        values.extend(7u16.to_le_bytes());
        record(&mut b, 1, 3, 1500, &values);
        record(&mut b, 1, 3, 4_000_000_000, &values);
        let log = parse(&with_crc(b)).unwrap();
        assert_eq!(log.version, 1);
        assert_eq!(log.event_types[0].record_size(1), 2 + 4 + 6);
        assert_eq!(log.records[0].timestamp_us, 1_500_000);
        assert_eq!(log.records[1].timestamp_us, 4_000_000_000_000);
        assert_eq!(log.series[0].samples, vec![(1.5, 0.25), (4_000_000.0, 0.25)]);
        assert_eq!(log.series[1].samples[0].1, 7.0);
        assert!(log.truncation.is_complete());
    }

    #[test]
    fn bad_crc_on_complete_file_is_an_error() {
        let mut b = sample_v2();
        let n = b.len();
        let stored = u32::from_le_bytes(b[n - 4..].try_into().unwrap());
        b[n - 10] ^= 0x01; // a value byte of the last record
        let expected = crc32fast::hash(&b[..n - 4]);
        assert_eq!(parse(&b), Err(UsdError::CrcMismatch { offset: n - 4, expected, found: stored }));
        let msg = parse(&b).unwrap_err().to_string();
        assert!(msg.contains(&format!("{expected:#010x}")) && msg.contains(&format!("{stored:#010x}")), "{msg}");
        // A corrupt CRC itself.
        let mut b = sample_v2();
        b[n - 1] ^= 0x80;
        assert!(matches!(parse(&b), Err(UsdError::CrcMismatch { .. })));
    }

    #[test]
    fn missing_crc_keeps_every_record() {
        let b = sample_v2();
        let log = parse(&b[..b.len() - 4]).unwrap();
        assert_eq!(log.truncation, Truncation { records_kept: 3, crc: CrcStatus::Missing, incomplete_record_offset: None, bytes_lost: 0 });
        assert!(log.truncation.describe().unwrap().contains("no CRC"));
        // Header only, no records, no CRC.
        let h = header(2, &[(1, "e", &[])]);
        let log = parse(&h).unwrap();
        assert_eq!(log.records.len(), 0);
        assert_eq!(log.truncation.crc, CrcStatus::Missing);
        // Header only with a CRC.
        assert!(parse(&with_crc(h)).unwrap().truncation.is_complete());
    }

    #[test]
    fn truncated_mid_record_keeps_complete_records_and_reports_the_loss() {
        let full = sample_v2();
        let record_size = 2 + 8 + 20;
        let last_start = full.len() - 4 - record_size;
        for cut in last_start + 1..full.len() - 4 {
            let log = parse(&full[..cut]).unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
            assert_eq!(
                log.truncation,
                Truncation { records_kept: 2, crc: CrcStatus::Missing, incomplete_record_offset: Some(last_start), bytes_lost: cut - last_start },
                "cut at {cut}"
            );
            assert_eq!(log.series[0].samples.len(), 1);
            let note = log.truncation.describe().unwrap();
            assert!(note.contains(&format!("offset {last_start}")) && note.contains(&format!("{} bytes lost", cut - last_start)), "{note}");
        }
        // Cut inside the CRC: the CRC's bytes are what was lost.
        for cut in full.len() - 3..full.len() {
            let log = parse(&full[..cut]).unwrap();
            assert_eq!(log.truncation.records_kept, 3);
            assert_eq!(log.truncation.incomplete_record_offset, Some(full.len() - 4));
            assert_eq!(log.truncation.bytes_lost, cut - (full.len() - 4));
        }
    }

    #[test]
    fn cut_four_bytes_into_a_record_is_truncation_not_a_crc_error() {
        let full = sample_v2();
        let last_start = full.len() - 4 - 30;
        let log = parse(&full[..last_start + 4]).unwrap();
        assert_eq!(log.truncation.incomplete_record_offset, Some(last_start));
        assert_eq!(log.truncation.bytes_lost, 4);
    }

    #[test]
    fn unknown_event_id_names_the_offset() {
        let mut b = header(2, &[(1, "e", &["a.b(B)"])]);
        let h = b.len();
        record(&mut b, 2, 1, 0, &[5]);
        record(&mut b, 2, 9, 0, &[5]);
        let err = parse(&with_crc(b)).unwrap_err();
        assert_eq!(err, UsdError::UnknownEventId { offset: h + 11, id: 9 });
        assert!(err.to_string().contains(&format!("offset {}", h + 11)));
    }

    /// v2, one f32 variable at 100 Hz, `n` records, CRC; and the size of a record.
    fn fixed_frequency_log(n: u64) -> (Vec<u8>, usize, usize) {
        let mut b = header(2, &[(FIXED_FREQUENCY_ID, FIXED_FREQUENCY, &["a.x(f)"]), (1, "takeoff", &[])]);
        let h = b.len();
        for k in 0..n {
            record(&mut b, 2, FIXED_FREQUENCY_ID, k * 10_000, &(k as f32).to_le_bytes());
        }
        (with_crc(b), h, 2 + 8 + 4)
    }

    #[test]
    fn salvage_skips_a_corrupt_record_and_resumes_at_the_next() {
        let (mut b, h, size) = fixed_frequency_log(10);
        let bad = h + 3 * size;
        b[bad] ^= 0x40; // the 4th record's event id
        assert_eq!(parse(&b), Err(UsdError::UnknownEventId { offset: bad, id: FIXED_FREQUENCY_ID ^ 0x40 }));
        let log = salvage(&b).unwrap();
        assert_eq!(log.damage, vec![Damage { offset: bad, bytes_skipped: size, unknown_id: FIXED_FREQUENCY_ID ^ 0x40, resumed: true }]);
        assert_eq!(log.records.len(), 9);
        let values: Vec<f64> = log.series[0].samples.iter().map(|s| s.1).collect();
        assert_eq!(values, [0.0, 1.0, 2.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
        // The CRC still covers the changed byte, and says so.
        assert!(matches!(log.truncation.crc, CrcStatus::Mismatch { .. }), "{:?}", log.truncation);
        let summary = log.damage_summary().unwrap();
        assert!(
            summary.contains(&format!("{size} bytes skipped"))
                && summary.contains(&format!("{bad}..{}", bad + size))
                && summary.contains("CRC mismatch"),
            "{summary}"
        );
        assert!(log.damage[0].describe().contains(&format!("byte offset {bad}")));
    }

    #[test]
    fn salvage_resumes_only_where_records_chain_in_time() {
        // Garbage that starts with an undeclared id and holds a declared one (takeoff, at its 5th
        // byte) that starts no chain of records.
        let (good, h, size) = fixed_frequency_log(8);
        let mut b = good[..h + 2 * size].to_vec();
        let garbage = [0x07, 0x00, 0xFF, 0xFF, 0x01, 0x00, 0x55, 0x55, 0x55];
        b.extend(garbage);
        b.extend(&good[h + 2 * size..good.len() - 4]);
        let b = with_crc(b);
        let log = salvage(&b).unwrap();
        assert_eq!(log.damage.len(), 1);
        assert_eq!((log.damage[0].offset, log.damage[0].bytes_skipped), (h + 2 * size, garbage.len()));
        assert_eq!(log.records.len(), 8);
        // The CRC was computed over the damaged bytes, as a Crazyflie that wrote them would have.
        assert_eq!(log.truncation.crc, CrcStatus::Verified);
        // A record whose time goes back is no place to resume: a second file whose later
        // records are older than the last good one loses them.
        let (mut b, h, size) = fixed_frequency_log(6);
        b[h + 2 * size] ^= 0x01;
        for k in 3..6 {
            b[h + k * size + 2..h + k * size + 10].copy_from_slice(&0u64.to_le_bytes());
        }
        let log = salvage(&b).unwrap();
        assert_eq!(log.records.len(), 2);
        assert!(!log.damage[0].resumed);
        assert_eq!(log.damage[0].bytes_skipped, b.len() - (h + 2 * size));
    }

    #[test]
    fn salvage_keeps_every_record_of_a_file_with_a_bad_crc() {
        let (mut b, h, size) = fixed_frequency_log(5);
        b[h + size + 10] ^= 0x01; // a value byte
        assert!(matches!(parse(&b), Err(UsdError::CrcMismatch { .. })));
        let log = salvage(&b).unwrap();
        assert_eq!(log.records.len(), 5);
        assert!(log.damage.is_empty());
        assert!(log.damage_summary().unwrap().contains("a value may be corrupt"));
        assert!(log.truncation.describe().unwrap().contains("CRC mismatch"));
        // An intact file has nothing to say.
        let (b, _, _) = fixed_frequency_log(5);
        assert_eq!(salvage(&b).unwrap(), parse(&b).unwrap());
        assert_eq!(salvage(&b).unwrap().damage_summary(), None);
    }

    #[test]
    fn import_marks_a_salvaged_flight_and_strict_refuses_it() {
        let mut b = header(2, &[(FIXED_FREQUENCY_ID, FIXED_FREQUENCY, &["stateEstimate.x(f)", "stateEstimate.y(f)", "stateEstimate.z(f)"])]);
        let h = b.len();
        let size = 2 + 8 + 12;
        for k in 0..20u64 {
            let v: Vec<u8> = [k as f32, 0.0, 0.3].iter().flat_map(|x| x.to_le_bytes()).collect();
            record(&mut b, 2, FIXED_FREQUENCY_ID, k * 10_000, &v);
        }
        let mut b = with_crc(b);
        b[h + 5 * size + 1] = 0x12; // the 6th record's id
        let err = import(&b, "log07", true).unwrap_err();
        assert_eq!(err, UsdError::UnknownEventId { offset: h + 5 * size, id: 0x12FF });
        let imported = import(&b, "log07", false).unwrap();
        assert_eq!(imported.flight.pose.len(), 19);
        match &imported.flight.meta.source {
            Source::Imported { damage: Some(damage), .. } => assert!(damage.contains(&format!("{size} bytes skipped")), "{damage}"),
            s => panic!("not marked damaged: {s:?}"),
        }
        assert_eq!(imported.flight.meta.source.label(), "usd (damaged)");
        let notes = imported.notes.join("\n");
        assert!(notes.contains(&format!("byte offset {}", h + 5 * size)) && notes.contains("--strict"), "{notes}");
    }

    #[test]
    fn header_errors_name_offset_and_expectation() {
        assert_eq!(parse(&[]), Err(UsdError::UnexpectedEof { offset: 0, expected: "the magic byte 0xBC" }));
        assert_eq!(parse(&[0xBD, 2, 0]), Err(UsdError::BadMagic { found: 0xBD }));
        assert!(parse(&[0xBD]).unwrap_err().to_string().contains("0xbd"));
        assert_eq!(parse(&[MAGIC, 3, 0, 0, 0]), Err(UsdError::UnknownVersion { version: 3 }));
        assert_eq!(parse(&[MAGIC, 2]), Err(UsdError::UnexpectedEof { offset: 1, expected: "the format version (u16)" }));
        assert!(matches!(parse(&[MAGIC, 2, 0, 1]), Err(UsdError::UnexpectedEof { offset: 3, .. })));
        // Unknown type char, at the variable's offset.
        let b = header(2, &[(1, "e", &["a.b(d)"])]);
        assert_eq!(parse(&b), Err(UsdError::UnknownType { offset: 5 + 2 + 2 + 2, spec: "a.b(d)".into(), found: 'd' }));
        for spec in ["a.b", "a.b()", "a.b(ff)", "(f)", "a.b(f"] {
            assert!(matches!(parse(&header(2, &[(1, "e", &[spec])])), Err(UsdError::BadVariableSpec { offset: 11, .. })), "{spec}");
        }
        // NUL missing: the name runs to the end of the file.
        let mut b = vec![MAGIC, 2, 0, 1, 0, 1, 0];
        b.extend(b"event");
        assert_eq!(parse(&b), Err(UsdError::MissingNul { offset: 7, what: "event type name" }));
        let mut b = header(2, &[(1, "e", &[])]);
        b.truncate(b.len() - 2);
        b.extend([1, 0]); // one variable…
        b.extend(b"a.b(f"); // …whose spec never ends
        assert_eq!(parse(&b), Err(UsdError::MissingNul { offset: 11, what: "variable spec" }));
        let mut b = vec![MAGIC, 2, 0, 1, 0, 1, 0, 0xFF, 0xFE, 0, 0, 0];
        assert_eq!(parse(&b), Err(UsdError::InvalidUtf8 { offset: 7, what: "event type name" }));
        b[7] = b'x';
        b[8] = b'y';
        assert!(parse(&b).is_ok());
        assert_eq!(parse(&header(2, &[(4, "a", &[]), (4, "b", &[])])), Err(UsdError::DuplicateEventId { offset: 11, id: 4 }));
    }

    #[test]
    fn huge_counts_fail_without_allocating() {
        // 65535 event types declared in an 8-byte file.
        assert!(matches!(parse(&[MAGIC, 2, 0, 0xFF, 0xFF, 1, 0, 0]), Err(UsdError::UnexpectedEof { .. })));
        // One event type claiming 65535 variables.
        let mut b = vec![MAGIC, 2, 0, 1, 0, 1, 0, b'e', 0, 0xFF, 0xFF];
        b.extend(b"a.b(f)\0");
        assert!(matches!(parse(&b), Err(UsdError::UnexpectedEof { offset: 18, .. })));
        // The largest header a count allows: 65535 variable-less event types, then no records.
        let mut b = vec![MAGIC, 2, 0, 0xFF, 0xFF];
        for id in 0..u16::MAX {
            b.extend(id.to_le_bytes());
            b.extend([b'e', 0, 0, 0]);
        }
        let log = parse(&b).unwrap();
        assert_eq!(log.event_types.len(), 65535);
        assert_eq!(log.truncation.crc, CrcStatus::Missing);
    }

    #[test]
    fn write_then_parse_round_trips_every_type() {
        let vars: Vec<Variable> = ALL_TYPES
            .iter()
            .map(|s| {
                let v = parse_variable(s.to_string(), 0).unwrap();
                Variable::new(v.name, v.ty)
            })
            .collect();
        let spec = UsdLogSpec {
            event_types: vec![
                EventType { id: FIXED_FREQUENCY_ID, name: FIXED_FREQUENCY.into(), variables: vars },
                EventType { id: 2, name: "collision".into(), variables: vec![] },
            ],
            records: vec![
                RecordSpec { event_id: FIXED_FREQUENCY_ID, timestamp_us: 5, values: vec![255.0, -128.0, 65535.0, -32768.0, 4e9, -2e9, 0.1, 0.5] },
                RecordSpec { event_id: 2, timestamp_us: 6, values: vec![] },
                RecordSpec { event_id: FIXED_FREQUENCY_ID, timestamp_us: 7, values: vec![300.0, -300.0, -1.0, 1e9, f64::NAN, 2.6, 1e40, 70000.0] },
            ],
        };
        assert_eq!(spec.validate(), Ok(()));
        let bytes = write(&spec);
        let log = parse(&bytes).unwrap();
        assert!(log.truncation.is_complete());
        assert_eq!(log.event_types, spec.event_types);
        assert_eq!(log.records.iter().map(|r| r.timestamp_us).collect::<Vec<_>>(), vec![5, 6, 7]);
        let at = |k: usize| log.series[k].samples.iter().map(|p| p.1).collect::<Vec<_>>();
        assert_eq!(at(0), vec![255.0, 255.0]); // saturated
        assert_eq!(at(1), vec![-128.0, -128.0]);
        assert_eq!(at(2), vec![65535.0, 0.0]);
        assert_eq!(at(3), vec![-32768.0, 32767.0]);
        assert_eq!(at(4), vec![4e9, 0.0]); // NaN → 0
        assert_eq!(at(5), vec![-2e9, 3.0]);
        assert_eq!(at(6), vec![f64::from(0.1f32), f64::INFINITY]);
        assert_eq!(at(7), vec![0.5, f64::INFINITY]);
    }

    #[test]
    fn write_repairs_what_validate_rejects() {
        let spec = UsdLogSpec {
            event_types: vec![EventType { id: 1, name: "a\0b".into(), variables: vec![Variable::new("x.y", VarType::U8)] }],
            records: vec![
                RecordSpec { event_id: 1, timestamp_us: 0, values: vec![] },
                RecordSpec { event_id: 9, timestamp_us: 0, values: vec![] },
                RecordSpec { event_id: 1, timestamp_us: 0, values: vec![1.0, 2.0] },
            ],
        };
        assert!(spec.validate().is_err());
        let log = parse(&write(&spec)).unwrap();
        assert_eq!(log.event_types[0].name, "ab");
        assert_eq!(log.series[0].samples, vec![(0.0, 0.0), (0.0, 1.0)]);
    }

    #[test]
    fn nearest_prefers_the_closer_then_the_earlier_sample() {
        let t = [0.0, 1.0, 2.0];
        assert_eq!(nearest(&t, -1.0), 0);
        assert_eq!(nearest(&t, 0.4), 0);
        assert_eq!(nearest(&t, 0.5), 0);
        assert_eq!(nearest(&t, 0.6), 1);
        assert_eq!(nearest(&t, 2.0), 2);
        assert_eq!(nearest(&t, 9.0), 2);
        assert_eq!(micros(-1.0), 0);
        assert_eq!(micros(f64::NAN), 0);
        assert_eq!(micros(0.0100004), 10000);
    }

    #[test]
    fn import_maps_events_notes_and_source() {
        let mut b =
            header(2, &[(FIXED_FREQUENCY_ID, FIXED_FREQUENCY, &["stateEstimate.x(f)", "pm.vbat(e)"]), (5, "Landing", &[]), (6, "other", &[])]);
        let mut v = 1.0f32.to_le_bytes().to_vec();
        v.extend(0x4000u16.to_le_bytes());
        record(&mut b, 2, FIXED_FREQUENCY_ID, 2_000_000, &v);
        record(&mut b, 2, 5, 3_000_000, &[]);
        record(&mut b, 2, 6, 3_500_000, &[]);
        record(&mut b, 2, FIXED_FREQUENCY_ID, 4_000_000, &v[..3]); // cut short, no CRC
        let imported = import(&b, "log00", false).unwrap();
        let f = &imported.flight;
        assert_eq!(f.pose.len(), 1);
        assert_eq!(f.pose[0].t, 0.0);
        assert_eq!(f.pose[0].position.x, 1.0);
        assert_eq!(f.events, vec![Event { t: 1.0, kind: EventKind::Landing, detail: String::new() }]);
        assert_eq!(f.extra, vec![("pm.vbat".to_string(), vec![(0.0, 2.0)])]);
        match &f.meta.source {
            Source::Imported { file, format, blake3, damage: None } => {
                assert_eq!((file.as_str(), format.as_str()), ("log00", "usd"));
                assert_eq!(blake3, &::blake3::hash(&b).to_hex().to_string());
            }
            s => panic!("{s:?}"),
        }
        let notes = imported.notes.join("\n");
        assert!(notes.contains("truncated") && notes.contains("at 2 s") && notes.contains("\"other\""), "{notes}");
    }
}

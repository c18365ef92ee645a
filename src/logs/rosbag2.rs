//! ROS 2 bags in MCAP storage (rosbag2 plugin `mcap`, profile "ros2") → [`FlightLog`].
//!
//! Reads the channels Crazyswarm2 records for a Crazyflie: `geometry_msgs/msg/PoseStamped`
//! (e.g. `/cf1/pose`, the motion-capture or state-estimate pose) and `nav_msgs/msg/Odometry`
//! (e.g. `/cf1/odom`), CDR-encoded (`message_encoding == "cdr"`, schema encoding `"ros2msg"`).
//! The CDR decoder is our own: plain CDR / XCDR1, little or big endian, every read bounds
//! checked.
//!
//! * Pose: from the first PoseStamped topic (by name); without one, from the first Odometry
//!   topic's `pose.pose`.
//! * Velocity: from the first Odometry topic's `twist.twist.linear`, used as is: Crazyswarm2
//!   publishes the odometry twist in the world frame (REP 103 would put it in
//!   `child_frame_id`; it is not rotated).
//! * Time: each message's header stamp (the MCAP log time where the stamp is zero), in seconds
//!   from the earliest imported message.
//!
//! Everything else in the bag (other topics, angular rates, covariances) is left out.

use std::collections::BTreeMap;
use std::fmt;

use anyhow::{Context, Result, anyhow, bail};
use mcap::records::Record;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::flight::{FlightLog, FlightMeta, PoseSample, Source, VelocitySample};
use crate::logs::Imported;

/// The importer's name in [`Source::Imported::format`].
pub const FORMAT: &str = "rosbag2";
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";

const MESSAGE_ENCODING: &str = "cdr";
const SCHEMA_ENCODING: &str = "ros2msg";
/// Quaternions this close to unit norm (|q|² within this of 1) are kept bit for bit.
const UNIT_NORM2_TOLERANCE: f64 = 1e-12;

/// Import a rosbag2 MCAP file (the `.mcap` inside the bag directory). `file_name` is recorded
/// in the flight's [`Source`]; errors do not repeat it (the caller prefixes the path).
pub fn import(bytes: &[u8], file_name: &str) -> Result<Imported> {
    let bag = read_bag(bytes).context("not a readable rosbag2 MCAP file")?;
    build(bag, bytes, file_name)
}

// ---------------------------------------------------------------------------------------------
// MCAP: channels, schemas and the messages of the channels we can use.

struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
}

struct SchemaInfo {
    name: String,
    encoding: String,
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Kind {
    PoseStamped,
    Odometry,
}

impl Kind {
    fn schema_name(self) -> &'static str {
        match self {
            Kind::PoseStamped => POSE_STAMPED,
            Kind::Odometry => ODOMETRY,
        }
    }
}

struct RawMessage {
    log_time: u64,
    data: Vec<u8>,
}

/// A channel whose schema and encoding we decode.
struct Candidate {
    topic: String,
    channel_id: u16,
    kind: Kind,
    messages: Vec<RawMessage>,
}

struct Bag {
    profile: Option<String>,
    channels: BTreeMap<u16, ChannelInfo>,
    schemas: BTreeMap<u16, SchemaInfo>,
    /// Messages of candidate channels, by channel id, in file order.
    messages: BTreeMap<u16, Vec<RawMessage>>,
    message_counts: BTreeMap<u16, u64>,
}

impl Bag {
    fn kind_of(&self, channel: &ChannelInfo) -> Option<Kind> {
        if channel.message_encoding != MESSAGE_ENCODING {
            return None;
        }
        let schema = self.schemas.get(&channel.schema_id)?;
        if schema.encoding != SCHEMA_ENCODING {
            return None;
        }
        match schema.name.as_str() {
            POSE_STAMPED => Some(Kind::PoseStamped),
            ODOMETRY => Some(Kind::Odometry),
            _ => None,
        }
    }

    /// "topic (schema, schema encoding, message encoding, N messages)" for every channel.
    fn describe_channels(&self) -> String {
        if self.channels.is_empty() {
            return "the bag has no channels".into();
        }
        let mut lines: Vec<String> = self
            .channels
            .iter()
            .map(|(id, c)| {
                let schema = match self.schemas.get(&c.schema_id) {
                    Some(s) => format!("{} [{}]", s.name, s.encoding),
                    None => "no schema".into(),
                };
                let count = self.message_counts.get(id).copied().unwrap_or(0);
                format!("{} ({schema}, message encoding {:?}, {count} messages)", c.topic, c.message_encoding)
            })
            .collect();
        lines.sort();
        format!("the bag has: {}", lines.join("; "))
    }
}

fn read_bag(bytes: &[u8]) -> Result<Bag> {
    if bytes.starts_with(b"SQLite format 3\0") {
        bail!("this is a rosbag2 sqlite3 (.db3) bag; only the mcap storage is supported (convert it with `ros2 bag convert`)");
    }
    if bytes.starts_with(&[0x28, 0xb5, 0x2f, 0xfd]) {
        bail!("this file is zstd-compressed as a whole (rosbag2 file compression); decompress it first (`zstd -d`)");
    }
    if !bytes.starts_with(mcap::MAGIC) {
        bail!("not an MCAP file (no MCAP magic at the start)");
    }
    // The mcap crate can panic on some corrupt files (e.g. an arithmetic overflow in its chunk
    // reader); a panic there must not take the caller down.
    match std::panic::catch_unwind(|| read_records(bytes)) {
        Ok(result) => result,
        Err(_) => bail!("corrupt MCAP file (the MCAP reader failed on it)"),
    }
}

fn read_records(bytes: &[u8]) -> Result<Bag> {
    let mut bag =
        Bag { profile: None, channels: BTreeMap::new(), schemas: BTreeMap::new(), messages: BTreeMap::new(), message_counts: BTreeMap::new() };
    for record in mcap::read::LinearReader::new(bytes)? {
        match record.map_err(mcap_error)? {
            Record::Chunk { header, data } if header.compression.is_empty() => {
                // Uncompressed chunks are walked here, bounds checked (mcap 0.25's own chunk
                // reader overflows on a record longer than its chunk).
                let calculated = crc32fast::hash(&data);
                if header.uncompressed_crc != 0 && header.uncompressed_crc != calculated {
                    bail!("corrupt MCAP chunk: CRC {calculated:#010x}, expected {:#010x}", header.uncompressed_crc);
                }
                let mut rest: &[u8] = &data;
                while !rest.is_empty() {
                    let (opcode, body, tail) = split_record(rest).context("corrupt MCAP chunk")?;
                    add_record(&mut bag, mcap::read::parse_record(opcode, body).map_err(mcap_error)?)?;
                    rest = tail;
                }
            }
            Record::Chunk { header, data } => {
                for record in mcap::read::ChunkReader::new(header, &data).map_err(mcap_error)? {
                    add_record(&mut bag, record.map_err(mcap_error)?)?;
                }
            }
            record => add_record(&mut bag, record)?,
        }
    }
    Ok(bag)
}

/// One record (opcode u8, length u64 LE, body) off the front of `bytes`: (opcode, body, rest).
fn split_record(bytes: &[u8]) -> Result<(u8, &[u8], &[u8])> {
    let (&opcode, rest) = bytes.split_first().context("empty record")?;
    let (len, rest) = rest.split_first_chunk::<8>().context("record truncated in its length")?;
    let len = u64::from_le_bytes(*len);
    match usize::try_from(len).ok().filter(|&len| len <= rest.len()) {
        Some(len) => Ok((opcode, &rest[..len], &rest[len..])),
        None => bail!("record (opcode {opcode:#04x}) of {len} bytes, only {} left in the chunk", rest.len()),
    }
}

fn mcap_error(e: mcap::McapError) -> anyhow::Error {
    match e {
        mcap::McapError::UnsupportedCompression(c) => anyhow!(
            "its chunks are {c:?}-compressed and this build of wespr reads only uncompressed MCAP \
             (decompress the bag first, e.g. with the mcap CLI: `mcap decompress`)"
        ),
        e => anyhow::Error::new(e).context("corrupt MCAP file"),
    }
}

fn add_record(bag: &mut Bag, record: Record) -> Result<()> {
    match record {
        Record::Header(h) => bag.profile = Some(h.profile),
        Record::Schema { header, .. } => {
            // The summary section repeats schemas and channels: the first one wins.
            bag.schemas.entry(header.id).or_insert(SchemaInfo { name: header.name, encoding: header.encoding });
        }
        Record::Channel(c) => {
            bag.channels.entry(c.id).or_insert(ChannelInfo { topic: c.topic, schema_id: c.schema_id, message_encoding: c.message_encoding });
        }
        Record::Message { header, data } => {
            let channel = bag
                .channels
                .get(&header.channel_id)
                .with_context(|| format!("message (sequence {}) on channel id {} before its channel record", header.sequence, header.channel_id))?;
            *bag.message_counts.entry(header.channel_id).or_default() += 1;
            if bag.kind_of(channel).is_some() {
                bag.messages.entry(header.channel_id).or_default().push(RawMessage { log_time: header.log_time, data: data.into_owned() });
            }
        }
        _ => {}
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Building the flight.

/// One decoded message's time and values, before times are made relative.
struct Stamped<T> {
    ns: i128,
    value: T,
}

fn build(mut bag: Bag, bytes: &[u8], file_name: &str) -> Result<Imported> {
    let mut notes = Vec::new();
    if let Some(profile) = &bag.profile
        && profile != "ros2"
    {
        notes.push(format!("MCAP profile is {profile:?}, not \"ros2\"; read as a rosbag2 bag anyway"));
    }

    let mut candidates: Vec<Candidate> = Vec::new();
    let mut messages = std::mem::take(&mut bag.messages);
    for (id, channel) in &bag.channels {
        if let Some(kind) = bag.kind_of(channel) {
            candidates.push(Candidate { topic: channel.topic.clone(), channel_id: *id, kind, messages: messages.remove(id).unwrap_or_default() });
        }
    }
    candidates.sort_by(|a, b| (a.kind, &a.topic, a.channel_id).cmp(&(b.kind, &b.topic, b.channel_id)));

    let pose_topic = choose(&candidates, Kind::PoseStamped, &mut notes);
    let odom_topic = choose(&candidates, Kind::Odometry, &mut notes);
    if pose_topic.is_none() && odom_topic.is_none() {
        bail!("no {POSE_STAMPED} or {ODOMETRY} topic (CDR-encoded, ros2msg schema); {}", bag.describe_channels());
    }

    let mut zero_stamps = 0usize;
    let mut poses: Vec<Stamped<Pose>> = Vec::new();
    let mut velocities: Vec<Stamped<[f64; 3]>> = Vec::new();
    let mut pose_source = None;

    if let Some(c) = pose_topic {
        for (index, m) in c.messages.iter().enumerate() {
            let msg = decode_pose_stamped(&m.data).map_err(|e| e.at(&c.topic, index))?;
            poses.push(Stamped { ns: stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps), value: msg.pose });
            if index == 0 {
                pose_source = Some(format!("pose from {} ({POSE_STAMPED}, frame_id {:?})", c.topic, msg.header.frame_id));
            }
        }
    }
    if let Some(c) = odom_topic {
        for (index, m) in c.messages.iter().enumerate() {
            let msg = decode_odometry(&m.data).map_err(|e| e.at(&c.topic, index))?;
            let ns = stamp_ns(msg.header.stamp, m.log_time, &mut zero_stamps);
            if pose_topic.is_none() {
                poses.push(Stamped { ns, value: msg.pose });
            }
            velocities.push(Stamped { ns, value: msg.twist_linear });
            if index == 0 {
                if pose_topic.is_none() {
                    pose_source =
                        Some(format!("no {POSE_STAMPED} topic: pose from {} pose.pose ({ODOMETRY}, frame_id {:?})", c.topic, msg.header.frame_id));
                }
                notes.push(format!(
                    "velocity from {} twist.twist.linear ({ODOMETRY}, frame_id {:?}, child_frame_id {:?}), used as is: \
                     Crazyswarm2 publishes the odometry twist in the world frame",
                    c.topic, msg.header.frame_id, msg.child_frame_id
                ));
            }
        }
    } else {
        notes.push(format!("no {ODOMETRY} topic: no velocity"));
    }
    if let Some(source) = pose_source {
        notes.insert(0, source);
    }
    if poses.is_empty() && velocities.is_empty() {
        bail!("the pose and odometry topics have no messages; {}", bag.describe_channels());
    }
    if zero_stamps > 0 {
        notes.push(format!("{zero_stamps} messages had a zero header stamp: their MCAP log time was used instead"));
    }

    let t0 = poses.iter().map(|p| p.ns).chain(velocities.iter().map(|v| v.ns)).min().unwrap_or(0);
    let seconds = |ns: i128| (ns - t0) as f64 / 1e9;

    let mut skipped = 0usize;
    let mut normalized = 0usize;
    let mut pose: Vec<PoseSample> = Vec::with_capacity(poses.len());
    for p in &poses {
        let position = Vector3::from(p.value.position);
        let [x, y, z, w] = p.value.orientation;
        let q = Quaternion::new(w, x, y, z);
        let norm2 = q.norm_squared();
        if !position.iter().all(|v| v.is_finite()) || !norm2.is_finite() || norm2 < 1e-12 {
            skipped += 1;
            continue;
        }
        let orientation = if (norm2 - 1.0).abs() <= UNIT_NORM2_TOLERANCE {
            UnitQuaternion::new_unchecked(q)
        } else {
            normalized += 1;
            UnitQuaternion::from_quaternion(q)
        };
        pose.push(PoseSample { t: seconds(p.ns), position, orientation });
    }
    let mut velocity: Vec<VelocitySample> = Vec::with_capacity(velocities.len());
    for v in &velocities {
        let value = Vector3::from(v.value);
        if !value.iter().all(|x| x.is_finite()) {
            skipped += 1;
            continue;
        }
        velocity.push(VelocitySample { t: seconds(v.ns), velocity: value });
    }
    if skipped > 0 {
        notes.push(format!("skipped {skipped} samples with non-finite values or a zero quaternion"));
    }
    if normalized > 0 {
        notes.push(format!("normalized {normalized} orientation quaternions that were not unit length"));
    }
    let unsorted = !pose.is_sorted_by(|a, b| a.t <= b.t) || !velocity.is_sorted_by(|a, b| a.t <= b.t);
    if unsorted {
        pose.sort_by(|a, b| a.t.total_cmp(&b.t));
        velocity.sort_by(|a, b| a.t.total_cmp(&b.t));
        notes.push("messages were not in time order: sorted by stamp".into());
    }

    let source = Source::imported(file_name, FORMAT, bytes);
    let mut flight = FlightLog::empty(FlightMeta { planner: None, condition: None, trial: None, source });
    flight.pose = pose;
    flight.velocity = velocity;
    Ok(Imported { flight, notes })
}

/// The first topic of `kind` by name (preferring one with messages); a note lists the others.
fn choose<'a>(candidates: &'a [Candidate], kind: Kind, notes: &mut Vec<String>) -> Option<&'a Candidate> {
    let of_kind: Vec<&Candidate> = candidates.iter().filter(|c| c.kind == kind).collect();
    let chosen = *of_kind.iter().find(|c| !c.messages.is_empty()).or(of_kind.first())?;
    let ignored: Vec<String> =
        of_kind.iter().filter(|c| c.channel_id != chosen.channel_id).map(|c| format!("{} ({} messages)", c.topic, c.messages.len())).collect();
    if !ignored.is_empty() {
        notes.push(format!("several {} topics: using {}, ignoring {}", kind.schema_name(), chosen.topic, ignored.join(", ")));
    }
    Some(chosen)
}

/// Header stamp in nanoseconds; the MCAP log time where the stamp is zero (unset).
fn stamp_ns(stamp: Time, log_time: u64, zero_stamps: &mut usize) -> i128 {
    if stamp.sec == 0 && stamp.nanosec == 0 {
        *zero_stamps += 1;
        log_time as i128
    } else {
        stamp.sec as i128 * 1_000_000_000 + stamp.nanosec as i128
    }
}

// ---------------------------------------------------------------------------------------------
// CDR (OMG plain CDR / XCDR1) for the two messages.

/// A CDR decoding error at a byte offset of the message (counted from its first byte, the
/// encapsulation header included).
#[derive(Debug, Clone, PartialEq)]
struct CdrError {
    offset: usize,
    what: String,
}

impl CdrError {
    fn at(self, topic: &str, index: usize) -> anyhow::Error {
        anyhow!("topic {topic}, message {index} (0-based): {self}")
    }
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CDR error at byte offset {}: {}", self.offset, self.what)
    }
}

/// Length of the encapsulation header; alignment is relative to its end.
const ENCAPSULATION: usize = 4;

struct Cdr<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
}

impl<'a> Cdr<'a> {
    fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let Some(header) = data.get(..ENCAPSULATION) else {
            return Err(CdrError { offset: 0, what: format!("message is {} bytes, shorter than the 4-byte CDR encapsulation header", data.len()) });
        };
        let little_endian = match (header[0], header[1]) {
            (0x00, 0x01) => true,
            (0x00, 0x00) => false,
            (a, b) => {
                return Err(CdrError {
                    offset: 0,
                    what: format!("unsupported CDR encapsulation 0x{a:02x}{b:02x} (only plain CDR / XCDR1, 0x0000 big- and 0x0001 little-endian)"),
                });
            }
        };
        Ok(Cdr { data, pos: ENCAPSULATION, little_endian })
    }

    /// `n` bytes at the next multiple of `align` (relative to the end of the encapsulation header).
    fn take<const N: usize>(&mut self, align: usize, field: &str) -> Result<[u8; N], CdrError> {
        let misalign = (self.pos - ENCAPSULATION) % align;
        let start = if misalign == 0 { self.pos } else { self.pos + (align - misalign) };
        match self.data.get(start..).and_then(|rest| rest.get(..N)) {
            Some(bytes) => {
                self.pos = start + N;
                let mut out = [0u8; N];
                out.copy_from_slice(bytes);
                Ok(out)
            }
            None => Err(CdrError {
                offset: start.min(self.data.len()),
                what: format!("message truncated: {field} needs {N} bytes at offset {start}, the message has {} bytes", self.data.len()),
            }),
        }
    }

    fn u32(&mut self, field: &str) -> Result<u32, CdrError> {
        let b = self.take::<4>(4, field)?;
        Ok(if self.little_endian { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    }

    fn i32(&mut self, field: &str) -> Result<i32, CdrError> {
        let b = self.take::<4>(4, field)?;
        Ok(if self.little_endian { i32::from_le_bytes(b) } else { i32::from_be_bytes(b) })
    }

    fn f64(&mut self, field: &str) -> Result<f64, CdrError> {
        let b = self.take::<8>(8, field)?;
        Ok(if self.little_endian { f64::from_le_bytes(b) } else { f64::from_be_bytes(b) })
    }

    fn f64s<const N: usize>(&mut self, field: &str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// uint32 length (including the terminating NUL) and the bytes.
    fn string(&mut self, field: &str) -> Result<String, CdrError> {
        let len = self.u32(field)? as usize;
        let start = self.pos;
        let Some(bytes) = self.data.get(start..).and_then(|rest| rest.get(..len)) else {
            return Err(CdrError {
                offset: start,
                what: format!("message truncated: string {field} of {len} bytes at offset {start}, the message has {} bytes", self.data.len()),
            });
        };
        self.pos = start + len;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        Ok(String::from_utf8_lossy(text).into_owned())
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Time {
    sec: i32,
    nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq)]
struct Header {
    stamp: Time,
    frame_id: String,
}

/// `geometry_msgs/msg/Pose`: position (x, y, z), orientation (x, y, z, w) as ROS orders it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    position: [f64; 3],
    orientation: [f64; 4],
}

#[derive(Debug, Clone, PartialEq)]
struct PoseStampedMsg {
    header: Header,
    pose: Pose,
}

#[derive(Debug, Clone, PartialEq)]
struct OdometryMsg {
    header: Header,
    child_frame_id: String,
    pose: Pose,
    twist_linear: [f64; 3],
}

fn header(cdr: &mut Cdr) -> Result<Header, CdrError> {
    let sec = cdr.i32("header.stamp.sec")?;
    let nanosec = cdr.u32("header.stamp.nanosec")?;
    let frame_id = cdr.string("header.frame_id")?;
    Ok(Header { stamp: Time { sec, nanosec }, frame_id })
}

fn pose(cdr: &mut Cdr, prefix: &str) -> Result<Pose, CdrError> {
    let position = cdr.f64s::<3>(&format!("{prefix}.position"))?;
    let orientation = cdr.f64s::<4>(&format!("{prefix}.orientation"))?;
    Ok(Pose { position, orientation })
}

fn decode_pose_stamped(data: &[u8]) -> Result<PoseStampedMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    let header = header(&mut cdr)?;
    let pose = pose(&mut cdr, "pose")?;
    Ok(PoseStampedMsg { header, pose })
}

fn decode_odometry(data: &[u8]) -> Result<OdometryMsg, CdrError> {
    let mut cdr = Cdr::new(data)?;
    let header = header(&mut cdr)?;
    let child_frame_id = cdr.string("child_frame_id")?;
    let pose = pose(&mut cdr, "pose.pose")?;
    cdr.f64s::<36>("pose.covariance")?;
    let twist_linear = cdr.f64s::<3>("twist.twist.linear")?;
    cdr.f64s::<3>("twist.twist.angular")?;
    cdr.f64s::<36>("twist.covariance")?;
    Ok(OdometryMsg { header, child_frame_id, pose, twist_linear })
}

/// Writes XCDR1 the way the reader expects it (alignment relative to the end of the 4-byte
/// encapsulation header): builds bags for tests and tools.
pub struct CdrWriter {
    pub buf: Vec<u8>,
    le: bool,
}

impl CdrWriter {
    pub fn new(little_endian: bool) -> CdrWriter {
        CdrWriter { buf: vec![0x00, if little_endian { 0x01 } else { 0x00 }, 0x00, 0x00], le: little_endian }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend(if self.le { v.to_le_bytes() } else { v.to_be_bytes() });
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend(s.as_bytes());
        self.buf.push(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose_stamped(le: bool, frame: &str) -> Vec<u8> {
        let mut e = CdrWriter::new(le);
        e.i32(-5);
        e.u32(123);
        e.string(frame);
        for v in [1.5, -2.25, 0.125, 0.0, 0.0, 0.6, 0.8] {
            e.f64(v);
        }
        e.buf
    }

    #[test]
    fn pose_stamped_both_endians_and_alignments() {
        // Frame ids of different lengths exercise every padding before the first float64.
        for le in [true, false] {
            for frame in ["", "w", "wo", "wor", "worl", "world", "world12", "world123"] {
                let m = decode_pose_stamped(&pose_stamped(le, frame)).unwrap();
                assert_eq!(m.header, Header { stamp: Time { sec: -5, nanosec: 123 }, frame_id: frame.into() });
                assert_eq!(m.pose, Pose { position: [1.5, -2.25, 0.125], orientation: [0.0, 0.0, 0.6, 0.8] });
            }
        }
    }

    #[test]
    fn odometry_decodes_twist_after_covariance() {
        for le in [true, false] {
            let mut e = CdrWriter::new(le);
            e.i32(7);
            e.u32(9);
            e.string("world");
            e.string("cf1");
            for v in [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
                e.f64(v);
            }
            for k in 0..36 {
                e.f64(k as f64);
            }
            for v in [0.5, -0.5, 0.25, 9.0, 9.0, 9.0] {
                e.f64(v);
            }
            for k in 0..36 {
                e.f64(-(k as f64));
            }
            let m = decode_odometry(&e.buf).unwrap();
            assert_eq!(m.child_frame_id, "cf1");
            assert_eq!(m.pose.position, [1.0, 2.0, 3.0]);
            assert_eq!(m.twist_linear, [0.5, -0.5, 0.25]);
            // One byte short: the last covariance entry is cut.
            let err = decode_odometry(&e.buf[..e.buf.len() - 1]).unwrap_err();
            assert!(err.what.contains("twist.covariance"), "{err}");
        }
    }

    #[test]
    fn every_truncation_is_an_error_with_an_offset() {
        let full = pose_stamped(true, "world");
        for len in 0..full.len() {
            let err = decode_pose_stamped(&full[..len]).unwrap_err();
            assert!(err.offset <= len, "{len}: {err}");
            assert!(err.to_string().contains("byte offset"), "{err}");
        }
        let err = decode_pose_stamped(&full[..full.len() - 8]).unwrap_err();
        assert_eq!(err.offset, full.len() - 8);
        assert!(err.what.contains("pose.orientation"), "{err}");
    }

    #[test]
    fn bad_encapsulation_and_huge_string_lengths_are_errors() {
        let mut m = pose_stamped(true, "world");
        m[1] = 0x07;
        assert!(decode_pose_stamped(&m).unwrap_err().what.contains("0x0007"));
        let mut m = pose_stamped(true, "world");
        m[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = decode_pose_stamped(&m).unwrap_err();
        assert_eq!(err.offset, 16);
        assert!(err.what.contains("header.frame_id"), "{err}");
    }

    #[test]
    fn zero_stamp_falls_back_to_log_time() {
        let mut zeros = 0;
        assert_eq!(stamp_ns(Time { sec: 0, nanosec: 0 }, 42, &mut zeros), 42);
        assert_eq!(stamp_ns(Time { sec: -1, nanosec: 5 }, 42, &mut zeros), -999_999_995);
        assert_eq!(zeros, 1);
    }

    #[test]
    fn non_mcap_inputs_are_errors() {
        for bytes in [&b""[..], b"SQLite format 3\0rest", &[0x28, 0xb5, 0x2f, 0xfd, 0, 0], b"\x89MCAP0\r\n", b"garbage garbage garbage"] {
            assert!(import(bytes, "x.mcap").is_err());
        }
    }
}
